//! Every function in every reachable state, against the FMI 2.0 Co-Simulation state
//! table (standard §4.2.4), written out here independently of `crates/fmi-layer/src/state.rs`.
//! StepInProgress, StepCanceled, Error and Fatal cannot be reached from outside
//! (steps are synchronous; refused calls leave the state as it was).

mod common;

use common::*;
use fmi_sys::fmi2::*;
use wheelset_bogie as fmu;
use wheelset_bogie::wheelset::variables::vr;

#[derive(Clone, Copy, Debug, PartialEq)]
enum S {
    Instantiated,
    Init,
    StepComplete,
    StepFailed,
    Terminated,
}
use S::*;
const STATES: [S; 5] = [Instantiated, Init, StepComplete, StepFailed, Terminated];

fn instance_in(s: S) -> Fmu {
    let f = Fmu::new();
    match s {
        Instantiated => {}
        Init => {
            assert_eq!(f.setup(None), OK);
            assert_eq!(f.enter_init(), OK);
        }
        StepComplete => f.start(),
        StepFailed => {
            assert_eq!(f.setup(Some(1e-300)), OK);
            assert_eq!(f.enter_init(), OK);
            assert_eq!(f.exit_init(), OK);
            assert_eq!(f.step(0.0, 1.0), DISCARD);
        }
        Terminated => {
            f.start();
            assert_eq!(f.step(0.0, 0.1), OK);
            assert_eq!(f.terminate(), OK);
        }
    }
    f
}

type Call = fn(&Fmu) -> fmi2Status;

