//! A lone PID-SMC run with its state held across the joints: each of the
//! state's six quantities (`q`, `qd`, `u_f`, `int(S)`, IAE, ISV) is one
//! four-wide value, the joints in lanes 0-2 and lane 3 zero, so the law
//! (eqs 25-28), the filter (eq 13), the friction and the right-hand side
//! of eq 5, the integrands of eqs 62-63 and RK4's sums are one vector
//! operation for the three joints where the `f64` lane kernel
//! (`lanes::LaneGroup<f64, ..>`) takes three scalar ones; Cramer's rule on
//! the 2x2 block, the Coriolis entries and the stage sines stay scalar.
//!
//! Every entry goes through the same IEEE operations in the same order as
//! in the `f64` kernel (and so in a lane of a batch, and on the general
//! path), so the results are the same bits: tested here against the `f64`
//! kernel on every level, and by every bit-identity test of the crate,
//! which a lone PID-SMC run now takes through this kernel. It is chosen
//! on x86-64-v3, where a four-wide value is one AVX2 register (a lone step
//! 1,613 -> 1,304 instructions, about 10-20 % less time in interleaved
//! pairs; docs/performance.md "Session 21"); on the baseline, where it
//! would be four scalars per operation, the `f64` kernel runs.

use super::lanes::{GroupStep, LaneEnd};
use super::phases::Phases;
use super::run::Run;
use super::types::{State, RUNAWAY_Q, RUNAWAY_QD};
use crate::controllers::{CtrlState, Gains, PidSmc, PidSmcGainSet};
use crate::integrator::STAGES;
use crate::metrics::BoundaryLanes;
use crate::plant::JointPlant;
use crate::real::{clamp_sym_v, lanes_map, sgn_v, Lanes, Real};
use crate::signals::Nodes;
use crate::simd::Arch;
use crate::trajectory::RefSample;
use crate::trig::StageSines;
use crate::V3;

/// A value per joint: joints 0-2 in lanes 0-2, lane 3 zero.
type J = Lanes;

#[inline(always)]
fn joints(v: [f64; 3]) -> J {
    Lanes([v[0], v[1], v[2], 0.0])
}

#[inline(always)]
fn of_v3(v: &V3) -> J {
    Lanes([v[0], v[1], v[2], 0.0])
}

#[inline(always)]
fn first3(v: &J) -> [f64; 3] {
    [v.0[0], v.0[1], v.0[2]]
}

/// The kernel's operations on `simd`'s vectors (one AVX2 register per
/// value on x86-64-v3): `a - b`, `a b`, `a b + c` rounded once and `|a|`,
/// each lane the `f64` operation.
#[derive(Clone, Copy)]
struct Ops<S>(S);

impl<S: pulp::Simd> Ops<S> {
    /// `f` on the vectors of `ins` (`real::lanes_map` with one result).
    #[inline(always)]
    fn map<const N: usize>(self, ins: [&J; N], f: impl Fn(S, [S::f64s; N]) -> S::f64s) -> J {
        let s = self.0;
        lanes_map(
            s,
            ins,
            #[inline(always)]
            |v| [f(s, v)],
        )[0]
    }
    #[inline(always)]
    fn sub(self, a: &J, b: &J) -> J {
        self.map(
            [a, b],
            #[inline(always)]
            |s, [a, b]| s.sub_f64s(a, b),
        )
    }
    #[inline(always)]
    fn mul(self, a: &J, b: &J) -> J {
        self.map(
            [a, b],
            #[inline(always)]
            |s, [a, b]| s.mul_f64s(a, b),
        )
    }
    #[inline(always)]
    fn mul_add(self, a: &J, b: &J, c: &J) -> J {
        self.map(
            [a, b, c],
            #[inline(always)]
            |s, [a, b, c]| s.mul_add_f64s(a, b, c),
        )
    }
    #[inline(always)]
    fn abs(self, a: &J) -> J {
        self.map(
            [a],
            #[inline(always)]
            |s, [a]| s.abs_f64s(a),
        )
    }
}

/// The state across the joints (`State` with `xc` cut to PID-SMC's
/// `int(S)`).
#[derive(Debug, Clone, Copy)]
struct JointState {
    q: J,
    qd: J,
    u_f: J,
    xc: J,
    iae: J,
    isv: J,
}

/// `|x| <= limit` lane by lane (false for NaN).
#[inline(always)]
fn within<S: pulp::Simd>(simd: S, x: S::f64s, limit: f64) -> S::m64s {
    simd.less_than_or_equal_f64s(simd.abs_f64s(x), simd.splat_f64s(limit))
}

