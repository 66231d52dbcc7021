//! A reference trajectory: a closed path with a time law, sampled in flat space at any time.

use core::fmt;
use core::str::FromStr;

use kfc_bicycle::{FlatSample, Reference};

use crate::{
    CurvatureSpeedLimit, FeasibleSettings, LimitInfo, PeriodicSpline, Profile, Samples, Track, TrajectoryError,
};

/// Which time law a trajectory follows (SPEC section 3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum Kind {
    /// Near time-optimal within `V_max`, `a_max`, `u_min` and `u_max(κ)`.
    Feasible,
    /// Constant speed along the path, whatever the curvature.
    Infeasible,
    /// A track's race line with its own speed profile (`vx_mps`, times `t = ∫ ds / v`).
    Raceline,
    /// Timed samples from outside: the path through the points, the time law from their times.
    Samples,
}

impl Kind {
    /// Lower-case name, as on the command line and in JSON.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Feasible => "feasible",
            Self::Infeasible => "infeasible",
            Self::Raceline => "raceline",
            Self::Samples => "samples",
        }
    }
}

impl fmt::Display for Kind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for Kind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "feasible" => Ok(Self::Feasible),
            "infeasible" => Ok(Self::Infeasible),
            "raceline" => Ok(Self::Raceline),
            "samples" => Ok(Self::Samples),
            other => Err(format!("unknown trajectory kind `{other}` (feasible, infeasible, raceline or samples)")),
        }
    }
}

/// A [`Reference`] over a trajectory: the trajectory with its own cursor.
#[derive(Clone, Copy, Debug)]
pub struct Sampler<'a> {
    traj: &'a Trajectory,
    cursor: Cursor,
}

impl Reference for Sampler<'_> {
    #[inline]
    fn sample(&mut self, t_s: f64) -> FlatSample {
        self.traj.sample_with(&mut self.cursor, t_s)
    }
}

/// A cursor into a trajectory for sampling at increasing times in O(1) amortized.
#[derive(Clone, Copy, Debug, Default)]
pub struct Cursor {
    segment: usize,
}

/// A reference trajectory over a closed track: the spline path plus a time law. Sampling wraps
/// laps (`t` beyond the lap time continues on the next lap) and never allocates.
///
/// The flat sample at time `t` on segment `i` (local time `τ = t − t_i`) is built from the path
/// geometry and the time law: arc length `σ = u_i τ + a_i τ² / 2` into the segment, speed
/// `σ̇ = u_i + a_i τ`, spline parameter `q = q_i + σ h_i / D_i`, unit tangent `T`, normal `N` and
/// curvature `κ` of the spline at `q`; then
///
/// ```text
/// ḟ = σ̇ T,    f̈ = a_i T + κ σ̇² N
/// ```
///
/// so speed, tangential acceleration and curvature of a sample are exactly those of the time law
/// and the path (the linear map from arc length to spline parameter shifts the position along the
/// path by a relative error of the order of the chord-to-arc difference, about 1e-5 here).
#[derive(Clone, Debug)]
pub struct Trajectory {
    name: String,
    kind: Kind,
    path: PeriodicSpline,
    profile: Profile,
    /// The curvature speed limit a feasible reference was planned with (`None` otherwise).
    limit: Option<LimitInfo>,
}

impl Trajectory {
    /// The constant-speed ("infeasible") trajectory along `track` at `speed_mps`.
    ///
    /// # Errors
    /// [`TrajectoryError::NotPositive`] for a speed that is not finite and positive.
    pub fn infeasible(track: &Track, speed_mps: f64) -> Result<Self, TrajectoryError> {
        let path = track.spline();
        let d = segment_lengths(&path);
        let profile = Profile::uniform(d, speed_mps)?;
        Ok(Self { name: track.name.clone(), kind: Kind::Infeasible, path, profile, limit: None })
    }

