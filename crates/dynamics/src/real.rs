//! The scalar type of the step kernels: `f64` for one run, [`Lanes`] for
//! several runs at once.
//!
//! The closed-loop physics that runs at every RK4 stage (eq 5 in
//! [`crate::plant::PlantCoefficients`], the PID-SMC law of eqs 25-28, the
//! filter of eq 13) is written once, generic over [`Real`]. [`Lanes`] holds
//! one value per sample of a batch in a structure-of-arrays layout, and
//! every one of its operations is the same IEEE operation applied lane by
//! lane (no fused multiply-add, no reassociation), so a batch stepped in
//! lanes gives results **bit-identical** to the same samples run one at a
//! time; the compiler vectorises the lane loops across samples. `sin_cos`
//! too is written once over [`Real`] ([`crate::trig`]), so it is the same
//! in a lane and alone, and independent of the platform's libm.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// `sgn(x)` with `sgn(0) = 0`, as in eq 28 and the Coulomb term of eq 52
/// (NaN gives 0 too).
#[inline]
pub fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// [`sgn`] as bit operations: `+-1` with `x`'s sign bit, masked to `+0`
/// where `x` is zero or NaN (`x < 0 || x > 0` is one ordered compare).
/// The same value as [`sgn`] for every `x`. In the lane kernel it is one
/// compare and three logic operations (the logic on any of Zen 3's four
/// FP pipes), where `sgn`'s two compares and a blend all take FP0 and
/// FP1, the multiply pipes that llvm-mca finds busiest in the kernel
/// (docs/performance.md "Session 21").
#[inline(always)]
#[allow(clippy::double_comparisons)] // `x != 0.0`, its suggestion, is true for NaN
pub fn sgn_bits(x: f64) -> f64 {
    let one = 1.0f64.to_bits() | (x.to_bits() & SIGN);
    let nonzero = u64::from(x < 0.0 || x > 0.0).wrapping_neg();
    f64::from_bits(one & nonzero)
}

/// `sat(x) = clamp(x, -1, 1)`, the boundary-layer switching of Table 1.
#[inline]
pub fn sat(x: f64) -> f64 {
    x.clamp(-1.0, 1.0)
}

/// `f64::clamp(x, -m, m)` for `m >= 0` (NaN stays NaN), as selects: the
/// amplifiers' voltage limit in the lane kernels, where `clamp`'s own
/// check of its bounds kept each lane scalar.
#[inline(always)]
pub fn clamp_sym(x: f64, m: f64) -> f64 {
    if x < -m {
        -m
    } else if x > m {
        m
    } else {
        x
    }
}

/// Arithmetic the step kernels need.
pub trait Real:
    Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self>
{
    /// The same value in every lane.
    fn splat(x: f64) -> Self;
    /// [`sgn`] in every lane.
    fn sgn(self) -> Self;
    /// [`sat`] in every lane.
    fn sat(self) -> Self;
    /// `|x|`.
    fn abs(self) -> Self;
    /// `(sin x, cos x)` by [`crate::trig::sin_cos`] (about 1 ulp, the same
    /// bits for `f64` and in every lane, not the platform's libm within
    /// [`crate::trig::REDUCTION_LIMIT`]).
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        crate::trig::sin_cos(self)
    }
    /// `self` with its sign flipped where `by` has its sign bit set (the
    /// odd symmetry of `sin`).
    fn flip_sign_by(self, by: Self) -> Self;
    /// The quadrant step of [`crate::trig::sin_cos`]: `self` is the
    /// shifted `n = round(|x| 2/pi)`, `(s, c)` the kernels on the reduced
    /// argument; returns `(sin |x|, cos |x|)`.
    fn quadrant(self, s: Self, c: Self) -> (Self, Self);
    /// `(s, c)` where `|self| <= limit`, the platform's `sin_cos(self)`
    /// elsewhere (and for NaN), lane by lane.
    fn std_sin_cos_beyond(self, limit: f64, s: Self, c: Self) -> (Self, Self);
    /// `self * a + b` rounded once (IEEE 754 fusedMultiplyAdd, lane by
    /// lane): the same bits on every instruction set (one instruction with
    /// FMA, libm's correctly rounded `fma` without).
    fn mul_add(self, a: Self, b: Self) -> Self;
}

