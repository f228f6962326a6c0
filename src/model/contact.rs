//! The wheel/rail contact beyond pure rolling: Polach's creep-force law for traction up
//! to and beyond the adhesion limit (O. Polach, "Creep forces in simulations of
//! traction vehicles running on adhesion limit", Wear 258 (2005) 992–1000), with the
//! regularized creepage of `docs/physics.md` §14. Nothing here knows of FMI.
//!
//! For one wheel with normal load Q_w, contact semi-axes a (rolling direction) and b,
//! shear modulus G and Kalker's coefficient c11:
//!
//! ```text
//! μ(w) = μ0 [(1 − A) e^(−B|w|) + A]                       friction falling with slip velocity w
//! ε    = (2/3) C π a² b s / (Q_w μ),  C = (3/8) G c11 / a  gradient of the tangential stress
//!      = π G a b c11 s / (4 Q_w μ)
//! F_w  = (2 Q_w μ / π) [k_A ε / (1 + (k_A ε)²) + atan(k_S ε)]
//! ```
//!
//! For small creepage F_w = (k_A + k_S)/2 · G a b c11 · s: Kalker's linear coefficient
//! G a b c11 reduced by Polach's factors. The wheelset's two wheels share the load
//! equally, so the law holds for the wheelset with Q = 2 Q_w and F = 2 F_w (the
//! parameters are the wheelset's load and one wheel's ellipse).

use super::dual::{Dual, Scalar};
use real_display::Short;

/// g [m/s²] (standard gravity), for the eccentric term's gravity part and the
/// default normal load.
pub const GRAVITY: f64 = 9.80665;

/// The wheel/rail contact model.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Contact {
    /// The wheel rolls without slip (the paper's model): F is whatever the rolling
    /// constraint needs.
    #[default]
    PureRolling,
    /// The wheel's rotation is a degree of freedom of its own; F follows Polach's law.
    Creep,
}

/// The eccentric term of the wheelset's equation of motion.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Eccentricity {
    /// Only the centrifugal term of the paper's eq. (2).
    #[default]
    Paper,
    /// The full Lagrangian term: position-dependent inertia, centrifugal and gravity
    /// terms (`docs/physics.md` §14.2): energy-consistent.
    Lagrangian,
}

impl Contact {
    /// The FMU's item name.
    pub fn name(self) -> &'static str {
        match self {
            Contact::PureRolling => "pureRolling",
            Contact::Creep => "creep",
        }
    }
}

impl Eccentricity {
    /// The FMU's item name.
    pub fn name(self) -> &'static str {
        match self {
            Eccentricity::Paper => "paper",
            Eccentricity::Lagrangian => "lagrangian",
        }
    }
}

/// Polach's creep-force law for a wheelset (SI units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Polach {
    /// Normal load on the wheelset (both wheels) Q \[N\].
    pub q: f64,
    /// Friction coefficient at zero slip velocity μ0 \[1\].
    pub mu0: f64,
    /// Ratio A = μ∞/μ0 of the friction at infinite slip velocity \[1\].
    pub a_ratio: f64,
    /// Exponential decrease of friction with slip velocity B [s/m].
    pub b_decay: f64,
    /// Reduction factor in the area of adhesion k_A \[1\].
    pub k_a: f64,
    /// Reduction factor in the area of slip k_S \[1\].
    pub k_s: f64,
    /// Shear modulus of wheel and rail G \[Pa\].
    pub g_mod: f64,
    /// Semi-axis of the contact ellipse in the rolling direction a \[m\].
    pub semi_a: f64,
    /// Lateral semi-axis of the contact ellipse b \[m\].
    pub semi_b: f64,
    /// Kalker's longitudinal creepage coefficient c11 for b/a and Poisson's ratio \[1\].
    pub c11: f64,
    /// Regularization speed of the creepage v_ε [m/s] (`docs/physics.md` §14.3).
    pub v_reg: f64,
}

impl Default for Polach {
    fn default() -> Self {
        Polach::dry()
    }
}

