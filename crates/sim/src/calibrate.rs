//! The paper's calibration experiment (SPEC section 3), run on the [`DynamicPlant`].
//!
//! The paper drove its real car at full steering lock at several speeds, measured the radius of
//! each arc and fitted a hyperbola to the (speed, curvature) pairs; the fit is the curvature speed
//! limit `u_max(κ)` of the feasible time law. [`calibrate`] repeats that in simulation:
//!
//! 1. For each speed `u` of [`CalibrationSettings::speeds_mps`], place the car's rear axle at the
//!    origin moving straight at `u`, and command `u` with the steering at full lock `δ_max`.
//! 2. After `settle_s` (steering at the lock, yaw and slip transients gone) average over
//!    `measure_s`, every integration step, the rear axle's path speed `|v_P|` (the speed the
//!    reference trajectory prescribes; `v_P` has the forward part `v cos β` and the lateral part
//!    `v sin β − r lr`), the yaw rate `r`, and the curvature of the rear-axle path `κ = r / |v_P|`
//!    (on a steady circle every body point turns at `r`). A least-squares (Kåsa) circle fit to the
//!    rear-axle positions over the same window gives an independent radius as a check.
//! 3. Fit `u_max(κ) = u0 + c / (|κ| − κ0)` ([`HyperbolaLimit`]) by least squares in speed: for a
//!    fixed `κ0` the model is linear in `(u0, c)`, so `κ0` is searched over `[0, κ_min)` (a grid,
//!    then golden-section refinement) with `(u0, c)` solved in closed form, keeping only `c > 0`.
//!    `κ0 ≥ 0` and `c > 0` make the fit non-increasing in `|κ|`, as the time law requires.
//!
//! # What the default car gives
//!
//! Default [`DynamicParams`] (f1tenth_gym), speeds 1..=12 m/s, full lock 0.4189 rad (path speed
//! `|v_P|` of the rear axle, which exceeds the commanded forward speed when the rear slides):
//!
//! ```text
//! cmd m/s  |v_P| m/s  κ rad/m  R m    β rad   u²κ m/s²  fit m/s  resid m/s
//!   1       1.008     1.2806   0.781   0.192    1.3      1.333    +0.33
//!   2       2.047     1.2284   0.814   0.118    5.2      1.968    −0.08
//!   3       3.139     1.1522   0.868   0.003   11.3      2.930    −0.21
//!   4       4.287     1.0635   0.940  −0.143   19.6      4.110    −0.18
//!   6       6.691     0.8845   1.131  −0.484   39.6      6.707    +0.02
//!   8       9.085     0.7308   1.369  −0.832   60.3      9.201    +0.12
//!  10      11.350     0.6073   1.647  −1.145   78.2     11.412    +0.06
//!  12      13.477     0.5084   1.967  −1.408   92.4     13.334    −0.14
//! fit: u0 = −38.78 m/s, κ0 = −2.072 rad/m, c = 134.5; rms 0.14 m/s, max 0.33 m/s (at 1 m/s)
//! ```
//!
//! Two caveats, both from the model of SPEC 2b rather than from the fit:
//!
//! - **No friction saturation.** The *linear* tyres (as in the f1tenth_gym) only understeer: the
//!   lateral acceleration `u² κ` at full lock reaches 92 m/s² at 12 m/s, against `μ g ≈ 10.3
//!   m/s²` (reached at about 3 m/s), with CG slip angles beyond 1 rad. The calibrated `u_max` is
//!   therefore far above the friction-circle bound `sqrt(μ g / |κ|)`
//!   ([`kfc_trajectory::FrictionLimit`]): 10.7 against 3.9 m/s at κ = 0.667 rad/m. A saturating
//!   tyre model would be needed for the paper's "friction limit".
//! - **The shape.** The measured `u(κ)` is nearly a straight line (its end at 1 m/s is steeper),
//!   so the best hyperbola has `κ0 < 0` (finite `u_max(0) = 26 m/s`, above the car's 20 m/s, so
//!   straights are not limited) and `u0 < 0`: `u_max` reaches 0 at `κ0 + c / (−u0) = 1.39
//!   rad/m`, just beyond the full-lock curvature (1.348 rad/m kinematic, 1.28 measured). A path
//!   tighter than that cannot be driven at any speed; Monza's centre line has one bend of
//!   κ = 1.50 rad/m, so `Trajectory::feasible` with this fit rejects it (limit 0 m/s there) unless
//!   the limit is floored at `u_min` (see the tests). With `κ0 ≥ 0` imposed the best fit had
//!   1.9 m/s rms (12 points), a poor fit.
//!
//! Reproduce the table with
//! `cargo test -p kfc-sim --test calibration prints_the_calibration_table -- --nocapture`.

