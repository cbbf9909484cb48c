//! One run: its set-up checks, its state and the general step.

use super::lanes::LaneEnd;
use super::lockstep::Kernel;
use super::phases::Phases;
use super::rhs::{Drive, Loop};
use super::types::{Recording, SimOptions, SimOutput, StageOut, State, Status};
use crate::controllers::model::NominalModel;
use crate::controllers::ControllerSpec;
use crate::error::{Error, Result};
use crate::integrator::{rk4_step_stages, Stages};
use crate::measurement::{Mode, Sensor};
use crate::metrics::{BoundaryMetrics, Metrics};
use crate::plant::{Plant, PlantCoefficients};
use crate::real::Real;
use crate::scenario::{on_grid, Scenario};
use crate::signals::{Nodes, Signals};
use crate::stability;
use crate::trajectory::RefSample;
use crate::trig::StageSines;
use crate::V3;

/// The checks of [`super::simulate`] after validation: the grid, the recording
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
            )
            .into(),
        });
    }
    Ok(())
}

/// One run advanced a step at a time: everything of [`super::simulate`] but the
/// time signals, which the caller supplies, so that a batch can step many
/// runs in lockstep with one [`Signals`] (see [`super::run_lockstep`]).
///
/// [`Run::step`] is the general (nalgebra) step; a run of one of the four
/// laws with ideal measurement and no recording is stepped by the generic
/// kernel of `lanes` instead, alone
/// or with others, which writes its state back here when it ends.
pub(crate) struct Run<'a> {
    pub(super) controller: &'a ControllerSpec,
    /// The step code of this run ([`Kernel`]'s rule).
    pub(super) kernel: Kernel,
    pub(super) nominal: Plant,
    /// The nominal model the model-based laws evaluate, built once.
    pub(super) model: NominalModel,
    pub(super) phases: Phases<PlantCoefficients>,
    drive: Drive,
    pub(super) sensor: Option<Sensor>,
    sample_every: usize,
    pub(super) scale: f64,
    pub(super) dt: f64,
    pub(super) n_steps: usize,
    t_final: f64,
    pub(super) x: State,
    pub(super) bm: BoundaryMetrics,
    record_every: usize,
    pub(super) rec: Option<Recording>,
    steps: usize,
    status: Option<Status>,
    diverged_at: Option<f64>,
    metrics: Metrics,
}

