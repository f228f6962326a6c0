//! The steady-state (quasi-static) solution, formula (17) of the paper, evaluated along
//! the fundamental motion; the derivation is `docs/physics.md` §8.
//!
//! ```text
//! x = x̄ + A(v) cos(θ − φ(v)),   x̄ = a/ω1² + δ v|v|/(R ω1²),   A(v) = ε R v²/D,
//! φ(v) = atan2(Rκv, R²ω² − v²),  D = √((R²ω² − v²)² + (Rκv)²),   θ = (s + μ1 x̄)/R
//! x1 = s − μ2 εR cos θ − μ2 x,   x2 = s − μ2 εR cos θ + μ1 x
//! ```
//!
//! with the current fundamental speed v, acceleration a and centre-of-mass position s
//! (`docs/physics.md` §8.1–8.2; the atan2 phase is `docs/physics.md` §4 item 10). The
//! velocities are the time derivatives of these positions along the motion, written out
//! by hand because this solver has no velocity states (`docs/physics.md` §8.3); F comes
//! from equation (2) at this state, and [`f_amplitude`] is the amplitude of its
//! oscillation (`docs/physics.md` §8.4). Quasi-static: the amplitude curve is right, but
//! there is no start transient, and near the resonance of an accelerating run the time
//! signal is off in phase (`docs/physics.md` §8.6).
//!
//! The motion belongs to the torque of the step that ended at the current communication
//! point (its value there and its rate), which the solver holds until the next step
//! begins; only F also follows the torque acting now, through equation (2), as under
//! every other solver. So no motion output depends directly on the input
//! (`docs/physics.md` §8.7).

use super::dual::{Dual, Scalar};
use super::exact::{contact_force, Motion, Outputs};
use super::fundamental::{acceleration, jerk, FundamentalMotion};
use super::params::{Derived, Initial, Params, Torque};
use super::solver::Solve;
use dop853::IntegrationError;
use real_display::Short;

/// D = √((R²ω² − v²)² + (Rκv)²) and its two terms X = R²ω² − v², Y = Rκv.
fn denominator<S: Scalar>(r: f64, d: &Derived, v: S) -> (S, S, S) {
    let x = -(v * v) + r * r * d.omega_sq;
    let y = v * (r * d.kappa);
    (x.hypot(y), x, y)
}

// Each formula takes the parameters and their derived quantities (a test may pass a
// Derived with one correction undone) and is generic over [`Scalar`], so one formula
// gives values and, on dual numbers, derivatives.

/// Amplitude of the harmonic in formula (17), A(v) = εRv²/√((R²ω² − v²)² + (Rκv)²)
/// \[m\]. Infinite only for κ = 0 at v = Rω (refused by [`check`]).
pub fn x_amplitude<S: Scalar>(p: &Params, d: &Derived, v: S) -> S {
    let (den, _, _) = denominator(p.r, d, v);
    amplitude_over(p, d, v, den)
}

/// [`x_amplitude`] with its denominator D already known.
#[inline(always)]
fn amplitude_over<S: Scalar>(p: &Params, d: &Derived, v: S, den: S) -> S {
    v * v * (d.epsilon * p.r) / den
}

/// Phase lag φ(v) = atan2(Rκv, R²ω² − v²) of the harmonic in (17) \[rad\]: in (0, π)
/// for v > 0, π/2 at v = Rω.
pub fn phase<S: Scalar>(p: &Params, d: &Derived, v: S) -> S {
    let (_, x, y) = denominator(p.r, d, v);
    y.atan2(x)
}

/// dA/dv \[s\]: with D² = X² + Y², X = R²ω² − v², Y = Rκv,
/// A' = εR (2v D² − v² (−2vX + R²κ² v)) / D³.
pub fn x_amplitude_derivative<S: Scalar>(p: &Params, d: &Derived, v: S) -> S {
    let r = p.r;
    let (den, x, _) = denominator(r, d, v);
    let dd2 = v * x * -2.0 + v * (r * r * d.kappa * d.kappa); // D·D' = (dD²/dv)/2
    (v * den * den * 2.0 - v * v * dd2) * (d.epsilon * r) / (den * den * den)
}

