#![doc = include_str!("../README.md")]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

mod controller;
mod error;
mod grip;
mod problem;
mod qp;
mod sqp;
mod status;
mod workspace;

pub use controller::Nmpc;
pub use error::{NewError, SettingsError};
pub use problem::{MAX_HORIZON, QpForm, Settings};
pub use status::{QpStatus, StepInfo};
