//! The paper's first-order perturbation solution (§4–5) with the corrections of
//! physics.md §2, integrated as one augmented ODE system.
//!
//! # Equations
//!
//! With x_i = u_i0 + ε u_i1 + δ u_i2 and x = u0 + ε u1 + δ u2 (u_j = u_2j − u_1j), the
//! expansion of (3)–(4) gives, along the fundamental motion (v, a) of
//! [`super::fundamental`]:
//!
//! ```text
//! (5)  u10'' = κ1 u0' + ω1² u0
//! (6)  u20'' = −κ2 u0' − ω2² u0 + (ω/ω1)² a
//! (7)  u11'' = κ1 u1' + ω1² u1
//! (8)  u21'' = −κ2 u1' − ω2² u1 + (1/R) u20'² cos(u20/R)
//! (9)  u12'' = κ1 u2' + ω1² u2 − (1/R) u10'|u10'|
//! (10) u22'' = −κ2 u2' − ω2² u2 + (1/R)(ω2/ω1)² v|v|
//! (11) u0''  + κ u0' + ω² u0 = (ω/ω1)² a
//! (12) u1''  + κ u1' + ω² u1 = (1/R) u20'² cos(u20/R)              (1/R: §2 item 4)
//! (13) u2''  + κ u2' + ω² u2 = (1/R)(u10'|u10'| + (ω2/ω1)² v|v|)
//! ```
//!
//! with κ2 = k/m2* (§2 item 1) and the square in the drag term (§2 item 2); the drag is
//! written c·v|v| as in the exact solver. (11)–(13) are (6)−(5), (8)−(7), (10)−(9), so
//! u2j = u1j + uj holds exactly for the initial data below, and the wheelset terms follow
//! from the bogie terms: x2 = x1 + x.
//!
//! # State layout
//!
//! The corrections are carried already multiplied by their small parameter (the ODEs
//! are linear in them, so this is the same system scaled by a constant), which makes
//! ε = 0 or δ = 0 give exactly zero corrections and lets every position share one
//! nominal scale:
//!
//! | index | state | | index | state |
//! |---|---|---|---|---|
//! | 0 | v (fundamental speed) | | 7 | ε u1' |
//! | 1 | s_f (fundamental position, s_f(0) = 0) | | 8 | δ u2 |
//! | 2 | u0 | | 9 | δ u2' |
//! | 3 | u0' | | 10 | ε u11 |
//! | 4 | u10 | | 11 | ε u11' |
//! | 5 | u10' | | 12 | δ u12 |
//! | 6 | ε u1 | | 13 | δ u12' |
//!
//! u20 = u10 + u0 and u20' = u10' + u0' (so (6) is not integrated separately; this is
//! the (u10, u10') ↔ (u20, u20') choice of physics.md §2, like the exact solver's
//! (x1, v1, x, ẋ)).
//!
//! Initial data (physics.md §2 item 8): u0 = x(0), u0' = ẋ(0), u10 = x1(0),
//! u10' = x1'(0), every correction 0, s_f(0) = 0 and v(0) = the centre-of-mass speed
//! (m1 x1'(0) + m2* x2'(0))/(m1 + m2*).
//!
//! # Outputs
//!
//! x = u0 + ε u1 + δ u2, x1 = u10 + ε u11 + δ u12, x2 = x1 + x, and the same for the
//! velocities. The contact force is F = M/R − Θ x2''/R² with x2'' to first order,
//! x2'' = u20'' + ε u21'' + δ u22'' from (6), (8), (10):
//!
//! ```text
//! x2'' = (ω/ω1)² a − κ2 x' − ω2² x + (δ/R)(ω2/ω1)² v|v| + (ε/R) u20'² cos(u20/R).
//! ```

use super::exact::{Outputs, X_SCALE};
use super::fundamental::acceleration;
use super::params::{Derived, Initial, Params};
use super::rk::{Dop853, IntegrationError, OdeSystem, Stats, Tolerance};

/// Number of states of the augmented system.
pub const N: usize = 14;

/// Index of the fundamental speed v.
pub const V: usize = 0;
/// Index of the fundamental position s_f.
pub const SF: usize = 1;
/// Index of u0.
pub const U0: usize = 2;
/// Index of u0'.
pub const U0D: usize = 3;
/// Index of u10.
pub const U10: usize = 4;
/// Index of u10'.
pub const U10D: usize = 5;
/// Index of ε u1.
pub const EU1: usize = 6;
/// Index of ε u1'.
pub const EU1D: usize = 7;
/// Index of δ u2.
pub const DU2: usize = 8;
/// Index of δ u2'.
pub const DU2D: usize = 9;
/// Index of ε u11.
pub const EU11: usize = 10;
/// Index of ε u11'.
pub const EU11D: usize = 11;
/// Index of δ u12.
pub const DU12: usize = 12;
/// Index of δ u12'.
pub const DU12D: usize = 13;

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
            "the perturbation solution needs an underdamped system, but lambda^2 = 4 omega^2 - kappa^2 = {:e} s^-2 <= 0 \
             (kappa = k/m1 + k/m2* = {} s^-1 >= 2 omega = {} s^-1): the expansion of the paper has no meaning for \
             these parameters; reduce the damping k or use the exact solver",
            d.lambda_sq,
            d.kappa,
            2.0 * d.omega
        ))
    }
}

