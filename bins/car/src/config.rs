//! The one TOML file both binaries read.
//!
//! ```toml
//! [vehicle]            # kfc_sim::DynamicParams: the simulated car; the controllers' Params derive from it
//! mu = 1.0489
//!
//! [controller]
//! kind = "kfc"         # a kfc_sim::ControllerKind name: "kfc", "nmpc", "kfc-path", "nmpc-fallback"
//! rate_hz = 100.0      # control rate, Hz (0 < rate <= 1000)
//! stale_after_s = 0.05 # a state older than this is stale: brake
//!
//! [kfc]                # kfc_core::Settings
//! k1 = 3.0
//!
//! [nmpc]               # kfc_nmpc::Settings (horizon, dt_s, weights, ...)
//! [kfc_path]           # kfc_core::PathSettings
//! [fallback]           # kfc_core::FallbackSettings (nmpc-fallback)
//!
//! [trajectory]
//! track = "loop"       # built-in name, CSV file, or a name in tracks_dir
//! kind = "infeasible"  # or "feasible", or "raceline" (<track>_raceline.csv, speed_scale = 1.0)
//! # reference = "lap.csv"  # timed samples (t_s,x_m,y_m) instead of a planned reference
//! speed_mps = 2.0      # average speed (infeasible) or V_max (feasible)
//! a_max_mps2 = 2.0     # feasible only
//! u_min_mps = 0.5      # feasible only
//! start = "rest"       # where the simulated bridge puts the car: "rest" or "flying"
//! laps = 1             # the loop brakes and stops after this many laps; 0 = until stopped
//!
//! [monitor]          # kfc_core::MonitorSettings: how every state is judged before use
//! # clear_after_states = 3  # good new states that clear a fault
//! # speed_max_mps = 23.5    # plausibility bounds; unset: derived from [vehicle]
//!
//! [transport]
//! prefix = "kfc"             # services <prefix>/state and <prefix>/command
//! use_sender_stamp = true    # judge staleness by the bridge's stamp_ns (same CLOCK_MONOTONIC)
//! command_timeout_s = 0.1    # the bridge brakes when commands stop this long
//! state_rate_hz = 100.0      # how often the simulated bridge publishes the state
//!
//! [log]
//! path = "run.mcap"    # no path: no log
//! queue = 4096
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
//! ```
//!
//! Every section and field is optional. Every error names the file, the line and the field
//! (`car.toml:12: [log] queue = 0: must be > 0`), whether TOML rejected it (unknown field, wrong
//! type) or a range check did.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use kfc_core::TickSettings;
use kfc_sim::experiment::{self, Cell, ControllerKind, PlantKind, SimConfig};
use kfc_sim::log::{LogCompression, RecorderSettings};
use kfc_sim::runner::Start;
use kfc_sim::{DynamicParams, DynamicPlant};
use kfc_trajectory::{FeasibleSettings, Kind, Track, Trajectory};
use serde::{Deserialize, Serialize};

/// A configuration that cannot be used.
#[derive(Debug, thiserror::Error)]
#[error("{file}{}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
pub struct ConfigError {
    /// The file (or `<defaults>`).
    pub file: String,
    /// The line of the field (or of its section) in the file, 1-based, when it is in the file.
    pub line: Option<usize>,
    /// What is wrong, naming the section and field.
    pub message: String,
}

/// Lines of the sections and fields of a TOML text: `"log"` → line of `[log]`, `"log.queue"`
/// → line of `queue = ...` in it; and the byte spans of the values, to place a TOML error.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Lines {
    lines: BTreeMap<String, usize>,
    spans: Vec<(std::ops::Range<usize>, String)>,
}

