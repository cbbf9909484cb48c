//! Batches of parameter samples of an [`ArmScenario`], in parallel with
//! rayon, as [`crate::sweep`] does for the SCARA: rows in sample order,
//! independent of the thread count, an invalid sample reported in its row.

use rayon::prelude::*;

use super::lanes::simulate_lanes;
use super::laws::ArmLaw;
use super::run::{simulate_arm, ArmOutput};
use super::scenario::ArmScenario;
use crate::closed_loop::{SimOptions, Status};
use crate::controllers::ControllerSpec;
use crate::error::{Error, Result};
use crate::measurement::Mode;
use crate::params::Params;
use crate::real::LANES;
use crate::sweep::{BatchOptions, Overrides, SampleError};

/// One result row: as [`crate::sweep::Row`], the metrics one value per
/// joint.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmRow {
    /// `Ok`, `Diverged`, `Invalid` (`error` says why) or `Interrupted`.
    pub status: Status,
    /// When the run diverged, s.
    pub diverged_at: Option<f64>,
    /// Why the sample was refused or not finished.
    pub error: Option<Error>,
    /// IAE, ISV, max |e| and chattering, each (n,) (NaN unless finished).
    pub metrics: [Vec<f64>; 4],
}

impl ArmRow {
    fn failed(error: Error, n: usize) -> Self {
        Self {
            status: if error == Error::Interrupted {
                Status::Interrupted
            } else {
                Status::Invalid
            },
            diverged_at: None,
            error: Some(error),
            metrics: std::array::from_fn(|_| vec![f64::NAN; n]),
        }
    }
}

/// Check every sample before any work: values, event grid, step bound.
pub fn validate_arm_batch(
    base: &ArmScenario,
    controller: &ControllerSpec,
    overrides: &Overrides,
    dt: f64,
    interrupt: Option<&(dyn Fn() -> bool + Sync)>,
) -> std::result::Result<(), SampleError> {
    let fail0 = |error| SampleError { sample: 0, error };
    controller.validate().map_err(fail0)?;
    let law = ArmLaw::from_spec(controller, base.dof()).map_err(fail0)?;
    crate::sweep::first_bad_sample(overrides.n_samples(), interrupt, |i| {
        let sc = overrides.scenario(base, i)?;
        sc.check_grid(dt)?;
        super::stability::check_step(&sc, &law, dt)
    })
}

