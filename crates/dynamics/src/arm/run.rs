//! [`simulate_arm`]: one run of an [`ArmScenario`] under a law, classic
//! RK4 over a flat state `[q, qd, u_f, iae, isv, xc]` in buffers allocated
//! once at set-up.
//!
//! As in the SCARA's loop ([`crate::closed_loop`]): events and disturbance
//! switches take effect at the step boundary of their time; behind the
//! filter the motor sees the state `u_f`, so the true acceleration is
//! known before the law runs; IAE and ISV are states; `max |e|` and the
//! chattering are sampled at step boundaries; a run whose state runs away
//! stops as diverged with its time.

use super::laws::{ArmCtx, ArmLaw, LawWork, Motors};
use super::scenario::ArmScenario;
use crate::closed_loop::{exceeds, SimOptions, Status, RUNAWAY_Q, RUNAWAY_QD};
use crate::controllers::ControllerSpec;
use crate::error::{Error, Result};
use crate::integrator::STAGES;
use crate::measurement::{Mode, Sensor};
use crate::multibody::dynamics::{aba_kernel, KernelModel};
use crate::multibody::{Model, Workspace};
use crate::params::Params;
use crate::scenario::{on_grid, MAX_STEPS};

/// Signals recorded every `record_every` steps, row-major `(rows, n)`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ArmRecording {
    /// Times, s.
    pub t: Vec<f64>,
    /// Joint positions.
    pub q: Vec<f64>,
    /// Joint velocities.
    pub qd: Vec<f64>,
    /// Reference.
    pub q_des: Vec<f64>,
    /// Tracking error.
    pub e: Vec<f64>,
    /// Voltage reaching the motors.
    pub u: Vec<f64>,
    /// Controller output (before the filter and the voltage limit).
    pub u_cmd: Vec<f64>,
}

/// The outcome of [`simulate_arm`].
#[derive(Debug, Clone, PartialEq)]
pub struct ArmOutput {
    /// `Ok` or `Diverged`.
    pub status: Status,
    /// When the run diverged, s.
    pub diverged_at: Option<f64>,
    /// Steps taken.
    pub steps: usize,
    /// IAE per joint (eq 62); NaN if diverged.
    pub iae: Vec<f64>,
    /// ISV per joint (eq 63) of the applied voltage; NaN if diverged.
    pub isv: Vec<f64>,
    /// `max |e|` at the boundaries from the settling time; NaN if diverged.
    pub max_error: Vec<f64>,
    /// Total variation of the applied voltage per second; NaN if diverged.
    pub chattering: Vec<f64>,
    /// The signals, if asked for.
    pub recording: Option<ArmRecording>,
}

/// The right-hand side's fixed parts and scratch buffers.
struct Loop<'a> {
    n: usize,
    law: &'a ArmLaw,
    nominal: &'a Model,
    nominal_kernel: &'a KernelModel,
    motors: &'a Motors,
    u_max: &'a [f64],
    work: LawWork,
    ws: Workspace,
    u: Vec<f64>,
    u_app: Vec<f64>,
    qdd: Vec<f64>,
    tau: Vec<f64>,
    fric: Vec<f64>,
    /// Measured mode: the law's output held since the last sample (ZOH);
    /// the law then does not run at the RK4 stages.
    held: Option<Vec<f64>>,
}

