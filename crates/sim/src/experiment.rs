//! One experiment cell: a track, a trajectory kind and speed, a controller and a plant, run
//! several times with different seeds and summarized as mean and standard deviation.

use kfc_core::{Controller, Kfc, Params};
use std::path::{Path, PathBuf};

use kfc_trajectory::{
    CurvatureSpeedLimit, FeasibleSettings, FrictionLimit, HyperbolaLimit, Kind, Samples, Scaled, Track, Trajectory,
};
use serde::{Deserialize, Serialize};

use crate::dynamic::{DynamicParams, DynamicPlant};
use crate::metrics::{self, RunMetrics};
use crate::noise::NoiseSettings;
use crate::runner::{RunSettings, Start};
use crate::{KinematicPlant, SimError, SimPlant};

/// Which controller drives.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// The Kinematic Flat Controller of SPEC section 4 (`kfc-core`).
    Kfc,
    /// The kinematic NMPC baseline of SPEC section 5 (`kfc-nmpc`).
    Nmpc,
    /// The path-frame flatness controller for racing speed (`kfc_core::PathKfc`).
    KfcPath,
    /// The NMPC with `kfc-path` as a safety net in the same tick (`kfc_core::Fallback`).
    NmpcFallback,
}

impl ControllerKind {
    /// Every controller, in table order.
    pub const ALL: [Self; 4] = [Self::Kfc, Self::Nmpc, Self::KfcPath, Self::NmpcFallback];

    /// Lower-case name, as on the command line and in JSON.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Kfc => "kfc",
            Self::Nmpc => "nmpc",
            Self::KfcPath => "kfc-path",
            Self::NmpcFallback => "nmpc-fallback",
        }
    }

    /// Name as the paper's tables write it.
    pub fn paper_name(&self) -> &'static str {
        match self {
            Self::Kfc => "KFC",
            Self::Nmpc => "NMPC",
            Self::KfcPath => "KFC-PATH",
            Self::NmpcFallback => "NMPC-FALLBACK",
        }
    }
}

impl std::str::FromStr for ControllerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL.into_iter().find(|c| c.as_str().eq_ignore_ascii_case(s)).ok_or_else(|| {
            let names: Vec<&str> = Self::ALL.iter().map(|c| c.as_str()).collect();
            format!("unknown controller `{s}` (one of {})", names.join(", "))
        })
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Which simulated car.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PlantKind {
    /// The controllers' own kinematic bicycle: no model mismatch.
    Kinematic,
    /// The dynamic single-track model with tyres, load transfer and actuator limits.
    Dynamic,
}

impl PlantKind {
    /// Lower-case name.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Kinematic => "kinematic",
            Self::Dynamic => "dynamic",
        }
    }

    /// Default measurement noise under `sensing`. [`Sensing::Default`]: none on the ideal plant,
    /// an estimator's on the "real car". [`Sensing::Realistic`]: a real car's localisation
    /// ([`NoiseSettings::REALISTIC`]) on both plants: asking for it is asking to see the
    /// controller's answer to it, on the kinematic plant too (the noise without the model
    /// mismatch).
    pub fn default_noise(&self, sensing: Sensing) -> NoiseSettings {
        match (sensing, self) {
            (Sensing::Default, Self::Kinematic) => NoiseSettings::NONE,
            (Sensing::Default, Self::Dynamic) => NoiseSettings::ESTIMATOR,
            (Sensing::Realistic, _) => NoiseSettings::REALISTIC,
        }
    }

    /// `kfc-path`'s car model for this plant. The dynamic plant is the car its defaults describe
    /// (tyres, a speed and a steering loop); the kinematic plant has neither: no slip, no
    /// understeer, the commanded speed at once, and no latency but the run's actuator delay.
    pub fn kfc_path_model(&self, settings: kfc_core::PathSettings, run: &RunSettings) -> kfc_core::PathSettings {
        match self {
            Self::Dynamic => settings,
            Self::Kinematic => kfc_core::PathSettings {
                rear_slip_radpmps2: 0.0,
                understeer_radpmps2: 0.0,
                speed_lead_up_s: 0.0,
                speed_lead_down_s: 0.0,
                delay_s: f64::from(run.delay_steps) / run.rate_hz,
                ..settings
            },
        }
    }

    /// Default actuator delay in control periods under `sensing`. [`Sensing::Default`]: none on
    /// the ideal plant, one period (10 ms at 100 Hz, a ROS-style pipeline) on the "real car".
    /// [`Sensing::Realistic`]: three periods (30 ms: a lidar scan at 40 Hz, the particle
    /// filter's update and the motor controller's command latency) on both plants.
    pub fn default_delay_steps(&self, sensing: Sensing) -> u32 {
        match (sensing, self) {
            (Sensing::Default, Self::Kinematic) => 0,
            (Sensing::Default, Self::Dynamic) => 1,
            (Sensing::Realistic, _) => 3,
        }
    }
}

