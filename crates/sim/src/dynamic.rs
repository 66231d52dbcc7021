//! The "real car": the dynamic single-track model of SPEC section 2b with its low-level loop.
//!
//! # Model
//!
//! State `(sx, sy, δ, v, ψ, r, β)` at the centre of gravity (CG), inputs steering rate `v_δ` and
//! longitudinal acceleration `a`. With `g = 9.81 m/s²`, `l = lf + lr` and the load-dependent
//! cornering terms `Ff = C_Sf (g lr − a h)`, `Fr = C_Sr (g lf + a h)`, the dynamic branch is
//!
//! ```text
//! ṡx = v cos(ψ + β)        ṡy = v sin(ψ + β)        δ̇ = v_δ        v̇ = a        ψ̇ = r
//! ṙ  = μ m / (I l) · ( lf Ff δ + (lr Fr − lf Ff) β − (lf² Ff + lr² Fr) r / v )
//! β̇  = μ / (v l) · ( Ff δ − (Fr + Ff) β + (lr Fr − lf Ff) r / v ) − r
//! ```
//!
//! With `friction_limit` (the default, SPEC section 7's "friction limit") the same equations are
//! evaluated in axle-force form, each axle's lateral force `μ m z C_S α` (normal load per mass
//! `zf = (g lr − a h)/l`, `zr = (g lf + a h)/l`, slip angles `αf = δ − β − lf r / v`,
//! `αr = −β + lr r / v`) clipped to `±μ m z`: linear tyres up to the friction circle, then
//! sliding, so the car's lateral acceleration cannot exceed `μ g` and it skids when pushed.
//!
//! These are singular at `v = 0`. At low speed the kinematic bicycle at the CG is used instead, as
//! in the kinematic branch of the CommonRoad / f1tenth_gym single-track model:
//!
//! ```text
//! β_k = atan(tan δ · lr / l)                r_k = v cos β_k tan δ / l
//! ṡx = v cos(ψ + β_k)   ṡy = v sin(ψ + β_k)   δ̇ = v_δ   v̇ = a   ψ̇ = r_k
//! β̇  = lr v_δ / (l cos²δ (1 + (tan δ · lr / l)²))                     (= d β_k / dt)
//! ṙ  = (a cos β_k tan δ − v sin β_k β̇ tan δ + v cos β_k v_δ / cos²δ) / l   (= d r_k / dt)
//!        + (β_k − β) / τ_k  and  + (r_k − r) / τ_k  on β̇ and ṙ respectively
//! ```
//!
//! The last line is ours: the states `r` and `β` relax towards their kinematic values with time
//! constant `τ_k` = [`KINEMATIC_RELAX_S`], so a car that slows down while slipping enters the
//! kinematic regime consistently (CommonRoad integrates only the exact derivatives, which keep any
//! offset forever). The two branches are blended over the speed band
//! `[kinematic_below_mps, dynamic_above_mps]` (default 0.5 to 1.0 m/s): with
//! `s = (v − v_lo) / (v_hi − v_lo)` clamped to `[0, 1]` and the smoothstep `w = s² (3 − 2 s)`, the
//! state derivative is `(1 − w) f_kinematic + w f_dynamic`. At full lock the two branches differ by
//! the small-angle approximation of the linear tyres (the dynamic model turns with `κ → δ / l` at
//! low speed, the kinematic one with `tan δ / l`, 6 % more at 0.4189 rad); the blend joins them
//! continuously. Reversing (`v < 0`) always uses the kinematic branch: the linear-tyre equations
//! describe forward motion and diverge backwards at full lock (the controllers never reverse).
//!
//! # Actuator limits (SPEC 2b)
//!
//! `v_δ` is clipped to `±steer_rate_max_radps` and set to 0 when `|δ| ≥ steer_max_rad` and it would
//! go further. `a` is clipped to `[−a_max, a⁺]` with `a⁺ = a_max` below `v_switch` and
//! `a⁺ = a_max · v_switch / v` above (motor power limit), and set to 0 when `v ≤ v_min` and `a ≤ 0`
//! or `v ≥ v_max` and `a ≥ 0`. The limits are applied inside every RK4 stage; after each step `δ`
//! and `v` are clamped to their ranges so round-off never leaves them.
//!
//! # Low-level loop
//!
//! The car is commanded like a real one, with a [`Command`] (speed and steering angle). Once per
//! integration step (zero-order hold) the loop computes, from the CG speed `v` and the steering
//! angle `δ`:
//!
//! ```text
//! Drive:  v*  = u_cmd · sqrt(1 + (lr tan δ / l)²)       (= u_cmd / cos β_k: the CG speed at which
//!                                                         the rear axle moves at u_cmd without slip)
//!         a   = k_v (v* − v),  k_v = k_up  when speeding up (|v*| > |v|, same direction)
//!                              k_v = k_down otherwise      (default k_up = 10 a_max / v_max,
//!                                                           k_down = 10 a_max / (−v_min),
//!                                                           the f1tenth_gym P loop)
//!         v_δ = k_δ (δ_cmd − δ)                            (default k_δ = 100 1/s)
//! Brake:  v* = 0 with k_v = k_down (full braking until nearly stopped), v_δ as in Drive
//! Idle:   a = 0, v_δ = 0 (the car coasts, the steering holds)
//! ```
//!
//! `u_cmd` (the rear axle's forward speed, as the controllers command it) is clamped to
//! `[v_min, v_max]` and `δ_cmd` to `±steer_max_rad` first; each gain is capped at `1 / dt` so that
//! one step never overshoots its set point; the actuator limits above then clip `a` and `v_δ`.
//! Without slip (`β = β_k`) the rear axle then moves at exactly `u_cmd`. The loop deliberately
//! does not close on the measured rear-axle forward speed `v cos β`: in a slide `β` grows, `cos β`
//! falls, the loop accelerates and the slide grows; at full lock that positive feedback spun the
//! car (`β → −2 rad`) at 6 m/s and above. Like the f1tenth_gym it closes on the CG speed, with the
//! slip-free geometric factor `1 / cos β_k(δ) ∈ [1, 1.025]`, which depends on `δ` only.
//! A proportional steering rate with a high gain replaces the f1tenth_gym's bang-bang `±v_δmax`,
//! which chatters around the set point: for errors above `v_δmax / k_δ = 0.032 rad` the rate
//! saturates, exactly like the bang-bang law. A non-finite speed set point brakes, a non-finite
//! steering set point holds the steering.
//!
//! # Integration
//!
//! Classic RK4. [`SimPlant::advance`] splits `dt_s` into equal steps of at most
//! [`MAX_STEP_S`] (1 ms), re-running the low-level loop in each; the fastest mode of the model (yaw
//! damping, about `113 / v` 1/s at the low-speed end of the dynamic branch, i.e. 230 1/s) is far
//! inside RK4's stability region (`|λ| dt < 2.78`) at 1 ms, at every speed from 0 to 20 m/s.

