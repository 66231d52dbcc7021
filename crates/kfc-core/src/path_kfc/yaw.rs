//! The excess yaw rate of kfc-path's yaw damping: a least-squares slope over a window of
//! measured headings.
//!
//! The yaw damping (item 6 of the module doc) needs the rate at which the car turns beyond what
//! its steering asks. The measured heading carries the estimator's white noise (σ_θ); its
//! step-to-step difference divided by the period has `√2 σ_θ / dt` of noise, most of it near
//! the Nyquist frequency, where the car cannot respond but the steering command can: a first-order
//! filter of those differences made a ±0.03 rad square wave of the command at 50 Hz (issue 20).
//! The slope of the straight line fitted to the last `n` residual headings (heading minus the
//! integrated kinematic yaw rate) has noise `σ_θ √(12 / (n (n² − 1))) / dt` and a delay of
//! `(n − 1) dt / 2` on a ramp, with no phase lag beyond that pure delay; for the same delay it
//! has about half the noise of a first-order filter, and far less step-to-step change (the
//! command's rate). The sample times are the measured ones, so a jittering loop period is fitted
//! as it came.
//!
//! # The measurements that chose it (issue 20)
//!
//! On the dynamic plant kfc-path's steering command chattered: on the race lines it moved at the
//! actuator's rate limit in 45 % of the steps, a ±0.03 rad square wave at 50 Hz; without
//! measurement noise (`--no-noise`) its median rate was 0.03 rad/s, and with `yaw_damping = 0`
//! 0.41 rad/s (but the car spins). It was the heading noise, differentiated by the yaw damping:
//! the estimator's 0.005 rad of white noise makes 0.71 rad/s of noise in the difference quotient,
//! most of it near 50 Hz, and the 20 ms filter after it still changed by 0.28 rad/s from step to
//! step, times `K_ψ L / V` ≈ 0.12 rad per rad/s at 8 m/s. The least-squares slope of six
//! headings has the same delay (25 ms) with 0.12 rad/s of step change (this module). More delay buys
//! a smoother command but loses the yaw loop's margin where the car has three periods of delay
//! (`--sensing realistic`): the loop is as close to its limit as `K_ψ` 3.5 (spins) shows.
//! Measured with `kfc grid --tables T --runs 3 --controllers kfc-path
//! --config c.toml` with `[kfc_path]` as in the first column (seed 1; cells: 12 of Table R and
//! of Table I, 16 of Table X; "limited": share of steps at the rate limit, mean over the cells
//! and worst cell; the median command rate in rad/s; rmse in m; `real`: `--sensing realistic`;
//! measured before the one-step predictor of `kfc_bicycle::model::PREDICT_STEP_MAX_S`, with which the default's row
//! is the same to the digits shown):
//!
//! | `[kfc_path]` | R: limited | R: median rate | R: rmse_t / rmse_p | R real: runs, limited | I a_max 5: limited | I a_max 5 real: runs, rmse_t | X: runs | III: rmse_t |
//! | --- | --- | --- | --- | --- | --- | --- | --- | --- |
//! | `yaw_window_s = 0.01`, `yaw_filter_s = 0.02` (before) | 0.45 (0.52) | 2.88 | 0.034 / 0.028 | 36/36, 0.68 | 0.43 | 36/36, 0.070 | 48/48 | 0.0235 |
//! | `yaw_window_s = 0.01`, `yaw_filter_s = 0.04` | 0.26 (0.33) | 1.93 | 0.033 / 0.028 | 36/36, 0.53 | 0.26 | 35/36, 0.712 | 47/48 | 0.0217 |
//! | `yaw_window_s = 0.02`, `yaw_filter_s = 0.03` | 0.08 (0.15) | 1.21 | 0.033 / 0.028 | 36/36, 0.41 | 0.10 | 36/36, 0.070 | 48/48 | 0.0218 |
//! | `yaw_window_s = 0.03`, `yaw_filter_s = 0.02` | 0.06 (0.12) | 1.10 | 0.033 / 0.028 | 36/36, 0.37 | 0.09 | 36/36, 0.072 | 48/48 | 0.0228 |
//! | `yaw_window_s = 0.04` | 0.32 (0.43) | 2.19 | 0.033 / 0.028 | 36/36, 0.62 | 0.31 | 36/36, 0.070 | 48/48 | 0.0243 |
//! | **`yaw_window_s = 0.05` (default)** | 0.18 (0.29) | 1.58 | 0.033 / 0.028 | 36/36, 0.50 | 0.20 | 36/36, 0.071 | 48/48 | 0.0260 |
//! | `yaw_window_s = 0.06` | 0.10 (0.22) | 1.28 | 0.033 / 0.028 | 36/36, 0.41 | 0.15 | 36/36, 0.073 | 48/48 | 0.0269 |
//! | `yaw_window_s = 0.07` | 0.07 (0.19) | 1.09 | 0.033 / 0.028 | 35/36, 0.35 | 0.13 | 36/36, 3.014 | 48/48 | |
//! | `yaw_window_s = 0.05`, `yaw_filter_s = 0.01` | 0.04 (0.13) | 0.92 | 0.033 / 0.028 | 35/36, 0.32 | 0.10 | 36/36, 0.982 | 48/48 | 0.0295 |
//!
//! (Table III: `--tables III --runs 3`, the mean rmse_t of its 3 cells.) The smoother variants
//! lose runs where they are rare, so they were run again with more seeds (`--runs 20`): on Table
//! I a_max 5 with realistic sensing, seeds 11, 31 and 51 (720 runs), the old estimate lost 11
//! runs (IMS 12 m/s), the default 4 (IMS 12, Silverstone 10 and 12), `yaw_window_s = 0.03,
//! yaw_filter_s = 0.02` 13 and `0.02, 0.03` 12; on IMS_feasible_12 of Table X (seed 101, 20
//! runs) 4, 1, 1 and 4; on Table R with realistic sensing (seed 101, 240 runs) 0, 0, 1 and 0;
//! on Table I a_max 2 with realistic sensing (240 runs) none. The default is the one that loses
//! fewest runs: it halves the chatter (45 % → 18 % of race-line steps at the limit) at the cost of
//! 2.5 mm of rmse_t on Table III's small tracks (Table I within 1 mm per cell in
//! `docs/paper_grid.md`, Table R's means equal). No estimate alone met the issue's
//! target, under 5 % of steps at the limit, and kept the car on the track with three periods
//! of delay; the mean of two counter-steers below does, with default sensing. A measured yaw rate alone does not meet it either (stop 31,
//! an experiment not kept: the simulated plant's yaw rate with 0.02 rad/s of white noise, or
//! none, in place of this fit left Table X's feasible references at the limit in 1-16 % of
//! steps with default sensing, against 2-11 % with the fit): the heading noise also reaches the
//! steering through the velocity direction. Fusing that gyro into the heading (a complementary
//! filter, 0.05-0.2 s) brought it to 0-6 %, and realistic sensing to 2-33 % (16-32 % with the
//! fit), the rest being its 3 cm position noise through the cross-track gains: what the target
//! needs is an estimator stage (a gyro fused into the heading, the position filtered with the
//! model), which the project does not have. On a car with one
//! period of delay, `yaw_window_s = 0.03, yaw_filter_s = 0.02` gives 6 %. On the race lines the
//! NMPC's median command rate is 0.52 rad/s.
//!
//! # The shrinkage by the estimate's own noise (stop 28)
//!
//! The fit also measures its own noise: the residuals about the fitted line are the heading's
//! white noise, so `RSS / ((n − 2) Σ(t_i − t̄)²)` is the variance of the slope
//! ([`YawSlope::fit`]), filtered over a second (`YAW_NOISE_FILTER_S` in the parent module: the
//! localisation's noise level changes slowly, a slide's yaw acceleration quickly). The yaw damping
//! acts on `e · e² / (e² + d²)` with `d` = `yaw_shrink_sigmas` of those standard deviations: an
//! excess within the noise is mostly noise and is left nearly alone, one well beyond it (a car
//! starting to slide) is damped in full, with no delay added. The noise level comes from the
//! car's own measurements, so the same setting serves the estimator's 0.005 rad and a particle
//! filter's 0.01 rad. Measured with the tables above (`--runs 5`, seed 1; "real": `--sensing
//! realistic`; X: the 8 feasible references; limited / median rate as above):
//!
//! | `yaw_shrink_sigmas` | R: limited, rate | I a_max 2: limited, rate | I a_max 5: limited, rate, rmse_p, ε | X: rmse_t | R real: limited | X real: runs, rmse_t (seed 11) | X real, μ × 0.95: runs, seeds 1 and 11 |
//! | --- | --- | --- | --- | --- | --- | --- | --- |
//! | 0 (before) | 19 %, 1.61 | 24 %, 1.77 | 20 %, 1.59, 0.049, 0.178 | 0.232 | 51 % | 40/40, 0.846 (39/40, 0.969) | 38/40, 37/40 |
//! | 1.5 | 7.5 %, 0.97 | | 10 %, 1.03, 0.049, 0.188 | | | 40/40, 0.240 (40/40, 0.241) | 35/40, 38/40 |
//! | **2 (default)** | 5 %, 0.82 | 8 %, 0.90 | 7 %, 0.89, 0.050, 0.192 | 0.229 | 22 % | 40/40, 0.242 (40/40, 0.235) | 34/40, 38/40 |
//! | 2.5 | 3 %, 0.72 | 6 %, 0.80 | 5 %, 0.79, 0.051, 0.196 | 0.228 | 18 % | 40/40, 1.203 (a run slid) | |
//! | 3 | 2 %, 0.65 | 4 %, 0.73 | 4 %, 0.73, 0.051, 0.200 | 0.228 | 14 % | 37/40, 4.83 | |
//!
//! 2 halves the chatter on every table with default sensing and with realistic sensing, and
//! with realistic sensing it also keeps the car from sliding on the feasible references of
//! Table X: the counter-steer no longer shakes the tyres at their limit (mean rmse_t 0.85 →
//! 0.24 m; rmse_p 0.112 → 0.080 m). It costs 1 mm of rmse_p and 14 mm of ε on Table I at
//! a_max 5 m/s² with default sensing (3 mm of ε at a_max 2). Tables R and I with realistic
//! sensing are equal or better (rmse_p 0.037 → 0.036, 0.048 → 0.046, 0.058 → 0.057 m). More
//! shrinkage meets the 5 % on Tables R and I but slides cars with realistic sensing;
//! realistic sensing with 5 % less grip stays the hardest column for every value (34-38 of 40
//! runs).
//!
//! # The mean of two counter-steers (stop 32)
//!
//! With the shrinkage the steering still moved at the rate limit in 5-8 % of the steps of
//! Tables R and I (worst cells 8-12 %), and `yaw_damping = 0` took a race line's share to 0 %:
//! the chatter was still the counter-steer. The spectrum of the command's step-to-step change
//! (Oschersleben's race line at 0.9, default sensing) had 45 % of its power between 35 and 50 Hz
//! and 76 % above 20 Hz. The least-squares slope gives the newest heading its largest weight, so
//! its step-to-step change is as large as its noise (0.12 rad/s each at 0.005 rad of heading
//! noise), and the car's yaw cannot follow a counter-steer that changes sign every period. The
//! counter-steer applied is now the mean of this step's and the last step's: a zero at the
//! Nyquist frequency (50 Hz) for 5 ms of delay in the yaw damping alone. The same steering at
//! low speed, where the counter-steer per rad/s of excess (`K_ψ L / V`) is largest and the car
//! does not slide, made the rest: on Table I at a_max 2 the steps below 3 m/s were at the limit in
//! 28 % of cases, above 7 m/s in none. The damping is faded in up to `yaw_damping_full_mps`
//! 4 m/s instead of 3. Measured on the old and the new release binary side by side (`kfc grid
//! --tables R --runs 5`, `--tables I --amax 2` and `--amax 5`, `--tables X --references
//! ../shared/references`, each `--controllers kfc-path --json` with `--sensing default` and
//! `realistic`; means over the table's cells, worst cell in brackets; "rate": median command
//! rate, rad/s, the NMPC's in the same run beside it):
//!
//! | table, sensing | runs completed | at the rate limit: before → now | rate: before → now (NMPC) | rmse_p, m: before → now |
//! | --- | --- | --- | --- | --- |
//! | R, default | 60/60 both | 4.7 % (8.1) → **0.5 % (1.5)** | 0.82 → 0.56 (0.48) | 0.0279 → 0.0278 |
//! | I a_max 2, default | 60/60 both | 7.9 % (12.4) → **2.0 % (3.5)** | 0.91 → 0.61 (0.54) | 0.0386 → 0.0385 |
//! | I a_max 5, default | 60/60 both | 7.3 % (11.2) → **1.9 % (3.2)** | 0.89 → 0.60 (0.49) | 0.0496 → 0.0496 |
//! | X, default | 80/80 both | 7.9 % (12.0) → 2.5 % (5.6) | 0.93 → 0.64 (0.51) | 0.0490 → 0.0489 |
//! | R, realistic | 60/60 both | 22.1 % (29.5) → 11.4 % (19.2) | 1.68 → 1.30 | 0.0364 → 0.0361 |
//! | I a_max 2, realistic | 60/60 both | 26.6 % (35.2) → 16.5 % (24.4) | 1.83 → 1.42 | 0.0458 → 0.0456 |
//! | I a_max 5, realistic | 60/60 both | 24.5 % (32.5) → 14.5 % (21.7) | 1.73 → 1.34 | 0.0570 → 0.0567 |
//! | X, realistic | 80/80 both | 26.5 % (36.3) → 16.5 % (26.5) | 1.84 → 1.44 | 0.0610 → 0.0617 |
//!
//! Per cell, rmse_p rose by at most 0.07 mm on Tables R and I with default sensing (0.2 mm with
//! realistic), rmse_t by at most 0.15 mm and lap times by at most 0.02 s; kfc-path's median
//! command rate is at most 1.75 times the NMPC's in every cell of Tables R and I (1.29 on R).
//! Oschersleben 8 of Table X with realistic sensing, whose 5 runs spread most, gave rmse_p
//! 0.093 → 0.107 m; over 20 runs (seed 101) 0.076 → 0.073 m. The runs kept are the same in
//! every other check, old and new side by side: seed 11 with realistic sensing (Table X 10 runs,
//! R and I a_max 5 5 runs: 80/80, 60/60, 60/60 both), a car with 5 % less grip (X realistic
//! 36/40 both, I a_max 5 realistic 35/36 both), three periods of delay with default noise
//! (X 40/40, R and I 36/36 both; at the limit 8.5 → 4.2 %, 3.9 → 0.3 %, 7.2 → 1.9 %), the
//! paper grid's Tables I-IV (every run both, default and realistic, but Table II with realistic
//! sensing, which loses runs on IMS and Monza at 12 m/s: 252/280 before, 254/280 now over seeds
//! 1 and 11, 10 runs). Tables III and IV (the small tracks, 1-5 m/s) still chatter: 32 → 12 %
//! and 36 → 25 % with default sensing, 65 → 54 % and 76 → 71 % with realistic. On Table III it
//! is still the damping (2.7 % with `yaw_damping = 0`); on Table IV it is not (22 % without it):
//! there the tracking law's own steering per m/s² of correction, `L / V²`, carries the noise.

