//! Errors of the simulator.

use kfc_stack::StackError;

/// Why an experiment could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// What the stack refused: a track, a reference, a controller's or the vehicle's settings,
    /// a spec field, the reference limit ([`StackError`] names which).
    #[error(transparent)]
    Stack(#[from] StackError),
    /// A top-level configuration field out of range.
    #[error(transparent)]
    Config(#[from] crate::experiment::ConfigError),
    /// Invalid run settings.
    #[error(transparent)]
    Run(#[from] crate::runner::RunError),
    /// The calibration experiment failed.
    #[error("calibration: {0}")]
    Calibration(#[from] crate::calibrate::CalibrationError),
    /// A grid asked for a number of worker threads outside 1 to [`crate::MAX_JOBS`].
    #[error("jobs = {0} is out of range: 1 to {max} worker threads", max = crate::MAX_JOBS)]
    Jobs(usize),
    /// A table name that is none of [`crate::TABLES`].
    #[error("unknown table `{0}` (one of {names})", names = crate::TABLES.join(", "))]
    UnknownTable(String),
    /// A grid without a controller to run.
    #[error("a grid needs at least one controller")]
    NoController,
    /// A grid worker stopped without the result of a cell.
    #[error("a grid worker stopped without the result of cell {0}")]
    WorkerStopped(usize),
}

/// The stack's errors, also from their own types through [`StackError`].
macro_rules! through_stack {
    ($($t:ty),* $(,)?) => {$(
        impl From<$t> for SimError {
            fn from(e: $t) -> Self {
                Self::Stack(e.into())
            }
        }
    )*};
}

through_stack!(
    kfc_trajectory::TrackError,
    kfc_trajectory::TrajectoryError,
    kfc_core::SettingsError,
    kfc_nmpc::NewError,
    kfc_stack::DynamicParamsError,
    kfc_stack::SpecError,
);