/// One lane of [`Real::std_sin_cos_beyond`].
#[inline(always)]
fn std_beyond(x: f64, limit: f64, s: f64, c: f64) -> (f64, f64) {
    if x.abs() <= limit {
        (s, c)
    } else {
        cold_sin_cos(x)
    }
}

#[cold]
#[inline(never)]
fn cold_sin_cos(x: f64) -> (f64, f64) {
    f64::sin_cos(x)
}

impl Real for f64 {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn sgn(self) -> Self {
        sgn(self)
    }
    #[inline(always)]
    fn sat(self) -> Self {
        sat(self)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        f64::abs(self)
    }
    #[inline(always)]
    fn flip_sign_by(self, by: Self) -> Self {
        f64::from_bits(self.to_bits() ^ (by.to_bits() & SIGN))
    }
    #[inline(always)]
    fn quadrant(self, s: Self, c: Self) -> (Self, Self) {
        crate::trig::quadrant_lane(self, s, c)
    }
    #[inline(always)]
    fn std_sin_cos_beyond(self, limit: f64, s: Self, c: Self) -> (Self, Self) {
        std_beyond(self, limit, s, c)
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        f64::mul_add(self, a, b)
    }
}

const SIGN: u64 = 1 << 63;

/// Samples per [`Lanes`] value: 4 fill two SSE2 registers (the baseline of
/// x86-64 wheels) or one AVX2 register.
pub const LANES: usize = 4;

/// One `f64` per sample of a lane group.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lanes(pub [f64; LANES]);

impl Lanes {
    /// From one value per lane.
    // Plain loops, not `std::array::from_fn`/`map`: those call their
    // closure through a wrapper that LLVM does not always inline once the
    // kernels grow, which turns every lane operation into calls.
    #[inline(always)]
    pub fn from_fn(mut f: impl FnMut(usize) -> f64) -> Self {
        let mut out = [0.0; LANES];
        for (i, o) in out.iter_mut().enumerate() {
            *o = f(i);
        }
        Self(out)
    }
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut out = self.0;
        for o in out.iter_mut() {
            *o = f(*o);
        }
        Self(out)
    }
    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut out = self.0;
        for (a, b) in out.iter_mut().zip(o.0) {
            *a = f(*a, b);
        }
        Self(out)
    }
}

macro_rules! lane_op {
    ($trait:ident, $fn:ident, $op:tt) => {
        impl $trait for Lanes {
            type Output = Lanes;
            #[inline(always)]
            fn $fn(self, o: Lanes) -> Lanes {
                self.zip(o, |a, b| a $op b)
            }
        }
    };
}
lane_op!(Add, add, +);
lane_op!(Sub, sub, -);
lane_op!(Mul, mul, *);
lane_op!(Div, div, /);

impl Neg for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn neg(self) -> Lanes {
        self.map(|a| -a)
    }
}

impl Real for Lanes {
    #[inline(always)]
    fn splat(x: f64) -> Self {
        Self([x; LANES])
    }
    /// One lane loop around the whole branch-free kernel, so that it is
    /// vectorised across the lanes: operation by operation (the default),
    /// LLVM's SLP vectoriser paired the sine's and the cosine's
    /// polynomials of one lane instead and left most of it scalar. The
    /// operations, and so the bits, are the same.
    // The lane loop of `Lane::sin_cos_with` with the constants as
    // immediates: delegating to it with splatted constants cost the Panda
    // batch 90 more instructions per sample-step (8,276 -> 8,366; not
    // analysed further).
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let mut s = [0.0; LANES];
        let mut c = [0.0; LANES];
        for i in 0..LANES {
            (s[i], c[i]) = crate::trig::sin_cos_in_range(self.0[i]);
        }
        self.std_sin_cos_beyond(crate::trig::REDUCTION_LIMIT, Self(s), Self(c))
    }
    #[inline(always)]
    fn sgn(self) -> Self {
        self.map(sgn_bits)
    }
    #[inline(always)]
    fn sat(self) -> Self {
        self.map(sat)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        self.map(f64::abs)
    }
    #[inline(always)]
    fn flip_sign_by(self, by: Self) -> Self {
        self.zip(by, Real::flip_sign_by)
    }
    #[inline(always)]
    fn quadrant(self, s: Self, c: Self) -> (Self, Self) {
        let mut so = [0.0; LANES];
        let mut co = [0.0; LANES];
        for i in 0..LANES {
            (so[i], co[i]) = crate::trig::quadrant_lane(self.0[i], s.0[i], c.0[i]);
        }
        (Self(so), Self(co))
    }
    #[inline(always)]
    fn std_sin_cos_beyond(self, limit: f64, s: Self, c: Self) -> (Self, Self) {
        // The common case (every lane in range) is one vector compare.
        if Lane::all_abs_le(&self, limit) {
            return (s, c);
        }
        let mut so = s.0;
        let mut co = c.0;
        for i in 0..LANES {
            (so[i], co[i]) = std_beyond(self.0[i], limit, s.0[i], c.0[i]);
        }
        (Self(so), Self(co))
    }
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        Self::from_fn(|i| f64::mul_add(self.0[i], a.0[i], b.0[i]))
    }
}

