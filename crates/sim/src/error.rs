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
    /// Table X asked for without the folder of its references.
    #[error(
        "table X runs the references of a folder: give it (`kfc grid --references DIR`, `references=` in Python) or set ${env}",
        env = kfc_stack::REFERENCES_DIR_ENV
    )]
    NoReferencesDir,
    /// The folder of Table X's references cannot be listed.
    #[error("references folder {}: {source}", dir.display())]
    ReferencesDir {
        /// The folder.
        dir: std::path::PathBuf,
        /// Why it cannot be listed.
        source: std::io::Error,
    },
    /// The folder of Table X's references holds no `*.csv`.
    #[error("references folder {}: no *.csv file in it", .0.display())]
    NoReferences(std::path::PathBuf),
    /// A Table X reference whose track (its file name up to the first `_`) is unknown.
    #[error("reference {}: its track `{track}` (the file name up to its first `_`) is not known: {source}", file.display())]
    ReferenceTrack {
        /// The reference file.
        file: std::path::PathBuf,
        /// The track its name gives.
        track: String,
        /// Why the track was not found.
        source: Box<kfc_trajectory::TrackError>,
    },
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
