//! `sin_cos` written once, generic over the scalar of the step kernels
//! ([`Real`]), so a lone run (`f64`) and a batch ([`crate::real::Lanes`])
//! evaluate the same IEEE operations in the same order and give the same
//! bits, and neither depends on the platform's libm.
//!
//! # Algorithm
//!
//! 1. `a = |x|`; `n = round(a 2/pi)` (ties to even) by the shifter
//!    `1.5 * 2^52`, whose sum with `a 2/pi` keeps `n` in its low mantissa
//!    bits (no float-to-int conversion, no branch).
//! 2. Cody-Waite reduction `r = a - n pi/2` as a double-double `(y0, y1)`:
//!    `pi/2 = P1 + P2 + P3 + P3T` with `P1`, `P2`, `P3` of 33 significant
//!    bits, so `n Pk` is exact for `n < 2^20`, and every subtraction taken
//!    with its exact error (`fast_two_sum`); the split is fdlibm's
//!    (`e_rem_pio2.c`, `pio2_1`, `pio2_2`, `pio2_3`, `pio2_3t`), whose
//!    three rounds this does unconditionally (fdlibm branches on the
//!    cancellation instead). The represented `P1 + P2 + P3 + P3T` is
//!    `pi/2` to 7.4e-49, so for `n < 2^20` the reduced argument carries an
//!    absolute error below ~1e-42 plus the rounding of the tail, far below
//!    an ulp of `r` for every double: the closest a double `|x| <= 1e6`
//!    comes to a multiple of `pi/2` is ~1e-19 (tested at the doubles
//!    nearest `k pi/2`).
//! 3. The minimax kernels of fdlibm on `[-pi/4, pi/4]` with the tail
//!    (`k_sin.c`: `|sin(x)/x - s(x)| < 2^-58`, coefficients `S1..S6`;
//!    `k_cos.c`: `|cos(x) - c(x)| < 2^-58.3`, `C1..C6`; the evaluation
//!    order is FreeBSD's branch-free one, `msun/src/k_sin.c`, `k_cos.c`),
//!    its products and sums fused (`Real::mul_add`) where one feeds the
//!    other, which keeps the measured error below (at most 1 ulp from
//!    glibc, as unfused) with shorter chains.
//! 4. The quadrant `n mod 4` swaps and negates by bit operations; `sin` of
//!    a negative `x` is `-sin(|x|)` (sign bit flipped), so `sin` is odd
//!    and `cos` even exactly, and `sin(+-0) = +-0`, `cos(0) = 1`.
//!
//! # Range and accuracy
//!
//! Valid for `|x| <= `[`REDUCTION_LIMIT`] (`n < 2^20`); beyond it, and for
//! NaN and infinities, the lane falls back to the platform's
//! `f64::sin_cos` (per lane, so lone and batched runs still agree, but
//! there the bits are the platform's). The loop sees `q2` of the SCARA
//! (a run whose `|q|` exceeds `1e4` is diverged) and the reference and
//! disturbance arguments `w t + phi` (`|x| <= 1e4` for any reasonable
//! horizon). Measured against glibc's `sin`/`cos` (correctly rounded in
//! practice) over dense sweeps and random points of `|x| <= 1e4`, up to
//! the limit, and at the doubles nearest `k pi/2`: at most 1 ulp from
//! glibc on every point (about 13 million; the tests assert 2, the most
//! two faithfully rounded results can differ by, so they hold on other
//! platforms' libm too).

use crate::real::{Lane, Real};

/// `|x|` up to which the reduction is exact (`round(|x| 2/pi) < 2^20`);
/// beyond it `sin_cos` is the platform's.
pub const REDUCTION_LIMIT: f64 = 1.6e6;

