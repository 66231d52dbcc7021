//! The recorder: file naming, rotation, resuming after write errors, exact counts.

use super::*;
use crate::log::summarize;
use std::collections::BTreeMap;

fn record(tick: u64, x: f64) -> TickRecord {
    TickRecord::driving(tick, x, 1.0)
}

/// An empty directory of this test's own.
fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("kfc-log-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn loop_track() -> Track {
    kfc_trajectory::builtin::by_name("loop").unwrap()
}

use kfc_trajectory::Track;

fn header(track: &Track) -> LogHeader<'_> {
    LogHeader { track, reference_path: None, laps: 1, metadata: BTreeMap::new(), start_ns: 1_000_000_000 }
}

/// Wait up to 10 s for `done`.
fn wait_for(what: &str, mut done: impl FnMut() -> bool) {
    let end = Instant::now() + Duration::from_secs(10);
    while !done() {
        assert!(Instant::now() < end, "{what}: not within 10 s");
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn a_finished_log_reads_back_with_its_counts_and_metrics() {
    let dir = fresh_dir("finished");
    let path = dir.join("a.mcap");
    let track = loop_track();
    let rec = Recorder::create(&path, &header(&track), &RecorderSettings::default()).unwrap();
    assert_eq!(rec.path(), path);
    for k in 0..100 {
        assert!(rec.record(&record(k, 0.01 * k as f64)));
    }
    let stats = rec.finish().unwrap();
    assert_eq!((stats.ticks_written, stats.ticks_dropped, stats.write_errors), (100, 0, 0));
    assert_eq!(stats.files, vec![path.clone()]);
    let s = summarize(&path).unwrap();
    assert!(!s.truncated);
    assert!(s.times_increasing);
    assert_eq!(s.ticks, 100);
    assert_eq!(s.file_ticks_written, Some(100));
    assert_eq!(s.messages["/car/pose"], 100);
    assert_eq!(s.messages["/track"], 1);
    assert_eq!(s.ticks_dropped, Some(0));
    assert_eq!(s.metrics.steps, 100);
    assert!(s.metrics.rmse_t_m < 1e-12, "state on the reference: {}", s.metrics.rmse_t_m);
    assert!(s.metrics.rmse_p_m < 1e-3, "on the centre line: {}", s.metrics.rmse_p_m);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_full_queue_drops_and_counts() {
    let dir = fresh_dir("queue");
    let path = dir.join("q.mcap");
    let track = loop_track();
    let settings = RecorderSettings { queue: 1, flush_every_s: 1.0, ..Default::default() };
    let rec = Recorder::create(&path, &header(&track), &settings).unwrap();
    let accepted = (0..10_000).filter(|&k| rec.record(&record(k, 0.0))).count() as u64;
    let stats = rec.finish().unwrap();
    assert_eq!(stats.ticks_written, accepted);
    assert_eq!(stats.ticks_written + stats.ticks_dropped, 10_000);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_truncated_log_reads_up_to_its_last_flush() {
    let dir = fresh_dir("truncated");
    let track = loop_track();
    for compression in [LogCompression::None, LogCompression::Zstd] {
        let path = dir.join(format!("{compression:?}.mcap"));
        let rec =
            Recorder::create(&path, &header(&track), &RecorderSettings { compression, ..Default::default() }).unwrap();
        for k in 0..50 {
            rec.record(&record(k, 0.0));
        }
        rec.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() * 2 / 3]).unwrap();
        let s = summarize(&path).unwrap();
        assert!(s.truncated, "{compression:?}");
        assert_eq!(s.messages["/track"], 1, "{compression:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn compressed_logs_read_back_like_plain_ones_and_a_corrupted_one_says_so() {
    let dir = fresh_dir("compressed");
    let track = loop_track();
    let mut counts = Vec::new();
    for compression in [LogCompression::None, LogCompression::Zstd, LogCompression::Lz4] {
        let path = dir.join(format!("{compression:?}.mcap"));
        let rec =
            Recorder::create(&path, &header(&track), &RecorderSettings { compression, ..Default::default() }).unwrap();
        for k in 0..300 {
            rec.record(&record(k, 0.01 * k as f64));
        }
        rec.finish().unwrap();
        let s = summarize(&path).unwrap();
        assert!(!s.truncated, "{compression:?}");
        counts.push((s.messages.clone(), s.metrics.steps, std::fs::metadata(&path).unwrap().len()));
    }
    assert_eq!(counts[0].0, counts[1].0);
    assert_eq!(counts[0].0, counts[2].0);
    assert_eq!(counts[0].1, counts[1].1);
    assert!(counts[1].2 < counts[0].2, "zstd {} bytes against {} plain", counts[1].2, counts[0].2);
    // Garbage after the magic: corrupted, not "no /track".
    let bad = dir.join("bad.mcap");
    let mut bytes = std::fs::read(dir.join("None.mcap")).unwrap();
    for b in bytes.iter_mut().skip(8).take(200) {
        *b = 0x00;
    }
    std::fs::write(&bad, &bytes).unwrap();
    let e = summarize(&bad).unwrap_err();
    assert!(e.to_string().contains("corrupted"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_rotated_log_is_a_sequence_of_complete_files() {
    let dir = fresh_dir("rotated");
    let path = dir.join("run.mcap");
    let track = loop_track();
    let settings = RecorderSettings { max_bytes: Some(64 * 1024), ..Default::default() };
    let rec = Recorder::create(&path, &header(&track), &settings).unwrap();
    for k in 0..3000 {
        assert!(rec.record(&record(k, 0.001 * k as f64)));
        if k % 500 == 0 {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    let stats = rec.finish().unwrap();
    assert_eq!((stats.ticks_written, stats.write_errors), (3000, 0));
    assert!(stats.files.len() >= 3, "{:?}", stats.files);
    assert_eq!(stats.files[1], dir.join("run.1.mcap"));
    let mut ticks = 0;
    for f in &stats.files {
        let s = summarize(f).unwrap();
        assert!(!s.truncated, "{}", f.display());
        assert_eq!(s.messages["/track"], 1);
        assert_eq!(s.file_ticks_written, Some(s.ticks), "{}", f.display());
        ticks += s.ticks;
        assert!(std::fs::metadata(f).unwrap().len() < 64 * 1024 + 64 * 1024, "{}", f.display());
    }
    assert_eq!(ticks, 3000);
    assert_eq!(part_path(Path::new("/x/log"), 2), Path::new("/x/log.2"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_write_error_is_reported_with_the_os_reason_and_records_are_still_accepted() {
    let track = loop_track();
    let rec = Recorder::create(Path::new("/dev/full"), &header(&track), &RecorderSettings::default()).unwrap();
    assert_eq!(rec.path(), Path::new("/dev/full"), "a device is written in place");
    wait_for("the write error", || rec.write_errors() > 0);
    let reason = rec.first_error().unwrap();
    assert_eq!(reason, "/dev/full: No space left on device (os error 28)");
    for k in 0..10 {
        rec.record(&record(k, 0.0));
    }
    let stats = rec.finish().unwrap();
    assert_eq!(stats.ticks_written, 0);
    assert_eq!(stats.ticks_dropped, 10);
    assert_eq!((stats.write_errors, stats.resumes), (1, 0), "no parts beside a device");
    assert_eq!(stats.files, vec![PathBuf::from("/dev/full")]);
}

#[test]
fn a_device_is_written_in_place_and_never_rotates() {
    let track = loop_track();
    let settings = RecorderSettings { max_bytes: Some(4096), compression: LogCompression::Zstd, ..Default::default() };
    let rec = Recorder::create(Path::new("/dev/null"), &header(&track), &settings).unwrap();
    for k in 0..500 {
        rec.record(&record(k, 0.0));
    }
    let stats = rec.finish().unwrap();
    assert_eq!((stats.ticks_written, stats.ticks_dropped, stats.write_errors), (500, 0, 0));
    assert_eq!(stats.files, vec![PathBuf::from("/dev/null")]);
    assert!(Path::new("/dev/null").metadata().unwrap().file_type().is_char_device_like());
}

trait CharDevice {
    fn is_char_device_like(&self) -> bool;
}

impl CharDevice for std::fs::FileType {
    fn is_char_device_like(&self) -> bool {
        use std::os::unix::fs::FileTypeExt;
        self.is_char_device()
    }
}

#[test]
fn a_fifo_is_written_in_place_as_a_stream_without_seeking() {
    let dir = fresh_dir("fifo");
    let fifo = dir.join("log.fifo");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    if !made.is_ok_and(|s| s.success()) {
        eprintln!("SKIPPED: mkfifo failed here");
        return;
    }
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read(&fifo).unwrap())
    };
    let track = loop_track();
    // Compressed: chunks are built in memory, never patched in place.
    let settings = RecorderSettings { compression: LogCompression::Zstd, ..Default::default() };
    let rec = Recorder::create(&fifo, &header(&track), &settings).unwrap();
    assert_eq!(rec.path(), fifo);
    for k in 0..200 {
        rec.record(&record(k, 0.0));
    }
    let stats = rec.finish().unwrap();
    assert_eq!((stats.ticks_written, stats.write_errors), (200, 0), "{stats:?}");
    let bytes = reader.join().unwrap();
    let s = crate::log::summarize_bytes(&fifo, &bytes).unwrap();
    assert!(!s.truncated);
    assert_eq!(s.ticks, 200);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_part_name_taken_while_running_is_skipped_not_replaced() {
    let dir = fresh_dir("taken-part");
    let path = dir.join("run.mcap");
    let track = loop_track();
    let settings = RecorderSettings { max_bytes: Some(16 * 1024), ..Default::default() };
    let rec = Recorder::create(&path, &header(&track), &settings).unwrap();
    std::fs::write(dir.join("run.1.mcap"), b"someone else's").unwrap();
    for k in 0..400 {
        rec.record(&record(k, 0.0));
    }
    let stats = rec.finish().unwrap();
    assert_eq!(stats.write_errors, 0);
    assert!(stats.files.len() >= 2 && !stats.files.contains(&dir.join("run.1.mcap")), "{:?}", stats.files);
    assert_eq!(stats.files[1], dir.join("run.2.mcap"));
    assert_eq!(std::fs::read(dir.join("run.1.mcap")).unwrap(), b"someone else's");
    assert_eq!(ticks_in(&stats.files), 400);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn part_names_are_recognised_and_numbered_names_made() {
    let base = Path::new("/logs/run.mcap");
    assert!(is_part_name("run.1.mcap", base));
    assert!(is_part_name("run.12.mcap", base));
    assert!(!is_part_name("run.mcap", base));
    assert!(!is_part_name("run..mcap", base));
    assert!(!is_part_name("run.x.mcap", base));
    assert!(!is_part_name("run.1.mcap.bak", base));
    assert!(!is_part_name("runs.1.mcap", base));
    assert!(is_part_name("run.3", Path::new("run")));
    assert!(!is_part_name("run.3.mcap", Path::new("run")));
    assert_eq!(numbered_path(base, 2), Path::new("/logs/run-2.mcap"));
    assert_eq!(numbered_path(Path::new("run"), 1), Path::new("run-1"));
    assert_eq!(part_path(&numbered_path(base, 2), 3), Path::new("/logs/run-2.3.mcap"));
}

/// A run's log file for `path` in `dir`, then finished (one tick).
fn run_once(path: &Path, track: &Track) -> PathBuf {
    let rec = Recorder::create(path, &header(track), &RecorderSettings::default()).unwrap();
    let chosen = rec.path().to_path_buf();
    rec.record(&record(0, 0.0));
    let stats = rec.finish().unwrap();
    assert_eq!(stats.files[0], chosen);
    chosen
}

#[test]
fn an_existing_log_or_any_of_its_parts_is_never_replaced() {
    let dir = fresh_dir("names");
    let track = loop_track();
    let path = dir.join("run.mcap");
    assert_eq!(run_once(&path, &track), path);
    let first = std::fs::read(&path).unwrap();
    // The same path again: the next free name, the first file untouched.
    assert_eq!(run_once(&path, &track), dir.join("run-1.mcap"));
    assert_eq!(std::fs::read(&path).unwrap(), first);
    // A part of run-2 exists (a crashed rotated run): run-2 is taken as a whole.
    std::fs::write(dir.join("run-2.4.mcap"), b"old part").unwrap();
    assert_eq!(run_once(&path, &track), dir.join("run-3.mcap"));
    assert_eq!(std::fs::read(dir.join("run-2.4.mcap")).unwrap(), b"old part");
    // Only a part of the asked-for name exists: its base name is taken too.
    let other = dir.join("other.mcap");
    std::fs::write(dir.join("other.2.mcap"), b"old").unwrap();
    assert_eq!(run_once(&other, &track), dir.join("other-1.mcap"));
    // A dangling symbolic link is not followed (O_EXCL) nor replaced.
    let link = dir.join("link.mcap");
    std::os::unix::fs::symlink(dir.join("nowhere.mcap"), &link).unwrap();
    assert_eq!(run_once(&link, &track), dir.join("link-1.mcap"));
    assert!(!dir.join("nowhere.mcap").exists());
    // A directory that does not exist: an error naming the file.
    let e =
        Recorder::create(&dir.join("no/such/run.mcap"), &header(&track), &RecorderSettings::default()).err().unwrap();
    assert!(e.to_string().starts_with(&format!("{}", dir.join("no/such/run.mcap").display())), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_thread_init_runs_on_the_logger_thread_before_anything_is_written() {
    let dir = fresh_dir("init");
    let path = dir.join("run.mcap");
    let track = loop_track();
    let (tx, rx) = std::sync::mpsc::channel();
    let seen = path.clone();
    let init = move || {
        let len = std::fs::metadata(&seen).map(|m| m.len()).ok();
        let name = std::thread::current().name().map(str::to_string);
        tx.send((name, len)).unwrap();
    };
    let rec = Recorder::create_with_thread_init(&path, &header(&track), &RecorderSettings::default(), init).unwrap();
    rec.record(&record(0, 0.0));
    let stats = rec.finish().unwrap();
    let (name, len) = rx.recv().unwrap();
    assert_eq!(name.as_deref(), Some("kfc-logger"));
    assert_eq!(len, Some(0), "the file exists (created by create) and is still empty");
    assert_eq!(stats.ticks_written, 1);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Every file's ticks, read back, and the sum; each file's `kfc.log` count (when it has
/// one) is what it holds.
fn ticks_in(files: &[PathBuf]) -> u64 {
    files
        .iter()
        .map(|f| {
            let s = summarize(f).unwrap_or_else(|e| panic!("{e}"));
            if let Some(n) = s.file_ticks_written {
                assert_eq!(n, s.ticks, "{}", f.display());
            }
            s.ticks
        })
        .sum()
}

#[test]
fn after_a_full_disk_logging_resumes_in_the_next_part_and_counts_every_tick() {
    for (name, settings) in [
        ("plain", RecorderSettings { flush_every_s: 0.05, ..Default::default() }),
        ("zstd", RecorderSettings { flush_every_s: 0.05, compression: LogCompression::Zstd, ..Default::default() }),
        ("rotating", RecorderSettings { flush_every_s: 0.05, max_bytes: Some(32 * 1024), ..Default::default() }),
    ] {
        let dir = fresh_dir(&format!("full-{name}"));
        test_disk::fill(&dir, false);
        let path = dir.join("run.mcap");
        let track = loop_track();
        let rec = Recorder::create(&path, &header(&track), &settings).unwrap();
        let mut tick = 0;
        let mut record_some = |rec: &Recorder, n: u64| {
            for _ in 0..n {
                rec.record(&record(tick, 0.001 * tick as f64));
                tick += 1;
                std::thread::sleep(Duration::from_micros(200));
            }
        };
        record_some(&rec, 300);
        wait_for("the first ticks written", || rec.written() == 300);
        test_disk::fill(&dir, true);
        record_some(&rec, 10);
        wait_for("the write error", || rec.write_errors() > 0);
        record_some(&rec, 300);
        assert_eq!(rec.resumes(), 0, "{name}: the disk is still full");
        test_disk::fill(&dir, false);
        wait_for("the resume", || {
            record_some(&rec, 1);
            rec.resumes() > 0
        });
        record_some(&rec, 300);
        let stats = rec.finish().unwrap();
        let recorded = tick;
        assert_eq!(stats.ticks_written + stats.ticks_dropped, recorded, "{name}: {stats:?}");
        assert!(stats.ticks_dropped >= 300, "{name}: the ticks while full are lost: {stats:?}");
        assert!(stats.ticks_written >= 600, "{name}: {stats:?}");
        assert_eq!((stats.write_errors, stats.resumes), (1, 1), "{name}: {stats:?}");
        assert_eq!(ticks_in(&stats.files), stats.ticks_written, "{name}: {:?}", stats.files);
        // The part after the error says so, and the last file is complete.
        let last = summarize(stats.files.last().unwrap()).unwrap();
        assert!(!last.truncated, "{name}");
        assert!(stats.files.iter().any(|f| summarize(f).unwrap().run.contains_key("resumed_after_error")));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn a_disk_full_from_the_start_resumes_when_space_comes() {
    let dir = fresh_dir("full-start");
    test_disk::fill(&dir, true);
    let path = dir.join("run.mcap");
    let track = loop_track();
    let settings = RecorderSettings { flush_every_s: 0.05, ..Default::default() };
    let rec = Recorder::create(&path, &header(&track), &settings).unwrap();
    wait_for("the write error", || rec.write_errors() > 0);
    for k in 0..100 {
        rec.record(&record(k, 0.0));
    }
    // A few retries on the full disk.
    std::thread::sleep(RETRY_INTERVAL * 3);
    test_disk::fill(&dir, false);
    let mut k = 100;
    wait_for("the resume", || {
        rec.record(&record(k, 0.0));
        k += 1;
        std::thread::sleep(Duration::from_millis(1));
        rec.resumes() > 0
    });
    let stats = rec.finish().unwrap();
    assert_eq!(stats.ticks_written + stats.ticks_dropped, k);
    assert!(stats.ticks_dropped >= 100);
    // The failed tries left nothing behind: the part that worked is run.1.mcap, and the
    // directory holds the two files only.
    assert_eq!(stats.files, vec![path.clone(), dir.join("run.1.mcap")]);
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 2);
    assert_eq!(std::fs::metadata(&path).unwrap().len(), 0, "the first file held nothing");
    assert_eq!(ticks_in(&stats.files[1..]), stats.ticks_written);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn compressed_logs_rotate_after_a_bounded_number_of_chunks() {
    let dir = fresh_dir("chunks");
    let path = dir.join("run.mcap");
    let track = loop_track();
    let settings = RecorderSettings { flush_every_s: 0.01, compression: LogCompression::Zstd, ..Default::default() };
    let rec = Recorder::create(&path, &header(&track), &settings).unwrap();
    let mut k = 0;
    wait_for("a third file", || {
        rec.record(&record(k, 0.0));
        k += 1;
        std::thread::sleep(Duration::from_micros(500));
        dir.join("run.2.mcap").exists()
    });
    let stats = rec.finish().unwrap();
    assert!(stats.files.len() >= 3, "{:?}", stats.files);
    for f in &stats.files {
        let bytes = std::fs::read(f).unwrap();
        let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
        // The header's chunk, the flushes up to the limit, the one `finish` closes.
        assert!(summary.chunk_indexes.len() <= CHUNKS_PER_FILE as usize + 1, "{}", f.display());
    }
    assert_eq!(ticks_in(&stats.files), k);
    std::fs::remove_dir_all(&dir).unwrap();
}
