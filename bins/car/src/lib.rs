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
//! The binaries: `kfc-car` (the loop; `kfc-car bench-cpu` measures Table V) and
//! `kfc-bridge-sim` (the dynamic plant of kfc-sim behind the same messages, in real time).
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod clock;
pub mod config;
pub mod fault;
pub mod realtime;
pub mod reference;
pub mod report;
pub mod transport;
pub mod wire;
