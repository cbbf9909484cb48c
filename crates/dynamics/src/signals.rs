//! Time-only inputs of the loop: the reference `q_d(t)` (eqs 59-61) and the
//! disturbance sinusoids. They do not depend on the state, so a run
//! evaluates them once per RK4 node time (`t`, `t + h/2`, `t + h`) instead
//! of once per stage, and a batch can share them across samples.
//!
//! Each sinusoid `sin(w t + phi)` is advanced from node to node by the exact
//! rotation through `w h / 2` (two multiply-adds instead of a `sin_cos`),
//! and re-anchored with a direct `sin_cos` every [`ANCHOR_EVERY`] steps, so
//! the rounding drift stays below ~1e-13. Both use [`crate::trig::sin_cos`],
//! so the signals do not depend on the platform's libm.

use crate::disturbance::Disturbance;
use crate::real::Real;
use crate::trajectory::{RefSample, Trajectory};
use crate::V3;

/// Steps between direct evaluations of the sinusoids.
pub const ANCHOR_EVERY: usize = 256;

/// The reference and the disturbance terms at the three RK4 nodes of a step.
#[derive(Debug, Clone, Copy)]
pub struct Nodes {
    /// Reference at `t`, `t + h/2`, `t + h`.
    pub r: [RefSample; 3],
    /// Disturbance torque of the terms active in this step, **before**
    /// `disturbance.scale` (each run applies its own scale, so runs that
    /// differ only in the scale share these nodes), at the same times.
    pub tau_d: [V3; 3],
}

/// Generator of [`Nodes`] step after step. It depends on the trajectory,
/// the disturbance (but its scale), the step and the switch-on steps only,
/// which is what lets a batch share one generator across samples.
///
/// Every sinusoid is held in a row of four ([`Rotor`]): the reference's
/// term by term (joints 0-2 of term `i`, then a padding entry that stays
/// `sin 0 = 0` and weighs 0), then the disturbance's (one per term, shared
/// by the joints) four terms to a row, so the rotation and the joints'
/// sums are four-wide operations over rows of fixed size, in one loop
/// each; each joint still sums its terms in `Trajectory::sample`'s and
/// `Disturbance::torque`'s order, so the bits are the same.
#[derive(Debug, Clone)]
pub struct Signals {
    offset: [f64; 3],
    /// The sinusoids: rows `0..reference.len()` the reference's terms,
    /// the rest the disturbance's rows.
    rot: Vec<Rotor>,
    /// Each row of `rot`: frequency and phase (padding 0), for the
    /// re-anchoring.
    anchor: Vec<(Row, Row)>,
    reference: Vec<RefTerm>,
    disturbance: Vec<DistRow>,
    h: f64,
    /// The reference at the last node of the last step.
    last: RefSample,
    /// The disturbance at the last node of the last step.
    last_tau: V3,
}

/// One reference term for joints 0-2 and a padding entry, or four
/// disturbance terms.
type Row = [f64; 4];

/// Four sinusoids `sin(w t + phi)`: the current value `(s, c)` and the
/// half-step rotation `(sh, ch) = sin_cos(w h / 2)`. A padding entry of
/// `w = 0` starting at `(0, 1)` stays there, exactly.
#[derive(Debug, Clone, Copy)]
struct Rotor {
    s: Row,
    c: Row,
    sh: Row,
    ch: Row,
}

impl Rotor {
    fn new(w: &Row, h: f64) -> Self {
        let mut r = Rotor {
            s: [0.0; 4],
            c: [1.0; 4],
            sh: [0.0; 4],
            ch: [1.0; 4],
        };
        for (l, w) in w.iter().enumerate() {
            (r.sh[l], r.ch[l]) = Real::sin_cos(0.5 * w * h);
        }
        r
    }

    /// `(s, c) <- (s ch + c sh, c ch - s sh)`, the rotation through the
    /// half step, four-wide.
    #[inline(always)]
    fn rotate(&mut self) {
        for l in 0..4 {
            let (s0, c0) = (self.s[l], self.c[l]);
            self.s[l] = s0 * self.ch[l] + c0 * self.sh[l];
            self.c[l] = c0 * self.ch[l] - s0 * self.sh[l];
        }
    }
}

