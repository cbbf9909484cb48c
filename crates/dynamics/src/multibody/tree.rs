//! The articulated-body algorithm written once over [`Real`], with
//! Featherstone's structural savings (RBDA sections 7.3 and 4.x): the
//! forward dynamics every RK4 stage of the closed loop needs, for one run
//! (`f64`, [`super::Model::aba_with_armature`]) and for a batch stepped in
//! SIMD lanes across samples ([`crate::real::Lanes`]: the kinematics
//! shared, the inertias, motors and friction per sample). Both evaluate
//! the same IEEE operations in the same order, so a lane gives the bits of
//! the same sample run alone.
//!
//! What is saved against the 6x6 form:
//!
//! - a joint's motion subspace `S` is a coordinate axis of its frame in
//!   most URDFs and DH tables (the Panda's seven are all `z`): then
//!   `U = I^A S` is a column of `I^A`, `D = S^T U` one of its entries,
//!   `S^T f` one component, and the joint rotation `R0 Rz(q)` costs 12
//!   multiplications; any other unit axis takes the general form;
//! - the articulated inertia is symmetric and held as its three 3x3 blocks
//!   (21 numbers); `I^A - U U^T / D` is a rank-1 update of those, and
//!   `X^T I^a X` is taken by the blocks ([`super::spatial::Pose::articulated_to_parent`]'s
//!   formula, only the upper triangles of the symmetric blocks);
//! - each joint's `sin_cos` is taken once per call, by the core's own
//!   [`crate::trig::sin_cos`] (so the bits do not depend on the platform's
//!   libm), and nothing is allocated: the buffers live in [`TreeWork`].
//!
//! The inverse dynamics CTC needs on any robot ([`Rnea`], RBDA table 5.1)
//! is written with the same placements, sparse axes and buffers.

// Spatial blocks indexed side by side (rows, columns, lanes of several
// arrays) read best as `for e in 0..n`.
#![allow(clippy::needless_range_loop)]

use super::model::{Joint, JointKind, Model};
use crate::real::{build, Real};
use crate::simd::outlined;

/// A 3-vector.
type V3<T> = [T; 3];
/// A 3x3 matrix, row-major.
type M3<T> = [T; 9];
/// A symmetric 3x3 matrix: `xx, xy, xz, yy, yz, zz`.
type S3<T> = [T; 6];
/// A spatial vector `[angular; linear]` (motion) or `[moment; force]`.
type V6<T> = [T; 6];

/// The motion subspace of a joint, sparse when the axis is a coordinate
/// axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Axis {
    /// Rotation about `+e_k`.
    RevUnit(usize),
    /// Translation along `+e_k`.
    PrisUnit(usize),
    /// Rotation about a unit axis.
    Rev([f64; 3]),
    /// Translation along a unit axis.
    Pris([f64; 3]),
}

impl Axis {
    fn of(j: &Joint) -> Axis {
        let a = [j.axis[0], j.axis[1], j.axis[2]];
        let unit = (0..3).find(|&k| (0..3).all(|m| a[m] == if m == k { 1.0 } else { 0.0 }));
        match (j.kind, unit) {
            (JointKind::Revolute, Some(k)) => Axis::RevUnit(k),
            (JointKind::Prismatic, Some(k)) => Axis::PrisUnit(k),
            (JointKind::Revolute, None) => Axis::Rev(a),
            (JointKind::Prismatic, None) => Axis::Pris(a),
        }
    }
}

/// The constant part of a joint: its parent, axis and placement at `q = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct JointKin {
    parent: Option<usize>,
    axis: Axis,
    /// `R0`, row-major.
    rot: [f64; 9],
    trans: [f64; 3],
    /// The joint frame's origin is the parent's at every `q` (a revolute
    /// joint with a zero offset): the translation terms vanish and are
    /// skipped.
    at_origin: bool,
    /// The structure of `R0`.
    rot0: Rot0,
    /// No joint has this one's body as its parent.
    leaf: bool,
    /// The last of its parent's children (the first that [`aba`]'s
    /// backward pass reaches): it starts the parent's articulated inertia
    /// from the parent's body.
    first_child: bool,
}

/// The constant rotation `R0` of a joint's placement.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Rot0 {
    /// `R0 = 1`.
    Identity,
    /// An exact quarter turn about `+e_k` by `sigma * pi/2` (`sigma =
    /// +-1`): a signed permutation (URDF `rpy="+-pi/2 0 0"`, DH's
    /// `Rx(+-pi/2)`, exact by [`super::spatial::placement_sin_cos`]).
    Quarter(usize, f64),
    /// A rotation about `+e_k` with cosine and sine `(c, s)`: the entries
    /// off its plane are exact zeros and ones (URDF `rpy` with one
    /// non-zero angle, DH's `Rx(alpha)`), whatever rounding `c` and `s`
    /// carry.
    Axis(usize, f64, f64),
    /// Any other.
    General,
}

impl Rot0 {
    fn of(r: &[f64; 9]) -> Self {
        let at = |i: usize, j: usize| r[3 * i + j];
        if (0..9).all(|e| r[e] == if e % 4 == 0 { 1.0 } else { 0.0 }) {
            return Rot0::Identity;
        }
        for k in 0..3 {
            let (a, b) = ((k + 1) % 3, (k + 2) % 3);
            let off = [at(k, a), at(k, b), at(a, k), at(b, k)];
            if at(k, k) == 1.0
                && off.iter().all(|&x| x == 0.0)
                && at(a, a) == at(b, b)
                && at(a, b) == -at(b, a)
            {
                let (c, s) = (at(a, a), at(b, a));
                if c == 0.0 && s.abs() == 1.0 {
                    return Rot0::Quarter(k, s);
                }
                return Rot0::Axis(k, c, s);
            }
        }
        Rot0::General
    }
}

impl JointKin {
    fn of(j: &Joint) -> Self {
        let r = &j.origin.rot;
        let rot = std::array::from_fn(|e| r[(e / 3, e % 3)]);
        Self {
            parent: j.parent,
            axis: Axis::of(j),
            rot,
            trans: [j.origin.trans[0], j.origin.trans[1], j.origin.trans[2]],
            at_origin: j.kind == JointKind::Revolute && j.origin.trans.iter().all(|&x| x == 0.0),
            rot0: Rot0::of(&rot),
            leaf: true,
            first_child: false,
        }
    }
}

/// A model's kinematics (joints and gravity) in the kernel's form.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Kinematics {
    joints: Vec<JointKin>,
    gravity: [f64; 3],
}

impl Kinematics {
    /// From a model.
    pub(crate) fn of(model: &Model) -> Self {
        let mut k = Self::with_capacity(model.dof());
        k.refill(model);
        k
    }

    /// Empty, with room for `n` joints.
    pub(crate) fn with_capacity(n: usize) -> Self {
        Self {
            joints: Vec::with_capacity(n),
            gravity: [0.0; 3],
        }
    }

    /// Overwrite with `model`'s (no allocation once the capacity is there).
    pub(crate) fn refill(&mut self, model: &Model) {
        self.joints.clear();
        self.joints.extend(model.joints.iter().map(JointKin::of));
        // Children come after their parent, so from the last joint back a
        // parent still marked a leaf has met none of its later children.
        for i in (0..self.joints.len()).rev() {
            if let Some(p) = self.joints[i].parent {
                self.joints[i].first_child = self.joints[p].leaf;
                self.joints[p].leaf = false;
            }
        }
        let g = &model.gravity;
        self.gravity = [g[0], g[1], g[2]];
    }

    /// The number of joints.
    pub(crate) fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The spatial base acceleration that stands for gravity, `-g`.
    #[inline(always)]
    fn base_acceleration<T: Real>(&self) -> V6<T> {
        let g = self.gravity;
        [
            k(0.0),
            k(0.0),
            k(0.0),
            T::splat(-g[0]),
            T::splat(-g[1]),
            T::splat(-g[2]),
        ]
    }

