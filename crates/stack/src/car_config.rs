//! The car's TOML file, read by `kfc-car`, the bridges (`kfc-bridge-sim`, `python -m
//! kfc.bridge`) and Python alike.
//!
//! ```toml
//! [vehicle]            # crate::DynamicParams: the car; the controllers' Params derive from it
//! mu = 1.0489
//!
//! [controller]
//! kind = "kfc"         # a crate::ControllerKind name: "kfc", "nmpc", "kfc-path", "nmpc-fallback"
//! rate_hz = 100.0      # control rate, Hz (1 to 1000)
//! stale_after_s = 0.05 # a state older than this is stale: brake
//!
//! [kfc]                # kfc_core::Settings
//! k1 = 3.0
//!
//! [nmpc]               # kfc_nmpc::Settings (horizon, dt_s, weights, ...)
//! [kfc_path]           # kfc_core::PathSettings
//! [fallback]           # kfc_core::FallbackSettings (nmpc-fallback)
//!
//! [trajectory]         # a crate::ReferenceSpec, and where the bridge starts and how many laps
//! track = "loop"       # built-in name, CSV file, or a name in tracks_dir
//! kind = "infeasible"  # or "feasible", or "raceline" (<track>_raceline.csv, speed_scale = 1.0)
//! # reference = "lap.csv"  # timed samples (t_s,x_m,y_m) instead of a planned reference
//! speed_mps = 2.0      # average speed (infeasible) or V_max (feasible)
//! a_max_mps2 = 2.0     # feasible only
//! u_min_mps = 0.5      # feasible only
//! start = "rest"       # where the simulated bridge puts the car: "rest" or "flying"
//! laps = 1             # the loop brakes and stops after this many laps; 0 = until stopped
//!
//! # limit_speed_factor = 0.9   # feasible references use this fraction of the curvature limit
//! # [calibrated_limit]         # another car's u_max(κ): the `fit` of `kfc calibrate --config car.toml --json`
//! # u0_mps = 0.98
//! # kappa0_radpm = -0.095
//! # c = 1.81
//!
//! [monitor]          # kfc_core::MonitorSettings: how every state is judged before use
//! # clear_after_states = 3  # good new states that clear a fault
//! # speed_max_mps = 23.5    # plausibility bounds; unset: derived from [vehicle]
//!
//! [transport]
//! prefix = "kfc"             # services <prefix>/state and <prefix>/command
//! use_sender_stamp = true    # judge staleness by the bridge's stamp_ns (same CLOCK_MONOTONIC)
//! command_timeout_s = 0.1    # the bridge brakes when commands stop this long
//! state_rate_hz = 100.0      # how often the simulated bridge publishes the state (1 to 10000 Hz)
//!
//! [log]
//! path = "run.mcap"    # no path: no log
//! queue = 4096         # records queued for the writer thread (1 to 1048576)
//! flush_every_s = 1.0
//! compression = "none" # or "zstd", "lz4"
//! # max_bytes = 50_000_000  # rotate: run.mcap, run.1.mcap, run.2.mcap, ... (each complete)
//! # max_s = 600.0           # rotate after this much log time per file
//!
//! [realtime]           # the loop thread's scheduling (default: none of it)
//! # priority = 50     # SCHED_FIFO priority 1..=99
//! # lock_memory = true # mlockall(MCL_CURRENT | MCL_FUTURE)
//! # cpu = 1            # pin the loop thread to this CPU
//! required = false     # true: a setting the OS refuses is an error (exit 1), not a warning
//!
//! [ros2]               # kfc-ros2-bridge: crate::ros2_section (topics, frames, QoS, domain)
//! odom_topic = "/ego_racecar/odom"
//! ```
//!
//! Every section and field is optional. Every error names the file, the line and the field
//! (`car.toml:12: [log] queue = 0: must be in 1..=1048576`), whether TOML rejected it (unknown
//! field, wrong type) or a range check did: the one loader of `crate::config_file`.

use std::path::{Path, PathBuf};

