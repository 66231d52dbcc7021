//! The paper's calibration experiment (SPEC section 3), run on the [`DynamicPlant`].
//!
//! The paper drove its real car at full steering lock at several speeds, measured the radius of
//! each arc and fitted a hyperbola to the (speed, curvature) pairs; the fit is the curvature speed
//! limit `u_max(κ)` of the feasible time law. On the real car, at speeds where it cannot hold the
//! lock arc, the arc simply widens (the front tyres slide). The simulated car with the friction
//! limit ([`DynamicParams::friction_limit`]) is neutral at the limit (`lf zf = lr zr`: both axles
//! saturate at the same lateral acceleration `μ g`), so at full lock above about 3 m/s it does not
//! widen its arc but spins (`β → −1.7 rad`, the rear axle's forward speed negative). [`calibrate`]
//! therefore measures, at each speed, the **tightest steady arc** the car can hold: the full-lock
//! arc where that is steady, otherwise the arc of the largest steady steering angle. That is the
//! paper's procedure, generalized so that the simulated car's limit is found rather than a spin.
//!
//! # Procedure
//!
//! 1. A *run* at commanded speed `u` and steering angle `δ`: place the car's rear axle at the
//!    origin moving straight at `u` and command `(u, δ)` (the steering moves in at the rate limit,
//!    3.2 rad/s, as on the real car). After `settle_s` average over `measure_s`, every integration
//!    step, the rear axle's path speed `|v_P|` (the speed the reference trajectory prescribes;
//!    `v_P` has the forward part `v cos β` and the lateral part `v sin β − r lr`), the yaw rate
//!    `r`, and the curvature of the rear-axle path `κ = r / |v_P|` (on a steady circle every body
//!    point turns at `r`). A least-squares (Kåsa) circle fit to the rear-axle positions over the
//!    same window gives an independent radius.
//! 2. A run is **steady** when all of these hold ([`CalibrationSettings`] holds the bounds):
//!    - at every step of the run (settling included) the state is finite, the rear axle moves
//!      forward (`v cos β > 0`) and `|β| ≤ beta_max_rad` (0.35 rad); a spinning car fails here and
//!      the run stops early;
//!    - `κ > 0` (the car turns the way it is steered);
//!    - the two radii agree: `|R_circle κ − 1| ≤ radius_tolerance` (0.2 %);
//!    - `κ` is constant: `(κ_max − κ_min) / κ ≤ kappa_spread_tolerance` (0.1 %) over the window;
//!    - `β` is constant: `|β_end − β_start| / measure_s ≤ slip_drift_max_radps` (2e-4 rad/s).
//!
//!    Runs inside the limit meet these by orders of magnitude (radii agree to 1e-6, drift below
//!    2e-6 rad/s). Just beyond the limit the car slides on both axles at `μ g`, which for this
//!    neutral car is a continuum of equilibria: `β` drifts, at a rate growing from 0 with the
//!    excess steering (1e-2 rad/s and more a few mrad beyond), until the car spins, and
//!    `κ = r / |v_P|` no longer describes the path (the radii disagree by up to 8 %). The drift
//!    bound is the sharp test. Where the limit is such a slide the bisection converges onto the
//!    bound (4-8 m/s below: drift 1.5-2e-4 rad/s), and a run that passes it has
//!    `v β̇ ≤ 12 · 2e-4 = 0.0024 m/s²`: its `v r` is the CG's lateral acceleration, and its `κ` the
//!    path's curvature, to 0.02 %.
//! 3. At each speed, the full-lock run if it is steady (`full_lock = true`); otherwise bisection
//!    on `δ ∈ (0, δ_max)`: `bisection_iterations` (14) halvings of the bracket `[lo, hi]`, starting
//!    at `[0, δ_max]`, keeping `lo` steady and `hi` not, and the point is the steady run at the
//!    final `lo` (to `δ_max / 2¹⁴ ≈ 2.6e-5 rad`). The bisection assumes a single threshold in `δ`
//!    (steady below, not above); scans of `δ` at 4 and 12 m/s found exactly one.
//! 4. Fit `u_max(κ) = u0 + c / (|κ| − κ0)` ([`HyperbolaLimit`]) by least squares in speed
//!    ([`fit_hyperbola`]): for a fixed `κ0` the model is linear in `(u0, c)`, so `κ0 < κ_min` is
//!    searched (a grid, then golden-section refinement) with `(u0, c)` in closed form, keeping
//!    only `c > 0` (non-increasing in `|κ|`) and, when `κ0 < 0`, `u_max(0) ≥ v_max`.
//!
//! # What the default car gives
//!
//! Default [`DynamicParams`] (f1tenth_gym, with the friction limit), speeds 1..=12 m/s, full lock
//! 0.4189 rad, `μ g = 10.290 m/s²`; `|v_P|` is the speed of the fit, `u²κ = |v_P|² κ` the rear
//! axle's lateral acceleration, `v r` the CG's, `√(μg/κ)` the friction bound
//! ([`kfc_trajectory::FrictionLimit`]) at the measured `κ`:
//!
//! ```text
//! cmd  δ rad    lock  |v_P| m/s  κ rad/m  u²κ    v r    β rad   fit m/s  fit−u  √(μg/κ)
//!   1  0.41890  yes    1.008    1.2806   1.30   1.32  +0.192   2.295   +1.29    2.835
//!   2  0.41890  yes    2.047    1.2284   5.15   5.16  +0.118   2.347   +0.30    2.894
//!   3  0.41890  yes    3.130    1.0675  10.46  10.29  +0.003   2.536   −0.59    3.105
//!   4  0.24136  no     4.089    0.6241  10.43  10.29  −0.075   3.497   −0.59    4.060
//!   5  0.16437  no     5.070    0.4044  10.40  10.29  −0.113   4.605   −0.47    5.044
//!   6  0.12293  no     6.059    0.2825  10.37  10.29  −0.135   5.776   −0.28    6.035
//!   7  0.09792  no     7.050    0.2082  10.35  10.29  −0.147   6.950   −0.10    7.029
//!   8  0.08154  no     8.045    0.1597  10.34  10.29  −0.157   8.086   +0.04    8.026
//!   9  0.07011  no     9.039    0.1256  10.26  10.22  −0.160   9.186   +0.15    9.052
//!  10  0.06182  no    10.035    0.1012  10.19  10.16  −0.164  10.205   +0.17   10.084
//!  11  0.05556  no    11.031    0.0830  10.10  10.08  −0.165  11.145   +0.11   11.134
//!  12  0.05068  no    12.029    0.0691  10.00   9.98  −0.166  12.005   −0.02   12.202
//! fit: u0 = 0.9769 m/s, κ0 = −0.09532 rad/m, c = 1.8133; rms 0.48 m/s, max 1.29 m/s (at 1 m/s)
//! ```
//!
//! Reading it:
//!
//! - **1-3 m/s: full lock.** At 1 and 2 m/s the steering limits the arc (`κ` near the low-speed
//!   `δ / l = 1.27 rad/m`, understeer growing with speed). At 3 m/s the lock arc would need more
//!   than `μ g`; both axles slide at `μ g` (`v r = 10.29`) on a wider, steady arc (1.07 against
//!   1.15 rad/m without the friction limit): the real car's behaviour.
//! - **4-12 m/s: friction.** The largest steady angle gives `v r` within 0.1 % of `μ g` up to 8
//!   m/s, then slightly less (99.3 % at 9, 97.0 % at 12 m/s): the yaw overshoot of the steer-in
//!   (at the rate limit) saturates both axles for an instant when the steady lateral acceleration
//!   is within a few % of `μ g`, and the neutral car does not recover from a slide. Steering in
//!   over 2 s instead holds 99.3 % of `μ g` at 12 m/s; the calibration keeps the step, as the
//!   paper's experiment did, which leaves a small margin at high speed.
//! - **`u²κ` above `μ g`.** The rear axle's `|v_P| r` exceeds the CG's `v r ≤ μ g` by the factor
//!   `|v_P| / v` (`|v_P|² = v² − 2 v r lr sin β + r² lr²`): up to 1.7 % at 3 m/s (`lr κ = 0.18`),
//!   0.2-1.4 % beyond. The measured speeds therefore sit up to 0.8 % above `√(μg/κ)` at 3-8 m/s
//!   and, where `v r` falls short of `μ g`, up to 1.4 % below it at 9-12 m/s.
//! - **The fit.** The measured `u(κ)` has two regimes, the friction branch `u ≈ √(μg/κ)` and the
//!   nearly vertical full-lock wall (1.07-1.28 rad/m for 1-3 m/s), which a 3-parameter hyperbola
//!   cannot both follow: RMS 0.48 m/s. On the friction branch it is within −0.6/+0.2 m/s of the
//!   points, below `√(μg/κ)` by up to 0.56 m/s at 4-7 m/s and above it by up to 1.5 % at 8-11
//!   m/s. At the wall it over-promises (2.3 m/s at the 1 m/s point's 1.28 rad/m) but stays below
//!   the friction bound there. The straight-line constraint `u_max(0) ≥ 20 m/s` binds
//!   (`u0 − c / κ0 = 20.0`), and the asymptote `u0 ≈ 1 m/s` means `u_max` never falls below
//!   about 1 m/s: Monza's bend of 1.50 rad/m (tighter than the car's tightest steady arc,
//!   1.28 rad/m) gets 2.1 m/s.
//!
//! The default calibration makes 138 runs (0.07 s in a release build, about 1.2 s in a debug build) and is cached by
//! [`default_calibration`]. Reproduce the table with
//! `kfc calibrate` (or `cargo test -p kfc-sim --test calibration the_calibration_table_is_complete_and_finite -- --nocapture`).

