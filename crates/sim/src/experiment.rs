//! One experiment cell: a track, a trajectory kind and speed, a controller and a plant, run
//! several times with different seeds and summarized as mean and standard deviation.

use std::path::Path;

use kfc_core::{Controller, Params};
use kfc_stack::{ReferenceSpec, RunSpec, SpecError, StackConfig};
use kfc_trajectory::{CurvatureSpeedLimit, Kind, Track, Trajectory};
use serde::Serialize;

use crate::dynamic::{DynamicParams, DynamicPlant};
use crate::noise::NoiseSettings;
use crate::runner::{RunSettings, Start};
use crate::{KinematicPlant, SimError, SimPlant};
use kfc_stack::metrics::{self, RunMetrics};

pub use kfc_stack::{ControllerKind, MAX_RUNS, PlantKind, Sensing};

/// `kfc-path`'s car model for this plant. The dynamic plant is the car its defaults describe
/// (tyres, a speed and a steering loop); the kinematic plant has neither: no slip, no
/// understeer, no tyres to brake within, the commanded speed at once, and no latency but the run's actuator delay.
pub fn kfc_path_model(plant: PlantKind, settings: kfc_core::PathSettings, run: &RunSettings) -> kfc_core::PathSettings {
    match plant {
        PlantKind::Dynamic => settings,
        PlantKind::Kinematic => kfc_core::PathSettings {
            rear_slip_radpmps2: 0.0,
            understeer_radpmps2: 0.0,
            speed_lead_up_s: 0.0,
            speed_lead_down_s: 0.0,
            command_brake_grip: 0.0,
            delay_s: f64::from(run.delay_steps) / run.rate_hz,
            ..settings
        },
    }
}

/// A top-level [`SimConfig`] field out of range.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// `plant_mu_scale` outside (0, 2].
    #[error("plant_mu_scale must be finite and in (0, 2], got {0}")]
    PlantMuScale(f64),
}

/// Check a plant friction scale: finite and in (0, 2].
///
/// # Errors
/// [`ConfigError::PlantMuScale`] with the value.
pub fn check_plant_mu_scale(scale: f64) -> Result<f64, ConfigError> {
    if scale.is_finite() && scale > 0.0 && scale <= 2.0 { Ok(scale) } else { Err(ConfigError::PlantMuScale(scale)) }
}

/// Everything that is the same across the cells of an experiment: vehicle, controller tuning,
/// plant and run settings.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SimConfig {
    /// The car and the controllers: `[vehicle]`, `[kfc]`, `[nmpc]`, `[kfc_path]`, `[fallback]`,
    /// `limit_speed_factor`, `calibrated_limit` (beside the simulator's own fields in the file;
    /// the controllers' parameters and the feasible reference's limit keep this nominal car
    /// whatever `plant_mu_scale` does to the plant).
    #[serde(flatten)]
    pub stack: StackConfig,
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
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            stack: StackConfig::default(),
            run: RunSettings::default(),
            sensing: Sensing::Default,
            noise: None,
            delay_steps: None,
            plant_mu_scale: 1.0,
        }
    }
}

