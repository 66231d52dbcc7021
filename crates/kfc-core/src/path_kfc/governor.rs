//! The speed governor of `kfc-path` (item 9 of the module doc of [`super`]): the highest speed
//! at the car's point of the path from which it can still slow down, braking no harder than its
//! tyres allow while they turn, to what it may drive at every point of a preview.

// sqrt and abs without std; when std is linked (tests), its inherent f64 methods shadow the trait.
#[allow(unused_imports)]
use num_traits::Float;

use kfc_bicycle::{FlatSample, Params, Reference};

use super::PathSettings;
use crate::StepError;
use crate::controller::check_reference;

/// Samples of the governor's preview.
const GOVERNOR_SAMPLES: usize = 24;
/// The governor runs every this many steps (20 Hz at 100 Hz) and its cap holds in between: its
/// preview spans more than a second of driving, so 40 ms of hold moves the braking point by
/// centimetres, and run every step it was about two thirds of the step's cost (a median step of
/// 1.6 µs against 0.6 µs).
pub(super) const GOVERNOR_PERIOD: u8 = 5;

/// The speed governor: the highest speed at the car's point `foot` of the path from which the
/// car can still slow down to what it may drive at every preview point `j` up to
/// `governor_preview_m` ahead:
///
/// ```text
/// W_n = w_n,   W_j = min( w_j, W_{j+1} + 2 b_j Δd_j ),   cap² = W_0,
/// w_j = max(v_j², a_c / |κ_j|)   where the reference's own v_j² |κ_j| ≤ μ g (the car can give it),
/// w_j = a_y / |κ_j|              where it asks more than the tyres have,
/// b_j = min( max(b, β_j), B(W_{j+1} max(|κ_j|, |κ_{j+1}|)) ),
/// ```
///
/// a backward pass over the preview, with `a_y = governor_lateral_grip · μ g`,
/// `a_c = governor_catch_up_grip · μ g` (how fast a late car may catch up in a bend the
/// reference itself takes within the tyres),
/// `b = governor_brake_grip · μ g`, `v_j` and `κ_j` the reference's speed and curvature at
/// preview point `j`, `Δd_j` the arc length of the segment to point `j + 1` (trapezoid over
/// the reference's speed), `β_j` the reference's own braking on it, and `B(a_lat)` the braking
/// the car's tyres allow while they hold the segment's lateral acceleration
/// ([`Params::braking_grip_mps2`] on tyres with `governor_combined_grip` of the grip: the rear
/// axle unloads as the car brakes). The preview reaches at least the distance `v_0² / (2 b)`
/// the car needs to stop from the reference's speed `v_0` at the foot. Where the reference
/// stays within the tyres, braking and turning together, `W_j ≥ v_j²` at every point: the cap
/// never falls below the reference's own plan, however hard the reference brakes, and only
/// bounds how fast a late car may catch up. Where it asks more (an infeasible reference, a race
/// line faster than the car, a reference that brakes at its lateral limit), the car is slowed
/// before the bend, on the straight, where braking costs no lateral grip.
///
/// # Errors
/// [`StepError::NonFiniteReference`] for a non-finite preview sample.
pub(super) fn speed_governor(
    reference: &mut dyn Reference,
    foot: &FlatSample,
    k: &PathSettings,
    p: &Params,
) -> Result<f64, StepError> {
    let grip = p.grip_mps2();
    let (a_y, b) = (k.governor_lateral_grip * grip, k.governor_brake_grip * grip);
    let a_c = k.governor_catch_up_grip * grip;
    let allowed = |v: f64, kappa: f64| {
        let kappa = kappa.abs();
        if kappa == 0.0 {
            return f64::INFINITY;
        }
        if v * v * kappa <= grip { (a_c / kappa).max(v * v) } else { a_y / kappa }
    };
    let v0 = foot.speed_mps();
    // At least the distance the car needs to slow from the reference's speed to rest at the
    // governor's braking rate: a bend beyond the preview is one the car can still brake for.
    let preview = k.governor_preview_m.max(v0 * v0 / (2.0 * b));
    let h = preview / (GOVERNOR_SAMPLES as f64 * v0.max(1.0));
    // Preview point j: the speed² the car may have there, |κ|, the arc length of the segment
    // from point j − 1 and the reference's own braking on it.
    let mut w = [0.0; GOVERNOR_SAMPLES + 1];
    let mut kappa = [0.0; GOVERNOR_SAMPLES + 1];
    let mut seg = [0.0; GOVERNOR_SAMPLES + 1];
    let mut brake_ref = [0.0; GOVERNOR_SAMPLES + 1];
    w[0] = allowed(v0, foot.curvature_radpm());
    kappa[0] = foot.curvature_radpm().abs();
    let (mut n, mut d, mut v_prev) = (1, 0.0, v0);
    for j in 1..=GOVERNOR_SAMPLES {
        let r = reference.sample(foot.t_s + j as f64 * h);
        check_reference(&r)?;
        let v = r.speed_mps();
        let ds = 0.5 * (v + v_prev) * h;
        d += ds;
        if d > preview {
            break;
        }
        w[j] = allowed(v, r.curvature_radpm());
        kappa[j] = r.curvature_radpm().abs();
        seg[j] = ds;
        brake_ref[j] = if ds > 0.0 { ((v_prev * v_prev - v * v) / (2.0 * ds)).max(0.0) } else { 0.0 };
        v_prev = v;
        n = j + 1;
    }
    // Backward from the farthest point: the car brakes on segment j → j + 1 at the governor's
    // own rate or the reference's (the larger), but never harder than its tyres allow while they
    // also hold the segment's lateral acceleration (`Params::braking_grip_mps2`).
    let mut cap2 = w[n - 1];
    for j in (0..n - 1).rev() {
        let a_lat = cap2 * kappa[j].max(kappa[j + 1]);
        let brake = b.max(brake_ref[j + 1]).min(braking_grip(p, a_lat, k.governor_combined_grip));
        cap2 = w[j].min(cap2 + 2.0 * brake * seg[j + 1]);
    }
    Ok(cap2.sqrt())
}

/// The braking the governor allows while the tyres hold lateral acceleration `a_lat`: the car's
/// own [`Params::braking_grip_mps2`] on tyres whose grip is the share `grip` of `μ g` (the margin
/// the governor keeps in bends it caps).
fn braking_grip(p: &Params, a_lat: f64, grip: f64) -> f64 {
    grip * p.braking_grip_mps2(a_lat / grip)
}
