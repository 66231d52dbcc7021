//! An independent reader, the Python `mcap` package, reads every kind of log the recorder
//! writes, with the same message counts as `summarize`: uncompressed (no chunks), zstd and lz4
//! chunks, complete or as a killed writer leaves it (up to its last flush, no summary), and
//! rotated parts. The package comes from `$KFC_PYTHON` (default `python3`); without it the test
//! fails, unless `KFC_SKIP_PY_MCAP=1` says to skip (`SKIPPED:` on stderr), as the car's tests.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use kfc_stack::log::{LogCompression, LogHeader, Recorder, RecorderSettings, StateRecord, TickRecord, summarize};

fn python() -> Option<String> {
    let py = std::env::var("KFC_PYTHON").unwrap_or_else(|_| "python3".into());
    let have = Command::new(&py).args(["-c", "import mcap"]).status().is_ok_and(|s| s.success());
    if have {
        return Some(py);
    }
    assert!(
        std::env::var("KFC_SKIP_PY_MCAP").is_ok_and(|v| v == "1"),
        "{py} has no `mcap` package for the independent log reader: pip install mcap (or set KFC_PYTHON), or set \
         KFC_SKIP_PY_MCAP=1 to skip it"
    );
    eprintln!("SKIPPED: {py} has no `mcap` package and KFC_SKIP_PY_MCAP=1");
    None
}

/// Per-topic message counts by the Python reader: `make_reader` (which uses the summary and
/// falls back to reading through when there is none) for a complete file, `NonSeekingReader`
/// for one without its footer (read until the bytes end: `EndOfFile`).
fn python_counts(py: &str, path: &Path, complete: bool) -> BTreeMap<String, u64> {
    let script = r#"
import json, sys
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader, NonSeekingReader
counts = {}
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f) if sys.argv[2] == "1" else NonSeekingReader(f)
    try:
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            json.loads(message.data)
    except EndOfFile:
        # A killed writer's file: read up to its last flush, then the end of the bytes.
        if sys.argv[2] == "1":
            raise
print(json.dumps(counts))
"#;
    let out = Command::new(py).args(["-c", script]).arg(path).arg(if complete { "1" } else { "0" }).output().unwrap();
    assert!(out.status.success(), "{}: python mcap: {}", path.display(), String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn record(tick: u64) -> TickRecord {
    let mut r = common::tick_record(tick, 2.0);
    if tick % 50 == 7 {
        // A refused non-finite state now and then: null in the JSON.
        r.state = Some(StateRecord { seq: tick, x_m: f64::NAN, v_mps: f64::INFINITY, ..StateRecord::default() });
        r.state_accepted = false;
        r.brake = Some(kfc_core::BrakeReason::State(kfc_core::StateFault::NonFinite));
    }
    r
}

/// Write `n` ticks; when `killed`, also copy the file as a SIGKILL would leave it: after the
/// writer flushed and before it finished.
fn write(path: &Path, settings: &RecorderSettings, n: u64, killed: Option<&Path>) -> Vec<PathBuf> {
    let track = kfc_trajectory::builtin::by_name("loop").unwrap();
    let header =
        LogHeader { track: &track, reference_path: None, laps: 0, metadata: BTreeMap::new(), start_ns: 1_000_000_000 };
    let rec = Recorder::create(path, &header, settings).unwrap();
    for k in 0..n {
        rec.record(&record(k));
    }
    if let Some(copy) = killed {
        let end = Instant::now() + Duration::from_secs(10);
        while rec.written() < n {
            assert!(Instant::now() < end, "not flushed within 10 s");
            std::thread::sleep(Duration::from_millis(5));
        }
        std::fs::copy(rec.path(), copy).unwrap();
    }
    rec.finish().unwrap().files
}

#[test]
fn the_python_mcap_reader_reads_every_kind_of_log_with_the_same_counts() {
    let Some(py) = python() else { return };
    let dir = std::env::temp_dir().join(format!("kfc-log-python-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut checked = 0;
    for compression in [LogCompression::None, LogCompression::Zstd, LogCompression::Lz4] {
        let settings = RecorderSettings { compression, flush_every_s: 0.05, ..Default::default() };
        let killed = dir.join(format!("{compression:?}-killed.mcap"));
        let files = write(&dir.join(format!("{compression:?}.mcap")), &settings, 300, Some(&killed));
        let rotating = RecorderSettings { max_bytes: Some(64 * 1024), ..settings };
        let parts = write(&dir.join(format!("{compression:?}-rotating.mcap")), &rotating, 1500, None);
        assert!(parts.len() >= 2, "{parts:?}");
        for (f, complete) in files.iter().chain(&parts).map(|f| (f, true)).chain([(&killed, false)]) {
            let ours = summarize(f).unwrap();
            assert_eq!(ours.truncated, !complete, "{}", f.display());
            let theirs = python_counts(&py, f, complete);
            let ours: BTreeMap<String, u64> = ours.messages.into_iter().collect();
            assert_eq!(theirs, ours, "{}", f.display());
            checked += 1;
        }
    }
    eprintln!("the Python mcap reader read {checked} files with our counts");
    std::fs::remove_dir_all(&dir).unwrap();
}