impl std::str::FromStr for PlantKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "kinematic" => Ok(Self::Kinematic),
            "dynamic" => Ok(Self::Dynamic),
            other => Err(format!("unknown plant `{other}` (kinematic or dynamic)")),
        }
    }
}

impl std::fmt::Display for PlantKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// How the car is measured: the preset of measurement noise and actuator delay a run takes
/// unless `noise` / `delay_steps` are given explicitly.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Sensing {
    /// The plant's own defaults: noiseless and undelayed on the kinematic plant; on the dynamic
    /// plant [`NoiseSettings::ESTIMATOR`] and one period of delay.
    #[default]
    Default,
    /// A real car's localisation on either plant: [`NoiseSettings::REALISTIC`] (white noise and
    /// a slowly wandering position bias) and three periods of delay.
    Realistic,
}

impl Sensing {
    /// Every preset.
    pub const ALL: [Self; 2] = [Self::Default, Self::Realistic];

    /// Lower-case name, as on the command line and in JSON.
    pub fn as_str(&self) -> &'static str {
        match self {
            Self::Default => "default",
            Self::Realistic => "realistic",
        }
    }
}

impl std::str::FromStr for Sensing {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|k| k.as_str().eq_ignore_ascii_case(s))
            .ok_or_else(|| format!("unknown sensing `{s}` (default or realistic)"))
    }
}

impl std::fmt::Display for Sensing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A top-level [`SimConfig`] field out of range.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// `plant_mu_scale` outside (0, 2].
    #[error("plant_mu_scale must be finite and in (0, 2], got {0}")]
    PlantMuScale(f64),
    /// A cell's `runs` outside 1 to [`MAX_RUNS`].
    #[error("runs = {0} is out of range: 1 to {MAX_RUNS} runs of a cell (each a closed-loop lap or more)")]
    Runs(u32),
}

/// Most runs of one cell: 10 000 laps are hours of simulation, far beyond the 5 to 20 runs a
/// table's mean and standard deviation need.
pub const MAX_RUNS: u32 = 10_000;

/// Check a plant friction scale: finite and in (0, 2].
///
/// # Errors
/// [`ConfigError::PlantMuScale`] with the value.
pub fn check_plant_mu_scale(scale: f64) -> Result<f64, ConfigError> {
    if scale.is_finite() && scale > 0.0 && scale <= 2.0 { Ok(scale) } else { Err(ConfigError::PlantMuScale(scale)) }
}

/// Everything that is the same across the cells of an experiment: vehicle, controller tuning,
/// plant and run settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// The dynamic plant's parameters; the controllers' vehicle `Params` derive from them.
    pub vehicle: DynamicParams,
    /// KFC tuning.
    pub kfc: kfc_core::Settings,
    /// NMPC tuning.
    pub nmpc: kfc_nmpc::Settings,
    /// Tuning of the path-frame flatness controller `kfc-path`.
    pub kfc_path: kfc_core::PathSettings,
    /// When `nmpc-fallback` hands over to `kfc-path`.
    pub fallback: kfc_core::FallbackSettings,
    /// Run settings; `noise` and `delay_steps` of `None` take the plant's defaults.
    pub run: RunSettings,
    /// The preset of measurement noise and actuator delay (default [`Sensing::Default`], the
    /// plant's own); `noise` and `delay_steps` win over it.
    pub sensing: Sensing,
    /// Measurement noise override (default: the plant's under `sensing`).
    pub noise: Option<NoiseSettings>,
    /// Actuator delay override in control periods (default: the plant's under `sensing`).
    pub delay_steps: Option<u32>,
    /// Multiplies the friction coefficient μ of the dynamic plant only, dimensionless in (0, 2]
    /// (default 1): the controllers' parameters and the feasible reference's calibrated limit
    /// keep the nominal `vehicle`, as on a track more or less grippy than the one the car was
    /// calibrated on. The kinematic plant has no friction and ignores it.
    pub plant_mu_scale: f64,
    /// Feasible references use this fraction of the curvature speed limit (calibrated on the
    /// dynamic plant, friction on the kinematic one), dimensionless in (0, 1] (default 0.9: at
    /// most 81 % of the lateral acceleration the car can hold, see [`reference()`]).
    pub limit_speed_factor: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            vehicle: DynamicParams::default(),
            kfc: kfc_core::Settings::default(),
            nmpc: kfc_nmpc::Settings::default(),
            kfc_path: kfc_core::PathSettings::default(),
            fallback: kfc_core::FallbackSettings::default(),
            run: RunSettings::default(),
            sensing: Sensing::Default,
            noise: None,
            delay_steps: None,
            plant_mu_scale: 1.0,
            limit_speed_factor: 0.9,
        }
    }
}

