//! The FMI 2.0 Co-Simulation layer: instance life cycle, state machine, value-reference
//! access, FMU state, logging. It knows nothing of wheelsets: a model plugs in through
//! the [`Model`] trait and its generated [`vars::VariableStore`].
//!
//! Call flow: `extern "C" fn fmi2X` (made by [`export_fmi2!`]) → [`abi`] (panic guard,
//! pointer checks, state mask) → [`Instance`] (safe Rust, `Result`) → the model.

pub mod abi;
pub mod logger;
pub mod snapshot;
pub mod state;
pub mod uri;
pub mod vars;

use std::fmt;

use logger::Logger;
use snapshot::{DecodeError, Decoder, Encoder};
use state::State;
use vars::{BaseType, VarInfo, VariableStore};

/// Why a model's step stopped short of the communication point.
#[derive(Debug, Clone, PartialEq)]
pub struct StepFailure {
    /// The time of the last good state, where the model now stands.
    pub time: f64,
    /// What went wrong, for the log.
    pub message: String,
}

/// What a model provides to be exported as an FMU. Implementations hold plain data only
/// (`Clone` gives the FMU state), never allocate in [`Model::do_step`], and never panic
/// on any input the variable table admits.
pub trait Model: Clone + Send + 'static {
    /// The generated variable table and values.
    type Variables: VariableStore;
    /// modelIdentifier.
    const MODEL_IDENTIFIER: &'static str;
    /// GUID of the model description.
    const GUID: &'static str;
    /// LogCategories; must include logStatusError, logStatusWarning, logCalls, logAll.
    const LOG_CATEGORIES: &'static [&'static str];
    /// DefaultExperiment tolerance, used when fmi2SetupExperiment defines none.
    const DEFAULT_TOLERANCE: f64;

    /// A model holding the start values.
    fn new() -> Self;
    /// The variables' values.
    fn variables(&self) -> &Self::Variables;
    /// The variables' values, for the FMI layer to set after it checked them.
    fn variables_mut(&mut self) -> &mut Self::Variables;
    /// Checks relations between values that min/max cannot express (for example
    /// e < R). Called on the candidate values before any set takes effect.
    fn validate(values: &Self::Variables) -> Result<(), String>;
    /// Relative tolerance for the solvers.
    fn set_tolerance(&mut self, tolerance: f64);
    /// Sets the initial state from the parameters and computes calculated parameters
    /// and outputs. Called in Initialization Mode whenever values changed.
    fn initialize(&mut self);
    /// Refuses parameter sets for which the chosen solver has no meaning; called at
    /// fmi2ExitInitializationMode. The message names the cause.
    fn check_run(&self) -> Result<(), String> {
        Ok(())
    }
    /// Recomputes the outputs after an input changed between steps.
    fn update_outputs(&mut self);
    /// Advances from `t` to `t_end` with the inputs as they are. On failure the model
    /// stands at the last good state, at `StepFailure::time`.
    fn do_step(&mut self, t: f64, t_end: f64) -> Result<(), StepFailure>;
    /// A line of solver statistics for the logSolver category.
    fn step_log(&self, _w: &mut dyn fmt::Write) -> fmt::Result {
        Ok(())
    }
    /// Appends the whole model state to a serialized FMU state.
    fn encode(&self, e: &mut Encoder);
    /// Reads back what `encode` wrote, refusing anything invalid.
    fn decode(d: &mut Decoder) -> Result<Self, DecodeError>;
}

/// A failed FMI call: the status to return and the message to log.
#[derive(Debug)]
pub struct CallError {
    /// fmi2Error, fmi2Discard, ...
    pub status: Status,
    /// What was wrong, naming the variable or argument and what is allowed.
    pub message: String,
}

/// The FMI status codes this layer returns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// fmi2OK
    Ok,
    /// fmi2Warning
    Warning,
    /// fmi2Discard
    Discard,
    /// fmi2Error
    Error,
    /// fmi2Fatal
    Fatal,
}

fn error(message: impl Into<String>) -> CallError {
    CallError {
        status: Status::Error,
        message: message.into(),
    }
}

