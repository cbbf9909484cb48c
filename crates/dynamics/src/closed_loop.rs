//! The closed loop of Fig. 1 and its run loop.
//!
//! State: `q, qd` (robot), `u_f` (filter, eq 13), the controller's own
//! states, and the IAE/ISV integrals (eqs 62-63), all advanced together by
//! RK4 with the controller evaluated at every stage.

use crate::controllers::{ControllerSpec, CtrlState, Ctx, Law};
use crate::error::{Error, Result};
use crate::filter;
use crate::integrator::{rk4_step_nodes, RkState};
use crate::measurement::{Mode, Sensor};
use crate::metrics::{BoundaryMetrics, Metrics};
use crate::params::Params;
use crate::plant::Plant;
use crate::scenario::{on_grid, Scenario};
use crate::signals::Signals;
use crate::stability;
use crate::trajectory::RefSample;
use crate::V3;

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
    #[inline]
    fn add_scaled(&self, h: f64, d: &Self) -> Self {
        Self {
            q: self.q + d.q * h,
            qd: self.qd + d.qd * h,
            u_f: self.u_f + d.u_f * h,
            xc: self.xc + d.xc * h,
            iae: self.iae + d.iae * h,
            isv: self.isv + d.isv * h,
        }
    }
}

impl State {
    fn is_runaway(&self) -> bool {
        let all_finite = self
            .q
            .iter()
            .chain(self.qd.iter())
            .chain(self.u_f.iter())
            .all(|v| v.is_finite())
            && self.xc.iter().all(|v| v.is_finite())
            && self.iae.iter().chain(self.isv.iter()).all(|v| v.is_finite());
        !all_finite || self.q.amax() > RUNAWAY_Q || self.qd.amax() > RUNAWAY_QD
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

/// Everything the right-hand side needs that is fixed during a step.
struct Loop<'a> {
    plant: &'a Plant,
    nominal: &'a Plant,
    controller: &'a ControllerSpec,
    gamma: Option<V3>,
    /// Measured mode: the law's output held since the last sample.
    held: Option<V3>,
}

impl Loop<'_> {
    #[inline]
    fn rhs(&self, t: f64, x: &State, r: RefSample, tau_d: V3) -> (State, StageOut) {
        let (u, dxc, u_app, qdd) = match (self.held, self.gamma) {
            (Some(u), Some(_)) => {
                let qdd = self.plant.acceleration(&x.q, &x.qd, &x.u_f, &tau_d);
                (u, CtrlState::zeros(), x.u_f, qdd)
            }
            (Some(u), None) => (
                u,
                CtrlState::zeros(),
                u,
                self.plant.acceleration(&x.q, &x.qd, &u, &tau_d),
            ),
            (None, Some(_)) => {
                // Behind the filter the motor sees the state u_f, so the true
                // acceleration is known before the law runs (NOTES 4).
                let qdd = self.plant.acceleration(&x.q, &x.qd, &x.u_f, &tau_d);
                let (u, dxc) = self.law(t, x, &r, qdd);
                (u, dxc, x.u_f, qdd)
            }
            (None, None) => {
                let (u, dxc) = self.law(t, x, &r, V3::zeros());
                let qdd = self.plant.acceleration(&x.q, &x.qd, &u, &tau_d);
                (u, dxc, u, qdd)
            }
        };
        let e = r.q - x.q;
        let d = State {
            q: x.qd,
            qd: qdd,
            u_f: match self.gamma {
                Some(g) => filter::derivative(&g, &u, &x.u_f),
                None => V3::zeros(),
            },
            xc: dxc,
            iae: e.abs(),
            isv: u_app.component_mul(&u_app),
        };
        (d, StageOut { r, e, u, u_app })
    }

    #[inline]
    fn law(&self, t: f64, x: &State, r: &RefSample, qdd: V3) -> (V3, CtrlState) {
        self.law_at(t, x.q, x.qd, qdd, &x.xc, r)
    }

