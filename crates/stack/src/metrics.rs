//! The paper's metrics (SPEC section 6), ours beside them (the time error split along and
//! across the reference, the steering command's smoothness), and their statistics over runs.

mod steering;

use kfc_trajectory::{PeriodicSpline, Track};
use serde::Serialize;

pub use steering::{RATE_LIMIT_TOLERANCE, RateHistogram, STEER_MOVE_EPS_RAD, SteerLimit, SteerMeter, SteerStats};

/// A run along an open reference completes when the car is this close to its end, along the
/// path, m.
pub const OPEN_END_TOLERANCE_M: f64 = 0.05;

/// Metrics of one closed-loop run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RunMetrics {
    /// RMS over control steps of the distance from the car to where the reference is at the same
    /// time (trajectory tracking), m.
    pub rmse_t_m: f64,
    /// RMS over control steps of the time error's component along the reference's unit tangent
    /// at the reference point of the same time (positive: the car ahead), m.
    pub rmse_along_m: f64,
    /// RMS over control steps of the time error's component along the reference's normal (the
    /// tangent turned left) at the reference point of the same time, m; `rmse_along_m² +
    /// rmse_cross_m² = rmse_t_m²`.
    pub rmse_cross_m: f64,
    /// RMS over control steps of the perpendicular distance from the car to the reference path
    /// (exact to the spline), m.
    pub rmse_p_m: f64,
    /// ε: largest distance from the track's centre line over the run, m.
    pub eps_m: f64,
    /// Time to complete the lap(s), s; `None` when not completed.
    pub lap_time_s: Option<f64>,
    /// The car covered the whole lap(s) before the timeout without being aborted.
    pub completed: bool,
    /// ε exceeded the track's half width somewhere.
    pub left_track: bool,
    /// The run was stopped early: the car was further than the abort distance from the path.
    pub aborted: bool,
    /// Control steps evaluated.
    pub steps: usize,
    /// Median compute time of a control step (controller plus reference sampling), µs.
    pub step_us_median: f64,
    /// 99th percentile of the compute time per step, µs.
    pub step_us_p99: f64,
    /// Largest compute time per step, µs.
    pub step_us_max: f64,
    /// Steps whose steering command was saturated.
    pub steer_saturated_steps: usize,
    /// Median over the steps of the steering command's rate `|Δδ_cmd| / Δt`, rad/s
    /// ([`SteerMeter`]; NaN when the meter was given no [`SteerLimit`]).
    pub steer_rate_median_radps: f64,
    /// Share of the steps whose steering command moved at the actuator's rate limit, 0 to 1
    /// ([`SteerMeter`]; NaN without a [`SteerLimit`]).
    pub steer_rate_limited_share: f64,
    /// Share of the steps whose steering command reversed its direction, 0 to 1
    /// ([`SteerMeter`]; NaN without a [`SteerLimit`]).
    pub steer_reversal_share: f64,
    /// Steps whose speed command was saturated.
    pub speed_saturated_steps: usize,
    /// Steps where the solver failed and the previous plan was applied (NMPC).
    pub solver_failures: usize,
    /// Steps produced by a fallback controller (composite controllers).
    pub fallback_steps: usize,
    /// Ticks that commanded brake (controller error or stale state).
    pub brake_steps: usize,
}

/// Follows a car along a closed path by projection, counting the distance travelled along it
/// across laps (backwards counts negative).
#[derive(Clone, Debug)]
pub struct PathProgress<'a> {
    path: &'a PeriodicSpline,
    segment: usize,
    /// Path parameter of the last projection.
    pub q: f64,
    /// Distance travelled along the path since the start, m.
    pub travelled_m: f64,
}

impl<'a> PathProgress<'a> {
    /// Start at the projection of `p` (searching the whole path).
    pub fn new(path: &'a PeriodicSpline, p: [f64; 2]) -> Self {
        let (q, _) = path.project(p, None, 0);
        Self { path, segment: path.segment_of(q), q, travelled_m: 0.0 }
    }

    /// Project `p` near the last position (wider when far from the path); returns the distance
    /// from `p` to the path, m.
    pub fn update(&mut self, p: [f64; 2]) -> f64 {
        let (mut q, mut d) = self.path.project(p, Some(self.segment), 3);
        if d > 1.0 {
            (q, d) = self.path.project(p, Some(self.segment), 40);
        }
        let period = self.path.period();
        let mut dq = q - self.q;
        if self.path.is_closed() {
            if dq > 0.5 * period {
                dq -= period;
            } else if dq < -0.5 * period {
                dq += period;
            }
        }
        self.travelled_m += dq;
        self.q = q;
        self.segment = self.path.segment_of(q);
        d
    }

