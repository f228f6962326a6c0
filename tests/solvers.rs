//! The `solver` parameter through the C ABI: every item runs, keeps its FMU state bit
//! for bit, and refuses the parameter sets it cannot solve, with a message; a value
//! that names no solver is refused and changes nothing.

mod common;

use common::*;
use wheelset_bogie::wheelset::variables::{solver, vr};

const H: f64 = 0.01;

fn started(solver: i32) -> Fmu {
    let f = Fmu::new();
    assert_eq!(f.set_int(&[vr::solver], &[solver]), OK);
    f.start();
    f
}

#[test]
fn every_solver_restores_its_state_bit_for_bit_in_another_instance() {
    for &(name, item) in solver::ITEMS {
        let a = started(item);
        a.run(0, H, 250);
        let s = a.get_state();
        let bytes = a.serialize(s);
        let ra = a.run(250, H, 300);
        // Back in the same instance, and in a fresh one.
        assert_eq!(a.set_state(s), OK);
        let ra2 = a.run(250, H, 300);
        let b = Fmu::new();
        let st = b.deserialize(&bytes).expect("deserialize");
        assert_eq!(b.set_state(st), OK);
        let rb = b.run(250, H, 300);
        assert_eq!(bits(&ra), bits(&ra2), "{name}: same instance");
        assert_eq!(bits(&ra), bits(&rb), "{name}: other instance");
        b.free_state(st);
        a.free_state(s);
    }
}

/// Switching `solver` changes the motion but not the parameters or what is derived
/// from them, and all solvers see the same resonance: the oscillation envelope of x
/// agrees over a run-up through v_res.
#[test]
fn switching_solver_changes_the_motion_and_nothing_else() {
    let calculated = [vr::omega, vr::kappa, vr::epsilon, vr::delta, vr::v_res];
    let reference = started(solver::exact);
    let ref_params = reference.get(&calculated);
    let ref_run = reference.run(0, H, 8000);
    let peak = |run: &[Vec<f64>]| run.iter().map(|o| o[0].abs()).fold(0.0, f64::max);
    for &(name, item) in &solver::ITEMS[1..] {
        let f = started(item);
        assert_eq!(f.get(&calculated), ref_params, "{name}");
        let run = f.run(0, H, 8000);
        assert_ne!(
            bits(&run),
            bits(&ref_run),
            "{name} gives the exact solver's results"
        );
        let rel = (peak(&run) - peak(&ref_run)).abs() / peak(&ref_run);
        eprintln!(
            "{name}: peak |x| {:e} vs exact {:e}",
            peak(&run),
            peak(&ref_run)
        );
        assert!(rel < 0.02, "{name}: peak |x| differs by {rel}");
    }
}

#[test]
fn a_value_that_names_no_solver_is_refused_and_changes_nothing() {
    for bad in [0, 5, -1] {
        let f = Fmu::new();
        assert_eq!(f.setup(None), OK);
        assert_eq!(f.enter_init(), OK);
        assert_eq!(f.set_int(&[vr::solver], &[solver::steadyState]), OK);
        assert_eq!(f.set_int(&[vr::solver], &[bad]), ERROR);
        let msg = f.last_error();
        assert!(
            msg.contains("solver") && msg.contains("1 (exact)") && msg.contains("3 (steadyState)"),
            "{msg}"
        );
        let mut now = [0];
        let s = unsafe {
            wheelset_bogie::fmi2GetInteger(f.c, [vr::solver].as_ptr(), 1, now.as_mut_ptr())
        };
        assert_eq!((s, now[0]), (OK, solver::steadyState));
    }
}

/// Each approximate solver refuses, when initialization ends, the parameters for
/// which it means nothing; the instance stays in Initialization Mode and goes on once
/// they are fixed. The exact solver takes them.
#[test]
fn approximate_solvers_refuse_what_they_cannot_solve() {
    let cases = [
        (solver::perturbation, vr::k, 3.0e5, "lambda^2"),
        (solver::perturbationCorrected, vr::k, 3.0e5, "lambda^2"),
        (solver::steadyState, vr::k, 0.0, "infinite amplitude"),
    ];
    for (item, v, bad, needle) in cases {
        let f = Fmu::new();
        assert_eq!(f.set_int(&[vr::solver], &[item]), OK);
        assert_eq!(f.set(&[v], &[bad]), OK);
        assert_eq!(f.setup(None), OK);
        assert_eq!(f.enter_init(), OK);
        assert_eq!(f.exit_init(), ERROR);
        assert!(f.last_error().contains(needle), "{}", f.last_error());
        assert_eq!(f.set_int(&[vr::solver], &[solver::exact]), OK);
        assert_eq!(f.exit_init(), OK, "{}", f.last_error());
        assert_eq!(f.step(0.0, 0.1), OK);
    }
}

/// While M is held the exact solver's pending Taylor step answers the communication
/// points: how the importer splits a span into steps (1 ms steps against alternating
/// 3 ms and 7 ms ones, 0–20 s through the start of the run-up) moves x by no more than
/// the tolerance's scale (rtol·1 mm = 1e-11 m at the default rtol) times ten. (Saving
/// and restoring that state is bit for bit:
/// `every_solver_restores_its_state_bit_for_bit_in_another_instance`.)
#[test]
fn exact_results_do_not_depend_on_how_a_span_is_split() {
    let (fine, split) = (started(solver::exact), started(solver::exact));
    let (mut tf, mut ts) = (0.0f64, 0.0f64);
    let mut max = 0.0f64;
    for _ in 0..2000 {
        for _ in 0..10 {
            assert_eq!(fine.step(tf, 0.001), OK, "{}", fine.last_error());
            tf += 0.001;
        }
        for h in [0.003, 0.007] {
            assert_eq!(split.step(ts, h), OK, "{}", split.last_error());
            ts += h;
        }
        // The two sums of step sizes round apart by less than 1e-10 s (x moves by
        // |ẋ| < 0.1 m/s times that, 1e-11 m at most).
        assert!((tf - ts).abs() < 1e-10, "{tf} vs {ts}");
        let (a, b) = (fine.get(&[vr::x])[0], split.get(&[vr::x])[0]);
        max = max.max((a - b).abs());
    }
    eprintln!("max |x(1 ms steps) - x(3 + 7 ms steps)| = {max:e} m");
    assert!(max < 1e-10, "{max:e}");
}
