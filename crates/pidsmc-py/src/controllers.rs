//! Controller classes: `PidSmc`, `Ctc`, `Smc`, `Iosmc`. Each wraps the
//! core's `ControllerSpec`; gains are keyword arguments (a scalar is
//! broadcast to every joint, a vector of `n` makes an `n`-joint
//! controller) and dotted paths for `with_params`.

use dynamics::controllers::{Ctc, Iosmc, PidSmc, Smc};
use dynamics::params::Params;
use dynamics::ControllerSpec;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

use crate::errors::{type_error, IntoPy};
use crate::scenario::{apply_one, params_dict, path_key};

fn build(
    py: Python<'_>,
    mut spec: ControllerSpec,
    kwargs: &[(&str, Option<&Bound<'_, PyAny>>)],
) -> PyResult<ControllerSpec> {
    for (name, value) in kwargs {
        if let Some(v) = value {
            apply_gain(py, &mut spec, name, v)?;
        }
    }
    spec.validate().py_err(py)?;
    Ok(spec)
}

/// Write one gain, first giving the controller as many joints as a
/// vector value has entries (`PidSmc(kd1=[...7 values])` is a 7-joint
/// controller; its other, uniform gains are broadcast to 7).
fn apply_gain(
    py: Python<'_>,
    spec: &mut ControllerSpec,
    path: &str,
    value: &Bound<'_, PyAny>,
) -> PyResult<()> {
    let is_option = spec.options().iter().any(|(p, _, _)| p == path);
    if !is_option && !path.contains('[') {
        // An unknown path is named before the value is looked at.
        let now = spec.resolve(path).py_err(py)?.shape.len();
        let (data, shape) = crate::convert::to_f64_array(value, path)?;
        if shape.len() == 1 && data.len() > 1 && data.len() != now {
            spec.resize_gains(path, data.len()).py_err(py)?;
        }
    }
    apply_one(py, spec, path, value)
}

/// A controller from a name or a controller object.
pub fn extract_controller(obj: &Bound<'_, PyAny>) -> PyResult<ControllerSpec> {
    let py = obj.py();
    if let Ok(name) = obj.extract::<String>() {
        return ControllerSpec::by_name(&name).py_err(py);
    }
    if let Ok(c) = obj.cast::<PyPidSmc>() {
        return Ok(c.get().inner.clone());
    }
    if let Ok(c) = obj.cast::<PyCtc>() {
        return Ok(c.get().inner.clone());
    }
    if let Ok(c) = obj.cast::<PySmc>() {
        return Ok(c.get().inner.clone());
    }
    if let Ok(c) = obj.cast::<PyIosmc>() {
        return Ok(c.get().inner.clone());
    }
    Err(type_error(
        py,
        "controller",
        format!(
            "controller: expected a name (\"pid_smc\", \"ctc\", \"smc\", \"iosmc\") or a PidSmc/Ctc/Smc/Iosmc object, got {}",
            obj.repr()?
        ),
    ))
}

/// A controller object of the right class for a spec.
pub fn wrap_controller(py: Python<'_>, spec: ControllerSpec) -> PyResult<Py<PyAny>> {
    Ok(match spec {
        ControllerSpec::PidSmc(_) => Py::new(py, PyPidSmc { inner: spec })?.into_any(),
        ControllerSpec::Ctc(_) => Py::new(py, PyCtc { inner: spec })?.into_any(),
        ControllerSpec::Smc(_) => Py::new(py, PySmc { inner: spec })?.into_any(),
        ControllerSpec::Iosmc(_) => Py::new(py, PyIosmc { inner: spec })?.into_any(),
        ControllerSpec::OpenLoop(_) => py.None(),
    })
}

/// Rebuild a controller from its JSON form (used by pickle).
#[pyfunction]
pub fn _controller_from_json(py: Python<'_>, text: &str) -> PyResult<Py<PyAny>> {
    let spec: ControllerSpec = serde_json::from_str(text).map_err(|e| {
        crate::errors::to_py(
            py,
            dynamics::Error::InvalidOption {
                path: "json".into(),
                value: e.to_string(),
                allowed: "a controller written by to_json()".into(),
            },
        )
    })?;
    spec.validate().py_err(py)?;
    wrap_controller(py, spec)
}

macro_rules! common_methods {
    ($ty:ident, $($new:tt)*) => {
        #[pymethods]
        impl $ty {
            $($new)*

            /// The controller's name (`pid_smc`, `ctc`, `smc` or `iosmc`).
            #[getter]
            fn name(&self) -> &'static str {
                self.inner.name()
            }

            /// Every gain as `{name: value}`.
            fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
                params_dict(py, &self.inner, "")
            }

            /// A copy with some gains changed: `c.with_params({"k": 40, "gamma[0]": 30})`.
            fn with_params(&self, py: Python<'_>, params: &Bound<'_, PyDict>) -> PyResult<Self> {
                let mut spec = self.inner.clone();
                for (key, value) in params.iter() {
                    apply_gain(py, &mut spec, &path_key(py, &key)?, &value)?;
                }
                spec.validate().py_err(py)?;
                Ok(Self { inner: spec })
            }

            /// The controller as JSON.
            fn to_json(&self) -> String {
                serde_json::to_string(&self.inner).expect("controller serialises")
            }

            fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
                let f = py.import("pidsmc._core")?.getattr("_controller_from_json")?;
                PyTuple::new(py, [f, PyTuple::new(py, [self.to_json()])?.into_any()])
            }

            fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
                other.cast::<$ty>().map(|o| o.get().inner == self.inner).unwrap_or(false)
            }

            fn __repr__(&self) -> String {
                let items: Vec<String> = self
                    .inner
                    .param_list()
                    .into_iter()
                    .map(|(n, _, v)| {
                        if v.iter().all(|x| *x == v[0]) {
                            format!("{n}={}", v[0])
                        } else {
                            format!("{n}={v:?}")
                        }
                    })
                    .chain(self.inner.options().into_iter().map(|(n, v, _)| format!("{n}={v}")))
                    .collect();
                format!("{}({})", stringify!($ty).trim_start_matches("Py"), items.join(", "))
            }
        }
    };
}