/// The augmented perturbation system at a given torque.
pub struct Equations<'a> {
    /// Parameters.
    pub p: &'a Params,
    /// Derived quantities of `p`.
    pub d: &'a Derived,
    /// Driving torque M [N m], constant over the call.
    pub torque: f64,
}

impl Equations<'_> {
    /// (ω/ω1)² = 1 + m1/m2*.
    fn omega_ratio_sq(&self) -> f64 {
        self.d.omega_sq / self.d.omega1_sq
    }

    /// Eccentric forcing of the ε-terms, (ε/R) u20'² cos(u20/R).
    fn eccentric(&self, y: &[f64; N]) -> f64 {
        let r = self.p.r;
        let u20 = y[U10] + y[U0];
        let u20d = y[U10D] + y[U0D];
        self.d.epsilon / r * u20d * u20d * (u20 / r).cos()
    }

    /// Second derivatives (u0'', u10'', εu1'', δu2'', εu11'', δu12'') and a.
    fn second_derivatives(&self, y: &[f64; N]) -> ([f64; 6], f64) {
        let (p, d) = (self.p, self.d);
        let v = y[V];
        let a = acceleration(p, d, self.torque, v);
        let u10d = y[U10D];
        let drag_bogie = d.delta / p.r * u10d * u10d.abs();
        let drag_wheel = d.delta / p.r * (d.omega2_sq / d.omega1_sq) * v * v.abs();
        let u0dd = self.omega_ratio_sq() * a - d.kappa * y[U0D] - d.omega_sq * y[U0];
        let u10dd = d.kappa1 * y[U0D] + d.omega1_sq * y[U0];
        let eu1dd = self.eccentric(y) - d.kappa * y[EU1D] - d.omega_sq * y[EU1];
        let du2dd = drag_bogie + drag_wheel - d.kappa * y[DU2D] - d.omega_sq * y[DU2];
        let eu11dd = d.kappa1 * y[EU1D] + d.omega1_sq * y[EU1];
        let du12dd = d.kappa1 * y[DU2D] + d.omega1_sq * y[DU2] - drag_bogie;
        ([u0dd, u10dd, eu1dd, du2dd, eu11dd, du12dd], a)
    }

    /// Wheelset acceleration x2'' to first order (module docs).
    pub fn wheelset_acceleration(&self, y: &[f64; N]) -> f64 {
        let (p, d) = (self.p, self.d);
        let v = y[V];
        let a = acceleration(p, d, self.torque, v);
        let x = y[U0] + y[EU1] + y[DU2];
        let xd = y[U0D] + y[EU1D] + y[DU2D];
        self.omega_ratio_sq() * a - d.kappa2 * xd - d.omega2_sq * x
            + d.delta / p.r * (d.omega2_sq / d.omega1_sq) * v * v.abs()
            + self.eccentric(y)
    }
}

impl OdeSystem<N> for Equations<'_> {
    fn rhs(&self, _t: f64, y: &[f64; N], dy: &mut [f64; N]) {
        let ([u0dd, u10dd, eu1dd, du2dd, eu11dd, du12dd], a) = self.second_derivatives(y);
        dy[V] = a;
        dy[SF] = y[V];
        dy[U0] = y[U0D];
        dy[U0D] = u0dd;
        dy[U10] = y[U10D];
        dy[U10D] = u10dd;
        dy[EU1] = y[EU1D];
        dy[EU1D] = eu1dd;
        dy[DU2] = y[DU2D];
        dy[DU2D] = du2dd;
        dy[EU11] = y[EU11D];
        dy[EU11D] = eu11dd;
        dy[DU12] = y[DU12D];
        dy[DU12D] = du12dd;
    }
}

/// Error control for the augmented state: the positions s_f and u10 (kilometres of
/// track, whose error is a wheel-phase error) absolutely to rtol·R, the speeds v, u10'
/// relative to the resonance speed, and every relative displacement (u0 and the scaled
/// corrections) relative with scale [`X_SCALE`], their rates with X_SCALE·ω — the
/// scales of [`super::exact::tolerance`].
pub fn tolerance(p: &Params, d: &Derived, rtol: f64) -> Tolerance<N> {
    let (xs, xds) = (X_SCALE, X_SCALE * d.omega);
    Tolerance {
        rtol,
        nominal: [
            d.v_res, p.r, xs, xds, p.r, d.v_res, xs, xds, xs, xds, xs, xds, xs, xds,
        ],
        relative: [
            1.0, 0.0, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0,
        ],
    }
}