impl JointState {
    fn of(x: &State) -> Self {
        Self {
            q: of_v3(&x.q),
            qd: of_v3(&x.qd),
            u_f: of_v3(&x.u_f),
            xc: joints([x.xc[0], x.xc[1], x.xc[2]]),
            iae: of_v3(&x.iae),
            isv: of_v3(&x.isv),
        }
    }

    fn state(&self) -> State {
        let v = |a: &J| V3::from(first3(a));
        let mut xc = CtrlState::zeros();
        xc.fixed_rows_mut::<3>(0).copy_from(&v(&self.xc));
        State {
            q: v(&self.q),
            qd: v(&self.qd),
            u_f: v(&self.u_f),
            xc,
            iae: v(&self.iae),
            isv: v(&self.isv),
        }
    }

    /// `self + h d` entry by entry, as `d.mul_add(h, self)`
    /// (`LaneState::add_scaled`).
    #[inline(always)]
    fn add_scaled<S: pulp::Simd>(&self, o: Ops<S>, h: f64, d: &Self) -> Self {
        let h = Lanes::splat(h);
        Self {
            q: o.mul_add(&d.q, &h, &self.q),
            qd: o.mul_add(&d.qd, &h, &self.qd),
            u_f: o.mul_add(&d.u_f, &h, &self.u_f),
            xc: o.mul_add(&d.xc, &h, &self.xc),
            iae: o.mul_add(&d.iae, &h, &self.iae),
            isv: o.mul_add(&d.isv, &h, &self.isv),
        }
    }

    /// Whether an entry of joints 0-2 breaks the runaway rule
    /// (`State::is_runaway`: `!(|x| <= limit)`, NaN included).
    #[inline(always)]
    fn runaway<S: pulp::Simd>(&self, simd: S) -> bool {
        let ins = [&self.q, &self.qd, &self.u_f, &self.xc, &self.iae, &self.isv];
        let [ok] = lanes_map(
            simd,
            ins,
            #[inline(always)]
            |[q, qd, u_f, xc, iae, isv]| {
                let mut all = simd.and_m64s(within(simd, q, RUNAWAY_Q), within(simd, qd, RUNAWAY_QD));
                for x in [u_f, xc, iae, isv] {
                    all = simd.and_m64s(all, within(simd, x, f64::MAX));
                }
                [simd.select_f64s(all, simd.splat_f64s(1.0), simd.splat_f64s(0.0))]
            },
        );
        ok.0[..3] != [1.0; 3]
    }
}

/// PID-SMC's gains and the filter's bandwidth, a value per joint.
#[derive(Debug, Clone, Copy)]
struct Law {
    gains: PidSmcGainSet<J>,
    gamma: J,
}

impl Law {
    fn of(c: &PidSmc) -> Self {
        let g = |v: &Gains| joints([v[0], v[1], v[2]]);
        Self {
            gains: PidSmcGainSet::of(c, g),
            gamma: g(&c.gamma),
        }
    }
}

/// The right-hand side at a stage: `Loop::rhs`'s `Drive::Filtered` branch
/// under PID-SMC, as `lanes::kernel_rhs` evaluates it, operation for
/// operation. Returns the derivative, `e` and the applied voltage.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn rhs<S: pulp::Simd>(
    o: Ops<S>,
    plant: &JointPlant,
    law: &Law,
    u_max: Option<&J>,
    scale: &J,
    sc: (f64, f64),
    x: &JointState,
    r: &RefSample,
    tau_d: &V3,
) -> (JointState, J, J) {
    let simd = o.0;
    let tau_d = o.mul(&of_v3(tau_d), scale);
    let e = o.sub(&of_v3(&r.q), &x.q);
    let de = o.sub(&of_v3(&r.qd), &x.qd);
    // Behind the filter the motors see u_f (through the amplifiers).
    let v = match u_max {
        None => x.u_f,
        Some(m) => lanes_map(
            simd,
            [&x.u_f, m],
            #[inline(always)]
            |[u, m]| [clamp_sym_v(simd, u, m)],
        )[0],
    };
    let qdd = plant.acceleration_at(simd, sc, &x.qd, &v, &tau_d);
    let dde = o.sub(&of_v3(&r.qdd), &qdd);
    // Eqs 25-28, as `PidSmcGains::law_of`.
    let g = &law.gains;
    let s = o.mul_add(&g.a1, &e, &o.mul_add(&g.a2, &de, &dde));
    let switching = o.mul(
        &g.k,
        &lanes_map(
            simd,
            [&s],
            #[inline(always)]
            |[s]| [sgn_v(simd, s)],
        )[0],
    );
    let integral = o.mul_add(&g.ki, &x.xc, &switching);
    let u = o.mul_add(
        &g.kp,
        &e,
        &o.mul_add(&g.kd1, &de, &o.mul_add(&g.kd2, &dde, &integral)),
    );
    let du_f = o.mul(&law.gamma, &o.sub(&u, &x.u_f)); // eq 13
    let d = JointState {
        q: x.qd,
        qd: qdd,
        u_f: du_f,
        xc: s,
        iae: o.abs(&e),
        isv: o.mul(&v, &v),
    };
    (d, e, v)
}