/// Most heading increments the window holds (16 increments: 0.16 s at 100 Hz).
pub(super) const YAW_WINDOW_MAX: usize = 16;

/// The last increments of the residual heading and their periods, newest last.
#[derive(Clone, Copy, Debug)]
pub(super) struct YawSlope {
    /// Residual heading increments, rad (ring buffer).
    inc_rad: [f64; YAW_WINDOW_MAX],
    /// Their periods, s.
    dt_s: [f64; YAW_WINDOW_MAX],
    /// Index of the oldest increment.
    head: usize,
    /// Increments held.
    len: usize,
}

impl Default for YawSlope {
    fn default() -> Self {
        Self { inc_rad: [0.0; YAW_WINDOW_MAX], dt_s: [0.0; YAW_WINDOW_MAX], head: 0, len: 0 }
    }
}

impl YawSlope {
    /// Forget every increment.
    pub(super) fn clear(&mut self) {
        *self = Self::default();
    }

    /// Add the residual heading change `inc_rad` over `dt_s`, keeping the newest `increments`
    /// (at least 1, at most [`YAW_WINDOW_MAX`]).
    pub(super) fn push(&mut self, inc_rad: f64, dt_s: f64, increments: usize) {
        let keep = increments.clamp(1, YAW_WINDOW_MAX);
        let tail = (self.head + self.len) % YAW_WINDOW_MAX;
        self.inc_rad[tail] = inc_rad;
        self.dt_s[tail] = dt_s;
        if self.len < YAW_WINDOW_MAX {
            self.len += 1;
        } else {
            self.head = (self.head + 1) % YAW_WINDOW_MAX;
        }
        while self.len > keep {
            self.head = (self.head + 1) % YAW_WINDOW_MAX;
            self.len -= 1;
        }
    }