/// Result of a safe-layer call.
pub type CallResult<T = ()> = Result<T, CallError>;

const INSTANCE_MAGIC: u64 = 0x5742_4f47_4945_4931; // "WBOGIEI1"
const FMU_STATE_MAGIC: u64 = 0x5742_4f47_4945_5331; // "WBOGIES1"

/// One FMU instance. Everything an instance needs lives here: no globals, no
/// thread-locals, so instances are independent across threads.
pub struct Instance<M: Model> {
    magic: u64,
    /// Where log messages go.
    pub logger: Logger,
    state: State,
    time: f64,
    last_successful_time: f64,
    /// Values changed since the outputs were last computed.
    stale: bool,
    model: M,
}

/// A saved FMU state (what fmi2GetFMUstate hands out): plain data.
#[derive(Clone)]
pub struct FmuState<M: Model> {
    magic: u64,
    state: State,
    time: f64,
    last_successful_time: f64,
    stale: bool,
    model: M,
}

fn check_finite(name: &str, v: f64) -> CallResult {
    if v.is_finite() {
        Ok(())
    } else {
        Err(error(format!(
            "{name} = {v} is not allowed: it must be a finite number"
        )))
    }
}

impl<M: Model> Instance<M> {
    /// A new instance in state Instantiated.
    pub fn new(logger: Logger) -> Self {
        let mut model = M::new();
        model.set_tolerance(M::DEFAULT_TOLERANCE);
        Instance {
            magic: INSTANCE_MAGIC,
            logger,
            state: State::Instantiated,
            time: 0.0,
            last_successful_time: 0.0,
            stale: true,
            model,
        }
    }

    /// Whether this looks like a live instance (guards against stale or foreign pointers).
    pub fn is_valid(&self) -> bool {
        self.magic == INSTANCE_MAGIC
    }

    /// Marks the instance dead before its memory is released.
    pub fn invalidate(&mut self) {
        self.magic = 0;
    }

    /// Current state of the state machine.
    pub fn state(&self) -> State {
        self.state
    }

    /// Puts the instance in Fatal state (after a caught panic).
    pub fn set_fatal(&mut self) {
        self.state = State::Fatal;
    }