use std::sync::OnceLock;

use kfc_core::{Command, DriveMode, State};
use kfc_trajectory::{CurvatureSpeedLimit, FrictionLimit, HyperbolaLimit};
use thiserror::Error;

use crate::SimPlant;
use crate::dynamic::{DynamicParams, DynamicParamsError, DynamicPlant};

/// Settings of the calibration experiment, including the steadiness criterion (module doc).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CalibrationSettings {
    /// Commanded (rear-axle forward) speeds of the runs, m/s (default 1, 2, …, 12; at least 3
    /// distinct values, each in `(0, v_max]`).
    pub speeds_mps: Vec<f64>,
    /// Time from the start of each run to the start of the measurement, s (default 2.0; > 0).
    pub settle_s: f64,
    /// Length of the measurement window, s (default 1.0; > 0).
    pub measure_s: f64,
    /// Integration step, s (default 0.001, the runner's substep; in `(0, 0.01]`).
    pub dt_s: f64,
    /// Bisection steps on the steering angle when full lock is not steady (default 14: the
    /// bracket shrinks to `δ_max / 2¹⁴ ≈ 2.6e-5 rad`; in `1..=40`).
    pub bisection_iterations: u32,
    /// Steadiness: bound on the CG slip angle `|β|` at every step of the run, rad (default 0.35,
    /// 20°; in `(0, π/2)`).
    pub beta_max_rad: f64,
    /// Steadiness: bound on the relative disagreement of the two radii, `|R_circle κ − 1|` (default
    /// 0.002; > 0).
    pub radius_tolerance: f64,
    /// Steadiness: bound on the relative spread of the instantaneous curvature over the
    /// measurement window, `(κ_max − κ_min) / κ` (default 0.001; > 0).
    pub kappa_spread_tolerance: f64,
    /// Steadiness: bound on the drift of the CG slip angle over the measurement window,
    /// `|β_end − β_start| / measure_s`, rad/s (default 0.0002; > 0).
    pub slip_drift_max_radps: f64,
}