/// Reference term `i` of joints 0-2 (and the padding entry): `a`, `a w`,
/// `(a w) w` (the rounding of `Trajectory::sample`'s products).
#[derive(Debug, Clone, Copy)]
struct RefTerm {
    a: Row,
    aw: Row,
    aw2: Row,
}

/// Four disturbance terms (a row of [`Signals::rot`]): term `l`'s
/// amplitude per joint (`amp[l]`, padding 0) and switch-on step. A padding
/// term has amplitude 0 and `sin 0 = 0`, so it adds `+0`, which leaves
/// every sum as it is.
#[derive(Debug, Clone, Copy)]
struct DistRow {
    amp: [Row; 4],
    on_step: [usize; 4],
}

/// A reference sample's sums, four-wide: `q`, `qd`, `qdd` of joints 0-2
/// (and the padding entry).
struct RefSums {
    q: Row,
    qd: Row,
    qdd: Row,
}

impl RefSums {
    #[inline(always)]
    fn new(offset: &[f64; 3]) -> Self {
        Self {
            q: [offset[0], offset[1], offset[2], 0.0],
            qd: [0.0; 4],
            qdd: [0.0; 4],
        }
    }

    #[inline(always)]
    fn sample(&self) -> RefSample {
        let v = |r: &Row| V3::new(r[0], r[1], r[2]);
        RefSample {
            q: v(&self.q),
            qd: v(&self.qd),
            qdd: v(&self.qdd),
        }
    }
}

/// `acc + a b` (`acc - a b` if `minus`), the product and the sum each
/// rounded, on `simd`'s vectors (lanes a vector does not hold as `f64`).
#[inline(always)]
fn add_product<S: pulp::Simd>(simd: S, acc: &mut Row, a: &Row, b: &Row, minus: bool) {
    let (acc_v, acc_t) = S::as_mut_simd_f64s(acc);
    let ((a_v, a_t), (b_v, b_t)) = (S::as_simd_f64s(a), S::as_simd_f64s(b));
    for ((x, &a), &b) in acc_v.iter_mut().zip(a_v).zip(b_v) {
        let p = simd.mul_f64s(a, b);
        *x = if minus {
            simd.sub_f64s(*x, p)
        } else {
            simd.add_f64s(*x, p)
        };
    }
    for ((x, &a), &b) in acc_t.iter_mut().zip(a_t).zip(b_t) {
        *x = if minus { *x - a * b } else { *x + a * b };
    }
}

impl RefTerm {
    /// The term at `rot`'s current value, added to `r`, lane by lane
    /// (as vectors: left to LLVM, the padding lane made its vectorised
    /// sums shuffle halves of registers).
    #[inline(always)]
    fn add_to<S: pulp::Simd>(&self, simd: S, rot: &Rotor, r: &mut RefSums) {
        add_product(simd, &mut r.q, &self.a, &rot.s, false);
        add_product(simd, &mut r.qd, &self.aw, &rot.c, false);
        add_product(simd, &mut r.qdd, &self.aw2, &rot.s, true);
    }
}

impl DistRow {
    /// The row's terms active at step `n`, at `rot`'s current value, added
    /// to `tau` in term order. An inactive term adds `amp * 0 = +-0`, which
    /// leaves every sum as it is: a sum that starts at `+0` is never `-0`
    /// (the same bits as skipping the term, without a branch per term).
    #[inline(always)]
    fn add_to<S: pulp::Simd>(&self, simd: S, rot: &Rotor, n: usize, tau: &mut Row) {
        for l in 0..4 {
            let s = if n >= self.on_step[l] { rot.s[l] } else { 0.0 };
            add_product(simd, tau, &self.amp[l], &[s; 4], false);
        }
    }
}

