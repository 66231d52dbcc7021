#![doc = include_str!("../README.md")]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod calibrate;
pub mod clock;
pub mod config_file;
pub mod dynamic;
mod error;
pub mod experiment;
pub mod f1tenth;
pub mod grid;
pub mod kinematic;
pub mod log;
pub mod metrics;
pub mod noise;
pub mod plant;
pub mod runner;

pub use calibrate::{
    CalibrationError, CalibrationPoint, CalibrationResult, CalibrationSettings, calibrate, default_calibration,
    default_hyperbola, fit_hyperbola,
};
pub use config_file::{ConfigFileError, SectionError};
pub use dynamic::{DynamicParams, DynamicParamsError, DynamicPlant, DynamicState, rear_axle_state};
pub use error::SimError;
pub use experiment::{Cell, ControllerKind, PlantKind, Sensing, SimConfig, Summary};
pub use f1tenth::{F1tenthParams, F1tenthParamsError, rear_axle_state_from_body_velocity};
pub use kinematic::KinematicPlant;
pub use metrics::RunMetrics;
pub use noise::NoiseSettings;
pub use plant::SimPlant;
pub use runner::{RunError, RunResult, RunSettings, Start, Trace, run};
