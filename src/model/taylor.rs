//! An adaptive Taylor-series integrator (`docs/physics.md` §13): the Taylor coefficients
//! of the solution at the start of each step by truncated-power-series arithmetic on
//! the system's own generic right-hand side ([`Series`]), order from the tolerance and
//! step size from the decay of the last two coefficients (Jorba & Zou 2005, as heyoka
//! and TaylorIntegration.jl do), the state at the step's end by Horner's rule.
//!
//! Like [`dop853::Dop853`] it is plain `Copy` data, allocates nothing, never panics and
//! lands exactly on the end time it is given.

use std::fmt;

use dop853::{same_key, IntegrationError, Stats, MAX_STEPS_PER_CALL};
use real_display::Short;

use super::dual::Scalar;
use super::series::{sign, Series, LEN, MAX_ORDER, RECIP};

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64::{__m128d, _mm_add_pd, _mm_mul_pd, _mm_set_pd, _mm_storeu_pd};

/// Two numbers side by side, for a jet to run two sums in one packed instruction: on
/// x86-64 an SSE2 register (the baseline of the architecture: the same instructions,
/// hence the same bits, on every x86-64 target; the compiler's own vectorizer pairs the
/// wrong terms), elsewhere two `f64`. Each lane is IEEE arithmetic of its own, so a sum
/// kept in one lane has the bits of the same sum written in scalars.
#[derive(Clone, Copy)]
pub struct Pair(
    #[cfg(target_arch = "x86_64")] __m128d,
    #[cfg(not(target_arch = "x86_64"))] [f64; 2],
);

impl Pair {
    /// (lo, hi).
    #[inline(always)]
    pub fn new(lo: f64, hi: f64) -> Self {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 is part of x86-64 itself (every x86-64 CPU has it), which is all
        // the intrinsic requires.
        return Pair(unsafe { _mm_set_pd(hi, lo) });
        #[cfg(not(target_arch = "x86_64"))]
        return Pair([lo, hi]);
    }

    /// [lo, hi].
    #[inline(always)]
    pub fn get(self) -> [f64; 2] {
        #[cfg(target_arch = "x86_64")]
        {
            let mut out = [0.0; 2];
            // SAFETY: SSE2 as above; `out` is two writable f64, what the unaligned
            // store writes.
            unsafe { _mm_storeu_pd(out.as_mut_ptr(), self.0) };
            out
        }
        #[cfg(not(target_arch = "x86_64"))]
        return self.0;
    }

    /// self + a·b lane by lane (a product, then a sum: no fused multiply-add).
    #[inline(always)]
    pub fn mul_add(self, a: Pair, b: Pair) -> Pair {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: SSE2 as in `new`.
        return Pair(unsafe { _mm_add_pd(self.0, _mm_mul_pd(a.0, b.0)) });
        #[cfg(not(target_arch = "x86_64"))]
        return Pair([self.0[0] + a.0[0] * b.0[0], self.0[1] + a.0[1] * b.0[1]]);
    }
}

impl Default for Pair {
    fn default() -> Self {
        Pair::new(0.0, 0.0)
    }
}

impl PartialEq for Pair {
    fn eq(&self, o: &Self) -> bool {
        self.get() == o.get()
    }
}

impl fmt::Debug for Pair {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.get().fmt(f)
    }
}

/// Intermediate series a hand-written jet keeps from one order to the next within a
/// step ([`TaylorSystem::rhs_coefficient`]): [`WORK`] series of [`Pair`]s (two series
/// interleaved), and a few numbers order 0 computes for the higher orders. Not cleared
/// between steps: a jet writes each order before it reads it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Work {
    /// The series.
    pub pairs: [[Pair; LEN]; WORK],
    /// Order 0's numbers for the higher orders.
    pub held: [f64; 3],
}
/// How many series of pairs [`Work`] holds.
pub const WORK: usize = 4;

/// A system y' = f(t, y) whose right-hand side is written once for every [`Scalar`].
pub trait TaylorSystem<const N: usize> {
    /// f(t, y).
    fn rhs<S: Scalar>(&self, t: S, y: &[S; N]) -> [S; N];
    /// The coefficient of order k of f(t + τ, y(t + τ)), given the coefficients of y of
    /// orders 0 ..= k (`y[i][j]` of order j; the higher ones are left from an earlier
    /// step and must not be read), called for k = 0, 1, 2, … in turn within a step. By default [`TaylorSystem::rhs`] on
    /// [`Series`]: the right-hand side stays written once, but each order re-evaluates
    /// the lower ones (O(p³) per step). A system may give the same coefficients by its
    /// own recurrences in O(p²), keeping its intermediate series in `work`; it is then
    /// tested against this default.
    fn rhs_coefficient(&self, t: f64, y: &[[f64; LEN]; N], k: usize, work: &mut Work) -> [f64; N] {
        let _ = work;
        // Only orders 0 ..= k are this step's (a reused storage holds older ones above).
        let ys = y.map(|c| Series::from_coefficients(&c, k + 1));
        let f = self.rhs(Series::linear(t, 1.0), &ys);
        let mut out = [0.0; N];
        for (o, s) in out.iter_mut().zip(&f) {
            *o = s.c[k];
        }
        out
    }
    /// A component whose sign the right-hand side reads (through `abs`): a step does not
    /// run past its next zero, where the series of |y_i| stops being exact.
    fn sign_read(&self) -> Option<usize> {
        None
    }
    /// A second sign the right-hand side reads, of the sum Σ w_i y_i of the components
    /// with these weights (through `abs` of that sum): as for [`TaylorSystem::sign_read`],
    /// a step does not run past its next zero.
    fn sign_read_of_sum(&self) -> Option<[f64; N]> {
        None
    }
}

/// Error scales: component i is controlled relative to `nominal[i] + relative[i]·|y_i|`
/// (as [`dop853::Tolerance`], whose fields these are).
pub type Scales<const N: usize> = dop853::Tolerance<N>;

/// A step taken whose polynomial still answers later points: the Taylor coefficients
/// at its start `t0` (orders 0 ..= `order`) and its length `h`.
#[derive(Clone, Copy, Debug)]
pub struct Pending<const N: usize> {
    /// Coefficients of each component (above `order`: left from an earlier step, whose
    /// storage this one reuses; not part of the step).
    pub c: [[f64; LEN]; N],
    /// The polynomial's order.
    pub order: usize,
    /// Where the step starts.
    pub t0: f64,
    /// The step's length.
    pub h: f64,
    /// The state at `t0 + h` ([`Pending::at`] there, bit for bit): the step evaluates it
    /// once for its sign check, and the next step starts from it.
    pub end: [f64; N],
}

/// Equal steps: the same order, start, length and coefficients up to the order (what
/// [`Taylor::to_words`] keeps; the end follows from them).
impl<const N: usize> PartialEq for Pending<N> {
    fn eq(&self, o: &Self) -> bool {
        let n = self.order.min(LEN - 1) + 1;
        self.order == o.order
            && self.t0 == o.t0
            && self.h == o.h
            && self.c.iter().zip(&o.c).all(|(a, b)| a[..n] == b[..n])
    }
}

impl<const N: usize> Pending<N> {
    /// No step: every coefficient zero (the jet fills orders 0 ..= its order).
    pub const ZERO: Self = Pending {
        c: [[0.0; LEN]; N],
        order: 0,
        t0: 0.0,
        h: 0.0,
        end: [0.0; N],
    };

    /// Component `i` at `t0 + tau` (bit for bit that of [`Pending::at`]).
    #[inline(always)]
    pub fn component_at(&self, i: usize, tau: f64) -> f64 {
        horner(&self.c[i], self.order, tau)
    }

    /// [`Pending::at`] of order `P`, unrolled, two components at a time in a [`Pair`]
    /// (c_k + acc·τ is [`horner`]'s acc·τ + c_k bit for bit; the compiler's own
    /// pairing shuffles the coefficients into place).
    #[inline(always)]
    fn at_of<const P: usize>(&self, tau: f64) -> [f64; N] {
        let mut y = [0.0; N];
        let taus = Pair::new(tau, tau);
        let mut i = 0;
        while i + 1 < N {
            let (a, b) = (&self.c[i], &self.c[i + 1]);
            let mut acc = Pair::new(a[P], b[P]);
            let mut k = P;
            while k > 0 {
                k -= 1;
                acc = Pair::new(a[k], b[k]).mul_add(acc, taus);
            }
            [y[i], y[i + 1]] = acc.get();
            i += 2;
        }
        if i < N {
            y[i] = horner_of::<P>(&self.c[i], tau);
        }
        y
    }

