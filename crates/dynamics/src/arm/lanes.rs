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
//! laws) each sample runs alone. The groups of one call step in lockstep,
//! so that the groups with the same signals (reference and disturbance,
//! the usual case of a sweep) share one evaluation of them per step, as
//! the SCARA's `closed_loop::lockstep` does.

use super::laws::{ArmLaw, Motors};
use super::run::{runaway_bound, simulate_arm, ArmOutput, Nodes, Setup};
use super::scenario::ArmScenario;
use crate::closed_loop::{SimOptions, Status};
use crate::controllers::ControllerSpec;
use crate::error::{Error, Result};
use crate::integrator::STAGES;
use crate::measurement::Mode;
use crate::multibody::tree::{aba, Kinematics, RigidInertia, TreeWork};
use crate::real::{add_scaled, add_scaled_to, clamp_sym_v, lanes_map, sgn_v, Lane, Lanes, Real, LANES};
use crate::simd::Arch;

/// Steps between two polls of the interrupt callback.
const INTERRUPT_EVERY: usize = 1024;

/// Steps per block of the lockstep: the block's signals are computed
/// first, then each group steps the whole block. It divides
/// [`INTERRUPT_EVERY`].
const BLOCK: usize = 8;

/// The runs of `scs` under `controller`, one result per sample, each equal
/// to `simulate_arm(sc, controller, opts)` bit for bit: consecutive
/// set-up samples in lane groups of up to [`LANES`], the groups stepped in
/// lockstep.
pub(super) fn simulate_lanes(
    scs: &[ArmScenario],
    controller: &ControllerSpec,
    opts: &SimOptions,
) -> Vec<Result<ArmOutput>> {
    let alone = |sc: &ArmScenario| simulate_arm(sc, controller, opts);
    if opts.record_every > 0 || scs.iter().any(|sc| sc.measurement.mode != Mode::Ideal) {
        return scs.iter().map(alone).collect();
    }
    // Each sample's set-up; the failed ones report their error, the others
    // run in groups.
    let setups: Vec<Result<Setup>> = scs.iter().map(|sc| Setup::new(sc, controller, opts)).collect();
    let ok: Vec<usize> = (0..scs.len()).filter(|&i| setups[i].is_ok()).collect();
    let mut outs: Vec<Option<Result<ArmOutput>>> = (0..scs.len()).map(|_| None).collect();
    for (i, s) in setups.iter().enumerate() {
        if let Err(e) = s {
            outs[i] = Some(Err(e.clone()));
        }
    }
    let (mut groups, mut members) = (Vec::new(), Vec::new());
    for chunk in ok.chunks(LANES) {
        let group: Vec<(&ArmScenario, &Setup)> = chunk
            .iter()
            .map(|&i| (&scs[i], setups[i].as_ref().expect("set up")))
            .collect();
        if compatible(&group) {
            groups.push(chunk);
            members.push(group);
        } else {
            for &i in chunk {
                outs[i] = Some(alone(&scs[i]));
            }
        }
    }
    let results = run_lockstep(&members, opts);
    for (g, rs) in groups.iter().zip(results) {
        for (&i, r) in g.iter().zip(rs) {
            outs[i] = Some(r);
        }
    }
    outs.into_iter()
        .map(|o| o.expect("one output per sample"))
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

struct Lp {
    n: usize,
    kin: Kinematics,
    gains: Gains,
    motors: [Vec<Lanes>; 3],
    u_max: Vec<Lanes>,
}

/// The buffers a group's step writes before it reads them, shared by the
/// groups of a lockstep: one group's step after another's finds them in
/// the L1 cache. With a set per group, 16 Panda groups' sets were about
/// 320 KiB, and each group's step missed the L1 cache about 900 times
/// (docs/performance.md, session 12).
struct Scratch {
    bufs: EvalBufs,
    /// The current stage's derivative, the weighted sum of the stages so
    /// far, the current stage's state.
    k: Vec<Lanes>,
    sum: Vec<Lanes>,
    tmp: Vec<Lanes>,
}

/// [`Lp::eval`]'s buffers.
struct EvalBufs {
    ws: TreeWork<Lanes>,
    u_app: Vec<Lanes>,
    qdd: Vec<Lanes>,
    tau: Vec<Lanes>,
}

impl Scratch {
    /// For `n` joints (PID-SMC's `6 n` states).
    fn new(n: usize) -> Self {
        let z = |len: usize| vec![Lanes::splat(0.0); len];
        Self {
            bufs: EvalBufs {
                ws: TreeWork::new(n),
                u_app: z(n),
                qdd: z(n),
                tau: z(n),
            },
            k: z(6 * n),
            sum: z(6 * n),
            tmp: z(6 * n),
        }
    }
}

impl Lp {
    /// [`super::run`]'s `Loop::eval` for PID-SMC (behind its filter), lane
    /// by lane: the same operations in the same order.
    // Always inlined, into `Group::stage_body` (see there).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn eval<S: pulp::Simd>(
        &self,
        simd: S,
        scratch: &mut EvalBufs,
        plant: &Plant,
        x: &[Lanes],
        r: [&[Lanes]; 3],
        tau_d: &[Lanes],
        dx: &mut [Lanes],
    ) {
        let n = self.n;
        // Every slice cut to n up front, held in locals: indexed through
        // `self`, each access reloaded the vectors' pointers and lengths and
        // checked bounds (a store to one buffer may alias another's header,
        // as far as LLVM can tell), a third of the function.
        let (q, rest) = x.split_at(n);
        let (qd, rest) = rest.split_at(n);
        let (u_f, rest) = rest.split_at(n);
        let xc = &rest[2 * n..3 * n];
        let (dq, drest) = dx.split_at_mut(n);
        let (dqd, drest) = drest.split_at_mut(n);
        let (du_f, drest) = drest.split_at_mut(n);
        let (diae, drest) = drest.split_at_mut(n);
        let (disv, dxc) = drest.split_at_mut(n);
        let dxc = &mut dxc[..n];
        let (u_app, qdd, tau) = (
            &mut scratch.u_app[..n],
            &mut scratch.qdd[..n],
            &mut scratch.tau[..n],
        );
        let [inertia, damping, tpv] = &self.motors;
        let (inertia, damping, tpv, u_max) = (&inertia[..n], &damping[..n], &tpv[..n], &self.u_max[..n]);
        let (viscous, coulomb) = (&plant.viscous[..n], &plant.coulomb[..n]);
        let [rq, rqd, rqdd] = r;
        let (rq, rqd, rqdd, tau_d) = (&rq[..n], &rqd[..n], &rqdd[..n], &tau_d[..n]);
        dq.copy_from_slice(qd);
        // (Each loop body on `simd`'s vectors, `lanes_map`: written on
        // `Lanes`, these loops were vectorised across the joints.)
        let add = |a, b| simd.add_f64s(a, b);
        let sub = |a, b| simd.sub_f64s(a, b);
        let mul = |a, b| simd.mul_f64s(a, b);
        // The applied voltage, the torque (friction, rotor damping, the
        // disturbance) and the ISV integrand.
        for i in 0..n {
            let ins = [
                &u_f[i],
                &u_max[i],
                &viscous[i],
                &coulomb[i],
                &qd[i],
                &tpv[i],
                &damping[i],
                &tau_d[i],
            ];
            [u_app[i], tau[i], disv[i]] =
                lanes_map(simd, ins, |[u_f, u_max, vis, cou, qd, tpv, damping, tau_d]| {
                    let u_app = clamp_sym_v(simd, u_f, u_max);
                    let fric = add(mul(vis, qd), mul(cou, sgn_v(simd, qd)));
                    let tau = sub(sub(sub(mul(tpv, u_app), fric), mul(damping, qd)), tau_d);
                    [u_app, tau, mul(u_app, u_app)]
                });
        }
        // acceleration: ABA with the rotors.
        aba(
            simd,
            &self.kin,
            &plant.bodies,
            &mut scratch.ws,
            q,
            qd,
            tau,
            Some(inertia),
            qdd,
        );
        dqd.copy_from_slice(qdd);
        // The law (eqs 25-28) and the filter (eq 13).
        let g = &self.gains;
        let (kp, kd1, kd2, k, ki) = (&g.kp[..n], &g.kd1[..n], &g.kd2[..n], &g.k[..n], &g.ki[..n]);
        let (a1, a2, gamma) = (&g.a1[..n], &g.a2[..n], &g.gamma[..n]);
        for i in 0..n {
            let ins = [
                &rq[i], &q[i], &rqd[i], &qd[i], &rqdd[i], &qdd[i], &a1[i], &a2[i], &kp[i], &kd1[i], &kd2[i],
                &ki[i], &xc[i], &k[i], &gamma[i], &u_f[i],
            ];
            [dxc[i], diae[i], du_f[i]] = lanes_map(
                simd,
                ins,
                |[rq, q, rqd, qd, rqdd, qdd, a1, a2, kp, kd1, kd2, ki, xc, k, gamma, u_f]| {
                    let e = sub(rq, q);
                    let de = sub(rqd, qd);
                    let dde = sub(rqdd, qdd);
                    let s = add(add(mul(a1, e), mul(a2, de)), dde);
                    let pid = add(add(add(mul(kp, e), mul(kd1, de)), mul(kd2, dde)), mul(ki, xc));
                    let u = add(pid, mul(k, sgn_v(simd, s)));
                    [s, simd.abs_f64s(e), mul(gamma, sub(u, u_f))]
                },
            );
        }
    }
}

