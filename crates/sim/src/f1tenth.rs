//! The F1tenth gym's vehicle parameters (`f1tenth_gym`'s `params` dict, its names as they are)
//! and their mapping onto this project's dynamic car, [`DynamicParams`] (the `[vehicle]`
//! section), from which the controllers' [`kfc_core::Params`] derive
//! ([`DynamicParams::controller_params`]).

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::dynamic::{DynamicParams, DynamicParamsError, rear_axle_state};

/// The f1tenth_gym's vehicle parameter dict, field for field (SI units, its defaults: the
/// 1/10-scale F1tenth car, the same as [`DynamicParams::default`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
pub struct F1tenthParams {
    /// Friction coefficient μ.
    pub mu: f64,
    /// Front cornering stiffness coefficient, 1/rad.
    pub C_Sf: f64,
    /// Rear cornering stiffness coefficient, 1/rad.
    pub C_Sr: f64,
    /// CG to front axle, m.
    pub lf: f64,
    /// CG to rear axle, m.
    pub lr: f64,
    /// CG height, m.
    pub h: f64,
    /// Mass, kg.
    pub m: f64,
    /// Yaw moment of inertia, kg m².
    pub I: f64,
    /// Lowest steering angle, rad (must be `-s_max`: this plant's limit is symmetric).
    pub s_min: f64,
    /// Highest steering angle, rad.
    pub s_max: f64,
    /// Lowest steering rate, rad/s (must be `-sv_max`).
    pub sv_min: f64,
    /// Highest steering rate, rad/s.
    pub sv_max: f64,
    /// Speed above which the power limit lowers the acceleration limit, m/s.
    pub v_switch: f64,
    /// Acceleration limit, m/s².
    pub a_max: f64,
    /// Lowest speed (reverse), m/s.
    pub v_min: f64,
    /// Highest speed, m/s.
    pub v_max: f64,
    /// Car width, m (the gym's collision box; not used by the single-track model).
    pub width: f64,
    /// Car length, m (as `width`).
    pub length: f64,
}

