//! The FMI 2.0 Co-Simulation state machine as the standard tabulates it (FMI 2.0.4,
//! section 4.2.4, "calling sequence" table), written from the standard and not from
//! `fmi_layer::state`, whose masks are the implementation under test. The testkit's one
//! copy of the table: [`crate::checks::every_function_in_every_state`] and the fuzz
//! harness both ask it.
//!
//! The oracle tracks a *set* of states an instance may be in: one state after ordinary
//! calls, several after restoring a deserialized state whose code the importer cannot
//! see (a probe narrows it down).

/// A state of the standard's Co-Simulation state machine.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u16)]
pub enum S {
    /// After fmi2Instantiate or fmi2Reset.
    Instantiated = 1 << 0,
    /// Between fmi2EnterInitializationMode and fmi2ExitInitializationMode.
    InitializationMode = 1 << 1,
    /// slaveInitialized, ready for fmi2DoStep.
    StepComplete = 1 << 2,
    /// An asynchronous step is running.
    StepInProgress = 1 << 3,
    /// fmi2DoStep returned fmi2Discard.
    StepFailed = 1 << 4,
    /// fmi2CancelStep succeeded.
    StepCanceled = 1 << 5,
    /// After fmi2Terminate.
    Terminated = 1 << 6,
    /// The simulation cannot be continued (fmi2Error).
    Error = 1 << 7,
    /// fmi2Fatal: nothing but fmi2FreeInstance.
    Fatal = 1 << 8,
}

/// A set of states.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Set(pub u16);

impl Set {
    /// No state.
    pub const EMPTY: Set = Set(0);
    /// One state.
    pub const fn one(s: S) -> Set {
        Set(s as u16)
    }
    const fn of(states: &[S]) -> Set {
        let mut bits = 0;
        let mut i = 0;
        while i < states.len() {
            bits |= states[i] as u16;
            i += 1;
        }
        Set(bits)
    }
    /// Intersection.
    pub const fn and(self, o: Set) -> Set {
        Set(self.0 & o.0)
    }
    /// Union.
    pub const fn or(self, o: Set) -> Set {
        Set(self.0 | o.0)
    }
    /// Difference.
    pub const fn minus(self, o: Set) -> Set {
        Set(self.0 & !o.0)
    }
    /// Whether empty.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// Whether `self` ⊆ `o`.
    pub const fn within(self, o: Set) -> bool {
        self.0 & !o.0 == 0
    }
    /// Whether the set holds `s`.
    pub const fn has(self, s: S) -> bool {
        self.0 & s as u16 != 0
    }
}

impl std::fmt::Display for Set {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let names: Vec<&str> = ALL
            .iter()
            .filter(|s| self.has(**s))
            .map(|s| match s {
                S::Instantiated => "Instantiated",
                S::InitializationMode => "InitializationMode",
                S::StepComplete => "StepComplete",
                S::StepInProgress => "StepInProgress",
                S::StepFailed => "StepFailed",
                S::StepCanceled => "StepCanceled",
                S::Terminated => "Terminated",
                S::Error => "Error",
                S::Fatal => "Fatal",
            })
            .collect();
        write!(f, "{{{}}}", names.join(", "))
    }
}

/// Every state of the table, in its order.
pub const ALL: [S; 9] = [
    S::Instantiated,
    S::InitializationMode,
    S::StepComplete,
    S::StepInProgress,
    S::StepFailed,
    S::StepCanceled,
    S::Terminated,
    S::Error,
    S::Fatal,
];

use S::*;

/// The states an FMU of this repository can reach through the C API: steps are
/// synchronous (no StepInProgress, nothing to cancel), and by the project's decision a
/// refused call leaves the state where it was (no Error state). Fatal is a caught panic,
/// a failure of its own.
pub const REACHABLE: Set = Set::of(&[
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
]);

/// The states after initialization, where calculated parameters and outputs are final.
pub const INITIALIZED: Set = Set::of(&[StepComplete, StepFailed, StepCanceled, Terminated, Error]);

/// The functions of fmi2Functions.h that take an instance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(missing_docs)]
pub enum F {
    SetDebugLogging,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    GetValues,
    SetValues,
    FmuState,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
    ModelExchange,
}

/// The states in which the standard allows `f` (the columns marked in its table).
pub const fn allowed(f: F) -> Set {
    match f {
        F::SetDebugLogging => Set::of(&[
            Instantiated,
            InitializationMode,
            StepComplete,
            StepInProgress,
            StepFailed,
            StepCanceled,
            Terminated,
            Error,
        ]),
        F::SetupExperiment | F::EnterInitializationMode => Set::of(&[Instantiated]),
        F::ExitInitializationMode => Set::of(&[InitializationMode]),
        F::Terminate => Set::of(&[StepComplete, StepFailed, StepCanceled]),
        // Reset and the six FMU-state functions: every state but StepInProgress and Fatal.
        F::Reset | F::FmuState => Set::of(&[
            Instantiated,
            InitializationMode,
            StepComplete,
            StepFailed,
            StepCanceled,
            Terminated,
            Error,
        ]),
        F::GetValues | F::GetDirectionalDerivative => Set::of(&[
            InitializationMode,
            StepComplete,
            StepFailed,
            StepCanceled,
            Terminated,
            Error,
        ]),
        F::SetValues | F::SetRealInputDerivatives => {
            Set::of(&[Instantiated, InitializationMode, StepComplete])
        }
        F::GetRealOutputDerivatives => {
            Set::of(&[StepComplete, StepFailed, StepCanceled, Terminated, Error])
        }
        F::DoStep => Set::of(&[StepComplete]),
        F::CancelStep => Set::of(&[StepInProgress]),
        F::GetStatus => Set::of(&[StepComplete, StepInProgress, StepFailed, Terminated]),
        // A Co-Simulation FMU has no Model Exchange states.
        F::ModelExchange => Set::EMPTY,
    }
}

/// Deviations from the table that the project documents (ARCHITECTURE.md, Decisions):
/// fmi2Terminate in Terminated may return fmi2OK, a no-op (masters send it twice).
pub const fn tolerated(f: F) -> Set {
    match f {
        F::Terminate => Set::of(&[Terminated]),
        _ => Set::EMPTY,
    }
}

/// Whether the standard lets `f` return fmi2Discard (section 2.1.3: the setters,
/// fmi2DoStep and the fmi2GetXXXStatus functions, for Co-Simulation).
pub const fn may_discard(f: F) -> bool {
    matches!(f, F::SetValues | F::DoStep | F::GetStatus)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn do_step_only_in_step_complete_and_nothing_in_fatal() {
        assert_eq!(allowed(F::DoStep), Set::one(StepComplete));
        for f in [
            F::SetDebugLogging,
            F::Reset,
            F::FmuState,
            F::GetValues,
            F::GetStatus,
        ] {
            assert!(!allowed(f).has(Fatal), "{f:?}");
        }
        assert!(!allowed(F::Terminate).has(Instantiated));
    }
}