/// A group's boundary-sampled metrics (as `Boundary` of a lone run), lane
/// by lane in vectors: a lane that ran away keeps being updated, and its
/// values are dropped (its outputs are NaN).
struct LaneMetrics {
    max_error: Vec<Lanes>,
    variation: Vec<Lanes>,
    /// The last boundary's `u_app`, once observed.
    prev_u: Option<Vec<Lanes>>,
    /// Per sample: the steps taken when it ran away.
    diverged: Vec<Option<usize>>,
}

impl LaneMetrics {
    fn new(n: usize, width: usize) -> Self {
        Self {
            max_error: vec![Lanes::splat(0.0); n],
            variation: vec![Lanes::splat(0.0); n],
            prev_u: None,
            diverged: vec![None; width],
        }
    }

    /// Boundary `e = r - q`, `u_app`: the operations of `Boundary::observe`.
    // Always inlined, into the dispatched stage (see `Group::step`).
    #[inline(always)]
    fn observe(&mut self, in_window: bool, r: &[Lanes], q: &[Lanes], u_app: &[Lanes]) {
        if in_window {
            for ((m, &r), &q) in self.max_error.iter_mut().zip(r).zip(q) {
                let e = (r - q).abs();
                *m = Lanes::from_fn(|l| m.0[l].max(e.0[l]));
            }
        }
        match self.prev_u.as_mut() {
            Some(p) => {
                for ((v, p), &u) in self.variation.iter_mut().zip(p.iter_mut()).zip(u_app) {
                    *v = *v + (u - *p).abs();
                    *p = u;
                }
            }
            None => self.prev_u = Some(u_app.to_vec()),
        }
    }