    /// The state at `t0 + tau` (inlined: a restart's step evaluates its end here, and
    /// a call would return the state through memory).
    #[inline(always)]
    pub fn at(&self, tau: f64) -> [f64; N] {
        let order = self.order.min(LEN - 1);
        // The orders of the usual tolerances unrolled, as in [`horner`] (whose bits each
        // component has), and those of a restart's short step (3 ..= 7 at H = 1 ms),
        // whose end every restart evaluates.
        match order {
            3 => return self.at_of::<3>(tau),
            4 => return self.at_of::<4>(tau),
            5 => return self.at_of::<5>(tau),
            6 => return self.at_of::<6>(tau),
            7 => return self.at_of::<7>(tau),
            8 => return self.at_of::<8>(tau),
            9 => return self.at_of::<9>(tau),
            10 => return self.at_of::<10>(tau),
            11 => return self.at_of::<11>(tau),
            12 => return self.at_of::<12>(tau),
            13 => return self.at_of::<13>(tau),
            14 => return self.at_of::<14>(tau),
            _ => {}
        }
        // Horner's rule on all components at once (one loop, independent chains), bit
        // for bit [`horner`] on each.
        let mut y = [0.0; N];
        for (yi, c) in y.iter_mut().zip(&self.c) {
            *yi = c[order];
        }
        for k in (0..order).rev() {
            for (yi, c) in y.iter_mut().zip(&self.c) {
                *yi = *yi * tau + c[k];
            }
        }
        y
    }
}

/// The integrator's memory between calls: the pending step (the last full step, which
/// answers later end times while the inputs stay the same), what the inputs were, the
/// last step size and order and the work counters (`rejected` counts the steps
/// shortened to land on an end time or at a sign change).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Taylor<const N: usize> {
    /// The last step the coefficients allowed (before any shortening) \[s\].
    pub h: f64,
    /// The order of the last step.
    pub order: u64,
    /// Work done so far: steps, shortened steps, series evaluations of the right-hand
    /// side (one per Taylor order).
    pub stats: Stats,
    /// The caller's key of the inputs of the last call (see [`Taylor::integrate`]).
    pub inputs: Option<[f64; 2]>,
    /// The pending step, taken with those inputs.
    pub pending: Option<Pending<N>>,
    /// Where a step is built that is not kept, and the jet's intermediate series.
    scratch: Scratch<N>,
}

/// Storage reused from step to step so that no step clears two kilobytes: not part of
/// the integrator's state (every step writes what it reads of it first, and the
/// cached order is that of its tolerance whatever it holds), so equal to any other and
/// left out of [`Taylor::to_words`].
#[derive(Clone, Copy)]
struct Scratch<const N: usize> {
    /// A restart's step (evaluated at its end and dropped).
    jet: Pending<N>,
    /// The hand-written jet's intermediate series.
    work: Work,
    /// The bits of the last tolerance a step was taken with and its [`order_for`]: the
    /// tolerance stays over a run, and every call that steps needs its order.
    order_of: (u64, usize),
}

impl<const N: usize> Default for Scratch<N> {
    fn default() -> Self {
        Scratch {
            jet: Pending::ZERO,
            work: Work::default(),
            // (NaN's order: the pair holds a tolerance and its order from the start.)
            order_of: (f64::NAN.to_bits(), MAX_ORDER),
        }
    }
}

impl<const N: usize> Scratch<N> {
    /// The order for `rtol` ([`order_for`], from the cache when the tolerance is the
    /// last one's).
    #[inline(always)]
    fn order_for(&mut self, rtol: f64) -> usize {
        let (bits, p) = self.order_of;
        if bits == rtol.to_bits() {
            p
        } else {
            let p = order_for(rtol);
            self.order_of = (rtol.to_bits(), p);
            p
        }
    }
}

impl<const N: usize> PartialEq for Scratch<N> {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl<const N: usize> fmt::Debug for Scratch<N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Scratch")
    }
}

/// The Jorba–Zou order for relative tolerance `rtol`: p = ⌈−ln(rtol)/2 + 1⌉, so that
/// e^{−2(p−1)} ≤ rtol, within 2 ..= [`MAX_ORDER`].
pub fn order_for(rtol: f64) -> usize {
    // The smallest p with e^{−2(p−1)} ≤ rtol, without a logarithm: the order for the
    // largest number of rtol's binade, from a table by its exponent, is rtol's or one
    // less (the thresholds are e² > 2 apart, so a binade holds at most one). Zero,
    // negative and NaN get the highest order.
    if rtol <= 0.0 || rtol.is_nan() {
        return MAX_ORDER;
    }
    let p = ORDER_OF_BINADE[(rtol.to_bits() >> 52) as usize] as usize;
    if E_MINUS_2K[p - 1] <= rtol {
        p
    } else {
        (p + 1).min(MAX_ORDER)
    }
}

/// The smallest p in 2 ..= [`MAX_ORDER`] with e^{−2(p−1)} ≤ rtol, by a scan (the
/// definition, for the table below and the tests).
const fn order_by_scan(rtol: f64) -> usize {
    let mut p = 2;
    while p < MAX_ORDER {
        if E_MINUS_2K[p - 1] <= rtol {
            return p;
        }
        p += 1;
    }
    MAX_ORDER
}

/// For each biased exponent b of a positive f64, the order of the largest number with
/// that exponent (below 2^(b−1022)); b = 2047 (infinity) gets 2.
const ORDER_OF_BINADE: [u8; 2048] = {
    let mut t = [2u8; 2048];
    let mut b = 0;
    while b < 2047 {
        // The largest number of the binade: exponent b, every mantissa bit set.
        let top = f64::from_bits(((b as u64) << 52) | ((1 << 52) - 1));
        t[b] = order_by_scan(top) as u8;
        b += 1;
    }
    t
};

/// e^{−2k} for k = 0 ..= [`MAX_ORDER`] (correctly rounded).
#[allow(clippy::excessive_precision)]
const E_MINUS_2K: [f64; LEN] = [
    1.0,
    0.1353352832366127,
    0.01831563888873418,
    0.0024787521766663585,
    0.00033546262790251185,
    4.5399929762484854e-05,
    6.14421235332821e-06,
    8.315287191035679e-07,
    1.1253517471925912e-07,
    1.522997974471263e-08,
    2.061153622438558e-09,
    2.7894680928689246e-10,
    3.775134544279098e-11,
    5.109089028063325e-12,
    6.914400106940203e-13,
    9.357622968840175e-14,
    1.2664165549094176e-14,
    1.713908431542013e-15,
    2.3195228302435696e-16,
    3.1391327920480296e-17,
    4.248354255291589e-18,
    5.74952226429356e-19,
    7.781132241133797e-20,
    1.0530617357553812e-20,
    1.4251640827409352e-21,
];

/// e^{−0.7}, Jorba–Zou's factor on the bound of the last terms.
const E_MINUS_07: f64 = 0.4965853037914095;

/// ln x, for the step size: within 3e-8 of it (absolutely). ln x = e·ln 2 + ln f for
/// x = 2^e·f with f in [√½, √2), ln f = 2 atanh s = 2(s + s³/3 + s⁵/5 + s⁷/7 + …) for
/// s = (f − 1)/(f + 1), |s| ≤ 0.1716: the terms left out sum to at most
/// 2|s|·s⁸/9/(1 − s²) < 3e-8. Zero, subnormal, infinite and NaN x by libm. A third of
/// libm's instructions, and the same bits everywhere (IEEE operations only).
fn ln_approx(x: f64) -> f64 {
    if !(f64::MIN_POSITIVE..f64::INFINITY).contains(&x) {
        return libm::log(x);
    }
    const MANTISSA: u64 = (1 << 52) - 1;
    let bits = x.to_bits();
    // x is positive: no sign bit.
    let mut e = (bits >> 52) as i64 - 1023;
    let mut f = f64::from_bits((bits & MANTISSA) | (1023 << 52));
    if f > std::f64::consts::SQRT_2 {
        f *= 0.5;
        e += 1;
    }
    let s = (f - 1.0) / (f + 1.0);
    let z = s * s;
    let ln_f = 2.0 * s * (1.0 + z * (1.0 / 3.0 + z * (1.0 / 5.0 + z * (1.0 / 7.0))));
    e as f64 * std::f64::consts::LN_2 + ln_f
}

