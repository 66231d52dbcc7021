//! The command stage of `kfc-path` ([`PathKfc`]): the speed set point (the lead of item 10, the
//! catch-up, the governor's cap and the braking floor of item 11 of the parent module's doc)
//! and the rate and actuator limits, after which the controller's state is committed.

// `abs`, `copysign` without std; when std is linked (tests), their inherent f64 methods shadow
// the trait.
#[allow(unused_imports)]
use num_traits::Float;

use kfc_bicycle::{FlatSample, Reference, State};

use super::PathKfc;
use crate::controller::check_reference;
use crate::{Command, DriveMode, Output, Status, StepError};

impl PathKfc {
    /// The speed lead of item 10 at the error point `rp`, for the car moving along the path at
    /// `v_along`, m/s: `τ ā`, with `ā` the reference's mean planned acceleration over the next
    /// `speed_lead_up_s / 2` of the car's time (the reference's time scaled by `v_along / v_p`)
    /// and `τ` the lead up or down by its sign. The mean, not the acceleration at the point: a
    /// reference planned elsewhere has acceleration steps and, through its spline, bumps of
    /// 9-10 m/s² for a tenth of a second at the switches, and `τ` times those threw the speed
    /// command up to 2 m/s above the reference's into an S-bend (a spin on IMS at 12 m/s). The
    /// mean over the half window anticipates by 52 ms at the defaults; over the whole window
    /// (0.1 s early) it cost Table I at a_max 5 m/s² 12 mm of rmse_t, over the half 4 mm.
    pub(super) fn speed_lead(
        &self,
        reference: &mut dyn Reference,
        rp: &FlatSample,
        v_along: f64,
    ) -> Result<f64, StepError> {
        let k = self.settings;
        let vp = rp.speed_mps();
        let window = 0.5 * k.speed_lead_up_s.max(k.speed_lead_down_s);
        if window <= 0.0 || vp <= 1e-6 {
            return Ok(0.0);
        }
        let span = window * (v_along / vp).clamp(0.0, 2.0);
        if span <= 0.0 {
            return Ok(0.0);
        }
        let ahead = reference.sample(rp.t_s + span);
        check_reference(&ahead)?;
        // Speed change over `window` of the car's time, per second of it.
        let accel = (ahead.speed_mps() - vp) / window;
        Ok(accel * if accel > 0.0 { k.speed_lead_up_s } else { k.speed_lead_down_s })
    }

    /// The braking the speed command may ask at speed `v` on a path of curvature `kappa`, m/s²:
    /// the tyres' at the car's lateral acceleration `v² κ` with the share `command_brake_grip`
    /// of the grip, less the steering error's reserve, and at least the governor's own planned
    /// braking `governor_brake_grip · μ g` (infinite when off).
    pub(super) fn command_braking_mps2(&self, v: f64, kappa: f64) -> f64 {
        let k = &self.settings;
        if k.command_brake_grip <= 0.0 {
            return f64::INFINITY;
        }
        let reserve_per_v2 = k.governor_steer_error_rad / self.params.wheelbase_m();
        let brake = k.governor_brake_grip * self.params.grip_mps2();
        self.params.braking_grip(k.command_brake_grip).at_speed(v * v, kappa, reserve_per_v2).max(brake)
    }

    /// The catch-up on the time law's lag `e_s` (m, positive behind) where the path's speed is
    /// `v_path` and its curvature `kappa`, m/s: `catch_up_gain_per_s` on the lag up to
    /// `catch_up_near_m`, `catch_up_far_gain_per_s` on the rest where the path is straight
    /// (faded out as the plan's lateral acceleration `v_path² |κ|` goes from 0 to
    /// `catch_up_far_lateral_grip · μ g`, the gentle gain alone beyond), bounded by
    /// `±catch_up_mps`.
    pub(super) fn catch_up_mps(&self, e_s: f64, v_path: f64, kappa: f64) -> f64 {
        let k = &self.settings;
        let beyond = (e_s.abs() - k.catch_up_near_m).max(0.0);
        let lateral = k.catch_up_far_lateral_grip * self.params.grip_mps2();
        let straight =
            if lateral > 0.0 { (1.0 - v_path * v_path * kappa.abs() / lateral).clamp(0.0, 1.0) } else { 0.0 };
        let far = (k.catch_up_far_gain_per_s - k.catch_up_gain_per_s) * straight * beyond;
        (k.catch_up_gain_per_s * e_s + far.copysign(e_s)).clamp(-k.catch_up_mps, k.catch_up_mps)
    }

