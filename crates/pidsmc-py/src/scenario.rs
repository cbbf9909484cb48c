//! `Scenario` and its `robot` view.

use dynamics::error::{Expected, Got};
use dynamics::params::Params;
use dynamics::plant::Plant;
use dynamics::robot::Manipulator;
use dynamics::{Scenario, V3};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyString, PyTuple};

use crate::convert::{int_arg, mat_out, param_out, rows3, to_f64_array, vec_out};
use crate::errors::{type_error, IntoPy};

/// The pseudo-path that resizes the events (`Scenario::set_params` of the
/// core): applied before every other path of a `with_params` mapping.
const EVENTS_COUNT: &str = "events.count";

/// Write a `{path: value}` mapping into anything with dotted parameters,
/// validating once at the end.
pub fn apply_mapping<P: Params>(py: Python<'_>, target: &mut P, values: &Bound<'_, PyDict>) -> PyResult<()> {
    for (key, value) in values.iter() {
        apply_one(py, target, &path_key(py, &key)?, &value)?;
    }
    target.validate().py_err(py)
}

/// A key of a `params` mapping: a parameter path, which must be a str.
pub fn path_key(py: Python<'_>, key: &Bound<'_, PyAny>) -> PyResult<String> {
    key.extract().map_err(|_| {
        type_error(
            py,
            "params",
            format!(
                "params: parameter paths must be str, got {}",
                key.repr().map(|r| r.to_string()).unwrap_or_default()
            ),
        )
    })
}

/// Write one path (a number, an array or, for options, a str/bool).
pub fn apply_one<P: Params>(
    py: Python<'_>,
    target: &mut P,
    path: &str,
    value: &Bound<'_, PyAny>,
) -> PyResult<()> {
    let is_option = target.options().iter().any(|(p, _, _)| p == path);
    if is_option {
        let text = if value.is_instance_of::<PyBool>() {
            value.extract::<bool>()?.to_string()
        } else if value.is_instance_of::<PyString>() {
            value.extract::<String>()?
        } else {
            return Err(type_error(
                py,
                path,
                format!("{path}: expected a str or bool option, got {}", value.repr()?),
            ));
        };
        target.set_option(path, &text).py_err(py)?;
        return Ok(());
    }
    let r = target.resolve(path).py_err(py)?;
    let (data, shape) = to_f64_array(value, path)?;
    let dims = r.shape.dims();
    let scalar = data.len() == 1 && shape.iter().product::<usize>() == 1;
    if !(scalar || (r.len == r.shape.len() && shape == dims)) {
        return Err(crate::errors::to_py(
            py,
            dynamics::Error::Shape {
                path: path.into(),
                expected: Expected::ArrayOrScalar(if r.len == 1 { vec![] } else { dims }),
                got: Got::Shape(shape),
            },
        ));
    }
    target.apply(&r, &data).py_err(py)
}

/// The value of one path of `target`: an option as `str` or `bool`, a
/// number as `float`, an array as `ndarray` (what `Scenario.get` and
/// `ArmScenario.get` return).
pub fn get_param<'py, P: Params>(py: Python<'py>, target: &P, path: &str) -> PyResult<Bound<'py, PyAny>> {
    if let Some((_, value, _)) = target.options().into_iter().find(|(p, _, _)| p == path.trim()) {
        return Ok(match value.as_str() {
            "true" => PyBool::new(py, true).to_owned().into_any(),
            "false" => PyBool::new(py, false).to_owned().into_any(),
            _ => PyString::new(py, &value).into_any(),
        });
    }
    let r = target.resolve(path).py_err(py)?;
    let data = target.get(path).py_err(py)?;
    let dims = if r.len == 1 { vec![] } else { r.shape.dims() };
    param_out(py, &data, &dims)
}

/// Every parameter of `target` as `{path: float | ndarray | str}`.
pub fn params_dict<'py, P: Params>(
    py: Python<'py>,
    target: &P,
    prefix: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, shape, data) in target.param_list() {
        d.set_item(format!("{prefix}{name}"), param_out(py, &data, &shape.dims())?)?;
    }
    for (name, value, _) in target.options() {
        match value.as_str() {
            "true" => d.set_item(format!("{prefix}{name}"), true)?,
            "false" => d.set_item(format!("{prefix}{name}"), false)?,
            _ => d.set_item(format!("{prefix}{name}"), value)?,
        }
    }
    Ok(d)
}

/// A complete simulation set-up (robot, actuators, reference, disturbance,
/// events, initial state, horizon). Immutable: `with_params` returns a copy.
#[pyclass(module = "pidsmc._core", name = "Scenario", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyScenario {
    pub inner: Scenario,
}

