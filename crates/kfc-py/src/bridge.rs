//! The car's TOML file and the simulated car of `python -m kfc.bridge`, in Rust: `kfc.car_config`
//! and `kfc.car_reference` read and validate a `car.toml` with the loader `kfc-car` uses
//! (`kfc_stack::car_config::CarConfig`), `kfc.quantile` is the project's nearest-rank quantile,
//! and `kfc.BridgeSim` is everything `python -m kfc.bridge` does except the wire: the dynamic
//! plant in 1 ms steps on an absolute grid, the watchdog, the publication grid and the report.
//! Python keeps only the iceoryx2 services, the message structs and the signals.
//!
//! The watchdog is the one `kfc-bridge-sim` (`bins/bridge-sim/src/main.rs`) runs,
//! [`kfc_sim::CommandWatch`]. The pacing grid here ([`Grid`]) is the caller's to sleep on (Python
//! sleeps, then calls `step`), where `kfc-bridge-sim` sleeps inside `kfc_car::clock::Pacer`;
//! kfc-py does not link kfc-car (only the loop binaries touch iceoryx2).

use std::path::PathBuf;
use std::sync::{Mutex, PoisonError};

use kfc_core::{Command, DriveMode, State};
use kfc_sim::{DynamicPlant, SimPlant};
use kfc_stack::ConfigFileError;
use kfc_stack::car_config::CarConfig;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::convert;
use crate::error::Error;
use crate::track::Track;
use crate::trajectory::Trajectory;

/// The plant's integration step and the pacing period, ns (1 ms, as `kfc-bridge-sim`).
pub const STEP_NS: u64 = kfc_sim::BRIDGE_STEP_NS;

/// A configuration error as `kfc.SettingsError` (through [`Error`]'s conversion) with the
/// place as data: `file`, `line` (`None` when the problem is not at a line) and `field` (the
/// dotted path, `transport.command_timeout_s`; empty for the file as a whole) attributes.
fn config_error(e: ConfigFileError) -> Error {
    let (file, line, field) = (e.file.clone(), e.line, e.field.clone());
    let err: PyErr = Error::from(e).into();
    Python::attach(|py| {
        let value = err.value(py);
        // An exception instance takes attributes; nothing here can fail but a MemoryError.
        let _ = value.setattr("file", file);
        let _ = value.setattr("line", line);
        let _ = value.setattr("field", field);
    });
    Error::Py(err)
}

/// Read and validate the car's TOML file (`None`: the defaults).
fn load(path: Option<PathBuf>) -> Result<CarConfig, Error> {
    CarConfig::load(path.as_deref()).map_err(config_error)
}

