//! The exact solver: the nonlinear equations (1)–(2) with the pure-rolling force
//! eliminated (`docs/physics.md` §2), integrated by the Taylor method
//! ([`super::taylor`], `docs/physics.md` §13). The tests integrate the same equations
//! by DOP853 (`Dop853Oracle`), the independent check.
//!
//! State y = (x1, v1, x, ẋ) with x = x2 − x1: x is millimetres while x1 and x2 grow to
//! kilometres, and integrating x directly keeps its error independent of |x1|.

use super::dual::{Dual, Scalar};
use super::fundamental::{propagate, propagates_over_any_span, FundamentalMotion};
use super::params::{Derived, Initial, Params, Torque};
use super::series::{sign, LEN, RECIP};
use super::solver::Solve;
use super::taylor::{Pair, Taylor, TaylorSystem, Work};
use dop853::{IntegrationError, Tolerance};

/// Scale of the relative displacement for error control \[m\]: the GPE response is of
/// order millimetres for every plausible parameter set.
pub const X_SCALE: f64 = 1e-3;

/// Accelerations (x1'', x2'') at state y = (x1, v1, x, ẋ) and torque M: generic, so the
/// same formula gives values (f64) and derivatives ([`super::dual::Dual`]).
pub fn accelerations<S: Scalar>(p: &Params, d: &Derived, torque: S, y: &[S; 4]) -> (S, S) {
    let [x1, v1, x, xd] = *y;
    let v2 = v1 + xd;
    let x2 = x1 + x;
    let coupling = x * p.s + xd * p.k;
    // Drag opposes the motion: c·v|v| equals the paper's c·v² for v > 0.
    let a1 = (coupling - v1 * v1.abs() * p.c) / p.m1;
    let eccentric = v2 * v2 * (x2 / p.r).cos() * (p.m2 * p.e / (p.r * p.r));
    let a2 = (-coupling + eccentric + torque / p.r) / d.m2_eff;
    (a1, a2)
}

/// Contact force F = M/R − Θ x2''/R² (pure rolling).
pub fn contact_force<S: Scalar>(p: &Params, torque: S, a2: S) -> S {
    torque / p.r - a2 * (p.theta / (p.r * p.r))
}

/// One output of the motion (the fields of [`Outputs`]). The four state components
/// come first, each numbered as its component (x1, v1, x, ẋ): [`state_component`] is
/// then one comparison.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Motion {
    /// Bogie position.
    X1 = 0,
    /// Bogie speed.
    V1 = 1,
    /// x = x2 − x1.
    X = 2,
    /// ẋ.
    XDot = 3,
    /// The contact force F.
    F,
    /// Wheelset position.
    X2,
    /// Wheelset speed.
    V2,
    /// Wheel angular speed.
    WheelSpeed,
}

/// Output `m` of the exact model at state y and torque M.
pub fn output_at<S: Scalar>(p: &Params, d: &Derived, torque: S, y: &[S; 4], m: Motion) -> S {
    output_of(p, d, torque, |i| y[i], m)
}

/// Output `m` from the state's components `y(i)`, reading only those its formula
/// needs: only the contact force needs the accelerations (and the cosine of the wheel
/// angle), so an output read alone costs only its own formula.
#[inline(always)]
pub fn output_of<S: Scalar>(
    p: &Params,
    d: &Derived,
    torque: S,
    y: impl Fn(usize) -> S,
    m: Motion,
) -> S {
    if let Some(i) = state_component(m) {
        return y(i);
    }
    match m {
        Motion::F => force_at(p, d, torque, &[y(0), y(1), y(2), y(3)]),
        Motion::X2 => y(0) + y(2),
        Motion::V2 => y(1) + y(3),
        Motion::WheelSpeed => (y(1) + y(3)) / p.r,
        // (Answered above: `state_component` names these.)
        Motion::X | Motion::XDot | Motion::X1 | Motion::V1 => unreachable!("a state component"),
    }
}

