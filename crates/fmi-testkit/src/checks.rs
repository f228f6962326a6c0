//! Model-independent conformance checks through the C ABI. Each takes a [`Subject`] (the
//! FMU's functions and what a check needs to know of its interface) and panics with a
//! message on the first violation.

use std::ptr::{null, null_mut};

use fmi_sys::fmi2::*;

use crate::oracle::{self, allowed, tolerated, Set, F, INITIALIZED, REACHABLE};
use crate::{bits, Api, Fmu, DISCARD, ERROR, OK};

/// An FMU under test, described by what the generic checks need.
#[derive(Clone, Copy)]
pub struct Subject {
    /// The exported functions.
    pub api: Api,
    /// The GUID the FMU expects.
    pub guid: &'static str,
    /// Every Real input.
    pub inputs: &'static [u32],
    /// Every Real output.
    pub outputs: &'static [u32],
    /// A fixed Real parameter (neither input nor output), for the refusal checks; 1.5
    /// times its start value must be a valid value that changes the run.
    pub parameter: u32,
    /// The (output, input) pairs that ModelStructure declares; every other pair's
    /// partial derivative must be exactly zero.
    pub dependencies: &'static [(u32, u32)],
    /// Communication step of the runs.
    pub h: f64,
    /// Input values (one per input) that make a run non-trivial; set after start.
    pub excitation: &'static [f64],
    /// Input rates (one per input) for the input-derivative checks.
    pub rates: &'static [f64],
}

impl Subject {
    /// A new instance.
    pub fn fmu(&self) -> Fmu {
        Fmu::new(self.api, self.guid)
    }

    /// A started instance with the excitation applied and `k0` steps done.
    pub fn started(&self, k0: usize) -> Fmu {
        let f = self.fmu();
        f.start();
        self.excite(&f);
        f.run(0, self.h, k0, self.outputs);
        f
    }

    /// A started instance like [`Subject::started`] (k0 = 0) with a tolerance of 1e-4 and
    /// the parameter at 1.5 times its start value: a run that differs from the default
    /// one in everything an importer sets before initialization.
    pub fn started_changed(&self) -> Fmu {
        let f = self.fmu();
        assert_eq!(f.setup(Some(1e-4)), OK);
        assert_eq!(f.enter_init(), OK, "{}", f.last_message());
        let p = f.get1(self.parameter);
        assert_eq!(
            f.set(&[self.parameter], &[1.5 * p]),
            OK,
            "{}",
            f.last_message()
        );
        assert_eq!(f.exit_init(), OK, "{}", f.last_message());
        self.excite(&f);
        f
    }

    fn excite(&self, f: &Fmu) {
        assert_eq!(
            f.set(self.inputs, self.excitation),
            OK,
            "{}",
            f.last_message()
        );
    }

    fn run(&self, f: &Fmu, k0: usize, n: usize) -> Vec<Vec<f64>> {
        f.run(k0, self.h, n, self.outputs)
    }
}

/// A foreign GUID is refused at instantiation; the right one is accepted.
pub fn instantiation(s: &Subject) {
    assert!(Fmu::try_new(s.api, "x", "{00000000-0000-0000-0000-000000000000}").is_none());
    assert!(Fmu::try_new(s.api, "a name with spaces/and a path", s.guid).is_some());
}

/// The state machine: calls out of order are refused and leave the instance usable;
/// terminate twice is accepted; reset returns to Instantiated.
pub fn state_machine(s: &Subject) {
    let f = s.fmu();
    assert_eq!(f.step(0.0, s.h), ERROR, "fmi2DoStep before initialization");
    assert_eq!(f.exit_init(), ERROR, "exit before enter");
    f.start();
    assert_eq!(f.enter_init(), ERROR, "enter initialization twice");
    assert_eq!(f.step(0.0, s.h), OK, "{}", f.last_message());
    assert_eq!(f.step(s.h, s.h), OK, "{}", f.last_message());
    assert_eq!(f.last_successful_time(), 2.0 * s.h);
    assert_eq!(f.terminate(), OK);
    assert_eq!(f.terminate(), OK, "fmi2Terminate twice");
    assert_eq!(
        f.step(2.0 * s.h, s.h),
        ERROR,
        "fmi2DoStep after fmi2Terminate"
    );
    assert_eq!(f.reset(), OK);
    assert_eq!(
        f.step(0.0, s.h),
        ERROR,
        "fmi2DoStep after fmi2Reset, before initialization"
    );
    f.start();
    assert_eq!(f.step(0.0, s.h), OK, "{}", f.last_message());
}

