//! Shared helpers of the trajectory integration tests.

use std::path::PathBuf;

use kfc_trajectory::Track;

/// The F1tenth tracks: `$KFC_TRACKS_DIR`, else `../shared/tracks` beside the checkout.
pub fn tracks_dir() -> PathBuf {
    kfc_testkit::tracks_dir()
}

/// Load an F1tenth track by name, failing the test with a clear message if it is missing.
pub fn f1tenth(name: &str) -> Track {
    let dir = tracks_dir();
    Track::resolve(name, Some(&dir))
        .unwrap_or_else(|e| panic!("F1tenth track {name} not found ({e}); set KFC_TRACKS_DIR"))
}