impl SimConfig {
    /// Check the top-level fields (the sections validate where they are used).
    ///
    /// # Errors
    /// [`ConfigError`] naming the field and the value.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_plant_mu_scale(self.plant_mu_scale)?;
        Ok(())
    }

    /// The controllers' vehicle parameters.
    pub fn params(&self) -> Params {
        self.vehicle.controller_params()
    }

    /// A fresh controller of `kind`, for the simulator: `nmpc-fallback` judges its NMPC's
    /// steps on [`ModelledTime`](kfc_core::ModelledTime) (from the solver's iterations), so a
    /// run does not depend on the machine's load.
    ///
    /// # Errors
    /// [`SimError::Controller`] or [`SimError::Nmpc`] for invalid settings.
    pub fn controller(&self, kind: ControllerKind) -> Result<Box<dyn Controller + Send>, SimError> {
        self.controller_timed(kind, self.fallback.modelled_time())
    }

    /// A fresh controller of `kind`, for a real-time loop: `nmpc-fallback` judges its NMPC's
    /// steps on the monotonic clock (what `kfc-car` runs).
    ///
    /// # Errors
    /// As [`SimConfig::controller`].
    pub fn controller_on_clock(&self, kind: ControllerKind) -> Result<Box<dyn Controller + Send>, SimError> {
        self.controller_timed(kind, kfc_core::WallTime::new(crate::clock::MonotonicClock::new()))
    }

    fn controller_timed<T: kfc_core::StepTimer + Send + 'static>(
        &self,
        kind: ControllerKind,
        timer: T,
    ) -> Result<Box<dyn Controller + Send>, SimError> {
        Ok(match kind {
            ControllerKind::Kfc => Box::new(Kfc::new(self.params(), self.kfc)?),
            ControllerKind::Nmpc => Box::new(kfc_nmpc::Nmpc::new(self.params(), self.nmpc)?),
            ControllerKind::KfcPath => Box::new(kfc_core::PathKfc::new(self.params(), self.kfc_path)?),
            ControllerKind::NmpcFallback => Box::new(kfc_core::Fallback::new(
                kfc_nmpc::Nmpc::new(self.params(), self.nmpc)?,
                kfc_core::PathKfc::new(self.params(), self.kfc_path)?,
                timer,
                self.fallback,
            )?),
        })
    }

    /// A fresh plant of `kind`; the dynamic plant's μ is the vehicle's times `plant_mu_scale`.
    ///
    /// # Errors
    /// [`SimError::Config`] for a bad `plant_mu_scale`, [`SimError::Vehicle`] for invalid
    /// vehicle parameters.
    pub fn plant(&self, kind: PlantKind) -> Result<Box<dyn SimPlant>, SimError> {
        self.validate()?;
        Ok(match kind {
            PlantKind::Kinematic => Box::new(KinematicPlant::new(self.params())),
            PlantKind::Dynamic => {
                let mu = self.vehicle.mu * self.plant_mu_scale;
                Box::new(DynamicPlant::new(DynamicParams { mu, ..self.vehicle })?)
            }
        })
    }

    /// Run settings for `plant`, with its default noise and delay under `sensing` unless
    /// overridden.
    pub fn run_settings(&self, plant: PlantKind) -> RunSettings {
        RunSettings {
            noise: self.noise.unwrap_or(plant.default_noise(self.sensing)),
            delay_steps: self.delay_steps.unwrap_or(plant.default_delay_steps(self.sensing)),
            ..self.run
        }
    }
}

