//! The paper's metrics (SPEC section 6) and their statistics over runs.

use kfc_trajectory::PeriodicSpline;
use serde::Serialize;

/// Metrics of one closed-loop run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RunMetrics {
    /// RMS over control steps of the distance from the car to where the reference is at the same
    /// time (trajectory tracking), m.
    pub rmse_t_m: f64,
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

/// Distance along `path` at which a run of `laps` laps is done, m: `laps` times the loop's length
/// (infinite for `laps` 0, an open-ended run), or, on an open path, its length less
/// [`crate::runner::OPEN_END_TOLERANCE_M`] (an open path is driven once).
pub fn goal_m(path: &PeriodicSpline, laps: u32) -> f64 {
    match (laps, path.is_closed()) {
        (_, false) => path.period() - crate::runner::OPEN_END_TOLERANCE_M,
        (0, true) => f64::INFINITY,
        (laps, true) => f64::from(laps) * path.period(),
    }
}

/// Root mean square; 0 for an empty slice.
pub fn rms(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    (values.iter().map(|v| v * v).sum::<f64>() / values.len() as f64).sqrt()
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn statistics_of_known_samples() {
        assert!((rms(&[3.0, 4.0]) - (12.5f64).sqrt()).abs() < 1e-12);
        let (m, s) = mean_std(&[1.0, 2.0, 3.0]);
        assert!((m - 2.0).abs() < 1e-12 && (s - 1.0).abs() < 1e-12);
        let sorted: Vec<f64> = (1..=100).map(f64::from).collect();
        assert_eq!(quantile_sorted(&sorted, 0.5), 50.0);
        assert_eq!(quantile_sorted(&sorted, 0.99), 99.0);
        assert_eq!(step_stats_us(&[1000, 3000, 2000]), (2.0, 3.0, 3.0));
    }
}