/// Run every sample under `controller` with `opts` on the current rayon
/// pool, metrics only; the interrupt is polled before each sample and
/// inside the runs. In measured mode sample `i` draws its noise from the
/// stream `first_index + i` of the seed (as [`crate::sweep::run_batch`]).
pub fn run_arm_batch(
    base: &ArmScenario,
    controller: &ControllerSpec,
    overrides: &Overrides,
    opts: &BatchOptions<'_>,
) -> Vec<ArmRow> {
    let BatchOptions {
        dt,
        check_stability,
        interrupt,
        seed,
        first_index,
    } = *opts;
    let n = base.dof();
    let options = |stream: u64| {
        let mut opts = SimOptions::new(dt);
        opts.check_stability = check_stability;
        opts.interrupt = interrupt;
        opts.seed = seed;
        opts.stream = stream;
        opts
    };
    let row = |out: Result<ArmOutput>| match out {
        Ok(out) => ArmRow {
            status: out.status,
            diverged_at: out.diverged_at,
            error: None,
            metrics: [out.iae, out.isv, out.max_error, out.chattering],
        },
        Err(e) => ArmRow::failed(e, n),
    };
    let n_samples = overrides.n_samples();
    if matches!(controller, ControllerSpec::PidSmc(_)) && base.measurement.mode == Mode::Ideal {
        // PID-SMC in ideal mode: tasks of consecutive samples, each stepped
        // in SIMD lane groups in lockstep (sharing the signals' evaluation),
        // each lane bit for bit its sample run alone whatever the task.
        let size = task_size(n_samples, rayon::current_num_threads());
        let tasks: Vec<usize> = (0..n_samples.div_ceil(size)).collect();
        return tasks
            .into_par_iter()
            .flat_map_iter(|g| {
                let idx: Vec<usize> = (g * size..((g + 1) * size).min(n_samples)).collect();
                let mut rows: Vec<Option<ArmRow>> = vec![None; idx.len()];
                let mut todo = Vec::with_capacity(idx.len());
                let mut scs = Vec::with_capacity(idx.len());
                for (k, &i) in idx.iter().enumerate() {
                    if interrupt.is_some_and(|stop| stop()) {
                        rows[k] = Some(ArmRow::failed(Error::Interrupted, n));
                        continue;
                    }
                    match overrides.scenario(base, i) {
                        Ok(sc) if sc.measurement.mode == Mode::Ideal => {
                            todo.push(k);
                            scs.push(sc);
                        }
                        // A sample switched to measured mode runs alone on its
                        // own noise stream.
                        Ok(sc) => {
                            let opts = options(first_index + i as u64);
                            rows[k] = Some(row(simulate_arm(&sc, controller, &opts)));
                        }
                        Err(e) => rows[k] = Some(ArmRow::failed(e, n)),
                    }
                }
                if !scs.is_empty() {
                    // (An ideal run draws no noise: the stream is unused.)
                    let opts = options(first_index + idx[0] as u64);
                    for (k, out) in todo.into_iter().zip(simulate_lanes(&scs, controller, &opts)) {
                        rows[k] = Some(row(out));
                    }
                }
                rows.into_iter().map(|r| r.expect("every row filled"))
            })
            .collect();
    }
    (0..n_samples)
        .into_par_iter()
        .map(|i| {
            if interrupt.is_some_and(|stop| stop()) {
                return ArmRow::failed(Error::Interrupted, n);
            }
            let opts = options(first_index + i as u64);
            overrides
                .scenario(base, i)
                .and_then(|sc| simulate_arm(&sc, controller, &opts))
                .map_or_else(|e| ArmRow::failed(e, n), |out| row(Ok(out)))
        })
        .collect()
}

/// Samples per task of a lane batch of `n_samples` on `threads`: whole
/// lane groups, a task per thread while that is at most
/// [`MAX_TASK_GROUPS`] groups (the more groups a task holds, the more
/// share each step's signals; the cap keeps the tasks many in a large
/// batch, for the balance between threads).
fn task_size(n_samples: usize, threads: usize) -> usize {
    let groups = n_samples.div_ceil(LANES);
    let per_task = groups.div_ceil(threads.max(1)).clamp(1, MAX_TASK_GROUPS);
    per_task * LANES
}