/// Why a gym parameter dict has no [`DynamicParams`].
#[derive(Clone, Copy, Debug, PartialEq, Error)]
#[non_exhaustive]
pub enum F1tenthParamsError {
    /// A limit pair that this plant holds symmetric is not (`s_min` = −`s_max`, `sv_min` =
    /// −`sv_max`).
    #[error("F1tenth parameter `{low}` = {low_value} must be -`{high}` (the plant's limits are symmetric)")]
    Asymmetric {
        /// The lower field.
        low: &'static str,
        /// Its value.
        low_value: f64,
        /// The upper field.
        high: &'static str,
    },
    /// The mapped parameters are out of range.
    #[error("{0}")]
    Params(#[from] DynamicParamsError),
}

impl F1tenthParams {
    /// The project's dynamic car with these parameters: `mu`, `C_Sf`, `C_Sr`, `lf`, `lr`, `h`,
    /// `m`, `I` as they are; `s_max` and `sv_max` as the steering and steering-rate limits;
    /// `v_switch`, `a_max`, `v_min`, `v_max` (also the controllers' speed cap,
    /// `command_speed_max_mps`: the gym's car is commanded up to its own top speed); the speed-loop gains re-derived from them as
    /// [`DynamicParams::default`] does (`10 a_max / v_max`, `10 a_max / −v_min`); the
    /// low-level loop's other settings and the friction limit at their defaults.
    ///
    /// # Errors
    /// [`F1tenthParamsError`]: an asymmetric limit pair, or a value out of range (naming the
    /// `DynamicParams` field).
    pub fn to_dynamic(&self) -> Result<DynamicParams, F1tenthParamsError> {
        for (low, low_value, high, high_value) in
            [("s_min", self.s_min, "s_max", self.s_max), ("sv_min", self.sv_min, "sv_max", self.sv_max)]
        {
            if (low_value + high_value).abs() > 1e-9 * high_value.abs().max(1.0) {
                return Err(F1tenthParamsError::Asymmetric { low, low_value, high });
            }
        }
        let d = DynamicParams {
            mu: self.mu,
            c_sf_per_rad: self.C_Sf,
            c_sr_per_rad: self.C_Sr,
            lf_m: self.lf,
            lr_m: self.lr,
            h_m: self.h,
            mass_kg: self.m,
            inertia_kgm2: self.I,
            steer_max_rad: self.s_max,
            steer_rate_max_radps: self.sv_max,
            v_switch_mps: self.v_switch,
            accel_max_mps2: self.a_max,
            speed_min_mps: self.v_min,
            speed_max_mps: self.v_max,
            command_speed_max_mps: self.v_max,
            speed_gain_up_per_s: 10.0 * self.a_max / self.v_max,
            speed_gain_down_per_s: 10.0 * self.a_max / -self.v_min,
            ..DynamicParams::default()
        };
        d.validate()?;
        Ok(d)
    }
}

/// The rear-axle state from an F1tenth gym observation of one agent: the CG pose (`x_m`,
/// `y_m`, `yaw_rad`) and the CG's body-frame velocity (`vx_mps` forward, `vy_mps` left; the gym
/// puts its speed in `linear_vels_x` and 0 in `linear_vels_y`), so speed `hypot(vx, vy)` and
/// side slip `β = atan2(vy, vx)` into [`rear_axle_state`] (whose forward speed `v cos β` is
/// then `vx`).
pub fn rear_axle_state_from_body_velocity(
    x_m: f64,
    y_m: f64,
    yaw_rad: f64,
    vx_mps: f64,
    vy_mps: f64,
    lr_m: f64,
) -> kfc_core::State {
    rear_axle_state(x_m, y_m, yaw_rad, vx_mps.hypot(vy_mps), vy_mps.atan2(vx_mps), lr_m)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The gym's documented default dict (f1tenth_gym `F110Env` `params`).
    fn gym_defaults() -> F1tenthParams {
        F1tenthParams {
            mu: 1.0489,
            C_Sf: 4.718,
            C_Sr: 5.4562,
            lf: 0.15875,
            lr: 0.17145,
            h: 0.074,
            m: 3.74,
            I: 0.04712,
            s_min: -0.4189,
            s_max: 0.4189,
            sv_min: -3.2,
            sv_max: 3.2,
            v_switch: 7.319,
            a_max: 9.51,
            v_min: -5.0,
            v_max: 20.0,
            width: 0.31,
            length: 0.58,
        }
    }

    #[test]
    fn the_gym_defaults_are_the_default_car_commanded_up_to_its_top_speed() {
        let d = gym_defaults().to_dynamic().unwrap();
        let def = DynamicParams::default();
        assert_eq!(DynamicParams { command_speed_max_mps: def.command_speed_max_mps, ..d }, def);
        assert_eq!(d.mu, def.mu);
        assert_eq!(d.lr_m, def.lr_m);
        assert!((d.speed_gain_up_per_s - def.speed_gain_up_per_s).abs() < 1e-12);
        assert_eq!(d.controller_params().speed_max_mps, 20.0);
    }

    #[test]
    fn a_body_velocity_gives_its_forward_component_as_the_rear_axle_speed() {
        let s = rear_axle_state_from_body_velocity(1.0, 0.0, 0.0, 3.0, 0.4, 0.17);
        assert!((s.v_mps - 3.0).abs() < 1e-12 && (s.x_m - 0.83).abs() < 1e-12);
        let back = rear_axle_state_from_body_velocity(0.0, 0.0, 0.0, -1.0, 0.0, 0.17);
        assert!((back.v_mps + 1.0).abs() < 1e-12);
    }

    #[test]
    fn rejects_an_asymmetric_steering_limit() {
        let p = F1tenthParams { s_min: -0.3, ..gym_defaults() };
        assert!(matches!(p.to_dynamic(), Err(F1tenthParamsError::Asymmetric { low: "s_min", .. })));
        let p = F1tenthParams { I: 0.0, ..gym_defaults() };
        assert_eq!(p.to_dynamic(), Err(F1tenthParamsError::Params(DynamicParamsError::NotPositive("inertia_kgm2"))));
    }
}
