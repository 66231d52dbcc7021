//! `kfc-path`: the flatness controller in the path frame, made for racing speed.
//!
//! The faithful [`Kfc`](crate::Kfc) stays exactly as SPEC section 4. This controller keeps what
//! makes it attractive (a closed-form law through the same flatness inverse
//! [`flatness::inverse`], microseconds of CPU, no allocation, no solver) and adds what the
//! measurements on the dynamic single-track plant showed missing at 8-12 m/s:
//!
//! 1. **Delay compensation.** The car acts on a command one control period later (the loop's
//!    delay) and its steering and speed loops lag behind the set points. The controller predicts
//!    its state `τ = delay_s` ahead with the kinematic bicycle ([`model::rk4_step`]) under the last
//!    command, and tracks the reference at `t + τ` from there.
//! 2. **Path-frame feedback.** Errors are split along the reference's unit tangent `T` and normal
//!    `N`: `e_s = (f_d − f̂)·T`, `e_n = (f_d − f̂)·N` and their rates from `ḟ_d − ḟ̂`. The
//!    cross-track error, which is what rmse_p and ε measure, gets the stiff gains (`ω_n`); the
//!    along-track error, which only shifts time, gets soft ones (`ω_s`), so a late car does not
//!    cut the corner to catch up.
//! 3. **Integral cross-track action.** A tyre that slips needs more steering than `atan(L κ)` for
//!    the same curvature (understeer); a PD law answers with a steady offset of `Δa_n / ω_n²`
//!    (over a metre at 8 m/s on the default car). A bounded integral of `e_n` removes it.
//! 4. **Understeer feed-forward.** The steering adds `K_us a_y`, `a_y = V² tan δ / L` the lateral
//!    acceleration of the commanded turn, `K_us` the understeer gradient (rad per m/s²).
//! 5. **Rate limits.** The steering command moves at most `steer_rate_max · dt` per step (the
//!    actuator cannot follow faster, and a saturated steering loop adds lag), and `V̇` at most
//!    `jerk_max · dt`.
//!
//! With `U = (a_d·T + K_s,d ė_s + K_s,p e_s) T + (a_d·N + K_n,d ė_n + K_n,p e_n + K_n,i ∫e_n) N`,
//! the flatness inverse at the predicted heading and speed gives `(V̇, δ_kin)`, then
//! `δ = δ_kin + K_us V̂² tan δ_kin / L`. Gains are critically damped: `K_d = 2 ω`, `K_p = ω²`.
//! The speed command is the integrated `V̇` as in the KFC, but held within `speed_window_mps` of
//! the measured speed so it cannot wind up while the car lags.
//!
//! # What the measurements showed
//!
//! On the dynamic plant (friction-limited tyres, 10 ms actuator delay, estimator noise), Table I
//! of the paper grid (feasible, V_max 8/10/12 on IMS, Monza, Silverstone, Oschersleben, one run
//! per cell, `kfc grid --paper --tables I --runs 1 --controllers kfc-path --config p.toml`):
//!
//! | variant | cells completed (of 12) | ε < 0.8 m | mean rmse_p m |
//! | --- | --- | --- | --- |
//! | faithful `kfc` (ω = 2) | 12 | 0 | 0.62 |
//! | `kfc-path` defaults (ω_n 3, τ 0.02 s, K_us 0.0028, K_i 2) | 11 | 3 | 0.39 |
//! | ω_n 5 | 8 | 8 | 0.37 |
//! | ω_n 5, K_us 0.006, K_i 6 | 9 | 8 | 0.31 |
//! | τ 0.05 s | 9 | 3 | 0.52 |
//! | K_i 6 | 9 | 4 | 0.54 |
//! | slip estimate on (`slip_filter_s` 0.03) | 4 | 2 | 0.91 |
//! | ω_n scheduled 3 → 6 rad/s between 4 and 9 m/s | 10 | 6 | 0.31 |
//! | ω_n scheduled 3 → 5 rad/s between 4 and 9 m/s | 10 | 5 | 0.36 |
//!
//! The cross-track split and the integral are what cut rmse_p from the KFC's 0.62 m to 0.39 m
//! (on IMS at 8 m/s: 0.59 → 0.19 m); stiffer cross-track gains lower ε further but spin the car in
//! Silverstone's slow bends, so the defaults favour completing the lap. The lateral-velocity
//! estimate halves the error on the IMS oval but amplifies the position noise in tight bends;
//! it stays off. Scheduling `ω_n` with speed (stiff on the fast tracks, soft in slow bends)
//! trades one completed cell for three more under 0.8 m; it is available
//! (`omega_n_high_radps`) and off by default. What it does not reach: the car at 10-12 m/s on IMS runs at 80-90 % of the tyre
//! limit, and neither this controller nor the NMPC completes IMS at V_max 12.

// Trig without std; when std is linked (tests), its inherent f64 methods shadow the trait.
#[allow(unused_imports)]
use num_traits::Float;

use kfc_bicycle::{Input, Params, Reference, State, model};

use crate::controller::{check_inputs, check_reference, step_dt};
use crate::{Command, Controller, DriveMode, Output, SettingsError, Status, StepError, flatness};

