//! WheelsetBogie under the project's fuzz harness (fmi-testkit's `fuzz`) as a bounded,
//! deterministic test: fixed-seed call sequences and mutated serialized states, the
//! committed seed corpus (`fuzz/corpus/wheelset_*`). `cargo xtask fuzz` runs the
//! same harness under libFuzzer.

use std::path::{Path, PathBuf};

use fmi_testkit::fuzz::{self, Target};

fn target() -> Target {
    fmi_testkit::fuzz_target!(
        wheelset_bogie,
        wheelset_bogie::wheelset::variables,
        "WheelsetBogie",
        0.005
    )
}

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz")
}

#[test]
fn seeded_call_sequences_and_mutated_states() {
    fuzz::run_seeded(&target(), 0x5742, 300);
}

#[test]
fn seed_corpus() {
    let (t, d) = (target(), fuzz_dir().join("corpus"));
    let n = fuzz::run_corpus(&t, &d.join("wheelset_calls"), fuzz::calls_bounded)
        + fuzz::run_corpus(&t, &d.join("wheelset_states"), fuzz::states_bounded);
    assert!(n > 0, "no seed corpus under {}", d.display());
}