    /// Marks the samples whose state `x` ran away at step `step` (the
    /// test of `runaway`, in lanes, `limits` its [`runaway_bound`]s);
    /// returns whether one still runs.
    #[inline(always)]
    fn check_runaway<S: pulp::Simd>(&mut self, simd: S, x: &[Lanes], limits: &[f64], step: usize) -> bool {
        // `exceeds` is `!(|v| <= limit)`: the lanes still within every
        // bound, as one vector mask (1 within, 0 beyond or NaN).
        let mut within = Lanes::splat(1.0);
        for (v, &limit) in x.iter().zip(limits) {
            [within] = lanes_map(simd, [&within, v], |[w, v]| {
                let ok = simd.less_than_or_equal_f64s(simd.abs_f64s(v), simd.splat_f64s(limit));
                [simd.select_f64s(ok, w, simd.splat_f64s(0.0))]
            });
        }
        let bad: [bool; LANES] = std::array::from_fn(|l| within.0[l] == 0.0);
        let mut live = false;
        for (l, d) in self.diverged.iter_mut().enumerate() {
            if d.is_none() {
                if bad[l] {
                    *d = Some(step + 1);
                } else {
                    live = true;
                }
            }
        }
        live
    }
}

/// One step's reference and disturbance at the three RK4 nodes, in lanes.
struct Packed {
    r: [[Vec<Lanes>; 3]; 3],
    tau_d: [Vec<Lanes>; 3],
}

impl Packed {
    fn new(n: usize) -> Self {
        let z = || vec![Lanes::splat(0.0); n];
        Self {
            r: std::array::from_fn(|_| [z(), z(), z()]),
            tau_d: [z(), z(), z()],
        }
    }

