//! The stack's configuration: the vehicle, the controllers' tunings and the reference limit,
//! and the controller factory that builds any [`ControllerKind`] from them. The simulator's
//! `SimConfig` and `kfc-car`'s configuration both hold these fields and build controllers here.

use kfc_core::{Controller, Kfc, Params};
use kfc_trajectory::HyperbolaLimit;
use serde::Serialize;

use crate::error::StackError;
use crate::spec::ControllerKind;
use crate::vehicle::DynamicParams;

/// Everything the controllers and the planner need to know about the car.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StackConfig {
    /// The car; the controllers' vehicle `Params` derive from it.
    pub vehicle: DynamicParams,
    /// KFC tuning.
    pub kfc: kfc_core::Settings,
    /// NMPC tuning.
    pub nmpc: kfc_nmpc::Settings,
    /// Tuning of the path-frame flatness controller `kfc-path`.
    pub kfc_path: kfc_core::PathSettings,
    /// When `nmpc-fallback` hands over to `kfc-path`.
    pub fallback: kfc_core::FallbackSettings,
    /// Feasible references use this fraction of the curvature speed limit, in (0, 1] (default
    /// 0.9).
    pub limit_speed_factor: f64,
    /// The curvature speed limit `u_max(κ)` of this car as `kfc calibrate` fits it (the `fit`
    /// of its JSON). `None`: [`crate::calibration::DEFAULT_FIT`] for the default car; another
    /// car needs its fit here (the stack never simulates to find it).
    pub calibrated_limit: Option<HyperbolaLimit>,
}

impl Default for StackConfig {
    fn default() -> Self {
        Self {
            vehicle: DynamicParams::default(),
            kfc: kfc_core::Settings::default(),
            nmpc: kfc_nmpc::Settings::default(),
            kfc_path: kfc_core::PathSettings::default(),
            fallback: kfc_core::FallbackSettings::default(),
            limit_speed_factor: 0.9,
            calibrated_limit: None,
        }
    }
}

crate::read_fields!(StackConfig { vehicle, kfc, nmpc, kfc_path, fallback, limit_speed_factor, calibrated_limit });

impl StackConfig {
    /// The controllers' vehicle parameters.
    pub fn params(&self) -> Params {
        self.vehicle.controller_params()
    }

    /// Check the vehicle, every tuning (by building each controller once), the limit factor and
    /// the calibrated limit.
    ///
    /// # Errors
    /// [`StackError`] naming the section and field.
    pub fn validate(&self) -> Result<(), StackError> {
        self.vehicle.validate()?;
        for kind in ControllerKind::ALL {
            self.controller(kind)?;
        }
        check_limit_speed_factor(self.limit_speed_factor)?;
        if let Some(fit) = &self.calibrated_limit {
            fit.validate()?;
        }
        Ok(())
    }

    /// A fresh controller of `kind`: `nmpc-fallback` judges its NMPC's steps on
    /// [`ModelledTime`](kfc_core::ModelledTime) (from the solver's iterations), so a simulated
    /// run does not depend on the machine's load.
    ///
    /// # Errors
    /// [`StackError::Controller`] or [`StackError::Nmpc`] for invalid settings.
    pub fn controller(&self, kind: ControllerKind) -> Result<Box<dyn Controller + Send>, StackError> {
        self.controller_timed(kind, self.fallback.modelled_time())
    }

    /// A fresh controller of `kind` for a real-time loop: `nmpc-fallback` judges its NMPC's
    /// steps on the monotonic clock (what `kfc-car` runs).
    ///
    /// # Errors
    /// As [`StackConfig::controller`].
    pub fn controller_on_clock(&self, kind: ControllerKind) -> Result<Box<dyn Controller + Send>, StackError> {
        self.controller_timed(kind, kfc_core::WallTime::new(crate::clock::MonotonicClock::new()))
    }

    fn controller_timed<T: kfc_core::StepTimer + Send + 'static>(
        &self,
        kind: ControllerKind,
        timer: T,
    ) -> Result<Box<dyn Controller + Send>, StackError> {
        let params = self.params();
        Ok(match kind {
            ControllerKind::Kfc => Box::new(Kfc::new(params, self.kfc)?),
            ControllerKind::Nmpc => Box::new(kfc_nmpc::Nmpc::new(params, self.nmpc)?),
            ControllerKind::KfcPath => Box::new(kfc_core::PathKfc::new(params, self.kfc_path)?),
            ControllerKind::NmpcFallback => Box::new(kfc_core::Fallback::new(
                kfc_nmpc::Nmpc::new(params, self.nmpc)?,
                kfc_core::PathKfc::new(params, self.kfc_path)?,
                timer,
                self.fallback,
            )?),
        })
    }
}

/// Check `limit_speed_factor`: finite and in (0, 1].
///
/// # Errors
/// [`StackError::LimitSpeedFactor`] with the value.
pub fn check_limit_speed_factor(factor: f64) -> Result<f64, StackError> {
    if factor.is_finite() && factor > 0.0 && factor <= 1.0 {
        Ok(factor)
    } else {
        Err(StackError::LimitSpeedFactor(factor))
    }
}