/// One cell of an experiment grid.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// The paper's table this cell reproduces ("I" to "IV"), if any.
    pub table: Option<String>,
    /// Track name or path, resolved with the tracks directory.
    pub track: String,
    /// Trajectory kind.
    pub kind: Kind,
    /// V_max (feasible) or the average speed (infeasible), m/s.
    pub speed_mps: f64,
    /// Feasible only: a_max, m/s².
    pub a_max_mps2: f64,
    /// Feasible only: u_min, m/s.
    pub u_min_mps: f64,
    /// Controller.
    pub controller: ControllerKind,
    /// Plant.
    pub plant: PlantKind,
    /// Runs (each with its own noise seed).
    pub runs: u32,
    /// Seed of the first run; run `i` uses `seed + i`.
    pub seed: u64,
    /// Start flying or from rest.
    pub start: Start,
    /// NMPC only: horizon N override (default: the configuration's).
    #[serde(default)]
    pub nmpc_horizon: Option<usize>,
    /// NMPC only: prediction step dt override, s (default: the configuration's).
    #[serde(default)]
    pub nmpc_dt_s: Option<f64>,
    /// Race lines only: factor on the race line's speed profile (default 1).
    #[serde(default = "one")]
    pub speed_scale: f64,
    /// The file the reference comes from: the race line (`kind` raceline; filled from the track
    /// name by [`Cell::resolve_reference`]) or a CSV of timed samples (`kind` samples).
    #[serde(default)]
    pub reference: Option<PathBuf>,
}

fn one() -> f64 {
    1.0
}

impl Cell {
    /// One run of `controller` on `plant` along `track` (`kind` at `speed_mps`), the rest as
    /// `kfc run` defaults them: a_max 2 m/s², u_min 0.5 m/s, seed 1, a flying start, the
    /// configuration's NMPC horizon and step, speed scale 1, the reference planned.
    pub fn new(track: &str, kind: Kind, speed_mps: f64, controller: ControllerKind, plant: PlantKind) -> Self {
        let f = FeasibleSettings::default();
        Self {
            table: None,
            track: track.into(),
            kind,
            speed_mps,
            a_max_mps2: f.a_max_mps2,
            u_min_mps: f.u_min_mps,
            controller,
            plant,
            runs: 1,
            seed: 1,
            start: Start::Flying,
            nmpc_horizon: None,
            nmpc_dt_s: None,
            speed_scale: 1.0,
            reference: None,
        }
    }

    /// Find the race line of a raceline cell by its track name in `tracks_dir` (like the centre
    /// line, [`kfc_trajectory::find_file`]), unless the cell names its file already.
    ///
    /// # Errors
    /// [`SimError::Track`] when there is no race line for the track.
    pub fn resolve_reference(&mut self, tracks_dir: Option<&Path>) -> Result<(), SimError> {
        if self.kind == Kind::Raceline && self.reference.is_none() {
            self.reference = Some(kfc_trajectory::find_file(&self.track, tracks_dir, "raceline")?);
        }
        Ok(())
    }

    /// Check the cell's own numbers: `runs` in 1 to [`MAX_RUNS`] (the reference settings are
    /// checked when the reference is built).
    ///
    /// # Errors
    /// [`ConfigError::Runs`].
    pub fn validate(&self) -> Result<(), ConfigError> {
        if (1..=MAX_RUNS).contains(&self.runs) { Ok(()) } else { Err(ConfigError::Runs(self.runs)) }
    }

    /// The configuration this cell runs with: `config` with the cell's NMPC overrides, and on the
    /// kinematic plant `kfc-path` without the terms of its car model that the plant does not
    /// have (rear slip, understeer, speed-loop lead; delay compensation of the run's delay only).
    pub fn config(&self, config: &SimConfig) -> SimConfig {
        let mut c = config.clone();
        c.kfc_path = self.plant.kfc_path_model(c.kfc_path, &c.run_settings(self.plant));
        if let Some(n) = self.nmpc_horizon {
            c.nmpc.horizon = n;
        }
        if let Some(dt) = self.nmpc_dt_s {
            c.nmpc.dt_s = dt;
        }
        c
    }
}