    /// The segment of the last projection.
    pub fn segment(&self) -> usize {
        self.segment
    }
}

/// The errors of one sample of a run (SPEC section 6).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SampleErrors {
    /// Distance from the car to where the reference is at the same time, m.
    pub e_t_m: f64,
    /// The time error `p − r` along the reference's unit tangent at `r` (positive: the car
    /// ahead of the reference), m.
    pub e_along_m: f64,
    /// The time error `p − r` along the reference's normal at `r`, the tangent turned left
    /// (positive: the car to the left of the reference), m.
    pub e_cross_m: f64,
    /// Distance from the car to the reference's path, m.
    pub e_p_m: f64,
    /// Distance from the car to the track's centre line, m.
    pub e_c_m: f64,
}

/// Judges a run as it goes, sample by sample: rmse_t (and its split along and across the
/// reference), rmse_p, ε, leaving the track, the step counters, the steering command's
/// smoothness ([`LapMeter::with_steering`]) and the finish (interpolated between samples). The
/// one implementation of the paper's metrics, used by the simulator's runner, `kfc-car` and the
/// log reader alike.
///
/// The reference's tangent at the reference point `r` of a sample is the tangent of its path at
/// the projection of `r` (on the path: the point itself), followed along the path as the car is,
/// so every caller, the log reader with only the points included, splits the error alike.
///
/// Memory is constant: the RMS values are running sums of squares, the steering rates a
/// histogram.
#[derive(Clone, Debug)]
pub struct LapMeter<'a> {
    track: &'a Track,
    on_path: PathProgress<'a>,
    /// The reference point's place on its path (set at the first sample).
    ref_on_path: Option<PathProgress<'a>>,
    path: &'a PeriodicSpline,
    /// `None`: the reference's path is the centre line itself, so ε is the path error.
    on_centre: Option<PathProgress<'a>>,
    goal_m: f64,
    /// Time and distance travelled of the previous sample.
    prev: (f64, f64),
    sum_sq_t: f64,
    sum_sq_p: f64,
    sum_sq_along: f64,
    sum_sq_cross: f64,
    steering: Option<SteerMeter>,
    metrics: RunMetrics,
}

impl<'a> LapMeter<'a> {
    /// A run of `laps` laps (0: open-ended) along the reference's `path` on `track`, whose centre
    /// line is `centre` (`track.spline()`), starting with the car at `start` at time `t0_s`.
    pub fn new(
        track: &'a Track,
        centre: &'a PeriodicSpline,
        path: &'a PeriodicSpline,
        laps: u32,
        start: [f64; 2],
        t0_s: f64,
    ) -> Self {
        let same = path.is_closed() == centre.is_closed() && path.waypoints() == centre.waypoints();
        Self {
            track,
            on_path: PathProgress::new(path, start),
            ref_on_path: None,
            path,
            on_centre: (!same).then(|| PathProgress::new(centre, start)),
            goal_m: goal_m(path, laps),
            prev: (t0_s, 0.0),
            sum_sq_t: 0.0,
            sum_sq_p: 0.0,
            sum_sq_along: 0.0,
            sum_sq_cross: 0.0,
            steering: None,
            metrics: RunMetrics::default(),
        }
    }

    /// This meter with the steering metrics of commands `limit.period_s` apart under the rate
    /// limit `limit.rate_max_radps` ([`LapMeter::steer_command`] counts them); without it they
    /// are NaN.
    #[must_use]
    pub fn with_steering(mut self, limit: SteerLimit) -> Self {
        self.steering = Some(SteerMeter::new(limit));
        self
    }