impl Polach {
    /// The dry-rail set commonly cited as Polach's (2005) recommended parameters (not
    /// verified against the paper's table: `docs/physics.md` §14.4), with the default
    /// wheelset's load and contact ellipse.
    pub fn dry() -> Self {
        Polach {
            q: 11_500.0 * GRAVITY,
            mu0: 0.55,
            a_ratio: 0.40,
            b_decay: 0.60,
            k_a: 1.00,
            k_s: 0.40,
            g_mod: 8.0e10,
            semi_a: 5.7e-3,
            semi_b: 4.56e-3,
            c11: 4.36,
            v_reg: 0.1,
        }
    }

    /// The wet-rail set commonly cited as Polach's (2005) (unverified, as
    /// [`Polach::dry`]), the rest as [`Polach::dry`].
    pub fn wet() -> Self {
        Polach {
            mu0: 0.30,
            a_ratio: 0.40,
            b_decay: 0.20,
            k_a: 0.30,
            k_s: 0.10,
            ..Polach::dry()
        }
    }

    /// Kalker's linear creep coefficient of the wheelset, 2 G a b c11 \[N\] (two wheels).
    pub fn kalker(&self) -> f64 {
        2.0 * self.g_mod * self.semi_a * self.semi_b * self.c11
    }

    /// The law's slope at zero creepage, (k_A + k_S)/2 · 2 G a b c11 \[N\].
    pub fn linear_coefficient(&self) -> f64 {
        0.5 * (self.k_a + self.k_s) * self.kalker()
    }

    /// The friction coefficient at slip velocity `w`.
    pub fn mu<S: Transcendental>(&self, w: S) -> S {
        ((-(w.abs() * self.b_decay)).exp() * (1.0 - self.a_ratio) + self.a_ratio) * self.mu0
    }

    /// The largest force the law transmits at slip velocity `w`: Q μ(w) (the supremum
    /// over creepage, approached as ε → ∞ when k_S ≤ k_A, which [`Polach::check`]
    /// requires).
    pub fn limit<S: Transcendental>(&self, w: S) -> S {
        self.mu(w) * self.q
    }

    /// The regularized creepage s = w / √(v² + v_ε²) at slip velocity `w` and rolling
    /// speed `v`.
    pub fn creepage<S: Transcendental>(&self, w: S, v: S) -> S {
        w / (v * v + self.v_reg * self.v_reg).sqrt()
    }

    /// The wheelset's creep force at creepage `s` and slip velocity `w` (odd in both,
    /// which have the same sign).
    pub fn force<S: Transcendental>(&self, s: S, w: S) -> S {
        let mu = self.mu(w);
        let eps = s * (core::f64::consts::PI * self.kalker() / (4.0 * self.q)) / mu;
        let ka = eps * self.k_a;
        (ka / (ka * ka + 1.0) + (eps * self.k_s).atan())
            * mu
            * (2.0 * self.q / core::f64::consts::PI)
    }

    /// Refuses what the law cannot handle (`docs/physics.md` §14.4): the ranges of the
    /// variables are the FMU's; these are the relations.
    pub fn check(&self) -> Result<(), String> {
        for (name, v) in [
            ("Q", self.q),
            ("mu0", self.mu0),
            ("kA", self.k_a),
            ("kS", self.k_s),
            ("G", self.g_mod),
            ("contact_a", self.semi_a),
            ("contact_b", self.semi_b),
            ("c11", self.c11),
            ("v_reg", self.v_reg),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!(
                    "{name} = {} is not allowed under contact = creep: {name} must be > 0",
                    Short(v)
                ));
            }
        }
        let in_range = self.a_ratio > 0.0 && self.a_ratio <= 1.0 && self.b_decay >= 0.0;
        if !in_range {
            return Err(format!(
                "A = {}, B = {} s/m are not allowed under contact = creep: Polach's friction law needs 0 < A <= 1 and B >= 0",
                Short(self.a_ratio),
                Short(self.b_decay)
            ));
        }
        if self.k_s > self.k_a {
            return Err(format!(
                "kS = {} above kA = {} is not allowed under contact = creep: Polach's reduction factors satisfy kS <= kA (otherwise the law's largest force is not Q*mu and adhesion_utilization has no meaning)",
                Short(self.k_s),
                Short(self.k_a)
            ));
        }
        Ok(())
    }
}

