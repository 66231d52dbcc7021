//! Shared helpers of the two-process scenarios: configs with unique service names, spawning
//! the bridge and the loop, reading their stderr, the independent Python reader.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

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
        let child = Command::new(env!("CARGO_BIN_EXE_kfc-car"))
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