impl Signals {
    /// For step `h`, anchored at `t = 0`; disturbance term `k` is active
    /// in the steps `n >= on_step[k]`.
    pub fn new(traj: &Trajectory, dist: &Disturbance, h: f64, on_step: Vec<usize>) -> Self {
        let k = traj.terms();
        // Entry (j, i) of a (3, K) field, row-major as the trajectory
        // stores it, as term i's row; padding 0.
        let row = |v: &[f64], i: usize| -> Row { [v[i], v[k + i], v[2 * k + i], 0.0] };
        let aw: Vec<f64> = traj
            .amplitude
            .iter()
            .zip(&traj.omega)
            .map(|(a, w)| a * w)
            .collect();
        let aw2: Vec<f64> = aw.iter().zip(&traj.omega).map(|(aw, w)| aw * w).collect();
        let reference = (0..k)
            .map(|i| RefTerm {
                a: row(&traj.amplitude, i),
                aw: row(&aw, i),
                aw2: row(&aw2, i),
            })
            .collect();
        let mut anchor: Vec<(Row, Row)> = (0..k)
            .map(|i| (row(&traj.omega, i), row(&traj.phase, i)))
            .collect();
        let mut disturbance = Vec::new();
        for first in (0..dist.terms()).step_by(4) {
            let mut d = DistRow {
                amp: [[0.0; 4]; 4],
                on_step: [0; 4],
            };
            let (mut w, mut phase) = ([0.0; 4], [0.0; 4]);
            for (l, k) in (first..dist.terms().min(first + 4)).enumerate() {
                let a = &dist.amplitude[3 * k..3 * k + 3];
                d.amp[l] = [a[0], a[1], a[2], 0.0];
                d.on_step[l] = on_step[k];
                (w[l], phase[l]) = (dist.omega[k], dist.phase[k]);
            }
            disturbance.push(d);
            anchor.push((w, phase));
        }
        let rot = anchor.iter().map(|(w, _)| Rotor::new(w, h)).collect();
        let mut s = Self {
            offset: traj.offset,
            rot,
            anchor,
            reference,
            disturbance,
            h,
            last: RefSample {
                q: V3::zeros(),
                qd: V3::zeros(),
                qdd: V3::zeros(),
            },
            last_tau: V3::zeros(),
        };
        s.anchor(0.0);
        s
    }

    fn anchor(&mut self, t: f64) {
        for (rot, (w, phase)) in self.rot.iter_mut().zip(&self.anchor) {
            for l in 0..4 {
                (rot.s[l], rot.c[l]) = Real::sin_cos(w[l] * t + phase[l]);
            }
        }
    }

    #[inline(always)]
    fn sample<S: pulp::Simd>(&self, simd: S, n: usize) -> (RefSample, V3) {
        let k = self.reference.len();
        let mut r = RefSums::new(&self.offset);
        for (t, rot) in self.reference.iter().zip(&self.rot[..k]) {
            t.add_to(simd, rot, &mut r);
        }
        (r.sample(), self.sample_disturbance(simd, n))
    }

    /// The terms active at step `n`, summed in term order, four-wide.
    #[inline(always)]
    fn sample_disturbance<S: pulp::Simd>(&self, simd: S, n: usize) -> V3 {
        let k = self.reference.len();
        let mut tau = [0.0; 4];
        for (d, rot) in self.disturbance.iter().zip(&self.rot[k..]) {
            d.add_to(simd, rot, n, &mut tau);
        }
        V3::new(tau[0], tau[1], tau[2])
    }

    #[inline(always)]
    fn rotate(&mut self) {
        for rot in &mut self.rot {
            rot.rotate();
        }
    }

    /// Whether a disturbance term switches on at step `n`.
    #[inline(always)]
    fn switches_at(&self, n: usize) -> bool {
        self.disturbance
            .iter()
            .any(|d| d.on_step.iter().fold(false, |any, &on| any | (on == n)))
    }

    /// The nodes of step `n` (whose start time is `n h`); leaves the
    /// generator at the start of step `n + 1`. Steps must be asked for in
    /// order.
    #[inline(always)]
    pub fn step(&mut self, n: usize) -> Nodes {
        self.step_on(pulp::Scalar::new(), n)
    }

