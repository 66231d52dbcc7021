//! Vehicle constants.

use core::fmt;

use num_traits::Float;

/// Vehicle constants of the kinematic bicycle, shared by every controller and plant.
///
/// Defaults are the F1tenth 1/10-scale car of the public f1tenth_gym (SPEC section 2).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct Params {
    /// Distance from the centre of gravity to the front axle, m (default 0.15875).
    pub lf_m: f64,
    /// Distance from the centre of gravity to the rear axle, m (default 0.17145).
    pub lr_m: f64,
    /// Steering angle limit, symmetric, rad (default 0.4189).
    pub steer_max_rad: f64,
    /// Steering rate limit, symmetric, rad/s (default 3.2).
    pub steer_rate_max_radps: f64,
    /// Longitudinal acceleration limit, symmetric, m/s² (default 9.51).
    pub accel_max_mps2: f64,
    /// Highest speed the controllers may command, m/s (default 15, the paper's simulator).
    pub speed_max_mps: f64,
    /// Lowest speed the controllers may command, m/s (default 0: racing does not reverse).
    pub speed_min_mps: f64,
    /// Tyre-road friction coefficient μ, dimensionless (default 1.0489, the f1tenth_gym car): the
    /// car holds at most `μ g` of lateral acceleration. Controllers that judge what a reference
    /// asks of the tyres (the speed governor of `kfc-path`) read it here.
    pub mu: f64,
    /// Height of the centre of gravity, m (default 0.074, the f1tenth_gym car; 0: no load
    /// transfer). Braking moves load from the rear axle to the front, so a car that brakes in a
    /// bend has less rear grip than `μ g` ([`Params::braking_grip_mps2`]).
    pub cg_height_m: f64,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            lf_m: 0.15875,
            lr_m: 0.17145,
            steer_max_rad: 0.4189,
            steer_rate_max_radps: 3.2,
            accel_max_mps2: 9.51,
            speed_max_mps: 15.0,
            speed_min_mps: 0.0,
            mu: 1.0489,
            cg_height_m: 0.074,
        }
    }
}

/// A field of [`Params`] that is out of range.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ParamsError {
    /// The named field is not finite or not strictly positive.
    NotPositive(&'static str),
    /// `speed_min_mps` is negative or not below `speed_max_mps`.
    SpeedRange,
    /// `steer_max_rad` must be below π/2 (tan δ is unbounded there).
    SteerTooLarge,
    /// The named field is not finite or negative.
    Negative(&'static str),
}

impl fmt::Display for ParamsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotPositive(field) => write!(f, "vehicle parameter `{field}` must be finite and > 0"),
            Self::SpeedRange => f.write_str("vehicle parameter `speed_min_mps` must be >= 0 and below `speed_max_mps`"),
            Self::SteerTooLarge => f.write_str("vehicle parameter `steer_max_rad` must be below pi/2"),
            Self::Negative(field) => write!(f, "vehicle parameter `{field}` must be finite and >= 0"),
        }
    }
}

impl core::error::Error for ParamsError {}

impl Params {
    /// Wheelbase `L = lf + lr`, m.
    #[inline]
    pub fn wheelbase_m(&self) -> f64 {
        self.lf_m + self.lr_m
    }

    /// The steering a car with understeer gradient `k_us` (rad per m/s² of lateral
    /// acceleration) needs at speed `v_mps` to turn as the kinematic model does with `delta_rad`:
    /// `δ + k_us v² tan δ / L`, rad (not clipped to the steering limit).
    #[inline]
    pub fn understeer_steering_rad(&self, delta_rad: f64, v_mps: f64, k_us: f64) -> f64 {
        delta_rad + k_us * v_mps * v_mps * Float::tan(delta_rad) / self.wheelbase_m()
    }

    /// The largest lateral acceleration the tyres hold, `μ g`, m/s².
    #[inline]
    pub fn grip_mps2(&self) -> f64 {
        self.mu * crate::GRAVITY_MPS2
    }