/// What decides a run's [`Signals`]: runs with equal keys can share one.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SignalKey {
    trajectory: crate::trajectory::Trajectory,
    disturbance: crate::disturbance::Disturbance,
    pub(super) dt: f64,
    pub(super) n_steps: usize,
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
            kernel: Kernel::choose(controller, measured, k > 0),
            model: NominalModel::new(&nominal),
            nominal,
            phases: Phases::new(phases),
            drive: Drive::new(law.filter(), measured),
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
            // A run of no steps is over before it starts.
            status: (n_steps == 0).then_some(Status::Ok),
            diverged_at: None,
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

    pub(super) fn running(&self) -> bool {
        self.status.is_none()
    }

    #[inline]
    fn looped(&self) -> Loop<'_> {
        Loop {
            plant: &self.phases.current,
            nominal: &self.nominal,
            model: &self.model,
            controller: self.controller,
            drive: self.drive,
            amplifier: &self.nominal.actuator,
        }
    }

    /// Step `n` (from `t = n dt`), with the signals of that step.
    // Always inlined: into `lockstep::GeneralSteps`, so it is compiled for
    // each instruction set.
    #[inline(always)]
    pub(super) fn step(&mut self, n: usize, nodes: &Nodes) {
        let dt = self.dt;
        self.phases.advance(n);
        let t = n as f64 * dt;
        if let Some(sensor) = self.sensor.as_mut() {
            if n % self.sample_every == 0 {
                // Sample, run the law once, hold its output (ZOH).
                let est = sensor.sample(&self.x.q);
                let ts = self.sample_every as f64 * dt;
                let sc = Real::sin_cos(est.q[1]);
                let (u, dxc) = self
                    .looped()
                    .law_at(t, est.q, sc, est.qd, est.qdd, &self.x.xc, &nodes.r[0]);
                self.x.xc += dxc * ts;
                self.drive.hold(u);
            }
        }
        let mut rhs = GeneralRhs {
            lp: self.looped(),
            t,
            dt,
            nodes,
            scale: self.scale,
            sines: StageSines::new(),
        };
        let (x_next, out) = rk4_step_stages(&mut rhs, &self.x, dt);
        self.bm.observe(n, &out.e, &out.u_app);
        if let Some(rec) = self.rec.as_mut() {
            if n % self.record_every == 0 {
                rec.push(t, &self.x, &out);
            }
        }
        self.x = x_next;
        self.steps = n + 1;
        let diverged = self.x.is_runaway();
        self.settle(diverged);
    }

    /// After a step: diverged, finished, or still running.
    #[inline]
    fn settle(&mut self, diverged: bool) {
        if diverged {
            self.status = Some(Status::Diverged);
            self.diverged_at = Some(self.steps as f64 * self.dt);
        } else if self.steps == self.n_steps {
            self.status = Some(Status::Ok);
        }
    }

    /// Take the end of a run stepped by the generic kernel.
    pub(super) fn end(&mut self, end: LaneEnd) {
        self.x = end.x;
        self.steps = end.steps;
        self.bm = end.bm;
        self.settle(end.diverged);
    }

    /// Close a run after its last step: a finished run's signals at
    /// `t_final` (`current`, the generator's output after the last step)
    /// need one more evaluation of the right-hand side; a diverged run
    /// keeps NaN metrics.
    pub(super) fn close(&mut self, current: (RefSample, V3)) {
        if self.status != Some(Status::Ok) {
            return;
        }
        let n = self.steps;
        self.phases.advance(n);
        let t = n as f64 * self.dt;
        let (r, tau_d) = current;
        let sc = Real::sin_cos(self.x.q[1]);
        let (_, out) = self.looped().rhs(t, &self.x, sc, r, tau_d * self.scale);
        self.bm.observe(n, &out.e, &out.u_app);
        if let Some(rec) = self.rec.as_mut() {
            if n % self.record_every == 0 {
                rec.push(t, &self.x, &out);
            }
        }
        self.metrics = self.bm.finish(self.x.iae, self.x.isv, self.t_final);
    }

    /// The result (after [`super::run_lockstep`]).
    pub(crate) fn output(self) -> SimOutput {
        SimOutput {
            status: self.status.unwrap_or(Status::Ok),
            diverged_at: self.diverged_at,
            metrics: self.metrics,
            steps: self.steps,
            state: self.x,
            recording: self.rec,
        }
    }
}

/// [`Loop::rhs`] at the nodes of one step, as RK4's [`Stages`]: a type,
/// not a closure, so that its `at` is always inlined (into
/// `lockstep::GeneralSteps`, compiled for each instruction set).
struct GeneralRhs<'a> {
    lp: Loop<'a>,
    t: f64,
    dt: f64,
    nodes: &'a Nodes,
    scale: f64,
    /// `sin_cos(q2)` of the step's stages, by the lane kernel's rule.
    sines: StageSines<f64>,
}