    /// The constant-speed trajectory that laps `track` in `lap_time_s`.
    ///
    /// # Errors
    /// [`TrajectoryError::NotPositive`] for a lap time that is not finite and positive.
    pub fn infeasible_lap_time(track: &Track, lap_time_s: f64) -> Result<Self, TrajectoryError> {
        if !(lap_time_s.is_finite() && lap_time_s > 0.0) {
            return Err(TrajectoryError::NotPositive("lap_time_s"));
        }
        let path = track.spline();
        let d = segment_lengths(&path);
        let total: f64 = d.iter().sum();
        let profile = Profile::uniform(d, total / lap_time_s)?;
        Ok(Self { name: track.name.clone(), kind: Kind::Infeasible, path, profile, limit: None })
    }

    /// The feasible, time-optimal trajectory along `track`.
    ///
    /// # Errors
    /// A [`TrajectoryError`] for bad settings or a speed limit below `u_min`.
    pub fn feasible(
        track: &Track,
        settings: &FeasibleSettings,
        limit: &dyn CurvatureSpeedLimit,
    ) -> Result<Self, TrajectoryError> {
        let path = track.spline();
        let d = segment_lengths(&path);
        let profile = Profile::feasible(&path, d, settings, limit)?;
        Ok(Self { name: track.name.clone(), kind: Kind::Feasible, path, profile, limit: Some(limit.describe()) })
    }

    /// The trajectory through timed samples (see [`Samples`]): the periodic spline through the
    /// points, passing sample `i` at time `t_i − t_0` ([`Profile::from_times`]), or at the given
    /// speeds when the samples carry them ([`Profile::from_speeds_along`], times `∫ ds / v`).
    /// Samples that do not return to their first point make an open reference
    /// ([`PeriodicSpline::open_through`]): it ends at its last sample, where it stands still
    /// from then on, and [`Trajectory::is_closed`] is false.
    ///
    /// The samples are checked first ([`Samples::validate`], errors naming `name` as the
    /// file): the loaders have checked theirs, but the fields of [`Samples`] are public.
    ///
    /// # Errors
    /// [`TrajectoryError::InvalidSamples`] for samples that break an invariant of [`Samples`]
    /// (a count, a non-finite or out-of-range value, a time that does not increase, a polygon
    /// that is no track); [`TrajectoryError::BadSamples`] for samples whose times and speeds
    /// make no time law.
    pub fn from_samples(name: &str, samples: &Samples) -> Result<Self, TrajectoryError> {
        samples.validate(name).map_err(TrajectoryError::InvalidSamples)?;
        let path = if samples.closed {
            PeriodicSpline::through(&samples.points)
        } else {
            PeriodicSpline::open_through(&samples.points)
        };
        let d = segment_lengths(&path);
        let profile = match &samples.speeds_mps {
            Some(u) => Profile::from_speeds_along(d, u.clone())?,
            None => {
                let t0 = samples.t_s[0];
                Profile::from_times(d, samples.t_s.iter().map(|t| t - t0).collect(), samples.closed)?
            }
        };
        let kind = if samples.speeds_mps.is_some() { Kind::Raceline } else { Kind::Samples };
        Ok(Self { name: name.to_string(), kind, path, profile, limit: None })
    }