/// Tuning of [`PathKfc`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct PathSettings {
    /// `ω_n`: cross-track bandwidth at low speed, rad/s (default 3.0).
    pub omega_n_radps: f64,
    /// Cross-track bandwidth at and above `schedule_high_mps`, rad/s (default 3.0: no schedule).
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
    /// `τ`: delay compensated by prediction, s (default 0.02: one 100 Hz period plus the lag of
    /// the car's steering loop; 0 disables).
    pub delay_s: f64,
    /// `K_us`: understeer gradient, rad per m/s² (default 0.0028, the F1tenth car of the
    /// f1tenth_gym: `(m / l)(lr / C_αf − lf / C_αr)` with its cornering stiffnesses).
    pub understeer_radpmps2: f64,
    /// Limit on the rate of change of `V̇` (jerk), m/s³ (default 50).
    pub jerk_max_mps3: f64,
    /// The speed command stays within this of the measured speed, m/s (default 1.5).
    pub speed_window_mps: f64,
    /// `V_T`: below this speed, `V_T` replaces `V` in the inverse of `A`, m/s (default 0.5).
    pub v_threshold_mps: f64,
    /// Nominal control period, s (default 0.01).
    pub dt_s: f64,
    /// Time constant of the lateral-velocity estimate from successive positions, s (default 0:
    /// off, the velocity is `V (cos θ, sin θ)` as in the KFC). When on, the body-frame lateral
    /// velocity of the rear axle (its slip, which the kinematic model says is 0) is estimated by
    /// a first-order filter of the position differences and added to the measured velocity.
    pub slip_filter_s: f64,
}

impl Default for PathSettings {
    fn default() -> Self {
        Self {
            omega_n_radps: 3.0,
            omega_n_high_radps: 3.0,
            schedule_low_mps: 3.0,
            schedule_high_mps: 8.0,
            k_i: 2.0,
            integral_max_mps2: 3.0,
            omega_s_radps: 1.0,
            delay_s: 0.02,
            understeer_radpmps2: 0.0028,
            jerk_max_mps3: 50.0,
            speed_window_mps: 1.5,
            v_threshold_mps: 0.5,
            dt_s: 0.01,
            slip_filter_s: 0.0,
        }
    }
}

impl PathSettings {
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
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(SettingsError::Negative(name));
            }
        }
        Ok(())
    }
}

/// The path-frame flatness controller (`kfc-path`); see the module doc for the law.
///
/// # Allocation
/// None.
#[derive(Clone, Debug)]
pub struct PathKfc {
    params: Params,
    settings: PathSettings,
    v_cmd_mps: f64,
    v_dot_mps2: f64,
    steer_rad: f64,
    integral_m_s: f64,
    last_t_s: Option<f64>,
    /// Last measured position, for the lateral-velocity estimate.
    last_p: Option<[f64; 2]>,
    /// Filtered body-frame lateral velocity, m/s.
    v_lat_mps: f64,
}

impl PathKfc {
    /// A controller for vehicle `params` with tuning `settings`.
    ///
    /// # Errors
    /// [`SettingsError`] naming the bad field of either.
    pub fn new(params: Params, settings: PathSettings) -> Result<Self, SettingsError> {
        params.validate()?;
        settings.validate()?;
        Ok(Self {
            params,
            settings,
            v_cmd_mps: 0.0,
            v_dot_mps2: 0.0,
            steer_rad: 0.0,
            integral_m_s: 0.0,
            last_t_s: None,
            last_p: None,
            v_lat_mps: 0.0,
        })
    }

    /// The tuning in use.
    pub fn settings(&self) -> &PathSettings {
        &self.settings
    }

    /// Retune live; rejected (and nothing changed) when invalid.
    ///
    /// # Errors
    /// [`SettingsError`] naming the bad field.
    pub fn set_settings(&mut self, settings: PathSettings) -> Result<(), SettingsError> {
        settings.validate()?;
        self.settings = settings;
        Ok(())
    }

    /// The state `delay_s` ahead under the last command (kinematic bicycle, RK4 in ≤ 10 ms steps).
    fn predict(&self, state: &State) -> State {
        let tau = self.settings.delay_s;
        if tau <= 0.0 || self.last_t_s.is_none() {
            return *state;
        }
        let steps = (tau / 0.01).ceil().clamp(1.0, 20.0);
        let h = tau / steps;
        let u = Input { a_mps2: self.v_dot_mps2, delta_rad: self.steer_rad };
        let mut x = *state;
        for _ in 0..steps as usize {
            x = model::rk4_step(&self.params, &x, &u, h);
        }
        x
    }
}

