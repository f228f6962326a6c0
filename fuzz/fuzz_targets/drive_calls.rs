//! TractionDrive: fmi-testkit's `fuzz::calls` under libFuzzer.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let t = fmi_testkit::fuzz_target!(traction_drive, traction_drive::fmu::variables, "TractionDrive", 0.001);
    fmi_testkit::fuzz::calls(&t, data);
});