    /// Each joint's `(leaf, first_child)`.
    #[cfg(test)]
    pub(crate) fn branch_flags(&self) -> Vec<(bool, bool)> {
        self.joints.iter().map(|j| (j.leaf, j.first_child)).collect()
    }
}

/// A body's spatial inertia about its frame origin: mass, first moment
/// `h = m c`, rotational inertia `ibar` (symmetric, `xx, xy, xz, yy, yz,
/// zz`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct RigidInertia<T> {
    pub(crate) mass: T,
    pub(crate) h: V3<T>,
    pub(crate) ibar: S3<T>,
}

impl RigidInertia<f64> {
    /// From the model's form.
    pub(crate) fn of(i: &super::spatial::Inertia) -> Self {
        let b = &i.ibar;
        Self {
            mass: i.mass,
            h: [i.h[0], i.h[1], i.h[2]],
            ibar: [b[(0, 0)], b[(0, 1)], b[(0, 2)], b[(1, 1)], b[(1, 2)], b[(2, 2)]],
        }
    }
}

impl<T: Real> RigidInertia<T> {
    /// Lane `l` of each field from `f(l)` (a batch's per-sample bodies).
    pub(crate) fn from_lanes(f: impl Fn(usize) -> RigidInertia<f64>) -> Self
    where
        T: crate::real::Lane,
    {
        let lanes: [RigidInertia<f64>; crate::real::LANES] =
            std::array::from_fn(|l| if l < T::WIDTH { f(l) } else { f(0) });
        Self {
            mass: T::from_lanes(|l| lanes[l].mass),
            h: build(|e| T::from_lanes(|l| lanes[l].h[e])),
            ibar: build(|e| T::from_lanes(|l| lanes[l].ibar[e])),
        }
    }
}

/// A symmetric articulated-body inertia `[A B; B^T C]` by blocks.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Articulated<T> {
    a: S3<T>,
    b: M3<T>,
    c: S3<T>,
}

/// The buffers of [`aba`] for `n` joints, joint by joint: one bounds
/// check reaches all of a joint's (a vector per quantity took one check
/// per access in the backward pass, whose joint index LLVM cannot bound).
#[derive(Debug, Clone)]
pub(crate) struct TreeWork<T> {
    j: Vec<JointWork<T>>,
}

/// One joint's buffers of [`aba`].
#[derive(Debug, Clone, Copy)]
struct JointWork<T> {
    rot: M3<T>,
    /// `(sin q, cos q)` of the coordinate-axis revolute joints.
    sc: [T; 2],
    trans: V3<T>,
    v: V6<T>,
    c: V6<T>,
    ia: Articulated<T>,
    pa: V6<T>,
    uu: V6<T>,
    d: T,
    u: T,
    a: V6<T>,
}

impl<T: Real> TreeWork<T> {
    /// For `n` joints.
    pub(crate) fn new(n: usize) -> Self {
        let z = T::splat(0.0);
        let art = Articulated {
            a: [z; 6],
            b: [z; 9],
            c: [z; 6],
        };
        let one = JointWork {
            rot: [z; 9],
            sc: [z; 2],
            trans: [z; 3],
            v: [z; 6],
            c: [z; 6],
            ia: art,
            pa: [z; 6],
            uu: [z; 6],
            d: z,
            u: z,
            a: [z; 6],
        };
        Self { j: vec![one; n] }
    }

    /// The number of joints it is sized for.
    pub(crate) fn dof(&self) -> usize {
        self.j.len()
    }
}

#[inline(always)]
fn k<T: Real>(x: f64) -> T {
    T::splat(x)
}

/// `a b + c`, rounded once ([`Real::mul_add`]): the kernel's products
/// and sums are fused where one feeds the other (docs/model.md, section
/// 17, "Fused multiply-adds").
#[inline(always)]
fn fma<T: Real>(a: T, b: T, c: T) -> T {
    a.mul_add(b, c)
}

/// `c - a b`, rounded once.
#[inline(always)]
fn fnma<T: Real>(a: T, b: T, c: T) -> T {
    (-a).mul_add(b, c)
}

/// `a . b` of two 3-vectors, fused.
#[inline(always)]
fn dot3<T: Real>(a0: T, b0: T, a1: T, b1: T, a2: T, b2: T) -> T {
    fma(a2, b2, fma(a1, b1, a0 * b0))
}

#[inline(always)]
fn cross<T: Real>(a: &V3<T>, b: &V3<T>) -> V3<T> {
    [
        fnma(a[2], b[1], a[1] * b[2]),
        fnma(a[0], b[2], a[2] * b[0]),
        fnma(a[1], b[0], a[0] * b[1]),
    ]
}

/// `acc + a x b`, fused.
#[inline(always)]
fn cross_add<T: Real>(a: &V3<T>, b: &V3<T>, acc: &V3<T>) -> V3<T> {
    [
        fnma(a[2], b[1], fma(a[1], b[2], acc[0])),
        fnma(a[0], b[2], fma(a[2], b[0], acc[1])),
        fnma(a[1], b[0], fma(a[0], b[1], acc[2])),
    ]
}

/// `acc - a x b`, fused.
#[inline(always)]
fn cross_sub<T: Real>(a: &V3<T>, b: &V3<T>, acc: &V3<T>) -> V3<T> {
    [
        fma(a[2], b[1], fnma(a[1], b[2], acc[0])),
        fma(a[0], b[2], fnma(a[2], b[0], acc[1])),
        fma(a[1], b[0], fnma(a[0], b[1], acc[2])),
    ]
}

/// `R x`.
#[inline(always)]
fn mul<T: Real>(r: &M3<T>, x: &V3<T>) -> V3<T> {
    [
        dot3(r[0], x[0], r[1], x[1], r[2], x[2]),
        dot3(r[3], x[0], r[4], x[1], r[5], x[2]),
        dot3(r[6], x[0], r[7], x[1], r[8], x[2]),
    ]
}

/// `R^T x`.
#[inline(always)]
fn mul_t<T: Real>(r: &M3<T>, x: &V3<T>) -> V3<T> {
    [
        dot3(r[0], x[0], r[3], x[1], r[6], x[2]),
        dot3(r[1], x[0], r[4], x[1], r[7], x[2]),
        dot3(r[2], x[0], r[5], x[1], r[8], x[2]),
    ]
}

/// `S x` for a symmetric `S`.
#[inline(always)]
fn sym_mul<T: Real>(s: &S3<T>, x: &V3<T>) -> V3<T> {
    [
        dot3(s[0], x[0], s[1], x[1], s[2], x[2]),
        dot3(s[1], x[0], s[3], x[1], s[4], x[2]),
        dot3(s[2], x[0], s[4], x[1], s[5], x[2]),
    ]
}

/// Column (= row) `k` of a symmetric matrix.
#[inline(always)]
fn sym_col<T: Real>(s: &S3<T>, k: usize) -> V3<T> {
    match k {
        0 => [s[0], s[1], s[2]],
        1 => [s[1], s[3], s[4]],
        _ => [s[2], s[4], s[5]],
    }
}

/// `R S R^T` for a symmetric `S` (upper triangle).
#[inline(always)]
fn sym_rotate<T: Real>(r: &M3<T>, s: &S3<T>) -> S3<T> {
    // t = R S, row by row; then (t R^T)_ij = t_i . r_j for i <= j.
    let row = |i: usize| sym_mul(s, &[r[3 * i], r[3 * i + 1], r[3 * i + 2]]);
    let (t0, t1, t2) = (row(0), row(1), row(2));
    let dot = |t: &V3<T>, j: usize| dot3(t[0], r[3 * j], t[1], r[3 * j + 1], t[2], r[3 * j + 2]);
    [
        dot(&t0, 0),
        dot(&t0, 1),
        dot(&t0, 2),
        dot(&t1, 1),
        dot(&t1, 2),
        dot(&t2, 2),
    ]
}

