//! The closed loop of Fig. 1 and its run loop.
//!
//! State: `q, qd` (robot), `u_f` (filter, eq 13), the controller's own
//! states, and the IAE/ISV integrals (eqs 62-63), all advanced together by
//! RK4 with the controller evaluated at every stage.
//!
//! Two step kernels, one per kind of run:
//!
//! - PID-SMC with ideal measurement (the paper's law, and what sweeps
//!   run most) goes through the generic kernel of `closed_loop/lanes.rs`: the physics
//!   generic over [`crate::real::Real`], `f64` for a lone run and four
//!   samples per SIMD lane group in a batch, bit-identical either way;
//! - every other law, and the measured mode, goes through `Loop::rhs`
//!   (nalgebra, one run at a time).
//!
//! Both read the time signals from one [`Signals`] per lockstep group
//! (`run_lockstep`), so a batch evaluates the reference and the
//! disturbance once per step for all its samples.

use crate::controllers::{ControllerSpec, CtrlState, Ctx, Law};
use crate::error::{Error, Result};
use crate::filter;
use crate::integrator::{rk4_step_nodes, RkState};
use crate::measurement::{Mode, Sensor};
use crate::metrics::{BoundaryMetrics, Metrics};
use crate::params::Params;
use crate::plant::{Plant, PlantCoefficients};
use crate::real::LANES;
use crate::scenario::{on_grid, Scenario};
use crate::signals::{Nodes, Signals};
use crate::stability;
use crate::trajectory::RefSample;
use crate::V3;

/// The runaway rule for one state entry: not finite, or `|x|` beyond
/// `limit` (`f64::MAX` for "finite only").
#[inline]
fn exceeds(x: f64, limit: f64) -> bool {
    let m = x.abs();
    m.is_nan() || m > limit
}

/// A run is stopped as diverged if `|q|` exceeds this (rad) ...
pub const RUNAWAY_Q: f64 = 1e4;
/// ... or `|qd|` exceeds this (rad/s), or any state is not finite.
pub const RUNAWAY_QD: f64 = 1e6;

mod lanes;
use lanes::{compatible, kernel_derivative, qualifies, LaneGroup};

/// A group of runs in the generic step kernel.
// Unboxed on purpose: a handful per block, stepped in the hot loop.
#[allow(clippy::large_enum_variant)]
enum Group {
    One(LaneGroup<f64>),
    Lanes(LaneGroup<crate::real::Lanes>),
}

impl Group {
    /// Step `n` if any run of the group is still going; returns whether one was.
    #[inline]
    fn step(&mut self, n: usize, nodes: &Nodes, runs: &mut [Run<'_>]) -> bool {
        match self {
            Group::One(g) if g.running() => g.step(n, nodes, runs),
            Group::Lanes(g) if g.running() => g.step(n, nodes, runs),
            _ => return false,
        }
        true
    }
}

/// The plant of each phase (before and after each event) with the step it
/// starts at, and the phase of the current step. `P` is the plant of one
/// run or of a lane group.
#[derive(Debug, Clone)]
struct Phases<P> {
    list: Vec<(usize, P)>,
    phase: usize,
    /// `list[phase].1`, copied so the stages read it without indexing.
    current: P,
    /// First step of the next phase (`usize::MAX` after the last).
    next_start: usize,
}

impl<P: Copy> Phases<P> {
    /// `list` is in step order and starts at step 0.
    fn new(list: Vec<(usize, P)>) -> Self {
        Self {
            current: list[0].1,
            next_start: list.get(1).map_or(usize::MAX, |p| p.0),
            list,
            phase: 0,
        }
    }

    /// Move to the phase of step `n` (steps must not go back).
    #[inline]
    fn advance(&mut self, n: usize) {
        while n >= self.next_start {
            self.phase += 1;
            self.current = self.list[self.phase].1;
            self.next_start = self.list.get(self.phase + 1).map_or(usize::MAX, |p| p.0);
        }
    }

    /// Whether both switch on the same steps.
    fn same_starts<Q>(&self, other: &Phases<Q>) -> bool {
        self.list.len() == other.list.len() && self.list.iter().zip(&other.list).all(|(a, b)| a.0 == b.0)
    }
}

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
    fn rest() -> Self {
        Self {
            q: V3::zeros(),
            qd: V3::zeros(),
            u_f: V3::zeros(),
            xc: CtrlState::zeros(),
            iae: V3::zeros(),
            isv: V3::zeros(),
        }
    }

