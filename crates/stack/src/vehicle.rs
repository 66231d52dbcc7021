//! The vehicle description: the car's physical constants and its low-level loop, as the
//! dynamic plant simulates it and as the controllers' [`Params`] derive from it. The car's
//! `[vehicle]` section and the simulator's share it.

use kfc_bicycle::{GRAVITY_MPS2, Params};
use thiserror::Error;

/// Constants of the dynamic single-track car and of its low-level loop.
///
/// Defaults are the public f1tenth_gym "ST" vehicle (the 1/10-scale F1tenth car).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DynamicParams {
    /// Tyre-road friction coefficient μ, dimensionless (default 1.0489).
    pub mu: f64,
    /// Front cornering stiffness coefficient `C_Sf` (lateral force per unit load per unit slip),
    /// 1/rad (default 4.718).
    pub c_sf_per_rad: f64,
    /// Rear cornering stiffness coefficient `C_Sr`, 1/rad (default 5.4562).
    pub c_sr_per_rad: f64,
    /// Distance from the CG to the front axle `lf`, m (default 0.15875).
    pub lf_m: f64,
    /// Distance from the CG to the rear axle `lr`, m (default 0.17145).
    pub lr_m: f64,
    /// Height of the CG `h`, m (default 0.074; ≥ 0).
    pub h_m: f64,
    /// Mass `m`, kg (default 3.74).
    pub mass_kg: f64,
    /// Yaw moment of inertia about the CG `I`, kg m² (default 0.04712).
    pub inertia_kgm2: f64,
    /// Steering angle limit, symmetric, rad (default 0.4189; below π/2).
    pub steer_max_rad: f64,
    /// Steering rate limit `v_δmax`, symmetric, rad/s (default 3.2).
    pub steer_rate_max_radps: f64,
    /// Speed above which the motor's power limit lowers the positive acceleration limit, m/s
    /// (default 7.319).
    pub v_switch_mps: f64,
    /// Acceleration limit `a_max`, m/s² (default 9.51).
    pub accel_max_mps2: f64,
    /// Lowest speed `v_min` (reverse), m/s (default −5; ≤ 0).
    pub speed_min_mps: f64,
    /// Highest speed `v_max`, m/s (default 20).
    pub speed_max_mps: f64,
    /// Highest speed the controllers command, m/s: their speed cap is the lower of this and
    /// `speed_max_mps` (default 15, the paper's simulator, so that the paper's grid is run as
    /// the paper ran it; `kfc.vehicle_from_f1tenth` sets it to the gym's `v_max`, and a car
    /// allowed 20 m/s is commanded up to 20 with `command_speed_max_mps = 20`).
    pub command_speed_max_mps: f64,
    /// Below this `v` (and whenever reversing) the kinematic branch alone is used, m/s (default
    /// 0.5; > 0).
    pub kinematic_below_mps: f64,
    /// Above this `v` the dynamic branch alone is used, m/s (default 1.0; above
    /// `kinematic_below_mps`).
    pub dynamic_above_mps: f64,
    /// Speed-loop gain `k_up` when speeding up, 1/s (default 10 a_max / v_max = 4.755).
    pub speed_gain_up_per_s: f64,
    /// Speed-loop gain `k_down` when slowing down or braking, 1/s (default 10 a_max / (−v_min) =
    /// 19.02).
    pub speed_gain_down_per_s: f64,
    /// Steering-loop gain `k_δ`, 1/s (default 100).
    pub steer_gain_per_s: f64,
    /// Saturate each axle's lateral force at `μ` times its normal load (default true: the
    /// friction limit of SPEC section 7). `false` gives the purely linear tyres of SPEC 2b and the
    /// f1tenth_gym, which corner at several g.
    pub friction_limit: bool,
}

impl Default for DynamicParams {
    /// The f1tenth_gym car: the geometry, steering and acceleration limits and μ are the
    /// controllers' [`Params::default`] (one source); the tyre, mass and speed-range values are
    /// the plant's own (its speed range, -5 to 20 m/s, is the gym's, wider than what the
    /// controllers command).
    fn default() -> Self {
        let car = Params::default();
        let accel_max_mps2 = car.accel_max_mps2;
        let speed_min_mps = -5.0;
        let speed_max_mps = 20.0;
        Self {
            mu: car.mu,
            c_sf_per_rad: 4.718,
            c_sr_per_rad: 5.4562,
            lf_m: car.lf_m,
            lr_m: car.lr_m,
            h_m: 0.074,
            mass_kg: 3.74,
            inertia_kgm2: 0.04712,
            steer_max_rad: car.steer_max_rad,
            steer_rate_max_radps: car.steer_rate_max_radps,
            v_switch_mps: 7.319,
            accel_max_mps2,
            speed_min_mps,
            speed_max_mps,
            command_speed_max_mps: car.speed_max_mps,
            kinematic_below_mps: 0.5,
            dynamic_above_mps: 1.0,
            speed_gain_up_per_s: 10.0 * accel_max_mps2 / speed_max_mps,
            speed_gain_down_per_s: 10.0 * accel_max_mps2 / -speed_min_mps,
            steer_gain_per_s: 100.0,
            friction_limit: true,
        }
    }
}

