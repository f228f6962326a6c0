//! The user's choice of solution: one type over the four solvers, so that the FMU
//! binding dispatches once and every solver offers the same operations.

use super::creep::{self, ContactOutputs, ContactQuantity, CreepSolver};
use super::dual::Dual;
use super::exact::{ExactSolver, Motion, Outputs};
use super::fundamental::acceleration;
use super::params::{Derived, Initial, Params, Torque};
use super::perturbation::{self, Expansion, PerturbationSolver};
use super::steady::{self, SteadySolver};
use super::taylor::Taylor;
use dop853::{Dop853, IntegrationError};
use real_display::Short;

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
    /// Every solver.
    pub const ALL: [SolverKind; 4] = [
        SolverKind::Exact,
        SolverKind::Perturbation,
        SolverKind::SteadyState,
        SolverKind::PerturbationCorrected,
    ];

    /// The solver's code in a serialized state.
    pub fn code(self) -> u64 {
        match self {
            SolverKind::Exact => 1,
            SolverKind::Perturbation => 2,
            SolverKind::SteadyState => 3,
            SolverKind::PerturbationCorrected => 4,
        }
    }

    /// Refuses parameter sets for which this solution has no meaning (besides the
    /// physical ranges and relations that every solver needs).
    pub fn check(self, p: &Params) -> Result<(), String> {
        p.validate()?;
        p.check_relations()?;
        if self != SolverKind::Exact && p.extended() {
            let name = match self {
                SolverKind::Perturbation => "perturbation",
                SolverKind::SteadyState => "steadyState",
                _ => "perturbationCorrected",
            };
            return Err(format!(
                "solver = {name} is derived for pure rolling and the paper's eccentric term: under contact = {} and eccentricity = {} only the exact solver applies",
                p.contact.name(),
                p.eccentricity.name()
            ));
        }
        match self {
            SolverKind::Exact => creep::check(p),
            SolverKind::Perturbation | SolverKind::PerturbationCorrected => perturbation::check(p),
            SolverKind::SteadyState => steady::check(p),
        }
    }
}

/// The state of the chosen solver: plain `Copy` data (the exact solver's pending
/// Taylor step makes its variant the largest; boxing it would allocate in a step).
/// An explicit tag (`repr(u8)`): matching on the variant, as every step and output
/// read does, is one byte compared, not a niche decoded.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(u8)]
pub enum Solver {
    /// See [`SolverKind::Exact`].
    Exact(ExactSolver),
    /// See [`SolverKind::Perturbation`] and [`SolverKind::PerturbationCorrected`].
    Perturbation(PerturbationSolver),
    /// See [`SolverKind::SteadyState`].
    SteadyState(SteadySolver),
    /// [`SolverKind::Exact`] beyond the paper's model: creep contact or the Lagrangian
    /// eccentric term ([`super::creep`]).
    Creep(CreepSolver),
}

/// The creep solver's code in serialized words (after the four kinds').
const CREEP_CODE: u64 = 5;

/// The outputs every solver gives: the motion, and the resonance-curve values at the
/// current fundamental speed.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AllOutputs {
    /// The motion.
    pub motion: Outputs,
    /// Fundamental-motion speed [m/s].
    pub v_fund: f64,
    /// Formula (17)'s amplitude of x at `v_fund` \[m\].
    pub x_amplitude: f64,
    /// The contact-force amplitude that goes with it \[N\].
    pub f_amplitude: f64,
    /// Creepage, slip velocity and adhesion utilization.
    pub contact: ContactOutputs,
}

/// One output of every solver.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    /// A motion output.
    Motion(Motion),
    /// The fundamental-motion speed.
    VFund,
    /// Formula (17)'s amplitude of x at it.
    XAmplitude,
    /// The contact-force amplitude that goes with it.
    FAmplitude,
    /// A contact output.
    Contact(ContactQuantity),
}

impl AllOutputs {
    /// The output `q`.
    pub fn get(&self, q: Quantity) -> f64 {
        match q {
            Quantity::Motion(m) => self.motion.get(m),
            Quantity::VFund => self.v_fund,
            Quantity::XAmplitude => self.x_amplitude,
            Quantity::FAmplitude => self.f_amplitude,
            Quantity::Contact(c) => self.contact.get(c),
        }
    }
}

