//! A small FMI 2.0 Co-Simulation importer for the repository's tests, and the conformance
//! checks every FMU of the repository must pass, written once for all of them.
//!
//! The importer calls a model crate's exported `fmi2*` functions through their C
//! signatures, as a real importer does after `dlopen`, but in-process: [`api!`] collects
//! the functions of a crate (an `rlib` beside its `cdylib`) into an [`Api`] table of
//! function pointers typed by the standard's header (`fmi-sys`), so a wrong signature
//! does not compile. Why a table and not `dlopen`: no extra dependency, no build-order
//! coupling between a test and the release library, and a panic or allocation in the FMU
//! is seen by the test harness and its global allocator.
//!
//! [`checks`] holds the model-independent conformance checks (state machine, refused
//! calls that change nothing, FMU state and its serialization bit for bit, reset, the
//! derivative functions against finite differences). A model's test file calls them with
//! its value references and adds the tests of its own physics.

#![warn(missing_docs)]

pub mod checks;
pub mod fuzz;
pub mod me;
pub mod oracle;

use std::ffi::{c_char, c_void, CStr, CString};
use std::sync::Mutex;

pub use fmi_sys::fmi2;
use fmi_sys::fmi2::*;

/// The exported functions of one FMU, as pointers of the header's function types.
#[derive(Clone, Copy)]
#[allow(missing_docs)]
pub struct Api {
    pub instantiate: fmi2InstantiateTYPE,
    pub free_instance: fmi2FreeInstanceTYPE,
    pub set_debug_logging: fmi2SetDebugLoggingTYPE,
    pub setup_experiment: fmi2SetupExperimentTYPE,
    pub enter_initialization_mode: fmi2EnterInitializationModeTYPE,
    pub exit_initialization_mode: fmi2ExitInitializationModeTYPE,
    pub terminate: fmi2TerminateTYPE,
    pub reset: fmi2ResetTYPE,
    pub get_real: fmi2GetRealTYPE,
    pub set_real: fmi2SetRealTYPE,
    pub get_integer: fmi2GetIntegerTYPE,
    pub set_integer: fmi2SetIntegerTYPE,
    pub get_fmu_state: fmi2GetFMUstateTYPE,
    pub set_fmu_state: fmi2SetFMUstateTYPE,
    pub free_fmu_state: fmi2FreeFMUstateTYPE,
    pub serialized_fmu_state_size: fmi2SerializedFMUstateSizeTYPE,
    pub serialize_fmu_state: fmi2SerializeFMUstateTYPE,
    pub deserialize_fmu_state: fmi2DeSerializeFMUstateTYPE,
    pub get_directional_derivative: fmi2GetDirectionalDerivativeTYPE,
    pub set_real_input_derivatives: fmi2SetRealInputDerivativesTYPE,
    pub get_real_output_derivatives: fmi2GetRealOutputDerivativesTYPE,
    pub do_step: fmi2DoStepTYPE,
    pub get_real_status: fmi2GetRealStatusTYPE,
    pub get_boolean_status: fmi2GetBooleanStatusTYPE,
    // The rest of fmi2Functions.h, for the fuzz harness that calls every function
    // (the Model Exchange ones included: a Co-Simulation FMU must refuse them).
    pub get_types_platform: fmi2GetTypesPlatformTYPE,
    pub get_version: fmi2GetVersionTYPE,
    pub get_boolean: fmi2GetBooleanTYPE,
    pub set_boolean: fmi2SetBooleanTYPE,
    pub get_string: fmi2GetStringTYPE,
    pub set_string: fmi2SetStringTYPE,
    pub cancel_step: fmi2CancelStepTYPE,
    pub get_status: fmi2GetStatusTYPE,
    pub get_integer_status: fmi2GetIntegerStatusTYPE,
    pub get_string_status: fmi2GetStringStatusTYPE,
    pub enter_event_mode: fmi2EnterEventModeTYPE,
    pub new_discrete_states: fmi2NewDiscreteStatesTYPE,
    pub enter_continuous_time_mode: fmi2EnterContinuousTimeModeTYPE,
    pub completed_integrator_step: fmi2CompletedIntegratorStepTYPE,
    pub set_time: fmi2SetTimeTYPE,
    pub set_continuous_states: fmi2SetContinuousStatesTYPE,
    pub get_derivatives: fmi2GetDerivativesTYPE,
    pub get_event_indicators: fmi2GetEventIndicatorsTYPE,
    pub get_continuous_states: fmi2GetContinuousStatesTYPE,
    pub get_nominals_of_continuous_states: fmi2GetNominalsOfContinuousStatesTYPE,
}