/// The component of the state (x1, v1, x, ẋ) that output `m` is, if it is one.
#[inline(always)]
pub const fn state_component(m: Motion) -> Option<usize> {
    // (The discriminants of the components are their indices.)
    let i = m as usize;
    if i < 4 {
        Some(i)
    } else {
        None
    }
}

/// The contact force at state y and torque M: out of line, so that the other outputs'
/// formulas stay a few instructions where they are read.
#[inline(never)]
fn force_at<S: Scalar>(p: &Params, d: &Derived, torque: S, y: &[S; 4]) -> S {
    let (_, a2) = accelerations(p, d, torque, y);
    contact_force(p, torque, a2)
}

/// Every output of the exact model at state y and torque M (each by [`output_at`]).
pub fn outputs_at<S: Scalar>(p: &Params, d: &Derived, torque: S, y: &[S; 4]) -> Outputs<S> {
    let o = |m| output_at(p, d, torque, y, m);
    Outputs {
        x: o(Motion::X),
        x_dot: o(Motion::XDot),
        f: o(Motion::F),
        x1: o(Motion::X1),
        v1: o(Motion::V1),
        x2: o(Motion::X2),
        v2: o(Motion::V2),
        wheel_speed: o(Motion::WheelSpeed),
    }
}

/// k as f64 for k = 0 ..= MAX_ORDER: a load where the conversion takes two instructions.
const ORDERS: [f64; LEN] = {
    let mut o = [0.0; LEN];
    let mut k = 0;
    while k < LEN {
        o[k] = k as f64;
        k += 1;
    }
    o
};

/// The equations of motion over a communication step.
pub struct Equations<'a> {
    /// Parameters.
    pub p: &'a Params,
    /// Derived quantities of `p`.
    pub d: &'a Derived,
    /// Driving torque over the step.
    pub torque: Torque,
}

impl Equations<'_> {
    /// y' = f(t, y) on any [`Scalar`]: values (f64, for DOP853 and the output rates)
    /// and Taylor coefficients ([`super::series::Series`]) from one formula.
    pub fn rhs_of<S: Scalar>(&self, t: S, y: &[S; 4]) -> [S; 4] {
        let m = self.torque;
        // As `Torque::at`, term by term: the same bits for f64.
        let torque = if m.rate == 0.0 {
            S::cst(m.value)
        } else {
            (t - m.t0) * m.rate + m.value
        };
        let (a1, a2) = accelerations(self.p, self.d, torque, y);
        [y[1], a1, y[3], a2 - a1]
    }
}