use kfc_bicycle::{GRAVITY_MPS2, Params};
use kfc_core::{Command, DriveMode, State};

use crate::SimPlant;

/// Longest integration step, s: [`SimPlant::advance`] splits longer intervals.
pub const MAX_STEP_S: f64 = 1e-3;

/// Time constant `τ_k` with which `r` and `β` relax to their kinematic values in the low-speed
/// branch, s (see the module doc).
pub const KINEMATIC_RELAX_S: f64 = 0.02;

/// The state the controllers track (the rear axle's) from the centre of gravity's, as F1tenth
/// simulators and this plant give it:
///
/// ```text
/// x = sx − lr cos ψ      y = sy − lr sin ψ      θ = ψ      u = v cos β
/// ```
///
/// `sx_m`, `sy_m`: CG position, m; `psi_rad`: yaw ψ, rad; `v_mps`: CG speed `v` (along the
/// velocity, which points at `ψ + β`), m/s; `beta_rad`: side slip β at the CG, rad (0 when not
/// known: the forward speed is then `v`); `lr_m`: CG to rear axle, m. `u = v cos β` is the
/// rear axle's forward speed: the body-frame longitudinal velocity is the same at every point of
/// a rigid body, so a simulator's body-frame `vx` at the CG is `u` as it is.
pub fn rear_axle_state(sx_m: f64, sy_m: f64, psi_rad: f64, v_mps: f64, beta_rad: f64, lr_m: f64) -> State {
    let (s, c) = psi_rad.sin_cos();
    State { x_m: sx_m - lr_m * c, y_m: sy_m - lr_m * s, theta_rad: psi_rad, v_mps: v_mps * beta_rad.cos() }
}