impl Loop<'_> {
    /// `dx = f(x)` at one stage, `r` the reference there, `tau_d` the
    /// disturbance, `plant` the phase's model and its kernel form; leaves
    /// `u`, `u_app` for the caller.
    fn eval(&mut self, plant: Plant<'_>, x: &[f64], r: [&[f64]; 3], tau_d: &[f64], dx: &mut [f64]) {
        let n = self.n;
        let (q, rest) = x.split_at(n);
        let (qd, rest) = rest.split_at(n);
        let (u_f, rest) = rest.split_at(n);
        let xc = &rest[2 * n..];
        let (dq, drest) = dx.split_at_mut(n);
        let (dqd, drest) = drest.split_at_mut(n);
        let (du_f, drest) = drest.split_at_mut(n);
        let (diae, drest) = drest.split_at_mut(n);
        let (disv, dxc) = drest.split_at_mut(n);
        dq.copy_from_slice(qd);
        let filter = self.law.filter();
        if filter.is_some() {
            // Behind the filter the motors see the state u_f.
            self.clamp_into_u_app(u_f);
            self.acceleration(plant, q, qd, tau_d);
        } else {
            self.qdd.fill(0.0);
        }
        let cx = ArmCtx {
            q,
            qd,
            qdd: &self.qdd,
            r,
            nominal: self.nominal,
            nominal_kernel: self.nominal_kernel,
            motors: self.motors,
        };
        match &self.held {
            Some(h) => {
                self.u.copy_from_slice(h);
                dxc.fill(0.0);
            }
            None => self.law.control(&cx, xc, &mut self.work, &mut self.u, dxc),
        }
        match filter {
            Some(gamma) => {
                for i in 0..n {
                    du_f[i] = gamma[i] * (self.u[i] - u_f[i]); // eq 13
                }
            }
            None => {
                du_f.fill(0.0);
                let u = std::mem::take(&mut self.u);
                self.clamp_into_u_app(&u);
                self.u = u;
                self.acceleration(plant, q, qd, tau_d);
            }
        }
        dqd.copy_from_slice(&self.qdd);
        for i in 0..n {
            diae[i] = (r[0][i] - q[i]).abs();
            disv[i] = self.u_app[i] * self.u_app[i];
        }
    }

    /// Measured mode at a sample: the law on the estimates `y`, `yd`,
    /// `ydd` (reference `r`), its output held from now, its states
    /// advanced by forward Euler over the sample period `ts`.
    #[allow(clippy::too_many_arguments)]
    fn sample(
        &mut self,
        y: &[f64],
        yd: &[f64],
        ydd: &[f64],
        r: [&[f64]; 3],
        xc: &mut [f64],
        ts: f64,
        dxc: &mut [f64],
    ) {
        let cx = ArmCtx {
            q: y,
            qd: yd,
            qdd: ydd,
            r,
            nominal: self.nominal,
            nominal_kernel: self.nominal_kernel,
            motors: self.motors,
        };
        let held = self.held.as_mut().expect("measured mode holds an output");
        self.law.control(&cx, xc, &mut self.work, held, dxc);
        for (x, d) in xc.iter_mut().zip(dxc.iter()) {
            *x += d * ts;
        }
    }

    fn clamp_into_u_app(&mut self, u: &[f64]) {
        for ((a, &v), &m) in self.u_app.iter_mut().zip(u).zip(self.u_max) {
            *a = v.clamp(-m, m);
        }
    }

    /// `(M + N^2 Jm) qdd = N Kt u_app - C qd - G - F(qd) - N^2 Dm qd - tau_d`
    /// (eq 5 in torque units) by ABA with the rotors as armature.
    fn acceleration(&mut self, plant: Plant<'_>, q: &[f64], qd: &[f64], tau_d: &[f64]) {
        plant.model.friction(qd, &mut self.fric);
        let m = self.motors;
        for i in 0..self.n {
            self.tau[i] =
                m.torque_per_volt[i] * self.u_app[i] - self.fric[i] - m.damping[i] * qd[i] - tau_d[i];
        }
        aba_kernel(
            plant.kernel,
            &mut self.ws.tree,
            q,
            qd,
            &self.tau,
            Some(&m.inertia),
            &mut self.qdd,
        );
    }
}

/// A phase's plant: the model and its kernel form, built once per phase
/// (what `Model::aba_with_armature` would rebuild on every call).
#[derive(Clone, Copy)]
struct Plant<'a> {
    model: &'a Model,
    kernel: &'a KernelModel,
}

/// The time signals at the three RK4 nodes of a step (`t`, `t + h/2`,
/// `t + h`): reference rows `[q, qd, qdd]` and the disturbance.
pub(super) struct Nodes {
    pub(super) r: [[Vec<f64>; 3]; 3],
    pub(super) tau_d: [Vec<f64>; 3],
}

impl Nodes {
    pub(super) fn new(n: usize) -> Self {
        let z = || vec![0.0; n];
        Self {
            r: [[z(), z(), z()], [z(), z(), z()], [z(), z(), z()]],
            tau_d: [z(), z(), z()],
        }
    }