    /// [`Signals::step`] on `simd`'s vectors (the same bits).
    #[inline(always)]
    fn step_on<S: pulp::Simd>(&mut self, simd: S, n: usize) -> Nodes {
        let (r0, d0) = if n % ANCHOR_EVERY == 0 {
            if n > 0 {
                self.anchor(n as f64 * self.h);
            }
            self.sample(simd, n)
        } else {
            // The sinusoids have not moved since the last node of step
            // n - 1, so its reference and disturbance are this step's
            // first node (bit for bit), unless a term switches on now.
            // (A padding term's step 0 never matches here: step 0 anchors.)
            let d0 = if self.switches_at(n) {
                self.sample_disturbance(simd, n)
            } else {
                self.last_tau
            };
            (self.last, d0)
        };
        self.rotate();
        let (r1, d1) = self.sample(simd, n);
        self.rotate();
        let (r2, d2) = self.sample(simd, n);
        self.last = r2;
        self.last_tau = d2;
        Nodes {
            r: [r0, r1, r2],
            tau_d: [d0, d1, d2],
        }
    }

    /// The reference and the unscaled disturbance at the current node,
    /// with the terms active at step `n` (after the last step: the signals
    /// at `t_final`, `n = n_steps`).
    pub fn current(&self, n: usize) -> (RefSample, V3) {
        self.sample(pulp::Scalar::new(), n)
    }
}

/// The nodes of the steps `steps` appended to `out`, as the operation
/// that [`crate::simd::Arch::dispatch`] compiles for each instruction set
/// (every call inlined but the re-anchoring, once per [`ANCHOR_EVERY`]
/// steps).
pub(crate) struct StepSignals<'a> {
    pub(crate) signals: &'a mut Signals,
    pub(crate) steps: std::ops::Range<usize>,
    pub(crate) out: &'a mut Vec<Nodes>,
}

