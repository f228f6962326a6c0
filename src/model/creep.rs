//! The creep solver: the equations of motion beyond the paper's model
//! (`docs/physics.md` §14): the wheel's rotation as a degree of freedom of its own with
//! Polach's creep force ([`super::contact`]), and/or the Lagrangian eccentric term,
//! integrated by DOP853. The exact solver keeps the paper's pure-rolling model; the
//! binding routes every other combination of `contact` and `eccentricity` here (the
//! pure-rolling paper model is here too, for the tests: it equals the exact solver's).
//!
//! State y = (x1, v1, x, ẋ, ψ, w): as the exact solver's, plus the wheel's angle beyond
//! rolling ψ = φ − x2/R and the slip velocity w = RΩ − x2' (both 0 under pure rolling).
//! w is a small difference of two speeds of ~20 m/s; integrating it (and ψ) directly
//! keeps its error independent of the speed, as x's is of the distance run.

use super::contact::{Contact, Eccentricity, Transcendental, GRAVITY};
use super::dual::Dual;
use super::exact::{held, moving, Motion, Outputs, X_SCALE};
use super::fundamental::FundamentalMotion;
use super::params::{Derived, Initial, Params, Torque};
use super::solver::Solve;
use dop853::{Dop853, IntegrationError, OdeSystem, Tolerance};

/// Number of states.
pub const N: usize = 6;

/// Everything the equations give at one state: accelerations, the contact force and
/// the contact kinematics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Kinetics<S> {
    /// x1''.
    pub a1: S,
    /// x2''.
    pub a2: S,
    /// w' (0 under pure rolling).
    pub w_dot: S,
    /// Contact force F [N] (on the wheel, forward).
    pub f: S,
    /// Wheel angle φ \[rad\].
    pub phi: S,
    /// Wheel angular speed Ω [rad/s].
    pub omega: S,
    /// Slip velocity w = RΩ − x2' [m/s].
    pub w: S,
    /// Regularized creepage \[1\].
    pub creepage: S,
}

/// The equations of motion at state y and torque M (`docs/physics.md` §14.1–14.2),
/// generic so that the same formula gives values and exact derivatives.
pub fn kinetics<S: Transcendental>(p: &Params, d: &Derived, torque: S, y: &[S; N]) -> Kinetics<S> {
    let [x1, v1, x, xd, psi, w] = *y;
    let v2 = v1 + xd;
    let x2 = x1 + x;
    let coupling = x * p.s + xd * p.k;
    let a1 = (coupling - v1 * v1.abs() * p.c) / p.m1;
    let lagrangian = p.eccentricity == Eccentricity::Lagrangian;
    match p.contact {
        Contact::PureRolling => {
            // φ = x2/R, Ω = x2'/R; F from the wheel's rotation equation.
            let phi = x2 / p.r;
            let (sn, cs) = phi.sin_cos();
            let eccentric = v2 * v2 * cs * (p.m2 * p.e / (p.r * p.r));
            let (a2, f) = if lagrangian {
                let gravity = cs * (p.m2 * GRAVITY * p.e / p.r);
                let mass = -(sn * (2.0 * p.m2 * p.e / p.r)) + d.m2_eff;
                let a2 = (-coupling + eccentric + gravity + torque / p.r) / mass;
                let f = (torque + cs * (p.m2 * GRAVITY * p.e) - a2 * (p.theta / p.r)
                    + sn * a2 * (p.m2 * p.e))
                    / p.r;
                (a2, f)
            } else {
                // As the exact solver's `accelerations` and `contact_force`, bit for bit.
                let a2 = (-coupling + eccentric + torque / p.r) / d.m2_eff;
                (a2, torque / p.r - a2 * (p.theta / (p.r * p.r)))
            };
            let zero = S::cst(0.0);
            Kinetics {
                a1,
                a2,
                w_dot: zero,
                f,
                phi,
                omega: v2 / p.r,
                w: zero,
                creepage: zero,
            }
        }
        Contact::Creep => {
            let phi = x2 / p.r + psi;
            let omega = (v2 + w) / p.r;
            let creepage = p.law.creepage(w, v2);
            let f = p.law.force(creepage, w);
            let (sn, cs) = phi.sin_cos();
            let centrifugal = omega * omega * cs * (p.m2 * p.e);
            let r1 = -coupling + f + centrifugal;
            let r2 = torque - f * p.r;
            let (a2, omega_dot) = if lagrangian {
                // [m2, −σ; −σ, Θ] (x2'', Ω') = (r1, r2 + m2 g e cos φ), σ = m2 e sin φ.
                let sigma = sn * (p.m2 * p.e);
                let r2 = r2 + cs * (p.m2 * GRAVITY * p.e);
                let det = -(sigma * sigma) + p.m2 * p.theta;
                (
                    (r1 * p.theta + sigma * r2) / det,
                    (r2 * p.m2 + sigma * r1) / det,
                )
            } else {
                (r1 / p.m2, r2 / p.theta)
            };
            Kinetics {
                a1,
                a2,
                w_dot: omega_dot * p.r - a2,
                f,
                phi,
                omega,
                w,
                creepage,
            }
        }
    }
}

