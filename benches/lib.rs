//! Shared setup of the benchmarks: where the F1tenth tracks are, and the 100 Hz budget.

use std::path::PathBuf;

/// The control period of a 100 Hz loop, ns: every per-step figure is reported against it.
pub const BUDGET_NS: f64 = 10_000_000.0;

/// `$KFC_TRACKS_DIR`, else `../shared/tracks` beside the checkout.
pub fn tracks_dir() -> PathBuf {
    std::env::var("KFC_TRACKS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/tracks"))
}

/// Print a per-call time against the 100 Hz budget.
pub fn report_budget(name: &str, ns_per_call: f64) {
    println!(
        "{name}: {ns_per_call:.1} ns per call = {:.5} % of the 10 ms budget of a 100 Hz loop",
        100.0 * ns_per_call / BUDGET_NS
    );
}
