//! numpy <-> Rust conversions, with errors that name the parameter.

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::errors::type_error;
use dynamics::{M3, V3};

/// Any array-like of numbers -> (flat row-major values, shape).
pub fn to_f64_array(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<f64>, Vec<usize>)> {
    let py = obj.py();
    if obj.is_instance_of::<pyo3::types::PyString>() || obj.is_none() {
        return Err(type_error(
            py,
            name,
            format!(
                "{name}: expected a number or an array of numbers, got {}",
                describe(obj)
            ),
        ));
    }
    let np = py.import("numpy")?;
    let kw = pyo3::types::PyDict::new(py);
    kw.set_item("dtype", "float64")?;
    let arr = np.call_method("asarray", (obj,), Some(&kw)).map_err(|_| {
        type_error(
            py,
            name,
            format!(
                "{name}: expected a number or an array of numbers, got {}",
                describe(obj)
            ),
        )
    })?;
    let arr = arr.cast_into::<PyArrayDyn<f64>>().map_err(|_| {
        type_error(
            py,
            name,
            format!("{name}: could not convert {} to float64", describe(obj)),
        )
    })?;
    let ro = arr.readonly();
    let shape = ro.shape().to_vec();
    let data: Vec<f64> = ro.as_array().iter().copied().collect();
    Ok((data, shape))
}

fn describe(obj: &Bound<'_, PyAny>) -> String {
    let t = obj
        .get_type()
        .name()
        .map(|n| n.to_string())
        .unwrap_or_else(|_| "?".into());
    let r = obj.repr().map(|r| r.to_string()).unwrap_or_default();
    let r: String = r.chars().take(60).collect();
    format!("{t} {r}")
}

/// A batch of 3-vectors: `(3,)` -> one, `(n, 3)` -> n. Returns the rows and
/// whether the input was a single vector.
pub fn rows3(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<(Vec<V3>, bool)> {
    let (data, shape) = to_f64_array(obj, name)?;
    let single = match shape.as_slice() {
        [3] => true,
        [_, 3] => false,
        _ => return Err(shape_error(obj.py(), name, &shape)),
    };
    if let Some(i) = data.iter().position(|v| !v.is_finite()) {
        return Err(crate::errors::to_py(
            obj.py(),
            dynamics::Error::InvalidValue {
                path: format!("{name}[{}]", i),
                value: data[i],
                allowed: "finite".into(),
            },
        ));
    }
    Ok((data.chunks_exact(3).map(V3::from_column_slice).collect(), single))
}

fn shape_error(py: Python<'_>, name: &str, shape: &[usize]) -> PyErr {
    crate::errors::to_py(
        py,
        dynamics::Error::Shape {
            path: name.into(),
            expected: "(3,) or (n, 3)".into(),
            got: format!("shape {shape:?}"),
        },
    )
}

/// Rows of 3-vectors back to numpy: `(3,)` or `(n, 3)`.
pub fn vec_out<'py>(py: Python<'py>, rows: &[V3], single: bool) -> Bound<'py, PyAny> {
    if single {
        Array1::from_iter(rows[0].iter().copied())
            .into_pyarray(py)
            .into_any()
    } else {
        let flat: Vec<f64> = rows.iter().flat_map(|r| r.iter().copied()).collect();
        Array2::from_shape_vec((rows.len(), 3), flat)
            .expect("n x 3")
            .into_pyarray(py)
            .into_any()
    }
}

/// 3x3 matrices back to numpy: `(3, 3)` or `(n, 3, 3)`, row-major as numpy
/// expects (nalgebra stores column-major).
pub fn mat_out<'py>(py: Python<'py>, mats: &[M3], single: bool) -> Bound<'py, PyAny> {
    let flat: Vec<f64> = mats
        .iter()
        .flat_map(|m| (0..3).flat_map(move |i| (0..3).map(move |j| m[(i, j)])))
        .collect();
    if single {
        Array2::from_shape_vec((3, 3), flat)
            .expect("3 x 3")
            .into_pyarray(py)
            .into_any()
    } else {
        Array3::from_shape_vec((mats.len(), 3, 3), flat)
            .expect("n x 3 x 3")
            .into_pyarray(py)
            .into_any()
    }
}

/// A flat row-major parameter value as a Python float or numpy array.
pub fn param_out<'py>(py: Python<'py>, data: &[f64], dims: &[usize]) -> PyResult<Bound<'py, PyAny>> {
    if dims.is_empty() {
        return Ok(pyo3::types::PyFloat::new(py, data[0]).into_any());
    }
    let arr = numpy::PyArray1::from_slice(py, data);
    Ok(arr.reshape(dims.to_vec())?.into_any())
}

/// A real number argument, or a `ParameterTypeError` naming it.
pub fn real_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<f64> {
    if obj.is_instance_of::<pyo3::types::PyBool>() || obj.is_instance_of::<pyo3::types::PyString>() {
        return Err(type_error(
            obj.py(),
            name,
            format!("{name}: expected a real number, got {}", describe(obj)),
        ));
    }
    obj.extract::<f64>().map_err(|_| {
        type_error(
            obj.py(),
            name,
            format!("{name}: expected a real number, got {}", describe(obj)),
        )
    })
}

/// An integer argument, or a `ParameterTypeError` naming it.
pub fn int_arg(obj: &Bound<'_, PyAny>, name: &str) -> PyResult<i64> {
    if obj.is_instance_of::<pyo3::types::PyBool>() {
        return Err(type_error(
            obj.py(),
            name,
            format!("{name}: expected an integer, got {}", describe(obj)),
        ));
    }
    obj.extract::<i64>().map_err(|_| {
        type_error(
            obj.py(),
            name,
            format!("{name}: expected an integer, got {}", describe(obj)),
        )
    })
}