/// What every solver offers, in one signature style: the parameters and their derived
/// quantities, and the torque over the coming step (value, rate, start). [`Solver`]
/// dispatches each method once.
pub trait Solve {
    /// Advances from `t` to `t_end`. On failure the state and `t` are left at the last
    /// accepted step. The step [`Solve::answer`] says needs no computation is taken
    /// there; every other by [`Solve::advance_unanswered`].
    #[inline]
    fn advance(
        &mut self,
        p: &Params,
        d: &Derived,
        torque: impl Into<Torque>,
        rtol: f64,
        t: &mut f64,
        t_end: f64,
    ) -> Result<(), IntegrationError> {
        let torque = torque.into();
        if self.answer(torque, rtol, *t, t_end) {
            *t = t_end;
            return Ok(());
        }
        self.advance_unanswered(p, d, torque, rtol, t, t_end)
    }
    /// Whether the step from `t` to `t_end` under `torque` (held or ramped) and `rtol`
    /// needs no computation (the solver's kept step answers `t_end`, and the state is
    /// now lazily there): the common case of a run, tested apart so that it stays a
    /// few comparisons. By default, never.
    #[inline]
    fn answer(&mut self, torque: Torque, rtol: f64, t: f64, t_end: f64) -> bool {
        let _ = (torque, rtol, t, t_end);
        false
    }
    /// The step from `t` to `t_end` that [`Solve::answer`] has said no to (the caller
    /// tested the common case apart): what each solver computes. On failure as
    /// [`Solve::advance`].
    fn advance_unanswered(
        &mut self,
        p: &Params,
        d: &Derived,
        torque: Torque,
        rtol: f64,
        t: &mut f64,
        t_end: f64,
    ) -> Result<(), IntegrationError>;
    /// The motion outputs at the current state, for the torque at this instant (which
    /// only F follows directly: the other outputs are functions of the solver's state,
    /// the steady state's holding the torque of the step that ended here).
    fn outputs(&self, p: &Params, d: &Derived, torque: impl Into<Torque>) -> Outputs;
    /// The time derivatives of the motion outputs at the current state: exact, by
    /// forward-mode differentiation of the output formulas along the motion.
    fn output_rates(&self, p: &Params, d: &Derived, torque: Torque) -> Outputs;
    /// The partial derivatives of the motion outputs by the torque value.
    fn torque_sensitivities(&self, p: &Params, d: &Derived, torque: Torque) -> Outputs;
    /// One motion output at the current state: by default read off
    /// [`Solve::outputs`]; a solver whose outputs have separate formulas computes
    /// only the one asked for.
    fn output(&self, p: &Params, d: &Derived, torque: Torque, m: Motion) -> f64 {
        self.outputs(p, d, torque).get(m)
    }
    /// The fundamental motion's speed [m/s].
    fn fundamental_speed(&self, p: &Params, d: &Derived) -> f64;
    /// The fundamental motion's speed and acceleration [m/s, m/s²] at this torque.
    fn fundamental(&self, p: &Params, d: &Derived, torque: f64) -> (f64, f64) {
        let v = self.fundamental_speed(p, d);
        (v, acceleration(p, d, torque, v))
    }
    /// The integrator's memory and work counters, for the logSolver line.
    fn integrator(&self) -> &dyn std::fmt::Display;
}

/// `$body` with `$s` bound to the solver inside each variant.
macro_rules! each {
    ($solver:expr, $s:ident => $body:expr) => {
        match $solver {
            Solver::Exact($s) => $body,
            Solver::Perturbation($s) => $body,
            Solver::SteadyState($s) => $body,
            Solver::Creep($s) => $body,
        }
    };
}

impl Solver {
    /// The solver of the given kind at the initial state, under the torque `torque` at
    /// the start (what the steady state's motion belongs to until the first step).
    pub fn new(kind: SolverKind, p: &Params, init: &Initial, torque: impl Into<Torque>) -> Self {
        match kind {
            SolverKind::Exact if p.extended() => Solver::Creep(CreepSolver::new(p, init)),
            SolverKind::Exact => Solver::Exact(ExactSolver::new(p, init)),
            SolverKind::Perturbation => {
                Solver::Perturbation(PerturbationSolver::new(p, init, Expansion::FirstOrder))
            }
            SolverKind::PerturbationCorrected => {
                Solver::Perturbation(PerturbationSolver::new(p, init, Expansion::Corrected))
            }
            SolverKind::SteadyState => Solver::SteadyState(SteadySolver::new(p, init, torque)),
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
            Solver::Creep(_) => SolverKind::Exact,
        }
    }