/// `out[i] = a[i] + c b[i]` element by element (an RK4 sum), in `simd`'s
/// vectors ([`lanes_map`]).
#[inline(always)]
pub(crate) fn add_scaled<S: pulp::Simd>(simd: S, out: &mut [Lanes], a: &[Lanes], c: f64, b: &[Lanes]) {
    let cv = simd.splat_f64s(c);
    for ((o, a), b) in out.iter_mut().zip(a).zip(b) {
        [*o] = lanes_map(simd, [a, b], |[a, b]| [plus_scaled(simd, a, cv, b)]);
    }
}

/// `acc[i] = acc[i] + c b[i]` element by element, as [`add_scaled`].
#[inline(always)]
pub(crate) fn add_scaled_to<S: pulp::Simd>(simd: S, acc: &mut [Lanes], c: f64, b: &[Lanes]) {
    let cv = simd.splat_f64s(c);
    for (o, b) in acc.iter_mut().zip(b) {
        [*o] = lanes_map(simd, [&*o, b], |[a, b]| [plus_scaled(simd, a, cv, b)]);
    }
}

/// `a + c b` on `simd`'s vectors: the operations of `a + c * b` on
/// [`Lanes`] (a product, then a sum; no fused multiply-add), so the
/// same bits.
#[inline(always)]
fn plus_scaled<S: pulp::Simd>(simd: S, a: S::f64s, c: S::f64s, b: S::f64s) -> S::f64s {
    simd.add_f64s(a, simd.mul_f64s(c, b))
}

/// `f` of the lanes of `ins`, on `simd`'s vectors (one AVX2 register on
/// x86-64-v3, four scalars on the baseline, a partial vector if wider), for
/// any number of inputs and outputs: one call per vector of lanes, so a
/// loop over the joints with this body keeps vector types and LLVM's loop
/// vectoriser leaves it alone (it had vectorised such loops across the
/// joints, with a 4x4 transpose in and out of every four joints and a
/// scalar remainder). Bits as the same operations on [`Lanes`].
#[inline(always)]
pub(crate) fn lanes_map<S: pulp::Simd, const N: usize, const M: usize>(
    simd: S,
    ins: [&Lanes; N],
    f: impl Fn([S::f64s; N]) -> [S::f64s; M],
) -> [Lanes; M] {
    let mut out = [Lanes([0.0; LANES]); M];
    let chunks = S::as_simd_f64s(&ins[0].0).0.len();
    for c in 0..chunks {
        let mut v = [simd.splat_f64s(0.0); N];
        for (v, x) in v.iter_mut().zip(ins) {
            *v = S::as_simd_f64s(&x.0).0[c];
        }
        let r = f(v);
        for (o, r) in out.iter_mut().zip(r) {
            S::as_mut_simd_f64s(&mut o.0).0[c] = r;
        }
    }
    if !S::as_simd_f64s(&ins[0].0).1.is_empty() {
        let mut v = [simd.splat_f64s(0.0); N];
        for (v, x) in v.iter_mut().zip(ins) {
            *v = simd.partial_load_f64s(S::as_simd_f64s(&x.0).1);
        }
        let r = f(v);
        for (o, r) in out.iter_mut().zip(r) {
            simd.partial_store_f64s(S::as_mut_simd_f64s(&mut o.0).1, r);
        }
    }
    out
}