impl pulp::WithSimd for StepSignals<'_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        for n in self.steps {
            self.out.push(self.signals.step_on(simd, n));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simd::{Arch, Level};

    /// A node's values as bits (so `-0` and `+0` differ).
    fn node_bits(nodes: &Nodes) -> Vec<u64> {
        let rows = nodes.r.iter().flat_map(|r| [r.q, r.qd, r.qdd]);
        rows.chain(nodes.tau_d)
            .flat_map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
            .collect()
    }

    /// The block generator (`StepSignals`, the sums on the level's
    /// vectors) gives `Signals::step`'s bits (the same sums on
    /// `pulp::Scalar`) on every level the machine has, through the
    /// re-anchoring steps, with two rows of disturbance terms (five, two
    /// switching on between anchors).
    #[test]
    fn every_level_generates_the_portable_bits() {
        let traj = Trajectory::default();
        let dist = Disturbance {
            scale: 1.0,
            t_on: vec![0.0; 5],
            amplitude: (0..15).map(|i| 0.5 + 0.25 * i as f64).collect(),
            omega: vec![1.0, 3.0, 5.0, 7.0, 2.5],
            phase: vec![0.0, 0.3, -0.2, 1.0, 0.5],
        };
        let (h, on, n_steps) = (1e-4, vec![0, 300, 0, 513, 700], 1100);
        let mut portable = Signals::new(&traj, &dist, h, on.clone());
        let expect: Vec<Vec<u64>> = (0..n_steps).map(|n| node_bits(&portable.step(n))).collect();
        for level in Level::ALL {
            let Some(arch) = Arch::of(level) else { continue };
            let mut sig = Signals::new(&traj, &dist, h, on.clone());
            let mut got = Vec::new();
            for n0 in (0..n_steps).step_by(64) {
                arch.dispatch(StepSignals {
                    signals: &mut sig,
                    steps: n0..(n0 + 64).min(n_steps),
                    out: &mut got,
                });
            }
            assert_eq!(got.len(), n_steps);
            for (n, (nodes, want)) in got.iter().zip(&expect).enumerate() {
                assert_eq!(&node_bits(nodes), want, "{} step {n}", level.as_str());
            }
        }
    }

    /// The disturbance a step reads: at the re-anchoring steps, where the
    /// sinusoids are evaluated directly, node 0 is `Disturbance::torque`
    /// (written apart, term by term with a branch) bit for bit; and a term
    /// switching on between anchors (step 300) gives, from that step on,
    /// the bits of the same term on from the start, and before it those of
    /// the term never on (so neither the reused node 0 nor the masked sum
    /// of inactive terms changes a bit).
    #[test]
    fn switch_on_steps_and_anchors_give_the_direct_disturbance() {
        let traj = Trajectory::default();
        let dist = Disturbance::default();
        let h = 1e-4;
        let on = vec![0, 300, 513];
        let mut sig = Signals::new(&traj, &dist, h, on.clone());
        let mut from_start = Signals::new(&traj, &dist, h, vec![0, 0, 513]);
        let mut never = Signals::new(&traj, &dist, h, vec![0, usize::MAX, 513]);
        let bits = |v: &V3| v.map(f64::to_bits);
        for n in 0..1200 {
            let (a, b, c) = (sig.step(n), from_start.step(n), never.step(n));
            let other = if n >= 300 { &b } else { &c };
            for node in 0..3 {
                assert_eq!(
                    bits(&a.tau_d[node]),
                    bits(&other.tau_d[node]),
                    "step {n} node {node}"
                );
            }
            if n % ANCHOR_EVERY == 0 {
                let t = n as f64 * h;
                let direct = dist.torque(t, |k| n >= on[k]);
                assert_eq!(bits(&a.tau_d[0]), bits(&direct), "anchor step {n}");
            }
        }
    }

    /// Five disturbance terms (two rows of four, three padding entries),
    /// one of them negative and switching on between anchors: at every
    /// anchor step node 0 is `Disturbance::torque` bit for bit (the padding
    /// adds `+0`, which changes no sum), and every node is within the
    /// rotation's drift of it.
    #[test]
    fn padded_rows_give_the_direct_disturbance() {
        let traj = Trajectory::default();
        let dist = Disturbance {
            scale: 1.0,
            t_on: vec![0.0, 0.0, 0.03, 0.0, 0.05],
            amplitude: vec![
                3.0, -1.0, 0.5, 5.0, 5.0, 5.0, -4.0, 2.0, 1e-3, 0.7, -0.2, 0.0, -2.5, 1.5, 3.5,
            ],
            omega: vec![1.0, 3.0, 5.0, 11.0, 0.3],
            phase: vec![0.0, 0.4, -1.0, 2.0, 0.1],
        };
        let h = 1e-4;
        let on: Vec<usize> = vec![0, 0, 300, 0, 500];
        let mut sig = Signals::new(&traj, &dist, h, on.clone());
        let bits = |v: &V3| v.map(f64::to_bits);
        for n in 0..1500 {
            let nodes = sig.step(n);
            for (node, dt) in [0.0, 0.5, 1.0].iter().enumerate() {
                let t = (n as f64 + dt) * h;
                let direct = dist.torque(t, |k| n >= on[k]);
                let dev = (nodes.tau_d[node] - direct).abs().max();
                assert!(dev < 1e-12, "step {n} node {node}: {dev:e}");
            }
            if n % ANCHOR_EVERY == 0 {
                let direct = dist.torque(n as f64 * h, |k| n >= on[k]);
                assert_eq!(bits(&nodes.tau_d[0]), bits(&direct), "anchor step {n}");
            }
        }
    }

    #[test]
    fn rotation_matches_direct_evaluation() {
        let traj = Trajectory::default();
        let dist = Disturbance::default();
        let h = 1e-4;
        let mut sig = Signals::new(&traj, &dist, h, vec![0; dist.terms()]);
        let mut worst: f64 = 0.0;
        for n in 0..5000 {
            let nodes = sig.step(n);
            for (i, dt) in [0.0, 0.5, 1.0].iter().enumerate() {
                let t = (n as f64 + dt) * h;
                let exact = traj.sample(t);
                let d = dist.torque(t, |_| true);
                worst = worst
                    .max((nodes.r[i].q - exact.q).abs().max())
                    .max((nodes.r[i].qdd - exact.qdd).abs().max() / 10.0)
                    .max((nodes.tau_d[i] - d).abs().max() / 10.0);
            }
        }
        assert!(worst < 1e-12, "worst deviation {worst:e}");
    }
}
