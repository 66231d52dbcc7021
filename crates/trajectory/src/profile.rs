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
//! **Friction ellipse.** A car that brakes while it turns shares the tyres' grip between the two:
//! with [`FeasibleSettings::friction_ellipse`] (the default) the tangential acceleration on the
//! segment after waypoint `i` (forward pass) or before it (backward pass) is held to
//! `a_max · sqrt(1 − (u_i / ū_i)⁴)`, the ellipse of the g-g diagram with axes `a_max` and the
//! lateral acceleration `ū_i² |κ_i|` of the curvature bound (`u_i² |κ| / (ū_i² |κ|)` is the
//! fraction of the lateral grip in use). Without it, the law brakes at `a_max` into bends it
//! takes at the lateral limit: more than the tyres have together. Measured on the dynamic plant
//! (`kfc grid --paper --tables I --runs 5 --controllers nmpc`): the NMPC completed 8 of the 12
//! cells of Table I without the ellipse (it spun in Silverstone's slow bends and on IMS at 12
//! m/s), 12 of 12 with it. Each pass only lowers speeds, and where a pass lowers the speed at a
//! waypoint the segment after it brakes, so the constraints of the forward pass still hold after
//! the backward one.
//!
//! **Full lock.** A bend tighter than the car's full-lock curvature
//! [`FeasibleSettings::kappa_max_radpm`] cannot be driven at any speed: its bound is `u_min` (and
//! the waypoint is listed in [`Profile::floored_waypoints`]), whatever the curvature limit says.
//!
//! **Infeasible** (constant speed): `u_i = V` everywhere, `a_i = 0`.
//!
//! **From samples** ([`Profile::from_times`], [`Profile::from_speeds_along`]): the times (or the
//! speeds) of given samples at the waypoints; between two waypoints the arc length is the cubic
//! Hermite polynomial in time `σ(τ)` with `σ(0) = 0`, `σ(Δt_i) = D_i` and the waypoint speeds as
//! end slopes, which is the constant-acceleration law above when `Δt_i = 2 D_i / (u_i + u_{i+1})`.
//! From times, the waypoint speeds are the weighted harmonic means of the two neighbouring mean
//! speeds `D / Δt` (the monotone PCHIP slopes of Fritsch and Butland), so the arc length never
//! runs backwards and the reference passes every sample at its time.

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
    /// Full-lock curvature `tan(δ_max) / L` of the car, rad/m (default 1.348, the f1tenth_gym
    /// car: `tan 0.4189 / 0.3302`; infinity turns the bound off). Bends tighter than this get
    /// `u_min`.
    pub kappa_max_radpm: f64,
    /// Share the grip between braking and turning (default true; see the module doc).
    pub friction_ellipse: bool,
}

/// The constant tangential acceleration `a_i = (u_{i+1}² − u_i²) / (2 D_i)` between waypoint
/// speeds `u` over segments of length `d` (module doc).
fn constant_accels(d: &[f64], u: &[f64]) -> Vec<f64> {
    (0..d.len()).map(|i| (u[i + 1] * u[i + 1] - u[i] * u[i]) / (2.0 * d[i])).collect()
}

/// Speeds a reference may have, `(lowest, highest)`, m/s: a lap slower than 1 cm/s takes days
/// to simulate, and no F1tenth-scale car reaches 100 m/s (the f1tenth_gym car tops out at
/// 20 m/s; the F1tenth race lines stay below 10 m/s). It bounds the constant speed, `V_max`, a
/// race line's `vx_mps` and the race line's speeds times `speed_scale`.
pub const SPEED_RANGE_MPS: (f64, f64) = (0.01, 100.0);
const SPEED_RANGE: &str = "0.01 to 100 m/s (slower laps take days to simulate; no F1tenth car reaches 100 m/s)";

/// `value` within `[lo, hi]`, or [`TrajectoryError::OutOfRange`] naming `field` and `range`.
pub(crate) fn check_range(
    field: &'static str,
    value: f64,
    (lo, hi): (f64, f64),
    range: &'static str,
) -> Result<(), TrajectoryError> {
    if (lo..=hi).contains(&value) { Ok(()) } else { Err(TrajectoryError::OutOfRange { field, value, range }) }
}

