//! The KFC racing stack on the car: the 100 Hz control loop's pieces.
//!
//! - [`wire`]: the two shared-memory messages and their byte layout (for bridges in any language).
//! - [`transport`]: iceoryx2 services; the loop's [`kfc_core::Plant`] and the bridge's link.
//! - [`config`]: the TOML file both binaries read.
//! - [`clock`]: `CLOCK_MONOTONIC`, absolute deadlines, deadline misses.
//! - [`reference`]: the reference time nearest the car (start and resume).
//! - [`report`]: the run's report and its capped brake episodes.
//! - [`realtime`]: `[realtime]` scheduling of the loop thread (SCHED_FIFO, mlockall, pinning).
//!
//! The binary `kfc-car` is the loop (`kfc-car bench-cpu` measures Table V). It links
//! `kfc-stack` (the controllers, the planner, the metrics, the log) and not the simulator; the
//! simulated car behind the same messages is the `kfc-bridge-sim` package (`bins/bridge-sim`).
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod clock;
/// The car's TOML file: [`kfc_stack::car_config`], shared with the bridges and Python.
pub use kfc_stack::car_config as config;
pub mod realtime;
pub mod reference;
pub mod report;
pub mod transport;
pub mod wire;
