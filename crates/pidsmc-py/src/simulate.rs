//! `simulate` and its result.

use dynamics::closed_loop::SimOptions;
use dynamics::{stability, ControllerSpec};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::PyDict;

use crate::controllers::extract_controller;
use crate::convert::{int_arg, real_arg};
use crate::errors::IntoPy;
use crate::scenario::PyScenario;

/// The outcome of one run: indices and, if recorded, the signals.
#[pyclass(module = "pidsmc._core", name = "SimResult", frozen)]
pub struct PySimResult {
    /// Controller name.
    #[pyo3(get)]
    controller: String,
    /// `"ok"` or `"diverged"` (handed out as `pidsmc.Status`).
    status: String,
    /// Time the run diverged, s (None if it finished).
    #[pyo3(get)]
    diverged_at: Option<f64>,
    /// Step size, s.
    #[pyo3(get)]
    dt: f64,
    /// RK4 steps taken.
    #[pyo3(get)]
    steps: usize,
    /// IAE per link (eq 62).
    #[pyo3(get)]
    iae: Py<PyAny>,
    /// ISV per link (eq 63), applied voltage.
    #[pyo3(get)]
    isv: Py<PyAny>,
    /// `max |e|` after the settling time, per link.
    #[pyo3(get)]
    max_error: Py<PyAny>,
    /// Total variation of the applied voltage per second, per link.
    #[pyo3(get)]
    chattering: Py<PyAny>,
    /// Recorded times (n,).
    #[pyo3(get)]
    t: Py<PyAny>,
    /// Recorded joint positions (n, 3).
    #[pyo3(get)]
    q: Py<PyAny>,
    /// Recorded joint velocities (n, 3).
    #[pyo3(get)]
    qd: Py<PyAny>,
    /// Recorded reference (n, 3).
    #[pyo3(get)]
    q_des: Py<PyAny>,
    /// Recorded tracking error (n, 3).
    #[pyo3(get)]
    e: Py<PyAny>,
    /// Recorded voltage reaching the motors (n, 3).
    #[pyo3(get)]
    u: Py<PyAny>,
    /// Recorded controller output before the filter (n, 3).
    #[pyo3(get)]
    u_cmd: Py<PyAny>,
}

/// A result array handed out read-only: `r.iae[0] = 999` raises instead of
/// changing what `r.metrics()` reports (copy it to modify it).
fn read_only(arr: Bound<'_, PyAny>) -> PyResult<Py<PyAny>> {
    arr.getattr("flags")?.setattr("writeable", false)?;
    Ok(arr.unbind())
}

fn rows(py: Python<'_>, v: &[[f64; 3]]) -> PyResult<Py<PyAny>> {
    let flat: Vec<f64> = v.iter().flatten().copied().collect();
    read_only(
        Array2::from_shape_vec((v.len(), 3), flat)
            .expect("n x 3")
            .into_pyarray(py)
            .into_any(),
    )
}

fn vec3(py: Python<'_>, v: &dynamics::V3) -> PyResult<Py<PyAny>> {
    read_only(PyArray1::from_slice(py, v.as_slice()).into_any())
}

/// Runs of more steps than this get a `LongRunWarning` with an estimate of
/// their duration (about 10 s of one core).
pub const WARN_STEPS: usize = 10_000_000;

/// Rough cost of one RK4 step of one run on one core, s, for the estimate
/// of the `LongRunWarning` (measured: the paper's 10 s at dt = 1e-4, 1e5
/// steps, takes 0.06 to 0.09 s).
const SECONDS_PER_STEP: f64 = 1e-6;

/// The `max_steps` argument: `None` -> [`dynamics::scenario::MAX_STEPS`].
pub fn max_steps_arg(max_steps: Option<&Bound<'_, PyAny>>) -> PyResult<usize> {
    let Some(m) = max_steps else {
        return Ok(dynamics::scenario::MAX_STEPS);
    };
    let v = int_arg(m, "max_steps")?;
    if v < 1 {
        return Err(crate::convert::out_of_range(m, "max_steps", "an integer >= 1"));
    }
    Ok(v as usize)
}

/// `pidsmc.vocabulary.Status`, looked up once per interpreter.
static STATUS: PyOnceLock<Py<PyAny>> = PyOnceLock::new();