    fn r(&self, node: usize) -> [&[Lanes]; 3] {
        let [a, b, c] = &self.r[node];
        [a, b, c]
    }
}

/// The reference and disturbance at the three RK4 nodes, in lanes, for
/// the groups of one signal class and the steps of one block: the
/// class's scenarios, one per lane (or one for every lane when the
/// samples share their signals: then computed once for all the class's
/// groups).
struct LaneNodes<'a> {
    scs: Vec<&'a ArmScenario>,
    on_step: &'a [usize],
    n_steps: usize,
    active: Vec<bool>,
    per_lane: Vec<Nodes>,
    /// The block's steps in order ([`BLOCK`] at most).
    block: Vec<Packed>,
}

impl<'a> LaneNodes<'a> {
    /// The class of `group`: shared signals when its samples all have the
    /// first one's.
    fn of(group: &[(&'a ArmScenario, &'a Setup)], n: usize) -> Self {
        let (sc0, s0) = group[0];
        let scs = if shares_signals(group) {
            vec![sc0]
        } else {
            group.iter().map(|(sc, _)| *sc).collect()
        };
        Self {
            per_lane: scs.iter().map(|_| Nodes::new(n)).collect(),
            scs,
            on_step: &s0.on_step,
            n_steps: s0.n_steps,
            active: vec![false; s0.on_step.len()],
            block: (0..BLOCK.min(s0.n_steps + 1)).map(|_| Packed::new(n)).collect(),
        }
    }

    /// Whether `group` (its samples sharing their signals) can use this
    /// class's nodes.
    fn serves(&self, group: &[(&ArmScenario, &Setup)]) -> bool {
        let (sc0, s0) = group[0];
        self.scs.len() == 1
            && shares_signals(group)
            && sc0.trajectory == self.scs[0].trajectory
            && sc0.disturbance == self.scs[0].disturbance
            && s0.on_step == self.on_step
            && s0.n_steps == self.n_steps
    }

    /// The nodes of the block's steps `steps` (those up to `n_steps`),
    /// in order: each step's as [`LaneNodes::step`].
    fn fill_block(&mut self, steps: std::ops::Range<usize>, dt: f64) {
        let last = self.n_steps;
        for (slot, step) in steps.filter(|&s| s <= last).enumerate() {
            self.step(step, dt, slot);
        }
    }

    /// Step `step`'s nodes into the block's `slot`, as a lone run's: node
    /// 0 filled at step 0, advanced after; nodes 1 and 2 filled; then in
    /// lanes. At `step == n_steps` only node 0 (the final boundary).
    fn step(&mut self, step: usize, dt: f64, slot: usize) {
        for (a, &s) in self.active.iter_mut().zip(self.on_step) {
            *a = step >= s;
        }
        let t = step as f64 * dt;
        let last = step == self.n_steps;
        let active = &self.active;
        for (sc, nodes) in self.scs.iter().zip(&mut self.per_lane) {
            if last {
                nodes.fill(sc, 0, t, active);
                continue;
            }
            if step == 0 {
                nodes.fill(sc, 0, t, active);
            } else {
                nodes.advance(sc, t, active);
            }
            nodes.fill(sc, 1, t + 0.5 * dt, active);
            nodes.fill(sc, 2, (step + 1) as f64 * dt, active);
        }
        self.pack(if last { 1 } else { 3 }, slot);
    }

    /// Nodes `0..count` in lanes, into the block's `slot`.
    fn pack(&mut self, count: usize, slot: usize) {
        let len = self.per_lane.len();
        let out = &mut self.block[slot];
        for node in 0..count {
            for row in 0..3 {
                for (j, o) in out.r[node][row].iter_mut().enumerate() {
                    *o = if len == 1 {
                        Lanes::splat(self.per_lane[0].r[node][row][j])
                    } else {
                        Lanes::from_fn(|l| self.per_lane[l.min(len - 1)].r[node][row][j])
                    };
                }
            }
            for (j, o) in out.tau_d[node].iter_mut().enumerate() {
                *o = if len == 1 {
                    Lanes::splat(self.per_lane[0].tau_d[node][j])
                } else {
                    Lanes::from_fn(|l| self.per_lane[l.min(len - 1)].tau_d[node][j])
                };
            }
        }
    }
}