/// The model-independent conformance checks of [`checks`] as `#[test]` functions, for a
/// [`checks::Subject`] constant: `fmi_testkit::conformance_tests!(S);` in a model's test
/// file. The derivative checks take model-specific tolerances and stay explicit.
#[macro_export]
macro_rules! conformance_tests {
    ($subject:path) => {
        #[test]
        fn instantiation() {
            $crate::checks::instantiation(&$subject);
        }
        #[test]
        fn state_machine() {
            $crate::checks::state_machine(&$subject);
        }
        #[test]
        fn every_function_in_every_state() {
            $crate::checks::every_function_in_every_state(&$subject);
        }
        #[test]
        fn refused_calls_change_nothing() {
            $crate::checks::refused_calls_change_nothing(&$subject);
        }
        #[test]
        fn fmu_state_round_trip_bit_for_bit() {
            $crate::checks::fmu_state_round_trip(&$subject);
        }
        #[test]
        fn reset_reproduces_a_fresh_run() {
            $crate::checks::reset_reproduces_a_fresh_run(&$subject);
        }
        #[test]
        fn every_step_size_works_before_and_after_any_other() {
            $crate::checks::every_step_size_works(&$subject);
        }
        #[test]
        fn a_state_of_every_phase_deserializes() {
            $crate::checks::states_of_every_phase_deserialize(&$subject);
        }
        #[test]
        fn forged_states_are_refused() {
            $crate::checks::forged_states_are_refused(&$subject);
        }
        #[test]
        fn solver_statistics_are_logged_on_request() {
            $crate::checks::solver_statistics_are_logged_on_request(&$subject);
        }
        #[test]
        fn outputs_do_not_depend_on_debug_logging() {
            $crate::checks::outputs_do_not_depend_on_debug_logging(&$subject);
        }
        #[test]
        fn declared_dependencies_hold() {
            $crate::checks::declared_dependencies_hold(&$subject);
        }
        #[test]
        fn instances_are_independent_across_threads() {
            $crate::checks::instances_are_independent_across_threads(&$subject);
        }
    };
}

/// The test binary's global allocator, a [`checks::Counting`] that counts each thread's
/// allocations while it is [`checks::watched`], for the allocation checks:
/// `fmi_testkit::counting_allocator!();` once in a test file.
#[macro_export]
macro_rules! counting_allocator {
    () => {
        #[global_allocator]
        static COUNTING_ALLOCATOR: $crate::checks::Counting = $crate::checks::Counting;
    };
}

/// [`counting_allocator!`] and a `#[test]` that fmi2DoStep allocates nothing, for a
/// [`checks::Subject`] constant: `fmi_testkit::allocation_test!(S);` in a test file.
#[macro_export]
macro_rules! allocation_test {
    ($subject:path) => {
        $crate::counting_allocator!();
        #[test]
        fn do_step_allocates_nothing() {
            $crate::checks::do_step_allocates_nothing(&$subject);
        }
    };
}

