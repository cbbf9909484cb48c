//! Batches of parameter samples, run in parallel with rayon.
//!
//! Each sample is the base scenario with some parameter paths overridden.
//! Paths are resolved once per batch; a sample whose values are invalid or
//! whose step is unstable is reported in its row, and the others run.
//! Rows come back in sample order and do not depend on the thread count.

use rayon::prelude::*;

use crate::closed_loop::{simulate, SimOptions, Status};
use crate::controllers::ControllerSpec;
use crate::error::{Error, Result};
use crate::metrics::Metrics;
use crate::params::{ParamRef, Params};
use crate::scenario::Scenario;

/// Parameter overrides of a batch: one column per path, each holding
/// `n_samples * len(path)` values (sample-major).
#[derive(Debug, Clone)]
pub struct Overrides {
    refs: Vec<ParamRef>,
    columns: Vec<Vec<f64>>,
    n_samples: usize,
}

impl Overrides {
    /// Resolve the paths against `base` and check the column lengths.
    pub fn new(base: &Scenario, paths: &[String], columns: Vec<Vec<f64>>, n_samples: usize) -> Result<Self> {
        if paths.len() != columns.len() {
            return Err(Error::Shape {
                path: "columns".into(),
                expected: format!("{} column(s), one per path", paths.len()),
                got: columns.len().to_string(),
            });
        }
        let refs = paths
            .iter()
            .map(|p| base.resolve(p))
            .collect::<Result<Vec<_>>>()?;
        for (r, c) in refs.iter().zip(&columns) {
            if c.len() != n_samples * r.len {
                return Err(Error::Shape {
                    path: r.path.clone(),
                    expected: format!(
                        "{} value(s) ({} samples x {})",
                        n_samples * r.len,
                        n_samples,
                        r.len
                    ),
                    got: c.len().to_string(),
                });
            }
        }
        Ok(Self {
            refs,
            columns,
            n_samples,
        })
    }

    /// Number of samples.
    pub fn n_samples(&self) -> usize {
        self.n_samples
    }

    /// The scenario of sample `i`, validated.
    pub fn scenario(&self, base: &Scenario, i: usize) -> Result<Scenario> {
        let mut sc = base.clone();
        for (r, c) in self.refs.iter().zip(&self.columns) {
            sc.apply(r, &c[i * r.len..(i + 1) * r.len])?;
        }
        sc.validate()?;
        Ok(sc)
    }
}

/// The first invalid sample of a batch (lowest index, so the report does
/// not depend on the thread count).
#[derive(Debug, Clone, PartialEq)]
pub struct SampleError {
    /// Index of the sample in the batch.
    pub sample: usize,
    /// What is wrong with it.
    pub error: Error,
}

/// Check every sample before any work starts: values in range, event times
/// on the step grid, and `dt` inside each sample's stability bound.
pub fn validate_batch(
    base: &Scenario,
    controller: &ControllerSpec,
    overrides: &Overrides,
    dt: f64,
) -> std::result::Result<(), SampleError> {
    controller
        .validate()
        .map_err(|error| SampleError { sample: 0, error })?;
    let bad = (0..overrides.n_samples())
        .into_par_iter()
        .filter_map(|i| {
            let check = overrides.scenario(base, i).and_then(|sc| {
                sc.check_grid(dt)?;
                crate::stability::check_step(&sc, controller, dt).map(|_| ())
            });
            check.err().map(|error| SampleError { sample: i, error })
        })
        .min_by_key(|e| e.sample);
    match bad {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// One result row.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Finished, diverged, or `Err` if the sample was invalid.
    pub outcome: std::result::Result<Status, Error>,
    /// The indices (NaN unless finished).
    pub metrics: Metrics,
}

/// Run every sample of `overrides` under `controller`, in parallel on the
/// current rayon pool. Metrics only: O(1) memory per sample beyond its row.
/// Each sample is checked again (cheaply) and an invalid one is reported in
/// its row; with `check_stability` the step bound is checked per sample
/// (pass false after [`validate_batch`]).
pub fn run_batch(
    base: &Scenario,
    controller: &ControllerSpec,
    overrides: &Overrides,
    dt: f64,
    check_stability: bool,
    interrupt: Option<&(dyn Fn() -> bool + Sync)>,
) -> Vec<Row> {
    run_batch_seeded(base, controller, overrides, dt, check_stability, interrupt, 0, 0)
}

/// [`run_batch`] with the measurement-noise seed and the global index of
/// the batch's first sample: sample `i` draws its noise from the stream
/// `first_index + i` of `seed`, so the split into batches does not matter.
#[allow(clippy::too_many_arguments)]
pub fn run_batch_seeded(
    base: &Scenario,
    controller: &ControllerSpec,
    overrides: &Overrides,
    dt: f64,
    check_stability: bool,
    interrupt: Option<&(dyn Fn() -> bool + Sync)>,
    seed: u64,
    first_index: u64,
) -> Vec<Row> {
    (0..overrides.n_samples())
        .into_par_iter()
        .map(|i| {
            let res = overrides.scenario(base, i).and_then(|sc| {
                let mut opts = SimOptions::new(dt);
                opts.interrupt = interrupt;
                opts.check_stability = check_stability;
                opts.seed = seed;
                opts.stream = first_index + i as u64;
                simulate(&sc, controller, &opts)
            });
            match res {
                Ok(out) => Row {
                    outcome: Ok(out.status),
                    metrics: out.metrics,
                },
                Err(e) => Row {
                    outcome: Err(e),
                    metrics: Metrics::nan(),
                },
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thread_count_does_not_change_results() {
        let mut base = Scenario::paper();
        base.t_final = 0.05;
        let n = 12;
        let masses: Vec<f64> = (0..n).map(|i| 0.5 + 0.1 * i as f64).collect();
        let ov = Overrides::new(&base, &["robot.mass[0]".to_string()], vec![masses], n).unwrap();
        let c = ControllerSpec::by_name("pid_smc").unwrap();
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| run_batch(&base, &c, &ov, 1e-4, true, None))
        };
        let (a, b) = (run(1), run(2));
        assert_eq!(a, b);
        assert!(a.iter().all(|r| r.outcome == Ok(Status::Ok)));
    }

    #[test]
    fn invalid_sample_reported_before_work() {
        let base = Scenario::paper();
        let ov = Overrides::new(
            &base,
            &["robot.mass[1]".to_string()],
            vec![vec![1.0, -2.0, 0.5, -1.0]],
            4,
        )
        .unwrap();
        let c = ControllerSpec::by_name("smc").unwrap();
        let err = validate_batch(&base, &c, &ov, 1e-4).unwrap_err();
        assert_eq!(err.sample, 1);
        assert_eq!(err.error.path(), Some("robot.mass[1]"));
        let wrong_len = Overrides::new(&base, &["robot.mass[1]".to_string()], vec![vec![1.0; 3]], 4);
        assert!(matches!(wrong_len, Err(Error::Shape { .. })));
    }
}
