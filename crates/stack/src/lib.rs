//! What the KFC racing stack's car loop (`kfc-car`), simulator (`kfc-sim`) and Python module
//! share, below the simulator: what to run ([`ReferenceSpec`], [`RunSpec`] and their kinds), the
//! vehicle ([`DynamicParams`]), the configuration and controller factory ([`StackConfig`]), the
//! reference planner ([`planner`]) with the calibrated limit as data ([`calibration`]), the
//! paper's metrics ([`metrics`]) and the MCAP log ([`log`]).
//!
//! ```text
//! kfc-bicycle ← {kfc-core, kfc-trajectory} ← kfc-nmpc ← kfc-stack ← {kfc-sim, kfc-car}
//! ```
//!
//! Nothing here simulates: `kfc-car` links this crate and not the simulator.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

#[cfg(feature = "clap")]
pub mod args;
pub mod calibration;
pub mod car_config;
pub mod clock;
mod config;
pub mod config_file;
mod error;
pub mod fields;
pub mod log;
pub mod metrics;
pub mod planner;
pub mod ros2_section;
mod spec;
pub mod vehicle;
pub mod watchdog;

pub use config::{StackConfig, check_limit_speed_factor};
pub use config_file::{ConfigFileError, ConfigText, FieldOf};
pub use error::StackError;
pub use spec::{ControllerKind, MAX_RUNS, NoiseSettings, PlantKind, ReferenceSpec, RunSpec, Sensing, SpecError, Start};
pub use vehicle::{DynamicParams, DynamicParamsError};

/// The environment variable that names the directory of track files (`<Name>_centerline.csv`,
/// `<Name>_raceline.csv`) when no directory is given.
pub const TRACKS_DIR_ENV: &str = "KFC_TRACKS_DIR";

/// The environment variable that names the folder of reference CSVs of `kfc grid --tables X`
/// when no folder is given.
pub const REFERENCES_DIR_ENV: &str = "KFC_REFERENCES_DIR";

/// The folder of Table X's references: `explicit` when given, else `$KFC_REFERENCES_DIR`, else
/// none. The one default of the CLI and Python.
pub fn references_dir(explicit: Option<std::path::PathBuf>) -> Option<std::path::PathBuf> {
    explicit.or_else(|| std::env::var_os(REFERENCES_DIR_ENV).map(std::path::PathBuf::from))
}

/// Where track names are looked up: `explicit` when given, else `$KFC_TRACKS_DIR`, else none
/// (built-in tracks and file paths only). The one default of the CLI, Python and `kfc-car`.
pub fn tracks_dir(explicit: Option<std::path::PathBuf>) -> Option<std::path::PathBuf> {
    explicit.or_else(|| std::env::var_os(TRACKS_DIR_ENV).map(std::path::PathBuf::from))
}