    /// Least-squares slope of the residual heading over the window, rad/s (0 when empty).
    #[cfg(test)]
    pub(super) fn slope(&self) -> f64 {
        self.fit().0
    }

    /// Least-squares slope of the residual heading over the window, rad/s (0 when empty), and
    /// the variance of that slope estimated from the fit's residuals, (rad/s)²: `RSS / ((n − 2)
    /// Σ(t_i − t̄)²)` for `n` headings (0 with fewer than three). The residuals are the
    /// heading's white noise (the straight line takes the yaw rate itself), so this measures the
    /// estimator's noise as the car drives, whatever its localisation.
    pub(super) fn fit(&self) -> (f64, f64) {
        if self.len == 0 {
            return (0.0, 0.0);
        }
        // Points (t_i, φ_i), i = 0..=len, from the oldest: t_0 = φ_0 = 0.
        let mut pts = [(0.0, 0.0); YAW_WINDOW_MAX + 1];
        let (mut t, mut phi, mut st, mut sp) = (0.0, 0.0, 0.0, 0.0);
        for (j, pt) in pts.iter_mut().enumerate().skip(1).take(self.len) {
            let i = (self.head + j - 1) % YAW_WINDOW_MAX;
            t += self.dt_s[i];
            phi += self.inc_rad[i];
            *pt = (t, phi);
            st += t;
            sp += phi;
        }
        let n = (self.len + 1) as f64;
        let (tm, pm) = (st / n, sp / n);
        let (mut stt, mut stp, mut spp) = (0.0, 0.0, 0.0);
        for &(t, phi) in &pts[..=self.len] {
            stt += (t - tm) * (t - tm);
            stp += (t - tm) * (phi - pm);
            spp += (phi - pm) * (phi - pm);
        }
        if stt <= 0.0 {
            return (0.0, 0.0);
        }
        let slope = stp / stt;
        let variance = if self.len >= 2 { ((spp - slope * stp) / (n - 2.0)).max(0.0) / stt } else { 0.0 };
        (slope, variance)
    }
}