#[pymethods]
impl PyScenario {
    /// The paper's standard test (same as `paper_scenario()`).
    #[new]
    fn new() -> Self {
        Self {
            inner: Scenario::paper(),
        }
    }

    /// A copy with some parameters changed, e.g.
    /// `sc.with_params({"robot.mass": [1.0, 0.8, 0.6], "robot.length[2]": 0.5})`.
    /// A scalar is broadcast over an array parameter. Checked once, after
    /// every value is written.
    ///
    /// The path ``"events.count"`` (an integer in ``[0, 10000]``) resizes
    /// the events first, wherever it stands in the mapping, so the
    /// ``events.*`` paths take the new shapes: the last events are dropped,
    /// or neutral ones appended (at the latest event time, no mass change,
    /// the friction then in force) that change nothing until written.
    fn with_params(&self, py: Python<'_>, params: &Bound<'_, PyDict>) -> PyResult<Self> {
        let mut sc = self.inner.clone();
        apply_resizing(py, &mut sc, params, Scenario::resize_events)?;
        Ok(Self { inner: sc })
    }

    /// Every parameter path and its value.
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        params_dict(py, &self.inner, "")
    }

    /// The value of one path (`float` or `ndarray`; `str` or `bool` for
    /// the options such as `measurement.mode`), any path `params()` lists.
    fn get<'py>(&self, py: Python<'py>, path: &str) -> PyResult<Bound<'py, PyAny>> {
        get_param(py, &self.inner, path)
    }

    /// The robot and actuators with the nominal (pre-event) parameters.
    #[getter]
    fn robot(&self) -> PyRobot {
        PyRobot {
            plant: self.inner.nominal_plant(),
        }
    }

    /// Final time, s.
    #[getter]
    fn t_final(&self) -> f64 {
        self.inner.t_final
    }

    /// The plant phases in time order: ``(start, end, robot)`` with the
    /// robot and actuators in force from ``start`` (inclusive) to ``end``
    /// (exclusive), s; the nominal plant from 0, then the plant after each
    /// event (cumulative, docs/model.md section 8), the last phase ending at
    /// ``inf``. Two events at one time give a phase of zero length.
    fn phases(&self) -> Vec<(f64, f64, PyRobot)> {
        self.inner
            .phases()
            .into_iter()
            .map(|p| (p.start, p.end, PyRobot { plant: p.plant }))
            .collect()
    }

    /// The robot and actuators in force at time ``t``, s (the events up to
    /// ``t`` applied; the run switches at the step that starts at an event).
    fn plant_at(&self, py: Python<'_>, t: &Bound<'_, PyAny>) -> PyResult<PyRobot> {
        let t = crate::convert::real_arg(t, "t")?;
        finite_time(py, t, 0)?;
        Ok(PyRobot {
            plant: self.inner.plant_at(t),
        })
    }

    /// The reference of eqs 59-61 (docs/model.md section 7) at ``t``:
    /// ``(q_d, qd_d, qdd_d)``, each (3,) for a scalar ``t`` or (n, 3) for
    /// ``t`` of shape (n,), rad, rad/s, rad/s^2.
    fn reference_at<'py>(&self, t: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyTuple>> {
        let (ts, single) = times(t)?;
        let s: Vec<_> = ts.iter().map(|&t| self.inner.reference_at(t)).collect();
        let py = t.py();
        let q: Vec<V3> = s.iter().map(|r| r.q).collect();
        let qd: Vec<V3> = s.iter().map(|r| r.qd).collect();
        let qdd: Vec<V3> = s.iter().map(|r| r.qdd).collect();
        PyTuple::new(
            py,
            [
                vec_out(py, &q, single),
                vec_out(py, &qd, single),
                vec_out(py, &qdd, single),
            ],
        )
    }

    /// The third derivative of the reference at ``t``, rad/s^3, (3,) or
    /// (n, 3) like :meth:`reference_at` (for the conditions (29)-(33)).
    fn reference_jerk_at<'py>(&self, t: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (ts, single) = times(t)?;
        let out: Vec<V3> = ts.iter().map(|&t| self.inner.trajectory.jerk(t)).collect();
        Ok(vec_out(t.py(), &out, single))
    }

    /// The disturbance torque at ``t``, N m, ``disturbance.scale`` applied,
    /// each term on from its ``t_on`` (inclusive):
    /// ``scale * sum_k [t >= t_on,k] a_k sin(w_k t + phi_k)``; (3,) or (n, 3).
    fn disturbance_at<'py>(&self, t: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (ts, single) = times(t)?;
        let out: Vec<V3> = ts.iter().map(|&t| self.inner.disturbance_at(t)).collect();
        Ok(vec_out(t.py(), &out, single))
    }

    /// The time derivative of :meth:`disturbance_at` between switch-on
    /// times, N m/s (the jumps at the switch-ons left out); (3,) or (n, 3).
    fn disturbance_rate_at<'py>(&self, t: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (ts, single) = times(t)?;
        let out: Vec<V3> = ts.iter().map(|&t| self.inner.disturbance_rate_at(t)).collect();
        Ok(vec_out(t.py(), &out, single))
    }

    /// Every time that must lie on the step grid, ``[(path, time), ...]``:
    /// ``t_final``, each event time, each disturbance switch-on time and,
    /// in measured mode, the sample time (what :meth:`check_grid` checks).
    fn grid_times(&self) -> Vec<(String, f64)> {
        self.inner.grid_times()
    }

    /// Check that every time of :meth:`grid_times` is a multiple of ``dt``
    /// (within ``pidsmc._core.GRID_TOLERANCE`` steps) and ``t_final >= dt``;
    /// returns the number of RK4 steps, ``round(t_final / dt)``.
    ///
    /// Raises
    /// ------
    /// pidsmc.OffGridError
    ///     Naming the first time off the grid and the nearest one on it.
    /// pidsmc.ParameterError
    ///     For ``dt <= 0``, or ``t_final`` (or the sample time) below ``dt``.
    fn check_grid(&self, py: Python<'_>, dt: &Bound<'_, PyAny>) -> PyResult<usize> {
        let dt = crate::convert::real_arg(dt, "dt")?;
        self.inner.check_grid(dt).py_err(py)
    }

    /// The whole scenario as JSON.
    fn to_json(&self) -> String {
        serde_json::to_string(&self.inner).expect("scenario serialises")
    }

    /// A scenario from `to_json` output (validated).
    #[staticmethod]
    fn from_json(py: Python<'_>, text: &str) -> PyResult<Self> {
        let sc: Scenario = serde_json::from_str(text).map_err(|e| {
            crate::errors::parameter_error(
                py,
                "json",
                format!("Scenario.from_json: {e} (expected a scenario written by Scenario.to_json())"),
            )
        })?;
        sc.validate().py_err(py)?;
        Ok(Self { inner: sc })
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let from_json = py.get_type::<Self>().getattr("from_json")?;
        PyTuple::new(py, [from_json, PyTuple::new(py, [self.to_json()])?.into_any()])
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario(t_final={}, variant={:?}, mass={:?}, events={}, disturbance_terms={})",
            self.inner.t_final,
            self.inner.robot.variant.name(),
            self.inner.robot.mass,
            self.inner.n_events(),
            self.inner.disturbance.terms()
        )
    }
}