/// Mean and standard deviation over a cell's runs: the fields of `kfc run --json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    /// Paper table, if any.
    pub table: Option<String>,
    /// Track name.
    pub track: String,
    /// Controller name.
    pub controller: String,
    /// feasible or infeasible.
    pub kind: Kind,
    /// Plant name.
    pub plant: String,
    /// Sensing preset name (`default` or `realistic`; explicit noise / delay overrides win
    /// over it).
    pub sensing: String,
    /// The dynamic plant's friction scale (1: the nominal car).
    pub plant_mu_scale: f64,
    /// V_max or average speed, m/s.
    pub speed_mps: f64,
    /// Feasible a_max, m/s² (`None` for the other kinds).
    pub a_max_mps2: Option<f64>,
    /// Race lines: the factor on their speed profile (`None` for the other kinds).
    pub speed_scale: Option<f64>,
    /// The file of a race line or of timed samples (`None` for planned references).
    pub reference: Option<String>,
    /// Feasible references: the curvature speed limit they were planned with and its factor
    /// ([`kfc_trajectory::LimitInfo`]'s text, e.g. `calibrated hyperbola ... x0.9`).
    #[serde(default)]
    pub reference_limit: Option<String>,
    /// Start of the runs.
    pub start: Start,
    /// NMPC horizon N (NMPC cells only).
    pub nmpc_horizon: Option<usize>,
    /// NMPC prediction step, s (NMPC cells only).
    pub nmpc_dt_s: Option<f64>,
    /// Seed of the first run.
    pub seed: u64,
    /// Runs done.
    pub runs: u32,
    /// Runs that completed the lap.
    pub completed_runs: u32,
    /// Runs that left the track (ε above half the width).
    pub left_track_runs: u32,
    /// Runs stopped because the car was too far from the path.
    pub aborted_runs: u32,
    /// Mean rmse_t, m.
    pub rmse_t_m_mean: f64,
    /// Standard deviation of rmse_t, m.
    pub rmse_t_m_std: f64,
    /// Mean rmse_p, m.
    pub rmse_p_m_mean: f64,
    /// Standard deviation of rmse_p, m.
    pub rmse_p_m_std: f64,
    /// Mean ε, m.
    pub eps_m_mean: f64,
    /// Standard deviation of ε, m.
    pub eps_m_std: f64,
    /// Mean lap time of the completed runs, s.
    pub lap_time_s_mean: Option<f64>,
    /// Reference lap time, s.
    pub ref_lap_time_s: f64,
    /// Median compute time per step over all runs, µs.
    pub step_us_median: f64,
    /// 99th percentile of the compute time per step, µs.
    pub step_us_p99: f64,
    /// Largest compute time per step, µs.
    pub step_us_max: f64,
    /// Control steps over all runs.
    pub steps: usize,
    /// Solver failures over all runs (NMPC).
    pub solver_failures: usize,
    /// Fallback steps over all runs (composite controllers).
    pub fallback_steps: usize,
    /// Steps with saturated steering over all runs.
    pub steer_saturated_steps: usize,
}

/// The calibrated curvature speed limit of the dynamic car (cached for the default car).
fn calibrated(vehicle: &DynamicParams) -> Result<HyperbolaLimit, SimError> {
    // The command cap does not change the car's physics: the cached fit holds for any cap.
    let default = DynamicParams::default();
    let physics = DynamicParams { command_speed_max_mps: default.command_speed_max_mps, ..*vehicle };
    let fit = if physics == default {
        crate::calibrate::default_hyperbola()
    } else {
        crate::calibrate::calibrate(vehicle, &crate::calibrate::CalibrationSettings::default()).map(|r| r.fit)
    };
    fit.map_err(SimError::Calibration)
}

