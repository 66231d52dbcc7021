//! Errors of the NMPC: one enum per operation.

use thiserror::Error;

/// A setting of [`Settings`](crate::Settings) out of range; names the field.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum SettingsError {
    /// The named field must be finite and strictly positive.
    #[error("NMPC setting `{0}` must be finite and > 0")]
    NotPositive(&'static str),
    /// The named field must be finite and non-negative.
    #[error("NMPC setting `{0}` must be finite and >= 0")]
    Negative(&'static str),
    /// The named field is outside its documented range (the second string).
    #[error("NMPC setting `{0}` is out of range: {1}")]
    OutOfRange(&'static str, &'static str),
    /// The vehicle parameters are invalid.
    #[error(transparent)]
    Vehicle(#[from] kfc_bicycle::ParamsError),
}

/// Why an [`Nmpc`](crate::Nmpc) could not be built.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum NewError {
    /// A setting or vehicle parameter is invalid.
    #[error(transparent)]
    Settings(#[from] SettingsError),
    /// clarabel rejected the QP at setup (dimensions or solver settings).
    #[error("clarabel setup failed: {0}")]
    Solver(#[from] clarabel::solver::implementations::default::SolverError),
}

impl From<kfc_bicycle::ParamsError> for NewError {
    fn from(e: kfc_bicycle::ParamsError) -> Self {
        Self::Settings(SettingsError::Vehicle(e))
    }
}
