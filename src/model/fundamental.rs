//! The fundamental motion: the vehicle as one rigid body of mass m1 + m2* driven by the
//! torque M against the air drag, (m1 + m2*) v' = M/R − c v|v|, s_f' = v; at constant
//! torque a Riccati equation, stepped in closed form (`docs/physics.md` §5).
//!
//! The drag is written c·v|v| (= the paper's c v² for v > 0) so that it opposes the
//! motion in both directions, as in the exact solver.

use super::dual::Scalar;
use super::params::{Derived, Initial, Params, Torque};
use dop853::{Dop853, IntegrationError, OdeSystem, Tolerance};

/// Acceleration a of the fundamental motion at speed `v` and torque `torque` [m/s²].
pub fn acceleration<S: Scalar>(p: &Params, d: &Derived, torque: S, v: S) -> S {
    (torque / p.r - v * v.abs() * p.c) / d.total_mass
}

/// Time derivative of the fundamental acceleration for a torque changing at
/// `torque_rate`, ȧ = (Ṁ/R − 2 c |v| a)/(m1 + m2*) [m/s³]: differentiated by hand, since
/// the steady state's velocity outputs are built on it (`docs/physics.md` §9).
pub fn jerk<S: Scalar>(p: &Params, d: &Derived, torque: S, torque_rate: S, v: S) -> S {
    (torque_rate / p.r - v.abs() * acceleration(p, d, torque, v) * (2.0 * p.c)) / d.total_mass
}

/// The fundamental motion as an ODE system with state (v, s_f).
pub struct Fundamental<'a> {
    /// Parameters.
    pub p: &'a Params,
    /// Derived quantities of `p`.
    pub d: &'a Derived,
    /// Driving torque over the call.
    pub torque: Torque,
}

impl OdeSystem<2> for Fundamental<'_> {
    fn rhs(&self, t: f64, y: &[f64; 2], dy: &mut [f64; 2]) {
        dy[0] = acceleration(self.p, self.d, self.torque.at(t), y[0]);
        dy[1] = y[0];
    }
}

/// Error control for the fundamental motion (v, s): v relative to the resonance
/// speed, s absolutely to rtol·R (a wheel-phase error), as in
/// [`super::exact::tolerance`].
pub fn tolerance(p: &Params, d: &Derived, rtol: f64) -> Tolerance<2> {
    Tolerance {
        rtol,
        nominal: [d.v_res, p.r],
        relative: [1.0, 0.0],
    }
}

/// The fundamental motion integrated by DOP853: the steady-state solver's whole state,
/// and the exact solver's companion for the `v_fund` output. Plain `Copy` data.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FundamentalMotion {
    /// (v, s): fundamental speed and centre-of-mass position, s(0) = X_c(0).
    pub y: [f64; 2],
    /// Integrator memory (step size, counters).
    pub integrator: Dop853,
}

impl FundamentalMotion {
    /// The motion of the centre of mass of the initial state (`init` as for
    /// [`super::exact::ExactSolver::new`]): v(0) = (m1 x1'(0) + m2* x2'(0))/(m1+m2*),
    /// s(0) = (m1 x1(0) + m2* x2(0))/(m1+m2*) (`docs/physics.md` §4 item 8, §5).
    pub fn new(p: &Params, init: &Initial) -> Self {
        let d = p.derived();
        let x2 = p.r * init.phi0;
        let x1 = x2 - init.x0;
        let (v1, v2) = (init.v0, init.v0 + init.xdot0);
        FundamentalMotion {
            y: [
                (p.m1 * v1 + d.m2_eff * v2) / d.total_mass,
                (p.m1 * x1 + d.m2_eff * x2) / d.total_mass,
            ],
            integrator: Dop853::default(),
        }
    }

    /// Advances from t to t_end: for a constant torque in closed form ([`propagate`])
    /// where there is one, else by DOP853.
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
        if torque.rate == 0.0 {
            if let Some((v, ds)) = propagate(p, d, torque.value, self.y[0], t_end - *t) {
                if v.is_finite() && ds.is_finite() {
                    self.y = [v, self.y[1] + ds];
                    *t = t_end;
                    return Ok(());
                }
            }
        }
        let sys = Fundamental { p, d, torque };
        self.integrator
            .integrate(&sys, t, &mut self.y, t_end, &tolerance(p, d, rtol))
    }

    /// Fundamental speed v [m/s].
    pub fn speed(&self) -> f64 {
        self.y[0]
    }
}