/// Whether every sample of `group` has the first one's signals.
fn shares_signals(group: &[(&ArmScenario, &Setup)]) -> bool {
    let sc0 = group[0].0;
    group
        .iter()
        .all(|(sc, _)| sc.trajectory == sc0.trajectory && sc.disturbance == sc0.disturbance)
}

/// A lane group's state between steps: everything [`Group::step`] reads
/// and writes.
struct Group<'a> {
    arch: Arch,
    /// The samples' first set-up (phases, window, steps).
    s0: &'a Setup,
    /// The group's [`LaneNodes`] among those of the lockstep.
    class: usize,
    dt: f64,
    lp: Lp,
    plants: Vec<Plant>,
    x: Vec<Lanes>,
    /// [`runaway_bound`] of each state.
    limits: Vec<f64>,
    metrics: LaneMetrics,
    phase: usize,
    /// The current step, and whether its boundary is in the `max |e|`
    /// window.
    step: usize,
    in_window: bool,
    /// Whether a lane still runs.
    live: bool,
}

impl<'a> Group<'a> {
    /// The group's plant, gains, motors and initial state in lanes.
    fn new(group: &[(&'a ArmScenario, &'a Setup)], class: usize, opts: &SimOptions) -> Self {
        let (sc0, s0) = group[0];
        let n = sc0.dof();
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
            kin: Kinematics::of(&s0.phases[0].1),
            gains,
            motors,
            u_max,
        };
        Self {
            arch: Arch::active(),
            s0,
            class,
            dt: opts.dt,
            lp,
            plants,
            x,
            limits: (0..len).map(|i| runaway_bound(i, n)).collect(),
            metrics: LaneMetrics::new(n, group.len()),
            phase: 0,
            step: 0,
            in_window: false,
            live: true,
        }
    }

    /// Step `step` with its `nodes` (`step == n_steps`: only the boundary
    /// at `t_final`, its metrics); then `live` says whether a lane still
    /// runs.
    fn step(&mut self, step: usize, nodes: &Packed, scratch: &mut Scratch) {
        let s0 = self.s0;
        let last = step == s0.n_steps;
        while self.phase + 1 < s0.phases.len() && s0.phases[self.phase + 1].0 <= step {
            self.phase += 1;
        }
        self.step = step;
        self.in_window = step >= s0.settle_step || last;
        // (The boundary's metrics are taken in stage 0, the update and the
        // runaway test in the last stage: so they run on the dispatched
        // instruction set too, not the baseline's SSE2.)
        self.stage(0, nodes, scratch);
        if last {
            self.live = false;
            return;
        }
        for s in 1..STAGES.len() {
            self.stage(s, nodes, scratch);
        }
    }

    /// RK4 stage `s` of the step on the group's instruction set: one
    /// dispatch per stage, and this function not inlined, so that each
    /// level has one copy of `Lp::eval` and `aba` (a dispatched block of
    /// steps inlined them once per stage and multiplied the crate's build
    /// time).
    #[inline(never)]
    fn stage(&mut self, s: usize, nodes: &Packed, scratch: &mut Scratch) {
        self.arch.dispatch(Stage {
            group: self,
            nodes,
            scratch,
            s,
        });
    }

    /// [`Group::stage`]'s work: the stage's state, its derivative into
    /// `k`, and the weighted sum.
    // Always inlined, into `Stage::with_simd`, so that it is compiled for
    // each instruction set (`crate::simd`).
    #[inline(always)]
    fn stage_body<S: pulp::Simd>(&mut self, simd: S, nodes: &Packed, scratch: &mut Scratch, s: usize) {
        let (node, c, w) = STAGES[s];
        let plant = &self.plants[self.phase];
        let len = self.x.len();
        let Scratch { bufs, k, sum, tmp } = scratch;
        let (k, sum, tmp) = (&mut k[..len], &mut sum[..len], &mut tmp[..len]);
        let input: &[Lanes] = if s == 0 {
            &self.x
        } else {
            // (The lone run's steps: 0.5 * dt, and 1.0 * dt = dt.)
            add_scaled(simd, tmp, &self.x, c * self.dt, k);
            tmp
        };
        self.lp
            .eval(simd, bufs, plant, input, nodes.r(node), &nodes.tau_d[node], k);
        if s == 0 {
            sum.copy_from_slice(k);
            let n = self.lp.n;
            self.metrics
                .observe(self.in_window, &nodes.r[0][0], &self.x[..n], &bufs.u_app);
        } else {
            add_scaled_to(simd, sum, w, k);
        }
        if s + 1 == STAGES.len() {
            add_scaled_to(simd, &mut self.x, self.dt / 6.0, sum);
            self.live = self.metrics.check_runaway(simd, &self.x, &self.limits, self.step);
        }
    }

    /// The samples' outputs.
    fn outputs(self, group: &[(&ArmScenario, &Setup)]) -> Vec<Result<ArmOutput>> {
        let n = self.lp.n;
        let (x, dt, m) = (&self.x, self.dt, &self.metrics);
        let lane = |v: &[Lanes], l: usize| v.iter().map(|x| x.0[l]).collect::<Vec<f64>>();
        (0..group.len())
            .map(|l| {
                let nan = vec![f64::NAN; n];
                Ok(match m.diverged[l] {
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
                            steps: self.s0.n_steps,
                            iae: lane(&x[3 * n..4 * n], l),
                            isv: lane(&x[4 * n..5 * n], l),
                            max_error: lane(&m.max_error, l),
                            chattering: lane(&m.variation, l).iter().map(|v| v / sc.t_final).collect(),
                            recording: None,
                        }
                    }
                })
            })
            .collect()
    }
}

