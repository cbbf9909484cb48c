//! The batch fast path: [`LANES`] runs of one law stepped together, one
//! sample per SIMD lane (structure of arrays), for the runs of a lockstep
//! group that take it ([`super::Kernel::Lanes`]: PID-SMC, CTC, SMC or
//! IOSMC, ideal measurement, no recording; with or without a voltage
//! limit).
//!
//! It evaluates the same generic physics as a single run
//! ([`PlantCoefficients::acceleration_at`], the laws' `law_of`:
//! [`PidSmcGains::law_of`], [`Ctc::law_of`], [`Smc::law_of`],
//! [`Iosmc::law_of`], which the general path's `Law::control` calls too)
//! through the same RK4 ([`crate::integrator::rk4_step_stages`]), and its right-hand side is the
//! ideal branch of `Loop::rhs` (filtered or direct, as the law's `lpf`
//! says) operation for operation, so its results are bit-identical to
//! running each sample alone (tested in
//! `sweep::tests::batch_rows_equal_single_runs_bit_for_bit`) and to the
//! general path (`lockstep::tests`).

use super::phases::Phases;
use super::run::Run;
use super::types::{exceeds, State, RUNAWAY_Q, RUNAWAY_QD};
use crate::controllers::model::NominalModel;
use crate::controllers::{ControllerSpec, Ctc, CtrlState, Iosmc, PidSmcGains, Smc};
use crate::integrator::{rk4_step_looped, rk4_step_stages, RkState, Stages};
use crate::metrics::{BoundaryLanes, BoundaryMetrics};
use crate::plant::PlantCoefficients;
use crate::real::{build, zip3, Lane, Real, LANES};
use crate::signals::Nodes;
use crate::simd::Arch;
use crate::trajectory::RefSample;
use crate::trig::StageSines;
use crate::V3;

/// `State` with one sample per lane; `xc` holds the law's `NC` states
/// (`State::xc[0..NC]`: PID-SMC's `int(S)`, IOSMC's 9 estimates, none for
/// CTC and SMC, whose `xc` stays zero).
#[derive(Debug, Clone, Copy)]
pub(super) struct LaneState<T, const NC: usize> {
    q: [T; 3],
    qd: [T; 3],
    u_f: [T; 3],
    xc: [T; NC],
    iae: [T; 3],
    isv: [T; 3],
}

impl<T: Lane, const NC: usize> RkState for LaneState<T, NC> {
    #[inline(always)]
    fn add_scaled(&self, h: f64, d: &Self) -> Self {
        let h = T::splat(h);
        let f = |x: [T; 3], dx: [T; 3]| zip3(x, dx, |a, b| b.mul_add(h, a));
        Self {
            q: f(self.q, d.q),
            qd: f(self.qd, d.qd),
            u_f: f(self.u_f, d.u_f),
            xc: build(|i| d.xc[i].mul_add(h, self.xc[i])),
            iae: f(self.iae, d.iae),
            isv: f(self.isv, d.isv),
        }
    }
}

impl<T: Lane, const NC: usize> LaneState<T, NC> {
    /// Lanes that `State::is_runaway` would flag (the same rule,
    /// `exceeds`, on every entry). Lanes beyond `T::WIDTH` are never
    /// read.
    // Entry by entry, every lane at once, with `|=` (no short circuit):
    // once per step, on every entry, so the lanes' compares vectorise.
    #[inline(always)]
    fn runaway_lanes(&self) -> [bool; LANES] {
        let mut bad = [false; LANES];
        let mut check = |x: &T, limit: f64| {
            for (i, b) in bad.iter_mut().enumerate().take(T::WIDTH) {
                *b |= exceeds(x.lane(i), limit);
            }
        };
        for j in 0..3 {
            check(&self.q[j], RUNAWAY_Q);
            check(&self.qd[j], RUNAWAY_QD);
            check(&self.u_f[j], f64::MAX);
            check(&self.iae[j], f64::MAX);
            check(&self.isv[j], f64::MAX);
        }
        for x in &self.xc {
            check(x, f64::MAX);
        }
        bad
    }

