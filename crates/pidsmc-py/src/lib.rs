//! Python bindings of the `pidsmc` core: conversion, validation and error
//! mapping only; the physics lives in `crates/dynamics`.

mod arm;
mod batch;
mod controllers;
mod convert;
mod errors;
mod interrupt;
mod pools;
mod robot_model;
mod scenario;
mod simulate;

use pyo3::prelude::*;
use pyo3::types::PyTuple;

/// The paper's standard test with the defaults of docs/model.md (section 8).
#[pyfunction]
fn paper_scenario() -> scenario::PyScenario {
    scenario::PyScenario {
        inner: dynamics::Scenario::paper(),
    }
}

/// The rules of `ArmScenario::standard` (docs/model.md section 17) as the
/// core holds them, for the report that states them.
fn standard_rule(py: Python<'_>) -> PyResult<Bound<'_, pyo3::types::PyDict>> {
    use dynamics::arm::{StandardRule, TORQUE_FACTOR, TORQUE_FLOOR, VOLTAGE_SCALE};
    let r = StandardRule::default();
    let d = pyo3::types::PyDict::new(py);
    d.set_item("range_fraction", r.range_fraction)?;
    d.set_item("speed_fraction", r.speed_fraction)?;
    d.set_item("free_half_range", r.free_half_range)?;
    d.set_item("free_speed", r.free_speed)?;
    d.set_item("disturbance_fraction", r.disturbance_fraction)?;
    d.set_item("payload_fraction", r.payload_fraction)?;
    d.set_item("voltage_scale", VOLTAGE_SCALE)?;
    d.set_item("torque_factor", TORQUE_FACTOR)?;
    d.set_item("torque_floor", TORQUE_FLOOR)?;
    Ok(d)
}

/// The instruction set the core's batch kernel runs on: `"baseline"`
/// (SSE2 on x86-64) or `"v3"` (x86-64-v3: AVX2, FMA), chosen once at the
/// first run (the best the CPU has, or `PIDSMC_SIMD`), unless forced. The
/// level never changes a result.
#[pyfunction]
fn simd_level() -> &'static str {
    dynamics::simd::active().as_str()
}

/// The SIMD levels this CPU can run (`"baseline"` first).
#[pyfunction]
fn _simd_levels() -> Vec<&'static str> {
    dynamics::simd::Level::ALL
        .iter()
        .filter(|l| **l != dynamics::simd::Level::Auto && l.available())
        .map(|l| l.as_str())
        .collect()
}

/// Force the batch kernel's SIMD level process-wide (`"auto"`,
/// `"baseline"`, `"v3"`), for tests and benchmarks; returns the level now
/// active. Raises `ValueError` for an unknown name or a level this CPU
/// lacks (the active level is kept).
#[pyfunction]
fn _force_simd(level: &str) -> PyResult<&'static str> {
    use dynamics::simd::{force, Level};
    let Some(l) = Level::parse(level) else {
        let names: Vec<&str> = Level::ALL.iter().map(|l| l.as_str()).collect();
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "unknown SIMD level '{level}'; known levels: {}",
            names.join(", ")
        )));
    };
    force(l)
        .map(|l| l.as_str())
        .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))
}

/// The extension module `pidsmc._core`.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<scenario::PyScenario>()?;
    m.add_class::<scenario::PyRobot>()?;
    m.add_class::<controllers::PyPidSmc>()?;
    m.add_class::<controllers::PyCtc>()?;
    m.add_class::<controllers::PySmc>()?;
    m.add_class::<controllers::PyIosmc>()?;
    m.add_class::<simulate::PySimResult>()?;
    m.add_class::<robot_model::PyRobotModel>()?;
    m.add_class::<arm::PyArmScenario>()?;
    m.add_function(wrap_pyfunction!(robot_model::robot_from_urdf, m)?)?;
    m.add_function(wrap_pyfunction!(robot_model::robot_from_urdf_string, m)?)?;
    m.add_function(wrap_pyfunction!(robot_model::robot_from_dh, m)?)?;
    m.add_function(wrap_pyfunction!(robot_model::robot_library, m)?)?;
    m.add_function(wrap_pyfunction!(robot_model::robot_names, m)?)?;
    m.add_function(wrap_pyfunction!(paper_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::simulate, m)?)?;
    m.add_function(wrap_pyfunction!(simulate::max_stable_dt, m)?)?;
    m.add_function(wrap_pyfunction!(batch::run_batch, m)?)?;
    m.add_function(wrap_pyfunction!(batch::validate_batch, m)?)?;
    m.add_function(wrap_pyfunction!(controllers::_controller_from_json, m)?)?;
    m.add_function(wrap_pyfunction!(batch::max_threads, m)?)?;
    m.add_function(wrap_pyfunction!(simd_level, m)?)?;
    m.add_function(wrap_pyfunction!(_simd_levels, m)?)?;
    m.add_function(wrap_pyfunction!(_force_simd, m)?)?;
    m.add("MAX_STEPS", dynamics::scenario::MAX_STEPS)?;
    m.add("STANDARD_RULE", standard_rule(m.py())?)?;
    m.add("GRID_TOLERANCE", dynamics::scenario::GRID_TOLERANCE)?;
    // Every run status the core can produce, so the Python enum
    // `pidsmc.Status` is tested against the core's vocabulary.
    let statuses: Vec<&str> = dynamics::Status::ALL.iter().map(|s| s.as_str()).collect();
    m.add("STATUSES", PyTuple::new(m.py(), statuses)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
