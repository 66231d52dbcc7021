//! Flat-space samples: the flat outputs `f = (x, y)` and their first two time derivatives.

// Trig without std; when std is linked (tests), its inherent f64 methods shadow the trait.
#[allow(unused_imports)]
use num_traits::Float;

/// A point of a reference trajectory in flat space (SPEC section 4): position `f`, velocity `ḟ`
/// and acceleration `f̈` of the rear axle at one instant. Heading, speed, curvature and steering
/// follow from it by the flatness relations.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FlatSample {
    /// Time of the sample, s.
    pub t_s: f64,
    /// Position `f1 = x`, m.
    pub x_m: f64,
    /// Position `f2 = y`, m.
    pub y_m: f64,
    /// Velocity `ḟ1`, m/s.
    pub vx_mps: f64,
    /// Velocity `ḟ2`, m/s.
    pub vy_mps: f64,
    /// Acceleration `f̈1`, m/s².
    pub ax_mps2: f64,
    /// Acceleration `f̈2`, m/s².
    pub ay_mps2: f64,
}

impl FlatSample {
    /// Heading `θ = atan2(ḟ2, ḟ1)`, rad, in (−π, π].
    #[inline]
    pub fn heading_rad(&self) -> f64 {
        self.vy_mps.atan2(self.vx_mps)
    }

    /// Speed `V = sqrt(ḟ1² + ḟ2²)`, m/s. The square root of the sum, not `hypot`: a speed's
    /// squares cannot overflow, and libm's `hypot` (exact to an ulp, guarded against overflow) was
    /// a sixth of kfc-path's step, which takes the speed of every reference sample it uses.
    #[inline]
    pub fn speed_mps(&self) -> f64 {
        Float::sqrt(self.vx_mps * self.vx_mps + self.vy_mps * self.vy_mps)
    }

    /// Signed path curvature `κ = (ḟ1 f̈2 − ḟ2 f̈1) / (ḟ1² + ḟ2²)^(3/2)`, rad/m (positive left);
    /// 0 when the reference stands still.
    #[inline]
    pub fn curvature_radpm(&self) -> f64 {
        crate::geometry::tangent_and_curvature([self.vx_mps, self.vy_mps], [self.ax_mps2, self.ay_mps2]).1
    }

    /// Tangential acceleration `V̇ = (ḟ · f̈) / |ḟ|`, m/s²; 0 when the reference stands still.
    #[inline]
    pub fn tangential_accel_mps2(&self) -> f64 {
        let v = self.speed_mps();
        if v <= 0.0 {
            return 0.0;
        }
        (self.vx_mps * self.ax_mps2 + self.vy_mps * self.ay_mps2) / v
    }

    /// Steering angle of the flatness relation, `δ = atan(L κ)`, rad, for wheelbase `L`.
    #[inline]
    pub fn steering_rad(&self, wheelbase_m: f64) -> f64 {
        (wheelbase_m * self.curvature_radpm()).atan()
    }
}

/// A source of reference samples: controllers ask it for the flat-space reference at a time.
///
/// `&mut self` lets an implementation keep a cursor, so sampling at increasing times is cheap.
/// Implementations must not allocate or panic: they run inside the control step.
pub trait Reference {
    /// The reference at time `t_s`, s.
    fn sample(&mut self, t_s: f64) -> FlatSample;
}

/// A steady turn: the counter-clockwise circle of `radius_m` around the origin driven at
/// `speed_mps`, starting at `(radius_m, 0)` at `t = 0`. Exact in closed form, for checking a
/// controller in a turn of known curvature (a huge radius is a straight line).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Circle {
    /// Radius, m (> 0).
    pub radius_m: f64,
    /// Speed along the circle, m/s.
    pub speed_mps: f64,
}

impl Reference for Circle {
    fn sample(&mut self, t_s: f64) -> FlatSample {
        let (r, v) = (self.radius_m, self.speed_mps);
        let w = v / r;
        let (s, c) = (w * t_s).sin_cos();
        FlatSample {
            t_s,
            x_m: r * c,
            y_m: r * s,
            vx_mps: -v * s,
            vy_mps: v * c,
            ax_mps2: -v * w * c,
            ay_mps2: -v * w * s,
        }
    }
}

