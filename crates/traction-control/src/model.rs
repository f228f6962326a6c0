//! The controller's equations, free of FMI: a PI speed controller with back-calculation
//! anti-windup, torque limits and a torque-rate (jerk) limit, following a ramp setpoint.
//!
//! ```text
//! v_set(t) = v_start + sign(v_target − v_start)·min(a_ref·max(0, t − t_start), |v_target − v_start|)
//! e        = v_set(t) − v_meas(t)
//! T_dem    = K_p·e + z                                   (PI demand; z is the integral part)
//! T_sat    = clamp(T_dem, T_min, T_max)                  (torque limits)
//! z'       = (K_p/T_i)·e + (T_sat − T_dem)/T_t           (back-calculation anti-windup)
//! T'       = clamp((T_sat − T)/tau, −dTdt_max, dTdt_max) (inverter torque loop, jerk limit)
//! ```
//!
//! The output is the state T, so the controller has no direct feedthrough from v_meas.
//! States (z, T) start at (T0, T0). The equations and defaults beside the wheelset's:
//! `docs/physics.md` §10–11 (at the workspace root).

use dop853::{Dop853, IntegrationError, OdeSystem, Tolerance};
use real_display::Short;

/// The controller's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// Setpoint before the ramp [m/s].
    pub v_start: f64,
    /// Setpoint after the ramp [m/s].
    pub v_target: f64,
    /// Ramp rate, > 0 [m/s²].
    pub a_ref: f64,
    /// Start of the ramp \[s\].
    pub t_start: f64,
    /// Proportional gain [N m per m/s].
    pub k_p: f64,
    /// Integral time \[s\].
    pub t_i: f64,
    /// Anti-windup tracking time \[s\].
    pub t_t: f64,
    /// Upper torque limit [N m].
    pub torque_max: f64,
    /// Lower torque limit [N m].
    pub torque_min: f64,
    /// Torque-rate limit [N m/s].
    pub torque_rate_max: f64,
    /// Torque-loop time constant \[s\].
    pub tau: f64,
}

/// Index of the integral part in the state.
pub const INTEGRAL: usize = 0;
/// Index of the torque command in the state.
pub const TORQUE: usize = 1;

impl Params {
    /// Refuses values without meaning, one parameter at a time (relations between
    /// parameters are [`Params::check`]'s).
    pub fn validate(&self) -> Result<(), String> {
        for (name, value, unit) in [
            ("a_ref", self.a_ref, "m/s2"),
            ("T_i", self.t_i, "s"),
            ("T_t", self.t_t, "s"),
            ("dTdt_max", self.torque_rate_max, "N.m/s"),
            ("tau", self.tau, "s"),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(format!(
                    "{name} = {} {unit} is not allowed: it must be > 0",
                    Short(value)
                ));
            }
        }
        if !(self.k_p.is_finite() && self.k_p >= 0.0) {
            return Err(format!(
                "K_p = {} is not allowed: it must be >= 0",
                Short(self.k_p)
            ));
        }
        Ok(())
    }

    /// The relations between parameters, checked when the run starts: T_min < T_max and
    /// the initial torque `t0` within them.
    pub fn check(&self, t0: f64) -> Result<(), String> {
        // (The layer admits finite values only.)
        if self.torque_min >= self.torque_max {
            return Err(format!(
                "T_min = {} N.m must be < T_max = {} N.m",
                Short(self.torque_min),
                Short(self.torque_max)
            ));
        }
        if !(self.torque_min..=self.torque_max).contains(&t0) {
            return Err(format!(
                "T0 = {} N.m must lie within [T_min, T_max] = [{}, {}] N.m",
                Short(t0),
                Short(self.torque_min),
                Short(self.torque_max)
            ));
        }
        Ok(())
    }

    /// When the setpoint reaches v_target.
    pub fn t_reach(&self) -> f64 {
        self.t_start + (self.v_target - self.v_start).abs() / self.a_ref
    }

    /// The setpoint at time `t`.
    pub fn setpoint(&self, t: f64) -> f64 {
        let span = self.v_target - self.v_start;
        let ramp = (self.a_ref * (t - self.t_start).max(0.0)).min(span.abs());
        self.v_start + ramp.copysign(span)
    }

    /// The setpoint's rate at `t`, from the right (the rate over the coming interval).
    pub fn setpoint_rate(&self, t: f64) -> f64 {
        let span = self.v_target - self.v_start;
        if span != 0.0 && t >= self.t_start && t < self.t_reach() {
            self.a_ref.copysign(span)
        } else {
            0.0
        }
    }

    /// (T_dem, T_sat) for the integral part `z` and the speed error `e`.
    pub fn demand(&self, z: f64, e: f64) -> (f64, f64) {
        let dem = self.k_p * e + z;
        (dem, dem.clamp(self.torque_min, self.torque_max))
    }

    /// The change of the rates (z', T') for a change `dy` of the state and `de` of the
    /// speed error: the rates are piecewise linear (the clamps), so this is exact away
    /// from the kinks, where each clamp counts as inside while strictly inside.
    pub fn rates_jacobian(&self, y: &[f64; 2], e: f64, dy: &[f64; 2], de: f64) -> [f64; 2] {
        let (dem, sat) = self.demand(y[INTEGRAL], e);
        let d_dem = self.k_p * de + dy[INTEGRAL];
        let inside = self.torque_min < dem && dem < self.torque_max;
        let d_sat = if inside { d_dem } else { 0.0 };
        let u = (sat - y[TORQUE]) / self.tau;
        let d_u = (d_sat - dy[TORQUE]) / self.tau;
        [
            self.k_p / self.t_i * de + (d_sat - d_dem) / self.t_t,
            if u.abs() < self.torque_rate_max {
                d_u
            } else {
                0.0
            },
        ]
    }

    /// The rates (z', T') at state `y` with the speed error `e`.
    pub fn rates(&self, y: &[f64; 2], e: f64) -> [f64; 2] {
        let (dem, sat) = self.demand(y[INTEGRAL], e);
        [
            self.k_p / self.t_i * e + (sat - dem) / self.t_t,
            ((sat - y[TORQUE]) / self.tau).clamp(-self.torque_rate_max, self.torque_rate_max),
        ]
    }
}