/// The fundamental motion over `h` at constant torque from speed `v0`, in closed form:
/// (v(h), s(h) − s(0)), or `None` where the drag changes sign on the way (M < 0 or
/// v0 < 0 with c > 0).
///
/// With w = v/v_t, v_t = √(M/(cR)), τ = m/(c v_t), the ODE is w' = (1 − w²)/τ, whose
/// flow is the tanh addition formula, for every w0 ≥ 0 (below, at and above v_t;
/// `docs/physics.md` §5):
///
/// ```text
/// w(h) = (w0 + T)/(1 + w0 T),  T = tanh(h/τ),
/// s(h) − s(0) = v_t τ ln(cosh(h/τ) + w0 sinh(h/τ)) = v_t τ ln1p(2 sinh²(h/2τ) + w0 sinh(h/τ)),
/// ```
///
/// the last form without cancellation for small steps. M = 0: v = v0/(1 + c v0 h/m),
/// Δs = (m/c) ln1p(c v0 h/m); c = 0: uniform acceleration. Unlike [`closed_form`] (an
/// independent reference for tests, from t = 0), this is a step of the flow.
pub fn propagate(p: &Params, d: &Derived, torque: f64, v0: f64, h: f64) -> Option<(f64, f64)> {
    let m = d.total_mass;
    if p.c == 0.0 {
        let a = torque / (p.r * m);
        return Some((v0 + a * h, v0 * h + 0.5 * a * h * h));
    }
    if v0 < 0.0 || torque < 0.0 {
        return None;
    }
    if torque == 0.0 {
        let q = p.c * v0 * h / m;
        return Some((v0 / (1.0 + q), m / p.c * libm::log1p(q)));
    }
    let vt = (torque / (p.c * p.r)).sqrt();
    let tau = m / (p.c * vt);
    let (w0, u) = (v0 / vt, h / tau);
    if u <= SHORT_SPAN {
        return Some(propagate_short(vt, tau, w0, u));
    }
    let tu = libm::tanh(u);
    // ln(cosh u + w0 sinh u): for small u without cancellation; for u > 1 (long spans,
    // where sinh u overflows) as u − ln 2 + ln((1 + w0) + (1 − w0) e^{−2u}).
    let ln_c = if u <= 1.0 {
        let sh = libm::sinh(0.5 * u);
        libm::log1p(2.0 * sh * sh + w0 * libm::sinh(u))
    } else {
        u - std::f64::consts::LN_2 + libm::log((1.0 + w0) + (1.0 - w0) * libm::exp(-2.0 * u))
    };
    Some((vt * (w0 + tu) / (1.0 + w0 * tu), vt * tau * ln_c))
}

/// Spans u = h/τ up to this (2⁻⁶) take [`propagate_short`].
const SHORT_SPAN: f64 = 0.015625;

/// [`propagate`]'s formulas for a short span 0 ≤ u ≤ 2⁻⁶ (a torque set anew at every
/// communication point), by the series of tanh u, sinh u and cosh u − 1 truncated where
/// the next term is below 10⁻²⁰ of the sum, and ln1p z by its series for |z| ≤ 2⁻⁷
/// (next term below 2·10⁻¹⁸ of it): rounding-level agreement with the libm functions at
/// a fifth of their cost.
#[allow(clippy::excessive_precision)]
fn propagate_short(vt: f64, tau: f64, w0: f64, u: f64) -> (f64, f64) {
    let u2 = u * u;
    let tu = u
        * (1.0
            + u2 * (-1.0 / 3.0 + u2 * (2.0 / 15.0 + u2 * (-17.0 / 315.0 + u2 * (62.0 / 2835.0)))));
    let sh = u * (1.0 + u2 * (1.0 / 6.0 + u2 * (1.0 / 120.0 + u2 * (1.0 / 5040.0))));
    let ch_m1 = u2 * (0.5 + u2 * (1.0 / 24.0 + u2 * (1.0 / 720.0 + u2 * (1.0 / 40320.0))));
    let z = ch_m1 + w0 * sh;
    let ln_c = if z.abs() <= 0.0078125 {
        z * (1.0
            + z * (-0.5
                + z * (1.0 / 3.0
                    + z * (-0.25 + z * (0.2 + z * (-1.0 / 6.0 + z * (1.0 / 7.0 + z * (-0.125))))))))
    } else {
        libm::log1p(z)
    };
    (vt * (w0 + tu) / (1.0 + w0 * tu), vt * tau * ln_c)
}