/// An instance of `s` in `state`, one of the states these FMUs reach through the API.
fn instance_in(s: &Subject, state: oracle::S) -> Fmu {
    use oracle::S::*;
    let f = s.fmu();
    match state {
        Instantiated => {}
        InitializationMode => {
            assert_eq!(f.setup(None), OK);
            assert_eq!(f.enter_init(), OK, "{}", f.last_message());
        }
        StepComplete => f.start(),
        StepFailed => {
            // A tolerance no double can meet: the integrator's step size underflows
            // (excited, so that the motion is not at rest and the error estimate not 0).
            assert_eq!(f.setup(Some(1e-300)), OK);
            assert_eq!(f.enter_init(), OK);
            assert_eq!(f.exit_init(), OK, "{}", f.last_message());
            s.excite(&f);
            assert_eq!(f.step(0.0, 1.0), DISCARD, "{}", f.last_message());
        }
        Terminated => {
            f.start();
            assert_eq!(f.step(0.0, s.h), OK, "{}", f.last_message());
            assert_eq!(f.terminate(), OK);
        }
        _ => unreachable!("{state:?} is not reachable through the API"),
    }
    f
}

/// One row of the state table: the C function a call starts with, the table's function
/// it stands for, the states it is allowed in beyond the table's rule (all, or fewer for
/// a fixed parameter), the status it returns where allowed, and the call.
struct Row<'a> {
    name: &'static str,
    f: F,
    within: Set,
    status: fmi2Status,
    call: Box<dyn Fn(&Fmu) -> fmi2Status + 'a>,
}