/// [`sgn`] on `simd`'s vectors (two selects: `0` for `0`, `-0` and NaN).
#[inline(always)]
pub(crate) fn sgn_v<S: pulp::Simd>(simd: S, x: S::f64s) -> S::f64s {
    let z = simd.splat_f64s(0.0);
    let neg = simd.select_f64s(simd.less_than_f64s(x, z), simd.splat_f64s(-1.0), z);
    simd.select_f64s(simd.greater_than_f64s(x, z), simd.splat_f64s(1.0), neg)
}

/// [`clamp_sym`] on `simd`'s vectors (NaN stays NaN).
#[inline(always)]
pub(crate) fn clamp_sym_v<S: pulp::Simd>(simd: S, x: S::f64s, m: S::f64s) -> S::f64s {
    let lo = simd.neg_f64s(m);
    let upper = simd.select_f64s(simd.greater_than_f64s(x, m), m, x);
    simd.select_f64s(simd.less_than_f64s(x, lo), lo, upper)
}

/// A [`Real`] made of `WIDTH` independent samples (lanes).
pub trait Lane: Real {
    /// Samples per value (1 for `f64`), at most [`LANES`].
    const WIDTH: usize;
    /// Lane `i`.
    fn lane(&self, i: usize) -> f64;
    /// Set lane `i`.
    fn set_lane(&mut self, i: usize, v: f64);
    /// From one value per lane.
    fn from_lanes(f: impl FnMut(usize) -> f64) -> Self;
    /// What [`Lane::sin_cos_with`] reads its constants from: a lane
    /// group holds one and lends it to every stage
    /// ([`crate::trig::TrigConsts`]).
    type Trig: Copy + std::fmt::Debug;
    /// The constants of [`crate::trig::sin_cos`].
    fn trig() -> Self::Trig;
    /// [`Real::sin_cos`] with its constants read from `t` (the same
    /// bits).
    fn sin_cos_with(self, t: &Self::Trig) -> (Self, Self);
    /// Whether `|x| <= limit` in every lane (false where a lane is NaN).
    fn all_abs_le(&self, limit: f64) -> bool;
    /// [`crate::trig::angle_sum`] of `(d, s0, c0)` with its constants
    /// read from `t` (the same bits).
    fn angle_sum_with(d: Self, s0: Self, c0: Self, t: &Self::Trig) -> (Self, Self);
}

impl Lane for f64 {
    const WIDTH: usize = 1;
    #[inline(always)]
    fn lane(&self, _i: usize) -> f64 {
        *self
    }
    #[inline(always)]
    fn set_lane(&mut self, _i: usize, v: f64) {
        *self = v;
    }
    #[inline(always)]
    fn from_lanes(mut f: impl FnMut(usize) -> f64) -> Self {
        f(0)
    }
    /// Nothing: a scalar's constants are operands already.
    type Trig = ();
    #[inline(always)]
    fn trig() {}
    #[inline(always)]
    fn sin_cos_with(self, _t: &()) -> (Self, Self) {
        Real::sin_cos(self)
    }
    #[inline(always)]
    fn all_abs_le(&self, limit: f64) -> bool {
        self.abs() <= limit
    }
    #[inline(always)]
    fn angle_sum_with(d: Self, s0: Self, c0: Self, _t: &()) -> (Self, Self) {
        crate::trig::angle_sum(d, s0, c0)
    }
}

