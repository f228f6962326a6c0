//! An adaptive explicit Runge–Kutta integrator: Dormand & Prince's 8(5,3) pair (DOP853)
//! with scipy's error norm and step control.
//!
//! Why our own and not an ODE crate: the FMU needs an integrator whose whole state is
//! plain `Copy` data (FMU state get/set/serialize), that never allocates (fmi2DoStep's
//! hot path), never panics, lands exactly on a given end time, and keeps its step-size
//! history across calls. Fixed-size arrays (`[f64; N]`) give all of that in ~200 lines.
//! Shared by every model of the repository; it knows nothing of FMI or of any model.

#![warn(missing_docs)]

mod tableau;
use real_display::Short;
use tableau::{A, B, C, E3, E5};

/// A system of ODEs y' = f(t, y) with N states.
pub trait OdeSystem<const N: usize> {
    /// Writes f(t, y) into `dy`.
    fn rhs(&self, t: f64, y: &[f64; N], dy: &mut [f64; N]);
}

/// An input of the system over an integration interval, linear in time (an importer's
/// input value and first derivative at the interval's start; rate 0 holds it):
/// u(t) = value + rate·(t − t0). Shared by the models so that each right-hand side reads
/// its inputs the same way.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Ramp {
    /// u(t0).
    pub value: f64,
    /// du/dt over the interval.
    pub rate: f64,
    /// Where `value` holds.
    pub t0: f64,
}

impl Ramp {
    /// An input held at `value`.
    pub fn constant(value: f64) -> Self {
        Ramp {
            value,
            rate: 0.0,
            t0: 0.0,
        }
    }

    /// u(t).
    #[inline]
    pub fn at(&self, t: f64) -> f64 {
        if self.rate == 0.0 {
            self.value
        } else {
            self.value + self.rate * (t - self.t0)
        }
    }

    /// What identifies this input over a call to an integrator that steps past end
    /// times while its system stays the same: the held value and `with` (say the
    /// tolerance), or `None` while the input ramps. Compare keys by [`same_key`].
    #[inline]
    pub fn held_key(&self, with: f64) -> Option<[f64; 2]> {
        (self.rate == 0.0).then_some([self.value, with])
    }
}

/// Whether two keys of [`Ramp::held_key`] are the same bits (NaN keys and signed zeros
/// compare as the caller gave them); `None` (a ramp) matches nothing.
#[inline]
pub fn same_key(a: Option<[f64; 2]>, b: Option<[f64; 2]>) -> bool {
    match (a, b) {
        (Some(a), Some(b)) => a.map(f64::to_bits) == b.map(f64::to_bits),
        _ => false,
    }
}

impl From<f64> for Ramp {
    fn from(value: f64) -> Self {
        Ramp::constant(value)
    }
}

/// Counters of the work done, for benchmarks and the logSolver category.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stats {
    /// Accepted steps.
    pub steps: u64,
    /// Rejected steps.
    pub rejected: u64,
    /// Right-hand-side evaluations.
    pub rhs_evals: u64,
}

/// Error weights: component i is controlled to `rtol * (nominal[i] + relative[i]·|y_i|)`.
/// `relative[i] = 0` makes the control absolute, for positions whose absolute error is
/// what matters (a wheel angle x2/R of kilometres of track).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance<const N: usize> {
    /// Relative tolerance.
    pub rtol: f64,
    /// Scale of each component (its units).
    pub nominal: [f64; N],
    /// 1 for a relative contribution of |y_i|, 0 for none.
    pub relative: [f64; N],
}

/// Why integration stopped early. The state is left at the last accepted step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum IntegrationError {
    /// The step size fell below what floating point can resolve at `t`.
    StepSizeUnderflow {
        /// Time of the last accepted step.
        t: f64,
        /// The step size that was too small.
        h: f64,
    },
    /// The right-hand side or the solution became NaN or infinite.
    NonFinite {
        /// Time of the last accepted step.
        t: f64,
    },
    /// More than [`MAX_STEPS_PER_CALL`] steps in one call (a stiff or runaway system).
    TooManySteps {
        /// Time of the last accepted step.
        t: f64,
    },
}

