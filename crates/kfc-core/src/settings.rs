//! Tuning of the KFC.

use crate::SettingsError;

/// Gains and thresholds of the Kinematic Flat Controller (SPEC section 4).
///
/// The error dynamics in flat space are `ë + K1 ė + K2 e = 0` along x and `ë + K3 ė + K4 e = 0`
/// along y. The defaults, `K1 = K3 = 4` 1/s and `K2 = K4 = 4` 1/s², make both critically damped
/// (`K1 = 2 ω`, `K2 = ω²`) with `ω = 2` rad/s: a 1 m error halves in about 0.8 s.
///
/// They were chosen once for all tracks by sweeping `ω` with `ζ = 1` over the paper's grid on the
/// dynamic plant (`scripts/kfc-gain-sweep`: 41 cells, 1 run each). Cells completed without being
/// stopped, re-measured after issue 12: ω = 1: 26, 1.5: 29, **2: 30**, 3: 28, 4: 26; mean rmse_p
/// 0.78, 0.65, **0.59**, 0.50, 0.43 m (the stiffer gains track tighter where they do not lose the
/// car: most laps completed decides). Higher `ω` tracks the kinematic plant and the gentle
/// IMS oval tighter, but with the car's delay and tyre slip it overreacts and spins in the tight
/// bends of Monza, Silverstone and Oschersleben; lower `ω` lets the car drift wide (the steady
/// understeer offset is `Δa / ω²`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct Settings {
    /// `K1`: velocity gain along x, 1/s (default 4).
    pub k1: f64,
    /// `K2`: position gain along x, 1/s² (default 4).
    pub k2: f64,
    /// `K3`: velocity gain along y, 1/s (default 4).
    pub k3: f64,
    /// `K4`: position gain along y, 1/s² (default 4).
    pub k4: f64,
    /// `V_T`: below this speed, `V_T` replaces `V` in the inverse of `A`, m/s (default 0.5).
    pub v_threshold_mps: f64,
    /// Nominal control period, used for the first step and when the clock does not advance, s
    /// (default 0.01).
    pub dt_s: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Self { k1: 4.0, k2: 4.0, k3: 4.0, k4: 4.0, v_threshold_mps: 0.5, dt_s: 0.01 }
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