/// The [`Api`] of a model crate that called `fmi_layer::export_fmi2!`:
/// `fmi_testkit::api!(traction_drive)`.
#[macro_export]
macro_rules! api {
    ($krate:ident) => {
        $crate::Api {
            instantiate: Some($krate::fmi2Instantiate),
            free_instance: Some($krate::fmi2FreeInstance),
            set_debug_logging: Some($krate::fmi2SetDebugLogging),
            setup_experiment: Some($krate::fmi2SetupExperiment),
            enter_initialization_mode: Some($krate::fmi2EnterInitializationMode),
            exit_initialization_mode: Some($krate::fmi2ExitInitializationMode),
            terminate: Some($krate::fmi2Terminate),
            reset: Some($krate::fmi2Reset),
            get_real: Some($krate::fmi2GetReal),
            set_real: Some($krate::fmi2SetReal),
            get_integer: Some($krate::fmi2GetInteger),
            set_integer: Some($krate::fmi2SetInteger),
            get_fmu_state: Some($krate::fmi2GetFMUstate),
            set_fmu_state: Some($krate::fmi2SetFMUstate),
            free_fmu_state: Some($krate::fmi2FreeFMUstate),
            serialized_fmu_state_size: Some($krate::fmi2SerializedFMUstateSize),
            serialize_fmu_state: Some($krate::fmi2SerializeFMUstate),
            deserialize_fmu_state: Some($krate::fmi2DeSerializeFMUstate),
            get_directional_derivative: Some($krate::fmi2GetDirectionalDerivative),
            set_real_input_derivatives: Some($krate::fmi2SetRealInputDerivatives),
            get_real_output_derivatives: Some($krate::fmi2GetRealOutputDerivatives),
            do_step: Some($krate::fmi2DoStep),
            get_real_status: Some($krate::fmi2GetRealStatus),
            get_boolean_status: Some($krate::fmi2GetBooleanStatus),
            get_types_platform: Some($krate::fmi2GetTypesPlatform),
            get_version: Some($krate::fmi2GetVersion),
            get_boolean: Some($krate::fmi2GetBoolean),
            set_boolean: Some($krate::fmi2SetBoolean),
            get_string: Some($krate::fmi2GetString),
            set_string: Some($krate::fmi2SetString),
            cancel_step: Some($krate::fmi2CancelStep),
            get_status: Some($krate::fmi2GetStatus),
            get_integer_status: Some($krate::fmi2GetIntegerStatus),
            get_string_status: Some($krate::fmi2GetStringStatus),
            enter_event_mode: Some($krate::fmi2EnterEventMode),
            new_discrete_states: Some($krate::fmi2NewDiscreteStates),
            enter_continuous_time_mode: Some($krate::fmi2EnterContinuousTimeMode),
            completed_integrator_step: Some($krate::fmi2CompletedIntegratorStep),
            set_time: Some($krate::fmi2SetTime),
            set_continuous_states: Some($krate::fmi2SetContinuousStates),
            get_derivatives: Some($krate::fmi2GetDerivatives),
            get_event_indicators: Some($krate::fmi2GetEventIndicators),
            get_continuous_states: Some($krate::fmi2GetContinuousStates),
            get_nominals_of_continuous_states: Some($krate::fmi2GetNominalsOfContinuousStates),
        }
    };
}

/// fmi2OK.
pub const OK: fmi2Status = fmi2Status_fmi2OK;
/// fmi2Discard.
pub const DISCARD: fmi2Status = fmi2Status_fmi2Discard;
/// fmi2Error.
pub const ERROR: fmi2Status = fmi2Status_fmi2Error;

/// One log call as the importer saw it.
#[derive(Clone, Debug)]
pub struct LogLine {
    /// Status of the call that logged.
    pub status: fmi2Status,
    /// Log category.
    pub category: String,
    /// The message, formatted.
    pub message: String,
    /// The instance name the FMU passed.
    pub instance: String,
}

/// What the logger collects, reached through componentEnvironment.
#[derive(Default)]
struct Env {
    lines: Mutex<Vec<LogLine>>,
}

