//! The first-order perturbation solution of the paper's §4–5, with its corrections,
//! integrated as one augmented linear ODE system by the Taylor method ([`super::taylor`],
//! as the exact solver; the tests integrate it by DOP853 too, `Dop853Oracle`, the
//! independent check); and the same expansion about a fundamental motion corrected by
//! the second-order eccentric force, which stays in phase through the resonance passage.
//! Derivations: `docs/physics.md` §6 (the series) and §7 (the corrected expansion).
//!
//! In short: x = u0 + w and x1 = u10 + w1, where (u0, u10) is the zeroth order driven by
//! the fundamental motion and w = ε u1 + δ u2, w1 = ε u11 + δ u12 are the first-order
//! corrections carried summed (the equations are linear in them and only their sums are
//! output). Eight states:
//!
//! | index | state | | index | state |
//! |---|---|---|---|---|
//! | 0 | u0 | | 4 | w = ε u1 + δ u2 |
//! | 1 | u0' | | 5 | w' |
//! | 2 | u10 | | 6 | w1 = ε u11 + δ u12 |
//! | 3 | u10' | | 7 | w1' |
//!
//! u20 = u10 + u0, x2 = x1 + x. The fundamental motion needs no state: with the corrected
//! κ2 the zeroth-order centre of mass moves with it, v = u10' + μ2 u0'
//! (`docs/physics.md` §6.2). F uses x2'' to first order (`docs/physics.md` §6.3).
//! [`Expansion::Corrected`] adds the second-order eccentric force g2, computed from this
//! state, to the force that drives the fundamental motion (`docs/physics.md` §7).

use super::dual::{Dual, Scalar};
use super::exact::{contact_force, held, moving, Motion, Outputs, X_SCALE};
use super::fundamental::acceleration;
use super::params::{Derived, Initial, Params, Torque};
use super::series::{sign, LEN, RECIP};
use super::solver::Solve;
use super::taylor::{Pair, Taylor, TaylorSystem, Work};
use dop853::{same_key, IntegrationError, Tolerance};
use real_display::Short;

/// Number of states of the augmented system.
pub const N: usize = 8;

/// Index of u0.
pub const U0: usize = 0;
/// Index of u0'.
pub const U0D: usize = 1;
/// Index of u10.
pub const U10: usize = 2;
/// Index of u10'.
pub const U10D: usize = 3;
/// Index of w = ε u1 + δ u2.
pub const W: usize = 4;
/// Index of w'.
pub const WD: usize = 5;
/// Index of w1 = ε u11 + δ u12.
pub const W1: usize = 6;
/// Index of w1'.
pub const W1D: usize = 7;

/// Which expansion the solver computes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Expansion {
    /// The paper's first-order solution.
    FirstOrder,
    /// The first-order solution about a fundamental motion that carries the
    /// second-order eccentric force g2 (`docs/physics.md` §7).
    Corrected,
}

/// Refuses parameter sets for which the paper's expansion has no meaning: besides the
/// physical ranges of [`Params::validate`], the oscillator of (11)–(13) must be
/// underdamped, λ² = 4ω² − κ² > 0 (Step 1's kernel is built on sin(λt/2)).
pub fn check(p: &Params) -> Result<(), String> {
    p.validate()?;
    let d = p.derived();
    if d.lambda_sq > 0.0 && d.lambda_sq.is_finite() {
        Ok(())
    } else {
        Err(format!(
            "the perturbation solution needs an underdamped system, but lambda^2 = 4 omega^2 - kappa^2 = {} s^-2 <= 0 \
             (kappa = k/m1 + k/m2* = {} s^-1 >= 2 omega = {} s^-1): the expansion of the paper has no meaning for \
             these parameters; reduce the damping k or use the exact solver",
            Short(d.lambda_sq),
            Short(d.kappa),
            Short(2.0 * d.omega)
        ))
    }
}

/// The formulas of the expansion, generic over [`Scalar`] so that the same code gives
/// the outputs' values and their exact derivatives.
#[derive(Clone, Copy)]
pub struct Series<'a> {
    /// Parameters.
    pub p: &'a Params,
    /// Derived quantities of `p`.
    pub d: &'a Derived,
    /// Which expansion.
    pub expansion: Expansion,
}