    fn gather(xs: &[&State]) -> Self {
        let l =
            |f: &dyn Fn(&State) -> V3| -> [T; 3] { std::array::from_fn(|j| T::from_lanes(|i| f(xs[i])[j])) };
        Self {
            q: l(&|x| x.q),
            qd: l(&|x| x.qd),
            u_f: l(&|x| x.u_f),
            xc: std::array::from_fn(|j| T::from_lanes(|i| xs[i].xc[j])),
            iae: l(&|x| x.iae),
            isv: l(&|x| x.isv),
        }
    }

    fn lane(&self, i: usize) -> State {
        let v = |a: &[T; 3]| V3::new(a[0].lane(i), a[1].lane(i), a[2].lane(i));
        let mut xc = CtrlState::zeros();
        for (j, x) in self.xc.iter().enumerate() {
            xc[j] = x.lane(i);
        }
        State {
            q: v(&self.q),
            qd: v(&self.qd),
            u_f: v(&self.u_f),
            xc,
            iae: v(&self.iae),
            isv: v(&self.isv),
        }
    }

    fn set_lane(&mut self, i: usize, x: &State) {
        let set = |a: &mut [T; 3], v: V3| (0..3).for_each(|j| a[j].set_lane(i, v[j]));
        set(&mut self.q, x.q);
        set(&mut self.qd, x.qd);
        set(&mut self.u_f, x.u_f);
        for (j, v) in self.xc.iter_mut().enumerate() {
            v.set_lane(i, x.xc[j]);
        }
        set(&mut self.iae, x.iae);
        set(&mut self.isv, x.isv);
    }
}