/// e^x, for the step size: within 8e-9 of it (relatively). e^x = 2^n·e^r for n the
/// integer nearest x/ln 2 and |r| ≤ ln 2/2 (+1e-13), e^r by its Taylor polynomial to
/// r⁷, whose remainder is at most |r|⁸/8!·e^|r| < 7.4e-9. x outside [−700, 700) (where
/// 2^n would leave the normal numbers) and NaN by libm.
fn exp_approx(x: f64) -> f64 {
    if !(-700.0..700.0).contains(&x) {
        return libm::exp(x);
    }
    // 1.5·2^52: adding it rounds x/ln 2 to an integer (round to nearest, |x/ln 2| < 2^51).
    const SHIFTER: f64 = 6_755_399_441_055_744.0;
    let n = (x * std::f64::consts::LOG2_E + SHIFTER) - SHIFTER;
    let r = x - n * std::f64::consts::LN_2;
    let e_r = 1.0
        + r * (1.0
            + r * (1.0 / 2.0
                + r * (1.0 / 6.0
                    + r * (1.0 / 24.0
                        + r * (1.0 / 120.0 + r * (1.0 / 720.0 + r * (1.0 / 5040.0)))))));
    // |n| ≤ 1010: 2^n is a normal number, its exponent field n + 1023.
    e_r * f64::from_bits(((n as i64 + 1023) as u64) << 52)
}

/// The factor on the step of [`ln_approx`] and [`exp_approx`]: their errors move
/// ln h by at most 3e-8 (the logarithm's over k ≥ 1) and h by 8e-9 more, together less
/// than 4e-8 of h, so h·(1 − 1e-7) is never above the step of the exact functions and
/// at most 1.4e-7 of it below (≈ 1e-7 more steps: nothing).
const STEP_MARGIN: f64 = 1.0 - 1e-7;

/// For each order p ≥ 2 what a full step's last two weighted terms are at most,
/// e^{−2(p−1)−0.7} and e^{−2} times that, and the logarithm of the Jorba–Zou safety
/// factor, −2 − 0.7/(p − 1) (evaluated at compile time: the bits of the same
/// expressions at run time, without their division).
const BOUNDS: [[f64; 3]; LEN] = {
    let mut b = [[0.0; 3]; LEN];
    let mut p = 2;
    while p < LEN {
        let prev = E_MINUS_2K[p - 1] * E_MINUS_07;
        b[p] = [prev, prev * E_MINUS_2K[1], -2.0 - 0.7 / (p as f64 - 1.0)];
        p += 1;
    }
    b
};

/// The smallest step that still moves `t` by many units in the last place.
fn resolvable(t: f64) -> f64 {
    16.0 * f64::EPSILON * t.abs().max(1.0)
}

/// Σ_k c_k h^k over orders 0 ..= `order`, by Horner's rule.
#[inline(always)]
pub fn horner(c: &[f64; LEN], order: usize, h: f64) -> f64 {
    // The orders of the usual tolerances (1e-6 ..= 1e-12) unrolled in full: an output
    // read is little more than its multiply-adds. The same operations in the same
    // order as the loop: the same bits.
    match order {
        8 => horner_of::<8>(c, h),
        9 => horner_of::<9>(c, h),
        10 => horner_of::<10>(c, h),
        11 => horner_of::<11>(c, h),
        12 => horner_of::<12>(c, h),
        13 => horner_of::<13>(c, h),
        14 => horner_of::<14>(c, h),
        _ => {
            // (Orders above MAX_ORDER are none a step makes: clamped, not indexed past.)
            let order = order.min(LEN - 1);
            let mut acc = c[order];
            for k in (0..order).rev() {
                acc = acc * h + c[k];
            }
            acc
        }
    }
}

/// [`horner`] of order `P`, unrolled.
#[inline(always)]
fn horner_of<const P: usize>(c: &[f64; LEN], h: f64) -> f64 {
    let mut acc = c[P];
    let mut k = P;
    while k > 0 {
        k -= 1;
        acc = acc * h + c[k];
    }
    acc
}

impl<const N: usize> Taylor<N> {
    /// The memory as 64-bit words, for serialized FMU states: last step bits, order,
    /// steps, shortened steps, series evaluations; a flag and the input key; a flag and
    /// the pending step (order, t0, h, then orders 0 ..= order of each component).
    pub fn to_words(&self, out: &mut impl FnMut(u64)) {
        let s = self.stats;
        for w in [
            self.h.to_bits(),
            self.order,
            s.steps,
            s.rejected,
            s.rhs_evals,
        ] {
            out(w);
        }
        out(self.inputs.is_some() as u64);
        if let Some(k) = self.inputs {
            k.iter().for_each(|v| out(v.to_bits()));
        }
        out(self.pending.is_some() as u64);
        if let Some(pd) = &self.pending {
            out(pd.order as u64);
            out(pd.t0.to_bits());
            out(pd.h.to_bits());
            for c in &pd.c {
                c[..=pd.order].iter().for_each(|v| out(v.to_bits()));
            }
        }
    }

    /// Reads back [`Taylor::to_words`], refusing a step that is negative or not finite,
    /// an order above [`MAX_ORDER`], a flag other than 0 or 1 and a value of the
    /// pending step or the key that is not finite; `next` gives the words, `invalid`
    /// makes an error of a refusal's message.
    pub fn from_words<E>(
        next: &mut impl FnMut() -> Result<u64, E>,
        invalid: impl Fn(String) -> E,
    ) -> Result<Self, E> {
        let real = |w: u64, what: &str, nonneg: bool| -> Result<f64, E> {
            let v = f64::from_bits(w);
            if v.is_finite() && !(nonneg && v < 0.0) {
                Ok(v)
            } else {
                Err(invalid(format!("Taylor {what} {}", Short(v))))
            }
        };
        let int = |w: u64, what: &str, max: u64| -> Result<u64, E> {
            if w <= max {
                Ok(w)
            } else {
                Err(invalid(format!("Taylor {what} {w}")))
            }
        };
        let h = real(next()?, "step size", true)?;
        let order = int(next()?, "order", MAX_ORDER as u64)?;
        let stats = Stats {
            steps: next()?,
            rejected: next()?,
            rhs_evals: next()?,
        };
        let inputs = if int(next()?, "input flag", 1)? == 1 {
            Some([
                real(next()?, "input", false)?,
                real(next()?, "input", false)?,
            ])
        } else {
            None
        };
        let pending = if int(next()?, "pending-step flag", 1)? == 1 {
            let order = int(next()?, "pending order", MAX_ORDER as u64)? as usize;
            let t0 = real(next()?, "pending start", false)?;
            let h = real(next()?, "pending step", true)?;
            let mut c = [[0.0; LEN]; N];
            for ci in c.iter_mut() {
                for v in ci[..=order].iter_mut() {
                    *v = real(next()?, "coefficient", false)?;
                }
            }
            let mut pd = Pending {
                c,
                order,
                t0,
                h,
                end: [0.0; N],
            };
            pd.end = pd.at(h);
            Some(pd)
        } else {
            None
        };
        Ok(Taylor {
            h,
            order,
            stats,
            inputs,
            pending,
            scratch: Scratch::default(),
        })
    }

    /// The state of a solver that keeps `y` and this integrator: `y`, or while the
    /// state is `lazy` the pending step's polynomial at `time` (where the solver's last
    /// advance ended).
    pub fn state_of(&self, y: &[f64; N], lazy: bool, time: f64) -> [f64; N] {
        match self.lazy_at(lazy, time) {
            Some((pd, tau)) => pd.at(tau),
            None => *y,
        }
    }

