//! Closed-loop runs, experiment grids and calibration: the simulator's functions with the same
//! arguments and results as `kfc run`, `kfc grid` and `kfc calibrate`.

use std::path::PathBuf;

use kfc_sim::NoiseSettings;
use kfc_sim::experiment::{self, Cell, ControllerKind, PlantKind, Sensing, SimConfig};
use kfc_sim::grid::{self, PaperGrid};
use kfc_sim::runner::Start;
use kfc_trajectory::{FeasibleSettings, Kind};
use pyo3::prelude::*;
use pyo3::types::PyList;

use crate::controller::Controller;
use crate::convert::{self, Int};
use crate::error::Error;
use crate::track::{self, Track};
use crate::trajectory::Trajectory;

/// The CLI's overrides of the configuration: `no_noise`, `delay_steps`, `sensing`,
/// `plant_mu_scale` (`None`: the configuration's).
#[derive(Default)]
struct Overrides<'a> {
    no_noise: bool,
    delay_steps: Option<u32>,
    sensing: Option<&'a str>,
    plant_mu_scale: Option<f64>,
}

/// The configuration as the CLI builds it: the `SimConfig` dict, then the overrides (the core
/// checks them when it runs).
fn sim_config(config: Option<&Bound<'_, PyAny>>, overrides: Overrides<'_>) -> Result<SimConfig, Error> {
    let Overrides { no_noise, delay_steps, sensing, plant_mu_scale } = overrides;
    let mut config: SimConfig = convert::from_py("config", config)?;
    if let Some(s) = sensing {
        config.sensing = parse::<Sensing>(s)?;
    }
    if let Some(scale) = plant_mu_scale {
        config.plant_mu_scale = scale;
    }
    if no_noise {
        config.noise = Some(NoiseSettings::NONE);
    }
    if delay_steps.is_some() {
        config.delay_steps = delay_steps;
    }
    Ok(config)
}

/// A `kfc.Track`, or a name or path resolved as the CLI does; with the name a cell records.
fn track_arg(track: &Bound<'_, PyAny>, tracks_dir: Option<PathBuf>) -> Result<(kfc_trajectory::Track, String), Error> {
    if let Ok(t) = track.cast::<Track>() {
        let inner = t.get().inner.clone();
        let name = inner.name.clone();
        return Ok((inner, name));
    }
    let name: String = track.extract()?;
    let dir = track::tracks_dir(tracks_dir);
    Ok((kfc_trajectory::Track::resolve(&name, dir.as_deref())?, name))
}

fn parse<T: std::str::FromStr<Err = String>>(s: &str) -> Result<T, Error> {
    s.parse().map_err(Error::Settings)
}

/// The arguments of one cell, as `kfc run` takes them.
struct CellArgs<'a> {
    kind: &'a str,
    speed: f64,
    speed_scale: f64,
    controller: &'a str,
    plant: &'a str,
    runs: u32,
    seed: u64,
    start: &'a str,
    amax: Option<f64>,
    umin: Option<f64>,
    nmpc_n: Option<usize>,
    nmpc_dt: Option<f64>,
}

impl CellArgs<'_> {
    /// The cell, built through its serde so that fields the simulator adds later with a default
    /// need no change here; names are parsed by the core (its messages list the valid ones).
    fn cell(&self, track: String) -> Result<Cell, Error> {
        let defaults = FeasibleSettings::default();
        let mut cell = serde_json::json!({
            "table": null,
            "track": track,
            "kind": parse::<Kind>(self.kind)?,
            "speed_mps": self.speed,
            "a_max_mps2": self.amax.unwrap_or(defaults.a_max_mps2),
            "u_min_mps": self.umin.unwrap_or(defaults.u_min_mps),
            "controller": parse::<ControllerKind>(self.controller)?,
            "plant": parse::<PlantKind>(self.plant)?,
            "runs": self.runs,
            "seed": self.seed,
            "start": parse::<Start>(self.start)?,
            "speed_scale": self.speed_scale,
        });
        if let Some(n) = self.nmpc_n {
            cell["nmpc_horizon"] = n.into();
        }
        if let Some(dt) = self.nmpc_dt {
            cell["nmpc_dt_s"] = dt.into();
        }
        convert::parse("cell", &cell.to_string())
    }
}