/// `R B R^T` for a full `B`.
#[inline(always)]
fn full_rotate<T: Real>(r: &M3<T>, b: &M3<T>) -> M3<T> {
    // t = R B; out = t R^T.
    let mut t = [k::<T>(0.0); 9];
    for i in 0..3 {
        for j in 0..3 {
            t[3 * i + j] = dot3(r[3 * i], b[j], r[3 * i + 1], b[3 + j], r[3 * i + 2], b[6 + j]);
        }
    }
    let mut out = [k::<T>(0.0); 9];
    for i in 0..3 {
        for j in 0..3 {
            out[3 * i + j] = dot3(
                t[3 * i],
                r[3 * j],
                t[3 * i + 1],
                r[3 * j + 1],
                t[3 * i + 2],
                r[3 * j + 2],
            );
        }
    }
    out
}

/// The entries `(i, j)` that a symmetric matrix's storage holds, in its
/// order (the inverse of [`sidx`]).
const UPPER: [(usize, usize); 6] = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)];

/// The index of entry `(i, j)` in a symmetric matrix's storage.
#[inline(always)]
const fn sidx(i: usize, j: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    match (i, j) {
        (0, 0) => 0,
        (0, 1) => 1,
        (0, 2) => 2,
        (1, 1) => 3,
        (1, 2) => 4,
        _ => 5,
    }
}

/// `Q S Q^T` for `Q` the rotation about `e_K` with cosine `c`, sine `s`
/// (only the plane `(a, b) = (K + 1, K + 2)` mixes: 18 multiplications
/// instead of 45).
#[inline(always)]
fn axis_rotate_sym<T: Real, const K: usize>(c: T, s: T, m: &S3<T>) -> S3<T> {
    let (a, b) = ((K + 1) % 3, (K + 2) % 3);
    let g = |i: usize, j: usize| m[sidx(i, j)];
    let mut out = *m;
    out[sidx(K, a)] = fnma(s, g(K, b), c * g(K, a));
    out[sidx(K, b)] = fma(c, g(K, b), s * g(K, a));
    // Rows a, b of Q S, then columns a, b of (Q S) Q^T.
    let taa = fnma(s, g(a, b), c * g(a, a));
    let tab = fnma(s, g(b, b), c * g(a, b));
    let tba = fma(c, g(a, b), s * g(a, a));
    let tbb = fma(c, g(b, b), s * g(a, b));
    out[sidx(a, a)] = fnma(s, tab, c * taa);
    out[sidx(a, b)] = fma(c, tab, s * taa);
    out[sidx(b, b)] = fma(c, tbb, s * tba);
    out
}

/// `Q M Q^T` for a full `M` (as [`axis_rotate_sym`]).
#[inline(always)]
fn axis_rotate_full<T: Real, const K: usize>(c: T, s: T, m: &M3<T>) -> M3<T> {
    let (a, b) = ((K + 1) % 3, (K + 2) % 3);
    let mut m1 = *m;
    for j in 0..3 {
        m1[3 * a + j] = fnma(s, m[3 * b + j], c * m[3 * a + j]);
        m1[3 * b + j] = fma(c, m[3 * b + j], s * m[3 * a + j]);
    }
    let mut out = m1;
    for i in 0..3 {
        out[3 * i + a] = fnma(s, m1[3 * i + b], c * m1[3 * i + a]);
        out[3 * i + b] = fma(c, m1[3 * i + b], s * m1[3 * i + a]);
    }
    out
}

/// The blocks of an articulated inertia rotated about `e_k`.
#[inline(always)]
fn axis_rotate<T: Real>(k: usize, c: T, s: T, i: &Articulated<T>) -> Articulated<T> {
    match k {
        0 => Articulated {
            a: axis_rotate_sym::<T, 0>(c, s, &i.a),
            b: axis_rotate_full::<T, 0>(c, s, &i.b),
            c: axis_rotate_sym::<T, 0>(c, s, &i.c),
        },
        1 => Articulated {
            a: axis_rotate_sym::<T, 1>(c, s, &i.a),
            b: axis_rotate_full::<T, 1>(c, s, &i.b),
            c: axis_rotate_sym::<T, 1>(c, s, &i.c),
        },
        _ => Articulated {
            a: axis_rotate_sym::<T, 2>(c, s, &i.a),
            b: axis_rotate_full::<T, 2>(c, s, &i.b),
            c: axis_rotate_sym::<T, 2>(c, s, &i.c),
        },
    }
}

/// `Q I Q^T` of an articulated inertia for the quarter turn `Q` about
/// `e_k` by `sigma * pi/2`: a signed permutation of the blocks' entries.
#[inline(always)]
fn quarter_rotate<T: Real>(k: usize, sigma: f64, i: &Articulated<T>) -> Articulated<T> {
    match k {
        0 => quarter_rotate_about::<T, 0>(sigma, i),
        1 => quarter_rotate_about::<T, 1>(sigma, i),
        _ => quarter_rotate_about::<T, 2>(sigma, i),
    }
}

/// [`quarter_rotate`] about `e_K`. `Q` takes `e_a -> sigma e_b`, `e_b ->
/// -sigma e_a` (`(a, b) = (K + 1, K + 2)`), so `(Q M Q^T)_ij = g_i g_j
/// M_(src i)(src j)` with `src = (K, b, a)` and `g = (1, -sigma, sigma)`
/// on `(K, a, b)`: the entries with both indices in the plane keep their
/// sign or flip it whatever `sigma` is; those with one index `K` take
/// the other's `g`.
#[inline(always)]
fn quarter_rotate_about<T: Real, const K: usize>(sigma: f64, i: &Articulated<T>) -> Articulated<T> {
    let (a, b) = ((K + 1) % 3, (K + 2) % 3);
    let src = |x: usize| {
        if x == K {
            K
        } else if x == a {
            b
        } else {
            a
        }
    };
    let g = |x: usize| T::splat(if x == a { -sigma } else { sigma });
    let entry = |r: usize, c: usize, v: T| match (r == K, c == K) {
        (true, true) => v,
        (false, false) if r == c => v,
        (false, false) => -v,
        (true, false) => g(c) * v,
        (false, true) => g(r) * v,
    };
    let sym = |m: &S3<T>| -> S3<T> {
        build(|e| {
            let (r, c) = UPPER[e];
            entry(r, c, m[sidx(src(r), src(c))])
        })
    };
    let full = |m: &M3<T>| -> M3<T> { build(|e| entry(e / 3, e % 3, m[3 * src(e / 3) + src(e % 3)])) };
    Articulated {
        a: sym(&i.a),
        b: full(&i.b),
        c: sym(&i.c),
    }
}

/// A joint's rotation `R = R0 Rj(q)` at its current `q`, applied to
/// 3-vectors: by its factors when the joint turns about a coordinate axis
/// and `R0` is the identity or an exact quarter turn (a plane rotation,
/// 4 multiplications, and a signed permutation, instead of the 9 of the
/// full `R`), else by the full `R` (`r`; not computed for the factored
/// joints, [`joint_pose`]).
#[derive(Clone, Copy)]
struct Frame<'a, T> {
    axis: Axis,
    rot0: Rot0,
    r: &'a M3<T>,
    /// `(sin q, cos q)`.
    sc: &'a [T; 2],
}

impl<'a, T: Real> Frame<'a, T> {
    #[inline(always)]
    fn new(axis: Axis, j: &JointKin, r: &'a M3<T>, sc: &'a [T; 2]) -> Self {
        Self {
            axis,
            rot0: j.rot0,
            r,
            sc,
        }
    }

    /// Whether a joint's rotation is applied by its factors.
    #[inline(always)]
    fn factored(axis: &Axis, rot0: &Rot0) -> bool {
        matches!(
            (axis, rot0),
            (Axis::RevUnit(_), Rot0::Identity | Rot0::Quarter(..))
        )
    }

    /// `R x`.
    #[inline(always)]
    fn apply(&self, x: &V3<T>) -> V3<T> {
        match (self.axis, self.rot0) {
            (Axis::RevUnit(k), Rot0::Identity) => turn(k, self.sc, x, false),
            (Axis::RevUnit(k), Rot0::Quarter(k0, sigma)) => {
                quarter(k0, sigma, &turn(k, self.sc, x, false), false)
            }
            _ => mul(self.r, x),
        }
    }

