//! How smoothly a run steers: the steering command's rate, step by step, in constant memory.

/// A steering change smaller than this is no move: it neither reverses the direction nor
/// sets it, rad.
pub const STEER_MOVE_EPS_RAD: f64 = 1e-6;

/// A step moved at the rate limit when `|Δδ_cmd| ≥ (1 − RATE_LIMIT_TOLERANCE) · steer_rate_max
/// · Δt` (the controllers clamp to the limit exactly, up to rounding).
pub const RATE_LIMIT_TOLERANCE: f64 = 1e-6;

/// What the steering metrics need of the loop: its control period and the actuator's rate limit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SteerLimit {
    /// The control period Δt, s: the commands are one period apart (nominal, not the measured
    /// interval, so a late tick on the car does not make a move look slower than the limit).
    pub period_s: f64,
    /// The actuator's steering rate limit, rad/s (`Params::steer_rate_max_radps` of the
    /// controllers' vehicle).
    pub rate_max_radps: f64,
}

/// The steering statistics of a run so far (see [`SteerMeter`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SteerStats {
    /// Median over the steps of `|Δδ_cmd| / Δt`, rad/s.
    pub rate_median_radps: f64,
    /// Share of the steps whose command moved at the rate limit, 0 to 1.
    pub rate_limited_share: f64,
    /// Share of the steps whose command reversed its direction, 0 to 1.
    pub reversal_share: f64,
}

/// Counts the steering command's moves, one call per control step ([`SteerMeter::command`]).
///
/// A *step* here is a command that has a previous one (the first command has no rate). With
/// `Δδ = δ_cmd,k − δ_cmd,k−1` and the limit's `Δt` and `steer_rate_max`:
///
/// - the rate is `|Δδ| / Δt`, and its median is kept by a [`RateHistogram`];
/// - the step moved at the rate limit when `|Δδ| ≥ (1 − 1e-6) · steer_rate_max · Δt`;
/// - the step reversed when `|Δδ| ≥ 1e-6` rad and its sign is the opposite of the last such
///   move's (moves below 1e-6 rad are ignored: they neither reverse nor set the direction).
///
/// Both shares are over the steps. Non-finite commands are skipped (the next finite command is
/// compared with the last finite one).
///
/// # Allocation
/// [`SteerMeter::new`] allocates the histogram (20 KiB) once; [`SteerMeter::command`] never does.
#[derive(Clone, Debug)]
pub struct SteerMeter {
    limit: SteerLimit,
    prev_rad: Option<f64>,
    /// Sign of the last move of at least [`STEER_MOVE_EPS_RAD`] (0 before the first).
    direction: f64,
    steps: u64,
    limited: u64,
    reversals: u64,
    rates: RateHistogram,
}

impl SteerMeter {
    /// A meter for commands `limit.period_s` apart under the rate limit `limit.rate_max_radps`.
    pub fn new(limit: SteerLimit) -> Self {
        Self { limit, prev_rad: None, direction: 0.0, steps: 0, limited: 0, reversals: 0, rates: RateHistogram::new() }
    }

    /// Count the step's steering command `steer_rad`; returns its signed rate `Δδ / Δt`, rad/s
    /// (0 for the first command, and for a non-finite one, which is not counted).
    pub fn command(&mut self, steer_rad: f64) -> f64 {
        if !steer_rad.is_finite() {
            return 0.0;
        }
        let Some(prev) = self.prev_rad.replace(steer_rad) else { return 0.0 };
        let delta = steer_rad - prev;
        let dt = self.limit.period_s;
        self.steps += 1;
        self.rates.record(delta.abs() / dt);
        let at_limit = (1.0 - RATE_LIMIT_TOLERANCE) * self.limit.rate_max_radps * dt;
        self.limited += u64::from(delta.abs() >= at_limit);
        if delta.abs() >= STEER_MOVE_EPS_RAD {
            let sign = delta.signum();
            self.reversals += u64::from(self.direction * sign < 0.0);
            self.direction = sign;
        }
        delta / dt
    }

    /// The statistics over the steps so far; all 0 before the second command.
    pub fn stats(&self) -> SteerStats {
        if self.steps == 0 {
            return SteerStats { rate_median_radps: 0.0, rate_limited_share: 0.0, reversal_share: 0.0 };
        }
        let n = self.steps as f64;
        SteerStats {
            rate_median_radps: self.rates.quantile(0.5),
            rate_limited_share: self.limited as f64 / n,
            reversal_share: self.reversals as f64 / n,
        }
    }
}

/// Rates below this count as 0 in a [`RateHistogram`], rad/s.
const RATE_FLOOR_RADPS: f64 = 1e-6;
/// Buckets per power of two of a [`RateHistogram`]: bucket width 1.1 %.
const RATE_SUB_BUCKETS: usize = 64;
/// Powers of two a [`RateHistogram`] covers above its floor: up to 1e-6 · 2^40 ≈ 1.1e6 rad/s.
const RATE_OCTAVES: usize = 40;

/// Non-negative rates counted in log-spaced buckets, in constant memory: 64 buckets per power of
/// two from 1e-6 to 1.1e6 rad/s (one bucket for everything below 1e-6, which counts as 0), the
/// smallest and largest rate above the floor kept exactly. A quantile is the geometric middle of
/// its bucket, clamped to those two: within 0.55 % of the true value, and exact when every rate
/// is the same (a constant command gives 0, a command at the rate limit the limit).
///
/// For the median steering rate of a loop that runs for a day, where a `Vec` of every rate
/// would grow without bound ([`super::LatencyHistogram`] does the same for durations, at
/// 6 % bucket width).
#[derive(Clone, Debug, PartialEq)]
pub struct RateHistogram {
    counts: Box<[u64]>,
    count: u64,
    min_radps: f64,
    max_radps: f64,
}