    /// The model, for tests and benchmarks.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// Current communication time.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// fmi2SetupExperiment.
    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start_time: f64,
        stop_time: Option<f64>,
    ) -> CallResult {
        check_finite("startTime", start_time)?;
        if let Some(tol) = tolerance {
            if !(tol.is_finite() && tol > 0.0 && tol < 1.0) {
                return Err(error(format!(
                    "tolerance = {tol} is not allowed: a relative tolerance must lie in (0, 1)"
                )));
            }
        }
        if let Some(stop) = stop_time {
            if !(stop.is_finite() && stop >= start_time) {
                return Err(error(format!(
                    "stopTime = {stop} is not allowed: it must be finite and >= startTime = {start_time}"
                )));
            }
        }
        self.model
            .set_tolerance(tolerance.unwrap_or(M::DEFAULT_TOLERANCE));
        self.time = start_time;
        self.last_successful_time = start_time;
        Ok(())
    }

    /// fmi2EnterInitializationMode.
    pub fn enter_initialization_mode(&mut self) -> CallResult {
        self.state = State::InitializationMode;
        self.stale = true;
        Ok(())
    }

    /// fmi2ExitInitializationMode: the parameters are final; the run can start.
    pub fn exit_initialization_mode(&mut self) -> CallResult {
        self.model.check_run().map_err(error)?;
        self.model.initialize();
        self.stale = false;
        self.state = State::StepComplete;
        Ok(())
    }

    /// fmi2Terminate.
    pub fn terminate(&mut self) -> CallResult {
        self.state = State::Terminated;
        Ok(())
    }

    /// fmi2Reset: back to Instantiated with the start values; a run after it is
    /// bit-identical to one on a fresh instance.
    pub fn reset(&mut self) -> CallResult {
        let mut model = M::new();
        model.set_tolerance(M::DEFAULT_TOLERANCE);
        self.model = model;
        self.state = State::Instantiated;
        self.time = 0.0;
        self.last_successful_time = 0.0;
        self.stale = true;
        Ok(())
    }

    fn refresh(&mut self) {
        if self.stale {
            match self.state {
                State::Instantiated | State::InitializationMode => self.model.initialize(),
                _ => self.model.update_outputs(),
            }
            self.stale = false;
        }
    }

    fn lookup(base_type: BaseType, vr: u32, function: &str) -> CallResult<&'static VarInfo> {
        M::Variables::lookup(base_type, vr).ok_or_else(|| {
            error(format!(
                "{function}: unknown value reference {vr}: no {base_type:?} variable has it"
            ))
        })
    }

    /// fmi2GetReal.
    pub fn get_real(&mut self, vrs: &[u32], values: &mut [f64]) -> CallResult {
        for &vr in vrs {
            Self::lookup(BaseType::Real, vr, "fmi2GetReal")?;
        }
        self.refresh();
        let v = self.model.variables();
        for (out, &vr) in values.iter_mut().zip(vrs) {
            *out = v.get_real(vr).unwrap_or(f64::NAN);
        }
        Ok(())
    }

    /// fmi2GetInteger.
    pub fn get_integer(&mut self, vrs: &[u32], values: &mut [i32]) -> CallResult {
        for &vr in vrs {
            Self::lookup(BaseType::Integer, vr, "fmi2GetInteger")?;
        }
        self.refresh();
        let v = self.model.variables();
        for (out, &vr) in values.iter_mut().zip(vrs) {
            *out = v.get_integer(vr).unwrap_or(0);
        }
        Ok(())
    }

    /// fmi2GetBoolean / fmi2GetString and their setters: this layer supports no such
    /// variables yet, so any value reference is unknown.
    pub fn no_variables_of(&self, base_type: BaseType, vrs: &[u32], function: &str) -> CallResult {
        match vrs.first() {
            Some(&vr) => Self::lookup(base_type, vr, function).map(|_| ()),
            None => Ok(()),
        }
    }

    fn check_settable(&self, info: &VarInfo, function: &str) -> CallResult {
        let after_init = !matches!(self.state, State::Instantiated | State::InitializationMode);
        info.settable(after_init).map_err(|why| {
            error(format!(
                "{function}: cannot set {} in state {}: {why}",
                info.name,
                self.state.name()
            ))
        })
    }

    /// fmi2SetReal: all values are checked (type, causality, finiteness, range, and the
    /// model's relations) before any is applied, so a refused call changes nothing.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> CallResult {
        let mut candidate = *self.model.variables();
        for (&vr, &value) in vrs.iter().zip(values) {
            let info = Self::lookup(BaseType::Real, vr, "fmi2SetReal")?;
            self.check_settable(info, "fmi2SetReal")?;
            check_finite(info.name, value)?;
            info.check_range(value).map_err(error)?;
            candidate.set_real(vr, value);
        }
        M::validate(&candidate).map_err(|m| error(format!("fmi2SetReal: {m}")))?;
        *self.model.variables_mut() = candidate;
        self.stale = true;
        Ok(())
    }

    /// fmi2SetInteger (Enumerations included), checked like [`Instance::set_real`].
    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> CallResult {
        let mut candidate = *self.model.variables();
        for (&vr, &value) in vrs.iter().zip(values) {
            let info = Self::lookup(BaseType::Integer, vr, "fmi2SetInteger")?;
            self.check_settable(info, "fmi2SetInteger")?;
            info.check_range(f64::from(value)).map_err(error)?;
            candidate.set_integer(vr, value);
        }
        M::validate(&candidate).map_err(|m| error(format!("fmi2SetInteger: {m}")))?;
        *self.model.variables_mut() = candidate;
        self.stale = true;
        Ok(())
    }

    /// fmi2DoStep. The communication point may differ from the internal time by a
    /// rounding error (importers compute t0 + k·H, add H, or count nanoseconds); the step
    /// then ends at `current + h`, so the FMU's clock follows the master's.
    pub fn do_step(&mut self, current: f64, h: f64) -> CallResult {
        if !(h.is_finite() && h > 0.0) {
            return Err(error(format!(
                "fmi2DoStep: communicationStepSize = {h} is not allowed: it must be > 0"
            )));
        }
        let slack = 1e-9 * (1.0 + self.time.abs());
        if !current.is_finite() || (current - self.time).abs() > slack {
            return Err(error(format!(
                "fmi2DoStep: currentCommunicationPoint = {current} does not match the FMU's time {} \
                 (the step must start where the previous one ended)",
                self.time
            )));
        }
        self.refresh();
        let t_end = current + h;
        if t_end > self.time {
            if let Err(f) = self.model.do_step(self.time, t_end) {
                self.time = f.time;
                self.last_successful_time = f.time;
                self.state = State::StepFailed;
                return Err(CallError {
                    status: Status::Discard,
                    message: format!(
                        "fmi2DoStep: the step from {current} to {t_end} failed at t = {}: {}",
                        f.time, f.message
                    ),
                });
            }
            self.time = t_end;
        }
        self.last_successful_time = self.time;
        if self.logger.enabled("logSolver") {
            let mut line = String::new();
            let _ = self.model.step_log(&mut line);
            self.logger.log(
                fmi_sys::fmi2::fmi2Status_fmi2OK,
                "logSolver",
                format_args!("t = {}: {line}", self.time),
            );
        }
        Ok(())
    }

    /// fmi2GetRealStatus(fmi2LastSuccessfulTime).
    pub fn last_successful_time(&self) -> f64 {
        self.last_successful_time
    }

    /// fmi2GetFMUstate: a plain copy of everything that determines the future.
    pub fn get_fmu_state(&self) -> FmuState<M> {
        FmuState {
            magic: FMU_STATE_MAGIC,
            state: self.state,
            time: self.time,
            last_successful_time: self.last_successful_time,
            stale: self.stale,
            model: self.model.clone(),
        }
    }

    /// fmi2SetFMUstate.
    pub fn set_fmu_state(&mut self, s: &FmuState<M>) -> CallResult {
        if s.magic != FMU_STATE_MAGIC {
            return Err(error(
                "fmi2SetFMUstate: FMUstate is not a state made by this FMU's fmi2GetFMUstate",
            ));
        }
        self.state = s.state;
        self.time = s.time;
        self.last_successful_time = s.last_successful_time;
        self.stale = s.stale;
        self.model = s.model.clone();
        Ok(())
    }
}