    pub(super) fn fill(&mut self, sc: &ArmScenario, node: usize, t: f64, active: &[bool]) {
        let [q, qd, qdd] = &mut self.r[node];
        sc.trajectory.sample_into(t, q, qd, qdd);
        sc.disturbance
            .torque_into(t, |k| active[k], &mut self.tau_d[node]);
    }

    /// Node 0 of the next step: the reference of this step's node 2 (the
    /// same time, `(n + 1) dt`), the disturbance anew (its active terms may
    /// switch at the boundary).
    pub(super) fn advance(&mut self, sc: &ArmScenario, t: f64, active: &[bool]) {
        let [a, _, c] = &mut self.r;
        std::mem::swap(a, c);
        sc.disturbance.torque_into(t, |k| active[k], &mut self.tau_d[0]);
    }

    fn r(&self, node: usize) -> [&[f64]; 3] {
        let [a, b, c] = &self.r[node];
        [a, b, c]
    }
}

/// The boundary-sampled indices and the recording.
struct Boundary {
    n: usize,
    settle_step: usize,
    n_steps: usize,
    record_every: usize,
    max_error: Vec<f64>,
    variation: Vec<f64>,
    prev_u: Option<Vec<f64>>,
    rec: Option<ArmRecording>,
}

impl Boundary {
    /// Boundary `k` at time `t`: error `e`, applied and commanded voltage,
    /// state `x`, reference position `r`.
    #[allow(clippy::too_many_arguments)]
    fn observe(&mut self, k: usize, e: &[f64], u_app: &[f64], u_cmd: &[f64], x: &[f64], r: &[f64], t: f64) {
        let n = self.n;
        if k >= self.settle_step || k == self.n_steps {
            for (m, v) in self.max_error.iter_mut().zip(e) {
                *m = m.max(v.abs());
            }
        }
        match self.prev_u.as_mut() {
            Some(p) => {
                for i in 0..n {
                    self.variation[i] += (u_app[i] - p[i]).abs();
                }
                p.copy_from_slice(u_app);
            }
            None => self.prev_u = Some(u_app.to_vec()),
        }
        if let Some(rec) = self.rec.as_mut() {
            if k % self.record_every == 0 {
                rec.t.push(t);
                rec.q.extend_from_slice(&x[..n]);
                rec.qd.extend_from_slice(&x[n..2 * n]);
                rec.q_des.extend_from_slice(r);
                rec.e.extend_from_slice(e);
                rec.u.extend_from_slice(u_app);
                rec.u_cmd.extend_from_slice(u_cmd);
            }
        }
    }
}

pub(super) fn runaway(x: &[f64], n: usize) -> bool {
    x.iter()
        .enumerate()
        .any(|(i, &v)| exceeds(v, runaway_bound(i, n)))
}

/// The bound on `|x[i]|` of a state of `n` joints past which the run has
/// run away (`q`, then `qd`; the other states only finite).
pub(super) fn runaway_bound(i: usize, n: usize) -> f64 {
    if i < n {
        RUNAWAY_Q
    } else if i < 2 * n {
        RUNAWAY_QD
    } else {
        f64::MAX
    }
}

/// A run's checked set-up: the law, the step count, the plant of each
/// phase with its first step, the disturbance switch-on steps, the motors
/// and the first step of the `max |e|` window.
pub(super) struct Setup {
    pub(super) law: ArmLaw,
    pub(super) n_steps: usize,
    pub(super) phases: Vec<(usize, Model)>,
    pub(super) on_step: Vec<usize>,
    pub(super) motors: Motors,
    pub(super) settle_step: usize,
}