impl Series<'_> {
    /// (ω/ω1)² = 1 + m1/m2*.
    fn omega_ratio_sq(&self) -> f64 {
        self.d.omega_sq / self.d.omega1_sq
    }

    /// Fundamental speed v = u10' + μ2 u0' (`docs/physics.md` §6.2).
    pub fn fundamental_speed<S: Scalar>(&self, y: &[S; N]) -> S {
        y[U10D] + y[U0D] * (self.d.m2_eff / self.d.total_mass)
    }

    /// Eccentric forcing of the first order, (ε/R) u20'² cos(u20/R), and the second-order
    /// term g2 of the corrected expansion (0 for the first order), both per unit m2*.
    fn eccentric<S: Scalar>(&self, y: &[S; N]) -> (S, S) {
        let r = self.p.r;
        let eps_r = self.d.epsilon / r;
        let u20 = y[U10] + y[U0];
        let u20d = y[U10D] + y[U0D];
        let (sin, cos) = (u20 / r).sin_cos();
        let first = u20d * u20d * cos * eps_r;
        let second = match self.expansion {
            Expansion::FirstOrder => S::cst(0.0),
            Expansion::Corrected => {
                let w2 = y[W1] + y[W];
                let w2d = y[W1D] + y[WD];
                u20d * (w2d * cos * 2.0 - u20d * w2 / r * sin) * eps_r
            }
        };
        (first, second)
    }

    /// Everything the right-hand side and the outputs share: the fundamental speed v,
    /// acceleration a (corrected if so chosen), and the first-order eccentric forcing.
    fn common<S: Scalar>(&self, torque: S, y: &[S; N]) -> (S, S, S) {
        let (p, d) = (self.p, self.d);
        let v = self.fundamental_speed(y);
        let (first, second) = self.eccentric(y);
        let a = acceleration(p, d, torque, v) + second * (d.m2_eff / d.total_mass);
        (v, a, first)
    }

    /// Wheelset acceleration x2'' to first order (`docs/physics.md` §6.3).
    pub fn wheelset_acceleration<S: Scalar>(&self, torque: S, y: &[S; N]) -> S {
        let (p, d) = (self.p, self.d);
        let (v, a, eccentric) = self.common(torque, y);
        let x = y[U0] + y[W];
        let xd = y[U0D] + y[WD];
        a * self.omega_ratio_sq() - xd * d.kappa2 - x * d.omega2_sq
            + v * v.abs() * (d.delta / p.r * (d.omega2_sq / d.omega1_sq))
            + eccentric
    }

    /// The outputs x = u0 + w, x1 = u10 + w1, x2 = x1 + x, their rates, and
    /// F = M/R − Θ x2''/R² with x2'' to first order.
    pub fn outputs<S: Scalar>(&self, torque: S, y: &[S; N]) -> Outputs<S> {
        let o = |m| self.output_of(torque, |i| y[i], m);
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

    /// Output `m` from the state's components `y(i)`, reading only those its formula
    /// needs (all of them only for F).
    #[inline]
    pub fn output_of<S: Scalar>(&self, torque: S, y: impl Fn(usize) -> S, m: Motion) -> S {
        let x = || y(U0) + y(W);
        let x_dot = || y(U0D) + y(WD);
        let x1 = || y(U10) + y(W1);
        let v1 = || y(U10D) + y(W1D);
        match m {
            Motion::X => x(),
            Motion::XDot => x_dot(),
            Motion::F => {
                let all = [0, 1, 2, 3, 4, 5, 6, 7].map(&y);
                contact_force(self.p, torque, self.wheelset_acceleration(torque, &all))
            }
            Motion::X1 => x1(),
            Motion::V1 => v1(),
            Motion::X2 => x1() + x(),
            Motion::V2 => v1() + x_dot(),
            Motion::WheelSpeed => (v1() + x_dot()) / self.p.r,
        }
    }
}

/// The augmented perturbation system over a communication step.
pub struct Equations<'a> {
    /// The formulas.
    pub series: Series<'a>,
    /// Driving torque over the step.
    pub torque: Torque,
    /// The hand-written jet's constants.
    factors: Factors,
}

/// The constants of the hand-written jet, computed once a call and held by value: the
/// jet reads them at every order, and through `Series`' references the compiler could
/// not keep them in registers (the parameters might alias the jet, for all it knows).
/// Each as the generic formula computes it: the same bits.
#[derive(Clone, Copy)]
struct Factors {
    r: f64,
    c: f64,
    total_mass: f64,
    /// μ2 = m2*/(m1 + m2*).
    mu2: f64,
    /// ε/R.
    eps_r: f64,
    /// δ/R, the bogie's drag.
    drag_bogie: f64,
    /// δ/R (ω2/ω1)², the wheelset's drag.
    drag_wheel: f64,
    /// (ω/ω1)².
    ratio: f64,
    kappa: f64,
    omega_sq: f64,
    kappa1: f64,
    omega1_sq: f64,
}

impl<'a> Equations<'a> {
    /// The system of the formulas `series` under `torque`.
    pub fn new(series: Series<'a>, torque: Torque) -> Self {
        let (p, d) = (series.p, series.d);
        let factors = Factors {
            r: p.r,
            c: p.c,
            total_mass: d.total_mass,
            mu2: d.m2_eff / d.total_mass,
            eps_r: d.epsilon / p.r,
            drag_bogie: d.delta / p.r,
            drag_wheel: d.delta / p.r * (d.omega2_sq / d.omega1_sq),
            ratio: series.omega_ratio_sq(),
            kappa: d.kappa,
            omega_sq: d.omega_sq,
            kappa1: d.kappa1,
            omega1_sq: d.omega1_sq,
        };
        Equations {
            series,
            torque,
            factors,
        }
    }
}