    /// The race line `line` driven at its own speed profile times `speed_scale`.
    ///
    /// `speed_scale` is a factor from 1e-3 to 10, and the scaled speeds must stay within
    /// [`SPEED_RANGE_MPS`](crate::SPEED_RANGE_MPS), 0.01 to 100 m/s, as every reference speed
    /// (the F1tenth race lines, at most 8 m/s, allow any factor up to 10).
    ///
    /// # Errors
    /// [`TrajectoryError::NotPositive`] for a scale that is not finite and > 0;
    /// [`TrajectoryError::OutOfRange`] (field `speed_scale`) for a scale outside 1e-3 to 10 or
    /// one that takes a speed of the line outside 0.01 to 100 m/s;
    /// [`TrajectoryError::BadSamples`] for a line without speeds; the errors of
    /// [`Trajectory::from_samples`].
    pub fn raceline(line: &Samples, name: &str, speed_scale: f64) -> Result<Self, TrajectoryError> {
        if !(speed_scale.is_finite() && speed_scale > 0.0) {
            return Err(TrajectoryError::NotPositive("speed_scale"));
        }
        crate::profile::check_range(
            "speed_scale",
            speed_scale,
            (1e-3, 10.0),
            "1e-3 to 10 (a factor on the race line's speeds)",
        )?;
        let Some(speeds) = &line.speeds_mps else {
            return Err(TrajectoryError::BadSamples("a race line needs its speeds (`vx_mps`)".into()));
        };
        let scaled: Vec<f64> = speeds.iter().map(|v| v * speed_scale).collect();
        let (lo, hi) = crate::SPEED_RANGE_MPS;
        let in_range = |v: &f64| (lo..=hi).contains(v);
        // A line within the range that the factor takes out of it (a line out of range by
        // itself is refused by `from_samples`, naming its sample).
        if speeds.iter().all(in_range) && !scaled.iter().all(in_range) {
            return Err(TrajectoryError::OutOfRange {
                field: "speed_scale",
                value: speed_scale,
                range: "a factor that keeps the race line's speeds within 0.01 to 100 m/s",
            });
        }
        let scaled = Samples { speeds_mps: Some(scaled), ..line.clone() };
        Self::from_samples(name, &scaled)
    }

    /// The reference time within the lap, `[0, lap)`, at which the trajectory passes path
    /// parameter `q` (wrapped by [`PeriodicSpline::wrap`]), s: the inverse of the time law.
    ///
    /// On segment `i` (the one [`PeriodicSpline::segment_of`] finds for `q`, knots `q_i`,
    /// `q_{i+1}`, `h_i = q_{i+1} − q_i`, arc length `D_i`) the trajectory passes
    /// `q = q_i + σ h_i / D_i` at time `t_i + τ`, with the arc length into the segment
    ///
    /// ```text
    /// σ(τ) = u_i τ + a_i τ² / 2 + j_i τ³ / 6,    0 ≤ τ ≤ t_{i+1} − t_i
    /// ```
    ///
    /// (`j_i = 0` for the planned laws). The speed is not negative, so σ does not decrease in τ,
    /// and 60 bisection steps on `[0, t_{i+1} − t_i]` find the `τ` with `σ(τ) = (q − q_i) D_i / h_i`
    /// (clamped to `[0, D_i]`) to the precision of `f64`; the time returned is the midpoint of
    /// the last bracket. A NaN `q` gives a time at the start of the lap; never panics. For
    /// `q` from the projection of a point ([`PeriodicSpline::project`]) this is the reference
    /// time of the path point nearest to it.
    pub fn time_at(&self, q: f64) -> f64 {
        let path = &self.path;
        let prof = &self.profile;
        let q = path.wrap(q);
        let i = path.segment_of(q);
        let knots = path.knots();
        let (t, d) = (prof.times_s(), prof.segment_lengths_m());
        let (u, a, j) = (prof.speeds_mps()[i], prof.accels_mps2()[i], prof.jerks_mps3()[i]);
        let h = knots[i + 1] - knots[i];
        let sigma = if h > 0.0 { ((q - knots[i]) * d[i] / h).clamp(0.0, d[i]) } else { 0.0 };
        let (mut lo, mut hi) = (0.0, t[i + 1] - t[i]);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if u * mid + 0.5 * a * mid * mid + j * mid * mid * mid / 6.0 < sigma {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        t[i] + 0.5 * (lo + hi)
    }

    /// A closed lap (`false`: an open reference from samples, which ends at its last sample).
    pub fn is_closed(&self) -> bool {
        self.path.is_closed()
    }

    /// Name of the track it runs on.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Which time law it follows.
    pub fn kind(&self) -> Kind {
        self.kind
    }

    /// The curvature speed limit a feasible reference was planned with, with its speed factor
    /// (`None` for the other kinds).
    pub fn limit(&self) -> Option<LimitInfo> {
        self.limit
    }

    /// The path.
    pub fn path(&self) -> &PeriodicSpline {
        &self.path
    }

    /// The time law.
    pub fn profile(&self) -> &Profile {
        &self.profile
    }

    /// Lap time, s.
    pub fn lap_time_s(&self) -> f64 {
        self.profile.lap_time_s()
    }

    /// Path length (arc length of the spline), m.
    pub fn length_m(&self) -> f64 {
        self.profile.d.iter().sum()
    }

    /// A [`Reference`] for the controllers: samples this trajectory with its own cursor.
    pub fn sampler(&self) -> Sampler<'_> {
        Sampler { traj: self, cursor: Cursor::default() }
    }

