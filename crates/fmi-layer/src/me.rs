//! Model Exchange: the importer integrates the model's continuous states with its own
//! solver. The layer keeps what the standard asks of an instance (the state machine of
//! §3.2.3, time, the checks of every array and value) and asks the model, through the
//! optional Model Exchange functions of [`Model`], for its states, their derivatives,
//! nominals and Jacobian; the model knows nothing of modes or events.
//!
//! These FMUs have no events: no event indicators, no time events, and
//! fmi2CompletedIntegratorStep never asks for an event. fmi2SetContinuousStates and
//! fmi2GetDerivatives allocate nothing (a refusal's message aside).
//!
//! The derivative variables (`der(x)`, declared with the `derivative` attribute) are
//! not stored: fmi2GetReal of one asks [`Model::state_derivatives`], in both interfaces.

use fmi_sys::fmi2::*;

use super::abi::{call, slice, slice_mut, write_out};
use super::state::{self, State};
use super::vars::{BaseType, Causality, VariableStore};
use super::{check_finite, error, CallResult, Desc, Instance, Model, Short, MAX_INPUTS};

/// The most continuous states a model may have (the layer's arrays are this long).
pub const MAX_STATES: usize = 16;
/// The most outputs a model with a Model Exchange Jacobian may have.
pub const MAX_OUTPUTS: usize = 32;

/// What fmi2NewDiscreteStates reports: never a new event, never a time event.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EventInfo {
    /// newDiscreteStatesNeeded.
    pub new_discrete_states_needed: bool,
    /// terminateSimulation.
    pub terminate_simulation: bool,
    /// nominalsOfContinuousStatesChanged.
    pub nominals_changed: bool,
    /// valuesOfContinuousStatesChanged.
    pub values_changed: bool,
    /// nextEventTimeDefined.
    pub next_event_time_defined: bool,
}

impl<M: Model> Instance<M> {
    /// The number of continuous states (ModelStructure's Derivatives).
    fn n_states() -> usize {
        const {
            assert!(
                Desc::<M>::STATES.len() <= MAX_STATES,
                "more continuous states than MAX_STATES"
            )
        };
        Desc::<M>::STATES.len()
    }

    /// An array length of the importer against the number of states.
    fn check_states_length(function: &str, name: &str, n: usize) -> CallResult {
        let want = Self::n_states();
        if n == want {
            Ok(())
        } else {
            Err(error(format!(
                "{function}: {name} = {n}, but this FMU has {want} continuous states ({})",
                state_names::<M>()
            )))
        }
    }

    /// fmi2EnterEventMode: there are no events; the mode is entered all the same.
    pub fn enter_event_mode(&mut self) -> CallResult {
        self.state = State::EventMode;
        Ok(())
    }

    /// fmi2NewDiscreteStates: no discrete states, no event iteration, no time event.
    pub fn new_discrete_states(&mut self) -> CallResult<EventInfo> {
        Ok(EventInfo::default())
    }

    /// fmi2EnterContinuousTimeMode.
    pub fn enter_continuous_time_mode(&mut self) -> CallResult {
        self.state = State::ContinuousTimeMode;
        Ok(())
    }

    /// fmi2CompletedIntegratorStep: (enterEventMode, terminateSimulation), never either.
    pub fn completed_integrator_step(&mut self) -> CallResult<(bool, bool)> {
        Ok((false, false))
    }

    /// fmi2SetTime: any finite time (solvers go back to retry a step).
    pub fn set_time(&mut self, time: f64) -> CallResult {
        check_finite("fmi2SetTime", "time", time)?;
        self.run.time = time;
        self.last_successful_time = time;
        self.stale = true;
        Ok(())
    }

    /// fmi2SetContinuousStates: all values checked finite before any is applied.
    pub fn set_continuous_states(&mut self, x: &[f64]) -> CallResult {
        const F: &str = "fmi2SetContinuousStates";
        Self::check_states_length(F, "nx", x.len())?;
        for (&value, &vr) in x.iter().zip(Desc::<M>::STATES) {
            check_finite(F, name_of::<M>(vr), value)?;
        }
        self.model.set_continuous_states(x);
        self.stale = true;
        Ok(())
    }

