//! Performance indices. IAE (eq 62) and ISV (eq 63) are integrated as
//! states of the RK4 loop; the others are sampled at step boundaries.

use crate::V3;

/// Per-link indices of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metrics {
    /// `IAE_i = int_0^tf |e_i| dt` (eq 62), rad s.
    pub iae: V3,
    /// `ISV_i = int_0^tf u_i^2 dt` (eq 63), V^2 s, `u` the applied voltage.
    pub isv: V3,
    /// `max |e_i(t_n)|` over step boundaries `t_n >= settle_time` (the last
    /// boundary alone if `settle_time >= t_final`), rad.
    pub max_error: V3,
    /// Chattering: total variation of the applied voltage per second,
    /// `sum_n |u_i(t_n+1) - u_i(t_n)| / t_final`, V/s.
    pub chattering: V3,
}

impl Metrics {
    /// All indices NaN (a run that diverged).
    pub fn nan() -> Self {
        let n = V3::repeat(f64::NAN);
        Self {
            iae: n,
            isv: n,
            max_error: n,
            chattering: n,
        }
    }
}

/// Accumulates the boundary-sampled indices during a run.
#[derive(Debug, Clone)]
pub struct BoundaryMetrics {
    settle_step: usize,
    last_step: usize,
    max_error: V3,
    variation: V3,
    prev_u: Option<V3>,
}

impl BoundaryMetrics {
    /// For a run of `n_steps` steps whose max-error window starts at `settle_step`.
    pub fn new(settle_step: usize, n_steps: usize) -> Self {
        Self {
            settle_step: settle_step.min(n_steps),
            last_step: n_steps,
            max_error: V3::zeros(),
            variation: V3::zeros(),
            prev_u: None,
        }
    }

    /// Observe the error and applied voltage at boundary `n`.
    #[inline]
    pub fn observe(&mut self, n: usize, e: &V3, u_app: &V3) {
        if n >= self.settle_step || n == self.last_step {
            self.max_error = self.max_error.sup(&e.abs());
        }
        if let Some(p) = self.prev_u {
            self.variation += (u_app - p).abs();
        }
        self.prev_u = Some(*u_app);
    }

    /// Final indices given the integrated IAE and ISV states.
    pub fn finish(&self, iae: V3, isv: V3, t_final: f64) -> Metrics {
        Metrics {
            iae,
            isv,
            max_error: self.max_error,
            chattering: self.variation / t_final,
        }
    }
}
