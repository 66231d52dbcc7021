//! The tuning of `kfc-path` ([`PathSettings`]): its fields, defaults and checks.

// `round` without std; when std is linked (tests), its inherent f64 method shadows the trait.
#[allow(unused_imports)]
use num_traits::Float;

use super::governor::GovernorGrip;
use super::yaw::YAW_WINDOW_MAX;
use crate::SettingsError;

/// Tuning of [`PathKfc`](super::PathKfc).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct PathSettings {
    /// `ω_n`: cross-track bandwidth at low speed, rad/s (default 4.5).
    pub omega_n_radps: f64,
    /// Cross-track bandwidth at and above `schedule_high_mps`, rad/s (default 4.5: no schedule).
    /// Between `schedule_low_mps` and `schedule_high_mps` the bandwidth moves linearly with the
    /// reference speed.
    pub omega_n_high_radps: f64,
    /// Speed up to which `omega_n_radps` applies, m/s (default 3).
    pub schedule_low_mps: f64,
    /// Speed from which `omega_n_high_radps` applies, m/s (default 8).
    pub schedule_high_mps: f64,
    /// `K_n,i`: integral gain of the cross-track error, 1/s³ (default 2.0; 0 disables).
    pub k_i: f64,
    /// Bound of the integral term's acceleration `|K_n,i ∫e_n|`, m/s² (default 3.0).
    pub integral_max_mps2: f64,
    /// `ω_s`: along-track bandwidth, rad/s (default 1.0).
    pub omega_s_radps: f64,
    /// `τ`: delay compensated by prediction, s (default 0.03: the loop's latency, one to three
    /// 100 Hz periods from measurement to actuation on a car, plus the lag of its steering loop;
    /// 0 disables). Measured in the module doc: 0.02 matches one period of delay exactly but
    /// spins the car with three (`--sensing realistic`); 0.03 completes both.
    pub delay_s: f64,
    /// `K_us`: understeer gradient, rad per m/s² (default 0.0028, the F1tenth car of the
    /// f1tenth_gym: `(m / l)(lr / C_αf − lf / C_αr)` with its cornering stiffnesses).
    pub understeer_radpmps2: f64,
    /// Limit on the rate of change of `V̇` (jerk), m/s³ (default 50). It shapes the command's
    /// acceleration and the predictor's, not the speed command (item 10 of the module doc).
    pub jerk_max_mps3: f64,
    /// The along-track speed the law asks (before the lead) stays within this of the measured
    /// speed, m/s (default 1.5).
    pub speed_window_mps: f64,
    /// Lead of the speed command while speeding up, s (default 0.21): the time constant of the
    /// car's own speed loop, whose speed lags the set point by `V̇ τ`. The f1tenth_gym's loop
    /// (and the simulator's) is `a = k (v_cmd − v)` with `k = 10 a_max / v_max` when speeding up
    /// (`τ = v_max / (10 a_max)` = 20 / 95.1 s); 0 disables. The simulator's kinematic plant,
    /// which has no tyres and takes the commanded speed at once, runs `kfc-path` with this, the
    /// speed lead down, `rear_slip_radpmps2` and `understeer_radpmps2` at 0 and `delay_s` the
    /// run's own delay.
    pub speed_lead_up_s: f64,
    /// Lead of the speed command while slowing down, s (default 0.053: `k = 10 a_max / |v_min|`
    /// of the f1tenth_gym's loop when braking, `v_min` −5 m/s).
    pub speed_lead_down_s: f64,
    /// `V_T`: below this speed, `V_T` replaces `V` in the inverse of `A`, m/s (default 0.5).
    pub v_threshold_mps: f64,
    /// Nominal control period, s (default 0.01).
    pub dt_s: f64,
    /// Time constant of the lateral-velocity estimate from successive positions, s (default 0:
    /// off, the velocity is `V (cos θ, sin θ)` as in the KFC). When on, the body-frame lateral
    /// velocity of the rear axle (its slip, which the kinematic model says is 0) is estimated by
    /// a first-order filter of the position differences and added to the measured velocity.
    pub slip_filter_s: f64,
    /// Track the path by projection (default true): the cross-track error, its rate and the
    /// curvature feed-forward are taken at the point of the reference nearest to the (predicted)
    /// car, found by Newton's method on the time, and only the along-track channel follows the
    /// time law. `false`: all errors at the time-indexed reference point.
    pub projection: bool,
    /// `K_r`: rear-axle slip per lateral acceleration, rad per m/s² (default 0.0178, the
    /// f1tenth_gym car: `1 / (μ g C_Sr)`; 0 disables). The rear axle of a real car slides outward
    /// in a turn by `α_r = K_r a_y`, so its velocity points `α_r` outside its heading; the
    /// controller uses that direction for the velocity and the inverse of `A`.
    pub rear_slip_radpmps2: f64,
    /// Longitudinal command from the along-track channel only (default true): `V̇ = u_s`,
    /// instead of `V̇ = U·(cos θ, sin θ)`, which accelerates the car whenever it points into the
    /// turn to correct an outward error, at the tyre limit the wrong way.
    pub decouple_speed: bool,
    /// With `projection`: how much faster than the path's speed profile where it is the car
    /// may go to catch up with the time law, m/s (default 2.0).
    pub catch_up_mps: f64,
    /// With `projection`: catch-up speed per metre of lag behind the time law (or lead ahead of
    /// it), 1/s (default 1.5), on the lag up to `catch_up_near_m`.
    pub catch_up_gain_per_s: f64,
    /// The lag behind the time law up to which `catch_up_gain_per_s` alone applies, m (default
    /// 0.1: three times the position noise of `--sensing realistic`, and five or more times the
    /// along-track error of a race line or of the paper's references, which the gentle gain
    /// tracks as it did before stop 32).
    pub catch_up_near_m: f64,
    /// Catch-up speed per metre of the lag beyond `catch_up_near_m`, 1/s (default 4; equal to
    /// `catch_up_gain_per_s`: one gain throughout, as before stop 32), where the path is
    /// straight (see `catch_up_far_lateral_grip`). A car that lost half a metre braking for a
    /// bend it could not take at the reference's pace makes it up on the next straight
    /// instead of over the rest of the lap.
    pub catch_up_far_gain_per_s: f64,
    /// Lateral acceleration of the plan, as a fraction of `μ g`, at which the far gain is faded
    /// out, dimensionless (default 0.5; 0: never the far gain). Between 0 and this the far
    /// gain's share falls linearly. Where the plan turns at half the grip the friction ellipse
    /// still leaves 87 % of the car's acceleration; out of a bend, where the plan's own
    /// acceleration and turning use the tyres, the far gain ran a car with 5 % less grip wide.
    pub catch_up_far_lateral_grip: f64,
    /// With `projection`: the curvature feed-forward is the mean over this window of the
    /// reference's time centred on the projection, s (default 0.2; 0: the curvature at the
    /// projection).
    pub curvature_window_s: f64,
    /// `K_ψ`: gain of the counter-steer against the yaw rate beyond the one the tracking law
    /// asks for, dimensionless (default 3.0; 0 disables). The yaw rate is estimated from
    /// successive measured headings; the wanted one is the steady yaw rate
    /// `V tan δ_track / (L + K_us V²)` of the tracking law's own steering.
    pub yaw_damping: f64,
    /// Speed from which the yaw damping acts in full, m/s (default 4; 3 before stop 32). Below
    /// it the counter-steer is faded in linearly from 0 at 1 m/s (at 1 m/s or less: in full
    /// from 1 m/s): a slow car does not slide, and the counter-steer per rad/s of measured
    /// excess yaw rate grows as `1 / V`, and with it the heading noise's share of the steering.
    pub yaw_damping_full_mps: f64,
    /// Time constant of a first-order filter after the yaw-rate fit, s (default 0: none).
    /// Before issue 20 the yaw rate was this filter (0.02 s) of the heading differences
    /// (`yaw_window_s = 0.01`).
    pub yaw_filter_s: f64,
    /// Span of the measured headings the yaw rate is fitted over (least-squares slope), s
    /// (default 0.05: five periods, six headings; at most 16 periods `dt_s`; 0.01 or less: the
    /// difference quotient of the last two). The fit's delay is half the span.
    pub yaw_window_s: f64,
    /// How many standard deviations of its own noise an excess yaw rate must reach before the
    /// yaw damping acts on it in full, dimensionless (default 2; 0: the estimate as it is). The
    /// damping acts on `e · e² / (e² + d²)`, `d` being this many of the fit's standard
    /// deviations, measured from its residuals as the car drives.
    pub yaw_shrink_sigmas: f64,
    /// The speed governor's lateral acceleration where the reference asks more than the tyres
    /// have, as a fraction of the car's grip `μ g` (`Params::mu`), dimensionless (default 0.83:
    /// 8.5 m/s² on the f1tenth_gym car; 0: governor off). See item 9 of the module doc.
    pub governor_lateral_grip: f64,
    /// Deceleration the governor plans with to slow down for a bend the reference takes too
    /// fast, as a fraction of `μ g`, dimensionless (default 0.2: 2.1 m/s²; where the reference
    /// itself brakes harder, its own braking is used).
    pub governor_brake_grip: f64,
    /// Distance of path the governor looks ahead, m (default 15; at least the distance the car
    /// needs to brake from the reference's speed to rest at `governor_brake_grip`).
    pub governor_preview_m: f64,
    /// Share of the car's grip the governor lets braking and turning use together at
    /// standstill, dimensionless (default 0.85; 0.8 before stop 33, 0.83 before stop 28): on each
    /// segment of the preview the car brakes at most
    /// [`Params::braking_grip_mps2`](kfc_bicycle::Params::braking_grip_mps2) of tyres with the
    /// share `governor_combined_grip − σ V² / (L μ g)` of `μ g` (`σ` =
    /// `governor_steer_error_rad`, `V` the speed the governor allows at the segment's end),
    /// however hard the reference brakes there. It is the margin for what the controller does
    /// not know where the rear axle unloads as the car brakes into a bend: the localisation's
    /// noise and delay and the road's μ in this share, the steering's error, whose lateral
    /// acceleration grows as `V²`, in `σ` (module doc of `governor`, stop 33).
    pub governor_combined_grip: f64,
    /// `σ`: the steering error whose lateral acceleration `V² σ / L` the governor keeps in
    /// reserve while the car brakes and turns, on top of `governor_combined_grip`'s margin, rad
    /// (default 0.0025, about a tenth of the understeer correction `K_us a_y` at 0.8 μ g, 0.023
    /// rad; 0: one share at every speed, as before stop 33). On the f1tenth_gym car it takes
    /// 0.106 of the grip at 12 m/s, 0.047 at 8 m/s, 0.018 at 5 m/s.
    pub governor_steer_error_rad: f64,
    /// Share of the car's grip `μ g` up to which a car behind the time law may drive faster
    /// than the reference, at points where the reference's own plan is within the tyres,
    /// dimensionless (default 0.9; `governor_lateral_grip` before issue 20). A feasible plan at
    /// the paper's 0.8 μg leaves a late car 2 % of speed to catch up with at 0.83 μg; in a run
    /// of slow bends it fell further behind at every one (Oschersleben at 12 m/s). At 0.9 a
    /// late car uses half the plan's margin. Measured in the module doc (item 9).
    pub governor_catch_up_grip: f64,
    /// Share of the car's grip `μ g` within which the speed command brakes while the car turns,
    /// dimensionless (default 1; 0: off; stop 34): the command never asks the car's speed loop
    /// to slow it faster than [`Params::braking_grip_mps2`](kfc_bicycle::Params::braking_grip_mps2)
    /// of tyres with this share of the grip, less the reserve `σ V² / L` of
    /// `governor_steer_error_rad`, allows at the car's lateral acceleration `V² κ` (its predicted
    /// speed, the path's curvature where it is), however hard the reference brakes there: the
    /// set point stays `(speed_lead_down_s + dt) B` below the car's speed at most. The whole
    /// grip, not the governor's share: the governor plans within its share, this only keeps
    /// the car from following a reference's own braking beyond what the rear axle holds
    /// (module doc, item 11).
    pub command_brake_grip: f64,
    /// The braking at which the car turns neutral-steer, m/s² (default 1.6, the f1tenth_gym car
    /// with its tyres' cornering stiffness and the load moved off the rear axle; 0: off; stop
    /// 34). Beyond it the braked car oversteers and its yaw mode is unstable above a critical
    /// speed; with `understeer_radpmps2` (`K_us`, the car without braking) the governor plans its
    /// own braking, where the reference does not brake, at up to `a_n (1 + L / (3 K_us V²))`,
    /// the braking whose critical speed is `√3` times the speed `V` (at least
    /// `governor_brake_grip · μ g`): on that car 2.0 m/s² at 12 m/s (below the 2.1 of
    /// `governor_brake_grip`), 2.6 at 8, 4.1 at 5, 5.5 at 4.
    pub governor_neutral_brake_mps2: f64,
}

