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
    /// A run or reference spec field out of range.
    #[error(transparent)]
    Spec(#[from] kfc_stack::SpecError),
    /// `limit_speed_factor` outside (0, 1], or no calibrated limit for the car.
    #[error("{0}")]
    Limit(String),
    /// A grid worker stopped without a result.
    #[error("grid: {0}")]
    Grid(String),
}

impl From<kfc_stack::StackError> for SimError {
    fn from(e: kfc_stack::StackError) -> Self {
        use kfc_stack::StackError as E;
        match e {
            E::Track(e) => Self::Track(e),
            E::Trajectory(e) => Self::Trajectory(e),
            E::Controller(e) => Self::Controller(e),
            E::Nmpc(e) => Self::Nmpc(e),
            E::Vehicle(e) => Self::Vehicle(e),
            E::Spec(e) => Self::Spec(e),
            other => Self::Limit(other.to_string()),
        }
    }
}