impl std::fmt::Display for IntegrationError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            IntegrationError::StepSizeUnderflow { t, h } => {
                write!(f, "step size underflow (h = {} at t = {})", Short(*h), Short(*t))
            }
            IntegrationError::NonFinite { t } => {
                write!(f, "the solution became non-finite after t = {}", Short(*t))
            }
            IntegrationError::TooManySteps { t } => write!(
                f,
                "more than {MAX_STEPS_PER_CALL} internal steps in one communication step (stopped at t = {}); the system may be stiff",
                Short(*t)
            ),
        }
    }
}

/// The most internal steps one call may take.
pub const MAX_STEPS_PER_CALL: u64 = 5_000_000;

/// The smallest step that still moves `t` by many units in the last place.
fn resolvable(t: f64) -> f64 {
    16.0 * f64::EPSILON * t.abs().max(1.0)
}

const SAFETY: f64 = 0.9;
const MIN_FACTOR: f64 = 0.2;
const MAX_FACTOR: f64 = 10.0;

/// err^(−1/8), the controller's factor for an 8th-order method, by three square roots
/// (IEEE-exact on every platform, and a few instructions instead of `pow`).
fn inv_eighth_root(err: f64) -> f64 {
    1.0 / err.sqrt().sqrt().sqrt()
}

/// The integrator's memory between calls: the next step size and the work counters.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Dop853 {
    /// Step size to try next; 0 means "choose one" (Hairer's initial-step heuristic).
    pub h: f64,
    /// Work done so far.
    pub stats: Stats,
}

impl Dop853 {
    /// The memory as four words (step size bits, then steps, rejected, right-hand-side
    /// evaluations), for serialized FMU states.
    pub fn to_words(&self) -> [u64; 4] {
        let s = self.stats;
        [self.h.to_bits(), s.steps, s.rejected, s.rhs_evals]
    }

    /// Reads back [`Dop853::to_words`], refusing a step size that is negative or not
    /// finite.
    pub fn from_words(w: [u64; 4]) -> Result<Dop853, String> {
        let h = f64::from_bits(w[0]);
        if !(h.is_finite() && h >= 0.0) {
            return Err(format!("step size {}", Short(h)));
        }
        Ok(Dop853 {
            h,
            stats: Stats {
                steps: w[1],
                rejected: w[2],
                rhs_evals: w[3],
            },
        })
    }
}

/// The logSolver line's part: steps, rejections, right-hand-side evaluations and the
/// step size to try next.
impl std::fmt::Display for Dop853 {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let s = self.stats;
        write!(
            f,
            "DOP853: {} steps, {} rejected, {} rhs evaluations, next h {} s",
            s.steps,
            s.rejected,
            s.rhs_evals,
            Short(self.h)
        )
    }
}

fn weights<const N: usize>(tol: &Tolerance<N>, y: &[f64; N], y_new: &[f64; N]) -> [f64; N] {
    let mut w = [0.0; N];
    for i in 0..N {
        let mag = y[i].abs().max(y_new[i].abs());
        w[i] = tol.rtol * (tol.nominal[i] + tol.relative[i] * mag);
    }
    w
}

fn rms<const N: usize>(v: &[f64; N], w: &[f64; N]) -> f64 {
    let mut s = 0.0;
    for i in 0..N {
        let r = v[i] / w[i];
        s += r * r;
    }
    (s / N as f64).sqrt()
}

/// The factor on the step size after an attempt with error norm `err` (NaN: the
/// state was not finite), accepted or not.
fn step_factor(err: f64, accepted: bool) -> f64 {
    if accepted {
        if err == 0.0 {
            MAX_FACTOR
        } else {
            (SAFETY * inv_eighth_root(err)).min(MAX_FACTOR)
        }
    } else if err.is_finite() {
        (SAFETY * inv_eighth_root(err)).max(MIN_FACTOR)
    } else {
        MIN_FACTOR
    }
}