kfc_stack::read_fields!(SimConfig { run, sensing, noise, delay_steps, plant_mu_scale } beside stack: StackConfig);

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
        self.stack.vehicle.controller_params()
    }

    /// A fresh controller of `kind`, for the simulator ([`StackConfig::controller`]: `nmpc-fallback`
    /// judges its NMPC's steps on modelled time, so a run does not depend on the machine's load).
    ///
    /// # Errors
    /// [`SimError::Stack`] for invalid settings.
    pub fn controller(&self, kind: ControllerKind) -> Result<Box<dyn Controller + Send>, SimError> {
        Ok(self.stack.controller(kind)?)
    }

    /// A fresh plant of `kind`; the dynamic plant's μ is the vehicle's times `plant_mu_scale`.
    ///
    /// # Errors
    /// [`SimError::Config`] for a bad `plant_mu_scale`, [`SimError::Stack`] for invalid
    /// vehicle parameters.
    pub fn plant(&self, kind: PlantKind) -> Result<Box<dyn SimPlant>, SimError> {
        self.validate()?;
        Ok(match kind {
            PlantKind::Kinematic => Box::new(KinematicPlant::new(self.params())),
            PlantKind::Dynamic => {
                let mu = self.stack.vehicle.mu * self.plant_mu_scale;
                Box::new(DynamicPlant::new(DynamicParams { mu, ..self.stack.vehicle })?)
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

/// The command line's and Python's overrides of a configuration (`None` / `false`: the
/// configuration's own), applied in one place by [`SimConfig::overridden`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Overrides {
    /// Measurement noise off (`--no-noise`).
    pub no_noise: bool,
    /// Actuator delay in control periods (`--delay-steps`).
    pub delay_steps: Option<u32>,
    /// The sensing preset (`--sensing`).
    pub sensing: Option<Sensing>,
    /// The dynamic plant's friction scale (`--plant-mu-scale`), checked by [`SimConfig::validate`].
    pub plant_mu_scale: Option<f64>,
}

impl SimConfig {
    /// This configuration with `overrides` applied; the result is checked
    /// ([`SimConfig::validate`]).
    ///
    /// # Errors
    /// [`ConfigError`] for an override out of range.
    pub fn overridden(mut self, overrides: &Overrides) -> Result<Self, ConfigError> {
        if let Some(sensing) = overrides.sensing {
            self.sensing = sensing;
        }
        if let Some(scale) = overrides.plant_mu_scale {
            self.plant_mu_scale = scale;
        }
        if overrides.no_noise {
            self.noise = Some(NoiseSettings::NONE);
        }
        if overrides.delay_steps.is_some() {
            self.delay_steps = overrides.delay_steps;
        }
        self.validate()?;
        Ok(self)
    }
}

/// One cell of an experiment grid: a [`RunSpec`] and the paper's table it reproduces. Its JSON
/// is flat (`table`, `track`, `kind`, `speed_mps`, ..., `controller`, `plant`, `runs`, ...);
/// every field is optional (the [`RunSpec`] defaults) and an unknown one is an error.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Cell {
    /// The paper's table this cell reproduces ("I" to "IV", "R"), if any.
    pub table: Option<String>,
    /// What to run.
    #[serde(flatten)]
    pub run: RunSpec,
}

kfc_stack::read_fields!(Cell { table } beside run: RunSpec);

impl Cell {
    /// One run of `controller` on `plant` along `track` (`kind` at `speed_mps`), the rest as
    /// [`RunSpec::default`] has it: a_max 2 m/s², u_min 0.5 m/s, seed 1, a flying start, the
    /// configuration's NMPC horizon and step, speed scale 1, the reference planned.
    pub fn new(track: &str, kind: Kind, speed_mps: f64, controller: ControllerKind, plant: PlantKind) -> Self {
        Self::of(RunSpec {
            reference: ReferenceSpec::new(track, kind, speed_mps),
            controller,
            plant,
            ..RunSpec::default()
        })
    }

    /// The cell of `run`, in no table.
    pub fn of(run: RunSpec) -> Self {
        Self { table: None, run }
    }

    /// This cell with `edit` applied to its run: `cell.with(|r| r.runs = 3)`.
    #[must_use]
    pub fn with(mut self, edit: impl FnOnce(&mut RunSpec)) -> Self {
        edit(&mut self.run);
        self
    }

    /// Find the race line of a raceline cell by its track name in `tracks_dir`
    /// ([`ReferenceSpec::resolve_file`]).
    ///
    /// # Errors
    /// [`SimError::Stack`] when there is no race line for the track.
    pub fn resolve_reference(&mut self, tracks_dir: Option<&Path>) -> Result<(), SimError> {
        Ok(self.run.reference.resolve_file(tracks_dir)?)
    }

    /// Check the cell's own numbers: `runs` in 1 to [`MAX_RUNS`] (the reference's fields are
    /// checked when the reference is built, [`kfc_stack::planner`]).
    ///
    /// # Errors
    /// [`SimError::Stack`] naming the field.
    pub fn validate(&self) -> Result<(), SimError> {
        if !(1..=MAX_RUNS).contains(&self.run.runs) {
            return Err(SpecError::Runs(self.run.runs).into());
        }
        Ok(())
    }

    /// The configuration this cell runs with: `config` with the cell's NMPC overrides, and on the
    /// kinematic plant `kfc-path` without the terms of its car model that the plant does not
    /// have (rear slip, understeer, speed-loop lead; delay compensation of the run's delay only).
    pub fn config(&self, config: &SimConfig) -> SimConfig {
        let mut c = config.clone();
        c.stack.kfc_path = kfc_path_model(self.run.plant, c.stack.kfc_path, &c.run_settings(self.run.plant));
        if let Some(n) = self.run.nmpc_horizon {
            c.stack.nmpc.horizon = n;
        }
        if let Some(dt) = self.run.nmpc_dt_s {
            c.stack.nmpc.dt_s = dt;
        }
        c.stack.nmpc = nmpc_model(self, c.stack.nmpc);
        c
    }
}

/// The NMPC's settings for `cell`: SPEC 5's formulation in the paper's Tables I-IV (so the
/// paper grid stays the paper's NMPC: `kfc_nmpc::Settings::spec5`), no speed-command lead or
/// understeer on the kinematic plant (it takes the commanded speed and steering at once).
fn nmpc_model(cell: &Cell, nmpc: kfc_nmpc::Settings) -> kfc_nmpc::Settings {
    let nmpc = if matches!(cell.table.as_deref(), Some("I" | "II" | "III" | "IV")) { nmpc.spec5() } else { nmpc };
    if cell.run.plant == PlantKind::Kinematic { nmpc.for_kinematic_plant() } else { nmpc }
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
    /// The name of that file without its extension (`Oschersleben_feasible_12`; `None` for
    /// planned references).
    pub reference_name: Option<String>,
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
    /// Mean of the along-track RMS error (rmse_t's component along the reference's tangent), m.
    pub rmse_along_m_mean: f64,
    /// Standard deviation of the along-track RMS error, m.
    pub rmse_along_m_std: f64,
    /// Mean of the cross-track RMS error (rmse_t's component along the reference's normal), m.
    pub rmse_cross_m_mean: f64,
    /// Standard deviation of the cross-track RMS error, m.
    pub rmse_cross_m_std: f64,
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
    /// Mean over the runs of the median steering command rate, rad/s.
    pub steer_rate_median_radps_mean: f64,
    /// Mean over the runs of the share of steps whose steering command moved at the rate
    /// limit, 0 to 1.
    pub steer_rate_limited_share_mean: f64,
    /// Mean over the runs of the share of steps whose steering command reversed, 0 to 1.
    pub steer_reversal_share_mean: f64,
}

/// The stack's configuration for planning on `plant`: `config`'s, with the dynamic car's
/// curvature speed limit calibrated here when it is neither given nor the default car's (the
/// simulator can run the calibration; the car cannot).
fn planning_config(plant: PlantKind, config: &SimConfig) -> Result<StackConfig, SimError> {
    let mut stack = config.stack.clone();
    if plant == PlantKind::Dynamic
        && stack.calibrated_limit.is_none()
        && kfc_stack::calibration::known_fit(&stack.vehicle).is_none()
    {
        let settings = crate::calibrate::CalibrationSettings::default();
        stack.calibrated_limit = Some(crate::calibrate::calibrate(&config.stack.vehicle, &settings)?.fit);
    }
    Ok(stack)
}

/// The reference of `cell` on `track` ([`kfc_stack::planner::reference`], which says why the
/// limit has a margin).
///
/// # Errors
/// [`SimError`] for bad trajectory settings or a failed calibration.
pub fn reference(cell: &Cell, track: &Track, config: &SimConfig) -> Result<Trajectory, SimError> {
    let spec = &cell.run.reference;
    let stack =
        if spec.kind == Kind::Feasible { planning_config(cell.run.plant, config)? } else { config.stack.clone() };
    Ok(kfc_stack::planner::reference(spec, track, cell.run.plant, &stack)?)
}

/// The curvature speed limit of feasible references on `plant` ([`kfc_stack::planner::feasible_limit`];
/// a car other than the default without a `calibrated_limit` is calibrated here).
///
/// # Errors
/// [`SimError`] for a `limit_speed_factor` outside (0, 1] or a failed calibration.
pub fn feasible_limit(plant: PlantKind, config: &SimConfig) -> Result<Box<dyn CurvatureSpeedLimit>, SimError> {
    kfc_stack::check_limit_speed_factor(config.stack.limit_speed_factor)?;
    Ok(kfc_stack::planner::feasible_limit(plant, &planning_config(plant, config)?)?)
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
            start: self.cell.run.start,
            seed: self.cell.run.seed.wrapping_add(u64::from(i)),
            record_trace,
            ..self.config.run_settings(self.cell.run.plant)
        };
        let mut plant = self.config.plant(self.cell.run.plant)?;
        let r = match controller {
            Some(c) => crate::run(c, plant.as_mut(), &self.traj, self.track, &settings)?,
            None => {
                let mut c = self.config.controller(self.cell.run.controller)?;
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
        let mut all = Vec::with_capacity(self.cell.run.runs as usize);
        let mut step_ns = Vec::new();
        let mut trace = None;
        for i in 0..self.cell.run.runs {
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
    let is_nmpc = matches!(cell.run.controller, ControllerKind::Nmpc | ControllerKind::NmpcFallback);
    let col = |f: fn(&RunMetrics) -> f64| metrics::mean_std(&runs.iter().map(f).collect::<Vec<_>>());
    let (rmse_t_m_mean, rmse_t_m_std) = col(|m| m.rmse_t_m);
    let (rmse_along_m_mean, rmse_along_m_std) = col(|m| m.rmse_along_m);
    let (rmse_cross_m_mean, rmse_cross_m_std) = col(|m| m.rmse_cross_m);
    let (rmse_p_m_mean, rmse_p_m_std) = col(|m| m.rmse_p_m);
    let (eps_m_mean, eps_m_std) = col(|m| m.eps_m);
    let laps: Vec<f64> = runs.iter().filter_map(|m| m.lap_time_s).collect();
    let (step_us_median, step_us_p99, step_us_max) = metrics::step_stats_us(step_ns);
    let count = |f: fn(&RunMetrics) -> bool| runs.iter().filter(|m| f(m)).count() as u32;
    Summary {
        table: cell.table.clone(),
        track: track.name.clone(),
        controller: cell.run.controller.as_str().to_string(),
        kind: traj.kind(),
        plant: cell.run.plant.as_str().to_string(),
        sensing: config.sensing.as_str().to_string(),
        plant_mu_scale: config.plant_mu_scale,
        speed_mps: match traj.kind() {
            Kind::Feasible | Kind::Infeasible if cell.run.reference.speed_mps > 0.0 => cell.run.reference.speed_mps,
            // The reference's own top speed: a race line's, a sampled lap's, or one given as is.
            _ => traj.profile().speeds_mps().iter().fold(0.0, |m: f64, &v| m.max(v)),
        },
        a_max_mps2: (traj.kind() == Kind::Feasible).then_some(cell.run.reference.a_max_mps2),
        speed_scale: (traj.kind() == Kind::Raceline).then_some(cell.run.reference.speed_scale),
        reference: cell.run.reference.reference.as_ref().map(|p| p.display().to_string()),
        reference_name: cell
            .run
            .reference
            .reference
            .as_ref()
            .and_then(|p| p.file_stem())
            .map(|s| s.to_string_lossy().into_owned()),
        reference_limit: traj.limit().map(|l| l.to_string()),
        start: cell.run.start,
        nmpc_horizon: is_nmpc.then_some(config.stack.nmpc.horizon),
        nmpc_dt_s: is_nmpc.then_some(config.stack.nmpc.dt_s),
        seed: cell.run.seed,
        runs: cell.run.runs,
        completed_runs: count(|m| m.completed),
        left_track_runs: count(|m| m.left_track),
        aborted_runs: count(|m| m.aborted),
        rmse_t_m_mean,
        rmse_t_m_std,
        rmse_along_m_mean,
        rmse_along_m_std,
        rmse_cross_m_mean,
        rmse_cross_m_std,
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
        steer_rate_median_radps_mean: col(|m| m.steer_rate_median_radps).0,
        steer_rate_limited_share_mean: col(|m| m.steer_rate_limited_share).0,
        steer_reversal_share_mean: col(|m| m.steer_reversal_share).0,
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
    fn a_cell_reads_every_field_it_writes() {
        kfc_stack::fields::check_fields::<Cell>();
    }

    #[test]
    fn plant_mu_scale_changes_the_plant_but_not_the_controllers_or_the_reference() {
        let nominal = SimConfig::default();
        let slippery = SimConfig { plant_mu_scale: 0.8, ..SimConfig::default() };
        assert_eq!(nominal.params(), slippery.params());
        let track = Track::resolve("figure8", None).unwrap();
        let cell = Cell::new("figure8", Kind::Feasible, 5.0, ControllerKind::KfcPath, PlantKind::Dynamic)
            .with(|r| r.reference.a_max_mps2 = 0.5);
        let (a, b) = (reference(&cell, &track, &nominal).unwrap(), reference(&cell, &track, &slippery).unwrap());
        assert_eq!(a.lap_time_s(), b.lap_time_s());
        let (sa, _) = run_cell(&cell, &track, &nominal).unwrap();
        let (sb, _) = run_cell(&cell, &track, &slippery).unwrap();
        assert_eq!((sa.sensing.as_str(), sa.plant_mu_scale, sb.plant_mu_scale), ("default", 1.0, 0.8));
        assert_ne!(sa.rmse_p_m_mean, sb.rmse_p_m_mean, "the scaled plant drives differently");
    }
}
