//! Closed-loop runs, experiment grids and calibration: the simulator's functions with the same
//! arguments and results as `kfc run`, `kfc grid` and `kfc calibrate`.

use std::path::PathBuf;

use kfc_sim::PaperGrid;
use kfc_sim::{Cell, ControllerKind, Overrides, SimConfig};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::controller::Controller;
use crate::convert::{self, Int};
use crate::error::Error;
use crate::track::{self, Track};
use crate::trajectory::Trajectory;

/// Python's keyword for a spec field where it is the CLI's flag rather than the field's name;
/// every other keyword of `run`, `run_trace` and `reference` is a `RunSpec` field as it is
/// (`controller`, `plant`, `runs`, `seed`, `start`, `speed_scale`, `u_min_mps`, ...).
const KEYWORDS: [(&str, &str); 4] =
    [("amax", "a_max_mps2"), ("umin", "u_min_mps"), ("nmpc_n", "nmpc_horizon"), ("nmpc_dt", "nmpc_dt_s")];

/// The configuration as the CLI builds it: the `SimConfig` dict, then the CLI's overrides.
#[allow(clippy::too_many_arguments)]
fn sim_config(
    config: Option<&Bound<'_, PyAny>>,
    no_noise: bool,
    delay_steps: Option<Int<u32>>,
    sensing: Option<&str>,
    plant_mu_scale: Option<f64>,
) -> Result<SimConfig, Error> {
    let config: SimConfig = convert::from_py("config", config)?;
    let sensing = sensing.map(|s| s.parse().map_err(Error::Settings)).transpose()?;
    let overrides = Overrides { no_noise, delay_steps: delay_steps.map(|d| d.0), sensing, plant_mu_scale };
    Ok(config.overridden(&overrides)?)
}

/// A `kfc.Track`, or a name or path resolved as the CLI does; with the name a cell records.
fn track_arg(
    track: &Bound<'_, PyAny>,
    tracks_dir: Option<&std::path::Path>,
) -> Result<(kfc_trajectory::Track, String), Error> {
    if let Ok(t) = track.cast::<Track>() {
        let inner = t.get().inner.clone();
        let name = inner.name.clone();
        return Ok((inner, name));
    }
    let name: String = track.extract()?;
    Ok((kfc_trajectory::Track::resolve(&name, tracks_dir)?, name))
}

/// A keyword's value as JSON for the spec's serde: an integral float becomes an integer (`runs
/// = 4e9` is the count 4000000000, and the spec's own range check names it), numpy scalars their
/// Python value, paths their text.
fn plain(value: &Bound<'_, PyAny>) -> Result<serde_json::Value, Error> {
    use serde_json::Value;
    if value.is_none() {
        return Ok(Value::Null);
    }
    if let Ok(b) = value.cast::<pyo3::types::PyBool>() {
        return Ok(Value::Bool(b.is_true()));
    }
    if let Ok(s) = value.extract::<String>() {
        return Ok(Value::String(s));
    }
    if value.is_instance_of::<pyo3::types::PyFloat>() {
        let f: f64 = value.extract()?;
        return Ok(if f.is_finite() && f.fract() == 0.0 && f.abs() < 9.0e15 {
            Value::from(f as i64)
        } else {
            serde_json::Number::from_f64(f).map_or(Value::Null, Value::Number)
        });
    }
    if value.hasattr("__index__")? {
        let i: i128 = value.call_method0("__index__")?.extract()?;
        return Ok(i64::try_from(i)
            .map(Value::from)
            .or_else(|_| u64::try_from(i).map(Value::from))
            .unwrap_or(Value::Null));
    }
    if value.hasattr("__fspath__")? {
        return Ok(Value::String(value.call_method0("__fspath__")?.extract()?));
    }
    if value.hasattr("__float__")? {
        let f: f64 = value.call_method0("__float__")?.extract()?;
        return Ok(serde_json::Number::from_f64(f).map_or(Value::Null, Value::Number));
    }
    let kind = value.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
    Err(Error::Settings(format!("a value of type {kind} is not a number, a name or a path")))
}

