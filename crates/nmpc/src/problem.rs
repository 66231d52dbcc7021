//! The optimal control problem of SPEC section 5 and its tuning.
//!
//! ```text
//! minimize   Σ_{j=0}^{N−1} u_jᵀ R u_j + Σ_{i=1}^{N} (X_ref,i − X_i)ᵀ Q (X_ref,i − X_i)
//! subject to X_0 = measured state,  X_{i+1} = f(X_i, u_i)      (forward Euler, kfc_bicycle::model)
//!            −Δ_0 ≤ u_0 − u_applied ≤ Δ_0,  −Δ ≤ u_{j+1} − u_j ≤ Δ
//!            u_min ≤ u_j ≤ u_max
//! X = [x, y, θ, v],  u = [a, δ],  R = diag(R_acc, R_steer),  Q = diag(Q_x, Q_y, Q_θ, Q_v)
//! ```
//!
//! `X_ref,i` is the reference at `t + i dt`: position, heading (unwrapped to the measured θ) and
//! speed. The input bounds are the vehicle's (`±accel_max`, `±steer_max` of
//! [`Params`](kfc_bicycle::Params)); the rate limits are `Δ = [jerk_max, steer_rate_max] dt`
//! inside the horizon and `Δ_0 = [jerk_max, steer_rate_max] Δt` from the input applied at the
//! previous step, `Δt` before.

use serde::{Deserialize, Serialize};

use crate::SettingsError;

/// Longest horizon accepted, steps: keeps the dense condensed QP small.
pub const MAX_HORIZON: usize = 200;

/// How the QP of one SQP iteration is posed to clarabel.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum QpForm {
    /// Full condensing: the states are eliminated through the linearized dynamics, leaving a dense
    /// QP in the `2N` inputs (dense `P`, constant `A`). Fastest here, the default.
    #[default]
    Condensed,
    /// The sparse multiple-shooting-like form in inputs and states (`6N` variables), the
    /// linearized dynamics as `4N` equality rows (constant `P`, `A` refreshed per iteration).
    Sparse,
}

