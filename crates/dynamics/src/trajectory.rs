//! Reference trajectory: per joint `q_d,j(t) = offset_j + sum_k a_jk sin(w_jk t + phi_jk)`
//! with analytic first and second derivatives. The paper's eqs 59-61 are
//! the default ([`Trajectory::default`]).

use serde::{Deserialize, Serialize};

use crate::error::{Range, Result};
use crate::real::Real;
use crate::V3;

/// A sum of sinusoids per joint, stored row-major as (joint, term).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Trajectory {
    /// Constant offset per joint, rad.
    pub offset: [f64; 3],
    /// Amplitudes `a_jk`, rad, shape (3, K).
    pub amplitude: Vec<f64>,
    /// Angular frequencies `w_jk`, rad/s, shape (3, K).
    pub omega: Vec<f64>,
    /// Phases `phi_jk`, rad, shape (3, K).
    pub phase: Vec<f64>,
}

/// `q_d`, `qd_d`, `qdd_d` at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefSample {
    /// Desired position.
    pub q: V3,
    /// Desired velocity.
    pub qd: V3,
    /// Desired acceleration.
    pub qdd: V3,
}

impl Default for Trajectory {
    /// Eqs 59-61, with `cos(x)` written `sin(x + pi/2)`.
    fn default() -> Self {
        let h = std::f64::consts::FRAC_PI_2;
        Self {
            offset: [0.3, 0.4, 0.1],
            amplitude: vec![0.1, 0.3, 0.2, 0.1, 0.3, 0.2, 0.1, 0.2, 0.3],
            omega: vec![1.0, 2.0, 3.0, 1.0, 3.0, 4.0, 1.0, 2.0, 3.0],
            phase: vec![0.0, 0.0, 0.0, h, h, h, 0.0, h, 0.0],
        }
    }
}

impl Trajectory {
    /// Number of sinusoidal terms per joint, K.
    pub fn terms(&self) -> usize {
        self.amplitude.len() / 3
    }

    /// Check shapes agree and every value is finite.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        crate::error::check_terms(
            prefix,
            &[
                ("amplitude", self.amplitude.len(), 3, "(3, K)"),
                ("omega", self.omega.len(), 3, "(3, K)"),
                ("phase", self.phase.len(), 3, "(3, K)"),
            ],
        )?;
        for (name, v) in [
            ("amplitude", &self.amplitude),
            ("omega", &self.omega),
            ("phase", &self.phase),
        ] {
            Range::Finite.check_all(format_args!("{prefix}.{name}"), v)?;
        }
        Range::Finite.check_all(format_args!("{prefix}.offset"), &self.offset)
    }

    /// Position, velocity and acceleration at `t`.
    #[inline(always)]
    pub fn sample(&self, t: f64) -> RefSample {
        let k = self.terms();
        let mut out = RefSample {
            q: V3::from(self.offset),
            qd: V3::zeros(),
            qdd: V3::zeros(),
        };
        for j in 0..3 {
            for i in j * k..(j + 1) * k {
                let (a, w) = (self.amplitude[i], self.omega[i]);
                let (s, c) = Real::sin_cos(w * t + self.phase[i]);
                out.q[j] += a * s;
                out.qd[j] += a * w * c;
                out.qdd[j] -= a * w * w * s;
            }
        }
        out
    }

    /// The third derivative of `q_d` at `t`: `-sum_k a w^3 cos(w t + phi)`
    /// per joint (for the conditions of eqs 29-33, which need `qddd_d`).
    pub fn jerk(&self, t: f64) -> V3 {
        let k = self.terms();
        let mut out = V3::zeros();
        for j in 0..3 {
            for i in j * k..(j + 1) * k {
                let (a, w) = (self.amplitude[i], self.omega[i]);
                out[j] -= a * w * w * w * Real::sin_cos(w * t + self.phase[i]).1;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_values_and_derivatives() {
        let tr = Trajectory::default();
        let t = 0.7_f64;
        let r = tr.sample(t);
        // Eqs 59-61 written out.
        let q1 = 0.3 + 0.1 * t.sin() + 0.3 * (2.0 * t).sin() + 0.2 * (3.0 * t).sin();
        let q2 = 0.4 + 0.1 * t.cos() + 0.3 * (3.0 * t).cos() + 0.2 * (4.0 * t).cos();
        let q3 = 0.1 + 0.1 * t.sin() + 0.2 * (2.0 * t).cos() + 0.3 * (3.0 * t).sin();
        assert!((r.q - V3::new(q1, q2, q3)).abs().max() < 1e-15);
        let h = 1e-5;
        let fd = (tr.sample(t + h).q - tr.sample(t - h).q) / (2.0 * h);
        assert!((fd - r.qd).abs().max() < 1e-9);
        let fdd = (tr.sample(t + h).qd - tr.sample(t - h).qd) / (2.0 * h);
        assert!((fdd - r.qdd).abs().max() < 1e-8);
        let fddd = (tr.sample(t + h).qdd - tr.sample(t - h).qdd) / (2.0 * h);
        assert!((fddd - tr.jerk(t)).abs().max() < 1e-7, "{fddd} vs {}", tr.jerk(t));
    }
}
