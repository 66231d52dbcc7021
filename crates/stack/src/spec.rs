//! What to run, as data: the controller, the simulated car (for the simulator), the sensing
//! preset, the start, the measurement-noise settings, and the reference ([`ReferenceSpec`]) and
//! run ([`RunSpec`]) built from them. Every front end (the `kfc` CLI, Python, `kfc-car`'s
//! `[trajectory]`) reads these types; each has one set of defaults and one `validate`.

use std::path::{Path, PathBuf};

use kfc_trajectory::{FeasibleSettings, Kind, TrackError};
use serde::{Deserialize, Serialize};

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

/// How a run starts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Start {
    /// On the reference's first sample, at its speed and heading.
    #[default]
    Flying,
    /// At the reference's first position and heading, standing still.
    Rest,
}

impl std::str::FromStr for Start {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "flying" => Ok(Self::Flying),
            "rest" => Ok(Self::Rest),
            other => Err(format!("unknown start `{other}` (rest or flying)")),
        }
    }
}

/// Standard deviations of the zero-mean Gaussian noise added to each measured state, and of the
/// correlated position bias.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseSettings {
    /// Position noise, each axis, m.
    pub position_m: f64,
    /// Heading noise, rad.
    pub heading_rad: f64,
    /// Speed noise, m/s.
    pub speed_mps: f64,
    /// Standard deviation σ_b of the correlated position bias, each axis, m (0: none, and no
    /// random draws for it).
    pub bias_position_m: f64,
    /// Time constant τ_b of the position bias, s (> 0 when `bias_position_m` is > 0).
    pub bias_time_constant_s: f64,
}

impl NoiseSettings {
    /// No noise.
    pub const NONE: Self =
        Self { position_m: 0.0, heading_rad: 0.0, speed_mps: 0.0, bias_position_m: 0.0, bias_time_constant_s: 0.0 };

    /// A motion-capture / particle-filter grade estimate: 5 mm, 0.005 rad, 0.02 m/s, no bias.
    pub const ESTIMATOR: Self = Self { position_m: 0.005, heading_rad: 0.005, speed_mps: 0.02, ..Self::NONE };

    /// A real F1tenth car's localisation (`--sensing realistic`): a particle filter on a 2D lidar
    /// scan matched to the map, with odometry for the speed.
    ///
    /// - position 0.03 m each axis: the scatter of AMCL / particle-filter poses on F1tenth-size
    ///   tracks is a few centimetres;
    /// - heading 0.01 rad (0.6°): the scan match pins the heading better than the position;
    /// - speed 0.05 m/s: wheel odometry from the motor's electrical RPM, quantised and slipping;
    /// - a position bias of σ_b 0.02 m with τ_b 0.5 s: the filter's estimate wanders as the scan
    ///   match slides along straight walls, and 0.5 s is 4-6 m of track at 8-12 m/s, so the
    ///   offset changes within a bend rather than from step to step (white noise the controllers
    ///   filter out) or from lap to lap (a constant the feedback cancels).
    pub const REALISTIC: Self =
        Self { position_m: 0.03, heading_rad: 0.01, speed_mps: 0.05, bias_position_m: 0.02, bias_time_constant_s: 0.5 };

    /// True when no noise of any kind is added.
    pub fn is_none(&self) -> bool {
        self.position_m == 0.0 && self.heading_rad == 0.0 && self.speed_mps == 0.0 && self.bias_position_m == 0.0
    }
}

/// Most runs of one cell: 10 000 laps are hours of simulation, far beyond the 5 to 20 runs a
/// table's mean and standard deviation need.
pub const MAX_RUNS: u32 = 10_000;

