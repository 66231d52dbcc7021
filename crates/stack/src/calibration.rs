//! The calibrated curvature speed limit of the default car, as data.
//!
//! `kfc calibrate` runs the calibration experiment of SPEC section 3 on the simulated dynamic
//! car (full-lock arcs at a set of speeds, then the least-squares hyperbola
//! `u_max(κ) = u0 + c / (|κ| − κ0)`) and prints its `fit`. The fit of the default car is
//! committed here so that nothing on the car simulates to start; kfc-sim's test
//! `the_committed_fit_is_a_fresh_calibration` checks it against a fresh calibration.
//! Another car sets its own fit in `calibrated_limit` ([`crate::StackConfig`]).

use kfc_trajectory::HyperbolaLimit;

use crate::vehicle::DynamicParams;

/// The fit of `kfc calibrate` for [`DynamicParams::default`] with the default calibration
/// settings (shortest round-trip decimals of the computed values: the same bits).
pub const DEFAULT_FIT: HyperbolaLimit =
    HyperbolaLimit { u0_mps: 0.9768609721353568, kappa0_radpm: -0.09531855673234552, c: 1.8132581566548205 };

/// The fit that holds for `vehicle` without a calibration of its own: [`DEFAULT_FIT`] when its
/// physics is the default car's (the command cap does not change the physics), else `None`.
pub fn known_fit(vehicle: &DynamicParams) -> Option<HyperbolaLimit> {
    let default = DynamicParams::default();
    let physics = DynamicParams { command_speed_max_mps: default.command_speed_max_mps, ..*vehicle };
    (physics == default).then_some(DEFAULT_FIT)
}