impl Lines {
    /// Index `text`; an unparsable text gives an empty index.
    pub fn of(text: &str) -> Self {
        let mut out = Self::default();
        let Ok(doc) = toml::de::DeTable::parse(text) else { return out };
        let line = |offset: usize| text[..offset.min(text.len())].matches('\n').count() + 1;
        for (section, value) in doc.get_ref().iter() {
            let name = section.get_ref().to_string();
            out.lines.insert(name.clone(), line(section.span().start));
            out.spans.push((value.span(), name.clone()));
            if let toml::de::DeValue::Table(table) = value.get_ref() {
                for (key, v) in table.iter() {
                    let field = format!("{name}.{}", key.get_ref());
                    out.lines.insert(field.clone(), line(key.span().start));
                    out.spans.push((key.span().start..v.span().end.max(key.span().end), field));
                }
            }
        }
        out
    }

    /// The line of `section.field`, else of `section`.
    pub fn line(&self, section: &str, field: Option<&str>) -> Option<usize> {
        field.and_then(|f| self.lines.get(&format!("{section}.{f}"))).or_else(|| self.lines.get(section)).copied()
    }

    /// The innermost `section` or `section.field` whose span contains `offset`.
    fn at(&self, offset: usize) -> Option<&str> {
        self.spans.iter().filter(|(r, _)| r.contains(&offset)).min_by_key(|(r, _)| r.len()).map(|(_, n)| n.as_str())
    }

    /// The field of `section` that `message` names (the longest, as a whole word), if any.
    fn field_named_in(&self, section: &str, message: &str) -> Option<String> {
        let prefix = format!("{section}.");
        let word = |c: char| c.is_ascii_alphanumeric() || c == '_';
        self.lines
            .keys()
            .filter_map(|k| k.strip_prefix(&prefix))
            .filter(|f| {
                message.match_indices(*f).any(|(i, _)| {
                    let before = message[..i].chars().next_back().is_none_or(|c| !word(c));
                    let after = message[i + f.len()..].chars().next().is_none_or(|c| !word(c));
                    before && after
                })
            })
            .max_by_key(|f| f.len())
            .map(str::to_string)
    }
}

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

/// `[trajectory]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrajectorySection {
    /// Built-in name, CSV file, or a name in `tracks_dir` (default `loop`).
    pub track: String,
    /// Where track names are looked up (default `$KFC_TRACKS_DIR`).
    pub tracks_dir: Option<PathBuf>,
    /// Time law (default infeasible): `feasible`, `infeasible`, or `raceline` (the track's
    /// `<Name>_raceline.csv`, found like the centre line, at its own speed profile).
    pub kind: Kind,
    /// Average speed (infeasible) or `V_max` (feasible), m/s (default 2).
    pub speed_mps: f64,
    /// Raceline: factor on the race line's speed profile (default 1).
    pub speed_scale: f64,
    /// A CSV of timed samples to follow instead (a header line, then rows with at least
    /// `t_s,x_m,y_m`); `kind` is then ignored and `track` names the track ε is measured against.
    pub reference: Option<PathBuf>,
    /// Feasible: `a_max`, m/s² (default 2).
    pub a_max_mps2: f64,
    /// Feasible: `u_min`, m/s (default 0.5).
    pub u_min_mps: f64,
    /// How the simulated bridge starts the car (default rest).
    pub start: Start,
    /// Laps before the loop brakes and exits; 0 runs until stopped (default 1).
    pub laps: u32,
}

impl Default for TrajectorySection {
    fn default() -> Self {
        let f = FeasibleSettings::default();
        Self {
            track: "loop".into(),
            tracks_dir: None,
            kind: Kind::Infeasible,
            speed_mps: 2.0,
            speed_scale: 1.0,
            reference: None,
            a_max_mps2: f.a_max_mps2,
            u_min_mps: f.u_min_mps,
            start: Start::Rest,
            laps: 1,
        }
    }
}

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

