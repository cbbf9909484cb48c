//! PID-SMC runs of up to [`LANES`] samples at once, stepped in SIMD lanes
//! ([`Lanes`]) through the same tree kernel as a lone run
//! ([`crate::multibody::tree`]): the robot's kinematics shared, each
//! sample's inertias, friction, motors, voltage limits and initial state
//! in its lane. Every lane operation is the IEEE operation of the lone run
//! ([`simulate_arm`] with `f64`), in the same order, so a lane's metrics are
//! bit for bit those of the sample run alone.
//!
//! A group runs in lanes when every sample is ideal-mode, unrecorded, on
//! the same step grid (steps, event steps, disturbance switch-on steps, the
//! `max |e|` window) and the same kinematics; otherwise (and for the other
//! laws) each sample runs alone.

use super::laws::{ArmLaw, Motors};
use super::run::{runaway, simulate_arm, ArmOutput, Nodes, Setup};
use super::scenario::ArmScenario;
use crate::closed_loop::{SimOptions, Status};
use crate::controllers::ControllerSpec;
use crate::error::{Error, Result};
use crate::integrator::STAGES;
use crate::measurement::Mode;
use crate::multibody::tree::{aba, Kinematics, RigidInertia, TreeWork};
use crate::real::{Lane, Lanes, Real, LANES};
use crate::simd::Arch;

/// The lane-group run of `scs` (at most [`LANES`]) under `controller`,
/// one result per sample; each equals `simulate_arm(sc, controller, opts)`
/// bit for bit.
pub(super) fn simulate_lanes(
    scs: &[ArmScenario],
    controller: &ControllerSpec,
    opts: &SimOptions,
) -> Vec<Result<ArmOutput>> {
    assert!(!scs.is_empty() && scs.len() <= LANES);
    let alone = || scs.iter().map(|sc| simulate_arm(sc, controller, opts)).collect();
    if opts.record_every > 0 || scs.iter().any(|sc| sc.measurement.mode != Mode::Ideal) {
        return alone();
    }
    // Each sample's set-up; the failed ones report their error, the others
    // run together.
    let setups: Vec<Result<Setup>> = scs.iter().map(|sc| Setup::new(sc, controller, opts)).collect();
    let ok: Vec<usize> = (0..scs.len()).filter(|&i| setups[i].is_ok()).collect();
    if ok.is_empty() {
        return setups
            .into_iter()
            .map(|s| Err(s.err().expect("every set-up failed")))
            .collect();
    }
    let group: Vec<(&ArmScenario, &Setup)> = ok
        .iter()
        .map(|&i| (&scs[i], setups[i].as_ref().expect("set up")))
        .collect();
    if !compatible(&group) {
        return alone();
    }
    let outs = run_group(&group, opts);
    let mut outs = outs.into_iter();
    setups
        .into_iter()
        .map(|s| match s {
            Ok(_) => outs.next().expect("one output per sample"),
            Err(e) => Err(e),
        })
        .collect()
}

/// Whether the samples can share a step loop.
fn compatible(group: &[(&ArmScenario, &Setup)]) -> bool {
    let (sc0, s0) = group[0];
    let kin0 = Kinematics::of(&s0.phases[0].1);
    matches!(s0.law, ArmLaw::PidSmc { .. })
        && group.iter().all(|(sc, s)| {
            s.law == s0.law
                && s.n_steps == s0.n_steps
                && s.settle_step == s0.settle_step
                && s.on_step == s0.on_step
                && sc.t_final == sc0.t_final
                && s.phases.len() == s0.phases.len()
                && s.phases.iter().zip(&s0.phases).all(|(a, b)| a.0 == b.0)
                && s.phases.iter().all(|(_, m)| Kinematics::of(m) == kin0)
        })
}

/// Lane `l` of `group` (the last sample repeated in unused lanes).
fn pick<T>(group: &[T], l: usize) -> &T {
    &group[l.min(group.len() - 1)]
}

fn lanes_of(group: &[(&ArmScenario, &Setup)], f: impl Fn(&ArmScenario, &Setup) -> f64) -> Lanes {
    Lanes::from_lanes(|l| {
        let (sc, s) = pick(group, l);
        f(sc, s)
    })
}

/// The PID-SMC gains on `n` joints.
struct Gains {
    kp: Vec<Lanes>,
    kd1: Vec<Lanes>,
    kd2: Vec<Lanes>,
    k: Vec<Lanes>,
    ki: Vec<Lanes>,
    a1: Vec<Lanes>,
    a2: Vec<Lanes>,
    gamma: Vec<Lanes>,
}