/// The perturbation solver's state: plain data, copied whole into an FMU state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PerturbationSolver {
    /// The augmented state (layout in the module docs and the index constants).
    pub y: [f64; N],
    /// Integrator memory (step size, counters).
    pub integrator: Dop853,
}

impl PerturbationSolver {
    /// The solver at the initial state (physics.md §2 item 8). `init` means what it
    /// means for [`super::exact::ExactSolver::new`]: x2(0) = R φ0, x1(0) = x2(0) − x0,
    /// x1'(0) = v0, x2'(0) = v0 + ẋ0.
    pub fn new(p: &Params, init: &Initial) -> Self {
        let d = p.derived();
        let x2 = p.r * init.phi0;
        let v1 = init.v0;
        let v2 = init.v0 + init.xdot0;
        let v_com = (p.m1 * v1 + d.m2_eff * v2) / d.total_mass;
        let mut y = [0.0; N];
        y[V] = v_com;
        y[SF] = 0.0;
        y[U0] = init.x0;
        y[U0D] = init.xdot0;
        y[U10] = x2 - init.x0;
        y[U10D] = v1;
        PerturbationSolver {
            y,
            integrator: Dop853::default(),
        }
    }

    /// Advances from t to t_end at constant torque.
    pub fn advance(
        &mut self,
        p: &Params,
        d: &Derived,
        torque: f64,
        rtol: f64,
        t: &mut f64,
        t_end: f64,
    ) -> Result<(), IntegrationError> {
        let eq = Equations { p, d, torque };
        self.integrator
            .integrate(&eq, t, &mut self.y, t_end, &tolerance(p, d, rtol))
    }

    /// The outputs x = u0 + εu1 + δu2, x1 = u10 + εu11 + δu12, x2 = x1 + x, their
    /// rates, and F = M/R − Θ x2''/R² with x2'' to first order.
    pub fn outputs(&self, p: &Params, d: &Derived, torque: f64) -> Outputs {
        let eq = Equations { p, d, torque };
        let y = &self.y;
        let x = y[U0] + y[EU1] + y[DU2];
        let x_dot = y[U0D] + y[EU1D] + y[DU2D];
        let x1 = y[U10] + y[EU11] + y[DU12];
        let v1 = y[U10D] + y[EU11D] + y[DU12D];
        let a2 = eq.wheelset_acceleration(y);
        Outputs {
            x,
            x_dot,
            f: torque / p.r - p.theta * a2 / (p.r * p.r),
            x1,
            v1,
            x2: x1 + x,
            v2: v1 + x_dot,
            wheel_speed: (v1 + x_dot) / p.r,
        }
    }

    /// Fundamental-motion speed v [m/s].
    pub fn fundamental_speed(&self) -> f64 {
        self.y[V]
    }

    /// Fundamental-motion position s_f (s_f(0) = 0) \[m\].
    pub fn fundamental_position(&self) -> f64 {
        self.y[SF]
    }

    /// Work counters.
    pub fn stats(&self) -> Stats {
        self.integrator.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::exact::ExactSolver;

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
        let mut pt = PerturbationSolver::new(p, init);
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

    /// Through the resonance the time signal drifts in phase (physics.md §5), but the
    /// envelope stays accurate: the peak |x| of a run-up through v_res agrees.
    #[test]
    fn run_up_envelope_matches_exact() {
        let p = Params::default();
        let d = p.derived();
        let torque = 3000.0; // a ≈ 0.46 m/s²: 15 → 25 m/s in about 22 s
        let init = start(&p, torque, 15.0);
        let mut ex = ExactSolver::new(&p, &init);
        let mut pt = PerturbationSolver::new(&p, &init);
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

    /// The centre of mass of the zeroth order follows the fundamental motion
    /// (physics.md §2 item 8): m1 u10 + m2* u20 = (m1+m2*)(X_c(0) + s_f).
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
        let mut pt = PerturbationSolver::new(&p, &init);
        let y0 = pt.y;
        let com0 = (p.m1 * y0[U10] + d.m2_eff * (y0[U10] + y0[U0])) / d.total_mass;
        let mut t = 0.0;
        pt.advance(&p, &d, 2500.0, RTOL, &mut t, 10.0).unwrap();
        let y = pt.y;
        let com = (p.m1 * y[U10] + d.m2_eff * (y[U10] + y[U0])) / d.total_mass;
        let err = (com - com0 - pt.fundamental_position()).abs();
        assert!(err < 1e-9, "{err:e}");
    }
}