/// Every function of fmi2Functions.h that takes an instance, in every state an instance
/// reaches, against the standard's Co-Simulation state table ([`oracle`], the testkit's
/// one copy of it, written from the standard and not from `fmi_layer::state`): allowed
/// calls return their status (fmi2Discard from fmi2GetStatus and the Integer and String
/// status kinds: no step is ever pending), every other call returns fmi2Error and logs
/// why; a refusal for the state names the function and the state. A fixed parameter is
/// settable only before initialization ends; fmi2Terminate in Terminated is the
/// documented no-op. fmi2FreeInstance works from every state (each instance is dropped).
pub fn every_function_in_every_state(s: &Subject) {
    use oracle::S::*;
    let (input, output) = (s.inputs[0], s.outputs[0]);
    let parameter_value = {
        let f = instance_in(s, InitializationMode);
        f.get1(s.parameter)
    };
    let time = |f: &Fmu| {
        let mut t = 0.0;
        let kind = fmi2StatusKind_fmi2LastSuccessfulTime;
        unsafe { (f.api.get_real_status.unwrap())(f.c, kind, &mut t) };
        t
    };
    let every = Set(u16::MAX);
    let before_initialized = every.minus(INITIALIZED);
    macro_rules! row {
        ($name:literal, $f:expr, $status:expr, $call:expr) => {
            row!($name, $f, every, $status, $call)
        };
        ($name:literal, $f:expr, $within:expr, $status:expr, $call:expr) => {
            Row {
                name: $name,
                f: $f,
                within: $within,
                status: $status,
                call: Box::new($call),
            }
        };
    }
    macro_rules! api {
        ($f:ident . $name:ident) => {
            $f.api.$name.unwrap()
        };
    }
    let mut rows: Vec<Row> = vec![
        row!("fmi2SetDebugLogging", F::SetDebugLogging, OK, |f| unsafe {
            api!(f.set_debug_logging)(f.c, 1, 0, null())
        }),
        row!("fmi2SetupExperiment", F::SetupExperiment, OK, |f| f
            .setup(Some(1e-6))),
        row!(
            "fmi2EnterInitializationMode",
            F::EnterInitializationMode,
            OK,
            |f| f.enter_init()
        ),
        row!(
            "fmi2ExitInitializationMode",
            F::ExitInitializationMode,
            OK,
            |f| f.exit_init()
        ),
        row!("fmi2Terminate", F::Terminate, OK, |f| f.terminate()),
        row!("fmi2Reset", F::Reset, OK, |f| f.reset()),
        row!("fmi2GetReal", F::GetValues, OK, |f| f.try_get(&[output]).0),
        row!("fmi2GetInteger", F::GetValues, OK, |f| unsafe {
            api!(f.get_integer)(f.c, null(), 0, null_mut())
        }),
        row!("fmi2GetBoolean", F::GetValues, OK, |f| unsafe {
            api!(f.get_boolean)(f.c, null(), 0, null_mut())
        }),
        row!("fmi2GetString", F::GetValues, OK, |f| unsafe {
            api!(f.get_string)(f.c, null(), 0, null_mut())
        }),
        row!("fmi2SetReal", F::SetValues, OK, |f| f
            .set(&[input], &s.excitation[..1])),
        row!("fmi2SetReal", F::SetValues, before_initialized, OK, |f| f
            .set(&[s.parameter], &[parameter_value])),
        row!("fmi2SetInteger", F::SetValues, OK, |f| unsafe {
            api!(f.set_integer)(f.c, null(), 0, null())
        }),
        row!("fmi2SetBoolean", F::SetValues, OK, |f| unsafe {
            api!(f.set_boolean)(f.c, null(), 0, null())
        }),
        row!("fmi2SetString", F::SetValues, OK, |f| unsafe {
            api!(f.set_string)(f.c, null(), 0, null())
        }),
        // The six FMU-state functions in one round trip; the first refusal ends it.
        row!("fmi2GetFMUstate", F::FmuState, OK, |f| unsafe {
            let mut st: fmi2FMUstate = null_mut();
            let status = api!(f.get_fmu_state)(f.c, &mut st);
            if status != OK {
                return status;
            }
            let mut n = 0usize;
            let mut all = vec![api!(f.serialized_fmu_state_size)(f.c, st, &mut n)];
            let mut buf = vec![0 as std::ffi::c_char; n];
            all.push(api!(f.serialize_fmu_state)(f.c, st, buf.as_mut_ptr(), n));
            let mut back: fmi2FMUstate = null_mut();
            all.push(api!(f.deserialize_fmu_state)(
                f.c,
                buf.as_ptr(),
                n,
                &mut back,
            ));
            all.push(api!(f.set_fmu_state)(f.c, back));
            all.push(api!(f.free_fmu_state)(f.c, &mut back));
            all.push(api!(f.free_fmu_state)(f.c, &mut st));
            all.into_iter().max().unwrap()
        }),
        row!(
            "fmi2GetDirectionalDerivative",
            F::GetDirectionalDerivative,
            OK,
            |f| f.try_directional_derivative(&[output], &[input], &[1.0]).0
        ),
        row!(
            "fmi2SetRealInputDerivatives",
            F::SetRealInputDerivatives,
            OK,
            |f| f.set_input_derivatives(&[input], &[1], &[0.0])
        ),
        row!(
            "fmi2GetRealOutputDerivatives",
            F::GetRealOutputDerivatives,
            OK,
            |f| f.try_output_derivatives(&[output], &[1]).0
        ),
        row!("fmi2DoStep", F::DoStep, OK, |f| f.step(time(f), s.h)),
        row!("fmi2CancelStep", F::CancelStep, OK, |f| unsafe {
            api!(f.cancel_step)(f.c)
        }),
        row!("fmi2GetStatus", F::GetStatus, DISCARD, |f| unsafe {
            let mut v = OK;
            api!(f.get_status)(f.c, fmi2StatusKind_fmi2DoStepStatus, &mut v)
        }),
        row!("fmi2GetRealStatus", F::GetStatus, OK, |f| unsafe {
            let mut t = 0.0;
            api!(f.get_real_status)(f.c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut t)
        }),
        row!("fmi2GetIntegerStatus", F::GetStatus, DISCARD, |f| unsafe {
            let mut i = 0;
            api!(f.get_integer_status)(f.c, fmi2StatusKind_fmi2DoStepStatus, &mut i)
        }),
        row!("fmi2GetBooleanStatus", F::GetStatus, OK, |f| unsafe {
            let mut b = 0;
            api!(f.get_boolean_status)(f.c, fmi2StatusKind_fmi2Terminated, &mut b)
        }),
        row!("fmi2GetStringStatus", F::GetStatus, DISCARD, |f| unsafe {
            let mut p: fmi2String = null();
            api!(f.get_string_status)(f.c, fmi2StatusKind_fmi2PendingStatus, &mut p)
        }),
    ];
    // A Co-Simulation FMU has no Model Exchange states: refused everywhere.
    rows.extend([
        row!("fmi2EnterEventMode", F::ModelExchange, OK, |f| unsafe {
            api!(f.enter_event_mode)(f.c)
        }),
        row!("fmi2NewDiscreteStates", F::ModelExchange, OK, |f| unsafe {
            let mut info = fmi2EventInfo::default();
            api!(f.new_discrete_states)(f.c, &mut info)
        }),
        row!(
            "fmi2EnterContinuousTimeMode",
            F::ModelExchange,
            OK,
            |f| unsafe { api!(f.enter_continuous_time_mode)(f.c) }
        ),
        row!(
            "fmi2CompletedIntegratorStep",
            F::ModelExchange,
            OK,
            |f| unsafe {
                let (mut a, mut b) = (0, 0);
                api!(f.completed_integrator_step)(f.c, 0, &mut a, &mut b)
            }
        ),
        row!("fmi2SetTime", F::ModelExchange, OK, |f| unsafe {
            api!(f.set_time)(f.c, 0.0)
        }),
        row!(
            "fmi2SetContinuousStates",
            F::ModelExchange,
            OK,
            |f| unsafe {
                let x = [0.0; 4];
                api!(f.set_continuous_states)(f.c, x.as_ptr(), 4)
            }
        ),
        row!("fmi2GetDerivatives", F::ModelExchange, OK, |f| unsafe {
            let mut x = [0.0; 4];
            api!(f.get_derivatives)(f.c, x.as_mut_ptr(), 4)
        }),
        row!("fmi2GetEventIndicators", F::ModelExchange, OK, |f| unsafe {
            let mut x = [0.0; 4];
            api!(f.get_event_indicators)(f.c, x.as_mut_ptr(), 0)
        }),
        row!(
            "fmi2GetContinuousStates",
            F::ModelExchange,
            OK,
            |f| unsafe {
                let mut x = [0.0; 4];
                api!(f.get_continuous_states)(f.c, x.as_mut_ptr(), 4)
            }
        ),
        row!(
            "fmi2GetNominalsOfContinuousStates",
            F::ModelExchange,
            OK,
            |f| unsafe {
                let mut x = [0.0; 4];
                api!(f.get_nominals_of_continuous_states)(f.c, x.as_mut_ptr(), 4)
            }
        ),
    ]);
    for row in &rows {
        let allowed_in = allowed(row.f).and(row.within).or(tolerated(row.f));
        for state in oracle::ALL {
            if !REACHABLE.has(state) {
                continue;
            }
            let f = instance_in(s, state);
            f.clear_logs();
            let got = (row.call)(&f);
            let what = format!("{} in {state:?}", row.name);
            if allowed_in.has(state) {
                assert_eq!(got, row.status, "{what}: {}", f.last_message());
                continue;
            }
            assert_eq!(got, ERROR, "{what} must be refused");
            let msg = f.last_message();
            if allowed(row.f).has(state) || row.f == F::ModelExchange {
                // Refused for another reason than the state (a fixed parameter after
                // initialization, a Model Exchange function): a log line says which.
                assert!(!msg.is_empty(), "{what}: refused without a log line");
            } else {
                assert_eq!(
                    msg,
                    format!("{} may not be called in state {state:?}", row.name),
                    "{what}"
                );
            }
        }
    }
}