/// dφ/dv = Rκ(R²ω² + v²)/D² [s/m].
pub fn phase_derivative<S: Scalar>(p: &Params, d: &Derived, v: S) -> S {
    let r = p.r;
    let (den, _, _) = denominator(r, d, v);
    (v * v + r * r * d.omega_sq) * (r * d.kappa) / (den * den)
}

/// Amplitude of the contact-force oscillation that goes with (17) \[N\]:
/// |F_h| = Θ ε v² √((R²ω1² − v²)² + (Rκ1v)²) / (R³ √((R²ω² − v²)² + (Rκv)²))
/// (derivation in `docs/physics.md` §8.4; it includes the eccentric force's own share of
/// x2'').
pub fn f_amplitude<S: Scalar>(p: &Params, d: &Derived, v: S) -> S {
    let r = p.r;
    let (den, _, _) = denominator(r, d, v);
    let num = (-(v * v) + r * r * d.omega1_sq).hypot(v * (r * d.kappa1));
    v * v * num * (p.theta * d.epsilon / (r * r * r)) / den
}

/// Speed at which the (17) amplitude peaks, v* = Rω/√(1 − 2ζ²), ζ = κ/(2ω)
/// (`docs/physics.md` §4 item 11); `None` if 2ζ² ≥ 1 (no interior peak).
pub fn peak_speed(p: &Params) -> Option<f64> {
    peak_speed_with(p.r, &p.derived())
}

fn peak_speed_with(r: f64, d: &Derived) -> Option<f64> {
    let zeta_sq = d.kappa * d.kappa / (4.0 * d.omega_sq);
    let q = 1.0 - 2.0 * zeta_sq;
    (q > 0.0).then(|| r * d.omega / q.sqrt())
}

/// Quasi-static offset x̄ = a/ω1² + δ v|v|/(R ω1²) = (m1 a + c v|v|)/s \[m\].
pub fn mean_offset<S: Scalar>(p: &Params, d: &Derived, a: S, v: S) -> S {
    a / d.omega1_sq + v * v.abs() * (d.delta / (p.r * d.omega1_sq))
}

/// Refuses parameter sets where (17) is infinite: besides [`Params::validate`], the
/// damping must be positive (κ = 0 gives an unbounded amplitude at v = Rω).
pub fn check(p: &Params) -> Result<(), String> {
    p.validate()?;
    if p.k > 0.0 {
        Ok(())
    } else {
        Err(format!(
            "k = {} N.s/m is not allowed for the steady-state solution: without damping formula (17) \
             has an infinite amplitude at the resonance speed R*omega = {} m/s",
            Short(p.k),
            Short(p.derived().v_res)
        ))
    }
}

/// The steady-state outputs at fundamental speed `v`, centre-of-mass position `s`: the
/// motion of the torque `held` changing at `held_rate` (`docs/physics.md` §8), and the
/// contact force of that motion under the torque `torque` acting now (equation (2); the
/// same as `held` except just after the importer set a new value,
/// `docs/physics.md` §8.7). Pure function of its arguments, generic over [`Scalar`] for
/// exact derivatives; no allocation.
pub fn evaluate<S: Scalar>(
    p: &Params,
    d: &Derived,
    held: S,
    held_rate: S,
    torque: S,
    v: S,
    s: S,
) -> Outputs<S> {
    let r = p.r;
    let mu2 = d.m2_eff / d.total_mass;
    let Harmonic {
        mu1,
        a,
        xbar,
        sin_theta: sin_t,
        cos_theta: cos_t,
        amp,
        sin_psi,
        cos_psi,
    } = harmonic(p, d, held, v, s);
    let a_dot = jerk(p, d, held, held_rate, v);
    let xbar_dot = a_dot / d.omega1_sq + v.abs() * a * (2.0 * d.delta / (r * d.omega1_sq));
    let theta_dot = (v + xbar_dot * mu1) / r;
    let amp_v = x_amplitude_derivative(p, d, v);
    let phi_v = phase_derivative(p, d, v);
    let x = xbar + amp * cos_psi;
    let x_dot = xbar_dot + amp_v * a * cos_psi - amp * sin_psi * (theta_dot - phi_v * a);
    let com = s - cos_t * (mu2 * d.epsilon * r);
    let com_dot = v + theta_dot * sin_t * (mu2 * d.epsilon * r);
    let x1 = com - x * mu2;
    let x2 = com + x * mu1;
    let v1 = com_dot - x_dot * mu2;
    let v2 = com_dot + x_dot * mu1;
    // Equation (2) with F eliminated, at the steady state.
    let eccentric = v2 * v2 * (x2 / r).cos() * (p.m2 * p.e / (r * r));
    let a2 = (-(x * p.s) - x_dot * p.k + eccentric + torque / r) / d.m2_eff;
    Outputs {
        x,
        x_dot,
        f: contact_force(p, torque, a2),
        x1,
        v1,
        x2,
        v2,
        wheel_speed: v2 / r,
    }
}

