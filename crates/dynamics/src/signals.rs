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
/// Every sinusoid (the reference's `3 K` terms, then the disturbance's)
/// is one entry of the structure-of-arrays fields below, so the rotation
/// is one vectorisable loop.
#[derive(Debug, Clone)]
pub struct Signals {
    offset: [f64; 3],
    /// Reference terms per joint, K.
    k: usize,
    // Reference coefficients `a`, `a w`, `(a w) w` (the rounding of
    // `Trajectory::sample`'s products).
    a: Vec<f64>,
    aw: Vec<f64>,
    aw2: Vec<f64>,
    dist_amp: Vec<V3>,
    on_step: Vec<usize>,
    // Every sinusoid: frequency, phase, half-step rotation, current value.
    w: Vec<f64>,
    phase: Vec<f64>,
    sh: Vec<f64>,
    ch: Vec<f64>,
    s: Vec<f64>,
    c: Vec<f64>,
    h: f64,
    /// The reference at the last node of the last step.
    last: RefSample,
}

impl Signals {
    /// For step `h`, anchored at `t = 0`; disturbance term `k` is active
    /// in the steps `n >= on_step[k]`.
    pub fn new(traj: &Trajectory, dist: &Disturbance, h: f64, on_step: Vec<usize>) -> Self {
        let a = traj.amplitude.clone();
        let aw: Vec<f64> = a.iter().zip(&traj.omega).map(|(a, w)| a * w).collect();
        let aw2 = aw.iter().zip(&traj.omega).map(|(aw, w)| aw * w).collect();
        let dist_amp = (0..dist.terms())
            .map(|k| {
                V3::new(
                    dist.amplitude[3 * k],
                    dist.amplitude[3 * k + 1],
                    dist.amplitude[3 * k + 2],
                )
            })
            .collect();
        let w: Vec<f64> = traj.omega.iter().chain(&dist.omega).copied().collect();
        let (sh, ch) = w.iter().map(|w| Real::sin_cos(0.5 * w * h)).unzip();
        let n = w.len();
        let mut s = Self {
            offset: traj.offset,
            k: traj.terms(),
            a,
            aw,
            aw2,
            dist_amp,
            on_step,
            phase: traj.phase.iter().chain(&dist.phase).copied().collect(),
            w,
            sh,
            ch,
            s: vec![0.0; n],
            c: vec![1.0; n],
            h,
            last: RefSample {
                q: V3::zeros(),
                qd: V3::zeros(),
                qdd: V3::zeros(),
            },
        };
        s.anchor(0.0);
        s
    }

    fn anchor(&mut self, t: f64) {
        for i in 0..self.w.len() {
            (self.s[i], self.c[i]) = Real::sin_cos(self.w[i] * t + self.phase[i]);
        }
    }

    #[inline]
    fn rotate(&mut self) {
        // Equal-length slices up front: the loop has no bounds checks and
        // vectorises (the iterator chain it replaces did neither).
        let n = self.w.len();
        let (s, c) = (&mut self.s[..n], &mut self.c[..n]);
        let (sh, ch) = (&self.sh[..n], &self.ch[..n]);
        for i in 0..n {
            let (s0, c0) = (s[i], c[i]);
            s[i] = s0 * ch[i] + c0 * sh[i];
            c[i] = c0 * ch[i] - s0 * sh[i];
        }
    }

    #[inline]
    fn sample(&self, n: usize) -> (RefSample, V3) {
        (self.sample_reference(), self.sample_disturbance(n))
    }

    #[inline]
    fn sample_reference(&self) -> RefSample {
        let mut q = self.offset;
        let mut qd = [0.0; 3];
        let mut qdd = [0.0; 3];
        // The reference's 3 K terms are the first entries of every field
        // (`Trajectory::validate` holds K equal for all of them); summed
        // in the order of `Trajectory::sample`, so the bits are its.
        let k = self.k;
        let m = 3 * k;
        let (a, aw, aw2) = (&self.a[..m], &self.aw[..m], &self.aw2[..m]);
        let (s, c) = (&self.s[..m], &self.c[..m]);
        for j in 0..3 {
            for i in j * k..(j + 1) * k {
                q[j] += a[i] * s[i];
                qd[j] += aw[i] * c[i];
                qdd[j] -= aw2[i] * s[i];
            }
        }
        RefSample {
            q: q.into(),
            qd: qd.into(),
            qdd: qdd.into(),
        }
    }

    #[inline]
    fn sample_disturbance(&self, n: usize) -> V3 {
        let mut tau = V3::zeros();
        let s = &self.s[3 * self.k.min(self.a.len() / 3)..];
        for ((amp, s), &on) in self.dist_amp.iter().zip(s).zip(&self.on_step) {
            if n >= on {
                tau += amp * *s;
            }
        }
        tau
    }

    /// The nodes of step `n` (whose start time is `n h`); leaves the
    /// generator at the start of step `n + 1`. Steps must be asked for in
    /// order.
    #[inline]
    pub fn step(&mut self, n: usize) -> Nodes {
        let (r0, d0) = if n % ANCHOR_EVERY == 0 {
            if n > 0 {
                self.anchor(n as f64 * self.h);
            }
            self.sample(n)
        } else {
            // The sinusoids have not moved since the last node of step
            // n - 1, so its reference is this step's first node (bit for
            // bit); the disturbance is resampled, a term may switch on.
            (self.last, self.sample_disturbance(n))
        };
        self.rotate();
        let (r1, d1) = self.sample(n);
        self.rotate();
        let (r2, d2) = self.sample(n);
        self.last = r2;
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

#[cfg(test)]
mod tests {
    use super::*;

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
