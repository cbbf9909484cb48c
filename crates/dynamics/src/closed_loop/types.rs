//! The types of a run: the closed-loop state, what a stage outputs, the
//! options, the status and the output of [`super::simulate`].

use crate::controllers::{ControllerSpec, CtrlState};
use crate::integrator::RkState;
use crate::metrics::Metrics;
use crate::scenario::Scenario;
use crate::trajectory::RefSample;
use crate::V3;

/// The runaway rule for one state entry: not finite, or `|x|` beyond
/// `limit` (`f64::MAX` for "finite only").
// `!(|x| <= limit)`: true for NaN too, in one unordered compare (the
// two-compare form `is_nan() || > limit` cost a fourth instruction per
// entry and step in the lane kernel).
#[inline]
#[allow(clippy::neg_cmp_op_on_partial_ord)] // the NaN case is the point
pub(crate) fn exceeds(x: f64, limit: f64) -> bool {
    !(x.abs() <= limit)
}

/// A run is stopped as diverged if `|q|` exceeds this (rad) ...
pub const RUNAWAY_Q: f64 = 1e4;
/// ... or `|qd|` exceeds this (rad/s), or any state is not finite.
pub const RUNAWAY_QD: f64 = 1e6;

/// The full closed-loop state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// Joint positions.
    pub q: V3,
    /// Joint velocities.
    pub qd: V3,
    /// Filtered voltage (zero and unused without the filter).
    pub u_f: V3,
    /// Controller states.
    pub xc: CtrlState,
    /// `int |e| dt`.
    pub iae: V3,
    /// `int u^2 dt`.
    pub isv: V3,
}

impl RkState for State {
    #[inline(always)]
    fn add_scaled(&self, h: f64, d: &Self) -> Self {
        let f = |x: f64, dx: f64| dx.mul_add(h, x);
        Self {
            q: self.q.zip_map(&d.q, f),
            qd: self.qd.zip_map(&d.qd, f),
            u_f: self.u_f.zip_map(&d.u_f, f),
            xc: self.xc.zip_map(&d.xc, f),
            iae: self.iae.zip_map(&d.iae, f),
            isv: self.isv.zip_map(&d.isv, f),
        }
    }
}

impl State {
    /// The initial state of a run of `sc` under `controller`: the
    /// scenario's `q, qd`, the law's own initial states, zero filter and
    /// integrals.
    pub fn initial(sc: &Scenario, controller: &ControllerSpec) -> Self {
        Self {
            q: V3::from(sc.initial.q),
            qd: V3::from(sc.initial.qd),
            u_f: V3::zeros(),
            xc: controller.law().initial_state(&sc.nominal_plant()),
            iae: V3::zeros(),
            isv: V3::zeros(),
        }
    }

    /// All zeros.
    pub(super) fn rest() -> Self {
        Self {
            q: V3::zeros(),
            qd: V3::zeros(),
            u_f: V3::zeros(),
            xc: CtrlState::zeros(),
            iae: V3::zeros(),
            isv: V3::zeros(),
        }
    }

    pub(super) fn is_runaway(&self) -> bool {
        let over = |v: &[f64], limit: f64| v.iter().any(|&x| exceeds(x, limit));
        over(self.q.as_slice(), RUNAWAY_Q)
            || over(self.qd.as_slice(), RUNAWAY_QD)
            || [self.u_f, self.iae, self.isv]
                .iter()
                .any(|v| over(v.as_slice(), f64::MAX))
            || over(self.xc.as_slice(), f64::MAX)
    }
}

/// Signals at one stage.
#[derive(Debug, Clone, Copy)]
pub struct StageOut {
    /// Reference.
    pub r: RefSample,
    /// Tracking error.
    pub e: V3,
    /// Controller output `u`.
    pub u: V3,
    /// Voltage reaching the motors (`u_f` behind the filter, else `u`).
    pub u_app: V3,
}

/// How a run ended: the one status vocabulary of the core, for a single
/// run ([`SimOutput::status`]) and for a batch row
/// ([`crate::sweep::Row::status`]).
///
/// [`Status::as_str`] gives the stable names the Python package shows
/// (`"ok"`, `"diverged"`, `"invalid"`, `"interrupted"`); `Display` writes
/// the same.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Status {
    /// Finished: every step taken, metrics computed.
    Ok,
    /// Stopped early: the state became non-finite or ran away (see
    /// [`RUNAWAY_Q`], [`RUNAWAY_QD`]); the metrics are NaN and the time is
    /// in `diverged_at`.
    Diverged,
    /// Not run: the sample's parameters, grid or step were refused (batch
    /// rows only; [`super::simulate`] returns the error instead).
    Invalid,
    /// Not finished: the caller's interrupt stopped the batch (batch rows
    /// only; [`super::simulate`] returns [`crate::Error::Interrupted`]).
    Interrupted,
}