    /// A cursor at the start of the lap.
    pub fn cursor(&self) -> Cursor {
        Cursor::default()
    }

    /// [`Trajectory::sample`] of a finite time only: the entry point for callers outside the
    /// control path (a notebook asking for `sample(nan)` gets an error, not the lap start).
    ///
    /// # Errors
    /// [`TrajectoryError::NotFinite`] for a NaN or infinite time.
    pub fn sample_checked(&self, t_s: f64) -> Result<FlatSample, TrajectoryError> {
        if t_s.is_finite() {
            Ok(self.sample(t_s))
        } else {
            Err(TrajectoryError::NotFinite { field: "t_s", value: t_s })
        }
    }

    /// Flat sample at time `t_s` (wrapping laps), O(log n).
    ///
    /// # Allocation
    /// Never allocates.
    #[inline]
    pub fn sample(&self, t_s: f64) -> FlatSample {
        if let Some(end) = self.after_end(t_s) {
            return end;
        }
        let tau = self.wrap_time(t_s);
        let i = self.search(tau);
        self.sample_on(i, tau, t_s)
    }

    /// Flat sample at time `t_s`, starting the search at `cursor`: O(1) amortized when the
    /// times increase, O(log n) otherwise.
    ///
    /// # Allocation
    /// Never allocates.
    #[inline]
    pub fn sample_with(&self, cursor: &mut Cursor, t_s: f64) -> FlatSample {
        if let Some(end) = self.after_end(t_s) {
            return end;
        }
        let tau = self.wrap_time(t_s);
        let t = &self.profile.t;
        let n = self.profile.d.len();
        let mut i = cursor.segment.min(n - 1);
        if tau < t[i] {
            // Short backward jumps (a horizon sampled ahead, then the next tick) step back.
            let mut steps = 0;
            while tau < t[i] && i > 0 && steps <= 8 {
                i -= 1;
                steps += 1;
            }
            if tau < t[i] || tau >= t[i + 1] {
                i = self.search(tau);
            }
        } else {
            let mut steps = 0;
            while tau >= t[i + 1] && i + 1 < n {
                i += 1;
                steps += 1;
                if steps > 8 {
                    i = self.search(tau);
                    break;
                }
            }
        }
        cursor.segment = i;
        self.sample_on(i, tau, t_s)
    }

    /// Index of the path segment the reference is on at time `t_s`.
    pub fn segment_at(&self, t_s: f64) -> usize {
        self.search(self.wrap_time(t_s))
    }

    /// An open reference after its end (or before its start): standing still at that end.
    #[inline]
    fn after_end(&self, t_s: f64) -> Option<FlatSample> {
        if self.path.is_closed() {
            return None;
        }
        let lap = self.profile.lap_time_s();
        let q = if t_s >= lap {
            self.path.period()
        } else if t_s < 0.0 {
            0.0
        } else {
            return None;
        };
        let p = self.path.eval(q).p;
        Some(FlatSample { t_s, x_m: p[0], y_m: p[1], ..FlatSample::default() })
    }

    #[inline]
    fn wrap_time(&self, t_s: f64) -> f64 {
        let lap = self.profile.lap_time_s();
        if (0.0..lap).contains(&t_s) {
            return t_s;
        }
        // One lap after or before (the previews and windows that cross the lap's end or start):
        // exactly what `rem_euclid` gives (`t − lap` is exact there). Further laps (a car loop
        // that runs for minutes, whose time and projection grow lap after lap): the same to
        // rounding, without `rem_euclid`'s software `fmod`, which was 8 % of kfc-path's step.
        let w = if (lap..2.0 * lap).contains(&t_s) {
            t_s - lap
        } else if t_s > -lap && t_s < 0.0 {
            t_s + lap
        } else {
            let w = t_s - lap * (t_s / lap).floor();
            if w < 0.0 { w + lap } else { w }
        };
        if w >= lap { 0.0 } else { w }
    }