impl Default for RateHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl RateHistogram {
    /// An empty histogram (allocates its 20 KiB of buckets).
    pub fn new() -> Self {
        Self {
            counts: vec![0; 1 + RATE_OCTAVES * RATE_SUB_BUCKETS].into_boxed_slice(),
            count: 0,
            min_radps: f64::INFINITY,
            max_radps: 0.0,
        }
    }

    fn bucket(&self, radps: f64) -> usize {
        if radps.is_nan() || radps < RATE_FLOOR_RADPS {
            return 0;
        }
        let i = ((radps / RATE_FLOOR_RADPS).log2() * RATE_SUB_BUCKETS as f64) as usize;
        (1 + i).min(self.counts.len() - 1)
    }

    /// Count one rate, rad/s (NaN and negative values count as 0).
    pub fn record(&mut self, radps: f64) {
        let i = self.bucket(radps);
        self.counts[i] += 1;
        self.count += 1;
        if i > 0 {
            self.min_radps = self.min_radps.min(radps);
            self.max_radps = self.max_radps.max(radps);
        }
    }

    /// Rates counted.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The `p`-quantile (0..=1) by nearest rank, rad/s; 0 when empty.
    pub fn quantile(&self, p: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((p.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).clamp(1, self.count);
        let mut seen = 0;
        let i = self
            .counts
            .iter()
            .position(|&c| {
                seen += c;
                seen >= rank
            })
            .unwrap_or(0);
        if i == 0 {
            return 0.0;
        }
        let mid = RATE_FLOOR_RADPS * ((i as f64 - 0.5) / RATE_SUB_BUCKETS as f64).exp2();
        mid.clamp(self.min_radps, self.max_radps)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIMIT: SteerLimit = SteerLimit { period_s: 0.01, rate_max_radps: 3.2 };

    #[test]
    fn a_square_wave_at_the_rate_limit_is_limited_and_reverses_at_every_step() {
        let mut m = SteerMeter::new(LIMIT);
        // ±0.016 rad alternating: every step moves 0.032 rad, the limit's 3.2 rad/s · 10 ms.
        let mut rates = Vec::new();
        for k in 0..1001 {
            rates.push(m.command(if k % 2 == 0 { 0.016 } else { -0.016 }));
        }
        let s = m.stats();
        assert_eq!(s.rate_limited_share, 1.0, "{s:?}");
        // The first move sets the direction; each of the other 999 reverses it.
        assert!((s.reversal_share - 999.0 / 1000.0).abs() < 1e-12, "{s:?}");
        assert!((s.rate_median_radps - 3.2).abs() < 1e-9, "{s:?}");
        assert_eq!(rates[0], 0.0);
        assert!((rates[1] + 3.2).abs() < 1e-9 && (rates[2] - 3.2).abs() < 1e-9, "{:?}", &rates[..3]);
    }

    #[test]
    fn a_constant_command_has_no_rate_no_limited_step_and_no_reversal() {
        let mut m = SteerMeter::new(LIMIT);
        for _ in 0..500 {
            assert_eq!(m.command(0.2), 0.0);
        }
        assert_eq!(m.stats(), SteerStats { rate_median_radps: 0.0, rate_limited_share: 0.0, reversal_share: 0.0 });
    }

    #[test]
    fn a_slow_ramp_is_neither_limited_nor_reversing_and_its_rate_is_its_slope() {
        let mut m = SteerMeter::new(LIMIT);
        // 0.5 rad/s up for 100 steps, then down for 100: one reversal in 199 steps.
        let mut delta = 0.0;
        for k in 0..200 {
            delta += if k < 100 { 0.005 } else { -0.005 };
            m.command(delta);
        }
        let s = m.stats();
        assert_eq!(s.rate_limited_share, 0.0);
        assert!((s.reversal_share - 1.0 / 199.0).abs() < 1e-12, "{s:?}");
        assert!((s.rate_median_radps / 0.5 - 1.0).abs() < 1e-9, "{s:?}");
    }

    #[test]
    fn moves_below_a_microradian_neither_reverse_nor_set_the_direction() {
        let mut m = SteerMeter::new(LIMIT);
        for d in [0.0, 0.01, 0.01 + 4e-7, 0.01, 0.02, f64::NAN, 0.01] {
            m.command(d);
        }
        // Steps: +0.01, +4e-7, −4e-7, +0.01, −0.01 (the NaN skipped): one reversal in five.
        assert!((m.stats().reversal_share - 0.2).abs() < 1e-12, "{:?}", m.stats());
    }

    #[test]
    fn the_histogram_median_is_within_its_bucket_width() {
        let mut h = RateHistogram::new();
        assert_eq!(h.quantile(0.5), 0.0);
        for k in 1..=1000 {
            h.record(f64::from(k) * 1e-3);
        }
        assert_eq!(h.count(), 1000);
        assert!((h.quantile(0.5) / 0.5 - 1.0).abs() < 0.006, "{}", h.quantile(0.5));
        assert!((h.quantile(1.0) - 1.0).abs() < 0.006, "{}", h.quantile(1.0));
        assert_eq!(h.quantile(0.0), 1e-3, "clamped to the smallest rate");
        h.record(f64::NAN);
        h.record(1e12);
        // Beyond the last bucket: its middle, at most the largest rate.
        assert!((1e6..=1e12).contains(&h.quantile(1.0)), "{}", h.quantile(1.0));
        assert_eq!(h.count(), 1002);
    }
}