/// The sample of `reference` nearest to the point `(x_m, y_m)`, searched from time `t_guess_s`
/// within `t_guess_s ± window_s`: Newton's method on `g(t) = (f(t) − p)·ḟ(t) = 0` with
/// `g'(t) = |ḟ|² + (f(t) − p)·f̈(t)` (Gauss-Newton `|ḟ|²` where that is not positive, beyond the
/// centre of curvature), each step at most a quarter of the window, `iterations` steps.
///
/// The search is local: started near the last answer it follows the nearest point along the
/// path, as a controller needs; it does not look for a global minimum on the far side of the
/// track. A reference that stands still (`ḟ = 0`) returns the sample at `t_guess_s`. The search
/// stops early once the next step would move the point less than `tolerance_m` along the path
/// (0: every iteration runs until the step is exactly zero); the answer is then within about
/// `tolerance_m` of the foot along the path and, to first order, exact across it.
/// Allocation-free; at most `iterations + 1` samples.
pub fn nearest_sample(
    reference: &mut dyn Reference,
    x_m: f64,
    y_m: f64,
    t_guess_s: f64,
    window_s: f64,
    iterations: usize,
    tolerance_m: f64,
) -> FlatSample {
    let mut t = t_guess_s;
    let mut r = reference.sample(t);
    // A window that is not a finite non-negative span, or a guess that is not finite: no search.
    if !(window_s.is_finite() && window_s >= 0.0 && t_guess_s.is_finite()) {
        return r;
    }
    let (lo, hi) = (t_guess_s - window_s, t_guess_s + window_s);
    let max_step = 0.25 * window_s;
    for _ in 0..iterations {
        let (dx, dy) = (r.x_m - x_m, r.y_m - y_m);
        let v2 = r.vx_mps * r.vx_mps + r.vy_mps * r.vy_mps;
        if v2.is_nan() || v2 <= 1e-12 {
            break;
        }
        let g = dx * r.vx_mps + dy * r.vy_mps;
        let curv = v2 + dx * r.ax_mps2 + dy * r.ay_mps2;
        let dg = if curv > 0.1 * v2 { curv } else { v2 };
        let step = (-g / dg).max(-max_step).min(max_step);
        if !step.is_finite() || step * step * v2 < tolerance_m * tolerance_m {
            break;
        }
        let next = (t + step).max(lo).min(hi);
        if next == t {
            break;
        }
        t = next;
        r = reference.sample(t);
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_sample_gives_radius_and_speed() {
        // Counter-clockwise circle of radius 2 at 3 m/s, at angle 0: position (2, 0).
        let (r, v) = (2.0, 3.0);
        let s = FlatSample { t_s: 0.0, x_m: r, y_m: 0.0, vx_mps: 0.0, vy_mps: v, ax_mps2: -v * v / r, ay_mps2: 0.0 };
        assert!((s.speed_mps() - v).abs() < 1e-12);
        assert!((s.curvature_radpm() - 1.0 / r).abs() < 1e-12);
        assert!((s.heading_rad() - core::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!(s.tangential_accel_mps2().abs() < 1e-12);
        assert!((s.steering_rad(0.3302) - (0.3302f64 / r).atan()).abs() < 1e-12);
    }

    #[test]
    fn nearest_sample_finds_the_foot_of_the_perpendicular_on_a_circle() {
        let mut circle = Circle { radius_m: 10.0, speed_mps: 5.0 };
        // A point 1 m outside the circle at angle 0.6 rad; guess 0.2 s (0.1 rad) behind it.
        let angle: f64 = 0.6;
        let (x, y) = (11.0 * angle.cos(), 11.0 * angle.sin());
        let t_true = angle * 10.0 / 5.0;
        let s = nearest_sample(&mut circle, x, y, t_true - 0.2, 2.0, 4, 0.0);
        assert!((s.t_s - t_true).abs() < 1e-9, "t {} vs {}", s.t_s, t_true);
        // Inside, near the centre (beyond the centre of curvature the Newton slope is negative).
        let (x, y) = (2.0 * angle.cos(), 2.0 * angle.sin());
        let s = nearest_sample(&mut circle, x, y, t_true - 0.2, 2.0, 8, 0.0);
        assert!((s.t_s - t_true).abs() < 1e-6, "t {} vs {}", s.t_s, t_true);
        // Far ahead of the window: the answer stays inside it.
        let s = nearest_sample(&mut circle, x, y, t_true - 1.0, 0.4, 8, 0.0);
        assert!((s.t_s - (t_true - 0.6)).abs() < 1e-12);
    }

    #[test]
    fn nearest_sample_with_a_bad_window_or_guess_returns_the_guess_without_panicking() {
        let mut circle = Circle { radius_m: 10.0, speed_mps: 5.0 };
        for (guess, window) in
            [(1.0, -1.0), (1.0, f64::NAN), (f64::NAN, 1.0), (f64::INFINITY, 1.0), (1.0, f64::INFINITY)]
        {
            let s = nearest_sample(&mut circle, 3.0, 4.0, guess, window, 4, 0.0);
            assert!(s.t_s == guess || (s.t_s.is_nan() && guess.is_nan()), "{guess} {window}: {}", s.t_s);
        }
    }

    #[test]
    fn nearest_sample_stops_once_its_step_is_within_the_tolerance() {
        // Counts the samples taken; a guess 0.1 s behind the foot on a 10 m circle at 5 m/s.
        struct Counted(Circle, usize);
        impl Reference for Counted {
            fn sample(&mut self, t_s: f64) -> FlatSample {
                self.1 += 1;
                self.0.sample(t_s)
            }
        }
        let angle: f64 = 0.6;
        let (x, y) = (10.5 * angle.cos(), 10.5 * angle.sin());
        let t_true = angle * 10.0 / 5.0;
        let mut exact = Counted(Circle { radius_m: 10.0, speed_mps: 5.0 }, 0);
        let e = nearest_sample(&mut exact, x, y, t_true - 0.1, 2.0, 6, 0.0);
        let mut loose = Counted(Circle { radius_m: 10.0, speed_mps: 5.0 }, 0);
        let l = nearest_sample(&mut loose, x, y, t_true - 0.1, 2.0, 6, 1e-4);
        assert!((e.t_s - t_true).abs() < 1e-12, "{}", e.t_s);
        assert!((l.t_s - t_true).abs() * 5.0 < 1e-4, "{} m along", (l.t_s - t_true).abs() * 5.0);
        assert!(loose.1 < exact.1, "{} samples with the tolerance, {} without", loose.1, exact.1);
    }

    #[test]
    fn nearest_sample_of_a_standing_reference_is_the_guess() {
        let mut still = Circle { radius_m: 10.0, speed_mps: 0.0 };
        let s = nearest_sample(&mut still, 3.0, 4.0, 1.5, 1.0, 4, 0.0);
        assert_eq!(s.t_s, 1.5);
    }
}