    /// Record the car at `p` at time `t_s`, with `r` where the reference is at that time: the
    /// sample's errors. When the car reaches the goal, the lap time is set (interpolated
    /// between this sample and the previous one) and [`LapMeter::finished`] turns true.
    pub fn record(&mut self, t_s: f64, p: [f64; 2], r: [f64; 2]) -> SampleErrors {
        let e_t_m = (r[0] - p[0]).hypot(r[1] - p[1]);
        let (e_along_m, e_cross_m) = self.split(p, r);
        let e_p_m = self.on_path.update(p);
        let (e_c_m, seg) = match self.on_centre.as_mut() {
            Some(c) => (c.update(p), c.segment()),
            None => (e_p_m, self.on_path.segment()),
        };
        let half_width = self.track.half_width_m(seg);
        let m = &mut self.metrics;
        self.sum_sq_t += e_t_m * e_t_m;
        self.sum_sq_p += e_p_m * e_p_m;
        self.sum_sq_along += e_along_m * e_along_m;
        self.sum_sq_cross += e_cross_m * e_cross_m;
        m.steps += 1;
        m.eps_m = m.eps_m.max(e_c_m);
        m.left_track |= e_c_m > half_width;
        let travelled = self.on_path.travelled_m;
        if !m.completed && travelled >= self.goal_m {
            let (prev_t, prev_s) = self.prev;
            let span = travelled - prev_s;
            let frac = if span > 0.0 { ((self.goal_m - prev_s) / span).clamp(0.0, 1.0) } else { 1.0 };
            m.lap_time_s = Some(prev_t + frac * (t_s - prev_t));
            m.completed = true;
        }
        self.prev = (t_s, travelled);
        SampleErrors { e_t_m, e_along_m, e_cross_m, e_p_m, e_c_m }
    }

    /// The time error `p − r` in the reference's frame at `r`: `(e · τ, e · n)` with `τ` the unit
    /// tangent of the reference's path at the projection of `r` and `n = (−τ_y, τ_x)`, m.
    fn split(&mut self, p: [f64; 2], r: [f64; 2]) -> (f64, f64) {
        let on_ref = self.ref_on_path.get_or_insert_with(|| PathProgress::new(self.path, r));
        on_ref.update(r);
        let (tau, _) = self.path.eval(on_ref.q).tangent_and_curvature();
        let e = [p[0] - r[0], p[1] - r[1]];
        (e[0] * tau[0] + e[1] * tau[1], -e[0] * tau[1] + e[1] * tau[0])
    }

    /// Count a control step's steering command, rad; returns its signed rate, rad/s (0 for the
    /// first, and without [`LapMeter::with_steering`]).
    pub fn steer_command(&mut self, steer_rad: f64) -> f64 {
        self.steering.as_mut().map_or(0.0, |s| s.command(steer_rad))
    }

    /// Count a control step's status (saturations, solver failures, fallbacks) and whether it
    /// braked.
    pub fn count(&mut self, status: &kfc_core::Status, braked: bool) {
        let m = &mut self.metrics;
        m.steer_saturated_steps += usize::from(status.steer_saturated);
        m.speed_saturated_steps += usize::from(status.speed_saturated);
        m.solver_failures += usize::from(status.solver_failed);
        m.fallback_steps += usize::from(status.fallback_active);
        m.brake_steps += usize::from(braked);
    }

    /// The car has covered the laps asked for.
    pub fn finished(&self) -> bool {
        self.metrics.completed
    }

    /// Distance travelled along the reference's path since the start, m.
    pub fn travelled_m(&self) -> f64 {
        self.on_path.travelled_m
    }

    /// Mark the run as aborted (the car was too far from the path, or its state broke).
    pub fn abort(&mut self) {
        self.metrics.aborted = true;
    }

    /// The metrics so far (the RMS values and the steering statistics included); step-time
    /// statistics are the caller's.
    pub fn metrics(&self) -> RunMetrics {
        let n = self.metrics.steps.max(1) as f64;
        let rms = |sum_sq: f64| if self.metrics.steps == 0 { 0.0 } else { (sum_sq / n).sqrt() };
        let steer = self.steering.as_ref().map_or(
            SteerStats { rate_median_radps: f64::NAN, rate_limited_share: f64::NAN, reversal_share: f64::NAN },
            SteerMeter::stats,
        );
        RunMetrics {
            rmse_t_m: rms(self.sum_sq_t),
            rmse_along_m: rms(self.sum_sq_along),
            rmse_cross_m: rms(self.sum_sq_cross),
            rmse_p_m: rms(self.sum_sq_p),
            steer_rate_median_radps: steer.rate_median_radps,
            steer_rate_limited_share: steer.rate_limited_share,
            steer_reversal_share: steer.reversal_share,
            ..self.metrics.clone()
        }
    }
}

