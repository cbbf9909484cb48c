//! Batches of parameter samples, run in parallel with rayon.
//!
//! Each sample is the base scenario with some parameter paths overridden.
//! Paths are resolved once per batch; a sample whose values are invalid or
//! whose step is unstable is reported in its row, and the others run.
//! Rows come back in sample order and do not depend on the thread count.

use rayon::prelude::*;

use crate::closed_loop::{checked_steps, run_lockstep, Run, SimOptions, SimOutput, Status};
use crate::controllers::ControllerSpec;
use crate::error::{Error, Expected, Got, Result};
use crate::metrics::Metrics;
use crate::params::{ParamRef, Params};
use crate::real::LANES;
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
    pub fn new<P: Params>(
        base: &P,
        paths: &[String],
        columns: Vec<Vec<f64>>,
        n_samples: usize,
    ) -> Result<Self> {
        if paths.len() != columns.len() {
            return Err(Error::Shape {
                path: "columns".into(),
                expected: Expected::Columns(paths.len()),
                got: Got::Count(columns.len()),
            });
        }
        let refs = paths
            .iter()
            .map(|p| base.resolve(p))
            .collect::<Result<Vec<_>>>()?;
        // Two columns writing one element: the last would silently win and
        // the table would show the other's value.
        for (j, r) in refs.iter().enumerate() {
            if let Some(other) = refs[..j].iter().find(|o| o.overlaps(r)) {
                return Err(Error::Overlap {
                    path: r.path.clone(),
                    other: other.path.clone(),
                });
            }
        }
        for (r, c) in refs.iter().zip(&columns) {
            if c.len() != n_samples * r.len {
                return Err(Error::Shape {
                    path: r.path.clone(),
                    expected: Expected::SampleValues {
                        samples: n_samples,
                        per: r.len,
                    },
                    got: Got::Count(c.len()),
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
    pub fn scenario<P: Params>(&self, base: &P, i: usize) -> Result<P> {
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
/// on the step grid, and `dt` inside each sample's stability bound (some
/// milliseconds per sample). `interrupt` is polled before each sample; once
/// it returns true the remaining samples are skipped and the error is
/// [`Error::Interrupted`] (at the lowest skipped index).
pub fn validate_batch(
    base: &Scenario,
    controller: &ControllerSpec,
    overrides: &Overrides,
    dt: f64,
    interrupt: Option<&(dyn Fn() -> bool + Sync)>,
) -> std::result::Result<(), SampleError> {
    controller
        .validate()
        .map_err(|error| SampleError { sample: 0, error })?;
    first_bad_sample(overrides.n_samples(), interrupt, |i| {
        let sc = overrides.scenario(base, i)?;
        sc.check_grid(dt)?;
        crate::stability::check_step(&sc, controller, dt)
    })
}

/// The lowest sample whose `check` fails, checked in parallel (so the
/// report does not depend on the thread count); `interrupt` is polled
/// before each sample, and a skipped one is [`Error::Interrupted`].
/// Shared by the SCARA's and the general path's validation.
pub(crate) fn first_bad_sample(
    n: usize,
    interrupt: Option<&(dyn Fn() -> bool + Sync)>,
    check: impl Fn(usize) -> Result<()> + Sync,
) -> std::result::Result<(), SampleError> {
    let bad = (0..n)
        .into_par_iter()
        .filter_map(|i| {
            if interrupt.is_some_and(|stop| stop()) {
                return Some(SampleError {
                    sample: i,
                    error: Error::Interrupted,
                });
            }
            check(i).err().map(|error| SampleError { sample: i, error })
        })
        .min_by_key(|e| e.sample);
    bad.map_or(Ok(()), Err)
}

/// One result row.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// [`Status::Ok`], [`Status::Diverged`], [`Status::Invalid`] (the
    /// sample was refused: `error` says why) or [`Status::Interrupted`].
    pub status: Status,
    /// Time at which the run diverged, s (`None` unless diverged).
    pub diverged_at: Option<f64>,
    /// Why the sample was refused or not finished (`None` if it ran).
    pub error: Option<Error>,
    /// The indices (NaN unless finished).
    pub metrics: Metrics,
}

/// How a batch runs ([`run_batch`], [`crate::arm::run_arm_batch`]): the
/// step, the per-sample step-size check, the interrupt and the
/// measurement-noise streams.
#[derive(Clone, Copy)]
pub struct BatchOptions<'a> {
    /// RK4 step, s.
    pub dt: f64,
    /// Check each sample's step bound (default true; pass false after
    /// [`validate_batch`], which checked it).
    pub check_stability: bool,
    /// Polled before each block of samples and inside the runs (every 8192
    /// RK4 steps); once it returns true the rows not finished are
    /// `Err(Error::Interrupted)` and every finished row is kept.
    pub interrupt: Option<&'a (dyn Fn() -> bool + Sync)>,
    /// Seed of the measurement noise (measured mode only).
    pub seed: u64,
    /// The global index of the batch's first sample: sample `i` draws its
    /// noise from the stream `first_index + i` of `seed`, so the split of
    /// a sweep into batches does not matter.
    pub first_index: u64,
}

impl<'a> BatchOptions<'a> {
    /// Step `dt`, the step-size check on, no interrupt, seed 0 from
    /// sample 0.
    pub fn new(dt: f64) -> Self {
        Self {
            dt,
            check_stability: true,
            interrupt: None,
            seed: 0,
            first_index: 0,
        }
    }

    /// With the per-sample step-size check on or off.
    pub fn with_check(self, check_stability: bool) -> Self {
        Self {
            check_stability,
            ..self
        }
    }

    /// Polling `interrupt`.
    pub fn with_interrupt(self, interrupt: &'a (dyn Fn() -> bool + Sync)) -> Self {
        Self {
            interrupt: Some(interrupt),
            ..self
        }
    }

    /// With the noise of `seed`, from the stream `first_index`.
    pub fn with_noise(self, seed: u64, first_index: u64) -> Self {
        Self {
            seed,
            first_index,
            ..self
        }
    }
}

impl std::fmt::Debug for BatchOptions<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BatchOptions")
            .field("dt", &self.dt)
            .field("check_stability", &self.check_stability)
            .field("interrupt", &self.interrupt.is_some())
            .field("seed", &self.seed)
            .field("first_index", &self.first_index)
            .finish()
    }
}

/// Run every sample of `overrides` under `controller` with `opts`, in
/// parallel on the current rayon pool. Metrics only: O(1) memory per
/// sample beyond its row. Each sample is checked again (cheaply) and an
/// invalid one is reported in its row.
pub fn run_batch(
    base: &Scenario,
    controller: &ControllerSpec,
    overrides: &Overrides,
    opts: &BatchOptions<'_>,
) -> Vec<Row> {
    let n = overrides.n_samples();
    let block = block_size(n, rayon::current_num_threads());
    let job = Job {
        base,
        controller,
        controller_ok: controller.validate_scara(),
        overrides,
        opts: *opts,
    };
    (0..n.div_ceil(block))
        .into_par_iter()
        .flat_map_iter(|b| job.block(b * block..((b + 1) * block).min(n)))
        .collect()
}

/// Most samples stepped in lockstep by one thread, sharing one generator
/// of the reference and disturbance. Each lane group steps a whole block
/// of 64 steps on its own (`closed_loop::lockstep`), so only that block's
/// signals (18 KB) are shared across the groups in cache; 16 samples per
/// block made the signals 7 % of a PID-SMC sample-step (64: 2 %).
pub const LOCKSTEP_BLOCK: usize = 64;

/// Samples per block of a batch of `n` on `threads` threads: small enough
/// to keep every thread busy (two blocks per thread, one on one thread),
/// large enough to share the time signals, and whole lane groups (a block
/// of 2 would step a half-empty group of 4). The block size does not
/// change any result.
fn block_size(n: usize, threads: usize) -> usize {
    let per_thread = match threads {
        0 | 1 => n,
        t => n / (2 * t),
    };
    per_thread.next_multiple_of(LANES).clamp(LANES, LOCKSTEP_BLOCK)
}

struct Job<'a> {
    base: &'a Scenario,
    controller: &'a ControllerSpec,
    /// `controller.validate_scara()`, once for the batch (an invalid controller
    /// fails every row).
    controller_ok: Result<()>,
    overrides: &'a Overrides,
    opts: BatchOptions<'a>,
}

impl Job<'_> {
    /// Rows of the samples in `range`: invalid samples are reported in
    /// their rows; the valid ones run in lockstep, one group per distinct
    /// set of time signals (a sweep that overrides no trajectory or
    /// disturbance parameter but the scale has one group).
    fn block(&self, range: std::ops::Range<usize>) -> Vec<Row> {
        let start = range.start;
        if self.opts.interrupt.is_some_and(|stop| stop()) {
            return range.map(|_| Row::failed(Error::Interrupted)).collect();
        }
        let mut rows: Vec<Option<Row>> = vec![None; range.len()];
        let scenarios: Vec<Result<Scenario>> = range
            .clone()
            .map(|i| {
                self.controller_ok.clone()?;
                self.overrides.scenario(self.base, i)
            })
            .collect();
        let mut runs = Vec::new();
        for (i, sc) in range.zip(&scenarios) {
            let mut opts = SimOptions::new(self.opts.dt);
            opts.check_stability = self.opts.check_stability;
            opts.seed = self.opts.seed;
            opts.stream = self.opts.first_index + i as u64;
            let prepared = sc.as_ref().map_err(Clone::clone).and_then(|sc| {
                let n_steps = checked_steps(sc, self.controller, &opts)?;
                let run = Run::new(sc, self.controller, &opts, n_steps)?;
                Ok((i, run.signal_key(sc), run, sc))
            });
            match prepared {
                Ok(p) => runs.push(p),
                Err(e) => rows[i - start] = Some(Row::failed(e)),
            }
        }
        while let Some(first) = runs.first() {
            let key = first.1.clone();
            let mut signals = first.2.signals(first.3);
            let (group, rest): (Vec<_>, Vec<_>) = runs.into_iter().partition(|r| r.1 == key);
            runs = rest;
            let (index, mut group_runs): (Vec<usize>, Vec<Run>) =
                group.into_iter().map(|(i, _, run, _)| (i, run)).unzip();
            let done = run_lockstep(&mut group_runs, &mut signals, self.opts.interrupt);
            for (i, run) in index.into_iter().zip(group_runs) {
                rows[i - start] = Some(match &done {
                    Ok(()) => {
                        let out = run.output();
                        Row::from_output(out)
                    }
                    Err(e) => Row::failed(e.clone()),
                });
            }
        }
        rows.into_iter()
            .map(|r| r.expect("every sample of the block has a row"))
            .collect()
    }
}