pub use kfc_stack::vehicle::{DynamicParams, DynamicParamsError};

/// The plant's limits and blend, on the vehicle description (private to the plant).
trait Limits {
    fn limit_steer_rate(&self, delta_rad: f64, v_delta_radps: f64) -> f64;
    fn limit_accel(&self, v_mps: f64, a_mps2: f64) -> f64;
    fn dynamic_weight(&self, v_mps: f64) -> f64;
}

impl Limits for DynamicParams {
    /// Steering rate after the limits: clipped to `±v_δmax`, 0 at the steering limit when going
    /// further.
    #[inline]
    fn limit_steer_rate(&self, delta_rad: f64, v_delta_radps: f64) -> f64 {
        if (delta_rad >= self.steer_max_rad && v_delta_radps >= 0.0)
            || (delta_rad <= -self.steer_max_rad && v_delta_radps <= 0.0)
        {
            0.0
        } else {
            v_delta_radps.clamp(-self.steer_rate_max_radps, self.steer_rate_max_radps)
        }
    }

    /// Acceleration after the limits: `[−a_max, a⁺]` with the power limit above `v_switch`, 0 at
    /// the speed range's ends when going further.
    #[inline]
    fn limit_accel(&self, v_mps: f64, a_mps2: f64) -> f64 {
        if (v_mps <= self.speed_min_mps && a_mps2 <= 0.0) || (v_mps >= self.speed_max_mps && a_mps2 >= 0.0) {
            return 0.0;
        }
        let upper = if v_mps > self.v_switch_mps {
            self.accel_max_mps2 * self.v_switch_mps / v_mps
        } else {
            self.accel_max_mps2
        };
        a_mps2.clamp(-self.accel_max_mps2, upper)
    }

    /// Weight `w` of the dynamic branch at CG speed `v` (smoothstep over the blend band; 0 when
    /// reversing).
    #[inline]
    fn dynamic_weight(&self, v_mps: f64) -> f64 {
        let s =
            ((v_mps - self.kinematic_below_mps) / (self.dynamic_above_mps - self.kinematic_below_mps)).clamp(0.0, 1.0);
        s * s * (3.0 - 2.0 * s)
    }
}

/// Full internal state of the [`DynamicPlant`], at the centre of gravity (for logs).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DynamicState {
    /// CG position `sx`, m.
    pub sx_m: f64,
    /// CG position `sy`, m.
    pub sy_m: f64,
    /// Steering angle `δ`, rad (positive turns left).
    pub delta_rad: f64,
    /// CG speed `v` (along the CG velocity), m/s.
    pub v_mps: f64,
    /// Yaw `ψ`, rad.
    pub psi_rad: f64,
    /// Yaw rate `r`, rad/s.
    pub r_radps: f64,
    /// Slip angle at the CG `β`, rad.
    pub beta_rad: f64,
}

impl DynamicState {
    #[inline]
    fn to_array(self) -> [f64; 7] {
        [self.sx_m, self.sy_m, self.delta_rad, self.v_mps, self.psi_rad, self.r_radps, self.beta_rad]
    }

