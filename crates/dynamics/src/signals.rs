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

/// Coefficients of one reference term: `a`, `a w`, `a w^2`, computed in
/// the order of [`Trajectory::sample`] (`(a w) c`, `((a w) w) s`), so the
/// products round the same way.
#[derive(Debug, Clone, Copy)]
struct RefCoef {
    joint: usize,
    a: f64,
    aw: f64,
    aw2: f64,
}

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
#[derive(Debug, Clone)]
pub struct Signals {
    offset: V3,
    ref_coef: Vec<RefCoef>,
    ref_terms: Vec<Term>,
    dist_amp: Vec<V3>,
    dist_terms: Vec<Term>,
    on_step: Vec<usize>,
    h: f64,
    /// The reference at the last node of the last step.
    last: RefSample,
}

impl Signals {
    /// For step `h`, anchored at `t = 0`; disturbance term `k` is active
    /// in the steps `n >= on_step[k]`.
    pub fn new(traj: &Trajectory, dist: &Disturbance, h: f64, on_step: Vec<usize>) -> Self {
        let k = traj.terms();
        let ref_coef = (0..traj.amplitude.len())
            .map(|i| {
                let (a, w) = (traj.amplitude[i], traj.omega[i]);
                RefCoef {
                    joint: i / k.max(1),
                    a,
                    aw: a * w,
                    aw2: a * w * w,
                }
            })
            .collect();
        let ref_terms = (0..traj.amplitude.len())
            .map(|i| Term::new(traj.omega[i], traj.phase[i], h))
            .collect();
        let dist_amp = (0..dist.terms())
            .map(|k| {
                V3::new(
                    dist.amplitude[3 * k],
                    dist.amplitude[3 * k + 1],
                    dist.amplitude[3 * k + 2],
                )
            })
            .collect();
        let dist_terms = (0..dist.terms())
            .map(|k| Term::new(dist.omega[k], dist.phase[k], h))
            .collect();
        let mut s = Self {
            offset: V3::from(traj.offset),
            ref_coef,
            ref_terms,
            dist_amp,
            dist_terms,
            on_step,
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
        for term in self.ref_terms.iter_mut().chain(self.dist_terms.iter_mut()) {
            term.anchor(t);
        }
    }

    #[inline]
    fn sample(&self, n: usize) -> (RefSample, V3) {
        (self.sample_reference(), self.sample_disturbance(n))
    }

    #[inline]
    fn sample_reference(&self) -> RefSample {
        let mut q = <[f64; 3]>::from(self.offset);
        let mut qd = [0.0; 3];
        let mut qdd = [0.0; 3];
        for (c, term) in self.ref_coef.iter().zip(&self.ref_terms) {
            let j = c.joint.min(2);
            q[j] += c.a * term.s;
            qd[j] += c.aw * term.c;
            qdd[j] -= c.aw2 * term.s;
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
        for ((amp, term), &on) in self.dist_amp.iter().zip(&self.dist_terms).zip(&self.on_step) {
            if n >= on {
                tau += amp * term.s;
            }
        }
        tau
    }

    fn rotate(&mut self) {
        for term in self.ref_terms.iter_mut().chain(self.dist_terms.iter_mut()) {
            term.rotate();
        }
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
