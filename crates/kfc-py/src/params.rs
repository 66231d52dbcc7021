//! `kfc.Params`: the vehicle constants of the kinematic bicycle.

use kfc_core::Params;
use pyo3::prelude::*;

use crate::convert;
use crate::error::Error;

/// Vehicle constants of the kinematic bicycle (F1tenth defaults), built from a dict of the
/// core's `Params` fields (`lf_m`, `lr_m`, `steer_max_rad`, ...; missing ones take the defaults).
#[pyclass(module = "kfc", name = "Params", frozen)]
#[derive(Clone)]
pub struct PyParams {
    /// The core parameters.
    pub inner: Params,
}

/// `obj` as `Params`: a `kfc.Params`, a dict, or `None` for the defaults.
///
/// # Errors
/// [`Error::Settings`] naming a bad field.
pub fn extract(obj: Option<&Bound<'_, PyAny>>) -> Result<Params, Error> {
    if let Some(p) = obj.and_then(|o| o.cast::<PyParams>().ok()) {
        return Ok(p.get().inner);
    }
    convert::from_py("params", obj)
}

#[pymethods]
impl PyParams {
    /// The controllers' parameters for a car given as a dict of the dynamic car's
    /// `DynamicParams` (the `vehicle` section; `kfc.vehicle_from_f1tenth` gives one): its
    /// geometry, limits, μ and top speed (`DynamicParams::controller_params`).
    #[staticmethod]
    fn from_vehicle(vehicle: &Bound<'_, PyAny>) -> Result<Self, Error> {
        let vehicle: kfc_sim::DynamicParams = convert::from_py("vehicle", Some(vehicle))?;
        vehicle.validate()?;
        Ok(Self { inner: vehicle.controller_params() })
    }

    #[new]
    #[pyo3(signature = (fields = None))]
    fn new(fields: Option<&Bound<'_, PyAny>>) -> Result<Self, Error> {
        Ok(Self { inner: convert::from_py("params", fields)? })
    }

    /// Every field as a dict.
    fn to_dict<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyAny>, Error> {
        convert::to_py(py, &self.inner)
    }

    /// Check every field (the core's `validate`); raises `kfc.SettingsError` naming the first
    /// bad one.
    fn validate(&self) -> Result<(), Error> {
        Ok(self.inner.validate()?)
    }

    /// Wheelbase `L = lf + lr`, m.
    #[getter]
    fn wheelbase_m(&self) -> f64 {
        self.inner.wheelbase_m()
    }

    fn __repr__(&self) -> String {
        format!("{:?}", self.inner)
    }

    fn __eq__(&self, other: &Self) -> bool {
        self.inner == other.inner
    }
}
