//! Errors of the stack's shared layer.

/// Why a configuration, a spec or a reference could not be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum StackError {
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
    /// Invalid vehicle parameters.
    #[error(transparent)]
    Vehicle(#[from] crate::vehicle::DynamicParamsError),
    /// A spec field out of range.
    #[error(transparent)]
    Spec(#[from] crate::spec::SpecError),
    /// `limit_speed_factor` outside (0, 1].
    #[error("limit_speed_factor must be in (0, 1], got {0}")]
    LimitSpeedFactor(f64),
    /// A feasible reference for a car whose curvature speed limit is not known.
    #[error(
        "no calibrated curvature speed limit for this [vehicle]: run `kfc calibrate --config FILE --json` and put its \
         `fit` in `calibrated_limit` (u0_mps, kappa0_radpm, c)"
    )]
    NoCalibratedLimit,
}