    /// `R^T x`.
    #[inline(always)]
    fn apply_t(&self, x: &V3<T>) -> V3<T> {
        match (self.axis, self.rot0) {
            (Axis::RevUnit(k), Rot0::Identity) => turn(k, self.sc, x, true),
            (Axis::RevUnit(k), Rot0::Quarter(k0, sigma)) => {
                turn(k, self.sc, &quarter(k0, sigma, x, true), true)
            }
            _ => mul_t(self.r, x),
        }
    }
}

/// `Rk(q) x` (or `Rk(q)^T x`) for the rotation about `e_k` with `sc = (sin
/// q, cos q)`.
#[inline(always)]
fn turn<T: Real>(k: usize, sc: &[T; 2], x: &V3<T>, transpose: bool) -> V3<T> {
    match k {
        0 => turn_about::<T, 0>(sc, x, transpose),
        1 => turn_about::<T, 1>(sc, x, transpose),
        _ => turn_about::<T, 2>(sc, x, transpose),
    }
}

#[inline(always)]
fn turn_about<T: Real, const K: usize>(sc: &[T; 2], x: &V3<T>, transpose: bool) -> V3<T> {
    let (a, b) = ((K + 1) % 3, (K + 2) % 3);
    let [s, c] = *sc;
    let mut o = *x;
    if transpose {
        o[a] = fma(x[b], s, x[a] * c);
        o[b] = fnma(x[a], s, x[b] * c);
    } else {
        o[a] = fnma(x[b], s, x[a] * c);
        o[b] = fma(x[b], c, x[a] * s);
    }
    o
}

/// `Q x` (or `Q^T x`) for the quarter turn `Q` about `e_k` by `sigma *
/// pi/2` ([`quarter_rotate_about`]'s `Q`).
#[inline(always)]
fn quarter<T: Real>(k: usize, sigma: f64, x: &V3<T>, transpose: bool) -> V3<T> {
    match k {
        0 => quarter_about::<T, 0>(sigma, x, transpose),
        1 => quarter_about::<T, 1>(sigma, x, transpose),
        _ => quarter_about::<T, 2>(sigma, x, transpose),
    }
}

#[inline(always)]
fn quarter_about<T: Real, const K: usize>(sigma: f64, x: &V3<T>, transpose: bool) -> V3<T> {
    let (a, b) = ((K + 1) % 3, (K + 2) % 3);
    let (ga, gb) = if transpose {
        (sigma, -sigma)
    } else {
        (-sigma, sigma)
    };
    let mut o = *x;
    o[a] = T::splat(ga) * x[b];
    o[b] = T::splat(gb) * x[a];
    o
}

/// The blocks `R A R^T`, `R B R^T`, `R C R^T` of an articulated inertia
/// for a joint's `R = R0 Rj(q)`: when the joint turns about a coordinate
/// axis and `R0` is the identity or a rotation about a coordinate axis, in
/// two cheap stages (`Rj`, then `R0`), else by the full `R`.
#[inline(always)]
fn rotate_articulated<T: Real>(
    axis: &Axis,
    j: &JointKin,
    r: &M3<T>,
    sc: &[T; 2],
    i: &Articulated<T>,
) -> Articulated<T> {
    match (*axis, j.rot0) {
        (Axis::RevUnit(k), Rot0::Identity) => axis_rotate(k, sc[1], sc[0], i),
        (Axis::RevUnit(k), Rot0::Quarter(k0, sigma)) => {
            let x = axis_rotate(k, sc[1], sc[0], i);
            quarter_rotate(k0, sigma, &x)
        }
        (Axis::RevUnit(k), Rot0::Axis(k0, c0, s0)) => {
            let x = axis_rotate(k, sc[1], sc[0], i);
            axis_rotate(k0, T::splat(c0), T::splat(s0), &x)
        }
        _ => Articulated {
            a: sym_rotate(r, &i.a),
            b: full_rotate(r, &i.b),
            c: sym_rotate(r, &i.c),
        },
    }
}

/// Adds `X^T I X` of an articulated inertia given in a child frame placed
/// at `(R, p)` in its parent to `to`: with the rotated blocks `A' = R A
/// R^T` (likewise `B'`, `C'`, [`rotate_articulated`]) and `P = [p]x`,
/// `[A' - B'P - (B'P)^T - P C' P,  B' + P C';  ., C']`.
#[inline(always)]
fn add_articulated_to_parent<T: Real>(
    p: &V3<T>,
    at_origin: bool,
    rotated: &Articulated<T>,
    to: &mut Articulated<T>,
) {
    let (a, b, c) = (&rotated.a, &rotated.b, &rotated.c);
    if at_origin {
        for e in 0..6 {
            to.a[e] = to.a[e] + a[e];
            to.c[e] = to.c[e] + c[e];
        }
        for e in 0..9 {
            to.b[e] = to.b[e] + b[e];
        }
        return;
    }
    // Row i of X P is (row i of X) x p; column j of P X is p x (column j).
    // `acc - (x x p)_j` as two fused steps.
    #[inline(always)]
    fn sub_cross_p<T: Real>(acc: T, x: &V3<T>, p: &V3<T>, j: usize) -> T {
        match j {
            0 => fma(x[2], p[1], fnma(x[1], p[2], acc)),
            1 => fma(x[0], p[2], fnma(x[2], p[0], acc)),
            _ => fma(x[1], p[0], fnma(x[0], p[1], acc)),
        }
    }
    let brow = |i: usize| [b[3 * i], b[3 * i + 1], b[3 * i + 2]];
    let pcol = |j: usize| cross_add(p, &sym_col(c, j), &[b[j], b[3 + j], b[6 + j]]);
    // Columns of B' + P C', and its rows, whose cross with p gives B'P + P C' P.
    let pc = [pcol(0), pcol(1), pcol(2)];
    let bpc_row = |i: usize| [pc[0][i], pc[1][i], pc[2][i]];
    // A' - B'P - (B'P)^T - P C' P = A' - (B' + P C') P - (B'P)^T.
    let aa = |e: usize, i: usize, j: usize| sub_cross_p(sub_cross_p(a[e], &bpc_row(i), p, j), &brow(j), p, i);
    let aa = [
        aa(0, 0, 0),
        aa(1, 0, 1),
        aa(2, 0, 2),
        aa(3, 1, 1),
        aa(4, 1, 2),
        aa(5, 2, 2),
    ];
    for e in 0..6 {
        to.a[e] = to.a[e] + aa[e];
        to.c[e] = to.c[e] + c[e];
    }
    for e in 0..9 {
        to.b[e] = to.b[e] + pc[e % 3][e / 3];
    }
}

/// The articulated form of a rigid inertia.
#[inline(always)]
fn articulated_of<T: Real>(b: &RigidInertia<T>) -> Articulated<T> {
    let z = k::<T>(0.0);
    let h = &b.h;
    Articulated {
        a: b.ibar,
        b: [z, -h[2], h[1], h[2], z, -h[0], -h[1], h[0], z],
        c: [b.mass, z, z, b.mass, z, b.mass],
    }
}

/// `to = ` the articulated form of a rigid inertia, [`articulated_of`] in
/// place (`*to = articulated_of(b)` went through a temporary: 115 more
/// instructions per Panda sample-step).
#[inline(always)]
fn set_articulated<T: Real>(to: &mut Articulated<T>, b: &RigidInertia<T>) {
    let z = k::<T>(0.0);
    let h = &b.h;
    to.a = b.ibar;
    to.b = [z, -h[2], h[1], h[2], z, -h[0], -h[1], h[0], z];
    to.c = [b.mass, z, z, b.mass, z, b.mass];
}