// fdlibm, e_rem_pio2.c (Sun Microsystems, 1993): 2/pi and pi/2 in 33-bit
// pieces, bit for bit (the decimals in the comments are fdlibm's).
const INV_PIO2: f64 = f64::from_bits(0x3FE4_5F30_6DC9_C883); // 6.36619772367581382433e-01
const PIO2_1: f64 = f64::from_bits(0x3FF9_21FB_5440_0000); // 1.57079632673412561417e+00
const PIO2_2: f64 = f64::from_bits(0x3DD0_B461_1A60_0000); // 6.07710050630396597660e-11
const PIO2_3: f64 = f64::from_bits(0x3BA3_198A_2E00_0000); // 2.02226624871116645580e-21
const PIO2_3T: f64 = f64::from_bits(0x397B_839A_2520_49C1); // 8.47842766036889956997e-32
/// `1.5 * 2^52`: `v + SHIFTER - SHIFTER` is `v` rounded to an integer
/// (ties to even) for `|v| < 2^51`, and the sum's low bits hold it.
const SHIFTER: f64 = 6755399441055744.0;

// fdlibm, k_sin.c: the minimax polynomial of sin on [-pi/4, pi/4], bit
// for bit (decimals as printed there).
const S1: f64 = f64::from_bits(0xBFC5_5555_5555_5549); // -1.66666666666666324348e-01
const S2: f64 = f64::from_bits(0x3F81_1111_1110_F8A6); // 8.33333333332248946124e-03
const S3: f64 = f64::from_bits(0xBF2A_01A0_19C1_61D5); // -1.98412698298579493134e-04
const S4: f64 = f64::from_bits(0x3EC7_1DE3_57B1_FE7D); // 2.75573137070700676789e-06
const S5: f64 = f64::from_bits(0xBE5A_E5E6_8A2B_9CEB); // -2.50507602534068634195e-08
const S6: f64 = f64::from_bits(0x3DE5_D93A_5ACF_D57C); // 1.58969099521155010221e-10

// fdlibm, k_cos.c: the minimax polynomial of cos on [-pi/4, pi/4], bit
// for bit.
const C1: f64 = f64::from_bits(0x3FA5_5555_5555_554C); // 4.16666666666666019037e-02
const C2: f64 = f64::from_bits(0xBF56_C16C_16C1_5177); // -1.38888888888741095749e-03
const C3: f64 = f64::from_bits(0x3EFA_01A0_19CB_1590); // 2.48015872894767294178e-05
const C4: f64 = f64::from_bits(0xBE92_7E4F_809C_52AD); // -2.75573143513906633035e-07
const C5: f64 = f64::from_bits(0x3E21_EE9E_BDB4_B1C4); // 2.08757232129817482790e-09
const C6: f64 = f64::from_bits(0xBDA8_FAE9_BE88_38D4); // -1.13596475577881948265e-11

/// `(s, e)` with `s = fl(a + b)` and `s + e = a + b` exactly when
/// `|a| >= |b|` or when `a + b` is representable (Dekker's Fast2Sum: then
/// `s - a` is exact). Each use below is one of the two cases: see
/// [`sin_cos`].
#[inline(always)]
fn fast_two_sum<T: Real>(a: T, b: T) -> (T, T) {
    let s = a + b;
    (s, b - (s - a))
}

/// `(sin x, cos x)`, about 1 ulp over `|x| <= ` [`REDUCTION_LIMIT`] (see
/// the module documentation), lane by lane for [`crate::real::Lanes`].
#[inline(always)]
pub fn sin_cos<T: Real>(x: T) -> (T, T) {
    let (sin, cos) = sin_cos_in_range(x);
    x.std_sin_cos_beyond(REDUCTION_LIMIT, sin, cos)
}

/// `|d|` up to which [`StageSines`] takes the angle sum, rad (`2^-7`):
/// there the series below are exact to under an ulp (the first terms
/// left out, `d^7 / 5040` and `d^8 / 40320`, are at most `2^-61` and
/// `2^-71` in absolute value: a third of an ulp of `sin d` at the limit,
/// far less below it). An RK4 stage moves `q2` by `c h qd2` from the
/// step's start: 1e-3 rad at `h = 1e-4` and 10 rad/s.
pub const NEAR_LIMIT: f64 = 1.0 / 128.0;