/// Every communication step size > 0 works before and after any other, also after
/// fmi2Reset (the FMUs declare canHandleVariableCommunicationStepSize): a first step of
/// 1e-20 s used to leave the integrator a step size that the next 5 ms step refused.
pub fn every_step_size_works(s: &Subject) {
    for tiny in [1e-300, 1e-20, 1e-17, 3e-16, 1e-9] {
        for after_reset in [false, true] {
            let f = s.started(0);
            if after_reset {
                assert_eq!(f.reset(), OK);
                f.start();
                s.excite(&f);
            }
            let mut t = 0.0;
            for h in [tiny, s.h, tiny, tiny, s.h, 3.0 * s.h] {
                assert_eq!(
                    f.step(t, h),
                    OK,
                    "step of {h:e} s at t = {t:e} after a first step of {tiny:e} s (reset: {after_reset}): {}",
                    f.last_message()
                );
                t += h;
                assert!(f.get(s.outputs).iter().all(|x| x.is_finite()));
            }
        }
    }
}

/// Whatever fmi2SerializeFMUstate writes deserializes, in every phase of a run, and
/// restores it: the layout describes itself.
pub fn states_of_every_phase_deserialize(s: &Subject) {
    let f = s.fmu();
    let round_trip = |phase: &str| {
        let st = f.get_state();
        let bytes = f.serialize(st);
        let back = f
            .deserialize(&bytes)
            .unwrap_or_else(|_| panic!("{phase}: {}", f.last_message()));
        assert_eq!(f.set_state(back), OK, "{phase}: {}", f.last_message());
        assert_eq!(f.serialize(back), bytes, "{phase}: not the same state");
        f.free_state(back);
        f.free_state(st);
    };
    round_trip("Instantiated");
    assert_eq!(f.setup(None), OK);
    assert_eq!(f.enter_init(), OK);
    round_trip("InitializationMode");
    f.get(s.outputs);
    round_trip("InitializationMode, outputs read");
    assert_eq!(f.exit_init(), OK, "{}", f.last_message());
    round_trip("StepComplete at the start");
    s.excite(&f);
    round_trip("StepComplete, input set");
    s.run(&f, 0, 10);
    round_trip("StepComplete after steps");
    assert_eq!(f.terminate(), OK);
    round_trip("Terminated");
}

/// A serialized state forged with a valid checksum is refused when no call sequence
/// could have produced it: an instance state these FMUs never hand a state out in
/// (StepInProgress, StepCanceled, Error, Fatal, no state at all), or a last successful
/// time other than the time.
pub fn forged_states_are_refused(s: &Subject) {
    use fmi_layer::snapshot;
    let f = s.started(10);
    let st = f.get_state();
    let bytes = f.serialize(st);
    let payload = snapshot::payload(&bytes, s.guid).expect("an intact state");
    let forge = |edit: &dyn Fn(&mut Vec<u8>)| {
        let mut p = payload.to_vec();
        edit(&mut p);
        snapshot::wrap(&p, s.guid)
    };
    assert!(f.deserialize(&forge(&|_| ())).is_ok(), "the unforged state");
    let foreign = snapshot::wrap(payload, "{00000000-0000-0000-0000-000000000000}");
    assert_eq!(f.deserialize(&foreign), Err(ERROR), "another FMU's state");
    let m = f.last_message();
    assert!(
        m.starts_with("fmi2DeSerializeFMUstate") && m.contains("another FMU"),
        "{m}"
    );
    // Payload: instance state code (u64), time, last successful time, ...
    for code in [0u64, 8, 32, 128, 256, 3] {
        let bad = forge(&|p| p[..8].copy_from_slice(&code.to_le_bytes()));
        assert_eq!(
            f.deserialize(&bad),
            Err(ERROR),
            "instance state code {code}"
        );
        assert!(
            f.last_message().contains("state code"),
            "{}",
            f.last_message()
        );
    }
    let bad = forge(&|p| p[16..24].copy_from_slice(&1e9f64.to_le_bytes()));
    assert_eq!(
        f.deserialize(&bad),
        Err(ERROR),
        "lastSuccessfulTime != time"
    );
    f.free_state(st);
}