    #[inline]
    fn from_array(x: [f64; 7]) -> Self {
        Self { sx_m: x[0], sy_m: x[1], delta_rad: x[2], v_mps: x[3], psi_rad: x[4], r_radps: x[5], beta_rad: x[6] }
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|x| x.is_finite())
    }
}

/// The dynamic single-track car of SPEC 2b with its low-level loop (see the module doc).
///
/// # Panics
/// Never.
///
/// # Allocation
/// None after construction.
#[derive(Clone, Debug)]
pub struct DynamicPlant {
    params: DynamicParams,
    x: DynamicState,
    accel_mps2: f64,
    steer_rate_radps: f64,
}

impl DynamicPlant {
    /// A plant with car `params`, at the origin and at rest.
    ///
    /// # Errors
    /// [`DynamicParamsError`] naming the bad field.
    pub fn new(params: DynamicParams) -> Result<Self, DynamicParamsError> {
        params.validate()?;
        Ok(Self { params, x: DynamicState::default(), accel_mps2: 0.0, steer_rate_radps: 0.0 })
    }

    /// The car's constants.
    pub fn params(&self) -> &DynamicParams {
        &self.params
    }

    /// Full internal state at the CG.
    pub fn dynamic_state(&self) -> DynamicState {
        self.x
    }

    /// Acceleration `a` applied in the last step (after the limits, at its start), m/s².
    pub fn accel_mps2(&self) -> f64 {
        self.accel_mps2
    }

    /// Steering rate `v_δ` applied in the last step (after the limits, at its start), rad/s.
    pub fn steer_rate_radps(&self) -> f64 {
        self.steer_rate_radps
    }

    /// Forward (longitudinal) speed of the rear axle `u = v cos β`, m/s.
    #[inline]
    pub fn rear_forward_speed_mps(&self) -> f64 {
        self.x.v_mps * self.x.beta_rad.cos()
    }

    /// Lateral speed of the rear axle in the body frame, `v sin β − r lr`, m/s (0 without slip).
    #[inline]
    pub fn rear_lateral_speed_mps(&self) -> f64 {
        self.x.v_mps * self.x.beta_rad.sin() - self.x.r_radps * self.params.lr_m
    }

    /// The low-level loop (module doc): commanded `(a, v_δ)` before the actuator limits.
    fn low_level(&self, command: &Command, dt_s: f64) -> (f64, f64) {
        let p = &self.params;
        let cap = 1.0 / dt_s;
        let steer_rate = |cmd: f64| {
            if cmd.is_finite() {
                let target = cmd.clamp(-p.steer_max_rad, p.steer_max_rad);
                p.steer_gain_per_s.min(cap) * (target - self.x.delta_rad)
            } else {
                0.0
            }
        };
        let v = self.x.v_mps;
        let brake = p.speed_gain_down_per_s.min(cap) * -v;
        match command.mode {
            DriveMode::Idle => (0.0, 0.0),
            DriveMode::Brake => (brake, steer_rate(command.steer_rad)),
            DriveMode::Drive if !command.speed_mps.is_finite() => (brake, steer_rate(command.steer_rad)),
            DriveMode::Drive => {
                let ratio = self.x.delta_rad.tan() * p.lr_m / p.wheelbase_m();
                let u_cmd = command.speed_mps.clamp(p.speed_min_mps, p.speed_max_mps);
                let target = (u_cmd * (1.0 + ratio * ratio).sqrt()).clamp(p.speed_min_mps, p.speed_max_mps);
                let err = target - v;
                let speeding_up = (err > 0.0 && v >= 0.0) || (err < 0.0 && v <= 0.0);
                let gain = if speeding_up { p.speed_gain_up_per_s } else { p.speed_gain_down_per_s };
                (gain.min(cap) * err, steer_rate(command.steer_rad))
            }
        }
    }