impl Equations<'_> {
    /// y' = f(t, y) on any [`Scalar`]: values (f64, for the output rates and the tests'
    /// DOP853) and Taylor coefficients ([`super::series::Series`]) from one formula.
    pub fn rhs_of<S: Scalar>(&self, t: S, y: &[S; N]) -> [S; N] {
        let sr = &self.series;
        let (p, d) = (sr.p, sr.d);
        let m = self.torque;
        // As `Torque::at`, term by term: the same bits for f64.
        let torque = if m.rate == 0.0 {
            S::cst(m.value)
        } else {
            (t - m.t0) * m.rate + m.value
        };
        let (v, a, eccentric) = sr.common(torque, y);
        let u10d = y[U10D];
        let drag_bogie = u10d * u10d.abs() * (d.delta / p.r);
        let drag_wheel = v * v.abs() * (d.delta / p.r * (d.omega2_sq / d.omega1_sq));
        [
            y[U0D],
            a * sr.omega_ratio_sq() - y[U0D] * d.kappa - y[U0] * d.omega_sq,
            u10d,
            y[U0D] * d.kappa1 + y[U0] * d.omega1_sq,
            y[WD],
            eccentric + drag_bogie + drag_wheel - y[WD] * d.kappa - y[W] * d.omega_sq,
            y[W1D],
            y[WD] * d.kappa1 + y[W] * d.omega1_sq - drag_bogie,
        ]
    }

    /// The hand-written jet of [`TaylorSystem::rhs_coefficient`], for one expansion
    /// (`CORRECTED`: with g2), so that the first order's loop carries none of g2's sums.
    ///
    /// `work` keeps, interleaved, (u20', v), (j·θ_j, u20'²), (cos θ, sin θ) and, for g2,
    /// (u20'·w2', u20'²·w2) for the wheel angle θ = u20/R, w2 = w1 + w; `work.held` the
    /// signs of u10' and v (0: read from their series at every order, where order 0
    /// is 0).
    #[inline(always)]
    fn jet<const CORRECTED: bool>(
        &self,
        t: f64,
        y: &[[f64; LEN]; N],
        k: usize,
        work: &mut Work,
    ) -> [f64; N] {
        let f = &self.factors;
        // Every index below is at most k < LEN.
        let k = k.min(LEN - 1);
        let mu2 = f.mu2;
        let [x, jp, cs, ab] = &mut work.pairs;
        let u20dk = y[U10D][k] + y[U0D][k];
        let vk = y[U10D][k] + y[U0D][k] * mu2;
        let w2 = |j: usize| y[W1][j] + y[W][j];
        let w2d = |j: usize| y[W1D][j] + y[WD][j];
        // j·θ_j: the factor of both sin/cos sums.
        let jtk = k as f64 * (y[U10][k] + y[U0][k]) / f.r;
        x[k] = Pair::new(u20dk, vk);
        // (v², u10'², u20'² cos θ, [u20'·w2' cos θ, u20'²·w2 sin θ]) of order k.
        let (v2k, u2k, pck, acbs) = if k == 0 {
            let (sn, c) = libm::sincos((y[U10][0] + y[U0][0]) / f.r);
            let pk = u20dk * u20dk;
            jp[0] = Pair::new(jtk, pk);
            cs[0] = Pair::new(c, sn);
            // Order 0's signs hold for the step where they are not 0 (a step ends at a
            // zero of either: `sign_read`, `sign_read_of_sum`).
            let of = |a: f64| match a {
                a if a > 0.0 => 1.0,
                a if a < 0.0 => -1.0,
                _ => 0.0,
            };
            work.held = [of(y[U10D][0]), of(vk), 0.0];
            let (a, b) = (u20dk * w2d(0), pk * w2(0));
            if CORRECTED {
                ab[0] = Pair::new(a, b);
            }
            let u10d0 = y[U10D][0];
            (vk * vk, u10d0 * u10d0, pk * c, [a * c, b * sn])
        } else {
            // The sums of order k over their inner terms j = 1 .. k−1, each in the
            // order of j: (u20'², v²), (k sin_k, (u20'² cos)_k) with k sin_k =
            // Σ j θ_j cos_{k−j}, k cos_k = −Σ j θ_j sin_{k−j}, u10'²; for g2
            // (u20'·w2', u20'²·w2) and their products by (cos, sin).
            // From −0, as in the exact jet: adding it leaves every value as it is, and
            // the compiler drops that addition.
            let z = Pair::new(-0.0, -0.0);
            let (mut sq, mut sp, mut dc, mut uu) = (z, z, -0.0, -0.0);
            let (mut abk, mut abcs) = (z, z);
            let u10d = &y[U10D];
            for j in 1..k {
                let i = k - j;
                sq = sq.mul_add(x[j], x[i]);
                let [ci, si] = cs[i].get();
                sp = sp.mul_add(jp[j], Pair::new(ci, ci));
                dc += jp[j].get()[0] * si;
                uu += u10d[j] * u10d[i];
                if CORRECTED {
                    let [u20dj, _] = x[j].get();
                    let [_, pj] = jp[j].get();
                    abk = abk.mul_add(Pair::new(u20dj, pj), Pair::new(w2d(i), w2(i)));
                    abcs = abcs.mul_add(ab[j], cs[i]);
                }
            }
            // The end terms: j = 0 and j = k (j θ_j vanishes at j = 0).
            let ([u20d0, v0], [_, p0], [c0, s0]) = (x[0].get(), jp[0].get(), cs[0].get());
            let ([s1, s2], [ds, e]) = (sq.get(), sp.get());
            let pk = s1 + 2.0 * u20d0 * u20dk;
            let v2k = s2 + 2.0 * v0 * vk;
            let u2k = uu + 2.0 * u10d[0] * u10d[k];
            let inv = RECIP[k];
            let snk = (ds + jtk * c0) * inv;
            let csk = -(dc + jtk * s0) * inv;
            jp[k] = Pair::new(jtk, pk);
            cs[k] = Pair::new(csk, snk);
            let mut acbs = [0.0; 2];
            if CORRECTED {
                let [a, b] = abk.get();
                let ak = a + u20d0 * w2d(k) + u20dk * w2d(0);
                let bk = b + p0 * w2(k) + pk * w2(0);
                ab[k] = Pair::new(ak, bk);
                let ([a0, b0], [ac, bs]) = (ab[0].get(), abcs.get());
                acbs = [ac + a0 * csk + ak * c0, bs + b0 * snk + bk * s0];
            }
            (v2k, u2k, e + p0 * csk + pk * c0, acbs)
        };
        // |a| = sign·a where the sign holds; else the sign of the series (its first
        // nonzero coefficient), as `Series::abs`.
        let [su, sv, _] = work.held;
        let su = if su == 0.0 { sign(&y[U10D][..=k]) } else { su };
        let sv = if sv == 0.0 {
            let mut v = [0.0; LEN];
            for (j, vj) in v.iter_mut().enumerate().take(k + 1) {
                *vj = y[U10D][j] + y[U0D][j] * mu2;
            }
            sign(&v[..=k])
        } else {
            sv
        };
        let torque_term = match k {
            0 => self.torque.at(t),
            1 => self.torque.rate,
            _ => 0.0,
        };
        let eps_r = f.eps_r;
        let first = pck * eps_r;
        let second = if CORRECTED {
            (acbs[0] * 2.0 - acbs[1] / f.r) * eps_r
        } else {
            0.0
        };
        let acc = (torque_term / f.r - v2k * sv * f.c) / f.total_mass;
        let a = acc + second * mu2;
        let drag_bogie = u2k * su * f.drag_bogie;
        let drag_wheel = v2k * sv * f.drag_wheel;
        let yk = |i: usize| y[i][k];
        [
            yk(U0D),
            a * f.ratio - yk(U0D) * f.kappa - yk(U0) * f.omega_sq,
            yk(U10D),
            yk(U0D) * f.kappa1 + yk(U0) * f.omega1_sq,
            yk(WD),
            first + drag_bogie + drag_wheel - yk(WD) * f.kappa - yk(W) * f.omega_sq,
            yk(W1D),
            yk(WD) * f.kappa1 + yk(W) * f.omega1_sq - drag_bogie,
        ]
    }
}