/// One phase's plant in lanes.
struct Plant {
    bodies: Vec<RigidInertia<Lanes>>,
    viscous: Vec<Lanes>,
    coulomb: Vec<Lanes>,
}

struct Lp<'a> {
    n: usize,
    kin: &'a Kinematics,
    gains: &'a Gains,
    motors: &'a [Vec<Lanes>; 3],
    u_max: &'a [Lanes],
    ws: TreeWork<Lanes>,
    u: Vec<Lanes>,
    u_app: Vec<Lanes>,
    qdd: Vec<Lanes>,
    tau: Vec<Lanes>,
}

impl Lp<'_> {
    /// [`super::run`]'s `Loop::eval` for PID-SMC (behind its filter), lane
    /// by lane: the same operations in the same order.
    // Always inlined, into `Group::stage_body` (see there).
    #[inline(always)]
    fn eval<S: pulp::Simd>(
        &mut self,
        simd: S,
        plant: &Plant,
        x: &[Lanes],
        r: [&[Lanes]; 3],
        tau_d: &[Lanes],
        dx: &mut [Lanes],
    ) {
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
        for i in 0..n {
            let (v, m) = (u_f[i], self.u_max[i]);
            self.u_app[i] = Lanes::from_fn(|l| v.0[l].clamp(-m.0[l], m.0[l]));
        }
        // acceleration: friction, the torque, ABA with the rotors.
        let [inertia, damping, tpv] = self.motors;
        for i in 0..n {
            let fric = plant.viscous[i] * qd[i] + plant.coulomb[i] * qd[i].sgn();
            self.tau[i] = tpv[i] * self.u_app[i] - fric - damping[i] * qd[i] - tau_d[i];
        }
        aba(
            simd,
            self.kin,
            &plant.bodies,
            &mut self.ws,
            q,
            qd,
            &self.tau,
            Some(inertia),
            &mut self.qdd,
        );
        // The law (eqs 25-28).
        let g = self.gains;
        let [rq, rqd, rqdd] = r;
        for i in 0..n {
            let e = rq[i] - q[i];
            let de = rqd[i] - qd[i];
            let dde = rqdd[i] - self.qdd[i];
            let s = g.a1[i] * e + g.a2[i] * de + dde;
            self.u[i] = g.kp[i] * e + g.kd1[i] * de + g.kd2[i] * dde + g.ki[i] * xc[i] + g.k[i] * s.sgn();
            dxc[i] = s;
        }
        for i in 0..n {
            du_f[i] = g.gamma[i] * (self.u[i] - u_f[i]); // eq 13
        }
        dqd.copy_from_slice(&self.qdd);
        for i in 0..n {
            diae[i] = (r[0][i] - q[i]).abs();
            disv[i] = self.u_app[i] * self.u_app[i];
        }
    }
}

/// One lane's boundary-sampled metrics (as `Boundary` of a lone run).
struct LaneMetrics {
    max_error: Vec<f64>,
    variation: Vec<f64>,
    prev_u: Option<Vec<f64>>,
    /// Steps taken when the lane ran away.
    diverged: Option<usize>,
}

impl LaneMetrics {
    fn observe(&mut self, in_window: bool, e: &[f64], u_app: &[f64]) {
        if in_window {
            for (m, v) in self.max_error.iter_mut().zip(e) {
                *m = m.max(v.abs());
            }
        }
        match self.prev_u.as_mut() {
            Some(p) => {
                for i in 0..p.len() {
                    self.variation[i] += (u_app[i] - p[i]).abs();
                }
                p.copy_from_slice(u_app);
            }
            None => self.prev_u = Some(u_app.to_vec()),
        }
    }
}

/// The reference and disturbance at the three RK4 nodes, per lane; shared
/// (computed once) when every sample has the same signals.
struct LaneNodes {
    per_lane: Vec<Nodes>,
    shared: bool,
    r: [[Vec<Lanes>; 3]; 3],
    tau_d: [Vec<Lanes>; 3],
}

impl LaneNodes {
    fn new(group: &[(&ArmScenario, &Setup)], n: usize) -> Self {
        let sc0 = group[0].0;
        let shared = group
            .iter()
            .all(|(sc, _)| sc.trajectory == sc0.trajectory && sc.disturbance == sc0.disturbance);
        let z = || vec![Lanes::splat(0.0); n];
        Self {
            per_lane: (0..if shared { 1 } else { group.len() })
                .map(|_| Nodes::new(n))
                .collect(),
            shared,
            r: std::array::from_fn(|_| [z(), z(), z()]),
            tau_d: [z(), z(), z()],
        }
    }