impl TaylorSystem<4> for Equations<'_> {
    fn rhs<S: Scalar>(&self, t: S, y: &[S; 4]) -> [S; 4] {
        self.rhs_of(t, y)
    }
    /// The drag reads the sign of v1.
    fn sign_read(&self) -> Option<usize> {
        Some(1)
    }

    /// The recurrences of [`accelerations`], order k from orders 0 ..= k, keeping the
    /// series of v1 and v2, j·u_j of the wheel angle u = x2/R and v2², cos u (twice)
    /// and sin u in `work` as pairs: O(k) per order, the five sums in one loop of three
    /// packed products, instead of re-evaluating the right-hand side on series (the
    /// generic default, against which `hand_written_jet_equals_the_generic_one` checks
    /// this).
    #[inline(always)]
    fn rhs_coefficient(&self, t: f64, y: &[[f64; LEN]; 4], k: usize, work: &mut Work) -> [f64; 4] {
        let (p, d) = (self.p, self.d);
        // Every index below is at most k < LEN.
        let k = k.min(LEN - 1);
        let [x1, v1, x, xd] = y;
        // (v1, v2), (j·u_j, v2²), (cos u, cos u), (sin u, 0): each sum below
        // pairs a j-series with an (k−j)-series lane by lane.
        let [vv, js, cc, sn] = &mut work.pairs;
        let v2k = v1[k] + xd[k];
        // j·u_j for the angle u = x2/R: the factor both sin/cos sums take.
        let juk = ORDERS[k] * (x1[k] + x[k]) / p.r;
        vv[k] = Pair::new(v1[k], v2k);
        let (sq1, ecc) = if k == 0 {
            let sq2 = v2k * v2k;
            let (s, c) = libm::sincos((x1[0] + x[0]) / p.r);
            (js[0], cc[0], sn[0]) = (Pair::new(juk, sq2), Pair::new(c, c), Pair::new(s, 0.0));
            // Loop-invariant, but the compiler cannot tell (p might alias the jet):
            // computed once a step, read by the higher orders.
            // So is the drag's factor sign(v1)·c where v1 ≠ 0 (0 stands for "the sign
            // of v1's series, of its first nonzero coefficient, by order").
            let drag = match v1[0] {
                v if v > 0.0 => p.c,
                v if v < 0.0 => -p.c,
                _ => 0.0,
            };
            work.held = [p.m2 * p.e / (p.r * p.r), 0.0 / p.r, drag];
            (v1[0] * v1[0], sq2 * c)
        } else {
            // The five sums of order k in one pass over their inner terms j = 1 .. k−1,
            // each lane in the order of j: a² = Σ_j a_j a_{k−j} for v1 and v2,
            // k sin_k = Σ j u_j cos_{k−j}, (v2² cos)_k = Σ (v2²)_j cos_{k−j} and
            // k cos_k = −Σ j u_j sin_{k−j}.
            // From −0, which adding leaves every value as it is (the compiler drops
            // that addition; from +0 it may not, −0 + +0 being +0): the same sums but
            // for the sign of a zero.
            let (mut sq, mut se, mut dc) = (Pair::new(-0.0, -0.0), Pair::new(-0.0, -0.0), -0.0);
            for j in 1..k {
                let i = k - j;
                sq = sq.mul_add(vv[j], vv[i]);
                se = se.mul_add(js[j], cc[i]);
                dc += js[j].get()[0] * sn[i].get()[0];
            }
            // The end terms: j = 0 and j = k (j u_j vanishes at j = 0).
            let ([v10, v20], [_, sq20], [cs0, _]) = (vv[0].get(), js[0].get(), cc[0].get());
            let ([s1, s2], [ds, e]) = (sq.get(), se.get());
            let sq1 = s1 + 2.0 * v10 * v1[k];
            let sq2 = s2 + 2.0 * v20 * v2k;
            let inv = RECIP[k];
            let snk = (ds + juk * cs0) * inv;
            let csk = -(dc + juk * sn[0].get()[0]) * inv;
            (js[k], cc[k], sn[k]) = (
                Pair::new(juk, sq2),
                Pair::new(csk, csk),
                Pair::new(snk, 0.0),
            );
            (sq1, e + sq20 * csk + sq2 * cs0)
        };
        let [ecc_factor, zero_term, drag] = work.held;
        let torque_term = match k {
            0 => self.torque.at(t) / p.r,
            1 => self.torque.rate / p.r,
            _ => zero_term,
        };
        let coupling = x[k] * p.s + xd[k] * p.k;
        // sq1·(±c) is (sq1·(±1))·c bit for bit (the sign's product is exact).
        let drag = if drag == 0.0 {
            sign(&v1[..=k]) * p.c
        } else {
            drag
        };
        let a1 = (coupling - sq1 * drag) / p.m1;
        let eccentric = ecc * ecc_factor;
        let a2 = (-coupling + eccentric + torque_term) / d.m2_eff;
        [v1[k], a1, xd[k], a2 - a1]
    }
}

