//! An adaptive Taylor-series integrator (`docs/physics.md` §13): the Taylor coefficients
//! of the solution at the start of each step by truncated-power-series arithmetic on
//! the system's own generic right-hand side ([`Series`]), order from the tolerance and
//! step size from the decay of the last two coefficients (Jorba & Zou 2005, as heyoka
//! and TaylorIntegration.jl do), the state at the step's end by Horner's rule.
//!
//! Like [`dop853::Dop853`] it is plain `Copy` data, allocates nothing, never panics and
//! lands exactly on the end time it is given.

use std::fmt;

use dop853::{IntegrationError, Stats, MAX_STEPS_PER_CALL};
use real_display::Short;

use super::dual::Scalar;
use super::series::{Series, LEN, MAX_ORDER};

/// A system y' = f(t, y) whose right-hand side is written once for every [`Scalar`].
pub trait TaylorSystem<const N: usize> {
    /// f(t, y).
    fn rhs<S: Scalar>(&self, t: S, y: &[S; N]) -> [S; N];
    /// A component whose sign the right-hand side reads (through `abs`): a step does not
    /// run past its next zero, where the series of |y_i| stops being exact.
    fn sign_read(&self) -> Option<usize> {
        None
    }
}

/// Error scales: component i is controlled relative to `nominal[i] + relative[i]·|y_i|`
/// (as [`dop853::Tolerance`], whose fields these are).
pub type Scales<const N: usize> = dop853::Tolerance<N>;

/// The integrator's memory between calls: the last full step and the work counters
/// (`rejected` counts the steps shortened to land on an end time or a sign change).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Taylor {
    /// The last step the coefficients allowed (before any shortening) [s].
    pub h: f64,
    /// The order of the last step.
    pub order: u64,
    /// Work done so far: steps, shortened steps, series evaluations of the right-hand
    /// side (one per Taylor order).
    pub stats: Stats,
}

/// The Jorba–Zou order for relative tolerance `rtol`: p = ⌈−ln(rtol)/2 + 1⌉, so that
/// e^{−2(p−1)} ≤ rtol, within 2 ..= [`MAX_ORDER`].
pub fn order_for(rtol: f64) -> usize {
    let p = libm::ceil(-libm::log(rtol) / 2.0 + 1.0);
    if p.is_finite() {
        (p.max(2.0) as usize).min(MAX_ORDER)
    } else {
        MAX_ORDER
    }
}

/// The smallest step that still moves `t` by many units in the last place.
fn resolvable(t: f64) -> f64 {
    16.0 * f64::EPSILON * t.abs().max(1.0)
}

/// Σ_k c_k h^k over orders 0 ..= `order`, by Horner's rule.
pub fn horner(c: &[f64; LEN], order: usize, h: f64) -> f64 {
    let mut acc = c[order];
    for k in (0..order).rev() {
        acc = acc * h + c[k];
    }
    acc
}

impl Taylor {
    /// The memory as four words (last step bits, steps, shortened steps, series
    /// evaluations; the order is not kept), for serialized FMU states.
    pub fn to_words(&self) -> [u64; 4] {
        let s = self.stats;
        [self.h.to_bits(), s.steps, s.rejected, s.rhs_evals]
    }

    /// Reads back [`Taylor::to_words`], refusing a step that is negative or not finite.
    pub fn from_words(w: [u64; 4]) -> Result<Taylor, String> {
        let h = f64::from_bits(w[0]);
        if !(h.is_finite() && h >= 0.0) {
            return Err(format!("step size {h}"));
        }
        Ok(Taylor {
            h,
            order: 0,
            stats: Stats {
                steps: w[1],
                rejected: w[2],
                rhs_evals: w[3],
            },
        })
    }