/// Whether [`propagate`] stays finite over every span from speed `v0` under a held
/// `torque`: drag, a driving torque, a forward motion, and a terminal speed and time
/// constant that are finite numbers (what lets a solver evaluate the fundamental motion
/// only when it is read).
pub fn propagates_over_any_span(p: &Params, d: &Derived, torque: f64, v0: f64) -> bool {
    if !(p.c > 0.0 && torque > 0.0 && v0 >= 0.0 && finite(v0)) {
        return false;
    }
    let vt = (torque / (p.c * p.r)).sqrt();
    let tau = d.total_mass / (p.c * vt);
    vt > 0.0 && finite(vt) && tau > 0.0 && finite(tau) && finite(v0 / vt)
}

/// Whether `x` is finite, as x − x = 0 (∞ − ∞ and NaN are NaN): float operations only,
/// where `is_finite` and comparisons with ∞ compile to integer classification masks of
/// a dozen instructions (a solver decides [`propagates_over_any_span`] anew at every
/// new torque).
#[inline(always)]
#[allow(clippy::eq_op)] // x − x is the test, not a slip
fn finite(x: f64) -> bool {
    x - x == 0.0
}

/// ln cosh(z) without overflow for large |z|.
fn ln_cosh(z: f64) -> f64 {
    let a = z.abs();
    a + libm::log1p(libm::exp(-2.0 * a)) - std::f64::consts::LN_2
}

