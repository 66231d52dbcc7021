//! Time laws: the speed at each waypoint and constant tangential acceleration between them.
//!
//! Between waypoints `i` and `i+1` (arc length `D_i`) the reference moves with constant
//! tangential acceleration, so
//!
//! ```text
//! a_i = (u_{i+1}² − u_i²) / (2 D_i),    Δt_i = 2 D_i / (u_i + u_{i+1})
//! ```
//!
//! which is the exact kinematics of SPEC section 3's `u_{i+1} = u_i + a_i Δt_i` (SPEC writes the
//! first-order `Δt_i ≈ D_i / u_i`; the exact form keeps `|a| ≤ a_max` true at every instant, not
//! only at the waypoints).
//!
//! **Feasible** (near time-optimal): maximize every `u_i` subject to
//! `u_min ≤ u_i ≤ ū_i = min(V_max, u_max(κ))` and `|u_{i+1}² − u_i²| ≤ 2 a_max D_i`. In `w = u²`
//! the constraints are a lattice, so a greatest solution exists; it minimizes the lap time
//! `Σ Δt_i`, and the forward-backward pass computes it exactly: start at the waypoint with the
//! lowest bound (no constraint can lower it), sweep one lap forward applying
//! `w_{i+1} ← min(w_{i+1}, w_i + 2 a_max D_i)`, then one lap backward applying
//! `w_i ← min(w_i, w_{i+1} + 2 a_max D_i)`.
//!
//! Where `u_max(κ)` falls below `u_min` (a bend tighter than the car can take at any speed), the
//! bound is `u_min` and the waypoint is listed in [`Profile::floored_waypoints`].
//!
//! The bound `ū_i` uses the largest `|κ|` over the two segments next to waypoint `i` (sampled at
//! 9 points each), so that the speed, which varies monotonically between waypoints, stays below
//! `u_max(κ)` along the whole segment and not only at the waypoints.
//!
//! **Infeasible** (constant speed): `u_i = V` everywhere, `a_i = 0`.

use crate::{CurvatureSpeedLimit, PeriodicSpline, TrajectoryError};

/// Settings of the feasible time law.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct FeasibleSettings {
    /// Top speed `V_max`, m/s (default 8).
    pub v_max_mps: f64,
    /// Tangential acceleration limit `a_max`, both ways, m/s² (default 2).
    pub a_max_mps2: f64,
    /// Lowest speed `u_min`, m/s (default 0.5). Must be > 0 unless every limit is above 0.
    pub u_min_mps: f64,
}

impl Default for FeasibleSettings {
    fn default() -> Self {
        Self { v_max_mps: 8.0, a_max_mps2: 2.0, u_min_mps: 0.5 }
    }
}

/// The time law of one lap: the speed at each waypoint and the acceleration between them.
#[derive(Clone, Debug)]
pub struct Profile {
    /// Speed at waypoints `0..=n` (the last repeats the first), m/s.
    pub(crate) u: Vec<f64>,
    /// Constant tangential acceleration on each segment, m/s².
    pub(crate) a: Vec<f64>,
    /// Time at waypoints `0..=n`, s; `t[n]` is the lap time.
    pub(crate) t: Vec<f64>,
    /// Arc length of each segment, m.
    pub(crate) d: Vec<f64>,
    /// Speed bound `ū_i` at each waypoint, m/s (`V` for the constant-speed law).
    pub(crate) bound: Vec<f64>,
    /// Waypoints where `u_max(κ)` was below `u_min` and `u_min` was used instead.
    pub(crate) floored: Vec<usize>,
}

impl Profile {
    /// The constant-speed ("infeasible") law at `speed_mps` over segments of length `d`.
    ///
    /// # Errors
    /// [`TrajectoryError::NotPositive`] when the speed is not finite and positive.
    pub fn uniform(d: Vec<f64>, speed_mps: f64) -> Result<Self, TrajectoryError> {
        if !(speed_mps.is_finite() && speed_mps > 0.0) {
            return Err(TrajectoryError::NotPositive("speed_mps"));
        }
        let n = d.len();
        Ok(Self::from_speeds(d, vec![speed_mps; n + 1], vec![0.0; n]))
    }