    fn is_runaway(&self) -> bool {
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

/// Everything the right-hand side needs that is fixed during a step.
struct Loop<'a> {
    plant: &'a PlantCoefficients,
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

/// The closed-loop right-hand side at one time: what one RK4 stage of a
/// run evaluates (ideal measurement), for benchmarks and tests. PID-SMC
/// goes through the generic step kernel (its `f64` case), the other laws
/// through the nalgebra path, as in a run.
pub struct Derivative<'a> {
    controller: &'a ControllerSpec,
    nominal: Plant,
    plant: PlantCoefficients,
    scale: f64,
    t: f64,
    r: RefSample,
    tau_d: V3,
}

impl<'a> Derivative<'a> {
    /// The right-hand side of `controller` on `sc` at time `t`: the plant
    /// phase, reference and active disturbance terms of that time.
    pub fn new(sc: &Scenario, controller: &'a ControllerSpec, t: f64) -> Result<Self> {
        sc.validate()?;
        controller.validate()?;
        crate::error::Range::Finite.check_all("t", &[t])?;
        let phases = sc.plant_phases();
        let plant = phases
            .iter()
            .rev()
            .find(|(t0, _)| *t0 <= t)
            .map_or(phases[0].1, |p| p.1);
        let on = &sc.disturbance.t_on;
        let mut unscaled = sc.disturbance.clone();
        unscaled.scale = 1.0;
        Ok(Self {
            controller,
            nominal: sc.nominal_plant(),
            plant: plant.coefficients(),
            scale: sc.disturbance.scale,
            t,
            r: sc.trajectory.sample(t),
            tau_d: unscaled.torque(t, |k| t >= on[k]),
        })
    }

    /// `dx/dt` at `x`.
    #[inline]
    pub fn eval(&self, x: &State) -> State {
        if let ControllerSpec::PidSmc(law) = self.controller {
            return kernel_derivative(&self.plant, law, self.scale, x, &self.r, self.tau_d);
        }
        let lp = Loop {
            plant: &self.plant,
            nominal: &self.nominal,
            controller: self.controller,
            gamma: self.controller.law().filter(),
            held: None,
        };
        lp.rhs(self.t, x, self.r, self.tau_d * self.scale).0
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
    let n_steps = checked_steps(sc, controller, opts)?;
    run(sc, controller, opts, n_steps)
}

/// The checks of [`simulate`] after validation: the grid, the recording
/// size, the stability bound if asked for. Returns the number of steps.
pub(crate) fn checked_steps(sc: &Scenario, controller: &ControllerSpec, opts: &SimOptions) -> Result<usize> {
    let n_steps = sc.check_grid(opts.dt)?;
    if opts.record_every > 0 {
        check_recording_size(n_steps, opts.record_every)?;
    }
    if opts.check_stability {
        stability::check_step(sc, controller, opts.dt)?;
    }
    Ok(n_steps)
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
    let mut run = Run::new(sc, controller, opts, n_steps)?;
    let mut signals = run.signals(sc);
    run_lockstep(std::slice::from_mut(&mut run), &mut signals, opts.interrupt)?;
    Ok(run.output())
}

/// One run advanced a step at a time: everything of [`simulate`] but the
/// time signals, which the caller supplies, so that a batch can step many
/// runs in lockstep with one [`Signals`] (see [`run_lockstep`]).
///
/// [`Run::step`] is the general (nalgebra) step; a PID-SMC run with ideal
/// measurement is stepped by the generic kernel of `lanes` instead, alone
/// or with others, which writes its state back here when it ends.
pub(crate) struct Run<'a> {
    controller: &'a ControllerSpec,
    nominal: Plant,
    phases: Phases<PlantCoefficients>,
    gamma: Option<V3>,
    held: Option<V3>,
    sensor: Option<Sensor>,
    sample_every: usize,
    scale: f64,
    dt: f64,
    n_steps: usize,
    t_final: f64,
    x: State,
    bm: BoundaryMetrics,
    record_every: usize,
    rec: Option<Recording>,
    steps: usize,
    status: Option<Status>,
    metrics: Metrics,
}

/// What decides a run's [`Signals`]: runs with equal keys can share one.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SignalKey {
    trajectory: crate::trajectory::Trajectory,
    disturbance: crate::disturbance::Disturbance,
    dt: f64,
    n_steps: usize,
}