/// The proposed model-free PID-SMC (eqs 25-28), behind the low-pass filter
/// of eq 13. Defaults: Table 1 (`kp = kd1 = 50`, `kd2 = 10`, `k = 50`,
/// `ki = 100`, `a1 = a2 = 5`) and `gamma = 20` rad/s.
#[pyclass(module = "pidsmc._core", name = "PidSmc", frozen)]
#[derive(Clone)]
pub struct PyPidSmc {
    pub inner: ControllerSpec,
}

common_methods!(
    PyPidSmc,
    #[new]
    #[pyo3(signature = (*, kp=None, kd1=None, kd2=None, k=None, ki=None, a1=None, a2=None, gamma=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        kp: Option<&Bound<'_, PyAny>>,
        kd1: Option<&Bound<'_, PyAny>>,
        kd2: Option<&Bound<'_, PyAny>>,
        k: Option<&Bound<'_, PyAny>>,
        ki: Option<&Bound<'_, PyAny>>,
        a1: Option<&Bound<'_, PyAny>>,
        a2: Option<&Bound<'_, PyAny>>,
        gamma: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let spec = build(
            py,
            ControllerSpec::PidSmc(PidSmc::default()),
            &[
                ("kp", kp),
                ("kd1", kd1),
                ("kd2", kd2),
                ("k", k),
                ("ki", ki),
                ("a1", a1),
                ("a2", a2),
                ("gamma", gamma),
            ],
        )?;
        Ok(Self { inner: spec })
    }
);

/// Computed-torque control (Table 1) on the nominal model. Defaults
/// `kp = 100`, `kv = 20`; `friction_compensation` adds the nominal
/// friction (off, as printed); `lpf` puts the filter in front.
#[pyclass(module = "pidsmc._core", name = "Ctc", frozen)]
#[derive(Clone)]
pub struct PyCtc {
    pub inner: ControllerSpec,
}

common_methods!(
    PyCtc,
    #[new]
    #[pyo3(signature = (*, kp=None, kv=None, friction_compensation=None, lpf=None, gamma=None))]
    fn new(
        py: Python<'_>,
        kp: Option<&Bound<'_, PyAny>>,
        kv: Option<&Bound<'_, PyAny>>,
        friction_compensation: Option<&Bound<'_, PyAny>>,
        lpf: Option<&Bound<'_, PyAny>>,
        gamma: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let spec = build(
            py,
            ControllerSpec::Ctc(Ctc::default()),
            &[
                ("kp", kp),
                ("kv", kv),
                ("friction_compensation", friction_compensation),
                ("lpf", lpf),
                ("gamma", gamma),
            ],
        )?;
        Ok(Self { inner: spec })
    }
);

/// Sliding-mode control on the nominal model (Table 1). Defaults
/// `k = 30` (Table 1's `k2`), `phi = 0.05`, `c = 10`.
#[pyclass(module = "pidsmc._core", name = "Smc", frozen)]
#[derive(Clone)]
pub struct PySmc {
    pub inner: ControllerSpec,
}

common_methods!(
    PySmc,
    #[new]
    #[pyo3(signature = (*, k=None, phi=None, c=None, lpf=None, gamma=None))]
    fn new(
        py: Python<'_>,
        k: Option<&Bound<'_, PyAny>>,
        phi: Option<&Bound<'_, PyAny>>,
        c: Option<&Bound<'_, PyAny>>,
        lpf: Option<&Bound<'_, PyAny>>,
        gamma: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let spec = build(
            py,
            ControllerSpec::Smc(Smc::default()),
            &[("k", k), ("phi", phi), ("c", c), ("lpf", lpf), ("gamma", gamma)],
        )?;
        Ok(Self { inner: spec })
    }
);

/// "IOSMC" read as the Slotine-Li adaptive sliding-mode law (docs/model.md section 6.5):
/// Table 1's law on an estimated model whose parameters
/// `(m1, m2, m3, v1, v2, v3, p1, p2, p3)` adapt by `da/dt = Gamma Y^T s`.
/// Defaults `k = 25` (Table 1's `k1`), `phi = 0.05`, `c = 10`;
/// `adaptation_gain` is the diagonal of `Gamma` (0 freezes the estimates).
#[pyclass(module = "pidsmc._core", name = "Iosmc", frozen)]
#[derive(Clone)]
pub struct PyIosmc {
    pub inner: ControllerSpec,
}

common_methods!(
    PyIosmc,
    #[new]
    #[pyo3(signature = (*, k=None, phi=None, c=None, adaptation_gain=None, lpf=None, gamma=None))]
    fn new(
        py: Python<'_>,
        k: Option<&Bound<'_, PyAny>>,
        phi: Option<&Bound<'_, PyAny>>,
        c: Option<&Bound<'_, PyAny>>,
        adaptation_gain: Option<&Bound<'_, PyAny>>,
        lpf: Option<&Bound<'_, PyAny>>,
        gamma: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let spec = build(
            py,
            ControllerSpec::Iosmc(Iosmc::default()),
            &[
                ("k", k),
                ("phi", phi),
                ("c", c),
                ("adaptation_gain", adaptation_gain),
                ("lpf", lpf),
                ("gamma", gamma),
            ],
        )?;
        Ok(Self { inner: spec })
    }
);