    #[inline]
    fn search(&self, tau: f64) -> usize {
        let n = self.profile.d.len();
        let i = self.profile.t[..n].partition_point(|&k| k <= tau);
        i.saturating_sub(1).min(n - 1)
    }

    #[inline]
    fn sample_on(&self, i: usize, tau_lap: f64, t_s: f64) -> FlatSample {
        let p = &self.profile;
        let tau = (tau_lap - p.t[i]).max(0.0);
        let (u0, a0, j) = (p.u[i], p.a[i], p.jerk[i]);
        let sigma = (u0 * tau + 0.5 * a0 * tau * tau + j * tau * tau * tau / 6.0).clamp(0.0, p.d[i]);
        let speed = (u0 + a0 * tau + 0.5 * j * tau * tau).max(0.0);
        let a = a0 + j * tau;
        let h = self.path.knots()[i + 1] - self.path.knots()[i];
        let e = self.path.eval_local(i, sigma * h / p.d[i]);
        let ([tx, ty], kappa) = e.tangent_and_curvature();
        let an = kappa * speed * speed;
        FlatSample {
            t_s,
            x_m: e.p[0],
            y_m: e.p[1],
            vx_mps: speed * tx,
            vy_mps: speed * ty,
            ax_mps2: a * tx - an * ty,
            ay_mps2: a * ty + an * tx,
        }
    }
}