/// Closed-loop runs of one controller on one track, summarized: the dict `kfc run --json`
/// prints, for the same arguments (`kind`: `"feasible"` or `"infeasible"`; `speed`: V_max or
/// the average speed, m/s; `amax`: a_max, m/s² and `umin`: u_min, m/s for feasible references;
/// `plant`: `"dynamic"` or `"kinematic"`; run `i` uses noise seed `seed + i`; `start`:
/// `"flying"` or `"rest"`). `config` is a dict of the `SimConfig` (the `--config` TOML file's
/// sections); `no_noise`, `delay_steps`, `sensing` (`"default"` or `"realistic"`) and
/// `plant_mu_scale` are the CLI's flags (`None`: the configuration's). `track` is a `kfc.Track`
/// or a name / path looked up in `tracks_dir` (default `$KFC_TRACKS_DIR`).
#[pyfunction]
#[pyo3(signature = (track, kind, speed = None, controller = "kfc", plant = "dynamic", runs = Int(1), seed = Int(1), start = "flying",
    amax = None, umin = None, nmpc_n = None, nmpc_dt = None, config = None, no_noise = false, delay_steps = None,
    tracks_dir = None, sensing = None, plant_mu_scale = None, speed_scale = 1.0))]
#[allow(clippy::too_many_arguments)]
pub fn run<'py>(
    py: Python<'py>,
    track: &Bound<'py, PyAny>,
    kind: &Bound<'py, PyAny>,
    speed: Option<f64>,
    controller: &str,
    plant: &str,
    runs: Int<u32>,
    seed: Int<u64>,
    start: &str,
    amax: Option<f64>,
    umin: Option<f64>,
    nmpc_n: Option<Int<usize>>,
    nmpc_dt: Option<f64>,
    config: Option<&Bound<'py, PyAny>>,
    no_noise: bool,
    delay_steps: Option<Int<u32>>,
    tracks_dir: Option<PathBuf>,
    sensing: Option<&str>,
    plant_mu_scale: Option<f64>,
    speed_scale: f64,
) -> Result<Bound<'py, PyAny>, Error> {
    let delay_steps = delay_steps.map(|d| d.0);
    let config = sim_config(config, Overrides { no_noise, delay_steps, sensing, plant_mu_scale })?;
    let (kind, given) = reference_arg(kind)?;
    let dir = track::tracks_dir(tracks_dir);
    let (track, name) = track_arg(track, dir.clone())?;
    let speed = speed_arg(&kind, speed, given.is_some())?;
    let (runs, seed, nmpc_n) = (runs.0, seed.0, nmpc_n.map(|n| n.0));
    let args =
        CellArgs { kind: &kind, speed, speed_scale, controller, plant, runs, seed, start, amax, umin, nmpc_n, nmpc_dt };
    let cell = resolved(args.cell(name)?, dir.as_deref(), given.is_some())?;
    let prepared = prepare(&cell, &track, &config, given)?;
    let (summary, _, _) = py.detach(|| prepared.run_all(false))?;
    convert::to_py(py, &summary)
}

/// The cell's run: with the reference `given` (a `kfc.Trajectory`), or the one the cell describes.
fn prepare<'a>(
    cell: &'a Cell,
    track: &'a kfc_trajectory::Track,
    config: &SimConfig,
    given: Option<kfc_trajectory::Trajectory>,
) -> Result<experiment::CellRun<'a>, Error> {
    Ok(match given {
        Some(traj) => experiment::CellRun::with_reference(cell, track, config, traj),
        None => experiment::CellRun::new(cell, track, config)?,
    })
}

/// `cell` with its race line found in `dir`, unless its reference is `given`.
fn resolved(mut cell: Cell, dir: Option<&std::path::Path>, given: bool) -> Result<Cell, Error> {
    if !given {
        cell.resolve_reference(dir)?;
    }
    Ok(cell)
}

/// `kind` as `run` takes it: a kind's name, or a `kfc.Trajectory` to follow as it is.
fn reference_arg(kind: &Bound<'_, PyAny>) -> Result<(String, Option<kfc_trajectory::Trajectory>), Error> {
    if let Ok(t) = kind.cast::<Trajectory>() {
        let inner = t.get().inner.clone();
        return Ok((inner.kind().as_str().to_string(), Some(inner)));
    }
    Ok((kind.extract()?, None))
}

/// `speed` as `run` takes it: needed by the planned kinds, not by race lines or a trajectory.
fn speed_arg(kind: &str, speed: Option<f64>, given: bool) -> Result<f64, Error> {
    match (kind, speed) {
        ("feasible" | "infeasible", None) if !given => {
            Err(Error::Settings(format!("a {kind} reference needs `speed` (V_max or the average speed, m/s)")))
        }
        (_, s) => Ok(s.unwrap_or(0.0)),
    }
}