/// A field of a [`ReferenceSpec`] or [`RunSpec`] out of its documented range.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SpecError {
    /// A number outside its range; `field` is the spec's field name.
    #[error("`{field}` = {value:?} is out of range: {range}")]
    OutOfRange {
        /// The field, as the spec (and its JSON / TOML) names it.
        field: &'static str,
        /// The value given.
        value: f64,
        /// The range, in words.
        range: &'static str,
    },
    /// A cell's `runs` outside 1 to [`MAX_RUNS`].
    #[error("runs = {0} is out of range: 1 to {MAX_RUNS} runs of a cell (each a closed-loop lap or more)")]
    Runs(u32),
    /// A kind that follows a file, without the file.
    #[error("a {0} reference needs its file (`reference`; race lines are found by the track's name)")]
    NoFile(Kind),
}

fn check(field: &'static str, value: f64, ok: bool, range: &'static str) -> Result<(), SpecError> {
    if ok { Ok(()) } else { Err(SpecError::OutOfRange { field, value, range }) }
}

/// Which reference to follow, on which track: the one description `kfc run` / `grid` /
/// `compare`, `kfc traj`, Python's `kfc.run` and `kfc-car`'s `[trajectory]` share.
///
/// Every field has a default (the built-in `loop` at 2 m/s, infeasible); the planner
/// ([`crate::planner::reference`]) builds the trajectory.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ReferenceSpec {
    /// Track: a built-in name (`loop`, `figure8`, `uloop`), a CSV file, or a name in the tracks
    /// directory (default `loop`).
    pub track: String,
    /// Trajectory kind (default `infeasible`).
    pub kind: Kind,
    /// V_max (feasible) or the average speed (infeasible), m/s, 0.01 to 100; unused by race
    /// lines and samples (default 2). A feasible reference is planned at most at the
    /// controllers' speed cap.
    pub speed_mps: f64,
    /// Feasible only: a_max, m/s², 1e-3 to 100 (default 2).
    pub a_max_mps2: f64,
    /// Feasible only: u_min, m/s, in [0, `speed_mps`] (default 0.5).
    pub u_min_mps: f64,
    /// Race lines only: factor on the race line's speed profile, > 0 (default 1).
    pub speed_scale: f64,
    /// The file the reference comes from: the race line (`kind` raceline; found from the track
    /// name by [`ReferenceSpec::resolve_file`] when not given) or a CSV of timed samples `t_s,
    /// x_m, y_m` (`kind` samples).
    pub reference: Option<PathBuf>,
}

impl Default for ReferenceSpec {
    fn default() -> Self {
        let f = FeasibleSettings::default();
        Self {
            track: "loop".into(),
            kind: Kind::Infeasible,
            speed_mps: 2.0,
            a_max_mps2: f.a_max_mps2,
            u_min_mps: f.u_min_mps,
            speed_scale: 1.0,
            reference: None,
        }
    }
}

crate::read_fields!(ReferenceSpec { track, kind, speed_mps, a_max_mps2, u_min_mps, speed_scale, reference });

impl ReferenceSpec {
    /// `kind` at `speed_mps` on `track`, the rest default.
    pub fn new(track: &str, kind: Kind, speed_mps: f64) -> Self {
        Self { track: track.into(), kind, speed_mps, ..Self::default() }
    }

    /// Check what only the spec can: every number finite (`speed_mps` also >= 0) and a file for
    /// the kinds that follow one. The ranges of the fields a kind uses are the planner's
    /// (`kfc_trajectory`: V_max and the average speed 0.01 to 100 m/s, a_max 1e-3 to 100 m/s²,
    /// u_min 0 to V_max, speed_scale of race lines), checked when the reference is built, once.
    ///
    /// # Errors
    /// [`SpecError`] naming the field and the value.
    pub fn validate(&self) -> Result<(), SpecError> {
        let s = self.speed_mps;
        check("speed_mps", s, s.is_finite() && s >= 0.0, "finite and >= 0 m/s")?;
        for (field, value) in
            [("a_max_mps2", self.a_max_mps2), ("u_min_mps", self.u_min_mps), ("speed_scale", self.speed_scale)]
        {
            check(field, value, value.is_finite(), "a finite number")?;
        }
        if self.kind == Kind::Samples && self.reference.is_none() {
            return Err(SpecError::NoFile(self.kind));
        }
        Ok(())
    }