    /// As a lone run's: node 0 filled at step 0, advanced after; nodes 1
    /// and 2 filled; then packed into lanes.
    fn step(&mut self, group: &[(&ArmScenario, &Setup)], step: usize, dt: f64, active: &[bool]) {
        let t = step as f64 * dt;
        for (l, nodes) in self.per_lane.iter_mut().enumerate() {
            let sc = group[l].0;
            if step == 0 {
                nodes.fill(sc, 0, t, active);
            } else {
                nodes.advance(sc, t, active);
            }
            nodes.fill(sc, 1, t + 0.5 * dt, active);
            nodes.fill(sc, 2, (step + 1) as f64 * dt, active);
        }
        self.pack(group.len());
    }

    /// Only node 0, at the final boundary.
    fn last(&mut self, group: &[(&ArmScenario, &Setup)], t: f64, active: &[bool]) {
        for (l, nodes) in self.per_lane.iter_mut().enumerate() {
            nodes.fill(group[l].0, 0, t, active);
        }
        self.pack(group.len());
    }

    fn pack(&mut self, len: usize) {
        let shared = self.shared;
        let src = |l: usize| if shared { 0 } else { l.min(len - 1) };
        for node in 0..3 {
            for row in 0..3 {
                for (j, o) in self.r[node][row].iter_mut().enumerate() {
                    *o = Lanes::from_fn(|l| self.per_lane[src(l)].r[node][row][j]);
                }
            }
            for (j, o) in self.tau_d[node].iter_mut().enumerate() {
                *o = Lanes::from_fn(|l| self.per_lane[src(l)].tau_d[node][j]);
            }
        }
    }

    fn r(&self, node: usize) -> [&[Lanes]; 3] {
        let [a, b, c] = &self.r[node];
        [a, b, c]
    }
}

/// A lane group's state between steps: everything [`Group::step`] reads
/// and writes.
struct Group<'g, 'a> {
    arch: Arch,
    group: &'g [(&'a ArmScenario, &'a Setup)],
    s0: &'a Setup,
    n: usize,
    dt: f64,
    n_steps: usize,
    lp: Lp<'g>,
    plants: &'g [Plant],
    x: Vec<Lanes>,
    /// The current stage's derivative, the weighted sum of the stages so
    /// far, the current stage's state.
    k: Vec<Lanes>,
    sum: Vec<Lanes>,
    tmp: Vec<Lanes>,
    metrics: Vec<LaneMetrics>,
    nodes: LaneNodes,
    active: Vec<bool>,
    phase: usize,
    /// One lane's `e`, `u_app` and state.
    e: Vec<f64>,
    ua: Vec<f64>,
    xl: Vec<f64>,
}

impl Group<'_, '_> {
    /// Step `step` (`step == n_steps`: only the boundary at `t_final`, its
    /// metrics); returns whether a lane still runs.
    fn step(&mut self, step: usize) -> bool {
        let last = step == self.n_steps;
        let s0 = self.s0;
        while self.phase + 1 < s0.phases.len() && s0.phases[self.phase + 1].0 <= step {
            self.phase += 1;
        }
        for (a, &s) in self.active.iter_mut().zip(&s0.on_step) {
            *a = step >= s;
        }
        if last {
            self.nodes.last(self.group, step as f64 * self.dt, &self.active);
        } else {
            self.nodes.step(self.group, step, self.dt, &self.active);
        }
        self.stage(0);
        let in_window = step >= s0.settle_step || last;
        observe(
            &mut self.metrics,
            &self.nodes.r[0][0],
            &self.x,
            &self.lp.u_app,
            in_window,
            (&mut self.e, &mut self.ua),
        );
        if last {
            return false;
        }
        for s in 1..STAGES.len() {
            self.stage(s);
        }
        let sixth = Lanes::splat(self.dt / 6.0);
        for (x, &d) in self.x.iter_mut().zip(&self.sum) {
            *x = *x + sixth * d;
        }
        check_runaway(&mut self.metrics, &self.x, &mut self.xl, self.n, step)
    }

    /// RK4 stage `s` of the step on the group's instruction set: one
    /// dispatch per stage, and this function not inlined, so that each
    /// level has one copy of `Lp::eval` and `aba` (a dispatched block of
    /// steps inlined them once per stage and multiplied the crate's build
    /// time).
    #[inline(never)]
    fn stage(&mut self, s: usize) {
        self.arch.dispatch(Stage { group: self, s });
    }