    /// Component `i` of [`Taylor::state_of`] (bit for bit), alone.
    #[inline(always)]
    pub fn component_of(&self, y: &[f64; N], lazy: bool, time: f64, i: usize) -> f64 {
        match self.lazy_at(lazy, time) {
            Some((pd, tau)) => pd.component_at(i, tau),
            None => y[i],
        }
    }

    /// The pending step and the time into it, while a solver's state is lazy.
    #[inline(always)]
    fn lazy_at(&self, lazy: bool, time: f64) -> Option<(&Pending<N>, f64)> {
        let pd = self.pending.as_ref().filter(|_| lazy)?;
        Some((pd, time - pd.t0))
    }

    /// Whether the pending step covers time `t` (where a lazy state may stand on it).
    pub fn answering_time(&self, t: f64) -> bool {
        self.pending
            .as_ref()
            .is_some_and(|pd| t >= pd.t0 && t <= pd.t0 + pd.h)
    }

    /// The pending step, if it answers the span `t ..= t_end` for a call with these
    /// inputs without a new step (what [`Taylor::integrate`] would then evaluate).
    #[inline(always)]
    pub fn answering(&self, inputs: Option<[f64; 2]>, t: f64, t_end: f64) -> Option<&Pending<N>> {
        let pd = self.pending.as_ref()?;
        (same_key(inputs, self.inputs) && t >= pd.t0 && t_end <= pd.t0 + pd.h).then_some(pd)
    }

    /// Whether a call with these inputs from `t` to `t_end` goes on from the end of the
    /// pending step (which it contains `t` in and ends before `t_end`): the call then
    /// starts from that end, evaluated from the pending step, and does not read `y`.
    pub fn runs_out(&self, inputs: Option<[f64; 2]>, t: f64, t_end: f64) -> bool {
        self.pending.as_ref().is_some_and(|pd| {
            let end = pd.t0 + pd.h;
            same_key(inputs, self.inputs) && t >= pd.t0 && t <= end && t_end > end
        })
    }

    /// Integrates from `*t` to `t_end` (exactly), relative tolerance `rtol` on the
    /// scales `scales` (its `rtol` field is not read). On failure `y` and `t` are those
    /// of the last accepted step.
    ///
    /// `inputs` is the caller's key of everything besides `y` that the right-hand side
    /// reads over this call (for the exact model: the held torque and the tolerance), or
    /// `None` when that changes within the call (a ramp). When the key is the last
    /// call's, the steps are the full steps of the method, the last one kept pending,
    /// and its polynomial answers this and later end times until it runs out: the
    /// trajectory does not depend on where the end times fall. Otherwise (the first
    /// call after a change) the steps are shortened to land on `t_end`, each of the
    /// lowest order that keeps the bounds, and nothing is kept.
    #[allow(clippy::too_many_arguments)]
    pub fn integrate<Sys: TaylorSystem<N>>(
        &mut self,
        sys: &Sys,
        t: &mut f64,
        y: &mut [f64; N],
        t_end: f64,
        rtol: f64,
        scales: &Scales<N>,
        inputs: Option<[f64; 2]>,
    ) -> Result<(), IntegrationError> {
        self.run(sys, t, y, t_end, rtol, scales, inputs, false)
            .map(|_| ())
    }

    /// [`Taylor::integrate`], but a call that ends inside the pending step (every call
    /// whose key is the last call's) leaves `y` as it was at that step's start and
    /// returns `true`: the state at `t_end` is then the pending step's polynomial there,
    /// for the caller to evaluate when it is read.
    #[allow(clippy::too_many_arguments)]
    pub fn integrate_lazily<Sys: TaylorSystem<N>>(
        &mut self,
        sys: &Sys,
        t: &mut f64,
        y: &mut [f64; N],
        t_end: f64,
        rtol: f64,
        scales: &Scales<N>,
        inputs: Option<[f64; 2]>,
    ) -> Result<bool, IntegrationError> {
        self.run(sys, t, y, t_end, rtol, scales, inputs, true)
    }

    /// [`Taylor::integrate_lazily`] for a call that [`Taylor::runs_out`] of the pending
    /// step with the last call's key: the next step starts at that step's end, in one
    /// path without `run`'s tests of the first step (which the caller made), and the
    /// rest of the call, if the new step ends before `t_end`, is `run`'s (whose count
    /// towards [`MAX_STEPS_PER_CALL`] then starts after this one step).
    #[inline(always)]
    pub fn go_on<Sys: TaylorSystem<N>>(
        &mut self,
        sys: &Sys,
        t: &mut f64,
        y: &mut [f64; N],
        t_end: f64,
        rtol: f64,
        scales: &Scales<N>,
    ) -> Result<bool, IntegrationError> {
        debug_assert!(self.runs_out(self.inputs, *t, t_end));
        if let (Some(pd), true) = (&self.pending, rtol >= f64::EPSILON) {
            // `run`'s first pass: the step used up, its end the next step's start.
            *y = pd.end;
            *t = pd.t0 + pd.h;
            let p = self.scratch.order_for(rtol);
            self.full_step(sys, *t, y, p, scales, t_end)?;
            // (A step was just stored.)
            if let Some(pd) = &self.pending {
                if t_end <= pd.t0 + pd.h {
                    // (t_end > *t: the old step ended before t_end.)
                    *t = t_end;
                    return Ok(true);
                }
            }
        }
        let inputs = self.inputs;
        self.run(sys, t, y, t_end, rtol, scales, inputs, true)
    }