/// The cell that `track`, `kind`, `speed` and the keywords `spec` describe, mapped onto the
/// `RunSpec` fields ([`KEYWORDS`]; an unknown keyword is an error naming it), its race line found
/// unless the reference is `given`.
fn cell_of(
    name: String,
    kind: &str,
    speed: Option<f64>,
    given: bool,
    spec: Option<&Bound<'_, PyDict>>,
    dir: Option<&std::path::Path>,
) -> Result<Cell, Error> {
    // The kind's name is parsed by the core, whose message lists the valid ones.
    let kind: kfc_trajectory::Kind = kind.parse().map_err(Error::Settings)?;
    let planned = matches!(kind, kfc_trajectory::Kind::Feasible | kfc_trajectory::Kind::Infeasible);
    if planned && speed.is_none() && !given {
        return Err(Error::Settings(format!("a {kind} reference needs `speed` (V_max or the average speed, m/s)")));
    }
    let mut fields = serde_json::Map::new();
    fields.insert("track".into(), name.into());
    fields.insert("kind".into(), kind.as_str().into());
    fields.insert("speed_mps".into(), speed.unwrap_or(0.0).into());
    for (key, value) in spec.into_iter().flat_map(|d| d.iter()) {
        let key: String = key.extract()?;
        let field = KEYWORDS.iter().find(|(k, _)| *k == key).map_or(key.as_str(), |(_, f)| *f).to_string();
        let value = plain(&value).map_err(|e| Error::Settings(format!("`{key}`: {}", message(e))))?;
        if !value.is_null() {
            fields.insert(field, value);
        }
    }
    let mut cell: Cell = convert::parse("run", &serde_json::Value::Object(fields).to_string())?;
    cell.validate()?;
    if !given {
        cell.resolve_reference(dir)?;
    }
    Ok(cell)
}

fn message(e: Error) -> String {
    match e {
        Error::Settings(m) | Error::Sim(m) | Error::Track(m) | Error::Trajectory(m) | Error::Log(m) => m,
        Error::Py(e) => e.to_string(),
        Error::Step(e) => e.to_string(),
    }
}

/// `kind` as `run` takes it: a kind's name, or a `kfc.Trajectory` to follow as it is.
fn reference_arg(kind: &Bound<'_, PyAny>) -> Result<(String, Option<kfc_trajectory::Trajectory>), Error> {
    if let Ok(t) = kind.cast::<Trajectory>() {
        let inner = t.get().inner.clone();
        return Ok((inner.kind().as_str().to_string(), Some(inner)));
    }
    Ok((kind.extract()?, None))
}

/// The cell's run: with the reference `given` (a `kfc.Trajectory`), or the one the cell describes.
fn prepare<'a>(
    cell: &'a Cell,
    track: &'a kfc_trajectory::Track,
    config: &SimConfig,
    given: Option<kfc_trajectory::Trajectory>,
) -> Result<kfc_sim::CellRun<'a>, Error> {
    Ok(match given {
        Some(traj) => kfc_sim::CellRun::with_reference(cell, track, config, traj),
        None => kfc_sim::CellRun::new(cell, track, config)?,
    })
}

/// Closed-loop runs of one controller on one track, summarized: the dict `kfc run --json`
/// prints, for the same arguments. `kind`: `"feasible"`, `"infeasible"`, `"raceline"` or a
/// `kfc.Trajectory` to follow as it is; `speed`: V_max or the average speed, m/s. The keywords
/// `spec` are the run's (`RunSpec`) fields: `controller`, `plant`, `runs`, `seed`, `start`,
/// `speed_scale`, `amax` (a_max, m/s²), `umin` (u_min, m/s), `nmpc_n`, `nmpc_dt`, or any field
/// by its own name; an unknown keyword raises `kfc.SettingsError` naming it. `config` is a dict
/// of the `SimConfig`; `no_noise`, `delay_steps`, `sensing` and `plant_mu_scale` are the CLI's
/// overrides. `track` is a `kfc.Track` or a name / path looked up in `tracks_dir` (default
/// `$KFC_TRACKS_DIR`).
#[pyfunction]
#[pyo3(signature = (track, kind, speed = None, **options))]
pub fn run<'py>(
    py: Python<'py>,
    track: &Bound<'py, PyAny>,
    kind: &Bound<'py, PyAny>,
    speed: Option<f64>,
    options: Option<&Bound<'py, PyDict>>,
) -> Result<Bound<'py, PyAny>, Error> {
    let s = Setup::of(track, kind, speed, options)?;
    let prepared = prepare(&s.cell, &s.track, &s.config, s.given)?;
    let (summary, _, _) = py.detach(|| prepared.run_all(false))?;
    convert::to_py(py, &summary)
}

