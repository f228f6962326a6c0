//! WheelsetBogie: fmi-testkit's `fuzz::states` under libFuzzer.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let t = fmi_testkit::fuzz_target!(wheelset_bogie, wheelset_bogie::wheelset::variables, "WheelsetBogie", 0.005);
    fmi_testkit::fuzz::states(&t, data);
});
