//! Log faults: a log that cannot be written (`/dev/full`, a full 200 KiB tmpfs) is reported on
//! stderr with the OS's reason, the lap completes, the report is written and the exit code is
//! 0; files finished before the disk filled are complete MCAP. And `[log] max_bytes` rotates
//! into numbered files that each read on their own.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// Drive one lap with `extra` appended to `[log]` and the log at `log`; returns stderr and the
/// report.
fn lap_with_log(name: &str, log: &Path, extra: &str) -> (common::Scenario, String, serde_json::Value) {
    let s = common::Scenario::new(name, extra);
    let report = s.dir.path().join("report.json");
    let _bridge = s.bridge("bridge");
    let log_arg = log.display().to_string();
    let report_arg = report.display().to_string();
    let mut car = s.car("car", &["--log", &log_arg, "--report-json", &report_arg]);
    let status = car.wait(90.0);
    let text = car.text();
    assert!(status.success(), "exit code {:?}\n{text}", status.code());
    assert!(text.contains("lap(s) done"), "{text}");
    let r = common::read_report(&report);
    (s, text, r)
}

#[test]
fn a_log_on_dev_full_is_reported_with_the_os_reason_and_the_lap_completes() {
    let (_s, text, r) = lap_with_log("devfull", Path::new("/dev/full"), "");
    assert!(text.contains("LOG ERROR: /dev/full: No space left on device (os error 28)"), "{text}");
    assert!(r["lap_completed"].as_bool().unwrap());
    assert!(r["log_write_errors"].as_u64().unwrap() >= 1, "{r}");
    assert!(r["log_error"].as_str().unwrap().contains("os error 28"), "{r}");
    assert_eq!(r["log_ticks_written"].as_u64(), Some(0));
}

/// A tmpfs of `size` mounted on a fresh directory, unmounted on drop.
struct Tmpfs(tempfile::TempDir);

impl Tmpfs {
    fn mount(size: &str) -> Option<Self> {
        let dir = tempfile::tempdir().ok()?;
        let out = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir.path())
            .output();
        match out {
            Ok(o) if o.status.success() => Some(Self(dir)),
            Ok(o) => {
                eprintln!("SKIPPED: cannot mount a tmpfs here: {}", String::from_utf8_lossy(&o.stderr).trim());
                None
            }
            Err(e) => {
                eprintln!("SKIPPED: cannot run mount: {e}");
                None
            }
        }
    }

    fn path(&self) -> &Path {
        self.0.path()
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(self.0.path()).status();
    }
}

/// Free bytes of the file system holding `dir`.
fn free_bytes(dir: &Path) -> u64 {
    rustix::fs::statvfs(dir).map(|s| s.f_bavail * s.f_frsize).unwrap_or(u64::MAX)
}