/// Every refused call returns fmi2Error, logs why, and changes nothing: a run with the
/// refused calls interleaved equals a run without them bit for bit.
pub fn refused_calls_change_nothing(s: &Subject) {
    let n = 50;
    let a = s.started(0);
    let clean = s.run(&a, 0, n);

    let f = s.started(0);
    let (i0, o0) = (s.inputs[0], s.outputs[0]);
    let mut refusals = 0;
    let mut refused = |what: &str, status| {
        assert_eq!(status, ERROR, "{what} was not refused");
        assert!(
            !f.last_message().is_empty(),
            "{what}: refused without a log message"
        );
        refusals += 1;
    };
    let out = (0..n)
        .map(|k| {
            let t = k as f64 * s.h;
            refused("a NaN input", f.set(&[i0, i0], &[1.0, f64::NAN]));
            refused("an infinite input", f.set(&[i0], &[f64::INFINITY]));
            refused(
                "an unknown value reference",
                f.set(&[i0, 999_999], &[1.0, 1.0]),
            );
            refused("setting an output", f.set(&[i0, o0], &[1.0, 1.0]));
            refused(
                "a fixed parameter after initialization",
                f.set(&[s.parameter], &[1.0]),
            );
            refused(
                "input derivative of order 2 after a valid one",
                f.set_input_derivatives(&[i0, i0], &[1, 2], &[1.0, 1.0]),
            );
            refused(
                "input derivative of order 0",
                f.set_input_derivatives(&[i0], &[0], &[1.0]),
            );
            refused(
                "input derivative of an output",
                f.set_input_derivatives(&[i0, o0], &[1, 1], &[1.0, 1.0]),
            );
            refused(
                "a NaN input derivative",
                f.set_input_derivatives(&[i0], &[1], &[f64::NAN]),
            );
            refused(
                "output derivative of order 2",
                f.try_output_derivatives(&[o0], &[2]).0,
            );
            refused(
                "output derivative of an input",
                f.try_output_derivatives(&[i0], &[1]).0,
            );
            refused(
                "directional derivative by an output",
                f.try_directional_derivative(&[o0], &[o0], &[1.0]).0,
            );
            refused("a step from the wrong time", f.step(t + 10.0 * s.h, s.h));
            refused("a zero step", f.step(t, 0.0));
            refused("a negative step", f.step(t, -s.h));
            assert_eq!(f.step(t, s.h), OK, "{}", f.last_message());
            f.get(s.outputs)
        })
        .collect::<Vec<_>>();
    assert!(refusals > 0);
    assert_eq!(bits(&clean), bits(&out), "a refused call changed the run");
}

/// An FMU state restores the run bit for bit, in the same instance and, serialized, in
/// another; input rates set before the state was taken are part of it; damaged bytes
/// are refused and change nothing.
pub fn fmu_state_round_trip(s: &Subject) {
    let (k0, n) = (40, 60);
    let f = s.started(k0);
    assert_eq!(
        f.set_input_derivatives(s.inputs, &vec![1; s.inputs.len()], s.rates),
        OK
    );
    let state = f.get_state();
    let a = s.run(&f, k0, n);
    assert_eq!(f.set_state(state), OK);
    let b = s.run(&f, k0, n);
    assert_eq!(
        bits(&a),
        bits(&b),
        "fmi2SetFMUstate did not restore the run"
    );

    let bytes = f.serialize(state);
    let g = s.fmu();
    let restored = g.deserialize(&bytes).expect("fmi2DeSerializeFMUstate");
    assert_eq!(g.set_state(restored), OK);
    let c = s.run(&g, k0, n);
    assert_eq!(
        bits(&a),
        bits(&c),
        "the serialized state did not restore the run"
    );

    // fmi2GetFMUstate on an existing state overwrites it in place.
    let mut p = state.0;
    assert_eq!(unsafe { (f.api.get_fmu_state.unwrap())(f.c, &mut p) }, OK);
    assert_eq!(
        p, state.0,
        "fmi2GetFMUstate did not reuse the existing state"
    );
    let now = f.get_state();
    assert_eq!(f.serialize(state), f.serialize(now), "not overwritten");
    f.free_state(now);

    // Damaged bytes: none, truncated, one bit flipped anywhere, trailing garbage.
    assert!(g.deserialize(&[]).is_err(), "no bytes");
    assert!(
        g.deserialize(&bytes[..bytes.len() - 1]).is_err(),
        "truncated"
    );
    for i in (0..bytes.len()).step_by(7) {
        let mut bad = bytes.clone();
        bad[i] ^= 0x10;
        assert!(
            g.deserialize(&bad).is_err(),
            "bit flipped at byte {i} accepted"
        );
    }
    let mut long = bytes.clone();
    long.push(0);
    assert!(g.deserialize(&long).is_err(), "trailing byte accepted");
    // g is untouched by the refusals: it stands where its run ended.
    assert_eq!(g.get(s.outputs), c.last().unwrap().clone());
    f.free_state(state);
    g.free_state(restored);
}