/// An input over a step (the integrator crate's, shared by the models).
pub use dop853::Ramp;

/// The equations over one step.
pub struct Equations<'a> {
    /// Parameters.
    pub p: &'a Params,
    /// The measured speed over the step.
    pub v_meas: Ramp,
}

impl OdeSystem<2> for Equations<'_> {
    fn rhs(&self, t: f64, y: &[f64; 2], dy: &mut [f64; 2]) {
        *dy = self.p.rates(y, self.p.setpoint(t) - self.v_meas.at(t));
    }
}

/// Error weights: both states are torques, relative to 1 N m plus their magnitude.
pub fn tolerance(rtol: f64) -> Tolerance<2> {
    Tolerance {
        rtol,
        nominal: [1.0, 1.0],
        relative: [1.0, 1.0],
    }
}

/// The controller's solver: its state and the integrator's memory, plain data.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Controller {
    /// (z, T).
    pub y: [f64; 2],
    /// DOP853's step size and counters.
    pub integrator: Dop853,
}

impl Controller {
    /// A controller whose torque command and integral part start at `t0`.
    pub fn new(t0: f64) -> Self {
        Controller {
            y: [t0, t0],
            integrator: Dop853::default(),
        }
    }

    /// Advances from `t` to `t_end` with the measured speed `v_meas`. The setpoint's
    /// corners (t_start, t_reach) end an integration piece each, so the integrator never
    /// steps across a kink it knows of. On error (t, y) stay at the last accepted step.
    pub fn advance(
        &mut self,
        p: &Params,
        v_meas: Ramp,
        rtol: f64,
        t: &mut f64,
        t_end: f64,
    ) -> Result<(), IntegrationError> {
        let eq = Equations { p, v_meas };
        let tol = tolerance(rtol);
        for corner in [p.t_start, p.t_reach()] {
            if *t < corner && corner < t_end {
                self.integrator
                    .integrate(&eq, t, &mut self.y, corner, &tol)?;
            }
        }
        self.integrator.integrate(&eq, t, &mut self.y, t_end, &tol)
    }
}

// Reference formulas in tests may use std's maths: only the models' own code must be
// bit-identical across platforms (see clippy.toml).
#[allow(clippy::disallowed_methods)]
#[cfg(test)]
mod tests {
    use super::*;