/// One RK4 stage of a [`Group`], as the operation that [`Arch::dispatch`]
/// compiles for each instruction set.
struct Stage<'b, 'a> {
    group: &'b mut Group<'a>,
    nodes: &'b Packed,
    scratch: &'b mut Scratch,
    s: usize,
}

impl pulp::WithSimd for Stage<'_, '_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        self.group.stage_body(simd, self.nodes, self.scratch, self.s);
    }
}

/// Every lane group of `groups` (each compatible) stepped to its end, in
/// lockstep: each step's nodes computed once per signal class, then every
/// group still running steps. A lane that runs away stops counting (its
/// group goes on while another lane runs).
fn run_lockstep(groups: &[Vec<(&ArmScenario, &Setup)>], opts: &SimOptions) -> Vec<Vec<Result<ArmOutput>>> {
    let mut classes: Vec<LaneNodes<'_>> = Vec::new();
    let mut runs: Vec<Group<'_>> = Vec::with_capacity(groups.len());
    for group in groups {
        let n = group[0].0.dof();
        let class = match classes.iter().position(|c| c.serves(group)) {
            Some(c) => c,
            None => {
                classes.push(LaneNodes::of(group, n));
                classes.len() - 1
            }
        };
        runs.push(Group::new(group, class, opts));
    }
    let steps = runs.iter().map(|g| g.s0.n_steps).max().unwrap_or(0);
    // (Sized for the most joints: the groups may differ in their robots.)
    let mut scratch = Scratch::new(groups.iter().map(|g| g[0].0.dof()).max().unwrap_or(0));
    let mut needed = vec![false; classes.len()];
    let mut start = 0;
    while start <= steps {
        let end = (start + BLOCK).min(steps + 1);
        if start % INTERRUPT_EVERY == 0 && start < steps {
            if let Some(stop) = opts.interrupt {
                if stop() {
                    return groups
                        .iter()
                        .map(|g| g.iter().map(|_| Err(Error::Interrupted)).collect())
                        .collect();
                }
            }
        }
        needed.fill(false);
        for g in runs.iter().filter(|g| g.live && start <= g.s0.n_steps) {
            needed[g.class] = true;
        }
        if !needed.contains(&true) {
            break;
        }
        for (c, _) in classes.iter_mut().zip(&needed).filter(|(_, &need)| need) {
            c.fill_block(start..end, opts.dt);
        }
        // Each group through the whole block before the next: its state,
        // plant and gains stay in L1 for the block's steps (the groups
        // are independent, so the order does not change a bit).
        for g in runs.iter_mut() {
            let block = &classes[g.class].block;
            for (step, nodes) in (start..end).zip(block) {
                if !g.live || step > g.s0.n_steps {
                    break;
                }
                g.step(step, nodes, &mut scratch);
            }
        }
        start = end;
    }
    runs.into_iter()
        .zip(groups)
        .map(|(g, group)| g.outputs(group))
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