/// Tuning of the NMPC. `Default` is the one place the defaults live; they were chosen once for
/// every track (see the crate README, "Defaults").
///
/// With the `serde` derive, `#[serde(default, deny_unknown_fields)]`: a TOML `[nmpc]` table or a
/// CLI flag sets any subset of the fields.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Settings {
    /// Horizon `N`, steps, `1..=200` (default 10).
    pub horizon: usize,
    /// Step `dt` of the prediction model, s, `(0, 1]` (default 0.1; horizon `N dt` = 1 s).
    pub dt_s: f64,
    /// `Q_x`, weight of the x position error, 1/m², `≥ 0` (default 10).
    pub q_x: f64,
    /// `Q_y`, weight of the y position error, 1/m², `≥ 0` (default 10).
    pub q_y: f64,
    /// `Q_θ`, weight of the heading error, 1/rad², `≥ 0` (default 1).
    pub q_theta: f64,
    /// `Q_v`, weight of the speed error, s²/m², `≥ 0` (default 1).
    pub q_v: f64,
    /// `R_acc`, weight of the acceleration, s⁴/m², `≥ 0` (default 0.01).
    pub r_accel: f64,
    /// `R_steer`, weight of the steering angle, 1/rad², `≥ 0` (default 0.1).
    pub r_steer: f64,
    /// Weight of the steering's change, 1/rad², `≥ 0` (ours, not SPEC 5's; default 0: off):
    /// `Σ_j w (δ_j − δ_{j−1})²` added to the cost, `δ_{−1}` the steering applied last.
    pub r_steer_change: f64,
    /// `Δa_max / dt`: jerk limit, m/s³, `> 0` (default 50). The steering-rate limit is the
    /// vehicle's `steer_rate_max_radps`.
    pub jerk_max_mps3: f64,
    /// Nominal time between control steps, s, `(0, dt]` (default 0.01, 100 Hz): the speed command
    /// is `v + a_0 · control_period`, and the first step after a reset uses it as `Δt`.
    pub control_period_s: f64,
    /// Most SQP iterations per step, `≥ 1` (default 1 = real-time iteration).
    pub sqp_iterations: u16,
    /// The SQP stops early once `max |u_k − u_{k−1}|` is at most this, `≥ 0` (default 1e-6;
    /// 0 always runs `sqp_iterations`).
    pub sqp_step_tol: f64,
    /// Condensed (default) or sparse QP.
    pub form: QpForm,
    /// clarabel's `max_iter`, interior-point iterations per QP, `≥ 0` (default 50; 0 forces a
    /// failure, for tests).
    pub qp_max_iter: u32,
    /// clarabel's `tol_gap_abs`, `tol_gap_rel` and `tol_feas`, `> 0` (default 1e-6: 4.0
    /// interior-point iterations per QP on the IMS lap against 4.4 at 1e-7, closed-loop tracking
    /// unchanged; 1e-5 takes 3.4 and tracks the same at speed, a little looser from rest).
    pub qp_tol: f64,
    /// clarabel's `iterative_refinement_enable` (default false: about halves the solve time at
    /// this size with no loss of accuracy at `qp_tol`).
    pub qp_iterative_refinement: bool,
    /// Condensed form: solve first the QP with only the box of `u_0` (its bounds and the rate
    /// band from the input applied last, 4 rows), and the full QP only when that solution
    /// violates a bound or rate limit of a later stage (default true). Exact: a relaxation's
    /// minimizer that is feasible for the full QP is its minimizer. Ignored by the sparse form.
    pub qp_screening: bool,
    /// clarabel's `equilibrate_enable` (default true). The scaling is computed once at setup
    /// from a representative linearization and reused by every in-place update.
    pub qp_equilibrate: bool,
    /// Grip guard (ours, not SPEC 5's; [`Settings::paper`] turns it off): the share of the
    /// tyres' grip `μ g` a stage's lateral acceleration may ask, which bounds the steering at
    /// speed (see the crate README, "Grip guard": measured, it lost more laps than it saved, so it
    /// is off by default), `[0, 2]`, 0 = off (default 0).
    pub grip_fraction: f64,
    /// Grip guard: the lateral budget lost per m/s² of the stage's braking or acceleration
    /// (the load it moves off one axle), `≥ 0`, down to half the budget at most (default 0.49,
    /// the f1tenth_gym car's rear axle while braking, `μ h / lf`).
    pub grip_load_transfer: f64,
    /// Grip guard: the car's understeer gradient `K_us`, rad/(m/s²), `≥ 0`: the steering it
    /// needs beyond the kinematic `atan(L κ)` per m/s² of lateral acceleration (default
    /// 0.00279, the f1tenth_gym car's `(1/C_Sf − 1/C_Sr) / (μ g)`).
    pub grip_understeer_rad_per_mps2: f64,
    /// Most the integrated speed command may run ahead of or behind the measured speed, m/s,
    /// `≥ 0`, 0 = unbounded as in SPEC 5 (ours, default 0; 1 with the leads below completes 5 of
    /// the 8 feasible sample references: see the crate README, "Speed command"). In a slide the
    /// measured forward speed drops and an unbounded integrator winds up.
    pub speed_lead_max_mps: f64,
    /// Lead of the speed command while speeding up, s, `≥ 0` (ours; default 0 = none, as in
    /// SPEC 5; 0.21 is the f1tenth_gym car's speed loop `a = k (v_cmd − v)`, `τ = 1 / k`, as
    /// `kfc-path`'s): the command is the integrated speed plus `τ a_0`, so the car's own loop
    /// realizes `a_0` now instead of lagging the plan by `a_0 τ`.
    pub speed_lead_up_s: f64,
    /// Lead of the speed command while slowing down, s, `≥ 0` (default 0; 0.053 for the
    /// f1tenth_gym car braking).
    pub speed_lead_down_s: f64,
    /// Time governor (ours, not SPEC 5's; [`Settings::spec5`] turns it off): the QP tracks the
    /// reference on a clock of its own that slows down, before a bend the reference takes
    /// faster than the tyres hold while braking and turning, to the speed `kfc-path`'s governor
    /// allows there ([`kfc_core::SpeedGovernor`]), and catches up where the reference stays
    /// within them (see the crate README, "Beyond SPEC 5"; default true).
    pub time_governor: bool,
    /// Time governor: how fast a late clock catches up, per second of lag: the clock runs at
    /// `1 + min(k · lag, 0.2)` times the reference's where the governor allows it, `≥ 0`
    /// (default 0.5).
    pub governor_catch_up_per_s: f64,
    /// Time governor: the share of the car's grip braking and turning may use together
    /// (`kfc-path`'s `governor_combined_grip`), `(0, 2]` (default 0.9; see the crate README, "Time
    /// governor": 1.0 tracks closer but slides the rear axle to 0.4-0.9 rad on five of the 16
    /// sample references, 0.8 loses two feasible laps with the road's μ 5 % low).
    pub governor_combined_grip: f64,
    /// Understeer compensation, rad per m/s² of lateral acceleration (ours, not SPEC 5's): the
    /// applied steering is the plan's `δ_0` plus `understeer_radpmps2 v² tan δ / L` at the last
    /// step's `δ_0` (fixed before the QP, whose first rate band then holds the command), `≥ 0`
    /// (default 0.0014, half the f1tenth_gym car's gradient 0.0028 that `kfc-path` uses; 0 =
    /// off). The QP's own position feedback closes the rest. The full gradient scales the
    /// feedback, and so the localisation's noise, by `1 + K v² / L` (2.2 at 12 m/s), and with
    /// realistic sensing lost 9 of the 12 race-line cells (crate README, "Beyond SPEC 5").
    pub understeer_radpmps2: f64,
    /// Delay compensated by prediction, s, `[0, 0.5]` (ours; default 0): the QP plans from the
    /// measured state predicted this far ahead under the input applied last, against the
    /// reference this much later (crate README: 0.03 helps with `--sensing realistic`, hurts
    /// without).
    pub delay_s: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            horizon: 10,
            dt_s: 0.1,
            q_x: 10.0,
            q_y: 10.0,
            q_theta: 1.0,
            q_v: 1.0,
            r_accel: 0.01,
            r_steer: 0.1,
            r_steer_change: 0.0,
            jerk_max_mps3: 50.0,
            control_period_s: 0.01,
            sqp_iterations: 1,
            sqp_step_tol: 1e-6,
            form: QpForm::Condensed,
            qp_max_iter: 50,
            qp_tol: 1e-6,
            qp_iterative_refinement: false,
            qp_screening: true,
            qp_equilibrate: true,
            grip_fraction: 0.0,
            grip_load_transfer: 0.49,
            grip_understeer_rad_per_mps2: 0.00279,
            speed_lead_max_mps: 1.0,
            speed_lead_up_s: 0.21,
            speed_lead_down_s: 0.053,
            time_governor: true,
            governor_catch_up_per_s: 0.5,
            governor_combined_grip: 0.9,
            understeer_radpmps2: 0.0014,
            delay_s: 0.0,
        }
    }
}

