//! External joint-torque disturbance `D` of eq 52: sinusoids that switch on
//! at given times ("Simulation tests", read as in docs/model.md section 8):
//! `tau_d,j(t) = scale * sum_k [t >= t_on,k] a_kj sin(w_k t + phi_k)`.
//! No controller sees it.

use serde::{Deserialize, Serialize};

use crate::error::{Range, Result};
use crate::real::Real;
use crate::V3;

/// The disturbance terms, shape (K,) for times/frequencies/phases and
/// (K, 3) for the per-joint amplitudes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Disturbance {
    /// Common factor on every term (for robustness sweeps).
    pub scale: f64,
    /// Switch-on time of each term, s; must lie on the RK4 step grid.
    pub t_on: Vec<f64>,
    /// Amplitude of each term on each joint, N m, shape (K, 3).
    pub amplitude: Vec<f64>,
    /// Angular frequency of each term, rad/s.
    pub omega: Vec<f64>,
    /// Phase of each term, rad.
    pub phase: Vec<f64>,
}

impl Default for Disturbance {
    /// `3 sin(t)` from 0 s, `+ 5 sin(3t)` from 1.5 s, `+ 4 sin(5t)` from 2 s, on
    /// every joint (docs/model.md section 8).
    fn default() -> Self {
        Self {
            scale: 1.0,
            t_on: vec![0.0, 1.5, 2.0],
            amplitude: vec![3.0, 3.0, 3.0, 5.0, 5.0, 5.0, 4.0, 4.0, 4.0],
            omega: vec![1.0, 3.0, 5.0],
            phase: vec![0.0; 3],
        }
    }
}

impl Disturbance {
    /// Number of terms K.
    pub fn terms(&self) -> usize {
        self.t_on.len()
    }

    /// Check shapes and ranges (`t_on >= 0`, everything finite).
    pub fn validate(&self, prefix: &str) -> Result<()> {
        crate::error::check_terms(
            prefix,
            &[
                ("t_on", self.t_on.len(), 1, "(K,)"),
                ("amplitude", self.amplitude.len(), 3, "(K, 3)"),
                ("omega", self.omega.len(), 1, "(K,)"),
                ("phase", self.phase.len(), 1, "(K,)"),
            ],
        )?;
        Range::Finite.check_all(format_args!("{prefix}.scale"), &[self.scale])?;
        Range::NonNegative.check_all(format_args!("{prefix}.t_on"), &self.t_on)?;
        Range::Finite.check_all(format_args!("{prefix}.amplitude"), &self.amplitude)?;
        Range::Finite.check_all(format_args!("{prefix}.omega"), &self.omega)?;
        Range::Finite.check_all(format_args!("{prefix}.phase"), &self.phase)
    }

    /// Torque of the terms switched on, at time `t`. `active(k)` says
    /// whether term `k` is on: the run loop decides it once per step, from
    /// the step's start, so a switch never happens inside an RK4 step.
    #[inline]
    pub fn torque(&self, t: f64, active: impl Fn(usize) -> bool) -> V3 {
        let mut d = V3::zeros();
        for k in 0..self.terms() {
            if active(k) {
                let s = Real::sin_cos(self.omega[k] * t + self.phase[k]).0;
                d += V3::new(
                    self.amplitude[3 * k],
                    self.amplitude[3 * k + 1],
                    self.amplitude[3 * k + 2],
                ) * s;
            }
        }
        d * self.scale
    }

    /// Time derivative of [`Disturbance::torque`] for the same active
    /// terms: `scale * sum_k a_k w_k cos(w_k t + phi_k)`.
    pub fn rate(&self, t: f64, active: impl Fn(usize) -> bool) -> V3 {
        let mut d = V3::zeros();
        for k in 0..self.terms() {
            if active(k) {
                let c = Real::sin_cos(self.omega[k] * t + self.phase[k]).1;
                d += V3::new(
                    self.amplitude[3 * k],
                    self.amplitude[3 * k + 1],
                    self.amplitude[3 * k + 2],
                ) * (self.omega[k] * c);
            }
        }
        d * self.scale
    }
}
