//! WheelsetBogie's regressions of the adversarial probe: its own serialized states in
//! every solver, extreme values, forged states, and what the messages say. The
//! model-independent ones (tiny steps, states of every phase, forged state codes, foreign
//! handles, states freed with their instance) are fmi-testkit's and fmi-layer's, run for
//! all three FMUs.

use fmi_layer::FmuState;
use fmi_layer::Model;
use fmi_testkit::{Fmu, ERROR, OK};
use wheelset_bogie::wheelset::variables::{vr, Variables, GUID, OUTPUTS};
use wheelset_bogie::wheelset::WheelsetBogie;

const SOLVERS: [i32; 4] = [1, 2, 3, 4];

fn fmu() -> Fmu {
    Fmu::new(fmi_testkit::api!(wheelset_bogie), GUID)
}

fn round_trip(f: &Fmu, what: &str) {
    let st = f.get_state();
    let bytes = f.serialize(st);
    let back = f
        .deserialize(&bytes)
        .unwrap_or_else(|_| panic!("{what}: {}", f.last_message()));
    assert_eq!(f.set_state(back), OK, "{what}");
    f.free_state(back);
    f.free_state(st);
}

/// The probe's bug 1: the payload was written from the solver built at the last
/// initialization and read with the layout of the `solver` variable.
#[test]
fn a_state_serialized_after_any_solver_change_deserializes() {
    for &to in &SOLVERS {
        let f = fmu();
        assert_eq!(f.set_int(&[vr::solver], &[to]), OK);
        round_trip(&f, &format!("Instantiated, solver set to {to}"));
        for &from in &SOLVERS {
            let f = fmu();
            assert_eq!(f.setup(None), OK);
            assert_eq!(f.enter_init(), OK);
            assert_eq!(f.set_int(&[vr::solver], &[from]), OK);
            f.get(&[vr::x]);
            assert_eq!(f.set_int(&[vr::solver], &[to]), OK);
            round_trip(
                &f,
                &format!("InitializationMode, solver {from} read, then {to}"),
            );
            assert_eq!(f.exit_init(), OK, "{}", f.last_message());
            f.run(0, 0.005, 5, OUTPUTS);
            round_trip(&f, &format!("solver {to} after steps"));
        }
    }
}

/// The probe's gap 3: extreme values passed and gave non-finite results with fmi2OK.
/// Each is now refused at fmi2SetReal or fmi2ExitInitializationMode, naming the
/// parameter; whatever is accepted runs with finite outputs.
#[test]
fn extreme_values_are_refused_by_name_and_nothing_non_finite_is_served() {
    let huge = [1e300, 1e308, f64::MAX, -1e308];
    let tiny = [5e-324, 1e-300, f64::MIN_POSITIVE];
    let names = [
        (vr::m1, "m1"),
        (vr::m2, "m2"),
        (vr::Theta, "Theta"),
        (vr::R, "R"),
        (vr::s, "s"),
        (vr::k, "k"),
        (vr::c, "c"),
        (vr::e, "e"),
        (vr::v0, "v0"),
        (vr::x0, "x0"),
        (vr::xdot0, "xdot0"),
        (vr::phi0, "phi0"),
        (vr::M, "M"),
    ];
    let mut refused = 0;
    for &(v, name) in &names {
        for &x in huge.iter().chain(&tiny).chain(&[1e76]) {
            let f = fmu();
            assert_eq!(f.setup(None), OK);
            assert_eq!(f.enter_init(), OK);
            if f.set(&[v], &[x]) != OK {
                let m = f.last_message();
                assert!(m.starts_with("fmi2SetReal: ") && m.contains(name), "{m}");
                assert!(m.len() < 160, "{m}");
                refused += 1;
                continue;
            }
            let (st, values) = f.try_get(OUTPUTS);
            assert!(
                st != OK || values.iter().all(|y| y.is_finite()),
                "{name} = {x:e}"
            );
            if f.exit_init() != OK {
                assert!(f.last_message().contains(name), "{}", f.last_message());
                continue;
            }
            for k in 0..20 {
                let t = k as f64 * 0.005;
                let st = f.step(t, 0.005);
                if st != OK {
                    break;
                }
                let y = f.get(OUTPUTS);
                assert!(y.iter().all(|y| y.is_finite()), "{name} = {x:e}: {y:?}");
            }
        }
    }
    assert!(refused >= 40, "only {refused} refusals");
}

