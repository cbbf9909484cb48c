//! Lockstep: every run of a group stepped together with one generator of
//! the time signals, the runs of [`Kernel::Lanes`] in the generic kernel.

use super::lanes::{compatible, group};
use super::run::Run;
use super::types::SimOptions;
use crate::controllers::ControllerSpec;
use crate::error::{Error, Result};
use crate::measurement::Mode;
use crate::real::LANES;
use crate::scenario::Scenario;
use crate::signals::{Nodes, Signals, StepSignals};
use crate::simd::Arch;

/// Which step code advances a run.
///
/// The rule: the generic kernel (`closed_loop/lanes.rs`) computes what a
/// run's metrics need and nothing more, so a run takes it exactly when it
/// needs nothing more:
///
/// - the law is one of the four of Table 1 (written generically over
///   [`crate::real::Real`]: PID-SMC, always behind the filter, and CTC,
///   SMC, IOSMC, behind it or not as their `lpf` says; the open loop, a
///   test device, is not),
/// - the measurement is ideal (the kernel has no sensor and no hold), and
/// - nothing is recorded (`record_every == 0`: the kernel keeps no
///   per-step signals).
///
/// A voltage limit (`actuator.u_max`) does not matter: the kernel clamps
/// as the amplifiers of the general path do.
///
/// Every other run takes the general (nalgebra) step, `Run::step`. The two
/// evaluate the same right-hand side operation for operation, so the
/// choice never changes a result: a recorded and an unrecorded run give
/// the same status, metrics and final state bit for bit (tested in
/// `recorded_and_unrecorded_runs_agree_bit_for_bit`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// The generic kernel: alone as `f64`, or up to [`LANES`] runs of a
    /// batch in SIMD lanes.
    Lanes,
    /// The general step, one run at a time.
    General,
}

impl Kernel {
    /// The step code of a run of `sc` under `controller` with `opts` (the
    /// rule above).
    pub fn of(sc: &Scenario, controller: &ControllerSpec, opts: &SimOptions) -> Self {
        Self::choose(
            controller,
            sc.measurement.mode == Mode::Measured,
            opts.record_every > 0,
        )
    }

    pub(super) fn choose(controller: &ControllerSpec, measured: bool, recorded: bool) -> Self {
        let in_kernel = !matches!(controller, ControllerSpec::OpenLoop(_));
        if in_kernel && !measured && !recorded {
            Kernel::Lanes
        } else {
            Kernel::General
        }
    }
}

/// Steps per block of the lockstep loop: the signals of a block are
/// generated first, then each lane group steps the whole block in one
/// call (one SIMD dispatch, `GroupStep::step_block`). It divides
/// [`INTERRUPT_EVERY`]; 64 steps of nodes (18 KB) stay in L1.
const BLOCK: usize = 64;

/// Steps between two polls of the interrupt callback.
const INTERRUPT_EVERY: usize = 8192;