impl TaylorSystem<N> for Equations<'_> {
    fn rhs<S: Scalar>(&self, t: S, y: &[S; N]) -> [S; N] {
        self.rhs_of(t, y)
    }

    /// The bogie's drag reads the sign of u10'.
    fn sign_read(&self) -> Option<usize> {
        Some(U10D)
    }

    /// The wheelset's drag (and the fundamental motion's) reads the sign of
    /// v = u10' + μ2 u0'.
    fn sign_read_of_sum(&self) -> Option<[f64; N]> {
        let mut w = [0.0; N];
        (w[U10D], w[U0D]) = (1.0, self.factors.mu2);
        Some(w)
    }

    /// The recurrences of [`Equations::rhs_of`], order k from orders 0 ..= k: products
    /// by convolution, sin and cos of the wheel angle by their paired recurrence, the
    /// drags v|v| and u10'|u10'| as sign × square, O(k) per order instead of the
    /// generic default's re-evaluation on series (against which
    /// `hand_written_jet_equals_the_generic_one` checks this).
    #[inline(always)]
    fn rhs_coefficient(&self, t: f64, y: &[[f64; LEN]; N], k: usize, work: &mut Work) -> [f64; N] {
        match self.series.expansion {
            Expansion::FirstOrder => self.jet::<false>(t, y, k, work),
            Expansion::Corrected => self.jet::<true>(t, y, k, work),
        }
    }
}

/// Error control for the augmented state: u10 (kilometres of track, whose error is a
/// wheel-phase error) absolutely to rtol·R, u10' relative to the resonance speed, and
/// every relative displacement (u0 and the corrections) relative with scale
/// [`X_SCALE`], their rates with X_SCALE·ω — the scales of [`super::exact::tolerance`].
pub fn tolerance(p: &Params, d: &Derived, rtol: f64) -> Tolerance<N> {
    let (xs, xds) = (X_SCALE, X_SCALE * d.omega);
    Tolerance {
        rtol,
        nominal: [xs, xds, p.r, d.v_res, xs, xds, xs, xds],
        relative: [1.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0],
    }
}

/// The perturbation solver's state: plain data, copied whole into an FMU state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PerturbationSolver {
    /// The augmented state (layout in the module docs and the index constants).
    pub y: [f64; N],
    /// Integrator memory (last step size, counters, the pending step).
    pub integrator: Taylor<N>,
    /// Which expansion.
    pub expansion: Expansion,
    /// The time the state stands at (where the last advance ended).
    pub time: f64,
    /// Whether the state is the pending step's polynomial at `time`, not yet evaluated
    /// into `y` (a point the pending step answers costs nothing until an output is
    /// read).
    pub lazy: bool,
}

impl PerturbationSolver {
    /// The solver at the initial state (`docs/physics.md` §4 item 8, §6.2). `init` means
    /// what it means for [`super::exact::ExactSolver::new`]: x2(0) = R φ0,
    /// x1(0) = x2(0) − x0, x1'(0) = v0, x2'(0) = v0 + ẋ0.
    pub fn new(p: &Params, init: &Initial, expansion: Expansion) -> Self {
        let mut y = [0.0; N];
        y[U0] = init.x0;
        y[U0D] = init.xdot0;
        y[U10] = p.r * init.phi0 - init.x0;
        y[U10D] = init.v0;
        PerturbationSolver {
            y,
            integrator: Taylor::default(),
            expansion,
            time: 0.0,
            lazy: false,
        }
    }

    /// The augmented state now.
    pub fn state(&self) -> [f64; N] {
        self.integrator.state_of(&self.y, self.lazy, self.time)
    }

    /// Component `i` of the state now (bit for bit that of [`PerturbationSolver::state`]).
    #[inline(always)]
    fn component(&self, i: usize) -> f64 {
        self.integrator
            .component_of(&self.y, self.lazy, self.time, i)
    }

    /// Output x1, v1, x or ẋ (`i`, in [`super::exact::state_component`]'s order): the
    /// sum of its two series components, as [`Series::output_of`] adds them (the same
    /// bits). Out of line, so that the exact solver's read beside it needs no stack
    /// frame.
    #[inline(never)]
    pub fn state_output(&self, i: usize) -> f64 {
        let [a, b] = match i {
            0 => [U10, W1],
            1 => [U10D, W1D],
            2 => [U0, W],
            _ => [U0D, WD],
        };
        self.component(a) + self.component(b)
    }

    fn series<'a>(&self, p: &'a Params, d: &'a Derived) -> Series<'a> {
        Series {
            p,
            d,
            expansion: self.expansion,
        }
    }