    /// fmi2GetContinuousStates.
    pub fn get_continuous_states(&mut self, x: &mut [f64]) -> CallResult {
        const F: &str = "fmi2GetContinuousStates";
        Self::check_states_length(F, "nx", x.len())?;
        // In InitializationMode the states follow the parameters set so far.
        self.refresh(F)?;
        self.model.continuous_states(x);
        Ok(())
    }

    /// fmi2GetDerivatives.
    pub fn get_derivatives(&mut self, dx: &mut [f64]) -> CallResult {
        const F: &str = "fmi2GetDerivatives";
        Self::check_states_length(F, "nx", dx.len())?;
        self.refreshed(F, |inst| {
            inst.model.state_derivatives(&inst.run, dx);
            check_all_finite::<M>(F, dx, Desc::<M>::DERIVATIVES)
        })
    }

    /// fmi2GetEventIndicators: these FMUs declare numberOfEventIndicators = 0.
    pub fn get_event_indicators(&mut self, n: usize) -> CallResult {
        if n != 0 {
            return Err(error(format!(
                "fmi2GetEventIndicators: ni = {n}, but this FMU has no event indicators \
                 (numberOfEventIndicators = 0)"
            )));
        }
        Ok(())
    }

    /// fmi2GetNominalsOfContinuousStates: from the parameters as they are now.
    pub fn get_nominals(&mut self, x: &mut [f64]) -> CallResult {
        const F: &str = "fmi2GetNominalsOfContinuousStates";
        Self::check_states_length(F, "nx", x.len())?;
        self.refreshed(F, |inst| {
            inst.model.state_nominals(x);
            for (&n, &vr) in x.iter().zip(Desc::<M>::STATES) {
                if !(n.is_finite() && n > 0.0) {
                    return Err(error(format!(
                        "{F}: the nominal of {} is {}: the parameters admit no scale for it",
                        name_of::<M>(vr),
                        Short(n)
                    )));
                }
            }
            Ok(())
        })
    }

    /// fmi2GetReal of the derivative of state `i`: the model's derivatives, computed
    /// into `dx` at the first derivative a call reads and kept for the rest of it.
    pub(crate) fn state_derivative(
        &self,
        function: &str,
        dx: &mut Option<[f64; MAX_STATES]>,
        i: usize,
    ) -> CallResult<f64> {
        let dx = match dx {
            Some(dx) => dx,
            None => {
                let n = Self::n_states();
                let mut all = [0.0; MAX_STATES];
                self.model.state_derivatives(&self.run, &mut all[..n]);
                check_all_finite::<M>(function, &all[..n], Desc::<M>::DERIVATIVES)?;
                dx.insert(all)
            }
        };
        Ok(dx[i])
    }

    /// fmi2GetDirectionalDerivative of a Model Exchange instance: the unknowns are
    /// state derivatives or outputs, the knowns states or real inputs.
    pub(crate) fn me_directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        dv_known: &[f64],
        dv_unknown: &mut [f64],
    ) -> CallResult {
        const F: &str = "fmi2GetDirectionalDerivative";
        const {
            assert!(
                Desc::<M>::OUTPUTS.len() <= MAX_OUTPUTS,
                "more outputs than MAX_OUTPUTS"
            )
        };
        if !Desc::<M>::ME_PROVIDES_DIRECTIONAL_DERIVATIVE {
            return Err(error(format!(
                "{F}: providesDirectionalDerivative is false for Model Exchange"
            )));
        }
        let (states, inputs) = (Desc::<M>::STATES, Desc::<M>::INPUTS);
        let outs = Desc::<M>::OUTPUTS;
        let (mut dx, mut du) = ([0.0; MAX_STATES], [0.0; MAX_INPUTS]);
        for (&vr, &dv) in knowns.iter().zip(dv_known) {
            let info = Self::lookup(BaseType::Real, vr, F)?;
            check_finite(F, info.name, dv)?;
            if let Some(i) = states.iter().position(|&s| s == vr) {
                dx[i] += dv;
            } else if let Some(i) = inputs.iter().position(|&s| s == vr) {
                du[i] += dv;
            } else {
                return Err(error(format!(
                    "{F}: {} (value reference {vr}) is neither a continuous state nor an input \
                     (the knowns of a Model Exchange FMU)",
                    info.name
                )));
            }
        }
        for &vr in unknowns {
            let info = Self::lookup(BaseType::Real, vr, F)?;
            if info.derivative_of.is_none() && info.causality != Causality::Output {
                return Err(error(format!(
                    "{F}: {} (value reference {vr}) is neither a state derivative nor an output \
                     (the unknowns of a Model Exchange FMU)",
                    info.name
                )));
            }
        }
        self.refreshed(F, |inst| {
            let (mut d_der, mut d_out) = ([0.0; MAX_STATES], [0.0; MAX_OUTPUTS]);
            let n = Self::n_states();
            inst.model
                .state_jacobian(
                    &inst.run,
                    &dx[..n],
                    &du[..inputs.len()],
                    &mut d_der[..n],
                    &mut d_out[..outs.len()],
                )
                .map_err(|m| error(format!("{F}: {m}")))?;
            for (out, &vr) in dv_unknown.iter_mut().zip(unknowns) {
                let info = Self::lookup(BaseType::Real, vr, F)?;
                let d = match info.derivative_of {
                    Some(i) => d_der[i],
                    None => outs
                        .iter()
                        .position(|&o| o == vr)
                        .map_or(f64::NAN, |i| d_out[i]),
                };
                if !d.is_finite() {
                    return Err(error(format!(
                        "{F}: the derivative of {} is {}, not a finite number",
                        name_of::<M>(vr),
                        Short(d)
                    )));
                }
                *out = d;
            }
            Ok(())
        })
    }
}

