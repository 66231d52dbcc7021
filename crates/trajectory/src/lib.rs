#![doc = include_str!("../README.md")]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod builtin;
mod error;
pub mod limit;
mod profile;
mod spline;
mod track;
mod trajectory;

pub use error::{TrackError, TrackErrorKind, TrajectoryError};
pub use limit::{CurvatureSpeedLimit, FrictionLimit, HyperbolaLimit, NoLimit, Scaled};
pub use profile::{FeasibleSettings, Profile};
pub use spline::{PathPoint, PeriodicSpline};
pub use track::{Track, TrackFormat};
pub use trajectory::{Cursor, Kind, Sampler, Trajectory};