    /// [`Solve::advance`] past its common case: the Taylor steps from `*t` to `t_end`,
    /// out of line so that the common case stays a few comparisons.
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    fn step_to(
        &mut self,
        p: &Params,
        d: &Derived,
        torque: Torque,
        key: Option<[f64; 2]>,
        rtol: f64,
        t: &mut f64,
        t_end: f64,
    ) -> Result<(), IntegrationError> {
        // The integrator keeps the last step's key (held torque and tolerance, bit for
        // bit; `None` after a ramp): while the next step's is the same, the steps are
        // the method's full steps and the pending one answers the points.
        let same = same_key(key, self.integrator.inputs);
        let eq = Equations::new(self.series(p, d), torque);
        let r = if same && self.integrator.runs_out(key, *t, t_end) {
            // The common step of a run under a held torque: the next step starts at the
            // used-up one's end (`Taylor::go_on`, without `integrate`'s first tests).
            self.integrator
                .go_on(&eq, t, &mut self.y, t_end, rtol, &tolerance(p, d, rtol))
        } else {
            if !same {
                // A new input (or a restart asked for): from the state here, landing
                // on the point (a master that changes the input every step pays for
                // no step beyond it).
                self.integrator.inputs = None;
            }
            self.y = self.state();
            self.integrator.integrate_lazily(
                &eq,
                t,
                &mut self.y,
                t_end,
                rtol,
                &tolerance(p, d, rtol),
                key,
            )
        };
        // Lazily: where the pending step answers the end, the state is its polynomial
        // there until an output or a step reads it.
        self.lazy = matches!(r, Ok(true));
        self.time = *t;
        r.map(|_| ())
    }
}