/// The logger is variadic in the header; Rust cannot define a variadic function, so this
/// one takes the single argument the FMU passes after `"%s"` (on x86-64 and AArch64 Linux
/// the first variadic pointer argument travels like a fixed one). It asserts what real
/// importers need: componentEnvironment passed back, a category, the `"%s"` format.
unsafe extern "C" fn logger(
    env: fmi2ComponentEnvironment,
    instance: fmi2String,
    status: fmi2Status,
    category: fmi2String,
    message: fmi2String,
    arg: *const c_char,
) {
    assert!(!env.is_null(), "componentEnvironment not passed back");
    assert!(!category.is_null(), "NULL category");
    let text = |p: *const c_char| unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned();
    assert_eq!(text(message), "%s", "the message must go through \"%s\"");
    let env = unsafe { &*(env as *const Env) };
    env.lines.lock().unwrap().push(LogLine {
        status,
        category: text(category),
        message: text(arg),
        instance: text(instance),
    });
}

fn logger_fn() -> fmi2CallbackLogger {
    type Fixed = unsafe extern "C" fn(
        fmi2ComponentEnvironment,
        fmi2String,
        fmi2Status,
        fmi2String,
        fmi2String,
        *const c_char,
    );
    let f: Fixed = logger;
    // SAFETY: see `logger`: the FMUs always call it with exactly one variadic argument.
    Some(unsafe {
        std::mem::transmute::<
            Fixed,
            unsafe extern "C" fn(
                fmi2ComponentEnvironment,
                fmi2String,
                fmi2Status,
                fmi2String,
                fmi2String,
                ...
            ),
        >(f)
    })
}

macro_rules! f {
    ($self:ident . $name:ident) => {
        $self.api.$name.expect(stringify!($name))
    };
}

/// An FMU state handed out by the FMU (opaque to the importer).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FmuState(pub fmi2FMUstate);

/// One FMU instance plus its log. Dropping it frees the instance.
pub struct Fmu {
    /// The component.
    pub c: fmi2Component,
    /// The functions.
    pub api: Api,
    env: Box<Env>,
    _callbacks: Box<fmi2CallbackFunctions>,
}

// The FMUs of this repository have no thread affinity; tests move instances across threads.
unsafe impl Send for Fmu {}

impl Fmu {
    /// Instantiates a Co-Simulation instance with a logger; `None` when refused.
    pub fn try_new(api: Api, name: &str, guid: &str) -> Option<Fmu> {
        Fmu::try_new_with(api, name, guid, true)
    }

    /// Instantiates with or without a logger callback (a NULL logger is allowed by the
    /// standard and must not crash the FMU); `None` when refused.
    pub fn try_new_with(api: Api, name: &str, guid: &str, with_logger: bool) -> Option<Fmu> {
        let env = Box::new(Env::default());
        let callbacks = Box::new(fmi2CallbackFunctions {
            logger: if with_logger { logger_fn() } else { None },
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: &*env as *const Env as *mut c_void,
        });
        let name = CString::new(name).unwrap();
        let guid = CString::new(guid).unwrap();
        let c = unsafe {
            (api.instantiate.expect("instantiate"))(
                name.as_ptr(),
                fmi2Type_fmi2CoSimulation,
                guid.as_ptr(),
                c"file:///tmp/fmi-testkit/resources".as_ptr(),
                &*callbacks,
                0,
                0,
            )
        };
        (!c.is_null()).then(|| Fmu {
            c,
            api,
            env,
            _callbacks: callbacks,
        })
    }

