//! Errors of the core: small, `Copy`, one enum per operation.

use core::fmt;

/// A control step that could not produce a safe command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum StepError {
    /// The measured state has a NaN or infinite component.
    NonFiniteState,
    /// The reference sample has a NaN or infinite component.
    NonFiniteReference,
    /// The time stamp is NaN or infinite.
    NonFiniteTime,
    /// The controller's settings are invalid (see [`SettingsError`]).
    InvalidSettings(SettingsError),
}

impl fmt::Display for StepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NonFiniteState => f.write_str("measured state is not finite"),
            Self::NonFiniteReference => f.write_str("reference sample is not finite"),
            Self::NonFiniteTime => f.write_str("time stamp is not finite"),
            Self::InvalidSettings(e) => write!(f, "invalid controller settings: {e}"),
        }
    }
}

impl core::error::Error for StepError {}

/// A controller setting out of range; names the field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum SettingsError {
    /// The named field must be finite and strictly positive.
    NotPositive(&'static str),
    /// The named field must be finite and non-negative.
    Negative(&'static str),
    /// The named field exceeds its bound (described in words).
    AtMost {
        /// The field.
        name: &'static str,
        /// Its bound, in words.
        bound: &'static str,
    },
    /// The vehicle parameters are invalid.
    Vehicle(kfc_bicycle::ParamsError),
}

impl fmt::Display for SettingsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotPositive(name) => write!(f, "setting `{name}` must be finite and > 0"),
            Self::Negative(name) => write!(f, "setting `{name}` must be finite and >= 0"),
            Self::AtMost { name, bound } => write!(f, "setting `{name}` must be at most {bound}"),
            Self::Vehicle(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for SettingsError {}

impl From<kfc_bicycle::ParamsError> for SettingsError {
    fn from(e: kfc_bicycle::ParamsError) -> Self {
        Self::Vehicle(e)
    }
}