impl Solve for PerturbationSolver {
    /// A held torque (and the tolerance) keys the pending Taylor step.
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
        self.step_to(p, d, torque, torque.held_key(rtol), rtol, t, t_end)
    }

    /// The pending step answers the point under the same held torque: nothing to
    /// compute until an output is read.
    #[inline]
    fn answer(&mut self, torque: Torque, rtol: f64, t: f64, t_end: f64) -> bool {
        let key = torque.held_key(rtol);
        if self.integrator.answering(key, t, t_end).is_some() {
            (self.lazy, self.time) = (true, t_end);
            return true;
        }
        false
    }

    fn outputs(&self, p: &Params, d: &Derived, torque: impl Into<Torque>) -> Outputs {
        self.series(p, d)
            .outputs(torque.into().value, &self.state())
    }

    #[inline]
    fn output(&self, p: &Params, d: &Derived, torque: Torque, m: Motion) -> f64 {
        self.series(p, d)
            .output_of(torque.value, |i| self.component(i), m)
    }

    fn output_rates(&self, p: &Params, d: &Derived, torque: Torque) -> Outputs {
        let eq = Equations::new(self.series(p, d), torque);
        let y = self.state();
        let dy = eq.rhs_of(torque.t0, &y);
        let m = Dual::new(torque.value, torque.rate);
        eq.series.outputs(m, &moving(&y, &dy)).derivatives()
    }

    fn torque_sensitivities(&self, p: &Params, d: &Derived, torque: Torque) -> Outputs {
        self.series(p, d)
            .outputs(Dual::new(torque.value, 1.0), &held(&self.state()))
            .derivatives()
    }

    /// Read off the zeroth-order centre of mass (exact by the momentum balance).
    fn fundamental_speed(&self, p: &Params, d: &Derived) -> f64 {
        self.series(p, d).fundamental_speed(&self.state())
    }

    /// With the second-order eccentric force in the acceleration of the corrected
    /// expansion.
    fn fundamental(&self, p: &Params, d: &Derived, torque: f64) -> (f64, f64) {
        let (v, a, _) = self.series(p, d).common(torque, &self.state());
        (v, a)
    }

    fn integrator(&self) -> &dyn std::fmt::Display {
        &self.integrator
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::exact::ExactSolver;
    use dop853::{Dop853, OdeSystem};

    impl OdeSystem<N> for Equations<'_> {
        fn rhs(&self, t: f64, y: &[f64; N], dy: &mut [f64; N]) {
            *dy = self.rhs_of(t, y);
        }
    }

    /// The augmented system integrated by DOP853 instead: the tests' independent check
    /// of the Taylor integrator (a different method on the same right-hand side).
    struct Dop853Oracle {
        /// The augmented state.
        y: [f64; N],
        /// Integrator memory.
        integrator: Dop853,
        /// Which expansion.
        expansion: Expansion,
    }

    impl Dop853Oracle {
        /// At the initial state, as [`PerturbationSolver::new`].
        fn new(p: &Params, init: &Initial, expansion: Expansion) -> Self {
            Dop853Oracle {
                y: PerturbationSolver::new(p, init, expansion).y,
                integrator: Dop853::default(),
                expansion,
            }
        }

        /// Advances from `t` to `t_end` (see [`Solve::advance`]).
        fn advance(
            &mut self,
            p: &Params,
            d: &Derived,
            torque: f64,
            rtol: f64,
            t: &mut f64,
            t_end: f64,
        ) -> Result<(), IntegrationError> {
            let series = Series {
                p,
                d,
                expansion: self.expansion,
            };
            let eq = Equations::new(series, torque.into());
            self.integrator
                .integrate(&eq, t, &mut self.y, t_end, &tolerance(p, d, rtol))
        }
    }

    /// The Taylor integrator and DOP853, two methods on one right-hand side, agree
    /// through the resonance passage of the default experiment (M = 1500 N m from
    /// 1 m/s, 0–100 s, H = 5 ms) at rtol 1e-12, for both expansions: x = u0 + w, and
    /// the bogie's kilometres u10 + w1.
    #[test]
    fn taylor_agrees_with_dop853_through_the_resonance() {
        let p = Params::default();
        let d = p.derived();
        let init = Initial {
            v0: 1.0,
            x0: 0.0,
            xdot0: 0.0,
            phi0: 0.0,
        };
        let (torque, rtol, h, n) = (1500.0, 1e-12, 0.005, 20_000);
        for expansion in [Expansion::FirstOrder, Expansion::Corrected] {
            let mut a = PerturbationSolver::new(&p, &init, expansion);
            let mut b = Dop853Oracle::new(&p, &init, expansion);
            let (mut ta, mut tb) = (0.0, 0.0);
            let (mut dx, mut dx1) = (0.0f64, 0.0f64);
            for i in 1..=n {
                let t_end = i as f64 * h;
                a.advance(&p, &d, torque, rtol, &mut ta, t_end).unwrap();
                b.advance(&p, &d, torque, rtol, &mut tb, t_end).unwrap();
                assert_eq!((ta, tb), (t_end, t_end));
                let (ya, yb) = (a.state(), b.y);
                dx = dx.max((ya[U0] + ya[W] - yb[U0] - yb[W]).abs());
                dx1 = dx1.max((ya[U10] + ya[W1] - yb[U10] - yb[W1]).abs());
            }
            eprintln!("{expansion:?}: max |dx| = {dx:e} m, max |dx1| = {dx1:e} m");
            assert!(dx < 1e-12, "{expansion:?}: {dx:e}");
            assert!(dx1 < 1e-9, "{expansion:?}: {dx1:e}");
        }
    }

    /// The hand-written jet gives the coefficients the generic right-hand side gives on
    /// series, for both expansions, at states with u10' and v positive, negative and
    /// zero (their series' first nonzero coefficients then of order 1 or 2), and under a
    /// torque ramp, to every order.
    #[test]
    fn hand_written_jet_equals_the_generic_one() {
        struct Generic<'a>(Equations<'a>);
        impl TaylorSystem<N> for Generic<'_> {
            fn rhs<S: Scalar>(&self, t: S, y: &[S; N]) -> [S; N] {
                self.0.rhs_of(t, y)
            }
        }
        let p = Params {
            c: 30.0,
            e: 2e-3,
            ..Params::default()
        };
        let d = p.derived();
        let states = [
            [1.2e-3, -0.03, 3.0, 19.7, 2e-5, 1e-3, -3e-5, 4e-4],
            [-2e-4, 0.05, -1.0, -4.0, -1e-5, -2e-3, 5e-6, 1e-3],
            // u10' = 0 (and v = μ2 u0' > 0).
            [1e-4, 0.02, 0.2, 0.0, 3e-6, 1e-4, 0.0, 0.0],
            // u10' = v = 0.
            [0.0, 0.0, 0.2, 0.0, 1e-6, 0.0, 2e-6, 0.0],
        ];
        for expansion in [Expansion::FirstOrder, Expansion::Corrected] {
            for (n, y0) in states.iter().enumerate() {
                let torque = Torque {
                    value: 1500.0,
                    rate: if n == 1 { 300.0 } else { 0.0 },
                    t0: 0.5,
                };
                let series = Series {
                    p: &p,
                    d: &d,
                    expansion,
                };
                let eq = Equations::new(series, torque);
                let generic = Generic(Equations::new(series, torque));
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
                    for i in 0..N {
                        let tol = 1e-13 * b[i].abs().max(1e-300) + 1e-300;
                        assert!(
                            (a[i] - b[i]).abs() <= tol,
                            "{expansion:?} state {n} order {k} component {i}: {} vs {}",
                            a[i],
                            b[i]
                        );
                    }
                    for i in 0..N {
                        ys[i][k + 1] = b[i] / (k + 1) as f64;
                    }
                }
            }
        }
    }

    const RTOL: f64 = 1e-12;

    /// Largest differences (x, x1, x2, F, ẋ) between the perturbation and the exact
    /// solver over `n` samples on (0, t_end].
    fn max_errors(
        p: &Params,
        init: &Initial,
        torque: f64,
        t_end: f64,
        n: usize,
    ) -> ([f64; 5], [f64; 5]) {
        let d = p.derived();
        let mut ex = ExactSolver::new(p, init);
        let mut pt = PerturbationSolver::new(p, init, Expansion::FirstOrder);
        let (mut te, mut tp) = (0.0, 0.0);
        let mut err = [0.0f64; 5];
        let mut mag = [0.0f64; 5];
        for i in 1..=n {
            let t1 = t_end * i as f64 / n as f64;
            ex.advance(p, &d, torque, RTOL, &mut te, t1).unwrap();
            pt.advance(p, &d, torque, RTOL, &mut tp, t1).unwrap();
            let (a, b) = (ex.outputs(p, &d, torque), pt.outputs(p, &d, torque));
            let diffs = [
                a.x - b.x,
                a.x1 - b.x1,
                a.x2 - b.x2,
                a.f - b.f,
                a.x_dot - b.x_dot,
            ];
            let mags = [a.x, a.x1, a.x2, a.f, a.x_dot];
            for k in 0..5 {
                err[k] = err[k].max(diffs[k].abs());
                mag[k] = mag[k].max(mags[k].abs());
            }
        }
        (err, mag)
    }

    /// The static offset a/ω1² + δ v²/(R ω1²) at speed v0, as the initial x.
    fn start(p: &Params, torque: f64, v0: f64) -> Initial {
        let d = p.derived();
        let a = acceleration(p, &d, torque, v0);
        Initial {
            v0,
            x0: a / d.omega1_sq + d.delta * v0 * v0 / (p.r * d.omega1_sq),
            xdot0: 0.0,
            phi0: 0.3,
        }
    }

    /// Under a held torque the series steps past communication points: the values at
    /// common points do not depend on how the run is split (bit for bit), and they
    /// agree with steps that land on every point (the restart path, a different
    /// sequence of steps) to the tolerance's order.
    #[test]
    fn stepping_past_points_does_not_depend_on_the_split() {
        let p = Params::default();
        let d = p.derived();
        let init = start(&p, 1500.0, 5.0);
        let rtol = 1e-10;
        // Both runs start with the same first step (the first after a new input lands
        // on its point), then go on with H = 1 ms or 5 ms.
        let run = |h: f64, n: usize, restart_every_step: bool| {
            let mut s = PerturbationSolver::new(&p, &init, Expansion::Corrected);
            let mut t = 0.0;
            s.advance(&p, &d, 1500.0, rtol, &mut t, 0.001).unwrap();
            let mut out = Vec::new();
            for k in 1..=n {
                if restart_every_step {
                    s.integrator.inputs = None;
                }
                s.advance(&p, &d, 1500.0, rtol, &mut t, k as f64 * h)
                    .unwrap();
                out.push(s.state());
            }
            (out, s.integrator.stats.steps)
        };
        let (fine, fine_steps) = run(0.001, 4000, false);
        let (coarse, _) = run(0.005, 800, false);
        for (i, y) in coarse.iter().enumerate() {
            assert_eq!(
                y.map(f64::to_bits),
                fine[5 * i + 4].map(f64::to_bits),
                "point {i}"
            );
        }
        // 4000 points, far fewer steps.
        assert!(fine_steps < 1500, "{fine_steps} steps");
        let (landing, _) = run(0.005, 800, true);
        let worst = coarse
            .iter()
            .zip(&landing)
            .map(|(a, b)| (a[U0] - b[U0]).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-3 * X_SCALE * 1e-4, "x differs by {worst:e} m");
    }

    /// With e = c = 0 the model is linear and the zeroth order is the exact solution.
    #[test]
    fn linear_case_equals_exact_solver() {
        let p = Params {
            e: 0.0,
            c: 0.0,
            ..Default::default()
        };
        let init = Initial {
            v0: 12.0,
            x0: 2e-3,
            xdot0: -0.05,
            phi0: 1.0,
        };
        let (err, mag) = max_errors(&p, &init, 3000.0, 5.0, 50);
        eprintln!("linear case: errors {err:?}, magnitudes {mag:?}");
        assert!(err[0] <= 1e-11 * X_SCALE, "x: {:e}", err[0]);
        assert!(err[1] <= 1e-11 * mag[1].max(1.0), "x1: {:e}", err[1]);
        assert!(err[2] <= 1e-11 * mag[2].max(1.0), "x2: {:e}", err[2]);
        assert!(err[3] <= 1e-9 * mag[3], "F: {:e}", err[3]);
        assert!(err[4] <= 1e-11 * X_SCALE * 46.0, "xdot: {:e}", err[4]);
    }

    /// Second order in ε: doubling e (c = 0) multiplies the error by about 4.
    #[test]
    fn error_is_second_order_in_epsilon() {
        let torque = 2000.0;
        let run = |e: f64| {
            let p = Params {
                e,
                c: 0.0,
                ..Default::default()
            };
            max_errors(&p, &start(&p, torque, 10.0), torque, 2.0, 200)
        };
        let (e1, m1) = run(1e-3);
        let (e2, _) = run(2e-3);
        eprintln!("e = 1 mm: errors {e1:?} of {m1:?}; e = 2 mm: errors {e2:?}");
        for k in 0..5 {
            let ratio = e2[k] / e1[k];
            eprintln!("component {k}: ratio {ratio}");
            assert!((3.2..4.8).contains(&ratio), "component {k}: ratio {ratio}");
        }
    }

    /// Second order in δ: with e = 0, scaling c by 4 multiplies the error by about 16.
    #[test]
    fn error_is_second_order_in_delta() {
        let torque = 3000.0;
        let run = |c: f64| {
            let p = Params {
                e: 0.0,
                c,
                ..Default::default()
            };
            // A start away from the static offset: transients make u10' ≠ v.
            let init = Initial {
                xdot0: 0.02,
                ..start(&p, torque, 10.0)
            };
            max_errors(&p, &init, torque, 2.0, 200)
        };
        let (e1, m1) = run(2.0);
        let (e2, m2) = run(8.0);
        eprintln!("c = 2: errors {e1:?} of {m1:?}; c = 8: errors {e2:?} of {m2:?}");
        for k in 0..5 {
            let ratio = e2[k] / e1[k];
            eprintln!("component {k}: ratio {ratio}");
            assert!(
                (12.0..20.0).contains(&ratio),
                "component {k}: ratio {ratio}"
            );
        }
    }

    /// Through the resonance the time signal drifts in phase (`docs/physics.md` §6.4), but
    /// the envelope stays accurate: the peak |x| of a run-up through v_res agrees.
    #[test]
    fn run_up_envelope_matches_exact() {
        let p = Params::default();
        let d = p.derived();
        let torque = 3000.0; // a ≈ 0.46 m/s²: 15 → 25 m/s in about 22 s
        let init = start(&p, torque, 15.0);
        let mut ex = ExactSolver::new(&p, &init);
        let mut pt = PerturbationSolver::new(&p, &init, Expansion::FirstOrder);
        let (mut te, mut tp) = (0.0, 0.0);
        let (mut peak_e, mut peak_p) = (0.0f64, 0.0f64);
        let (mut fpk_e, mut fpk_p) = (0.0f64, 0.0f64);
        let n = 22_000;
        for i in 1..=n {
            let t1 = 22.0 * i as f64 / n as f64;
            ex.advance(&p, &d, torque, 1e-10, &mut te, t1).unwrap();
            pt.advance(&p, &d, torque, 1e-10, &mut tp, t1).unwrap();
            let (a, b) = (ex.outputs(&p, &d, torque), pt.outputs(&p, &d, torque));
            peak_e = peak_e.max(a.x.abs());
            peak_p = peak_p.max(b.x.abs());
            fpk_e = fpk_e.max((a.f - torque / p.r).abs());
            fpk_p = fpk_p.max((b.f - torque / p.r).abs());
        }
        let rel = (peak_p - peak_e).abs() / peak_e;
        let relf = (fpk_p - fpk_e).abs() / fpk_e;
        eprintln!(
            "run-up: peak |x| exact {peak_e:e}, perturbation {peak_p:e} (rel {rel:e}); \
             peak |F - M/R| exact {fpk_e}, perturbation {fpk_p} (rel {relf:e})"
        );
        assert!(rel < 5e-3, "{rel}");
        assert!(relf < 5e-3, "{relf}");
    }

    /// Max |x − x_exact| over the default experiment (M = 1500 N m from 1 m/s at rest
    /// relative, 0–100 s, sampled every 5 ms) as a fraction of the exact run's peak
    /// oscillation amplitude (half the largest max − min over 0.2 s), for each
    /// expansion in turn.
    fn default_experiment_drift(e: f64) -> [f64; 2] {
        let p = Params {
            e,
            ..Default::default()
        };
        let d = p.derived();
        let init = Initial {
            v0: 1.0,
            x0: 0.0,
            xdot0: 0.0,
            phi0: 0.0,
        };
        let (torque, h, n) = (1500.0, 0.005, 20_000);
        let mut ex = ExactSolver::new(&p, &init);
        let mut te = 0.0;
        let xe: Vec<f64> = (1..=n)
            .map(|k| {
                ex.advance(&p, &d, torque, 1e-10, &mut te, k as f64 * h)
                    .unwrap();
                ex.outputs(&p, &d, torque).x
            })
            .collect();
        let peak = xe
            .windows(40)
            .map(|w| {
                let (lo, hi) = w
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(lo, hi), &x| (lo.min(x), hi.max(x)));
                0.5 * (hi - lo)
            })
            .fold(0.0, f64::max);
        [Expansion::FirstOrder, Expansion::Corrected].map(|expansion| {
            let mut pt = PerturbationSolver::new(&p, &init, expansion);
            let mut tp = 0.0;
            let mut err = 0.0f64;
            for (k, &x) in xe.iter().enumerate() {
                pt.advance(&p, &d, torque, 1e-10, &mut tp, (k + 1) as f64 * h)
                    .unwrap();
                err = err.max((pt.outputs(&p, &d, torque).x - x).abs());
            }
            err / peak
        })
    }

    /// The first-order series drifts in phase after the resonance passage
    /// (`docs/physics.md` §6.4, §7); the corrected expansion stays within 1 % of the peak
    /// amplitude at the default e and within 5 % at 4 e (the targets of the
    /// `perturbationCorrected` solver), and is far better than the first order at both.
    #[test]
    fn corrected_expansion_stays_in_phase_through_resonance() {
        let e = Params::default().e;
        let [first, corrected] = default_experiment_drift(e);
        let [first4, corrected4] = default_experiment_drift(4.0 * e);
        eprintln!(
            "max |x - x_exact| / peak: e: first order {first:.4}, corrected {corrected:.5}; \
             4e: first order {first4:.4}, corrected {corrected4:.5}"
        );
        assert!(corrected <= 0.01, "{corrected}");
        assert!(corrected4 <= 0.05, "{corrected4}");
        assert!(first > 10.0 * corrected && first4 > 10.0 * corrected4);
    }

    #[test]
    fn check_refuses_overdamped_systems() {
        assert!(check(&Params::default()).is_ok());
        let p = Params {
            k: 3.0e5, // κ = 126 > 2ω = 92
            ..Default::default()
        };
        let msg = check(&p).unwrap_err();
        assert!(
            msg.contains("lambda^2") && msg.contains("no meaning"),
            "{msg}"
        );
        let p = Params {
            m1: -1.0,
            ..Default::default()
        };
        assert!(check(&p).unwrap_err().starts_with("m1 = -1"));
    }

    /// The zeroth-order centre of mass moves with the fundamental motion
    /// (`docs/physics.md` §4 item 8, §6.2): its speed and position against the closed-form
    /// tanh solution of [`super::super::fundamental::closed_form`], an independent
    /// reference.
    #[test]
    fn zeroth_order_centre_of_mass_follows_fundamental_motion() {
        let p = Params::default();
        let d = p.derived();
        let init = Initial {
            v0: 8.0,
            x0: 1e-3,
            xdot0: 0.1,
            phi0: 0.0,
        };
        let torque = 2500.0;
        let mu2 = d.m2_eff / d.total_mass;
        let com = |y: &[f64; N]| y[U10] + mu2 * y[U0];
        let mut pt = PerturbationSolver::new(&p, &init, Expansion::FirstOrder);
        let v_com0 = init.v0 + mu2 * init.xdot0;
        let com0 = com(&pt.state());
        let mut t = 0.0;
        for t1 in [0.5, 3.0, 10.0, 40.0] {
            pt.advance(&p, &d, torque, RTOL, &mut t, t1).unwrap();
            let (v, s) =
                crate::model::fundamental::closed_form(&p, &d, torque, v_com0, t1).unwrap();
            let ev = (pt.fundamental(&p, &d, torque).0 - v).abs();
            let es = (com(&pt.state()) - com0 - s).abs();
            assert!(ev < 1e-9 * v, "t = {t1}: v error {ev:e}");
            assert!(es < 1e-9 * s.max(1.0), "t = {t1}: position error {es:e}");
        }
    }
}