/// The keywords of `run`, `run_trace` and `reference` that are not the run's spec: the
/// configuration dict, the CLI's overrides of it, and where tracks are looked up.
const OPTIONS: [&str; 6] = ["config", "no_noise", "delay_steps", "sensing", "plant_mu_scale", "tracks_dir"];

/// What `run`, `run_trace` and `reference` run: the configuration (the `config` dict, then the
/// CLI's overrides), the track, the cell of the arguments (every other keyword a `RunSpec`
/// field) and the reference when it is given as a `kfc.Trajectory`.
struct Setup {
    config: SimConfig,
    track: kfc_trajectory::Track,
    cell: Cell,
    given: Option<kfc_trajectory::Trajectory>,
}

impl Setup {
    fn of(
        track: &Bound<'_, PyAny>,
        kind: &Bound<'_, PyAny>,
        speed: Option<f64>,
        options: Option<&Bound<'_, PyDict>>,
    ) -> Result<Self, Error> {
        let spec = match options {
            Some(d) => d.copy()?,
            None => PyDict::new(track.py()),
        };
        let mut taken = std::collections::BTreeMap::new();
        for key in OPTIONS {
            if let Some(v) = spec.get_item(key)? {
                spec.del_item(key)?;
                if !v.is_none() {
                    taken.insert(key, v);
                }
            }
        }
        let get = |key: &str| taken.get(key);
        let config = sim_config(
            get("config"),
            get("no_noise").map(|v| v.extract::<bool>()).transpose()?.unwrap_or(false),
            get("delay_steps").map(|v| v.extract::<Int<u32>>()).transpose()?,
            get("sensing").map(|v| v.extract::<String>()).transpose()?.as_deref(),
            get("plant_mu_scale").map(|v| v.extract::<f64>()).transpose()?,
        )?;
        let dir = track::tracks_dir(get("tracks_dir").map(|v| v.extract::<PathBuf>()).transpose()?);
        let (kind, given) = reference_arg(kind)?;
        let (track, name) = track_arg(track, dir.as_deref())?;
        let cell = cell_of(name, &kind, speed, given.is_some(), Some(&spec), dir.as_deref())?;
        Ok(Self { config, track, cell, given })
    }
}

