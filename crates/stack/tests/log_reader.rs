//! The log reader never panics: mutated bytes of a valid log, written by the `Recorder`, give a
//! summary or a `LogError`.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::OnceLock;

use kfc_stack::log::{
    LogCompression, LogError, LogHeader, Recorder, RecorderSettings, TickRecord, summarize, summarize_bytes,
};

fn record(tick: u64) -> TickRecord {
    TickRecord::driving(tick, 0.05 * tick as f64, 1.0)
}

/// The bytes of a small finished log (40 ticks on the `loop` track) in each compression.
fn small_log(compression: LogCompression) -> Vec<u8> {
    let dir = std::env::temp_dir().join(format!("kfc-log-reader-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{compression:?}.mcap"));
    let track = kfc_trajectory::builtin::by_name("loop").unwrap();
    let header =
        LogHeader { track: &track, reference_path: None, laps: 1, metadata: BTreeMap::new(), start_ns: 1_000_000_000 };
    let settings = RecorderSettings { compression, ..RecorderSettings::default() };
    let rec = Recorder::create(&path, &header, &settings).unwrap();
    for k in 0..40 {
        assert!(rec.record(&record(k)));
    }
    rec.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    let _ = std::fs::remove_dir(&dir);
    bytes
}

fn logs() -> &'static [Vec<u8>; 3] {
    static LOGS: OnceLock<[Vec<u8>; 3]> = OnceLock::new();
    LOGS.get_or_init(|| [LogCompression::None, LogCompression::Zstd, LogCompression::Lz4].map(small_log))
}

#[test]
fn the_small_logs_read_back_in_every_compression() {
    for bytes in logs() {
        let s = summarize_bytes(Path::new("small.mcap"), bytes).unwrap();
        assert_eq!((s.ticks, s.messages["/track"]), (40, 1));
    }
}

#[test]
fn bytes_of_0xff_in_the_lengths_are_an_error_not_a_panic() {
    // 8 bytes set to all ones at offsets through the file (every one of the first 600, where
    // the header, schemas, channels and the first chunk's lengths are, then every 97th): the
    // lengths and offsets the reader trusts. Before the record lengths were capped, one of
    // them asked for 7e18 bytes and aborted the process.
    let bytes = &logs()[0];
    let offsets = (8..600).chain((600..bytes.len().saturating_sub(8)).step_by(97));
    for at in offsets {
        let mut b = bytes.clone();
        b[at..at + 8].fill(0xff);
        if let Err(e) = summarize_bytes(Path::new("ff.mcap"), &b) {
            assert!(e.to_string().starts_with("ff.mcap"), "{e}");
        }
    }
}

#[test]
fn a_file_that_is_not_mcap_names_the_file() {
    let e = summarize_bytes(Path::new("junk.mcap"), b"not an mcap file").unwrap_err();
    assert!(e.to_string().starts_with("junk.mcap"), "{e}");
    assert!(matches!(summarize(Path::new("/nonexistent/x.mcap")), Err(LogError::Io { .. })));
    // The magic, then garbage: an MCAP file, corrupted.
    let mut b = b"\x89MCAP0\r\n".to_vec();
    b.extend(std::iter::repeat_n(0xa4u8, 64));
    let e = summarize_bytes(Path::new("bad.mcap"), &b).unwrap_err();
    assert!(e.to_string().starts_with("bad.mcap: corrupted: "), "{e}");
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 256, ..Default::default() })]

    #[test]
    fn mutated_logs_give_a_summary_or_an_error(
        which in 0usize..3,
        edits in proptest::collection::vec((proptest::num::usize::ANY, proptest::num::u8::ANY, 1usize..9), 1..6),
        cut in proptest::option::of(proptest::num::usize::ANY),
    ) {
        let mut b = logs()[which].clone();
        for (at, byte, run) in edits {
            let i = at % b.len();
            let end = (i + run).min(b.len());
            b[i..end].fill(byte);
        }
        if let Some(c) = cut {
            b.truncate(c % (b.len() + 1));
        }
        match summarize_bytes(Path::new("m.mcap"), &b) {
            Ok(s) => proptest::prop_assert!(s.file == "m.mcap"),
            Err(e) => proptest::prop_assert!(e.to_string().starts_with("m.mcap"), "{}", e),
        }
    }
}