use std::sync::OnceLock;

use kfc_core::{Command, DriveMode, State};
use kfc_trajectory::{CurvatureSpeedLimit, HyperbolaLimit};
use thiserror::Error;

use crate::SimPlant;
use crate::dynamic::{DynamicParams, DynamicParamsError, DynamicPlant};

/// Settings of the calibration experiment.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CalibrationSettings {
    /// Commanded (rear-axle forward) speeds of the full-lock runs, m/s (default 1, 2, …, 12; at
    /// least 3 distinct values, each in `(0, v_max]`).
    pub speeds_mps: Vec<f64>,
    /// Time from the start of each run to the start of the measurement, s (default 2.0; > 0).
    pub settle_s: f64,
    /// Length of the measurement window, s (default 1.0; > 0).
    pub measure_s: f64,
    /// Integration step, s (default 0.001, the runner's substep; in `(0, 0.01]`).
    pub dt_s: f64,
}

impl Default for CalibrationSettings {
    fn default() -> Self {
        Self { speeds_mps: (1..=12).map(f64::from).collect(), settle_s: 2.0, measure_s: 1.0, dt_s: 0.001 }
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
    /// The run at this commanded speed did not give a finite, turning steady state.
    #[error("the full-lock run at {speed_mps} m/s did not reach a steady turn")]
    NotSteady {
        /// Commanded speed of the failed run, m/s.
        speed_mps: f64,
    },
    /// Fewer than 3 distinct curvatures to fit 3 parameters.
    #[error("need at least 3 distinct measured points to fit a hyperbola, got {0}")]
    TooFewPoints(usize),
    /// No hyperbola with `κ0 ≥ 0` and `c > 0` (non-increasing) fits the points.
    #[error("no non-increasing hyperbola fits the measured points")]
    NoFit,
}

/// One full-lock run at steady state (averages over the measurement window).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct CalibrationPoint {
    /// Commanded rear-axle forward speed, m/s.
    pub command_speed_mps: f64,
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
    /// Lateral acceleration of the rear axle `|v_P|² κ`, m/s².
    pub lateral_accel_mps2: f64,
    /// Largest minus smallest instantaneous `κ` over the window, rad/m (how steady the turn was).
    pub kappa_spread_radpm: f64,
    /// The fit's `u_max(κ)` at this point, m/s.
    pub fitted_speed_mps: f64,
    /// `fitted_speed_mps − speed_mps`, m/s.
    pub residual_mps: f64,
}

/// Outcome of [`calibrate`]: the measured points and the fitted hyperbola.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CalibrationResult {
    /// Steering angle of every run (the car's full lock), rad.
    pub steer_rad: f64,
    /// The measured points, in the order of the settings' speeds.
    pub points: Vec<CalibrationPoint>,
    /// The fitted `u_max(κ) = u0 + c / (|κ| − κ0)`.
    pub fit: HyperbolaLimit,
    /// RMS over the points of `u_max(κ_i) − u_i`, m/s.
    pub rms_residual_mps: f64,
    /// Largest `|u_max(κ_i) − u_i|`, m/s.
    pub max_abs_residual_mps: f64,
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
        if !(self.settle_s.is_finite() && self.settle_s > 0.0) {
            return Err(CalibrationError::Setting("settle_s"));
        }
        if !(self.measure_s.is_finite() && self.measure_s > 0.0) {
            return Err(CalibrationError::Setting("measure_s"));
        }
        if !(self.dt_s.is_finite() && self.dt_s > 0.0 && self.dt_s <= 0.01) {
            return Err(CalibrationError::Setting("dt_s"));
        }
        Ok(())
    }
}