impl<'a> Run<'a> {
    /// Set up a run of `n_steps` steps of `opts.dt` (already checked to be
    /// on the scenario's grid). No allocation happens after this.
    pub(crate) fn new(
        sc: &Scenario,
        controller: &'a ControllerSpec,
        opts: &SimOptions,
        n_steps: usize,
    ) -> Result<Self> {
        let dt = opts.dt;
        let nominal = sc.nominal_plant();
        let phases: Vec<(usize, PlantCoefficients)> = sc
            .plant_phases()
            .into_iter()
            .map(|(t, p)| Ok((on_grid("events.time", t, dt)?, p.coefficients())))
            .collect::<Result<_>>()?;
        let law = controller.law();
        let x = State::initial(sc, controller);
        let settle_step = (sc.settle_time / dt - 1e-6).ceil().max(0.0) as usize;
        let k = opts.record_every;
        let measured = sc.measurement.mode == Mode::Measured;
        let sample_every = if measured {
            on_grid("measurement.sample_time", sc.measurement.sample_time, dt)?.max(1)
        } else {
            1
        };
        let ts = sample_every as f64 * dt;
        Ok(Self {
            controller,
            nominal,
            phases: Phases::new(phases),
            gamma: law.filter(),
            held: None,
            sensor: measured.then(|| Sensor::new(&sc.measurement, ts, opts.seed, opts.stream)),
            sample_every,
            scale: sc.disturbance.scale,
            dt,
            n_steps,
            t_final: sc.t_final,
            x,
            bm: BoundaryMetrics::new(settle_step, n_steps),
            record_every: k,
            rec: (k > 0).then(|| Recording::with_capacity(n_steps / k + 1)),
            steps: 0,
            status: None,
            metrics: Metrics::nan(),
        })
    }

    /// The time-signal generator of this run's scenario.
    pub(crate) fn signals(&self, sc: &Scenario) -> Signals {
        Signals::new(&sc.trajectory, &sc.disturbance, self.dt, self.on_steps(sc))
    }

    fn on_steps(&self, sc: &Scenario) -> Vec<usize> {
        // Checked by `check_grid` before a run is set up.
        sc.disturbance
            .t_on
            .iter()
            .map(|&t| on_grid("disturbance.t_on", t, self.dt).unwrap_or(usize::MAX))
            .collect()
    }

    /// The key of [`Run::signals`].
    pub(crate) fn signal_key(&self, sc: &Scenario) -> SignalKey {
        let mut disturbance = sc.disturbance.clone();
        disturbance.scale = 1.0;
        SignalKey {
            trajectory: sc.trajectory.clone(),
            disturbance,
            dt: self.dt,
            n_steps: self.n_steps,
        }
    }

    fn running(&self) -> bool {
        self.status.is_none()
    }

    #[inline]
    fn looped(&self) -> Loop<'_> {
        Loop {
            plant: &self.phases.current,
            nominal: &self.nominal,
            controller: self.controller,
            gamma: self.gamma,
            held: self.held,
        }
    }

    /// Step `n` (from `t = n dt`), with the signals of that step.
    #[inline]
    fn step(&mut self, n: usize, nodes: &Nodes) {
        let dt = self.dt;
        self.phases.advance(n);
        let t = n as f64 * dt;
        if let Some(sensor) = self.sensor.as_mut() {
            if n % self.sample_every == 0 {
                // Sample, run the law once, hold its output (ZOH).
                let est = sensor.sample(&self.x.q);
                let ts = self.sample_every as f64 * dt;
                let (u, dxc) = self
                    .looped()
                    .law_at(t, est.q, est.qd, est.qdd, &self.x.xc, &nodes.r[0]);
                self.x.xc += dxc * ts;
                self.held = Some(u);
            }
        }
        let scale = self.scale;
        let lp = self.looped();
        let (x_next, out) = rk4_step_nodes(
            |node, xs: &State| {
                lp.rhs(
                    t + 0.5 * dt * node as f64,
                    xs,
                    nodes.r[node],
                    nodes.tau_d[node] * scale,
                )
            },
            &self.x,
            dt,
        );
        self.bm.observe(n, &out.e, &out.u_app);
        if let Some(rec) = self.rec.as_mut() {
            if n % self.record_every == 0 {
                rec.push(t, &self.x, &out);
            }
        }
        self.x = x_next;
        self.steps = n + 1;
        if self.x.is_runaway() {
            self.status = Some(Status::Diverged {
                t: self.steps as f64 * dt,
            });
        } else if self.steps == self.n_steps {
            self.status = Some(Status::Ok);
        }
    }

    /// Close a run after its last step: a finished run's signals at
    /// `t_final` (`current`, the generator's output after the last step)
    /// need one more evaluation of the right-hand side; a diverged run
    /// keeps NaN metrics.
    fn close(&mut self, current: (RefSample, V3)) {
        if self.status != Some(Status::Ok) {
            return;
        }
        let n = self.steps;
        self.phases.advance(n);
        let t = n as f64 * self.dt;
        let (r, tau_d) = current;
        let (_, out) = self.looped().rhs(t, &self.x, r, tau_d * self.scale);
        self.bm.observe(n, &out.e, &out.u_app);
        if let Some(rec) = self.rec.as_mut() {
            if n % self.record_every == 0 {
                rec.push(t, &self.x, &out);
            }
        }
        self.metrics = self.bm.finish(self.x.iae, self.x.isv, self.t_final);
    }

    /// The result (after [`run_lockstep`]).
    pub(crate) fn output(self) -> SimOutput {
        SimOutput {
            status: self.status.unwrap_or(Status::Ok),
            metrics: self.metrics,
            steps: self.steps,
            state: self.x,
            recording: self.rec,
        }
    }
}