impl Settings {
    /// The defaults in SPEC 5's formulation: [`Settings::spec5`] of [`Settings::default`].
    pub fn paper() -> Self {
        Self::default().spec5()
    }

    /// These settings with everything that is ours and not SPEC 5's off (no grip guard, an
    /// unbounded speed integrator without lead, no time governor, no understeer, no delay
    /// prediction); every other field kept. The formulation the
    /// paper grid's Tables I-IV run.
    pub fn spec5(self) -> Self {
        Self {
            grip_fraction: 0.0,
            speed_lead_max_mps: 0.0,
            time_governor: false,
            understeer_radpmps2: 0.0,
            delay_s: 0.0,
            r_steer_change: 0.0,
            ..self.without_speed_lead()
        }
    }

    /// These settings without the speed-command lead, for a car that takes the commanded speed
    /// at once (the simulator's kinematic plant has no speed loop to lead).
    pub fn without_speed_lead(self) -> Self {
        Self { speed_lead_up_s: 0.0, speed_lead_down_s: 0.0, ..self }
    }

    /// These settings for a car without tyres or speed loop (the simulator's kinematic plant):
    /// no speed lead, no understeer.
    pub fn for_kinematic_plant(self) -> Self {
        Self { understeer_radpmps2: 0.0, ..self.without_speed_lead() }
    }

    /// Check every field against its documented range.
    ///
    /// # Errors
    /// [`SettingsError`] naming the first bad field.
    pub fn validate(&self) -> Result<(), SettingsError> {
        if self.horizon == 0 || self.horizon > MAX_HORIZON {
            return Err(SettingsError::OutOfRange("horizon", "1 to 200 prediction steps"));
        }
        if !(self.dt_s.is_finite() && self.dt_s > 0.0) {
            return Err(SettingsError::NotPositive("dt_s"));
        }
        if self.dt_s > 1.0 {
            return Err(SettingsError::OutOfRange("dt_s", "at most 1 s per prediction step"));
        }
        let weights = [
            ("q_x", self.q_x),
            ("q_y", self.q_y),
            ("q_theta", self.q_theta),
            ("q_v", self.q_v),
            ("r_accel", self.r_accel),
            ("r_steer", self.r_steer),
            ("r_steer_change", self.r_steer_change),
            ("sqp_step_tol", self.sqp_step_tol),
            ("grip_fraction", self.grip_fraction),
            ("grip_understeer_rad_per_mps2", self.grip_understeer_rad_per_mps2),
            ("grip_load_transfer", self.grip_load_transfer),
            ("speed_lead_max_mps", self.speed_lead_max_mps),
            ("speed_lead_up_s", self.speed_lead_up_s),
            ("speed_lead_down_s", self.speed_lead_down_s),
            ("governor_catch_up_per_s", self.governor_catch_up_per_s),
            ("understeer_radpmps2", self.understeer_radpmps2),
            ("delay_s", self.delay_s),
        ];
        for (name, w) in weights {
            if !(w.is_finite() && w >= 0.0) {
                return Err(SettingsError::Negative(name));
            }
        }
        let positive = [
            ("jerk_max_mps3", self.jerk_max_mps3),
            ("control_period_s", self.control_period_s),
            ("qp_tol", self.qp_tol),
        ];
        for (name, p) in positive {
            if !(p.is_finite() && p > 0.0) {
                return Err(SettingsError::NotPositive(name));
            }
        }
        if self.control_period_s > self.dt_s {
            return Err(SettingsError::OutOfRange(
                "control_period_s",
                "(0, dt_s]: a control period is at most one prediction step",
            ));
        }
        if !(self.governor_combined_grip > 0.0 && self.governor_combined_grip <= 2.0) {
            return Err(SettingsError::OutOfRange("governor_combined_grip", "(0, 2] times the tyres' grip"));
        }
        if self.delay_s > 0.5 {
            return Err(SettingsError::OutOfRange("delay_s", "0 to 0.5 s"));
        }
        if self.grip_fraction > 2.0 {
            return Err(SettingsError::OutOfRange("grip_fraction", "0 (off) to 2 times the tyres' grip"));
        }
        if self.sqp_iterations == 0 {
            return Err(SettingsError::OutOfRange("sqp_iterations", "at least 1"));
        }
        Ok(())
    }