/// fmi2Reset gives start values back: a run after it equals one on a fresh instance,
/// also when the tolerance, the parameter, the inputs and their rates were changed.
pub fn reset_reproduces_a_fresh_run(s: &Subject) {
    let n = 80;
    let fresh = s.started(0);
    let want = s.run(&fresh, 0, n);
    let f = s.started_changed();
    s.run(&f, 0, n / 2);
    assert_eq!(
        f.set_input_derivatives(s.inputs, &vec![1; s.inputs.len()], s.rates),
        OK
    );
    assert_eq!(f.reset(), OK);
    f.start();
    s.excite(&f);
    assert_eq!(
        bits(&want),
        bits(&s.run(&f, 0, n)),
        "fmi2Reset left something behind"
    );
}

/// Instances are independent: two interleaved on one thread, one with the parameter
/// changed, give what each gives alone; runs on several threads at once (instantiated
/// on this thread and stepped on others, as libcosim does) equal one alone.
pub fn instances_are_independent_across_threads(s: &Subject) {
    let n = 100;
    let alone = s.run(&s.started(0), 0, n);
    let alone_changed = s.run(&s.started_changed(), 0, n);
    assert_ne!(
        bits(&alone),
        bits(&alone_changed),
        "the parameter changes nothing"
    );
    let (a, b) = (s.started(0), s.started_changed());
    let (mut ra, mut rb) = (vec![], vec![]);
    for k in 0..n {
        ra.extend(s.run(&a, k, 1));
        rb.extend(s.run(&b, k, 1));
    }
    assert_eq!(bits(&ra), bits(&alone), "interleaved with another instance");
    assert_eq!(
        bits(&rb),
        bits(&alone_changed),
        "interleaved with another instance"
    );

    let fmus: Vec<Fmu> = (0..4).map(|_| s.fmu()).collect();
    let runs: Vec<_> = fmus
        .into_iter()
        .map(|f| {
            let s = *s;
            std::thread::spawn(move || {
                f.start();
                s.excite(&f);
                bits(&f.run(0, s.h, n, s.outputs))
            })
        })
        .collect();
    for r in runs {
        assert_eq!(r.join().unwrap(), bits(&alone));
    }
}

/// fmi2SetRealInputDerivatives of order 2 (the FMUs declare maxInputDerivativeOrder = 1)
/// is refused with a message that names the order asked, the order supported and the
/// input, `input_name` (the name of the subject's first input).
pub fn input_derivatives_of_order_two_are_refused_clearly(s: &Subject, input_name: &str) {
    let f = s.started(1);
    assert_eq!(f.set_input_derivatives(&s.inputs[..1], &[2], &[1.0]), ERROR);
    let m = f.last_message();
    assert!(
        m.contains("order 2") && m.contains("order 1") && m.contains(input_name),
        "{m}"
    );
}

/// With debug logging on, every step logs a line of solver statistics (category
/// logSolver); with it off (as instantiated with loggingOn = false), none.
pub fn solver_statistics_are_logged_on_request(s: &Subject) {
    let solver_lines = |f: &Fmu| {
        let lines = f.logs();
        lines
            .into_iter()
            .filter(|l| l.category == "logSolver")
            .count()
    };
    let f = s.started(0);
    f.run(0, s.h, 2, s.outputs);
    assert_eq!(solver_lines(&f), 0, "logSolver lines without debug logging");
    assert_eq!(f.debug_logging(true), OK);
    f.run(2, s.h, 3, s.outputs);
    assert_eq!(
        solver_lines(&f),
        3,
        "one logSolver line a step: {:?}",
        f.logs()
    );
    assert!(f
        .logs()
        .iter()
        .all(|l| l.category != "logSolver" || !l.message.is_empty()));
}

/// A run's outputs do not depend on the layer's path through fmi2DoStep: with debug
/// logging on (every step then takes the full path and logs its statistics) they are,
/// bit for bit, those of the same run with it off (the common step's few comparisons,
/// and a point the model's kept step answers without computing).
pub fn outputs_do_not_depend_on_debug_logging(s: &Subject) {
    let n = 60;
    let quiet = s.started(0);
    let a = quiet.run(0, s.h, n, s.outputs);
    let logged = s.started(0);
    assert_eq!(logged.debug_logging(true), OK);
    let b = logged.run(0, s.h, n, s.outputs);
    assert_eq!(bits(&a), bits(&b));
}