/// Every output of the model at one instant (values for `S = f64`, derivatives in the
/// `du` parts for `S = Dual`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Outputs<S = f64> {
    /// x = x2 − x1 \[m\].
    pub x: S,
    /// ẋ [m/s].
    pub x_dot: S,
    /// Contact force F \[N\].
    pub f: S,
    /// Bogie position \[m\].
    pub x1: S,
    /// Bogie speed [m/s].
    pub v1: S,
    /// Wheelset position \[m\].
    pub x2: S,
    /// Wheelset speed [m/s].
    pub v2: S,
    /// Wheel angular speed v2/R [rad/s].
    pub wheel_speed: S,
}

impl<S: Copy> Outputs<S> {
    /// The output `m`.
    pub fn get(&self, m: Motion) -> S {
        match m {
            Motion::X => self.x,
            Motion::XDot => self.x_dot,
            Motion::F => self.f,
            Motion::X1 => self.x1,
            Motion::V1 => self.v1,
            Motion::X2 => self.x2,
            Motion::V2 => self.v2,
            Motion::WheelSpeed => self.wheel_speed,
        }
    }
}

impl Outputs<Dual> {
    /// The derivatives (the dual parts).
    pub fn derivatives(&self) -> Outputs {
        let d = |s: Dual| s.du;
        Outputs {
            x: d(self.x),
            x_dot: d(self.x_dot),
            f: d(self.f),
            x1: d(self.x1),
            v1: d(self.v1),
            x2: d(self.x2),
            v2: d(self.v2),
            wheel_speed: d(self.wheel_speed),
        }
    }
}

/// y + ε ẏ: the state moving along `dy` (for time derivatives along the motion).
pub fn moving<const N: usize>(y: &[f64; N], dy: &[f64; N]) -> [Dual; N] {
    let mut out = [Dual::default(); N];
    for i in 0..N {
        out[i] = Dual::new(y[i], dy[i]);
    }
    out
}

/// The state held: every component constant (for partial derivatives by an input).
pub fn held<const N: usize>(y: &[f64; N]) -> [Dual; N] {
    y.map(Dual::cst)
}

/// The exact solver's state: plain data, copied whole into an FMU state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ExactSolver {
    /// (x1, v1, x, ẋ).
    pub y: [f64; 4],
    /// Integrator memory (last step size, counters).
    pub integrator: Taylor<4>,
    /// The fundamental motion driven by the same torque, integrated on its own (it is
    /// not part of the exact model; its own error control keeps y's steps unchanged),
    /// for the `v_fund` output and the resonance curve outputs that follow from it.
    pub fundamental: FundamentalMotion,
    /// `Some([t0, M])` while `fundamental` stands at t0 and the torque has been held at
    /// M since: its closed form ([`propagate`]) gives it at any later time when it is
    /// read, so steps under a held torque do not advance it (`v_fund` is evaluated
    /// lazily, and does not depend on how the run was split into steps).
    pub fundamental_since: Option<[f64; 2]>,
    /// The time the state stands at (where the last advance ended).
    pub time: f64,
    /// Whether the state is the pending Taylor step's polynomial at `time`, not yet
    /// evaluated into `y`: a communication point the pending step answers costs
    /// nothing until an output is read, and then only that output's components.
    pub lazy: bool,
}

/// Error control for (x1, v1, x, ẋ): x1 absolutely to rtol·R (its error is a wheel
/// phase error), the rest relative with the natural scales of the problem.
pub fn tolerance(p: &Params, d: &Derived, rtol: f64) -> Tolerance<4> {
    Tolerance {
        rtol,
        nominal: [p.r, d.v_res, X_SCALE, X_SCALE * d.omega],
        relative: [0.0, 1.0, 1.0, 1.0],
    }
}

impl ExactSolver {
    /// The solver at the initial state.
    pub fn new(p: &Params, init: &Initial) -> Self {
        let x2 = p.r * init.phi0;
        ExactSolver {
            y: [x2 - init.x0, init.v0, init.x0, init.xdot0],
            integrator: Taylor::default(),
            fundamental: FundamentalMotion::new(p, init),
            fundamental_since: None,
            time: 0.0,
            lazy: false,
        }
    }