impl Row {
    /// The row of a sample that ran.
    fn from_output(out: SimOutput) -> Self {
        Row {
            status: out.status,
            diverged_at: out.diverged_at,
            error: None,
            metrics: out.metrics,
        }
    }

    /// The row of a sample refused (or stopped) by `error`.
    fn failed(error: Error) -> Self {
        Row {
            status: match error {
                Error::Interrupted => Status::Interrupted,
                _ => Status::Invalid,
            },
            diverged_at: None,
            error: Some(error),
            metrics: Metrics::nan(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_loop::simulate;

    /// The thread count changes the block partition (130 samples: blocks
    /// of 64, 24 and 8 at 1, 3 and 8 threads, the last block of each
    /// ragged), and the rows must not change: ideal runs, and measured runs
    /// whose noise streams are fixed by the sample's index alone.
    #[test]
    fn block_partition_does_not_change_results() {
        let n = 130;
        let threads = [1, 3, 8];
        let blocks = threads.map(|t| block_size(n, t));
        assert_eq!(blocks, [64, 24, 8]);
        assert!(blocks.iter().all(|b| n % b != 0));
        let mut ideal = Scenario::paper();
        ideal.t_final = 0.05;
        let mut measured = ideal.clone();
        measured.measurement.mode = crate::measurement::Mode::Measured;
        measured.measurement.noise_std = [1e-3, 2e-3, 1e-3];
        measured.measurement.sample_time = 5e-4;
        let masses: Vec<f64> = (0..n).map(|i| 0.5 + 0.01 * i as f64).collect();
        for (base, name) in [(&ideal, "pid_smc"), (&ideal, "smc"), (&measured, "pid_smc")] {
            let ov = Overrides::new(base, &["robot.mass[0]".to_string()], vec![masses.clone()], n).unwrap();
            let c = ControllerSpec::by_name(name).unwrap();
            let rows: Vec<Vec<Row>> = threads
                .iter()
                .map(|&t| {
                    rayon::ThreadPoolBuilder::new()
                        .num_threads(t)
                        .build()
                        .unwrap()
                        .install(|| run_batch(base, &c, &ov, &BatchOptions::new(1e-4).with_noise(7, 100)))
                })
                .collect();
            assert!(rows[0].iter().all(|r| r.status == Status::Ok), "{name}");
            assert_eq!(rows[0], rows[1], "{name}");
            assert_eq!(rows[0], rows[2], "{name}");
        }
    }

    /// The lockstep batch (every law in SIMD lanes, filtered or not)
    /// evaluates the same physics as `simulate` (alone, in `f64`): rows must equal
    /// single runs bit for bit, whatever the block size, with samples that
    /// share the time signals (masses, scale), samples that do not (a
    /// trajectory offset), events on different steps, a partly filled lane
    /// group, one sample that diverges and one that is invalid.
    #[test]
    fn batch_rows_equal_single_runs_bit_for_bit() {
        let mut base = Scenario::paper();
        base.t_final = 0.4;
        let n = 40;
        let paths: Vec<String> = [
            "robot.mass[2]",
            "disturbance.scale",
            "trajectory.offset[0]",
            "events.time[0]",
        ]
        .iter()
        .map(|p| p.to_string())
        .collect();
        let mut m3: Vec<f64> = (0..n).map(|i| 0.3 + 0.02 * i as f64).collect();
        m3[7] = -1.0; // invalid
        m3[11] = 1e-3; // too light for dt = 5e-4: diverges
        let scale: Vec<f64> = (0..n).map(|i| 0.5 + 0.05 * i as f64).collect();
        let offset: Vec<f64> = (0..n).map(|i| if i % 3 == 0 { 0.3 } else { 0.25 }).collect();
        // The event inside the horizon for every fifth sample.
        let event: Vec<f64> = (0..n).map(|i| if i % 5 == 0 { 0.2 } else { 3.0 }).collect();
        let ov = Overrides::new(&base, &paths, vec![m3, scale, offset, event], n).unwrap();
        let dt = 5e-4;
        for (name, c) in crate::controllers::kernel_laws() {
            let name = name.as_str();
            let single: Vec<Row> = (0..n)
                .map(|i| {
                    let mut opts = SimOptions::new(dt);
                    opts.check_stability = false;
                    match ov.scenario(&base, i).and_then(|sc| simulate(&sc, &c, &opts)) {
                        Ok(out) => Row::from_output(out),
                        Err(e) => Row::failed(e),
                    }
                })
                .collect();
            assert_eq!(single[7].status, Status::Invalid);
            assert!(single[7].error.is_some());
            if name == "pid_smc" {
                assert_eq!(single[11].status, Status::Diverged, "{:?}", single[11]);
            }
            assert_eq!(single[0].status, Status::Ok);
            for threads in [1, 2, 7] {
                let rows = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap()
                    .install(|| run_batch(&base, &c, &ov, &BatchOptions::new(dt).with_check(false)));
                // NaN != NaN, so compare the bits.
                for (i, (a, b)) in rows.iter().zip(&single).enumerate() {
                    assert_eq!(
                        (a.status, a.diverged_at, &a.error),
                        (b.status, b.diverged_at, &b.error),
                        "{name} sample {i}"
                    );
                    let bits = |r: &Row| {
                        let m = r.metrics;
                        [m.iae, m.isv, m.max_error, m.chattering].map(|v| v.map(f64::to_bits))
                    };
                    assert_eq!(bits(a), bits(b), "{name} sample {i} threads {threads}");
                }
            }
        }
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
        let err = validate_batch(&base, &c, &ov, 1e-4, None).unwrap_err();
        assert_eq!(err.sample, 1);
        assert_eq!(err.error.path(), Some("robot.mass[1]"));
        let wrong_len = Overrides::new(&base, &["robot.mass[1]".to_string()], vec![vec![1.0; 3]], 4);
        assert!(matches!(wrong_len, Err(Error::Shape { .. })));
    }

    /// Columns that write the same element are refused, whatever the
    /// spelling: a whole array and one of its elements, the same element
    /// twice, a matrix element by flat index and by (row, column).
    #[test]
    fn overlapping_columns_refused() {
        let base = Scenario::paper();
        let refused = |a: &str, b: &str, len_a: usize, len_b: usize| {
            let cols = vec![vec![1.0; len_a], vec![1.0; len_b]];
            match Overrides::new(&base, &[a.to_string(), b.to_string()], cols, 1) {
                Err(Error::Overlap { path, other }) => path == b && other == a,
                _ => false,
            }
        };
        assert!(refused("robot.mass", "robot.mass[0]", 3, 1));
        assert!(refused("robot.mass[0]", "robot.mass[ 0 ]", 1, 1));
        assert!(refused(
            "disturbance.amplitude[1, 0]",
            "disturbance.amplitude[3]",
            1,
            1
        ));
        let apart = Overrides::new(
            &base,
            &["robot.mass[0]".to_string(), "robot.mass[1]".to_string()],
            vec![vec![1.0], vec![1.0]],
            1,
        );
        assert!(apart.is_ok());
    }

    /// A stop request keeps every row that finished: a batch stopped after
    /// its first block returns that block's rows and marks the others.
    #[test]
    fn interrupt_keeps_finished_rows() {
        use std::sync::atomic::{AtomicUsize, Ordering};
        let mut base = Scenario::paper();
        base.t_final = 0.01;
        let n = 3 * LOCKSTEP_BLOCK;
        let masses: Vec<f64> = (0..n).map(|i| 0.8 + 0.01 * i as f64).collect();
        let ov = Overrides::new(&base, &["robot.mass[0]".to_string()], vec![masses], n).unwrap();
        let c = ControllerSpec::by_name("smc").unwrap();
        // The first poll (before the first block) says go, every later says stop.
        let polls = AtomicUsize::new(0);
        let stop = || polls.fetch_add(1, Ordering::Relaxed) >= 1;
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let rows = pool.install(|| {
            let opts = BatchOptions::new(1e-4).with_check(false).with_interrupt(&stop);
            run_batch(&base, &c, &ov, &opts)
        });
        assert_eq!(rows.len(), n);
        let finished = rows.iter().filter(|r| r.status == Status::Ok).count();
        let stopped = rows
            .iter()
            .filter(|r| r.status == Status::Interrupted && r.error == Some(Error::Interrupted))
            .count();
        assert!(finished >= 1, "no finished row kept");
        assert!(stopped >= LOCKSTEP_BLOCK, "later blocks ran: {stopped} stopped");
        assert_eq!(finished + stopped, n);
        let err = validate_batch(&base, &c, &ov, 1e-4, Some(&|| true)).unwrap_err();
        assert_eq!(err.error, Error::Interrupted);
    }
}
