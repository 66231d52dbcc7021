#![no_std]
#![doc = include_str!("../README.md")]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

mod command;
mod controller;
mod error;
mod fallback;
pub mod flatness;
pub mod monitor;
mod path_kfc;
mod settings;
mod tick;
mod traits;

pub use command::{Command, DriveMode, Output, Status};
pub use controller::Kfc;
pub use error::{SettingsError, StepError};
pub use fallback::{Fallback, FallbackSettings, ModelledTime, StepTimer, WallTime};
pub use monitor::{FaultCount, MonitorLimits, MonitorSettings, StateFault, StateMonitor};
pub use path_kfc::{GOVERNOR_PERIOD, GovernorGrip, PathKfc, PathSettings, SpeedGovernor};
pub use settings::Settings;
pub use tick::{BrakeReason, TickOutcome, TickSettings, tick};
pub use traits::{Clock, Controller, Measurement, Plant, TransportError};

pub use kfc_bicycle::{FlatSample, Params, Reference, State};
