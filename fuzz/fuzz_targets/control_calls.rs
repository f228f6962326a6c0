//! TractionControl: fmi-testkit's `fuzz::calls` under libFuzzer.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let t = fmi_testkit::fuzz_target!(traction_control, traction_control::fmu::variables, "TractionControl", 0.01);
    fmi_testkit::fuzz::calls(&t, data);
});