impl Default for PathSettings {
    fn default() -> Self {
        let g = GovernorGrip::default();
        Self {
            omega_n_radps: 4.5,
            omega_n_high_radps: 4.5,
            schedule_low_mps: 3.0,
            schedule_high_mps: 8.0,
            k_i: 2.0,
            integral_max_mps2: 3.0,
            omega_s_radps: 1.0,
            delay_s: 0.03,
            understeer_radpmps2: 0.0028,
            jerk_max_mps3: 50.0,
            speed_window_mps: 1.5,
            speed_lead_up_s: 0.21,
            speed_lead_down_s: 0.053,
            v_threshold_mps: 0.5,
            dt_s: 0.01,
            slip_filter_s: 0.0,
            projection: true,
            rear_slip_radpmps2: 0.0178,
            decouple_speed: true,
            catch_up_mps: 2.0,
            catch_up_gain_per_s: 1.5,
            catch_up_near_m: 0.1,
            catch_up_far_gain_per_s: 4.0,
            catch_up_far_lateral_grip: 0.5,
            curvature_window_s: 0.2,
            yaw_damping: 3.0,
            yaw_damping_full_mps: 4.0,
            yaw_filter_s: 0.0,
            yaw_window_s: 0.05,
            yaw_shrink_sigmas: 2.0,
            governor_lateral_grip: g.lateral,
            governor_brake_grip: g.brake,
            governor_preview_m: g.preview_m,
            governor_combined_grip: g.combined,
            governor_steer_error_rad: g.steer_error_rad,
            governor_catch_up_grip: g.catch_up,
            command_brake_grip: 1.0,
            governor_neutral_brake_mps2: g.neutral_brake_mps2,
        }
    }
}

