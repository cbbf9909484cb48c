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
pub fn run_batch(
    base: &Scenario,
    controller: &ControllerSpec,
    overrides: &Overrides,
    dt: f64,
    interrupt: Option<&(dyn Fn() -> bool + Sync)>,
) -> Vec<Row> {
    (0..overrides.n_samples())
        .into_par_iter()
        .map(|i| {
            let res = overrides.scenario(base, i).and_then(|sc| {
                let mut opts = SimOptions::new(dt);
                opts.interrupt = interrupt;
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
                .install(|| run_batch(&base, &c, &ov, 1e-4, None))
        };
        let (a, b) = (run(1), run(2));
        assert_eq!(a, b);
        assert!(a.iter().all(|r| r.outcome == Ok(Status::Ok)));
    }
}
