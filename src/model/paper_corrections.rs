//! Tests that pin the corrections of `docs/physics.md` §4 to the paper's printed formulas:
//! each correction is checked against an independent reference (the exact solver or a
//! closed form) by a check that the printed form fails. Items 1, 5 and 6 run the printed
//! form beside the corrected one; the order tests of items 2 and 4 run the corrected
//! series only (the printed forms, run once by hand, give first-order error ratios of
//! 4.0 and 2.0 and fail them).
//!
//! Where each item is pinned:
//!
//! | §4 item | correction | test |
//! |---|---|---|
//! | 1 | κ2 = k/m2* | `steady::tests::kappa2_correction_is_pinned_by_the_exact_model` (printed: peak × ~0.55) |
//! | 2 | (ω2 v/ω1)² in (4) | `perturbation::tests::error_is_second_order_in_delta` (printed: error O(δ), ratio ~4 not 16) |
//! | 4 | 1/R in (12) | `perturbation::tests::error_is_second_order_in_epsilon` (printed: error O(ε), ratio ~2 not 4) |
//! | 5 | e^{−κ(t−τ)/2} in Step 1 | [`step_1_kernel_decays`] |
//! | 6 | one ω2² u0 in Step 3 | [`step_3_counts_each_term_once`] |
//! | 8 | v(0) = centre-of-mass speed | `perturbation::tests::zeroth_order_centre_of_mass_follows_fundamental_motion` |
//! | 10 | φ = atan2(Rκv, R²ω² − v²) | `steady::tests::steady_state_matches_exact_at_constant_speed` (above resonance the printed arctan is off by π) |
//!
//! Items 3 (v, a of the fundamental motion), 7 (OCR) and 9 (v0² in (16), which only
//! feeds (17)) have no printed alternative that could run; (17) itself is pinned by
//! the constant-speed comparison with the exact model.

// Reference formulas in tests may use std's maths: only the models' own code must be
// bit-identical across platforms (see clippy.toml).
#![allow(clippy::disallowed_methods)]

use super::exact::ExactSolver;
use super::params::{Initial, Params};
use super::solver::Solve;

/// Composite Simpson rule over samples on a uniform grid (even number of intervals).
fn simpson(h: f64, f: &[f64]) -> f64 {
    let n = f.len() - 1;
    assert!(n.is_multiple_of(2) && n >= 2);
    let mut s = f[0] + f[n];
    for (i, fi) in f.iter().enumerate().take(n).skip(1) {
        s += if i % 2 == 1 { 4.0 } else { 2.0 } * fi;
    }
    s * h / 3.0
}

/// The linear case (e = c = 0: the perturbation series is exact and the fundamental
/// acceleration a = M/(R (m1 + m2*)) is constant), sampled from the exact solver on a
/// uniform grid: (t, x, ẋ, x2) at each node.
struct Linear {
    p: Params,
    init: Initial,
    torque: f64,
    h: f64,
    samples: Vec<(f64, f64, f64, f64)>,
}

fn linear_run() -> Linear {
    let p = Params {
        e: 0.0,
        c: 0.0,
        ..Default::default()
    };
    let d = p.derived();
    let init = Initial {
        v0: 5.0,
        x0: 1e-3,
        xdot0: 0.02,
        phi0: 0.2,
    };
    let torque = 1500.0;
    let (t_end, n) = (3.0, 12_000); // Simpson error ~1e-10 relative at h = 0.25 ms
    let h = t_end / n as f64;
    let mut ex = ExactSolver::new(&p, &init);
    let mut t = 0.0;
    let mut samples = Vec::with_capacity(n + 1);
    for i in 0..=n {
        let t1 = i as f64 * h;
        if i > 0 {
            ex.advance(&p, &d, torque, 1e-13, &mut t, t1).unwrap();
        }
        let o = ex.outputs(&p, &d, torque);
        samples.push((t1, o.x, o.x_dot, o.x2));
    }
    Linear {
        p,
        init,
        torque,
        h,
        samples,
    }
}