    #[inline]
    fn law_at(&self, t: f64, q: V3, qd: V3, qdd: V3, xc: &CtrlState, r: &RefSample) -> (V3, CtrlState) {
        let ctx = Ctx {
            t,
            q,
            qd,
            r,
            qdd,
            nominal: self.nominal,
        };
        // Static dispatch so each law inlines into the loop.
        match self.controller {
            ControllerSpec::PidSmc(c) => c.control(&ctx, xc),
            ControllerSpec::Ctc(c) => c.control(&ctx, xc),
            ControllerSpec::Smc(c) => c.control(&ctx, xc),
            ControllerSpec::Iosmc(c) => c.control(&ctx, xc),
            ControllerSpec::OpenLoop(c) => c.control(&ctx, xc),
        }
    }
}

/// Outcome of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Status {
    /// Finished.
    Ok,
    /// Stopped: the state became non-finite or ran away at `t` seconds.
    Diverged {
        /// Time of the step boundary where divergence was detected, s.
        t: f64,
    },
}

/// Options of one run.
pub struct SimOptions<'a> {
    /// Step size, s.
    pub dt: f64,
    /// Record the signals every this many steps (0: no recording).
    pub record_every: usize,
    /// Check the RK4 stability bound before running (default true).
    pub check_stability: bool,
    /// Polled every few thousand steps; returning true stops the run with
    /// [`Error::Interrupted`].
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
    fn with_capacity(n: usize) -> Self {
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

    fn push(&mut self, t: f64, x: &State, out: &StageOut) {
        self.t.push(t);
        self.q.push(x.q.into());
        self.qd.push(x.qd.into());
        self.q_des.push(out.r.q.into());
        self.e.push(out.e.into());
        self.u.push(out.u_app.into());
        self.u_cmd.push(out.u.into());
    }
}

/// Result of [`simulate`].
#[derive(Debug, Clone, PartialEq)]
pub struct SimOutput {
    /// Finished or diverged.
    pub status: Status,
    /// Indices (NaN if diverged).
    pub metrics: Metrics,
    /// Number of RK4 steps taken.
    pub steps: usize,
    /// Final state.
    pub state: State,
    /// Recorded signals, if asked for.
    pub recording: Option<Recording>,
}

/// Validate, check the step against the stability bound, and run the
/// scenario under the controller with classic RK4.
///
/// Events (disturbance switches, parameter jumps) take effect at the step
/// boundary at their time, so no RK4 step straddles a discontinuity.
pub fn simulate(sc: &Scenario, controller: &ControllerSpec, opts: &SimOptions) -> Result<SimOutput> {
    sc.validate()?;
    controller.validate()?;
    let n_steps = sc.check_grid(opts.dt)?;
    if opts.record_every > 0 {
        check_recording_size(n_steps, opts.record_every)?;
    }
    if opts.check_stability {
        stability::check_step(sc, controller, opts.dt)?;
    }
    run(sc, controller, opts, n_steps)
}

/// Largest recording accepted, bytes: beyond it `record_every` is refused
/// rather than the machine running out of memory.
pub const MAX_RECORDING_BYTES: usize = 4 << 30;

fn check_recording_size(n_steps: usize, k: usize) -> Result<()> {
    let row = std::mem::size_of::<f64>() * (1 + 6 * 3);
    let rows = n_steps / k + 1;
    if rows.saturating_mul(row) > MAX_RECORDING_BYTES {
        let min_k = (n_steps * row).div_ceil(MAX_RECORDING_BYTES).max(1);
        return Err(Error::InvalidValue {
            path: "record_every".into(),
            value: k as f64,
            allowed: format!(
                ">= {min_k} for this run: {rows} recorded rows would need {:.1} GiB (limit {} GiB)",
                (rows * row) as f64 / (1u64 << 30) as f64,
                MAX_RECORDING_BYTES >> 30
            ),
        });
    }
    Ok(())
}