/// Run the calibration experiment on the car `params` and fit the hyperbola (module doc).
///
/// # Errors
/// [`CalibrationError`] for invalid parameters or settings, a run that does not settle, or too few
/// points to fit.
pub fn calibrate(
    params: &DynamicParams,
    settings: &CalibrationSettings,
) -> Result<CalibrationResult, CalibrationError> {
    params.validate()?;
    settings.validate(params)?;
    let mut points = Vec::with_capacity(settings.speeds_mps.len());
    for &u in &settings.speeds_mps {
        points.push(full_lock_run(params, settings, u)?);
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
    let solve = |log_d: f64| -> Option<(f64, HyperbolaLimit)> {
        let kappa0 = kappa_min - log_d.exp();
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
    };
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

/// One full-lock run at commanded speed `u_cmd`, measured at steady state.
fn full_lock_run(
    params: &DynamicParams,
    settings: &CalibrationSettings,
    u_cmd: f64,
) -> Result<CalibrationPoint, CalibrationError> {
    let not_steady = CalibrationError::NotSteady { speed_mps: u_cmd };
    let mut plant = DynamicPlant::new(*params)?;
    plant.reset(&State { x_m: 0.0, y_m: 0.0, theta_rad: 0.0, v_mps: u_cmd });
    let command =
        Command { speed_mps: u_cmd, steer_rad: params.steer_max_rad, accel_mps2: 0.0, mode: DriveMode::Drive };
    let dt = settings.dt_s;
    let settle_steps = (settings.settle_s / dt).round().max(1.0) as usize;
    let measure_steps = (settings.measure_s / dt).round().max(3.0) as usize;
    for _ in 0..settle_steps {
        plant.advance(&command, dt);
    }
    let mut sum = Averages::default();
    let mut circle = CircleFit::new(plant.state());
    for _ in 0..measure_steps {
        plant.advance(&command, dt);
        let x = plant.dynamic_state();
        let forward = plant.rear_forward_speed_mps();
        let lateral = plant.rear_lateral_speed_mps();
        let speed = forward.hypot(lateral);
        if !(x.is_finite() && speed > 0.0) {
            return Err(not_steady);
        }
        let kappa = x.r_radps / speed;
        sum.add(speed, forward, kappa, x.r_radps, x.beta_rad, lateral.atan2(forward));
        sum.cg_speed += x.v_mps;
        let s = plant.state();
        circle.add(s.x_m, s.y_m);
    }
    let n = measure_steps as f64;
    let kappa = sum.kappa / n;
    let speed = sum.speed / n;
    if !(kappa.is_finite() && kappa.abs() > 0.0) {
        return Err(not_steady);
    }
    Ok(CalibrationPoint {
        command_speed_mps: u_cmd,
        speed_mps: speed,
        forward_speed_mps: sum.forward / n,
        cg_speed_mps: sum.cg_speed / n,
        kappa_radpm: kappa,
        radius_m: 1.0 / kappa,
        circle_fit_radius_m: circle.radius_m(),
        yaw_rate_radps: sum.yaw_rate / n,
        slip_angle_rad: sum.beta / n,
        rear_slip_angle_rad: sum.rear_slip / n,
        lateral_accel_mps2: speed * speed * kappa,
        kappa_spread_radpm: sum.kappa_max - sum.kappa_min,
        fitted_speed_mps: f64::NAN,
        residual_mps: f64::NAN,
    })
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
    fn settings_validation_names_the_bad_field() {
        let p = DynamicParams::default();
        assert_eq!(CalibrationSettings::default().validate(&p), Ok(()));
        let s = CalibrationSettings { speeds_mps: vec![1.0, 30.0], ..Default::default() };
        assert_eq!(s.validate(&p), Err(CalibrationError::Setting("speeds_mps")));
        let s = CalibrationSettings { dt_s: 0.1, ..Default::default() };
        assert_eq!(s.validate(&p), Err(CalibrationError::Setting("dt_s")));
        let s = CalibrationSettings { speeds_mps: vec![2.0, 4.0], ..Default::default() };
        assert_eq!(calibrate(&p, &s), Err(CalibrationError::TooFewPoints(2)));
    }
}