/// The whole file.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CarConfig {
    /// The car (the simulated bridge's plant; the controllers' `Params` derive from it).
    pub vehicle: DynamicParams,
    /// Controller choice and loop timing.
    pub controller: ControllerSection,
    /// KFC tuning.
    pub kfc: kfc_core::Settings,
    /// Tuning of the path-frame flatness controller `kfc-path`.
    pub kfc_path: kfc_core::PathSettings,
    /// When `nmpc-fallback` hands over to `kfc-path`.
    pub fallback: kfc_core::FallbackSettings,
    /// NMPC tuning (the NMPC's own settings type, so its errors carry their line).
    pub nmpc: kfc_nmpc::Settings,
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
    /// The file it came from (not a TOML field).
    #[serde(skip)]
    pub file: String,
    /// Where its sections and fields are in the file (not a TOML field).
    #[serde(skip)]
    pub lines: Lines,
}

impl CarConfig {
    /// Read and validate `path`; `None` gives the defaults.
    ///
    /// # Errors
    /// [`ConfigError`] naming the file and the field.
    pub fn load(path: Option<&Path>) -> Result<Self, ConfigError> {
        let Some(path) = path else {
            let c = Self { file: "<defaults>".into(), ..Self::default() };
            c.validate()?;
            return Ok(c);
        };
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
            file: file.clone(),
            line: None,
            message: format!("cannot read: {e}"),
        })?;
        Self::parse(&text, &file)
    }

    /// Parse and validate TOML text that came from `file`.
    ///
    /// # Errors
    /// [`ConfigError`] naming the file and the field.
    pub fn parse(text: &str, file: &str) -> Result<Self, ConfigError> {
        let lines = Lines::of(text);
        let mut c: Self = toml::from_str(text).map_err(|e| {
            let offset = e.span().map(|r| r.start);
            let line = offset.map(|o| text[..o.min(text.len())].matches('\n').count() + 1);
            let place = offset.and_then(|o| lines.at(o)).map(|name| match name.split_once('.') {
                Some((section, field)) => format!("[{section}] {field}: "),
                None => format!("[{name}]: "),
            });
            ConfigError {
                file: file.into(),
                line,
                message: format!("{}{}", place.unwrap_or_default(), e.message().trim_end()),
            }
        })?;
        c.file = file.into();
        c.lines = lines;
        c.validate()?;
        Ok(c)
    }

    /// An error about `[section] field`, at its line (or its section's) when it is in the file.
    fn err_at(&self, section: &str, field: &str, message: impl Into<String>) -> ConfigError {
        ConfigError { file: self.file.clone(), line: self.lines.line(section, Some(field)), message: message.into() }
    }

    /// An error of a settings type's own `validate` in `[section]`: at the line of the field its
    /// message names.
    fn err_in(&self, section: &str, e: impl std::fmt::Display) -> ConfigError {
        let message = format!("[{section}] {e}");
        let field = self.lines.field_named_in(section, &message);
        ConfigError { file: self.file.clone(), line: self.lines.line(section, field.as_deref()), message }
    }

    /// Check the fields no type can: ranges, names, and that the simulator accepts the vehicle
    /// and controller settings.
    ///
    /// # Errors
    /// [`ConfigError`] naming the first bad field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        let c = &self.controller;
        if !(positive(c.rate_hz) && c.rate_hz <= 1000.0) {
            return Err(self.err_at(
                "controller",
                "rate_hz",
                format!("[controller] rate_hz = {}: must be in (0, 1000]", c.rate_hz),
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
        let t = &self.trajectory;
        for (name, v) in [
            ("speed_mps", t.speed_mps),
            ("speed_scale", t.speed_scale),
            ("a_max_mps2", t.a_max_mps2),
            ("u_min_mps", t.u_min_mps),
        ] {
            if !positive(v) {
                return Err(self.err_at(
                    "trajectory",
                    name,
                    format!("[trajectory] {name} = {v}: must be finite and > 0"),
                ));
            }
        }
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
        if !(positive(tr.state_rate_hz) && tr.state_rate_hz <= 10_000.0) {
            return Err(self.err_at(
                "transport",
                "state_rate_hz",
                format!("[transport] state_rate_hz = {}: must be in (0, 10000] Hz", tr.state_rate_hz),
            ));
        }
        self.validate_log()?;
        self.validate_realtime()?;
        self.tick_settings()
            .monitor_for(&self.vehicle.controller_params(), 1.0 / c.rate_hz)
            .map_err(|e| self.err_at("monitor", e.0, format!("[monitor] {e}")))?;
        self.vehicle.validate().map_err(|e| self.err_in("vehicle", e))?;
        DynamicPlant::new(self.vehicle).map_err(|e| self.err_in("vehicle", e))?;
        self.kfc.validate().map_err(|e| self.err_in("kfc", e))?;
        self.kfc_path.validate().map_err(|e| self.err_in("kfc_path", e))?;
        self.fallback.validate().map_err(|e| self.err_in("fallback", e))?;
        self.nmpc.validate().map_err(|e| self.err_in("nmpc", e))?;
        let sim = self.sim_config()?;
        sim.controller(c.kind).map_err(|e| {
            let section = match c.kind {
                ControllerKind::Nmpc | ControllerKind::NmpcFallback => "nmpc",
                _ => "kfc",
            };
            self.err_in(section, format!("for controller {}: {e}", c.kind))
        })?;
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
        if l.queue == 0 {
            return Err(self.err_at("log", "queue", "[log] queue = 0: must be > 0 (records)"));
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

    /// The simulator's configuration: vehicle, KFC, NMPC and fallback settings.
    ///
    /// # Errors
    /// None today; kept for settings that may need checking against each other.
    pub fn sim_config(&self) -> Result<SimConfig, ConfigError> {
        Ok(SimConfig {
            vehicle: self.vehicle,
            kfc: self.kfc,
            nmpc: self.nmpc,
            kfc_path: self.kfc_path,
            fallback: self.fallback,
            ..SimConfig::default()
        })
    }

    /// The track and the reference trajectory, built as the simulator builds them (feasible
    /// trajectories with the dynamic car's calibrated speed limit).
    ///
    /// # Errors
    /// [`ConfigError`] naming `[trajectory]` for an unknown track or bad trajectory settings.
    pub fn trajectory(&self) -> Result<(Track, Trajectory), ConfigError> {
        let t = &self.trajectory;
        let dir = t.tracks_dir.clone().or_else(|| std::env::var_os("KFC_TRACKS_DIR").map(PathBuf::from));
        let track = Track::resolve(&t.track, dir.as_deref())
            .map_err(|e| self.err_at("trajectory", "track", format!("[trajectory] track: {e}")))?;
        // Built through serde so that fields kfc-sim adds to `Cell` later take their defaults.
        let kind = if t.reference.is_some() { Kind::Samples } else { t.kind };
        let mut cell: Cell = serde_json::from_value(serde_json::json!({
            "table": null,
            "track": t.track,
            "kind": kind,
            "speed_scale": t.speed_scale,
            "reference": t.reference,
            "speed_mps": t.speed_mps,
            "a_max_mps2": t.a_max_mps2,
            "u_min_mps": t.u_min_mps,
            "controller": self.controller.kind,
            "plant": PlantKind::Dynamic,
            "runs": 1,
            "seed": 0,
            "start": t.start,
        }))
        .map_err(|e| self.err_in("trajectory", e))?;
        cell.resolve_reference(dir.as_deref()).map_err(|e| self.err_in("trajectory", e))?;
        let sim = self.sim_config()?;
        let traj = experiment::reference(&cell, &track, &sim).map_err(|e| self.err_in("trajectory", e))?;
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
        let sim = c.sim_config().unwrap();
        assert_eq!(sim.kfc_path.omega_n_radps, 4.0);
        assert_eq!(sim.fallback.budget_s, 0.004);
        for kind in ControllerKind::ALL {
            assert!(sim.controller(kind).is_ok(), "{kind}");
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
        assert_eq!(c.nmpc.horizon, 12);
        assert_eq!(c.log.recorder().max_bytes, Some(100_000));
        let again = CarConfig::parse(&toml::to_string(&c).unwrap(), "b.toml").unwrap();
        assert_eq!((again.nmpc, again.log.clone(), again.realtime), (c.nmpc, c.log.clone(), c.realtime));
    }
}