/// The `events.count` value: an integer in `[0, MAX_EVENTS]` (the rule of
/// the core's `Scenario::set_params`).
/// [`apply_mapping`] where the path `"events.count"` first resizes the
/// events by `resize` (wherever it stands in the mapping), so the
/// `events.*` paths take the new shapes; used by `Scenario` and
/// `ArmScenario`.
pub fn apply_resizing<P: Params>(
    py: Python<'_>,
    target: &mut P,
    params: &Bound<'_, PyDict>,
    resize: impl Fn(&mut P, usize),
) -> PyResult<()> {
    let rest = PyDict::new(py);
    for (key, value) in params.iter() {
        let is_count = key.extract::<String>().is_ok_and(|k| k.trim() == EVENTS_COUNT);
        if is_count {
            resize(target, events_count(py, &value)?);
        } else {
            rest.set_item(key, value)?;
        }
    }
    apply_mapping(py, target, &rest)
}

fn events_count(py: Python<'_>, value: &Bound<'_, PyAny>) -> PyResult<usize> {
    let n = int_arg(value, EVENTS_COUNT)?;
    let max = dynamics::scenario::MAX_EVENTS;
    if n < 0 || n as usize > max {
        return Err(crate::errors::to_py(
            py,
            dynamics::Error::InvalidValue {
                path: EVENTS_COUNT.into(),
                value: n as f64,
                allowed: format!("one integer in [0, {max}]").into(),
            },
        ));
    }
    Ok(n as usize)
}

/// A `ParameterError` for a time that is not finite.
fn finite_time(py: Python<'_>, t: f64, i: usize) -> PyResult<()> {
    if t.is_finite() {
        return Ok(());
    }
    Err(crate::errors::to_py(
        py,
        dynamics::Error::InvalidValue {
            path: format!("t[{i}]"),
            value: t,
            allowed: "finite".into(),
        },
    ))
}

