//! Measured mode: the controller sees noisy joint positions, sampled every
//! `sample_time` seconds, estimates velocity and acceleration with a
//! filtered differentiator, and holds its output between samples
//! (zero-order hold), while the plant and the low-pass filter are
//! integrated by RK4 at the finer step `dt`. The ideal continuous mode
//! (the controller sees the true state at every RK4 stage) is the default.
//!
//! The differentiator is, per joint, the critically damped second-order
//! state-variable filter
//!
//! ```text
//! p' = v,   v' = w^2 (y - p) - 2 w v
//! ```
//!
//! driven by the measurement `y = q + n`, `n ~ N(0, noise_std^2)`, and
//! discretised exactly for a `y` held over one sample (ZOH). At sample `k`
//! the filter first advances with the new `y_k`, then the law gets
//! `q^ = y_k`, `qd^ = v_k` and `qdd^ = (v_k - v_{k-1}) / T_s`;
//! its own states (integral of S, IOSMC estimates) advance by forward Euler
//! at the sample rate.
//!
//! Noise comes from ChaCha8 keyed by `(seed, stream)`: a sweep uses its
//! global sample index as the stream, so results do not depend on how the
//! samples are split over threads, chunks or machines.

use nalgebra::{Matrix2, Vector2};
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::error::{Range, Result};
use crate::V3;

/// Ideal continuous control or sampled, noisy measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// The controller sees the true state at every RK4 stage.
    #[default]
    Ideal,
    /// Sampled noisy positions, filtered differentiator, zero-order hold.
    Measured,
}

impl Mode {
    /// Accepted names.
    pub const NAMES: &'static [&'static str] = &["ideal", "measured"];

    /// Parse `ideal` / `measured`.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "ideal" => Some(Self::Ideal),
            "measured" => Some(Self::Measured),
            _ => None,
        }
    }

    /// The name.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Ideal => "ideal",
            Self::Measured => "measured",
        }
    }
}

/// Parameters of the measured mode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Measurement {
    /// Ideal or measured.
    pub mode: Mode,
    /// Standard deviation of the position noise per joint, rad.
    pub noise_std: [f64; 3],
    /// Controller sample period, s; a multiple of `dt`.
    pub sample_time: f64,
    /// Bandwidth `w` of the filtered differentiator, rad/s.
    pub bandwidth: f64,
}

impl Default for Measurement {
    /// Ideal mode; if switched to measured: no noise, 10 kHz sampling,
    /// a 2000 rad/s differentiator.
    fn default() -> Self {
        Self {
            mode: Mode::Ideal,
            noise_std: [0.0; 3],
            sample_time: 1e-4,
            bandwidth: 2000.0,
        }
    }
}

impl Measurement {
    /// Check ranges: `noise_std >= 0`, `sample_time, bandwidth > 0`.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        Range::NonNegative.check_all(format_args!("{prefix}.noise_std"), &self.noise_std)?;
        Range::Positive.check_all(format_args!("{prefix}.sample_time"), &[self.sample_time])?;
        Range::Positive.check_all(format_args!("{prefix}.bandwidth"), &[self.bandwidth])
    }
}

/// The per-joint differentiator and noise source of one run, on any
/// number of joints (the SCARA's three, or a tree's `n`).
#[derive(Debug, Clone)]
pub struct Sensor {
    phi: Matrix2<f64>,
    gam: Vector2<f64>,
    ts: f64,
    noise_std: Vec<f64>,
    state: Vec<Vector2<f64>>,
    rng: ChaCha8Rng,
    started: bool,
}

/// What the controller sees at a sample.
#[derive(Debug, Clone, Copy)]
pub struct Estimate {
    /// Measured position.
    pub q: V3,
    /// Estimated velocity.
    pub qd: V3,
    /// Estimated acceleration.
    pub qdd: V3,
}

impl Sensor {
    /// A sensor for sample period `ts`, noise keyed by `(seed, stream)`.
    pub fn new(m: &Measurement, ts: f64, seed: u64, stream: u64) -> Self {
        Self::for_joints(&m.noise_std, m.bandwidth, ts, seed, stream)
    }