    /// [`Group::stage`]'s work: the stage's state, its derivative into
    /// `k`, and the weighted sum.
    // Always inlined, into `Stage::with_simd`, so that it is compiled for
    // each instruction set (`crate::simd`).
    #[inline(always)]
    fn stage_body<S: pulp::Simd>(&mut self, simd: S, s: usize) {
        let (node, c, w) = STAGES[s];
        let plant = &self.plants[self.phase];
        let input: &[Lanes] = if s == 0 {
            &self.x
        } else {
            // (The lone run's steps: 0.5 * dt, and 1.0 * dt = dt.)
            let c = Lanes::splat(c * self.dt);
            for ((o, &x), &k) in self.tmp.iter_mut().zip(&self.x).zip(&self.k) {
                *o = x + c * k;
            }
            &self.tmp
        };
        self.lp.eval(
            simd,
            plant,
            input,
            self.nodes.r(node),
            &self.nodes.tau_d[node],
            &mut self.k,
        );
        if s == 0 {
            self.sum.copy_from_slice(&self.k);
        } else {
            let w = Lanes::splat(w);
            for (o, &k) in self.sum.iter_mut().zip(&self.k) {
                *o = *o + w * k;
            }
        }
    }
}

/// The metrics of the lanes still running at a step boundary.
fn observe(
    metrics: &mut [LaneMetrics],
    r: &[Lanes],
    x: &[Lanes],
    u_app: &[Lanes],
    in_window: bool,
    (e, ua): (&mut [f64], &mut [f64]),
) {
    for (l, m) in metrics.iter_mut().enumerate() {
        if m.diverged.is_none() {
            for i in 0..e.len() {
                e[i] = r[i].0[l] - x[i].0[l];
                ua[i] = u_app[i].0[l];
            }
            m.observe(in_window, e, ua);
        }
    }
}

/// Marks the lanes whose state ran away at step `step`; returns whether
/// a lane still runs.
fn check_runaway(metrics: &mut [LaneMetrics], x: &[Lanes], xl: &mut [f64], n: usize, step: usize) -> bool {
    let mut live = false;
    for (l, m) in metrics.iter_mut().enumerate() {
        if m.diverged.is_none() {
            for (o, v) in xl.iter_mut().zip(x) {
                *o = v.0[l];
            }
            if runaway(xl, n) {
                m.diverged = Some(step + 1);
            } else {
                live = true;
            }
        }
    }
    live
}

/// One RK4 stage of a [`Group`], as the operation that [`Arch::dispatch`]
/// compiles for each instruction set.
struct Stage<'b, 'g, 'a> {
    group: &'b mut Group<'g, 'a>,
    s: usize,
}

impl pulp::WithSimd for Stage<'_, '_, '_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        self.group.stage_body(simd, self.s);
    }
}