/// Times: a scalar (-> one time, `single`) or shape (n,), finite.
fn times(obj: &Bound<'_, PyAny>) -> PyResult<(Vec<f64>, bool)> {
    let py = obj.py();
    let (data, shape) = to_f64_array(obj, "t")?;
    let single = match shape.as_slice() {
        [] => true,
        [_] => false,
        _ => {
            return Err(crate::errors::to_py(
                py,
                dynamics::Error::Shape {
                    path: "t".into(),
                    expected: Expected::ScalarOrVector,
                    got: Got::Shape(shape),
                },
            ))
        }
    };
    for (i, &t) in data.iter().enumerate() {
        finite_time(py, t, i)?;
    }
    Ok((data, single))
}

/// The robot plus actuators of a scenario (nominal parameters). Every
/// method takes one state of shape (3,) or a batch (n, 3).
#[pyclass(module = "pidsmc._core", name = "Robot", frozen)]
pub struct PyRobot {
    plant: Plant,
}

fn map_mat<'py>(q: &Bound<'py, PyAny>, f: impl Fn(&V3) -> dynamics::M3) -> PyResult<Bound<'py, PyAny>> {
    let (qs, single) = rows3(q, "q")?;
    let out: Vec<_> = qs.iter().map(f).collect();
    Ok(mat_out(q.py(), &out, single))
}

fn pair<'py>(
    a: &Bound<'py, PyAny>,
    an: &str,
    b: &Bound<'py, PyAny>,
    bn: &str,
) -> PyResult<(Vec<V3>, Vec<V3>, bool)> {
    let (xa, sa) = rows3(a, an)?;
    let (xb, sb) = rows3(b, bn)?;
    if xa.len() != xb.len() || sa != sb {
        return Err(crate::errors::to_py(
            a.py(),
            dynamics::Error::Shape {
                path: bn.into(),
                expected: Expected::Like {
                    other: an.into(),
                    dims: if sa { vec![3] } else { vec![xa.len(), 3] },
                },
                got: Got::Shape(if sb { vec![3] } else { vec![xb.len(), 3] }),
            },
        ));
    }
    Ok((xa, xb, sa))
}