#[test]
fn a_log_on_a_full_tmpfs_says_why_at_once_and_the_files_before_are_complete() {
    let Some(fs) = Tmpfs::mount("200k") else { return };
    let log = fs.path().join("run.mcap");
    // Rotation every 48 KiB: the files before the one the disk filled up in are complete.
    let s = common::Scenario::new("tmpfs", "max_bytes = 49152\n");
    let report = s.dir.path().join("report.json");
    let _bridge = s.bridge("bridge");
    let (log_arg, report_arg) = (log.display().to_string(), report.display().to_string());
    let mut car = s.car("car", &["--log", &log_arg, "--report-json", &report_arg]);
    // Watch the disk fill up and the error line come.
    let (mut full_at, mut said_at) = (None, None);
    let end = Instant::now() + Duration::from_secs(60);
    while said_at.is_none() && Instant::now() < end {
        let now = Instant::now();
        if full_at.is_none() && free_bytes(fs.path()) < 16 * 1024 {
            full_at = Some(now);
        }
        if car.text().contains("LOG ERROR") {
            said_at = Some(now);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let status = car.wait(90.0);
    let text = car.text();
    assert!(status.success(), "exit code {:?}\n{text}", status.code());
    assert!(
        text.contains("No space left on device (os error 28)") && text.contains(&log_arg[..log_arg.len() - 5]),
        "{text}"
    );
    let (full_at, said_at) = (full_at.expect("the tmpfs filled up"), said_at.expect("the error was reported"));
    let delay = said_at.saturating_duration_since(full_at).as_secs_f64();
    eprintln!("the error line came {delay:.3} s after the tmpfs had less than 16 KiB free");
    assert!(delay < 1.0, "{delay} s\n{text}");
    assert!(text.contains("lap(s) done"), "{text}");
    let r = common::read_report(&report);
    assert!(r["lap_completed"].as_bool().unwrap(), "{r}");
    assert!(r["log_write_errors"].as_u64().unwrap() >= 1, "{r}");
    let files: Vec<PathBuf> = r["log_files"].as_array().unwrap().iter().map(|f| f.as_str().unwrap().into()).collect();
    assert!(files.len() >= 2, "{files:?}");
    for f in &files[..files.len() - 1] {
        let summary = kfc_stack::log::summarize(f).unwrap();
        assert!(!summary.truncated, "{} is complete", f.display());
        assert_eq!(summary.messages["/track"], 1);
    }
    eprintln!("{} complete files before the disk filled: {files:?}", files.len() - 1);
}

#[test]
fn max_bytes_rotates_into_numbered_files_that_each_read_on_their_own() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("run.mcap");
    let (_s, text, r) = lap_with_log("rotate", &log, "max_bytes = 262144\ncompression = \"zstd\"\n");
    let files: Vec<PathBuf> = r["log_files"].as_array().unwrap().iter().map(|f| f.as_str().unwrap().into()).collect();
    assert!(files.len() >= 2, "{files:?}\n{text}");
    assert_eq!(files[0], log);
    assert_eq!(files[1], dir.path().join("run.1.mcap"));
    let mut ticks = 0;
    for f in &files {
        let s = kfc_stack::log::summarize(f).unwrap();
        assert!(!s.truncated, "{}", f.display());
        assert_eq!(s.messages["/track"], 1, "{}", f.display());
        assert_eq!(s.messages["/reference/path"], 1, "{}", f.display());
        ticks += s.ticks + s.stop_brake_ticks;
    }
    assert_eq!(Some(ticks), r["log_ticks_written"].as_u64());
    assert_eq!(r["log_write_errors"].as_u64(), Some(0));
}

/// The files named `*.mcap` in `dir` with their bytes.
fn mcap_files(dir: &Path) -> std::collections::BTreeMap<PathBuf, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap();
            (p, bytes)
        })
        .collect()
}

#[test]
fn a_restart_after_a_crash_never_overwrites_or_mixes_with_the_crashed_runs_log() {
    // Rotating every 64 KiB, so the crashed run leaves several parts behind.
    let s = common::Scenario::new("restart-log", "max_bytes = 65536\n");
    let report = s.dir.path().join("report.json");
    let _bridge = s.bridge("bridge");
    let mut first = s.car("first", &[]);
    first.wait_for("running", 30.0);
    std::thread::sleep(Duration::from_secs(4));
    first.sigkill();
    let before = mcap_files(s.dir.path());
    assert!(before.len() >= 2, "the crashed run rotated: {:?}", before.keys());
    let mut second = s.car("second", &["--report-json", report.to_str().unwrap()]);
    let status = second.wait(90.0);
    let text = second.text();
    assert!(status.success() && text.contains("lap(s) done"), "{text}");
    assert!(text.contains("is kept, never overwritten"), "{text}");
    // Every file of the crashed run is as it was; the new run's files are all new.
    let after = mcap_files(s.dir.path());
    for (path, bytes) in &before {
        assert_eq!(after.get(path), Some(bytes), "{} changed", path.display());
    }
    let r = common::read_report(&report);
    let files: Vec<PathBuf> = r["log_files"].as_array().unwrap().iter().map(|f| f.as_str().unwrap().into()).collect();
    assert_eq!(files[0], s.dir.path().join("run-1.mcap"), "{files:?}");
    let mut ticks = 0;
    for f in &files {
        assert!(!before.contains_key(f), "{} was the crashed run's", f.display());
        let summary = kfc_stack::log::summarize(f).unwrap();
        ticks += summary.ticks + summary.stop_brake_ticks;
    }
    assert_eq!(Some(ticks), r["log_ticks_written"].as_u64(), "{r}");
}