    /// A full step of the method from (t, y), kept pending: the jet is built where it
    /// is kept (a step is a kilobyte: no copies), over the used-up step's
    /// coefficients. On a failure, or a step too short to move `t` before `t_end`,
    /// nothing is pending.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn full_step<Sys: TaylorSystem<N>>(
        &mut self,
        sys: &Sys,
        t: f64,
        y: &[f64; N],
        p: usize,
        scales: &Scales<N>,
        t_end: f64,
    ) -> Result<(), IntegrationError> {
        let Taylor {
            h: last_h,
            order: last_order,
            stats,
            pending,
            scratch,
            ..
        } = self;
        let step = pending.get_or_insert_with(|| Pending::ZERO);
        let r = Self::step(
            last_h,
            last_order,
            stats,
            sys,
            t,
            y,
            p,
            scales,
            None,
            step,
            &mut scratch.work,
        );
        let h = step.h;
        if let Err(e) = r {
            self.pending = None;
            return Err(e);
        }
        if h < t_end - t && h < resolvable(t) {
            self.pending = None;
            return Err(IntegrationError::StepSizeUnderflow { t, h });
        }
        Ok(())
    }

    /// [`Taylor::integrate`] (`lazy`: [`Taylor::integrate_lazily`]); `Ok(true)` when the
    /// state at the end is left to the pending step.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn run<Sys: TaylorSystem<N>>(
        &mut self,
        sys: &Sys,
        t: &mut f64,
        y: &mut [f64; N],
        t_end: f64,
        rtol: f64,
        scales: &Scales<N>,
        inputs: Option<[f64; 2]>,
        lazy: bool,
    ) -> Result<bool, IntegrationError> {
        let reuse = same_key(inputs, self.inputs);
        self.inputs = inputs;
        if !reuse {
            self.pending = None;
        }
        // The order; what the last two weighted terms of a full step of order p are at
        // most (e^{−2(p−1)−0.7} and e^{−2} times that); the logarithm of the Jorba–Zou
        // safety factor (computed once a step is needed: a point the pending step
        // answers costs one Horner sum).
        let mut known = None;
        let mut steps = 0u64;
        loop {
            // A pending step is used up here or answers: either way not kept as it is
            // (its storage takes the next step, or it is dropped on a return below).
            if let Some(pd) = &self.pending {
                let end = pd.t0 + pd.h;
                if *t >= pd.t0 && *t <= end {
                    if t_end <= end {
                        if t_end > *t {
                            if lazy {
                                *t = t_end;
                                return Ok(true);
                            }
                            *y = pd.at(t_end - pd.t0);
                            *t = t_end;
                        }
                        return Ok(false);
                    }
                    *y = pd.end;
                    *t = end;
                }
                // Run out (or not this point's: a state that was not ours).
            }
            if *t >= t_end {
                self.pending = None;
                return Ok(false);
            }
            if steps >= MAX_STEPS_PER_CALL {
                self.pending = None;
                return Err(IntegrationError::TooManySteps { t: *t });
            }
            if rtol < f64::EPSILON {
                // The bounds on the last terms are below the rounding of the sum itself:
                // only a step of zero length meets them (DOP853's step underflows too).
                self.pending = None;
                return Err(IntegrationError::StepSizeUnderflow { t: *t, h: 0.0 });
            }
            let left = t_end - *t;
            let b = *known.get_or_insert_with(|| self.scratch.order_for(rtol));
            if reuse {
                self.full_step(sys, *t, y, b, scales, t_end)?;
                steps += 1;
                continue;
            }
            let Taylor {
                h: last_h,
                order: last_order,
                stats,
                scratch,
                ..
            } = self;
            // A restart's step lands on t_end and is not kept: it is built in the
            // scratch storage.
            let step = &mut scratch.jet;
            Self::step(
                last_h,
                last_order,
                stats,
                sys,
                *t,
                y,
                b,
                scales,
                Some(left),
                step,
                &mut scratch.work,
            )?;
            steps += 1;
            // (The step is at most `left`.)
            let (h, y_new) = (step.h, step.end);
            if h < left && h < resolvable(*t) {
                return Err(IntegrationError::StepSizeUnderflow { t: *t, h });
            }
            if !y_new.iter().all(|v| v.is_finite()) {
                return Err(IntegrationError::NonFinite { t: *t });
            }
            *y = y_new;
            if h == left {
                // Landed: what the loop's next pass would find (nothing pending, t at
                // t_end), without it.
                *t = t_end;
                return Ok(false);
            }
            *t += h;
        }
    }

    /// One step from (t, y): the jet, its order and length (`p`: the order for the
    /// tolerance, which gives the [`BOUNDS`]). With `shorten = Some(left)`
    /// the jet stops at the lowest order q whose last two terms at `left` are within the
    /// bounds of a full step (then the step is `left`); else the order is the
    /// Jorba–Zou order p for `rtol` and the step ρ e^{−2−0.7/(p−1)}, ρ the radius the
    /// last two coefficients give. Either way the step ends at the next zero of the
    /// component, and of the sum of components, whose signs the system reads.
    #[allow(clippy::too_many_arguments)]
    fn step<Sys: TaylorSystem<N>>(
        last_h: &mut f64,
        last_order: &mut u64,
        stats: &mut Stats,
        sys: &Sys,
        t: f64,
        y: &[f64; N],
        p: usize,
        scales: &Scales<N>,
        shorten: Option<f64>,
        pd: &mut Pending<N>,
        work: &mut Work,
    ) -> Result<(), IntegrationError> {
        // (order_for's range already: said here, the jet's stores need no bounds checks)
        let p = p.min(MAX_ORDER);
        let [bound_prev, bound_last, ln_safety] = BOUNDS[p];
        let mut inv_w = [0.0; N];
        for i in 0..N {
            inv_w[i] = 1.0 / (scales.nominal[i] + scales.relative[i] * y[i].abs());
        }
        let norm = |c: &[[f64; LEN]; N], k: usize| {
            let mut m = 0.0f64;
            for i in 0..N {
                m = m.max(c[i][k].abs() * inv_w[i]);
            }
            m
        };
        // The jet, built in the step it returns: after evaluation k the coefficients
        // of orders 0 ..= k+1 are known.
        (pd.order, pd.t0, pd.h) = (p, t, 0.0);
        for (c, &v) in pd.c.iter_mut().zip(y) {
            c[0] = v;
        }
        let mut next = |pd: &mut Pending<N>, k: usize| next_order(sys, t, &mut pd.c, k, work);
        // The Jorba–Zou step of a jet of order p: ln ρ = min over the last two orders
        // k of −ln(m_k)/k (m_k = 0 gives +∞), and h = ρ·safety, by the short logarithm
        // and exponential below (never above that formula's step, at most 2e-7 of it
        // below). NaN (a non-finite coefficient) or zero fails; +∞ (every coefficient
        // zero: the solution is constant) is `None`.
        let jorba_zou = |pd: &Pending<N>| {
            let ln_radius = |k: usize| -ln_approx(norm(&pd.c, k)) * RECIP[k];
            let (a, b) = (ln_radius(p - 1), ln_radius(p));
            let h_jz = if a.is_nan() || b.is_nan() {
                f64::NAN
            } else {
                exp_approx(a.min(b) + ln_safety) * STEP_MARGIN
            };
            if h_jz.is_nan() || h_jz <= 0.0 {
                Err(IntegrationError::NonFinite { t })
            } else {
                Ok(h_jz.is_finite().then_some(h_jz))
            }
        };
        let mut order = p;
        match shorten {
            // A full step: no test between the orders.
            None => {
                // Orders 0 and 1 apart: their branches (the jet's start, the torque's rate)
                // drop out of the loop's.
                next(pd, 0);
                // (p ≥ 2: order_for's range)
                next(pd, 1);
                full_orders(sys, t, &mut pd.c, p, work);
            }
            Some(left) => {
                // Orders 0 and 1 apart as above (the first test is of order 2).
                next(pd, 0);
                next(pd, 1);
                // The jet of order q is within the bounds (test(q)) if q < p and its
                // last two terms at `left`, a_{q−1} = m_{q−1} left^{q−1} and
                // a_q = m_q left^q (`prev_pow`, `pow`), are at most a full step's,
                // a_{q−1} ≤ bound_prev and a_q ≤ bound_last (docs/physics.md §13; until
                // 2026-12 one power of `left` too many: a test 1/left times too lenient,
                // in seconds). The order is the lowest q that passes. As
                // bound_last < bound_prev, a_q > bound_prev fails test(q) and test(q+1)
                // both: a norm computed once decides two orders, and the other norm of
                // either test is computed only when it decides (`prev_ok`: whether
                // a_{q−1} ≤ bound_prev, when known; a_q > bound_last fails test(q)
                // without it). The same comparisons of the same numbers as testing each
                // order in turn: the same order.
                let mut prev_pow = left;
                let mut pow = left * left;
                let mut prev_ok = None;
                // A component whose term alone shows a_q > bound_prev (its weighted
                // coefficient times left^q, at most a_q) fails test(q) and test(q+1)
                // without the norm: tried first at the orders a test starts at. Which one
                // only saves time: the last, the rate of a system written as positions
                // then rates (the exact solver's ẋ, over 93 % of such tests at H = 1 ms).
                let witness = N - 1;
                // test(q), updating `prev_ok`.
                macro_rules! test {
                    ($q:expr) => {{
                        let q = $q;
                        match prev_ok {
                            Some(false) => {
                                prev_ok = None;
                                false
                            }
                            Some(true) => {
                                let a = norm(&pd.c, q) * pow;
                                prev_ok = Some(a <= bound_prev);
                                a <= bound_last
                            }
                            None if pd.c[witness][q].abs() * inv_w[witness] * pow > bound_prev => {
                                prev_ok = Some(false);
                                false
                            }
                            None => {
                                let a = norm(&pd.c, q) * pow;
                                let ok = a <= bound_prev;
                                prev_ok = Some(ok);
                                ok && a <= bound_last && norm(&pd.c, q - 1) * prev_pow <= bound_prev
                            }
                        }
                    }};
                }
                // Orders q < p in turn: test(q), else the jet's next order.
                macro_rules! orders {
                    ($($q:literal)*) => {{
                        'orders: {
                            $(
                                if test!($q) {
                                    order = $q;
                                    break 'orders;
                                }
                                next_order(sys, t, &mut pd.c, $q, work);
                                prev_pow = pow;
                                pow *= left;
                            )*
                        }
                    }};
                }
                // (The last order's updates of the state are not read.)
                #[allow(unused_assignments)]
                match p {
                    // The default tolerance's orders spelled out, as in `full_orders`
                    // (each order's sums of a fixed length, without a loop: the same
                    // operations in the same order, the same bits).
                    11 => orders!(2 3 4 5 6 7 8 9 10),
                    _ => {
                        let mut q = 2;
                        while q < p {
                            // (The jet has its orders 0 ..= q here.)
                            if test!(q) {
                                order = q;
                                break;
                            }
                            next(pd, q);
                            q += 1;
                            prev_pow = pow;
                            pow *= left;
                        }
                    }
                }
            }
        }
        // One series evaluation per order.
        stats.rhs_evals += order as u64;
        let left = shorten.unwrap_or(f64::MAX);
        let mut h = if order < p {
            left
        } else if let Some(h_jz) = jorba_zou(pd)? {
            *last_h = h_jz;
            h_jz.min(left)
        } else {
            // One step to the end.
            left
        };
        let mut shortened = order < p || h < *last_h;
        // The state at the end, the next step's start: its component whose sign is read
        // is the sign check's value at h (evaluated again only where that moves h).
        pd.order = order;
        let mut end = pd.at(h);
        if let Some(i) = sys.sign_read() {
            if let Some(zero) = past_zero_from(&pd.c[i], order, h, end[i]) {
                h = zero;
                shortened = true;
                end = pd.at(h);
            }
        }
        if let Some(w) = sys.sign_read_of_sum() {
            // The sum's series, orders 0 ..= order (only the terms of nonzero weight:
            // a sum of a few components costs no more than those).
            let mut c = [0.0; LEN];
            let n = order.min(LEN - 1) + 1;
            for (wi, ci) in w.iter().zip(&pd.c) {
                if *wi != 0.0 {
                    for (s, cik) in c[..n].iter_mut().zip(&ci[..n]) {
                        *s += wi * cik;
                    }
                }
            }
            if let Some(zero) = past_zero_from(&c, order, h, horner(&c, order, h)) {
                h = zero;
                shortened = true;
                end = pd.at(h);
            }
        }
        if shortened {
            stats.rejected += 1;
        }
        *last_order = order as u64;
        stats.steps += 1;
        (pd.h, pd.end) = (h, end);
        Ok(())
    }
}