#[pymethods]
impl PyRobot {
    /// Inertia matrix `M(q)` of eqs 53-55, shape (3, 3) or (n, 3, 3).
    fn mass_matrix<'py>(&self, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        map_mat(q, |q| self.plant.robot.mass_matrix(q))
    }

    /// Coriolis/centrifugal matrix `C(q, qd)` (eqs 56-58 or Christoffel).
    fn coriolis<'py>(&self, q: &Bound<'py, PyAny>, qd: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (qs, qds, single) = pair(q, "q", qd, "qd")?;
        let out: Vec<_> = qs
            .iter()
            .zip(&qds)
            .map(|(q, qd)| self.plant.robot.coriolis(q, qd))
            .collect();
        Ok(mat_out(q.py(), &out, single))
    }

    /// Gravity torque `G(q)` (zero for the SCARA).
    fn gravity<'py>(&self, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (qs, single) = rows3(q, "q")?;
        let out: Vec<_> = qs.iter().map(|q| self.plant.robot.gravity(q)).collect();
        Ok(vec_out(q.py(), &out, single))
    }

    /// The number of joints (3), as `RobotModel.dof`.
    #[getter]
    fn dof(&self) -> usize {
        3
    }

    /// The joint names, as the SCARA's tree (`pidsmc.robots.get("scara")`).
    #[getter]
    fn joint_names(&self) -> Vec<&'static str> {
        vec!["joint1", "joint2", "joint3"]
    }

    /// Rigid-body inverse dynamics `M(q) qdd + C(q, qd) qd + G(q)` (eq 1
    /// without friction and motors), as `RobotModel.inverse_dynamics`.
    fn inverse_dynamics<'py>(
        &self,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        qdd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (qs, qds, single) = pair(q, "q", qd, "qd")?;
        let (_, qdds, _) = pair(q, "q", qdd, "qdd")?;
        let r = &self.plant.robot;
        let out: Vec<V3> = (0..qs.len())
            .map(|i| {
                r.mass_matrix(&qs[i]) * qdds[i] + r.coriolis(&qs[i], &qds[i]) * qds[i] + r.gravity(&qs[i])
            })
            .collect();
        Ok(vec_out(q.py(), &out, single))
    }

    /// Rigid-body forward dynamics `M^-1 (tau - C qd - G)` (no friction, no
    /// motors), as `RobotModel.forward_dynamics`.
    fn forward_dynamics<'py>(
        &self,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        tau: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (qs, qds, single) = pair(q, "q", qd, "qd")?;
        let (_, taus, _) = pair(q, "q", tau, "tau")?;
        let r = &self.plant.robot;
        let out: Vec<V3> = (0..qs.len())
            .map(|i| {
                let rhs = taus[i] - r.coriolis(&qs[i], &qds[i]) * qds[i] - r.gravity(&qs[i]);
                r.mass_matrix(&qs[i])
                    .cholesky()
                    .map_or(V3::repeat(f64::NAN), |c| c.solve(&rhs))
            })
            .collect();
        Ok(vec_out(q.py(), &out, single))
    }

    /// The same robot as a kinematic tree (`RobotModel`, the general path's
    /// robot; docs/model.md section 3 for its geometry). Refused for the
    /// `as_printed` reading, which no rigid body has.
    fn to_model(&self, py: Python<'_>) -> PyResult<crate::robot_model::PyRobotModel> {
        dynamics::multibody::library::scara(&self.plant.robot)
            .map(|inner| crate::robot_model::PyRobotModel { inner })
            .map_err(|e| crate::robot_model::model_error(py, "robot.variant", &e))
    }

    /// Friction torque `F(qd) = v qd + p sgn(qd)` (eq 52).
    fn friction<'py>(&self, qd: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (qds, single) = rows3(qd, "qd")?;
        let out: Vec<_> = qds.iter().map(|qd| self.plant.robot.friction(qd)).collect();
        Ok(vec_out(qd.py(), &out, single))
    }

    /// `M(q) + N^2 Jm`: the joint-side inertia including the rotors.
    fn inertia<'py>(&self, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        map_mat(q, |q| self.plant.inertia(q))
    }

    /// `M_H = Kt^-1 (N^-1 M + N Jm)` (eq 5); not symmetric.
    fn mass_matrix_h<'py>(&self, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        map_mat(q, |q| self.plant.mass_matrix_h(q))
    }

    /// `C_H = Kt^-1 N^-1 C` (eq 5).
    fn coriolis_h<'py>(&self, q: &Bound<'py, PyAny>, qd: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (qs, qds, single) = pair(q, "q", qd, "qd")?;
        let out: Vec<_> = qs
            .iter()
            .zip(&qds)
            .map(|(q, qd)| self.plant.coriolis_h(q, qd))
            .collect();
        Ok(mat_out(q.py(), &out, single))
    }

    /// `G_H = Kt^-1 N^-1 G` (eq 5).
    fn gravity_h<'py>(&self, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (qs, single) = rows3(q, "q")?;
        let out: Vec<_> = qs.iter().map(|q| self.plant.gravity_h(q)).collect();
        Ok(vec_out(q.py(), &out, single))
    }

    /// `F_H = Kt^-1 (N^-1 F + N Dm qd)` (eq 5).
    fn friction_h<'py>(&self, qd: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let (qds, single) = rows3(qd, "qd")?;
        let out: Vec<_> = qds.iter().map(|qd| self.plant.friction_h(qd)).collect();
        Ok(vec_out(qd.py(), &out, single))
    }

    /// Joint acceleration from eq 5 for the voltage `u_f` and an optional
    /// joint-torque disturbance `tau_d`.
    #[pyo3(signature = (q, qd, u_f, tau_d=None))]
    fn acceleration<'py>(
        &self,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
        u_f: &Bound<'py, PyAny>,
        tau_d: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (qs, qds, single) = pair(q, "q", qd, "qd")?;
        let (_, us, _) = pair(q, "q", u_f, "u_f")?;
        let ds = match tau_d {
            Some(d) => pair(q, "q", d, "tau_d")?.1,
            None => vec![V3::zeros(); qs.len()],
        };
        let out: Vec<_> = (0..qs.len())
            .map(|i| self.plant.acceleration(&qs[i], &qds[i], &us[i], &ds[i]))
            .collect();
        Ok(vec_out(q.py(), &out, single))
    }

    /// Robot and actuator parameters.
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let mut sc = Scenario::paper();
        sc.robot = self.plant.robot;
        sc.actuator = self.plant.actuator;
        let all = params_dict(py, &sc, "")?;
        let d = PyDict::new(py);
        for (k, v) in all.iter() {
            let k: String = k.extract()?;
            if k.starts_with("robot.") || k.starts_with("actuator.") {
                d.set_item(k, v)?;
            }
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "Robot(mass={:?}, length={:?}, variant={:?})",
            self.plant.robot.mass,
            self.plant.robot.length,
            self.plant.robot.variant.name()
        )
    }
}