impl Setup {
    /// Validate `sc` and `controller` for a run of step `opts.dt` (the
    /// step bound if `opts.check_stability`) and set it up.
    pub(super) fn new(sc: &ArmScenario, controller: &ControllerSpec, opts: &SimOptions) -> Result<Self> {
        sc.validate()?;
        controller.validate()?;
        let n = sc.dof();
        let law = ArmLaw::from_spec(controller, n)?;
        let dt = opts.dt;
        let steps_f = sc.t_final / dt;
        if dt > 0.0 && steps_f > MAX_STEPS as f64 {
            return Err(Error::TooLarge {
                path: "dt".into(),
                value: dt,
                limit: MAX_STEPS as f64,
                what: format!("t_final / dt = {} RK4 steps", crate::error::num(steps_f.round())),
                hint: "use a larger dt".into(),
            });
        }
        let n_steps = sc.check_grid(dt)?;
        if opts.check_stability {
            super::stability::check_step(sc, &law, dt)?;
        }
        let phases: Vec<(usize, Model)> = sc
            .phases()
            .into_iter()
            .map(|(t, m)| Ok((on_grid("events.time", t, dt)?, m)))
            .collect::<Result<_>>()?;
        let on_step: Vec<usize> = sc
            .disturbance
            .t_on
            .iter()
            .map(|&t| on_grid("disturbance.t_on", t, dt))
            .collect::<Result<_>>()?;
        let motors = Motors {
            inertia: sc.actuator.reflected_inertia(),
            damping: sc.actuator.reflected_damping(),
            torque_per_volt: sc.actuator.torque_per_volt(),
        };
        let settle_step = ((sc.settle_time / dt - 1e-6).ceil().max(0.0) as usize).min(n_steps);
        Ok(Self {
            law,
            n_steps,
            phases,
            on_step,
            motors,
            settle_step,
        })
    }
}