/// Where the series `c` (orders 0 ..= `order`) first crosses zero within (0, h], just
/// past it (the next step starts on the new side), by bisection; `None` if it keeps the
/// sign it starts with at h, where its value is `at_h` (its [`horner`] there).
#[inline(always)]
fn past_zero_from(c: &[f64; LEN], order: usize, h: f64, at_h: f64) -> Option<f64> {
    let sign = sign(&c[..=order.min(LEN - 1)]);
    let at = |h: f64| horner(c, order, h) * sign;
    // A NaN at h is no crossing.
    if at_h * sign < 0.0 {
        let (mut lo, mut hi) = (0.0, h);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if at(mid) < 0.0 {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Some(hi)
    } else {
        None
    }
}

/// [`next_order`] for k = 2 .. p, the orders of a full step's jet after the first two.
/// For the order of the default tolerance the calls are spelled out (each inlined, as
/// a closure's call would not be in every jet): each order's sums then have a fixed
/// length, laid out without a loop (the same operations in the same order: the same
/// bits).
#[inline(always)]
fn full_orders<const N: usize, Sys: TaylorSystem<N>>(
    sys: &Sys,
    t: f64,
    c: &mut [[f64; LEN]; N],
    p: usize,
    work: &mut Work,
) {
    macro_rules! orders {
        ($($k:literal)*) => {{ $( next_order(sys, t, c, $k, work); )* }};
    }
    match p {
        11 => orders!(2 3 4 5 6 7 8 9 10),
        _ => (2..p).for_each(|k| next_order(sys, t, c, k, work)),
    }
}

/// The coefficients of order k + 1 of the jet `c` (orders 0 ..= k known): the system's
/// coefficient of order k of f over k + 1. Inlined into both loops of a step (the jet is
/// most of a step's work).
#[inline(always)]
fn next_order<const N: usize, Sys: TaylorSystem<N>>(
    sys: &Sys,
    t: f64,
    c: &mut [[f64; LEN]; N],
    k: usize,
    work: &mut Work,
) {
    let f = sys.rhs_coefficient(t, c, k, work);
    for (ci, fi) in c.iter_mut().zip(f) {
        ci[k + 1] = fi * RECIP[k + 1];
    }
}

/// The logSolver line's part: steps, shortened steps, series evaluations, the last
/// order and full step.
impl<const N: usize> fmt::Display for Taylor<N> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = self.stats;
        write!(
            f,
            "Taylor: {} steps, {} shortened, {} rhs evaluations on series, order {}, last full h {} s",
            s.steps,
            s.rejected,
            s.rhs_evals,
            self.order,
            Short(self.h)
        )
    }
}

#[cfg(test)]
#[allow(clippy::disallowed_methods)]
mod tests {
    use super::*;

    /// y'' = −ω² y written as a system, and y' = −|y| (its sign read): closed forms.
    struct Oscillator(f64);
    impl TaylorSystem<2> for Oscillator {
        fn rhs<S: Scalar>(&self, _t: S, y: &[S; 2]) -> [S; 2] {
            [y[1], y[0] * (-self.0 * self.0)]
        }
    }
    struct Forced;
    impl TaylorSystem<1> for Forced {
        fn rhs<S: Scalar>(&self, t: S, y: &[S; 1]) -> [S; 1] {
            // y' = cos t − y/(1 + t²)·0 + t: y = sin t + t²/2 + y0.
            [t.cos() + t + y[0] * 0.0]
        }
    }
    struct Decay;
    impl TaylorSystem<1> for Decay {
        fn rhs<S: Scalar>(&self, _t: S, y: &[S; 1]) -> [S; 1] {
            // y' = −1 − 0·|y|: crosses zero at t = y0; the sign is read.
            [S::cst(-1.0) + y[0].abs() * 0.0]
        }
        fn sign_read(&self) -> Option<usize> {
            Some(0)
        }
    }

    fn scales<const N: usize>() -> Scales<N> {
        Scales {
            rtol: 0.0,
            nominal: [1.0; N],
            relative: [0.0; N],
        }
    }

    #[test]
    fn oscillator_matches_its_closed_form_to_the_tolerance_at_every_order() {
        let w = 3.0;
        for rtol in [1e-6, 1e-9, 1e-12, 1e-15] {
            // (rtol below f64::EPSILON is refused: see non_finite_solutions_fail_…)
            let mut ig = Taylor::default();
            let (mut t, mut y) = (0.0, [1.0, 0.0]);
            let mut max_err = 0.0f64;
            for i in 1..=200 {
                let t_end = i as f64 * 0.137;
                ig.integrate(&Oscillator(w), &mut t, &mut y, t_end, rtol, &scales(), None)
                    .unwrap();
                assert_eq!(t, t_end);
                max_err = max_err.max((y[0] - (w * t).cos()).abs());
            }
            // 27 s is 13 periods; the error grows at most linearly in the steps.
            assert!(max_err < 50.0 * rtol.max(1e-15), "rtol {rtol}: {max_err:e}");
            assert!(ig.stats.steps > 0 && ig.stats.rhs_evals >= ig.stats.steps);
        }
    }

    /// A restart's order (the lowest whose last two terms at the span are within a
    /// full step's bounds) does not depend on the unit of time: the same oscillator in
    /// seconds and in milliseconds over the same 1 ms span takes the same order and
    /// lands on the same relative error, well within the tolerance.
    #[test]
    fn a_restart_order_does_not_depend_on_the_unit_of_time() {
        let rtol = 1e-8;
        let mut runs = Vec::new();
        for (unit, span) in [(1.0, 1e-3), (1e-3, 1.0)] {
            // ω = 40 rad/s in the unit of time: 40·unit per unit; ω·span = 0.04.
            let w = 40.0 * unit;
            let sc = Scales {
                rtol,
                nominal: [1e-3, 1e-3 * w],
                relative: [0.0; 2],
            };
            let mut ig = Taylor::default();
            let (mut t, mut y) = (0.0, [1e-3, 0.0]);
            ig.integrate(&Oscillator(w), &mut t, &mut y, span, rtol, &sc, None)
                .unwrap();
            assert_eq!(t, span);
            let err = (y[0] - 1e-3 * (w * span).cos()).abs() / 1e-3;
            assert!(err <= rtol, "unit {unit}: relative error {err:e}");
            runs.push((ig.order, err));
        }
        assert_eq!(runs[0].0, runs[1].0, "orders in s and in ms: {runs:?}");
        assert!(
            runs[0].0 < order_for(rtol) as u64,
            "a short span needs a low order"
        );
    }

