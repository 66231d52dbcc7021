//! Curvature speed limits `u_max(κ)` for the feasible time law (SPEC section 3).

use kfc_bicycle::GRAVITY_MPS2;

use crate::TrajectoryError;

/// The car's maximum speed at path curvature `κ`.
///
/// Implementations must be even in `κ` and non-increasing in `|κ|` (a tighter turn never allows
/// more speed); the feasible time law relies on it to bound the speed between waypoints.
pub trait CurvatureSpeedLimit {
    /// Maximum speed at curvature `kappa_radpm`, m/s (may be `f64::INFINITY`).
    fn u_max(&self, kappa_radpm: f64) -> f64;

    /// What this limit is, for the record of the reference planned with it (shown by its
    /// `Display`, its dict and the run records). Limits defined elsewhere are `Custom`.
    fn describe(&self) -> LimitInfo {
        LimitInfo::Custom { factor: 1.0 }
    }
}

/// The curvature speed limit a feasible reference was planned with: its kind and parameters and
/// the speed factor applied to it (`u_max = factor · limit(κ)`, so at most `factor²` of the
/// limit's lateral acceleration).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(tag = "limit", rename_all = "snake_case"))]
#[non_exhaustive]
pub enum LimitInfo {
    /// No curvature limit.
    None,
    /// Lateral acceleration at most `a_lat_mps2` (μ g for a friction limit of μ).
    Lateral {
        /// The lateral acceleration limit, m/s².
        a_lat_mps2: f64,
        /// Its friction coefficient `a_lat / g`.
        mu: f64,
        /// Speed factor.
        factor: f64,
    },
    /// A fitted hyperbola (`HyperbolaLimit`).
    Hyperbola {
        /// `u0`, m/s.
        u0_mps: f64,
        /// `κ0`, rad/m.
        kappa0_radpm: f64,
        /// `c`, (m/s)(rad/m).
        c: f64,
        /// Speed factor.
        factor: f64,
    },
    /// A limit defined outside this crate.
    Custom {
        /// Speed factor.
        factor: f64,
    },
}

impl LimitInfo {
    /// The same limit with its speed factor multiplied by `f`.
    fn scaled(self, f: f64) -> Self {
        match self {
            Self::None => Self::None,
            Self::Lateral { a_lat_mps2, mu, factor } => Self::Lateral { a_lat_mps2, mu, factor: factor * f },
            Self::Hyperbola { u0_mps, kappa0_radpm, c, factor } => {
                Self::Hyperbola { u0_mps, kappa0_radpm, c, factor: factor * f }
            }
            Self::Custom { factor } => Self::Custom { factor: factor * f },
        }
    }
}

impl core::fmt::Display for LimitInfo {
    /// `lateral 10.29 m/s² (mu 1.0489) x0.9`, `hyperbola u0 1.20 m/s kappa0 0.10 1/m c 2.00 x0.9`.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            Self::None => write!(f, "no curvature limit"),
            Self::Lateral { a_lat_mps2, mu, factor } => {
                write!(f, "lateral {a_lat_mps2:.2} m/s² (mu {mu:.4}) x{factor}")
            }
            Self::Hyperbola { u0_mps, kappa0_radpm, c, factor } => {
                write!(f, "calibrated hyperbola u0 {u0_mps:.3} m/s kappa0 {kappa0_radpm:.3} 1/m c {c:.3} x{factor}")
            }
            Self::Custom { factor } => write!(f, "custom x{factor}"),
        }
    }
}

/// No curvature limit: only `V_max` applies.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoLimit;

impl CurvatureSpeedLimit for NoLimit {
    fn u_max(&self, _kappa_radpm: f64) -> f64 {
        f64::INFINITY
    }
    fn describe(&self) -> LimitInfo {
        LimitInfo::None
    }
}

/// Lateral-acceleration bound `u_max(κ) = sqrt(a_lat / |κ|)`: the friction bound given as an
/// acceleration (`0.8 μ g` is `a_lat_mps2 = 0.8 * 9.81 * μ`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct LateralLimit {
    /// Largest lateral acceleration, m/s².
    pub a_lat_mps2: f64,
}

