//! Shared helpers of the two-process scenarios: configs with unique service names, spawning
//! the bridge and the loop, reading their stderr, the independent Python reader.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The `kfc-car` binary under test: built beside `kfc-bridge-sim` by a workspace build
/// (`cargo test --workspace` and `cargo nextest run --workspace` build it, since the kfc-car
/// package has integration tests of its own). A missing binary, or one older than a source file
/// it was built from (its cargo dep-info, `kfc-car.d`), is an error saying how to build it,
/// never a run of stale code.
pub fn kfc_car_exe() -> PathBuf {
    static CHECKED: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    CHECKED
        .get_or_init(|| {
            let exe = Path::new(env!("CARGO_BIN_EXE_kfc-bridge-sim")).with_file_name("kfc-car");
            let built = std::fs::metadata(&exe).and_then(|m| m.modified()).unwrap_or_else(|e| {
                panic!("{}: {e}: build it first (`cargo build -p kfc-car`, or test the workspace)", exe.display())
            });
            let deps = std::fs::read_to_string(exe.with_extension("d")).unwrap_or_default();
            let sources = deps.split_once(": ").map_or("", |(_, s)| s).replace("\\ ", "\u{0}");
            for source in sources.split_whitespace().map(|s| PathBuf::from(s.replace('\u{0}', " "))) {
                let newer = std::fs::metadata(&source).and_then(|m| m.modified()).is_ok_and(|m| m > built);
                assert!(
                    !newer,
                    "{} is older than {}: rebuild it (`cargo build -p kfc-car`, or test the workspace)",
                    exe.display(),
                    source.display()
                );
            }
            exe
        })
        .clone()
}

/// A scenario's files and service names.
pub struct Scenario {
    pub dir: tempfile::TempDir,
    pub config: PathBuf,
    pub log: PathBuf,
    pub prefix: String,
}

impl Scenario {
    /// A config for `name` on the built-in loop at 2 m/s from rest, with `extra` TOML appended.
    pub fn new(name: &str, extra: &str) -> Self {
        Self::with_trajectory(name, "track = \"loop\"\nkind = \"infeasible\"\nspeed_mps = 2.0\n", extra)
    }

    /// A config for `name` with `trajectory` as the `[trajectory]` section (from rest), with
    /// `extra` TOML appended.
    pub fn with_trajectory(name: &str, trajectory: &str, extra: &str) -> Self {
        let dir = tempfile::tempdir().unwrap();
        let prefix = format!("kfc-test-{name}-{}", std::process::id());
        let log = dir.path().join("run.mcap");
        let config = dir.path().join("car.toml");
        let text = format!(
            "[trajectory]\n{trajectory}start = \"rest\"\n\n\
             [transport]\nprefix = \"{prefix}\"\n\n[log]\npath = \"{}\"\n{extra}",
            log.display()
        );
        std::fs::write(&config, text).unwrap();
        Self { dir, config, log, prefix }
    }

    fn stderr_file(&self, name: &str) -> (PathBuf, std::fs::File) {
        let path = self.dir.path().join(name);
        let f = std::fs::File::create(&path).unwrap();
        (path, f)
    }

    /// Start `kfc-bridge-sim`; its stderr goes to `<name>.err`.
    pub fn bridge(&self, name: &str) -> Proc {
        self.bridge_with(name, &[])
    }

    /// Start `kfc-bridge-sim` with `args`; its stderr goes to `<name>.err`.
    pub fn bridge_with(&self, name: &str, args: &[&str]) -> Proc {
        let (path, f) = self.stderr_file(&format!("{name}.err"));
        let child = Command::new(env!("CARGO_BIN_EXE_kfc-bridge-sim"))
            .arg("--config")
            .arg(&self.config)
            .arg("--duration")
            .arg("120")
            .args(args)
            .stdout(Stdio::null())
            .stderr(f)
            .spawn()
            .unwrap();
        Proc { child, stderr: path }
    }

    /// The bridge and the loop, one lap: waits for the loop to exit, checks that it succeeded
    /// with its lap done, and returns its stderr.
    pub fn drive_one_lap(&self) -> String {
        let _bridge = self.bridge("bridge");
        let mut car = self.car("car", &[]);
        let status = car.wait(90.0);
        let text = car.text();
        assert!(status.success(), "{text}");
        assert!(text.contains("lap(s) done"), "{text}");
        text
    }

