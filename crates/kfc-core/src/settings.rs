//! Tuning of the KFC.

use crate::SettingsError;

/// Gains and thresholds of the Kinematic Flat Controller (SPEC section 4).
///
/// The error dynamics in flat space are `ë + K1 ė + K2 e = 0` along x and `ë + K3 ė + K4 e = 0`
/// along y. The defaults, `K1 = K3 = 3.0` 1/s and `K2 = K4 = 2.25` 1/s², make both critically
/// damped (`K1 = 2 ω`, `K2 = ω²`) with `ω = 1.5` rad/s: a 1 m error halves in about 1.1 s.
/// They were chosen once for all tracks by sweeping `ω` over 0.5-4 rad/s with `ζ = 1` on the
/// paper's grid (`kfc grid --paper`, dynamic plant): higher `ω` tracks the kinematic plant
/// tighter but excites slip and steering saturation on the dynamic plant at 8-12 m/s; lower `ω`
/// lets the car drift wide in the turns. See the crate README for the measurement.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct Settings {
    /// `K1`: velocity gain along x, 1/s (default 3.0).
    pub k1: f64,
    /// `K2`: position gain along x, 1/s² (default 2.25).
    pub k2: f64,
    /// `K3`: velocity gain along y, 1/s (default 3.0).
    pub k3: f64,
    /// `K4`: position gain along y, 1/s² (default 2.25).
    pub k4: f64,
    /// `V_T`: below this speed, `V_T` replaces `V` in the inverse of `A`, m/s (default 0.5).
    pub v_threshold_mps: f64,
    /// Nominal control period, used for the first step and when the clock does not advance, s
    /// (default 0.01).
    pub dt_s: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self { k1: 3.0, k2: 2.25, k3: 3.0, k4: 2.25, v_threshold_mps: 0.5, dt_s: 0.01 }
    }
}

impl Settings {
    /// Settings with critically damped error dynamics of natural frequency `omega_radps` on
    /// both axes: `K1 = K3 = 2 ω`, `K2 = K4 = ω²`.
    pub fn critically_damped(omega_radps: f64) -> Self {
        let w = omega_radps;
        Self { k1: 2.0 * w, k2: w * w, k3: 2.0 * w, k4: w * w, ..Self::default() }
    }

    /// Check every field; the error names the first bad one.
    ///
    /// # Errors
    /// [`SettingsError::NotPositive`] naming the field.
    pub fn validate(&self) -> Result<(), SettingsError> {
        for (name, v) in [
            ("k1", self.k1),
            ("k2", self.k2),
            ("k3", self.k3),
            ("k4", self.k4),
            ("v_threshold_mps", self.v_threshold_mps),
            ("dt_s", self.dt_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(SettingsError::NotPositive(name));
            }
        }
        Ok(())
    }
}
