//! Performance indices. IAE (eq 62) and ISV (eq 63) are integrated as
//! states of the RK4 loop; the others are sampled at step boundaries.

use crate::real::Lane;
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

    /// Whether `other` samples the max-error window on the same steps
    /// (runs that share a [`BoundaryLanes`]).
    pub(crate) fn same_window(&self, other: &Self) -> bool {
        (self.settle_step, self.last_step) == (other.settle_step, other.last_step)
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

/// `max(a, b)` as [`V3::sup`] takes it for `f64` (simba's `simd_max`):
/// `a` if `a >= b`, else `b` (so a NaN `b` wins, a NaN `a` loses).
#[inline(always)]
fn sup(a: f64, b: f64) -> f64 {
    if a >= b {
        a
    } else {
        b
    }
}

/// [`BoundaryMetrics`] of the runs of a lane group, one per lane, in lane
/// arithmetic: [`BoundaryMetrics::observe`]'s operations lane by lane, so
/// a lane's indices are its run's bits. The lanes share the max-error
/// window ([`BoundaryMetrics::same_window`]) and the step they started
/// at.
#[derive(Debug, Clone, Copy)]
pub(crate) struct BoundaryLanes<T> {
    settle_step: usize,
    last_step: usize,
    max_error: [T; 3],
    variation: [T; 3],
    prev_u: Option<[T; 3]>,
}

impl<T: Lane> BoundaryLanes<T> {
    /// The lanes of `bms` (one per lane, `T::WIDTH` of them, with the same
    /// window and all observed on the same steps so far).
    pub(crate) fn gather(bms: &[&BoundaryMetrics]) -> Self {
        let b0 = bms[0];
        // Checked in release builds too: once per group, and a group whose
        // lanes disagreed would observe every lane on the first one's
        // window, silently (`lanes::compatible` rules it out today).
        assert!(
            bms.iter()
                .all(|b| b.same_window(b0) && b.prev_u.is_some() == b0.prev_u.is_some()),
            "a lane group's runs must share the max-error window and the step they started at"
        );
        let l = |f: &dyn Fn(&BoundaryMetrics) -> V3| -> [T; 3] {
            std::array::from_fn(|j| T::from_lanes(|i| f(bms[i])[j]))
        };
        Self {
            settle_step: b0.settle_step,
            last_step: b0.last_step,
            max_error: l(&|b| b.max_error),
            variation: l(&|b| b.variation),
            prev_u: b0.prev_u.map(|_| l(&|b| b.prev_u.unwrap_or_default())),
        }
    }

    /// [`BoundaryMetrics::observe`] in every lane.
    #[inline(always)]
    pub(crate) fn observe(&mut self, n: usize, e: &[T; 3], u_app: &[T; 3]) {
        if n >= self.settle_step || n == self.last_step {
            for (m, e) in self.max_error.iter_mut().zip(e) {
                *m = T::from_lanes(|i| sup(m.lane(i), e.lane(i).abs()));
            }
        }
        if let Some(p) = self.prev_u {
            for j in 0..3 {
                self.variation[j] = self.variation[j] + (u_app[j] - p[j]).abs();
            }
        }
        self.prev_u = Some(*u_app);
    }

    /// Lane `i` as its run's [`BoundaryMetrics`].
    pub(crate) fn lane(&self, i: usize) -> BoundaryMetrics {
        let v = |a: &[T; 3]| V3::new(a[0].lane(i), a[1].lane(i), a[2].lane(i));
        BoundaryMetrics {
            settle_step: self.settle_step,
            last_step: self.last_step,
            max_error: v(&self.max_error),
            variation: v(&self.variation),
            prev_u: self.prev_u.as_ref().map(v),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::real::{Lanes, LANES};

    /// The lanes observe as four runs alone would, bit for bit, through
    /// the window's start, NaN errors and signed zeros.
    #[test]
    fn lanes_observe_as_runs_alone() {
        let mut alone: Vec<BoundaryMetrics> = (0..LANES).map(|_| BoundaryMetrics::new(3, 6)).collect();
        let refs: Vec<&BoundaryMetrics> = alone.iter().collect();
        let mut lanes = BoundaryLanes::<Lanes>::gather(&refs);
        for n in 0..=6 {
            let val = |i: usize, j: usize| -> f64 {
                match (n + i + j) % 5 {
                    0 => f64::NAN,
                    1 => -0.0,
                    k => (k as f64 - 2.5) * (1.0 + n as f64) * if i % 2 == 0 { 1.0 } else { -1.3 },
                }
            };
            let e: [Lanes; 3] = std::array::from_fn(|j| Lanes::from_lanes(|i| val(i, j)));
            let u: [Lanes; 3] = std::array::from_fn(|j| Lanes::from_lanes(|i| val(i, j + 1) * 7.0));
            lanes.observe(n, &e, &u);
            for (i, b) in alone.iter_mut().enumerate() {
                let v = |a: &[Lanes; 3]| V3::new(a[0].lane(i), a[1].lane(i), a[2].lane(i));
                b.observe(n, &v(&e), &v(&u));
            }
        }
        let bits = |v: V3| v.map(f64::to_bits);
        for (i, b) in alone.iter().enumerate() {
            let l = lanes.lane(i);
            assert_eq!(bits(l.max_error), bits(b.max_error), "lane {i}");
            assert_eq!(bits(l.variation), bits(b.variation), "lane {i}");
            assert_eq!(l.prev_u.map(bits), b.prev_u.map(bits), "lane {i}");
        }
    }
}