    /// fmi2Instantiate with every argument chosen by the caller (`None` passes NULL;
    /// `callbacks: false` passes a NULL callback struct), for the fuzz harness.
    #[allow(clippy::too_many_arguments)]
    pub fn instantiate_raw(
        api: Api,
        name: Option<&CStr>,
        fmu_type: fmi2Type,
        guid: Option<&CStr>,
        resource_location: Option<&CStr>,
        callbacks: bool,
        with_logger: bool,
        logging_on: bool,
    ) -> Option<Fmu> {
        let env = Box::new(Env::default());
        let cb = Box::new(fmi2CallbackFunctions {
            logger: if with_logger { logger_fn() } else { None },
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: &*env as *const Env as *mut c_void,
        });
        let p = |s: Option<&CStr>| s.map_or(std::ptr::null(), CStr::as_ptr);
        let c = unsafe {
            (api.instantiate.expect("instantiate"))(
                p(name),
                fmu_type,
                p(guid),
                p(resource_location),
                if callbacks { &*cb } else { std::ptr::null() },
                0,
                logging_on as fmi2Boolean,
            )
        };
        (!c.is_null()).then(|| Fmu {
            c,
            api,
            env,
            _callbacks: cb,
        })
    }

    /// Instantiates with any fmuType and loggingOn, frees the instance if there is
    /// one, and returns whether it was created and what was logged (the log of a
    /// refused fmi2Instantiate, or the call trace of an accepted one).
    pub fn instantiate_log(
        api: Api,
        guid: &str,
        fmu_type: i32,
        logging_on: bool,
    ) -> (bool, Vec<LogLine>) {
        let env = Box::new(Env::default());
        let callbacks = fmi2CallbackFunctions {
            logger: logger_fn(),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: &*env as *const Env as *mut c_void,
        };
        let guid = CString::new(guid).unwrap();
        let c = unsafe {
            (api.instantiate.expect("instantiate"))(
                c"logged".as_ptr(),
                fmu_type as fmi2Type,
                guid.as_ptr(),
                c"file:///tmp/fmi-testkit/resources".as_ptr(),
                &callbacks,
                0,
                logging_on as fmi2Boolean,
            )
        };
        if !c.is_null() {
            unsafe { (api.free_instance.expect("free_instance"))(c) };
        }
        let lines = env.lines.lock().unwrap().clone();
        (!c.is_null(), lines)
    }

    /// Instantiates, panicking when refused.
    pub fn new(api: Api, guid: &str) -> Fmu {
        Fmu::try_new(api, "instance under test", guid).expect("fmi2Instantiate refused")
    }

    /// Everything logged so far.
    pub fn logs(&self) -> Vec<LogLine> {
        self.env.lines.lock().unwrap().clone()
    }

    /// Forgets what was logged so far.
    pub fn clear_logs(&self) {
        self.env.lines.lock().unwrap().clear();
    }

    /// The last message logged ("" if none).
    pub fn last_message(&self) -> String {
        self.logs()
            .last()
            .map(|l| l.message.clone())
            .unwrap_or_default()
    }

    /// fmi2SetDebugLogging for all categories.
    pub fn debug_logging(&self, on: bool) -> fmi2Status {
        unsafe { f!(self.set_debug_logging)(self.c, on as fmi2Boolean, 0, std::ptr::null()) }
    }

    /// fmi2SetupExperiment from t = 0 with an optional tolerance, no stop time.
    pub fn setup(&self, tolerance: Option<f64>) -> fmi2Status {
        self.setup_from(tolerance, 0.0)
    }
    /// fmi2SetupExperiment from `start_time` with an optional tolerance, no stop time.
    pub fn setup_from(&self, tolerance: Option<f64>, start_time: f64) -> fmi2Status {
        let (defined, tol) = (tolerance.is_some() as fmi2Boolean, tolerance.unwrap_or(0.0));
        unsafe { f!(self.setup_experiment)(self.c, defined, tol, start_time, 0, 0.0) }
    }
    /// fmi2EnterInitializationMode.
    pub fn enter_init(&self) -> fmi2Status {
        unsafe { f!(self.enter_initialization_mode)(self.c) }
    }
    /// fmi2ExitInitializationMode.
    pub fn exit_init(&self) -> fmi2Status {
        unsafe { f!(self.exit_initialization_mode)(self.c) }
    }
    /// Setup, enter, exit: ready to step (asserting each returns fmi2OK).
    pub fn start(&self) {
        assert_eq!(self.setup(None), OK, "{}", self.last_message());
        assert_eq!(self.enter_init(), OK, "{}", self.last_message());
        assert_eq!(self.exit_init(), OK, "{}", self.last_message());
    }
    /// fmi2DoStep with noSetFMUStatePriorToCurrentPoint = true.
    pub fn step(&self, t: f64, h: f64) -> fmi2Status {
        unsafe { f!(self.do_step)(self.c, t, h, 1) }
    }
    /// fmi2Terminate.
    pub fn terminate(&self) -> fmi2Status {
        unsafe { f!(self.terminate)(self.c) }
    }
    /// fmi2Reset.
    pub fn reset(&self) -> fmi2Status {
        unsafe { f!(self.reset)(self.c) }
    }