/// Distance along `path` at which a run of `laps` laps is done, m: `laps` times the loop's length
/// (infinite for `laps` 0, an open-ended run), or, on an open path, its length less
/// [`OPEN_END_TOLERANCE_M`] (an open path is driven once).
pub fn goal_m(path: &PeriodicSpline, laps: u32) -> f64 {
    match (laps, path.is_closed()) {
        (_, false) => path.period() - OPEN_END_TOLERANCE_M,
        (0, true) => f64::INFINITY,
        (laps, true) => f64::from(laps) * path.period(),
    }
}

/// Mean and sample standard deviation (0 for fewer than two values); `(NaN, NaN)` when empty.
pub fn mean_std(values: &[f64]) -> (f64, f64) {
    let n = values.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mean = values.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return (mean, 0.0);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    (mean, var.sqrt())
}

/// The `p`-quantile (0..=1) by nearest rank of an already sorted slice; 0 when empty.
pub fn quantile_sorted(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let rank = ((p * sorted.len() as f64).ceil() as usize).clamp(1, sorted.len());
    sorted[rank - 1]
}

/// Median, 99th percentile and maximum of step times given in ns, reported in µs.
pub fn step_stats_us(step_ns: &[u64]) -> (f64, f64, f64) {
    let mut us: Vec<f64> = step_ns.iter().map(|&ns| ns as f64 / 1000.0).collect();
    us.sort_by(f64::total_cmp);
    (quantile_sorted(&us, 0.5), quantile_sorted(&us, 0.99), us.last().copied().unwrap_or(0.0))
}

/// Sub-buckets per power of two in a [`LatencyHistogram`] (bucket width 1/16 of its lower
/// bound: a reported quantile is within 3.2 % of the true value).
const SUB_BUCKETS: usize = 16;
/// Powers of two a [`LatencyHistogram`] covers above its exact range: up to 2^40 ns (18 min).
const OCTAVES: usize = 37;
const BUCKETS: usize = SUB_BUCKETS + OCTAVES * SUB_BUCKETS;