impl Default for FeasibleSettings {
    fn default() -> Self {
        let p = kfc_bicycle::Params::default();
        Self {
            v_max_mps: 8.0,
            a_max_mps2: 2.0,
            u_min_mps: 0.5,
            kappa_max_radpm: p.full_lock_curvature_radpm(),
            friction_ellipse: true,
        }
    }
}

impl FeasibleSettings {
    /// Check every setting: V_max 0.01 to 100 m/s, a_max 1e-3 to 100 m/s², u_min finite, >= 0 and
    /// at most V_max, κ_max > 0.
    ///
    /// # Errors
    /// A [`TrajectoryError`] naming the setting.
    pub fn validate(&self) -> Result<(), TrajectoryError> {
        if !(self.v_max_mps.is_finite() && self.v_max_mps > 0.0) {
            return Err(TrajectoryError::NotPositive("v_max_mps"));
        }
        if !(self.a_max_mps2.is_finite() && self.a_max_mps2 > 0.0) {
            return Err(TrajectoryError::NotPositive("a_max_mps2"));
        }
        if !(self.u_min_mps.is_finite() && self.u_min_mps >= 0.0) {
            return Err(TrajectoryError::MinimumSpeed);
        }
        if self.kappa_max_radpm.is_nan() || self.kappa_max_radpm <= 0.0 {
            return Err(TrajectoryError::NotPositive("kappa_max_radpm"));
        }
        check_range("v_max_mps", self.v_max_mps, SPEED_RANGE_MPS, SPEED_RANGE)?;
        check_range("a_max_mps2", self.a_max_mps2, (1e-3, 100.0), "1e-3 to 100 m/s² (10 g)")?;
        if self.u_min_mps > self.v_max_mps {
            return Err(TrajectoryError::OutOfRange {
                field: "u_min_mps",
                value: self.u_min_mps,
                range: "at most v_max_mps (the lowest speed cannot be above the top speed)",
            });
        }
        Ok(())
    }
}