/// `(sin(q0 + d), cos(q0 + d))` from `(s0, c0) = sin_cos(q0)` by the angle
/// sum, for `|d| <= NEAR_LIMIT` (docs/model.md section 9,
/// *Stage sines and one division*):
///
/// ```text
/// sin(q0 + d) = s0 + (c0 sin d - s0 (1 - cos d))
/// cos(q0 + d) = c0 - (s0 sin d + c0 (1 - cos d))
/// ```
///
/// with `sin d = d + d^3 (-1/6 + d^2 / 120)` and `1 - cos d = d^2 (1/2 +
/// d^2 (-1/24 + d^2 / 720))`, so the correction, of the size of `d`, is
/// added to `s0` or `c0` last. Thirteen operations, against about forty
/// for [`sin_cos`], on a chain less than half as long.
#[inline(always)]
pub(crate) fn angle_sum<T: Real>(d: T, s0: T, c0: T) -> (T, T) {
    angle_sum_with(d, s0, c0, &TrigConsts::splat())
}

/// [`angle_sum`] with its constants from `k` ([`TrigConsts`]: a lane
/// group's are vectors in memory, operands of the products and sums).
#[inline(always)]
pub(crate) fn angle_sum_with<T: Real>(d: T, s0: T, c0: T, k: &TrigConsts<T>) -> (T, T) {
    let [i120, m6, i720, m24] = k.near;
    let d2 = d * d;
    let sin_d = (d * d2).mul_add(d2.mul_add(i120, m6), d);
    let one_minus_cos_d = d2 * d2.mul_add(d2.mul_add(i720, m24), k.half);
    (
        s0 + c0.mul_add(sin_d, -(s0 * one_minus_cos_d)),
        c0 - s0.mul_add(sin_d, c0 * one_minus_cos_d),
    )
}

/// `sin_cos(q2)` at the four stages of one RK4 step, the rule every path
/// of a SCARA run follows (the lane kernel, alone or batched, and the
/// general path), so they agree bit for bit: the first stage's
/// ([`crate::real::Lane::sin_cos_with`], [`sin_cos`]'s value) directly,
/// each later stage's by the angle sum from it ([`angle_sum`]; `d = q2 -
/// q2_0`, the stage's move), lane by lane directly where `|d| >`
/// [`NEAR_LIMIT`] or is not a number. One per step: [`StageSines::new`]
/// at each step's start.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StageSines<T> {
    /// `(q2, sin q2, cos q2)` of the step's first stage.
    first: Option<(T, T, T)>,
}

impl<T: Lane> StageSines<T> {
    /// Before a step's first stage.
    #[inline(always)]
    pub(crate) fn new() -> Self {
        Self { first: None }
    }

    /// `(sin q2, cos q2)` of the next stage, at `q2`.
    #[inline(always)]
    pub(crate) fn at(&mut self, q2: T, t: &T::Trig) -> (T, T) {
        match self.first {
            None => {
                let (s, c) = q2.sin_cos_with(t);
                self.first = Some((q2, s, c));
                (s, c)
            }
            Some((q0, s0, c0)) => {
                let d = q2 - q0;
                let near = T::angle_sum_with(d, s0, c0, t);
                if d.all_abs_le(NEAR_LIMIT) {
                    near
                } else {
                    beyond_near(q2, d, near, t)
                }
            }
        }
    }
}

/// [`StageSines::at`] when some lane moved more than [`NEAR_LIMIT`] (or
/// holds NaN): those lanes' [`sin_cos`] directly, the others' angle sum.
/// Out of line: a step that large is rare (a coarse step, a fast joint, a
/// diverging run).
#[cold]
#[inline(never)]
fn beyond_near<T: Lane>(q2: T, d: T, near: (T, T), t: &T::Trig) -> (T, T) {
    let (s, c) = q2.sin_cos_with(t);
    let pick = |near: T, direct: T| {
        T::from_lanes(|i| {
            if d.lane(i).abs() <= NEAR_LIMIT {
                near.lane(i)
            } else {
                direct.lane(i)
            }
        })
    };
    (pick(near.0, s), pick(near.1, c))
}