/// What Polach's law needs of a number beyond [`Scalar`]: on f64 by `libm`, on
/// [`Dual`] with exact derivatives.
pub trait Transcendental: Scalar {
    /// e^x.
    fn exp(self) -> Self;
    /// atan x.
    fn atan(self) -> Self;
}

impl Transcendental for f64 {
    fn exp(self) -> f64 {
        libm::exp(self)
    }
    fn atan(self) -> f64 {
        libm::atan(self)
    }
}

impl Transcendental for Dual {
    fn exp(self) -> Dual {
        let e = libm::exp(self.re);
        Dual::new(e, e * self.du)
    }
    fn atan(self) -> Dual {
        Dual::new(libm::atan(self.re), self.du / (1.0 + self.re * self.re))
    }
}

// Reference values in tests may use std's maths (see clippy.toml).
#[allow(clippy::disallowed_methods)]
#[cfg(test)]
mod tests {
    use super::*;

    /// Small creep: the slope of the law at zero creepage is Kalker's linear
    /// coefficient G·a·b·c11 per wheel reduced by (kA + kS)/2, computed here from the
    /// parameter values themselves (c11 = 4.36, G = 80 GPa, a, b; their provenance in
    /// `docs/physics.md` §14.4), not from the code; the law's deviation from it is of third order in s.
    #[test]
    fn small_creep_follows_kalkers_linear_coefficient() {
        for (law, ka, ks) in [(Polach::dry(), 1.0, 0.4), (Polach::wet(), 0.3, 0.1)] {
            let kalker_wheel = 8.0e10 * 5.7e-3 * 4.56e-3 * 4.36; // N
            let c = (ka + ks) / 2.0 * 2.0 * kalker_wheel;
            assert!((law.linear_coefficient() - c).abs() < 1e-9 * c);
            for s in [1e-7, 1e-6, 1e-5] {
                let w = s * 20.0; // at 20 m/s
                let f = law.force(s, w);
                let rel = (f / (c * s) - 1.0).abs();
                // Third order: ε³ terms with ε = π f s/(4 Q μ).
                let eps = std::f64::consts::PI * law.kalker() * s / (4.0 * law.q * law.mu(w));
                assert!(rel < 2.0 * eps * eps + 1e-12, "s {s}: rel {rel}");
                assert_eq!(law.force(-s, -w), -f);
            }
            // Dual numbers give the slope exactly.
            let d = law.force(Dual::new(0.0, 1.0), Dual::new(0.0, 20.0)).du;
            assert!((d - c).abs() < 1e-9 * c, "{d} vs {c}");
        }
    }

    /// Large creepage: the force approaches Q μ(w) from below (kS ≤ kA), and μ falls
    /// from μ0 at w = 0 towards A μ0.
    #[test]
    fn large_creep_saturates_at_q_mu() {
        let law = Polach::dry();
        assert_eq!(law.mu(0.0), 0.55);
        assert!((law.mu(1e3) - 0.4 * 0.55).abs() < 1e-15);
        for s in [0.01, 0.1, 1.0, 10.0] {
            let w = s * 20.0;
            let f = law.force(s, w);
            assert!(f < law.limit(w) && f > 0.0, "s {s}: F {f}");
        }
        // At fixed μ (B = 0) the force tends to Q μ0.
        let flat = Polach {
            b_decay: 0.0,
            ..law
        };
        let f = flat.force(1e4, 1e4);
        assert!((f / flat.limit(1e4) - 1.0).abs() < 1e-3, "{f}");
        // The falling branch: dF/dw < 0 at large slip, on dry and wet rail.
        for law in [Polach::dry(), Polach::wet()] {
            let (w0, w1) = (2.0, 2.1);
            assert!(law.force(w1 / 20.0, w1) < law.force(w0 / 20.0, w0));
        }
    }

    #[test]
    fn the_law_refuses_what_it_cannot_handle() {
        assert!(Polach::dry().check().is_ok() && Polach::wet().check().is_ok());
        let bad = Polach {
            k_s: 1.5,
            ..Polach::dry()
        };
        assert!(bad.check().unwrap_err().contains("kS = 1.5 above kA = 1"));
        let bad = Polach {
            q: 0.0,
            ..Polach::dry()
        };
        assert!(bad.check().unwrap_err().starts_with("Q = 0"));
    }
}