    /// The largest deceleration the car can brake at while it turns with lateral acceleration
    /// `a_y`, m/s² (0 beyond the grip).
    ///
    /// Two limits, the smaller counts: the tyres' friction ellipse with axes `accel_max_mps2`
    /// and `μ g`, `a_max sqrt(1 − (a_y / μ g)²)`; and the rear axle, which carries the share
    /// `lf / L` of the lateral force while braking at `a_x` takes the load `m a_x h / L` off it:
    /// its force `m a_y lf / L` stays within `μ m (g lf − a_x h) / L` while
    /// `a_x ≤ (μ g − a_y) lf / (μ h)`. On the f1tenth_gym car at `a_y` = 8.23 m/s² (0.8 μ g) that is
    /// 4.2 m/s²: a reference that brakes at 5 m/s² there asks more than the rear tyres hold, and
    /// the car spins.
    pub fn braking_grip_mps2(&self, a_y_mps2: f64) -> f64 {
        self.braking_grip(1.0).at(a_y_mps2)
    }

    /// [`Params::braking_grip_mps2`] of tyres with the share `share` of this car's grip (`share ·
    /// B(a_y / share)`: the margin a planner keeps), its constants taken once for a loop over
    /// many lateral accelerations.
    #[inline]
    pub fn braking_grip(&self, share: f64) -> BrakingGrip {
        let ratio = self.accel_max_mps2 / self.grip_mps2();
        BrakingGrip {
            cap_mps2: share * self.grip_mps2(),
            axis_ratio2: ratio * ratio,
            load_per_mps2: if self.cg_height_m > 0.0 {
                self.lf_m / (self.mu * self.cg_height_m)
            } else {
                f64::INFINITY
            },
        }
    }

    /// Full-lock curvature `tan(δ_max) / L`: the tightest bend the car can drive, rad/m.
    #[inline]
    pub fn full_lock_curvature_radpm(&self) -> f64 {
        Float::tan(self.steer_max_rad) / self.wheelbase_m()
    }

    /// Largest steering change in `dt_s` seconds at the rate limit, rad.
    #[inline]
    pub fn steer_rate_max_rad_step(&self, dt_s: f64) -> f64 {
        self.steer_rate_max_radps * dt_s
    }

    /// Check every field; the error names the first bad one.
    ///
    /// # Errors
    /// [`ParamsError`] naming the field.
    pub fn validate(&self) -> Result<(), ParamsError> {
        let positive = [
            ("lf_m", self.lf_m),
            ("lr_m", self.lr_m),
            ("steer_max_rad", self.steer_max_rad),
            ("steer_rate_max_radps", self.steer_rate_max_radps),
            ("accel_max_mps2", self.accel_max_mps2),
            ("speed_max_mps", self.speed_max_mps),
            ("mu", self.mu),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(ParamsError::NotPositive(name));
            }
        }
        if !(self.cg_height_m.is_finite() && self.cg_height_m >= 0.0) {
            return Err(ParamsError::Negative("cg_height_m"));
        }
        if self.steer_max_rad >= core::f64::consts::FRAC_PI_2 {
            return Err(ParamsError::SteerTooLarge);
        }
        if !(self.speed_min_mps.is_finite() && self.speed_min_mps >= 0.0 && self.speed_min_mps < self.speed_max_mps) {
            return Err(ParamsError::SpeedRange);
        }
        Ok(())
    }
}

/// The braking the tyres allow while they turn ([`Params::braking_grip`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BrakingGrip {
    /// The lateral acceleration that leaves nothing for braking, m/s².
    cap_mps2: f64,
    /// The square of the friction ellipse's ratio of axes, `(a_max / μ g)²` (the same at every
    /// share: the braking axis is `a_max` times the share, the lateral one `μ g` times it).
    axis_ratio2: f64,
    /// The rear axle's braking per m/s² of lateral grip left, `lf / (μ h)` (infinite without
    /// a CG height: no load transfer).
    load_per_mps2: f64,
}

impl BrakingGrip {
    /// The largest deceleration while turning with lateral acceleration `a_y`, m/s²: the smaller
    /// of the friction ellipse and the rear axle's limit (the square root only where the ellipse
    /// is the smaller), 0 beyond the grip, for a non-finite `a_y`, or for a cap that is not a
    /// number (a reserve `0 · ∞` from [`BrakingGrip::less`]).
    #[inline]
    pub fn at(&self, a_y_mps2: f64) -> f64 {
        let a_y = Float::abs(a_y_mps2);
        if a_y.is_nan() || self.cap_mps2.is_nan() || a_y >= self.cap_mps2 {
            return 0.0;
        }
        let cap = self.cap_mps2;
        let ellipse2 = self.axis_ratio2 * (cap * cap - a_y * a_y);
        let load = (cap - a_y) * self.load_per_mps2;
        if load * load <= ellipse2 { load } else { Float::sqrt(ellipse2) }
    }