/// A field of [`DynamicParams`] that is out of range.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Error)]
#[non_exhaustive]
pub enum DynamicParamsError {
    /// The named field is not finite or not strictly positive.
    #[error("dynamic vehicle parameter `{0}` must be finite and > 0")]
    NotPositive(&'static str),
    /// The named field is not finite or negative.
    #[error("dynamic vehicle parameter `{0}` must be finite and >= 0")]
    Negative(&'static str),
    /// `steer_max_rad` must be below π/2.
    #[error("dynamic vehicle parameter `steer_max_rad` must be below pi/2")]
    SteerTooLarge,
    /// `speed_min_mps` must be finite and ≤ 0 (and so below `speed_max_mps`).
    #[error("dynamic vehicle parameter `speed_min_mps` must be finite and <= 0")]
    SpeedRange,
    /// `dynamic_above_mps` must be above `kinematic_below_mps`.
    #[error("dynamic vehicle parameter `dynamic_above_mps` must be above `kinematic_below_mps`")]
    BlendBand,
    /// `h_m` is so large that the front axle unloads (`g lr − a_max h ≤ 0`) under full acceleration.
    #[error("dynamic vehicle parameter `h_m` unloads the front axle at full acceleration")]
    LoadTransfer,
}

impl DynamicParams {
    /// Wheelbase `l = lf + lr`, m.
    #[inline]
    pub fn wheelbase_m(&self) -> f64 {
        self.lf_m + self.lr_m
    }

    /// Check every field; the error names the first bad one.
    ///
    /// # Errors
    /// [`DynamicParamsError`] naming the field.
    pub fn validate(&self) -> Result<(), DynamicParamsError> {
        let positive = [
            ("mu", self.mu),
            ("c_sf_per_rad", self.c_sf_per_rad),
            ("c_sr_per_rad", self.c_sr_per_rad),
            ("lf_m", self.lf_m),
            ("lr_m", self.lr_m),
            ("mass_kg", self.mass_kg),
            ("inertia_kgm2", self.inertia_kgm2),
            ("steer_max_rad", self.steer_max_rad),
            ("steer_rate_max_radps", self.steer_rate_max_radps),
            ("v_switch_mps", self.v_switch_mps),
            ("accel_max_mps2", self.accel_max_mps2),
            ("speed_max_mps", self.speed_max_mps),
            ("command_speed_max_mps", self.command_speed_max_mps),
            ("kinematic_below_mps", self.kinematic_below_mps),
            ("dynamic_above_mps", self.dynamic_above_mps),
            ("speed_gain_up_per_s", self.speed_gain_up_per_s),
            ("speed_gain_down_per_s", self.speed_gain_down_per_s),
            ("steer_gain_per_s", self.steer_gain_per_s),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(DynamicParamsError::NotPositive(name));
            }
        }
        if !(self.h_m.is_finite() && self.h_m >= 0.0) {
            return Err(DynamicParamsError::Negative("h_m"));
        }
        if self.steer_max_rad >= core::f64::consts::FRAC_PI_2 {
            return Err(DynamicParamsError::SteerTooLarge);
        }
        if !(self.speed_min_mps.is_finite() && self.speed_min_mps <= 0.0) {
            return Err(DynamicParamsError::SpeedRange);
        }
        if self.dynamic_above_mps <= self.kinematic_below_mps {
            return Err(DynamicParamsError::BlendBand);
        }
        if GRAVITY_MPS2 * self.lr_m - self.accel_max_mps2 * self.h_m <= 0.0 {
            return Err(DynamicParamsError::LoadTransfer);
        }
        Ok(())
    }

    /// The kinematic-bicycle [`Params`] the controllers should use for this car: its `lf`, `lr`,
    /// steering and steering-rate limits, acceleration limit, μ and speed cap
    /// `min(command_speed_max_mps, speed_max_mps)`, with the controllers' own lowest speed
    /// (`Params::default()`, 0: they never command reverse).
    pub fn controller_params(&self) -> Params {
        let base = Params::default();
        Params {
            lf_m: self.lf_m,
            lr_m: self.lr_m,
            steer_max_rad: self.steer_max_rad,
            steer_rate_max_radps: self.steer_rate_max_radps,
            accel_max_mps2: self.accel_max_mps2,
            speed_max_mps: self.command_speed_max_mps.min(self.speed_max_mps),
            speed_min_mps: base.speed_min_mps,
            mu: self.mu,
            cg_height_m: self.h_m,
        }
    }
}
