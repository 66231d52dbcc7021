#![doc = include_str!("../README.md")]

mod bridge;
mod controller;
mod convert;
mod error;
mod f1tenth;
mod params;
mod plant;
mod sim;
mod track;
mod trajectory;

use pyo3::prelude::*;

/// The compiled part of the `kfc` Python package (`kfc._kfc`).
#[pymodule]
fn _kfc(m: &Bound<'_, PyModule>) -> PyResult<()> {
    error::register(m)?;
    m.add_class::<track::Track>()?;
    m.add_class::<trajectory::Trajectory>()?;
    m.add_class::<params::PyParams>()?;
    m.add_class::<controller::Controller>()?;
    m.add_class::<controller::Kfc>()?;
    m.add_class::<controller::Status>()?;
    m.add_class::<plant::Plant>()?;
    m.add_function(wrap_pyfunction!(controller::controller, m)?)?;
    m.add_function(wrap_pyfunction!(controller::controller_names, m)?)?;
    m.add_function(wrap_pyfunction!(sim::run, m)?)?;
    m.add_function(wrap_pyfunction!(sim::run_trace, m)?)?;
    m.add_function(wrap_pyfunction!(sim::reference, m)?)?;
    m.add_function(wrap_pyfunction!(sim::paper_cells, m)?)?;
    m.add_function(wrap_pyfunction!(sim::run_grid, m)?)?;
    m.add_function(wrap_pyfunction!(sim::calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(sim::default_config, m)?)?;
    m.add_function(wrap_pyfunction!(sim::read_log, m)?)?;
    m.add_function(wrap_pyfunction!(f1tenth::vehicle_from_f1tenth, m)?)?;
    m.add_function(wrap_pyfunction!(f1tenth::rear_axle_state, m)?)?;
    m.add_class::<bridge::BridgeSim>()?;
    m.add_class::<bridge::BridgeTick>()?;
    m.add_function(wrap_pyfunction!(bridge::car_config, m)?)?;
    m.add_function(wrap_pyfunction!(bridge::car_reference, m)?)?;
    m.add_function(wrap_pyfunction!(bridge::quantile, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