impl LateralLimit {
    /// Check the limit: `a_lat_mps2` finite and > 0.
    ///
    /// # Errors
    /// [`TrajectoryError::NotPositive`] naming `a_lat_mps2`.
    pub fn validate(&self) -> Result<(), TrajectoryError> {
        if self.a_lat_mps2.is_finite() && self.a_lat_mps2 > 0.0 {
            Ok(())
        } else {
            Err(TrajectoryError::NotPositive("a_lat_mps2"))
        }
    }
}

impl CurvatureSpeedLimit for LateralLimit {
    fn u_max(&self, kappa_radpm: f64) -> f64 {
        (self.a_lat_mps2 / kappa_radpm.abs()).sqrt()
    }
    fn describe(&self) -> LimitInfo {
        LimitInfo::Lateral { a_lat_mps2: self.a_lat_mps2, mu: self.a_lat_mps2 / GRAVITY_MPS2, factor: 1.0 }
    }
}

/// Friction-circle bound `u_max(κ) = sqrt(μ g / |κ|)`: lateral acceleration at most `μ g`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FrictionLimit {
    /// Friction coefficient μ (dimensionless).
    pub mu: f64,
}

impl Default for FrictionLimit {
    /// μ of the default vehicle (`kfc_bicycle::Params`), 1.0489: the f1tenth_gym car.
    fn default() -> Self {
        Self { mu: kfc_bicycle::Params::default().mu }
    }
}

impl FrictionLimit {
    /// Check the limit: `mu` finite and > 0 (μ = 0 allows no speed in any bend, so every bend
    /// would silently fall to `u_min`).
    ///
    /// # Errors
    /// [`TrajectoryError::NotPositive`] naming `mu`.
    pub fn validate(&self) -> Result<(), TrajectoryError> {
        if self.mu.is_finite() && self.mu > 0.0 { Ok(()) } else { Err(TrajectoryError::NotPositive("mu")) }
    }
}

impl CurvatureSpeedLimit for FrictionLimit {
    fn u_max(&self, kappa_radpm: f64) -> f64 {
        (self.mu * GRAVITY_MPS2 / kappa_radpm.abs()).sqrt()
    }
    fn describe(&self) -> LimitInfo {
        LimitInfo::Lateral { a_lat_mps2: self.mu * GRAVITY_MPS2, mu: self.mu, factor: 1.0 }
    }
}

/// A hyperbola fitted to measured (speed, curvature) pairs of full-lock turns:
/// `(|κ| − κ0)(u − u0) = c`, i.e. `u_max(κ) = u0 + c / (|κ| − κ0)` for `|κ| > κ0` and unbounded
/// below `κ0`.
///
/// `κ0` is the curvature the car can hold at any speed, `u0` the asymptotic speed at the tightest
/// turns, `c > 0` the trade-off. The calibration experiment of `kfc-sim` fits these parameters;
/// the paper fitted the same kind of curve to its real car.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct HyperbolaLimit {
    /// Asymptotic speed `u0`, m/s.
    pub u0_mps: f64,
    /// Asymptotic curvature `κ0`, rad/m.
    pub kappa0_radpm: f64,
    /// Trade-off constant `c`, (m/s)(rad/m).
    pub c: f64,
}

impl HyperbolaLimit {
    /// Check the limit: every parameter finite, `c` > 0 (the hyperbola's branch; `c <= 0` is a
    /// limit that rises with the curvature).
    ///
    /// # Errors
    /// [`TrajectoryError::NotFinite`] naming `u0_mps` or `kappa0_radpm`, or
    /// [`TrajectoryError::NotPositive`] naming `c`.
    pub fn validate(&self) -> Result<(), TrajectoryError> {
        for (field, value) in [("u0_mps", self.u0_mps), ("kappa0_radpm", self.kappa0_radpm)] {
            if !value.is_finite() {
                return Err(TrajectoryError::NotFinite { field, value });
            }
        }
        if self.c.is_finite() && self.c > 0.0 { Ok(()) } else { Err(TrajectoryError::NotPositive("c")) }
    }
}

