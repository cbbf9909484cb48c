//! `ArmScenario`: the standard test on any robot (`dynamics::arm`), and its
//! run for `simulate`.

use dynamics::arm::{simulate_arm, ArmOutput, ArmScenario};
use dynamics::closed_loop::SimOptions;
use dynamics::ControllerSpec;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::errors::IntoPy;
use crate::robot_model::PyRobotModel;
use crate::scenario::params_dict;

/// A simulation set-up on any robot: its bodies and joints, a DC motor per
/// joint, reference, disturbance, events, initial state and horizon, every
/// number a dotted path (``params()``). Immutable: ``with_params`` returns
/// a copy. Made by :func:`pidsmc.scenarios.standard` (``robot=...``).
#[pyclass(module = "pidsmc._core", name = "ArmScenario", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyArmScenario {
    pub inner: ArmScenario,
}

#[pymethods]
impl PyArmScenario {
    /// The paper's standard test scaled to `robot` (docs/model.md section
    /// 17): reference within the joint ranges and speed limits, torque
    /// scale from the reference's rigid-body torque, motors, disturbance
    /// and payload scaled to it.
    #[staticmethod]
    fn standard(robot: &PyRobotModel) -> Self {
        Self {
            inner: ArmScenario::standard(&robot.inner),
        }
    }

    /// A copy with some parameters changed (a scalar is broadcast);
    /// ``"events.count"`` (an integer) resizes the events first.
    fn with_params(&self, py: Python<'_>, params: &Bound<'_, PyDict>) -> PyResult<Self> {
        let mut sc = self.inner.clone();
        crate::scenario::apply_resizing(py, &mut sc, params, ArmScenario::resize_events)?;
        Ok(Self { inner: sc })
    }

    /// Every parameter path and its value.
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        params_dict(py, &self.inner, "")
    }

    /// The value of one path.
    fn get<'py>(&self, py: Python<'py>, path: &str) -> PyResult<Bound<'py, PyAny>> {
        crate::scenario::get_param(py, &self.inner, path)
    }

    /// The number of joints.
    #[getter]
    fn dof(&self) -> usize {
        self.inner.dof()
    }

    /// The joint names.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.inner
            .robot
            .model
            .joints
            .iter()
            .map(|j| j.name.clone())
            .collect()
    }

    /// The robot with the scenario's nominal (pre-event) parameters.
    #[getter]
    fn robot(&self) -> PyRobotModel {
        PyRobotModel {
            inner: self.inner.robot.nominal(),
        }
    }

    /// Final time, s.
    #[getter]
    fn t_final(&self) -> f64 {
        self.inner.t_final
    }

    /// The whole scenario as JSON (exact: ``from_json`` gives it back bit
    /// for bit).
    fn to_json(&self) -> String {
        self.inner.to_json()
    }

    /// A scenario from ``to_json`` output (validated).
    #[staticmethod]
    fn from_json(py: Python<'_>, text: &str) -> PyResult<Self> {
        Ok(Self {
            inner: ArmScenario::from_json(text).py_err(py)?,
        })
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        let from_json = py.get_type::<Self>().getattr("from_json")?;
        pyo3::types::PyTuple::new(
            py,
            [
                from_json,
                pyo3::types::PyTuple::new(py, [self.to_json()])?.into_any(),
            ],
        )
    }

    fn __repr__(&self) -> String {
        format!(
            "ArmScenario(robot={:?}, dof={}, t_final={}, events={})",
            self.inner.robot.model.name,
            self.inner.dof(),
            self.inner.t_final,
            self.inner.n_events()
        )
    }
}

/// Run `sc` under `spec` (the GIL released, Ctrl-C polled).
pub fn run(
    py: Python<'_>,
    sc: &ArmScenario,
    spec: &ControllerSpec,
    dt: f64,
    record_every: usize,
    seed: u64,
) -> PyResult<ArmOutput> {
    let (out, stopped) = crate::interrupt::enter_alone(py, |stop| {
        let interrupt = || stop.load(std::sync::atomic::Ordering::Relaxed);
        let mut opts = SimOptions::new(dt);
        opts.record_every = record_every;
        opts.seed = seed;
        opts.interrupt = Some(&interrupt);
        simulate_arm(sc, spec, &opts)
    })?;
    if stopped {
        return Err(crate::interrupt::interrupted("simulate"));
    }
    out.py_err(py)
}
