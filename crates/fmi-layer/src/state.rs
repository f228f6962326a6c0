//! The FMI 2.0 Co-Simulation state machine (standard §4.2.4): the states an instance can
//! be in, and for each function the set of states in which it may be called.
//!
//! Architecture invariant: every exported function checks its mask here before it does
//! anything else, so a call out of place never touches the model.

/// A state of the Co-Simulation state machine, as a bit so that masks are unions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum State {
    /// After fmi2Instantiate / fmi2Reset.
    Instantiated = 1 << 0,
    /// Between fmi2EnterInitializationMode and fmi2ExitInitializationMode.
    InitializationMode = 1 << 1,
    /// slaveInitialized, ready for fmi2DoStep.
    StepComplete = 1 << 2,
    /// An asynchronous step is running (never entered: steps are synchronous).
    StepInProgress = 1 << 3,
    /// fmi2DoStep returned fmi2Discard.
    StepFailed = 1 << 4,
    /// fmi2CancelStep was called (never entered: steps are synchronous).
    StepCanceled = 1 << 5,
    /// After fmi2Terminate.
    Terminated = 1 << 6,
    /// A call returned fmi2Error in a way that leaves the computation undefined.
    Error = 1 << 7,
    /// A call returned fmi2Fatal (a caught panic): only fmi2FreeInstance remains.
    Fatal = 1 << 8,
}

impl State {
    /// The state's name as the standard's state machine calls it.
    pub fn name(self) -> &'static str {
        match self {
            State::Instantiated => "Instantiated",
            State::InitializationMode => "InitializationMode",
            State::StepComplete => "StepComplete",
            State::StepInProgress => "StepInProgress",
            State::StepFailed => "StepFailed",
            State::StepCanceled => "StepCanceled",
            State::Terminated => "Terminated",
            State::Error => "Error",
            State::Fatal => "Fatal",
        }
    }

    /// All states, for tests that call every function in every state.
    pub const ALL: [State; 9] = [
        State::Instantiated,
        State::InitializationMode,
        State::StepComplete,
        State::StepInProgress,
        State::StepFailed,
        State::StepCanceled,
        State::Terminated,
        State::Error,
        State::Fatal,
    ];
}

/// A set of states.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Mask(u32);

impl Mask {
    /// Whether the state is in the set.
    pub const fn contains(self, s: State) -> bool {
        self.0 & (s as u32) != 0
    }
    const fn of(states: &[State]) -> Mask {
        let mut bits = 0;
        let mut i = 0;
        while i < states.len() {
            bits |= states[i] as u32;
            i += 1;
        }
        Mask(bits)
    }
}

use State::*;

/// fmi2SetDebugLogging: any state of a live instance.
pub const SET_DEBUG_LOGGING: Mask = Mask::of(&[
    Instantiated,
    InitializationMode,
    StepComplete,
    StepInProgress,
    StepFailed,
    StepCanceled,
    Terminated,
    Error,
]);
/// Every state, Fatal included.
pub const ANY: Mask = Mask::of(&State::ALL);
/// fmi2FreeInstance works from any state, Fatal included (the standard's "any state").
pub const FREE_INSTANCE: Mask = ANY;
/// fmi2SetupExperiment.
pub const SETUP_EXPERIMENT: Mask = Mask::of(&[Instantiated]);
/// fmi2EnterInitializationMode.
pub const ENTER_INITIALIZATION_MODE: Mask = Mask::of(&[Instantiated]);
/// fmi2ExitInitializationMode.
pub const EXIT_INITIALIZATION_MODE: Mask = Mask::of(&[InitializationMode]);
/// fmi2Terminate. Terminated is accepted as well (a no-op) because masters call
/// fmi2Terminate twice; the standard's intent, ending the run, is met either way.
pub const TERMINATE: Mask = Mask::of(&[StepComplete, StepFailed, StepCanceled, Terminated]);
/// fmi2Reset.
pub const RESET: Mask = Mask::of(&[
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    StepCanceled,
    Terminated,
    Error,
]);
/// fmi2GetReal/Integer/Boolean/String.
pub const GET_VALUES: Mask = Mask::of(&[
    InitializationMode,
    StepComplete,
    StepFailed,
    StepCanceled,
    Terminated,
    Error,
]);
/// fmi2SetReal/Integer/Boolean/String (which variables is decided by causality).
pub const SET_VALUES: Mask = Mask::of(&[Instantiated, InitializationMode, StepComplete]);
/// fmi2GetFMUstate, fmi2SetFMUstate, fmi2FreeFMUstate and the serialization functions.
pub const FMU_STATE: Mask = RESET;
/// fmi2GetDirectionalDerivative.
pub const GET_DIRECTIONAL_DERIVATIVE: Mask = Mask::of(&[
    InitializationMode,
    StepComplete,
    StepFailed,
    StepCanceled,
    Terminated,
    Error,
]);
/// fmi2SetRealInputDerivatives.
pub const SET_REAL_INPUT_DERIVATIVES: Mask =
    Mask::of(&[Instantiated, InitializationMode, StepComplete]);
/// fmi2GetRealOutputDerivatives.
pub const GET_REAL_OUTPUT_DERIVATIVES: Mask =
    Mask::of(&[StepComplete, StepFailed, StepCanceled, Terminated, Error]);
/// fmi2DoStep.
pub const DO_STEP: Mask = Mask::of(&[StepComplete]);
/// fmi2CancelStep.
pub const CANCEL_STEP: Mask = Mask::of(&[StepInProgress]);
/// fmi2GetStatus and its typed variants.
pub const GET_STATUS: Mask = Mask::of(&[StepComplete, StepInProgress, StepFailed, Terminated]);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn do_step_only_in_step_complete() {
        for s in State::ALL {
            assert_eq!(DO_STEP.contains(s), s == StepComplete, "{}", s.name());
        }
    }

    #[test]
    fn fatal_allows_only_free_instance() {
        for m in [
            SET_DEBUG_LOGGING,
            SETUP_EXPERIMENT,
            TERMINATE,
            RESET,
            GET_VALUES,
            SET_VALUES,
            FMU_STATE,
            DO_STEP,
            GET_STATUS,
        ] {
            assert!(!m.contains(Fatal));
        }
        assert!(FREE_INSTANCE.contains(Fatal));
    }
}
