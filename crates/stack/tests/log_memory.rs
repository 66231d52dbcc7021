//! Logging in constant memory: the recorder's live heap stays flat while it writes hundreds
//! of flushes (chunks, when compressed). The MCAP writer keeps an index entry per chunk until
//! a file is finished, so an uncompressed log is written without chunks and a compressed one
//! rotates every `CHUNKS_PER_FILE` chunks. Prints the figures (`-- --nocapture`).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicI64, Ordering};
use std::time::Duration;

use kfc_stack::log::{CHUNKS_PER_FILE, LogCompression, LogHeader, Recorder, RecorderSettings, TickRecord};

/// Live heap bytes of the whole process (every thread: the logger's too).
static LIVE: AtomicI64 = AtomicI64::new(0);

struct LiveBytes;

// SAFETY: forwards every call to the system allocator with the caller's arguments, only
// counting the bytes.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for LiveBytes {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LIVE.fetch_add(layout.size() as i64, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size() as i64, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LIVE.fetch_add(new_size as i64 - layout.size() as i64, Ordering::Relaxed);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: LiveBytes = LiveBytes;

fn record(tick: u64) -> TickRecord {
    let mut r = common::tick_record(tick, 1.0);
    if let Some(s) = r.state.as_mut() {
        s.yaw_rate_radps = Some(0.1);
    }
    r
}

/// The process's resident set, KiB (printed only: it also holds what the allocator keeps).
fn vm_rss_kib() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or(0)
}

/// Chunks in a finished MCAP file, from its summary.
fn chunks_in(path: &std::path::Path) -> usize {
    let bytes = std::fs::read(path).unwrap();
    mcap::read::Summary::read(&bytes).unwrap().map_or(0, |s| s.chunk_indexes.len())
}

#[test]
fn the_recorder_writes_hundreds_of_flushes_in_flat_memory() {
    let dir = std::env::temp_dir().join(format!("kfc-log-memory-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let track = kfc_trajectory::builtin::by_name("loop").unwrap();
    for compression in [LogCompression::None, LogCompression::Zstd] {
        let path = dir.join(format!("{compression:?}.mcap"));
        let header = LogHeader {
            track: &track,
            reference_path: None,
            laps: 1,
            metadata: BTreeMap::new(),
            start_ns: 1_000_000_000,
        };
        // A flush every 10 ms: a minute and a half of 1 s flushes in a few seconds.
        let settings = RecorderSettings { compression, flush_every_s: 0.01, ..Default::default() };
        let rec = Recorder::create(&path, &header, &settings).unwrap();
        let (mut marks, mut rss) = (Vec::new(), Vec::new());
        for k in 0..6000u64 {
            rec.record(&record(k));
            std::thread::sleep(Duration::from_millis(1));
            if k % 1000 == 999 {
                // Let the logger drain the queue, then look.
                std::thread::sleep(Duration::from_millis(50));
                marks.push(LIVE.load(Ordering::Relaxed));
                rss.push(vm_rss_kib());
            }
        }
        let stats = rec.finish().unwrap();
        assert_eq!(stats.ticks_written, 6000);
        let chunks: usize = stats.files.iter().map(|f| chunks_in(f)).sum();
        let growth = marks[5] - marks[1];
        eprintln!(
            "{compression:?}: {} file(s), {chunks} chunk(s); live heap at each 1000 ticks {marks:?} bytes; \
             growth from the 2000th to the 6000th tick {growth} bytes; VmRSS {rss:?} KiB",
            stats.files.len()
        );
        match compression {
            LogCompression::None => assert_eq!((chunks, stats.files.len()), (0, 1), "uncompressed: no chunks"),
            _ => {
                // Hundreds of chunks, each file's bounded.
                assert!(chunks >= 200, "{chunks} chunks: too few to see a growth");
                assert!(stats.files.len() as u64 >= chunks as u64 / (CHUNKS_PER_FILE as u64 + 1));
            }
        }
        // About 250 bytes per chunk kept to the end would be 50 KB and more here.
        assert!(growth < 24 * 1024, "{compression:?}: the live heap grew by {growth} bytes: {marks:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