/// [`sin_cos`] without the fallback beyond [`REDUCTION_LIMIT`]: branch
/// free, right for `|x| <= REDUCTION_LIMIT` only.
#[inline(always)]
pub(crate) fn sin_cos_in_range<T: Real>(x: T) -> (T, T) {
    sin_cos_in_range_with(x, &TrigConsts::splat())
}

/// The constants of [`sin_cos`]'s kernel as values of `T`. A lane group
/// keeps them in memory beside its other per-group vectors and reads them
/// through [`crate::real::Lane::sin_cos_with`]: the products and sums
/// then take them as memory operands, where the splatted constants of
/// [`sin_cos`] are each loaded into a register by a broadcast first (on
/// x86-64-v3, 20 instructions per call). The values, and so the bits, are
/// the same.
#[derive(Debug, Clone, Copy)]
pub struct TrigConsts<T> {
    inv_pio2: T,
    shifter: T,
    /// `PIO2_1`, `PIO2_2`, `PIO2_3`, `PIO2_3T`.
    pio2: [T; 4],
    /// `S1..S6`.
    s: [T; 6],
    /// `C1..C6`.
    c: [T; 6],
    half: T,
    one: T,
    /// [`angle_sum`]'s series: `1/120`, `-1/6`, `1/720`, `-1/24`.
    near: [T; 4],
}

impl<T: Real> TrigConsts<T> {
    /// The constants in every lane.
    #[inline(always)]
    pub fn splat() -> Self {
        let k = T::splat;
        Self {
            inv_pio2: k(INV_PIO2),
            shifter: k(SHIFTER),
            pio2: [k(PIO2_1), k(PIO2_2), k(PIO2_3), k(PIO2_3T)],
            s: [k(S1), k(S2), k(S3), k(S4), k(S5), k(S6)],
            c: [k(C1), k(C2), k(C3), k(C4), k(C5), k(C6)],
            half: k(0.5),
            one: k(1.0),
            near: [k(1.0 / 120.0), k(-1.0 / 6.0), k(1.0 / 720.0), k(-1.0 / 24.0)],
        }
    }
}

impl TrigConsts<crate::real::Lanes> {
    /// Lane `i`'s constants: in a loop over the lanes, loads the loop
    /// vectoriser turns into vector loads.
    #[inline(always)]
    pub(crate) fn lane(&self, i: usize) -> TrigConsts<f64> {
        // Plain indexing, not `array::map` (whose closure wrapper LLVM
        // may leave out of line, `Lanes::from_fn`).
        let l = |v: &crate::real::Lanes| v.0[i];
        let (p, s, c) = (&self.pio2, &self.s, &self.c);
        TrigConsts {
            inv_pio2: l(&self.inv_pio2),
            shifter: l(&self.shifter),
            pio2: [l(&p[0]), l(&p[1]), l(&p[2]), l(&p[3])],
            s: [l(&s[0]), l(&s[1]), l(&s[2]), l(&s[3]), l(&s[4]), l(&s[5])],
            c: [l(&c[0]), l(&c[1]), l(&c[2]), l(&c[3]), l(&c[4]), l(&c[5])],
            half: l(&self.half),
            one: l(&self.one),
            near: [
                l(&self.near[0]),
                l(&self.near[1]),
                l(&self.near[2]),
                l(&self.near[3]),
            ],
        }
    }
}