/// `I^A m` of a motion vector by blocks: `(A w + B v, B^T w + C v)`.
#[inline(always)]
fn articulated_mul<T: Real>(i: &Articulated<T>, m: &V6<T>) -> V6<T> {
    let (w, v) = ([m[0], m[1], m[2]], [m[3], m[4], m[5]]);
    // Each row one fused chain: A w, then + B v (likewise B^T w + C v).
    let aw = sym_mul(&i.a, &w);
    let cv = sym_mul(&i.c, &v);
    let b = |r: usize, c: usize| i.b[3 * r + c];
    [
        fma(b(0, 2), v[2], fma(b(0, 1), v[1], fma(b(0, 0), v[0], aw[0]))),
        fma(b(1, 2), v[2], fma(b(1, 1), v[1], fma(b(1, 0), v[0], aw[1]))),
        fma(b(2, 2), v[2], fma(b(2, 1), v[1], fma(b(2, 0), v[0], aw[2]))),
        fma(b(2, 0), w[2], fma(b(1, 0), w[1], fma(b(0, 0), w[0], cv[0]))),
        fma(b(2, 1), w[2], fma(b(1, 1), w[1], fma(b(0, 1), w[0], cv[1]))),
        fma(b(2, 2), w[2], fma(b(1, 2), w[1], fma(b(0, 2), w[0], cv[2]))),
    ]
}

/// `R0 Rj(q)` and the translation of a joint at `q`, into `rot`, `trans`
/// (a revolute joint's from its `[sin q, cos q]` in `sc`).
#[inline(always)]
fn joint_pose<T: Real>(axis: &Axis, j: &JointKin, q: T, rot: &mut M3<T>, trans: &mut V3<T>, sc: &[T; 2]) {
    let r0: M3<T> = build(|e| T::splat(j.rot[e]));
    let p0: V3<T> = build(|e| T::splat(j.trans[e]));
    match *axis {
        Axis::RevUnit(_) if Frame::<T>::factored(axis, &j.rot0) => {
            *trans = p0;
        }
        Axis::RevUnit(axis) => {
            let [s, c] = *sc;
            // The two columns of R0 the rotation mixes: (a, b) -> (a c + b s,
            // b c - a s), the third kept.
            let (ia, ib) = ((axis + 1) % 3, (axis + 2) % 3);
            *rot = r0;
            for row in 0..3 {
                let (a, b) = (r0[3 * row + ia], r0[3 * row + ib]);
                rot[3 * row + ia] = fma(b, s, a * c);
                rot[3 * row + ib] = fnma(a, s, b * c);
            }
            *trans = p0;
        }
        Axis::Rev(a) => {
            // Rodrigues: Rj = I + s [a] + (1 - c) [a]^2.
            let [s, c] = *sc;
            let omc = k::<T>(1.0) - c;
            let ax: V3<T> = build(|e| T::splat(a[e]));
            let mut rj = [k::<T>(0.0); 9];
            for r in 0..3 {
                for col in 0..3 {
                    let id = if r == col { 1.0 } else { 0.0 };
                    // [a]^2 = a a^T - |a|^2 1 with |a| = 1.
                    let sq = ax[r] * ax[col] - k(id);
                    let kk = match (r, col) {
                        (0, 1) => -ax[2],
                        (0, 2) => ax[1],
                        (1, 0) => ax[2],
                        (1, 2) => -ax[0],
                        (2, 0) => -ax[1],
                        (2, 1) => ax[0],
                        _ => k(0.0),
                    };
                    rj[3 * r + col] = k::<T>(id) + s * kk + omc * sq;
                }
            }
            for i in 0..3 {
                for j2 in 0..3 {
                    rot[3 * i + j2] =
                        r0[3 * i] * rj[j2] + r0[3 * i + 1] * rj[3 + j2] + r0[3 * i + 2] * rj[6 + j2];
                }
            }
            *trans = p0;
        }
        Axis::PrisUnit(axis) => {
            let col = [r0[axis], r0[3 + axis], r0[6 + axis]];
            *rot = r0;
            *trans = [p0[0] + col[0] * q, p0[1] + col[1] * q, p0[2] + col[2] * q];
        }
        Axis::Pris(a) => {
            let d = mul(&r0, &build(|e| T::splat(a[e])));
            *rot = r0;
            *trans = [p0[0] + d[0] * q, p0[1] + d[1] * q, p0[2] + d[2] * q];
        }
    }
}

/// `S x`.
#[inline(always)]
fn s_times<T: Real>(axis: &Axis, x: T) -> V6<T> {
    let z = k::<T>(0.0);
    let mut out = [z; 6];
    match *axis {
        Axis::RevUnit(a) => out[a] = x,
        Axis::PrisUnit(a) => out[3 + a] = x,
        Axis::Rev(a) => {
            for e in 0..3 {
                out[e] = T::splat(a[e]) * x;
            }
        }
        Axis::Pris(a) => {
            for e in 0..3 {
                out[3 + e] = T::splat(a[e]) * x;
            }
        }
    }
    out
}

/// `S^T f`.
#[inline(always)]
fn s_dot<T: Real>(axis: &Axis, f: &V6<T>) -> T {
    match *axis {
        Axis::RevUnit(a) => f[a],
        Axis::PrisUnit(a) => f[3 + a],
        Axis::Rev(a) => T::splat(a[0]) * f[0] + T::splat(a[1]) * f[1] + T::splat(a[2]) * f[2],
        Axis::Pris(a) => T::splat(a[0]) * f[3] + T::splat(a[1]) * f[4] + T::splat(a[2]) * f[5],
    }
}

/// `S^T`-weighted sum `a + S qdd`.
#[inline(always)]
fn add_s<T: Real>(axis: &Axis, m: &mut V6<T>, x: T) {
    match *axis {
        Axis::RevUnit(a) => m[a] = m[a] + x,
        Axis::PrisUnit(a) => m[3 + a] = m[3 + a] + x,
        _ => {
            let s = s_times(axis, x);
            for e in 0..6 {
                m[e] = m[e] + s[e];
            }
        }
    }
}

/// `U = I^A S`: a column of `I^A` for a coordinate axis.
#[inline(always)]
fn ia_times_s<T: Real>(axis: &Axis, i: &Articulated<T>) -> V6<T> {
    match *axis {
        Axis::RevUnit(a) => {
            // (A e_a, B^T e_a): column a of A, row a of B.
            let col = sym_col(&i.a, a);
            [col[0], col[1], col[2], i.b[3 * a], i.b[3 * a + 1], i.b[3 * a + 2]]
        }
        Axis::PrisUnit(a) => {
            // (B e_a, C e_a): column a of B and of C.
            let col = sym_col(&i.c, a);
            [i.b[a], i.b[3 + a], i.b[6 + a], col[0], col[1], col[2]]
        }
        _ => articulated_mul(i, &s_times(axis, T::splat(1.0))),
    }
}

/// `v x (S x)` (the velocity-product acceleration `c`): for a coordinate
/// axis `e_a`, `w x e_a` and `v x e_a` are two components each.
#[inline(always)]
fn cross_s<T: Real>(axis: &Axis, v: &V6<T>, x: T) -> V6<T> {
    let z = k::<T>(0.0);
    let (w, vl) = ([v[0], v[1], v[2]], [v[3], v[4], v[5]]);
    // u x e_a: component (a+1) = u_(a+2), component (a+2) = -u_(a+1).
    let cross_unit = |u: &V3<T>, a: usize| {
        let mut o = [z; 3];
        o[(a + 1) % 3] = u[(a + 2) % 3] * x;
        o[(a + 2) % 3] = -(u[(a + 1) % 3] * x);
        o
    };
    match *axis {
        Axis::RevUnit(a) => {
            let (cw, cv) = (cross_unit(&w, a), cross_unit(&vl, a));
            [cw[0], cw[1], cw[2], cv[0], cv[1], cv[2]]
        }
        Axis::PrisUnit(a) => {
            let cv = cross_unit(&w, a);
            [z, z, z, cv[0], cv[1], cv[2]]
        }
        Axis::Rev(a) => {
            let sx: V3<T> = build(|e| T::splat(a[e]) * x);
            let (cw, cv) = (cross(&w, &sx), cross(&vl, &sx));
            [cw[0], cw[1], cw[2], cv[0], cv[1], cv[2]]
        }
        Axis::Pris(a) => {
            let sx: V3<T> = build(|e| T::splat(a[e]) * x);
            let cv = cross(&w, &sx);
            [z, z, z, cv[0], cv[1], cv[2]]
        }
    }
}