    /// A restart's order is the rule's (docs/physics.md §13), whatever order the
    /// tests are made in: the lowest q < p whose last two terms at the span,
    /// m_{q−1} left^{q−1} and m_q left^q, are within a full step's bounds, else p;
    /// written out here on the full step's jet (the same coefficients: each order
    /// depends on the lower ones only), over spans that take every order.
    #[test]
    fn a_restart_takes_the_lowest_order_within_the_bounds() {
        // The default tolerance (its orders spelled out) and two others (the loop).
        for rtol in [1e-8, 1e-6, 1e-12] {
            let sc = Scales {
                rtol,
                nominal: [1e-3, 0.04],
                relative: [1.0, 0.5],
            };
            let p = order_for(rtol);
            let [bound_prev, bound_last, _] = BOUNDS[p];
            let (sys, t, y) = (Oscillator(40.0), 0.3, [1e-3, 0.02]);
            let mut work = Work::default();
            let mut stats = Stats::default();
            let jet = |shorten: Option<f64>, work: &mut Work, stats: &mut Stats| {
                let mut pd = Pending::ZERO;
                let (mut h, mut order) = (0.0, 0);
                Taylor::step(
                    &mut h, &mut order, stats, &sys, t, &y, p, &sc, shorten, &mut pd, work,
                )
                .unwrap();
                pd
            };
            let full = jet(None, &mut work, &mut stats);
            assert_eq!(full.order, p);
            let inv_w = [0, 1].map(|i| 1.0 / (sc.nominal[i] + sc.relative[i] * y[i].abs()));
            let norm = |k: usize| (0..2).fold(0.0f64, |m, i| m.max(full.c[i][k].abs() * inv_w[i]));
            let mut seen = [false; LEN];
            let mut left = 1e-14;
            while left < 10.0 {
                let mut pow = [0.0; LEN];
                pow[1] = left;
                for k in 2..LEN {
                    pow[k] = pow[k - 1] * left;
                }
                let rule = (2..p)
                    .find(|&q| {
                        norm(q - 1) * pow[q - 1] <= bound_prev && norm(q) * pow[q] <= bound_last
                    })
                    .unwrap_or(p);
                let restart = jet(Some(left), &mut work, &mut stats);
                assert_eq!(restart.order, rule, "rtol {rtol:e}, span {left:e}");
                for (r, f) in restart.c.iter().zip(&full.c) {
                    assert_eq!(r[..=rule], f[..=rule], "rtol {rtol:e}, span {left:e}");
                }
                seen[rule] = true;
                left *= 1.02;
            }
            assert!(
                seen[2..=p].iter().all(|&s| s),
                "rtol {rtol:e}: orders taken {seen:?}"
            );
        }
    }

    #[test]
    fn the_order_follows_the_tolerance_and_long_steps_use_it() {
        assert_eq!(order_for(1e-8), 11);
        assert_eq!(order_for(1e-13), 16);
        assert_eq!(order_for(1e-300), MAX_ORDER);
        assert_eq!(order_for(0.5), 2);
        // The table is the formula p = ⌈−ln(rtol)/2 + 1⌉ (away from its integer
        // thresholds), and its entries are e^{−2k}.
        for i in 0..400 {
            let rtol = 10f64.powf(-0.05 * i as f64 - 0.31);
            let p = ((-rtol.ln() / 2.0 + 1.0).ceil() as usize).clamp(2, MAX_ORDER);
            assert_eq!(order_for(rtol), p, "rtol {rtol:e}");
        }
        for (k, e) in E_MINUS_2K.iter().enumerate() {
            assert!((e - (-2.0 * k as f64).exp()).abs() <= 2.0 * f64::EPSILON * e);
        }
        for p in 2..LEN {
            let prev = E_MINUS_2K[p - 1] * E_MINUS_07;
            let ln_safety = -2.0 - 0.7 / (std::hint::black_box(p) as f64 - 1.0);
            assert_eq!(
                BOUNDS[p],
                [prev, prev * E_MINUS_2K[1], ln_safety],
                "p = {p}"
            );
        }
        assert_eq!(order_for(f64::NAN), MAX_ORDER);
        assert_eq!(order_for(-1e-8), MAX_ORDER);
        assert_eq!(order_for(f64::INFINITY), 2);
        // The binade table against the scan: at the thresholds, beside them, at binade
        // edges and across every exponent.
        let mut rtols = vec![f64::MIN_POSITIVE, 5e-324, f64::MAX, 1.0, 2.0, 0.999];
        for e in &E_MINUS_2K {
            rtols.extend([*e, e.next_up(), e.next_down(), e * 0.75, e * 1.5]);
        }
        for b in 0..2047u64 {
            for m in [0, 1, 1 << 51, (1 << 52) - 1, 0x0009_e377_9b97_f4a7] {
                rtols.push(f64::from_bits((b << 52) | m));
            }
        }
        for r in rtols {
            assert_eq!(order_for(r), order_by_scan(r), "rtol {r:e}");
        }
        assert_eq!(order_for(0.0), MAX_ORDER);
        // One long interval: many full steps of the Jorba–Zou order.
        let mut ig = Taylor::default();
        let (mut t, mut y) = (0.0, [1.0, 0.0]);
        ig.integrate(
            &Oscillator(1.0),
            &mut t,
            &mut y,
            100.0,
            1e-10,
            &scales(),
            None,
        )
        .unwrap();
        assert!((y[0] - 100f64.cos()).abs() < 1e-8);
        // The last step, shortened to land on t = 100, may be of a lower order.
        assert!(ig.order as usize <= order_for(1e-10));
        assert!(ig.stats.steps < 300, "{} steps", ig.stats.steps);
        // Step ≈ e^-2 times the radius of the series of cos (infinite: it is the
        // factorial decay that sets it), a fraction of the period.
        assert!(ig.h > 0.2 && ig.h < 2.0, "h = {}", ig.h);
    }