/// Richardson-extrapolated forward difference of the outputs over a short step from the
/// current state (restored afterwards), with the input rates `rates` in effect.
fn output_rates_by_steps(s: &Subject, f: &Fmu, t: f64, rates: &[f64], dt: f64) -> Vec<f64> {
    let state = f.get_state();
    let y0 = f.get(s.outputs);
    let after = |d: f64| {
        assert_eq!(f.set_state(state), OK);
        assert_eq!(
            f.set_input_derivatives(s.inputs, &vec![1; s.inputs.len()], rates),
            OK
        );
        assert_eq!(f.step(t, d), OK, "{}", f.last_message());
        f.get(s.outputs)
    };
    let (y1, y2) = (after(dt), after(dt / 2.0));
    assert_eq!(f.set_state(state), OK);
    f.free_state(state);
    (0..y0.len())
        .map(|j| 2.0 * (y2[j] - y0[j]) / (dt / 2.0) - (y1[j] - y0[j]) / dt)
        .collect()
}

/// fmi2GetRealOutputDerivatives against differences of the outputs over short steps,
/// with the inputs held and with the subject's input rates; within `rel` of the
/// derivative's magnitude plus `abs`.
pub fn output_derivatives_match_finite_differences(
    s: &Subject,
    k0: usize,
    dt: f64,
    rel: f64,
    abs: f64,
) {
    let f = s.fmu();
    assert_eq!(f.setup(Some(1e-12)), OK);
    assert_eq!(f.enter_init(), OK);
    assert_eq!(f.exit_init(), OK);
    s.excite(&f);
    f.run(0, s.h, k0, s.outputs);
    let t = k0 as f64 * s.h;
    let zeros = vec![0.0; s.inputs.len()];
    for rates in [&zeros[..], s.rates] {
        assert_eq!(
            f.set_input_derivatives(s.inputs, &vec![1; s.inputs.len()], rates),
            OK
        );
        let analytic = f.output_derivatives(s.outputs);
        let numeric = output_rates_by_steps(s, &f, t, rates, dt);
        for (j, (&a, &n)) in analytic.iter().zip(&numeric).enumerate() {
            assert!(
                (a - n).abs() <= rel * a.abs() + abs,
                "output {} at t = {t}, input rates {rates:?}: analytic {a}, finite difference {n}",
                s.outputs[j]
            );
        }
    }
}

/// fmi2GetDirectionalDerivative against central differences of the outputs in each
/// input (set, read, set back), after `k0` steps; undeclared pairs exactly zero; a
/// combined seed gives the sum of the columns.
pub fn directional_derivatives_match_finite_differences(s: &Subject, k0: usize, du: f64, rel: f64) {
    let f = s.started(k0);
    let u = f.get(s.inputs);
    let mut columns = Vec::new();
    for (k, &input) in s.inputs.iter().enumerate() {
        let (st, col) = f.try_directional_derivative(s.outputs, &[input], &[1.0]);
        assert_eq!(st, OK, "{}", f.last_message());
        let outputs_at = |v: f64| {
            assert_eq!(f.set(&[input], &[v]), OK);
            f.get(s.outputs)
        };
        let (lo, hi) = (outputs_at(u[k] - du), outputs_at(u[k] + du));
        assert_eq!(f.set(&[input], &[u[k]]), OK);
        for (j, &output) in s.outputs.iter().enumerate() {
            let fd = (hi[j] - lo[j]) / (2.0 * du);
            let declared = s.dependencies.contains(&(output, input));
            if declared {
                assert!(
                    (col[j] - fd).abs() <= rel * fd.abs().max(1e-12),
                    "d{output}/d{input}: analytic {}, finite difference {fd}",
                    col[j]
                );
            } else {
                assert_eq!(
                    col[j], 0.0,
                    "d{output}/d{input} is not declared but nonzero"
                );
                assert!(
                    fd.abs() < 1e-9,
                    "d{output}/d{input} is not declared but the output moves ({fd})"
                );
            }
        }
        columns.push(col);
    }
    let seed: Vec<f64> = (0..s.inputs.len()).map(|k| 1.0 + k as f64).collect();
    let (st, combined) = f.try_directional_derivative(s.outputs, s.inputs, &seed);
    assert_eq!(st, OK);
    for j in 0..s.outputs.len() {
        let sum: f64 = columns.iter().zip(&seed).map(|(c, w)| c[j] * w).sum();
        assert!((combined[j] - sum).abs() <= 1e-12 * sum.abs().max(1.0));
    }
}

/// ModelStructure/Outputs against behaviour: at a communication point, setting a real
/// input to another value changes, before the next step, exactly the outputs declared to
/// depend on it directly (each of them, and no other, by at least one bit), and setting
/// it back restores every output bit for bit. Checked before the first step, after steps
/// with the inputs held, and after a step with the subject's input rates in force.
/// `s.dependencies` should be the generated `DEPENDENCIES`, so that this checks the
/// description itself.
pub fn declared_dependencies_hold(s: &Subject) {
    let f = s.fmu();
    f.start();
    declared_dependencies_hold_in(s, &f, "");
}