    /// fmi2GetReal, with the status.
    pub fn try_get(&self, vrs: &[u32]) -> (fmi2Status, Vec<f64>) {
        let mut out = vec![f64::NAN; vrs.len()];
        let s = unsafe { f!(self.get_real)(self.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        (s, out)
    }
    /// fmi2GetReal, asserting fmi2OK.
    pub fn get(&self, vrs: &[u32]) -> Vec<f64> {
        let (s, out) = self.try_get(vrs);
        assert_eq!(s, OK, "fmi2GetReal: {}", self.last_message());
        out
    }
    /// One real.
    pub fn get1(&self, vr: u32) -> f64 {
        self.get(&[vr])[0]
    }
    /// fmi2SetReal.
    pub fn set(&self, vrs: &[u32], values: &[f64]) -> fmi2Status {
        assert_eq!(vrs.len(), values.len());
        unsafe { f!(self.set_real)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }
    /// fmi2SetInteger.
    pub fn set_int(&self, vrs: &[u32], values: &[i32]) -> fmi2Status {
        assert_eq!(vrs.len(), values.len());
        unsafe { f!(self.set_integer)(self.c, vrs.as_ptr(), vrs.len(), values.as_ptr()) }
    }

    /// fmi2SetRealInputDerivatives.
    pub fn set_input_derivatives(&self, vrs: &[u32], orders: &[i32], values: &[f64]) -> fmi2Status {
        assert!(vrs.len() == orders.len() && vrs.len() == values.len());
        unsafe {
            f!(self.set_real_input_derivatives)(
                self.c,
                vrs.as_ptr(),
                vrs.len(),
                orders.as_ptr(),
                values.as_ptr(),
            )
        }
    }
    /// fmi2GetRealOutputDerivatives, with the status.
    pub fn try_output_derivatives(&self, vrs: &[u32], orders: &[i32]) -> (fmi2Status, Vec<f64>) {
        assert_eq!(vrs.len(), orders.len());
        let mut out = vec![f64::NAN; vrs.len()];
        let s = unsafe {
            f!(self.get_real_output_derivatives)(
                self.c,
                vrs.as_ptr(),
                vrs.len(),
                orders.as_ptr(),
                out.as_mut_ptr(),
            )
        };
        (s, out)
    }
    /// First derivatives of outputs, asserting fmi2OK.
    pub fn output_derivatives(&self, vrs: &[u32]) -> Vec<f64> {
        let (s, out) = self.try_output_derivatives(vrs, &vec![1; vrs.len()]);
        assert_eq!(
            s,
            OK,
            "fmi2GetRealOutputDerivatives: {}",
            self.last_message()
        );
        out
    }
    /// fmi2GetDirectionalDerivative, with the status.
    pub fn try_directional_derivative(
        &self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
    ) -> (fmi2Status, Vec<f64>) {
        assert_eq!(knowns.len(), dv_known.len());
        let mut out = vec![f64::NAN; unknowns.len()];
        let s = unsafe {
            f!(self.get_directional_derivative)(
                self.c,
                unknowns.as_ptr(),
                unknowns.len(),
                knowns.as_ptr(),
                knowns.len(),
                dv_known.as_ptr(),
                out.as_mut_ptr(),
            )
        };
        (s, out)
    }
    /// ∂unknown/∂known, asserting fmi2OK.
    pub fn partial(&self, unknown: u32, known: u32) -> f64 {
        let (s, out) = self.try_directional_derivative(&[unknown], &[known], &[1.0]);
        assert_eq!(
            s,
            OK,
            "fmi2GetDirectionalDerivative: {}",
            self.last_message()
        );
        out[0]
    }

    /// fmi2GetFMUstate into a new state.
    pub fn get_state(&self) -> FmuState {
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        assert_eq!(unsafe { f!(self.get_fmu_state)(self.c, &mut s) }, OK);
        assert!(!s.is_null());
        FmuState(s)
    }
    /// fmi2GetFMUstate into a new state, or the status of the refusal.
    pub fn try_get_state(&self) -> Result<FmuState, fmi2Status> {
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        match unsafe { f!(self.get_fmu_state)(self.c, &mut s) } {
            OK => Ok(FmuState(s)),
            status => Err(status),
        }
    }
    /// fmi2SetFMUstate.
    pub fn set_state(&self, s: FmuState) -> fmi2Status {
        unsafe { f!(self.set_fmu_state)(self.c, s.0) }
    }
    /// fmi2FreeFMUstate, asserting it clears the pointer.
    pub fn free_state(&self, s: FmuState) {
        let mut p = s.0;
        assert_eq!(unsafe { f!(self.free_fmu_state)(self.c, &mut p) }, OK);
        assert!(p.is_null());
    }
    /// fmi2SerializedFMUstateSize and fmi2SerializeFMUstate.
    pub fn serialize(&self, s: FmuState) -> Vec<u8> {
        let s = s.0;
        let mut n = 0usize;
        assert_eq!(
            unsafe { f!(self.serialized_fmu_state_size)(self.c, s, &mut n) },
            OK
        );
        let mut buf = vec![0u8; n];
        let st = unsafe { f!(self.serialize_fmu_state)(self.c, s, buf.as_mut_ptr().cast(), n) };
        assert_eq!(st, OK);
        buf
    }
    /// fmi2DeSerializeFMUstate: the new state, or the status of the refusal (asserting
    /// that a refusal hands out no state).
    pub fn deserialize(&self, bytes: &[u8]) -> Result<FmuState, fmi2Status> {
        let mut s: fmi2FMUstate = std::ptr::null_mut();
        let st = unsafe {
            f!(self.deserialize_fmu_state)(self.c, bytes.as_ptr().cast(), bytes.len(), &mut s)
        };
        if st == OK {
            Ok(FmuState(s))
        } else {
            assert!(
                s.is_null(),
                "a refused deserialization must not hand out a state"
            );
            Err(st)
        }
    }
    /// fmi2GetRealStatus(fmi2LastSuccessfulTime).
    pub fn last_successful_time(&self) -> f64 {
        let mut t = f64::NAN;
        let kind = fmi2StatusKind_fmi2LastSuccessfulTime;
        assert_eq!(
            unsafe { f!(self.get_real_status)(self.c, kind, &mut t) },
            OK
        );
        t
    }

    /// Steps `n` times with step `h` from communication point k0·h (points computed as
    /// k·h, as fmpy does); returns the values of `vrs` after each step.
    pub fn run(&self, k0: usize, h: f64, n: usize, vrs: &[u32]) -> Vec<Vec<f64>> {
        (k0..k0 + n)
            .map(|k| {
                let t = k as f64 * h;
                assert_eq!(self.step(t, h), OK, "step at {t}: {}", self.last_message());
                self.get(vrs)
            })
            .collect()
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        if let Some(free) = self.api.free_instance {
            unsafe { free(self.c) };
        }
    }
}

/// The bits of a run, for comparisons that are exact (sign of zero and NaN included).
pub fn bits(v: &[Vec<f64>]) -> Vec<Vec<u64>> {
    v.iter()
        .map(|r| r.iter().map(|x| x.to_bits()).collect())
        .collect()
}
