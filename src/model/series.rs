//! Truncated power series (Taylor jets) as a [`Scalar`]: the same generic right-hand
//! side that gives values on `f64` and derivatives on [`super::dual::Dual`] gives the
//! Taylor coefficients of the solution on [`Series`] (`docs/physics.md` §13).
//!
//! A series a(τ) = Σ a_k τ^k holds its coefficients a_0 … a_{n−1}; `n` says how many are
//! known. An operation on two series knows as many coefficients as the shorter operand;
//! a constant knows all of them. Every rule is the classical recurrence of automatic
//! differentiation (Moore; Griewank & Walther, ch. 13): products by convolution,
//! quotients and square roots by solving the convolution for the newest coefficient,
//! sin and cos together by the paired recurrence of s' = c u', c' = −s u'.

use std::ops::{Add, Div, Mul, Neg, Sub};

use super::dual::Scalar;

/// The highest Taylor order any integrator here uses.
pub const MAX_ORDER: usize = 24;
/// Coefficients held: orders 0 ..= [`MAX_ORDER`].
pub const LEN: usize = MAX_ORDER + 1;

/// 1/k for k = 0 ..= [`MAX_ORDER`] (1/0 = +∞), the same bits as the division: the
/// recurrences' factors by a load instead of a division each.
pub const RECIP: [f64; LEN] = {
    let mut r = [f64::INFINITY; LEN];
    let mut k = 1;
    while k < LEN {
        r[k] = 1.0 / k as f64;
        k += 1;
    }
    r
};

/// A truncated power series: coefficients `c[0..n]` are known, the rest are zero.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Series {
    /// Taylor coefficients (order k at index k).
    pub c: [f64; LEN],
    /// How many leading coefficients are known (1 ..= [`LEN`]).
    pub n: usize,
}

impl Default for Series {
    fn default() -> Self {
        Series::cst(0.0)
    }
}

impl Series {
    /// The first `n` coefficients of `c` (the rest zero).
    pub fn from_coefficients(c: &[f64], n: usize) -> Self {
        let mut s = Series {
            c: [0.0; LEN],
            n: n.clamp(1, LEN),
        };
        for (dst, src) in s.c.iter_mut().zip(c.iter()).take(s.n) {
            *dst = *src;
        }
        s
    }

    /// a + b τ, known to every order.
    pub fn linear(a: f64, b: f64) -> Self {
        let mut s = Series::cst(a);
        s.c[1] = b;
        s
    }

    fn zeros(n: usize) -> Self {
        Series { c: [0.0; LEN], n }
    }

    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut r = Series::zeros(self.n);
        for k in 0..self.n {
            r.c[k] = f(self.c[k]);
        }
        r
    }

    fn zip(self, o: Series, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut r = Series::zeros(self.n.min(o.n));
        for k in 0..r.n {
            r.c[k] = f(self.c[k], o.c[k]);
        }
        r
    }

    /// The sign of the series just after τ = 0: of its first nonzero known coefficient
    /// (+1 when all are zero).
    pub fn sign(&self) -> f64 {
        sign(&self.c[..self.n])
    }
}

/// The sign of the series with coefficients `c` just after τ = 0: of its first nonzero
/// coefficient (+1 when all are zero).
pub fn sign(c: &[f64]) -> f64 {
    let of = |a: f64| if a < 0.0 { -1.0 } else { 1.0 };
    match c.first() {
        // The common case without the search's setup.
        Some(&a) if a != 0.0 => of(a),
        _ => c.iter().find(|&&a| a != 0.0).map_or(1.0, |&a| of(a)),
    }
}

impl Add for Series {
    type Output = Series;
    fn add(self, o: Series) -> Series {
        self.zip(o, |a, b| a + b)
    }
}
impl Sub for Series {
    type Output = Series;
    fn sub(self, o: Series) -> Series {
        self.zip(o, |a, b| a - b)
    }
}
impl Mul for Series {
    type Output = Series;
    fn mul(self, o: Series) -> Series {
        let mut r = Series::zeros(self.n.min(o.n));
        for k in 0..r.n {
            let mut acc = 0.0;
            for j in 0..=k {
                acc += self.c[j] * o.c[k - j];
            }
            r.c[k] = acc;
        }
        r
    }
}
impl Div for Series {
    type Output = Series;
    /// q = a/b from b q = a: q_k = (a_k − Σ_{j=1..k} b_j q_{k−j}) / b_0.
    fn div(self, o: Series) -> Series {
        let mut q = Series::zeros(self.n.min(o.n));
        for k in 0..q.n {
            let mut acc = self.c[k];
            for j in 1..=k {
                acc -= o.c[j] * q.c[k - j];
            }
            q.c[k] = acc / o.c[0];
        }
        q
    }
}
impl Neg for Series {
    type Output = Series;
    fn neg(self) -> Series {
        self.map(|a| -a)
    }
}
impl Add<f64> for Series {
    type Output = Series;
    fn add(mut self, o: f64) -> Series {
        self.c[0] += o;
        self
    }
}
impl Sub<f64> for Series {
    type Output = Series;
    fn sub(mut self, o: f64) -> Series {
        self.c[0] -= o;
        self
    }
}
impl Mul<f64> for Series {
    type Output = Series;
    fn mul(self, o: f64) -> Series {
        self.map(|a| a * o)
    }
}
impl Div<f64> for Series {
    type Output = Series;
    fn div(self, o: f64) -> Series {
        self.map(|a| a / o)
    }
}