/// Closed-form fundamental motion at constant torque: (v(t), s_f(t)) from v(0) = `v0`,
/// s_f(0) = 0 (`docs/physics.md` §5). With m = m1 + m2*, the terminal speed
/// v_t = √(M/(cR)) and τ = m/(c v_t):
///
/// * 0 ≤ v0 < v_t: v = v_t tanh(t/τ + b), b = atanh(v0/v_t),
///   s_f = v_t τ [ln cosh(t/τ + b) − ln cosh b];
/// * v0 > v_t: v = v_t coth(t/τ + b), b = acoth(v0/v_t),
///   s_f = v_t τ [ln sinh(t/τ + b) − ln sinh b];
/// * v0 = v_t: v = v_t, s_f = v_t t;
/// * c = 0: v = v0 + a t, s_f = v0 t + a t²/2 with a = M/(R m);
/// * M = 0, v0 ≥ 0: v = v0/(1 + c v0 t/m), s_f = (m/c) ln(1 + c v0 t/m).
///
/// Returns `None` outside these cases (M < 0 with c > 0, or v0 < 0 with c > 0): an
/// independent reference for tests, not a solver.
pub fn closed_form(p: &Params, d: &Derived, torque: f64, v0: f64, t: f64) -> Option<(f64, f64)> {
    let m = d.total_mass;
    if p.c == 0.0 {
        let a = torque / (p.r * m);
        return Some((v0 + a * t, v0 * t + 0.5 * a * t * t));
    }
    if v0 < 0.0 || torque < 0.0 {
        return None;
    }
    if torque == 0.0 {
        let q = 1.0 + p.c * v0 * t / m;
        return Some((v0 / q, m / p.c * libm::log(q)));
    }
    let vt = (torque / (p.c * p.r)).sqrt();
    let tau = m / (p.c * vt);
    let ratio = v0 / vt;
    if ratio < 1.0 {
        let b = libm::atanh(ratio);
        let z = t / tau + b;
        Some((vt * libm::tanh(z), vt * tau * (ln_cosh(z) - ln_cosh(b))))
    } else if ratio > 1.0 {
        let b = libm::atanh(1.0 / ratio); // acoth(ratio)
        let z = t / tau + b;
        // ln sinh z − ln sinh b = (z − b) + ln((1 − e^{−2z})/(1 − e^{−2b})).
        let ds = (z - b) + libm::log1p(-libm::exp(-2.0 * z)) - libm::log1p(-libm::exp(-2.0 * b));
        Some((vt / libm::tanh(z), vt * tau * ds))
    } else {
        Some((vt, vt * t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn integrate(p: &Params, torque: f64, v0: f64, t_end: f64) -> (f64, f64) {
        let d = p.derived();
        let sys = Fundamental {
            p,
            d: &d,
            torque: torque.into(),
        };
        let tol = Tolerance {
            rtol: 1e-12,
            nominal: [d.v_res, p.r],
            relative: [1.0, 1.0],
        };
        let mut ig = Dop853::default();
        let (mut t, mut y) = (0.0, [v0, 0.0]);
        ig.integrate(&sys, &mut t, &mut y, t_end, &tol).unwrap();
        (y[0], y[1])
    }

    /// The tanh/coth/linear/drag-only closed forms against the integrated ODE.
    #[test]
    fn closed_form_matches_integration() {
        let cases = [
            (Params::default(), 3000.0, 10.0), // tanh, accelerating
            (Params::default(), 3000.0, 0.0),  // tanh from rest
            (Params::default(), 100.0, 25.0),  // coth, decelerating to v_t = 15.2
            (Params::default(), 0.0, 20.0),    // coasting against drag
            (
                Params {
                    c: 0.0,
                    ..Default::default()
                },
                3000.0,
                5.0,
            ),
            (
                Params {
                    c: 30.0,
                    ..Default::default()
                },
                5000.0,
                2.0,
            ),
        ];
        for (p, torque, v0) in cases {
            let d = p.derived();
            for t_end in [0.5, 7.0, 60.0, 400.0] {
                let (v, s) = integrate(&p, torque, v0, t_end);
                let (vc, sc) = closed_form(&p, &d, torque, v0, t_end).unwrap();
                assert!(
                    (v - vc).abs() <= 1e-9 * vc.abs().max(1.0),
                    "v: {v} vs {vc} (M = {torque}, v0 = {v0}, t = {t_end})"
                );
                assert!(
                    (s - sc).abs() <= 1e-9 * sc.abs().max(1.0),
                    "s: {s} vs {sc} (M = {torque}, v0 = {v0}, t = {t_end})"
                );
            }
        }
    }

    /// Stepping the flow [`propagate`] in many small and a few large steps lands on
    /// the closed form from t = 0 (tanh and coth branches, drag only, no drag).
    #[test]
    fn propagation_in_steps_matches_the_closed_form() {
        let cases = [
            (Params::default(), 3000.0, 10.0),
            (Params::default(), 3000.0, 0.0),
            (Params::default(), 100.0, 25.0),
            (Params::default(), 0.0, 20.0),
            (
                Params {
                    c: 0.0,
                    ..Default::default()
                },
                3000.0,
                5.0,
            ),
        ];
        for (p, torque, v0) in cases {
            let d = p.derived();
            for (n, h) in [(40_000, 0.005), (7, 30.0)] {
                let (mut v, mut s) = (v0, 0.0);
                for _ in 0..n {
                    let (v1, ds) = propagate(&p, &d, torque, v, h).unwrap();
                    v = v1;
                    s += ds;
                }
                let (vc, sc) = closed_form(&p, &d, torque, v0, n as f64 * h).unwrap();
                // Rounding accumulates over the steps: allow a few ulps per step.
                let tol = 4.0 * f64::EPSILON * n as f64;
                assert!((v - vc).abs() <= tol * vc.abs().max(1.0), "v {v} vs {vc}");
                assert!((s - sc).abs() <= tol * sc.abs().max(1.0), "s {s} vs {sc}");
            }
        }
        assert!(propagate(
            &Params::default(),
            &Params::default().derived(),
            -1.0,
            5.0,
            1.0
        )
        .is_none());
    }

    /// One step over a long span (u = h/τ far above 1, where sinh u overflows for the
    /// longest) matches the closed form from t = 0, on both sides of the switch at
    /// u = 1 and from below and above the terminal speed.
    #[test]
    fn one_long_step_matches_the_closed_form() {
        let p = Params::default();
        let d = p.derived();
        for (torque, v0) in [(3000.0, 10.0), (3000.0, 0.0), (100.0, 25.0)] {
            let vt = (torque / (p.c * p.r)).sqrt();
            let tau = d.total_mass / (p.c * vt);
            for u in [0.5, 0.999, 1.001, 3.0, 40.0, 800.0, 1e5] {
                let h = u * tau;
                let (v, s) = propagate(&p, &d, torque, v0, h).unwrap();
                let (vc, sc) = closed_form(&p, &d, torque, v0, h).unwrap();
                assert!(v.is_finite() && s.is_finite(), "u {u}: {v} {s}");
                let tol = 64.0 * f64::EPSILON;
                assert!((v - vc).abs() <= tol * vc.abs(), "u {u}: v {v} vs {vc}");
                assert!((s - sc).abs() <= tol * sc.abs(), "u {u}: s {s} vs {sc}");
            }
            assert!(propagates_over_any_span(&p, &d, torque, v0));
        }
        // Where the closed form would not hold or not be finite, a solver steps instead.
        for (q, torque, v0) in [
            (Params { c: 0.0, ..p }, 3000.0, 1.0),
            (Params { c: 5e-324, ..p }, 3000.0, 1.0),
            (p, 0.0, 1.0),
            (p, -1.0, 1.0),
            (p, 3000.0, -1.0),
        ] {
            assert!(!propagates_over_any_span(&q, &q.derived(), torque, v0));
        }
    }

    /// `finite` is `is_finite`, at the special values and beside them.
    #[test]
    fn finite_is_is_finite() {
        for x in [
            0.0,
            -0.0,
            5e-324,
            -5e-324,
            f64::MIN_POSITIVE,
            1.0,
            -3.5e7,
            f64::MAX,
            f64::MIN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
        ] {
            assert_eq!(finite(x), x.is_finite(), "{x:e}");
        }
    }

    /// The short-span series agree with the libm formulas they replace to rounding, up
    /// to the switch and for speeds below, at and far above the terminal speed (where
    /// ln1p's own series gives way to libm's).
    #[test]
    fn short_spans_agree_with_the_libm_formulas() {
        for w0 in [0.0, 0.3, 1.0, 1.7, 40.0] {
            for u in [1e-12, 1e-7, 1e-4, 0.004, 0.01, SHORT_SPAN] {
                let (v, s) = propagate_short(20.0, 300.0, w0, u);
                let tu = libm::tanh(u);
                let sh = libm::sinh(0.5 * u);
                let ln_c = libm::log1p(2.0 * sh * sh + w0 * libm::sinh(u));
                let (vl, sl) = (20.0 * (w0 + tu) / (1.0 + w0 * tu), 20.0 * 300.0 * ln_c);
                let tol = 8.0 * f64::EPSILON;
                assert!(
                    (v - vl).abs() <= tol * vl.abs(),
                    "w0 {w0} u {u}: v {v} vs {vl}"
                );
                assert!(
                    (s - sl).abs() <= tol * sl.abs(),
                    "w0 {w0} u {u}: s {s} vs {sl}"
                );
            }
        }
    }

    /// The acceleration is the paper's a = (MR − cR²v²)/((m1+m2)R² + Θ), computed
    /// here from the printed formula, and the jerk is its time derivative.
    #[test]
    fn acceleration_is_the_printed_formula() {
        let p = Params::default();
        let d = p.derived();
        let (m, v) = (2500.0, 17.0);
        let printed = (m * p.r - p.c * p.r * p.r * v * v) / ((p.m1 + p.m2) * p.r * p.r + p.theta);
        assert!((acceleration(&p, &d, m, v) - printed).abs() < 1e-15);
        // Along the motion with the torque ramping at m_dot: d/dt a(M(t), v(t)).
        let (h, m_dot) = (1e-4, 300.0);
        let a = acceleration(&p, &d, m, v);
        let fd = (acceleration(&p, &d, m + h * m_dot, v + h * a)
            - acceleration(&p, &d, m - h * m_dot, v - h * a))
            / (2.0 * h);
        assert!((jerk(&p, &d, m, m_dot, v) - fd).abs() < 1e-12, "{}", fd);
    }
}