/// Step every run in `runs` to its end, in lockstep, with the signals of
/// one shared generator (the runs' [`SignalKey`](super::run::SignalKey)s must be equal). A run
/// that diverges stops; the others go on.
pub(crate) fn run_lockstep(
    runs: &mut [Run<'_>],
    signals: &mut Signals,
    interrupt: Option<&(dyn Fn() -> bool + Sync)>,
) -> Result<()> {
    let n_steps = runs.first().map_or(0, |r| r.n_steps);
    // The runs of the kernel (Kernel::Lanes) go through the
    // generic kernel: LANES at a time in SIMD lanes (among those compatible
    // with each other), a lone one as f64. The others step one by one.
    let mut in_kernel = vec![false; runs.len()];
    let mut groups = Vec::new();
    let mut pending: Vec<usize> = (0..runs.len())
        .filter(|&i| runs[i].kernel == Kernel::Lanes && runs[i].running())
        .collect();
    while let Some(&first) = pending.first() {
        let (same, rest): (Vec<usize>, Vec<usize>) =
            pending.iter().partition(|&&i| compatible(&runs[first], &runs[i]));
        pending = rest;
        for chunk in same.chunks(LANES) {
            chunk.iter().for_each(|&i| in_kernel[i] = true);
            groups.push(group(runs, chunk));
        }
    }
    let mut block: Vec<Nodes> = Vec::with_capacity(BLOCK.min(n_steps));
    let arch = Arch::active();
    let mut n0 = 0;
    while n0 < n_steps {
        let n1 = (n0 + BLOCK).min(n_steps);
        block.clear();
        // The block's signals on the best instruction set too (a lone
        // run's third of a step): the same bits on every level.
        arch.dispatch(StepSignals {
            signals: &mut *signals,
            steps: n0..n1,
            out: &mut block,
        });
        let mut any = false;
        for g in groups.iter_mut() {
            any |= g.step_block(n0, &block, runs);
        }
        // The other runs step one by one (each is independent of the
        // groups, so the order within a block does not matter).
        for (run, _) in runs.iter_mut().zip(&in_kernel).filter(|(_, &k)| !k) {
            any |= arch.dispatch(GeneralSteps {
                run,
                n0,
                block: &block,
            });
        }
        if !any {
            break;
        }
        n0 = n1;
        if n1 % INTERRUPT_EVERY == 0 {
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

/// The steps `n0..n0 + block.len()` of a run on the general path, as
/// the operation that [`Arch::dispatch`] compiles for each instruction
/// set, so that what inlines into it (the plant, the laws, the RK4 sums)
/// runs its fused multiply-adds as instructions, not calls to
/// compiler-builtins' `fma` (the same bits). Returns whether the run stepped.
struct GeneralSteps<'r, 's, 'n> {
    run: &'r mut Run<'s>,
    n0: usize,
    block: &'n [Nodes],
}

impl pulp::WithSimd for GeneralSteps<'_, '_, '_> {
    type Output = bool;
    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> bool {
        let mut any = false;
        for (n, nodes) in (self.n0..).zip(self.block) {
            if !self.run.running() {
                break;
            }
            self.run.step(n, nodes);
            any = true;
        }
        any
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::super::{simulate, SimOutput, Status};
    use super::*;

    /// A run's output as bits: metrics, final state, time of divergence.
    pub(in crate::closed_loop) fn bits(out: &SimOutput) -> Vec<u64> {
        let m = &out.metrics;
        let x = &out.state;
        [
            m.iae,
            m.isv,
            m.max_error,
            m.chattering,
            x.q,
            x.qd,
            x.u_f,
            x.iae,
            x.isv,
        ]
        .iter()
        .flat_map(|v| v.iter().map(|x| x.to_bits()))
        .chain(x.xc.iter().map(|x| x.to_bits()))
        .chain(out.diverged_at.map(f64::to_bits))
        .collect()
    }

    /// Every law in the kernel, filtered and not: an unrecorded run takes
    /// the generic kernel, a recorded one the general step; both must give
    /// the same status, metrics and final state bit for bit, through the
    /// 3 s event of the paper's test (10 s, so the phase switch is stepped
    /// by both codes) and for a step beyond the stability bound (run
    /// unchecked; PID-SMC diverges there).
    #[test]
    fn recorded_and_unrecorded_runs_agree_bit_for_bit() {
        for (name, c) in crate::controllers::kernel_laws() {
            agree_bit_for_bit(&name, &c);
        }
    }

    fn agree_bit_for_bit(name: &str, c: &ControllerSpec) {
        let c = c.clone();
        let mut sc = Scenario::paper();
        sc.disturbance.scale = 1.7;
        for (dt, want) in [(1e-4, Some(Status::Ok)), (2e-3, None)] {
            let want = if name == "pid_smc" {
                want.or(Some(Status::Diverged))
            } else {
                want
            };
            let mut plain = SimOptions::new(dt);
            plain.check_stability = false;
            let mut recorded = SimOptions::new(dt);
            recorded.check_stability = false;
            recorded.record_every = 7;
            assert_eq!(Kernel::of(&sc, &c, &plain), Kernel::Lanes);
            assert_eq!(Kernel::of(&sc, &c, &recorded), Kernel::General);
            let a = simulate(&sc, &c, &plain).unwrap();
            let b = simulate(&sc, &c, &recorded).unwrap();
            if let Some(want) = want {
                assert_eq!(a.status, want, "{name} dt = {dt}");
            }
            assert_eq!((a.status, a.steps), (b.status, b.steps), "{name} dt = {dt}");
            assert_eq!(bits(&a), bits(&b), "{name} dt = {dt}");
            assert!(a.recording.is_none() && b.recording.is_some());
        }
    }

    /// Every law in the kernel, on every SIMD level this CPU has: the lane
    /// groups of a batch (two full groups and a partial one, an event
    /// inside the horizon, a sample that diverges under PID-SMC, a
    /// horizon that is not a whole number of blocks) give the same
    /// status, metrics and final state bit for bit as on the baseline, and
    /// as each sample run alone on any level.
    #[test]
    fn every_simd_level_gives_the_same_bits() {
        use crate::simd::{self, Level};
        use crate::sweep::Overrides;
        let _forcing = simd::tests::FORCING.lock().unwrap_or_else(|e| e.into_inner());
        let before = simd::active();
        let mut base = Scenario::paper();
        base.t_final = 0.4;
        let n = 10;
        let paths = ["robot.mass[2]".to_string(), "events.time[0]".to_string()];
        let mut m3: Vec<f64> = (0..n).map(|i| 0.3 + 0.03 * i as f64).collect();
        m3[3] = 1e-3; // too light for dt = 5e-4: PID-SMC diverges
        let ov = Overrides::new(&base, &paths, vec![m3, vec![0.2; n]], n).unwrap();
        let scs: Vec<Scenario> = (0..n).map(|i| ov.scenario(&base, i).unwrap()).collect();
        let mut opts = SimOptions::new(5e-4);
        opts.check_stability = false;
        let levels: Vec<Level> = [Level::Baseline, Level::V3]
            .into_iter()
            .filter(|l| l.available())
            .collect();
        type Out = (Status, usize, Vec<u64>);
        let out = |o: SimOutput| -> Out { (o.status, o.steps, bits(&o)) };
        for (name, c) in crate::controllers::kernel_laws() {
            let batch = |level: Level| -> Vec<Out> {
                simd::force(level).unwrap();
                let mut runs: Vec<Run<'_>> = scs
                    .iter()
                    .map(|sc| {
                        let n_steps = super::super::checked_steps(sc, &c, &opts).unwrap();
                        Run::new(sc, &c, &opts, n_steps).unwrap()
                    })
                    .collect();
                assert!(runs.iter().all(|r| r.kernel == Kernel::Lanes), "{name}");
                let mut signals = runs[0].signals(&scs[0]);
                run_lockstep(&mut runs, &mut signals, None).unwrap();
                runs.into_iter().map(|r| out(r.output())).collect()
            };
            let alone = |level: Level| -> Vec<Out> {
                simd::force(level).unwrap();
                scs.iter()
                    .map(|sc| out(simulate(sc, &c, &opts).unwrap()))
                    .collect()
            };
            let want = batch(Level::Baseline);
            assert_eq!(want[0].0, Status::Ok, "{name}");
            if name == "pid_smc" {
                assert_eq!(want[3].0, Status::Diverged, "{name}");
            }
            for &level in &levels {
                assert_eq!(batch(level), want, "{name} batch on {level}");
                assert_eq!(alone(level), want, "{name} alone on {level}");
            }
        }
        simd::force(before).unwrap();
    }

    /// Voltage limits in the kernel: every law, a batch whose lanes mix
    /// binding limits, a limit on one joint and none (infinite) gives the
    /// same status, metrics and final state bit for bit as each sample
    /// run alone on the general path (recorded), and the limits change
    /// the results.
    #[test]
    fn limited_runs_in_the_kernel_equal_the_general_path_bit_for_bit() {
        let inf = f64::INFINITY;
        let limits = [
            [5.0, 5.0, 5.0],
            [inf, 8.0, inf],
            [inf; 3],
            [3.0, inf, 2.0],
            [6.0; 3],
        ];
        let scs: Vec<Scenario> = limits
            .iter()
            .map(|&u_max| {
                let mut sc = Scenario::paper();
                sc.t_final = 0.3;
                sc.actuator.u_max = u_max;
                sc
            })
            .collect();
        let plain = SimOptions::new(1e-4);
        let mut recorded = SimOptions::new(1e-4);
        recorded.record_every = 50;
        for (name, c) in crate::controllers::kernel_laws() {
            let mut runs: Vec<Run<'_>> = scs
                .iter()
                .map(|sc| {
                    let n_steps = super::super::checked_steps(sc, &c, &plain).unwrap();
                    Run::new(sc, &c, &plain, n_steps).unwrap()
                })
                .collect();
            assert!(runs.iter().all(|r| r.kernel == Kernel::Lanes), "{name}");
            let mut signals = runs[0].signals(&scs[0]);
            run_lockstep(&mut runs, &mut signals, None).unwrap();
            let batch: Vec<SimOutput> = runs.into_iter().map(Run::output).collect();
            for (i, (sc, got)) in scs.iter().zip(&batch).enumerate() {
                assert_eq!(Kernel::of(sc, &c, &recorded), Kernel::General);
                let want = simulate(sc, &c, &recorded).unwrap();
                assert_eq!(
                    (got.status, got.steps),
                    (want.status, want.steps),
                    "{name} sample {i}"
                );
                assert_eq!(bits(got), bits(&want), "{name} sample {i}");
                let alone = simulate(sc, &c, &plain).unwrap();
                assert_eq!(bits(&alone), bits(&want), "{name} sample {i} alone");
                let r = want.recording.as_ref().unwrap();
                for u in &r.u {
                    for j in 0..3 {
                        assert!(u[j].abs() <= limits[i][j], "{name} sample {i}");
                    }
                }
            }
            // The 3 V limit binds: it changes the run.
            assert_ne!(bits(&batch[3]), bits(&batch[2]), "{name}");
        }
    }

    #[test]
    fn kernel_rule() {
        let sc = Scenario::paper();
        let opts = SimOptions::new(1e-4);
        let mut measured = sc.clone();
        measured.measurement.mode = Mode::Measured;
        let mut recorded = SimOptions::new(1e-4);
        recorded.record_every = 1;
        for (name, c) in crate::controllers::kernel_laws() {
            assert_eq!(Kernel::of(&sc, &c, &opts), Kernel::Lanes, "{name}");
            assert_eq!(Kernel::of(&measured, &c, &opts), Kernel::General, "{name}");
            assert_eq!(Kernel::of(&sc, &c, &recorded), Kernel::General, "{name}");
            let mut limited = sc.clone();
            limited.actuator.u_max = [12.0, f64::INFINITY, f64::INFINITY];
            assert_eq!(Kernel::of(&limited, &c, &opts), Kernel::Lanes, "{name}");
        }
        let open = ControllerSpec::by_name("open_loop").unwrap();
        assert_eq!(Kernel::of(&sc, &open, &opts), Kernel::General);
    }
}