impl<M: Model> FmuState<M> {
    /// Whether this is a live FMU state of this model.
    pub fn is_valid(&self) -> bool {
        self.magic == FMU_STATE_MAGIC
    }

    /// Marks the state dead before its memory is released.
    pub fn invalidate(&mut self) {
        self.magic = 0;
    }

    /// Overwrites this state with another (fmi2GetFMUstate on an existing state).
    pub fn assign(&mut self, other: FmuState<M>) {
        *self = other;
    }

    /// The serialized bytes (fmi2SerializeFMUstate).
    pub fn serialize(&self) -> Vec<u8> {
        let mut e = Encoder::default();
        e.u64(self.state as u32 as u64);
        e.f64(self.time);
        e.f64(self.last_successful_time);
        e.bool(self.stale);
        self.model.encode(&mut e);
        e.finish(M::GUID)
    }

    /// Reads serialized bytes (fmi2DeSerializeFMUstate), refusing anything that is
    /// not a complete, intact, finite state of this FMU.
    pub fn deserialize(bytes: &[u8]) -> Result<Self, DecodeError> {
        let mut d = Decoder::open(bytes, M::GUID)?;
        let code = d.u64()?;
        let state = State::ALL
            .into_iter()
            .find(|s| *s as u32 as u64 == code && *s != State::Fatal)
            .ok_or_else(|| DecodeError::Invalid(format!("state code {code}")))?;
        let time = d.f64("time")?;
        let last_successful_time = d.f64("lastSuccessfulTime")?;
        let stale = d.bool("stale")?;
        let model = M::decode(&mut d)?;
        d.finish()?;
        M::validate(model.variables()).map_err(DecodeError::Invalid)?;
        Ok(FmuState {
            magic: FMU_STATE_MAGIC,
            state,
            time,
            last_successful_time,
            stale,
            model,
        })
    }
}