/// What x and the rest of [`evaluate`] share: μ1, the fundamental acceleration a under
/// the held torque, the mean offset x̄, the sine and cosine of the wheel angle θ,
/// (17)'s amplitude, and the sine and cosine of θ − φ.
struct Harmonic<S> {
    mu1: f64,
    a: S,
    xbar: S,
    sin_theta: S,
    cos_theta: S,
    amp: S,
    sin_psi: S,
    cos_psi: S,
}

/// [`Harmonic`] at fundamental speed `v` and position `s`.
#[inline(always)]
fn harmonic<S: Scalar>(p: &Params, d: &Derived, held: S, v: S, s: S) -> Harmonic<S> {
    let mu1 = p.m1 / d.total_mass;
    let a = acceleration(p, d, held, v);
    let xbar = mean_offset(p, d, a, v);
    let theta = (s + xbar * mu1) / p.r;
    // ψ = θ − φ by the angle-difference identities, with cos φ = X/D and sin φ = Y/D
    // for φ = atan2(Y, X) ([`phase`]): one sine and cosine of θ, no arctangent and one
    // square root for both A and φ (θ, thousands of radians into a run, is not
    // rounded again by the subtraction either).
    let (den, x, y) = denominator(p.r, d, v);
    let amp = amplitude_over(p, d, v, den);
    let (sin_theta, cos_theta) = theta.sin_cos();
    let (cos_phi, sin_phi) = (x / den, y / den);
    let sin_psi = sin_theta * cos_phi - cos_theta * sin_phi;
    let cos_psi = cos_theta * cos_phi + sin_theta * sin_phi;
    Harmonic {
        mu1,
        a,
        xbar,
        sin_theta,
        cos_theta,
        amp,
        sin_psi,
        cos_psi,
    }
}

/// The relative displacement x of [`evaluate`] alone (the same operations: the same
/// bits): the mean offset and the harmonic of (17), without the centre of mass, the
/// speeds and the contact force, whose sines and cosines cost most of a full
/// evaluation.
pub fn relative_displacement(p: &Params, d: &Derived, held: f64, v: f64, s: f64) -> f64 {
    let h = harmonic(p, d, held, v, s);
    h.xbar + h.amp * h.cos_psi
}

/// The steady-state solver: the fundamental motion (closed-form steps, or DOP853 where
/// there is none), with (17) and the relations of `docs/physics.md` §8 evaluated on it.
/// Plain `Copy` data. Only the centre of mass is taken from the initial state; the
/// relative motion is the steady state from the start.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SteadySolver {
    /// The fundamental motion (v, s).
    pub motion: FundamentalMotion,
    /// The torque the motion outputs belong to [N m]: the value at the current time of
    /// the torque over the step that ended here (before the first step, the torque the
    /// solver started with), held until the next step begins.
    pub torque: f64,
    /// That torque's rate over the same step [N m/s].
    pub torque_rate: f64,
}

impl SteadySolver {
    /// The solver at the initial state (`init` as for
    /// [`super::exact::ExactSolver::new`]), its motion belonging to `torque`, the
    /// torque at the start.
    pub fn new(p: &Params, init: &Initial, torque: impl Into<Torque>) -> Self {
        let torque = torque.into();
        SteadySolver {
            motion: FundamentalMotion::new(p, init),
            torque: torque.value,
            torque_rate: torque.rate,
        }
    }
}

impl Solve for SteadySolver {
    /// Advances the fundamental motion from t to t_end, and holds the torque where the
    /// step ended (at the last accepted time if it failed) with its rate.
    fn advance_unanswered(
        &mut self,
        p: &Params,
        d: &Derived,
        torque: Torque,
        rtol: f64,
        t: &mut f64,
        t_end: f64,
    ) -> Result<(), IntegrationError> {
        let result = self.motion.advance(p, d, torque, rtol, t, t_end);
        self.torque = torque.at(*t);
        self.torque_rate = torque.rate;
        result
    }