/// y' = f(y) at torque M.
pub fn rhs_of<S: Transcendental>(p: &Params, d: &Derived, torque: S, y: &[S; N]) -> [S; N] {
    let k = kinetics(p, d, torque, y);
    [y[1], k.a1, y[3], k.a2 - k.a1, k.w / p.r, k.w_dot]
}

/// The contact outputs beside the motion.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactOutputs<S = f64> {
    /// Regularized creepage \[1\].
    pub creepage: S,
    /// Slip velocity RΩ − x2' [m/s].
    pub slip_velocity: S,
    /// F over the largest force the law transmits at the current slip velocity \[1\].
    pub adhesion_utilization: S,
}

/// One contact output.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ContactQuantity {
    /// See [`ContactOutputs::creepage`].
    Creepage,
    /// See [`ContactOutputs::slip_velocity`].
    SlipVelocity,
    /// See [`ContactOutputs::adhesion_utilization`].
    AdhesionUtilization,
}

impl<S: Copy> ContactOutputs<S> {
    /// The output `q`.
    pub fn get(&self, q: ContactQuantity) -> S {
        match q {
            ContactQuantity::Creepage => self.creepage,
            ContactQuantity::SlipVelocity => self.slip_velocity,
            ContactQuantity::AdhesionUtilization => self.adhesion_utilization,
        }
    }
}

impl ContactOutputs<Dual> {
    /// The derivatives (the dual parts).
    pub fn derivatives(&self) -> ContactOutputs {
        ContactOutputs {
            creepage: self.creepage.du,
            slip_velocity: self.slip_velocity.du,
            adhesion_utilization: self.adhesion_utilization.du,
        }
    }
}

/// Every output at state y and torque M.
pub fn outputs_at<S: Transcendental>(
    p: &Params,
    d: &Derived,
    torque: S,
    y: &[S; N],
) -> (Outputs<S>, ContactOutputs<S>) {
    let k = kinetics(p, d, torque, y);
    let [x1, v1, x, xd, _, _] = *y;
    let motion = Outputs {
        x,
        x_dot: xd,
        f: k.f,
        x1,
        v1,
        x2: x1 + x,
        v2: v1 + xd,
        wheel_speed: k.omega,
    };
    let contact = ContactOutputs {
        creepage: k.creepage,
        slip_velocity: k.w,
        adhesion_utilization: k.f / p.law.limit(k.w),
    };
    (motion, contact)
}