    /// State derivative for commanded `(a, v_δ)` (limits applied here, at the stage's state).
    fn derivative(&self, x: &[f64; 7], a_cmd: f64, v_delta_cmd: f64) -> [f64; 7] {
        let p = &self.params;
        let [_, _, delta, v, psi, r, beta] = *x;
        let v_delta = p.limit_steer_rate(delta, v_delta_cmd);
        let a = p.limit_accel(v, a_cmd);
        let l = p.wheelbase_m();
        let w = p.dynamic_weight(v);
        let mut f = [0.0; 7];
        if w < 1.0 {
            let tan_d = delta.tan();
            let cos2_d = delta.cos() * delta.cos();
            let ratio = tan_d * p.lr_m / l;
            let beta_k = ratio.atan();
            let (sin_bk, cos_bk) = beta_k.sin_cos();
            let r_k = v * cos_bk * tan_d / l;
            let d_beta_k = p.lr_m * v_delta / (l * cos2_d * (1.0 + ratio * ratio));
            let d_r_k = (a * cos_bk * tan_d - v * sin_bk * d_beta_k * tan_d + v * cos_bk * v_delta / cos2_d) / l;
            let fk = [
                v * (psi + beta_k).cos(),
                v * (psi + beta_k).sin(),
                v_delta,
                a,
                r_k,
                d_r_k + (r_k - r) / KINEMATIC_RELAX_S,
                d_beta_k + (beta_k - beta) / KINEMATIC_RELAX_S,
            ];
            for (fi, ki) in f.iter_mut().zip(fk) {
                *fi += (1.0 - w) * ki;
            }
        }
        if w > 0.0 {
            // w > 0 only for v > kinematic_below_mps > 0: no division by zero.
            // Per unit mass: normal loads zf, zr, slip angles αf, αr, lateral forces
            // yf = μ zf C_Sf αf, yr = μ zr C_Sr αr (each clipped to ±μ z with the friction limit),
            // then ṙ = m (lf yf − lr yr) / I and β̇ = (yf + yr) / v − r: in the linear range this
            // is exactly SPEC 2b's ṙ and β̇ (μ zf C_Sf = μ Ff / l).
            let g = GRAVITY_MPS2;
            let zf = (g * p.lr_m - a * p.h_m) / l;
            let zr = (g * p.lf_m + a * p.h_m) / l;
            let alpha_f = delta - beta - p.lf_m * r / v;
            let alpha_r = -beta + p.lr_m * r / v;
            let sat = |x: f64| if p.friction_limit { x.clamp(-1.0, 1.0) } else { x };
            let yf = p.mu * zf * sat(p.c_sf_per_rad * alpha_f);
            let yr = p.mu * zr * sat(p.c_sr_per_rad * alpha_r);
            let r_dot = p.mass_kg / p.inertia_kgm2 * (p.lf_m * yf - p.lr_m * yr);
            let beta_dot = (yf + yr) / v - r;
            let fd = [v * (psi + beta).cos(), v * (psi + beta).sin(), v_delta, a, r, r_dot, beta_dot];
            for (fi, di) in f.iter_mut().zip(fd) {
                *fi += w * di;
            }
        }
        f
    }

