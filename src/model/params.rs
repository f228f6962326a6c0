//! Parameters of the wheelset/bogie model and the quantities derived from them
//! (`docs/physics.md` §3, with the corrected κ2 = k/m2* of §4 item 1).

use super::contact::{Contact, Eccentricity, Polach};
use real_display::Short;

/// Physical parameters (per wheelset). Defaults: a metro motor car, `docs/physics.md` §11.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// Bogie frame (+ carbody share) mass m1 \[kg\].
    pub m1: f64,
    /// Wheelset mass m2 \[kg\].
    pub m2: f64,
    /// Wheelset polar inertia Θ incl. reduced drive inertia [kg m²].
    pub theta: f64,
    /// Rolling radius R \[m\].
    pub r: f64,
    /// Longitudinal stiffness s [N/m].
    pub s: f64,
    /// Longitudinal damping k [N s/m].
    pub k: f64,
    /// Air drag coefficient c [kg/m].
    pub c: f64,
    /// Gravity point eccentricity e \[m\].
    pub e: f64,
    /// The wheel/rail contact model (pure rolling by default).
    pub contact: Contact,
    /// The eccentric term (the paper's by default).
    pub eccentricity: Eccentricity,
    /// Polach's creep-force law (read under [`Contact::Creep`]; under pure rolling only
    /// for `adhesion_utilization`).
    pub law: Polach,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            m1: 10_000.0,
            m2: 1_500.0,
            theta: 300.0,
            r: 0.43,
            s: 5.0e6,
            k: 1.0e4,
            c: 1.0,
            e: 5.0e-4,
            contact: Contact::PureRolling,
            eccentricity: Eccentricity::Paper,
            law: Polach::dry(),
        }
    }
}

impl Params {
    /// Whether the equations are the paper's pure-rolling ones (the exact, perturbation
    /// and steady-state solvers' model) or need the creep solver ([`super::creep`]).
    pub fn extended(&self) -> bool {
        self.contact != Contact::PureRolling || self.eccentricity != Eccentricity::Paper
    }
}

/// Quantities derived from [`Params`] (`docs/physics.md` §3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Derived {
    /// Effective wheelset mass m2* = m2 + Θ/R².
    pub m2_eff: f64,
    /// ω1² = s/m1.
    pub omega1_sq: f64,
    /// ω2² = s/m2*.
    pub omega2_sq: f64,
    /// ω² = ω1² + ω2².
    pub omega_sq: f64,
    /// ω.
    pub omega: f64,
    /// κ1 = k/m1.
    pub kappa1: f64,
    /// κ2 = k/m2* (the paper prints k/m2; `docs/physics.md` §4 item 1).
    pub kappa2: f64,
    /// κ = κ1 + κ2.
    pub kappa: f64,
    /// ε = e m2 R/(m2 R² + Θ).
    pub epsilon: f64,
    /// δ = c R/m1.
    pub delta: f64,
    /// λ² = 4ω² − κ².
    pub lambda_sq: f64,
    /// Resonance speed R ω.
    pub v_res: f64,
    /// Total translating mass m1 + m2* of the fundamental motion.
    pub total_mass: f64,
}

/// The fastest rate (ω or κ, 1/s) of the relative motion the FMU accepts
/// (`docs/physics.md` §12).
pub const MAX_RATE: f64 = 1e5;

impl Params {
    /// The derived quantities.
    pub fn derived(&self) -> Derived {
        let m2_eff = self.m2 + self.theta / (self.r * self.r);
        let omega1_sq = self.s / self.m1;
        let omega2_sq = self.s / m2_eff;
        let omega_sq = omega1_sq + omega2_sq;
        let kappa1 = self.k / self.m1;
        let kappa2 = self.k / m2_eff;
        let kappa = kappa1 + kappa2;
        Derived {
            m2_eff,
            omega1_sq,
            omega2_sq,
            omega_sq,
            omega: omega_sq.sqrt(),
            kappa1,
            kappa2,
            kappa,
            epsilon: self.e * self.m2 * self.r / (self.m2 * self.r * self.r + self.theta),
            delta: self.c * self.r / self.m1,
            lambda_sq: 4.0 * omega_sq - kappa * kappa,
            v_res: self.r * omega_sq.sqrt(),
            total_mass: self.m1 + m2_eff,
        }
    }

