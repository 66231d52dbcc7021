//! A simulated car behind the loop's wire (`kfc-bridge-sim`, `python -m kfc.bridge`): its 1 ms
//! step and how often it publishes. Its watchdog is every bridge's, [`kfc_stack::watchdog`].

pub use kfc_stack::watchdog::{CommandWatch, WatchNotice};

/// The simulated car's plant step and pacing period, ns (1 ms).
pub const BRIDGE_STEP_NS: u64 = 1_000_000;

/// Steps of [`BRIDGE_STEP_NS`] between two published states at `state_rate_hz` (at least 1).
pub fn publish_every(state_rate_hz: f64) -> u64 {
    ((1e9 / state_rate_hz) / BRIDGE_STEP_NS as f64).round().max(1.0) as u64
}
