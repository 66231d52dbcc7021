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

    /// Speed `V = sqrt(ḟ1² + ḟ2²)`, m/s.
    #[inline]
    pub fn speed_mps(&self) -> f64 {
        self.vx_mps.hypot(self.vy_mps)
    }

    /// Signed path curvature `κ = (ḟ1 f̈2 − ḟ2 f̈1) / (ḟ1² + ḟ2²)^(3/2)`, rad/m (positive left);
    /// 0 when the reference stands still.
    #[inline]
    pub fn curvature_radpm(&self) -> f64 {
        let v2 = self.vx_mps * self.vx_mps + self.vy_mps * self.vy_mps;
        if v2 <= 0.0 {
            return 0.0;
        }
        (self.vx_mps * self.ay_mps2 - self.vy_mps * self.ax_mps2) / (v2 * v2.sqrt())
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
}