/// The most lane groups in one task of [`run_arm_batch`].
const MAX_TASK_GROUPS: usize = 16;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::multibody::library;

    /// Rows equal single runs bit for bit whatever the thread count, and an
    /// invalid sample is reported in its row while the others run.
    #[test]
    fn rows_equal_single_runs_at_any_thread_count() {
        let mut base = ArmScenario::standard(&library::by_name("planar_2r").unwrap());
        base.t_final = 0.5;
        let c = ControllerSpec::by_name("smc").unwrap();
        let masses: Vec<f64> = (0..7).map(|i| 0.8 + 0.05 * i as f64).collect();
        let mut col = masses.clone();
        col[3] = -1.0;
        let ov = Overrides::new(&base, &["robot.mass[1]".into()], vec![col], 7).unwrap();
        let rows = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| run_arm_batch(&base, &c, &ov, &BatchOptions::new(1e-4)))
        };
        let (one, three) = (rows(1), rows(3));
        // (Debug text: the invalid row's NaN metrics are not == themselves.)
        assert_eq!(format!("{one:?}"), format!("{three:?}"));
        for (i, row) in one.iter().enumerate() {
            if i == 3 {
                assert_eq!(row.status, Status::Invalid);
                assert!(row.error.as_ref().unwrap().to_string().contains("robot.mass[1]"));
                continue;
            }
            let mut sc = base.clone();
            sc.set("robot.mass[1]", &[masses[i]]).unwrap();
            let alone = simulate_arm(&sc, &c, &SimOptions::new(1e-4)).unwrap();
            assert_eq!(row.metrics[0], alone.iae, "sample {i}");
            assert_eq!(row.metrics[1], alone.isv, "sample {i}");
        }
        let err = validate_arm_batch(&base, &c, &ov, 1e-4, None).unwrap_err();
        assert_eq!(err.sample, 3);
    }

    /// The Panda's standard test cut to `t_final`, its payload event at
    /// `event` and the max-error window from `settle`.
    fn short_panda(t_final: f64, event: f64, settle: f64) -> ArmScenario {
        let mut sc = ArmScenario::standard(&library::by_name("panda").unwrap());
        sc.t_final = t_final;
        sc.events.time = vec![event];
        sc.settle_time = settle;
        sc
    }

    /// The columns `initial.q[3]` and `initial.qd[3]` of `n` samples:
    /// sample `bad` starts next to the runaway bound `|q| = 1e4`, moving
    /// towards it (it runs away); the others start as `base`.
    fn runaway_start(base: &ArmScenario, n: usize, bad: usize) -> (Vec<f64>, Vec<f64>) {
        let q0 = (0..n).map(|i| if i == bad { 9999.9 } else { base.initial_q[3] });
        let qd0 = (0..n).map(|i| if i == bad { 1e4 } else { 0.0 });
        (q0.collect(), qd0.collect())
    }

    /// The Panda under PID-SMC in lanes: rows equal the samples run alone
    /// bit for bit (metrics and status) at 1 and 3 threads, with an invalid
    /// sample, a partial last group, per-sample references (not shared
    /// across the lanes) and a lane that runs away while the others finish.
    #[test]
    fn panda_lanes_equal_single_runs_bit_for_bit() {
        let base = short_panda(0.05, 0.02, 0.01);
        let c = ControllerSpec::by_name("pid_smc").unwrap();
        let n_samples = 11;
        let mass: Vec<f64> = (0..n_samples).map(|i| 2.0 + 0.1 * i as f64).collect();
        let mut mass_col = mass.clone();
        mass_col[5] = -1.0; // invalid
        let phase: Vec<f64> = (0..n_samples).map(|i| if i >= 8 { 0.3 } else { 0.0 }).collect();
        let (q0, qd0) = runaway_start(&base, n_samples, 2);
        let paths = [
            "robot.mass[3]".to_string(),
            "trajectory.phase[2]".into(),
            "initial.q[3]".into(),
            "initial.qd[3]".into(),
        ];
        let cols = vec![mass_col, phase.clone(), q0.clone(), qd0.clone()];
        let ov = Overrides::new(&base, &paths, cols, n_samples).unwrap();
        let rows = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| run_arm_batch(&base, &c, &ov, &BatchOptions::new(1e-4).with_check(false)))
        };
        let (one, three) = (rows(1), rows(3));
        assert_eq!(format!("{one:?}"), format!("{three:?}"));
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let mut diverged = 0;
        for (i, row) in one.iter().enumerate() {
            if i == 5 {
                assert_eq!(row.status, Status::Invalid);
                continue;
            }
            let mut sc = base.clone();
            sc.set("robot.mass[3]", &[mass[i]]).unwrap();
            sc.set("trajectory.phase[2]", &[phase[i]]).unwrap();
            sc.set("initial.q[3]", &[q0[i]]).unwrap();
            sc.set("initial.qd[3]", &[qd0[i]]).unwrap();
            let mut opts = SimOptions::new(1e-4);
            opts.check_stability = false;
            let alone = simulate_arm(&sc, &c, &opts).unwrap();
            assert_eq!(row.status, alone.status, "sample {i}");
            assert_eq!(row.diverged_at, alone.diverged_at, "sample {i}");
            if alone.status == Status::Diverged {
                diverged += 1;
                continue;
            }
            let metrics = [&alone.iae, &alone.isv, &alone.max_error, &alone.chattering];
            for (got, want) in row.metrics.iter().zip(metrics) {
                assert_eq!(bits(got), bits(want), "sample {i}");
            }
        }
        assert_eq!(diverged, 1, "sample 2 should run away");
    }

    /// The Panda's lane groups give the same bits on every SIMD level
    /// (the level forced; `crate::simd`), and those of the samples run
    /// alone: metrics, status and divergence time, with a partial last
    /// group and a lane that runs away.
    #[test]
    fn panda_lanes_same_bits_on_every_simd_level() {
        use crate::simd::{self, Level};
        let _forcing = simd::tests::FORCING.lock().unwrap_or_else(|e| e.into_inner());
        let before = simd::active();
        let base = short_panda(0.03, 0.01, 0.005);
        let c = ControllerSpec::by_name("pid_smc").unwrap();
        let n_samples = 6;
        let mass: Vec<f64> = (0..n_samples).map(|i| 2.0 + 0.15 * i as f64).collect();
        let (q0, qd0) = runaway_start(&base, n_samples, 1);
        let paths = [
            "robot.mass[3]".to_string(),
            "initial.q[3]".into(),
            "initial.qd[3]".into(),
        ];
        let ov = Overrides::new(&base, &paths, vec![mass, q0, qd0], n_samples).unwrap();
        type Out = (Status, Option<u64>, Vec<Vec<u64>>);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let rows = |level: Level| -> Vec<Out> {
            simd::force(level).unwrap();
            let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
            pool.install(|| run_arm_batch(&base, &c, &ov, &BatchOptions::new(1e-4).with_check(false)))
                .iter()
                .map(|r| {
                    let m = r.metrics.iter().map(|v| bits(v)).collect();
                    (r.status, r.diverged_at.map(f64::to_bits), m)
                })
                .collect()
        };
        let mut opts = SimOptions::new(1e-4);
        opts.check_stability = false;
        // The lone runs on a level too (the tree kernel is dispatched:
        // its fused multiply-adds are libm's `fma` on the baseline).
        let alone_on = |level: Level| -> Vec<Out> {
            simd::force(level).unwrap();
            (0..n_samples)
                .map(|i| {
                    let o = simulate_arm(&ov.scenario(&base, i).unwrap(), &c, &opts).unwrap();
                    let m = [&o.iae, &o.isv, &o.max_error, &o.chattering];
                    (
                        o.status,
                        o.diverged_at.map(f64::to_bits),
                        m.iter().map(|v| bits(v)).collect(),
                    )
                })
                .collect()
        };
        let alone = alone_on(before);
        assert_eq!(alone[1].0, Status::Diverged);
        assert_eq!(alone[0].0, Status::Ok);
        for level in [Level::Baseline, Level::V3] {
            if !level.available() {
                continue;
            }
            assert_eq!(alone_on(level), alone, "lone runs on {level}");
            let got = rows(level);
            for (i, (g, a)) in got.iter().zip(&alone).enumerate() {
                assert_eq!(g.0, a.0, "sample {i} on {level}");
                assert_eq!(g.1, a.1, "sample {i} on {level}");
                if a.0 == Status::Ok {
                    assert_eq!(g.2, a.2, "sample {i} on {level}");
                }
            }
        }
        simd::force(before).unwrap();
    }

    /// JSON gives the scenario back exactly (library robots, a changed
    /// path, an infinite and a finite voltage limit).
    #[test]
    fn json_round_trip_is_exact() {
        for robot in library::NAMES {
            let mut sc = ArmScenario::standard(&library::by_name(robot).unwrap());
            sc.set("actuator.u_max[0]", &[12.5]).unwrap();
            let back = ArmScenario::from_json(&sc.to_json()).unwrap();
            assert_eq!(back, sc, "{robot}");
        }
        assert!(ArmScenario::from_json("{}").is_err());
    }
}
