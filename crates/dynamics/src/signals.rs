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
/// The reference's sinusoids are held term by term, four to a row (joints
/// 0-2 of term `i`, then a padding entry that stays `sin 0 = 0` and
/// weighs 0), so the rotation and the three joints' sums are four-wide
/// operations; each joint still sums its terms in `Trajectory::sample`'s
/// order, so the bits are the same. The disturbance's sinusoids (one per
/// term, shared by the joints) are four to a row too. Each term's values
/// sit together in one struct (`RefTerm`, `DistTerm`), so a loop over the
/// terms has one length to check.
#[derive(Debug, Clone)]
pub struct Signals {
    offset: [f64; 3],
    reference: Vec<RefTerm>,
    disturbance: Vec<DistTerm>,
    // The disturbance's sinusoids four to a row: term k's is entry
    // `k % 4` of `dist_rot[k / 4]`.
    dist_rot: Vec<Rotor>,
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
/// `(a w) w` (the rounding of `Trajectory::sample`'s products), frequency,
/// phase and its sinusoids.
#[derive(Debug, Clone, Copy)]
struct RefTerm {
    a: Row,
    aw: Row,
    aw2: Row,
    w: Row,
    phase: Row,
    rot: Rotor,
}

/// Disturbance term `k`: amplitude per joint (a row of 4, padding 0, as
/// the reference's), switch-on step, frequency and phase.
#[derive(Debug, Clone, Copy)]
struct DistTerm {
    amp: Row,
    on_step: usize,
    w: f64,
    phase: f64,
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
            .map(|i| {
                let w = row(&traj.omega, i);
                RefTerm {
                    a: row(&traj.amplitude, i),
                    aw: row(&aw, i),
                    aw2: row(&aw2, i),
                    w,
                    phase: row(&traj.phase, i),
                    rot: Rotor::new(&w, h),
                }
            })
            .collect();
        let disturbance: Vec<DistTerm> = (0..dist.terms())
            .map(|k| DistTerm {
                amp: [
                    dist.amplitude[3 * k],
                    dist.amplitude[3 * k + 1],
                    dist.amplitude[3 * k + 2],
                    0.0,
                ],
                on_step: on_step[k],
                w: dist.omega[k],
                phase: dist.phase[k],
            })
            .collect();
        // The disturbance's frequencies four to a row, padding 0.
        let dist_rot = disturbance
            .chunks(4)
            .map(|terms| {
                let mut row = [0.0; 4];
                for (r, d) in row.iter_mut().zip(terms) {
                    *r = d.w;
                }
                Rotor::new(&row, h)
            })
            .collect();
        let mut s = Self {
            offset: traj.offset,
            reference,
            disturbance,
            dist_rot,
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
        for term in &mut self.reference {
            for l in 0..4 {
                (term.rot.s[l], term.rot.c[l]) = Real::sin_cos(term.w[l] * t + term.phase[l]);
            }
        }
        for (k, d) in self.disturbance.iter().enumerate() {
            let rot = &mut self.dist_rot[k / 4];
            (rot.s[k % 4], rot.c[k % 4]) = Real::sin_cos(d.w * t + d.phase);
        }
    }

    #[inline(always)]
    fn rotate(&mut self) {
        for term in &mut self.reference {
            term.rot.rotate();
        }
        for rot in &mut self.dist_rot {
            rot.rotate();
        }
    }

    #[inline(always)]
    fn sample(&self, n: usize) -> (RefSample, V3) {
        (self.sample_reference(), self.sample_disturbance(n))
    }

    #[inline(always)]
    fn sample_reference(&self) -> RefSample {
        let mut q = [self.offset[0], self.offset[1], self.offset[2], 0.0];
        let mut qd = [0.0; 4];
        let mut qdd = [0.0; 4];
        for t in &self.reference {
            for l in 0..4 {
                q[l] += t.a[l] * t.rot.s[l];
                qd[l] += t.aw[l] * t.rot.c[l];
                qdd[l] -= t.aw2[l] * t.rot.s[l];
            }
        }
        RefSample {
            q: V3::new(q[0], q[1], q[2]),
            qd: V3::new(qd[0], qd[1], qd[2]),
            qdd: V3::new(qdd[0], qdd[1], qdd[2]),
        }
    }

    /// The terms active at step `n`, summed in term order, four-wide. An
    /// inactive term adds `amp * 0 = +-0`, which leaves every sum as it is:
    /// a sum that starts at `+0` is never `-0` (the same bits as skipping
    /// the term, without a branch per term).
    #[inline(always)]
    fn sample_disturbance(&self, n: usize) -> V3 {
        let mut tau = [0.0; 4];
        for (terms, rot) in self.disturbance.chunks(4).zip(&self.dist_rot) {
            for (d, &s) in terms.iter().zip(&rot.s) {
                let s = if n >= d.on_step { s } else { 0.0 };
                for (tau, a) in tau.iter_mut().zip(&d.amp) {
                    *tau += a * s;
                }
            }
        }
        V3::new(tau[0], tau[1], tau[2])
    }

    /// The nodes of step `n` (whose start time is `n h`); leaves the
    /// generator at the start of step `n + 1`. Steps must be asked for in
    /// order.
    #[inline(always)]
    pub fn step(&mut self, n: usize) -> Nodes {
        let (r0, d0) = if n % ANCHOR_EVERY == 0 {
            if n > 0 {
                self.anchor(n as f64 * self.h);
            }
            self.sample(n)
        } else {
            // The sinusoids have not moved since the last node of step
            // n - 1, so its reference and disturbance are this step's
            // first node (bit for bit), unless a term switches on now.
            let d0 = if self.disturbance.iter().any(|d| d.on_step == n) {
                self.sample_disturbance(n)
            } else {
                self.last_tau
            };
            (self.last, d0)
        };
        self.rotate();
        let (r1, d1) = self.sample(n);
        self.rotate();
        let (r2, d2) = self.sample(n);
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
        self.sample(n)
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
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        for n in self.steps {
            self.out.push(self.signals.step(n));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