    /// The feasible, time-optimal law (see the module doc).
    ///
    /// # Errors
    /// A [`TrajectoryError`] naming the bad setting, or the waypoint where `u_max(κ) < u_min`.
    pub fn feasible(
        path: &PeriodicSpline,
        d: Vec<f64>,
        settings: &FeasibleSettings,
        limit: &dyn CurvatureSpeedLimit,
    ) -> Result<Self, TrajectoryError> {
        if !(settings.v_max_mps.is_finite() && settings.v_max_mps > 0.0) {
            return Err(TrajectoryError::NotPositive("v_max_mps"));
        }
        if !(settings.a_max_mps2.is_finite() && settings.a_max_mps2 > 0.0) {
            return Err(TrajectoryError::NotPositive("a_max_mps2"));
        }
        if !(settings.u_min_mps.is_finite() && settings.u_min_mps >= 0.0) {
            return Err(TrajectoryError::MinimumSpeed);
        }
        let n = d.len();
        // Largest |κ| on each segment, from 9 samples including both ends.
        let seg_kappa: Vec<f64> = (0..n)
            .map(|i| {
                let h = path.knots()[i + 1] - path.knots()[i];
                (0..=8).map(|k| path.eval_local(i, h * k as f64 / 8.0).curvature_radpm().abs()).fold(0.0, f64::max)
            })
            .collect();
        let mut bound = Vec::with_capacity(n);
        let mut floored = Vec::new();
        for i in 0..n {
            let kappa = seg_kappa[i].max(seg_kappa[(i + n - 1) % n]);
            let lim = limit.u_max(kappa);
            if lim.is_nan() || lim < 0.0 {
                return Err(TrajectoryError::BadLimit { waypoint: i, limit_mps: lim });
            }
            let mut b = lim.min(settings.v_max_mps);
            if b < settings.u_min_mps {
                // A bend the car cannot take at u_min (tighter than full lock, say): u_min wins,
                // so the lap can still be driven, and the waypoint is reported.
                b = settings.u_min_mps;
                floored.push(i);
            }
            if b <= 0.0 {
                return Err(TrajectoryError::LimitBelowMinimum {
                    waypoint: i,
                    limit_mps: b,
                    kappa_radpm: kappa,
                    u_min_mps: settings.u_min_mps,
                });
            }
            bound.push(b);
        }
        let two_a = 2.0 * settings.a_max_mps2;
        let mut w: Vec<f64> = bound.iter().map(|b| b * b).collect();
        let start = (0..n).fold(0, |best, i| if bound[i] < bound[best] { i } else { best });
        for k in 0..n {
            let i = (start + k) % n;
            let j = (i + 1) % n;
            w[j] = w[j].min(w[i] + two_a * d[i]);
        }
        for k in 0..n {
            let j = (start + n - k) % n;
            let i = (j + n - 1) % n;
            w[i] = w[i].min(w[j] + two_a * d[i]);
        }
        let mut u: Vec<f64> = w.iter().map(|w| w.sqrt()).collect();
        u.push(u[0]);
        let a = (0..n).map(|i| (u[i + 1] * u[i + 1] - u[i] * u[i]) / (2.0 * d[i])).collect();
        let mut p = Self::from_speeds(d, u, a);
        p.bound = bound;
        p.floored = floored;
        Ok(p)
    }

    fn from_speeds(d: Vec<f64>, u: Vec<f64>, a: Vec<f64>) -> Self {
        let n = d.len();
        let mut t = Vec::with_capacity(n + 1);
        t.push(0.0);
        for i in 0..n {
            t.push(t[i] + 2.0 * d[i] / (u[i] + u[i + 1]));
        }
        let bound = u[..n].to_vec();
        Self { u, a, t, d, bound, floored: Vec::new() }
    }

    /// Lap time, s.
    #[inline]
    pub fn lap_time_s(&self) -> f64 {
        self.t[self.d.len()]
    }

    /// Speed at each waypoint (`n + 1` values, the last repeats the first), m/s.
    pub fn speeds_mps(&self) -> &[f64] {
        &self.u
    }

    /// The speed bound `ū_i = min(V_max, u_max(κ))` each waypoint was held to, m/s.
    pub fn bounds_mps(&self) -> &[f64] {
        &self.bound
    }

    /// Waypoints where the curvature limit was below `u_min` and the bound was raised to `u_min`
    /// (bends tighter than the car can take at `u_min`); empty for a fully feasible profile.
    pub fn floored_waypoints(&self) -> &[usize] {
        &self.floored
    }

    /// Tangential acceleration on each segment, m/s².
    pub fn accels_mps2(&self) -> &[f64] {
        &self.a
    }

    /// Arc length of each segment, m.
    pub fn segment_lengths_m(&self) -> &[f64] {
        &self.d
    }

    /// Time at each waypoint (`n + 1` values; the last is the lap time), s.
    pub fn times_s(&self) -> &[f64] {
        &self.t
    }
}