/// The time law of one lap: the speed at each waypoint and the acceleration between them.
#[derive(Clone, Debug)]
pub struct Profile {
    /// Speed at waypoints `0..=n` (the last repeats the first), m/s.
    pub(crate) u: Vec<f64>,
    /// Tangential acceleration at the start of each segment, m/s².
    pub(crate) a: Vec<f64>,
    /// Rate of change of the tangential acceleration on each segment (0 for the planned laws),
    /// m/s³.
    pub(crate) jerk: Vec<f64>,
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
        check_range("speed_mps", speed_mps, SPEED_RANGE_MPS, SPEED_RANGE)?;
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
        settings.validate()?;
        let n = d.len();
        let seg_kappa: Vec<f64> = (0..n).map(|i| path.segment_max_abs_curvature_radpm(i)).collect();
        let mut bound = Vec::with_capacity(n);
        // Speed² of the lateral limit at each waypoint: the friction ellipse's lateral axis.
        let mut lateral_bound = Vec::with_capacity(n);
        let mut floored = Vec::new();
        for i in 0..n {
            let kappa = seg_kappa[i].max(seg_kappa[(i + n - 1) % n]);
            let lim = limit.u_max(kappa);
            lateral_bound.push(if settings.friction_ellipse && lim.is_finite() { lim * lim } else { f64::INFINITY });
            if lim.is_nan() || lim < 0.0 {
                return Err(TrajectoryError::BadLimit { waypoint: i, limit_mps: lim });
            }
            let mut b = lim.min(settings.v_max_mps);
            if kappa > settings.kappa_max_radpm || b < settings.u_min_mps {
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
        // Twice the tangential acceleration left at waypoint i with speed² w (the friction ellipse).
        let accel = |i: usize, w: f64| {
            let r = w / lateral_bound[i];
            two_a * (1.0 - r * r).max(0.0).sqrt()
        };
        let start = (0..n).fold(0, |best, i| if bound[i] < bound[best] { i } else { best });
        for k in 0..n {
            let i = (start + k) % n;
            let j = (i + 1) % n;
            w[j] = w[j].min(w[i] + accel(i, w[i]) * d[i]);
        }
        for k in 0..n {
            let j = (start + n - k) % n;
            let i = (j + n - 1) % n;
            w[i] = w[i].min(w[j] + accel(j, w[j]) * d[i]);
        }
        let mut u: Vec<f64> = w.iter().map(|w| w.sqrt()).collect();
        u.push(u[0]);
        let a = constant_accels(&d, &u);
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
        Self { u, a, jerk: vec![0.0; n], t, d, bound, floored: Vec::new() }
    }

    /// The law of given speeds at the waypoints (`n + 1` values over segments of length `d`; for
    /// a closed lap the last repeats the first): constant tangential acceleration between them,
    /// so the time is `t = ∫ ds / v` (a race line's `vx_mps` profile).
    ///
    /// # Errors
    /// [`TrajectoryError::BadSamples`] when the lengths differ or a speed is not finite and > 0.
    pub fn from_speeds_along(d: Vec<f64>, u: Vec<f64>) -> Result<Self, TrajectoryError> {
        let n = d.len();
        if u.len() != n + 1 {
            return Err(TrajectoryError::BadSamples(format!("{} speeds for {} segments (need {})", u.len(), n, n + 1)));
        }
        if let Some(i) = u.iter().position(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(TrajectoryError::BadSamples(format!("speed {} at sample {} is not finite and > 0", u[i], i)));
        }
        let a = constant_accels(&d, &u);
        Ok(Self::from_speeds(d, u, a))
    }

    /// The law that passes waypoint `i` at time `t[i]` (`n + 1` increasing times over segments of
    /// length `d`, starting at 0), arc length cubic in time between them (see the module doc).
    /// `closed`: the waypoint speeds wrap around the lap (the speed at the end is the speed at the
    /// start); otherwise the end speeds are those of the first and last segment.
    ///
    /// # Errors
    /// [`TrajectoryError::BadSamples`] when the lengths differ or the times do not increase.
    pub fn from_times(d: Vec<f64>, t: Vec<f64>, closed: bool) -> Result<Self, TrajectoryError> {
        let n = d.len();
        if t.len() != n + 1 || n == 0 {
            return Err(TrajectoryError::BadSamples(format!("{} times for {} segments (need {})", t.len(), n, n + 1)));
        }
        let dt: Vec<f64> = (0..n).map(|i| t[i + 1] - t[i]).collect();
        if let Some(i) = (0..n).find(|&i| !(dt[i].is_finite() && dt[i] > 0.0 && d[i] > 0.0)) {
            return Err(TrajectoryError::BadSamples(format!("time does not increase from sample {} to {}", i, i + 1)));
        }
        let mean: Vec<f64> = (0..n).map(|i| d[i] / dt[i]).collect();
        // Fritsch-Butland: weighted harmonic mean of the neighbouring mean speeds.
        let pchip = |prev: usize, next: usize| {
            let (h0, h1) = (dt[prev], dt[next]);
            let (w0, w1) = (2.0 * h1 + h0, h1 + 2.0 * h0);
            (w0 + w1) / (w0 / mean[prev] + w1 / mean[next])
        };
        let mut u: Vec<f64> = (0..=n)
            .map(|i| match i {
                0 if closed => pchip(n - 1, 0),
                0 => mean[0],
                i if i == n => mean[n - 1],
                i => pchip(i - 1, i),
            })
            .collect();
        if closed {
            u[n] = u[0];
        }
        let (mut a, mut jerk) = (Vec::with_capacity(n), Vec::with_capacity(n));
        for i in 0..n {
            // σ(τ) = u_i τ + a τ² / 2 + j τ³ / 6 with σ(Δt) = D and σ̇(Δt) = u_{i+1}.
            let (h, m) = (dt[i], mean[i]);
            a.push(2.0 * (3.0 * m - 2.0 * u[i] - u[i + 1]) / h);
            jerk.push(6.0 * (u[i] + u[i + 1] - 2.0 * m) / (h * h));
        }
        let bound = u[..n].to_vec();
        Ok(Self { u, a, jerk, t, d, bound, floored: Vec::new() })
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

    /// Waypoints held to `u_min`: bends tighter than full lock, or where the curvature limit was
    /// below `u_min`; empty for a fully feasible profile.
    pub fn floored_waypoints(&self) -> &[usize] {
        &self.floored
    }

    /// Tangential acceleration at the start of each segment (constant over the segment for the
    /// planned laws), m/s².
    pub fn accels_mps2(&self) -> &[f64] {
        &self.a
    }

    /// Rate of change of the tangential acceleration on each segment, m/s³ (0 for the planned
    /// laws; the laws from sampled times are cubic in time).
    pub fn jerks_mps3(&self) -> &[f64] {
        &self.jerk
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
