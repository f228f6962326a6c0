//! The user's choice of solution: one type over the four solvers, so that the FMU
//! binding dispatches once and every solver offers the same operations.

use super::dual::Dual;
use super::exact::{ExactSolver, Outputs};
use super::fundamental::acceleration;
use super::params::{Derived, Initial, Params, Torque};
use super::perturbation::{self, Expansion, PerturbationSolver};
use super::steady::{self, SteadySolver};
use dop853::{Dop853, IntegrationError};

/// Which solution of the equations of motion to compute.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SolverKind {
    /// The nonlinear equations (1)–(2), integrated.
    Exact,
    /// The paper's first-order perturbation series (§4–5).
    Perturbation,
    /// Formula (17) along the fundamental motion.
    SteadyState,
    /// The first-order series about a fundamental motion corrected by the
    /// second-order eccentric force (`docs/physics.md` §7).
    PerturbationCorrected,
}

impl SolverKind {
    /// Refuses parameter sets for which this solution has no meaning (besides the
    /// physical ranges and relations that every solver needs).
    pub fn check(self, p: &Params) -> Result<(), String> {
        p.validate()?;
        p.check_relations()?;
        match self {
            SolverKind::Exact => Ok(()),
            SolverKind::Perturbation | SolverKind::PerturbationCorrected => perturbation::check(p),
            SolverKind::SteadyState => steady::check(p),
        }
    }
}

/// The state of the chosen solver: plain `Copy` data.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Solver {
    /// See [`SolverKind::Exact`].
    Exact(ExactSolver),
    /// See [`SolverKind::Perturbation`] and [`SolverKind::PerturbationCorrected`].
    Perturbation(PerturbationSolver),
    /// See [`SolverKind::SteadyState`].
    SteadyState(SteadySolver),
}

/// The outputs every solver gives: the motion, and the resonance-curve values at the
/// current fundamental speed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AllOutputs {
    /// The motion.
    pub motion: Outputs,
    /// Fundamental-motion speed [m/s].
    pub v_fund: f64,
    /// Formula (17)'s amplitude of x at `v_fund` [m].
    pub x_amplitude: f64,
    /// The contact-force amplitude that goes with it [N].
    pub f_amplitude: f64,
}

/// What every solver offers, in one signature style: the parameters and their derived
/// quantities, and the torque over the coming step (value, rate, start). [`Solver`]
/// dispatches each method once.
pub trait Solve {
    /// Advances from `t` to `t_end`. On failure the state and `t` are left at the last
    /// accepted step.
    fn advance(
        &mut self,
        p: &Params,
        d: &Derived,
        torque: impl Into<Torque>,
        rtol: f64,
        t: &mut f64,
        t_end: f64,
    ) -> Result<(), IntegrationError>;
    /// The motion outputs at the current state, for the torque at this instant.
    fn outputs(&self, p: &Params, d: &Derived, torque: impl Into<Torque>) -> Outputs;
    /// The time derivatives of the motion outputs at the current state: exact, by
    /// forward-mode differentiation of the output formulas along the motion.
    fn output_rates(&self, p: &Params, d: &Derived, torque: Torque) -> Outputs;
    /// The partial derivatives of the motion outputs by the torque value.
    fn torque_sensitivities(&self, p: &Params, d: &Derived, torque: Torque) -> Outputs;
    /// The fundamental motion's speed [m/s].
    fn fundamental_speed(&self, p: &Params, d: &Derived) -> f64;
    /// The fundamental motion's speed and acceleration [m/s, m/s²] at this torque.
    fn fundamental(&self, p: &Params, d: &Derived, torque: f64) -> (f64, f64) {
        let v = self.fundamental_speed(p, d);
        (v, acceleration(p, d, torque, v))
    }
    /// The integrator (its step-size memory and work counters).
    fn integrator(&self) -> &Dop853;
}

/// `$body` with `$s` bound to the solver inside each variant.
macro_rules! each {
    ($solver:expr, $s:ident => $body:expr) => {
        match $solver {
            Solver::Exact($s) => $body,
            Solver::Perturbation($s) => $body,
            Solver::SteadyState($s) => $body,
        }
    };
}

impl Solver {
    /// The solver of the given kind at the initial state.
    pub fn new(kind: SolverKind, p: &Params, init: &Initial) -> Self {
        match kind {
            SolverKind::Exact => Solver::Exact(ExactSolver::new(p, init)),
            SolverKind::Perturbation => {
                Solver::Perturbation(PerturbationSolver::new(p, init, Expansion::FirstOrder))
            }
            SolverKind::PerturbationCorrected => {
                Solver::Perturbation(PerturbationSolver::new(p, init, Expansion::Corrected))
            }
            SolverKind::SteadyState => Solver::SteadyState(SteadySolver::new(p, init)),
        }
    }

    /// Which solver this is.
    pub fn kind(&self) -> SolverKind {
        match self {
            Solver::Exact(_) => SolverKind::Exact,
            Solver::Perturbation(s) => match s.expansion {
                Expansion::FirstOrder => SolverKind::Perturbation,
                Expansion::Corrected => SolverKind::PerturbationCorrected,
            },
            Solver::SteadyState(_) => SolverKind::SteadyState,
        }
    }

    /// See [`Solve::advance`].
    pub fn advance(
        &mut self,
        p: &Params,
        d: &Derived,
        torque: impl Into<Torque>,
        rtol: f64,
        t: &mut f64,
        t_end: f64,
    ) -> Result<(), IntegrationError> {
        let torque = torque.into();
        each!(self, s => s.advance(p, d, torque, rtol, t, t_end))
    }

    /// Every output at the current state, for the torque value (and rate) `torque` at
    /// this instant: the motion, and formula (17) at the fundamental speed.
    pub fn outputs(&self, p: &Params, d: &Derived, torque: impl Into<Torque>) -> AllOutputs {
        let torque = torque.into();
        let motion = each!(self, s => s.outputs(p, d, torque));
        let v_fund = each!(self, s => s.fundamental_speed(p, d));
        AllOutputs {
            motion,
            v_fund,
            x_amplitude: steady::x_amplitude(p, d, v_fund),
            f_amplitude: steady::f_amplitude(p, d, v_fund),
        }
    }

    /// The time derivatives of every output at the current state (the resonance
    /// outputs along the fundamental motion).
    pub fn output_rates(&self, p: &Params, d: &Derived, torque: Torque) -> AllOutputs {
        let motion = each!(self, s => s.output_rates(p, d, torque));
        let (v_fund, a_fund) = each!(self, s => s.fundamental(p, d, torque.value));
        let v = Dual::new(v_fund, a_fund);
        AllOutputs {
            motion,
            v_fund: a_fund,
            x_amplitude: steady::x_amplitude(p, d, v).du,
            f_amplitude: steady::f_amplitude(p, d, v).du,
        }
    }

    /// The partial derivatives of every output by the torque M at the current state
    /// (the resonance outputs follow the fundamental speed, a state: zero).
    pub fn torque_sensitivities(&self, p: &Params, d: &Derived, torque: Torque) -> AllOutputs {
        AllOutputs {
            motion: each!(self, s => s.torque_sensitivities(p, d, torque)),
            ..Default::default()
        }
    }

    /// See [`Solve::integrator`].
    pub fn integrator(&self) -> &Dop853 {
        each!(self, s => s.integrator())
    }
}