    /// Checks the physical range of each parameter on its own; the message names the
    /// offender. Relations between parameters are [`Params::check_relations`].
    pub fn validate(&self) -> Result<(), String> {
        let positive = [
            ("m1", self.m1, "kg"),
            ("m2", self.m2, "kg"),
            ("R", self.r, "m"),
            ("s", self.s, "N/m"),
        ];
        for (name, v, unit) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "{name} = {} {unit} is not allowed: {name} must be > 0",
                    Short(v)
                ));
            }
        }
        let non_negative = [
            ("Theta", self.theta, "kg.m2"),
            ("k", self.k, "N.s/m"),
            ("c", self.c, "kg/m"),
            ("e", self.e, "m"),
        ];
        for (name, v, unit) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!(
                    "{name} = {} {unit} is not allowed: {name} must be >= 0",
                    Short(v)
                ));
            }
        }
        Ok(())
    }

    /// Checks relations between parameters (e < R). Kept apart from
    /// [`Params::validate`] so that importers may set parameters one at a time in any
    /// order; the FMU applies it when initialization ends.
    pub fn check_relations(&self) -> Result<(), String> {
        if self.e >= self.r {
            return Err(format!(
                "e = {} m is not allowed: the eccentricity must be smaller than the rolling radius R = {} m",
                Short(self.e),
                Short(self.r)
            ));
        }
        // The relative motion's rates bound the integrator's step (an explicit method
        // needs about rate·H steps per communication step). Above MAX_RATE the guidance is
        // effectively rigid for this model, and a step would cost thousands of stages.
        let d = self.derived();
        for (name, rate, unit, from) in [
            ("omega", d.omega, "rad/s", "s, m1, m2, Theta, R"),
            ("kappa", d.kappa, "1/s", "k, m1, m2, Theta, R"),
        ] {
            if rate.is_nan() || rate > MAX_RATE {
                return Err(format!(
                    "{from} give {name} = {} {unit}, above {} {unit}: a relative motion that fast is rigid for this model and would make every step cost thousands of integrator stages (m1 = {} kg, m2 = {} kg, s = {} N/m, k = {} N.s/m)",
                    Short(rate),
                    Short(MAX_RATE),
                    Short(self.m1),
                    Short(self.m2),
                    Short(self.s),
                    Short(self.k)
                ));
            }
        }
        Ok(())
    }
}

/// The driving torque over a communication step: held, or linear in time with the
/// importer's input derivative, M(t) = value + rate·(t − t0) (the integrator crate's
/// [`dop853::Ramp`], shared with the other models' inputs).
pub type Torque = dop853::Ramp;

/// Initial state: both bodies at speed v0 (the wheelset at v0 + ẋ0), relative
/// displacement x0, wheel angle φ0 (x2(0) = R φ0, x1(0) = x2(0) − x0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Initial {
    /// Bogie speed v1(0) [m/s].
    pub v0: f64,
    /// x(0) = x2(0) − x1(0) \[m\].
    pub x0: f64,
    /// ẋ(0) [m/s].
    pub xdot0: f64,
    /// Wheel angle φ(0) \[rad\].
    pub phi0: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The derived values of the default parameters against the ones computed by hand in
    /// `docs/physics.md` §11, and the balance m1 κ1 = m2* κ2 = k that only the corrected
    /// κ2 gives (`docs/physics.md` §4 item 1).
    #[test]
    fn derived_defaults_match_hand_computed_values() {
        let d = Params::default().derived();
        let close = |a: f64, b: f64, tol: f64| (a - b).abs() <= tol * b.abs();
        assert!(close(d.m2_eff, 3122.5, 1e-4), "{}", d.m2_eff);
        assert!(close(d.omega, 45.84, 1e-3), "{}", d.omega);
        assert!(close(d.kappa2, 3.203, 1e-3), "{}", d.kappa2);
        assert!(close(d.kappa, 4.203, 1e-3), "{}", d.kappa);
        assert!(close(d.epsilon, 5.586e-4, 1e-3), "{}", d.epsilon);
        assert!(close(d.delta, 4.3e-5, 1e-3), "{}", d.delta);
        assert!(
            close(d.lambda_sq.sqrt(), 91.58, 1e-3),
            "{}",
            d.lambda_sq.sqrt()
        );
        assert!(close(d.v_res, 19.71, 1e-3), "{}", d.v_res);
        // The corrected κ2 makes the momentum balance hold: m1 κ1 = m2* κ2 = k.
        assert!(close(
            Params::default().m1 * d.kappa1,
            d.m2_eff * d.kappa2,
            1e-12
        ));
    }

    #[test]
    fn validation_names_the_parameter() {
        let p = Params {
            m1: 0.0,
            ..Default::default()
        };
        assert!(p.validate().unwrap_err().starts_with("m1 = 0"));
        let p = Params {
            e: 0.5,
            ..Default::default()
        };
        assert!(p.validate().is_ok());
        assert!(p.check_relations().unwrap_err().contains("rolling radius"));
        let p = Params {
            k: -1.0,
            ..Default::default()
        };
        assert!(p.validate().unwrap_err().starts_with("k = -1"));
        assert!(Params::default().validate().is_ok());
    }
}