    /// The state (x1, v1, x, ẋ) now.
    pub fn state(&self) -> [f64; 4] {
        self.integrator.state_of(&self.y, self.lazy, self.time)
    }

    /// Component `i` of the state now (bit for bit that of [`ExactSolver::state`]).
    #[inline(always)]
    pub fn component(&self, i: usize) -> f64 {
        self.integrator
            .component_of(&self.y, self.lazy, self.time, i)
    }

    /// The fundamental motion's (v, s) at time `t` (not before its own time), `None`
    /// where its closed form is not finite.
    fn fundamental_at(&self, p: &Params, d: &Derived, t: f64) -> Option<[f64; 2]> {
        let [v, s] = self.fundamental.y;
        match self.fundamental_since {
            None => Some([v, s]),
            Some([t0, m]) if t > t0 => {
                let (v, ds) = propagate(p, d, m, v, t - t0)?;
                (v.is_finite() && ds.is_finite()).then_some([v, s + ds])
            }
            Some(_) => Some([v, s]),
        }
    }
}

impl ExactSolver {
    /// [`ExactSolver::step_to`], its common case apart: the companion waiting on this
    /// held torque and the pending step used up ([`Taylor::runs_out`]), where the
    /// integrator goes on from that step's end ([`ExactSolver::go_on`]).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn step_from(
        &mut self,
        p: &Params,
        d: &Derived,
        torque: Torque,
        inputs: Option<[f64; 2]>,
        rtol: f64,
        t: &mut f64,
        t_end: f64,
    ) -> Result<(), IntegrationError> {
        if torque.rate == 0.0
            && matches!(self.fundamental_since, Some([_, m]) if m.to_bits() == torque.value.to_bits())
            && self.integrator.runs_out(inputs, *t, t_end)
        {
            return self.go_on(p, d, torque, rtol, t, t_end);
        }
        self.step_to(p, d, torque, inputs, rtol, t, t_end)
    }

    /// What [`ExactSolver::step_to`] does in [`ExactSolver::step_from`]'s common case,
    /// without its tests: the companion stays, and the integrator goes on from the end
    /// of its pending step (not reading `y`).
    #[inline(never)]
    fn go_on(
        &mut self,
        p: &Params,
        d: &Derived,
        torque: Torque,
        rtol: f64,
        t: &mut f64,
        t_end: f64,
    ) -> Result<(), IntegrationError> {
        let eq = Equations { p, d, torque };
        let r = self
            .integrator
            .go_on(&eq, t, &mut self.y, t_end, rtol, &tolerance(p, d, rtol));
        self.lazy = matches!(r, Ok(true));
        self.time = *t;
        r.map(|_| ())
    }

    /// [`Solve::advance`] past its common case: steps from `*t` to `t_end` (the
    /// companion brought along, the Taylor steps taken), out of line so that the
    /// common case stays a few comparisons.
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    fn step_to(
        &mut self,
        p: &Params,
        d: &Derived,
        torque: Torque,
        inputs: Option<[f64; 2]>,
        rtol: f64,
        t: &mut f64,
        t_end: f64,
    ) -> Result<(), IntegrationError> {
        // The companion waits while the torque is held, where its closed form holds
        // over any span.
        let held = torque.rate == 0.0;
        if let Some([_, m]) = self.fundamental_since {
            if !(held && m.to_bits() == torque.value.to_bits()) {
                // The held torque ends here: bring the companion to now.
                let y = self
                    .fundamental_at(p, d, *t)
                    .ok_or(IntegrationError::NonFinite { t: *t })?;
                self.fundamental.y = y;
                self.fundamental_since = None;
            }
        }
        let waits = self.fundamental_since.is_some()
            || (held && propagates_over_any_span(p, d, torque.value, self.fundamental.y[0]));
        let (t0, saved) = (*t, self.fundamental);
        if waits {
            if self.fundamental_since.is_none() {
                self.fundamental_since = Some([t0, torque.value]);
            }
        } else {
            // On failure both parts are left at the same time: the companion first (if
            // it fails, nothing has moved), then y, and the companion is re-run to
            // where y stopped if y fails.
            let mut tf = t0;
            if let Err(e) = self.fundamental.advance(p, d, torque, rtol, &mut tf, t_end) {
                self.fundamental = saved;
                return Err(e);
            }
        }
        let eq = Equations { p, d, torque };
        if self.integrator.answering(inputs, *t, t_end).is_some() {
            // Nothing to compute until an output is read.
            (self.lazy, self.time) = (true, t_end);
            *t = t_end;
            return Ok(());
        }
        // The state now, unless the integrator goes on from the end of its pending
        // step (and evaluates that itself); the state at the end is left to the
        // pending step where that answers it.
        if self.lazy && !self.integrator.runs_out(inputs, *t, t_end) {
            self.y = self.state();
        }
        let r = self.integrator.integrate_lazily(
            &eq,
            t,
            &mut self.y,
            t_end,
            rtol,
            &tolerance(p, d, rtol),
            inputs,
        );
        self.lazy = matches!(r, Ok(true));
        if r.is_err() && !waits {
            self.fundamental = saved;
            let mut tf = t0;
            // Reaching an earlier time than before cannot fail where it succeeded.
            let _ = self.fundamental.advance(p, d, torque, rtol, &mut tf, *t);
        }
        self.time = *t;
        r.map(|_| ())
    }
}