/// A core status as the `pidsmc.Status` member of its value.
fn status_member<'py>(py: Python<'py>, value: &str) -> PyResult<Bound<'py, PyAny>> {
    let class = STATUS.get_or_try_init(py, || {
        Ok::<_, PyErr>(py.import("pidsmc.vocabulary")?.getattr("Status")?.unbind())
    })?;
    class.bind(py).call1((value,))
}

#[pymethods]
impl PySimResult {
    /// How the run ended: ``pidsmc.Status.OK`` or ``pidsmc.Status.DIVERGED``
    /// (a ``str`` enum: ``r.status == "ok"`` holds, ``str(r.status)`` is
    /// ``"ok"``).
    #[getter]
    fn status<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        status_member(py, &self.status)
    }

    /// The recorded signals as a pandas DataFrame indexed by time.
    ///
    /// Returns
    /// -------
    /// pandas.DataFrame
    ///     Index ``t`` (s); columns ``q_1 ... q_3``, ``qd_*``, ``q_des_*``,
    ///     ``e_*``, ``u_*``, ``u_cmd_*``; ``df.attrs`` holds the controller,
    ///     ``dt``, ``steps`` and :meth:`metrics` (status included).
    ///
    /// Raises
    /// ------
    /// pidsmc.ParameterError
    ///     If nothing was recorded (``simulate(..., record_every=0)``).
    fn to_pandas<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        slf.py()
            .import("pidsmc.frames")?
            .getattr("to_pandas")?
            .call1((slf,))
    }

    /// Plot the recorded signals against time (matplotlib).
    ///
    /// Parameters
    /// ----------
    /// signals : sequence of str, optional
    ///     One row of axes per signal, from ``"q"`` (with the reference
    ///     ``q_des`` dashed), ``"qd"``, ``"q_des"``, ``"e"``, ``"u"``,
    ///     ``"u_cmd"``; default ``("q", "e", "u")``.
    /// ax : matplotlib Axes or sequence of Axes, optional
    ///     Where to draw, one per signal (default: a new figure).
    ///
    /// Returns
    /// -------
    /// matplotlib.figure.Figure
    ///     One axes per signal, one line per joint.
    ///
    /// Raises
    /// ------
    /// pidsmc.ParameterError
    ///     If nothing was recorded, or for an unknown signal.
    #[pyo3(signature = (signals=None, ax=None))]
    fn plot<'py>(
        slf: &Bound<'py, Self>,
        signals: Option<&Bound<'py, PyAny>>,
        ax: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        slf.py()
            .import("pidsmc.plot")?
            .getattr("result")?
            .call1((slf, signals, ax))
    }

    /// The indices as a flat dict (`iae_1`, ..., `chattering_3`, `status`).
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, arr) in [
            ("iae", &self.iae),
            ("isv", &self.isv),
            ("max_error", &self.max_error),
            ("chattering", &self.chattering),
        ] {
            let v: Vec<f64> = arr.bind(py).extract()?;
            for (i, x) in v.iter().enumerate() {
                d.set_item(format!("{name}_{}", i + 1), x)?;
            }
        }
        d.set_item("status", status_member(py, &self.status)?)?;
        d.set_item("diverged_at", self.diverged_at)?;
        Ok(d)
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let iae: Vec<f64> = self.iae.bind(py).extract()?;
        let isv: Vec<f64> = self.isv.bind(py).extract()?;
        let list = |v: &[f64]| v.iter().map(|x| format!("{x:.4}")).collect::<Vec<_>>().join(", ");
        Ok(format!(
            "SimResult(controller={:?}, status={:?}, iae=[{}], isv=[{}], steps={})",
            self.controller,
            self.status,
            list(&iae),
            list(&isv),
            self.steps
        ))
    }
}