/// One attempt at a step of size `h` from (t, y), `k[0]` holding f(t, y): stages 2..12
/// into `k`, the new state and the error norm (≤ 1 accepts; not finite when the state
/// is not).
fn attempt<const N: usize, S: OdeSystem<N>>(
    sys: &S,
    t: f64,
    y: &[f64; N],
    h: f64,
    k: &mut [[f64; N]; 12],
    tol: &Tolerance<N>,
) -> ([f64; N], f64) {
    // Stages 2..12, one block per stage so that each stage's row of the tableau is a
    // constant: the zero coefficients (a third of them) and their products fold away at
    // compile time.
    macro_rules! stage {
        ($s:literal) => {{
            let mut acc = [0.0; N];
            for (j, kj) in k.iter().enumerate().take($s) {
                let a = A[$s][j];
                if a != 0.0 {
                    for i in 0..N {
                        acc[i] += a * kj[i];
                    }
                }
            }
            let mut ys = *y;
            for i in 0..N {
                ys[i] += h * acc[i];
            }
            let mut ks = [0.0; N];
            sys.rhs(t + C[$s] * h, &ys, &mut ks);
            k[$s] = ks;
        }};
    }
    stage!(1);
    stage!(2);
    stage!(3);
    stage!(4);
    stage!(5);
    stage!(6);
    stage!(7);
    stage!(8);
    stage!(9);
    stage!(10);
    stage!(11);
    let mut y_new = *y;
    let mut err5 = [0.0; N];
    let mut err3 = [0.0; N];
    for i in 0..N {
        let (mut acc, mut e5, mut e3) = (0.0, 0.0, 0.0);
        for j in 0..12 {
            acc += B[j] * k[j][i];
            e5 += E5[j] * k[j][i];
            e3 += E3[j] * k[j][i];
        }
        y_new[i] += h * acc;
        err5[i] = h * e5;
        err3[i] = h * e3;
    }
    let w = weights(tol, y, &y_new);
    let (r5, r3) = (rms(&err5, &w), rms(&err3, &w));
    let (e5, e3) = (r5 * r5, r3 * r3);
    let err = if e5 == 0.0 && e3 == 0.0 {
        0.0
    } else {
        e5 / (e5 + 0.01 * e3).sqrt()
    };
    (y_new, err)
}