/// [`sin_cos_in_range`] with its constants from `k` ([`TrigConsts`]).
#[inline(always)]
pub(crate) fn sin_cos_in_range_with<T: Real>(x: T, k: &TrigConsts<T>) -> (T, T) {
    let [p1, p2, p3, p3t] = k.pio2;
    let [s1, s2, s3, s4, s5, s6] = k.s;
    let [c1, c2, c3, c4, c5, c6] = k.c;
    let a = x.abs();
    let shifted = a * k.inv_pio2 + k.shifter;
    let n = shifted - k.shifter;
    // r = a - n (P1 + P2 + P3 + P3T) as y0 + y1. `n Pk` is exact (33-bit
    // pieces, n < 2^20) and `t1` too (it cancels). Each Fast2Sum is exact:
    // either the first operand is the larger, or both are below ~2^-20
    // (resp. ~2^-55) while being multiples of 2^-66 (resp. 2^-101), so
    // the sum has at most 46 significant bits and is computed exactly
    // (fdlibm's argument for its second and third rounds). The tail is
    // below an ulp of r3 (|r| >= ~1e-19 for every double in range), so
    // the last sum is ordered too.
    let t1 = a - n * p1;
    let (r2, e2) = fast_two_sum(t1, -(n * p2));
    let (r3, e3) = fast_two_sum(r2, -(n * p3));
    let tail = (e2 - n * p3t) + e3;
    let (y0, y1) = fast_two_sum(r3, tail);

    // The kernels' polynomials and tail terms as fused multiply-adds (one
    // rounding per product and sum; the order of fdlibm's evaluation, and
    // its exact `1 - hz` steps, kept): shorter chains, as many
    // operations fewer.
    let z = y0 * y0;
    let w = z * z;
    // sin (k_sin.c with the tail y1)
    let r = (z * w).mul_add(z.mul_add(s6, s5), z.mul_add(z.mul_add(s4, s3), s2));
    let v = z * y0;
    let sin = y0 - (-v).mul_add(s1, z.mul_add((-v).mul_add(r, k.half * y1), -y1));
    // cos (k_cos.c)
    let r = z.mul_add(
        z.mul_add(z.mul_add(c3, c2), c1),
        (w * w) * z.mul_add(z.mul_add(c6, c5), c4),
    );
    let hz = k.half * z;
    let w = k.one - hz;
    let cos = w + (((k.one - w) - hz) + z.mul_add(r, -(y0 * y1)));

    let (sin, cos) = shifted.quadrant(sin, cos);
    (sin.flip_sign_by(x), cos)
}

