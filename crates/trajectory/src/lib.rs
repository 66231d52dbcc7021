#![doc = include_str!("../README.md")]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod builtin;
mod error;
pub mod geometry;
pub mod limit;
mod profile;
mod samples;
mod spline;
mod track;
mod trajectory;

pub use error::{TrackError, TrackErrorKind, TrajectoryError};
pub use limit::{CurvatureSpeedLimit, FrictionLimit, HyperbolaLimit, LateralLimit, LimitInfo, NoLimit, Scaled};
pub use profile::{FeasibleSettings, Profile, SPEED_RANGE_MPS};
pub use samples::{CLOSE_TOLERANCE_M, MAX_SAMPLE_SPEED_MPS, MAX_SAMPLE_TIME_S, Samples};
pub use spline::{PathPoint, PeriodicSpline};
pub use track::{Track, TrackFormat, find_file};
pub use trajectory::{Cursor, Kind, Sampler, Trajectory};