    /// The code of this solver's state in serialized words: its kind's, and 5 for the
    /// creep solver.
    fn code(&self) -> u64 {
        match self {
            Solver::Creep(_) => CREEP_CODE,
            s => s.kind().code(),
        }
    }

    /// Whether this is the creep solver (which parameter sets with
    /// [`Params::extended`] need).
    pub fn is_creep(&self) -> bool {
        matches!(self, Solver::Creep(_))
    }

    /// The contact outputs: the creep solver's own; under pure rolling and the paper's
    /// term creepage and slip are 0 and the utilization is F / (Q μ0).
    fn contact(&self, p: &Params, d: &Derived, torque: Torque) -> ContactOutputs {
        match self {
            Solver::Creep(s) => s.contact_outputs(p, d, torque),
            s => ContactOutputs {
                adhesion_utilization: s.output(p, d, || torque, Quantity::Motion(Motion::F))
                    / p.law.limit(0.0),
                ..Default::default()
            },
        }
    }

    /// [`Solver::contact`]'s derivatives: by time (`by_time`) or by M.
    fn contact_derivatives(
        &self,
        p: &Params,
        d: &Derived,
        torque: Torque,
        by_time: bool,
    ) -> ContactOutputs {
        match (self, by_time) {
            (Solver::Creep(s), true) => s.contact_rates(p, d, torque),
            (Solver::Creep(s), false) => s.contact_sensitivities(p, d, torque),
            (s, by_time) => {
                let f = if by_time {
                    each!(s, s => s.output_rates(p, d, torque)).f
                } else {
                    each!(s, s => s.torque_sensitivities(p, d, torque)).f
                };
                ContactOutputs {
                    adhesion_utilization: f / p.law.limit(0.0),
                    ..Default::default()
                }
            }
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

    /// See [`Solve::advance_unanswered`] (inlined: the one caller's own step is out of
    /// line already).
    #[inline(always)]
    pub fn advance_unanswered(
        &mut self,
        p: &Params,
        d: &Derived,
        torque: Torque,
        rtol: f64,
        t: &mut f64,
        t_end: f64,
    ) -> Result<(), IntegrationError> {
        each!(self, s => s.advance_unanswered(p, d, torque, rtol, t, t_end))
    }

    /// See [`Solve::answer`].
    #[inline(always)]
    pub fn answer(&mut self, torque: Torque, rtol: f64, t: f64, t_end: f64) -> bool {
        each!(self, s => s.answer(torque, rtol, t, t_end))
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
            contact: self.contact(p, d, torque),
        }
    }

    /// Output `q` now, computed alone (bit for bit its value in [`Solver::outputs`]):
    /// what the FMU serves when an output is read.
    #[inline]
    ///
    /// The torque comes from `torque`, called only by the formulas that read it.
    pub fn output(&self, p: &Params, d: &Derived, torque: impl Fn() -> Torque, q: Quantity) -> f64 {
        // The common read of a run, a motion output of the exact solver, in a few
        // instructions; every other out of line.
        match (self, q) {
            (Solver::Exact(s), Quantity::Motion(m)) => s.output(p, d, torque(), m),
            _ => self.any_output(p, d, torque(), q),
        }
    }

    /// Output `m` of the motion whose [`super::exact::state_component`] is `i` (x1, v1,
    /// x, ẋ), bit for bit its [`Solver::output`], where the solver reads it off its
    /// state alone: the exact solver's component `i`, the perturbation series' sum of
    /// two; `None` under the other solvers. The common read of a run.
    #[inline(always)]
    pub fn state_output(&self, i: usize) -> Option<f64> {
        match self {
            Solver::Exact(s) => Some(s.component(i)),
            Solver::Perturbation(s) => Some(s.state_output(i)),
            _ => None,
        }
    }

    /// [`Solver::output`] for any solver and output.
    #[inline(always)]
    fn any_output(&self, p: &Params, d: &Derived, torque: Torque, q: Quantity) -> f64 {
        let v_fund = || each!(self, s => s.fundamental_speed(p, d));
        match q {
            Quantity::Motion(m) => each!(self, s => s.output(p, d, torque, m)),
            Quantity::VFund => v_fund(),
            Quantity::XAmplitude => steady::x_amplitude(p, d, v_fund()),
            Quantity::FAmplitude => steady::f_amplitude(p, d, v_fund()),
            Quantity::Contact(c) => self.contact(p, d, torque).get(c),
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
            contact: self.contact_derivatives(p, d, torque, true),
        }
    }

    /// The partial derivatives of every output by the torque M at the current state
    /// (the resonance outputs follow the fundamental speed, a state: zero).
    pub fn torque_sensitivities(&self, p: &Params, d: &Derived, torque: Torque) -> AllOutputs {
        AllOutputs {
            motion: each!(self, s => s.torque_sensitivities(p, d, torque)),
            contact: self.contact_derivatives(p, d, torque, false),
            ..Default::default()
        }
    }

    /// The solver's state as 64-bit words, for serialized FMU states: a code of its
    /// kind first (so that the words describe their own layout, whatever the `solver`
    /// variable says now), then each state vector by the bits of its reals and each
    /// integrator's memory ([`Dop853::to_words`], [`Taylor::to_words`]); the exact
    /// solver's since when its companion has waited (a flag, then time and torque) and
    /// the time its state stands at and whether that state is the pending step's there;
    /// the perturbation solver's time and lazy flag likewise (its input key is its
    /// integrator's); the steady state's held torque and rate.
    pub fn to_words(&self, out: &mut impl FnMut(u64)) {
        out(self.code());
        let ode = |y: &[f64], ig: [u64; 4], out: &mut dyn FnMut(u64)| {
            y.iter().for_each(|x| out(x.to_bits()));
            ig.into_iter().for_each(out);
        };
        match self {
            Solver::Exact(s) => {
                s.y.iter().for_each(|x| out(x.to_bits()));
                s.integrator.to_words(out);
                ode(&s.fundamental.y, s.fundamental.integrator.to_words(), out);
                out(s.fundamental_since.is_some() as u64);
                if let Some(w) = s.fundamental_since {
                    w.iter().for_each(|x| out(x.to_bits()));
                }
                out(s.time.to_bits());
                out(s.lazy as u64);
            }
            Solver::Perturbation(s) => {
                s.y.iter().for_each(|x| out(x.to_bits()));
                s.integrator.to_words(out);
                out(s.time.to_bits());
                out(s.lazy as u64);
            }
            Solver::SteadyState(s) => {
                ode(&s.motion.y, s.motion.integrator.to_words(), out);
                out(s.torque.to_bits());
                out(s.torque_rate.to_bits());
            }
            Solver::Creep(s) => {
                ode(&s.y, s.integrator.to_words(), out);
                ode(&s.fundamental.y, s.fundamental.integrator.to_words(), out);
            }
        }
    }

    /// Reads back [`Solver::to_words`], refusing an unknown kind, a real that is not
    /// finite and an integrator memory [`Dop853::from_words`] or [`Taylor::from_words`]
    /// refuses; `next` gives the
    /// words (its error, say "truncated", passes through), `invalid` makes an error of a
    /// refusal's message.
    pub fn from_words<E>(
        next: &mut impl FnMut() -> Result<u64, E>,
        invalid: impl Fn(String) -> E,
    ) -> Result<Solver, E> {
        let code = next()?;
        let reals = |y: &mut [f64], next: &mut dyn FnMut() -> Result<u64, E>| {
            for x in y.iter_mut() {
                *x = f64::from_bits(next()?);
                if !x.is_finite() {
                    return Err(invalid(format!("a solver state value is {}", Short(*x))));
                }
            }
            Ok(())
        };
        let dop853 = |next: &mut dyn FnMut() -> Result<u64, E>| {
            let mut w = [0u64; 4];
            for x in &mut w {
                *x = next()?;
            }
            Dop853::from_words(w).map_err(&invalid)
        };
        let ode = |y: &mut [f64], next: &mut dyn FnMut() -> Result<u64, E>| {
            reals(y, next)?;
            dop853(next)
        };
        // The time a Taylor solver's state stands at and whether it is the pending
        // step's polynomial there (which the pending step must then answer).
        let lazy_state = |answers: &dyn Fn(f64) -> bool,
                          next: &mut dyn FnMut() -> Result<u64, E>|
         -> Result<(f64, bool), E> {
            let mut time = [0.0; 1];
            reals(&mut time, next)?;
            let lazy = match next()? {
                0 => false,
                1 if answers(time[0]) => true,
                1 => {
                    return Err(invalid(format!(
                        "the state at t = {} is not the pending step's",
                        Short(time[0])
                    )))
                }
                f => return Err(invalid(format!("lazy-state flag {f}"))),
            };
            Ok((time[0], lazy))
        };
        if code == CREEP_CODE {
            let mut s = CreepSolver::default();
            s.integrator = ode(&mut s.y, next)?;
            s.fundamental.integrator = ode(&mut s.fundamental.y, next)?;
            return Ok(Solver::Creep(s));
        }
        let kind = SolverKind::ALL
            .into_iter()
            .find(|k| k.code() == code)
            .ok_or_else(|| invalid(format!("solver state code {code}")))?;
        Ok(match kind {
            SolverKind::Exact => {
                let mut s = ExactSolver::default();
                reals(&mut s.y, next)?;
                s.integrator = Taylor::from_words(next, &invalid)?;
                s.fundamental.integrator = ode(&mut s.fundamental.y, next)?;
                s.fundamental_since = match next()? {
                    0 => None,
                    1 => {
                        let mut w = [0.0; 2];
                        reals(&mut w, next)?;
                        Some(w)
                    }
                    f => return Err(invalid(format!("fundamental-motion flag {f}"))),
                };
                (s.time, s.lazy) = lazy_state(&|t| s.integrator.answering_time(t), next)?;
                Solver::Exact(s)
            }
            SolverKind::Perturbation | SolverKind::PerturbationCorrected => {
                let mut s = PerturbationSolver {
                    y: [0.0; perturbation::N],
                    integrator: Taylor::default(),
                    expansion: if kind == SolverKind::Perturbation {
                        Expansion::FirstOrder
                    } else {
                        Expansion::Corrected
                    },
                    time: 0.0,
                    lazy: false,
                };
                reals(&mut s.y, next)?;
                s.integrator = Taylor::from_words(next, &invalid)?;
                (s.time, s.lazy) = lazy_state(&|t| s.integrator.answering_time(t), next)?;
                Solver::Perturbation(s)
            }
            SolverKind::SteadyState => {
                let mut s = SteadySolver::default();
                s.motion.integrator = ode(&mut s.motion.y, next)?;
                let mut held = [0.0; 2];
                reals(&mut held, next)?;
                [s.torque, s.torque_rate] = held;
                Solver::SteadyState(s)
            }
        })
    }

    /// See [`Solve::integrator`].
    pub fn integrator(&self) -> &dyn std::fmt::Display {
        each!(self, s => s.integrator())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn words(s: &Solver) -> Vec<u64> {
        let mut w = Vec::new();
        s.to_words(&mut |x| w.push(x));
        w
    }

    fn read(w: &[u64]) -> Result<Solver, String> {
        let mut it = w.iter().copied();
        Solver::from_words(&mut || it.next().ok_or("truncated".to_string()), |m| m)
    }

    /// Each solver reads back as itself (after some steps), and the words refuse what
    /// no solver wrote: an unknown kind, a NaN, too few words.
    #[test]
    fn words_round_trip_and_refuse_what_no_solver_wrote() {
        let p = Params::default();
        let d = p.derived();
        let init = Initial {
            v0: 5.0,
            x0: 1e-4,
            xdot0: 0.0,
            phi0: 0.2,
        };
        for kind in SolverKind::ALL {
            let mut s = Solver::new(kind, &p, &init, 1500.0);
            let mut t = 0.0;
            s.advance(&p, &d, 1500.0, 1e-8, &mut t, 0.5).unwrap();
            // A second step with the same torque leaves the exact solver a pending step.
            s.advance(&p, &d, 1500.0, 1e-8, &mut t, 0.55).unwrap();
            let w = words(&s);
            assert_eq!(read(&w).unwrap(), s, "{kind:?}");
            assert!(read(&w[..w.len() - 1]).unwrap_err().contains("truncated"));
            let mut bad = w.clone();
            bad[1] = f64::NAN.to_bits();
            assert!(read(&bad).unwrap_err().contains("NaN"), "{kind:?}");
        }
        assert!(read(&[9]).unwrap_err().contains("solver state code 9"));
    }

    /// A perturbation solver's state the pending Taylor step answers (lazy) reads back
    /// as itself and goes on bit for bit as the original; a lazy flag whose time the
    /// pending step does not answer is refused.
    #[test]
    fn a_lazy_perturbation_state_round_trips_and_continues_bit_for_bit() {
        let p = Params::default();
        let d = p.derived();
        let init = Initial {
            v0: 5.0,
            x0: 1e-4,
            xdot0: 0.0,
            phi0: 0.2,
        };
        for kind in [SolverKind::Perturbation, SolverKind::PerturbationCorrected] {
            let mut s = Solver::new(kind, &p, &init, 1500.0);
            let mut t = 0.0;
            for t_end in [0.5, 0.505, 0.51] {
                s.advance(&p, &d, 1500.0, 1e-8, &mut t, t_end).unwrap();
            }
            let Solver::Perturbation(ps) = &s else {
                panic!("{kind:?}")
            };
            assert!(ps.lazy, "{kind:?}: the last point is answered lazily");
            let w = words(&s);
            let mut back = read(&w).unwrap();
            assert_eq!(back, s, "{kind:?}");
            let (mut ta, mut tb) = (t, t);
            for i in 1..=40 {
                let t_end = 0.51 + 0.005 * i as f64;
                s.advance(&p, &d, 1500.0, 1e-8, &mut ta, t_end).unwrap();
                back.advance(&p, &d, 1500.0, 1e-8, &mut tb, t_end).unwrap();
                let (a, b) = (s.outputs(&p, &d, 1500.0), back.outputs(&p, &d, 1500.0));
                assert_eq!(a.motion.x.to_bits(), b.motion.x.to_bits(), "{kind:?}");
                assert_eq!(a.motion.f.to_bits(), b.motion.f.to_bits(), "{kind:?}");
            }
            // The time is the second word from the end, the lazy flag the last.
            let mut bad = w.clone();
            let n = bad.len();
            bad[n - 2] = 1e3f64.to_bits();
            assert!(read(&bad).unwrap_err().contains("pending step"), "{kind:?}");
        }
    }

    /// Every output read alone ([`Solver::output`], what the FMU serves) is bit for bit
    /// its value among all outputs ([`Solver::outputs`]), for every solver, the exact
    /// solver's creep variant included, at a point a pending step answers (lazy state)
    /// and at one it landed on, under a held and a ramped torque.
    #[test]
    fn an_output_read_alone_is_its_value_among_all() {
        use crate::model::creep::ContactQuantity::*;
        use Motion::*;
        let quantities = [X, XDot, F, X1, V1, X2, V2, WheelSpeed]
            .map(Quantity::Motion)
            .into_iter()
            .chain([Quantity::VFund, Quantity::XAmplitude, Quantity::FAmplitude])
            .chain([Creepage, SlipVelocity, AdhesionUtilization].map(Quantity::Contact));
        let quantities: Vec<Quantity> = quantities.collect();
        let init = Initial {
            v0: 5.0,
            x0: 1e-4,
            xdot0: 0.0,
            phi0: 0.2,
        };
        let creep = Params {
            contact: crate::model::contact::Contact::Creep,
            ..Params::default()
        };
        for p in [Params::default(), creep] {
            let d = p.derived();
            for kind in SolverKind::ALL {
                if kind.check(&p).is_err() {
                    continue;
                }
                let mut s = Solver::new(kind, &p, &init, 1500.0);
                let mut t = 0.0;
                for (t_end, torque) in [
                    (0.5, Torque::constant(1500.0)),
                    (0.501, Torque::constant(1500.0)),
                    (0.502, Torque::constant(1500.0)),
                    (
                        0.6,
                        Torque {
                            value: 1500.0,
                            rate: 40.0,
                            t0: 0.502,
                        },
                    ),
                ] {
                    s.advance(&p, &d, torque, 1e-8, &mut t, t_end).unwrap();
                    let now = Torque { t0: t, ..torque };
                    let all = s.outputs(&p, &d, now);
                    for &q in &quantities {
                        let (alone, among) = (s.output(&p, &d, || now, q), all.get(q));
                        assert_eq!(
                            alone.to_bits(),
                            among.to_bits(),
                            "{kind:?}, {:?}, t = {t}: {q:?} alone {alone}, among all {among}",
                            p.contact
                        );
                    }
                    // The common read (a state component's output) likewise.
                    for m in [X, XDot, F, X1, V1, X2, V2, WheelSpeed] {
                        let among = all.get(Quantity::Motion(m));
                        let read =
                            crate::model::exact::state_component(m).and_then(|i| s.state_output(i));
                        if let Some(alone) = read {
                            assert_eq!(
                                alone.to_bits(),
                                among.to_bits(),
                                "{kind:?}, t = {t}: {m:?} by state_output {alone}, among all {among}"
                            );
                        }
                    }
                    let served = [X, XDot, X1, V1].map(|m| {
                        crate::model::exact::state_component(m).and_then(|i| s.state_output(i))
                    });
                    let expected = matches!(s, Solver::Exact(_) | Solver::Perturbation(_));
                    assert!(served.iter().all(|v| v.is_some() == expected), "{kind:?}");
                }
            }
        }
    }
}