/// Run the closed loop of a scenario under a controller with classic RK4.
///
/// Parameters
/// ----------
/// scenario : Scenario
/// controller : str or PidSmc/Ctc/Smc/Iosmc
///     A name (Table 1 gains) or a configured controller.
/// dt : float
///     RK4 step, s (default 1e-4). Refused beyond the stability bound.
/// record_every : int
///     Record the signals every this many steps (0: indices only).
/// seed : int
///     Seed of the measurement noise (measured mode only; default 0).
/// max_steps : int, optional
///     Most RK4 steps (``t_final / dt``) accepted, refused before any work
///     beyond it (default ``pidsmc.MAX_STEPS`` = 1e8); runs of more than
///     1e7 steps warn with ``LongRunWarning`` and an estimate of their time.
///     Ctrl-C stops a run within some milliseconds (``KeyboardInterrupt``).
///
/// Returns
/// -------
/// SimResult
///     Its arrays are read-only.
#[pyfunction]
#[pyo3(signature = (scenario, controller, dt=None, record_every=None, seed=None, max_steps=None))]
pub fn simulate(
    py: Python<'_>,
    scenario: &Bound<'_, PyAny>,
    controller: &Bound<'_, PyAny>,
    dt: Option<&Bound<'_, PyAny>>,
    record_every: Option<&Bound<'_, PyAny>>,
    seed: Option<&Bound<'_, PyAny>>,
    max_steps: Option<&Bound<'_, PyAny>>,
) -> PyResult<PySimResult> {
    if let Ok(arm) = scenario.cast::<crate::arm::PyArmScenario>() {
        return simulate_arm(
            py,
            &arm.get().inner,
            controller,
            dt,
            record_every,
            seed,
            max_steps,
        );
    }
    let scenario = scenario
        .cast::<PyScenario>()
        .map_err(|_| scenario_type_error(scenario))?;
    let scenario: &PyScenario = scenario.get();
    let spec = extract_controller(controller)?;
    let dt = dt.map(|d| real_arg(d, "dt")).transpose()?.unwrap_or(1e-4);
    let record_every = record_arg(py, record_every)?;
    let seed = seed_arg(py, seed)?;
    let sc = &scenario.inner;
    let steps = sc.check_steps(dt, max_steps_arg(max_steps)?).py_err(py)?;
    if steps > WARN_STEPS {
        let category = crate::errors::long_run_warning(py)?;
        let msg = format!(
            "simulate: {steps} RK4 steps (t_final / dt), about {:.0} s of one core; Ctrl-C stops it",
            steps as f64 * SECONDS_PER_STEP
        );
        PyErr::warn(py, &category, &std::ffi::CString::new(msg)?, 1)?;
    }
    let (out, stopped) = crate::interrupt::enter_alone(py, |stop| {
        let interrupt = || stop.load(std::sync::atomic::Ordering::Relaxed);
        let mut opts = SimOptions::new(dt);
        opts.record_every = record_every;
        opts.interrupt = Some(&interrupt);
        opts.seed = seed;
        dynamics::simulate(sc, &spec, &opts)
    })?;
    if stopped {
        return Err(crate::interrupt::interrupted("simulate"));
    }
    let out = out.py_err(py)?;
    let (status, diverged_at) = (out.status.as_str(), out.diverged_at);
    let rec = out.recording.unwrap_or_default();
    let m = out.metrics;
    Ok(PySimResult {
        controller: spec.name().into(),
        status: status.into(),
        diverged_at,
        dt,
        steps: out.steps,
        iae: vec3(py, &m.iae)?,
        isv: vec3(py, &m.isv)?,
        max_error: vec3(py, &m.max_error)?,
        chattering: vec3(py, &m.chattering)?,
        t: read_only(PyArray1::from_slice(py, &rec.t).into_any())?,
        q: rows(py, &rec.q)?,
        qd: rows(py, &rec.qd)?,
        q_des: rows(py, &rec.q_des)?,
        e: rows(py, &rec.e)?,
        u: rows(py, &rec.u)?,
        u_cmd: rows(py, &rec.u_cmd)?,
    })
}

/// The error for a scenario argument of another type.
pub(crate) fn scenario_type_error(scenario: &Bound<'_, PyAny>) -> PyErr {
    crate::errors::type_error(
        scenario.py(),
        "scenario",
        format!(
            "scenario: expected a Scenario or an ArmScenario (pidsmc.scenarios), got {}",
            scenario
                .get_type()
                .name()
                .map(|n| n.to_string())
                .unwrap_or_default()
        ),
    )
}

/// `record_every` checked: an integer >= 0.
fn record_arg(py: Python<'_>, record_every: Option<&Bound<'_, PyAny>>) -> PyResult<usize> {
    let k = record_every
        .map(|k| int_arg(k, "record_every"))
        .transpose()?
        .unwrap_or(0);
    if k < 0 {
        return Err(crate::errors::to_py(
            py,
            dynamics::Error::InvalidValue {
                path: "record_every".into(),
                value: k as f64,
                allowed: "an integer >= 0".into(),
            },
        ));
    }
    Ok(k as usize)
}