/// The mechanical energy E = T + V of the model (`docs/physics.md` §14.5): under
/// `lagrangian` the true one of the eccentric wheelset (Θ about the axle), under
/// `paper` the one without the eccentric terms, which the paper's equations leave
/// unbalanced by the work of their eccentric force ([`Powers::eccentric`]).
pub fn energy(p: &Params, d: &Derived, y: &[f64; N]) -> f64 {
    let k = kinetics(p, d, 0.0, y);
    let (v1, v2, x) = (y[1], y[1] + y[3], y[2]);
    let mut e = 0.5 * p.m1 * v1 * v1
        + 0.5 * p.m2 * v2 * v2
        + 0.5 * p.theta * k.omega * k.omega
        + 0.5 * p.s * x * x;
    if p.eccentricity == Eccentricity::Lagrangian {
        let sn = libm::sin(k.phi);
        e += -p.m2 * p.e * sn * v2 * k.omega - p.m2 * GRAVITY * p.e * sn;
    }
    e
}

/// The powers in the energy balance dE/dt = drive − damper − drag − creep + eccentric.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Powers {
    /// M·Ω \[W\].
    pub drive: f64,
    /// k ẋ² \[W\].
    pub damper: f64,
    /// c |v1|³ \[W\].
    pub drag: f64,
    /// F·w, dissipated in the contact \[W\].
    pub creep: f64,
    /// The paper's eccentric force times x2' (its work is not in E); 0 under
    /// `lagrangian`.
    pub eccentric: f64,
}

/// The powers at state y and torque M.
pub fn powers(p: &Params, d: &Derived, torque: f64, y: &[f64; N]) -> Powers {
    let k = kinetics(p, d, torque, y);
    let (v1, xd) = (y[1], y[3]);
    Powers {
        drive: torque * k.omega,
        damper: p.k * xd * xd,
        drag: p.c * (v1 * v1).abs() * v1.abs(),
        creep: k.f * k.w,
        eccentric: match p.eccentricity {
            Eccentricity::Paper => p.m2 * p.e * k.omega * k.omega * libm::cos(k.phi) * (v1 + xd),
            Eccentricity::Lagrangian => 0.0,
        },
    }
}

/// The equations over a communication step.
pub struct Equations<'a> {
    /// Parameters.
    pub p: &'a Params,
    /// Derived quantities of `p`.
    pub d: &'a Derived,
    /// Driving torque over the step.
    pub torque: Torque,
}

impl OdeSystem<N> for Equations<'_> {
    fn rhs(&self, t: f64, y: &[f64; N], dy: &mut [f64; N]) {
        *dy = rhs_of(self.p, self.d, self.torque.at(t), y);
    }
}

/// Error control: the exact solver's for (x1, v1, x, ẋ); ψ absolutely to rtol (a wheel
/// phase error, as x1's), w relative with ẋ's scale.
pub fn tolerance(p: &Params, d: &Derived, rtol: f64) -> Tolerance<N> {
    Tolerance {
        rtol,
        nominal: [
            p.r,
            d.v_res,
            X_SCALE,
            X_SCALE * d.omega,
            1.0,
            X_SCALE * d.omega,
        ],
        relative: [0.0, 1.0, 1.0, 1.0, 0.0, 1.0],
    }
}

/// Refuses at initialization what these equations cannot solve (besides the ranges and
/// relations every solver needs): a singular inertia of the wheel's rotation, and the
/// parameter relations of Polach's law.
pub fn check(p: &Params) -> Result<(), String> {
    let m2e2 = p.m2 * p.e * p.e;
    let needs = match (p.contact, p.eccentricity) {
        (Contact::Creep, _) => Some("contact = creep"),
        (_, Eccentricity::Lagrangian) => Some("eccentricity = lagrangian"),
        _ => None,
    };
    if let Some(what) = needs {
        if p.theta <= m2e2 {
            return Err(format!(
                "Theta = {} kg.m2 is not allowed under {what}: the polar inertia about the axle must exceed m2*e^2 = {} kg.m2 (the wheel's rotation needs a positive inertia about its centre of gravity)",
                real_display::Short(p.theta),
                real_display::Short(m2e2)
            ));
        }
    }
    if p.contact == Contact::Creep {
        p.law.check()?;
    }
    Ok(())
}

/// The creep solver's state: plain data, copied whole into an FMU state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CreepSolver {
    /// (x1, v1, x, ẋ, ψ, w).
    pub y: [f64; N],
    /// Integrator memory.
    pub integrator: Dop853,
    /// The fundamental motion, for `v_fund` and the resonance outputs.
    pub fundamental: FundamentalMotion,
}