/// The quadrant step for one lane: `(sin a, cos a)` from the kernels'
/// `(s, c)` on `r = a - n pi/2`, `n mod 4` read from the low bits of the
/// shifted `n`. Branch-free (a select and two sign flips), so lane loops
/// vectorise.
#[inline(always)]
pub(crate) fn quadrant_lane(shifted: f64, s: f64, c: f64) -> (f64, f64) {
    let q = shifted.to_bits();
    let odd = q & 1 != 0;
    let (s, c) = (if odd { c } else { s }, if odd { s } else { c });
    // n = 1, 2: cos negative; n = 2, 3: sin negative.
    let s = f64::from_bits(s.to_bits() ^ ((q & 2) << 62));
    let c = f64::from_bits(c.to_bits() ^ ((q.wrapping_add(1) & 2) << 62));
    (s, c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::real::{Lane, Lanes, LANES};

    /// SplitMix64: reproducible test points without a dependency.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }
        /// Uniform in `[lo, hi)`.
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * ((self.next() >> 11) as f64 / (1u64 << 53) as f64)
        }
    }

    /// The bound the tests assert, in ulps of the platform's value: the
    /// kernels are < 1 ulp from the true value and so is glibc, so two
    /// ulps is the most two faithful results can differ by; the report of
    /// each test prints what it measured.
    const MAX_ULP: u64 = 2;

    fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            return 0;
        }
        // Distance in representable doubles (signs may differ near 0).
        let key = |x: f64| {
            let b = x.to_bits() as i64;
            if b < 0 {
                i64::MIN - b
            } else {
                b
            }
        };
        key(a).abs_diff(key(b))
    }

    /// Max ulp error of sin and cos over `xs` against std.
    fn worst(xs: impl Iterator<Item = f64>) -> (u64, u64, usize) {
        let (mut ws, mut wc, mut n) = (0, 0, 0);
        for x in xs {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            ws = ws.max(ulps(s, s0));
            wc = wc.max(ulps(c, c0));
            n += 1;
        }
        (ws, wc, n)
    }

    fn check(name: &str, xs: impl Iterator<Item = f64>) {
        let (ws, wc, n) = worst(xs);
        eprintln!("{name}: {n} points, max ulp sin {ws}, cos {wc}");
        assert!(
            ws <= MAX_ULP && wc <= MAX_ULP,
            "{name}: sin {ws} ulp, cos {wc} ulp"
        );
    }

    /// Dense sweeps of the ranges the loop sees: `q2` of the SCARA in
    /// `[-4, 4]` (the paper's joints stay within a few rad), the
    /// reference and disturbance phases `w t + phi` over `[-1e4, 1e4]`,
    /// and the half-step rotation angles `w h / 2` near zero.
    #[test]
    fn dense_sweeps_within_max_ulp_of_std() {
        check(
            "q2 in [-4, 4]",
            (0..=2_000_000).map(|i| -4.0 + 8.0 * i as f64 / 2e6),
        );
        check(
            "phases in [-1e4, 1e4]",
            (0..=4_000_000).map(|i| -1e4 + 2e4 * i as f64 / 4e6),
        );
        check("small angles", (-2000..=2000).map(|i| i as f64 * 1e-9));
        check(
            "tiny",
            (0..1000).map(|i| f64::MIN_POSITIVE * (1.7_f64).powi(i % 300)),
        );
    }

    /// Random points: log-uniform magnitudes up to the reduction limit and
    /// uniform ones in `|x| <= 1e4`, either sign.
    #[test]
    fn random_points_within_max_ulp_of_std() {
        let mut rng = Rng(13);
        let mut xs = Vec::new();
        for _ in 0..1_000_000 {
            let sign = if rng.next() & 1 == 0 { 1.0 } else { -1.0 };
            xs.push(sign * 10f64.powf(rng.uniform(-8.0, 6.2)).min(REDUCTION_LIMIT));
            xs.push(rng.uniform(-1e4, 1e4));
        }
        check("random", xs.into_iter());
    }

    /// The hardest reductions: the doubles nearest `k pi/2` (and their
    /// neighbours) for every `k` with `k pi/2 <= 1e4`, and a stride of
    /// `k` up to the limit, where `sin` or `cos` is nearly zero and any
    /// error of the reduction shows in full.
    #[test]
    fn near_multiples_of_half_pi() {
        let near = |k: u64| {
            let x = k as f64 * std::f64::consts::FRAC_PI_2;
            (-3i64..=3).map(move |d| f64::from_bits((x.to_bits() as i64 + d) as u64))
        };
        check("k pi/2, k < 6400", (1..6400).flat_map(near));
        check(
            "k pi/2 to the limit",
            (6400..1_000_000).step_by(97).flat_map(near),
        );
    }

    /// The pieces of pi/2 have at most 33 significant bits (so `n Pk` is
    /// exact for `n < 2^20`) and add up to pi/2; 2/pi is std's.
    #[test]
    fn reduction_constants() {
        for p in [PIO2_1, PIO2_2, PIO2_3] {
            assert_eq!(p.to_bits() & ((1 << 20) - 1), 0, "{p:e}");
        }
        assert_eq!(
            PIO2_1 + (PIO2_2 + (PIO2_3 + PIO2_3T)),
            std::f64::consts::FRAC_PI_2
        );
        assert_eq!(INV_PIO2, std::f64::consts::FRAC_2_PI);
        assert!(((REDUCTION_LIMIT * INV_PIO2).round() as u64) < (1 << 20));
    }

    #[test]
    fn exact_values_and_symmetry() {
        assert_eq!(sin_cos(0.0).0.to_bits(), 0.0f64.to_bits());
        assert_eq!(sin_cos(-0.0).0.to_bits(), (-0.0f64).to_bits());
        assert_eq!(sin_cos(0.0).1, 1.0);
        assert_eq!(sin_cos(-0.0).1, 1.0);
        // sin x = x and cos x = 1 below 2^-27.
        for x in [1e-300, 1e-20, 1e-10] {
            assert_eq!(sin_cos(x), (x, 1.0));
        }
        let mut rng = Rng(7);
        for _ in 0..100_000 {
            let x: f64 = rng.uniform(-2e4, 2e4);
            let (s, c) = sin_cos(x);
            let (sm, cm) = sin_cos(-x);
            assert_eq!(sm.to_bits(), (-s).to_bits(), "sin odd at {x}");
            assert_eq!(cm.to_bits(), c.to_bits(), "cos even at {x}");
            assert!(s.abs() <= 1.0 && c.abs() <= 1.0);
        }
    }

    /// Beyond the limit, and for NaN and infinities, the platform's value.
    #[test]
    fn beyond_the_limit_is_std() {
        for x in [
            REDUCTION_LIMIT * 1.0001,
            -3e7,
            1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ] {
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            assert_eq!((s.to_bits(), c.to_bits()), (s0.to_bits(), c0.to_bits()), "{x}");
        }
        let (s, c) = sin_cos(f64::NAN);
        assert!(s.is_nan() && c.is_nan());
    }

    /// Each lane of the `Lanes` path is the scalar path bit for bit,
    /// mixing in one group lanes in range, beyond it and non-finite.
    #[test]
    fn lanes_equal_scalar_bit_for_bit() {
        let mut rng = Rng(11);
        let special = [
            0.0,
            -0.0,
            1e-300,
            f64::NAN,
            f64::INFINITY,
            3e7,
            REDUCTION_LIMIT,
            -1e4,
        ];
        let table = Lanes::trig();
        for k in 0..200_000 {
            let x = Lanes::from_fn(|i| {
                if k % 10 == 0 {
                    special[(k / 10 + i) % special.len()]
                } else {
                    rng.uniform(-1.2e4, 1.2e4)
                }
            });
            // Both lane forms: the splatted constants and the lane
            // kernel's, read from memory (`Lane::sin_cos_with`).
            for (s, c) in [Real::sin_cos(x), x.sin_cos_with(&table)] {
                for i in 0..LANES {
                    let (s0, c0) = sin_cos(x.0[i]);
                    assert!(
                        s.0[i].to_bits() == s0.to_bits() || (s.0[i].is_nan() && s0.is_nan()),
                        "sin lane {i} of {:?}",
                        x.0
                    );
                    assert!(
                        c.0[i].to_bits() == c0.to_bits() || (c.0[i].is_nan() && c0.is_nan()),
                        "cos lane {i} of {:?}",
                        x.0
                    );
                }
            }
        }
    }

    /// `sin(q0 + d)` and `cos(q0 + d)` of the exact sum `q0 + d`, from
    /// the platform's values at its rounded sum `hi` and the first-order
    /// term of the error `lo` (`|lo| <= ulp(hi) / 2`, so the second-order
    /// term is far below an ulp): the reference of the angle sum.
    fn exact_sum_sin_cos(q0: f64, d: f64) -> (f64, f64) {
        let hi = q0 + d;
        let lo = (q0 - hi) + d; // exact when |q0| >= |d| (Fast2Sum)
        let (s, c) = hi.sin_cos();
        (s + c * lo, c - s * lo)
    }

    /// The stage sines ([`StageSines`], [`angle_sum`]) against the true
    /// `sin` and `cos` of `q0 + d` over the loop's range (`q0` in `[-4,
    /// 4]`, the moves `|d| <= NEAR_LIMIT`, log-uniform down to 1e-12, and
    /// zero): at most 2 ulps of the reference where `|sin|`, `|cos| >=
    /// 2^-4`, and an absolute error below `2^-52` everywhere (the ulp of
    /// the values near zeros of `sin` or `cos` is finer than `s0`'s and
    /// `c0`'s own rounding, from which the sum starts). The printed
    /// figures are what it measured.
    #[test]
    fn stage_sines_follow_the_exact_angle_sum() {
        let mut rng = Rng(29);
        let (mut worst_ulp, mut worst_abs) = (0u64, 0.0f64);
        for k in 0..2_000_000 {
            let q0 = if k % 1000 == 0 {
                // Near the zeros of sin and cos.
                (k / 1000 % 6) as f64 * std::f64::consts::FRAC_PI_2 + rng.uniform(-1e-3, 1e-3)
            } else {
                rng.uniform(-4.0, 4.0)
            };
            let mag = if k % 97 == 0 {
                0.0
            } else {
                NEAR_LIMIT * 10f64.powf(rng.uniform(-10.0, 0.0))
            };
            let d = if rng.next() & 1 == 0 { mag } else { -mag };
            let mut sines = StageSines::<f64>::new();
            sines.at(q0, &());
            let (s, c) = sines.at(q0 + d, &());
            // What the stage sees is q0 + d rounded; its move from q0 is
            // `(q0 + d) - q0`, exact here (Sterbenz) or nearly.
            let moved = (q0 + d) - q0;
            let (rs, rc) = exact_sum_sin_cos(q0, moved);
            for (got, want) in [(s, rs), (c, rc)] {
                worst_abs = worst_abs.max((got - want).abs());
                if want.abs() >= 0.0625 {
                    worst_ulp = worst_ulp.max(ulps(got, want));
                }
            }
        }
        eprintln!("stage sines: max {worst_ulp} ulp (|value| >= 2^-4), max abs error {worst_abs:e}");
        assert!(worst_ulp <= 2, "{worst_ulp} ulp");
        assert!(worst_abs < f64::EPSILON, "abs error {worst_abs:e}");
    }

    /// The rule lane by lane: a lane group whose lanes moved by less and
    /// by more than [`NEAR_LIMIT`] (and one NaN) gives each lane the bits
    /// of that lane alone as `f64`, and a lane beyond the limit the bits
    /// of [`sin_cos`] of its angle; the first stage is `sin_cos` itself.
    #[test]
    fn stage_sines_in_lanes_are_the_scalar_rule_lane_by_lane() {
        let q0 = [0.3, -1.2, 2.0, 0.7];
        let moves = [
            [1e-4, -2e-3, 3e-5, 0.0],
            [1e-4, 0.05, -NEAR_LIMIT, f64::NAN],
            [0.5, 0.0, 1e-9, -1e-3],
        ];
        for step in moves {
            let mut lanes = StageSines::<Lanes>::new();
            let t = <Lanes as Lane>::trig();
            let first = lanes.at(Lanes(q0), &t);
            let q = Lanes::from_fn(|i| q0[i] + step[i]);
            let (s, c) = lanes.at(q, &t);
            for (i, &q0) in q0.iter().enumerate() {
                let mut one = StageSines::<f64>::new();
                let f = one.at(q0, &());
                assert_eq!(
                    (first.0.lane(i).to_bits(), first.1.lane(i).to_bits()),
                    (f.0.to_bits(), f.1.to_bits())
                );
                assert_eq!(f, sin_cos(q0));
                let (s1, c1) = one.at(q.lane(i), &());
                assert_eq!(
                    (s.lane(i).to_bits(), c.lane(i).to_bits()),
                    (s1.to_bits(), c1.to_bits()),
                    "lane {i} {step:?}"
                );
                let d = q.lane(i) - q0;
                if d.is_nan() || d.abs() > NEAR_LIMIT {
                    let (sd, cd) = sin_cos(q.lane(i));
                    assert_eq!(
                        (s1.to_bits(), c1.to_bits()),
                        (sd.to_bits(), cd.to_bits()),
                        "lane {i} {step:?}"
                    );
                }
            }
        }
    }
}
