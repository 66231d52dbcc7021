//! A log on a real full disk: a small tmpfs (mounting needs root; elsewhere the test says
//! `SKIPPED:` and passes), filled by a ballast file while the recorder writes, freed a second
//! later. Logging resumes in the next part within a second of the space returning, every tick
//! recorded is counted as written or dropped, and the files hold exactly the ticks counted as
//! written. Prints the figures (`-- --nocapture`).

mod common;

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use kfc_stack::log::{LogCompression, LogHeader, Recorder, RecorderSettings, TickRecord, summarize};

/// A tmpfs of `size` mounted on a fresh directory, unmounted (and the directory removed) on
/// drop.
struct Tmpfs(PathBuf);

impl Tmpfs {
    fn mount(name: &str, size: &str) -> Option<Self> {
        let dir = std::env::temp_dir().join(format!("kfc-tmpfs-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&dir).ok()?;
        let out =
            Command::new("mount").args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"]).arg(&dir).output();
        match out {
            Ok(o) if o.status.success() => Some(Self(dir)),
            Ok(o) => {
                eprintln!("SKIPPED: cannot mount a tmpfs here: {}", String::from_utf8_lossy(&o.stderr).trim());
                let _ = std::fs::remove_dir(&dir);
                None
            }
            Err(e) => {
                eprintln!("SKIPPED: cannot run mount: {e}");
                let _ = std::fs::remove_dir(&dir);
                None
            }
        }
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
        let _ = std::fs::remove_dir(&self.0);
    }
}

/// Fill the file system of `dir` with a ballast file, down to the last byte it takes.
fn fill(dir: &Path) -> PathBuf {
    let path = dir.join("ballast");
    let mut f = std::fs::File::create(&path).unwrap();
    for size in [65536, 4096, 512, 64, 1] {
        let block = vec![0u8; size];
        while f.write_all(&block).is_ok() {}
    }
    path
}

fn record(tick: u64) -> TickRecord {
    common::tick_record(tick, 2.0)
}

/// Record ticks at 100 Hz until `done` (checked every tick) or `limit`; returns whether `done`.
fn run_until(rec: &Recorder, tick: &mut u64, limit: Duration, mut done: impl FnMut(&Recorder) -> bool) -> bool {
    let end = Instant::now() + limit;
    while Instant::now() < end {
        rec.record(&record(*tick));
        *tick += 1;
        if done(rec) {
            return true;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    false
}

fn disk_full_for_a_second(compression: LogCompression, max_bytes: Option<u64>) {
    let name = format!("{compression:?}-{}", max_bytes.is_some());
    let Some(fs) = Tmpfs::mount(&name, "1m") else { return };
    let track = kfc_trajectory::builtin::by_name("loop").unwrap();
    let header =
        LogHeader { track: &track, reference_path: None, laps: 0, metadata: BTreeMap::new(), start_ns: 1_000_000_000 };
    let settings = RecorderSettings { compression, max_bytes, ..Default::default() };
    let rec = Recorder::create(&fs.0.join("run.mcap"), &header, &settings).unwrap();
    let mut tick = 0;
    // A second of ticks, flushed.
    run_until(&rec, &mut tick, Duration::from_secs(1), |_| false);
    assert!(run_until(&rec, &mut tick, Duration::from_secs(5), |r| r.written() > 0), "{name}: nothing written");
    let ballast = fill(&fs.0);
    let full_at = Instant::now();
    assert!(run_until(&rec, &mut tick, Duration::from_secs(5), |r| r.write_errors() > 0), "{name}: no write error");
    let error_after = full_at.elapsed();
    // The disk stays full for a second: no resume.
    run_until(&rec, &mut tick, Duration::from_secs(1), |_| false);
    assert_eq!(rec.resumes(), 0, "{name}: resumed on a full disk");
    std::fs::remove_file(&ballast).unwrap();
    let freed_at = Instant::now();
    assert!(run_until(&rec, &mut tick, Duration::from_secs(5), |r| r.resumes() > 0), "{name}: never resumed");
    let resumed_after = freed_at.elapsed();
    let written_at_resume = rec.written();
    assert!(
        run_until(&rec, &mut tick, Duration::from_secs(5), |r| r.written() > written_at_resume),
        "{name}: no tick written after the resume"
    );
    run_until(&rec, &mut tick, Duration::from_secs(1), |_| false);
    let stats = rec.finish().unwrap();
    let recorded = tick;
    let mut in_files = 0;
    for f in &stats.files {
        let s = summarize(f).unwrap_or_else(|e| panic!("{name}: {e}"));
        if let Some(n) = s.file_ticks_written {
            assert_eq!(n, s.ticks, "{name}: {}'s kfc.log", f.display());
        }
        in_files += s.ticks;
    }
    eprintln!(
        "{name}: write error {:.3} s after the disk filled, resumed {:.3} s after it was freed; {recorded} ticks \
         recorded, {} written, {} dropped, {} in the files {:?}",
        error_after.as_secs_f64(),
        resumed_after.as_secs_f64(),
        stats.ticks_written,
        stats.ticks_dropped,
        in_files,
        stats.files.iter().map(|f| f.file_name().unwrap().to_string_lossy().into_owned()).collect::<Vec<_>>()
    );
    assert_eq!(stats.ticks_written + stats.ticks_dropped, recorded, "{name}: {stats:?}");
    assert_eq!(in_files, stats.ticks_written, "{name}: {stats:?}");
    assert!(stats.ticks_dropped >= 100, "{name}: the second on a full disk is lost: {stats:?}");
    assert!(stats.resumes >= 1 && stats.files.len() >= 2, "{name}: {stats:?}");
    assert!(!summarize(stats.files.last().unwrap()).unwrap().truncated, "{name}: the last file is complete");
    // The target: logging resumes within a second of the space coming back (retries every
    // 0.5 s).
    assert!(resumed_after < Duration::from_secs(1), "{name}: resumed {resumed_after:?} after the space returned");
}

#[test]
fn an_uncompressed_log_resumes_after_a_second_of_full_disk() {
    disk_full_for_a_second(LogCompression::None, None);
}

#[test]
fn a_compressed_rotating_log_resumes_after_a_second_of_full_disk() {
    disk_full_for_a_second(LogCompression::Zstd, Some(256 * 1024));
}