impl Controller for PathKfc {
    fn name(&self) -> &'static str {
        "kfc-path"
    }

    fn reset(&mut self, t_s: f64, state: &State) {
        self.v_cmd_mps = if state.v_mps.is_finite() { state.v_mps } else { 0.0 };
        self.v_dot_mps2 = 0.0;
        self.steer_rad = 0.0;
        self.integral_m_s = 0.0;
        self.last_t_s = if t_s.is_finite() { Some(t_s) } else { None };
        self.last_p = None;
        self.v_lat_mps = 0.0;
    }

    fn step(&mut self, t_s: f64, state: &State, reference: &mut dyn Reference) -> Result<Output, StepError> {
        check_inputs(t_s, state)?;
        let k = self.settings;
        let p = self.params;
        let dt = step_dt(self.last_t_s, t_s, k.dt_s);
        if k.slip_filter_s > 0.0 {
            if let Some([px, py]) = self.last_p {
                let (s0, c0) = state.theta_rad.sin_cos();
                let raw = (-(state.x_m - px) * s0 + (state.y_m - py) * c0) / dt;
                let alpha = dt / (k.slip_filter_s + dt);
                // A slip beyond half the speed is a spin or a glitch, not something to feed back.
                let bound = 0.5 * state.v_mps.abs();
                self.v_lat_mps = (self.v_lat_mps + alpha * (raw - self.v_lat_mps)).clamp(-bound, bound);
            }
            self.last_p = Some([state.x_m, state.y_m]);
        }
        let x = self.predict(state);
        let r = reference.sample(t_s + k.delay_s);
        check_reference(&r)?;

        // Reference frame: unit tangent T (the reference's direction of motion) and normal N.
        let vr = r.speed_mps();
        let (tx, ty) = if vr > 1e-6 { (r.vx_mps / vr, r.vy_mps / vr) } else { (x.theta_rad.cos(), x.theta_rad.sin()) };
        let (nx, ny) = (-ty, tx);
        let (sin, cos) = x.theta_rad.sin_cos();
        let (dx, dy) = (r.x_m - x.x_m, r.y_m - x.y_m);
        let vl = self.v_lat_mps;
        let (dvx, dvy) = (r.vx_mps - (x.v_mps * cos - vl * sin), r.vy_mps - (x.v_mps * sin + vl * cos));
        let (e_s, e_n) = (dx * tx + dy * ty, dx * nx + dy * ny);
        let (de_s, de_n) = (dvx * tx + dvy * ty, dvx * nx + dvy * ny);

        // Bounded integral of the cross-track error (anti-windup by clamping the integral state).
        if k.k_i > 0.0 {
            let bound = k.integral_max_mps2 / k.k_i;
            self.integral_m_s = (self.integral_m_s + e_n * dt).clamp(-bound, bound);
        }
        let span = (k.schedule_high_mps - k.schedule_low_mps).max(1e-6);
        let w = ((vr - k.schedule_low_mps) / span).clamp(0.0, 1.0);
        let (wn, ws) = (k.omega_n_radps + w * (k.omega_n_high_radps - k.omega_n_radps), k.omega_s_radps);
        let u_s = (r.ax_mps2 * tx + r.ay_mps2 * ty) + 2.0 * ws * de_s + ws * ws * e_s;
        let u_n = (r.ax_mps2 * nx + r.ay_mps2 * ny) + 2.0 * wn * de_n + wn * wn * e_n + k.k_i * self.integral_m_s;
        let (u1, u2) = (u_s * tx + u_n * nx, u_s * ty + u_n * ny);

        let threshold_active = x.v_mps < k.v_threshold_mps;
        let v = x.v_mps.max(k.v_threshold_mps);
        let l = p.wheelbase_m();
        let (v_dot_raw, delta_kin) = flatness::inverse(u1, u2, x.theta_rad, v, l);
        let delta_raw = delta_kin + k.understeer_radpmps2 * v * v * delta_kin.tan() / l;

        // Rate limits, then the actuator limits.
        let jerk = k.jerk_max_mps3 * dt;
        let v_dot_limited = v_dot_raw.clamp(self.v_dot_mps2 - jerk, self.v_dot_mps2 + jerk);
        let v_dot = v_dot_limited.clamp(-p.accel_max_mps2, p.accel_max_mps2);
        let v_prev = if self.last_t_s.is_some() { self.v_cmd_mps } else { state.v_mps };
        let v_int = (v_prev + v_dot * dt).clamp(state.v_mps - k.speed_window_mps, state.v_mps + k.speed_window_mps);
        let speed = v_int.clamp(p.speed_min_mps, p.speed_max_mps);
        let rate = p.steer_rate_max_rad_step(dt);
        let steer_limited = delta_raw.clamp(self.steer_rad - rate, self.steer_rad + rate);
        let steer = steer_limited.clamp(-p.steer_max_rad, p.steer_max_rad);

        let command = Command { speed_mps: speed, steer_rad: steer, accel_mps2: v_dot, mode: DriveMode::Drive };
        if !command.is_finite() {
            return Err(StepError::NonFiniteState);
        }
        self.v_cmd_mps = speed;
        self.v_dot_mps2 = v_dot;
        self.steer_rad = steer;
        self.last_t_s = Some(t_s);
        Ok(Output {
            command,
            status: Status {
                speed_saturated: v_dot != v_dot_raw || speed != v_prev + v_dot * dt,
                steer_saturated: steer != delta_raw,
                threshold_active,
                ..Status::default()
            },
        })
    }
}