/// Parameter sets whose relative motion no communication step could afford are refused
/// at initialization, naming the quantity and the parameters it comes from.
#[test]
fn a_relative_motion_too_fast_to_integrate_is_refused() {
    for (vrs, values, needle) in [
        (
            &[vr::m1, vr::m2, vr::s][..],
            &[1.0, 1.0, 1e10][..],
            "omega =",
        ),
        (
            &[vr::m1, vr::m2, vr::k][..],
            &[1.0, 1.0, 1e7][..],
            "kappa =",
        ),
    ] {
        let f = fmu();
        assert_eq!(f.setup(None), OK);
        assert_eq!(f.enter_init(), OK);
        assert_eq!(f.set(vrs, values), OK);
        assert_eq!(f.exit_init(), ERROR);
        let m = f.last_message();
        assert!(
            m.starts_with("fmi2ExitInitializationMode: ") && m.contains(needle),
            "{m}"
        );
    }
}

/// The probe's gap 6: a forged state with a recomputed checksum was trusted. Each forged
/// state is a genuine one with another model value, so only what was forged differs.
#[test]
fn forged_parameters_are_refused_and_calculated_ones_recomputed() {
    let f = fmu();
    f.start();
    f.run(0, 0.005, 10, OUTPUTS);
    let (omega, x) = (f.get1(vr::omega), f.get1(vr::x));
    let genuine = f.get_state();
    let bytes = f.serialize(genuine);
    let state = FmuState::<WheelsetBogie>::deserialize(&bytes).expect("the FMU's own state");
    let forged = |edit: &dyn Fn(&mut Variables)| {
        let mut model = state.model().clone();
        edit(model.variables_mut());
        state.with_model(model).serialize()
    };
    assert!(
        f.deserialize(&forged(&|_| ())).is_ok(),
        "the unforged model"
    );

    assert_eq!(
        f.deserialize(&forged(&|v| v.e = 0.5)),
        Err(ERROR),
        "e >= R = 0.43"
    );
    assert!(
        f.last_message().contains("rolling radius"),
        "{}",
        f.last_message()
    );

    assert_eq!(f.deserialize(&forged(&|v| v.M = f64::NAN)), Err(ERROR));
    assert!(
        f.last_message().contains("non-finite value for M"),
        "{}",
        f.last_message()
    );

    assert_eq!(f.deserialize(&forged(&|v| v.M = 1e300)), Err(ERROR));
    assert!(
        f.last_message().contains("M = 1e300"),
        "{}",
        f.last_message()
    );

    let s = f
        .deserialize(&forged(&|v| {
            v.omega = -5.0;
            v.x = 123.0;
        }))
        .expect("the parameters are fine");
    assert_eq!(f.set_state(s), OK);
    assert_eq!(f.get1(vr::omega), omega, "omega served as forged");
    assert_eq!(f.get1(vr::x), x, "x served as forged");
    f.free_state(s);
    f.free_state(genuine);
}

/// The probe's gap 4: what messages say.
#[test]
fn messages_are_short_and_name_the_call() {
    let f = fmu();
    assert_eq!(f.set(&[vr::m1], &[1e300]), ERROR);
    let m = f.last_message();
    assert!(
        m.starts_with("fmi2SetReal: m1 = 1e300 is out of its range"),
        "{m}"
    );
    assert_eq!(f.set(&[vr::m1], &[f64::NAN]), ERROR);
    assert!(
        f.last_message().starts_with("fmi2SetReal: m1 = NaN"),
        "{}",
        f.last_message()
    );

    assert_eq!(f.debug_logging(true), OK);
    f.clear_logs();
    assert_eq!(f.setup(None), OK);
    let trace = f.last_message();
    assert!(
        trace.contains("tolerance=undefined") && !trace.contains("Some("),
        "{trace}"
    );
    assert_eq!(f.enter_init(), OK);
    assert_eq!(f.exit_init(), OK);
    assert_eq!(f.step(0.0, -1e300), ERROR);
    assert!(f.last_message().contains("communicationStepSize = -1e300"));
    assert!(f.last_message().len() < 100, "{}", f.last_message());
}

/// fmuType is a C enum: -1 was reported as 4294967295; the trace printed Rust's
/// `Some("file:///…")`.
#[test]
fn instantiate_messages_speak_c() {
    let api = fmi_testkit::api!(wheelset_bogie);
    let (made, log) = Fmu::instantiate_log(api, GUID, -1, false);
    assert!(!made);
    let m = &log.last().expect("a refusal is logged").message;
    assert!(m.contains("fmuType = -1 is not supported"), "{m}");
    let (made, log) = Fmu::instantiate_log(api, GUID, 1, true);
    assert!(made);
    let trace = &log.first().expect("the call trace").message;
    assert!(
        trace.contains("fmuResourceLocation=\"file:///tmp/fmi-testkit/resources\" -> /tmp/fmi-testkit/resources")
            && !trace.contains("Some("),
        "{trace}"
    );
}