    /// Rate limits, then the actuator limits, on the raw `[v̇, δ, δ_track]`; the speed set point
    /// (integrated, led by `τ a_ff`, capped by the governor); the controller's state updated.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn limit_and_commit(
        &mut self,
        t_s: f64,
        state: &State,
        dt: f64,
        [v_dot_raw, delta_raw, delta_track]: [f64; 3],
        [v_des, lead]: [f64; 2],
        [speed_cap, speed_floor]: [f64; 2],
        threshold_active: bool,
    ) -> Result<Output, StepError> {
        let (k, p) = (self.settings, self.params);
        let jerk = k.jerk_max_mps3 * dt;
        let v_dot_limited = v_dot_raw.clamp(self.v_dot_mps2 - jerk, self.v_dot_mps2 + jerk);
        let v_dot = v_dot_limited.clamp(-p.accel_max_mps2, p.accel_max_mps2);
        // The speed the law asks now, held near the car's (so a car far below it, at a start or
        // after a slide, is not launched) and below the governor's cap.
        let v_window = v_des.clamp(state.v_mps - k.speed_window_mps, state.v_mps + k.speed_window_mps);
        let v_held = v_window.min(speed_cap).clamp(p.speed_min_mps, p.speed_max_mps);
        // The car's speed loop `a = (v_cmd − v) / τ` lags its set point by `V̇ τ`: lead it by the
        // reference's own planned acceleration, so the car's speed is the law's (the catch-up
        // is not led, so a late car is not pushed harder). Where the governor's cap holds the
        // car, the cap is led by its own rate instead: falling, so the car brakes onto it in
        // time; rising (out of a bend), by no more than the plan's own lead, so a cap that jumps
        // between two runs of the governor does not throw the car forward. The floor under the
        // braking (item 11) holds the set point up to the governor's cap at most (not the cap's
        // lead): a car faster than its tyres hold in a bend is still slowed onto the cap.
        let rate = self.governor_rate_mps2;
        let cap_lead =
            if rate > 0.0 { (rate * k.speed_lead_up_s).min(lead.max(0.0)) } else { rate * k.speed_lead_down_s };
        let speed = (v_window + lead)
            .min(speed_cap + cap_lead)
            .max(speed_floor.min(speed_cap))
            .clamp(p.speed_min_mps, p.speed_max_mps);
        let rate = p.steer_rate_max_rad_step(dt);
        let steer_limited = delta_raw.clamp(self.steer_rad - rate, self.steer_rad + rate);
        let steer = steer_limited.clamp(-p.steer_max_rad, p.steer_max_rad);

        let command = Command { speed_mps: speed, steer_rad: steer, accel_mps2: v_dot, mode: DriveMode::Drive };
        if !command.is_finite() {
            return Err(StepError::NonFiniteState);
        }
        self.v_cmd_mps = v_held;
        self.v_dot_mps2 = v_dot;
        self.steer_rad = steer;
        self.steer_track_rad = delta_track.clamp(-p.steer_max_rad, p.steer_max_rad);
        self.last_t_s = Some(t_s);
        Ok(Output {
            command,
            status: Status {
                speed_saturated: v_dot != v_dot_raw || v_held != v_des,
                steer_saturated: steer != delta_raw,
                threshold_active,
                ..Status::default()
            },
        })
    }
}