impl Default for CalibrationSettings {
    fn default() -> Self {
        Self {
            speeds_mps: (1..=12).map(f64::from).collect(),
            settle_s: 2.0,
            measure_s: 1.0,
            dt_s: 0.001,
            bisection_iterations: 14,
            beta_max_rad: 0.35,
            radius_tolerance: 0.002,
            kappa_spread_tolerance: 0.001,
            slip_drift_max_radps: 0.0002,
        }
    }
}

/// Why the calibration could not give a fit.
#[derive(Clone, Debug, PartialEq, Error)]
#[non_exhaustive]
pub enum CalibrationError {
    /// The car's parameters are invalid.
    #[error(transparent)]
    Params(#[from] DynamicParamsError),
    /// The named setting is out of range.
    #[error("calibration setting `{0}` is out of range")]
    Setting(&'static str),
    /// No steering angle in `(0, δ_max]` gave a steady turn at this commanded speed.
    #[error("no steering angle gave a steady turn at {speed_mps} m/s")]
    NotSteady {
        /// Commanded speed of the failed runs, m/s.
        speed_mps: f64,
    },
    /// Fewer than 3 distinct curvatures to fit 3 parameters.
    #[error("need at least 3 distinct measured points to fit a hyperbola, got {0}")]
    TooFewPoints(usize),
    /// No hyperbola with `c > 0` (non-increasing) fits the points.
    #[error("no non-increasing hyperbola fits the measured points")]
    NoFit,
}

/// The tightest steady arc at one speed (averages over the measurement window).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct CalibrationPoint {
    /// Commanded rear-axle forward speed, m/s.
    pub command_speed_mps: f64,
    /// Steering angle of the run, rad: the full lock, or the largest steady angle found by the
    /// bisection.
    pub steer_rad: f64,
    /// True when the run is at full lock (full lock was steady at this speed).
    pub full_lock: bool,
    /// Rear-axle path speed `|v_P|`, m/s: the speed of the fit.
    pub speed_mps: f64,
    /// Rear-axle forward speed `v cos β` (what the plant reports), m/s.
    pub forward_speed_mps: f64,
    /// CG speed `v`, m/s.
    pub cg_speed_mps: f64,
    /// Curvature of the rear-axle path `r / |v_P|`, rad/m.
    pub kappa_radpm: f64,
    /// Radius of the rear-axle path `1 / κ`, m.
    pub radius_m: f64,
    /// Radius from a least-squares circle fit to the rear-axle positions, m (a check of
    /// `radius_m`).
    pub circle_fit_radius_m: f64,
    /// Steady yaw rate `r`, rad/s.
    pub yaw_rate_radps: f64,
    /// Slip angle at the CG `β`, rad.
    pub slip_angle_rad: f64,
    /// Slip angle of the rear axle, `atan2(v sin β − r lr, v cos β)`, rad (0 for the kinematic
    /// model).
    pub rear_slip_angle_rad: f64,
    /// Lateral acceleration of the rear axle `|v_P|² κ = |v_P| r`, m/s².
    pub lateral_accel_mps2: f64,
    /// Lateral acceleration of the CG `v r` (the tyres' total lateral force per mass at steady
    /// state), m/s²; at most `μ g` with the friction limit.
    pub cg_lateral_accel_mps2: f64,
    /// Largest minus smallest instantaneous `κ` over the window, rad/m (how steady the turn was).
    pub kappa_spread_radpm: f64,
    /// Drift of the CG slip angle over the window, `(β_end − β_start) / measure_s`, rad/s.
    pub slip_drift_radps: f64,
    /// Friction-circle speed at this curvature `sqrt(μ g / |κ|)`, m/s (for comparison).
    pub friction_speed_mps: f64,
    /// The fit's `u_max(κ)` at this point, m/s.
    pub fitted_speed_mps: f64,
    /// `fitted_speed_mps − speed_mps`, m/s.
    pub residual_mps: f64,
}

/// Outcome of [`calibrate`]: the measured points and the fitted hyperbola.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CalibrationResult {
    /// The car's full lock `δ_max`, rad (each point's own angle is its `steer_rad`).
    pub steer_rad: f64,
    /// The measured points, in the order of the settings' speeds.
    pub points: Vec<CalibrationPoint>,
    /// The fitted `u_max(κ) = u0 + c / (|κ| − κ0)`.
    pub fit: HyperbolaLimit,
    /// RMS over the points of `u_max(κ_i) − u_i`, m/s.
    pub rms_residual_mps: f64,
    /// Largest `|u_max(κ_i) − u_i|`, m/s.
    pub max_abs_residual_mps: f64,
    /// Number of simulated runs (full-lock tries plus bisection steps).
    pub runs: usize,
}