    /// The outputs at the current state ([`evaluate`]): the motion of the held torque
    /// (its rate enters through the jerk in the rates), F also under `torque`, the
    /// torque acting now.
    fn outputs(&self, p: &Params, d: &Derived, torque: impl Into<Torque>) -> Outputs {
        let [v, s] = self.motion.y;
        evaluate(
            p,
            d,
            self.torque,
            self.torque_rate,
            torque.into().value,
            v,
            s,
        )
    }

    /// x alone by [`relative_displacement`]; the others from [`evaluate`].
    fn output(&self, p: &Params, d: &Derived, torque: Torque, m: Motion) -> f64 {
        match m {
            Motion::X => {
                let [v, s] = self.motion.y;
                relative_displacement(p, d, self.torque, v, s)
            }
            _ => self.outputs(p, d, torque).get(m),
        }
    }

    /// The time derivatives of the outputs along the motion of the held torque
    /// (v' = a, s' = v, M' = its rate; the torque's second derivative is zero), with
    /// F's own term M/R moving at the rate of the torque acting now.
    fn output_rates(&self, p: &Params, d: &Derived, torque: Torque) -> Outputs {
        let [v, s] = self.motion.y;
        let a = acceleration(p, d, self.torque, v);
        evaluate(
            p,
            d,
            Dual::new(self.torque, self.torque_rate),
            Dual::cst(self.torque_rate),
            Dual::new(torque.value, torque.rate),
            Dual::new(v, a),
            Dual::new(s, v),
        )
        .derivatives()
    }

    /// The partial derivatives of the outputs by the torque M acting now: only F's,
    /// since the motion belongs to the held torque.
    fn torque_sensitivities(&self, p: &Params, d: &Derived, torque: Torque) -> Outputs {
        let [v, s] = self.motion.y;
        evaluate(
            p,
            d,
            Dual::cst(self.torque),
            Dual::cst(self.torque_rate),
            Dual::new(torque.value, 1.0),
            Dual::cst(v),
            Dual::cst(s),
        )
        .derivatives()
    }

    fn fundamental_speed(&self, _p: &Params, _d: &Derived) -> f64 {
        self.motion.speed()
    }

    fn integrator(&self) -> &dyn std::fmt::Display {
        &self.motion.integrator
    }
}