impl Solve for ExactSolver {
    /// A held torque (and the tolerance) keys the pending Taylor step: while they stay,
    /// its polynomial answers the next communication points.
    #[inline]
    fn advance_unanswered(
        &mut self,
        p: &Params,
        d: &Derived,
        torque: Torque,
        rtol: f64,
        t: &mut f64,
        t_end: f64,
    ) -> Result<(), IntegrationError> {
        self.step_from(p, d, torque, torque.held_key(rtol), rtol, t, t_end)
    }

    /// The common case of a run: the torque held, the companion waiting on it and the
    /// pending step answering this point. Nothing to compute.
    #[inline(always)]
    fn answer(&mut self, torque: Torque, rtol: f64, t: f64, t_end: f64) -> bool {
        let waiting_on_this =
            matches!(self.fundamental_since, Some([_, m]) if m.to_bits() == torque.value.to_bits());
        if waiting_on_this
            && self
                .integrator
                .answering(torque.held_key(rtol), t, t_end)
                .is_some()
        {
            (self.lazy, self.time) = (true, t_end);
            return true;
        }
        false
    }

    fn outputs(&self, p: &Params, d: &Derived, torque: impl Into<Torque>) -> Outputs {
        outputs_at(p, d, torque.into().value, &self.state())
    }

    #[inline(always)]
    fn output(&self, p: &Params, d: &Derived, torque: Torque, m: Motion) -> f64 {
        // A state component in place (one Horner sum); the other formulas by
        // `output_of`, through the same components.
        match state_component(m) {
            Some(i) => self.component(i),
            None => output_of(p, d, torque.value, |i| self.component(i), m),
        }
    }

    fn output_rates(&self, p: &Params, d: &Derived, torque: Torque) -> Outputs {
        let y = self.state();
        let dy = Equations { p, d, torque }.rhs_of(torque.t0, &y);
        let m = Dual::new(torque.value, torque.rate);
        outputs_at(p, d, m, &moving(&y, &dy)).derivatives()
    }

    fn torque_sensitivities(&self, p: &Params, d: &Derived, torque: Torque) -> Outputs {
        outputs_at(p, d, Dual::new(torque.value, 1.0), &held(&self.state())).derivatives()
    }

    fn fundamental_speed(&self, p: &Params, d: &Derived) -> f64 {
        self.fundamental_at(p, d, self.time)
            .map_or(f64::NAN, |[v, _]| v)
    }

    fn integrator(&self) -> &dyn std::fmt::Display {
        &self.integrator
    }
}

