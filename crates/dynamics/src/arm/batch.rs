//! Batches of parameter samples of an [`ArmScenario`], in parallel with
//! rayon, as [`crate::sweep`] does for the SCARA: rows in sample order,
//! independent of the thread count, an invalid sample reported in its row.

use rayon::prelude::*;

use super::laws::ArmLaw;
use super::run::simulate_arm;
use super::scenario::ArmScenario;
use crate::closed_loop::{SimOptions, Status};
use crate::controllers::ControllerSpec;
use crate::error::{Error, Result};
use crate::params::Params;
use crate::sweep::{Overrides, SampleError};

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

/// Run every sample under `controller` on the current rayon pool, metrics
/// only; `interrupt` is polled before each sample and inside the runs. In
/// measured mode sample `i` draws its noise from the stream `first_index +
/// i` of `seed` (as [`crate::sweep::run_batch_seeded`]).
#[allow(clippy::too_many_arguments)]
pub fn run_arm_batch(
    base: &ArmScenario,
    controller: &ControllerSpec,
    overrides: &Overrides,
    dt: f64,
    check_stability: bool,
    interrupt: Option<&(dyn Fn() -> bool + Sync)>,
    seed: u64,
    first_index: u64,
) -> Vec<ArmRow> {
    let n = base.dof();
    (0..overrides.n_samples())
        .into_par_iter()
        .map(|i| {
            if interrupt.is_some_and(|stop| stop()) {
                return ArmRow::failed(Error::Interrupted, n);
            }
            let run = |sc: ArmScenario| -> Result<ArmRow> {
                let mut opts = SimOptions::new(dt);
                opts.check_stability = check_stability;
                opts.interrupt = interrupt;
                opts.seed = seed;
                opts.stream = first_index + i as u64;
                let out = simulate_arm(&sc, controller, &opts)?;
                Ok(ArmRow {
                    status: out.status,
                    diverged_at: out.diverged_at,
                    error: None,
                    metrics: [out.iae, out.isv, out.max_error, out.chattering],
                })
            };
            overrides
                .scenario(base, i)
                .and_then(run)
                .unwrap_or_else(|e| ArmRow::failed(e, n))
        })
        .collect()
}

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
            pool.install(|| run_arm_batch(&base, &c, &ov, 1e-4, true, None, 0, 0))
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