impl Dop853 {
    /// Hairer's heuristic for the first step (as in scipy's `select_initial_step`).
    fn initial_step<const N: usize, S: OdeSystem<N>>(
        &mut self,
        sys: &S,
        t: f64,
        y: &[f64; N],
        f0: &[f64; N],
        tol: &Tolerance<N>,
        span: f64,
    ) -> f64 {
        let w = weights(tol, y, y);
        let d0 = rms(y, &w);
        let d1 = rms(f0, &w);
        let h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        };
        let h0 = h0.min(span);
        let mut y1 = [0.0; N];
        for i in 0..N {
            y1[i] = y[i] + h0 * f0[i];
        }
        let mut f1 = [0.0; N];
        sys.rhs(t + h0, &y1, &mut f1);
        self.stats.rhs_evals += 1;
        let mut df = [0.0; N];
        for i in 0..N {
            df[i] = f1[i] - f0[i];
        }
        let d2 = rms(&df, &w) / h0;
        let h1 = if d1 <= 1e-15 && d2 <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            libm::pow(0.01 / d1.max(d2), 1.0 / 8.0)
        };
        (100.0 * h0).min(h1)
    }

    /// Advances (t, y) to exactly `t_end`. On error, (t, y) hold the last accepted step.
    pub fn integrate<const N: usize, S: OdeSystem<N>>(
        &mut self,
        sys: &S,
        t: &mut f64,
        y: &mut [f64; N],
        t_end: f64,
        tol: &Tolerance<N>,
    ) -> Result<(), IntegrationError> {
        if !y.iter().all(|v| v.is_finite()) {
            return Err(IntegrationError::NonFinite { t: *t });
        }
        if t_end <= *t {
            return Ok(());
        }
        let mut k = [[0.0; N]; 12];
        sys.rhs(*t, y, &mut k[0]);
        self.stats.rhs_evals += 1;
        // A proposal at or below what floating point resolves at t (0 = none yet, or the
        // relic of a call whose whole span was tiny, say 1e-20 s) would be refused as an
        // underflow below: choose afresh from this call's span instead.
        if !(self.h.is_finite() && self.h > resolvable(*t)) {
            self.h = self.initial_step(sys, *t, y, &k[0], tol, t_end - *t);
        }
        let mut steps = 0u64;
        let mut last_non_finite = false;
        while *t < t_end {
            if steps >= MAX_STEPS_PER_CALL {
                return Err(IntegrationError::TooManySteps { t: *t });
            }
            let remaining = t_end - *t;
            let mut h = self.h;
            // Take the remainder in one step when it is (nearly) within reach, so the
            // solver lands exactly on t_end without a sliver step.
            let clipped = *t + 1.01 * h >= t_end;
            if clipped {
                h = remaining;
            }
            if h <= resolvable(*t) && !clipped {
                return Err(if last_non_finite {
                    IntegrationError::NonFinite { t: *t }
                } else {
                    IntegrationError::StepSizeUnderflow { t: *t, h }
                });
            }

            let (y_new, err) = attempt(sys, *t, y, h, &mut k, tol);
            self.stats.rhs_evals += 11;
            let finite = err.is_finite() && y_new.iter().all(|v| v.is_finite());
            last_non_finite = !finite;
            if finite && err <= 1.0 {
                let h_next = h * step_factor(err, true);
                *t = if clipped { t_end } else { *t + h };
                *y = y_new;
                // A step shortened to land on t_end says nothing against the longer
                // step the controller proposed: keep that one for the next call.
                self.h = if clipped { h_next.max(self.h) } else { h_next };
                // First same as last: f at the new point starts the next step. At t_end
                // the next call starts afresh (its torque may differ), so skip it.
                if *t < t_end {
                    sys.rhs(*t, y, &mut k[0]);
                    self.stats.rhs_evals += 1;
                }
                self.stats.steps += 1;
                steps += 1;
            } else {
                self.h = h * step_factor(if finite { err } else { f64::NAN }, false);
                self.stats.rejected += 1;
                if clipped && self.h < remaining * 1e-300 {
                    return Err(IntegrationError::StepSizeUnderflow { t: *t, h: self.h });
                }
            }
        }
        Ok(())
    }
}

// Reference formulas in tests may use std's maths: only the models' own code must be
// bit-identical across platforms (see clippy.toml).
#[allow(clippy::disallowed_methods)]
#[cfg(test)]
mod tests {
    use super::*;

    /// A refused step size is named briefly: a subnormal is not printed in its hundreds
    /// of decimal digits (found by the fuzz campaign's `message` invariant).
    #[test]
    fn a_refused_step_size_is_printed_briefly() {
        for h in [-8.08634922390439e-300, -1.0, f64::NAN, f64::INFINITY] {
            let e = Dop853::from_words([h.to_bits(), 0, 0, 0]).unwrap_err();
            assert!(e.len() < 40 && !e.contains("0000"), "{e}");
        }
        assert!(Dop853::from_words([0.0f64.to_bits(), 0, 0, 0]).is_ok());
    }

    /// y'' = -y: a harmonic oscillator with the exact solution (cos t, -sin t).
    struct Harmonic;
    impl OdeSystem<2> for Harmonic {
        fn rhs(&self, _t: f64, y: &[f64; 2], dy: &mut [f64; 2]) {
            dy[0] = y[1];
            dy[1] = -y[0];
        }
    }

    fn tol(rtol: f64) -> Tolerance<2> {
        Tolerance {
            rtol,
            nominal: [1.0; 2],
            relative: [1.0; 2],
        }
    }

