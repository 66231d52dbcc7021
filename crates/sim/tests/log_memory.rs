//! experiment
use std::alloc::{GlobalAlloc, Layout, System};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicI64, Ordering};
use std::time::Duration;

use kfc_core::{Command, FlatSample, Output, Status};
use kfc_sim::log::*;

struct Live;
static LIVE: AtomicI64 = AtomicI64::new(0);
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Live {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        LIVE.fetch_add(l.size() as i64, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        LIVE.fetch_sub(l.size() as i64, Ordering::Relaxed);
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        LIVE.fetch_add(n as i64 - l.size() as i64, Ordering::Relaxed);
        unsafe { System.realloc(p, l, n) }
    }
}
#[global_allocator]
static G: Live = Live;

fn record(tick: u64) -> TickRecord {
    let x = 0.05 * tick as f64;
    TickRecord {
        tick,
        t_ref_s: tick as f64 * 0.01,
        state: Some(StateRecord { seq: tick, x_m: x, ..StateRecord::default() }),
        reference: FlatSample { x_m: x, vx_mps: 1.0, ..FlatSample::default() },
        output: Output { command: Command { speed_mps: 1.0, ..Command::default() }, status: Status::default() },
        brake: None,
        state_accepted: true,
        stopping: false,
        timing: TimingRecord { deadline_ns: 1_000_000_000 + tick * 10_000_000, ..TimingRecord::default() },
    }
}

#[test]
fn measure() {
    for compression in [LogCompression::None, LogCompression::Zstd] {
        let dir = std::env::temp_dir().join(format!("kfc-mem-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("{compression:?}.mcap"));
        let track = kfc_trajectory::builtin::by_name("loop").unwrap();
        let header = LogHeader {
            track: &track,
            reference_path: None,
            laps: 1,
            metadata: BTreeMap::new(),
            start_ns: 1_000_000_000,
        };
        let rec = Recorder::create(
            &path,
            &header,
            &RecorderSettings { compression, flush_every_s: 0.01, ..Default::default() },
        )
        .unwrap();
        let mut marks = vec![];
        for k in 0..12000u64 {
            rec.record(&record(k));
            if k % 5 == 0 {
                std::thread::sleep(Duration::from_millis(2));
            }
            if k % 2000 == 1999 {
                std::thread::sleep(Duration::from_millis(100));
                marks.push(LIVE.load(Ordering::Relaxed));
            }
        }
        rec.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let summary = mcap::read::Summary::read(&bytes).unwrap().unwrap();
        let chunks = summary.chunk_indexes.len();
        eprintln!(
            "{compression:?}: chunks {chunks}, live bytes at each 1000 ticks {marks:?}; per chunk {:.0} B",
            (marks[5] - marks[0]) as f64 / (chunks as f64 * 5.0 / 6.0)
        );
    }
}