    /// The same tyres with `reserve_mps2` more of their lateral acceleration kept in reserve:
    /// the braking at `a_y` is the braking these allow at `a_y + reserve` (the rear axle's
    /// limit), on the ellipse of the share of the grip left. A reserve of all the grip or more
    /// leaves no braking at any lateral acceleration.
    #[inline]
    pub fn less(self, reserve_mps2: f64) -> Self {
        Self { cap_mps2: self.cap_mps2 - reserve_mps2, ..self }
    }

    /// The braking at speed² `v2` (m²/s²) on a path of curvature `kappa`, with the lateral
    /// acceleration `v2 · reserve_per_v2` kept in reserve (a steering error `σ` makes `v² σ / L`):
    /// [`BrakingGrip::at`] the lateral acceleration `v2 κ` of [`BrakingGrip::less`] that reserve.
    #[inline]
    pub fn at_speed(&self, v2: f64, kappa: f64, reserve_per_v2: f64) -> f64 {
        self.less(reserve_per_v2 * v2).at(v2 * kappa)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn braking_grip_is_the_ellipse_or_the_unloaded_rear_axle() {
        let p = Params::default();
        assert_eq!(p.braking_grip_mps2(0.0), p.accel_max_mps2);
        // 0.8 μ g: the rear axle limits, (μ g − a_y) lf / (μ h) = 4.2 m/s².
        let a = p.braking_grip_mps2(0.8 * p.grip_mps2());
        assert!((a - 0.2 * p.grip_mps2() * p.lf_m / (p.mu * p.cg_height_m)).abs() < 1e-12);
        assert!((a - 4.21).abs() < 0.01, "{a}");
        let flat = Params { cg_height_m: 0.0, ..p };
        assert!((flat.braking_grip_mps2(0.8 * p.grip_mps2()) - 0.6 * p.accel_max_mps2).abs() < 1e-12);
        assert_eq!(p.braking_grip_mps2(p.grip_mps2()), 0.0);
        assert_eq!(p.braking_grip_mps2(f64::NAN), 0.0);
        assert_eq!(Params { cg_height_m: -1.0, ..p }.validate(), Err(ParamsError::Negative("cg_height_m")));
    }

    #[test]
    fn a_reserve_of_lateral_acceleration_is_a_smaller_share_of_the_grip() {
        let p = Params::default();
        let (g, reserve) = (p.grip_mps2(), 1.1);
        let kept = p.braking_grip(0.85).less(reserve);
        let share = p.braking_grip(0.85 - reserve / g);
        for a_y in [0.0, 2.0, 5.0, 7.0, 7.5] {
            assert!((kept.at(a_y) - share.at(a_y)).abs() < 1e-9, "{a_y}");
        }
        // The rear axle: the braking at `a_y` of the tyres at the full share at `a_y + reserve`.
        let full = p.braking_grip(0.85);
        assert!((kept.at(6.0) - full.at(7.1)).abs() < 1e-9);
        assert_eq!(full.less(g).at(0.0), 0.0, "no grip left");
        assert_eq!(full.less(f64::NAN).at(1.0), 0.0, "a reserve that is not a number");
    }

    #[test]
    fn defaults_are_valid_and_match_f1tenth() {
        let p = Params::default();
        assert_eq!(p.validate(), Ok(()));
        assert!((p.wheelbase_m() - 0.3302).abs() < 1e-12);
    }

    #[test]
    fn rejects_negative_wheelbase() {
        let p = Params { lr_m: -0.1, ..Params::default() };
        assert_eq!(p.validate(), Err(ParamsError::NotPositive("lr_m")));
    }

    #[test]
    fn rejects_nan_and_bad_speed_range() {
        let p = Params { accel_max_mps2: f64::NAN, ..Params::default() };
        assert_eq!(p.validate(), Err(ParamsError::NotPositive("accel_max_mps2")));
        let p = Params { speed_min_mps: 20.0, ..Params::default() };
        assert_eq!(p.validate(), Err(ParamsError::SpeedRange));
        let p = Params { steer_max_rad: 2.0, ..Params::default() };
        assert_eq!(p.validate(), Err(ParamsError::SteerTooLarge));
    }
}
