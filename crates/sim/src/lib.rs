#![doc = include_str!("../README.md")]
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod kinematic;
pub mod plant;

pub use kinematic::KinematicPlant;
pub use plant::SimPlant;
