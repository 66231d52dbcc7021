//! The Kinematic Flat Controller.

// Trig without std; when std is linked (tests), its inherent f64 methods shadow the trait.
#[allow(unused_imports)]
use num_traits::Float;

use kfc_bicycle::{FlatSample, Params, Reference, State};

use crate::{Command, Controller, DriveMode, Output, Settings, SettingsError, Status, StepError, flatness};

/// Longest time step the speed integrator accepts, s: after a stall the controller does not
/// integrate a huge speed jump.
const MAX_DT_S: f64 = 0.1;

/// Time since the last step, bounded by [`MAX_DT_S`]; `nominal_s` on the first step or when the
/// clock did not advance.
pub(crate) fn step_dt(last_t_s: Option<f64>, t_s: f64, nominal_s: f64) -> f64 {
    match last_t_s {
        Some(last) if t_s > last => (t_s - last).min(MAX_DT_S),
        _ => nominal_s,
    }
}

/// A finite time and state, or the error naming which is not.
pub(crate) fn check_inputs(t_s: f64, state: &State) -> Result<(), StepError> {
    if !t_s.is_finite() {
        return Err(StepError::NonFiniteTime);
    }
    if !state.is_finite() {
        return Err(StepError::NonFiniteState);
    }
    Ok(())
}

/// A finite reference sample, or [`StepError::NonFiniteReference`].
pub(crate) fn check_reference(r: &FlatSample) -> Result<(), StepError> {
    let finite = [r.t_s, r.x_m, r.y_m, r.vx_mps, r.vy_mps, r.ax_mps2, r.ay_mps2].iter().all(|v| v.is_finite());
    if finite { Ok(()) } else { Err(StepError::NonFiniteReference) }
}

/// The Kinematic Flat Controller (SPEC section 4).
///
/// Feed-forward plus PD in flat space,
///
/// ```text
/// U1 = f̈1ᵈ + K1 (ḟ1ᵈ − ḟ1) + K2 (f1ᵈ − f1),    U2 = f̈2ᵈ + K3 (ḟ2ᵈ − ḟ2) + K4 (f2ᵈ − f2)
/// ```
///
/// with the measured velocity `ḟ = (V cos θ, V sin θ)`, mapped back through `A⁻¹`
/// ([`flatness::inverse`]) with `max(V, V_T)` in place of `V`. The speed command integrates
/// `V̇` (`V ← V + V̇ dt`, started at the measured speed on [`Controller::reset`]). Outputs are
/// saturated to the vehicle limits: `|V̇| ≤ accel_max`, `V` in `[speed_min, speed_max]`,
/// `|δ| ≤ steer_max`; each clip is reported in the [`Status`].
///
/// # Allocation
/// None: the controller is a few `f64`s.
#[derive(Clone, Debug)]
pub struct Kfc {
    params: Params,
    settings: Settings,
    v_cmd_mps: f64,
    last_t_s: Option<f64>,
}

impl Kfc {
    /// A controller for the vehicle `params` with tuning `settings`.
    ///
    /// # Errors
    /// [`SettingsError`] naming the bad field of either.
    pub fn new(params: Params, settings: Settings) -> Result<Self, SettingsError> {
        params.validate()?;
        settings.validate()?;
        Ok(Self { params, settings, v_cmd_mps: 0.0, last_t_s: None })
    }

    /// The tuning in use.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The vehicle parameters in use.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Retune live; rejected (and nothing changed) when invalid.
    ///
    /// # Errors
    /// [`SettingsError`] naming the bad field.
    pub fn set_settings(&mut self, settings: Settings) -> Result<(), SettingsError> {
        settings.validate()?;
        self.settings = settings;
        Ok(())
    }

    /// The control law for one reference sample, without touching the integrator: returns the
    /// command (with the integrated speed `v_prev + V̇ dt`) and its status.
    fn law(&self, r: &FlatSample, x: &State, v_prev: f64, dt: f64) -> Output {
        let k = &self.settings;
        let p = &self.params;
        let (sin, cos) = x.theta_rad.sin_cos();
        let (f1d, f2d) = (x.v_mps * cos, x.v_mps * sin);
        let u1 = r.ax_mps2 + k.k1 * (r.vx_mps - f1d) + k.k2 * (r.x_m - x.x_m);
        let u2 = r.ay_mps2 + k.k3 * (r.vy_mps - f2d) + k.k4 * (r.y_m - x.y_m);
        let threshold_active = x.v_mps < k.v_threshold_mps;
        let v = x.v_mps.max(k.v_threshold_mps);
        let (v_dot_raw, delta_raw) = flatness::inverse(u1, u2, x.theta_rad, v, p.wheelbase_m());
        let v_dot = v_dot_raw.clamp(-p.accel_max_mps2, p.accel_max_mps2);
        let v_raw = v_prev + v_dot * dt;
        let speed = v_raw.clamp(p.speed_min_mps, p.speed_max_mps);
        let steer = delta_raw.clamp(-p.steer_max_rad, p.steer_max_rad);
        Output {
            command: Command { speed_mps: speed, steer_rad: steer, accel_mps2: v_dot, mode: DriveMode::Drive },
            status: Status {
                speed_saturated: v_dot != v_dot_raw || speed != v_raw,
                steer_saturated: steer != delta_raw,
                threshold_active,
                ..Status::default()
            },
        }
    }
}

impl Controller for Kfc {
    fn name(&self) -> &'static str {
        "kfc"
    }

    fn reset(&mut self, t_s: f64, state: &State) {
        self.v_cmd_mps = if state.v_mps.is_finite() { state.v_mps } else { 0.0 };
        self.last_t_s = if t_s.is_finite() { Some(t_s) } else { None };
    }

    fn step(&mut self, t_s: f64, state: &State, reference: &mut dyn Reference) -> Result<Output, StepError> {
        check_inputs(t_s, state)?;
        let r = reference.sample(t_s);
        check_reference(&r)?;
        let v_prev = if self.last_t_s.is_some() { self.v_cmd_mps } else { state.v_mps };
        let dt = step_dt(self.last_t_s, t_s, self.settings.dt_s);
        let out = self.law(&r, state, v_prev, dt);
        if !out.command.is_finite() {
            // Only reachable with extreme finite inputs (overflow); refuse rather than send it.
            return Err(StepError::NonFiniteState);
        }
        self.v_cmd_mps = out.command.speed_mps;
        self.last_t_s = Some(t_s);
        Ok(out)
    }
}