impl CurvatureSpeedLimit for HyperbolaLimit {
    fn u_max(&self, kappa_radpm: f64) -> f64 {
        let k = kappa_radpm.abs() - self.kappa0_radpm;
        if k <= 0.0 { f64::INFINITY } else { (self.u0_mps + self.c / k).max(0.0) }
    }
    fn describe(&self) -> LimitInfo {
        LimitInfo::Hyperbola { u0_mps: self.u0_mps, kappa0_radpm: self.kappa0_radpm, c: self.c, factor: 1.0 }
    }
}

/// Another limit scaled by a factor: `u_max(κ) = factor · inner.u_max(κ)`, a safety margin
/// (a factor `f` keeps the lateral acceleration at `f²` of what the inner limit allows).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scaled<L> {
    /// The limit being scaled.
    pub inner: L,
    /// The factor, dimensionless (a margin when below 1).
    pub factor: f64,
}

impl<L: CurvatureSpeedLimit> CurvatureSpeedLimit for Scaled<L> {
    fn u_max(&self, kappa_radpm: f64) -> f64 {
        self.factor * self.inner.u_max(kappa_radpm)
    }
    fn describe(&self) -> LimitInfo {
        self.inner.describe().scaled(self.factor)
    }
}

impl<T: CurvatureSpeedLimit + ?Sized> CurvatureSpeedLimit for &T {
    fn u_max(&self, kappa_radpm: f64) -> f64 {
        (**self).u_max(kappa_radpm)
    }
    fn describe(&self) -> LimitInfo {
        (**self).describe()
    }
}

impl<T: CurvatureSpeedLimit + ?Sized> CurvatureSpeedLimit for Box<T> {
    fn u_max(&self, kappa_radpm: f64) -> f64 {
        (**self).u_max(kappa_radpm)
    }
    fn describe(&self) -> LimitInfo {
        (**self).describe()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn friction_limit_gives_mu_g_lateral_acceleration() {
        let l = FrictionLimit { mu: 1.0 };
        let u = l.u_max(0.5);
        assert!((u * u * 0.5 - GRAVITY_MPS2).abs() < 1e-9);
        assert_eq!(l.u_max(0.5), l.u_max(-0.5));
        assert!(l.u_max(0.0).is_infinite());
    }

    #[test]
    fn a_lateral_limit_of_mu_g_is_the_friction_limit_and_describes_itself() {
        let f = FrictionLimit { mu: 0.8 };
        let l = LateralLimit { a_lat_mps2: 0.8 * GRAVITY_MPS2 };
        for k in [0.01, 0.3, -1.2] {
            assert!((f.u_max(k) - l.u_max(k)).abs() < 1e-12);
        }
        assert_eq!(f.describe(), l.describe());
        let s = Scaled { inner: l, factor: 0.9 };
        assert_eq!(s.describe(), LimitInfo::Lateral { a_lat_mps2: 0.8 * GRAVITY_MPS2, mu: 0.8, factor: 0.9 });
        assert_eq!(LateralLimit { a_lat_mps2: 0.0 }.validate(), Err(TrajectoryError::NotPositive("a_lat_mps2")));
        assert_eq!(NoLimit.describe(), LimitInfo::None);
    }

    #[test]
    fn limits_that_allow_no_speed_are_rejected() {
        assert_eq!(FrictionLimit::default().validate(), Ok(()));
        for mu in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert_eq!(FrictionLimit { mu }.validate(), Err(TrajectoryError::NotPositive("mu")), "{mu}");
        }
        let h = HyperbolaLimit { u0_mps: 1.0, kappa0_radpm: -0.1, c: 1.8 };
        assert_eq!(h.validate(), Ok(()));
        assert_eq!(HyperbolaLimit { c: 0.0, ..h }.validate(), Err(TrajectoryError::NotPositive("c")));
        assert!(matches!(HyperbolaLimit { u0_mps: f64::NAN, ..h }.validate(), Err(TrajectoryError::NotFinite { .. })));
    }

    #[test]
    fn hyperbola_is_non_increasing_in_curvature() {
        let h = HyperbolaLimit { u0_mps: 1.0, kappa0_radpm: 0.05, c: 2.0 };
        assert!(h.u_max(0.01).is_infinite());
        let mut last = f64::INFINITY;
        for k in 1..100 {
            let u = h.u_max(0.06 + k as f64 * 0.02);
            assert!(u <= last);
            last = u;
        }
    }
}