impl CreepSolver {
    /// The solver at the initial state: the wheel rolling (ψ = w = 0).
    pub fn new(p: &Params, init: &Initial) -> Self {
        let x2 = p.r * init.phi0;
        CreepSolver {
            y: [x2 - init.x0, init.v0, init.x0, init.xdot0, 0.0, 0.0],
            integrator: Dop853::default(),
            fundamental: FundamentalMotion::new(p, init),
        }
    }

    /// The contact outputs now.
    pub fn contact_outputs(&self, p: &Params, d: &Derived, torque: Torque) -> ContactOutputs {
        outputs_at(p, d, torque.value, &self.y).1
    }

    /// Their time derivatives along the motion.
    pub fn contact_rates(&self, p: &Params, d: &Derived, torque: Torque) -> ContactOutputs {
        let dy = rhs_of(p, d, torque.value, &self.y);
        let m = Dual::new(torque.value, torque.rate);
        outputs_at(p, d, m, &moving(&self.y, &dy)).1.derivatives()
    }

    /// Their partial derivatives by the torque.
    pub fn contact_sensitivities(&self, p: &Params, d: &Derived, torque: Torque) -> ContactOutputs {
        outputs_at(p, d, Dual::new(torque.value, 1.0), &held(&self.y))
            .1
            .derivatives()
    }
}

impl Solve for CreepSolver {
    #[inline(never)]
    fn advance_unanswered(
        &mut self,
        p: &Params,
        d: &Derived,
        torque: Torque,
        rtol: f64,
        t: &mut f64,
        t_end: f64,
    ) -> Result<(), IntegrationError> {
        let (t0, saved) = (*t, self.fundamental);
        let mut tf = t0;
        self.fundamental
            .advance(p, d, torque, rtol, &mut tf, t_end)?;
        let eq = Equations { p, d, torque };
        let r = self
            .integrator
            .integrate(&eq, t, &mut self.y, t_end, &tolerance(p, d, rtol));
        if r.is_err() {
            // Both parts at the same time: the companion re-run to where y stopped.
            self.fundamental = saved;
            let mut tf = t0;
            let _ = self.fundamental.advance(p, d, torque, rtol, &mut tf, *t);
        }
        r
    }

    fn outputs(&self, p: &Params, d: &Derived, torque: impl Into<Torque>) -> Outputs {
        outputs_at(p, d, torque.into().value, &self.y).0
    }

    fn output(&self, p: &Params, d: &Derived, torque: Torque, m: Motion) -> f64 {
        let y = &self.y;
        match m {
            Motion::X => y[2],
            Motion::XDot => y[3],
            Motion::X1 => y[0],
            Motion::V1 => y[1],
            Motion::X2 => y[0] + y[2],
            Motion::V2 => y[1] + y[3],
            Motion::F | Motion::WheelSpeed => self.outputs(p, d, torque).get(m),
        }
    }

    fn output_rates(&self, p: &Params, d: &Derived, torque: Torque) -> Outputs {
        let dy = rhs_of(p, d, torque.value, &self.y);
        let m = Dual::new(torque.value, torque.rate);
        outputs_at(p, d, m, &moving(&self.y, &dy)).0.derivatives()
    }

    fn torque_sensitivities(&self, p: &Params, d: &Derived, torque: Torque) -> Outputs {
        outputs_at(p, d, Dual::new(torque.value, 1.0), &held(&self.y))
            .0
            .derivatives()
    }

    fn fundamental_speed(&self, _p: &Params, _d: &Derived) -> f64 {
        self.fundamental.y[0]
    }

    fn integrator(&self) -> &dyn std::fmt::Display {
        &self.integrator
    }
}

