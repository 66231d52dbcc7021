#![no_std]
#![doc = include_str!("../README.md")]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

mod flat;
pub mod geometry;
pub mod model;
mod params;
mod state;

pub use flat::{Circle, FlatSample, Reference, nearest_sample};
pub use params::{BrakingGrip, Params, ParamsError};
pub use state::{Input, State};

/// Standard gravity in m/s², used by friction bounds and load transfer.
pub const GRAVITY_MPS2: f64 = 9.81;