    /// The defaults of modelDescription.xml.in.
    const P: Params = Params {
        v_start: 1.0,
        v_target: 25.0,
        a_ref: 0.3,
        t_start: 0.0,
        k_p: 870.0,
        t_i: 4.0,
        t_t: 2.0,
        torque_max: 800.0,
        torque_min: -800.0,
        torque_rate_max: 870.0,
        tau: 0.05,
    };

    /// Runs the controller from `y0` against a measured speed held at `v` over [0, t_end]
    /// in steps of `h`; returns (t, y) after each step.
    fn run(p: &Params, y0: [f64; 2], v: f64, t_end: f64, h: f64) -> Vec<(f64, [f64; 2])> {
        let mut c = Controller {
            y: y0,
            ..Default::default()
        };
        let mut t = 0.0;
        let n = (t_end / h).round() as usize;
        (1..=n)
            .map(|k| {
                let v_meas = Ramp {
                    value: v,
                    rate: 0.0,
                    t0: t,
                };
                c.advance(p, v_meas, 1e-11, &mut t, k as f64 * h).unwrap();
                (t, c.y)
            })
            .collect()
    }

    /// A setpoint held (no ramp) at 10 m/s.
    const HELD: Params = Params {
        v_start: 10.0,
        v_target: 10.0,
        ..P
    };

    #[test]
    fn setpoint_profile() {
        assert_eq!(P.setpoint(-1.0), 1.0);
        assert_eq!(P.setpoint(0.0), 1.0);
        assert!((P.setpoint(10.0) - 4.0).abs() < 1e-15);
        assert_eq!(P.t_reach(), 80.0);
        assert_eq!(P.setpoint(80.0), 25.0);
        assert_eq!(P.setpoint(1e6), 25.0);
        assert_eq!(P.setpoint_rate(0.0), 0.3);
        assert_eq!(P.setpoint_rate(80.0), 0.0);
        let braking = Params {
            v_start: 20.0,
            v_target: 5.0,
            t_start: 2.0,
            ..P
        };
        assert!((braking.setpoint(12.0) - 17.0).abs() < 1e-12);
        assert_eq!(braking.setpoint(1e3), 5.0);
        assert_eq!(braking.setpoint_rate(3.0), -0.3);
        assert_eq!(HELD.setpoint_rate(5.0), 0.0);
    }

    /// No error: the command stays where it started (bumpless), exactly.
    #[test]
    fn steady_state_holds_the_torque() {
        for (t, y) in run(&HELD, [123.0, 123.0], 10.0, 5.0, 0.1) {
            assert_eq!(y, [123.0, 123.0], "t = {t}");
        }
    }

    /// A small constant error, limits inactive: the PI demand is the ramp K_p e + K_i e t,
    /// and T follows it through the first-order lag: T = A + B (t − tau) + (B tau − A) e^{−t/tau}.
    #[test]
    fn linear_regime_is_the_lagged_pi_ramp() {
        let e = 0.01;
        let (a, b) = (P.k_p * e, P.k_p / P.t_i * e);
        let mut worst = 0.0f64;
        for (t, y) in run(&HELD, [0.0, 0.0], 10.0 - e, 3.0, 0.01) {
            let want = a + b * (t - P.tau) + (b * P.tau - a) * (-t / P.tau).exp();
            worst = worst.max((y[TORQUE] - want).abs());
            assert!((y[INTEGRAL] - b * t).abs() < 1e-9);
        }
        assert!(worst < 1e-8, "worst {worst:e} N m");
    }

    /// A large error: the command rises at exactly the rate limit, then sits at T_max.
    #[test]
    fn torque_rises_at_the_jerk_limit_to_the_torque_limit() {
        let out = run(&HELD, [0.0, 0.0], 0.0, 3.0, 0.01);
        for &(t, y) in &out {
            // Until (T_max − T)/tau falls below the limit, at T = T_max − tau·dTdt_max.
            if t < 0.85 {
                assert!(
                    (y[TORQUE] - P.torque_rate_max * t).abs() < 1e-9,
                    "t = {t}: {}",
                    y[TORQUE]
                );
            }
        }
        let end = out.last().unwrap().1[TORQUE];
        assert!((end - P.torque_max).abs() < 1e-6, "{end}");
    }