/// The reference of `cell` on `track`: feasible trajectories use the friction bound on the
/// kinematic plant and the calibrated hyperbola (SPEC section 3) on the dynamic plant, both
/// scaled by `limit_speed_factor`.
///
/// Why a margin: the calibrated limit is the speed at which the car *just* holds a steady arc.
/// This car is neutral at the limit (both axles saturate together) and a reference that brakes
/// into a bend at exactly that limit shifts load forward and spins the car with any controller
/// (measured: with a factor of 1, no controller, NMPC included, completes the feasible Table I
/// cells of Monza, Silverstone and Oschersleben).
///
/// # Errors
/// [`SimError`] for bad trajectory settings or a failed calibration.
pub fn reference(cell: &Cell, track: &Track, config: &SimConfig) -> Result<Trajectory, SimError> {
    let file = || {
        cell.reference.as_deref().ok_or_else(|| {
            SimError::Grid(format!("a {} cell needs its reference file (Cell::resolve_reference)", cell.kind))
        })
    };
    Ok(match cell.kind {
        Kind::Infeasible => Trajectory::infeasible(track, cell.speed_mps)?,
        Kind::Raceline => {
            let line = Track::resolve_raceline(&file()?.to_string_lossy(), None)?;
            Trajectory::raceline(&line, &track.name, cell.speed_scale)?
        }
        Kind::Samples => Trajectory::from_samples(&track.name, &Samples::load_csv(file()?)?)?,
        Kind::Feasible => {
            let settings = FeasibleSettings {
                v_max_mps: cell.speed_mps,
                a_max_mps2: cell.a_max_mps2,
                u_min_mps: cell.u_min_mps,
                kappa_max_radpm: config.params().full_lock_curvature_radpm(),
                ..FeasibleSettings::default()
            };
            Trajectory::feasible(track, &settings, feasible_limit(cell.plant, config)?.as_ref())?
        }
    })
}

/// The curvature speed limit of feasible references, the one place that decides it for `kfc
/// run`/`grid`/`compare`, `kfc traj` (by default), `kfc-car` and Python (`kfc.reference`,
/// `kfc.Trajectory.feasible` without a `limit`): on the dynamic plant the calibrated hyperbola
/// of `config.vehicle`, on the kinematic plant the friction bound `sqrt(μ g / |κ|)`, both
/// scaled by `config.limit_speed_factor` (default 0.9). The reference records it
/// ([`Trajectory::limit`]).
///
/// # Errors
/// [`SimError`] for a `limit_speed_factor` outside (0, 1] or a failed calibration.
pub fn feasible_limit(plant: PlantKind, config: &SimConfig) -> Result<Box<dyn CurvatureSpeedLimit>, SimError> {
    let factor = config.limit_speed_factor;
    if !(factor.is_finite() && factor > 0.0 && factor <= 1.0) {
        return Err(SimError::Grid(format!("limit_speed_factor must be in (0, 1], got {factor}")));
    }
    Ok(match plant {
        PlantKind::Kinematic => Box::new(Scaled { inner: FrictionLimit { mu: config.vehicle.mu }, factor }),
        PlantKind::Dynamic => Box::new(Scaled { inner: calibrated(&config.vehicle)?, factor }),
    })
}

/// A cell ready to run: its configuration (with the cell's NMPC overrides) and its reference,
/// built once for all its runs.
pub struct CellRun<'a> {
    cell: &'a Cell,
    track: &'a Track,
    config: SimConfig,
    traj: Trajectory,
}

impl<'a> CellRun<'a> {
    /// Prepare `cell` on `track` under `config`.
    ///
    /// # Errors
    /// [`SimError`] for bad trajectory settings or a failed calibration.
    pub fn new(cell: &'a Cell, track: &'a Track, config: &SimConfig) -> Result<Self, SimError> {
        config.validate()?;
        cell.validate()?;
        let config = cell.config(config);
        let traj = reference(cell, track, &config)?;
        Ok(Self { cell, track, config, traj })
    }

    /// Prepare `cell` on `track` to follow `traj`, a reference built elsewhere (from a
    /// notebook's samples, say) in place of the one the cell describes.
    pub fn with_reference(cell: &'a Cell, track: &'a Track, config: &SimConfig, traj: Trajectory) -> Self {
        Self { cell, track, config: cell.config(config), traj }
    }

    /// The reference the runs follow.
    pub fn reference(&self) -> &Trajectory {
        &self.traj
    }

    /// Run `i` of the cell (noise seed `seed + i`) with `controller`, or a fresh controller of
    /// the cell's kind when `None`, on a fresh plant; the trace is kept when `record_trace`.
    ///
    /// # Errors
    /// [`SimError`] for invalid settings.
    pub fn run(
        &self,
        i: u32,
        controller: Option<&mut dyn Controller>,
        record_trace: bool,
    ) -> Result<crate::RunResult, SimError> {
        let settings = RunSettings {
            start: self.cell.start,
            seed: self.cell.seed.wrapping_add(u64::from(i)),
            record_trace,
            ..self.config.run_settings(self.cell.plant)
        };
        let mut plant = self.config.plant(self.cell.plant)?;
        let r = match controller {
            Some(c) => crate::run(c, plant.as_mut(), &self.traj, self.track, &settings)?,
            None => {
                let mut c = self.config.controller(self.cell.controller)?;
                crate::run(c.as_mut(), plant.as_mut(), &self.traj, self.track, &settings)?
            }
        };
        Ok(r)
    }