/// A motion vector in parent coordinates to child coordinates.
#[inline(always)]
fn motion_to_child<T: Real>(r: &Frame<'_, T>, p: &V3<T>, at_origin: bool, m: &V6<T>) -> V6<T> {
    let w = [m[0], m[1], m[2]];
    let wc = r.apply_t(&w);
    let v = [m[3], m[4], m[5]];
    let l = r.apply_t(&if at_origin { v } else { cross_sub(p, &w, &v) });
    [wc[0], wc[1], wc[2], l[0], l[1], l[2]]
}

/// A force vector in child coordinates to parent coordinates.
#[inline(always)]
fn force_to_parent<T: Real>(r: &Frame<'_, T>, p: &V3<T>, at_origin: bool, f: &V6<T>) -> V6<T> {
    let fl = r.apply(&[f[3], f[4], f[5]]);
    let rn = r.apply(&[f[0], f[1], f[2]]);
    let n = if at_origin { rn } else { cross_add(p, &fl, &rn) };
    [n[0], n[1], n[2], fl[0], fl[1], fl[2]]
}

/// `I m` of a rigid body (RBDA eq 2.63, about the frame origin): the
/// moment `ibar w + h x l` and the force `m l - h x w` of the motion
/// `m = [w; l]`.
#[inline(always)]
fn rigid_mul<T: Real>(b: &RigidInertia<T>, m: &V6<T>) -> (V3<T>, V3<T>) {
    let (w, vl) = ([m[0], m[1], m[2]], [m[3], m[4], m[5]]);
    let n = cross_add(&b.h, &vl, &sym_mul(&b.ibar, &w));
    let f = cross_sub(&b.h, &w, &[vl[0] * b.mass, vl[1] * b.mass, vl[2] * b.mass]);
    (n, f)
}

/// The bias force `v x* (I v)` of a rigid body.
#[inline(always)]
fn bias_force<T: Real>(b: &RigidInertia<T>, v: &V6<T>) -> V6<T> {
    let (w, vl) = ([v[0], v[1], v[2]], [v[3], v[4], v[5]]);
    let (n, f) = rigid_mul(b, v);
    let top = cross_add(&vl, &f, &cross(&w, &n));
    let bot = cross(&w, &f);
    [top[0], top[1], top[2], bot[0], bot[1], bot[2]]
}

/// Run `$body` with `$ax` bound to `$axis`, as a compile-time constant
/// for the coordinate axes of revolute joints (the common case), so the
/// sparse forms' indices are constants and the lane values stay in
/// registers; any other axis runs the general code.
macro_rules! by_axis {
    ($axis:expr, |$ax:ident| $body:block) => {
        match $axis {
            Axis::RevUnit(0) => {
                let $ax = Axis::RevUnit(0);
                $body
            }
            Axis::RevUnit(1) => {
                let $ax = Axis::RevUnit(1);
                $body
            }
            Axis::RevUnit(2) => {
                let $ax = Axis::RevUnit(2);
                $body
            }
            other => {
                let $ax = other;
                $body
            }
        }
    };
}

/// Forward dynamics by the articulated-body algorithm (RBDA table 7.1)
/// with a rotor inertia `armature[i]` on each joint, added to `D_i`:
/// `qdd = (M + diag(armature))^-1 (tau - C qd - G)` into `qdd`.
///
/// `bodies[i]` is body `i`'s inertia; every slice has [`Kinematics::dof`]
/// entries, `ws` is sized for them. Each of the three passes runs on
/// `simd`'s instruction set in a function of its own
/// ([`crate::simd::outlined`]): inlined into one RK4 stage they made a
/// function so large that building it took most of the crate's build
/// time; three calls per evaluation cost nothing beside the passes.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn aba<S: pulp::Simd, T: Real>(
    simd: S,
    kin: &Kinematics,
    bodies: &[RigidInertia<T>],
    ws: &mut TreeWork<T>,
    q: &[T],
    qd: &[T],
    tau: &[T],
    armature: Option<&[T]>,
    qdd: &mut [T],
) {
    let args = Aba {
        kin,
        bodies,
        ws,
        q,
        qd,
        tau,
        armature,
        qdd,
    };
    pulp::WithSimd::with_simd(args, simd)
}

/// The arguments of [`aba`], shared by its passes; as an operation, [`aba`]
/// itself (for [`crate::simd::Arch::dispatch`], which picks the level).
pub(crate) struct Aba<'a, T> {
    pub(crate) kin: &'a Kinematics,
    pub(crate) bodies: &'a [RigidInertia<T>],
    pub(crate) ws: &'a mut TreeWork<T>,
    pub(crate) q: &'a [T],
    pub(crate) qd: &'a [T],
    pub(crate) tau: &'a [T],
    pub(crate) armature: Option<&'a [T]>,
    pub(crate) qdd: &'a mut [T],
}

impl<T: Real> pulp::WithSimd for Aba<'_, T> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        let mut args = self;
        outlined(simd, Pass::<_, 0>(&mut args));
        outlined(simd, Pass::<_, 1>(&mut args));
        outlined(simd, Pass::<_, 2>(&mut args));
    }
}

/// Pass `P` of [`aba`] (0: placements and velocities, 1: articulated
/// inertias, joint by joint, 2: accelerations), as an operation [`outlined`] compiles for
/// an instruction set.
struct Pass<'b, 'a, T, const P: usize>(&'b mut Aba<'a, T>);

impl<T: Real, const P: usize> pulp::WithSimd for Pass<'_, '_, T, P> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        match P {
            0 => forward_pass(self.0),
            1 => backward_pass(simd, self.0),
            _ => acceleration_pass(self.0),
        }
    }
}

/// The coordinate-axis and general revolute joints' `(sin q, cos q)`,
/// in a loop of their own: they depend on `q` alone, and the recursions
/// after it wait on none of them.
#[inline(always)]
fn joint_sines<T: Real>(w: &mut [JointWork<T>], joints: &[JointKin], q: &[T]) {
    for ((wi, j), &q) in w.iter_mut().zip(joints).zip(q) {
        if matches!(j.axis, Axis::RevUnit(_) | Axis::Rev(_)) {
            let (s, c) = q.sin_cos();
            wi.sc = [s, c];
        }
    }
}

/// A joint's body velocity: the parent's `vp` (none at the root) in the
/// joint's frame plus `S qd`.
#[inline(always)]
fn joint_velocity<T: Real>(
    frame: &Frame<'_, T>,
    trans: &V3<T>,
    j: &JointKin,
    vp: Option<V6<T>>,
    qd: T,
) -> V6<T> {
    let vj = s_times(&frame.axis, qd);
    match vp {
        Some(vp) => {
            let vp = motion_to_child(frame, trans, j.at_origin, &vp);
            build(|e| vp[e] + vj[e])
        }
        None => vj,
    }
}

/// [`aba`]'s first pass: placements, velocities, `c_i`, `I^A_i = I_i`,
/// `p^A_i`.
#[inline(always)]
fn forward_pass<T: Real>(args: &mut Aba<'_, T>) {
    let n = args.kin.dof();
    // Every slice cut to n up front, so the loops below index without
    // bounds checks (only the parents' indices are checked).
    let joints = &args.kin.joints[..n];
    let (bodies, q, qd) = (&args.bodies[..n], &args.q[..n], &args.qd[..n]);
    let w = &mut args.ws.j[..n];
    joint_sines(w, joints, q);
    for i in 0..n {
        let j = &joints[i];
        by_axis!(j.axis, |ax| {
            let vp = j.parent.map(|pi| w[pi].v);
            let wi = &mut w[i];
            joint_pose(&ax, j, q[i], &mut wi.rot, &mut wi.trans, &wi.sc);
            let v = joint_velocity(&Frame::new(ax, j, &wi.rot, &wi.sc), &wi.trans, j, vp, qd[i]);
            wi.c = cross_s(&ax, &v, qd[i]);
            // (A parent's is set by its first child, `BackwardJoint`: in
            // the pass that adds to it, and not stored twice.)
            if j.leaf {
                set_articulated(&mut wi.ia, &bodies[i]);
            }
            wi.pa = bias_force(&bodies[i], &v);
            wi.v = v;
        });
    }
}