    /// Saturated with a constant error e: the back-calculation holds the integral part to
    /// z' = K_i e + (T_max − K_p e − z)/T_t, so z → z* = T_max − K_p e + T_t K_i e
    /// exponentially with time constant T_t instead of growing without bound, and the
    /// command leaves the limit within a rate-limited swing once the error reverses.
    #[test]
    fn anti_windup_bounds_the_integral_and_recovers_quickly() {
        let e = 10.0;
        let ki = P.k_p / P.t_i;
        let z_star = P.torque_max - P.k_p * e + P.t_t * ki * e;
        let out = run(&HELD, [0.0, 0.0], 10.0 - e, 100.0, 0.1);
        let mut worst = 0.0f64;
        for &(t, y) in &out {
            let want = z_star + (0.0 - z_star) * (-t / P.t_t).exp();
            worst = worst.max((y[INTEGRAL] - want).abs());
        }
        assert!(worst < 1e-6, "worst {worst:e}");
        let y_end = out.last().unwrap().1;
        assert!((y_end[TORQUE] - P.torque_max).abs() < 1e-9);
        // Without anti-windup z would have reached K_i e · 100 s = 217 500 N m.
        // The speed now 1 m/s above the setpoint: the demand drops to the lower limit at
        // once, T falls at the rate limit and crosses zero after T_max/dTdt_max = 0.92 s.
        let mut c = Controller {
            y: y_end,
            ..Default::default()
        };
        let mut t = 0.0;
        let v = Ramp {
            value: 11.0,
            rate: 0.0,
            t0: 0.0,
        };
        c.advance(&HELD, v, 1e-11, &mut t, 0.9).unwrap();
        assert!(c.y[TORQUE] > 0.0);
        c.advance(&HELD, v, 1e-11, &mut t, 0.95).unwrap();
        assert!(c.y[TORQUE] < 0.0, "{}", c.y[TORQUE]);
    }

    /// The defaults close a stable speed loop around one wheelset's share of the car
    /// (rigid, 13.1 t incl. rotating inertia, i = 6.5, R = 0.43 m, no drag): the
    /// setpoint ramp is tracked with a vanishing error (the loop is of type 2) and the
    /// hold at v_target is reached without a large overshoot.
    #[test]
    fn defaults_close_a_stable_loop_that_tracks_the_ramp() {
        let m_eq = 10_000.0 + 1_500.0 + 300.0 / (0.43 * 0.43);
        let gain = 6.5 / (0.43 * m_eq); // v' per motor torque
        let (h, mut t, mut v) = (0.01, 0.0, 1.0);
        let mut c = Controller::new(0.0);
        let (mut err_at_60, mut v_max) = (f64::NAN, 0.0f64);
        for k in 1..=12_000 {
            let t_end = k as f64 * h;
            let torque0 = c.y[TORQUE];
            // The measured speed extrapolated with the plant's acceleration (an input
            // derivative): held instead, it lags by a_ref·h/2 = 1.5 mm/s on the ramp.
            let v_meas = Ramp {
                value: v,
                rate: gain * torque0,
                t0: t,
            };
            c.advance(&P, v_meas, 1e-9, &mut t, t_end).unwrap();
            // The plant by the trapezoidal rule on the torque (smooth at this step).
            v += gain * 0.5 * (torque0 + c.y[TORQUE]) * h;
            if k == 6_000 {
                err_at_60 = P.setpoint(t) - v;
            }
            v_max = v_max.max(v);
        }
        eprintln!("closed loop: error at 60 s {err_at_60:e} m/s, largest speed {v_max} m/s");
        assert!(
            err_at_60.abs() < 1e-4,
            "tracking error at 60 s: {err_at_60}"
        );
        assert!(v_max < 25.0 + 0.5, "overshoot to {v_max}");
        assert!((v - 25.0).abs() < 1e-3, "v(120) = {v}");
    }

    #[test]
    fn refuses_unphysical_parameters() {
        assert!(P.validate().is_ok() && P.check(0.0).is_ok());
        for bad in [
            Params { a_ref: 0.0, ..P },
            Params { t_i: 0.0, ..P },
            Params { t_t: -1.0, ..P },
            Params {
                torque_rate_max: 0.0,
                ..P
            },
            Params { tau: 0.0, ..P },
            Params { k_p: -1.0, ..P },
        ] {
            assert!(bad.validate().unwrap_err().contains("is not allowed"));
        }
        assert!(Params {
            torque_min: 900.0,
            ..P
        }
        .check(0.0)
        .is_err());
        assert!(P.check(801.0).unwrap_err().contains("T0"));
    }
}
