//! Plane geometry shared by the controllers and the trajectory: angle wrapping and the curvature
//! of a parametrised curve, each written once.

use core::f64::consts::{PI, TAU};

use num_traits::Float;

/// `a` wrapped into `(−π, π]`, rad.
#[inline]
pub fn wrap_pi(a: f64) -> f64 {
    let w = a - Float::round(a / TAU) * TAU;
    if w <= -PI { w + TAU } else { w }
}

/// Unit tangent `d1 / |d1|` and signed curvature `κ = (x' y'' − y' x'') / |d1|³` (positive left)
/// of a plane curve with first derivative `d1` and second derivative `d2` along any parameter
/// (time, spline parameter); `([0, 0], 0)` where `d1` is zero (the curve stands still).
#[inline]
pub fn tangent_and_curvature(d1: [f64; 2], d2: [f64; 2]) -> ([f64; 2], f64) {
    let [dx, dy] = d1;
    let [ddx, ddy] = d2;
    let n2 = dx * dx + dy * dy;
    if n2.is_nan() || n2 <= 0.0 {
        return ([0.0; 2], 0.0);
    }
    let inv = 1.0 / Float::sqrt(n2);
    ([dx * inv, dy * inv], (dx * ddy - dy * ddx) * inv * inv * inv)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrap_pi_stays_in_range_and_keeps_the_angle() {
        for k in -40..40 {
            let a = f64::from(k) * 0.7;
            let w = wrap_pi(a);
            assert!(w > -PI && w <= PI, "{a} -> {w}");
            let turns = (a - w) / TAU;
            assert!((turns - Float::round(turns)).abs() < 1e-9, "{a} -> {w}");
        }
        assert_eq!(wrap_pi(-PI), PI);
        assert_eq!(wrap_pi(PI), PI);
    }

    #[test]
    fn a_circle_of_radius_r_has_curvature_one_over_r_and_its_sign_says_the_side() {
        // (r cos s, r sin s) at s = 0.3, counter-clockwise.
        let (r, s) = (2.5, 0.3_f64);
        let d1 = [-r * Float::sin(s), r * Float::cos(s)];
        let d2 = [-r * Float::cos(s), -r * Float::sin(s)];
        let (t, k) = tangent_and_curvature(d1, d2);
        assert!((k - 1.0 / r).abs() < 1e-12);
        assert!((t[0] + Float::sin(s)).abs() < 1e-12 && (t[1] - Float::cos(s)).abs() < 1e-12);
        let (_, k_cw) = tangent_and_curvature([-d1[0], -d1[1]], d2);
        assert!((k_cw + 1.0 / r).abs() < 1e-12);
        assert_eq!(tangent_and_curvature([0.0; 2], d2), ([0.0; 2], 0.0));
    }
}