/// The name of a Real variable, for messages.
fn name_of<M: Model>(vr: u32) -> &'static str {
    M::Variables::lookup(BaseType::Real, vr).map_or("?", |i| i.name)
}

/// "x1, v1, ...": the states, for messages.
fn state_names<M: Model>() -> String {
    let names: Vec<&str> = Desc::<M>::STATES
        .iter()
        .map(|&vr| name_of::<M>(vr))
        .collect();
    names.join(", ")
}

/// Refuses the first value that is not finite, naming its variable.
fn check_all_finite<M: Model>(function: &str, values: &[f64], vrs: &[u32]) -> CallResult {
    match values.iter().zip(vrs).find(|(v, _)| !v.is_finite()) {
        None => Ok(()),
        Some((&v, &vr)) => Err(error(format!(
            "{function}: {} = {} is not a finite number at the current state",
            name_of::<M>(vr),
            Short(v)
        ))),
    }
}

// `simple!` (one instance argument, an `Instance` method) is abi.rs's.
simple!(
    /// fmi2EnterEventMode
    enter_event_mode, "fmi2EnterEventMode", state::ENTER_EVENT_MODE, enter_event_mode);
simple!(
    /// fmi2EnterContinuousTimeMode
    enter_continuous_time_mode, "fmi2EnterContinuousTimeMode", state::ENTER_CONTINUOUS_TIME_MODE, enter_continuous_time_mode);

fn boolean(b: bool) -> fmi2Boolean {
    if b {
        fmi2True as fmi2Boolean
    } else {
        fmi2False as fmi2Boolean
    }
}

/// fmi2NewDiscreteStates
///
/// # Safety
/// `c` as for [`call`]; `info` NULL or writable.
pub unsafe fn new_discrete_states<M: Model>(
    c: fmi2Component,
    info: *mut fmi2EventInfo,
) -> fmi2Status {
    const F: &str = "fmi2NewDiscreteStates";
    unsafe {
        call::<M>(c, F, state::NEW_DISCRETE_STATES, |inst| {
            trace!(inst, "fmi2NewDiscreteStates()");
            if info.is_null() {
                return Err(error(format!("{F}: fmi2eventInfo is NULL")));
            }
            let e = inst.new_discrete_states()?;
            let out = fmi2EventInfo {
                newDiscreteStatesNeeded: boolean(e.new_discrete_states_needed),
                terminateSimulation: boolean(e.terminate_simulation),
                nominalsOfContinuousStatesChanged: boolean(e.nominals_changed),
                valuesOfContinuousStatesChanged: boolean(e.values_changed),
                nextEventTimeDefined: boolean(e.next_event_time_defined),
                nextEventTime: 0.0,
            };
            write_out(info, out, F, "fmi2eventInfo")
        })
    }
}

