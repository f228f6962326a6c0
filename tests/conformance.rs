//! WheelsetBogie under the repository's generic conformance checks (fmi-testkit), the
//! same that TractionDrive and TractionControl pass. Default solver (exact); the solver
//! choice is covered by solvers.rs and derivatives.rs.

use fmi_testkit::checks::{self, Subject};
use wheelset_bogie::wheelset::variables::{vr, GUID};

const MOTION: [u32; 8] = [
    vr::x,
    vr::x_dot,
    vr::F,
    vr::x1,
    vr::v1,
    vr::x2,
    vr::v2,
    vr::wheel_speed,
];

const S: Subject = Subject {
    api: fmi_testkit::api!(wheelset_bogie),
    guid: GUID,
    inputs: &[vr::M],
    outputs: &[
        vr::x,
        vr::x_dot,
        vr::F,
        vr::x1,
        vr::v1,
        vr::x2,
        vr::v2,
        vr::wheel_speed,
        vr::x_amplitude,
        vr::F_amplitude,
        vr::v_fund,
    ],
    parameter: vr::e,
    // ModelStructure: every motion output on M (the union over the solvers).
    dependencies: &[
        (MOTION[0], vr::M),
        (MOTION[1], vr::M),
        (MOTION[2], vr::M),
        (MOTION[3], vr::M),
        (MOTION[4], vr::M),
        (MOTION[5], vr::M),
        (MOTION[6], vr::M),
        (MOTION[7], vr::M),
    ],
    h: 0.005,
    excitation: &[2500.0],
    rates: &[400.0],
};

#[test]
fn instantiation() {
    checks::instantiation(&S);
}

#[test]
fn state_machine() {
    checks::state_machine(&S);
}

#[test]
fn refused_calls_change_nothing() {
    checks::refused_calls_change_nothing(&S);
}

#[test]
fn fmu_state_round_trip_bit_for_bit() {
    checks::fmu_state_round_trip(&S);
}

#[test]
fn reset_reproduces_a_fresh_run() {
    checks::reset_reproduces_a_fresh_run(&S);
}

#[test]
fn instances_are_independent_across_threads() {
    checks::instances_are_independent_across_threads(&S);
}

/// 1 s into the run-up (k0 = 200 steps of 5 ms).
#[test]
fn output_derivatives_match_finite_differences() {
    checks::output_derivatives_match_finite_differences(&S, 200, 1e-5, 1e-5, 1e-9);
}

#[test]
fn directional_derivatives_match_finite_differences() {
    checks::directional_derivatives_match_finite_differences(&S, 200, 1.0, 1e-6);
}