impl Scalar for Series {
    fn cst(v: f64) -> Self {
        let mut s = Series::zeros(LEN);
        s.c[0] = v;
        s
    }
    fn re(self) -> f64 {
        self.c[0]
    }
    /// The paired recurrence: with s = sin u, c = cos u, s' = c u' and c' = −s u' give
    /// k s_k = Σ_{j=1..k} j u_j c_{k−j} and k c_k = −Σ_{j=1..k} j u_j s_{k−j}; only
    /// s_0, c_0 need a transcendental function.
    fn sin_cos(self) -> (Series, Series) {
        let n = self.n;
        let (mut s, mut c) = (Series::zeros(n), Series::zeros(n));
        (s.c[0], c.c[0]) = libm::sincos(self.c[0]);
        for k in 1..n {
            let (mut ds, mut dc) = (0.0, 0.0);
            for j in 1..=k {
                let ju = j as f64 * self.c[j];
                ds += ju * c.c[k - j];
                dc += ju * s.c[k - j];
            }
            let inv = 1.0 / k as f64;
            s.c[k] = ds * inv;
            c.c[k] = -dc * inv;
        }
        (s, c)
    }
    /// r² = a: r_0 = √a_0, r_k = (a_k − Σ_{j=1..k−1} r_j r_{k−j}) / (2 r_0).
    fn sqrt(self) -> Series {
        let mut r = Series::zeros(self.n);
        r.c[0] = self.c[0].sqrt();
        for k in 1..self.n {
            let mut acc = self.c[k];
            for j in 1..k {
                acc -= r.c[j] * r.c[k - j];
            }
            r.c[k] = acc / (2.0 * r.c[0]);
        }
        r
    }
    /// ±the series, by the sign just after τ = 0 ([`Series::sign`]): exact up to the
    /// next zero of the series, which the integrator does not step across.
    fn abs(self) -> Series {
        self * self.sign()
    }
    /// θ = atan2(y, x): θ' = (x y' − y x') / (x² + y²), integrated term by term.
    fn atan2(self, x: Series) -> Series {
        let y = self;
        let n = y.n.min(x.n);
        let d = |s: Series| {
            let mut r = Series::zeros(n.saturating_sub(1).max(1));
            for k in 0..n.saturating_sub(1) {
                r.c[k] = (k + 1) as f64 * s.c[k + 1];
            }
            r
        };
        let rate = (x * d(y) - y * d(x)) / (x * x + y * y);
        let mut th = Series::zeros(n);
        th.c[0] = libm::atan2(y.c[0], x.c[0]);
        for k in 1..n {
            th.c[k] = rate.c[k - 1] / k as f64;
        }
        th
    }
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;

    /// Coefficients of f(a + τ) by the series against those of known expansions.
    #[test]
    fn rules_give_the_known_expansions() {
        let n = 12;
        let t = |a: f64| {
            let mut s = Series::linear(a, 1.0);
            s.n = n;
            s
        };
        let fact = |k: usize| (1..=k).map(|i| i as f64).product::<f64>();
        // sin and cos at a: derivatives cycle sin, cos, −sin, −cos.
        let a = 0.7;
        let (s, c) = t(a).sin_cos();
        for k in 0..n {
            let ds = [a.sin(), a.cos(), -a.sin(), -a.cos()][k % 4] / fact(k);
            let dc = [a.cos(), -a.sin(), -a.cos(), a.sin()][k % 4] / fact(k);
            assert!((s.c[k] - ds).abs() < 1e-15, "sin order {k}");
            assert!((c.c[k] - dc).abs() < 1e-15, "cos order {k}");
        }
        // 1/(1 − τ) = Σ τ^k; √(1 + τ) binomial; atan2(τ, 1) = atan τ = τ − τ³/3 + …
        let one = Series::cst(1.0);
        let q = one / (one - t(0.0));
        let r = (t(0.0) + 1.0).sqrt();
        let th = t(0.0).atan2(one);
        let mut binom = 1.0;
        for k in 0..n {
            assert_eq!(q.c[k], 1.0, "1/(1 − τ) order {k}");
            assert!((r.c[k] - binom).abs() < 1e-15, "sqrt order {k}");
            binom *= (0.5 - k as f64) / (k + 1) as f64;
            let at = if k % 2 == 1 {
                (if k % 4 == 1 { 1.0 } else { -1.0 }) / k as f64
            } else {
                0.0
            };
            assert!((th.c[k] - at).abs() < 1e-15, "atan order {k}");
        }
        // (1 + τ)² by the product; |−1 + τ| = 1 − τ; a shorter operand bounds n.
        let sq = (t(0.0) + 1.0) * (t(0.0) + 1.0);
        assert_eq!(&sq.c[..4], &[1.0, 2.0, 1.0, 0.0]);
        assert_eq!((t(0.0) - 1.0).abs().c[..2], [1.0, -1.0]);
        let short = Series::from_coefficients(&[1.0, 2.0, 3.0], 3);
        assert_eq!((short * t(0.0)).n, 3);
        assert_eq!((short + 1.0).n, 3);
        assert_eq!(Series::from_coefficients(&[0.0, -2.0], 2).sign(), -1.0);
    }
}