impl PathSettings {
    /// The speed governor's `governor_*` fields.
    pub fn governor_grip(&self) -> GovernorGrip {
        GovernorGrip {
            lateral: self.governor_lateral_grip,
            brake: self.governor_brake_grip,
            preview_m: self.governor_preview_m,
            combined: self.governor_combined_grip,
            steer_error_rad: self.governor_steer_error_rad,
            catch_up: self.governor_catch_up_grip,
            neutral_brake_mps2: self.governor_neutral_brake_mps2,
            understeer_radpmps2: self.understeer_radpmps2,
        }
    }

    /// Check every field; the error names the first bad one.
    ///
    /// # Errors
    /// [`SettingsError`] naming the field.
    pub fn validate(&self) -> Result<(), SettingsError> {
        for (name, v) in [
            ("omega_n_radps", self.omega_n_radps),
            ("omega_n_high_radps", self.omega_n_high_radps),
            ("schedule_high_mps", self.schedule_high_mps),
            ("omega_s_radps", self.omega_s_radps),
            ("jerk_max_mps3", self.jerk_max_mps3),
            ("speed_window_mps", self.speed_window_mps),
            ("v_threshold_mps", self.v_threshold_mps),
            ("dt_s", self.dt_s),
            ("governor_brake_grip", self.governor_brake_grip),
            ("governor_preview_m", self.governor_preview_m),
            ("governor_combined_grip", self.governor_combined_grip),
            ("yaw_damping_full_mps", self.yaw_damping_full_mps),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SettingsError::NotPositive(name));
            }
        }
        for (name, v) in [
            ("k_i", self.k_i),
            ("integral_max_mps2", self.integral_max_mps2),
            ("delay_s", self.delay_s),
            ("understeer_radpmps2", self.understeer_radpmps2),
            ("slip_filter_s", self.slip_filter_s),
            ("schedule_low_mps", self.schedule_low_mps),
            ("rear_slip_radpmps2", self.rear_slip_radpmps2),
            ("catch_up_mps", self.catch_up_mps),
            ("speed_lead_up_s", self.speed_lead_up_s),
            ("speed_lead_down_s", self.speed_lead_down_s),
            ("catch_up_gain_per_s", self.catch_up_gain_per_s),
            ("catch_up_near_m", self.catch_up_near_m),
            ("catch_up_far_gain_per_s", self.catch_up_far_gain_per_s),
            ("catch_up_far_lateral_grip", self.catch_up_far_lateral_grip),
            ("curvature_window_s", self.curvature_window_s),
            ("yaw_damping", self.yaw_damping),
            ("yaw_filter_s", self.yaw_filter_s),
            ("yaw_window_s", self.yaw_window_s),
            ("yaw_shrink_sigmas", self.yaw_shrink_sigmas),
            ("governor_lateral_grip", self.governor_lateral_grip),
            ("governor_catch_up_grip", self.governor_catch_up_grip),
            ("governor_steer_error_rad", self.governor_steer_error_rad),
            ("command_brake_grip", self.command_brake_grip),
            ("governor_neutral_brake_mps2", self.governor_neutral_brake_mps2),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SettingsError::Negative(name));
            }
        }
        if self.yaw_window_s > YAW_WINDOW_MAX as f64 * self.dt_s + 1e-9 {
            return Err(SettingsError::AtMost { name: "yaw_window_s", bound: "16 control periods (`dt_s`)" });
        }
        Ok(())
    }

    /// Heading increments the yaw-rate fit spans (`yaw_window_s / dt_s`, at least 1).
    pub(super) fn yaw_increments(&self) -> usize {
        ((self.yaw_window_s / self.dt_s).round() as usize).clamp(1, YAW_WINDOW_MAX)
    }
}