impl CalibrationSettings {
    /// Check the settings against the car `params`; the error names the bad field.
    ///
    /// # Errors
    /// [`CalibrationError::Setting`] naming the field.
    pub fn validate(&self, params: &DynamicParams) -> Result<(), CalibrationError> {
        if self.speeds_mps.iter().any(|u| !(u.is_finite() && *u > 0.0 && *u <= params.speed_max_mps)) {
            return Err(CalibrationError::Setting("speeds_mps"));
        }
        let positive = [
            ("settle_s", self.settle_s),
            ("measure_s", self.measure_s),
            ("radius_tolerance", self.radius_tolerance),
            ("kappa_spread_tolerance", self.kappa_spread_tolerance),
            ("slip_drift_max_radps", self.slip_drift_max_radps),
        ];
        for (name, x) in positive {
            if !(x.is_finite() && x > 0.0) {
                return Err(CalibrationError::Setting(name));
            }
        }
        if !(self.dt_s.is_finite() && self.dt_s > 0.0 && self.dt_s <= 0.01) {
            return Err(CalibrationError::Setting("dt_s"));
        }
        if !(1..=40).contains(&self.bisection_iterations) {
            return Err(CalibrationError::Setting("bisection_iterations"));
        }
        if !(self.beta_max_rad.is_finite()
            && self.beta_max_rad > 0.0
            && self.beta_max_rad < core::f64::consts::FRAC_PI_2)
        {
            return Err(CalibrationError::Setting("beta_max_rad"));
        }
        Ok(())
    }
}

/// Run the calibration experiment on the car `params` and fit the hyperbola (module doc).
///
/// # Errors
/// [`CalibrationError`] for invalid parameters or settings, a speed at which no steering angle
/// gives a steady turn, or too few points to fit.
pub fn calibrate(
    params: &DynamicParams,
    settings: &CalibrationSettings,
) -> Result<CalibrationResult, CalibrationError> {
    params.validate()?;
    settings.validate(params)?;
    let mut points = Vec::with_capacity(settings.speeds_mps.len());
    let mut runs = 0;
    for &u in &settings.speeds_mps {
        points.push(tightest_steady_arc(params, settings, u, &mut runs)?);
    }
    let speeds: Vec<f64> = points.iter().map(|p| p.speed_mps).collect();
    let kappas: Vec<f64> = points.iter().map(|p| p.kappa_radpm).collect();
    let fit = fit_hyperbola(&speeds, &kappas, params.speed_max_mps)?;
    let mut sum_sq = 0.0;
    let mut max_abs: f64 = 0.0;
    for p in &mut points {
        p.fitted_speed_mps = fit.u_max(p.kappa_radpm);
        p.residual_mps = p.fitted_speed_mps - p.speed_mps;
        sum_sq += p.residual_mps * p.residual_mps;
        max_abs = max_abs.max(p.residual_mps.abs());
    }
    let rms_residual_mps = (sum_sq / points.len() as f64).sqrt();
    Ok(CalibrationResult {
        steer_rad: params.steer_max_rad,
        points,
        fit,
        rms_residual_mps,
        max_abs_residual_mps: max_abs,
        runs,
    })
}