/// A lone PID-SMC run of a lockstep loop, stepped across the joints.
pub(super) struct JointGroup {
    run: usize,
    done: bool,
    bm: BoundaryLanes<f64>,
    law: Law,
    /// The voltage limits (`actuator.u_max`), `None` if there is none.
    u_max: Option<J>,
    scale: J,
    phases: Phases<JointPlant>,
    x: JointState,
    dt: f64,
    n_steps: usize,
    arch: Arch,
}

/// The group of the lone run `runs[run]`, under the PID-SMC law `c`, if
/// the active level holds a four-wide value in one register (x86-64-v3),
/// else `None` (the `f64` kernel then runs it).
pub(super) fn group(runs: &[Run<'_>], run: usize, c: &PidSmc) -> Option<Box<dyn GroupStep>> {
    let arch = Arch::active();
    arch.four_wide()
        .then(|| Box::new(JointGroup::new(runs, run, c, arch)) as Box<dyn GroupStep>)
}

impl JointGroup {
    /// The group of `runs[run]`, a run of the PID-SMC law `c`, stepped on
    /// `arch`.
    fn new(runs: &[Run<'_>], run: usize, c: &PidSmc, arch: Arch) -> Self {
        let r = &runs[run];
        let actuator = &r.nominal.actuator;
        Self {
            run,
            done: false,
            bm: BoundaryLanes::gather(&[&r.bm]),
            law: Law::of(c),
            u_max: actuator.limited().then(|| joints(actuator.u_max)),
            scale: Lanes::splat(r.scale),
            phases: Phases::new(
                r.phases
                    .list
                    .iter()
                    .map(|(n, p)| (*n, JointPlant::of(p)))
                    .collect(),
            ),
            x: JointState::of(&r.x),
            dt: r.dt,
            n_steps: r.n_steps,
            arch,
        }
    }

    /// The right-hand side at a stage of the step whose nodes are `nodes`.
    #[inline(always)]
    fn stage<S: pulp::Simd>(
        &self,
        o: Ops<S>,
        sines: &mut StageSines<f64>,
        nodes: &Nodes,
        node: usize,
        x: &JointState,
    ) -> (JointState, J, J) {
        let sc = sines.at(x.q.0[1], &());
        let (r, tau_d) = (&nodes.r[node], &nodes.tau_d[node]);
        let u_max = self.u_max.as_ref();
        rhs(
            o,
            &self.phases.current,
            &self.law,
            u_max,
            &self.scale,
            sc,
            x,
            r,
            tau_d,
        )
    }

    /// Step `n`; hands the run its end if it diverges or finishes.
    #[inline(always)]
    fn step<S: pulp::Simd>(&mut self, simd: S, n: usize, nodes: &Nodes, runs: &mut [Run<'_>]) {
        self.phases.advance(n);
        let o = Ops(simd);
        let h = self.dt;
        let mut sines = StageSines::<f64>::new();
        // `integrator::rk4_step_looped`, the lone `f64` kernel's RK4.
        let x = self.x;
        let (k1, e, u_app) = self.stage(o, &mut sines, nodes, 0, &x);
        let (mut k, mut sum) = (k1, k1);
        for &(node, c, w) in &STAGES[1..] {
            let (ks, _, _) = self.stage(o, &mut sines, nodes, node, &x.add_scaled(o, c * h, &k));
            sum = sum.add_scaled(o, w, &ks);
            k = ks;
        }
        self.x = x.add_scaled(o, h / 6.0, &sum);
        let diverged = self.x.runaway(simd);
        self.bm.observe(n, &first3(&e), &first3(&u_app));
        let steps = n + 1;
        if steps < self.n_steps && !diverged {
            return;
        }
        let x = self.x.state();
        debug_assert_eq!(x.is_runaway(), diverged);
        runs[self.run].end(LaneEnd {
            x,
            steps,
            diverged,
            bm: self.bm.lane(0),
        });
        self.done = true;
    }
}

impl GroupStep for JointGroup {
    fn running(&self) -> bool {
        !self.done
    }

    fn step_block(&mut self, n0: usize, nodes: &[Nodes], runs: &mut [Run<'_>]) -> bool {
        if self.done {
            return false;
        }
        self.arch.dispatch(Block {
            group: self,
            n0,
            nodes,
            runs,
        });
        true
    }
}

/// [`GroupStep::step_block`]'s work, compiled for each instruction set.
struct Block<'g, 'n, 'r, 's> {
    group: &'g mut JointGroup,
    n0: usize,
    nodes: &'n [Nodes],
    runs: &'r mut [Run<'s>],
}

impl pulp::WithSimd for Block<'_, '_, '_, '_> {
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        for (k, nodes) in self.nodes.iter().enumerate() {
            self.group.step(simd, self.n0 + k, nodes, self.runs);
            if self.group.done {
                break;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::lanes::kernel_group;
    use super::super::lockstep::tests::bits;
    use super::super::run::Run;
    use super::super::types::{SimOptions, SimOutput};
    use super::*;
    use crate::controllers::ControllerSpec;
    use crate::scenario::Scenario;
    use crate::simd::Level;

    /// One lone run to its end through the group `make` builds, as
    /// `lockstep::run_lockstep` steps it.
    fn run_with(
        sc: &Scenario,
        c: &ControllerSpec,
        dt: f64,
        make: &dyn Fn(&[Run<'_>]) -> Box<dyn GroupStep>,
    ) -> SimOutput {
        let mut opts = SimOptions::new(dt);
        opts.check_stability = false;
        let n_steps = sc.check_grid(dt).unwrap();
        let mut runs = vec![Run::new(sc, c, &opts, n_steps).unwrap()];
        let mut signals = runs[0].signals(sc);
        let mut g = make(&runs);
        let mut n0 = 0;
        while n0 < n_steps && g.running() {
            let block: Vec<Nodes> = (n0..(n0 + 64).min(n_steps)).map(|n| signals.step(n)).collect();
            g.step_block(n0, &block, &mut runs);
            n0 += block.len();
        }
        let mut run = runs.pop().unwrap();
        run.close(signals.current(n_steps));
        run.output()
    }

    /// The joint kernel on every level this CPU has (the baseline's four
    /// scalars per operation too) against the `f64` lane kernel, bit for
    /// bit: the paper's 10 s test through its 3 s plant event, a perturbed
    /// robot with the disturbance scaled and voltage limits that bind, and
    /// a step beyond the stability bound, where the run diverges (the same
    /// step, the same state).
    #[test]
    fn joint_kernel_is_the_f64_kernel_bit_for_bit() {
        let c = ControllerSpec::by_name("pid_smc").unwrap();
        let ControllerSpec::PidSmc(law) = &c else {
            unreachable!()
        };
        let paper = Scenario::paper();
        let mut perturbed = Scenario::paper();
        perturbed.t_final = 4.0;
        perturbed.robot.mass = [1.1, 0.7, 0.55];
        perturbed.disturbance.scale = 1.7;
        perturbed.actuator.u_max = [2.0, f64::INFINITY, 1.0];
        let mut coarse = Scenario::paper();
        coarse.t_final = 2.0;
        let cases = [
            ("paper", &paper, 1e-4),
            ("perturbed, limited", &perturbed, 1e-4),
            ("coarse", &coarse, 2e-3),
        ];
        for (name, sc, dt) in cases {
            let want = run_with(sc, &c, dt, &|runs| kernel_group(runs, &[0]));
            if name == "coarse" {
                assert!(want.diverged_at.is_some(), "the coarse step must diverge");
            }
            if sc.actuator.limited() {
                // The limits bind: without them the run is another one.
                let mut free = sc.clone();
                free.actuator.u_max = [f64::INFINITY; 3];
                let unlimited = run_with(&free, &c, dt, &|runs| kernel_group(runs, &[0]));
                assert_ne!(bits(&unlimited), bits(&want), "{name}: the limits must bind");
            }
            for level in [Level::Baseline, Level::V3] {
                let Some(arch) = Arch::of(level) else { continue };
                let got = run_with(sc, &c, dt, &|runs| Box::new(JointGroup::new(runs, 0, law, arch)));
                assert_eq!(bits(&got), bits(&want), "{name} on {level}");
                assert_eq!(got.steps, want.steps, "{name} on {level}");
            }
        }
    }
}
