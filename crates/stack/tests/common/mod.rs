//! Shared helpers of the stack's tests.
#![allow(dead_code)]

use std::path::PathBuf;

use kfc_stack::log::TickRecord;
use kfc_trajectory::Track;

/// The F1tenth tracks: `$KFC_TRACKS_DIR`, else `../shared/tracks` beside the checkout.
pub fn tracks_dir() -> PathBuf {
    kfc_testkit::tracks_dir()
}

/// A track by name: built-in, or F1tenth from the tracks directory.
pub fn track(name: &str) -> Track {
    Track::resolve(name, Some(&tracks_dir())).unwrap_or_else(|e| panic!("track {name}: {e} (set KFC_TRACKS_DIR)"))
}

/// Tick `tick` of a logged run at 100 Hz from 1 s: the car driving along +x at `speed_mps` on
/// the reference, its state accepted.
pub fn tick_record(tick: u64, speed_mps: f64) -> TickRecord {
    TickRecord::driving(tick, speed_mps * 0.01 * tick as f64, speed_mps)
}