    /// Integrates from `*t` to `t_end` (exactly), relative tolerance `rtol` on the
    /// scales `scales` (its `rtol` field is not read). On failure `y` and `t` are those
    /// of the last accepted step.
    pub fn integrate<Sys: TaylorSystem<N>, const N: usize>(
        &mut self,
        sys: &Sys,
        t: &mut f64,
        y: &mut [f64; N],
        t_end: f64,
        rtol: f64,
        scales: &Scales<N>,
    ) -> Result<(), IntegrationError> {
        let p = order_for(rtol);
        // What the last two terms of a step of order p may be, weighted by the scales:
        // the Jorba–Zou step below keeps them within these; a shortened step stops at
        // the lowest order whose last two terms are within them too.
        let (bound_prev, bound_last) = (
            libm::exp(-2.0 * (p as f64 - 1.0) - 0.7),
            libm::exp(-2.0 * p as f64 - 0.7),
        );
        let safety = libm::exp(-2.0 - 0.7 / (p as f64 - 1.0));
        let mut steps = 0u64;
        while *t < t_end {
            if steps >= MAX_STEPS_PER_CALL {
                return Err(IntegrationError::TooManySteps { t: *t });
            }
            let left = t_end - *t;
            let mut inv_w = [0.0; N];
            for i in 0..N {
                inv_w[i] = 1.0 / (scales.nominal[i] + scales.relative[i] * y[i].abs());
            }
            let norm = |ys: &[Series; N], k: usize| {
                let mut m = 0.0f64;
                for i in 0..N {
                    m = m.max(ys[i].c[k].abs() * inv_w[i]);
                }
                m
            };
            // The jet: after evaluation k the coefficients of orders 0 ..= k+1 are known.
            let mut ys = [Series::cst(0.0); N];
            for i in 0..N {
                ys[i] = Series::from_coefficients(&[y[i]], 1);
            }
            let time = Series::linear(*t, 1.0);
            let mut order = p;
            let mut left_pow = left;
            for k in 0..p {
                for s in ys.iter_mut() {
                    s.n = k + 1;
                }
                let f = sys.rhs(time, &ys);
                self.stats.rhs_evals += 1;
                let inv = 1.0 / (k + 1) as f64;
                for i in 0..N {
                    ys[i].c[k + 1] = f[i].c[k] * inv;
                }
                let q = k + 1;
                let prev_pow = left_pow;
                left_pow *= left;
                if q >= 2
                    && q < p
                    && norm(&ys, q - 1) * prev_pow <= bound_prev
                    && norm(&ys, q) * left_pow <= bound_last
                {
                    order = q;
                    break;
                }
            }
            let mut h = left;
            if order == p {
                let radius = |k: usize| {
                    let m = norm(&ys, k);
                    if m > 0.0 {
                        libm::pow(m, -1.0 / k as f64)
                    } else {
                        f64::INFINITY
                    }
                };
                let h_jz = safety * radius(p - 1).min(radius(p));
                if !(h_jz > 0.0) {
                    // NaN (a non-finite coefficient) or zero.
                    return Err(IntegrationError::NonFinite { t: *t });
                }
                self.h = h_jz;
                h = h_jz.min(left);
            }
            if let Some(i) = sys.sign_read() {
                let sign = ys[i].sign();
                let at = |h: f64| horner(&ys[i].c, order, h) * sign;
                if at(h) < 0.0 {
                    let (mut lo, mut hi) = (0.0, h);
                    for _ in 0..60 {
                        let mid = 0.5 * (lo + hi);
                        if at(mid) < 0.0 {
                            hi = mid;
                        } else {
                            lo = mid;
                        }
                    }
                    // Just past the zero: the next step starts on the new side.
                    h = hi;
                }
            }
            if h < left && h < resolvable(*t) {
                return Err(IntegrationError::StepSizeUnderflow { t: *t, h });
            }
            let mut y_new = [0.0; N];
            for i in 0..N {
                y_new[i] = horner(&ys[i].c, order, h);
            }
            if !y_new.iter().all(|v| v.is_finite()) {
                return Err(IntegrationError::NonFinite { t: *t });
            }
            *y = y_new;
            *t = if h == left { t_end } else { *t + h };
            if h < self.h || order < p {
                self.stats.rejected += 1;
            }
            self.order = order as u64;
            self.stats.steps += 1;
            steps += 1;
        }
        Ok(())
    }
}