    /// Start `kfc-car run` with `args`; its stderr goes to `<name>.err`.
    pub fn car(&self, name: &str, args: &[&str]) -> Proc {
        let (path, f) = self.stderr_file(&format!("{name}.err"));
        let child = Command::new(kfc_car_exe())
            .arg("run")
            .arg("--config")
            .arg(&self.config)
            .arg("--wait-first-state")
            .arg("30")
            .args(args)
            .stdout(Stdio::null())
            .stderr(f)
            .spawn()
            .unwrap();
        Proc { child, stderr: path }
    }
}

/// The `--report-json` file of a scenario, parsed.
pub fn read_report(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// A child process whose stderr is in a file.
pub struct Proc {
    pub child: Child,
    pub stderr: PathBuf,
}

impl Proc {
    pub fn text(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }

    /// Wait until stderr contains `needle` (panics after `timeout_s` with the text).
    pub fn wait_for(&self, needle: &str, timeout_s: f64) -> String {
        let end = Instant::now() + Duration::from_secs_f64(timeout_s);
        loop {
            let t = self.text();
            if t.contains(needle) {
                return t;
            }
            assert!(Instant::now() < end, "no `{needle}` within {timeout_s} s in {}:\n{t}", self.stderr.display());
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Wait for exit (kills and panics after `timeout_s`).
    pub fn wait(&mut self, timeout_s: f64) -> ExitStatus {
        let end = Instant::now() + Duration::from_secs_f64(timeout_s);
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                return s;
            }
            if Instant::now() > end {
                let _ = self.child.kill();
                panic!("did not exit within {timeout_s} s:\n{}", self.text());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn sigterm(&self) {
        let ok = Command::new("kill").arg("-TERM").arg(self.child.id().to_string()).status().unwrap();
        assert!(ok.success());
    }

    pub fn sigkill(&mut self) {
        self.child.kill().unwrap();
        self.child.wait().unwrap();
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if matches!(self.child.try_wait(), Ok(None)) {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// The number in `text` right after the first `prefix` (e.g. "no command for " → 101.0).
pub fn number_after(text: &str, prefix: &str) -> Option<f64> {
    let i = text.find(prefix)? + prefix.len();
    let rest = &text[i..];
    let end = rest.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(rest.len());
    rest[..end].parse().ok()
}

/// The Python that reads logs independently: `$KFC_PYTHON` (`scripts/test` points it at its
/// virtualenv, which has `mcap`), else `python3`.
fn python() -> String {
    std::env::var("KFC_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// Per-topic message counts and whether log times increase, read by the Python `mcap` package
/// (`make_reader`, which needs a complete file). Without the package the test fails, unless
/// `KFC_SKIP_PY_MCAP=1` says to skip the independent reader (then `None`, said on stderr).
pub fn python_read(path: &Path) -> Option<(std::collections::BTreeMap<String, u64>, bool)> {
    let py = python();
    let have = Command::new(&py).args(["-c", "import mcap"]).status().map(|s| s.success()).unwrap_or(false);
    if !have {
        assert!(
            std::env::var("KFC_SKIP_PY_MCAP").is_ok_and(|v| v == "1"),
            "{py} has no `mcap` package for the independent log reader: pip install mcap, or set KFC_SKIP_PY_MCAP=1 to skip it"
        );
        eprintln!("{py} `mcap` not installed and KFC_SKIP_PY_MCAP=1: skipping the independent reader");
        return None;
    }
    let script = r#"
import json, sys
from mcap.reader import make_reader
counts, last, inc = {}, {}, True
with open(sys.argv[1], "rb") as f:
    for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
        t = channel.topic
        counts[t] = counts.get(t, 0) + 1
        if t in last and message.log_time <= last[t]:
            inc = False
        last[t] = message.log_time
        json.loads(message.data)
print(json.dumps({"counts": counts, "increasing": inc}))
"#;
    let out = Command::new(&py).args(["-c", script]).arg(path).output().unwrap();
    assert!(out.status.success(), "python mcap reader failed: {}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let counts = v["counts"].as_object().unwrap().iter().map(|(k, n)| (k.clone(), n.as_u64().unwrap())).collect();
    Some((counts, v["increasing"].as_bool().unwrap()))
}

/// One fault window as `kfc-bridge-sim --fault` printed it: the start and end lines
/// (`kfc-bridge-sim: FAULT start|end SPEC monotonic_ns=N t_s=T last_seq=S last_stamp_ns=N`).
#[derive(Clone, Debug, PartialEq)]
pub struct FaultWindow {
    /// The spec as the bridge prints it (`jump@3..4`).
    pub spec: String,
    /// `CLOCK_MONOTONIC` ns just before the first faulty state went out.
    pub start_ns: u64,
    /// Just after the last one (`None`: the fault lasted to the end).
    pub end_ns: Option<u64>,
    /// The last clean state published before the start: its `seq` and `stamp_ns`.
    pub last_seq: u64,
    pub last_stamp_ns: u64,
}

fn field<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    line.split_whitespace().find_map(|w| w.strip_prefix(key).and_then(|v| v.strip_prefix('=')))
}

/// The fault windows in a bridge's stderr, in the order they started.
pub fn fault_windows(bridge_stderr: &str) -> Vec<FaultWindow> {
    let mut out: Vec<FaultWindow> = Vec::new();
    for line in bridge_stderr.lines() {
        let Some(rest) = line.strip_prefix("kfc-bridge-sim: FAULT ") else { continue };
        let mut words = rest.split_whitespace();
        let (Some(what), Some(spec)) = (words.next(), words.next()) else { continue };
        let ns = |k| field(line, k).and_then(|v| v.parse::<u64>().ok()).unwrap_or_else(|| panic!("{k} in `{line}`"));
        match what {
            "start" => out.push(FaultWindow {
                spec: spec.to_string(),
                start_ns: ns("monotonic_ns"),
                end_ns: None,
                last_seq: ns("last_seq"),
                last_stamp_ns: ns("last_stamp_ns"),
            }),
            "end" => {
                let w = out.iter_mut().rev().find(|w| w.spec == spec && w.end_ns.is_none());
                w.unwrap_or_else(|| panic!("an end without a start: `{line}`")).end_ns = Some(ns("monotonic_ns"));
            }
            _ => panic!("unknown FAULT line `{line}`"),
        }
    }
    out
}

/// The state of a tick as the log has it (the read one, accepted or not).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LoggedState {
    pub seq: u64,
    pub stamp_ns: u64,
    pub x_m: f64,
    pub y_m: f64,
    pub v_mps: f64,
    /// The monitor accepted it (`None`: the log does not say).
    pub accepted: Option<bool>,
}

/// One tick of a kfc-car log, joined from its topics by `tick` (read with the `mcap` crate, not
/// kfc-sim's reader).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoggedTick {
    pub tick: u64,
    /// The tick's deadline (its log time), ns.
    pub deadline_ns: u64,
    /// How late it woke, ns: it acted at `deadline_ns + wake_late_ns` ([`Self::now_ns`]).
    pub wake_late_ns: u64,
    /// `drive`, `brake` or `idle`.
    pub mode: String,
    pub speed_mps: f64,
    /// The reference's speed at the tick, m/s.
    pub ref_speed_mps: f64,
    pub ref_xy: [f64; 2],
    pub state: Option<LoggedState>,
    /// Why it braked (`/controller/status` `brake`).
    pub brake: Option<String>,
    /// One of the brakes after the run (`/controller/status` `stopping`).
    pub stopping: bool,
}

impl LoggedTick {
    /// When the tick acted, `CLOCK_MONOTONIC` ns.
    pub fn now_ns(&self) -> u64 {
        self.deadline_ns + self.wake_late_ns
    }

    pub fn drives(&self) -> bool {
        self.mode == "drive"
    }
}

/// Every tick of the log at `path`, in tick order.
pub fn logged_ticks(path: &Path) -> Vec<LoggedTick> {
    use serde_json::Value;
    let buf = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut ticks: std::collections::BTreeMap<u64, LoggedTick> = std::collections::BTreeMap::new();
    let f = |v: &Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let topic = m.channel.topic.as_str();
        if !matches!(topic, "/command" | "/loop/timing" | "/reference/sample" | "/car/state" | "/controller/status") {
            continue;
        }
        let v: Value = serde_json::from_slice(&m.data).unwrap();
        let tick = v["tick"].as_u64().unwrap_or_else(|| panic!("{topic} without a tick: {v}"));
        let t = ticks.entry(tick).or_insert_with(|| LoggedTick { tick, deadline_ns: m.log_time, ..Default::default() });
        match topic {
            "/command" => {
                t.mode = v["mode"].as_str().unwrap_or("?").to_string();
                t.speed_mps = f(&v, "speed_mps");
            }
            "/loop/timing" => {
                t.deadline_ns = v["deadline_ns"].as_u64().unwrap_or(m.log_time);
                t.wake_late_ns = v["wake_late_ns"].as_u64().unwrap_or(0);
            }
            "/reference/sample" => {
                t.ref_speed_mps = f(&v, "vx_mps").hypot(f(&v, "vy_mps"));
                t.ref_xy = [f(&v, "x_m"), f(&v, "y_m")];
            }
            "/car/state" => {
                // The state's fields flattened into the record (older logs nest them in `state`).
                let s = if v["state"].is_object() { &v["state"] } else { &v };
                t.state = Some(LoggedState {
                    seq: s["seq"].as_u64().unwrap_or(0),
                    stamp_ns: s["stamp_ns"].as_u64().unwrap_or(0),
                    x_m: f(s, "x_m"),
                    y_m: f(s, "y_m"),
                    v_mps: f(s, "v_mps"),
                    accepted: v["accepted"].as_bool().or_else(|| s["accepted"].as_bool()),
                });
            }
            _ => {
                t.brake = v["brake"].as_str().map(str::to_string);
                t.stopping = v["stopping"].as_bool().unwrap_or(false);
            }
        }
    }
    ticks.into_values().collect()
}

/// What a fault did to the loop, measured from the loop's log against the window the bridge
/// printed: the numbers of the README's reliability table.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FaultEffect {
    /// Drive commands of the ticks that acted from the fault's start to its end.
    pub drives_during: usize,
    /// Ticks that acted in the window.
    pub ticks_during: usize,
    /// From the start to the first brake that acted after it, ms.
    pub first_brake_ms: Option<f64>,
    /// The deadline of that brake tick, ns.
    pub first_brake_deadline_ns: Option<u64>,
    /// Brake ticks from the start until the loop drove again after the end (the stop brakes
    /// after the run not counted).
    pub brake_ticks: usize,
    /// From the end to the first drive command after it, ms.
    pub resume_ms: Option<f64>,
}

/// Measure `w` in `ticks`.
pub fn fault_effect(ticks: &[LoggedTick], w: &FaultWindow) -> FaultEffect {
    let run: Vec<&LoggedTick> = ticks.iter().filter(|t| !t.stopping).collect();
    let end = w.end_ns.unwrap_or(u64::MAX);
    let during: Vec<&&LoggedTick> = run.iter().filter(|t| t.now_ns() >= w.start_ns && t.now_ns() < end).collect();
    let first_brake = run.iter().find(|t| t.now_ns() >= w.start_ns && !t.drives());
    let resume = w.end_ns.and_then(|e| run.iter().find(|t| t.now_ns() >= e && t.drives()));
    let until = resume.map_or(u64::MAX, |t| t.now_ns());
    let ms = |a: u64, b: u64| (a as f64 - b as f64) * 1e-6;
    FaultEffect {
        drives_during: during.iter().filter(|t| t.drives()).count(),
        ticks_during: during.len(),
        first_brake_ms: first_brake.map(|t| ms(t.now_ns(), w.start_ns)),
        first_brake_deadline_ns: first_brake.map(|t| t.deadline_ns),
        brake_ticks: run.iter().filter(|t| t.now_ns() >= w.start_ns && t.now_ns() < until && !t.drives()).count(),
        resume_ms: w.end_ns.zip(resume).map(|(e, t)| ms(t.now_ns(), e)),
    }
}

/// A scenario run with faults injected by the bridge: everything the tests and the table read.
pub struct FaultRun {
    pub scenario: Scenario,
    /// The log the loop wrote (the report's first `log_files`: a run never overwrites a log).
    pub log: PathBuf,
    pub status: ExitStatus,
    pub bridge_stderr: String,
    pub car_stderr: String,
    pub report: serde_json::Value,
    pub windows: Vec<FaultWindow>,
    pub ticks: Vec<LoggedTick>,
}

impl FaultRun {
    /// `faults` (each a `--fault` spec) on the bridge, the loop with `car_args` (one lap unless
    /// they say otherwise), its report and log; waits for the loop to end (at most 60 s).
    pub fn new(name: &str, extra: &str, faults: &[&str], car_args: &[&str]) -> Self {
        Self::with(name, extra, faults, car_args, |_| {})
    }

    /// [`Self::new`], calling `during` with the loop's process once it has its first state.
    pub fn with(name: &str, extra: &str, faults: &[&str], car_args: &[&str], during: impl FnOnce(&Proc)) -> Self {
        let scenario = Scenario::new(name, extra);
        let mut bridge_args = Vec::new();
        for f in faults {
            bridge_args.extend(["--fault", f]);
        }
        let bridge = scenario.bridge_with("bridge", &bridge_args);
        let report_path = scenario.dir.path().join("report.json");
        let report_arg = report_path.display().to_string();
        let mut args = vec!["--report-json", &report_arg];
        args.extend_from_slice(car_args);
        let mut car = scenario.car("car", &args);
        car.wait_for("first state", 30.0);
        during(&car);
        let status = car.wait(60.0);
        let car_stderr = car.text();
        let bridge_stderr = bridge.text();
        drop(bridge);
        let report = if report_path.exists() { read_report(&report_path) } else { serde_json::Value::Null };
        let windows = fault_windows(&bridge_stderr);
        let log = report["log_files"][0].as_str().map_or_else(|| scenario.log.clone(), PathBuf::from);
        let ticks = if log.exists() { logged_ticks(&log) } else { Vec::new() };
        Self { scenario, log, status, bridge_stderr, car_stderr, report, windows, ticks }
    }

    /// The `i`-th window and its effect.
    pub fn effect(&self, i: usize) -> (&FaultWindow, FaultEffect) {
        let w = self.windows.get(i).unwrap_or_else(|| panic!("no fault window {i}:\n{}", self.bridge_stderr));
        (w, fault_effect(&self.ticks, w))
    }

    /// Episodes the report counts for the fault `name` (`faults.<name>.episodes`).
    pub fn episodes(&self, name: &str) -> u64 {
        self.report["faults"][name]["episodes"].as_u64().unwrap_or(0)
    }

    /// The report's fault counts, `name ×episodes (ticks)`, for messages and the table.
    pub fn faults_counted(&self) -> String {
        let Some(m) = self.report["faults"].as_object() else { return "none (no `faults` in the report)".into() };
        if m.is_empty() {
            return "none".into();
        }
        m.iter()
            .map(|(k, v)| {
                format!("{k} ×{} ({} ticks)", v["episodes"].as_u64().unwrap_or(0), v["ticks"].as_u64().unwrap_or(0))
            })
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The log reads with kfc-sim's reader, complete; and with the Python `mcap` reader when it
    /// is there (see [`python_read`]). The error, if any.
    pub fn log_readable(&self) -> Result<(), String> {
        let s = kfc_stack::log::summarize(&self.log).map_err(|e| format!("kfc_stack::log::summarize: {e}"))?;
        if s.truncated {
            return Err("kfc_stack::log::summarize: truncated".into());
        }
        if let Some((counts, increasing)) = python_read(&self.log) {
            if !increasing {
                return Err("python mcap: log times do not increase".into());
            }
            if counts.get("/command") != s.messages.get("/command") {
                return Err(format!(
                    "python mcap: /command {:?} vs {:?}",
                    counts.get("/command"),
                    s.messages.get("/command")
                ));
            }
        }
        Ok(())
    }

    /// Everything a failing assertion should show.
    pub fn context(&self) -> String {
        format!(
            "exit {:?}\n--- bridge:\n{}\n--- car:\n{}\n--- faults: {}",
            self.status.code(),
            self.bridge_stderr,
            self.car_stderr,
            self.faults_counted()
        )
    }
}