/// fmi2CompletedIntegratorStep
///
/// # Safety
/// `c` as for [`call`]; `enter_event_mode` and `terminate` NULL or writable.
pub unsafe fn completed_integrator_step<M: Model>(
    c: fmi2Component,
    _no_set_prior: fmi2Boolean,
    enter_event_mode: *mut fmi2Boolean,
    terminate: *mut fmi2Boolean,
) -> fmi2Status {
    const F: &str = "fmi2CompletedIntegratorStep";
    unsafe {
        call::<M>(c, F, state::COMPLETED_INTEGRATOR_STEP, |inst| {
            trace!(inst, "fmi2CompletedIntegratorStep()");
            if enter_event_mode.is_null() || terminate.is_null() {
                return Err(error(format!(
                    "{F}: {} is NULL",
                    if enter_event_mode.is_null() {
                        "enterEventMode"
                    } else {
                        "terminateSimulation"
                    }
                )));
            }
            let (event, stop) = inst.completed_integrator_step()?;
            write_out(enter_event_mode, boolean(event), F, "enterEventMode")?;
            write_out(terminate, boolean(stop), F, "terminateSimulation")
        })
    }
}

/// fmi2SetTime
///
/// # Safety
/// `c` as for [`call`].
pub unsafe fn set_time<M: Model>(c: fmi2Component, time: fmi2Real) -> fmi2Status {
    unsafe {
        call::<M>(c, "fmi2SetTime", state::SET_TIME, |inst| {
            trace!(inst, "fmi2SetTime(time={})", Short(time));
            inst.set_time(time)
        })
    }
}

/// fmi2SetContinuousStates
///
/// # Safety
/// `x` an array of `nx` elements, or NULL with `nx == 0`.
pub unsafe fn set_continuous_states<M: Model>(
    c: fmi2Component,
    x: *const fmi2Real,
    nx: usize,
) -> fmi2Status {
    const F: &str = "fmi2SetContinuousStates";
    unsafe {
        call::<M>(c, F, state::SET_CONTINUOUS_STATES, |inst| {
            let x = slice(x, nx, F, "x")?;
            trace!(inst, "fmi2SetContinuousStates(x={x:?})");
            inst.set_continuous_states(x)
        })
    }
}

/// The Model Exchange functions that fill an array of the states' length.
macro_rules! states_out {
    ($(#[$doc:meta])* $fn:ident, $name:literal, $array:literal, $mask:expr, $method:ident) => {
        $(#[$doc])*
        ///
        /// # Safety
        /// The array of `n` elements, or NULL with `n == 0`.
        pub unsafe fn $fn<M: Model>(c: fmi2Component, out: *mut fmi2Real, n: usize) -> fmi2Status {
            unsafe {
                call::<M>(c, $name, $mask, |inst| {
                    trace!(inst, concat!($name, "(n={})"), n);
                    let out = slice_mut(out, n, $name, $array)?;
                    inst.$method(out)
                })
            }
        }
    };
}

states_out!(
    /// fmi2GetContinuousStates
    get_continuous_states, "fmi2GetContinuousStates", "x", state::GET_STATE_VALUES, get_continuous_states);
states_out!(
    /// fmi2GetDerivatives
    get_derivatives, "fmi2GetDerivatives", "derivatives", state::GET_STATE_VALUES, get_derivatives);
states_out!(
    /// fmi2GetNominalsOfContinuousStates
    get_nominals_of_continuous_states, "fmi2GetNominalsOfContinuousStates", "x_nominal", state::GET_NOMINALS, get_nominals);

/// fmi2GetEventIndicators
///
/// # Safety
/// `out` an array of `n` elements, or NULL with `n == 0`.
pub unsafe fn get_event_indicators<M: Model>(
    c: fmi2Component,
    out: *mut fmi2Real,
    n: usize,
) -> fmi2Status {
    const F: &str = "fmi2GetEventIndicators";
    unsafe {
        call::<M>(c, F, state::GET_STATE_VALUES, |inst| {
            trace!(inst, "fmi2GetEventIndicators(ni={n})");
            slice_mut(out, n, F, "eventIndicators")?;
            inst.get_event_indicators(n)
        })
    }
}