impl Lane for Lanes {
    const WIDTH: usize = LANES;
    #[inline(always)]
    fn lane(&self, i: usize) -> f64 {
        self.0[i]
    }
    #[inline(always)]
    fn set_lane(&mut self, i: usize, v: f64) {
        self.0[i] = v;
    }
    #[inline(always)]
    fn from_lanes(f: impl FnMut(usize) -> f64) -> Self {
        Self::from_fn(f)
    }
    type Trig = crate::trig::TrigConsts<Lanes>;
    #[inline(always)]
    fn trig() -> Self::Trig {
        crate::trig::TrigConsts::splat()
    }
    /// The lane loop of [`Real::sin_cos`] with lane `i`'s constants from
    /// `t`.
    #[inline(always)]
    fn sin_cos_with(self, t: &Self::Trig) -> (Self, Self) {
        let mut s = [0.0; LANES];
        let mut c = [0.0; LANES];
        for i in 0..LANES {
            (s[i], c[i]) = crate::trig::sin_cos_in_range_with(self.0[i], &t.lane(i));
        }
        self.std_sin_cos_beyond(crate::trig::REDUCTION_LIMIT, Self(s), Self(c))
    }
    /// One vector compare: a non-short-circuit `&` (`all` branched once
    /// per lane); [`Real::std_sin_cos_beyond`]'s test too.
    #[inline(always)]
    fn all_abs_le(&self, limit: f64) -> bool {
        self.0.iter().fold(true, |ok, x| ok & (x.abs() <= limit))
    }
    /// Operation by operation on the lanes, the constants memory operands.
    #[inline(always)]
    fn angle_sum_with(d: Self, s0: Self, c0: Self, t: &Self::Trig) -> (Self, Self) {
        crate::trig::angle_sum_with(d, s0, c0, t)
    }
}

/// `[f(0), ..., f(N - 1)]` for the step kernels: as `std::array::from_fn`,
/// but a plain loop that always inlines (see [`Lanes`]' operations).
#[inline(always)]
pub fn build<T: Real, const N: usize>(mut f: impl FnMut(usize) -> T) -> [T; N] {
    let mut out = [T::splat(0.0); N];
    for (i, o) in out.iter_mut().enumerate() {
        *o = f(i);
    }
    out
}

