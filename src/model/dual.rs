//! Forward-mode automatic differentiation: the output formulas are written once, generic
//! over [`Scalar`], and evaluated on [`f64`] for values and on [`Dual`] for exact first
//! derivatives (time derivatives of the outputs along the motion, and their partial
//! derivatives by the torque), none by finite differences. The derivatives an importer
//! asks for are never written by hand. Some of the formulas being differentiated are
//! themselves hand-written rates: the steady-state solver's velocity outputs (x', v1, v2
//! from A'(v), φ'(v), x̄', θ') and the fundamental motion's jerk, because that solver has
//! no velocity states; the duals differentiate them once more, so nothing is
//! differentiated twice by hand (`docs/physics.md` §9).

use std::ops::{Add, Div, Mul, Neg, Sub};

/// What the generic formulas need of a number.
pub trait Scalar:
    Copy
    + Default
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
{
    /// A constant.
    fn cst(v: f64) -> Self;
    /// The value (the real part of a dual number).
    fn re(self) -> f64;
    /// sin and cos.
    fn sin_cos(self) -> (Self, Self);
    /// cos.
    fn cos(self) -> Self {
        self.sin_cos().1
    }
    /// sin.
    fn sin(self) -> Self {
        self.sin_cos().0
    }
    /// Square root.
    fn sqrt(self) -> Self;
    /// |x|; its derivative at 0 is taken as 0 (every |v| here multiplies v).
    fn abs(self) -> Self;
    /// √(x² + y²).
    fn hypot(self, other: Self) -> Self {
        (self * self + other * other).sqrt()
    }
    /// atan2(self, x).
    fn atan2(self, x: Self) -> Self;
}

impl Scalar for f64 {
    fn cst(v: f64) -> Self {
        v
    }
    fn re(self) -> f64 {
        self
    }
    fn sin_cos(self) -> (f64, f64) {
        libm::sincos(self)
    }
    fn cos(self) -> f64 {
        libm::cos(self)
    }
    fn sin(self) -> f64 {
        libm::sin(self)
    }
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
    fn abs(self) -> f64 {
        f64::abs(self)
    }
    fn hypot(self, other: f64) -> f64 {
        // The plain formula: the arguments here are far from overflow, and libm's
        // careful hypot costs several times as much.
        (self * self + other * other).sqrt()
    }
    fn atan2(self, x: f64) -> f64 {
        libm::atan2(self, x)
    }
}

/// A dual number re + du·ε with ε² = 0: `du` carries the derivative along one direction.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Dual {
    /// Value.
    pub re: f64,
    /// Derivative.
    pub du: f64,
}

impl Dual {
    /// The value `re` moving at rate `du`.
    pub fn new(re: f64, du: f64) -> Self {
        Dual { re, du }
    }
}

impl Add for Dual {
    type Output = Dual;
    fn add(self, o: Dual) -> Dual {
        Dual::new(self.re + o.re, self.du + o.du)
    }
}
impl Sub for Dual {
    type Output = Dual;
    fn sub(self, o: Dual) -> Dual {
        Dual::new(self.re - o.re, self.du - o.du)
    }
}
impl Mul for Dual {
    type Output = Dual;
    fn mul(self, o: Dual) -> Dual {
        Dual::new(self.re * o.re, self.du * o.re + self.re * o.du)
    }
}
impl Div for Dual {
    type Output = Dual;
    fn div(self, o: Dual) -> Dual {
        let q = self.re / o.re;
        Dual::new(q, (self.du - q * o.du) / o.re)
    }
}
impl Neg for Dual {
    type Output = Dual;
    fn neg(self) -> Dual {
        Dual::new(-self.re, -self.du)
    }
}
impl Add<f64> for Dual {
    type Output = Dual;
    fn add(self, o: f64) -> Dual {
        Dual::new(self.re + o, self.du)
    }
}
impl Sub<f64> for Dual {
    type Output = Dual;
    fn sub(self, o: f64) -> Dual {
        Dual::new(self.re - o, self.du)
    }
}
impl Mul<f64> for Dual {
    type Output = Dual;
    fn mul(self, o: f64) -> Dual {
        Dual::new(self.re * o, self.du * o)
    }
}
impl Div<f64> for Dual {
    type Output = Dual;
    fn div(self, o: f64) -> Dual {
        Dual::new(self.re / o, self.du / o)
    }
}

impl Scalar for Dual {
    fn cst(v: f64) -> Self {
        Dual::new(v, 0.0)
    }
    fn re(self) -> f64 {
        self.re
    }
    fn sin_cos(self) -> (Dual, Dual) {
        let (s, c) = libm::sincos(self.re);
        (Dual::new(s, c * self.du), Dual::new(c, -s * self.du))
    }
    fn sqrt(self) -> Dual {
        let r = self.re.sqrt();
        Dual::new(r, if r > 0.0 { self.du / (2.0 * r) } else { 0.0 })
    }
    fn abs(self) -> Dual {
        if self.re < 0.0 {
            -self
        } else if self.re > 0.0 {
            self
        } else {
            Dual::new(0.0, 0.0)
        }
    }
    fn hypot(self, o: Dual) -> Dual {
        let h = libm::hypot(self.re, o.re);
        let du = if h > 0.0 {
            (self.re * self.du + o.re * o.du) / h
        } else {
            0.0
        };
        Dual::new(h, du)
    }
    fn atan2(self, x: Dual) -> Dual {
        let r2 = self.re * self.re + x.re * x.re;
        let du = if r2 > 0.0 {
            (x.re * self.du - self.re * x.du) / r2
        } else {
            0.0
        };
        Dual::new(libm::atan2(self.re, x.re), du)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each rule against a central difference of the f64 function.
    #[test]
    fn derivatives_match_finite_differences() {
        fn f<S: Scalar>(x: S) -> S {
            let (s, c) = (x * 0.7).sin_cos();
            (x * x + 2.0).sqrt() * s / (c + 3.0) - (x - 0.2).abs() * x
                + (x * 0.3).hypot(x - 1.0)
                + (x * 1.3).atan2(-x + 0.5)
        }
        for x in [-1.3, 0.4, 2.2] {
            let d = f(Dual::new(x, 1.0));
            let h = 1e-6;
            let fd = (f(x + h) - f(x - h)) / (2.0 * h);
            assert_eq!(d.re, f(x));
            assert!((d.du - fd).abs() < 1e-8, "x = {x}: {} vs {fd}", d.du);
        }
    }
}