/// One closed-loop run with its trace: the run `kfc run --trace` records (seed `seed`), as
/// `(trace, metrics)`: `trace` a dict of numpy arrays, one value per control step (`t_s`,
/// `x_m`, `y_m`, `theta_rad`, `v_mps`, `ref_x_m`, ..., `err_t_m`, `err_p_m`, `err_c_m`,
/// `step_ns`), `metrics` the run's metrics dict. Arguments as `run`; `controller` may also be
/// a `kfc.Controller` (reset, then driven by the Rust runner).
#[pyfunction]
#[pyo3(signature = (track, kind, speed = None, controller = None, plant = "dynamic", seed = Int(1), start = "flying",
    amax = None, umin = None, nmpc_n = None, nmpc_dt = None, config = None, no_noise = false, delay_steps = None,
    tracks_dir = None, sensing = None, plant_mu_scale = None, speed_scale = 1.0))]
#[allow(clippy::too_many_arguments)]
pub fn run_trace<'py>(
    py: Python<'py>,
    track: &Bound<'py, PyAny>,
    kind: &Bound<'py, PyAny>,
    speed: Option<f64>,
    controller: Option<&Bound<'py, PyAny>>,
    plant: &str,
    seed: Int<u64>,
    start: &str,
    amax: Option<f64>,
    umin: Option<f64>,
    nmpc_n: Option<Int<usize>>,
    nmpc_dt: Option<f64>,
    config: Option<&Bound<'py, PyAny>>,
    no_noise: bool,
    delay_steps: Option<Int<u32>>,
    tracks_dir: Option<PathBuf>,
    sensing: Option<&str>,
    plant_mu_scale: Option<f64>,
    speed_scale: f64,
) -> Result<(Bound<'py, PyAny>, Bound<'py, PyAny>), Error> {
    let delay_steps = delay_steps.map(|d| d.0);
    let config = sim_config(config, Overrides { no_noise, delay_steps, sensing, plant_mu_scale })?;
    let (kind, given) = reference_arg(kind)?;
    let dir = track::tracks_dir(tracks_dir);
    let (track, name) = track_arg(track, dir.clone())?;
    let speed = speed_arg(&kind, speed, given.is_some())?;
    let instance = controller.and_then(|c| c.cast::<Controller>().ok());
    let by_name: String = match (controller, instance) {
        (Some(c), None) => c.extract()?,
        _ => ControllerKind::Kfc.as_str().to_string(),
    };
    let args = CellArgs {
        kind: &kind,
        speed,
        speed_scale,
        controller: &by_name,
        plant,
        runs: 1,
        seed: seed.0,
        start,
        amax,
        umin,
        nmpc_n: nmpc_n.map(|n| n.0),
        nmpc_dt,
    };
    let cell = resolved(args.cell(name)?, dir.as_deref(), given.is_some())?;
    let prepared = prepare(&cell, &track, &config, given)?;
    let result = match instance {
        Some(c) => {
            let mut c = c.borrow_mut();
            c.with_dyn(|c| prepared.run(0, Some(c), true))?
        }
        None => py.detach(|| prepared.run(0, None, true))?,
    };
    let trace = convert::columns(py, &result.trace.unwrap_or_default())?.into_any();
    Ok((trace, convert::to_py(py, &result.metrics)?))
}

/// The reference a run of these arguments follows (feasible references use the friction bound
/// on the kinematic plant and the calibrated hyperbola on the dynamic plant).
#[pyfunction]
#[pyo3(signature = (track, kind, speed, plant = "dynamic", amax = None, umin = None, config = None, tracks_dir = None))]
#[allow(clippy::too_many_arguments)]
pub fn reference(
    track: &Bound<'_, PyAny>,
    kind: &str,
    speed: f64,
    plant: &str,
    amax: Option<f64>,
    umin: Option<f64>,
    config: Option<&Bound<'_, PyAny>>,
    tracks_dir: Option<PathBuf>,
) -> Result<Trajectory, Error> {
    let config = sim_config(config, Overrides::default())?;
    let (track, name) = track_arg(track, tracks_dir)?;
    let args = CellArgs {
        kind,
        speed,
        speed_scale: 1.0,
        controller: "kfc",
        plant,
        runs: 1,
        seed: 1,
        start: "flying",
        amax,
        umin,
        nmpc_n: None,
        nmpc_dt: None,
    };
    Ok(Trajectory { inner: experiment::reference(&args.cell(name)?, &track, &config)? })
}

