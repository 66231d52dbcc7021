#![doc = include_str!("../README.md")]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

// Files by role; the crate's public surface is the one list below (what the stack shares with
// the car, the controllers' and the planner's types, is `kfc-stack`'s, not re-exported here).
mod calibrate;
mod config_file;
mod dynamic;
mod error;
mod experiment;
mod f1tenth;
mod grid;
mod kinematic;
mod noise;
mod plant;
mod runner;
mod watchdog;

pub use calibrate::{
    CalibrationError, CalibrationPoint, CalibrationResult, CalibrationSettings, calibrate, default_calibration,
    default_hyperbola, fit_hyperbola,
};
pub use config_file::{ConfigFileError, SectionError};
pub use dynamic::{
    DynamicParams, DynamicParamsError, DynamicPlant, DynamicState, KINEMATIC_RELAX_S, MAX_STEP_S, rear_axle_state,
};
pub use error::SimError;
pub use experiment::{
    Cell, CellRun, ConfigError, ControllerKind, MAX_RUNS, Overrides, PlantKind, Sensing, SimConfig, Summary,
    check_plant_mu_scale, feasible_limit, kfc_path_model, reference, run_cell,
};
pub use f1tenth::{F1tenthParams, F1tenthParamsError, rear_axle_state_from_body_velocity};
pub use grid::{
    CSV_HEADER, MAX_GRID_A_MAX_MPS2, MAX_JOBS, PAPER_TABLES_CSV, PaperGrid, PaperRow, RACELINE_SCALES,
    REFERENCES_TABLE, TABLES, csv_row, markdown_report, paper_rows, paper_track_name, raceline_report, reference_track,
    references_report, run_grid, summary_report,
};
pub use kfc_stack::metrics::RunMetrics;
pub use kinematic::KinematicPlant;
pub use noise::{Delay, Noise, NoiseSettings};
pub use plant::{PlantStepError, SimPlant, advance_checked, reset_checked};
pub use runner::{MAX_STEPS, OPEN_END_TOLERANCE_M, RunError, RunResult, RunSettings, Start, Trace, run, start_state};
pub use watchdog::{BRIDGE_STEP_NS, CommandWatch, WatchNotice, publish_every};
