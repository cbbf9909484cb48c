//! `run_batch`: many samples of one scenario under one controller, in
//! parallel in Rust, metrics only.

use std::sync::atomic::Ordering;

use dynamics::closed_loop::Status;
use dynamics::error::{Expected, Got};
use dynamics::sweep::{
    run_batch as core_run_batch, validate_batch as core_validate, BatchOptions, Overrides,
};
use dynamics::Error;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::arm::PyArmScenario;
use crate::controllers::extract_controller;
use crate::convert::{int_arg, real_arg, to_f64_array};
use crate::errors::{to_py, IntoPy};
use crate::interrupt::{enter, interrupted};
use crate::scenario::PyScenario;

/// The base scenario of a batch: the SCARA's or any robot's.
#[derive(Clone, Copy)]
enum Base<'a> {
    Scara(&'a dynamics::Scenario),
    Arm(&'a dynamics::arm::ArmScenario),
}

impl<'a> Base<'a> {
    fn of(scenario: &'a Bound<'_, PyAny>) -> PyResult<Self> {
        if let Ok(arm) = scenario.cast::<PyArmScenario>() {
            return Ok(Base::Arm(&arm.get().inner));
        }
        match scenario.cast::<PyScenario>() {
            Ok(sc) => Ok(Base::Scara(&sc.get().inner)),
            Err(_) => Err(crate::simulate::scenario_type_error(scenario)),
        }
    }

    fn dof(&self) -> usize {
        match self {
            Base::Scara(_) => 3,
            Base::Arm(a) => a.dof(),
        }
    }
}

/// Everything a batch call needs, converted and checked.
struct Prepared {
    spec: dynamics::ControllerSpec,
    dt: f64,
    overrides: Overrides,
    pool: crate::pools::Lease,
    seed: u64,
}

#[allow(clippy::too_many_arguments)]
fn prepare(
    py: Python<'_>,
    scenario: Base<'_>,
    controller: &Bound<'_, PyAny>,
    paths: Vec<String>,
    columns: &Bound<'_, PyList>,
    dt: Option<&Bound<'_, PyAny>>,
    n_threads: Option<&Bound<'_, PyAny>>,
    seed: Option<&Bound<'_, PyAny>>,
) -> PyResult<Prepared> {
    let spec = extract_controller(controller)?;
    let dt = dt.map(|d| real_arg(d, "dt")).transpose()?.unwrap_or(1e-4);
    let n_threads = n_threads.map(|t| int_arg(t, "n_threads")).transpose()?;
    let seed = crate::simulate::seed_arg(py, seed)?;
    if columns.len() != paths.len() {
        return Err(to_py(
            py,
            Error::Shape {
                path: "columns".into(),
                expected: Expected::Columns(paths.len()),
                got: Got::Count(columns.len()),
            },
        ));
    }
    let mut n_samples: Option<usize> = None;
    let mut data = Vec::with_capacity(paths.len());
    for (path, col) in paths.iter().zip(columns.iter()) {
        let (values, shape) = to_f64_array(&col, path)?;
        let n = shape.first().copied().unwrap_or(1);
        if *n_samples.get_or_insert(n) != n {
            return Err(to_py(
                py,
                Error::Shape {
                    path: path.clone(),
                    expected: Expected::Samples(n_samples.unwrap_or(0)),
                    got: Got::Count(n),
                },
            ));
        }
        data.push(values);
    }
    let n = n_samples.unwrap_or(0);
    let overrides = match scenario {
        Base::Scara(sc) => Overrides::new(sc, &paths, data, n),
        Base::Arm(sc) => Overrides::new(sc, &paths, data, n),
    }
    .py_err(py)?;
    let max = max_threads();
    let threads = match n_threads {
        None => 0,
        Some(t) if t >= 1 && t as usize <= max => t as usize,
        Some(t) => {
            return Err(to_py(
                py,
                Error::InvalidValue {
                    path: "n_threads".into(),
                    value: t as f64,
                    allowed: format!(
                        "an integer in [1, {max}] ({THREADS_PER_CPU} x the {} CPUs of this machine) or None",
                        max / THREADS_PER_CPU
                    )
                    .into(),
                },
            ))
        }
    };
    let pool = crate::pools::lease(threads)?;
    Ok(Prepared {
        spec,
        dt,
        overrides,
        pool,
        seed,
    })
}

/// Most worker threads per CPU accepted for `n_threads` (beyond it a
/// typo such as `10**6` would fill the process table).
pub const THREADS_PER_CPU: usize = 4;

/// The largest `n_threads` accepted: [`THREADS_PER_CPU`] x the CPUs this
/// process may use, as counted at its first call (the count reads the
/// cgroup's CPU quota from files, about 70 us here that every batch call
/// had paid; rayon's default thread count is fixed the same way).
#[pyfunction]
pub fn max_threads() -> usize {
    static CPUS: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    THREADS_PER_CPU * *CPUS.get_or_init(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

fn sample_error(py: Python<'_>, e: dynamics::sweep::SampleError) -> PyResult<PyErr> {
    let msg = format!("sample {}: {}", e.sample, e.error);
    let err = to_py(py, e.error);
    let value = err.value(py);
    value.setattr("sample", e.sample)?;
    value.setattr("args", (msg,))?;
    Ok(err)
}

/// Check every sample of a batch (ranges, event grid, each sample's RK4
/// stability bound) without running it; raise the library's error for the
/// lowest invalid sample index, with its ``.sample`` and ``.parameter``.
/// Ctrl-C stops it between samples (``KeyboardInterrupt``).
#[pyfunction]
#[pyo3(signature = (scenario, controller, paths, columns, dt=None, n_threads=None))]
#[allow(clippy::too_many_arguments)]
pub fn validate_batch<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    controller: &Bound<'py, PyAny>,
    paths: Vec<String>,
    columns: &Bound<'py, PyList>,
    dt: Option<&Bound<'py, PyAny>>,
    n_threads: Option<&Bound<'py, PyAny>>,
) -> PyResult<()> {
    let base = Base::of(scenario)?;
    let p = prepare(py, base, controller, paths, columns, dt, n_threads, None)?;
    let (checked, stopped) = enter(py, &p.pool, |stop| {
        let interrupt = || stop.load(Ordering::Relaxed);
        p.pool.install(|| validate_any(base, &p, Some(&interrupt)))
    });
    if stopped {
        return Err(interrupted("validate_batch"));
    }
    match checked {
        Ok(()) => Ok(()),
        Err(e) => Err(sample_error(py, e)?),
    }
}

/// Run a batch of parameter samples in parallel (rayon, GIL released).
///
/// Parameters
/// ----------
/// scenario : Scenario
///     The base scenario.
/// controller : str or controller object
/// paths : list of str
///     Parameter paths overridden per sample.
/// columns : list of array_like
///     One per path, shape ``(n,)`` for a scalar or element path, or
///     ``(n, *shape)`` for a whole array parameter.
/// dt : float
///     RK4 step, s.
/// n_threads : int, optional
///     Worker threads (default: all cores).
/// validate : bool
///     Check every sample (ranges, event grid, stability bound) before any
///     run and raise on the first invalid one (default True).
/// check_stability : bool
///     Without ``validate``: check each sample's stability bound as it runs
///     (an unstable sample gets status "invalid"); pass False after a
///     ``validate_batch`` of the same samples to skip paying it twice.
/// seed : int
///     Measurement-noise seed (measured mode); sample ``i`` uses the noise
///     stream ``first_index + i``, so results do not depend on batching.
/// first_index : int
///     Global index of the first sample of this batch.
///
/// Returns
/// -------
/// dict
///     ``iae``, ``isv``, ``max_error``, ``chattering`` (n, 3);
///     ``status`` list of "ok" / "diverged" / "invalid"; ``diverged_at``
///     (n,), NaN unless diverged; ``error`` list of messages or None.
///
/// Raises
/// ------
/// KeyboardInterrupt
///     On Ctrl-C (the runs stop within some milliseconds); its ``partial``
///     attribute is the dict above with every row that finished and status
///     "interrupted" for the others.
#[pyfunction]
#[pyo3(signature = (scenario, controller, paths, columns, dt=None, n_threads=None, validate=true, seed=None, first_index=0, check_stability=true))]
#[allow(clippy::too_many_arguments)]
pub fn run_batch<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    controller: &Bound<'py, PyAny>,
    paths: Vec<String>,
    columns: &Bound<'py, PyList>,
    dt: Option<&Bound<'py, PyAny>>,
    n_threads: Option<&Bound<'py, PyAny>>,
    validate: bool,
    seed: Option<&Bound<'py, PyAny>>,
    first_index: u64,
    check_stability: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let base = Base::of(scenario)?;
    let p = prepare(py, base, controller, paths, columns, dt, n_threads, seed)?;
    let (result, stopped) = enter(py, &p.pool, |stop| {
        let interrupt = || stop.load(Ordering::Relaxed);
        p.pool.install(|| {
            if validate {
                validate_any(base, &p, Some(&interrupt))?;
            }
            let opts = BatchOptions::new(p.dt)
                .with_check(!validate && check_stability)
                .with_interrupt(&interrupt)
                .with_noise(p.seed, first_index);
            Ok::<_, dynamics::sweep::SampleError>(match base {
                Base::Scara(sc) => Rows::Scara(core_run_batch(sc, &p.spec, &p.overrides, &opts)),
                Base::Arm(sc) => Rows::Arm(dynamics::arm::run_arm_batch(sc, &p.spec, &p.overrides, &opts)),
            })
        })
    });
    let rows = match result {
        Ok(rows) => rows,
        Err(_) if stopped => return Err(interrupted("run_batch")),
        Err(e) => return Err(sample_error(py, e)?),
    };
    let out = rows.dict(py, base.dof())?;
    if stopped || rows.any_interrupted() {
        let err = interrupted("run_batch");
        err.value(py).setattr("partial", out)?;
        return Err(err);
    }
    Ok(out)
}

/// [`dynamics::sweep::validate_batch`] or its general-path twin.
fn validate_any(
    base: Base<'_>,
    p: &Prepared,
    interrupt: Option<&(dyn Fn() -> bool + Sync)>,
) -> Result<(), dynamics::sweep::SampleError> {
    match base {
        Base::Scara(sc) => core_validate(sc, &p.spec, &p.overrides, p.dt, interrupt),
        Base::Arm(sc) => dynamics::arm::validate_arm_batch(sc, &p.spec, &p.overrides, p.dt, interrupt),
    }
}

/// The rows of a batch, from either path.
enum Rows {
    Scara(Vec<dynamics::sweep::Row>),
    Arm(Vec<dynamics::arm::ArmRow>),
}

/// One row's fields as the result dict reads them.
struct RowView<'a> {
    status: Status,
    diverged_at: Option<f64>,
    error: Option<&'a Error>,
    metrics: [&'a [f64]; 4],
}

impl Rows {
    fn views(&self) -> Vec<RowView<'_>> {
        match self {
            Rows::Scara(rows) => rows
                .iter()
                .map(|r| RowView {
                    status: r.status,
                    diverged_at: r.diverged_at,
                    error: r.error.as_ref(),
                    metrics: [
                        r.metrics.iae.as_slice(),
                        r.metrics.isv.as_slice(),
                        r.metrics.max_error.as_slice(),
                        r.metrics.chattering.as_slice(),
                    ],
                })
                .collect(),
            Rows::Arm(rows) => rows
                .iter()
                .map(|r| RowView {
                    status: r.status,
                    diverged_at: r.diverged_at,
                    error: r.error.as_ref(),
                    metrics: [&r.metrics[0], &r.metrics[1], &r.metrics[2], &r.metrics[3]],
                })
                .collect(),
        }
    }

    fn any_interrupted(&self) -> bool {
        self.views().iter().any(|r| r.status == Status::Interrupted)
    }

    /// The result dict of [`run_batch`] (metrics `(rows, n)`); a row
    /// stopped by Ctrl-C has status "interrupted".
    fn dict<'py>(&self, py: Python<'py>, n: usize) -> PyResult<Bound<'py, PyDict>> {
        let rows = self.views();
        let out = PyDict::new(py);
        for (k, name) in ["iae", "isv", "max_error", "chattering"].iter().enumerate() {
            let flat: Vec<f64> = rows.iter().flat_map(|r| r.metrics[k].iter().copied()).collect();
            let arr = Array2::from_shape_vec((rows.len(), n), flat).expect("rows x n");
            out.set_item(*name, arr.into_pyarray(py))?;
        }
        let status: Vec<&str> = rows.iter().map(|r| r.status.as_str()).collect();
        let diverged_at: Vec<f64> = rows.iter().map(|r| r.diverged_at.unwrap_or(f64::NAN)).collect();
        let errors: Vec<Option<String>> = rows.iter().map(|r| r.error.map(|e| e.to_string())).collect();
        out.set_item("status", status)?;
        out.set_item("diverged_at", PyArray1::from_vec(py, diverged_at))?;
        out.set_item("error", errors)?;
        Ok(out)
    }
}