    /// One RK4 step of `h` seconds with the low-level loop held over it.
    fn rk4_step(&mut self, command: &Command, h: f64) {
        let (a_cmd, vd_cmd) = self.low_level(command, h);
        let p = self.params;
        self.accel_mps2 = p.limit_accel(self.x.v_mps, a_cmd);
        self.steer_rate_radps = p.limit_steer_rate(self.x.delta_rad, vd_cmd);
        let x0 = self.x.to_array();
        let shifted = |k: &[f64; 7], s: f64| -> [f64; 7] { core::array::from_fn(|i| x0[i] + s * k[i]) };
        let k1 = self.derivative(&x0, a_cmd, vd_cmd);
        let k2 = self.derivative(&shifted(&k1, 0.5 * h), a_cmd, vd_cmd);
        let k3 = self.derivative(&shifted(&k2, 0.5 * h), a_cmd, vd_cmd);
        let k4 = self.derivative(&shifted(&k3, h), a_cmd, vd_cmd);
        let mut x1: [f64; 7] = core::array::from_fn(|i| x0[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        x1[2] = x1[2].clamp(-p.steer_max_rad, p.steer_max_rad);
        x1[3] = x1[3].clamp(p.speed_min_mps, p.speed_max_mps);
        self.x = DynamicState::from_array(x1);
    }
}

impl SimPlant for DynamicPlant {
    fn name(&self) -> &'static str {
        "dynamic"
    }

    fn vehicle(&self) -> Params {
        self.params.controller_params()
    }

    /// Rear axle at `state` (position, heading `θ = ψ`, forward speed), CG `lr` ahead of it,
    /// `δ = 0`, `β = 0`, `r = 0`.
    fn reset(&mut self, state: &State) {
        let (s, c) = state.theta_rad.sin_cos();
        self.x = DynamicState {
            sx_m: state.x_m + self.params.lr_m * c,
            sy_m: state.y_m + self.params.lr_m * s,
            delta_rad: 0.0,
            v_mps: state.v_mps.clamp(self.params.speed_min_mps, self.params.speed_max_mps),
            psi_rad: state.theta_rad,
            r_radps: 0.0,
            beta_rad: 0.0,
        };
        self.accel_mps2 = 0.0;
        self.steer_rate_radps = 0.0;
    }

    /// Advance by `dt_s` in equal RK4 steps of at most [`MAX_STEP_S`]; a non-finite or
    /// non-positive `dt_s` does nothing.
    fn advance(&mut self, command: &Command, dt_s: f64) {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return;
        }
        let n = (dt_s / MAX_STEP_S).ceil().max(1.0);
        let h = dt_s / n;
        // `n` is a small positive integer for any sane `dt_s`; cap the loop all the same.
        let steps = n.min(1e9) as u64;
        for _ in 0..steps {
            self.rk4_step(command, h);
        }
    }

    /// Rear axle: [`rear_axle_state`] of the CG state.
    fn state(&self) -> State {
        rear_axle_state(self.x.sx_m, self.x.sy_m, self.x.psi_rad, self.x.v_mps, self.x.beta_rad, self.params.lr_m)
    }

    fn steer_rad(&self) -> f64 {
        self.x.delta_rad
    }

