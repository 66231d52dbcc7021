//! Shared helpers of the simulator tests.
#![allow(dead_code)]

use std::path::PathBuf;

use kfc_trajectory::Track;

/// The F1tenth tracks: `$KFC_TRACKS_DIR`, else `../shared/tracks` beside the checkout.
pub fn tracks_dir() -> PathBuf {
    kfc_testkit::tracks_dir()
}

/// A track by name: built-in, or F1tenth from the tracks directory.
pub fn track(name: &str) -> Track {
    Track::resolve(name, Some(&tracks_dir())).unwrap_or_else(|e| panic!("track {name}: {e} (set KFC_TRACKS_DIR)"))
}