/// The logSolver line's part: steps, shortened steps, series evaluations, the last
/// order and full step.
impl fmt::Display for Taylor {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = self.stats;
        write!(
            f,
            "Taylor: {} steps, {} shortened, {} rhs evaluations on series, order {}, last full h {} s",
            s.steps,
            s.rejected,
            s.rhs_evals,
            self.order,
            Short(self.h)
        )
    }
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;

    /// y'' = −ω² y written as a system, and y' = −|y| (its sign read): closed forms.
    struct Oscillator(f64);
    impl TaylorSystem<2> for Oscillator {
        fn rhs<S: Scalar>(&self, _t: S, y: &[S; 2]) -> [S; 2] {
            [y[1], y[0] * (-self.0 * self.0)]
        }
    }
    struct Forced;
    impl TaylorSystem<1> for Forced {
        fn rhs<S: Scalar>(&self, t: S, y: &[S; 1]) -> [S; 1] {
            // y' = cos t − y/(1 + t²)·0 + t: y = sin t + t²/2 + y0.
            [t.cos() + t + y[0] * 0.0]
        }
    }
    struct Decay;
    impl TaylorSystem<1> for Decay {
        fn rhs<S: Scalar>(&self, _t: S, y: &[S; 1]) -> [S; 1] {
            // y' = −1 − 0·|y|: crosses zero at t = y0; the sign is read.
            [S::cst(-1.0) + y[0].abs() * 0.0]
        }
        fn sign_read(&self) -> Option<usize> {
            Some(0)
        }
    }

    fn scales<const N: usize>() -> Scales<N> {
        Scales {
            rtol: 0.0,
            nominal: [1.0; N],
            relative: [0.0; N],
        }
    }

    #[test]
    fn oscillator_matches_its_closed_form_to_the_tolerance_at_every_order() {
        let w = 3.0;
        for rtol in [1e-6, 1e-9, 1e-12, 1e-15] {
            let mut ig = Taylor::default();
            let (mut t, mut y) = (0.0, [1.0, 0.0]);
            let mut max_err = 0.0f64;
            for i in 1..=200 {
                let t_end = i as f64 * 0.137;
                ig.integrate(&Oscillator(w), &mut t, &mut y, t_end, rtol, &scales())
                    .unwrap();
                assert_eq!(t, t_end);
                max_err = max_err.max((y[0] - (w * t).cos()).abs());
            }
            // 27 s is 13 periods; the error grows at most linearly in the steps.
            assert!(max_err < 50.0 * rtol.max(1e-15), "rtol {rtol}: {max_err:e}");
            assert!(ig.stats.steps > 0 && ig.stats.rhs_evals >= ig.stats.steps);
        }
    }

    #[test]
    fn the_order_follows_the_tolerance_and_long_steps_use_it() {
        assert_eq!(order_for(1e-8), 11);
        assert_eq!(order_for(1e-13), 16);
        assert_eq!(order_for(1e-300), MAX_ORDER);
        assert_eq!(order_for(0.5), 2);
        // One long interval: many full steps of the Jorba–Zou order.
        let mut ig = Taylor::default();
        let (mut t, mut y) = (0.0, [1.0, 0.0]);
        ig.integrate(&Oscillator(1.0), &mut t, &mut y, 100.0, 1e-10, &scales())
            .unwrap();
        assert!((y[0] - 100f64.cos()).abs() < 1e-8);
        // The last step, shortened to land on t = 100, may be of a lower order.
        assert!(ig.order as usize <= order_for(1e-10));
        assert!(ig.stats.steps < 300, "{} steps", ig.stats.steps);
        // Step ≈ e^-2 times the radius of the series of cos (infinite: it is the
        // factorial decay that sets it), a fraction of the period.
        assert!(ig.h > 0.2 && ig.h < 2.0, "h = {}", ig.h);
    }

    #[test]
    fn time_enters_the_series() {
        let mut ig = Taylor::default();
        let (mut t, mut y) = (0.0, [0.25]);
        ig.integrate(&Forced, &mut t, &mut y, 7.0, 1e-12, &scales())
            .unwrap();
        assert!(
            (y[0] - (7f64.sin() + 24.5 + 0.25)).abs() < 1e-10,
            "{}",
            y[0]
        );
    }

    #[test]
    fn a_step_stops_at_a_sign_change_it_reads() {
        let mut ig = Taylor::default();
        let (mut t, mut y) = (0.0, [0.3]);
        ig.integrate(&Decay, &mut t, &mut y, 1.0, 1e-10, &scales())
            .unwrap();
        assert!((y[0] + 0.7).abs() < 1e-14, "{}", y[0]);
        assert!(ig.stats.steps >= 2);
    }

    #[test]
    fn non_finite_solutions_fail_at_the_last_good_point() {
        struct Blowup;
        impl TaylorSystem<1> for Blowup {
            fn rhs<S: Scalar>(&self, _t: S, y: &[S; 1]) -> [S; 1] {
                [y[0] * y[0]]
            }
        }
        let mut ig = Taylor::default();
        let (mut t, mut y) = (0.0, [1.0]);
        let r = ig.integrate(&Blowup, &mut t, &mut y, 2.0, 1e-8, &scales());
        // y = 1/(1 − t): the steps shrink towards the pole (moved by the tolerance's
        // errors) until they underflow.
        assert!(r.is_err(), "{r:?}");
        assert!((t - 1.0).abs() < 1e-9 && y[0].is_finite(), "t = {t}");
        let w = ig.to_words();
        assert_eq!(Taylor::from_words(w).unwrap().stats, ig.stats);
        assert!(Taylor::from_words([f64::NAN.to_bits(), 0, 0, 0]).is_err());
    }
}
