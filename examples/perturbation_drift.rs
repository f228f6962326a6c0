//! Measures how far each approximate solver drifts from the exact one over the default
//! experiment (0–100 s at M = 1500 N m from 1 m/s, through the resonance), at the
//! default eccentricity e and at multiples of it.
//!
//! Usage: `[RTOL=1e-10] [H=0.005] cargo run --release --example perturbation_drift --
//! [E_FACTORS…]` (default factors 1 4; H is the communication step, RTOL the
//! solvers' relative tolerance). Prints, per solver and factor, max |x − x_exact| over the
//! run as a fraction of the exact run's peak |x − x̄| oscillation amplitude, and the
//! wall time of the approximate run.
use wheelset_bogie::model::perturbation::{Expansion, PerturbationSolver};
use wheelset_bogie::model::{ExactSolver, Initial, Params};

const T_END: f64 = 100.0;
const TORQUE: f64 = 1500.0;

fn main() {
    let rtol: f64 = std::env::var("RTOL").map_or(1e-10, |s| s.parse().expect("RTOL"));
    let h: f64 = std::env::var("H").map_or(0.005, |s| s.parse().expect("H"));
    let factors: Vec<f64> = std::env::args()
        .skip(1)
        .map(|s| s.parse().expect("a number"))
        .collect();
    let factors = if factors.is_empty() {
        vec![1.0, 4.0]
    } else {
        factors
    };
    let init = Initial {
        v0: 1.0,
        x0: 0.0,
        xdot0: 0.0,
        phi0: 0.0,
    };
    let n = (T_END / h).round() as usize;
    for f in factors {
        let p = Params {
            e: Params::default().e * f,
            ..Default::default()
        };
        let d = p.derived();
        let mut ex = ExactSolver::new(&p, &init);
        let mut te = 0.0;
        let mut xe = Vec::with_capacity(n);
        let start = std::time::Instant::now();
        for k in 1..=n {
            ex.advance(&p, &d, TORQUE, rtol, &mut te, k as f64 * h)
                .unwrap();
            xe.push(ex.outputs(&p, &d, TORQUE).x);
        }
        println!(
            "e = {f} x default: exact: {:.1} ms, {} steps",
            start.elapsed().as_secs_f64() * 1e3,
            ex.stats().steps
        );
        // Peak oscillation amplitude: half the largest max–min over a 0.2 s window.
        let w = ((0.2 / h).round() as usize).max(2);
        let peak = xe
            .windows(w)
            .map(|s| {
                let (lo, hi) = s
                    .iter()
                    .fold((f64::MAX, f64::MIN), |(lo, hi), &x| (lo.min(x), hi.max(x)));
                0.5 * (hi - lo)
            })
            .fold(0.0, f64::max);
        for expansion in [Expansion::FirstOrder, Expansion::Corrected] {
            let mut pt = PerturbationSolver::new(&p, &init, expansion);
            let mut tp = 0.0;
            let mut err = 0.0f64;
            let mut at = 0.0;
            let start = std::time::Instant::now();
            for (k, &x) in xe.iter().enumerate() {
                let t1 = (k + 1) as f64 * h;
                pt.advance(&p, &d, TORQUE, rtol, &mut tp, t1).unwrap();
                let e = (pt.outputs(&p, &d, TORQUE).x - x).abs();
                if e > err {
                    err = e;
                    at = t1;
                }
            }
            let el = start.elapsed();
            println!(
                "e = {f} x default: {expansion:?}: max |x - x_exact| = {err:.3e} m = {:.2} % of the peak amplitude {peak:.4e} m (at t = {at:.2} s), {:.1} ms, {} steps",
                100.0 * err / peak,
                el.as_secs_f64() * 1e3,
                pt.stats().steps
            );
        }
    }
}