impl Stages<State, StageOut> for GeneralRhs<'_> {
    #[inline(always)]
    fn at(&mut self, node: usize, xs: &State) -> (State, StageOut) {
        let sc = self.sines.at(xs.q[1], &());
        self.lp.rhs(
            self.t + 0.5 * self.dt * node as f64,
            xs,
            sc,
            self.nodes.r[node],
            self.nodes.tau_d[node] * self.scale,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_of<'a>(sc: &Scenario, c: &'a ControllerSpec, dt: f64) -> Run<'a> {
        // Set up only (no step is taken): the stability bound is not needed.
        let mut opts = SimOptions::new(dt);
        opts.check_stability = false;
        let n = checked_steps(sc, c, &opts).unwrap();
        Run::new(sc, c, &opts, n).unwrap()
    }

    /// [`Scenario::plant_at`] and [`Scenario::phases`] are the plants the
    /// run steps with: at every step `n`, the run's phase table holds the
    /// coefficients of `plant_at(n dt)` (events out of time order, two at
    /// one time, one at 0).
    #[test]
    fn plant_at_is_the_plant_of_each_step() {
        let mut sc = Scenario::paper();
        sc.t_final = 0.03;
        let mut s = |p: &str, v: &[f64]| sc.set_params(&[(p, v)]).unwrap();
        s("events.count", &[4.0]);
        s("events.time", &[0.02, 0.005, 0.005, 0.0]);
        s(
            "events.mass_delta",
            &[0.1, 0.2, 0.3, -0.1, 0.0, 0.05, 0.3, 0.1, 0.0, 0.2, 0.2, 0.2],
        );
        s(
            "events.viscous",
            &[0.5, 0.6, 0.7, 0.1, 0.2, 0.3, 0.9, 0.8, 0.7, 0.0, 0.4, 0.0],
        );
        let c = ControllerSpec::by_name("pid_smc").unwrap();
        let dt = 1e-3;
        let mut run = run_of(&sc, &c, dt);
        for n in 0..=30 {
            run.phases.advance(n);
            let t = n as f64 * dt;
            assert_eq!(run.phases.current, sc.plant_at(t).coefficients(), "step {n}");
        }
        let phases = sc.phases();
        assert_eq!(phases.len(), 5);
        assert_eq!(
            phases.iter().map(|p| p.start).collect::<Vec<_>>(),
            [0.0, 0.0, 0.005, 0.005, 0.02]
        );
        for (a, b) in phases.iter().zip(&phases[1..]) {
            assert_eq!(a.end, b.start);
        }
        assert_eq!(phases[4].end, f64::INFINITY);
        // The masses are cumulative in time order (docs/model.md section 8):
        // m1 after every event = 1.0 + 0.2 + 0.3 - 0.1 + 0.1.
        assert!((phases[4].plant.robot.mass[0] - 1.5).abs() < 1e-15);
        assert_eq!(phases[4].plant.robot.viscous, [0.5, 0.6, 0.7]);
    }

    /// [`Scenario::reference_at`] and [`Scenario::disturbance_at`] are the
    /// signals the run's generator gives at each step start and mid-step
    /// (rotation drift below 1e-12), including the steps at which the
    /// paper's disturbance terms switch on (1.5 s and 2 s).
    #[test]
    fn reference_and_disturbance_at_are_the_run_signals() {
        let mut sc = Scenario::paper();
        sc.t_final = 2.5;
        sc.disturbance.scale = 1.3;
        let c = ControllerSpec::by_name("smc").unwrap();
        let dt = 1e-3;
        let run = run_of(&sc, &c, dt);
        let mut signals = run.signals(&sc);
        let mut worst: f64 = 0.0;
        for n in 0..run.n_steps {
            let nodes = signals.step(n);
            for (node, t) in [(0, n as f64 * dt), (1, (n as f64 + 0.5) * dt)] {
                let r = sc.reference_at(t);
                let (q, qd, qdd) = (nodes.r[node].q, nodes.r[node].qd, nodes.r[node].qdd);
                worst = worst
                    .max((q - r.q).abs().max())
                    .max((qd - r.qd).abs().max() / 10.0)
                    .max((qdd - r.qdd).abs().max() / 100.0)
                    .max(
                        (nodes.tau_d[node] * sc.disturbance.scale - sc.disturbance_at(t))
                            .abs()
                            .max()
                            / 10.0,
                    );
            }
        }
        assert!(worst < 1e-12, "worst deviation {worst:e}");
        // The switch-on: on from the step that starts at t_on.
        let on = |t: f64| sc.disturbance_at(t) - Scenario::paper().disturbance.torque(t, |k| k == 0) * 1.3;
        assert_eq!(on(1.5 - dt), V3::zeros());
        assert!(on(1.5).abs().min() > 0.0 || on(1.5 + dt).abs().min() > 0.0);
        let h = 1e-6;
        let fd = (sc.disturbance_at(1.7 + h) - sc.disturbance_at(1.7 - h)) / (2.0 * h);
        assert!((fd - sc.disturbance_rate_at(1.7)).abs().max() < 1e-6);
    }
}