fn run(sc: &Scenario, controller: &ControllerSpec, opts: &SimOptions, n_steps: usize) -> Result<SimOutput> {
    let dt = opts.dt;
    let nominal = sc.nominal_plant();
    let phases: Vec<(usize, Plant)> = sc
        .plant_phases()
        .into_iter()
        .map(|(t, p)| Ok((on_grid("events.time", t, dt)?, p)))
        .collect::<Result<_>>()?;
    let on_step: Vec<usize> = sc
        .disturbance
        .t_on
        .iter()
        .map(|&t| on_grid("disturbance.t_on", t, dt))
        .collect::<Result<_>>()?;
    let law = controller.law();
    let mut x = State {
        q: V3::from(sc.initial.q),
        qd: V3::from(sc.initial.qd),
        u_f: V3::zeros(),
        xc: law.initial_state(&nominal),
        iae: V3::zeros(),
        isv: V3::zeros(),
    };
    let settle_step = (sc.settle_time / dt - 1e-6).ceil().max(0.0) as usize;
    let mut bm = BoundaryMetrics::new(settle_step, n_steps);
    let k = opts.record_every;
    let mut rec = (k > 0).then(|| Recording::with_capacity(n_steps / k + 1));
    let mut phase = 0usize;
    let mut status = Status::Ok;
    let mut lp = Loop {
        plant: &phases[0].1,
        nominal: &nominal,
        controller,
        gamma: law.filter(),
        held: None,
    };
    let measured = sc.measurement.mode == Mode::Measured;
    let sample_every = if measured {
        on_grid("measurement.sample_time", sc.measurement.sample_time, dt)?.max(1)
    } else {
        1
    };
    let ts = sample_every as f64 * dt;
    let mut sensor = measured.then(|| Sensor::new(&sc.measurement, ts, opts.seed, opts.stream));
    let mut signals = Signals::new(&sc.trajectory, &sc.disturbance, dt);
    let mut n = 0usize;
    while n < n_steps {
        while phase + 1 < phases.len() && phases[phase + 1].0 <= n {
            phase += 1;
        }
        lp.plant = &phases[phase].1;
        let t = n as f64 * dt;
        if let Some(sensor) = sensor.as_mut() {
            if n % sample_every == 0 {
                // Sample, run the law once, hold its output (ZOH).
                let est = sensor.sample(&x.q);
                let r = signals.current(&|_| false).0;
                let (u, dxc) = lp.law_at(t, est.q, est.qd, est.qdd, &x.xc, &r);
                x.xc += dxc * ts;
                lp.held = Some(u);
            }
        }
        let active = |i: usize| n >= on_step[i];
        let nodes = signals.step(n, &active);
        let (x_next, out) = rk4_step_nodes(
            |node, xs: &State| lp.rhs(t + 0.5 * dt * node as f64, xs, nodes.r[node], nodes.tau_d[node]),
            &x,
            dt,
        );
        bm.observe(n, &out.e, &out.u_app);
        if let Some(rec) = rec.as_mut() {
            if n % k == 0 {
                rec.push(t, &x, &out);
            }
        }
        x = x_next;
        n += 1;
        if x.is_runaway() {
            status = Status::Diverged { t: n as f64 * dt };
            break;
        }
        if n % 8192 == 0 {
            if let Some(stop) = opts.interrupt {
                if stop() {
                    return Err(Error::Interrupted);
                }
            }
        }
    }
    let metrics = match status {
        Status::Ok => {
            // Signals at t_final: one more evaluation of the right-hand side.
            while phase + 1 < phases.len() && phases[phase + 1].0 <= n {
                phase += 1;
            }
            lp.plant = &phases[phase].1;
            let t = n as f64 * dt;
            let (r, tau_d) = signals.current(&|i| n >= on_step[i]);
            let (_, out) = lp.rhs(t, &x, r, tau_d);
            bm.observe(n, &out.e, &out.u_app);
            if let Some(rec) = rec.as_mut() {
                if n % k == 0 {
                    rec.push(t, &x, &out);
                }
            }
            bm.finish(x.iae, x.isv, sc.t_final)
        }
        Status::Diverged { .. } => Metrics::nan(),
    };
    Ok(SimOutput {
        status,
        metrics,
        steps: n,
        state: x,
        recording: rec,
    })
}
