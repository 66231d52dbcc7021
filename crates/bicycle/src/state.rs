//! State and input of the 4-state kinematic bicycle.

use nalgebra::{SVector, Vector2, Vector4};

/// State `X = [x, y, θ, v]` of the kinematic bicycle, at the centre of the rear axle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct State {
    /// Position x, m.
    pub x_m: f64,
    /// Position y, m.
    pub y_m: f64,
    /// Heading θ, rad.
    pub theta_rad: f64,
    /// Forward speed v, m/s.
    pub v_mps: f64,
}

/// Input `u = [a, δ]`: longitudinal acceleration and steering angle.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Input {
    /// Longitudinal acceleration a, m/s².
    pub a_mps2: f64,
    /// Steering angle δ, rad (positive turns left).
    pub delta_rad: f64,
}

impl State {
    /// As the column vector `[x, y, θ, v]`.
    #[inline]
    pub fn to_vector(&self) -> Vector4<f64> {
        Vector4::new(self.x_m, self.y_m, self.theta_rad, self.v_mps)
    }

    /// From the column vector `[x, y, θ, v]`.
    #[inline]
    pub fn from_vector(v: &SVector<f64, 4>) -> Self {
        Self { x_m: v[0], y_m: v[1], theta_rad: v[2], v_mps: v[3] }
    }

    /// True when every component is finite.
    #[inline]
    pub fn is_finite(&self) -> bool {
        self.x_m.is_finite() && self.y_m.is_finite() && self.theta_rad.is_finite() && self.v_mps.is_finite()
    }
}

impl Input {
    /// As the column vector `[a, δ]`.
    #[inline]
    pub fn to_vector(&self) -> Vector2<f64> {
        Vector2::new(self.a_mps2, self.delta_rad)
    }

    /// From the column vector `[a, δ]`.
    #[inline]
    pub fn from_vector(v: &SVector<f64, 2>) -> Self {
        Self { a_mps2: v[0], delta_rad: v[1] }
    }
}