fn get_real(f: &Fmu) -> fmi2Status {
    let mut v = [0.0];
    unsafe { fmu::fmi2GetReal(f.c, [vr::x].as_ptr(), 1, v.as_mut_ptr()) }
}
fn get_integer(f: &Fmu) -> fmi2Status {
    let mut v = [0];
    unsafe { fmu::fmi2GetInteger(f.c, [vr::solver].as_ptr(), 1, v.as_mut_ptr()) }
}
fn get_boolean(f: &Fmu) -> fmi2Status {
    unsafe { fmu::fmi2GetBoolean(f.c, std::ptr::null(), 0, std::ptr::null_mut()) }
}
fn get_string(f: &Fmu) -> fmi2Status {
    unsafe { fmu::fmi2GetString(f.c, std::ptr::null(), 0, std::ptr::null_mut()) }
}
fn set_input(f: &Fmu) -> fmi2Status {
    f.set(&[vr::M], &[1200.0])
}
fn set_parameter(f: &Fmu) -> fmi2Status {
    f.set(&[vr::e], &[1e-4])
}
fn set_solver(f: &Fmu) -> fmi2Status {
    f.set_int(&[vr::solver], &[1])
}
fn set_boolean(f: &Fmu) -> fmi2Status {
    unsafe { fmu::fmi2SetBoolean(f.c, std::ptr::null(), 0, std::ptr::null()) }
}
fn set_string(f: &Fmu) -> fmi2Status {
    unsafe { fmu::fmi2SetString(f.c, std::ptr::null(), 0, std::ptr::null()) }
}
fn set_debug_logging(f: &Fmu) -> fmi2Status {
    unsafe { fmu::fmi2SetDebugLogging(f.c, 1, 0, std::ptr::null()) }
}
fn setup(f: &Fmu) -> fmi2Status {
    f.setup(Some(1e-6))
}
fn enter(f: &Fmu) -> fmi2Status {
    f.enter_init()
}
fn exit(f: &Fmu) -> fmi2Status {
    f.exit_init()
}
fn terminate(f: &Fmu) -> fmi2Status {
    f.terminate()
}
fn reset(f: &Fmu) -> fmi2Status {
    f.reset()
}
fn fmu_state_round_trip(f: &Fmu) -> fmi2Status {
    let mut s: fmi2FMUstate = std::ptr::null_mut();
    let st = unsafe { fmu::fmi2GetFMUstate(f.c, &mut s) };
    if st != OK {
        return st;
    }
    let mut n = 0usize;
    let mut all = vec![unsafe { fmu::fmi2SerializedFMUstateSize(f.c, s, &mut n) }];
    let mut buf = vec![0 as std::ffi::c_char; n];
    all.push(unsafe { fmu::fmi2SerializeFMUstate(f.c, s, buf.as_mut_ptr(), n) });
    let mut s2: fmi2FMUstate = std::ptr::null_mut();
    all.push(unsafe { fmu::fmi2DeSerializeFMUstate(f.c, buf.as_ptr(), n, &mut s2) });
    all.push(unsafe { fmu::fmi2SetFMUstate(f.c, s2) });
    all.push(unsafe { fmu::fmi2FreeFMUstate(f.c, &mut s2) });
    all.push(unsafe { fmu::fmi2FreeFMUstate(f.c, &mut s) });
    *all.iter().max().unwrap()
}
fn do_step(f: &Fmu) -> fmi2Status {
    f.step(unsafe { last_time(f) }, 0.01)
}
unsafe fn last_time(f: &Fmu) -> f64 {
    let mut t = 0.0;
    unsafe { fmu::fmi2GetRealStatus(f.c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut t) };
    t
}
fn cancel_step(f: &Fmu) -> fmi2Status {
    unsafe { fmu::fmi2CancelStep(f.c) }
}
fn get_status(f: &Fmu) -> fmi2Status {
    let mut s = 0;
    unsafe { fmu::fmi2GetStatus(f.c, fmi2StatusKind_fmi2DoStepStatus, &mut s) }
}
fn get_real_status(f: &Fmu) -> fmi2Status {
    let mut t = 0.0;
    unsafe { fmu::fmi2GetRealStatus(f.c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut t) }
}
fn get_boolean_status(f: &Fmu) -> fmi2Status {
    let mut b = 0;
    unsafe { fmu::fmi2GetBooleanStatus(f.c, fmi2StatusKind_fmi2Terminated, &mut b) }
}
fn get_integer_status(f: &Fmu) -> fmi2Status {
    let mut i = 0;
    unsafe { fmu::fmi2GetIntegerStatus(f.c, fmi2StatusKind_fmi2DoStepStatus, &mut i) }
}
fn get_string_status(f: &Fmu) -> fmi2Status {
    let mut p: fmi2String = std::ptr::null();
    unsafe { fmu::fmi2GetStringStatus(f.c, fmi2StatusKind_fmi2PendingStatus, &mut p) }
}
fn directional_derivative(f: &Fmu) -> fmi2Status {
    let mut d = [0.0];
    unsafe {
        fmu::fmi2GetDirectionalDerivative(
            f.c,
            [vr::F].as_ptr(),
            1,
            [vr::M].as_ptr(),
            1,
            [1.0].as_ptr(),
            d.as_mut_ptr(),
        )
    }
}
fn input_derivatives(f: &Fmu) -> fmi2Status {
    unsafe {
        fmu::fmi2SetRealInputDerivatives(f.c, [vr::M].as_ptr(), 1, [1].as_ptr(), [0.0].as_ptr())
    }
}
fn output_derivatives(f: &Fmu) -> fmi2Status {
    let mut x = [0.0];
    unsafe {
        fmu::fmi2GetRealOutputDerivatives(f.c, [vr::F].as_ptr(), 1, [1].as_ptr(), x.as_mut_ptr())
    }
}
fn model_exchange(f: &Fmu) -> fmi2Status {
    let mut x = [0.0; 4];
    let mut info = fmi2EventInfo::default();
    let (mut a, mut b) = (0, 0);
    let all = unsafe {
        [
            fmu::fmi2EnterEventMode(f.c),
            fmu::fmi2NewDiscreteStates(f.c, &mut info),
            fmu::fmi2EnterContinuousTimeMode(f.c),
            fmu::fmi2CompletedIntegratorStep(f.c, 0, &mut a, &mut b),
            fmu::fmi2SetTime(f.c, 0.0),
            fmu::fmi2SetContinuousStates(f.c, x.as_ptr(), 4),
            fmu::fmi2GetDerivatives(f.c, x.as_mut_ptr(), 4),
            fmu::fmi2GetEventIndicators(f.c, x.as_mut_ptr(), 0),
            fmu::fmi2GetContinuousStates(f.c, x.as_mut_ptr(), 4),
            fmu::fmi2GetNominalsOfContinuousStates(f.c, x.as_mut_ptr(), 4),
        ]
    };
    *all.iter().min().unwrap()
}