use crate::log::{LogCompression, RecorderSettings};
pub use crate::ros2_section::{PosePoint, Ros2Reliability, Ros2Section, dds_topic_name};
use crate::{ConfigText, ControllerKind, PlantKind, ReferenceSpec, StackConfig, Start};
use kfc_core::TickSettings;
use kfc_trajectory::{Kind, Track, Trajectory};
use serde::{Deserialize, Serialize};

/// A configuration that cannot be used: the file, the line, the field and the problem (the
/// stack's one configuration error).
pub use crate::ConfigFileError as ConfigError;

/// `[controller]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerSection {
    /// Which controller (default `kfc`).
    pub kind: ControllerKind,
    /// Control rate, Hz (default 100).
    pub rate_hz: f64,
    /// A state older than this is stale and the loop brakes, s (default 0.05).
    pub stale_after_s: f64,
}

impl Default for ControllerSection {
    fn default() -> Self {
        Self { kind: ControllerKind::Kfc, rate_hz: 100.0, stale_after_s: TickSettings::default().stale_after_s }
    }
}

/// `[trajectory]`: the reference ([`ReferenceSpec`]: `track`, `kind`, `speed_mps`,
/// `a_max_mps2`, `u_min_mps`, `speed_scale`, `reference`) beside where its track is looked up,
/// how the simulated bridge starts the car and how many laps the loop drives.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrajectorySection {
    /// The reference (`reference` given: a CSV of timed samples, `kind` then ignored and `track`
    /// naming the track ε is measured against).
    #[serde(flatten)]
    pub reference: ReferenceSpec,
    /// Where track names are looked up (default `$KFC_TRACKS_DIR`).
    pub tracks_dir: Option<PathBuf>,
    /// How the simulated bridge starts the car (default rest).
    pub start: Start,
    /// Laps before the loop brakes and exits; 0 runs until stopped (default 1).
    pub laps: u32,
}

impl Default for TrajectorySection {
    fn default() -> Self {
        Self { reference: ReferenceSpec::default(), tracks_dir: None, start: Start::Rest, laps: 1 }
    }
}

crate::read_fields!(TrajectorySection { tracks_dir, start, laps } beside reference: ReferenceSpec);

/// `[transport]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TransportSection {
    /// Service name prefix (default `kfc`).
    pub prefix: String,
    /// Staleness from the sender's stamp (true, default) or from the receive time.
    pub use_sender_stamp: bool,
    /// The bridge brakes when no command arrived for this long, s (default 0.1).
    pub command_timeout_s: f64,
    /// State publication rate of the simulated bridge, Hz (default 100).
    pub state_rate_hz: f64,
}

impl Default for TransportSection {
    fn default() -> Self {
        Self { prefix: "kfc".into(), use_sender_stamp: true, command_timeout_s: 0.1, state_rate_hz: 100.0 }
    }
}

/// `[log]`: the file and the fields of [`RecorderSettings`] (spelled out rather than
/// `#[serde(flatten)]`ed, because a flattened table loses the TOML line numbers of its errors).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LogSection {
    /// MCAP file to write (default none: no log).
    pub path: Option<PathBuf>,
    /// [`RecorderSettings::queue`]: records queued before new ones are dropped (default 4096).
    pub queue: usize,
    /// [`RecorderSettings::flush_every_s`], s (default 1).
    pub flush_every_s: f64,
    /// [`RecorderSettings::compression`] (default none).
    pub compression: LogCompression,
    /// [`RecorderSettings::max_bytes`]: rotate to `run.1.mcap`, ... at this size, bytes,
    /// at least 4096 (default none).
    pub max_bytes: Option<u64>,
    /// [`RecorderSettings::max_s`]: rotate after this much log time per file, s (default none).
    pub max_s: Option<f64>,
}

impl Default for LogSection {
    fn default() -> Self {
        let r = RecorderSettings::default();
        Self {
            path: None,
            queue: r.queue,
            flush_every_s: r.flush_every_s,
            compression: r.compression,
            max_bytes: r.max_bytes,
            max_s: r.max_s,
        }
    }
}

impl LogSection {
    /// The recorder's settings.
    pub fn recorder(&self) -> RecorderSettings {
        RecorderSettings {
            queue: self.queue,
            flush_every_s: self.flush_every_s,
            compression: self.compression,
            max_bytes: self.max_bytes,
            max_s: self.max_s,
        }
    }
}