/// The calibration of the default car with the default settings, computed once per process.
///
/// # Errors
/// The [`CalibrationError`] of that run (none is expected for the defaults).
pub fn default_calibration() -> Result<&'static CalibrationResult, CalibrationError> {
    static CACHE: OnceLock<Result<CalibrationResult, CalibrationError>> = OnceLock::new();
    CACHE
        .get_or_init(|| calibrate(&DynamicParams::default(), &CalibrationSettings::default()))
        .as_ref()
        .map_err(Clone::clone)
}

/// The fitted curvature speed limit of the default car ([`default_calibration`]'s fit).
///
/// # Errors
/// As [`default_calibration`].
pub fn default_hyperbola() -> Result<HyperbolaLimit, CalibrationError> {
    default_calibration().map(|r| r.fit)
}

/// Fit `u = u0 + c / (|κ| − κ0)` to measured speeds `speeds_mps[i]` at curvatures
/// `kappas_radpm[i]`, least squares in speed, with `κ0 < min |κ|`, `c > 0`, and, when `κ0 < 0`
/// (the limit is then finite on a straight), `u_max(0) = u0 − c / κ0 ≥ straight_speed_min_mps`
/// (module doc). `κ0` is searched over `min |κ| − κ0 ∈ [1e-6 min |κ|, min |κ| + 50 rad/m]`,
/// log-spaced, then refined by golden section.
///
/// # Errors
/// [`CalibrationError::TooFewPoints`] with fewer than 3 distinct finite points (or slices of
/// different lengths), [`CalibrationError::NoFit`] when no admissible `κ0` gives `c > 0` (speed
/// not falling with curvature).
pub fn fit_hyperbola(
    speeds_mps: &[f64],
    kappas_radpm: &[f64],
    straight_speed_min_mps: f64,
) -> Result<HyperbolaLimit, CalibrationError> {
    let finite = speeds_mps.iter().chain(kappas_radpm).all(|x| x.is_finite());
    let mut distinct: Vec<f64> = kappas_radpm.iter().map(|k| k.abs()).collect();
    distinct.sort_by(f64::total_cmp);
    distinct.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * b.abs().max(1.0));
    if speeds_mps.len() != kappas_radpm.len() || !finite || distinct.len() < 3 {
        return Err(CalibrationError::TooFewPoints(distinct.len().min(speeds_mps.len())));
    }
    let kappa_min = distinct[0];
    if kappa_min <= 0.0 {
        return Err(CalibrationError::NoFit);
    }
    // Best (u0, c) and its cost for κ0 = κ_min − exp(s) (None when inadmissible).
    let solve = |log_d: f64| linear_fit(speeds_mps, kappas_radpm, kappa_min - log_d.exp(), straight_speed_min_mps);
    const GRID: usize = 600;
    let (s_lo, s_hi) = ((1e-6 * kappa_min).ln(), (kappa_min + 50.0).ln());
    let at = |i: usize| s_lo + (s_hi - s_lo) * i as f64 / GRID as f64;
    let mut best: Option<(usize, f64, HyperbolaLimit)> = None;
    for i in 0..=GRID {
        if let Some((cost, fit)) = solve(at(i))
            && best.is_none_or(|(_, c, _)| cost < c)
        {
            best = Some((i, cost, fit));
        }
    }
    let Some((i_best, cost_best, mut fit_best)) = best else {
        return Err(CalibrationError::NoFit);
    };
    // Golden-section refinement between the grid neighbours of the best grid point.
    let (mut lo, mut hi) = (at(i_best.saturating_sub(1)), at((i_best + 1).min(GRID)));
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    let cost_at = |s: f64| solve(s).map_or(f64::INFINITY, |(c, _)| c);
    let (mut a, mut b) = (hi - phi * (hi - lo), lo + phi * (hi - lo));
    let (mut fa, mut fb) = (cost_at(a), cost_at(b));
    for _ in 0..60 {
        if fa < fb {
            hi = b;
            b = a;
            fb = fa;
            a = hi - phi * (hi - lo);
            fa = cost_at(a);
        } else {
            lo = a;
            a = b;
            fa = fb;
            b = lo + phi * (hi - lo);
            fb = cost_at(b);
        }
    }
    if let Some((cost, fit)) = solve(0.5 * (lo + hi))
        && cost < cost_best
    {
        fit_best = fit;
    }
    Ok(fit_best)
}