/// A deterministic unit normal sequence for the tests (no dependency, no_std): an LCG's
/// uniforms, twelve summed minus 6 (Irwin-Hall, unit variance).
#[cfg(test)]
pub(super) fn test_gauss(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        let mut s = 0.0;
        for _ in 0..12 {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            s += (state >> 11) as f64 / (1u64 << 53) as f64;
        }
        s - 6.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_increment_is_the_difference_quotient() {
        let mut y = YawSlope::default();
        y.push(0.02, 0.01, 1);
        assert!((y.slope() - 2.0).abs() < 1e-12);
        y.push(-0.01, 0.01, 1);
        assert!((y.slope() + 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_ramp_is_fitted_exactly_whatever_the_periods() {
        let mut y = YawSlope::default();
        for (k, dt) in [0.01, 0.012, 0.008, 0.01, 0.011, 0.009, 0.01, 0.01, 0.013].into_iter().enumerate() {
            y.push(0.7 * dt, dt, 7);
            assert!((y.slope() - 0.7).abs() < 1e-12, "step {k}: {}", y.slope());
        }
    }

    #[test]
    fn the_window_keeps_only_the_newest_increments() {
        let mut y = YawSlope::default();
        for _ in 0..40 {
            y.push(0.05, 0.01, 4);
        }
        for _ in 0..4 {
            y.push(0.0, 0.01, 4);
        }
        assert!(y.slope().abs() < 1e-12, "{}", y.slope());
    }

    #[test]
    fn white_heading_noise_gives_the_predicted_slope_noise() {
        // Residual heading = white noise of σ: slope noise σ √(12 / (n (n² − 1))) / dt.
        let (sigma, dt, inc) = (0.005, 0.01, 7usize);
        let mut y = YawSlope::default();
        let mut gauss = test_gauss(12345);
        let mut last = gauss() * sigma;
        let (mut sum2, mut count) = (0.0, 0.0);
        for k in 0..20000 {
            let now = gauss() * sigma;
            y.push(now - last, dt, inc);
            last = now;
            if k > inc {
                sum2 += y.slope() * y.slope();
                count += 1.0;
            }
        }
        let n = (inc + 1) as f64;
        let expected = sigma * (12.0 / (n * (n * n - 1.0))).sqrt() / dt;
        let measured = (sum2 / count).sqrt();
        assert!((measured / expected - 1.0).abs() < 0.05, "{measured} vs {expected}");
    }

    #[test]
    fn the_fit_estimates_its_own_slope_noise_from_the_residuals() {
        // A ramp (the yaw rate) plus white heading noise: the mean estimated variance of the
        // slope is the slope's actual variance about the ramp, and the ramp adds nothing.
        let (sigma, dt, inc, rate) = (0.01, 0.01, 5usize, 0.8);
        let mut y = YawSlope::default();
        let mut gauss = test_gauss(777);
        let mut last = gauss() * sigma;
        let (mut err2, mut var, mut count) = (0.0, 0.0, 0.0);
        for k in 0..40000 {
            let now = gauss() * sigma;
            y.push(rate * dt + now - last, dt, inc);
            last = now;
            if k > inc {
                let (slope, v) = y.fit();
                err2 += (slope - rate) * (slope - rate);
                var += v;
                count += 1.0;
            }
        }
        let (actual, estimated) = (err2 / count, var / count);
        assert!((estimated / actual - 1.0).abs() < 0.05, "estimated {estimated} vs actual {actual}");
        // Without noise the residuals vanish.
        let mut clean = YawSlope::default();
        for _ in 0..10 {
            clean.push(rate * dt, dt, inc);
        }
        assert!(clean.fit().1 < 1e-20 && (clean.fit().0 - rate).abs() < 1e-12);
    }
}
