//! The flatness relations of the kinematic bicycle (SPEC section 4).
//!
//! With flat outputs `f = (x, y)` of the rear axle, everything follows from `ḟ` and `f̈`, and the
//! virtual inputs `U = f̈` map back to speed rate and yaw rate through
//!
//! ```text
//! [U1, U2]ᵀ = A [V̇, θ̇]ᵀ,   A = [[cos θ, −V sin θ], [sin θ, V cos θ]]
//! V̇ = U1 cos θ + U2 sin θ,    θ̇ = (U2 cos θ − U1 sin θ) / V
//! δ = atan(L θ̇ / V) = atan(L (U2 cos θ − U1 sin θ) / V²)
//! ```
//!
//! `A` is singular at `V = 0`; callers pass `V` already bounded below by `V_T`.

// Trig without std; when std is linked (tests), its inherent f64 methods shadow the trait.
#[allow(unused_imports)]
use num_traits::Float;

/// Speed rate and steering angle that realize the flat-space acceleration `(u1, u2)` at heading
/// `theta_rad` and speed `v_mps` (> 0) with wheelbase `l_m`: `(V̇, δ)` by the inverse of `A`.
#[inline]
pub fn inverse(u1: f64, u2: f64, theta_rad: f64, v_mps: f64, l_m: f64) -> (f64, f64) {
    let (s, c) = theta_rad.sin_cos();
    let v_dot = u1 * c + u2 * s;
    let delta = (l_m * (u2 * c - u1 * s) / (v_mps * v_mps)).atan();
    (v_dot, delta)
}

/// Flat-space acceleration `(f̈1, f̈2)` produced by speed rate `v_dot` and steering `delta_rad`
/// at heading `theta_rad` and speed `v_mps`: the forward map `A [V̇, θ̇]ᵀ`, `θ̇ = V tan δ / L`.
#[inline]
pub fn forward(v_dot: f64, delta_rad: f64, theta_rad: f64, v_mps: f64, l_m: f64) -> (f64, f64) {
    let (s, c) = theta_rad.sin_cos();
    let theta_dot = v_mps * delta_rad.tan() / l_m;
    (c * v_dot - v_mps * s * theta_dot, s * v_dot + v_mps * c * theta_dot)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn flatness_inversion_round_trips_through_the_bicycle_model(
            v_dot in -5.0f64..5.0,
            delta in -0.4f64..0.4,
            theta in -7.0f64..7.0,
            v in 0.3f64..15.0,
        ) {
            let l = 0.3302;
            let (u1, u2) = forward(v_dot, delta, theta, v, l);
            let (vd, d) = inverse(u1, u2, theta, v, l);
            prop_assert!((vd - v_dot).abs() < 1e-9);
            prop_assert!((d - delta).abs() < 1e-9);
        }
    }
}
