//! MCAP logs of the control loop, and the paper's metrics computed back from a log.
//!
//! The loop hands one [`TickRecord`] per tick to a [`Recorder`]; the recorder's logger thread
//! turns it into JSON messages on several channels of an MCAP file. The tick never waits: the
//! queue is bounded, a full queue drops the record and counts it ([`Recorder::dropped`]).
//!
//! # Channels
//!
//! | topic | schema | when |
//! | --- | --- | --- |
//! | `/track` | `kfc.Track` | once per file, at its start: centre line and widths (the reference path is the periodic spline through these points, unless the message carries its own) |
//! | `/reference/path` | `foxglove.PosesInFrame` | once per file, at its start: the reference path for Foxglove's 3D panel |
//! | `/car/pose` | `foxglove.PoseInFrame` | every tick with a finite state |
//! | `/reference/pose` | `foxglove.PoseInFrame` | every tick (with a finite reference) |
//! | `/car/state` | `kfc.State` | every tick with a state, accepted or not (`accepted`) |
//! | `/reference/sample` | `kfc.ReferenceSample` | every tick |
//! | `/command` | `kfc.Command` | every tick |
//! | `/controller/status` | `kfc.ControllerStatus` | every tick: the step's status, `brake` (why), `fault` (the state fault's name), `stopping` |
//! | `/loop/timing` | `kfc.TickTiming` | every tick |
//!
//! Every per-tick message carries the tick number `tick`, so a reader joins them. Log times are
//! `CLOCK_MONOTONIC` nanoseconds of the loop's deadlines (they increase strictly); the metadata
//! record `kfc.run` holds the wall-clock start, the run's settings and the file's `part`, and
//! `kfc.log`, written at the end of each file, its counts (`ticks_written` in this file,
//! `ticks_dropped` so far, `end_ns`). A non-finite number is written as JSON `null`, which the
//! schemas allow wherever one can occur (see [Non-finite values](#non-finite-values)).
//!
//! # Non-finite values
//!
//! A state the monitor refused is logged as it came, NaN or infinite values included. JSON
//! has no such numbers: they are written as `null`, every float field of the `kfc.*` per-tick
//! schemas has the type `["number", "null"]`, and the reader reads `null` back as NaN (for the
//! optional `yaw_rate_radps` and `steer_rad`, as "not measured"). The Foxglove poses, whose
//! schema Foxglove fixes, are not written for a non-finite pose.
//!
//! # Crash safety
//!
//! The logger thread flushes every `flush_every_s` (default 1 s): after a SIGKILL the file is
//! readable up to its last flush (without the summary); [`summarize`] reads such a file and
//! says it was truncated. Dropping the recorder, or [`Recorder::finish`], writes a complete
//! file.
//!
//! # Files, rotation and write errors
//!
//! A run never overwrites or mixes with an existing log: it takes a free name beside it
//! (`run-1.mcap`, ...; [`Recorder::path`]). With `max_bytes` or `max_s`, and for compressed
//! logs every [`CHUNKS_PER_FILE`] chunks, the recorder finishes the file and goes on in
//! `run.1.mcap`, `run.2.mcap`, ... ([`part_path`]); each part is a complete MCAP with its own
//! schemas, `/track`, `/reference/path` and `kfc.run` (with `part`), so each reads on its own.
//! A write error (a full disk) abandons the file and the recorder resumes in the next part as
//! soon as one can be written, without failing the caller: see [`Recorder`].
//!
//! # Memory
//!
//! Constant while logging: an uncompressed log has no chunks (nothing is indexed in memory);
//! a compressed one rotates every [`CHUNKS_PER_FILE`] chunks because the MCAP writer keeps one
//! index entry per chunk until the file is finished.

use std::path::{Path, PathBuf};

mod read;
mod record;
mod schema;
mod summary;
mod write;

pub use read::{summarize, summarize_bytes};
pub use record::{LogHeader, StateRecord, TickRecord, TimingRecord};
pub use summary::LogSummary;
pub use write::{CHUNKS_PER_FILE, LogCompression, LogStats, RETRY_INTERVAL, Recorder, RecorderSettings};

/// Error writing or reading a log.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LogError {
    /// The file could not be created, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The MCAP library refused a record, or the file is not MCAP.
    #[error("{path}: MCAP: {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: mcap::McapError,
    },
    /// A message could not be encoded or decoded.
    #[error("{path}: JSON on {topic}: {source}")]
    Json {
        /// The file.
        path: PathBuf,
        /// The channel.
        topic: String,
        /// Why.
        #[source]
        source: serde_json::Error,
    },
    /// The log has no `/track` message, so the metrics cannot be computed.
    #[error("{0}: no /track message (not a kfc-car log?)")]
    NoTrack(PathBuf),
    /// The file is MCAP but cannot be read before its `/track` message.
    #[error("{path}: corrupted: {reason} before its /track message")]
    Corrupt {
        /// The log file.
        path: PathBuf,
        /// What the MCAP reader said.
        reason: String,
    },
    /// The MCAP reader failed on malformed data (a length or offset field that overflows).
    #[error("{path}: corrupted: the MCAP reader failed on malformed data ({reason})")]
    Malformed {
        /// The log file.
        path: PathBuf,
        /// What the reader said.
        reason: String,
    },
    /// The `/track` message does not describe a track.
    #[error("{path}: /track message: {reason}")]
    BadTrack {
        /// The log file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The logger thread panicked.
    #[error("the logger thread of {0} stopped abnormally")]
    Thread(PathBuf),
}

/// The file and the OS's reason of a log error, e.g. `run.mcap: No space left on device (os
/// error 28)` (the MCAP library's own message says only "I/O error").
pub fn error_reason(e: &LogError) -> String {
    match e {
        LogError::Mcap { path, source: mcap::McapError::Io(io) } | LogError::Io { path, source: io } => {
            format!("{}: {io}", path.display())
        }
        other => other.to_string(),
    }
}

/// Part `k` of a rotated log at `path`: part 0 is `path` itself, part `k` inserts `.k` before
/// the extension (`run.mcap`, `run.1.mcap`, `run.2.mcap`, ...; `run` gives `run.1`).
pub fn part_path(path: &Path, k: u32) -> PathBuf {
    if k == 0 {
        return path.to_path_buf();
    }
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name = match path.extension() {
        Some(ext) => format!("{stem}.{k}.{}", ext.to_string_lossy()),
        None => format!("{stem}.{k}"),
    };
    path.with_file_name(name)
}