// Reference computations in tests may use std's maths (see clippy.toml).
#[allow(clippy::disallowed_methods)]
#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::contact::Polach;
    use crate::model::exact::{self, ExactSolver};

    fn params(contact: Contact, eccentricity: Eccentricity) -> Params {
        Params {
            contact,
            eccentricity,
            ..Params::default()
        }
    }

    const COMBOS: [(Contact, Eccentricity); 4] = [
        (Contact::PureRolling, Eccentricity::Paper),
        (Contact::PureRolling, Eccentricity::Lagrangian),
        (Contact::Creep, Eccentricity::Paper),
        (Contact::Creep, Eccentricity::Lagrangian),
    ];

    /// Under pure rolling and the paper's term these equations are the exact solver's,
    /// bit for bit, and integrated by DOP853 they agree with its Taylor integration.
    #[test]
    fn pure_rolling_paper_is_the_exact_model() {
        let p = Params::default();
        let d = p.derived();
        for y4 in [[3.0, 19.7, 1.2e-3, -0.03], [-1.0, 4.0, -2e-4, 0.05]] {
            let y = [y4[0], y4[1], y4[2], y4[3], 0.0, 0.0];
            let (a1, a2) = exact::accelerations(&p, &d, 1500.0, &y4);
            let k = kinetics(&p, &d, 1500.0, &y);
            assert_eq!(
                (k.a1.to_bits(), k.a2.to_bits()),
                (a1.to_bits(), a2.to_bits())
            );
            assert_eq!(
                k.f.to_bits(),
                exact::contact_force(&p, 1500.0, a2).to_bits()
            );
        }
        let init = Initial {
            v0: 18.0,
            x0: 0.0,
            xdot0: 0.0,
            phi0: 0.0,
        };
        let (mut a, mut b) = (ExactSolver::new(&p, &init), CreepSolver::new(&p, &init));
        let (mut ta, mut tb) = (0.0, 0.0);
        for n in 1..=200 {
            let t_end = n as f64 * 0.01;
            a.advance(&p, &d, 3000.0, 1e-12, &mut ta, t_end).unwrap();
            b.advance(&p, &d, 3000.0, 1e-12, &mut tb, t_end).unwrap();
        }
        let (ya, yb) = (a.state(), b.y);
        assert!((ya[2] - yb[2]).abs() < 1e-10 * X_SCALE, "{ya:?} {yb:?}");
        assert!((ya[0] - yb[0]).abs() < 1e-9, "{ya:?} {yb:?}");
    }

    /// The equations with the quadratures of every power beside them: (state, work of
    /// M, damper, drag, creep dissipation, the paper's eccentric work).
    struct Balance<'a>(Equations<'a>);

    impl OdeSystem<11> for Balance<'_> {
        fn rhs(&self, t: f64, y: &[f64; 11], dy: &mut [f64; 11]) {
            let (p, d, m) = (self.0.p, self.0.d, self.0.torque.at(t));
            let s: [f64; N] = y[..N].try_into().unwrap();
            let f = rhs_of(p, d, m, &s);
            let w = powers(p, d, m, &s);
            dy[..N].copy_from_slice(&f);
            dy[N..].copy_from_slice(&[w.drive, w.damper, w.drag, w.creep, w.eccentric]);
        }
    }

    /// Energy: for each contact and eccentric model, E(t) − E(0) = W_M − D_damper −
    /// D_drag − D_creep + W_ecc at every communication point over a passage through the
    /// resonance, E the Lagrangian energy (not the equations of motion): the balance
    /// closes to round-off (the quadratures ride in the same integration, so the
    /// integration error cancels: a few hundred ulps of W_M at any tolerance),
    /// W_ecc = 0 under `lagrangian`, and under `paper` the eccentric work is the
    /// imbalance, nine orders of magnitude above the residual.
    #[test]
    fn energy_balance_closes_for_both_eccentric_terms() {
        for (contact, ecc) in COMBOS {
            let p = params(contact, ecc);
            let d = p.derived();
            let mut worst = [0.0f64; 2];
            let mut ecc_work = 0.0;
            for (i, rtol) in [1e-10, 1e-13].into_iter().enumerate() {
                let eq = Equations {
                    p: &p,
                    d: &d,
                    torque: Torque::constant(2500.0),
                };
                let mut y = [0.0; 11];
                y[..N].copy_from_slice(
                    &CreepSolver::new(
                        &p,
                        &Initial {
                            v0: 19.0,
                            x0: 0.0,
                            xdot0: 0.0,
                            phi0: 0.3,
                        },
                    )
                    .y,
                );
                let e0 = energy(&p, &d, &y[..N].try_into().unwrap());
                let tol = Tolerance {
                    rtol,
                    nominal: [p.r, 20.0, 1e-3, 0.05, 1.0, 0.05, 1e3, 1e3, 1e3, 1e3, 1e3],
                    relative: [0.0, 1.0, 1.0, 1.0, 0.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0],
                };
                let (mut ig, mut t) = (Dop853::default(), 0.0);
                let sys = Balance(eq);
                for n in 1..=200 {
                    ig.integrate(&sys, &mut t, &mut y, n as f64 * 0.05, &tol)
                        .unwrap();
                    let e = energy(&p, &d, &y[..N].try_into().unwrap());
                    let residual = (e - e0) - (y[6] - y[7] - y[8] - y[9] + y[10]);
                    worst[i] = worst[i].max(residual.abs() / y[6].abs());
                }
                ecc_work = y[10];
                eprintln!(
                    "{contact:?}/{ecc:?} rtol {rtol:e}: E-E0 {:.6e} J, W_M {:.6e} J, damper {:.4e} J, drag {:.4e} J, creep {:.4e} J, eccentric {:.4e} J, worst |residual|/W_M {:.2e}",
                    energy(&p, &d, &y[..N].try_into().unwrap()) - e0,
                    y[6], y[7], y[8], y[9], y[10], worst[i]
                );
            }
            assert!(
                worst.iter().all(|&w| w < 1e-12),
                "{contact:?}/{ecc:?}: {worst:?}"
            );
            match ecc {
                Eccentricity::Lagrangian => assert_eq!(ecc_work, 0.0),
                // W_M ~ 1e6 J: the imbalance is ~1e2 J against a residual below 1e-6 J.
                Eccentricity::Paper => assert!(ecc_work > 100.0, "{ecc_work}"),
            }
        }
    }

    /// Limit: with the creep stiffness scaled up by λ (G·λ) and friction that does not
    /// saturate (μ0 large, B = 0), the creep model converges to the pure-rolling one,
    /// with the same eccentric term: x at the end of a passage near resonance, its
    /// error against the exact solver (Taylor, pure rolling) falls like 1/λ (order 1).
    #[test]
    fn creep_converges_to_pure_rolling_at_first_order() {
        for ecc in [Eccentricity::Paper, Eccentricity::Lagrangian] {
            let init = Initial {
                v0: 19.5,
                x0: 0.0,
                xdot0: 0.0,
                phi0: 0.0,
            };
            let run = |contact: Contact, lambda: f64| {
                let p = Params {
                    law: Polach {
                        g_mod: 8e10 * lambda,
                        mu0: 2.0,
                        b_decay: 0.0,
                        ..Polach::dry()
                    },
                    ..params(contact, ecc)
                };
                let d = p.derived();
                let mut s = CreepSolver::new(&p, &init);
                let mut t = 0.0;
                for n in 1..=100 {
                    s.advance(&p, &d, 2000.0, 1e-12, &mut t, n as f64 * 0.01)
                        .unwrap();
                }
                s.y
            };
            let reference = run(Contact::PureRolling, 1.0);
            let lambdas = [4.0, 8.0, 16.0, 32.0];
            let errors: Vec<f64> = lambdas
                .iter()
                .map(|&l| (run(Contact::Creep, l)[2] - reference[2]).abs())
                .collect();
            let orders: Vec<f64> = errors.windows(2).map(|e| (e[0] / e[1]).log2()).collect();
            eprintln!("{ecc:?}: lambda {lambdas:?}: |x - x_pure| {errors:?}, orders {orders:?}");
            for o in &orders {
                assert!((o - 1.0).abs() < 0.1, "{ecc:?}: orders {orders:?}");
            }
        }
    }

    /// Adhesion: a torque above what the rail transmits (Q μ0 R) makes the wheel slide:
    /// the slip velocity grows without bound and F stays below Q μ(w) (utilization up to
    /// 1), while a torque below it settles to a small creepage.
    #[test]
    fn a_torque_above_adhesion_makes_the_wheel_slide() {
        for law in [Polach::dry(), Polach::wet()] {
            let p = Params {
                law,
                ..params(Contact::Creep, Eccentricity::Paper)
            };
            let d = p.derived();
            let limit = law.q * law.mu0 * p.r;
            for (share, slides) in [(0.5, false), (1.2, true)] {
                let init = Initial {
                    v0: 10.0,
                    x0: 0.0,
                    xdot0: 0.0,
                    phi0: 0.0,
                };
                let mut s = CreepSolver::new(&p, &init);
                let mut t = 0.0;
                let mut utilization: f64 = 0.0;
                let mut slips = vec![];
                let mut creepages = vec![];
                for n in 1..=200 {
                    s.advance(&p, &d, share * limit, 1e-9, &mut t, n as f64 * 0.01)
                        .unwrap();
                    let c = s.contact_outputs(&p, &d, Torque::constant(share * limit));
                    utilization = utilization.max(c.adhesion_utilization);
                    slips.push(c.slip_velocity);
                    creepages.push(c.creepage);
                }
                let last = *slips.last().unwrap();
                eprintln!(
                    "mu0 {}: M = {share} Q mu0 R: slip {:.4e} m/s at 1 s, {last:.4e} m/s at 2 s, creepage {:.4e} / {:.4e}, max utilization {utilization:.6}",
                    law.mu0, slips[99], creepages[99], creepages[199]
                );
                assert!(utilization <= 1.0);
                if slides {
                    assert!(last > 1.0 && last > 1.5 * slips[99], "{slips:?}");
                    assert!(utilization > 0.99, "{utilization}");
                } else {
                    // Adhesion holds: a creepage of the linear range, steady within 10 %
                    // as the speed grows, and a utilization near the torque's share.
                    let (c1, c2) = (creepages[99], creepages[199]);
                    assert!(c2 < 0.01 && (c2 - c1).abs() < 0.1 * c2, "{c1} {c2}");
                    assert!(utilization < 0.7, "{utilization}");
                }
            }
        }
    }

    /// Low speed, where the creep contact is stiff (a damper of about C/v between the
    /// wheel's translation and rotation): DOP853 stays accurate at the FMU's default
    /// tolerance, against the same run at rtol 1e-13, and its cost is measured (the
    /// steps are bounded by stability, h·C/(v m_red) ≲ 6, not by accuracy).
    #[test]
    fn low_speed_is_accurate_and_its_cost_measured() {
        let p = params(Contact::Creep, Eccentricity::Lagrangian);
        let d = p.derived();
        let init = Initial {
            v0: 1.0,
            x0: 0.0,
            xdot0: 0.0,
            phi0: 0.0,
        };
        let run = |rtol: f64| {
            let mut s = CreepSolver::new(&p, &init);
            let mut t = 0.0;
            for n in 1..=200 {
                s.advance(&p, &d, 1500.0, rtol, &mut t, n as f64 * 0.005)
                    .unwrap();
            }
            s
        };
        let (a, reference) = (run(1e-8), run(1e-13));
        let ex = (a.y[2] - reference.y[2]).abs();
        let ew = (a.y[5] - reference.y[5]).abs();
        eprintln!(
            "v = 1 m/s, 1 s, rtol 1e-8: {} (reference at 1e-13: {}); |dx| {ex:.2e} m, |dw| {ew:.2e} m/s, w {:.4e} m/s",
            a.integrator, reference.integrator, reference.y[5]
        );
        // Within the scales the tolerance controls: x to rtol·X_SCALE, w to rtol·X_SCALE·ω.
        assert!(
            ex < 1e-8 * X_SCALE && ew < 1e-8 * X_SCALE * d.omega,
            "{ex} {ew}"
        );
    }
}