/// The least-squares `(u0, c)` of `u = u0 + c z`, `z = 1 / (|κ| − κ0)`, for a given `κ0`, and its
/// cost (the sum of squared speed errors); `None` when it is not admissible (`c <= 0`, a
/// singular system, or a finite straight-line limit below `straight_speed_min_mps`).
fn linear_fit(
    speeds_mps: &[f64],
    kappas_radpm: &[f64],
    kappa0: f64,
    straight_speed_min_mps: f64,
) -> Option<(f64, HyperbolaLimit)> {
    let n = speeds_mps.len() as f64;
    let (mut sz, mut szz, mut su, mut szu) = (0.0, 0.0, 0.0, 0.0);
    for (&u, &k) in speeds_mps.iter().zip(kappas_radpm) {
        let z = 1.0 / (k.abs() - kappa0);
        sz += z;
        szz += z * z;
        su += u;
        szu += z * u;
    }
    let det = n * szz - sz * sz;
    if !(det.is_finite() && det > 0.0) {
        return None;
    }
    let c = (n * szu - sz * su) / det;
    let u0 = (su - c * sz) / n;
    if !(c.is_finite() && c > 0.0 && u0.is_finite()) {
        return None;
    }
    if kappa0 < 0.0 && u0 - c / kappa0 < straight_speed_min_mps {
        return None;
    }
    let cost = speeds_mps
        .iter()
        .zip(kappas_radpm)
        .map(|(&u, &k)| {
            let e = u0 + c / (k.abs() - kappa0) - u;
            e * e
        })
        .sum::<f64>();
    Some((cost, HyperbolaLimit { u0_mps: u0, kappa0_radpm: kappa0, c }))
}

/// The tightest steady arc at commanded speed `u_cmd`: full lock if that run is steady, else the
/// steady run of largest steering angle found by bisection on `(0, δ_max)` (module doc).
fn tightest_steady_arc(
    params: &DynamicParams,
    settings: &CalibrationSettings,
    u_cmd: f64,
    runs: &mut usize,
) -> Result<CalibrationPoint, CalibrationError> {
    *runs += 1;
    if let Some(p) = steady_run(params, settings, u_cmd, params.steer_max_rad)? {
        return Ok(CalibrationPoint { full_lock: true, ..p });
    }
    let (mut lo, mut hi) = (0.0, params.steer_max_rad);
    let mut best = None;
    for _ in 0..settings.bisection_iterations {
        let mid = 0.5 * (lo + hi);
        *runs += 1;
        match steady_run(params, settings, u_cmd, mid)? {
            Some(p) => {
                lo = mid;
                best = Some(p);
            }
            None => hi = mid,
        }
    }
    best.ok_or(CalibrationError::NotSteady { speed_mps: u_cmd })
}

/// One run at commanded speed `u_cmd` and steering angle `steer_rad`; `None` when it is not
/// steady by the criterion of the module doc (the run stops at the first violation).
fn steady_run(
    params: &DynamicParams,
    settings: &CalibrationSettings,
    u_cmd: f64,
    steer_rad: f64,
) -> Result<Option<CalibrationPoint>, CalibrationError> {
    let mut plant = DynamicPlant::new(*params)?;
    plant.reset(&State { x_m: 0.0, y_m: 0.0, theta_rad: 0.0, v_mps: u_cmd });
    let command = Command { speed_mps: u_cmd, steer_rad, accel_mps2: 0.0, mode: DriveMode::Drive };
    let dt = settings.dt_s;
    let settle_steps = (settings.settle_s / dt).round().max(1.0) as usize;
    let measure_steps = (settings.measure_s / dt).round().max(3.0) as usize;
    // Holding: finite, the rear axle moving forward, |β| within the bound, at every step.
    let holding = |p: &DynamicPlant| {
        let x = p.dynamic_state();
        x.is_finite() && p.rear_forward_speed_mps() > 0.0 && x.beta_rad.abs() <= settings.beta_max_rad
    };
    for _ in 0..settle_steps {
        plant.advance(&command, dt);
        if !holding(&plant) {
            return Ok(None);
        }
    }
    let mut sum = Averages::default();
    let mut circle = CircleFit::new(plant.state());
    let beta_start = plant.dynamic_state().beta_rad;
    for _ in 0..measure_steps {
        plant.advance(&command, dt);
        if !holding(&plant) {
            return Ok(None);
        }
        let x = plant.dynamic_state();
        let forward = plant.rear_forward_speed_mps();
        let lateral = plant.rear_lateral_speed_mps();
        let speed = forward.hypot(lateral);
        let kappa = x.r_radps / speed;
        sum.add(speed, forward, kappa, x.r_radps, x.beta_rad, lateral.atan2(forward));
        sum.cg_speed += x.v_mps;
        let s = plant.state();
        circle.add(s.x_m, s.y_m);
    }
    let n = measure_steps as f64;
    let kappa = sum.kappa / n;
    let speed = sum.speed / n;
    let yaw_rate = sum.yaw_rate / n;
    let cg_speed = sum.cg_speed / n;
    let circle_fit_radius_m = circle.radius_m();
    let spread = sum.kappa_max - sum.kappa_min;
    let slip_drift = (plant.dynamic_state().beta_rad - beta_start) / (n * dt);
    // Steady: turning the way it is steered, the two radii agreeing, κ nearly constant.
    let steady = kappa.is_finite()
        && kappa > 0.0
        && (circle_fit_radius_m * kappa - 1.0).abs() <= settings.radius_tolerance
        && spread <= settings.kappa_spread_tolerance * kappa
        && slip_drift.abs() <= settings.slip_drift_max_radps;
    if !steady {
        return Ok(None);
    }
    Ok(Some(CalibrationPoint {
        command_speed_mps: u_cmd,
        steer_rad,
        full_lock: false,
        speed_mps: speed,
        forward_speed_mps: sum.forward / n,
        cg_speed_mps: cg_speed,
        kappa_radpm: kappa,
        radius_m: 1.0 / kappa,
        circle_fit_radius_m,
        yaw_rate_radps: yaw_rate,
        slip_angle_rad: sum.beta / n,
        rear_slip_angle_rad: sum.rear_slip / n,
        lateral_accel_mps2: speed * speed * kappa,
        cg_lateral_accel_mps2: cg_speed * yaw_rate,
        kappa_spread_radpm: spread,
        slip_drift_radps: slip_drift,
        friction_speed_mps: FrictionLimit { mu: params.mu }.u_max(kappa),
        fitted_speed_mps: f64::NAN,
        residual_mps: f64::NAN,
    }))
}