/// The cells of the paper's Tables I-IV (`tables`: a subset such as `["III", "IV"]`), as a list
/// of dicts that `run_grid` takes back (and `pandas.DataFrame` loads).
#[pyfunction]
#[pyo3(signature = (controllers = None, plant = "dynamic", runs = Int(5), seed = Int(1), amax = 2.0, start = "flying", tables = None))]
#[allow(clippy::too_many_arguments)]
pub fn paper_cells<'py>(
    py: Python<'py>,
    controllers: Option<Vec<String>>,
    plant: &str,
    runs: Int<u32>,
    seed: Int<u64>,
    amax: f64,
    start: &str,
    tables: Option<Vec<String>>,
) -> Result<Bound<'py, PyAny>, Error> {
    let mut spec = PaperGrid {
        plant: parse(plant)?,
        runs: runs.0,
        seed: seed.0,
        a_max_large_mps2: amax,
        start: parse(start)?,
        ..PaperGrid::default()
    };
    if let Some(names) = controllers {
        spec.controllers = names.iter().map(|n| parse::<ControllerKind>(n)).collect::<Result<_, _>>()?;
    }
    let mut cells = spec.cells();
    if let Some(tables) = tables {
        cells.retain(|c| c.table.as_ref().is_some_and(|t| tables.iter().any(|x| x.eq_ignore_ascii_case(t))));
    }
    convert::to_py(py, &cells)
}

/// Run the `cells` (dicts as `paper_cells` gives them) on `jobs` threads (default: every core)
/// and return one summary dict per cell, in order: records for `pandas.DataFrame`. The
/// overrides are `run`'s.
#[pyfunction]
#[pyo3(signature = (cells, config = None, jobs = None, no_noise = false, delay_steps = None, tracks_dir = None,
    sensing = None, plant_mu_scale = None))]
#[allow(clippy::too_many_arguments)]
pub fn run_grid<'py>(
    py: Python<'py>,
    cells: &Bound<'py, PyAny>,
    config: Option<&Bound<'py, PyAny>>,
    jobs: Option<Int<usize>>,
    no_noise: bool,
    delay_steps: Option<Int<u32>>,
    tracks_dir: Option<PathBuf>,
    sensing: Option<&str>,
    plant_mu_scale: Option<f64>,
) -> Result<Bound<'py, PyAny>, Error> {
    let cells: Vec<Cell> = convert::from_py_value("cells", cells)?;
    let delay_steps = delay_steps.map(|d| d.0);
    let config = sim_config(config, Overrides { no_noise, delay_steps, sensing, plant_mu_scale })?;
    let dir = track::tracks_dir(tracks_dir);
    let jobs = jobs.map(|j| j.0).unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    let summaries = py.detach(|| grid::run_grid(&cells, dir.as_deref(), &config, jobs, &|_, _| {}))?;
    if summaries.is_empty() {
        return Ok(PyList::empty(py).into_any());
    }
    convert::to_py(py, &summaries)
}

/// The calibration experiment on the dynamic car: full-lock arcs at a set of speeds and the
/// fitted `u_max(κ)` hyperbola (`fit`, usable as a `Trajectory.feasible` limit). `vehicle`: a
/// dict of the car's `DynamicParams`; `settings`: a dict of `CalibrationSettings`.
#[pyfunction]
#[pyo3(signature = (vehicle = None, settings = None))]
pub fn calibrate<'py>(
    py: Python<'py>,
    vehicle: Option<&Bound<'py, PyAny>>,
    settings: Option<&Bound<'py, PyAny>>,
) -> Result<Bound<'py, PyAny>, Error> {
    let vehicle: kfc_sim::DynamicParams = convert::from_py("vehicle", vehicle)?;
    let settings: kfc_sim::CalibrationSettings = convert::from_py("settings", settings)?;
    let result = py.detach(|| kfc_sim::calibrate(&vehicle, &settings))?;
    convert::to_py(py, &result)
}

/// The simulator's default configuration as a dict (every section and field of `SimConfig`,
/// the shape `config` arguments take).
#[pyfunction]
pub fn default_config(py: Python<'_>) -> Result<Bound<'_, PyAny>, Error> {
    convert::to_py(py, &SimConfig::default())
}

/// Read an MCAP log of the control loop (as `kfc-car` writes it) and compute the paper's
/// metrics from it: a dict with the file, track, controller, the `kfc.run` metadata, message
/// counts per topic, loop health counted as the car's report counts it (`ticks`: run ticks,
/// `stop_brake_ticks`, `state_ticks`, `accepted_state_ticks`, `brake_ticks`, `episodes`,
/// `faults` by name, deadline misses, dropped records, sequence gaps, `truncated` for a file cut
/// short by a kill, read up to its last flush) and `metrics` (the same fields as a run's, from
/// the run ticks with an accepted state; `None` when there is none). Raises `kfc.LogError`
/// naming the file.
#[pyfunction]
pub fn read_log(py: Python<'_>, path: PathBuf) -> Result<Bound<'_, PyAny>, Error> {
    let summary = py.detach(|| kfc_sim::log::summarize(&path))?;
    convert::to_py(py, &summary)
}