/// Log time of the first `/loop/timing` message of the MCAP file at `path`, ns.
fn first_tick_ns(path: &Path) -> Option<u64> {
    let bytes = std::fs::read(path).ok()?;
    mcap::MessageStream::new(&bytes)
        .ok()?
        .filter_map(Result::ok)
        .find(|m| m.channel.topic == "/loop/timing")
        .map(|m| m.log_time)
}

#[test]
fn a_disk_full_for_a_second_then_free_resumes_logging_within_a_second_and_counts_the_lost_ticks() {
    let Some(fs) = Tmpfs::mount("400k") else { return };
    let log = fs.path().join("run.mcap");
    let s = common::Scenario::new("disk-full-free", "");
    let report = s.dir.path().join("report.json");
    let _bridge = s.bridge("bridge");
    let (log_arg, report_arg) = (log.display().to_string(), report.display().to_string());
    let mut car = s.car("car", &["--log", &log_arg, "--report-json", &report_arg]);
    car.wait_for("running", 30.0);
    std::thread::sleep(Duration::from_millis(500));
    // Fill the disk with ballast until the loop reports the error, keep it full for a second.
    let ballast = fs.path().join("ballast");
    let mut f = std::fs::File::create(&ballast).unwrap();
    let chunk = vec![0u8; 4096];
    while std::io::Write::write_all(&mut f, &chunk).is_ok() {}
    drop(f);
    let end = Instant::now() + Duration::from_secs(10);
    while !car.text().contains("LOG ERROR") && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(car.text().contains("LOG ERROR"), "{}", car.text());
    std::thread::sleep(Duration::from_secs(1));
    std::fs::remove_file(&ballast).unwrap();
    let freed_ns = kfc_car::clock::monotonic_ns();
    let status = car.wait(90.0);
    let text = car.text();
    assert!(status.success() && text.contains("lap(s) done"), "{text}");
    let r = common::read_report(&report);
    let files: Vec<PathBuf> = r["log_files"].as_array().unwrap().iter().map(|f| f.as_str().unwrap().into()).collect();
    assert!(files.len() >= 2, "logging resumed in a new part: {files:?}\n{r}");
    let resumed_ns = first_tick_ns(files.last().unwrap()).expect("ticks in the new part");
    let delay_s = resumed_ns.saturating_sub(freed_ns) as f64 * 1e-9;
    eprintln!("logging resumed {delay_s:.3} s after the disk was freed, in {}", files.last().unwrap().display());
    assert!(delay_s <= 1.1, "resumed {delay_s} s after the space came back");
    // Exactly counted: every tick is written or dropped, and the files hold the written ones.
    let (written, dropped) = (r["log_ticks_written"].as_u64().unwrap(), r["log_ticks_dropped"].as_u64().unwrap());
    let ticks = r["ticks"].as_u64().unwrap() + r["stop_brake_ticks"].as_u64().unwrap();
    assert_eq!(written + dropped, ticks, "{r}");
    assert!(dropped > 0, "the full second lost ticks: {r}");
    let readable: u64 =
        files.iter().map(|f| kfc_stack::log::summarize(f).map(|s| s.ticks + s.stop_brake_ticks).unwrap_or(0)).sum();
    assert_eq!(readable, written, "the files hold exactly the ticks counted written: {r}");
}