/// `[a0 op b0, a1 op b1, a2 op b2]`.
#[inline(always)]
pub fn zip3<T: Real>(a: [T; 3], b: [T; 3], f: impl Fn(T, T) -> T) -> [T; 3] {
    [f(a[0], b[0]), f(a[1], b[1]), f(a[2], b[2])]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The switching functions' edge cases: signed zeros, NaN, infinities,
    /// the clamps' bounds (`m = 2`) and a value near zero.
    const EDGES: [f64; 12] = [
        0.0,
        -0.0,
        1.5,
        -1.5,
        3.0,
        -7.0,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        2.0,
        -2.0,
        1e-300,
    ];

    /// The switching functions of eq 28 and Table 1, at their edges.
    /// `clamp_sym` is `f64::clamp(x, -m, m)` bit for bit, NaN, infinities
    /// and signed zeros included (its vector form: the test below).
    #[test]
    fn clamp_sym_is_clamp() {
        for m in [0.0, 2.0, f64::INFINITY] {
            for x in EDGES {
                let want = x.clamp(-m, m).to_bits();
                assert_eq!(clamp_sym(x, m).to_bits(), want, "x {x} m {m}");
            }
        }
    }

    /// `sgn_bits` (the lane kernel's `sgn`) is `sgn` bit for bit: the sign
    /// of zero (`+0` for `-0`, `+0` and NaN of either sign), the smallest
    /// subnormals, infinities; and the lanes' form lane by lane.
    #[test]
    fn sgn_bits_is_sgn() {
        let nan_neg = f64::from_bits(f64::NAN.to_bits() | SIGN);
        let tiny = f64::from_bits(1);
        let extra = [nan_neg, tiny, -tiny, f64::MIN_POSITIVE, -f64::MAX, f64::MAX];
        for x in EDGES.into_iter().chain(extra) {
            assert_eq!(
                sgn_bits(x).to_bits(),
                sgn(x).to_bits(),
                "x {x:e} ({:#x})",
                x.to_bits()
            );
        }
        for w in EDGES.chunks(LANES) {
            let x = Lanes::from_fn(|l| w[l % w.len()]);
            for l in 0..LANES {
                assert_eq!(x.sgn().0[l].to_bits(), sgn(x.0[l]).to_bits(), "lane {l}");
            }
        }
    }

    #[test]
    fn sgn_and_sat() {
        let x = [-3.0, -1e-300, -0.0, 0.0, 1e-300, 0.5, 2.0, f64::NAN];
        assert_eq!(x.map(sgn), [-1.0, -1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0]);
        assert_eq!(
            x[..7].iter().map(|&v| sat(v)).collect::<Vec<_>>(),
            [-1.0, -1e-300, -0.0, 0.0, 1e-300, 0.5, 1.0]
        );
    }

    #[test]
    fn lanes_are_the_scalar_operations_lane_by_lane() {
        // (NaN results are left out: their payload bits are not specified.)
        let a = Lanes([0.3, -1.7, 0.0, 1e-300]);
        let b = Lanes([2.9, 0.1, -2.5, 3.0]);
        for i in 0..LANES {
            let (x, y) = (a.0[i], b.0[i]);
            assert_eq!((a + b).0[i].to_bits(), (x + y).to_bits());
            assert_eq!((a - b).0[i].to_bits(), (x - y).to_bits());
            assert_eq!((a * b).0[i].to_bits(), (x * y).to_bits());
            assert_eq!((a / b).0[i].to_bits(), (x / y).to_bits());
            assert_eq!((-a).0[i].to_bits(), (-x).to_bits());
            assert_eq!(a.sgn().0[i], Real::sgn(x));
            assert_eq!(a.sat().0[i].to_bits(), Real::sat(x).to_bits());
            let (s, c) = Real::sin_cos(a);
            let (s0, c0) = Real::sin_cos(x);
            assert_eq!((s.0[i].to_bits(), c.0[i].to_bits()), (s0.to_bits(), c0.to_bits()));
            // The lane kernel's form, its constants read from memory.
            let (s, c) = a.sin_cos_with(&Lanes::trig());
            assert_eq!((s.0[i].to_bits(), c.0[i].to_bits()), (s0.to_bits(), c0.to_bits()));
            assert_eq!(a.flip_sign_by(b).0[i].to_bits(), x.flip_sign_by(y).to_bits());
            assert_eq!(a.mul_add(b, a).0[i].to_bits(), Real::mul_add(x, y, x).to_bits());
        }
    }

    /// `mul_add` rounds once: `(1 + e)(1 - e) - 1 = -e^2` exactly with
    /// `e = 2^-30`, where the product rounded first gives 0.
    #[test]
    fn vector_selects_are_the_scalar_functions() {
        // `sgn_v` and `clamp_sym_v` through `lanes_map` on every level
        // this CPU runs, bit for bit against `sgn` and `clamp_sym` (NaN,
        // signed zeros and infinities among the values).
        struct Check;
        impl pulp::WithSimd for Check {
            type Output = ();
            #[inline(always)]
            fn with_simd<S: pulp::Simd>(self, simd: S) {
                let xs = EDGES;
                for m in [0.0, 2.0, f64::INFINITY] {
                    for w in xs.chunks(LANES) {
                        let x = Lanes::from_fn(|l| w[l % w.len()]);
                        let [s, c] = lanes_map(simd, [&x, &Lanes::splat(m)], |[x, m]| {
                            [sgn_v(simd, x), clamp_sym_v(simd, x, m)]
                        });
                        for l in 0..LANES {
                            assert_eq!(s.0[l].to_bits(), sgn(x.0[l]).to_bits(), "sgn {}", x.0[l]);
                            assert_eq!(
                                c.0[l].to_bits(),
                                clamp_sym(x.0[l], m).to_bits(),
                                "x {} m {m}",
                                x.0[l]
                            );
                        }
                    }
                }
            }
        }
        for level in [crate::simd::Level::Baseline, crate::simd::Level::V3] {
            if let Some(arch) = crate::simd::Arch::of(level) {
                arch.dispatch(Check);
            }
        }
    }

    #[test]
    fn mul_add_is_fused() {
        let e = 2f64.powi(-30);
        let (x, y) = (1.0 + e, 1.0 - e);
        assert_eq!(x * y - 1.0, 0.0);
        assert_eq!(Real::mul_add(x, y, -1.0), -e * e);
        let l = Lanes::splat(x).mul_add(Lanes::splat(y), Lanes::splat(-1.0));
        assert_eq!(l, Lanes::splat(-e * e));
    }
}