    #[test]
    fn lands_exactly_and_meets_the_tolerance() {
        let mut ig = Dop853::default();
        let (mut t, mut y) = (0.0, [1.0, 0.0]);
        for k in 1..=100 {
            let t_end = k as f64 * 0.1;
            ig.integrate(&Harmonic, &mut t, &mut y, t_end, &tol(1e-10))
                .unwrap();
            assert_eq!(t, t_end);
        }
        assert!(
            (y[0] - libm::cos(10.0)).abs() < 1e-8,
            "{}",
            y[0] - libm::cos(10.0)
        );
        assert!((y[1] + libm::sin(10.0)).abs() < 1e-8);
    }

    /// With a fixed step (the controller disabled by a huge tolerance and the step
    /// forced per call), halving h divides the error by about 2^8: the method's order.
    #[test]
    fn eighth_order_convergence() {
        let error_with = |n: usize| {
            let h = 2.0 / n as f64;
            let (mut t, mut y) = (0.0, [1.0, 0.0]);
            for i in 0..n {
                let mut ig = Dop853 {
                    h,
                    ..Default::default()
                };
                ig.integrate(&Harmonic, &mut t, &mut y, (i + 1) as f64 * h, &tol(1e3))
                    .unwrap();
            }
            (y[0] - libm::cos(2.0)).abs()
        };
        let (e1, e2) = (error_with(8), error_with(16));
        let order = libm::log2(e1 / e2);
        assert!(
            (7.5..8.6).contains(&order),
            "observed order {order} ({e1:e}, {e2:e})"
        );
    }

    #[test]
    fn step_size_is_kept_between_calls() {
        let mut ig = Dop853::default();
        let (mut t, mut y) = (0.0, [1.0, 0.0]);
        ig.integrate(&Harmonic, &mut t, &mut y, 1.0, &tol(1e-8))
            .unwrap();
        let h = ig.h;
        // A tiny communication step must not shrink the step-size memory.
        ig.integrate(&Harmonic, &mut t, &mut y, 1.0 + 1e-6, &tol(1e-8))
            .unwrap();
        assert!(ig.h >= h, "{} < {h}", ig.h);
    }

    /// Every span > 0 works before and after any other: a first call over 1e-20 s used
    /// to leave a 1e-18 s proposal that the next ordinary call refused as an underflow.
    #[test]
    fn a_tiny_span_does_not_break_the_next_one() {
        let exact = |t: f64| [t.cos(), -t.sin()];
        for first in [1e-300, 1e-20, 1e-17, 3e-16, 1e-12] {
            for start in [0.0, 1e3] {
                let mut ig = Dop853::default();
                let (mut t, mut y) = (start, exact(start));
                for span in [first, 0.005, first, first, 0.005, 1.0] {
                    let t_end = t + span;
                    ig.integrate(&Harmonic, &mut t, &mut y, t_end, &tol(1e-10))
                        .unwrap_or_else(|e| panic!("first span {first:e} at {start}: {e}"));
                    assert_eq!(t, t_end);
                }
                let want = exact(t);
                assert!((y[0] - want[0]).abs() < 1e-8, "{} vs {}", y[0], want[0]);
            }
        }
    }

    struct Blowup;
    impl OdeSystem<1> for Blowup {
        fn rhs(&self, _t: f64, y: &[f64; 1], dy: &mut [f64; 1]) {
            dy[0] = y[0] * y[0];
        }
    }

    #[test]
    fn finite_time_blowup_fails_cleanly_at_a_good_state() {
        let mut ig = Dop853::default();
        let (mut t, mut y) = (0.0, [1.0]);
        let tol = Tolerance {
            rtol: 1e-8,
            nominal: [1.0],
            relative: [1.0],
        };
        let r = ig.integrate(&Blowup, &mut t, &mut y, 2.0, &tol);
        assert!(r.is_err());
        // The blow-up is at t = 1; the solver stops there with a finite state.
        assert!(
            (0.99..1.001).contains(&t) && y[0].is_finite(),
            "t = {t}, y = {}",
            y[0]
        );
    }
}