// Reference formulas in tests may use std's maths: only the models' own code must be
// bit-identical across platforms (see clippy.toml).
#[allow(clippy::disallowed_methods)]
#[cfg(test)]
mod tests {
    use super::*;
    use dop853::{Dop853, OdeSystem};

    impl OdeSystem<4> for Equations<'_> {
        fn rhs(&self, t: f64, y: &[f64; 4], dy: &mut [f64; 4]) {
            *dy = self.rhs_of(t, y);
        }
    }

    /// The exact equations integrated by DOP853 instead: the tests' independent check of
    /// the Taylor integrator (a different method on the same right-hand side).
    #[derive(Clone, Copy, Debug, Default, PartialEq)]
    struct Dop853Oracle {
        /// (x1, v1, x, ẋ).
        y: [f64; 4],
        /// Integrator memory.
        integrator: Dop853,
    }

    impl Dop853Oracle {
        /// At the initial state, as [`ExactSolver::new`].
        fn new(p: &Params, init: &Initial) -> Self {
            Dop853Oracle {
                y: ExactSolver::new(p, init).y,
                integrator: Dop853::default(),
            }
        }

        /// Advances from `t` to `t_end` (see [`Solve::advance`]).
        fn advance(
            &mut self,
            p: &Params,
            d: &Derived,
            torque: impl Into<Torque>,
            rtol: f64,
            t: &mut f64,
            t_end: f64,
        ) -> Result<(), IntegrationError> {
            let eq = Equations {
                p,
                d,
                torque: torque.into(),
            };
            self.integrator
                .integrate(&eq, t, &mut self.y, t_end, &tolerance(p, d, rtol))
        }
    }

    #[test]
    fn right_hand_side_by_hand() {
        // Hand-computed balance of forces at one state, independent of the code's
        // algebra: (x1, v1, x, ẋ) = (0.1, 10, 1e-3, 0.02), M = 1500.
        let p = Params::default();
        let d = p.derived();
        let eq = Equations {
            p: &p,
            d: &d,
            torque: 1500.0.into(),
        };
        let y = [0.1, 10.0, 1e-3, 0.02];
        let mut dy = [0.0; 4];
        OdeSystem::rhs(&eq, 0.0, &y, &mut dy);
        let spring = 5.0e6 * 1e-3 + 1.0e4 * 0.02; // 5200 N
        let a1 = (spring - 1.0 * 100.0) / 10_000.0;
        let v2: f64 = 10.02;
        let ecc = 1500.0 * 5e-4 / (0.43 * 0.43) * v2 * v2 * ((0.1 + 1e-3) / 0.43f64).cos();
        let a2 = (-spring + ecc + 1500.0 / 0.43) / (1500.0 + 300.0 / (0.43 * 0.43));
        assert_eq!(dy[0], 10.0);
        assert!((dy[1] - a1).abs() < 1e-12);
        assert_eq!(dy[2], 0.02);
        assert!((dy[3] - (a2 - a1)).abs() < 1e-12);
        // F from the rolling balance Θ x2''/R = M − F R.
        let f = contact_force(&p, 1500.0, a2);
        assert!((p.theta * a2 / p.r - (1500.0 - f * p.r)).abs() < 1e-9);
    }

    /// The default experiment's start (v0 = 1 m/s, M = 1500 N·m).
    fn start() -> (Params, Initial) {
        let init = Initial {
            v0: 1.0,
            x0: 0.0,
            xdot0: 0.0,
            phi0: 0.0,
        };
        (Params::default(), init)
    }

    /// max |x_Taylor − x_DOP853| over communication points k·h up to `t_stop`.
    fn taylor_against_dop853(rtol: f64, oracle_rtol: f64, h: f64, t_stop: f64) -> f64 {
        let (p, init) = start();
        let d = p.derived();
        let (mut a, mut b) = (ExactSolver::new(&p, &init), Dop853Oracle::new(&p, &init));
        let (mut ta, mut tb) = (0.0, 0.0);
        let mut max = 0.0f64;
        let n = (t_stop / h).round() as usize;
        for i in 1..=n {
            let t_end = i as f64 * h;
            a.advance(&p, &d, 1500.0, rtol, &mut ta, t_end).unwrap();
            b.advance(&p, &d, 1500.0, oracle_rtol, &mut tb, t_end)
                .unwrap();
            assert_eq!((ta, tb), (t_end, t_end));
            max = max.max((a.state()[2] - b.y[2]).abs());
        }
        max
    }

    /// The Taylor integrator and DOP853, two methods on one right-hand side, agree
    /// through the resonance passage of the default experiment (0–100 s, H = 5 ms) at
    /// tight tolerance, and the default tolerance stays within 1e-9 m of DOP853's
    /// tight solution.
    #[test]
    fn taylor_agrees_with_dop853_through_the_resonance() {
        let tight = taylor_against_dop853(1e-12, 1e-12, 0.005, 100.0);
        eprintln!("rtol 1e-12 both: max |dx| = {tight:e} m");
        assert!(tight < 1e-12, "{tight:e}");
        let default = taylor_against_dop853(1e-8, 1e-13, 0.005, 100.0);
        eprintln!("Taylor rtol 1e-8 vs DOP853 rtol 1e-13: max |dx| = {default:e} m");
        assert!(default < 1e-9, "{default:e}");
    }

    /// At T = 1000 s the wheel turns at about 137 rad/s: the step follows from the
    /// series, and the default tolerance stays within 1e-9 m.
    #[test]
    fn taylor_agrees_with_dop853_over_1000_s() {
        let err = taylor_against_dop853(1e-8, 1e-13, 0.05, 1000.0);
        eprintln!("T = 1000 s, H = 0.05 s: max |dx| = {err:e} m");
        assert!(err < 1e-9, "{err:e}");
    }

    /// The exact equations' own recurrences give the coefficients the generic
    /// right-hand side gives on series, at states with v1 > 0, v1 < 0, v1 = 0 and a
    /// torque ramp, to every order.
    #[test]
    fn hand_written_jet_equals_the_generic_one() {
        struct Generic<'a>(Equations<'a>);
        impl TaylorSystem<4> for Generic<'_> {
            fn rhs<S: Scalar>(&self, t: S, y: &[S; 4]) -> [S; 4] {
                self.0.rhs_of(t, y)
            }
        }
        let p = Params {
            c: 30.0,
            ..Params::default()
        };
        let d = p.derived();
        let states = [
            [3.0, 19.7, 1.2e-3, -0.03],
            [-1.0, -4.0, -2e-4, 0.05],
            [0.2, 0.0, 0.0, 0.0],
        ];
        for (n, y0) in states.iter().enumerate() {
            let torque = Torque {
                value: 1500.0,
                rate: if n == 1 { 300.0 } else { 0.0 },
                t0: 0.5,
            };
            let eq = Equations {
                p: &p,
                d: &d,
                torque,
            };
            let generic = Generic(Equations {
                p: &p,
                d: &d,
                torque,
            });
            let t = 0.7;
            let mut ys = y0.map(|v| {
                let mut c = [0.0; LEN];
                c[0] = v;
                c
            });
            let mut work = Work::default();
            for k in 0..16 {
                let a = eq.rhs_coefficient(t, &ys, k, &mut work);
                let b = generic.rhs_coefficient(t, &ys, k, &mut Work::default());
                for i in 0..4 {
                    let tol = 1e-13 * b[i].abs().max(1e-300) + 1e-300;
                    assert!(
                        (a[i] - b[i]).abs() <= tol,
                        "state {n} order {k} component {i}: {} vs {}",
                        a[i],
                        b[i]
                    );
                }
                for i in 0..4 {
                    ys[i][k + 1] = b[i] / (k + 1) as f64;
                }
            }
        }
    }
}