impl Status {
    /// Every status, in declaration order.
    pub const ALL: [Status; 4] = [Status::Ok, Status::Diverged, Status::Invalid, Status::Interrupted];

    /// The stable name of the status: `"ok"`, `"diverged"`, `"invalid"` or
    /// `"interrupted"`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Diverged => "diverged",
            Status::Invalid => "invalid",
            Status::Interrupted => "interrupted",
        }
    }
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Options of one run.
pub struct SimOptions<'a> {
    /// Step size, s.
    pub dt: f64,
    /// Record the signals every this many steps (0: no recording).
    /// A recorded run takes the general step code rather than the generic
    /// kernel ([`super::Kernel`]); the results are the same bit for bit.
    pub record_every: usize,
    /// Check the RK4 stability bound before running (default true).
    pub check_stability: bool,
    /// Polled every few thousand steps; returning true stops the run with
    /// [`crate::Error::Interrupted`].
    pub interrupt: Option<&'a (dyn Fn() -> bool + Sync)>,
    /// Seed of the measurement noise (measured mode only).
    pub seed: u64,
    /// Noise stream: a sweep passes the sample's global index, so each
    /// sample's noise is fixed by `(seed, index)` alone.
    pub stream: u64,
}

impl SimOptions<'_> {
    /// Step `dt`, no recording, stability check on.
    pub fn new(dt: f64) -> Self {
        Self {
            dt,
            record_every: 0,
            check_stability: true,
            interrupt: None,
            seed: 0,
            stream: 0,
        }
    }
}

/// Signals recorded at step boundaries `0, k, 2k, ...`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recording {
    /// Times, s.
    pub t: Vec<f64>,
    /// Joint positions.
    pub q: Vec<[f64; 3]>,
    /// Joint velocities.
    pub qd: Vec<[f64; 3]>,
    /// Desired positions.
    pub q_des: Vec<[f64; 3]>,
    /// Tracking errors.
    pub e: Vec<[f64; 3]>,
    /// Voltage reaching the motors.
    pub u: Vec<[f64; 3]>,
    /// Controller output before the filter.
    pub u_cmd: Vec<[f64; 3]>,
}

impl Recording {
    pub(super) fn with_capacity(n: usize) -> Self {
        Self {
            t: Vec::with_capacity(n),
            q: Vec::with_capacity(n),
            qd: Vec::with_capacity(n),
            q_des: Vec::with_capacity(n),
            e: Vec::with_capacity(n),
            u: Vec::with_capacity(n),
            u_cmd: Vec::with_capacity(n),
        }
    }

    pub(super) fn push(&mut self, t: f64, x: &State, out: &StageOut) {
        self.t.push(t);
        self.q.push(x.q.into());
        self.qd.push(x.qd.into());
        self.q_des.push(out.r.q.into());
        self.e.push(out.e.into());
        self.u.push(out.u_app.into());
        self.u_cmd.push(out.u.into());
    }
}

/// Result of [`super::simulate`].
#[derive(Debug, Clone, PartialEq)]
pub struct SimOutput {
    /// [`Status::Ok`] or [`Status::Diverged`].
    pub status: Status,
    /// Time of the step boundary where divergence was detected, s
    /// (`None` unless diverged).
    pub diverged_at: Option<f64>,
    /// Indices (NaN if diverged).
    pub metrics: Metrics,
    /// Number of RK4 steps taken.
    pub steps: usize,
    /// Final state.
    pub state: State,
    /// Recorded signals, if asked for.
    pub recording: Option<Recording>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The runaway rule at its edges: the limit itself is within, the next
    /// double beyond it is not, and NaN and both infinities are beyond
    /// every limit, `f64::MAX` ("finite only") included.
    #[test]
    fn exceeds_is_not_finite_or_past_the_limit() {
        for limit in [RUNAWAY_Q, RUNAWAY_QD, f64::MAX] {
            for sign in [1.0, -1.0] {
                assert!(!exceeds(sign * limit, limit));
                assert!(!exceeds(sign * 0.0, limit));
                assert!(exceeds(sign * f64::INFINITY, limit));
                assert!(exceeds(sign * f64::NAN, limit));
            }
            if limit < f64::MAX {
                let next = f64::from_bits(limit.to_bits() + 1);
                assert!(exceeds(next, limit));
                assert!(exceeds(-next, limit));
            }
        }
    }

    /// The names are the strings the Python package shows (and its tests
    /// compare with): `SimResult.status`, the batch's `status` column.
    #[test]
    fn status_names_are_stable() {
        let names: Vec<String> = Status::ALL.iter().map(|s| s.to_string()).collect();
        assert_eq!(names, ["ok", "diverged", "invalid", "interrupted"]);
        assert!(Status::ALL.iter().all(|s| s.to_string() == s.as_str()));
    }
}
