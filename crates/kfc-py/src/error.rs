//! Each core error as its own Python exception, all under `kfc.KfcError` (a `ValueError`), with
//! the core's message.

use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

create_exception!(kfc, KfcError, PyValueError, "Base class of every error raised by the kfc module.");
create_exception!(
    kfc,
    TrackError,
    KfcError,
    "A track could not be loaded: the message names the file and line (`file:line: problem`)."
);
create_exception!(kfc, TrajectoryError, KfcError, "A reference trajectory could not be built from its settings.");
create_exception!(
    kfc,
    SettingsError,
    KfcError,
    "Invalid settings, parameters or names: the message names the bad field (or lists the valid names)."
);
create_exception!(kfc, StepError, KfcError, "A control step could not produce a safe command (non-finite input).");
create_exception!(kfc, SimError, KfcError, "A simulation, grid or calibration could not run.");
create_exception!(kfc, LogError, KfcError, "An MCAP log could not be read: the message names the file.");

/// Any error of the bindings, converted to its Python exception at the boundary.
#[derive(Debug)]
pub enum Error {
    /// Already a Python exception (argument conversion, `json.dumps`).
    Py(PyErr),
    /// `kfc.TrackError`.
    Track(String),
    /// `kfc.TrajectoryError`.
    Trajectory(String),
    /// `kfc.SettingsError`.
    Settings(String),
    /// `kfc.StepError`.
    Step(kfc_core::StepError),
    /// `kfc.SimError`.
    Sim(String),
    /// `kfc.LogError`.
    Log(String),
}

impl From<Error> for PyErr {
    fn from(e: Error) -> Self {
        match e {
            Error::Py(e) => e,
            Error::Track(m) => TrackError::new_err(m),
            Error::Trajectory(m) => TrajectoryError::new_err(m),
            Error::Settings(m) => SettingsError::new_err(m),
            Error::Step(e) => StepError::new_err(e.to_string()),
            Error::Sim(m) => SimError::new_err(m),
            Error::Log(m) => LogError::new_err(m),
        }
    }
}

impl From<PyErr> for Error {
    fn from(e: PyErr) -> Self {
        Self::Py(e)
    }
}

impl From<kfc_trajectory::TrackError> for Error {
    fn from(e: kfc_trajectory::TrackError) -> Self {
        Self::Track(e.to_string())
    }
}

impl From<kfc_trajectory::TrajectoryError> for Error {
    fn from(e: kfc_trajectory::TrajectoryError) -> Self {
        Self::Trajectory(e.to_string())
    }
}

impl From<kfc_sim::PlantStepError> for Error {
    fn from(e: kfc_sim::PlantStepError) -> Self {
        Self::Settings(e.to_string())
    }
}

impl From<kfc_core::SettingsError> for Error {
    fn from(e: kfc_core::SettingsError) -> Self {
        Self::Settings(e.to_string())
    }
}

impl From<kfc_bicycle::ParamsError> for Error {
    fn from(e: kfc_bicycle::ParamsError) -> Self {
        Self::Settings(e.to_string())
    }
}

impl From<kfc_sim::DynamicParamsError> for Error {
    fn from(e: kfc_sim::DynamicParamsError) -> Self {
        Self::Settings(e.to_string())
    }
}

impl From<kfc_sim::RunError> for Error {
    fn from(e: kfc_sim::RunError) -> Self {
        Self::Settings(e.to_string())
    }
}

impl From<kfc_sim::ConfigError> for Error {
    fn from(e: kfc_sim::ConfigError) -> Self {
        Self::Settings(e.to_string())
    }
}

impl From<kfc_core::StepError> for Error {
    fn from(e: kfc_core::StepError) -> Self {
        Self::Step(e)
    }
}

impl From<kfc_sim::CalibrationError> for Error {
    fn from(e: kfc_sim::CalibrationError) -> Self {
        Self::Sim(format!("calibration: {e}"))
    }
}

impl From<kfc_stack::log::LogError> for Error {
    fn from(e: kfc_stack::log::LogError) -> Self {
        Self::Log(e.to_string())
    }
}

impl From<kfc_sim::SimError> for Error {
    /// The class follows the cause; the message is the simulator's own.
    fn from(e: kfc_sim::SimError) -> Self {
        use kfc_sim::SimError as S;
        let message = e.to_string();
        match e {
            S::Stack(kfc_stack::StackError::Track(_)) => Self::Track(message),
            S::Stack(kfc_stack::StackError::Trajectory(_)) => Self::Trajectory(message),
            S::ReferenceTrack { .. } => Self::Track(message),
            S::Stack(_)
            | S::Run(_)
            | S::Config(_)
            | S::UnknownTable(_)
            | S::NoController
            | S::NoReferencesDir
            | S::ReferencesDir { .. }
            | S::NoReferences(_) => Self::Settings(message),
            _ => Self::Sim(message),
        }
    }
}

/// Register the exception classes on the module.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("KfcError", py.get_type::<KfcError>())?;
    m.add("TrackError", py.get_type::<TrackError>())?;
    m.add("TrajectoryError", py.get_type::<TrajectoryError>())?;
    m.add("SettingsError", py.get_type::<SettingsError>())?;
    m.add("StepError", py.get_type::<StepError>())?;
    m.add("SimError", py.get_type::<SimError>())?;
    m.add("LogError", py.get_type::<LogError>())?;
    Ok(())
}

impl From<kfc_sim::F1tenthParamsError> for Error {
    fn from(e: kfc_sim::F1tenthParamsError) -> Self {
        Self::Settings(e.to_string())
    }
}

impl From<kfc_stack::ConfigFileError> for Error {
    /// `file:line: [section] field: problem`, the stack's one configuration error.
    fn from(e: kfc_stack::ConfigFileError) -> Self {
        Self::Settings(e.to_string())
    }
}