    /// Every run of the cell, summarized; also each run's metrics and, when `trace_first`, the
    /// trace of the first run.
    ///
    /// # Errors
    /// [`SimError`] for invalid settings ([`ConfigError::Runs`] for a cell of 0 runs).
    pub fn run_all(&self, trace_first: bool) -> Result<(Summary, Vec<RunMetrics>, Option<crate::Trace>), SimError> {
        self.cell.validate()?;
        let mut all = Vec::with_capacity(self.cell.runs as usize);
        let mut step_ns = Vec::new();
        let mut trace = None;
        for i in 0..self.cell.runs {
            let r = self.run(i, None, trace_first && i == 0)?;
            step_ns.extend_from_slice(&r.step_ns);
            all.push(r.metrics);
            if r.trace.is_some() {
                trace = r.trace;
            }
        }
        let summary = summarize(self.cell, self.track, &self.traj, &all, &step_ns, &self.config);
        Ok((summary, all, trace))
    }
}

/// Run every run of `cell` on `track` and summarize; also returns each run's metrics.
///
/// # Errors
/// [`SimError`] for invalid settings.
pub fn run_cell(cell: &Cell, track: &Track, config: &SimConfig) -> Result<(Summary, Vec<RunMetrics>), SimError> {
    let (summary, all, _) = CellRun::new(cell, track, config)?.run_all(false)?;
    Ok((summary, all))
}