/// Running sums over the measurement window.
struct Averages {
    speed: f64,
    cg_speed: f64,
    forward: f64,
    kappa: f64,
    yaw_rate: f64,
    beta: f64,
    rear_slip: f64,
    kappa_min: f64,
    kappa_max: f64,
}

impl Default for Averages {
    fn default() -> Self {
        Self {
            speed: 0.0,
            cg_speed: 0.0,
            forward: 0.0,
            kappa: 0.0,
            yaw_rate: 0.0,
            beta: 0.0,
            rear_slip: 0.0,
            kappa_min: f64::INFINITY,
            kappa_max: f64::NEG_INFINITY,
        }
    }
}

impl Averages {
    fn add(&mut self, speed: f64, forward: f64, kappa: f64, yaw_rate: f64, beta: f64, rear_slip: f64) {
        self.speed += speed;
        self.forward += forward;
        self.kappa += kappa;
        self.yaw_rate += yaw_rate;
        self.beta += beta;
        self.rear_slip += rear_slip;
        self.kappa_min = self.kappa_min.min(kappa);
        self.kappa_max = self.kappa_max.max(kappa);
    }
}

/// Kåsa circle fit: least squares of `x² + y² + D x + E y + F = 0` over the points, accumulated
/// as sums relative to the first point (for conditioning).
struct CircleFit {
    origin: (f64, f64),
    n: f64,
    sx: f64,
    sy: f64,
    sxx: f64,
    sxy: f64,
    syy: f64,
    sxz: f64,
    syz: f64,
    sz: f64,
}

impl CircleFit {
    fn new(origin: State) -> Self {
        Self {
            origin: (origin.x_m, origin.y_m),
            n: 0.0,
            sx: 0.0,
            sy: 0.0,
            sxx: 0.0,
            sxy: 0.0,
            syy: 0.0,
            sxz: 0.0,
            syz: 0.0,
            sz: 0.0,
        }
    }

    fn add(&mut self, x: f64, y: f64) {
        let (x, y) = (x - self.origin.0, y - self.origin.1);
        let z = x * x + y * y;
        self.n += 1.0;
        self.sx += x;
        self.sy += y;
        self.sxx += x * x;
        self.sxy += x * y;
        self.syy += y * y;
        self.sxz += x * z;
        self.syz += y * z;
        self.sz += z;
    }