#[test]
fn every_function_in_every_state() {
    let values = [Init, StepComplete, StepFailed, Terminated];
    let any = STATES;
    // (function, call, states where the standard allows it, status there)
    let table: Vec<(&str, Call, &[S], fmi2Status)> = vec![
        ("fmi2SetDebugLogging", set_debug_logging, &any, OK),
        ("fmi2SetupExperiment", setup, &[Instantiated], OK),
        ("fmi2EnterInitializationMode", enter, &[Instantiated], OK),
        ("fmi2ExitInitializationMode", exit, &[Init], OK),
        // The standard: StepComplete and StepFailed; a second fmi2Terminate is accepted
        // as a no-op because masters send it.
        (
            "fmi2Terminate",
            terminate,
            &[StepComplete, StepFailed, Terminated],
            OK,
        ),
        ("fmi2Reset", reset, &any, OK),
        ("fmi2GetReal", get_real, &values, OK),
        ("fmi2GetInteger", get_integer, &values, OK),
        ("fmi2GetBoolean", get_boolean, &values, OK),
        ("fmi2GetString", get_string, &values, OK),
        (
            "fmi2SetReal (input)",
            set_input,
            &[Instantiated, Init, StepComplete],
            OK,
        ),
        (
            "fmi2SetReal (fixed parameter)",
            set_parameter,
            &[Instantiated, Init],
            OK,
        ),
        (
            "fmi2SetInteger (fixed parameter)",
            set_solver,
            &[Instantiated, Init],
            OK,
        ),
        (
            "fmi2SetBoolean",
            set_boolean,
            &[Instantiated, Init, StepComplete],
            OK,
        ),
        (
            "fmi2SetString",
            set_string,
            &[Instantiated, Init, StepComplete],
            OK,
        ),
        ("FMU state functions", fmu_state_round_trip, &any, OK),
        ("fmi2DoStep", do_step, &[StepComplete], OK),
        ("fmi2CancelStep", cancel_step, &[], OK),
        (
            "fmi2GetStatus",
            get_status,
            &[StepComplete, StepFailed, Terminated],
            DISCARD,
        ),
        (
            "fmi2GetRealStatus",
            get_real_status,
            &[StepComplete, StepFailed, Terminated],
            OK,
        ),
        (
            "fmi2GetBooleanStatus",
            get_boolean_status,
            &[StepComplete, StepFailed, Terminated],
            OK,
        ),
        (
            "fmi2GetIntegerStatus",
            get_integer_status,
            &[StepComplete, StepFailed, Terminated],
            DISCARD,
        ),
        (
            "fmi2GetStringStatus",
            get_string_status,
            &[StepComplete, StepFailed, Terminated],
            DISCARD,
        ),
        (
            "fmi2GetDirectionalDerivative",
            directional_derivative,
            &values,
            OK,
        ),
        (
            "fmi2SetRealInputDerivatives",
            input_derivatives,
            &[Instantiated, Init, StepComplete],
            OK,
        ),
        (
            "fmi2GetRealOutputDerivatives",
            output_derivatives,
            &[StepComplete, StepFailed, Terminated],
            OK,
        ),
        ("Model Exchange functions", model_exchange, &[], OK),
    ];
    for (name, call, allowed, status) in table {
        for s in STATES {
            let f = instance_in(s);
            f.clear_logs();
            let got = call(&f);
            if allowed.contains(&s) {
                assert_eq!(got, status, "{name} in {s:?}: {}", f.last_error());
            } else {
                assert_eq!(got, ERROR, "{name} must be refused in {s:?}");
                let msg = f.last_error();
                assert!(
                    !msg.is_empty(),
                    "{name} in {s:?}: refused without a log line"
                );
            }
            // fmi2FreeInstance works from every state (Drop calls it).
        }
    }
}

#[test]
fn refusals_out_of_state_name_the_function_and_the_state() {
    let f = instance_in(Instantiated);
    assert_eq!(f.step(0.0, 0.1), ERROR);
    assert_eq!(
        f.last_error(),
        "fmi2DoStep may not be called in state Instantiated"
    );
    let f = instance_in(Terminated);
    assert_eq!(get_real(&f), OK);
    assert_eq!(f.enter_init(), ERROR);
    assert_eq!(
        f.last_error(),
        "fmi2EnterInitializationMode may not be called in state Terminated"
    );
}