fn summarize(
    cell: &Cell,
    track: &Track,
    traj: &Trajectory,
    runs: &[RunMetrics],
    step_ns: &[u64],
    config: &SimConfig,
) -> Summary {
    let is_nmpc = matches!(cell.controller, ControllerKind::Nmpc | ControllerKind::NmpcFallback);
    let col = |f: fn(&RunMetrics) -> f64| metrics::mean_std(&runs.iter().map(f).collect::<Vec<_>>());
    let (rmse_t_m_mean, rmse_t_m_std) = col(|m| m.rmse_t_m);
    let (rmse_p_m_mean, rmse_p_m_std) = col(|m| m.rmse_p_m);
    let (eps_m_mean, eps_m_std) = col(|m| m.eps_m);
    let laps: Vec<f64> = runs.iter().filter_map(|m| m.lap_time_s).collect();
    let (step_us_median, step_us_p99, step_us_max) = metrics::step_stats_us(step_ns);
    let count = |f: fn(&RunMetrics) -> bool| runs.iter().filter(|m| f(m)).count() as u32;
    Summary {
        table: cell.table.clone(),
        track: track.name.clone(),
        controller: cell.controller.as_str().to_string(),
        kind: traj.kind(),
        plant: cell.plant.as_str().to_string(),
        sensing: config.sensing.as_str().to_string(),
        plant_mu_scale: config.plant_mu_scale,
        speed_mps: match traj.kind() {
            Kind::Feasible | Kind::Infeasible if cell.speed_mps > 0.0 => cell.speed_mps,
            // The reference's own top speed: a race line's, a sampled lap's, or one given as is.
            _ => traj.profile().speeds_mps().iter().fold(0.0, |m: f64, &v| m.max(v)),
        },
        a_max_mps2: (traj.kind() == Kind::Feasible).then_some(cell.a_max_mps2),
        speed_scale: (traj.kind() == Kind::Raceline).then_some(cell.speed_scale),
        reference: cell.reference.as_ref().map(|p| p.display().to_string()),
        reference_limit: traj.limit().map(|l| l.to_string()),
        start: cell.start,
        nmpc_horizon: is_nmpc.then_some(config.nmpc.horizon),
        nmpc_dt_s: is_nmpc.then_some(config.nmpc.dt_s),
        seed: cell.seed,
        runs: cell.runs,
        completed_runs: count(|m| m.completed),
        left_track_runs: count(|m| m.left_track),
        aborted_runs: count(|m| m.aborted),
        rmse_t_m_mean,
        rmse_t_m_std,
        rmse_p_m_mean,
        rmse_p_m_std,
        eps_m_mean,
        eps_m_std,
        lap_time_s_mean: (!laps.is_empty()).then(|| metrics::mean_std(&laps).0),
        ref_lap_time_s: traj.lap_time_s(),
        step_us_median,
        step_us_p99,
        step_us_max,
        steps: runs.iter().map(|m| m.steps).sum(),
        solver_failures: runs.iter().map(|m| m.solver_failures).sum(),
        fallback_steps: runs.iter().map(|m| m.fallback_steps).sum(),
        steer_saturated_steps: runs.iter().map(|m| m.steer_saturated_steps).sum(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensing_names_round_trip_through_serde_and_from_str() {
        for s in Sensing::ALL {
            assert_eq!(s.as_str().parse::<Sensing>(), Ok(s));
            assert_eq!(serde_json::to_value(s).unwrap(), s.as_str());
        }
        assert_eq!("Realistic".parse::<Sensing>(), Ok(Sensing::Realistic));
        assert!("perfect".parse::<Sensing>().unwrap_err().contains("default or realistic"));
        let c: SimConfig = serde_json::from_str(r#"{"sensing": "realistic", "plant_mu_scale": 0.95}"#).unwrap();
        assert_eq!((c.sensing, c.plant_mu_scale), (Sensing::Realistic, 0.95));
        assert_eq!(SimConfig::default().sensing, Sensing::Default);
    }

    #[test]
    fn default_sensing_keeps_the_plants_own_noise_and_delay() {
        let c = SimConfig::default();
        let (k, d) = (c.run_settings(PlantKind::Kinematic), c.run_settings(PlantKind::Dynamic));
        assert_eq!((k.noise, k.delay_steps), (NoiseSettings::NONE, 0));
        assert_eq!((d.noise, d.delay_steps), (NoiseSettings::ESTIMATOR, 1));
    }

    #[test]
    fn realistic_sensing_applies_to_both_plants_and_explicit_overrides_win() {
        let c = SimConfig { sensing: Sensing::Realistic, ..SimConfig::default() };
        for plant in [PlantKind::Kinematic, PlantKind::Dynamic] {
            let r = c.run_settings(plant);
            assert_eq!((r.noise, r.delay_steps), (NoiseSettings::REALISTIC, 3), "{plant}");
        }
        let c = SimConfig { noise: Some(NoiseSettings::NONE), delay_steps: Some(0), ..c };
        let r = c.run_settings(PlantKind::Dynamic);
        assert_eq!((r.noise, r.delay_steps), (NoiseSettings::NONE, 0));
    }

    #[test]
    fn plant_mu_scale_outside_zero_to_two_is_rejected_naming_the_field() {
        for bad in [0.0, -1.0, 2.5, f64::NAN, f64::INFINITY] {
            let c = SimConfig { plant_mu_scale: bad, ..SimConfig::default() };
            let e = c.validate().unwrap_err().to_string();
            assert!(e.contains("plant_mu_scale") && e.contains("(0, 2]"), "{e}");
            assert!(c.plant(PlantKind::Dynamic).is_err());
        }
        for good in [0.5, 1.0, 2.0] {
            assert!(SimConfig { plant_mu_scale: good, ..SimConfig::default() }.validate().is_ok());
        }
    }

    #[test]
    fn plant_mu_scale_changes_the_plant_but_not_the_controllers_or_the_reference() {
        let nominal = SimConfig::default();
        let slippery = SimConfig { plant_mu_scale: 0.8, ..SimConfig::default() };
        assert_eq!(nominal.params(), slippery.params());
        let track = Track::resolve("figure8", None).unwrap();
        let cell = Cell {
            a_max_mps2: 0.5,
            ..Cell::new("figure8", Kind::Feasible, 5.0, ControllerKind::KfcPath, PlantKind::Dynamic)
        };
        let (a, b) = (reference(&cell, &track, &nominal).unwrap(), reference(&cell, &track, &slippery).unwrap());
        assert_eq!(a.lap_time_s(), b.lap_time_s());
        let (sa, _) = run_cell(&cell, &track, &nominal).unwrap();
        let (sb, _) = run_cell(&cell, &track, &slippery).unwrap();
        assert_eq!((sa.sensing.as_str(), sa.plant_mu_scale, sb.plant_mu_scale), ("default", 1.0, 0.8));
        assert_ne!(sa.rmse_p_m_mean, sb.rmse_p_m_mean, "the scaled plant drives differently");
    }
}