fn segment_lengths(path: &PeriodicSpline) -> Vec<f64> {
    (0..path.segments()).map(|i| path.segment_length(i)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{FrictionLimit, Track};

    /// The spline parameter the reference is at at time `t` (within the lap), by the law of the
    /// [`Trajectory`] doc: `q = q_i + σ h_i / D_i`.
    fn param_at(traj: &Trajectory, t: f64) -> f64 {
        let p = traj.profile();
        let i = traj.segment_at(t);
        let tau = (t - p.t[i]).max(0.0);
        let sigma = (p.u[i] * tau + 0.5 * p.a[i] * tau * tau + p.jerk[i] * tau * tau * tau / 6.0).clamp(0.0, p.d[i]);
        let knots = traj.path().knots();
        knots[i] + sigma * (knots[i + 1] - knots[i]) / p.d[i]
    }

    #[test]
    fn lap_wrapping_is_exactly_rem_euclid() {
        let track = Track::resolve("loop", None).unwrap();
        let traj = Trajectory::infeasible(&track, 2.7).unwrap();
        let lap = traj.lap_time_s();
        let rem = |t: f64| {
            let w = t.rem_euclid(lap);
            if w >= lap { 0.0 } else { w }
        };
        let mut times =
            vec![0.0, -0.0, lap, -lap, 2.0 * lap, -2.0 * lap, 1e-300, -1e-300, 7.5 * lap, -3.3 * lap, 1e6 * lap];
        for k in -300..=300 {
            let t = lap * f64::from(k) / 100.0;
            times.extend([t, t.next_up(), t.next_down()]);
        }
        for t in times {
            let (w, exact) = (traj.wrap_time(t), rem(t));
            if t > -lap && t < 2.0 * lap {
                assert_eq!(w.to_bits(), exact.to_bits(), "t = {t:e}");
            } else {
                // Further laps: the same to rounding (either may also land on the other end).
                let d = (w - exact).abs();
                assert!((0.0..lap).contains(&w) && d.min(lap - d) <= 1e-12 * t.abs(), "t = {t:e}: {w} vs {exact}");
            }
        }
    }

    #[test]
    fn the_time_at_the_path_parameter_of_a_sample_is_its_time() {
        let track = Track::resolve("loop", None).unwrap();
        let feasible = Trajectory::feasible(&track, &FeasibleSettings::default(), &FrictionLimit::default()).unwrap();
        // Resampled: a cubic law in time (non-zero jerk).
        let n = 400;
        let times: Vec<f64> = (0..=n).map(|k| feasible.lap_time_s() * f64::from(k) / f64::from(n)).collect();
        let (x, y): (Vec<f64>, Vec<f64>) = times.iter().map(|&t| feasible.sample(t)).map(|s| (s.x_m, s.y_m)).unzip();
        let resampled =
            Trajectory::from_samples("loop", &Samples::from_arrays("loop", &times, &x, &y).unwrap()).unwrap();
        assert!(resampled.profile().jerks_mps3().iter().any(|&j| j != 0.0));
        assert!(feasible.profile().accels_mps2().iter().any(|&a| a != 0.0));
        for traj in [Trajectory::infeasible(&track, 2.0).unwrap(), feasible, resampled] {
            let lap = traj.lap_time_s();
            for k in 0..50 {
                let t = lap * (f64::from(k) + 0.3) / 50.0;
                let found = traj.time_at(param_at(&traj, t));
                assert!((found - t).abs() < 1e-9, "{}: t {t}: found {found}", traj.kind());
                // Through the projection of the sample's point, as the car finds itself.
                let s = traj.sample(t);
                let (q, dist) = traj.path().project([s.x_m, s.y_m], None, 0);
                assert!(dist < 1e-9);
                assert!((traj.time_at(q) - t).abs() < 1e-6, "{}: t {t}", traj.kind());
                // Any lap of the parameter: the time within the lap.
                assert!((traj.time_at(q + 3.0 * traj.path().period()) - traj.time_at(q)).abs() < 1e-9);
            }
            assert!(traj.time_at(0.0).abs() < 1e-12);
            assert!(traj.time_at(f64::NAN) < 1e-12);
        }
    }

    /// A race line around a circle of radius 5 at `speed_mps`.
    fn circle_line(speed_mps: f64) -> Samples {
        let n = 40;
        let points = (0..n)
            .map(|i| {
                let a = std::f64::consts::TAU * f64::from(i) / f64::from(n);
                [5.0 * a.cos(), 5.0 * a.sin()]
            })
            .collect();
        let t_s = (0..=n).map(f64::from).collect();
        Samples { t_s, points, speeds_mps: Some(vec![speed_mps; 41]), closed: true }
    }

    #[test]
    fn speed_scales_that_make_absurd_speeds_are_refused() {
        let line = circle_line(20.0);
        for scale in [f64::NAN, f64::INFINITY, 0.0, -1.0] {
            assert_eq!(
                Trajectory::raceline(&line, "c", scale).unwrap_err(),
                TrajectoryError::NotPositive("speed_scale")
            );
        }
        for scale in [1e-4, 10.5, 1e300] {
            let e = Trajectory::raceline(&line, "c", scale).unwrap_err();
            assert!(matches!(e, TrajectoryError::OutOfRange { field: "speed_scale", .. }), "{scale}: {e}");
        }
        // 20 m/s × 6 = 120 m/s and 1 m/s × 0.005 = 5 mm/s: factors within 1e-3 to 10, speeds not.
        for (line, scale) in [(circle_line(20.0), 6.0), (circle_line(1.0), 0.005)] {
            let e = Trajectory::raceline(&line, "c", scale).unwrap_err();
            assert_eq!(
                e.to_string(),
                format!(
                    "trajectory setting `speed_scale` = {scale:?} is out of range: a factor that keeps the race line's speeds within 0.01 to 100 m/s"
                )
            );
        }
        let full = Trajectory::raceline(&line, "c", 1.0).unwrap();
        let top = Trajectory::raceline(&line, "c", 5.0).unwrap();
        assert!((full.lap_time_s() - 10.0 * std::f64::consts::PI / 20.0).abs() < 0.01, "{}", full.lap_time_s());
        assert!((full.lap_time_s() / 5.0 - top.lap_time_s()).abs() < 1e-12);
        // A line out of range by itself is the line's fault, not the factor's.
        let e = Trajectory::raceline(&circle_line(1e300), "c", 1.0).unwrap_err();
        assert!(matches!(e, TrajectoryError::InvalidSamples(_)), "{e}");
    }
}
