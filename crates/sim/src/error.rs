//! Errors of the simulator.

/// Why an experiment could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A track could not be loaded.
    #[error(transparent)]
    Track(#[from] kfc_trajectory::TrackError),
    /// The reference trajectory could not be built.
    #[error("reference trajectory: {0}")]
    Trajectory(#[from] kfc_trajectory::TrajectoryError),
    /// Invalid controller settings.
    #[error(transparent)]
    Controller(#[from] kfc_core::SettingsError),
    /// Invalid NMPC settings, or its QP could not be set up.
    #[error("NMPC: {0}")]
    Nmpc(#[from] kfc_nmpc::NewError),
    /// Invalid vehicle parameters of the dynamic plant.
    #[error(transparent)]
    Vehicle(#[from] crate::dynamic::DynamicParamsError),
    /// A top-level configuration field out of range.
    #[error(transparent)]
    Config(#[from] crate::experiment::ConfigError),
    /// Invalid run settings.
    #[error(transparent)]
    Run(#[from] crate::runner::RunError),
    /// The calibration experiment failed.
    #[error("calibration: {0}")]
    Calibration(#[from] crate::calibrate::CalibrationError),
    /// A grid worker stopped without a result.
    #[error("grid: {0}")]
    Grid(String),
}