/// The car's TOML file (`kfc-car --config`), read and validated as `kfc-car` reads it, as a
/// dict of every section with the defaults filled (`vehicle`, `controller`, `kfc`, `kfc_path`,
/// `fallback`, `nmpc`, `trajectory`, `monitor`, `transport`, `log`, `realtime`,
/// `limit_speed_factor`, `calibrated_limit`); `path=None` gives the defaults. A bad file raises
/// `kfc.SettingsError` whose message is `file:line: [section] field: problem` and whose
/// attributes `file`, `line` and `field` hold the place.
#[pyfunction]
#[pyo3(signature = (path = None))]
pub fn car_config(py: Python<'_>, path: Option<PathBuf>) -> Result<Bound<'_, PyAny>, Error> {
    let config = load(path)?;
    convert::to_py(py, &config)
}

/// The track and the reference of the car's TOML file's `[trajectory]`, planned exactly as
/// `kfc-car` plans them (a timed-samples file when `reference` is set, a race line, or a
/// feasible / infeasible reference on the dynamic car's curvature speed limit), as
/// `(kfc.Track, kfc.Trajectory)`. Raises `kfc.SettingsError` naming file, line and field (an
/// unknown track or a bad samples file included).
#[pyfunction]
#[pyo3(signature = (path = None))]
pub fn car_reference(path: Option<PathBuf>) -> Result<(Track, Trajectory), Error> {
    let (track, traj) = load(path)?.trajectory().map_err(config_error)?;
    Ok((Track { inner: track }, Trajectory { inner: traj }))
}

/// The `p`-quantile (`p` in [0, 1]) of `values` by nearest rank, the project's
/// (`kfc_stack::metrics::quantile_sorted`, the statistic of every p99 the stack reports): the
/// value of rank `ceil(p n)` (at least 1) in ascending order; 0 when `values` is empty.
#[pyfunction]
pub fn quantile(mut values: Vec<f64>, p: f64) -> Result<f64, Error> {
    if !(0.0..=1.0).contains(&p) {
        return Err(Error::Settings(format!("quantile p = {p}: must be in [0, 1]")));
    }
    values.sort_by(f64::total_cmp);
    Ok(kfc_stack::metrics::quantile_sorted(&values, p))
}

/// The step grid `t0 + k · STEP_NS` (`t0`: the first step) and the publication grid, every
/// `publish_every` steps. A late step takes the steps it missed in one go, on the same grid,
/// and a publication missed by a late step goes out at the next step.
#[derive(Clone, Copy, Debug)]
struct Grid {
    t0_ns: Option<u64>,
    /// Index of the last step.
    index: u64,
    publish_every: u64,
    next_publish: u64,
}

impl Grid {
    fn new(publish_every: u64) -> Self {
        Self { t0_ns: None, index: 0, publish_every: publish_every.max(1), next_publish: 0 }
    }

    /// When the next step is due, ns (0 before the first: now).
    fn deadline_ns(&self) -> u64 {
        self.t0_ns.map_or(0, |t0| t0 + (self.index + 1) * STEP_NS)
    }

    /// Take a step at `now_ns`: its index (0 for the first; at least the last + 1, more when
    /// late) and whether it publishes.
    fn step(&mut self, now_ns: u64) -> (u64, bool) {
        self.index = match self.t0_ns {
            None => {
                self.t0_ns = Some(now_ns);
                0
            }
            Some(t0) => (self.index + 1).max(now_ns.saturating_sub(t0) / STEP_NS),
        };
        let publish = self.index >= self.next_publish;
        if publish {
            self.next_publish = (self.index / self.publish_every + 1) * self.publish_every;
        }
        (self.index, publish)
    }
}

/// The simulated car behind the wire, without the wire: [`Sim::step`] is one step of
/// `python -m kfc.bridge`'s loop.
struct Sim {
    prefix: String,
    command_timeout_s: f64,
    start: State,
    plant: DynamicPlant,
    watch: kfc_sim::CommandWatch,
    grid: Grid,
    last_index: u64,
    end_index: Option<u64>,
    seq: u64,
    last_stamp_ns: Option<u64>,
    /// Intervals between publications, ns.
    periods_ns: Vec<u64>,
}

/// One step's outcome: the state to publish (when `publish`), the watchdog, the notice.
struct Step {
    index: u64,
    publish: bool,
    seq: u64,
    stamp_ns: u64,
    state: State,
    yaw_rate_radps: f64,
    steer_rad: f64,
    braking: bool,
    notice: Option<kfc_sim::WatchNotice>,
    done: bool,
}

impl Sim {
    fn new(
        config: Option<PathBuf>,
        prefix: Option<String>,
        start_t_s: f64,
        duration_s: Option<f64>,
    ) -> Result<Self, Error> {
        kfc_stack::car_config::check_run_seconds("duration_s =", duration_s).map_err(Error::Settings)?;
        if !start_t_s.is_finite() {
            return Err(Error::Settings(format!("start_t_s = {start_t_s}: must be finite")));
        }
        let mut config = load(config)?;
        if let Some(p) = prefix {
            config.transport.prefix = p;
            config.validate().map_err(config_error)?;
        }
        let (_, traj) = config.trajectory().map_err(config_error)?;
        let start = kfc_sim::start_state(&traj, config.trajectory.start, start_t_s);
        let mut plant = DynamicPlant::new(config.stack.vehicle)?;
        plant.reset(&start);
        let tr = &config.transport;
        let publish_every = kfc_sim::publish_every(tr.state_rate_hz);
        Ok(Self {
            prefix: tr.prefix.clone(),
            command_timeout_s: tr.command_timeout_s,
            start,
            plant,
            watch: kfc_sim::CommandWatch::new((tr.command_timeout_s * 1e9) as u64),
            grid: Grid::new(publish_every),
            last_index: 0,
            end_index: duration_s.map(|d| (d * 1e9 / STEP_NS as f64) as u64),
            seq: 0,
            last_stamp_ns: None,
            periods_ns: Vec::new(),
        })
    }

    /// One step at `now_ns` with the newest `command` (if one came): the watchdog, the plant
    /// advanced over the time since the last step (held before the first command), and the
    /// state to publish when the step is on the publication grid (stamped `now_ns`).
    fn step(&mut self, now_ns: u64, command: Option<Command>) -> Step {
        let (index, publish) = self.grid.step(now_ns);
        let notice = self.watch.poll(command, now_ns);
        if self.watch.commanded {
            let steps = index.saturating_sub(self.last_index).max(1);
            self.plant.advance(&self.watch.applied, steps as f64 * STEP_NS as f64 * 1e-9);
        }
        self.last_index = index;
        if publish {
            self.seq += 1;
            if let Some(last) = self.last_stamp_ns {
                self.periods_ns.push(now_ns.saturating_sub(last));
            }
            self.last_stamp_ns = Some(now_ns);
        }
        Step {
            index,
            publish,
            seq: if publish { self.seq } else { 0 },
            stamp_ns: now_ns,
            state: self.plant.state(),
            yaw_rate_radps: self.plant.yaw_rate_radps(),
            steer_rad: self.plant.steer_rad(),
            braking: self.watch.tripped,
            notice,
            done: self.end_index.is_some_and(|e| index >= e),
        }
    }

    /// The nominal interval between publications, ns.
    fn nominal_ns(&self) -> u64 {
        self.grid.publish_every * STEP_NS
    }

    /// Median, p99 (nearest rank, [`kfc_stack::metrics::step_stats_us`]) and maximum of the
    /// publication intervals and of their distances from the nominal one, µs; NaN before two
    /// publications.
    fn period_stats_us(&self) -> ((f64, f64, f64), (f64, f64, f64)) {
        if self.periods_ns.is_empty() {
            return ((f64::NAN, f64::NAN, f64::NAN), (f64::NAN, f64::NAN, f64::NAN));
        }
        let nominal = self.nominal_ns();
        let jitter: Vec<u64> = self.periods_ns.iter().map(|&d| d.abs_diff(nominal)).collect();
        (kfc_stack::metrics::step_stats_us(&self.periods_ns), kfc_stack::metrics::step_stats_us(&jitter))
    }
}

/// The state `python -m kfc.bridge` publishes after a step, and what the watchdog did.
#[pyclass(module = "kfc", frozen, get_all)]
pub struct BridgeTick {
    /// The step's index on the 1 ms grid (0: the first step).
    pub index: u64,
    /// The step is on the publication grid: publish the state below.
    pub publish: bool,
    /// The publication's `seq` (from 1; 0 when not publishing).
    pub seq: u64,
    /// The state's stamp: the `now_ns` of the step, `CLOCK_MONOTONIC` ns.
    pub stamp_ns: u64,
    /// Rear-axle position, m.
    pub x_m: f64,
    /// Rear-axle position, m.
    pub y_m: f64,
    /// Heading, rad.
    pub theta_rad: f64,
    /// Forward speed of the rear axle, m/s.
    pub v_mps: f64,
    /// Yaw rate, rad/s.
    pub yaw_rate_radps: f64,
    /// Steering angle, rad.
    pub steer_rad: f64,
    /// The watchdog brakes (no command for longer than the timeout): clean up dead nodes.
    pub braking: bool,
    /// A line for stderr (the watchdog tripped or released), without the program's name.
    pub notice: Option<String>,
    /// The duration is over: stop.
    pub done: bool,
}

#[pymethods]
impl BridgeTick {
    fn __repr__(&self) -> String {
        format!(
            "BridgeTick(index={}, publish={}, seq={}, x_m={:.3}, y_m={:.3}, v_mps={:.3}, braking={})",
            self.index,
            self.publish,
            self.seq,
            self.x_m,
            self.y_m,
            self.v_mps,
            if self.braking { "True" } else { "False" }
        )
    }
}

/// A command as the Python `kfc.bridge.Command` carries it (`mode`: `"drive"`, `"brake"` or
/// `"idle"`, anything else brakes; `speed_mps`, `steer_rad`, `accel_mps2`); a non-finite
/// number reads as brake, as on the wire (`kfc_car::wire::CommandMsg::command`).
fn command_of(obj: &Bound<'_, PyAny>) -> PyResult<Command> {
    let mode: String = obj.getattr("mode")?.extract()?;
    let mode = match mode.as_str() {
        "drive" => DriveMode::Drive,
        "idle" => DriveMode::Idle,
        _ => DriveMode::Brake,
    };
    let c = Command {
        speed_mps: obj.getattr("speed_mps")?.extract()?,
        steer_rad: obj.getattr("steer_rad")?.extract()?,
        accel_mps2: obj.getattr("accel_mps2")?.extract()?,
        mode,
    };
    Ok(if c.is_finite() { c } else { Command::brake(if c.steer_rad.is_finite() { c.steer_rad } else { 0.0 }) })
}

/// The car of `python -m kfc.bridge` without its wire: the project's dynamic plant with the
/// config's `[vehicle]`, placed where the config's reference is at `start_t_s` (on its heading,
/// at rest or at its speed: `[trajectory] start`), stepped on a 1 ms grid, its state published
/// every `1 / [transport] state_rate_hz`, braking by itself when no command came for
/// `[transport] command_timeout_s`. `config`: the car's TOML file (default: the defaults);
/// `prefix` overrides `[transport] prefix`; `duration_s` (in (0, 1e9] s) ends the run.
///
/// The caller owns the clock and the wire: it sleeps until `deadline_ns`, then calls
/// `step(now_ns, command)` with `CLOCK_MONOTONIC` now and the newest command (or `None`), and
/// publishes what the returned `BridgeTick` says. Raises `kfc.SettingsError` for a bad file
/// (`file:line: [section] field: problem`, with `file`, `line`, `field` attributes) or value.
#[pyclass(module = "kfc")]
pub struct BridgeSim {
    // pyo3 needs `Sync`; every method takes `&mut self` under pyo3's borrow flag, so the mutex
    // is never contended (as `kfc.Plant`'s).
    inner: Mutex<Sim>,
}

impl BridgeSim {
    fn sim(&mut self) -> &mut Sim {
        self.inner.get_mut().unwrap_or_else(PoisonError::into_inner)
    }
}

#[pymethods]
impl BridgeSim {
    #[new]
    #[pyo3(signature = (config = None, prefix = None, start_t_s = 0.0, duration_s = None))]
    fn new(
        config: Option<PathBuf>,
        prefix: Option<String>,
        start_t_s: f64,
        duration_s: Option<f64>,
    ) -> Result<Self, Error> {
        Ok(Self { inner: Mutex::new(Sim::new(config, prefix, start_t_s, duration_s)?) })
    }

    /// The services' prefix (`[transport] prefix`, or the override).
    #[getter]
    fn prefix(&mut self) -> String {
        self.sim().prefix.clone()
    }

    /// The watchdog's timeout, s (`[transport] command_timeout_s`).
    #[getter]
    fn command_timeout_s(&mut self) -> f64 {
        self.sim().command_timeout_s
    }

    /// Steps (1 ms) between publications: `1 / [transport] state_rate_hz`, rounded, at least 1.
    #[getter]
    fn publish_every(&mut self) -> u64 {
        self.sim().grid.publish_every
    }

    /// Where the car starts: rear-axle `(x_m, y_m, theta_rad, v_mps)`.
    #[getter]
    fn start(&mut self) -> (f64, f64, f64, f64) {
        let s = self.sim().start;
        (s.x_m, s.y_m, s.theta_rad, s.v_mps)
    }

    /// When the next step is due, `CLOCK_MONOTONIC` ns: the first step's time plus 1 ms per
    /// step (0 before the first step: now).
    #[getter]
    fn deadline_ns(&mut self) -> u64 {
        self.sim().grid.deadline_ns()
    }

    /// One step at `now_ns` (`CLOCK_MONOTONIC`, ns; the first step's time starts the grid)
    /// with the newest `command` since the last step (an object with `mode`, `speed_mps`,
    /// `steer_rad`, `accel_mps2`, as `kfc.bridge.Command`; `None`: none came): the watchdog,
    /// the plant advanced over the steps since the last call (held until the first command)
    /// and the state to publish.
    #[pyo3(signature = (now_ns, command = None))]
    fn step(&mut self, now_ns: u64, command: Option<&Bound<'_, PyAny>>) -> PyResult<BridgeTick> {
        let command = command.filter(|c| !c.is_none()).map(command_of).transpose()?;
        let s = self.sim().step(now_ns, command);
        Ok(BridgeTick {
            index: s.index,
            publish: s.publish,
            seq: s.seq,
            stamp_ns: s.stamp_ns,
            x_m: s.state.x_m,
            y_m: s.state.y_m,
            theta_rad: s.state.theta_rad,
            v_mps: s.state.v_mps,
            yaw_rate_radps: s.yaw_rate_radps,
            steer_rad: s.steer_rad,
            braking: s.braking,
            notice: s.notice.map(|n| n.to_string()),
            done: s.done,
        })
    }

    /// The run's report at `now_ns`: `prefix`, `steps` (the last step's index), `run_s` (since
    /// the first step), `states_published`, `commands_received`, `bad_version` (the messages of
    /// another wire version the wire dropped, as given), `watchdog_episodes`, and the
    /// publication interval's statistics: `period_nominal_us`, `period_us_median`,
    /// `period_us_p99`, `period_us_max` (the interval between publications) and
    /// `jitter_us_median`, `jitter_us_p99`, `jitter_us_max` (its distance from the nominal),
    /// µs, quantiles by nearest rank (`kfc.quantile`), NaN before two publications.
    #[pyo3(signature = (now_ns, bad_version = 0))]
    fn report<'py>(&mut self, py: Python<'py>, now_ns: u64, bad_version: u64) -> PyResult<Bound<'py, PyDict>> {
        let sim = self.sim();
        let ((p50, p99, pmax), (j50, j99, jmax)) = sim.period_stats_us();
        let run_s = sim.grid.t0_ns.map_or(0.0, |t0| now_ns.saturating_sub(t0) as f64 * 1e-9);
        let d = PyDict::new(py);
        d.set_item("prefix", &sim.prefix)?;
        d.set_item("steps", sim.grid.index)?;
        d.set_item("run_s", run_s)?;
        d.set_item("states_published", sim.seq)?;
        d.set_item("commands_received", sim.watch.received)?;
        d.set_item("bad_version", bad_version)?;
        d.set_item("watchdog_episodes", sim.watch.episodes)?;
        d.set_item("period_nominal_us", sim.nominal_ns() as f64 * 1e-3)?;
        d.set_item("period_us_median", p50)?;
        d.set_item("period_us_p99", p99)?;
        d.set_item("period_us_max", pmax)?;
        d.set_item("jitter_us_median", j50)?;
        d.set_item("jitter_us_p99", j99)?;
        d.set_item("jitter_us_max", jmax)?;
        Ok(d)
    }

    fn __repr__(&mut self) -> String {
        let s = self.sim();
        format!("BridgeSim(prefix={:?}, step={}, published={})", s.prefix, s.grid.index, s.seq)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_late_step_takes_the_missed_steps_and_the_missed_publication() {
        let mut g = Grid::new(10);
        assert_eq!(g.deadline_ns(), 0);
        assert_eq!(g.step(5_000), (0, true));
        assert_eq!(g.deadline_ns(), 5_000 + STEP_NS);
        for k in 1..10 {
            assert_eq!(g.step(5_000 + k * STEP_NS), (k, false));
        }
        assert_eq!(g.step(5_000 + 10 * STEP_NS + 10), (10, true));
        // 3.5 ms late past step 19: steps 20 to 22 in one go, and publication 20 goes out.
        assert_eq!(g.step(5_000 + 22 * STEP_NS + 500_000), (22, true));
        assert_eq!(g.step(5_000 + 23 * STEP_NS), (23, false));
        // An early wake-up still takes the next step.
        assert_eq!(g.step(5_000 + 23 * STEP_NS), (24, false));
    }
}
