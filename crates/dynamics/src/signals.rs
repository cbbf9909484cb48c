//! Time-only inputs of the loop: the reference `q_d(t)` (eqs 59-61) and the
//! disturbance sinusoids. They do not depend on the state, so a run
//! evaluates them once per RK4 node time (`t`, `t + h/2`, `t + h`) instead
//! of once per stage, and a batch can share them across samples.
//!
//! Each sinusoid `sin(w t + phi)` is advanced from node to node by the exact
//! rotation through `w h / 2` (two multiply-adds instead of a `sin_cos`),
//! and re-anchored with a direct `sin_cos` every [`ANCHOR_EVERY`] steps, so
//! the rounding drift stays below ~1e-13.

use crate::disturbance::Disturbance;
use crate::trajectory::{RefSample, Trajectory};
use crate::V3;

/// Steps between direct evaluations of the sinusoids.
pub const ANCHOR_EVERY: usize = 256;

#[derive(Debug, Clone, Copy)]
struct Term {
    w: f64,
    phase: f64,
    // sin/cos of the half-step rotation
    sh: f64,
    ch: f64,
    // sin/cos at the current node
    s: f64,
    c: f64,
}

impl Term {
    fn new(w: f64, phase: f64, h: f64) -> Self {
        let (sh, ch) = (0.5 * w * h).sin_cos();
        Self {
            w,
            phase,
            sh,
            ch,
            s: 0.0,
            c: 1.0,
        }
    }
    #[inline]
    fn anchor(&mut self, t: f64) {
        (self.s, self.c) = (self.w * t + self.phase).sin_cos();
    }
    #[inline]
    fn rotate(&mut self) {
        let (s, c) = (self.s, self.c);
        self.s = s * self.ch + c * self.sh;
        self.c = c * self.ch - s * self.sh;
    }
}

/// The reference and the disturbance terms at the three RK4 nodes of a step.
#[derive(Debug, Clone, Copy)]
pub struct Nodes {
    /// Reference at `t`, `t + h/2`, `t + h`.
    pub r: [RefSample; 3],
    /// Disturbance torque (terms active in this step) at the same times.
    pub tau_d: [V3; 3],
}

/// Generator of [`Nodes`] step after step.
#[derive(Debug, Clone)]
pub struct Signals<'a> {
    traj: &'a Trajectory,
    dist: &'a Disturbance,
    traj_terms: Vec<Term>,
    dist_terms: Vec<Term>,
    h: f64,
}

impl<'a> Signals<'a> {
    /// For step `h`, anchored at `t = 0`.
    pub fn new(traj: &'a Trajectory, dist: &'a Disturbance, h: f64) -> Self {
        let traj_terms = (0..traj.amplitude.len())
            .map(|i| Term::new(traj.omega[i], traj.phase[i], h))
            .collect();
        let dist_terms = (0..dist.terms())
            .map(|k| Term::new(dist.omega[k], dist.phase[k], h))
            .collect();
        let mut s = Self {
            traj,
            dist,
            traj_terms,
            dist_terms,
            h,
        };
        s.anchor(0.0);
        s
    }

    fn anchor(&mut self, t: f64) {
        for term in self.traj_terms.iter_mut().chain(self.dist_terms.iter_mut()) {
            term.anchor(t);
        }
    }

    fn sample(&self, active: &dyn Fn(usize) -> bool) -> (RefSample, V3) {
        let tr = self.traj;
        let k = tr.terms();
        let mut r = RefSample {
            q: V3::from(tr.offset),
            qd: V3::zeros(),
            qdd: V3::zeros(),
        };
        for j in 0..3 {
            for i in j * k..(j + 1) * k {
                let (a, term) = (tr.amplitude[i], &self.traj_terms[i]);
                r.q[j] += a * term.s;
                r.qd[j] += a * term.w * term.c;
                r.qdd[j] -= a * term.w * term.w * term.s;
            }
        }
        let d = self.dist;
        let mut tau = V3::zeros();
        for (kk, term) in self.dist_terms.iter().enumerate() {
            if active(kk) {
                tau += V3::new(
                    d.amplitude[3 * kk],
                    d.amplitude[3 * kk + 1],
                    d.amplitude[3 * kk + 2],
                ) * term.s;
            }
        }
        (r, tau * d.scale)
    }

    fn rotate(&mut self) {
        for term in self.traj_terms.iter_mut().chain(self.dist_terms.iter_mut()) {
            term.rotate();
        }
    }

    /// The nodes of step `n` (whose start time is `n h`), with the
    /// disturbance terms for which `active(k)`; leaves the generator at the
    /// start of step `n + 1`. Steps must be asked for in order.
    #[inline]
    pub fn step(&mut self, n: usize, active: &dyn Fn(usize) -> bool) -> Nodes {
        if n % ANCHOR_EVERY == 0 && n > 0 {
            self.anchor(n as f64 * self.h);
        }
        let (r0, d0) = self.sample(active);
        self.rotate();
        let (r1, d1) = self.sample(active);
        self.rotate();
        let (r2, d2) = self.sample(active);
        Nodes {
            r: [r0, r1, r2],
            tau_d: [d0, d1, d2],
        }
    }

    /// The reference and disturbance at the current node (the start of
    /// the next step, or `t_final` after the last).
    pub fn current(&self, active: &dyn Fn(usize) -> bool) -> (RefSample, V3) {
        self.sample(active)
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
        let mut sig = Signals::new(&traj, &dist, h);
        let mut worst: f64 = 0.0;
        for n in 0..5000 {
            let nodes = sig.step(n, &|_| true);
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
