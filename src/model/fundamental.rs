//! The fundamental motion: the vehicle as one rigid body of mass m1 + m2* driven by the
//! torque M against the air drag (physics.md §1, "Fundamental motion"):
//!
//! ```text
//! (m1 + m2*) v' = M/R − c v|v|,   i.e.  a = (M R − c R² v|v|)/((m1 + m2) R² + Θ),
//! s_f' = v.
//! ```
//!
//! The drag is written c·v|v| (= the paper's c v² for v > 0) so that it opposes the
//! motion in both directions, as in the exact solver.

use super::params::{Derived, Params};
use super::rk::OdeSystem;

/// Acceleration a of the fundamental motion at speed `v` and torque `torque` [m/s²].
pub fn acceleration(p: &Params, d: &Derived, torque: f64, v: f64) -> f64 {
    (torque / p.r - p.c * v * v.abs()) / d.total_mass
}

/// Time derivative of the fundamental acceleration at constant torque,
/// ȧ = −2 c |v| a/(m1 + m2*) [m/s³].
pub fn jerk(p: &Params, d: &Derived, torque: f64, v: f64) -> f64 {
    -2.0 * p.c * v.abs() * acceleration(p, d, torque, v) / d.total_mass
}

/// The fundamental motion as an ODE system with state (v, s_f), at constant torque.
pub struct Fundamental<'a> {
    /// Parameters.
    pub p: &'a Params,
    /// Derived quantities of `p`.
    pub d: &'a Derived,
    /// Driving torque M [N m], constant over the call.
    pub torque: f64,
}

impl OdeSystem<2> for Fundamental<'_> {
    fn rhs(&self, _t: f64, y: &[f64; 2], dy: &mut [f64; 2]) {
        dy[0] = acceleration(self.p, self.d, self.torque, y[0]);
        dy[1] = y[0];
    }
}

/// ln cosh(z) without overflow for large |z|.
fn ln_cosh(z: f64) -> f64 {
    let a = z.abs();
    a + (-2.0 * a).exp().ln_1p() - std::f64::consts::LN_2
}

/// Closed-form fundamental motion at constant torque: (v(t), s_f(t)) from v(0) = `v0`,
/// s_f(0) = 0. With m = m1 + m2*, the terminal speed v_t = √(M/(cR)) and τ = m/(c v_t):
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
        return Some((v0 / q, m / p.c * q.ln()));
    }
    let vt = (torque / (p.c * p.r)).sqrt();
    let tau = m / (p.c * vt);
    let ratio = v0 / vt;
    if ratio < 1.0 {
        let b = ratio.atanh();
        let z = t / tau + b;
        Some((vt * z.tanh(), vt * tau * (ln_cosh(z) - ln_cosh(b))))
    } else if ratio > 1.0 {
        let b = (1.0 / ratio).atanh(); // acoth(ratio)
        let z = t / tau + b;
        // ln sinh z − ln sinh b = (z − b) + ln((1 − e^{−2z})/(1 − e^{−2b})).
        let ds = (z - b) + (-(-2.0 * z).exp()).ln_1p() - (-(-2.0 * b).exp()).ln_1p();
        Some((vt / z.tanh(), vt * tau * ds))
    } else {
        Some((vt, vt * t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::rk::{Dop853, Tolerance};

    fn integrate(p: &Params, torque: f64, v0: f64, t_end: f64) -> (f64, f64) {
        let d = p.derived();
        let sys = Fundamental { p, d: &d, torque };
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

    /// The acceleration is the paper's a = (MR − cR²v²)/((m1+m2)R² + Θ), computed
    /// here from the printed formula, and the jerk is its time derivative.
    #[test]
    fn acceleration_is_the_printed_formula() {
        let p = Params::default();
        let d = p.derived();
        let (m, v) = (2500.0, 17.0);
        let printed = (m * p.r - p.c * p.r * p.r * v * v) / ((p.m1 + p.m2) * p.r * p.r + p.theta);
        assert!((acceleration(&p, &d, m, v) - printed).abs() < 1e-15);
        let h = 1e-4;
        let a = acceleration(&p, &d, m, v);
        let fd =
            (acceleration(&p, &d, m, v + h * a) - acceleration(&p, &d, m, v - h * a)) / (2.0 * h);
        assert!((jerk(&p, &d, m, v) - fd).abs() < 1e-12, "{}", fd);
    }
}