/// [`aba`]'s second pass: `U`, `D`, `u`; the articulated inertia and bias
/// to the parent (in place: `I^A_i` is not needed once `U` and `D` are
/// taken). Each joint in a function of its own, specialised for its axis
/// ([`BackwardJoint`]): the four specialisations in one function were
/// still the largest function of the crate's build.
#[inline(always)]
fn backward_pass<S: pulp::Simd, T: Real>(simd: S, args: &mut Aba<'_, T>) {
    // A function per axis and kind of `R0` ([`BackwardJoint`]).
    macro_rules! per_r0 {
        ($args:expr, $i:expr, $k:literal) => {
            match $args.kin.joints[$i].rot0 {
                Rot0::Identity => outlined(simd, BackwardJoint::<_, $k, 0, true>($args, $i)),
                Rot0::Quarter(0, _) => outlined(simd, BackwardJoint::<_, $k, 1, true>($args, $i)),
                Rot0::Quarter(1, _) => outlined(simd, BackwardJoint::<_, $k, 2, true>($args, $i)),
                Rot0::Quarter(_, _) => outlined(simd, BackwardJoint::<_, $k, 3, true>($args, $i)),
                _ => outlined(simd, BackwardJoint::<_, $k, 4, true>($args, $i)),
            }
        };
    }
    for i in (0..args.kin.dof()).rev() {
        let j = &args.kin.joints[i];
        // (A later child of a branch, one that adds to its parent's
        // articulated inertia, takes the general function.)
        if j.parent.is_some() && !j.first_child {
            outlined(simd, BackwardJoint::<_, 3, 4, false>(args, i));
            continue;
        }
        // So does every joint on the portable level (no AVX2): the same
        // operations, so the same bits, with the axis and `R0` matched at
        // run time. Its 20 specialisations, each four-lane value as four
        // scalars, were 40 % of the crate's machine code and of its build
        // (docs/performance.md, session 22).
        if S::IS_SCALAR {
            outlined(simd, BackwardJoint::<_, 3, 4, true>(args, i));
            continue;
        }
        match j.axis {
            Axis::RevUnit(0) => per_r0!(args, i, 0),
            Axis::RevUnit(1) => per_r0!(args, i, 1),
            Axis::RevUnit(2) => per_r0!(args, i, 2),
            _ => outlined(simd, BackwardJoint::<_, 3, 4, true>(args, i)),
        }
    }
}

/// Joint `.1` of [`backward_pass`], for a revolute joint about `e_K`
/// (`K < 3`) or any other joint (`K = 3`), whose `R0` is the identity (`R
/// = 0`), a quarter turn about `e_(R - 1)` (`R = 1, 2, 3`) or any other
/// (`R = 4`). Both known when the function is compiled, its code is one
/// straight line: a branch on `R0` inside it (a jump table) made LLVM
/// spill the articulated inertia across it.
struct BackwardJoint<'b, 'a, T, const K: usize, const R: usize, const FIRST: bool>(&'b mut Aba<'a, T>, usize);

impl<T: Real, const K: usize, const R: usize, const FIRST: bool> pulp::WithSimd
    for BackwardJoint<'_, '_, T, K, R, FIRST>
{
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let BackwardJoint(args, i) = self;
        let n = args.kin.dof();
        let j = args.kin.joints[i];
        let ax = if K < 3 { Axis::RevUnit(K) } else { j.axis };
        let rot0 = match (R, j.rot0) {
            (0, _) => Rot0::Identity,
            (1..=3, Rot0::Quarter(_, sigma)) => Rot0::Quarter(R - 1, sigma),
            (_, other) => other,
        };
        let j = &JointKin { rot0, ..j };
        let (head, tail) = args.ws.j[..n].split_at_mut(i);
        let w = &mut tail[0];
        let uu = ia_times_s(&ax, &w.ia);
        let d = s_dot(&ax, &uu) + args.armature.map_or(T::splat(0.0), |a| a[i]);
        let u = args.tau[i] - s_dot(&ax, &w.pa);
        (w.uu, w.d, w.u) = (uu, d, u);
        if let Some(pi) = j.parent {
            let ud: V6<T> = build(|e| uu[e] / d);
            // I^a = I^A - U U^T / D, a symmetric rank-1 update of the
            // blocks, into a local (I^A_i is not needed again: stored
            // back, it was stored and reloaded for nothing).
            let mut ia = w.ia;
            sym_rank1_sub(&mut ia.a, &uu[..3], &ud[..3]);
            for e in 0..9 {
                ia.b[e] = fnma(uu[e / 3], ud[3 + e % 3], ia.b[e]);
            }
            sym_rank1_sub(&mut ia.c, &uu[3..], &ud[3..]);
            let ia = &ia;
            // p^a = p^A + I^a c + U u / D
            let ic = articulated_mul(ia, &w.c);
            let pa: V6<T> = build(|e| fma(ud[e], u, w.pa[e] + ic[e]));
            let (r, p) = (&w.rot, &w.trans);
            let rotated = rotate_articulated(&ax, j, r, &w.sc, ia);
            let parent = &mut head[pi];
            if FIRST {
                // The parent's `I^A` from its body plus this child's share,
                // stored once: the same sum as set in the forward pass and
                // added to.
                let mut ia = articulated_of(&args.bodies[pi]);
                add_articulated_to_parent(p, j.at_origin, &rotated, &mut ia);
                parent.ia = ia;
            } else {
                add_articulated_to_parent(p, j.at_origin, &rotated, &mut parent.ia);
            }
            let fp = force_to_parent(&Frame::new(ax, j, r, &w.sc), p, j.at_origin, &pa);
            for e in 0..6 {
                parent.pa[e] = parent.pa[e] + fp[e];
            }
        }
    }
}

/// `s - u ud^T` for a symmetric 3x3 block `s` stored as its upper
/// triangle `[00, 01, 02, 11, 12, 22]` (the blocks of [`Articulated`]).
#[inline(always)]
fn sym_rank1_sub<T: Real>(s: &mut S3<T>, u: &[T], ud: &[T]) {
    for (k, (i, j)) in UPPER.into_iter().enumerate() {
        s[k] = fnma(u[i], ud[j], s[k]);
    }
}

/// [`aba`]'s last pass: the accelerations (gravity as the base
/// acceleration `-g`), `qdd`.
#[inline(always)]
fn acceleration_pass<T: Real>(args: &mut Aba<'_, T>) {
    let n = args.kin.dof();
    let joints = &args.kin.joints[..n];
    let qdd = &mut args.qdd[..n];
    let w = &mut args.ws.j[..n];
    let a0 = args.kin.base_acceleration();
    for i in 0..n {
        let j = &joints[i];
        by_axis!(j.axis, |ax| {
            let ap = match j.parent {
                Some(pi) => w[pi].a,
                None => a0,
            };
            let wi = &mut w[i];
            let frame = Frame::new(ax, j, &wi.rot, &wi.sc);
            let x = motion_to_child(&frame, &wi.trans, j.at_origin, &ap);
            let c = &wi.c;
            let mut a: V6<T> = build(|e| x[e] + c[e]);
            let uu = &wi.uu;
            let ua = fma(
                uu[5],
                a[5],
                fma(
                    uu[4],
                    a[4],
                    fma(uu[3], a[3], dot3(uu[0], a[0], uu[1], a[1], uu[2], a[2])),
                ),
            );
            let qi = (wi.u - ua) / wi.d;
            qdd[i] = qi;
            add_s(&ax, &mut a, qi);
            wi.a = a;
        });
    }
}