/// `[realtime]`: scheduling of the loop thread (see `kfc_car::realtime`). Nothing is applied by
/// default.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RealtimeSection {
    /// `SCHED_FIFO` priority of the loop thread, 1..=99 (default none: the normal scheduler).
    pub priority: Option<i64>,
    /// Lock the process's memory (`mlockall(MCL_CURRENT | MCL_FUTURE)`) so no page fault stalls a
    /// tick (default false).
    pub lock_memory: bool,
    /// Pin the loop thread to this CPU, `0..1024` (default none).
    pub cpu: Option<i64>,
    /// A setting the OS refuses is an error, exit 1 (true), or a warning and the loop runs without
    /// it (false, default).
    pub required: bool,
}

/// Highest CPU number `[realtime] cpu` accepts (the size of a Linux `cpu_set_t`).
pub const MAX_CPU: i64 = 1023;

/// Longest run a `--duration` (of `kfc-car`, `kfc-bridge-sim`, `kfc.BridgeSim`) or a
/// `--wait-first-state` asks for, s (31 years: "until stopped" is no value at all).
pub const MAX_RUN_SECONDS: f64 = 1e9;

/// A run's seconds, as the loop and the bridges take them: finite and in (0, 1e9] s.
///
/// # Errors
/// `"<what> <value>: must be finite and in (0, 1e9] s"`, `what` naming the flag or argument.
pub fn check_run_seconds(what: &str, value: Option<f64>) -> Result<(), String> {
    match value {
        Some(s) if !(s.is_finite() && s > 0.0 && s <= MAX_RUN_SECONDS) => {
            Err(format!("{what} {s}: must be finite and in (0, 1e9] s"))
        }
        _ => Ok(()),
    }
}

/// Most records `[log] queue` holds: 2^20 (about 0.5 GB of queued ticks at most; 4096 hold 40 s
/// of a writer stall at 100 Hz).
pub const MAX_LOG_QUEUE: usize = 1 << 20;

/// The whole file.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CarConfig {
    /// The car and its controllers: `[vehicle]` (the simulated bridge's plant too), `[kfc]`,
    /// `[nmpc]`, `[kfc_path]`, `[fallback]`, `limit_speed_factor`, `calibrated_limit` (beside
    /// the loop's own sections in the file).
    #[serde(flatten)]
    pub stack: StackConfig,
    /// Controller choice and loop timing.
    pub controller: ControllerSection,
    /// The reference.
    pub trajectory: TrajectorySection,
    /// How the loop judges each state (bounds from `[vehicle]` where unset; a loop pause is a
    /// stall longer than `[transport] command_timeout_s` unless `pause_after_s` says otherwise).
    pub monitor: kfc_core::MonitorSettings,
    /// Service names and timeouts.
    pub transport: TransportSection,
    /// The MCAP log.
    pub log: LogSection,
    /// Scheduling of the loop thread.
    pub realtime: RealtimeSection,
    /// The ROS 2 side of `kfc-ros2-bridge` (topics, frames, QoS, domain).
    pub ros2: Ros2Section,
    /// The file it came from, indexed (not a TOML field).
    #[serde(skip)]
    pub source: ConfigText,
}

impl Default for CarConfig {
    fn default() -> Self {
        Self {
            stack: StackConfig::default(),
            controller: ControllerSection::default(),
            trajectory: TrajectorySection::default(),
            monitor: kfc_core::MonitorSettings::default(),
            transport: TransportSection::default(),
            log: LogSection::default(),
            realtime: RealtimeSection::default(),
            ros2: Ros2Section::default(),
            source: ConfigText::defaults(),
        }
    }
}

crate::read_fields!(CarConfig { controller, trajectory, monitor, transport, log, realtime, ros2 } beside stack: StackConfig);

impl CarConfig {
    /// Read and validate `path`; `None` gives the defaults.
    ///
    /// # Errors
    /// [`ConfigError`] naming the file and the field.
    pub fn load(path: Option<&Path>) -> Result<Self, ConfigError> {
        let source = match path {
            Some(path) => ConfigText::read(path)?,
            None => ConfigText::defaults(),
        };
        Self::from_source(source)
    }