    /// Fitted radius, m (NaN when the points are degenerate, e.g. collinear).
    fn radius_m(&self) -> f64 {
        // Normal equations M [D, E, F]ᵀ = −[Σxz, Σyz, Σz], solved by Cramer's rule.
        let m = [[self.sxx, self.sxy, self.sx], [self.sxy, self.syy, self.sy], [self.sx, self.sy, self.n]];
        let rhs = [-self.sxz, -self.syz, -self.sz];
        let det3 = |a: &[[f64; 3]; 3]| {
            a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
                + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
        };
        let det = det3(&m);
        if !(det.is_finite() && det.abs() > 0.0) {
            return f64::NAN;
        }
        let column = |j: usize| {
            let mut a = m;
            for (row, r) in a.iter_mut().zip(rhs) {
                row[j] = r;
            }
            det3(&a) / det
        };
        let (d, e, f) = (column(0), column(1), column(2));
        (0.25 * (d * d + e * e) - f).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_an_exact_hyperbola() {
        let truth = HyperbolaLimit { u0_mps: -3.0, kappa0_radpm: 0.3, c: 2.5 };
        let kappas: Vec<f64> = (0..10).map(|i| 0.5 + 0.08 * i as f64).collect();
        let speeds: Vec<f64> = kappas.iter().map(|&k| truth.u0_mps + truth.c / (k - truth.kappa0_radpm)).collect();
        let fit = fit_hyperbola(&speeds, &kappas, 20.0).unwrap();
        assert!((fit.kappa0_radpm - 0.3).abs() < 1e-4, "{fit:?}");
        assert!((fit.u0_mps + 3.0).abs() < 1e-3, "{fit:?}");
        assert!((fit.c - 2.5).abs() < 1e-3, "{fit:?}");
    }

    #[test]
    fn fit_rejects_too_few_or_rising_points() {
        assert_eq!(fit_hyperbola(&[1.0, 2.0], &[1.0, 0.5], 20.0), Err(CalibrationError::TooFewPoints(2)));
        assert_eq!(fit_hyperbola(&[1.0, 2.0, 3.0], &[0.5, 0.6, 0.7], 20.0), Err(CalibrationError::NoFit));
    }

    #[test]
    fn circle_fit_measures_a_known_radius() {
        let mut c = CircleFit::new(State { x_m: 3.0, y_m: -1.0, ..State::default() });
        for i in 0..100 {
            let t = 0.02 * i as f64;
            c.add(3.0 + 2.0 * t.sin(), 1.0 - 2.0 * t.cos());
        }
        assert!((c.radius_m() - 2.0).abs() < 1e-9);
    }

    #[test]
    fn full_lock_is_steady_at_low_speed_and_spins_at_high_speed() {
        let p = DynamicParams::default();
        let s = CalibrationSettings::default();
        let slow = steady_run(&p, &s, 1.0, p.steer_max_rad).unwrap().unwrap();
        assert!((slow.kappa_radpm * p.wheelbase_m() / p.steer_max_rad - 1.0).abs() < 0.02, "{slow:?}");
        assert_eq!(steady_run(&p, &s, 6.0, p.steer_max_rad).unwrap(), None);
    }

    #[test]
    fn the_bisection_stops_at_the_steady_limit() {
        let p = DynamicParams::default();
        let s = CalibrationSettings::default();
        let mut runs = 0;
        let point = tightest_steady_arc(&p, &s, 6.0, &mut runs).unwrap();
        assert_eq!(runs, 1 + s.bisection_iterations as usize);
        assert!(!point.full_lock && point.steer_rad < p.steer_max_rad, "{point:?}");
        // One bracket width further is not steady: the point is the limit to δ_max / 2¹⁴.
        let width = p.steer_max_rad / f64::from(1u32 << s.bisection_iterations);
        assert_eq!(steady_run(&p, &s, 6.0, point.steer_rad + width).unwrap(), None);
        let mu_g = p.mu * 9.81;
        assert!((point.cg_lateral_accel_mps2 / mu_g - 1.0).abs() < 1e-3, "{point:?}");
    }

    #[test]
    fn settings_validation_names_the_bad_field() {
        let p = DynamicParams::default();
        assert_eq!(CalibrationSettings::default().validate(&p), Ok(()));
        let s = CalibrationSettings { speeds_mps: vec![1.0, 30.0], ..Default::default() };
        assert_eq!(s.validate(&p), Err(CalibrationError::Setting("speeds_mps")));
        let s = CalibrationSettings { dt_s: 0.1, ..Default::default() };
        assert_eq!(s.validate(&p), Err(CalibrationError::Setting("dt_s")));
        let s = CalibrationSettings { bisection_iterations: 0, ..Default::default() };
        assert_eq!(s.validate(&p), Err(CalibrationError::Setting("bisection_iterations")));
        let s = CalibrationSettings { beta_max_rad: 2.0, ..Default::default() };
        assert_eq!(s.validate(&p), Err(CalibrationError::Setting("beta_max_rad")));
        let s = CalibrationSettings { slip_drift_max_radps: 0.0, ..Default::default() };
        assert_eq!(s.validate(&p), Err(CalibrationError::Setting("slip_drift_max_radps")));
        let s = CalibrationSettings { speeds_mps: vec![1.0, 2.0], ..Default::default() };
        assert_eq!(calibrate(&p, &s), Err(CalibrationError::TooFewPoints(2)));
        let s: CalibrationSettings = serde_json::from_str(r#"{"bisection_iterations": 12}"#).unwrap();
        assert_eq!(s, CalibrationSettings { bisection_iterations: 12, ..Default::default() });
    }
}