    /// The short logarithm and exponential are within their stated bounds, and the
    /// step from them never above the exact formula's and at most 2e-7 below it.
    #[test]
    fn the_step_size_functions_keep_their_bounds() {
        // A deterministic spread of arguments (an LCG: no dependency).
        let mut state = 0x2545_f491_4f6c_dd1d_u64;
        let mut uniform = || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut worst_ln, mut worst_exp, mut worst_step) = (0.0f64, 0.0f64, 0.0f64);
        for _ in 0..200_000 {
            let x = libm::exp2(2000.0 * uniform() - 1000.0) * (1.0 + uniform());
            worst_ln = worst_ln.max((ln_approx(x) - libm::log(x)).abs());
            let y = 1400.0 * uniform() - 700.0;
            worst_exp = worst_exp.max((exp_approx(y) / libm::exp(y) - 1.0).abs());
            let (m1, m2) = (
                libm::exp2(300.0 * uniform() - 200.0),
                libm::exp2(300.0 * uniform() - 200.0),
            );
            let p = 2 + (uniform() * 23.0) as usize;
            let ln_safety = -2.0 - 0.7 / (p as f64 - 1.0);
            let exact = libm::exp(
                (-libm::log(m1) / (p - 1) as f64).min(-libm::log(m2) / p as f64) + ln_safety,
            );
            let fast = exp_approx(
                (-ln_approx(m1) * RECIP[p - 1]).min(-ln_approx(m2) * RECIP[p]) + ln_safety,
            ) * STEP_MARGIN;
            assert!(fast <= exact, "{m1:e} {m2:e} {p}: {fast:e} > {exact:e}");
            worst_step = worst_step.max(1.0 - fast / exact);
        }
        assert!(worst_ln < 3e-8, "ln {worst_ln:e}");
        assert!(worst_exp < 8e-9, "exp {worst_exp:e}");
        assert!(worst_step < 2e-7, "step {worst_step:e}");
        for x in [
            0.0,
            1e-310,
            f64::INFINITY,
            f64::NAN,
            1.0,
            2.0,
            f64::MIN_POSITIVE,
        ] {
            let (a, b) = (ln_approx(x), libm::log(x));
            assert!(
                a == b || (a - b).abs() < 3e-8 || (a.is_nan() && b.is_nan()),
                "{x:e}"
            );
        }
        for y in [
            -1e3,
            1e3,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.0,
            -699.9,
            699.9,
        ] {
            let (a, b) = (exp_approx(y), libm::exp(y));
            assert!(a == b || (a / b - 1.0).abs() < 8e-9, "{y:e}");
        }
        assert!(exp_approx(f64::NAN).is_nan());
        eprintln!("ln {worst_ln:e}, exp {worst_exp:e}, step {worst_step:e}");
    }

    /// A pair's lanes are the scalar operations, bit for bit.
    #[test]
    fn pair_lanes_are_scalar_arithmetic() {
        let (a, b, c) = ([0.1, -3.7e-5], [1.0 / 3.0, 2.9e11], [7.25, -1e-300]);
        let p = Pair::new(c[0], c[1]).mul_add(Pair::new(a[0], a[1]), Pair::new(b[0], b[1]));
        assert_eq!(p.get(), [c[0] + a[0] * b[0], c[1] + a[1] * b[1]]);
        assert_eq!(Pair::default().get(), [0.0, 0.0]);
        assert_eq!(Pair::new(1.0, 2.0), Pair::new(1.0, 2.0));
        assert_eq!(format!("{:?}", Pair::new(1.0, 2.0)), "[1.0, 2.0]");
    }

    #[test]
    fn time_enters_the_series() {
        let mut ig = Taylor::default();
        let (mut t, mut y) = (0.0, [0.25]);
        ig.integrate(&Forced, &mut t, &mut y, 7.0, 1e-12, &scales(), None)
            .unwrap();
        assert!(
            (y[0] - (7f64.sin() + 24.5 + 0.25)).abs() < 1e-10,
            "{}",
            y[0]
        );
    }

    #[test]
    fn a_step_stops_at_a_sign_change_it_reads() {
        let mut ig = Taylor::default();
        let (mut t, mut y) = (0.0, [0.3]);
        ig.integrate(&Decay, &mut t, &mut y, 1.0, 1e-10, &scales(), None)
            .unwrap();
        assert!((y[0] + 0.7).abs() < 1e-14, "{}", y[0]);
        assert!(ig.stats.steps >= 2);
    }

    /// The sign of a sum of components read: a step stops at its zero too (the sum
    /// y0 + y1 = 0.3 − t/2 crosses zero at t = 0.6, neither component alone; y2 = e^−t
    /// keeps the full steps finite).
    #[test]
    fn a_step_stops_at_a_sign_change_of_a_sum_it_reads() {
        struct DecaySum;
        impl TaylorSystem<3> for DecaySum {
            fn rhs<S: Scalar>(&self, _t: S, y: &[S; 3]) -> [S; 3] {
                [S::cst(-1.0) + (y[0] + y[1]).abs() * 0.0, S::cst(0.5), -y[2]]
            }
            fn sign_read_of_sum(&self) -> Option<[f64; 3]> {
                Some([1.0, 1.0, 0.0])
            }
        }
        let mut ig = Taylor::default();
        let (mut t, mut y) = (0.0, [1.3, -1.0, 1.0]);
        // A first call under the key lands on its end; the next ones take full steps,
        // whose starts the pending step shows.
        let mut starts = Vec::new();
        for i in 1..=100 {
            let t_end = 0.01 * i as f64;
            ig.integrate(
                &DecaySum,
                &mut t,
                &mut y,
                t_end,
                1e-10,
                &scales(),
                Some([1.0, 0.0]),
            )
            .unwrap();
            if let Some(pd) = &ig.pending {
                starts.push(pd.t0);
            }
        }
        assert!(
            (y[0] - 0.3).abs() < 1e-14 && (y[1] + 0.5).abs() < 1e-14,
            "{y:?}"
        );
        assert!(
            starts.iter().any(|&t0| t0 > 0.6 && t0 - 0.6 < 1e-12),
            "no step starts at the zero: {starts:?}"
        );
        assert!(ig.stats.rejected >= 1);
    }

    #[test]
    fn non_finite_solutions_fail_at_the_last_good_point() {
        struct Blowup;
        impl TaylorSystem<1> for Blowup {
            fn rhs<S: Scalar>(&self, _t: S, y: &[S; 1]) -> [S; 1] {
                [y[0] * y[0]]
            }
        }
        let mut ig = Taylor::default();
        let (mut t, mut y) = (0.0, [1.0]);
        let r = ig.integrate(&Blowup, &mut t, &mut y, 2.0, 1e-8, &scales(), None);
        // y = 1/(1 − t): the steps shrink towards the pole (moved by the tolerance's
        // errors) until they underflow.
        assert!(r.is_err(), "{r:?}");
        assert!((t - 1.0).abs() < 1e-9 && y[0].is_finite(), "t = {t}");
        let mut w = Vec::new();
        ig.to_words(&mut |x| w.push(x));
        let read = |w: &[u64]| {
            let mut it = w.iter().copied();
            Taylor::<1>::from_words(&mut || it.next().ok_or("truncated".to_string()), |m| m)
        };
        assert_eq!(read(&w).unwrap(), ig);
        let mut bad = w.clone();
        bad[0] = f64::NAN.to_bits();
        assert!(read(&bad).unwrap_err().contains("NaN"));
        // A tolerance below the unit roundoff cannot be met by any step.
        let (mut t, mut y) = (0.0, [1.0, 0.0]);
        let r = Taylor::default().integrate(
            &Oscillator(1.0),
            &mut t,
            &mut y,
            1.0,
            1e-300,
            &scales(),
            None,
        );
        assert!(
            matches!(r, Err(IntegrationError::StepSizeUnderflow { .. })),
            "{r:?}"
        );
        assert_eq!((t, y), (0.0, [1.0, 0.0]));
    }

    /// With a held key the steps are the method's full steps, the last one pending:
    /// its polynomial answers the next end times, whatever their spacing, within the
    /// tolerance of the closed form; the pending step survives the words.
    #[test]
    fn a_pending_step_answers_later_points() {
        let w = 3.0;
        let key = Some([1.0, 2.0]);
        let run = |dt: f64| {
            let mut ig = Taylor::default();
            let (mut t, mut y) = (0.0, [1.0, 0.0]);
            let mut out = Vec::new();
            let n = (20.0 / dt).round() as usize;
            for i in 1..=n {
                let t_end = i as f64 * dt;
                ig.integrate(&Oscillator(w), &mut t, &mut y, t_end, 1e-12, &scales(), key)
                    .unwrap();
                assert_eq!(t, t_end);
                out.push((t, y[0]));
            }
            (ig, out)
        };
        let (fine, a) = run(0.01);
        let (coarse, b) = run(0.1);
        assert!(fine.pending.is_some());
        // Nearly the same number of jets: the end times do not set the steps.
        let (sf, sc) = (fine.stats.steps as f64, coarse.stats.steps as f64);
        assert!((sf - sc).abs() <= 0.02 * sc + 2.0, "{sf} vs {sc} steps");
        for (t, x) in a.iter().chain(b.iter()) {
            assert!((x - (w * t).cos()).abs() < 1e-10, "t = {t}: {x}");
        }
        let mut words = Vec::new();
        fine.to_words(&mut |x| words.push(x));
        let mut it = words.iter().copied();
        let back = Taylor::<2>::from_words(&mut || it.next().ok_or(()), |_| ()).unwrap();
        assert_eq!(back, fine);
        assert_eq!(it.next(), None);
        // A new key drops the pending step and restarts from the state.
        let mut ig = fine;
        let (mut t, mut y) = (20.0, [(w * 20.0).cos(), -w * (w * 20.0).sin()]);
        ig.integrate(
            &Oscillator(w),
            &mut t,
            &mut y,
            20.5,
            1e-12,
            &scales(),
            Some([0.0, 0.0]),
        )
        .unwrap();
        assert!(ig.pending.is_none());
        assert!((y[0] - (w * 20.5).cos()).abs() < 1e-11);
    }
}