/// Validate, then run `sc` under `controller` with classic RK4 of step
/// `opts.dt` (`opts.record_every`, `opts.interrupt` as for
/// [`crate::simulate`]; `opts.check_stability` refuses a step beyond the
/// RK4 bound, [`super::step_bound`]; in measured mode `opts.seed` and
/// `opts.stream` key the noise, as for the SCARA).
pub fn simulate_arm(sc: &ArmScenario, controller: &ControllerSpec, opts: &SimOptions) -> Result<ArmOutput> {
    let Setup {
        law,
        n_steps,
        phases,
        on_step,
        motors,
        settle_step,
    } = Setup::new(sc, controller, opts)?;
    let n = sc.dof();
    let dt = opts.dt;
    let nominal = &phases[0].1;
    let kernels: Vec<KernelModel> = phases.iter().map(|(_, m)| KernelModel::of(m)).collect();
    let plant_of = |p: usize| Plant {
        model: &phases[p].1,
        kernel: &kernels[p],
    };
    let ns = law.states(n);
    let len = 5 * n + ns;
    let mut x = vec![0.0; len];
    x[..n].copy_from_slice(&sc.initial_q);
    x[n..2 * n].copy_from_slice(&sc.initial_qd);
    law.initial_state(nominal, &mut x[5 * n..]);
    let mut lp = Loop {
        n,
        law: &law,
        nominal,
        nominal_kernel: &kernels[0],
        motors: &motors,
        u_max: &sc.actuator.u_max,
        work: law.work(n),
        ws: nominal.workspace(),
        u: vec![0.0; n],
        u_app: vec![0.0; n],
        qdd: vec![0.0; n],
        tau: vec![0.0; n],
        fric: vec![0.0; n],
        held: None,
    };
    // Measured mode: sample every `sample_every` steps (docs/model.md section 15).
    let measured = sc.measurement.mode == Mode::Measured;
    let sample_every = if measured {
        on_grid("measurement.sample_time", sc.measurement.sample_time, dt)?.max(1)
    } else {
        1
    };
    let ts = sample_every as f64 * dt;
    let mut sensor = measured.then(|| {
        let m = &sc.measurement;
        Sensor::for_joints(&m.noise_std, m.bandwidth, ts, opts.seed, opts.stream)
    });
    if measured {
        lp.held = Some(vec![0.0; n]);
    }
    let (mut y, mut yd, mut ydd, mut dxc) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; ns]);
    // RK4 through `integrator::STAGES` (as the lane groups): the current
    // stage's derivative, the weighted sum so far, the stage's state.
    let (mut k, mut sum, mut tmp) = (vec![0.0; len], vec![0.0; len], vec![0.0; len]);
    let mut bd = Boundary {
        n,
        settle_step,
        n_steps,
        record_every: opts.record_every,
        max_error: vec![0.0; n],
        variation: vec![0.0; n],
        prev_u: None,
        rec: (opts.record_every > 0).then(ArmRecording::default),
    };
    let mut nodes = Nodes::new(n);
    let mut active = vec![false; on_step.len()];
    let mut phase = 0;
    let mut status = None;
    let mut diverged_at = None;
    let mut steps = 0;
    let mut e = vec![0.0; n];
    for step in 0..n_steps {
        if step % 1024 == 0 {
            if let Some(stop) = opts.interrupt {
                if stop() {
                    return Err(Error::Interrupted);
                }
            }
        }
        let t = step as f64 * dt;
        while phase + 1 < phases.len() && phases[phase + 1].0 <= step {
            phase += 1;
        }
        for (a, &s) in active.iter_mut().zip(&on_step) {
            *a = step >= s;
        }
        if step == 0 {
            nodes.fill(sc, 0, t, &active);
        } else {
            nodes.advance(sc, t, &active);
        }
        nodes.fill(sc, 1, t + 0.5 * dt, &active);
        nodes.fill(sc, 2, (step + 1) as f64 * dt, &active);
        let plant = plant_of(phase);
        if let Some(s) = sensor.as_mut() {
            if step % sample_every == 0 {
                // Sample, run the law once, hold its output (ZOH).
                s.sample_into(&x[..n], &mut y, &mut yd, &mut ydd);
                lp.sample(&y, &yd, &ydd, nodes.r(0), &mut x[5 * n..], ts, &mut dxc);
            }
        }
        lp.eval(plant, &x, nodes.r(0), &nodes.tau_d[0], &mut k);
        for i in 0..n {
            e[i] = nodes.r[0][0][i] - x[i];
        }
        bd.observe(step, &e, &lp.u_app, &lp.u, &x, &nodes.r[0][0], t);
        sum.copy_from_slice(&k);
        for &(node, c, w) in &STAGES[1..] {
            let c = c * dt;
            for (o, (a, b)) in tmp.iter_mut().zip(x.iter().zip(&k)) {
                *o = a + c * b;
            }
            lp.eval(plant, &tmp, nodes.r(node), &nodes.tau_d[node], &mut k);
            for (o, b) in sum.iter_mut().zip(&k) {
                *o += w * b;
            }
        }
        let sixth = dt / 6.0;
        for (xi, s) in x.iter_mut().zip(&sum) {
            *xi += sixth * s;
        }
        steps = step + 1;
        if runaway(&x, n) {
            status = Some(Status::Diverged);
            diverged_at = Some(steps as f64 * dt);
            break;
        }
    }
    let nan = vec![f64::NAN; n];
    if status == Some(Status::Diverged) {
        return Ok(ArmOutput {
            status: Status::Diverged,
            diverged_at,
            steps,
            iae: nan.clone(),
            isv: nan.clone(),
            max_error: nan.clone(),
            chattering: nan,
            recording: bd.rec,
        });
    }
    // The boundary at t_final: one more evaluation for its e and u_app.
    let t = n_steps as f64 * dt;
    while phase + 1 < phases.len() && phases[phase + 1].0 <= n_steps {
        phase += 1;
    }
    for (a, &s) in active.iter_mut().zip(&on_step) {
        *a = n_steps >= s;
    }
    nodes.fill(sc, 0, t, &active);
    lp.eval(plant_of(phase), &x, nodes.r(0), &nodes.tau_d[0], &mut k);
    for i in 0..n {
        e[i] = nodes.r[0][0][i] - x[i];
    }
    bd.observe(n_steps, &e, &lp.u_app, &lp.u, &x, &nodes.r[0][0], t);
    Ok(ArmOutput {
        status: Status::Ok,
        diverged_at: None,
        steps,
        iae: x[3 * n..4 * n].to_vec(),
        isv: x[4 * n..5 * n].to_vec(),
        max_error: bd.max_error,
        chattering: bd.variation.iter().map(|v| v / sc.t_final).collect(),
        recording: bd.rec,
    })
}