    fn yaw_rate_radps(&self) -> f64 {
        self.x.r_radps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_give_the_f1tenth_controller_params() {
        let p = DynamicParams::default();
        assert_eq!(p.validate(), Ok(()));
        let c = p.controller_params();
        assert_eq!(c.validate(), Ok(()));
        assert!((c.wheelbase_m() - 0.3302).abs() < 1e-12);
        assert_eq!(c.speed_max_mps, 15.0);
        let fast = DynamicParams { command_speed_max_mps: 20.0, ..p };
        assert_eq!(fast.controller_params().speed_max_mps, 20.0);
        assert_eq!(DynamicParams { speed_max_mps: 10.0, ..p }.controller_params().speed_max_mps, 10.0);
        assert!((p.speed_gain_up_per_s - 4.755).abs() < 1e-12);
        assert!((p.speed_gain_down_per_s - 19.02).abs() < 1e-12);
    }

    #[test]
    fn the_rear_axle_is_lr_behind_the_cg_and_moves_at_v_cos_beta() {
        let s = rear_axle_state(1.0, 2.0, core::f64::consts::FRAC_PI_2, 4.0, 0.1, 0.17);
        assert!((s.x_m - 1.0).abs() < 1e-12 && (s.y_m - 1.83).abs() < 1e-12);
        assert!((s.v_mps - 4.0 * 0.1f64.cos()).abs() < 1e-12);
        assert_eq!(s.theta_rad, core::f64::consts::FRAC_PI_2);
    }

    #[test]
    fn validate_names_the_bad_field() {
        let p = DynamicParams { inertia_kgm2: 0.0, ..Default::default() };
        assert_eq!(p.validate(), Err(DynamicParamsError::NotPositive("inertia_kgm2")));
        let p = DynamicParams { h_m: -0.1, ..Default::default() };
        assert_eq!(p.validate(), Err(DynamicParamsError::Negative("h_m")));
        let p = DynamicParams { speed_min_mps: 1.0, ..Default::default() };
        assert_eq!(p.validate(), Err(DynamicParamsError::SpeedRange));
        let p = DynamicParams { dynamic_above_mps: 0.4, ..Default::default() };
        assert_eq!(p.validate(), Err(DynamicParamsError::BlendBand));
        let p = DynamicParams { h_m: 1.0, ..Default::default() };
        assert_eq!(p.validate(), Err(DynamicParamsError::LoadTransfer));
        assert!(DynamicPlant::new(DynamicParams { mu: f64::NAN, ..Default::default() }).is_err());
    }

    #[test]
    fn params_round_trip_through_json_and_reject_unknown_fields() {
        let p = DynamicParams { mu: 0.8, ..Default::default() };
        let text = serde_json::to_string(&p).unwrap();
        let back: DynamicParams = serde_json::from_str(&text).unwrap();
        assert_eq!(back, p);
        let partial: DynamicParams = serde_json::from_str(r#"{"mu": 0.9}"#).unwrap();
        assert_eq!(partial, DynamicParams { mu: 0.9, ..Default::default() });
        assert!(serde_json::from_str::<DynamicParams>(r#"{"muu": 0.9}"#).is_err());
    }

    #[test]
    fn limits_zero_the_steering_rate_at_the_lock_and_cut_power_above_v_switch() {
        let p = DynamicParams::default();
        assert_eq!(p.limit_steer_rate(p.steer_max_rad, 1.0), 0.0);
        assert_eq!(p.limit_steer_rate(p.steer_max_rad, -10.0), -3.2);
        assert_eq!(p.limit_steer_rate(-p.steer_max_rad, -1.0), 0.0);
        assert!((p.limit_accel(2.0 * p.v_switch_mps, 100.0) - 0.5 * p.accel_max_mps2).abs() < 1e-12);
        assert_eq!(p.limit_accel(1.0, -100.0), -p.accel_max_mps2);
        assert_eq!(p.limit_accel(20.0, 1.0), 0.0);
        assert_eq!(p.limit_accel(-5.0, -1.0), 0.0);
    }

    #[test]
    fn blend_weight_is_smooth_and_covers_the_band() {
        let p = DynamicParams::default();
        assert_eq!(p.dynamic_weight(0.0), 0.0);
        assert_eq!(p.dynamic_weight(0.5), 0.0);
        assert!((p.dynamic_weight(0.75) - 0.5).abs() < 1e-12);
        assert_eq!(p.dynamic_weight(-1.0), 0.0);
        assert_eq!(p.dynamic_weight(-5.0), 0.0);
        assert_eq!(p.dynamic_weight(5.0), 1.0);
    }

    #[test]
    fn long_intervals_are_split_into_one_millisecond_steps() {
        let cmd = Command { speed_mps: 5.0, steer_rad: 0.2, accel_mps2: 0.0, mode: DriveMode::Drive };
        let mut a = DynamicPlant::new(DynamicParams::default()).unwrap();
        let mut b = a.clone();
        a.advance(&cmd, 0.01);
        for _ in 0..10 {
            b.advance(&cmd, 0.001);
        }
        let (sa, sb) = (a.dynamic_state(), b.dynamic_state());
        assert!((sa.v_mps - sb.v_mps).abs() < 1e-12 && (sa.delta_rad - sb.delta_rad).abs() < 1e-12);
        a.advance(&cmd, f64::NAN);
        a.advance(&cmd, -1.0);
        assert_eq!(a.dynamic_state(), sa);
    }
}