/// Inverse dynamics by RNEA (RBDA table 5.1, gravity as the base
/// acceleration `-g`) in the kernel's form, with the sparse joint axes
/// and placements of [`aba`]: `tau = M(q) qdd + C(q, qd) qd + G(q)`. The
/// same sums as [`super::Model::rnea`] up to rounding (tested against it
/// on every library robot); as an operation, for
/// [`crate::simd::Arch::dispatch`].
pub(crate) struct Rnea<'a, T> {
    pub(crate) kin: &'a Kinematics,
    pub(crate) bodies: &'a [RigidInertia<T>],
    pub(crate) ws: &'a mut TreeWork<T>,
    pub(crate) q: &'a [T],
    pub(crate) qd: &'a [T],
    pub(crate) qdd: &'a [T],
    pub(crate) tau: &'a mut [T],
}

impl<T: Real> pulp::WithSimd for Rnea<'_, T> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let n = self.kin.dof();
        let joints = &self.kin.joints[..n];
        let (bodies, q, qd, qdd) = (&self.bodies[..n], &self.q[..n], &self.qd[..n], &self.qdd[..n]);
        let tau = &mut self.tau[..n];
        let w = &mut self.ws.j[..n];
        let a0 = self.kin.base_acceleration();
        joint_sines(w, joints, q);
        // Outward: placements, velocities, accelerations and each body's
        // force `I a + v x* (I v)` (held in `pa`).
        for i in 0..n {
            let j = &joints[i];
            by_axis!(j.axis, |ax| {
                let (vp, ap) = match j.parent {
                    Some(pi) => (Some(w[pi].v), w[pi].a),
                    None => (None, a0),
                };
                let wi = &mut w[i];
                joint_pose(&ax, j, q[i], &mut wi.rot, &mut wi.trans, &wi.sc);
                let frame = Frame::new(ax, j, &wi.rot, &wi.sc);
                let v = joint_velocity(&frame, &wi.trans, j, vp, qd[i]);
                let x = motion_to_child(&frame, &wi.trans, j.at_origin, &ap);
                let c = cross_s(&ax, &v, qd[i]);
                let mut a: V6<T> = build(|e| x[e] + c[e]);
                add_s(&ax, &mut a, qdd[i]);
                let (m, f) = rigid_mul(&bodies[i], &a);
                let b = bias_force(&bodies[i], &v);
                wi.pa = [
                    m[0] + b[0],
                    m[1] + b[1],
                    m[2] + b[2],
                    f[0] + b[3],
                    f[1] + b[4],
                    f[2] + b[5],
                ];
                (wi.v, wi.a) = (v, a);
            });
        }
        // Inward: each joint's torque, its force added to the parent's.
        for i in (0..n).rev() {
            let j = &joints[i];
            by_axis!(j.axis, |ax| {
                let (head, tail) = w.split_at_mut(i);
                let wi = &tail[0];
                tau[i] = s_dot(&ax, &wi.pa);
                if let Some(pi) = j.parent {
                    let frame = Frame::new(ax, j, &wi.rot, &wi.sc);
                    let fp = force_to_parent(&frame, &wi.trans, j.at_origin, &wi.pa);
                    let parent = &mut head[pi];
                    for e in 0..6 {
                        parent.pa[e] = parent.pa[e] + fp[e];
                    }
                }
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::multibody::library;
    use crate::multibody::spatial::Pose;
    use nalgebra::{Matrix3, Vector3};

    /// Entries in `[-1, 1)`, different for each `seed`.
    fn entries<const N: usize>(seed: u64) -> [f64; N] {
        std::array::from_fn(|e| {
            let x = (seed * 131 + e as u64 * 7919).wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 11;
            2.0 * (x as f64 / (1u64 << 53) as f64) - 1.0
        })
    }

    fn quarter_matrix(k: usize, sigma: f64) -> [f64; 9] {
        let m = Pose::axis_rotation(&Vector3::ith(k, 1.0), sigma, 0.0);
        std::array::from_fn(|e| m[(e / 3, e % 3)])
    }

    /// The quarter turns' signed permutations equal the full products
    /// with the exact matrix `Q` ([`Pose::axis_rotation`] at sine `sigma`,
    /// cosine 0) exactly: each product entry is one term plus exact zeros.
    #[test]
    fn quarter_turns_equal_the_full_products() {
        for k in 0..3 {
            for sigma in [1.0, -1.0] {
                let q = quarter_matrix(k, sigma);
                for seed in 0..20 {
                    let x: V3<f64> = entries(seed);
                    assert_eq!(quarter(k, sigma, &x, false), mul(&q, &x), "k {k} sigma {sigma}");
                    assert_eq!(quarter(k, sigma, &x, true), mul_t(&q, &x), "k {k} sigma {sigma}");
                    let i = Articulated {
                        a: entries::<6>(seed + 100),
                        b: entries::<9>(seed + 200),
                        c: entries::<6>(seed + 300),
                    };
                    let got = quarter_rotate(k, sigma, &i);
                    assert_eq!(got.a, sym_rotate(&q, &i.a), "k {k} sigma {sigma}");
                    assert_eq!(got.b, full_rotate(&q, &i.b), "k {k} sigma {sigma}");
                    assert_eq!(got.c, sym_rotate(&q, &i.c), "k {k} sigma {sigma}");
                }
            }
        }
    }

    /// A factored joint frame applies `R0 Rk(q)` and its transpose (to
    /// rounding against nalgebra's product), for `R0` the identity and the
    /// quarter turns about each axis.
    #[test]
    fn factored_frames_apply_r0_rk() {
        let x: V3<f64> = [0.3, -1.2, 0.7];
        for k in 0..3 {
            for (rot0, r0) in [
                (Rot0::Identity, Matrix3::identity()),
                (
                    Rot0::Quarter(0, 1.0),
                    Pose::axis_rotation(&Vector3::x(), 1.0, 0.0),
                ),
                (
                    Rot0::Quarter(1, -1.0),
                    Pose::axis_rotation(&Vector3::y(), -1.0, 0.0),
                ),
                (
                    Rot0::Quarter(2, 1.0),
                    Pose::axis_rotation(&Vector3::z(), 1.0, 0.0),
                ),
            ] {
                let axis = Axis::RevUnit(k);
                assert!(Frame::<f64>::factored(&axis, &rot0));
                let q: f64 = 0.83;
                let sc = [q.sin(), q.cos()];
                let unused = [f64::NAN; 9];
                let f = Frame {
                    axis,
                    rot0,
                    r: &unused,
                    sc: &sc,
                };
                let r = r0 * Pose::axis_angle(&Vector3::ith(k, 1.0), q);
                let v = Vector3::from(x);
                let (want, want_t) = (r * v, r.transpose() * v);
                let (got, got_t) = (f.apply(&x), f.apply_t(&x));
                for e in 0..3 {
                    assert!((got[e] - want[e]).abs() < 1e-15, "k {k} {rot0:?}");
                    assert!((got_t[e] - want_t[e]).abs() < 1e-15, "k {k} {rot0:?}");
                }
            }
        }
    }

    /// The Panda's joint placements are read as exact quarter turns (its
    /// URDF's `rpy = +-pi/2`), so its kernel takes the factored forms.
    #[test]
    fn panda_placements_are_quarter_turns() {
        let kin = Kinematics::of(&library::panda().unwrap());
        let rot0: Vec<Rot0> = kin.joints.iter().map(|j| j.rot0).collect();
        assert_eq!(rot0[0], Rot0::Identity);
        for (i, r) in rot0.iter().enumerate().skip(1) {
            assert!(
                matches!(r, Rot0::Quarter(0, s) if s.abs() == 1.0),
                "joint {i}: {r:?}"
            );
        }
        assert!(kin
            .joints
            .iter()
            .all(|j| Frame::<f64>::factored(&j.axis, &j.rot0)));
    }
}