/// Step 1's formula, u0(T) = e^{−κT/2}(C1 cos(λT/2) + C2 sin(λT/2)) plus
/// (ω/ω1)² (2/λ) ∫0^T a K(T − τ) dτ, with the kernel `kernel_sign` = −1 (corrected,
/// e^{−κ(T−τ)/2} sin(λ(T−τ)/2)) or +1 (printed, e^{+κ(T−τ)/2} …), against the exact x(T).
#[test]
fn step_1_kernel_decays() {
    let run = linear_run();
    let (p, init) = (&run.p, &run.init);
    let d = p.derived();
    let a = run.torque / (p.r * d.total_mass);
    let lambda = d.lambda_sq.sqrt();
    let (c1, c2) = (init.x0, (d.kappa * init.x0 + 2.0 * init.xdot0) / lambda);
    let (t_end, x_exact) = {
        let last = run.samples.last().unwrap();
        (last.0, last.1)
    };
    let step1 = |kernel_sign: f64| {
        let integrand: Vec<f64> = run
            .samples
            .iter()
            .map(|&(tau, ..)| {
                let s = t_end - tau;
                a * (kernel_sign * d.kappa * s / 2.0).exp() * (lambda * s / 2.0).sin()
            })
            .collect();
        let homogeneous = (-d.kappa * t_end / 2.0).exp()
            * (c1 * (lambda * t_end / 2.0).cos() + c2 * (lambda * t_end / 2.0).sin());
        homogeneous + d.omega_sq / d.omega1_sq * 2.0 / lambda * simpson(run.h, &integrand)
    };
    let (corrected, printed) = (step1(-1.0), step1(1.0));
    eprintln!("u0({t_end}): exact {x_exact:e}, corrected {corrected:e}, printed {printed:e}");
    assert!(
        (corrected - x_exact).abs() < 1e-9 * x_exact.abs(),
        "{corrected} vs {x_exact}"
    );
    assert!(
        (printed - x_exact).abs() > x_exact.abs(),
        "{printed} vs {x_exact}"
    );
}

/// Step 3's formula, u20(T) = (ω/ω1)² (s(T) − v0 T) − ∫0^T (T − τ)(κ2 u0' + ω2² u0) dτ
/// plus x2'(0) T + x2(0) (the double integral written as one), with u0 = x from the
/// exact solver, against the exact x2(T); the printed form counts ω2² u0 twice.
#[test]
fn step_3_counts_each_term_once() {
    let run = linear_run();
    let (p, init) = (&run.p, &run.init);
    let d = p.derived();
    let a = run.torque / (p.r * d.total_mass);
    let (t_end, x2_exact) = {
        let last = run.samples.last().unwrap();
        (last.0, last.3)
    };
    let x2_0 = p.r * init.phi0;
    let v2_0 = init.v0 + init.xdot0;
    let step3 = |omega2_sq_count: f64| {
        let integrand: Vec<f64> = run
            .samples
            .iter()
            .map(|&(tau, x, xd, _)| {
                (t_end - tau) * (d.kappa2 * xd + omega2_sq_count * d.omega2_sq * x)
            })
            .collect();
        // s − v0 t = a t²/2 at constant a.
        d.omega_sq / d.omega1_sq * (a * t_end * t_end / 2.0) - simpson(run.h, &integrand)
            + v2_0 * t_end
            + x2_0
    };
    let (corrected, printed) = (step3(1.0), step3(2.0));
    eprintln!("u20({t_end}): exact {x2_exact}, corrected {corrected}, printed {printed}");
    assert!(
        (corrected - x2_exact).abs() < 1e-9,
        "{corrected} vs {x2_exact}"
    );
    assert!((printed - x2_exact).abs() > 0.1, "{printed} vs {x2_exact}");
}