    /// Find the race line of a raceline spec by its track name in `tracks_dir` (like the centre
    /// line, [`kfc_trajectory::find_file`]), unless the spec names its file already.
    ///
    /// # Errors
    /// [`TrackError`] when there is no race line for the track.
    pub fn resolve_file(&mut self, tracks_dir: Option<&Path>) -> Result<(), TrackError> {
        if self.kind == Kind::Raceline && self.reference.is_none() {
            self.reference = Some(kfc_trajectory::find_file(&self.track, tracks_dir, "raceline")?);
        }
        Ok(())
    }
}

/// One closed-loop experiment: a reference, the controller that follows it, the simulated car,
/// how many runs and from which seed and start, and the NMPC's overrides. A grid cell is a
/// `RunSpec` and its table ([`Cell`](../../kfc_sim/experiment/struct.Cell.html) in kfc-sim).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunSpec {
    /// The reference (its fields sit beside the run's in JSON and TOML).
    #[serde(flatten)]
    pub reference: ReferenceSpec,
    /// Controller (default `kfc`).
    pub controller: ControllerKind,
    /// Simulated car (default `dynamic`).
    pub plant: PlantKind,
    /// Runs, each with its own noise seed, 1 to [`MAX_RUNS`] (default 1).
    pub runs: u32,
    /// Seed of the first run; run `i` uses `seed + i` (default 1).
    pub seed: u64,
    /// Start flying or from rest (default flying).
    pub start: Start,
    /// NMPC only: horizon N override (default: the configuration's).
    pub nmpc_horizon: Option<usize>,
    /// NMPC only: prediction step dt override, s (default: the configuration's).
    pub nmpc_dt_s: Option<f64>,
}

impl Default for RunSpec {
    fn default() -> Self {
        Self {
            reference: ReferenceSpec::default(),
            controller: ControllerKind::Kfc,
            plant: PlantKind::Dynamic,
            runs: 1,
            seed: 1,
            start: Start::Flying,
            nmpc_horizon: None,
            nmpc_dt_s: None,
        }
    }
}

crate::read_fields!(
    RunSpec { controller, plant, runs, seed, start, nmpc_horizon, nmpc_dt_s } beside reference: ReferenceSpec
);

impl RunSpec {
    /// Check the reference and the run's own numbers (`runs` in 1 to [`MAX_RUNS`]; the NMPC
    /// overrides are checked by the NMPC's settings).
    ///
    /// # Errors
    /// [`SpecError`] naming the field.
    pub fn validate(&self) -> Result<(), SpecError> {
        self.reference.validate()?;
        if !(1..=MAX_RUNS).contains(&self.runs) {
            return Err(SpecError::Runs(self.runs));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fields::check_fields;

    #[test]
    fn the_specs_read_every_field_they_write() {
        check_fields::<ReferenceSpec>();
        check_fields::<RunSpec>();
    }

    #[test]
    fn a_run_spec_reads_its_fields_and_its_references_flat_and_refuses_others() {
        let run: RunSpec = serde_json::from_str(r#"{"track": "Monza", "kind": "feasible", "runs": 3}"#).unwrap();
        assert_eq!((run.reference.track.as_str(), run.reference.kind, run.runs), ("Monza", Kind::Feasible, 3));
        assert_eq!(run.reference.speed_mps, ReferenceSpec::default().speed_mps);
        let back: RunSpec = serde_json::from_value(serde_json::to_value(&run).unwrap()).unwrap();
        assert_eq!(back, run);
        let e = serde_json::from_str::<RunSpec>(r#"{"runz": 3}"#).unwrap_err().to_string();
        assert!(e.contains("unknown field `runz`, expected one of `controller`") && e.contains("`speed_mps`"), "{e}");
    }

    #[test]
    fn a_bad_value_keeps_its_path() {
        let de = &mut serde_json::Deserializer::from_str(r#"{"runs": 1, "speed_mps": "x"}"#);
        let e = serde_path_to_error::deserialize::<_, RunSpec>(de).unwrap_err();
        assert_eq!(e.path().to_string(), "speed_mps");
    }
}