/// Durations in ns counted in log-spaced buckets, in constant memory (4.9 KiB, no heap): exact
/// below 16 ns, then 16 buckets per power of two up to 2^40 ns (about 18 minutes), so 1 µs to
/// 1 s and beyond at 6.25 % bucket width; the maximum is kept exactly. For a loop that runs
/// for a day, where a `Vec` of every step time would grow without bound.
///
/// # Allocation
/// Never allocates; [`LatencyHistogram::record`] is a few integer operations.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LatencyHistogram {
    counts: [u64; BUCKETS],
    count: u64,
    max_ns: u64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl LatencyHistogram {
    /// An empty histogram.
    pub const fn new() -> Self {
        Self { counts: [0; BUCKETS], count: 0, max_ns: 0 }
    }

    fn bucket(ns: u64) -> usize {
        if ns < SUB_BUCKETS as u64 {
            return ns as usize;
        }
        let octave = 63 - ns.leading_zeros() as usize; // >= 4
        let sub = ((ns >> (octave - 4)) as usize) & (SUB_BUCKETS - 1);
        (SUB_BUCKETS + (octave - 4) * SUB_BUCKETS + sub).min(BUCKETS - 1)
    }

    /// Lower bound and width of bucket `i`, ns.
    fn bounds(i: usize) -> (u64, u64) {
        if i < SUB_BUCKETS {
            return (i as u64, 1);
        }
        let shift = (i - SUB_BUCKETS) / SUB_BUCKETS;
        let sub = ((i - SUB_BUCKETS) % SUB_BUCKETS) as u64;
        ((SUB_BUCKETS as u64 + sub) << shift, 1 << shift)
    }

    /// Count one duration.
    pub fn record(&mut self, ns: u64) {
        self.counts[Self::bucket(ns)] += 1;
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    /// Durations counted.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The largest duration counted (exact), ns; 0 when empty.
    pub fn max_ns(&self) -> u64 {
        self.max_ns
    }

    /// The `p`-quantile (0..=1) by nearest rank, ns: the middle of its bucket, never above the
    /// maximum; 0 when empty.
    pub fn quantile_ns(&self, p: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((p.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).clamp(1, self.count);
        let mut seen = 0;
        for (i, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                let (low, width) = Self::bounds(i);
                let mid = if width == 1 { low as f64 } else { low as f64 + 0.5 * width as f64 };
                return mid.min(self.max_ns as f64);
            }
        }
        self.max_ns as f64
    }

    /// Median, 99th percentile and maximum, µs (as [`step_stats_us`]).
    pub fn stats_us(&self) -> (f64, f64, f64) {
        (self.quantile_ns(0.5) * 1e-3, self.quantile_ns(0.99) * 1e-3, self.max_ns as f64 * 1e-3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The point `offset_m` to the left of the centre line at parameter `q`.
    fn beside(path: &PeriodicSpline, q: f64, offset_m: f64) -> [f64; 2] {
        let pt = path.eval(q);
        let (t, _) = pt.tangent_and_curvature();
        [pt.p[0] - t[1] * offset_m, pt.p[1] + t[0] * offset_m]
    }

    #[test]
    fn the_lap_meter_measures_a_car_driving_beside_the_reference() {
        let track = kfc_trajectory::Track::resolve("loop", None).unwrap();
        let centre = track.spline();
        let half = track.half_width_m(0);
        let period = centre.period();
        // One lap in 1000 samples, 0.1 s apart, 0.3 half widths beside the centre line, the
        // reference 0.2 m ahead along it.
        let mut meter = LapMeter::new(&track, &centre, &centre, 1, beside(&centre, 0.0, 0.3 * half), 0.0);
        let mut k = 0;
        while !meter.finished() && k < 2000 {
            k += 1;
            let q = period * f64::from(k) / 1000.0;
            let e = meter.record(0.1 * f64::from(k), beside(&centre, q, 0.3 * half), centre.eval(q).p);
            assert!((e.e_p_m - 0.3 * half).abs() < 1e-3 * half, "{e:?}");
            assert_eq!(e.e_c_m, e.e_p_m, "the path is the centre line: one projection");
            meter.count(&kfc_core::Status { steer_saturated: true, ..kfc_core::Status::default() }, false);
        }
        let m = meter.metrics();
        assert!(m.completed && !m.left_track && !m.aborted, "{m:?}");
        // The finish is interpolated between samples: within one sample of the 1000th, where
        // the car's parallel curve (shorter or longer than the centre line) reaches one lap.
        let lap = m.lap_time_s.unwrap();
        assert!((lap - 100.0).abs() < 5.0, "lap {lap}");
        assert!((m.rmse_p_m - 0.3 * half).abs() < 1e-3 * half);
        assert!((m.eps_m - 0.3 * half).abs() < 1e-3 * half);
        assert!(m.rmse_t_m > 0.3 * half && m.rmse_t_m < 0.3 * half + 0.01, "{}", m.rmse_t_m);
        assert_eq!((m.steps, m.steer_saturated_steps), (k as usize, k as usize));
    }

    #[test]
    fn the_lap_meter_judges_the_track_limits_on_the_centre_line_not_the_reference_path() {
        let track = kfc_trajectory::Track::resolve("loop", None).unwrap();
        let centre = track.spline();
        let half = track.half_width_m(0);
        // A reference path 1.5 half widths to the left of the centre line (a race line that
        // leaves the track): the car on it has no path error but has left the track.
        let line: Vec<[f64; 2]> =
            (0..200).map(|i| beside(&centre, centre.period() * f64::from(i) / 200.0, 1.5 * half)).collect();
        let path = PeriodicSpline::through(&line);
        let mut meter = LapMeter::new(&track, &centre, &path, 1, line[0], 0.0);
        for p in &line[1..50] {
            let e = meter.record(0.0, *p, *p);
            // At most 1.5 half widths from the centre (less where the bend folds the offset
            // curve back towards it), and beyond the edge.
            assert!(e.e_p_m < 1e-6 && e.e_c_m > 1.1 * half && e.e_c_m < 1.5 * half + 1e-6, "{e:?}");
        }
        let m = meter.metrics();
        assert!(m.left_track && !m.completed, "{m:?}");
        assert!(m.eps_m > 1.1 * half && m.eps_m < 1.5 * half + 1e-6, "{}", m.eps_m);
        assert_eq!(m.rmse_t_m, 0.0);
    }

    #[test]
    fn a_known_error_beside_a_straight_reference_splits_along_and_across_it() {
        let track = kfc_trajectory::Track::resolve("loop", None).unwrap();
        let centre = track.spline();
        // A straight open reference heading (0.6, 0.8); the car 0.3 m ahead of the reference
        // point and 0.2 m to its right at every sample.
        let (tau, normal) = ([0.6, 0.8], [-0.8, 0.6]);
        let line: Vec<[f64; 2]> = (0..=40).map(|i| [tau[0] * f64::from(i), tau[1] * f64::from(i)]).collect();
        let path = PeriodicSpline::open_through(&line);
        let at = |s: f64, along: f64, cross: f64| {
            [(s + along) * tau[0] + cross * normal[0], (s + along) * tau[1] + cross * normal[1]]
        };
        let mut meter = LapMeter::new(&track, &centre, &path, 1, at(1.0, 0.3, -0.2), 0.0);
        for k in 0..200 {
            let s = 1.0 + 0.1 * f64::from(k);
            let e = meter.record(0.01 * f64::from(k), at(s, 0.3, -0.2), at(s, 0.0, 0.0));
            assert!((e.e_along_m - 0.3).abs() < 1e-9 && (e.e_cross_m + 0.2).abs() < 1e-9, "{e:?}");
            assert!((e.e_along_m.hypot(e.e_cross_m) - e.e_t_m).abs() < 1e-12);
        }
        let m = meter.metrics();
        assert!((m.rmse_along_m - 0.3).abs() < 1e-9 && (m.rmse_cross_m - 0.2).abs() < 1e-9, "{m:?}");
        assert!((m.rmse_along_m.hypot(m.rmse_cross_m) - m.rmse_t_m).abs() < 1e-12, "{m:?}");
        assert!(m.steer_rate_median_radps.is_nan(), "no steering limit given: {m:?}");
    }

    #[test]
    fn the_lap_meter_counts_the_steering_commands_it_is_given() {
        let track = kfc_trajectory::Track::resolve("loop", None).unwrap();
        let centre = track.spline();
        let limit = SteerLimit { period_s: 0.01, rate_max_radps: 3.2 };
        let p = centre.eval(0.0).p;
        let mut meter = LapMeter::new(&track, &centre, &centre, 1, p, 0.0).with_steering(limit);
        for k in 0..101 {
            meter.record(0.01 * f64::from(k), p, p);
            meter.steer_command(if k % 2 == 0 { 0.016 } else { -0.016 });
        }
        let m = meter.metrics();
        assert_eq!(m.steer_rate_limited_share, 1.0, "{m:?}");
        assert!((m.steer_reversal_share - 0.99).abs() < 1e-12, "{m:?}");
        assert!((m.steer_rate_median_radps - 3.2).abs() < 1e-9, "{m:?}");
        assert_eq!((m.rmse_along_m, m.rmse_cross_m), (0.0, 0.0));
    }

    #[test]
    fn statistics_of_known_samples() {
        let (m, s) = mean_std(&[1.0, 2.0, 3.0]);
        assert!((m - 2.0).abs() < 1e-12 && (s - 1.0).abs() < 1e-12);
        let sorted: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(quantile_sorted(&sorted, 0.5), 50.0);
        assert_eq!(quantile_sorted(&sorted, 0.99), 99.0);
        assert_eq!(step_stats_us(&[1000, 3000, 2000]), (2.0, 3.0, 3.0));
    }

    #[test]
    fn the_histogram_gives_quantiles_within_its_bucket_width_in_constant_memory() {
        let mut h = LatencyHistogram::new();
        assert_eq!(h.stats_us(), (0.0, 0.0, 0.0));
        // 1..=100 000 µs: median 50 ms, p99 99 ms, max 100 ms.
        for us in 1..=100_000u64 {
            h.record(us * 1000);
        }
        let (m, p99, max) = h.stats_us();
        assert!((m / 50_000.0 - 1.0).abs() < 0.035, "median {m}");
        assert!((p99 / 99_000.0 - 1.0).abs() < 0.035, "p99 {p99}");
        assert_eq!(max, 100_000.0);
        assert_eq!(h.count(), 100_000);
        let mut small = LatencyHistogram::new();
        for ns in [3, 5, 7] {
            small.record(ns);
        }
        assert_eq!(small.quantile_ns(0.5), 5.0);
        small.record(u64::MAX);
        assert_eq!(small.max_ns(), u64::MAX);
        assert!(std::mem::size_of::<LatencyHistogram>() < 5 * 1024);
    }
}