fn rows_n(py: Python<'_>, flat: Vec<f64>, n: usize) -> PyResult<Py<PyAny>> {
    let k = flat.len().checked_div(n).unwrap_or(0);
    read_only(
        Array2::from_shape_vec((k, n), flat)
            .expect("rows x n")
            .into_pyarray(py)
            .into_any(),
    )
}

fn slice_out(py: Python<'_>, v: &[f64]) -> PyResult<Py<PyAny>> {
    read_only(PyArray1::from_slice(py, v).into_any())
}

/// `simulate` on an `ArmScenario` (the general path of `dynamics::arm`).
fn simulate_arm(
    py: Python<'_>,
    sc: &dynamics::arm::ArmScenario,
    controller: &Bound<'_, PyAny>,
    dt: Option<&Bound<'_, PyAny>>,
    record_every: Option<&Bound<'_, PyAny>>,
    seed: Option<&Bound<'_, PyAny>>,
    max_steps: Option<&Bound<'_, PyAny>>,
) -> PyResult<PySimResult> {
    let spec = extract_controller(controller)?;
    let dt = dt.map(|d| real_arg(d, "dt")).transpose()?.unwrap_or(1e-4);
    let record_every = record_arg(py, record_every)?;
    let limit = max_steps_arg(max_steps)?;
    if dt > 0.0 && sc.t_final / dt > limit as f64 {
        return Err(crate::errors::to_py(
            py,
            dynamics::Error::TooLarge {
                path: "dt".into(),
                value: dt,
                limit: limit as f64,
                what: format!("t_final / dt = {} RK4 steps", (sc.t_final / dt).round()),
                hint: "use a larger dt, or pass max_steps= to allow the run".into(),
            },
        ));
    }
    let seed = seed_arg(py, seed)?;
    let out = crate::arm::run(py, sc, &spec, dt, record_every, seed)?;
    let n = sc.dof();
    let rec = out.recording.unwrap_or_default();
    Ok(PySimResult {
        controller: spec.name().into(),
        status: out.status.as_str().into(),
        diverged_at: out.diverged_at,
        dt,
        steps: out.steps,
        iae: slice_out(py, &out.iae)?,
        isv: slice_out(py, &out.isv)?,
        max_error: slice_out(py, &out.max_error)?,
        chattering: slice_out(py, &out.chattering)?,
        t: slice_out(py, &rec.t)?,
        q: rows_n(py, rec.q, n)?,
        qd: rows_n(py, rec.qd, n)?,
        q_des: rows_n(py, rec.q_des, n)?,
        e: rows_n(py, rec.e, n)?,
        u: rows_n(py, rec.u, n)?,
        u_cmd: rows_n(py, rec.u_cmd, n)?,
    })
}

/// The largest RK4 step that the stability bound accepts for this
/// scenario and controller, s (docs/model.md section 11).
#[pyfunction]
pub fn max_stable_dt(
    py: Python<'_>,
    scenario: &Bound<'_, PyAny>,
    controller: &Bound<'_, PyAny>,
) -> PyResult<f64> {
    let spec: ControllerSpec = extract_controller(controller)?;
    use dynamics::params::Params;
    if let Ok(arm) = scenario.cast::<crate::arm::PyArmScenario>() {
        let sc = &arm.get().inner;
        sc.validate().py_err(py)?;
        spec.validate().py_err(py)?;
        let law = dynamics::arm::ArmLaw::from_spec(&spec, sc.dof()).py_err(py)?;
        return Ok(dynamics::arm::step_bound(sc, &law).max_dt);
    }
    let scenario = scenario
        .cast::<PyScenario>()
        .map_err(|_| scenario_type_error(scenario))?;
    let scenario: &PyScenario = scenario.get();
    scenario.inner.validate().py_err(py)?;
    spec.validate_scara().py_err(py)?;
    Ok(stability::step_bound(&scenario.inner, &spec).max_dt)
}

/// A seed argument: an integer in [0, 2^64) (a Python int or a numpy
/// integer; a bool or a float is a `ParameterTypeError`, an integer out of
/// range a `ParameterError` printing it exactly).
pub fn seed_arg(py: Python<'_>, seed: Option<&Bound<'_, PyAny>>) -> PyResult<u64> {
    let Some(s) = seed else { return Ok(0) };
    let _ = py;
    crate::convert::check_int_type(s, "seed")?;
    s.extract::<u64>()
        .map_err(|_| crate::convert::out_of_range(s, "seed", "an integer in [0, 2**64)"))
}