/// Step every run in `runs` to its end, in lockstep, with the signals of
/// one shared generator (the runs' [`SignalKey`]s must be equal). A run
/// that diverges stops; the others go on.
pub(crate) fn run_lockstep(
    runs: &mut [Run<'_>],
    signals: &mut Signals,
    interrupt: Option<&(dyn Fn() -> bool + Sync)>,
) -> Result<()> {
    let n_steps = runs.first().map_or(0, |r| r.n_steps);
    for run in runs.iter_mut() {
        if n_steps == 0 {
            run.status = Some(Status::Ok);
        }
    }
    // The runs that qualify (PID-SMC, ideal measurement) go through the
    // generic kernel: LANES at a time in SIMD lanes (among those compatible
    // with each other), a lone one as f64. The others step one by one.
    let mut in_kernel = vec![false; runs.len()];
    let mut groups = Vec::new();
    let mut pending: Vec<usize> = (0..runs.len()).filter(|&i| qualifies(&runs[i])).collect();
    while let Some(&first) = pending.first() {
        let (same, rest): (Vec<usize>, Vec<usize>) =
            pending.iter().partition(|&&i| compatible(&runs[first], &runs[i]));
        pending = rest;
        for chunk in same.chunks(LANES) {
            chunk.iter().for_each(|&i| in_kernel[i] = true);
            groups.push(if chunk.len() == 1 {
                Group::One(LaneGroup::new(runs, chunk))
            } else {
                Group::Lanes(LaneGroup::new(runs, chunk))
            });
        }
    }
    for n in 0..n_steps {
        let nodes = signals.step(n);
        let mut any = false;
        for g in groups.iter_mut() {
            any |= g.step(n, &nodes, runs);
        }
        for (run, _) in runs
            .iter_mut()
            .zip(&in_kernel)
            .filter(|(r, &k)| !k && r.running())
        {
            run.step(n, &nodes);
            any = true;
        }
        if !any {
            break;
        }
        if (n + 1) % 8192 == 0 {
            if let Some(stop) = interrupt {
                if stop() {
                    return Err(Error::Interrupted);
                }
            }
        }
    }
    let current = signals.current(n_steps);
    for run in runs.iter_mut() {
        run.close(current);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The generic kernel's right-hand side is `Loop::rhs`'s filtered,
    /// ideal branch operation for operation: bit-identical derivatives.
    #[test]
    fn kernel_rhs_is_loop_rhs_bit_for_bit() {
        let mut sc = Scenario::paper();
        sc.disturbance.scale = 1.3;
        let c = ControllerSpec::by_name("pid_smc").unwrap();
        for k in 0..50 {
            let t = 0.123 * k as f64;
            let d = Derivative::new(&sc, &c, t).unwrap();
            let x0 = State::initial(&sc, &c);
            let f = k as f64;
            let x = State {
                q: x0.q + V3::new(0.1 * f.sin(), -0.05 * f, 0.3 * f.cos()),
                qd: V3::new(f.cos(), 0.5 - 0.1 * f, -0.0),
                u_f: V3::new(3.0 * f.sin(), -2.0, 0.01 * f),
                xc: CtrlState::from_fn(|i, _| if i < 3 { 0.02 * f - i as f64 } else { 0.0 }),
                ..x0
            };
            let lp = Loop {
                plant: &d.plant,
                nominal: &d.nominal,
                controller: &c,
                gamma: c.law().filter(),
                held: None,
            };
            let want = lp.rhs(t, &x, d.r, d.tau_d * d.scale).0;
            let got = d.eval(&x);
            let bits = |s: &State| {
                let v: Vec<u64> = [s.q, s.qd, s.u_f, s.iae, s.isv]
                    .iter()
                    .flat_map(|v| v.iter().map(|x| x.to_bits()))
                    .chain(s.xc.iter().map(|x| x.to_bits()))
                    .collect();
                v
            };
            assert_eq!(bits(&got), bits(&want), "t = {t}");
        }
    }
}