    /// Read `path` (`None`: the defaults) as a binary does, with its `--prefix` override of
    /// `[transport] prefix` applied, and validate the result.
    ///
    /// # Errors
    /// [`ConfigError`] naming the file and the field (or the override).
    pub fn load_with_prefix(path: Option<&Path>, prefix: Option<&str>) -> Result<Self, ConfigError> {
        let mut c = Self::load(path)?;
        if let Some(p) = prefix {
            c.transport.prefix = p.to_owned();
            c.validate()?;
        }
        Ok(c)
    }

    /// Parse and validate TOML text that came from `file`.
    ///
    /// # Errors
    /// [`ConfigError`] naming the file and the field.
    pub fn parse(text: &str, file: &str) -> Result<Self, ConfigError> {
        Self::from_source(ConfigText::new(text, file))
    }

    fn from_source(source: ConfigText) -> Result<Self, ConfigError> {
        let mut c: Self = source.parse()?;
        c.source = source;
        c.validate()?;
        Ok(c)
    }

    /// An error about `[section] field`, at its line (or its section's) when it is in the file.
    fn err_at(&self, section: &str, field: &str, message: impl std::fmt::Display) -> ConfigError {
        self.source.error_at(section, Some(field), message)
    }

    /// Check every field: the loop's own ranges here, each settings type's by its `validate`
    /// (the error placed at the field it names), and that every controller builds.
    ///
    /// # Errors
    /// [`ConfigError`] naming the first bad field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let c = &self.controller;
        if !(c.rate_hz.is_finite() && (1.0..=1000.0).contains(&c.rate_hz)) {
            return Err(self.err_at(
                "controller",
                "rate_hz",
                format!("[controller] rate_hz = {}: must be in [1, 1000] Hz", c.rate_hz),
            ));
        }
        if !(0.005..=0.5).contains(&c.stale_after_s) {
            return Err(self.err_at(
                "controller",
                "stale_after_s",
                format!(
                    "[controller] stale_after_s = {}: must be in [0.005, 0.5] s (half a period at 100 Hz to 50 \
                     periods: beyond it braking on stale state is as good as off)",
                    c.stale_after_s
                ),
            ));
        }
        self.source.check("trajectory", self.trajectory.reference.validate())?;
        self.validate_transport()?;
        self.validate_log()?;
        self.validate_realtime()?;
        self.ros2.check().map_err(|(field, message)| self.err_at("ros2", field, message))?;
        let src = &self.source;
        src.check(
            "monitor",
            self.tick_settings().monitor_for(&self.stack.vehicle.controller_params(), 1.0 / c.rate_hz).map(drop),
        )?;
        src.check("vehicle", self.stack.vehicle.validate())?;
        src.check("kfc", self.stack.kfc.validate())?;
        src.check("kfc_path", self.stack.kfc_path.validate())?;
        src.check("fallback", self.stack.fallback.validate())?;
        src.check("nmpc", self.stack.nmpc.validate())?;
        src.check("", crate::check_limit_speed_factor(self.stack.limit_speed_factor).map(drop))?;
        if let Some(fit) = &self.stack.calibrated_limit {
            fit.validate().map_err(|e| src.error_at("calibrated_limit", None, format!("[calibrated_limit] {e}")))?;
        }
        self.stack.controller(c.kind).map(drop).map_err(|e| {
            let section = match c.kind {
                ControllerKind::Nmpc | ControllerKind::NmpcFallback => "nmpc",
                _ => "kfc",
            };
            src.error_at(section, None, format!("[{section}] for controller {}: {e}", c.kind))
        })
    }

    fn validate_transport(&self) -> Result<(), ConfigError> {
        let tr = &self.transport;
        let name_ok = !tr.prefix.is_empty()
            && tr.prefix.chars().all(|ch| ch.is_ascii_alphanumeric() || matches!(ch, '-' | '_' | '/' | '.'));
        if !name_ok {
            return Err(self.err_at(
                "transport",
                "prefix",
                format!("[transport] prefix = {:?}: must be non-empty ASCII letters, digits, - _ / .", tr.prefix),
            ));
        }
        if !(0.005..=0.5).contains(&tr.command_timeout_s) {
            return Err(self.err_at(
                "transport",
                "command_timeout_s",
                format!(
                    "[transport] command_timeout_s = {}: must be in [0.005, 0.5] s (the bridge brakes when commands \
                     stop this long)",
                    tr.command_timeout_s
                ),
            ));
        }
        if !(tr.state_rate_hz.is_finite() && (1.0..=10_000.0).contains(&tr.state_rate_hz)) {
            return Err(self.err_at(
                "transport",
                "state_rate_hz",
                format!("[transport] state_rate_hz = {}: must be in [1, 10000] Hz", tr.state_rate_hz),
            ));
        }
        Ok(())
    }

    /// The shared tick's settings: `[controller] stale_after_s` and `[monitor]`, whose loop-pause
    /// limit defaults to the bridge's command timeout.
    pub fn tick_settings(&self) -> TickSettings {
        let mut monitor = self.monitor;
        monitor.pause_after_s = monitor.pause_after_s.or(Some(self.transport.command_timeout_s));
        TickSettings { stale_after_s: self.controller.stale_after_s, monitor }
    }

    fn validate_log(&self) -> Result<(), ConfigError> {
        let l = &self.log;
        if !(1..=MAX_LOG_QUEUE).contains(&l.queue) {
            return Err(self.err_at(
                "log",
                "queue",
                format!("[log] queue = {}: must be in 1..={MAX_LOG_QUEUE} (records)", l.queue),
            ));
        }
        if !(l.flush_every_s.is_finite() && (0.01..=3600.0).contains(&l.flush_every_s)) {
            return Err(self.err_at(
                "log",
                "flush_every_s",
                format!("[log] flush_every_s = {}: must be in [0.01, 3600] s", l.flush_every_s),
            ));
        }
        if let Some(b) = l.max_bytes
            && b < 4096
        {
            return Err(self.err_at("log", "max_bytes", format!("[log] max_bytes = {b}: must be >= 4096 (bytes)")));
        }
        if let Some(m) = l.max_s
            && !(m.is_finite() && m >= 1.0)
        {
            return Err(self.err_at("log", "max_s", format!("[log] max_s = {m}: must be finite and >= 1 s")));
        }
        Ok(())
    }

    fn validate_realtime(&self) -> Result<(), ConfigError> {
        let r = &self.realtime;
        if let Some(p) = r.priority
            && !(1..=99).contains(&p)
        {
            return Err(self.err_at(
                "realtime",
                "priority",
                format!("[realtime] priority = {p}: must be in 1..=99 (SCHED_FIFO priorities)"),
            ));
        }
        if let Some(cpu) = r.cpu
            && !(0..=MAX_CPU).contains(&cpu)
        {
            return Err(self.err_at(
                "realtime",
                "cpu",
                format!("[realtime] cpu = {cpu}: must be in 0..={MAX_CPU} (a CPU number)"),
            ));
        }
        Ok(())
    }

    /// The track and the reference trajectory, planned as the simulator plans them
    /// ([`crate::planner::reference`]: feasible trajectories with the car's calibrated
    /// curvature speed limit, as data; nothing is simulated).
    ///
    /// # Errors
    /// [`ConfigError`] naming `[trajectory]` for an unknown track or bad trajectory settings.
    pub fn trajectory(&self) -> Result<(Track, Trajectory), ConfigError> {
        let t = &self.trajectory;
        let dir = crate::tracks_dir(t.tracks_dir.clone());
        let mut spec = t.reference.clone();
        if spec.reference.is_some() {
            spec.kind = Kind::Samples;
        }
        let track = Track::resolve(&spec.track, dir.as_deref())
            .map_err(|e| self.err_at("trajectory", "track", format!("[trajectory] track: {e}")))?;
        let place = |e: crate::StackError| {
            use crate::FieldOf;
            self.source.error_at("trajectory", e.field().as_deref(), format!("[trajectory] {e}"))
        };
        spec.resolve_file(dir.as_deref()).map_err(|e| place(e.into()))?;
        let traj = crate::planner::reference(&spec, &track, PlantKind::Dynamic, &self.stack).map_err(place)?;
        Ok((track, traj))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_race_line_and_a_reference_file_are_accepted() {
        let dir = std::env::var("KFC_TRACKS_DIR")
            .unwrap_or_else(|_| format!("{}/../../../shared/tracks", env!("CARGO_MANIFEST_DIR")));
        let text =
            format!("[trajectory]\ntrack = \"IMS\"\ntracks_dir = \"{dir}\"\nkind = \"raceline\"\nspeed_scale = 0.9\n");
        let c = CarConfig::parse(&text, "car.toml").unwrap();
        let (_, traj) = c.trajectory().unwrap();
        assert_eq!(traj.kind(), Kind::Raceline);
        let text = "[trajectory]\nreference = \"/nonexistent/lap.csv\"\n";
        let e = CarConfig::parse(text, "car.toml").unwrap().trajectory().unwrap_err();
        assert!(e.to_string().contains("lap.csv"), "{e}");
    }

    #[test]
    fn every_controller_kind_and_its_section_are_accepted() {
        let text = "[controller]\nkind = \"kfc-path\"\n[kfc_path]\nomega_n_radps = 4.0\n[fallback]\nbudget_s = 0.004\n";
        let c = CarConfig::parse(text, "x.toml").unwrap();
        assert_eq!(c.controller.kind, ControllerKind::KfcPath);
        let stack = &c.stack;
        assert_eq!(stack.kfc_path.omega_n_radps, 4.0);
        assert_eq!(stack.fallback.budget_s, 0.004);
        for kind in ControllerKind::ALL {
            assert!(stack.controller(kind).is_ok(), "{kind}");
        }
    }

    #[test]
    fn an_empty_file_gives_the_defaults() {
        let c = CarConfig::parse("", "x.toml").unwrap();
        assert_eq!(c.controller.kind, ControllerKind::Kfc);
        assert_eq!(c.controller.stale_after_s, 0.05);
        assert_eq!(c.transport.command_timeout_s, 0.1);
        assert!(c.trajectory().is_ok());
    }

    #[test]
    fn unknown_fields_and_bad_values_name_file_and_field() {
        let e = CarConfig::parse("[controller]\nrate = 100\n", "car.toml").unwrap_err().to_string();
        assert!(e.contains("car.toml") && e.contains("rate"), "{e}");
        let e = CarConfig::parse("[controller]\nkind = \"pid\"\n", "car.toml").unwrap_err().to_string();
        assert!(e.contains("car.toml") && e.contains("pid"), "{e}");
        let e = CarConfig::parse("[controller]\nstale_after_s = -1.0\n", "car.toml").unwrap_err().to_string();
        assert!(e.contains("stale_after_s"), "{e}");
        let e = CarConfig::parse("[kfc]\nk1 = -3.0\n", "car.toml").unwrap_err().to_string();
        assert!(e.contains("k1"), "{e}");
        let e = CarConfig::parse("[vehicle]\nmass_kg = 0.0\n", "car.toml").unwrap_err().to_string();
        assert!(e.contains("mass_kg"), "{e}");
        let c = CarConfig::parse("[trajectory]\ntrack = \"nowhere\"\n", "car.toml");
        assert!(c.is_ok(), "tracks resolve when the trajectory is built");
        assert!(c.unwrap().trajectory().unwrap_err().to_string().contains("[trajectory] track"));
        let e = CarConfig::parse("[transport]\nprefix = \"a b\"\n", "car.toml").unwrap_err().to_string();
        assert!(e.contains("prefix"), "{e}");
    }

    #[test]
    fn a_bad_value_in_every_section_names_file_line_and_field() {
        // (section body, field): the bad field is on line 3, after the header and a comment.
        let cases = [
            ("[vehicle]\n# c\nmass_kg = 0.0\n", "mass_kg"),
            ("[vehicle]\n# c\nmass_kg = \"heavy\"\n", "mass_kg"),
            ("[controller]\n# c\nrate_hz = 5000.0\n", "rate_hz"),
            ("[controller]\n# c\nkind = \"pid\"\n", "kind"),
            ("[kfc]\n# c\nk1 = -3.0\n", "k1"),
            ("[kfc]\n# c\nk9 = 1.0\n", "k9"),
            ("[nmpc]\n# c\nhorizon = 0\n", "horizon"),
            ("[nmpc]\n# c\nhorizon = \"ten\"\n", "horizon"),
            ("[nmpc]\n# c\nhorizn = 10\n", "horizn"),
            ("[kfc_path]\n# c\nomega_n_radps = -1.0\n", "omega_n_radps"),
            ("[fallback]\n# c\nbudget_s = -1.0\n", "budget_s"),
            ("[trajectory]\n# c\nspeed_mps = -2.0\n", "speed_mps"),
            ("[trajectory]\n# c\nlaps = -1\n", "laps"),
            ("[transport]\n# c\ncommand_timeout_s = 9.0\n", "command_timeout_s"),
            ("[log]\n# c\nqueue = 0\n", "queue"),
            ("[log]\n# c\nqueue = 4000000000000\n", "queue"),
            ("[controller]\n# c\nrate_hz = 1e-300\n", "rate_hz"),
            ("[transport]\n# c\nstate_rate_hz = 1e-300\n", "state_rate_hz"),
            ("[trajectory]\n# c\nspeedmps = 2.0\n", "speedmps"),
            ("[trajectory]\n# c\nspeed_mps = \"fast\"\n", "speed_mps"),
            ("[trajectory]\n# c\nspeed_scale = nan\n", "speed_scale"),
            ("[log]\n# c\nqueue = \"big\"\n", "queue"),
            ("[log]\n# c\nmax_bytes = 10\n", "max_bytes"),
            ("[log]\n# c\ncompression = \"gzip\"\n", "compression"),
            ("[realtime]\n# c\npriority = 0\n", "priority"),
            ("[realtime]\n# c\ncpu = -1\n", "cpu"),
            ("[realtime]\n# c\nprio = 5\n", "prio"),
        ];
        for (text, field) in cases {
            let e = CarConfig::parse(text, "car.toml").unwrap_err();
            let msg = e.to_string();
            assert_eq!(e.line, Some(3), "{text}: {msg}");
            assert!(msg.starts_with("car.toml:3: ") && msg.contains(field), "{text}: {msg}");
            let section = &text[1..text.find(']').unwrap()];
            assert!(msg.contains(&format!("[{section}]")), "{text}: {msg}");
        }
        // Out of range: the value and the range are named.
        let e = CarConfig::parse("[realtime]\npriority = 120\n", "car.toml").unwrap_err().to_string();
        assert_eq!(e, "car.toml:2: [realtime] priority = 120: must be in 1..=99 (SCHED_FIFO priorities)");
    }

    #[test]
    fn the_whole_config_round_trips_through_toml() {
        let text = "[nmpc]\nhorizon = 12\n[log]\npath = \"x.mcap\"\nmax_bytes = 100000\n[realtime]\npriority = 50\n";
        let c = CarConfig::parse(text, "a.toml").unwrap();
        assert_eq!(c.stack.nmpc.horizon, 12);
        assert_eq!(c.log.recorder().max_bytes, Some(100_000));
        let again = CarConfig::parse(&toml::to_string(&c).unwrap(), "b.toml").unwrap();
        assert_eq!((again.stack.nmpc, again.log.clone(), again.realtime), (c.stack.nmpc, c.log.clone(), c.realtime));
    }
}

#[cfg(test)]
mod spec_tests {
    use super::*;

    #[test]
    fn the_trajectory_section_reads_every_field_it_writes() {
        crate::fields::check_fields::<TrajectorySection>();
    }

    #[test]
    fn a_feasible_reference_on_another_car_needs_its_calibrated_limit() {
        let text = "[vehicle]\nmass_kg = 4.0\n[trajectory]\nkind = \"feasible\"\nspeed_mps = 3.0\n";
        let e = CarConfig::parse(text, "car.toml").unwrap().trajectory().unwrap_err().to_string();
        assert!(e.contains("calibrated_limit"), "{e}");
        let fit = "[calibrated_limit]\nu0_mps = 1.0\nkappa0_radpm = -0.1\nc = 1.8\n";
        let c = CarConfig::parse(&format!("{text}{fit}"), "car.toml").unwrap();
        assert!(c.trajectory().unwrap().1.limit().is_some_and(|l| l.to_string().contains("hyperbola")));
    }
}