    /// A sensor on `noise_std.len()` joints: noise standard deviations,
    /// differentiator bandwidth `w`, sample period `ts`, noise keyed by
    /// `(seed, stream)`.
    pub fn for_joints(noise_std: &[f64], w: f64, ts: f64, seed: u64, stream: u64) -> Self {
        let a = Matrix2::new(0.0, 1.0, -w * w, -2.0 * w);
        let b = Vector2::new(0.0, w * w);
        // Exact ZOH discretisation: [phi gam; 0 1] = exp([a b; 0 0] ts).
        let mut aug = nalgebra::Matrix3::zeros();
        aug.fixed_view_mut::<2, 2>(0, 0).copy_from(&(a * ts));
        aug.fixed_view_mut::<2, 1>(0, 2).copy_from(&(b * ts));
        let e = aug.exp();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Self {
            phi: e.fixed_view::<2, 2>(0, 0).into_owned(),
            gam: e.fixed_view::<2, 1>(0, 2).into_owned(),
            ts,
            noise_std: noise_std.to_vec(),
            state: vec![Vector2::zeros(); noise_std.len()],
            rng,
            started: false,
        }
    }

    /// Take a measurement of `q`, advance the differentiator over one
    /// sample with it, and return the estimates.
    pub fn sample(&mut self, q: &V3) -> Estimate {
        let mut est = Estimate {
            q: V3::zeros(),
            qd: V3::zeros(),
            qdd: V3::zeros(),
        };
        let (y, qd, qdd) = (
            est.q.as_mut_slice(),
            est.qd.as_mut_slice(),
            est.qdd.as_mut_slice(),
        );
        self.sample_into(q.as_slice(), y, qd, qdd);
        est
    }

    /// [`Sensor::sample`] on any number of joints: the measurement of `q`
    /// into `y`, the estimated velocity and acceleration into `qd`, `qdd`.
    pub fn sample_into(&mut self, q: &[f64], y: &mut [f64], qd: &mut [f64], qdd: &mut [f64]) {
        y.copy_from_slice(q);
        for (yi, &s) in y.iter_mut().zip(&self.noise_std) {
            if s > 0.0 {
                let n: f64 = StandardNormal.sample(&mut self.rng);
                *yi += s * n;
            }
        }
        if !self.started {
            // Start at rest on the first measurement.
            for (x, &yi) in self.state.iter_mut().zip(y.iter()) {
                *x = Vector2::new(yi, 0.0);
            }
            self.started = true;
        }
        for i in 0..y.len() {
            // Advance over the sample with y held, then read the filter;
            // the acceleration is the difference of successive velocities
            // (the filter's own v' would see the staircase input's jumps).
            let v_prev = self.state[i][1];
            let x = self.phi * self.state[i] + self.gam * y[i];
            self.state[i] = x;
            qd[i] = x[1];
            qdd[i] = (x[1] - v_prev) / self.ts;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn differentiator_tracks_a_ramp_and_a_parabola() {
        let m = Measurement {
            mode: Mode::Measured,
            bandwidth: 500.0,
            ..Measurement::default()
        };
        // w ts = 0.05: the held (staircase) input biases the sampled
        // estimates by O((w ts)^2), here below 1e-3 relative.
        let ts = 1e-4;
        let mut s = Sensor::new(&m, ts, 0, 0);
        let mut last = None;
        for k in 0..20000 {
            let t = k as f64 * ts;
            last = Some((t, s.sample(&V3::new(t, t * t, 0.0))));
        }
        let (t, e) = last.unwrap();
        // Velocity of a ramp: exact in steady state; of a parabola: lag 2/w.
        assert!((e.qd[0] - 1.0).abs() < 1e-3, "{}", e.qd[0]);
        assert!(
            (e.qd[1] - 2.0 * (t - 2.0 / 500.0)).abs() < 2e-3 * 2.0 * t,
            "{}",
            e.qd[1]
        );
        assert!((e.qdd[1] - 2.0).abs() < 2e-3 * 2.0, "{}", e.qdd[1]);
    }

    #[test]
    fn noise_streams_are_keyed() {
        let m = Measurement {
            mode: Mode::Measured,
            noise_std: [1e-3; 3],
            ..Measurement::default()
        };
        let draw = |seed, stream| Sensor::new(&m, 1e-4, seed, stream).sample(&V3::zeros()).q;
        assert_eq!(draw(1, 5), draw(1, 5));
        assert_ne!(draw(1, 5), draw(1, 6));
        assert_ne!(draw(1, 5), draw(2, 5));
    }
}