fn run_group(group: &[(&ArmScenario, &Setup)], opts: &SimOptions) -> Vec<Result<ArmOutput>> {
    let arch = Arch::active();
    let (sc0, s0) = group[0];
    let n = sc0.dof();
    let width = group.len();
    let dt = opts.dt;
    let n_steps = s0.n_steps;
    let kin = Kinematics::of(&s0.phases[0].1);
    let ArmLaw::PidSmc {
        gains: [kp, kd1, kd2, k, ki, a1, a2],
        gamma,
    } = &s0.law
    else {
        unreachable!("compatible() admits PID-SMC only")
    };
    let splat = |v: &Vec<f64>| v.iter().map(|&x| Lanes::splat(x)).collect::<Vec<_>>();
    let gains = Gains {
        kp: splat(kp),
        kd1: splat(kd1),
        kd2: splat(kd2),
        k: splat(k),
        ki: splat(ki),
        a1: splat(a1),
        a2: splat(a2),
        gamma: splat(gamma),
    };
    let per_joint = |f: &dyn Fn(&Motors) -> &Vec<f64>| -> Vec<Lanes> {
        (0..n).map(|i| lanes_of(group, |_, s| f(&s.motors)[i])).collect()
    };
    let motors = [
        per_joint(&|m| &m.inertia),
        per_joint(&|m| &m.damping),
        per_joint(&|m| &m.torque_per_volt),
    ];
    let u_max: Vec<Lanes> = (0..n)
        .map(|i| lanes_of(group, |sc, _| sc.actuator.u_max[i]))
        .collect();
    let plants: Vec<Plant> = (0..s0.phases.len())
        .map(|p| Plant {
            bodies: (0..n)
                .map(|i| {
                    RigidInertia::<Lanes>::from_lanes(|l| {
                        RigidInertia::of(&pick(group, l).1.phases[p].1.bodies[i].inertia)
                    })
                })
                .collect(),
            viscous: (0..n)
                .map(|i| lanes_of(group, |_, s| s.phases[p].1.joints[i].viscous))
                .collect(),
            coulomb: (0..n)
                .map(|i| lanes_of(group, |_, s| s.phases[p].1.joints[i].coulomb))
                .collect(),
        })
        .collect();
    let len = 6 * n; // [q, qd, u_f, iae, isv, xc]: PID-SMC has n states
    let mut x = vec![Lanes::splat(0.0); len];
    for i in 0..n {
        x[i] = lanes_of(group, |sc, _| sc.initial_q[i]);
        x[n + i] = lanes_of(group, |sc, _| sc.initial_qd[i]);
    }
    // (PID-SMC's initial integral state is 0, as `ArmLaw::initial_state`.)
    let lp = Lp {
        n,
        kin: &kin,
        gains: &gains,
        motors: &motors,
        u_max: &u_max,
        ws: TreeWork::new(n),
        u: vec![Lanes::splat(0.0); n],
        u_app: vec![Lanes::splat(0.0); n],
        qdd: vec![Lanes::splat(0.0); n],
        tau: vec![Lanes::splat(0.0); n],
    };
    let z = || vec![Lanes::splat(0.0); len];
    let mut g = Group {
        arch,
        group,
        s0,
        n,
        dt,
        n_steps,
        lp,
        plants: &plants,
        x,
        k: z(),
        sum: z(),
        tmp: z(),
        metrics: (0..width)
            .map(|_| LaneMetrics {
                max_error: vec![0.0; n],
                variation: vec![0.0; n],
                prev_u: None,
                diverged: None,
            })
            .collect(),
        nodes: LaneNodes::new(group, n),
        active: vec![false; s0.on_step.len()],
        phase: 0,
        e: vec![0.0; n],
        ua: vec![0.0; n],
        xl: vec![0.0; len],
    };
    for step in 0..n_steps {
        if step % 1024 == 0 {
            if let Some(stop) = opts.interrupt {
                if stop() {
                    return (0..width).map(|_| Err(Error::Interrupted)).collect();
                }
            }
        }
        if !g.step(step) {
            break;
        }
    }
    // The boundary at t_final for the lanes still running.
    if g.metrics.iter().any(|m| m.diverged.is_none()) {
        g.step(n_steps);
    }
    let x = &g.x;
    g.metrics
        .into_iter()
        .enumerate()
        .map(|(l, m)| {
            let nan = vec![f64::NAN; n];
            Ok(match m.diverged {
                Some(steps) => ArmOutput {
                    status: Status::Diverged,
                    diverged_at: Some(steps as f64 * dt),
                    steps,
                    iae: nan.clone(),
                    isv: nan.clone(),
                    max_error: nan.clone(),
                    chattering: nan,
                    recording: None,
                },
                None => {
                    let sc = group[l].0;
                    ArmOutput {
                        status: Status::Ok,
                        diverged_at: None,
                        steps: n_steps,
                        iae: (3 * n..4 * n).map(|i| x[i].0[l]).collect(),
                        isv: (4 * n..5 * n).map(|i| x[i].0[l]).collect(),
                        max_error: m.max_error,
                        chattering: m.variation.iter().map(|v| v / sc.t_final).collect(),
                        recording: None,
                    }
                }
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::multibody::library;
    use crate::params::Params;

    /// Samples differing in their inertias share the lane loop; a
    /// different event time does not (those run alone).
    #[test]
    fn perturbed_inertias_share_lanes_other_event_times_do_not() {
        let base = ArmScenario::standard(&library::by_name("panda").unwrap());
        let c = ControllerSpec::by_name("pid_smc").unwrap();
        let opts = SimOptions::new(1e-4);
        let scs: Vec<ArmScenario> = (0..LANES)
            .map(|i| {
                let mut sc = base.clone();
                sc.set("robot.mass[2]", &[1.0 + 0.2 * i as f64]).unwrap();
                sc
            })
            .collect();
        let setups: Vec<Setup> = scs.iter().map(|sc| Setup::new(sc, &c, &opts).unwrap()).collect();
        let group: Vec<_> = scs.iter().zip(&setups).collect();
        assert!(compatible(&group));
        let mut other = scs[1].clone();
        other.events.time = vec![base.events.time[0] + 0.01];
        let s = Setup::new(&other, &c, &opts).unwrap();
        let group = vec![(&scs[0], &setups[0]), (&other, &s)];
        assert!(!compatible(&group));
    }
}