/// A law in the kernel, with `NC` controller states: what it computes at
/// a stage, written generically over the scalar so that a lone run and a
/// lane group evaluate the same operations.
pub(super) trait KernelLaw<T: Lane, const NC: usize>: Sized {
    /// Whether a lane group (`T::WIDTH > 1`) of the law steps RK4 with
    /// its four stages unrolled ([`rk4_step_stages`]) rather than three
    /// in a loop ([`rk4_step_looped`], the same bits; lone `f64` runs and
    /// the portable level always loop). Chosen by instruction counts per
    /// sample-step of a 64-sample batch (docs/performance.md "Session
    /// 6"): unrolled, PID-SMC 551 against 619 looped on x86-64-v3;
    /// looped, CTC 560 and IOSMC 1194 against 604 and 1339 unrolled. SMC
    /// loops although unrolled is faster (414 against 446 instructions,
    /// session 22): its unrolled stages were a third of the crate's build,
    /// and SMC stays far inside its target (2x PID-SMC's cost).
    const UNROLL_RK4: bool;
    /// The law of the runs `lane_runs` (one per lane, `T::WIDTH` of them,
    /// all with the same controller).
    fn gather(runs: &[Run<'_>], lane_runs: &[usize]) -> Self;
    /// `(u, dxc/dt)` at a stage: `sc = (sin q2, cos q2)`, the state, `e`,
    /// `de`, the reference and the plant's acceleration (behind the filter;
    /// zeros otherwise, and unused by the laws that run unfiltered).
    fn control(
        &self,
        sc: (T, T),
        x: &LaneState<T, NC>,
        e: [T; 3],
        de: [T; 3],
        r: &RefSample,
        qdd: [T; 3],
    ) -> ([T; 3], [T; NC]);
}

#[inline(always)]
fn splat3<T: Real>(v: V3) -> [T; 3] {
    [T::splat(v[0]), T::splat(v[1]), T::splat(v[2])]
}

impl<T: Lane> KernelLaw<T, 3> for PidSmcGains<T> {
    const UNROLL_RK4: bool = true;
    fn gather(runs: &[Run<'_>], lane_runs: &[usize]) -> Self {
        match runs[lane_runs[0]].controller {
            ControllerSpec::PidSmc(c) => PidSmcGains::splat(c),
            _ => unreachable!("the group was made for PID-SMC"),
        }
    }
    #[inline(always)]
    fn control(
        &self,
        _sc: (T, T),
        x: &LaneState<T, 3>,
        e: [T; 3],
        de: [T; 3],
        r: &RefSample,
        qdd: [T; 3],
    ) -> ([T; 3], [T; 3]) {
        let dde = zip3(splat3(r.qdd), qdd, |a, b| a - b);
        self.law_of(e, de, dde, x.xc)
    }
}

/// A model-based law with the nominal model of each lane's run.
#[derive(Debug, Clone, Copy)]
pub(super) struct WithModel<T, L> {
    law: L,
    model: NominalModel<T>,
}

impl<T: Lane, L: Copy> WithModel<T, L> {
    fn gather_with(
        runs: &[Run<'_>],
        lane_runs: &[usize],
        law: impl Fn(&ControllerSpec) -> Option<L>,
    ) -> Self {
        let models: Vec<NominalModel> = lane_runs.iter().map(|&r| runs[r].model).collect();
        Self {
            law: law(runs[lane_runs[0]].controller).expect("the group was made for this law"),
            model: NominalModel::gather(&models),
        }
    }
}

impl<T: Lane> KernelLaw<T, 0> for WithModel<T, Ctc> {
    const UNROLL_RK4: bool = false;
    fn gather(runs: &[Run<'_>], lane_runs: &[usize]) -> Self {
        Self::gather_with(runs, lane_runs, |c| match c {
            ControllerSpec::Ctc(c) => Some(*c),
            _ => None,
        })
    }
    #[inline(always)]
    fn control(
        &self,
        sc: (T, T),
        x: &LaneState<T, 0>,
        e: [T; 3],
        de: [T; 3],
        r: &RefSample,
        _qdd: [T; 3],
    ) -> ([T; 3], [T; 0]) {
        (self.law.law_of(&self.model, sc, e, de, splat3(r.qdd), x.qd), [])
    }
}

impl<T: Lane> KernelLaw<T, 0> for WithModel<T, Smc> {
    const UNROLL_RK4: bool = false;
    fn gather(runs: &[Run<'_>], lane_runs: &[usize]) -> Self {
        Self::gather_with(runs, lane_runs, |c| match c {
            ControllerSpec::Smc(c) => Some(*c),
            _ => None,
        })
    }
    #[inline(always)]
    fn control(
        &self,
        sc: (T, T),
        x: &LaneState<T, 0>,
        e: [T; 3],
        de: [T; 3],
        r: &RefSample,
        _qdd: [T; 3],
    ) -> ([T; 3], [T; 0]) {
        let rr = [splat3(r.qd), splat3(r.qdd)];
        (self.law.law_of(&self.model, sc, e, de, rr, x.qd), [])
    }
}

impl<T: Lane> KernelLaw<T, 9> for WithModel<T, Iosmc> {
    const UNROLL_RK4: bool = false;
    fn gather(runs: &[Run<'_>], lane_runs: &[usize]) -> Self {
        Self::gather_with(runs, lane_runs, |c| match c {
            ControllerSpec::Iosmc(c) => Some(*c),
            _ => None,
        })
    }
    #[inline(always)]
    fn control(
        &self,
        sc: (T, T),
        x: &LaneState<T, 9>,
        e: [T; 3],
        de: [T; 3],
        r: &RefSample,
        _qdd: [T; 3],
    ) -> ([T; 3], [T; 9]) {
        let rr = [splat3(r.qd), splat3(r.qdd)];
        self.law.law_of(&self.model, sc, e, de, rr, x.qd, &x.xc)
    }
}

/// How the run of a lane ended: what the group hands back to the run
/// ([`Run::end`]) when the lane finishes or diverges.
#[derive(Debug, Clone)]
pub(super) struct LaneEnd {
    /// The state after the last step.
    pub(super) x: State,
    /// Steps taken.
    pub(super) steps: usize,
    /// Whether the run diverged (else it finished).
    pub(super) diverged: bool,
    /// The boundary metrics observed by the group.
    pub(super) bm: BoundaryMetrics,
}

/// Up to [`LANES`] runs of one lockstep group, stepped together, under
/// the law `L` with `NC` controller states.
pub(super) struct LaneGroup<T: Lane, L, const NC: usize> {
    /// Indices of the runs in the group's slice (padding lanes repeat the
    /// first and never end).
    runs: [usize; LANES],
    live: usize,
    done: [bool; LANES],
    /// The lanes' boundary metrics, taken from their runs at the start.
    bm: BoundaryLanes<T>,
    law: L,
    /// The filter bandwidth if the law sits behind the filter (the
    /// `Drive::Filtered` branch of `Loop::rhs`), else `None`
    /// (`Drive::Direct`).
    gamma: Option<[T; 3]>,
    /// The lanes' voltage limits (`actuator.u_max`), `None` if no lane
    /// has one.
    u_max: Option<[T; 3]>,
    scale: T,
    phases: Phases<PlantCoefficients<T>>,
    x: LaneState<T, NC>,
    dt: f64,
    n_steps: usize,
    /// The instruction set of the group's steps, chosen when it is made.
    arch: Arch,
    /// `sin_cos`'s constants, read from here by every stage.
    trig: T::Trig,
}

/// Whether two runs of the kernel of one lockstep group can share lanes:
/// same law, events on the same steps and the same max-error window.
pub(super) fn compatible(a: &Run<'_>, b: &Run<'_>) -> bool {
    a.controller == b.controller && a.phases.same_starts(&b.phases) && a.bm.same_window(&b.bm)
}

/// A lane group of any law, as the lockstep loop steps it.
pub(super) trait GroupStep {
    /// Whether a run of the group is still going.
    fn running(&self) -> bool;
    /// Steps `n0..n0 + nodes.len()` (`nodes[k]` the nodes of step
    /// `n0 + k`) of every live lane, until none is left; a lane that
    /// diverges or finishes is handed back to its run. Returns whether a
    /// lane was live at the first step.
    fn step_block(&mut self, n0: usize, nodes: &[Nodes], runs: &mut [Run<'_>]) -> bool;
}

impl<T: Lane, L: KernelLaw<T, NC>, const NC: usize> GroupStep for LaneGroup<T, L, NC> {
    fn running(&self) -> bool {
        self.done.iter().any(|d| !d)
    }
    fn step_block(&mut self, n0: usize, nodes: &[Nodes], runs: &mut [Run<'_>]) -> bool {
        if !self.running() {
            return false;
        }
        // One dispatch per block: the whole block's steps compiled for the
        // group's instruction set (`StepBlock::with_simd` inlines them).
        self.arch.dispatch(StepBlock {
            group: self,
            n0,
            nodes,
            runs,
        });
        true
    }
}

/// [`GroupStep::step_block`]'s work, as the operation that
/// [`Arch::dispatch`] compiles for each instruction set.
struct StepBlock<'g, 'n, 'r, 's, G> {
    group: &'g mut G,
    n0: usize,
    nodes: &'n [Nodes],
    runs: &'r mut [Run<'s>],
}

impl<T: Lane, L: KernelLaw<T, NC>, const NC: usize> pulp::WithSimd
    for StepBlock<'_, '_, '_, '_, LaneGroup<T, L, NC>>
{
    type Output = ();
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        #[inline(always)]
        fn steps<S: pulp::Simd, T: Lane, L: KernelLaw<T, NC>, A: Amplifier<T>, const NC: usize>(
            simd: S,
            group: &mut LaneGroup<T, L, NC>,
            amplifier: A,
            n0: usize,
            nodes: &[Nodes],
            runs: &mut [Run<'_>],
        ) {
            for (k, nodes) in nodes.iter().enumerate() {
                group.step(simd, amplifier, n0 + k, nodes, |i, end| runs[i].end(end));
                if !group.running() {
                    break;
                }
            }
        }
        // The block compiled once per amplifier type (no branch per stage).
        match self.group.u_max {
            None => steps(simd, self.group, Unlimited, self.n0, self.nodes, self.runs),
            Some(m) => steps(simd, self.group, Limited(m), self.n0, self.nodes, self.runs),
        }
    }
}

/// The group of the runs `idx` of `runs` (1 to [`LANES`] of them, with
/// the same law, [`compatible`]): a lone PID-SMC run across its joints
/// where the level has four-wide registers ([`super::joints`]), else
/// [`kernel_group`].
pub(super) fn group(runs: &[Run<'_>], idx: &[usize]) -> Box<dyn GroupStep> {
    if let [run] = idx {
        if let ControllerSpec::PidSmc(c) = runs[*run].controller {
            if let Some(g) = super::joints::group(runs, *run, c) {
                return g;
            }
        }
    }
    kernel_group(runs, idx)
}

/// The lane kernel's group of the runs `idx` of `runs`: `f64` for one
/// run, [`crate::real::Lanes`] for more.
pub(super) fn kernel_group(runs: &[Run<'_>], idx: &[usize]) -> Box<dyn GroupStep> {
    use crate::real::Lanes;
    fn make<T: Lane + 'static, L: KernelLaw<T, NC> + 'static, const NC: usize>(
        runs: &[Run<'_>],
        idx: &[usize],
    ) -> Box<dyn GroupStep> {
        Box::new(LaneGroup::<T, L, NC>::new(runs, idx))
    }
    let one = idx.len() == 1;
    match (runs[idx[0]].controller, one) {
        (ControllerSpec::PidSmc(_), true) => make::<f64, PidSmcGains<f64>, 3>(runs, idx),
        (ControllerSpec::PidSmc(_), false) => make::<Lanes, PidSmcGains<Lanes>, 3>(runs, idx),
        (ControllerSpec::Ctc(_), true) => make::<f64, WithModel<f64, Ctc>, 0>(runs, idx),
        (ControllerSpec::Ctc(_), false) => make::<Lanes, WithModel<Lanes, Ctc>, 0>(runs, idx),
        (ControllerSpec::Smc(_), true) => make::<f64, WithModel<f64, Smc>, 0>(runs, idx),
        (ControllerSpec::Smc(_), false) => make::<Lanes, WithModel<Lanes, Smc>, 0>(runs, idx),
        (ControllerSpec::Iosmc(_), true) => make::<f64, WithModel<f64, Iosmc>, 9>(runs, idx),
        (ControllerSpec::Iosmc(_), false) => make::<Lanes, WithModel<Lanes, Iosmc>, 9>(runs, idx),
        (ControllerSpec::OpenLoop(_), _) => unreachable!("Kernel::choose keeps the open loop out"),
    }
}

impl<T: Lane, L: KernelLaw<T, NC>, const NC: usize> LaneGroup<T, L, NC> {
    /// A group of the runs `idx` (1 to `T::WIDTH` of them) of `runs`.
    pub(super) fn new(runs: &[Run<'_>], idx: &[usize]) -> Self {
        let live = idx.len().min(T::WIDTH);
        let lane_runs: [usize; LANES] = std::array::from_fn(|i| idx[i.min(live - 1)]);
        let width = &lane_runs[..T::WIDTH];
        let first = &runs[lane_runs[0]];
        let phases = (0..first.phases.list.len())
            .map(|k| {
                let plants: Vec<_> = width.iter().map(|&r| runs[r].phases.list[k].1).collect();
                (first.phases.list[k].0, PlantCoefficients::gather(&plants))
            })
            .collect();
        Self {
            runs: lane_runs,
            live,
            done: std::array::from_fn(|i| i >= live),
            bm: BoundaryLanes::gather(&width.iter().map(|&r| &runs[r].bm).collect::<Vec<_>>()),
            law: L::gather(runs, width),
            gamma: first.controller.law().filter().map(splat3),
            u_max: voltage_limits(runs, width),
            scale: T::from_lanes(|i| runs[lane_runs[i]].scale),
            phases: Phases::new(phases),
            x: LaneState::gather(&width.iter().map(|&r| &runs[r].x).collect::<Vec<_>>()),
            dt: first.dt,
            n_steps: first.n_steps,
            arch: Arch::active(),
            trig: T::trig(),
        }
    }

    /// Step `n` of every live lane on the level `S`; a lane that diverges
    /// or finishes is handed to `end` with the index of its run.
    // Always inlined: into `StepBlock::with_simd`, so it is compiled for
    // each instruction set.
    #[inline(always)]
    fn step<S: pulp::Simd, A: Amplifier<T>>(
        &mut self,
        _simd: S,
        amplifier: A,
        n: usize,
        nodes: &Nodes,
        mut end: impl FnMut(usize, LaneEnd),
    ) {
        self.phases.advance(n);
        let mut rhs = GroupRhs {
            plant: &self.phases.current,
            law: &self.law,
            gamma: self.gamma,
            amplifier,
            scale: self.scale,
            nodes,
            trig: &self.trig,
            sines: StageSines::new(),
        };
        // The portable level loops for every law: unrolled there, the
        // four stages of a law's 12 scalar-wide values cost the build
        // more than the rare machine without AVX2 gains (docs/performance.md,
        // session 22).
        let (x_next, (e, u_app)) = if L::UNROLL_RK4 && T::WIDTH > 1 && !S::IS_SCALAR {
            rk4_step_stages(&mut rhs, &self.x, self.dt)
        } else {
            rk4_step_looped(&mut rhs, &self.x, self.dt)
        };
        self.x = x_next;
        let runaway = self.x.runaway_lanes();
        // Every lane observes (a finished lane's values are never read).
        self.bm.observe(n, &e, &u_app);
        let steps = n + 1;
        if steps < self.n_steps && !runaway.contains(&true) {
            return;
        }
        for (i, &diverged) in runaway.iter().enumerate().take(self.live) {
            if self.done[i] {
                continue;
            }
            if diverged || steps == self.n_steps {
                let x = self.x.lane(i);
                debug_assert_eq!(x.is_runaway(), diverged);
                end(
                    self.runs[i],
                    LaneEnd {
                        x,
                        steps,
                        diverged,
                        bm: self.bm.lane(i),
                    },
                );
                self.done[i] = true;
                if diverged {
                    // Keep the dead lane's arithmetic cheap and finite.
                    self.x.set_lane(i, &State::rest());
                }
            }
        }
    }
}

/// [`kernel_rhs`] of a lane group at a step, as RK4's [`Stages`]: a type,
/// not a closure, so that its `at` is always inlined (into the group's
/// dispatched block, `StepBlock`).
struct GroupRhs<'a, T: Lane, L, A> {
    plant: &'a PlantCoefficients<T>,
    law: &'a L,
    gamma: Option<[T; 3]>,
    amplifier: A,
    scale: T,
    nodes: &'a Nodes,
    trig: &'a T::Trig,
    /// `sin_cos(q2)` of the step's stages (the first directly, the others
    /// from it).
    sines: StageSines<T>,
}

impl<T: Lane, L: KernelLaw<T, NC>, A: Amplifier<T>, const NC: usize>
    Stages<LaneState<T, NC>, ([T; 3], [T; 3])> for GroupRhs<'_, T, L, A>
{
    #[inline(always)]
    fn at(&mut self, node: usize, x: &LaneState<T, NC>) -> (LaneState<T, NC>, ([T; 3], [T; 3])) {
        let sc = self.sines.at(x.q[1], self.trig);
        kernel_rhs(
            sc,
            self.plant,
            self.law,
            self.gamma,
            self.amplifier,
            self.scale,
            x,
            &self.nodes.r[node],
            self.nodes.tau_d[node],
        )
    }
}

/// The kernel's right-hand side: the ideal branches of `Loop::rhs`
/// (`Drive::Filtered` with `gamma`, `Drive::Direct` without), lane by
/// lane, operation for operation, at the stage's `sc = (sin q2, cos q2)`
/// (one per stage, shared by the plant and the model-based laws: the
/// general path hands both the same). Returns the derivative and the
/// stage's `(e, u_app)`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn kernel_rhs<T: Lane, L: KernelLaw<T, NC>, A: Amplifier<T>, const NC: usize>(
    sc: (T, T),
    plant: &PlantCoefficients<T>,
    law: &L,
    gamma: Option<[T; 3]>,
    amplifier: A,
    scale: T,
    x: &LaneState<T, NC>,
    r: &RefSample,
    tau_d: V3,
) -> (LaneState<T, NC>, ([T; 3], [T; 3])) {
    let tau_d = zip3(splat3(tau_d), [scale; 3], |a, b| a * b);
    let e = zip3(splat3(r.q), x.q, |a, b| a - b);
    let de = zip3(splat3(r.qd), x.qd, |a, b| a - b);
    let zero = [T::splat(0.0); 3];
    let (qdd, dxc, du_f, u_app) = match gamma {
        Some(gamma) => {
            // Behind the filter the motors see the state u_f (through the
            // amplifiers), so the true acceleration is known before the
            // law runs.
            let v = amplifier.applied(x.u_f);
            let qdd = plant.acceleration_at(sc, x.qd, v, tau_d);
            let (u, dxc) = law.control(sc, x, e, de, r, qdd);
            let du_f = zip3(gamma, zip3(u, x.u_f, |a, b| a - b), |g, v| g * v); // eq 13
            (qdd, dxc, du_f, v)
        }
        None => {
            let (u, dxc) = law.control(sc, x, e, de, r, zero);
            let v = amplifier.applied(u);
            let qdd = plant.acceleration_at(sc, x.qd, v, tau_d);
            (qdd, dxc, zero, v)
        }
    };
    let d = LaneState {
        q: x.qd,
        qd: qdd,
        u_f: du_f,
        xc: dxc,
        iae: [e[0].abs(), e[1].abs(), e[2].abs()],
        isv: zip3(u_app, u_app, |a, b| a * b),
    };
    (d, (e, u_app))
}

/// The amplifiers of a lane group (the voltage the motors see for a
/// command), as a type: the unlimited case compiles to nothing, and the
/// lane kernel's block is compiled once for each (`StepBlock`), so no
/// stage pays a branch.
trait Amplifier<T>: Copy {
    /// The voltage the motors see for the command `u`, lane by lane.
    fn applied(&self, u: [T; 3]) -> [T; 3];
}

/// No voltage limit in any lane: `u` itself.
#[derive(Debug, Clone, Copy)]
struct Unlimited;

impl<T: Lane> Amplifier<T> for Unlimited {
    #[inline(always)]
    fn applied(&self, u: [T; 3]) -> [T; 3] {
        u
    }
}

/// Each lane's `u_max`: `u` clamped to `[-u_max, u_max]` as
/// [`crate::actuator::Actuator::applied`] does (the same operations; an
/// infinite limit leaves `u` unchanged bit for bit).
#[derive(Debug, Clone, Copy)]
struct Limited<T>([T; 3]);

impl<T: Lane> Amplifier<T> for Limited<T> {
    #[inline(always)]
    fn applied(&self, u: [T; 3]) -> [T; 3] {
        zip3(u, self.0, |u, m| {
            T::from_lanes(|i| crate::real::clamp_sym(u.lane(i), m.lane(i)))
        })
    }
}

/// The voltage limits of the runs `lane_runs` (one per lane), or `None`
/// if none of them has one.
fn voltage_limits<T: Lane>(runs: &[Run<'_>], lane_runs: &[usize]) -> Option<[T; 3]> {
    let limited = lane_runs.iter().any(|&r| runs[r].nominal.actuator.limited());
    limited.then(|| std::array::from_fn(|j| T::from_lanes(|i| runs[lane_runs[i]].nominal.actuator.u_max[j])))
}

/// [`kernel_rhs`] for one run of a law in the kernel: the derivative at
/// `x` (ideal measurement) as a [`State`], or `None` for a law the kernel
/// does not take (the open loop).
#[allow(clippy::too_many_arguments)]
pub(super) fn kernel_derivative(
    plant: &PlantCoefficients,
    amplifier: &crate::actuator::Actuator,
    controller: &ControllerSpec,
    model: &NominalModel,
    scale: f64,
    x: &State,
    r: &RefSample,
    tau_d: V3,
) -> Option<State> {
    /// The stage every law is evaluated at.
    struct At<'a> {
        plant: &'a PlantCoefficients,
        u_max: Option<[f64; 3]>,
        scale: f64,
        x: &'a State,
        r: &'a RefSample,
        tau_d: V3,
    }
    impl At<'_> {
        fn eval<L: KernelLaw<f64, NC>, const NC: usize>(&self, law: &L, gamma: Option<V3>) -> State {
            let xs = LaneState::<f64, NC>::gather(&[self.x]);
            let (p, gamma, r) = (self.plant, gamma.map(splat3), self.r);
            // A stage on its own: the first of a step (`sin_cos` directly).
            let sc = xs.q[1].sin_cos_with(&());
            let d = match self.u_max {
                None => kernel_rhs(sc, p, law, gamma, Unlimited, self.scale, &xs, r, self.tau_d),
                Some(m) => kernel_rhs(sc, p, law, gamma, Limited(m), self.scale, &xs, r, self.tau_d),
            };
            d.0.lane(0)
        }
    }
    // The model is copied only for the laws that use it.
    fn with<L>(law: L, model: &NominalModel) -> WithModel<f64, L> {
        WithModel { law, model: *model }
    }
    let at = At {
        plant,
        u_max: amplifier.limited().then_some(amplifier.u_max),
        scale,
        x,
        r,
        tau_d,
    };
    Some(match controller {
        ControllerSpec::PidSmc(c) => at.eval(&PidSmcGains::splat(c), Some(c.gamma.three().into())),
        ControllerSpec::Ctc(c) => at.eval(&with(*c, model), c.filter.filter()),
        ControllerSpec::Smc(c) => at.eval(&with(*c, model), c.filter.filter()),
        ControllerSpec::Iosmc(c) => at.eval(&with(*c, model), c.filter.filter()),
        ControllerSpec::OpenLoop(_) => return None,
    })
}