    /// The diagonal of `Q`: `[Q_x, Q_y, Q_θ, Q_v]`.
    pub fn q_diag(&self) -> [f64; 4] {
        [self.q_x, self.q_y, self.q_theta, self.q_v]
    }

    /// The diagonal of `R`: `[R_acc, R_steer]`.
    pub fn r_diag(&self) -> [f64; 2] {
        [self.r_accel, self.r_steer]
    }
}

/// The input limits of the OCP, from the vehicle parameters and the settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Limits {
    /// `u_max = [accel_max, steer_max]`; `u_min = −u_max`.
    pub u_max: [f64; 2],
    /// Rates `[jerk_max, steer_rate_max]`, per second.
    pub rate: [f64; 2],
}

impl Limits {
    pub(crate) fn new(params: &kfc_bicycle::Params, settings: &Settings) -> Self {
        Self {
            u_max: [params.accel_max_mps2, params.steer_max_rad],
            rate: [settings.jerk_max_mps3, params.steer_rate_max_radps],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        assert_eq!(Settings::default().validate(), Ok(()));
    }

    #[test]
    fn validate_names_the_bad_field() {
        let s = Settings { horizon: 0, ..Default::default() };
        assert_eq!(s.validate(), Err(SettingsError::OutOfRange("horizon", "1 to 200 prediction steps")));
        let s = Settings { dt_s: f64::NAN, ..Default::default() };
        assert_eq!(s.validate(), Err(SettingsError::NotPositive("dt_s")));
        let s = Settings { q_theta: -1.0, ..Default::default() };
        assert_eq!(s.validate(), Err(SettingsError::Negative("q_theta")));
        let s = Settings { control_period_s: 0.5, ..Default::default() };
        assert_eq!(
            s.validate(),
            Err(SettingsError::OutOfRange(
                "control_period_s",
                "(0, dt_s]: a control period is at most one prediction step"
            ))
        );
        let s = Settings { sqp_iterations: 0, ..Default::default() };
        assert_eq!(s.validate(), Err(SettingsError::OutOfRange("sqp_iterations", "at least 1")));
        let s = Settings { governor_combined_grip: 0.0, ..Default::default() };
        assert_eq!(
            s.validate(),
            Err(SettingsError::OutOfRange("governor_combined_grip", "(0, 2] times the tyres' grip"))
        );
        let s = Settings { delay_s: 0.6, ..Default::default() };
        assert_eq!(s.validate(), Err(SettingsError::OutOfRange("delay_s", "0 to 0.5 s")));
        let s = Settings { understeer_radpmps2: -1.0, ..Default::default() };
        assert_eq!(s.validate(), Err(SettingsError::Negative("understeer_radpmps2")));
        let s = Settings { r_steer_change: f64::NAN, ..Default::default() };
        assert_eq!(s.validate(), Err(SettingsError::Negative("r_steer_change")));
    }

    #[test]
    fn spec5_turns_off_everything_that_is_ours() {
        let s = Settings { delay_s: 0.03, grip_fraction: 0.9, r_steer_change: 5.0, ..Default::default() }.spec5();
        assert!(!s.time_governor);
        assert_eq!(
            [
                s.grip_fraction,
                s.speed_lead_max_mps,
                s.speed_lead_up_s,
                s.speed_lead_down_s,
                s.understeer_radpmps2,
                s.delay_s,
                s.r_steer_change
            ],
            [0.0; 7]
        );
        assert_eq!((s.horizon, s.q_x, s.jerk_max_mps3), (10, 10.0, 50.0), "SPEC 5's own fields are kept");
        let k = Settings::default().for_kinematic_plant();
        assert!(k.time_governor && k.understeer_radpmps2 == 0.0 && k.speed_lead_up_s == 0.0);
    }
}
