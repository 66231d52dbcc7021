//! `kfc.Plant`: a simulated car stepped from Python.

use std::sync::{Mutex, PoisonError};

use kfc_core::{Command, DriveMode, State};
use kfc_sim::{PlantKind, SimConfig, SimPlant};
use pyo3::prelude::*;

use crate::convert::{self, Int};
use crate::error::Error;

/// A simulated car: `"dynamic"` (single-track model with tyres and the low-level speed and
/// steering loops) or `"kinematic"` (the controllers' own model). `config` is a dict of the
/// simulator's `SimConfig` (its `vehicle` section sets the car).
#[pyclass(module = "kfc")]
pub struct Plant {
    // pyo3 needs `Sync`; every method takes `&self` / `&mut self` under pyo3's borrow flag, so
    // the mutex is never contended.
    inner: Mutex<Box<dyn SimPlant>>,
}

impl Plant {
    fn plant(&mut self) -> &mut dyn SimPlant {
        self.inner.get_mut().unwrap_or_else(PoisonError::into_inner).as_mut()
    }
}

#[pymethods]
impl Plant {
    #[new]
    #[pyo3(signature = (kind = "dynamic", config = None))]
    fn new(kind: &str, config: Option<&Bound<'_, PyAny>>) -> Result<Self, Error> {
        let kind: PlantKind = kind.parse().map_err(Error::Settings)?;
        let config: SimConfig = convert::from_py("config", config)?;
        Ok(Self { inner: Mutex::new(config.plant(kind)?) })
    }

    /// `"dynamic"` or `"kinematic"`.
    #[getter]
    fn name(&mut self) -> &'static str {
        self.plant().name()
    }

    /// Put the car at the rear-axle state (`x_m`, `y_m` m, `theta_rad` rad, `v_mps` m/s),
    /// wheels straight, no slip.
    ///
    /// Raises `kfc.SettingsError` for a value that is not finite.
    fn reset(&mut self, x_m: f64, y_m: f64, theta_rad: f64, v_mps: f64) -> Result<(), Error> {
        Ok(kfc_sim::reset_checked(self.plant(), &State { x_m, y_m, theta_rad, v_mps })?)
    }

    /// Drive towards the commanded `speed_mps` (m/s) and `steer_rad` (rad) for `substeps`
    /// integration steps of `dt_s` (s) each. `mode`: `"drive"`, `"brake"` or `"idle"`. Raises
    /// `kfc.SettingsError` for `dt_s` outside (0, 1] s, `substeps` outside 1 to 100000, or a
    /// speed or steering angle that is not finite.
    #[pyo3(signature = (speed_mps, steer_rad, dt_s, mode = "drive", substeps = Int(1)))]
    fn advance(
        &mut self,
        speed_mps: f64,
        steer_rad: f64,
        dt_s: f64,
        mode: &str,
        substeps: Int<u64>,
    ) -> Result<(), Error> {
        let mode: DriveMode = convert::parse("mode", &serde_json::Value::from(mode).to_string())?;
        let command = Command { speed_mps, steer_rad, accel_mps2: 0.0, mode };
        Ok(kfc_sim::advance_checked(self.plant(), &command, dt_s, substeps.0)?)
    }

    /// True rear-axle state `(x_m, y_m, theta_rad, v_mps)`.
    fn state(&mut self) -> (f64, f64, f64, f64) {
        let s = self.plant().state();
        (s.x_m, s.y_m, s.theta_rad, s.v_mps)
    }

    /// Actual steering angle, rad.
    #[getter]
    fn steer_rad(&mut self) -> f64 {
        self.plant().steer_rad()
    }

    /// Actual yaw rate, rad/s.
    #[getter]
    fn yaw_rate_radps(&mut self) -> f64 {
        self.plant().yaw_rate_radps()
    }

    fn __repr__(&mut self) -> String {
        format!("Plant({:?})", self.plant().name())
    }
}