/// One closed-loop run with its trace: the run `kfc run --trace` records (seed `seed`), as
/// `(trace, metrics)`: `trace` a dict of numpy arrays, one value per control step (`t_s`,
/// `x_m`, `y_m`, `theta_rad`, `v_mps`, `ref_x_m`, ..., `err_t_m`, `err_p_m`, `err_c_m`,
/// `step_ns`), `metrics` the run's metrics dict. Arguments as `run` (one run: `runs` is not
/// one of them); `controller` may also be a `kfc.Controller` (reset, then driven by the Rust
/// runner).
#[pyfunction]
#[pyo3(signature = (track, kind, speed = None, *, controller = None, **options))]
pub fn run_trace<'py>(
    py: Python<'py>,
    track: &Bound<'py, PyAny>,
    kind: &Bound<'py, PyAny>,
    speed: Option<f64>,
    controller: Option<&Bound<'py, PyAny>>,
    options: Option<&Bound<'py, PyDict>>,
) -> Result<(Bound<'py, PyAny>, Bound<'py, PyAny>), Error> {
    let options = match options {
        Some(d) => d.copy()?,
        None => PyDict::new(py),
    };
    if options.contains("runs")? {
        return Err(Error::Settings("run_trace records one run: `runs` is not one of its arguments".into()));
    }
    let instance = controller.and_then(|c| c.cast::<Controller>().ok());
    if let (Some(c), None) = (controller, &instance) {
        options.set_item("controller", c)?;
    }
    let s = Setup::of(track, kind, speed, Some(&options))?;
    let prepared = prepare(&s.cell, &s.track, &s.config, s.given)?;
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
/// on the kinematic plant and the calibrated hyperbola on the dynamic plant). Keywords as
/// `run`'s (`plant`, `amax`, `umin`, `speed_scale`, ...).
#[pyfunction]
#[pyo3(signature = (track, kind, speed = None, **options))]
pub fn reference(
    track: &Bound<'_, PyAny>,
    kind: &Bound<'_, PyAny>,
    speed: Option<f64>,
    options: Option<&Bound<'_, PyDict>>,
) -> Result<Trajectory, Error> {
    if kind.cast::<Trajectory>().is_ok() {
        return Err(Error::Settings("reference plans from a kind's name; a kfc.Trajectory is one already".into()));
    }
    let s = Setup::of(track, kind, speed, options)?;
    Ok(Trajectory { inner: kfc_sim::reference(&s.cell, &s.track, &s.config)? })
}

/// The cells of the paper's Tables I-IV, our R and X (`tables`: a subset such as `["III", "R"]`;
/// default I-IV), as `kfc grid --tables` lists them (`kfc_sim::PaperGrid::cells_of`), as a
/// list of dicts that `run_grid` takes back (and `pandas.DataFrame` loads). The defaults are
/// `kfc grid`'s: controllers kfc and nmpc, 5 runs, the paper's a_max (2 m/s² on Table I, 0.5 on
/// Table III; `amax` sets both, as `kfc grid --amax`). Table X runs every `*.csv` of the folder
/// `references` (default `$KFC_REFERENCES_DIR`), each on the track its name begins with, looked
/// up in `tracks_dir` (default `$KFC_TRACKS_DIR`).
#[pyfunction]
#[pyo3(signature = (controllers = None, plant = None, runs = None, seed = None, amax = None, start = None, tables = None,
    references = None, tracks_dir = None))]
#[allow(clippy::too_many_arguments)]
pub fn paper_cells<'py>(
    py: Python<'py>,
    controllers: Option<Vec<String>>,
    plant: Option<&str>,
    runs: Option<Int<u32>>,
    seed: Option<Int<u64>>,
    amax: Option<f64>,
    start: Option<&str>,
    tables: Option<Vec<String>>,
    references: Option<PathBuf>,
    tracks_dir: Option<PathBuf>,
) -> Result<Bound<'py, PyAny>, Error> {
    let parse = |s: &str| s.parse().map_err(Error::Settings);
    let defaults = PaperGrid::default();
    let mut spec = PaperGrid {
        plant: plant.map(parse).transpose()?.unwrap_or(defaults.plant),
        runs: runs.map_or(defaults.runs, |r| r.0),
        seed: seed.map_or(defaults.seed, |s| s.0),
        start: start.map(|s| s.parse().map_err(Error::Settings)).transpose()?.unwrap_or(defaults.start),
        references: kfc_stack::references_dir(references),
        ..defaults
    };
    if let Some(names) = controllers {
        spec.controllers =
            names.iter().map(|n| n.parse::<ControllerKind>().map_err(Error::Settings)).collect::<Result<_, _>>()?;
    }
    if let Some(a) = amax {
        spec = spec.with_a_max(a);
    }
    let dir = track::tracks_dir(tracks_dir);
    let cells = spec.cells_of(&tables.unwrap_or_default(), dir.as_deref())?;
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
    let config = sim_config(config, no_noise, delay_steps, sensing, plant_mu_scale)?;
    let dir = track::tracks_dir(tracks_dir);
    let jobs = jobs.map(|j| j.0).unwrap_or_else(|| std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1));
    let summaries = py.detach(|| kfc_sim::run_grid(&cells, dir.as_deref(), &config, jobs, &|_, _| {}))?;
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
    let summary = py.detach(|| kfc_stack::log::summarize(&path))?;
    convert::to_py(py, &summary)
}