// Reference formulas in tests may use std's maths: only the models' own code must be
// bit-identical across platforms (see clippy.toml).
#[allow(clippy::disallowed_methods)]
#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::exact::ExactSolver;
    use crate::model::perturbation::PerturbationSolver;

    /// Least-squares fit of `y` on the columns (1, t, cos θ, sin θ), without t unless
    /// `with_trend`, by QR (normal equations would square the condition number); returns
    /// the (cos, sin) coefficients (c1, c2): y ≈ … + c1 cos θ + c2 sin θ, i.e. amplitude
    /// √(c1² + c2²) and phase lag atan2(c2, c1) for a signal A cos(θ − φ).
    fn fit(t: &[f64], theta: &[f64], y: &[f64], with_trend: bool) -> (f64, f64) {
        let (t0, span) = (t[0], t[t.len() - 1] - t[0]);
        let cols = if with_trend { 4 } else { 3 };
        let rows = (0..t.len()).flat_map(|i| {
            let trend = with_trend.then_some((t[i] - t0) / span);
            [Some(1.0), trend, Some(theta[i].cos()), Some(theta[i].sin())]
                .into_iter()
                .flatten()
        });
        let a = nalgebra::DMatrix::from_row_iterator(t.len(), cols, rows);
        let qr = a.qr();
        let qty = qr.q().tr_mul(&nalgebra::DVector::from_column_slice(y));
        let sol = qr
            .r()
            .solve_upper_triangular(&qty)
            .expect("full column rank");
        (sol[cols - 2], sol[cols - 1])
    }

    /// Harmonic coefficients (cos, sin) against the wheel angle x2/R of the signals
    /// x, F, v1, v2, plus the mean wheelset speed over the window.
    struct Harmonics {
        x: (f64, f64),
        f: (f64, f64),
        v1: (f64, f64),
        v2: (f64, f64),
        v_mean: f64,
    }

    fn harmonics(samples: &[(f64, Outputs)], r: f64, with_trend: bool) -> Harmonics {
        let t: Vec<f64> = samples.iter().map(|s| s.0).collect();
        let th: Vec<f64> = samples.iter().map(|s| s.1.x2 / r).collect();
        let pick =
            |g: fn(&Outputs) -> f64| -> Vec<f64> { samples.iter().map(|s| g(&s.1)).collect() };
        let v2 = pick(|o| o.v2);
        Harmonics {
            x: fit(&t, &th, &pick(|o| o.x), with_trend),
            f: fit(&t, &th, &pick(|o| o.f), with_trend),
            v1: fit(&t, &th, &pick(|o| o.v1), with_trend),
            v2: fit(&t, &th, &v2, with_trend),
            v_mean: v2.iter().sum::<f64>() / v2.len() as f64,
        }
    }

    fn amp((c1, c2): (f64, f64)) -> f64 {
        c1.hypot(c2)
    }

    fn lag((c1, c2): (f64, f64)) -> f64 {
        c2.atan2(c1)
    }

    /// |a − b|/|b| for two harmonics as complex numbers.
    fn rel_diff(a: (f64, f64), b: (f64, f64)) -> f64 {
        (a.0 - b.0).hypot(a.1 - b.1) / amp(b)
    }

    /// A run at constant speed v: M = c R v² and the static offset δv²/(Rω1²) at the
    /// start. After `settle` seconds, samples over `periods` wheel revolutions.
    fn constant_speed_run<S>(
        mut solver: S,
        mut step: impl FnMut(&mut S, f64, &mut f64, f64),
        out: impl Fn(&S) -> Outputs,
        v: f64,
        r: f64,
        settle: f64,
        periods: f64,
    ) -> Vec<(f64, Outputs)> {
        let period = 2.0 * std::f64::consts::PI * r / v;
        let per = 48;
        let n = (periods * per as f64) as usize;
        let mut t = 0.0;
        step(&mut solver, 0.0, &mut t, settle);
        let mut samples = Vec::with_capacity(n);
        for i in 1..=n {
            let t1 = settle + period * i as f64 / per as f64;
            step(&mut solver, 0.0, &mut t, t1);
            samples.push((t1, out(&solver)));
        }
        samples
    }

    fn exact_harmonics(p: &Params, v: f64) -> Harmonics {
        let d = p.derived();
        let torque = p.c * p.r * v * v;
        let init = Initial {
            v0: v,
            x0: mean_offset(p, &d, 0.0, v),
            xdot0: 0.0,
            phi0: 0.0,
        };
        let samples = constant_speed_run(
            ExactSolver::new(p, &init),
            |s, _, t, t1| s.advance(p, &d, torque, 1e-11, t, t1).unwrap(),
            |s| s.outputs(p, &d, torque),
            v,
            p.r,
            14.0,
            40.0,
        );
        harmonics(&samples, p.r, true)
    }

    /// The steady solver's own harmonics at speed v over one revolution.
    fn steady_harmonics(p: &Params, v: f64) -> Harmonics {
        let d = p.derived();
        let torque = p.c * p.r * v * v; // a = 0 exactly
        let n = 96;
        let samples: Vec<(f64, Outputs)> = (0..n)
            .map(|i| {
                let s = 2.0 * std::f64::consts::PI * p.r * i as f64 / n as f64;
                (i as f64, evaluate(p, &d, torque, 0.0, torque, v, s))
            })
            .collect();
        harmonics(&samples, p.r, false)
    }

    /// Formula (17) against the exact model at constant speed below, near, at and above
    /// the resonance: amplitude and phase of x against the wheel angle x2/R, and the
    /// force, bogie and wheelset speed harmonics of the steady solver.
    #[test]
    fn steady_state_matches_exact_at_constant_speed() {
        let p = Params::default();
        let d = p.derived();
        for v in [0.6, 0.9, 1.0, 1.1, 1.5].map(|ratio| ratio * d.v_res) {
            let ex = exact_harmonics(&p, v);
            // The O(ε²) mean eccentric force drifts the speed slightly (docs/physics.md §7):
            // evaluate the formulas at the measured mean speed.
            let vm = ex.v_mean;
            let (a_ex, a_17) = (amp(ex.x), x_amplitude(&p, &p.derived(), vm));
            let (p_ex, p_17) = (lag(ex.x), phase(&p, &p.derived(), vm));
            let (f_ex, f_17) = (amp(ex.f), f_amplitude(&p, &p.derived(), vm));
            let st = steady_harmonics(&p, vm);
            let errs = [
                (a_ex - a_17).abs() / a_17,
                (p_ex - p_17).abs() / p_17,
                (f_ex - f_17).abs() / f_17,
                rel_diff(st.x, ex.x),
                rel_diff(st.f, ex.f),
                rel_diff(st.v1, ex.v1),
                rel_diff(st.v2, ex.v2),
            ];
            eprintln!(
                "v = {v:.3} (mean {vm:.5}): A exact {a_ex:e} (17) {a_17:e}; phi exact {p_ex:.6} (17) {p_17:.6}; \
                 |F_h| exact {f_ex:.3} formula {f_17:.3}; |v1_h| {:e} |v2_h| {:e}; rel errors \
                 [A, phi, F, x, F, v1, v2] = {errs:?}",
                amp(ex.v1),
                amp(ex.v2)
            );
            for (i, e) in errs.iter().enumerate() {
                assert!(*e < 5e-4, "v = {v}: error {i} = {e:e}");
            }
        }
    }

    /// The printed κ2 = k/m2 against the corrected k/m2*: the exact model's peak
    /// amplitude (constant speed at the peak speed) agrees with the corrected (17) and
    /// with the corrected perturbation solver, while the printed κ2 gives about half.
    #[test]
    fn kappa2_correction_is_pinned_by_the_exact_model() {
        let p = Params::default();
        let d = p.derived();
        let mut printed = d;
        printed.kappa2 = p.k / p.m2;
        printed.kappa = printed.kappa1 + printed.kappa2;
        printed.lambda_sq = 4.0 * printed.omega_sq - printed.kappa * printed.kappa;

        let v_pk = peak_speed(&p).unwrap();
        let v_pk_printed = peak_speed_with(p.r, &printed).unwrap();
        let a_corr = x_amplitude(&p, &d, v_pk);
        let a_printed = x_amplitude(&p, &printed, v_pk_printed);
        let ex = exact_harmonics(&p, v_pk);
        let a_ex = amp(ex.x);

        // The perturbation solver at the same constant speed, with each Derived.
        let pert = |dd: &Derived| {
            let torque = p.c * p.r * v_pk * v_pk;
            let init = Initial {
                v0: v_pk,
                x0: mean_offset(&p, dd, 0.0, v_pk),
                xdot0: 0.0,
                phi0: 0.0,
            };
            let samples = constant_speed_run(
                PerturbationSolver::new(
                    &p,
                    &init,
                    crate::model::perturbation::Expansion::FirstOrder,
                ),
                |s, _, t, t1| s.advance(&p, dd, torque, 1e-11, t, t1).unwrap(),
                |s| s.outputs(&p, dd, torque),
                v_pk,
                p.r,
                14.0,
                40.0,
            );
            amp(harmonics(&samples, p.r, true).x)
        };
        let (pt_corr, pt_printed) = (pert(&d), pert(&printed));
        eprintln!(
            "peak: exact {a_ex:e} at {v_pk:.4} m/s; (17) corrected {a_corr:e}, printed {a_printed:e} \
             at {v_pk_printed:.4}; perturbation corrected {pt_corr:e}, printed {pt_printed:e}; \
             ratios printed/exact: (17) {:.4}, perturbation {:.4}",
            a_printed / a_ex,
            pt_printed / a_ex
        );
        assert!((a_corr / a_ex - 1.0).abs() < 1e-3);
        assert!((pt_corr / a_ex - 1.0).abs() < 1e-3);
        assert!((0.45..0.65).contains(&(a_printed / a_ex)));
        assert!((0.45..0.65).contains(&(pt_printed / a_ex)));
    }

    /// The rates are the time derivatives of the positions along the motion: central
    /// differences of x, x1, x2 on the integrated fundamental motion (accelerating,
    /// near the resonance, where A and φ change fastest with v).
    #[test]
    fn rates_are_derivatives_along_the_motion() {
        let p = Params {
            c: 5.0,
            ..Default::default()
        };
        let d = p.derived();
        let torque = 6000.0;
        let init = Initial {
            v0: 19.3,
            x0: 0.0,
            xdot0: 0.0,
            phi0: 0.2,
        };
        let h = 1e-5;
        let mut s = SteadySolver::new(&p, &init, torque);
        let mut t = 0.0;
        for k in 1..=20 {
            let t_mid = 0.05 * k as f64;
            s.advance(&p, &d, torque, 1e-13, &mut t, t_mid - h).unwrap();
            let lo = s.outputs(&p, &d, torque);
            s.advance(&p, &d, torque, 1e-13, &mut t, t_mid).unwrap();
            let mid = s.outputs(&p, &d, torque);
            s.advance(&p, &d, torque, 1e-13, &mut t, t_mid + h).unwrap();
            let hi = s.outputs(&p, &d, torque);
            let fd = |g: fn(&Outputs) -> f64| (g(&hi) - g(&lo)) / (2.0 * h);
            let checks = [
                (fd(|o| o.x), mid.x_dot, 46.0 * 3e-3),
                (fd(|o| o.x1), mid.v1, 20.0),
                (fd(|o| o.x2), mid.v2, 20.0),
            ];
            for (i, (num, ana, scale)) in checks.iter().enumerate() {
                assert!(
                    (num - ana).abs() < 1e-6 * scale,
                    "t = {t_mid}: rate {i}: finite difference {num} vs {ana}"
                );
            }
        }
    }

    /// Closed-form checks of the formulas: phase π/2 at Rω, the peak at v*, the
    /// derivatives against finite differences, the force amplitude's limits, and the
    /// sign convention for v < 0.
    #[test]
    fn formula_properties() {
        let p = Params::default();
        let d = p.derived();
        assert!((phase(&p, &p.derived(), d.v_res) - std::f64::consts::FRAC_PI_2).abs() < 1e-14);
        let v_pk = peak_speed(&p).unwrap();
        assert!((v_pk - 19.75).abs() < 0.01, "{v_pk}");
        assert!((x_amplitude(&p, &p.derived(), v_pk) - 2.62e-3).abs() < 0.01e-3);
        for dv in [-1e-3, 1e-3] {
            assert!(x_amplitude(&p, &p.derived(), v_pk + dv) < x_amplitude(&p, &p.derived(), v_pk));
        }
        for v in [3.0, 15.0, 19.7, 25.0, 40.0] {
            let h = 1e-6;
            let fd_a = (x_amplitude(&p, &p.derived(), v + h)
                - x_amplitude(&p, &p.derived(), v - h))
                / (2.0 * h);
            let fd_p =
                (phase(&p, &p.derived(), v + h) - phase(&p, &p.derived(), v - h)) / (2.0 * h);
            assert!(
                (fd_a - x_amplitude_derivative(&p, &p.derived(), v)).abs()
                    < 1e-7 * fd_a.abs().max(1e-6)
            );
            assert!((fd_p - phase_derivative(&p, &p.derived(), v)).abs() < 1e-6 * fd_p.abs());
        }
        // Far above resonance the ratio of the two polynomials tends to 1, so the
        // force amplitude tends to Θ ε v²/R³ (the wheel oscillates by εR against the
        // rigid rest: x2_h → −μ2 εR − μ1 εR = −εR, X = −εR).
        let v = 1e4;
        let lim = p.theta * d.epsilon * v * v / p.r.powi(3);
        assert!((f_amplitude(&p, &p.derived(), v) / lim - 1.0).abs() < 1e-3);
        // The anti-resonance at Ω = ω1: the force amplitude has a local minimum there.
        let v1 = p.r * d.omega1_sq.sqrt();
        assert!(f_amplitude(&p, &p.derived(), v1) < f_amplitude(&p, &p.derived(), 0.9 * v1));
        assert!(f_amplitude(&p, &p.derived(), v1) < f_amplitude(&p, &p.derived(), 1.1 * v1));
        // Backwards: same amplitude, opposite phase.
        assert_eq!(
            x_amplitude(&p, &p.derived(), -12.0),
            x_amplitude(&p, &p.derived(), 12.0)
        );
        assert!((phase(&p, &p.derived(), -12.0) + phase(&p, &p.derived(), 12.0)).abs() < 1e-15);
        assert!(check(&p).is_ok());
        let p0 = Params { k: 0.0, ..p };
        assert!(check(&p0).unwrap_err().contains("infinite amplitude"));
    }
}