/// [`declared_dependencies_hold`] on an instance the caller has configured and started
/// (standing at t = 0); `what` names the configuration in the messages.
pub fn declared_dependencies_hold_in(s: &Subject, f: &Fmu, what: &str) {
    let check = |when: &str| {
        let y0 = f.get(s.outputs);
        let u = f.get(s.inputs);
        for (k, &input) in s.inputs.iter().enumerate() {
            let other = if u[k] != 0.0 {
                1.5 * u[k]
            } else {
                s.excitation[k]
            };
            assert_ne!(other, u[k], "no other value for input {input}");
            assert_eq!(f.set(&[input], &[other]), OK, "{}", f.last_message());
            let y1 = f.get(s.outputs);
            for (j, &output) in s.outputs.iter().enumerate() {
                let declared = s.dependencies.contains(&(output, input));
                let moved = y1[j].to_bits() != y0[j].to_bits();
                assert_eq!(
                    moved,
                    declared,
                    "{what}{when}: output {output} {} when input {input} is set from {} to {other} \
                     ({} -> {}), but ModelStructure declares it {}",
                    if moved { "changes" } else { "stays" },
                    u[k],
                    y0[j],
                    y1[j],
                    if declared { "dependent" } else { "independent" },
                );
            }
            assert_eq!(f.set(&[input], &[u[k]]), OK, "{}", f.last_message());
            assert_eq!(
                bits(&[f.get(s.outputs)]),
                bits(std::slice::from_ref(&y0)),
                "{what}{when}: input {input} set back, the outputs are not restored"
            );
        }
    };
    check("before the first step");
    s.excite(f);
    s.run(f, 0, 3);
    check("after 3 steps with the inputs held");
    let orders = vec![1; s.inputs.len()];
    assert_eq!(f.set_input_derivatives(s.inputs, &orders, s.rates), OK);
    s.run(f, 3, 1);
    check("after a step with the input rates set");
}

/// fmi2DoStep (with inputs and their rates set and outputs read every step, as a master
/// does) allocates nothing. `allocations` is the test binary's global allocation
/// counter ([`Counting`], installed by [`crate::counting_allocator!`]); it counts only
/// the watched thread, so the binary may run other tests beside this one.
pub fn do_step_allocates_nothing(s: &Subject) {
    let f = s.fmu();
    f.start();
    do_step_allocates_nothing_in(s, &f);
}

/// [`do_step_allocates_nothing`] on an instance the caller has configured and started
/// (standing at t = 0): for a model whose parameters choose among code paths, such as
/// WheelsetBogie's solvers.
pub fn do_step_allocates_nothing_in(s: &Subject, f: &Fmu) {
    s.excite(f);
    // The first step picks the integrator's initial step size; count after it.
    s.run(f, 0, 1);
    let orders = vec![1; s.inputs.len()];
    let mut values = s.excitation.to_vec();
    let mut out = vec![0.0; s.outputs.len()];
    let ((), n) = watched(|| {
        for k in 1..3000 {
            values[0] = s.excitation[0] * (1.0 + 1e-3 * (k % 7) as f64);
            unsafe {
                let c = f.c;
                let a = f.api;
                (a.set_real.unwrap())(c, s.inputs.as_ptr(), s.inputs.len(), values.as_ptr());
                (a.set_real_input_derivatives.unwrap())(
                    c,
                    s.inputs.as_ptr(),
                    s.inputs.len(),
                    orders.as_ptr(),
                    s.rates.as_ptr(),
                );
                assert_eq!((a.do_step.unwrap())(c, k as f64 * s.h, s.h, 1), OK);
                (a.get_real.unwrap())(c, s.outputs.as_ptr(), s.outputs.len(), out.as_mut_ptr());
            }
        }
    });
    assert_eq!(n, 0, "{n} heap allocations in 3000 communication steps");
    let (v, n) = watched(|| vec![1u8; 16]);
    assert!(n > 0, "the counter counts: {v:?}");
}

/// A global allocator that counts the allocations each thread makes while it is
/// [`watched`]: `fmi_testkit::counting_allocator!()` in a test binary. The count is the
/// thread's own, so tests that run beside one another (the harness runs them on several
/// threads, watched or not) cannot disturb each other's counts.
pub struct Counting;

thread_local! {
    /// This thread's allocations while watched; `None` while not.
    static WATCHED: std::cell::Cell<Option<usize>> = const { std::cell::Cell::new(None) };
}

/// Runs `f` and returns its result with the allocations the calling thread made in it
/// (counted by [`Counting`], which the test binary must have installed).
pub fn watched<R>(f: impl FnOnce() -> R) -> (R, usize) {
    WATCHED.with(|w| w.set(Some(0)));
    let r = f();
    let n = WATCHED.with(|w| w.replace(None)).unwrap_or(0);
    (r, n)
}

fn count() {
    // try_with: no panic if an allocation happens while the thread's locals are torn down.
    let _ = WATCHED.try_with(|w| {
        if let Some(n) = w.get() {
            w.set(Some(n + 1));
        }
    });
}

unsafe impl std::alloc::GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: std::alloc::Layout) -> *mut u8 {
        count();
        unsafe { std::alloc::System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: std::alloc::Layout) {
        unsafe { std::alloc::System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: std::alloc::Layout, n: usize) -> *mut u8 {
        count();
        unsafe { std::alloc::System.realloc(p, l, n) }
    }
}
