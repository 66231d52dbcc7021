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
//! | `/track` | `kfc.Track` | once, at the start: centre line and widths (the reference path is the periodic spline through these points) |
//! | `/reference/path` | `foxglove.PosesInFrame` | once, at the start: the reference path for Foxglove's 3D panel |
//! | `/car/pose` | `foxglove.PoseInFrame` | every tick with a state |
//! | `/reference/pose` | `foxglove.PoseInFrame` | every tick |
//! | `/car/state` | `kfc.State` | every tick with a state |
//! | `/reference/sample` | `kfc.ReferenceSample` | every tick |
//! | `/command` | `kfc.Command` | every tick |
//! | `/controller/status` | `kfc.ControllerStatus` | every tick |
//! | `/loop/timing` | `kfc.TickTiming` | every tick |
//!
//! Every per-tick message carries the tick number `tick`, so a reader joins them. Log times are
//! `CLOCK_MONOTONIC` nanoseconds of the loop's deadlines (they increase strictly); the metadata
//! record `kfc.run` holds the wall-clock start and the run's settings, and `kfc.log`, written at
//! the end, the counts of written and dropped records.
//!
//! # Crash safety
//!
//! The logger thread flushes the open chunk every `flush_every_s` (default 1 s): after a SIGKILL
//! the file is readable up to its last flush (without the summary); [`summarize`] reads such a
//! file and says it was truncated. Dropping the recorder, or [`Recorder::finish`], writes a
//! complete file.
//!
//! # Rotation and write errors
//!
//! With `max_bytes` or `max_s` the recorder finishes the file and goes on in `run.1.mcap`,
//! `run.2.mcap`, ... ([`part_path`]); each part is a complete MCAP with its own schemas,
//! `/track`, `/reference/path` and `kfc.run` (with `part`), so each reads on its own. A write
//! error (a full disk) stops the log without failing the caller: see [`Recorder`].

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use kfc_core::{BrakeReason, FlatSample, Output, Status};
use kfc_trajectory::Track;
use serde::{Deserialize, Serialize};

use crate::metrics::{self, LapMeter, RunMetrics};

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

/// The measured state of one tick, as it came from the car.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StateRecord {
    /// Sequence number of the state message.
    pub seq: u64,
    /// The sender's stamp, ns.
    pub stamp_ns: u64,
    /// Rear-axle x, m.
    pub x_m: f64,
    /// Rear-axle y, m.
    pub y_m: f64,
    /// Heading, rad.
    pub theta_rad: f64,
    /// Forward speed, m/s.
    pub v_mps: f64,
    /// Yaw rate, rad/s, when the car measures it.
    pub yaw_rate_radps: Option<f64>,
    /// Steering angle, rad, when the car measures it.
    pub steer_rad: Option<f64>,
}

/// Timing of one tick.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TimingRecord {
    /// The tick's deadline (its start), `CLOCK_MONOTONIC` ns.
    pub deadline_ns: u64,
    /// How late the loop woke after the deadline, ns.
    pub wake_late_ns: u64,
    /// Compute time of the tick (read, step, write), ns.
    pub step_ns: u64,
    /// Deadline misses since the start (ticks that ended after the next deadline).
    pub deadline_misses: u64,
}

/// Everything the loop logs about one tick. `Copy` and without heap data, so handing it to the
/// recorder never allocates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickRecord {
    /// Tick number since the start of the run.
    pub tick: u64,
    /// Reference time of the tick, s.
    pub t_ref_s: f64,
    /// The state the tick acted on (`None`: none was available).
    pub state: Option<StateRecord>,
    /// The reference at `t_ref_s`.
    pub reference: FlatSample,
    /// The command sent and the step's status.
    pub output: Output,
    /// Why the tick braked, if it did.
    pub brake: Option<BrakeReason>,
    /// The state monitor accepted `state` and the controller acted on it (metrics take only
    /// such states; a refused state is logged as it came, for the post-mortem).
    pub state_accepted: bool,
    /// A brake tick sent after the run ended (SIGTERM, lap done): not a run tick.
    pub stopping: bool,
    /// Timing.
    pub timing: TimingRecord,
}

/// What a log is about: written once at the start.
#[derive(Clone, Debug)]
pub struct LogHeader<'a> {
    /// The track (its centre line gives ε and the track limits).
    pub track: &'a Track,
    /// The reference path's waypoints and whether it closes (`None`: the centre line, as for
    /// the planned references; a race line or timed samples have their own).
    pub reference_path: Option<(&'a [[f64; 2]], bool)>,
    /// Laps the run is meant to drive (0: open-ended).
    pub laps: u32,
    /// Free-form settings of the run (controller, trajectory kind, speed, ...), stored in the
    /// `kfc.run` metadata record.
    pub metadata: BTreeMap<String, String>,
    /// Log time of the start, `CLOCK_MONOTONIC` ns.
    pub start_ns: u64,
}

/// Settings of a [`Recorder`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecorderSettings {
    /// Records the queue holds before new ones are dropped (default 4096: 41 s at 100 Hz).
    pub queue: usize,
    /// Flush the open chunk this often, s (default 1).
    pub flush_every_s: f64,
    /// Chunk compression (default none; zstd makes the log several times smaller, and every
    /// MCAP reader, Foxglove and `kfc log summary` included, reads all three).
    pub compression: LogCompression,
    /// Start a new file when the current one reaches this many bytes (default none: one
    /// file). The files are `run.mcap`, `run.1.mcap`, `run.2.mcap`, ... (see [`part_path`]),
    /// each a complete MCAP with its own header messages; a file ends within one chunk (a
    /// quarter of `max_bytes`, at most 768 KiB) past the limit. At least 4096.
    pub max_bytes: Option<u64>,
    /// Start a new file after this many seconds of log time in the current one (default none).
    pub max_s: Option<f64>,
}

/// Chunk compression of an MCAP log.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LogCompression {
    /// Uncompressed chunks.
    #[default]
    None,
    /// Zstandard.
    Zstd,
    /// LZ4 frames.
    Lz4,
}

impl Default for RecorderSettings {
    fn default() -> Self {
        Self { queue: 4096, flush_every_s: 1.0, compression: LogCompression::None, max_bytes: None, max_s: None }
    }
}

/// Counts of a finished log.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct LogStats {
    /// Ticks written (over all files).
    pub ticks_written: u64,
    /// Ticks dropped: the queue was full, or the log had stopped after a write error.
    pub ticks_dropped: u64,
    /// Write errors met (the first stops the log; see [`Recorder`]).
    pub write_errors: u64,
    /// The first write error: the file and the OS's reason.
    pub first_error: Option<String>,
    /// The files written, in order (the first is the path given to [`Recorder::create`]).
    pub files: Vec<PathBuf>,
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

const TOPICS: [(&str, &str); 9] = [
    ("/track", "kfc.Track"),
    ("/reference/path", "foxglove.PosesInFrame"),
    ("/car/pose", "foxglove.PoseInFrame"),
    ("/reference/pose", "foxglove.PoseInFrame"),
    ("/car/state", "kfc.State"),
    ("/reference/sample", "kfc.ReferenceSample"),
    ("/command", "kfc.Command"),
    ("/controller/status", "kfc.ControllerStatus"),
    ("/loop/timing", "kfc.TickTiming"),
];

fn schema_of(name: &str) -> &'static str {
    match name {
        "foxglove.PoseInFrame" => concat!(
            r#"{"title":"foxglove.PoseInFrame","description":"A timestamped pose for an object or reference frame in 3D space","type":"object","properties":{"timestamp":"#,
            r#"{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}}"#,
            r#","frame_id":{"type":"string"},"pose":"#,
            r#"{"type":"object","properties":{"position":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"orientation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}}"#,
            "}}"
        ),
        "foxglove.PosesInFrame" => concat!(
            r#"{"title":"foxglove.PosesInFrame","description":"An array of timestamped poses for an object or reference frame in 3D space","type":"object","properties":{"timestamp":"#,
            r#"{"type":"object","properties":{"sec":{"type":"integer","minimum":0},"nsec":{"type":"integer","minimum":0,"maximum":999999999}}}"#,
            r#","frame_id":{"type":"string"},"poses":{"type":"array","items":"#,
            r#"{"type":"object","properties":{"position":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"orientation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}}"#,
            "}}}"
        ),
        "kfc.Track" => {
            r#"{"title":"kfc.Track","type":"object","properties":{"name":{"type":"string"},"laps":{"type":"integer"},"x_m":{"type":"array","items":{"type":"number"}},"y_m":{"type":"array","items":{"type":"number"}},"w_right_m":{"type":"array","items":{"type":"number"}},"w_left_m":{"type":"array","items":{"type":"number"}}},"required":["name","x_m","y_m","w_right_m","w_left_m"]}"#
        }
        "kfc.State" => {
            r#"{"title":"kfc.State","description":"Rear-axle state measured by the car","type":"object","properties":{"tick":{"type":"integer"},"seq":{"type":"integer"},"stamp_ns":{"type":"integer"},"x_m":{"type":"number"},"y_m":{"type":"number"},"theta_rad":{"type":"number"},"v_mps":{"type":"number"},"yaw_rate_radps":{"type":["number","null"]},"steer_rad":{"type":["number","null"]}}}"#
        }
        "kfc.ReferenceSample" => {
            r#"{"title":"kfc.ReferenceSample","description":"Flat-space reference at the tick's reference time","type":"object","properties":{"tick":{"type":"integer"},"t_ref_s":{"type":"number"},"x_m":{"type":"number"},"y_m":{"type":"number"},"vx_mps":{"type":"number"},"vy_mps":{"type":"number"},"ax_mps2":{"type":"number"},"ay_mps2":{"type":"number"}}}"#
        }
        "kfc.Command" => {
            r#"{"title":"kfc.Command","type":"object","properties":{"tick":{"type":"integer"},"speed_mps":{"type":"number"},"steer_rad":{"type":"number"},"accel_mps2":{"type":"number"},"mode":{"type":"string","enum":["drive","brake","idle"]}}}"#
        }
        "kfc.ControllerStatus" => {
            r#"{"title":"kfc.ControllerStatus","type":"object","properties":{"tick":{"type":"integer"},"speed_saturated":{"type":"boolean"},"steer_saturated":{"type":"boolean"},"threshold_active":{"type":"boolean"},"solver_failed":{"type":"boolean"},"fallback_active":{"type":"boolean"},"iterations":{"type":"integer"},"qp_iterations":{"type":"integer"},"brake":{"type":["string","null"]}}}"#
        }
        "kfc.TickTiming" => {
            r#"{"title":"kfc.TickTiming","type":"object","properties":{"tick":{"type":"integer"},"deadline_ns":{"type":"integer"},"wake_late_ns":{"type":"integer"},"step_ns":{"type":"integer"},"deadline_misses":{"type":"integer"}}}"#
        }
        _ => "{}",
    }
}

/// JSON views of the records, as written.
mod json {
    use serde::{Deserialize, Serialize};

    #[derive(Serialize, Deserialize)]
    pub struct Time {
        pub sec: u64,
        pub nsec: u32,
    }

    impl Time {
        pub fn from_ns(ns: u64) -> Self {
            Self { sec: ns / 1_000_000_000, nsec: (ns % 1_000_000_000) as u32 }
        }
    }

    #[derive(Serialize, Deserialize)]
    pub struct Vec3 {
        pub x: f64,
        pub y: f64,
        pub z: f64,
    }

    #[derive(Serialize, Deserialize)]
    pub struct Quat {
        pub x: f64,
        pub y: f64,
        pub z: f64,
        pub w: f64,
    }

    #[derive(Serialize, Deserialize)]
    pub struct Pose {
        pub position: Vec3,
        pub orientation: Quat,
    }

    impl Pose {
        /// A planar pose: position `(x, y, 0)`, yaw `theta` about z.
        pub fn planar(x: f64, y: f64, theta: f64) -> Self {
            let (s, c) = (0.5 * theta).sin_cos();
            Self { position: Vec3 { x, y, z: 0.0 }, orientation: Quat { x: 0.0, y: 0.0, z: s, w: c } }
        }
    }

    #[derive(Serialize)]
    pub struct PoseInFrame<'a> {
        pub timestamp: Time,
        pub frame_id: &'a str,
        pub pose: Pose,
    }

    #[derive(Serialize)]
    pub struct PosesInFrame<'a> {
        pub timestamp: Time,
        pub frame_id: &'a str,
        pub poses: Vec<Pose>,
    }

    #[derive(Serialize, Deserialize)]
    pub struct Track {
        pub name: String,
        pub laps: u32,
        pub x_m: Vec<f64>,
        pub y_m: Vec<f64>,
        pub w_right_m: Vec<f64>,
        pub w_left_m: Vec<f64>,
        /// The reference path's waypoints when it is not the centre line (a race line, samples).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pub reference_x_m: Option<Vec<f64>>,
        /// See `reference_x_m`.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pub reference_y_m: Option<Vec<f64>>,
        /// Whether that reference path closes (default true).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        pub reference_closed: Option<bool>,
    }

    #[derive(Serialize, Deserialize)]
    pub struct State {
        pub tick: u64,
        #[serde(flatten)]
        pub state: super::StateRecord,
    }

    #[derive(Serialize, Deserialize)]
    pub struct ReferenceSample {
        pub tick: u64,
        pub t_ref_s: f64,
        pub x_m: f64,
        pub y_m: f64,
        pub vx_mps: f64,
        pub vy_mps: f64,
        pub ax_mps2: f64,
        pub ay_mps2: f64,
    }

    #[derive(Serialize, Deserialize)]
    pub struct Command {
        pub tick: u64,
        pub speed_mps: f64,
        pub steer_rad: f64,
        pub accel_mps2: f64,
        pub mode: kfc_core::DriveMode,
    }

    #[derive(Serialize, Deserialize)]
    pub struct ControllerStatus {
        pub tick: u64,
        #[serde(flatten)]
        pub status: kfc_core::Status,
        pub brake: Option<String>,
    }

    #[derive(Serialize, Deserialize)]
    pub struct TickTiming {
        pub tick: u64,
        #[serde(flatten)]
        pub timing: super::TimingRecord,
    }
}

/// A file writer that counts the bytes that reached the file (so rotation knows its size).
struct CountingFile {
    inner: BufWriter<File>,
    pos: u64,
    end: Arc<AtomicU64>,
}

impl std::io::Write for CountingFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.pos += n as u64;
        self.end.fetch_max(self.pos, Ordering::Relaxed);
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

impl std::io::Seek for CountingFile {
    fn seek(&mut self, to: std::io::SeekFrom) -> std::io::Result<u64> {
        self.pos = self.inner.seek(to)?;
        Ok(self.pos)
    }
}

/// The header records every file of a log starts with, encoded once.
struct Header {
    metadata: BTreeMap<String, String>,
    track: Vec<u8>,
    reference_path: Vec<u8>,
    start_ns: u64,
}

impl Header {
    fn encode(path: &Path, h: &LogHeader<'_>) -> Result<Self, LogError> {
        let json_err = |topic: &str| {
            let topic = topic.to_string();
            move |source| LogError::Json { path: path.to_path_buf(), topic, source }
        };
        let track = h.track;
        let track_msg = json::Track {
            name: track.name.clone(),
            laps: h.laps,
            x_m: track.points.iter().map(|p| p[0]).collect(),
            y_m: track.points.iter().map(|p| p[1]).collect(),
            w_right_m: track.w_right_m.clone(),
            w_left_m: track.w_left_m.clone(),
            reference_x_m: h.reference_path.map(|(p, _)| p.iter().map(|p| p[0]).collect()),
            reference_y_m: h.reference_path.map(|(p, _)| p.iter().map(|p| p[1]).collect()),
            reference_closed: h.reference_path.map(|(_, closed)| closed),
        };
        let (points, closed) = h.reference_path.unwrap_or((&track.points, true));
        let n = points.len();
        let poses = (0..n)
            .map(|i| {
                let (p, q) =
                    if i + 1 < n || closed { (points[i], points[(i + 1) % n]) } else { (points[i - 1], points[i]) };
                json::Pose::planar(points[i][0], points[i][1], (q[1] - p[1]).atan2(q[0] - p[0]))
            })
            .collect();
        let t = h.start_ns;
        let path_msg = json::PosesInFrame { timestamp: json::Time::from_ns(t), frame_id: "map", poses };
        let mut metadata = h.metadata.clone();
        metadata.insert("clock".into(), "CLOCK_MONOTONIC".into());
        metadata.insert("start_ns".into(), t.to_string());
        if let Ok(wall) = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH) {
            metadata.insert("wall_start_unix_ns".into(), wall.as_nanos().to_string());
        }
        Ok(Self {
            metadata,
            track: serde_json::to_vec(&track_msg).map_err(json_err(TOPICS[0].0))?,
            reference_path: serde_json::to_vec(&path_msg).map_err(json_err(TOPICS[1].0))?,
            start_ns: t,
        })
    }
}

/// The open MCAP file and its channel ids (owned by the logger thread).
struct Sink {
    path: PathBuf,
    writer: mcap::Writer<CountingFile>,
    channels: [u16; TOPICS.len()],
    sequence: u32,
    bytes: Arc<AtomicU64>,
    /// Ticks written to this file.
    ticks: u64,
    /// Log time of this file's first record, ns.
    start_ns: u64,
}

impl Sink {
    /// Write the header records of part `part` (schemas, channels, `kfc.run` metadata, `/track`,
    /// `/reference/path`, at log time `t`) to `file`, and flush them.
    fn open(
        path: &Path,
        file: File,
        header: &Header,
        settings: &RecorderSettings,
        part: u32,
        t: u64,
    ) -> Result<Self, LogError> {
        let mcap_err = |source| LogError::Mcap { path: path.to_path_buf(), source };
        let compression = match settings.compression {
            LogCompression::None => None,
            LogCompression::Zstd => Some(mcap::Compression::Zstd),
            LogCompression::Lz4 => Some(mcap::Compression::Lz4),
        };
        let mut options = mcap::WriteOptions::new()
            .compression(compression)
            .profile("")
            .library(concat!("kfc-sim ", env!("CARGO_PKG_VERSION")));
        if let Some(max) = settings.max_bytes {
            options = options.chunk_size(Some((max / 4).clamp(1024, mcap::WriteOptions::DEFAULT_CHUNK_SIZE)));
        }
        let bytes = Arc::new(AtomicU64::new(0));
        let out = CountingFile { inner: BufWriter::new(file), pos: 0, end: Arc::clone(&bytes) };
        let mut writer = options.create(out).map_err(mcap_err)?;
        let mut channels = [0u16; TOPICS.len()];
        let mut schemas: BTreeMap<&str, u16> = BTreeMap::new();
        for (i, (topic, schema)) in TOPICS.iter().enumerate() {
            let id = match schemas.get(schema) {
                Some(&id) => id,
                None => {
                    let id = writer.add_schema(schema, "jsonschema", schema_of(schema).as_bytes()).map_err(mcap_err)?;
                    schemas.insert(schema, id);
                    id
                }
            };
            channels[i] = writer.add_channel(id, topic, "json", &BTreeMap::new()).map_err(mcap_err)?;
        }
        let mut metadata = header.metadata.clone();
        metadata.insert("part".into(), part.to_string());
        writer.write_metadata(&mcap::records::Metadata { name: "kfc.run".into(), metadata }).map_err(mcap_err)?;
        let mut sink = Sink { path: path.to_path_buf(), writer, channels, sequence: 0, bytes, ticks: 0, start_ns: t };
        sink.write_raw(0, t, &header.track)?;
        sink.write_raw(1, t, &header.reference_path)?;
        sink.writer.flush().map_err(mcap_err)?;
        Ok(sink)
    }

    fn mcap_err(&self, source: mcap::McapError) -> LogError {
        LogError::Mcap { path: self.path.clone(), source }
    }

    fn write_raw(&mut self, topic: usize, log_time: u64, data: &[u8]) -> Result<(), LogError> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: self.channels[topic],
            sequence: self.sequence,
            log_time,
            publish_time: log_time,
        };
        self.writer.write_to_known_channel(&header, data).map_err(|e| self.mcap_err(e))
    }

    fn write<T: Serialize>(&mut self, topic: usize, log_time: u64, value: &T) -> Result<(), LogError> {
        let data = serde_json::to_vec(value).map_err(|source| LogError::Json {
            path: self.path.clone(),
            topic: TOPICS[topic].0.to_string(),
            source,
        })?;
        self.write_raw(topic, log_time, &data)
    }

    fn write_tick(&mut self, r: &TickRecord) -> Result<(), LogError> {
        let t = r.timing.deadline_ns;
        let tick = r.tick;
        if let Some(s) = r.state {
            let pose = json::PoseInFrame {
                timestamp: json::Time::from_ns(t),
                frame_id: "map",
                pose: json::Pose::planar(s.x_m, s.y_m, s.theta_rad),
            };
            self.write(2, t, &pose)?;
        }
        let f = &r.reference;
        let pose = json::PoseInFrame {
            timestamp: json::Time::from_ns(t),
            frame_id: "map",
            pose: json::Pose::planar(f.x_m, f.y_m, f.heading_rad()),
        };
        self.write(3, t, &pose)?;
        if let Some(state) = r.state {
            self.write(4, t, &json::State { tick, state })?;
        }
        let sample = json::ReferenceSample {
            tick,
            t_ref_s: r.t_ref_s,
            x_m: f.x_m,
            y_m: f.y_m,
            vx_mps: f.vx_mps,
            vy_mps: f.vy_mps,
            ax_mps2: f.ax_mps2,
            ay_mps2: f.ay_mps2,
        };
        self.write(5, t, &sample)?;
        let c = &r.output.command;
        let command = json::Command {
            tick,
            speed_mps: c.speed_mps,
            steer_rad: c.steer_rad,
            accel_mps2: c.accel_mps2,
            mode: c.mode,
        };
        self.write(6, t, &command)?;
        let status = json::ControllerStatus { tick, status: r.output.status, brake: r.brake.map(|b| b.to_string()) };
        self.write(7, t, &status)?;
        self.write(8, t, &json::TickTiming { tick, timing: r.timing })?;
        self.ticks += 1;
        Ok(())
    }

    /// Write the `kfc.log` metadata (this file's counts) and the summary: a complete file.
    fn finish(mut self, dropped: u64, end_ns: u64) -> Result<(), LogError> {
        let mut metadata = BTreeMap::new();
        metadata.insert("ticks_written".into(), self.ticks.to_string());
        metadata.insert("ticks_dropped".into(), dropped.to_string());
        metadata.insert("end_ns".into(), end_ns.to_string());
        self.writer
            .write_metadata(&mcap::records::Metadata { name: "kfc.log".into(), metadata })
            .map_err(|e| self.mcap_err(e))?;
        self.writer.finish().map_err(|e| self.mcap_err(e))?;
        Ok(())
    }

    /// Give up on a file after a write error, without the writer's own `finish` on drop
    /// (which would write into the failed file again).
    fn abandon(self) {
        drop(self.writer.into_inner());
    }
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

/// State shared between the recorder and its logger thread.
#[derive(Default)]
struct Shared {
    dropped: AtomicU64,
    errors: AtomicU64,
    first_error: std::sync::Mutex<Option<String>>,
}

impl Shared {
    fn fault(&self, e: &LogError) {
        if let Ok(mut first) = self.first_error.lock()
            && first.is_none()
        {
            *first = Some(error_reason(e));
        }
        // After the message, so a reader that sees the count also sees the message.
        self.errors.fetch_add(1, Ordering::Release);
    }
}

/// Writes [`TickRecord`]s to MCAP files from a logger thread.
///
/// # Faults
///
/// Only creating the first file is an error of [`Recorder::create`]. A write error after that
/// (a full disk) stops the log: the recorder counts it ([`Recorder::write_errors`]), keeps the
/// first with its file and OS reason ([`Recorder::first_error`]) for the caller to report at
/// once, and drops (and counts) the records that follow; [`Recorder::record`] never fails for
/// it, so the loop goes on. The files finished before the error are complete; the one that
/// failed is readable up to its last flush.
///
/// # Allocation
/// [`Recorder::record`] never allocates and never blocks.
pub struct Recorder {
    path: PathBuf,
    tx: Option<SyncSender<TickRecord>>,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<(u64, Vec<PathBuf>)>>,
}

impl Recorder {
    /// Create the file at `path` and start the logger thread, which writes the header records
    /// (schemas, channels, `/track`, `/reference/path`, `kfc.run` metadata) and then the ticks.
    ///
    /// # Errors
    /// [`LogError`] when the file cannot be created or the thread cannot start. Errors writing
    /// it are faults (see [`Recorder`]).
    pub fn create(path: &Path, header: &LogHeader<'_>, settings: &RecorderSettings) -> Result<Self, LogError> {
        let io = |source| LogError::Io { path: path.to_path_buf(), source };
        let file = File::create(path).map_err(io)?;
        let header = Header::encode(path, header)?;
        let (tx, rx) = sync_channel(settings.queue.max(1));
        let shared = Arc::new(Shared::default());
        let mut logger = Logger {
            base: path.to_path_buf(),
            header,
            settings: *settings,
            flush_every: Duration::from_secs_f64(settings.flush_every_s.clamp(0.01, 3600.0)),
            sink: None,
            part: 0,
            files: vec![path.to_path_buf()],
            written: 0,
            last_t: 0,
            shared: Arc::clone(&shared),
        };
        let thread = std::thread::Builder::new()
            .name("kfc-logger".into())
            .spawn(move || {
                let t = logger.header.start_ns;
                logger.sink = Sink::open(&logger.base, file, &logger.header, &logger.settings, 0, t)
                    .map_err(|e| logger.shared.fault(&e))
                    .ok();
                logger.run(&rx)
            })
            .map_err(io)?;
        Ok(Self { path: path.to_path_buf(), tx: Some(tx), shared, thread: Some(thread) })
    }

    /// Queue one tick for the log. Returns false (and counts it) when the queue is full.
    ///
    /// # Panics
    /// Never.
    pub fn record(&self, record: &TickRecord) -> bool {
        let Some(tx) = &self.tx else { return false };
        match tx.try_send(*record) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                self.shared.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Records dropped so far because the queue was full (or the log stopped on an error).
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// Write errors so far (one atomic load: cheap enough to poll every tick).
    pub fn write_errors(&self) -> u64 {
        self.shared.errors.load(Ordering::Acquire)
    }

    /// The first write error, its file and the OS's reason (`None` while there is none).
    pub fn first_error(&self) -> Option<String> {
        self.shared.first_error.lock().ok().and_then(|e| e.clone())
    }

    /// Drain the queue, write the `kfc.log` metadata and the summary, close the file.
    ///
    /// # Errors
    /// [`LogError::Thread`] when the logger thread panicked; write errors are in the stats.
    pub fn finish(mut self) -> Result<LogStats, LogError> {
        self.close()
    }

    fn close(&mut self) -> Result<LogStats, LogError> {
        drop(self.tx.take());
        let Some(thread) = self.thread.take() else { return Ok(LogStats::default()) };
        let (written, files) = thread.join().map_err(|_| LogError::Thread(self.path.clone()))?;
        Ok(LogStats {
            ticks_written: written,
            ticks_dropped: self.dropped(),
            write_errors: self.write_errors(),
            first_error: self.first_error(),
            files,
        })
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        // Errors have no one to go to here; `finish` reports them.
        let _ = self.close();
    }
}

/// The logger thread's state: the open file, rotation, counts.
struct Logger {
    base: PathBuf,
    header: Header,
    settings: RecorderSettings,
    flush_every: Duration,
    sink: Option<Sink>,
    part: u32,
    files: Vec<PathBuf>,
    written: u64,
    last_t: u64,
    shared: Arc<Shared>,
}

impl Logger {
    /// Write records until the recorder closes the queue; returns the ticks written and the
    /// files.
    fn run(mut self, rx: &Receiver<TickRecord>) -> (u64, Vec<PathBuf>) {
        let mut last_flush = Instant::now();
        loop {
            match rx.recv_timeout(self.flush_every) {
                Ok(r) => self.write(&r),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => break,
            }
            if last_flush.elapsed() >= self.flush_every {
                if let Some(sink) = self.sink.as_mut()
                    && let Err(e) = sink.writer.flush()
                {
                    let e = sink.mcap_err(e);
                    self.fail(&e);
                }
                last_flush = Instant::now();
            }
        }
        if let Some(sink) = self.sink.take() {
            let dropped = self.shared.dropped.load(Ordering::Relaxed);
            if let Err(e) = sink.finish(dropped, self.last_t) {
                self.shared.fault(&e);
            }
        }
        (self.written, self.files)
    }

    fn fail(&mut self, e: &LogError) {
        self.shared.fault(e);
        if let Some(sink) = self.sink.take() {
            sink.abandon();
        }
    }

    fn write(&mut self, r: &TickRecord) {
        let t = r.timing.deadline_ns;
        self.last_t = t;
        self.rotate_if_due(t);
        let Some(sink) = self.sink.as_mut() else {
            self.shared.dropped.fetch_add(1, Ordering::Relaxed);
            return;
        };
        match sink.write_tick(r) {
            Ok(()) => self.written += 1,
            Err(e) => {
                self.shared.dropped.fetch_add(1, Ordering::Relaxed);
                self.fail(&e);
            }
        }
    }

    /// Finish the current file and open the next part when it reached `max_bytes` or `max_s`.
    fn rotate_if_due(&mut self, t: u64) {
        let Some(sink) = self.sink.as_ref() else { return };
        let full = self.settings.max_bytes.is_some_and(|m| sink.bytes.load(Ordering::Relaxed) >= m);
        let old = self.settings.max_s.is_some_and(|s| t.saturating_sub(sink.start_ns) as f64 * 1e-9 >= s);
        if !(full || old) || sink.ticks == 0 {
            return;
        }
        let Some(sink) = self.sink.take() else { return };
        let dropped = self.shared.dropped.load(Ordering::Relaxed);
        if let Err(e) = sink.finish(dropped, t) {
            self.shared.fault(&e);
            return;
        }
        self.part += 1;
        let path = part_path(&self.base, self.part);
        let file = match File::create(&path) {
            Ok(f) => f,
            Err(source) => {
                self.shared.fault(&LogError::Io { path, source });
                return;
            }
        };
        self.files.push(path.clone());
        match Sink::open(&path, file, &self.header, &self.settings, self.part, t) {
            Ok(s) => self.sink = Some(s),
            Err(e) => self.fail(&e),
        }
    }
}

/// The paper's metrics and the loop's health, computed from a log.
#[derive(Clone, Debug, Default, Serialize)]
pub struct LogSummary {
    /// The log file.
    pub file: String,
    /// Track name.
    pub track: String,
    /// Controller name (from the `kfc.run` metadata).
    pub controller: Option<String>,
    /// The `kfc.run` metadata.
    pub run: BTreeMap<String, String>,
    /// The file ended without its summary (the writer was killed); read up to the last flush.
    pub truncated: bool,
    /// Messages per topic.
    pub messages: BTreeMap<String, u64>,
    /// Ticks logged.
    pub ticks: u64,
    /// Ticks with a state.
    pub state_ticks: u64,
    /// Ticks that commanded brake instead of the controller's output (stale or missing state,
    /// controller error), with or without a state record.
    pub brake_ticks: u64,
    /// Deadline misses reported by the last tick.
    pub deadline_misses: u64,
    /// Largest wake-up delay after a deadline, µs.
    pub wake_late_us_max: f64,
    /// Records dropped by the recorder (from the `kfc.log` metadata; `None` if truncated).
    pub ticks_dropped: Option<u64>,
    /// Gaps in the state sequence numbers (states lost between ticks).
    pub state_seq_gaps: u64,
    /// Log times increased strictly on every per-tick channel.
    pub times_increasing: bool,
    /// The paper's metrics over the ticks with a state, up to the end of the lap(s).
    pub metrics: RunMetrics,
}

#[derive(Default, Clone, Copy)]
struct Joined {
    state: Option<StateRecord>,
    reference: Option<[f64; 2]>,
    deadline_ns: Option<u64>,
    step_ns: Option<u64>,
    brake: bool,
    status: Status,
}

/// Read the log at `path` and compute the paper's metrics from it, like the in-process runner
/// does from a simulated run: `rmse_t` from the logged state and reference sample of each tick,
/// `rmse_p` and ε by projection on the track's spline, the lap time where the distance
/// travelled along the path reaches the laps asked for (interpolated between ticks).
///
/// A truncated file (the loop was killed) is read up to its last flush.
///
/// # Errors
/// [`LogError`] when the file cannot be read, is not MCAP, or has no `/track`.
///
/// # Panics
/// Never, whatever the file holds (see [`summarize_bytes`]).
pub fn summarize(path: &Path) -> Result<LogSummary, LogError> {
    let buf = std::fs::read(path).map_err(|source| LogError::Io { path: path.to_path_buf(), source })?;
    summarize_bytes(path, &buf)
}

/// [`summarize`] of the bytes of a log; `path` names it in the summary and in errors.
///
/// The `mcap` crate trusts some length fields: on crafted bytes its arithmetic overflows, which
/// panics in a build with overflow checks (debug builds, the tests). Such a panic is caught here
/// (without its message on stderr) and reported as [`LogError::Malformed`].
///
/// # Errors
/// As [`summarize`].
///
/// # Panics
/// Never.
pub fn summarize_bytes(path: &Path, buf: &[u8]) -> Result<LogSummary, LogError> {
    quiet_panics::catch(|| read_summary(path, buf))
        .unwrap_or_else(|what| Err(LogError::Malformed { path: path.to_path_buf(), reason: what }))
}

/// Catching a panic of the `mcap` reader without the default hook printing it: a hook,
/// installed once, stays silent while this thread is inside [`quiet_panics::catch`] and hands
/// every other panic to the hook that was there before.
mod quiet_panics {
    use std::cell::Cell;
    use std::panic::{AssertUnwindSafe, catch_unwind};
    use std::sync::Once;

    thread_local! {
        static QUIET: Cell<bool> = const { Cell::new(false) };
    }

    /// `f()`, or the panic's message when it panicked.
    pub fn catch<T>(f: impl FnOnce() -> T) -> Result<T, String> {
        static HOOK: Once = Once::new();
        HOOK.call_once(|| {
            let previous = std::panic::take_hook();
            std::panic::set_hook(Box::new(move |info| {
                if !QUIET.with(Cell::get) {
                    previous(info);
                }
            }));
        });
        let was = QUIET.with(|q| q.replace(true));
        // The reader only reads `buf` and builds its own values: nothing it leaves half-done
        // is seen after a panic.
        let result = catch_unwind(AssertUnwindSafe(f));
        QUIET.with(|q| q.set(was));
        result.map_err(|payload| {
            payload
                .downcast_ref::<&str>()
                .map(|s| (*s).to_string())
                .or_else(|| payload.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "a panic".into())
        })
    }
}

/// Why [`walk_records`] stopped early: the caller's error, or an MCAP error of a record the
/// caller refused.
enum Stop {
    Log(LogError),
    Mcap(mcap::McapError),
}

impl From<LogError> for Stop {
    fn from(e: LogError) -> Self {
        Self::Log(e)
    }
}

/// Most bytes of one record, chunk contents included: the file's length or 64 MiB, whichever
/// is more. The reader trusts the length fields it reads, and without a cap a corrupted one asks
/// for exabytes (an allocation abort, not an error); no kfc record comes near 64 MiB (the largest,
/// `/track` of a 2000-point track, is about 150 KB) and no uncompressed record is longer than
/// its file.
const MIN_RECORD_LIMIT_BYTES: usize = 64 << 20;

/// Call `f` on each record of the MCAP bytes `buf` in file order, chunks opened (a missing end
/// magic allowed), every record length capped (see [`MIN_RECORD_LIMIT_BYTES`]). Returns the
/// number of records read and the MCAP error that ended the file early, if one did; an error of
/// `f` stops the walk and is returned.
fn walk_records(
    buf: &[u8],
    mut f: impl FnMut(mcap::records::Record<'_>) -> Result<(), Stop>,
) -> Result<(usize, Option<mcap::McapError>), Stop> {
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let options = LinearReaderOptions::default()
        .with_skip_end_magic(true)
        .with_record_length_limit(buf.len().max(MIN_RECORD_LIMIT_BYTES));
    let mut reader = LinearReader::new_with_options(options);
    let (mut pos, mut records) = (0, 0);
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let n = need.min(buf.len() - pos);
                reader.insert(n).copy_from_slice(&buf[pos..pos + n]);
                reader.notify_read(n);
                pos += n;
            }
            Ok(LinearReadEvent::Record { data, opcode }) => match mcap::parse_record(opcode, data) {
                Ok(record) => {
                    records += 1;
                    f(record)?;
                }
                Err(e) => return Ok((records, Some(e))),
            },
            Err(e) => return Ok((records, Some(e))),
        }
    }
    Ok((records, None))
}

/// One message of a kfc-car log, joined into its tick (or taken as the track).
fn take_message(
    path: &Path,
    topic: &str,
    data: &[u8],
    track: &mut Option<json::Track>,
    ticks: &mut BTreeMap<u64, Joined>,
    out: &mut LogSummary,
) -> Result<(), LogError> {
    let json_err = |topic: &str, source| LogError::Json { path: path.to_path_buf(), topic: topic.to_string(), source };
    match topic {
        "/track" => {
            if track.is_some() {
                return Err(LogError::BadTrack {
                    path: path.to_path_buf(),
                    reason: "more than one /track message".into(),
                });
            }
            *track = Some(serde_json::from_slice(data).map_err(|e| json_err(topic, e))?);
        }
        "/car/state" => {
            let s: json::State = serde_json::from_slice(data).map_err(|e| json_err(topic, e))?;
            ticks.entry(s.tick).or_default().state = Some(s.state);
        }
        "/reference/sample" => {
            let s: json::ReferenceSample = serde_json::from_slice(data).map_err(|e| json_err(topic, e))?;
            ticks.entry(s.tick).or_default().reference = Some([s.x_m, s.y_m]);
        }
        "/controller/status" => {
            let s: json::ControllerStatus = serde_json::from_slice(data).map_err(|e| json_err(topic, e))?;
            let j = ticks.entry(s.tick).or_default();
            j.brake = s.brake.is_some();
            j.status = s.status;
        }
        "/loop/timing" => {
            let s: json::TickTiming = serde_json::from_slice(data).map_err(|e| json_err(topic, e))?;
            let j = ticks.entry(s.tick).or_default();
            j.deadline_ns = Some(s.timing.deadline_ns);
            j.step_ns = Some(s.timing.step_ns);
            out.deadline_misses = out.deadline_misses.max(s.timing.deadline_misses);
            out.wake_late_us_max = out.wake_late_us_max.max(s.timing.wake_late_ns as f64 / 1000.0);
        }
        _ => {}
    }
    Ok(())
}

/// The body of [`summarize_bytes`], which may panic inside `mcap` on malformed data.
fn read_summary(path: &Path, buf: &[u8]) -> Result<LogSummary, LogError> {
    let mut out = LogSummary { file: path.display().to_string(), times_increasing: true, ..LogSummary::default() };
    let mut track: Option<json::Track> = None;
    let mut ticks: BTreeMap<u64, Joined> = BTreeMap::new();
    let mut last_time: BTreeMap<String, u64> = BTreeMap::new();
    let mut topics: BTreeMap<u16, String> = BTreeMap::new();
    let (records, stopped) = walk_records(buf, |record| {
        use mcap::records::Record;
        let (header, data) = match record {
            Record::Channel(c) => {
                topics.insert(c.id, c.topic);
                return Ok(());
            }
            Record::Metadata(md) if md.name == "kfc.run" => {
                out.run = md.metadata;
                return Ok(());
            }
            Record::Metadata(md) if md.name == "kfc.log" => {
                out.ticks_dropped = md.metadata.get("ticks_dropped").and_then(|v| v.parse().ok());
                return Ok(());
            }
            Record::Message { header, data } => (header, data),
            _ => return Ok(()),
        };
        let Some(topic) = topics.get(&header.channel_id).map(String::as_str) else {
            return Err(Stop::Mcap(mcap::McapError::UnknownChannel(header.sequence, header.channel_id)));
        };
        *out.messages.entry(topic.to_string()).or_insert(0) += 1;
        if topic != "/track" && topic != "/reference/path" {
            if let Some(&prev) = last_time.get(topic) {
                out.times_increasing &= header.log_time > prev;
            }
            last_time.insert(topic.to_string(), header.log_time);
        }
        take_message(path, topic, &data, &mut track, &mut ticks, &mut out).map_err(Stop::Log)
    })
    .map_err(|stop| match stop {
        Stop::Log(e) => e,
        Stop::Mcap(e) => LogError::Corrupt { path: path.to_path_buf(), reason: e.to_string() },
    })?;
    // An MCAP error ends the reading: without the magic the file is not MCAP, before the track it
    // is corrupted, after it the rest is lost (a killed loop's last chunk).
    let truncated = match stopped {
        None => false,
        Some(source @ mcap::McapError::BadMagic) if records == 0 => {
            return Err(LogError::Mcap { path: path.to_path_buf(), source });
        }
        Some(e) if track.is_none() => {
            return Err(LogError::Corrupt { path: path.to_path_buf(), reason: e.to_string() });
        }
        Some(_) => true,
    };
    out.truncated = truncated || out.ticks_dropped.is_none();
    out.controller = out.run.get("controller").cloned();
    let track = track.ok_or_else(|| LogError::NoTrack(path.to_path_buf()))?;
    check_track(&track).map_err(|reason| LogError::BadTrack { path: path.to_path_buf(), reason })?;
    out.track = track.name.clone();
    let laps = track.laps;
    let reference = match (&track.reference_x_m, &track.reference_y_m) {
        (Some(x), Some(y)) => {
            Some((x.iter().zip(y).map(|(&x, &y)| [x, y]).collect::<Vec<_>>(), track.reference_closed.unwrap_or(true)))
        }
        _ => None,
    };
    let track = Track {
        name: track.name,
        points: track.x_m.iter().zip(&track.y_m).map(|(&x, &y)| [x, y]).collect(),
        w_right_m: track.w_right_m,
        w_left_m: track.w_left_m,
    };
    out.ticks = ticks.len() as u64;
    out.metrics = metrics_of(&track, reference.as_ref().map(|(p, c)| (&p[..], *c)), laps, &ticks);
    out.state_ticks = ticks.values().filter(|j| j.state.is_some()).count() as u64;
    out.brake_ticks = ticks.values().filter(|j| j.brake).count() as u64;
    let mut prev_seq: Option<u64> = None;
    for s in ticks.values().filter_map(|j| j.state) {
        if let Some(p) = prev_seq {
            out.state_seq_gaps += s.seq.saturating_sub(p).saturating_sub(1);
        }
        prev_seq = Some(s.seq);
    }
    Ok(out)
}

/// A `/track` message that describes a track: at least 4 points, finite coordinates, widths as
/// many as points and not negative, no two consecutive points equal, the polygon a track file
/// must be ([`check_polyline`](kfc_trajectory::geometry::check_polyline): no fold-back); the same
/// of the reference path it may carry.
fn check_track(t: &json::Track) -> Result<(), String> {
    let n = t.x_m.len();
    if t.y_m.len() != n || t.w_right_m.len() != n || t.w_left_m.len() != n {
        return Err(format!(
            "x_m, y_m, w_right_m and w_left_m have different lengths ({n}, {}, {}, {})",
            t.y_m.len(),
            t.w_right_m.len(),
            t.w_left_m.len()
        ));
    }
    let points = |x: &[f64], y: &[f64], closed: bool, what: &str| -> Result<(), String> {
        if x.len() != y.len() {
            return Err(format!("{what}: x and y have different lengths ({}, {})", x.len(), y.len()));
        }
        if x.len() < 4 {
            return Err(format!("{what}: {} point(s), a track needs at least 4", x.len()));
        }
        if let Some(i) = (0..x.len()).find(|&i| !(x[i].is_finite() && y[i].is_finite())) {
            return Err(format!("{what}: point {i} is not finite"));
        }
        if let Some(i) = (1..x.len()).find(|&i| x[i] == x[i - 1] && y[i] == y[i - 1]) {
            return Err(format!("{what}: point {i} repeats the point before it"));
        }
        // The geometry a track file must have (no fold-back, coordinates in range).
        let polygon: Vec<[f64; 2]> = x.iter().zip(y).map(|(&x, &y)| [x, y]).collect();
        kfc_trajectory::geometry::check_polyline(&polygon, closed)
            .map_err(|(i, kind)| format!("{what}: point {i}: {kind}"))
    };
    points(&t.x_m, &t.y_m, true, "centre line")?;
    if let Some(i) = (0..n).find(|&i| !(t.w_right_m[i] >= 0.0 && t.w_left_m[i] >= 0.0)) {
        return Err(format!("centre line: the width at point {i} is negative or not a number"));
    }
    if let (Some(x), Some(y)) = (&t.reference_x_m, &t.reference_y_m) {
        points(x, y, t.reference_closed.unwrap_or(true), "reference path")?;
    }
    Ok(())
}

/// Metrics over the joined ticks; `laps` of 0 means open-ended (no lap time).
fn metrics_of(
    track: &Track,
    reference: Option<(&[[f64; 2]], bool)>,
    laps: u32,
    ticks: &BTreeMap<u64, Joined>,
) -> RunMetrics {
    let mut m = RunMetrics::default();
    let centre = track.spline();
    let path = match reference {
        Some((points, true)) if points.len() >= 3 => kfc_trajectory::PeriodicSpline::through(points),
        Some((points, false)) if points.len() >= 3 => kfc_trajectory::PeriodicSpline::open_through(points),
        _ => centre.clone(),
    };
    let Some(first) = ticks.values().find_map(|j| j.state) else { return m };
    // The reference path is the centre line unless the log names its own (a race line).
    let mut meter = LapMeter::new(track, &centre, &path, laps, [first.x_m, first.y_m], 0.0);
    let mut step_ns = Vec::new();
    let mut t0 = None;
    for j in ticks.values() {
        let (Some(s), Some(r), Some(deadline)) = (j.state, j.reference, j.deadline_ns) else { continue };
        let t = (deadline - *t0.get_or_insert(deadline)) as f64 * 1e-9;
        meter.record(t, [s.x_m, s.y_m], r);
        meter.count(&j.status, j.brake);
        step_ns.extend(j.step_ns);
        if meter.finished() {
            break;
        }
    }
    m = meter.metrics();
    (m.step_us_median, m.step_us_p99, m.step_us_max) = metrics::step_stats_us(&step_ns);
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use kfc_core::Command;

    fn record(tick: u64, x: f64) -> TickRecord {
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
    fn a_finished_log_reads_back_with_its_counts_and_metrics() {
        let dir = std::env::temp_dir().join(format!("kfc-log-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.mcap");
        let track = kfc_trajectory::builtin::by_name("loop").unwrap();
        let header = LogHeader {
            track: &track,
            reference_path: None,
            laps: 1,
            metadata: BTreeMap::new(),
            start_ns: 1_000_000_000,
        };
        let rec = Recorder::create(&path, &header, &RecorderSettings::default()).unwrap();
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
        assert_eq!(s.messages["/car/pose"], 100);
        assert_eq!(s.messages["/track"], 1);
        assert_eq!(s.ticks_dropped, Some(0));
        assert_eq!(s.metrics.steps, 100);
        assert!(s.metrics.rmse_t_m < 1e-12, "state on the reference: {}", s.metrics.rmse_t_m);
        assert!(s.metrics.rmse_p_m < 1e-3, "on the centre line: {}", s.metrics.rmse_p_m);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_panic_in_the_reader_is_caught_with_its_message() {
        assert_eq!(quiet_panics::catch(|| 7), Ok(7));
        let e = quiet_panics::catch(|| -> u8 { panic!("overflow in a length") }).unwrap_err();
        assert_eq!(e, "overflow in a length");
        let n = 3;
        let e = quiet_panics::catch(|| -> u8 { panic!("{n} bytes") }).unwrap_err();
        assert_eq!(e, "3 bytes");
    }

    #[test]
    fn a_full_queue_drops_and_counts() {
        let dir = std::env::temp_dir().join(format!("kfc-log-test-q-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("q.mcap");
        let track = kfc_trajectory::builtin::by_name("loop").unwrap();
        let header = LogHeader { track: &track, reference_path: None, laps: 1, metadata: BTreeMap::new(), start_ns: 0 };
        let rec =
            Recorder::create(&path, &header, &RecorderSettings { queue: 1, flush_every_s: 1.0, ..Default::default() })
                .unwrap();
        let accepted = (0..10_000).filter(|&k| rec.record(&record(k, 0.0))).count() as u64;
        let stats = rec.finish().unwrap();
        assert_eq!(stats.ticks_written, accepted);
        assert_eq!(stats.ticks_written + stats.ticks_dropped, 10_000);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_truncated_log_reads_up_to_its_last_flush() {
        let dir = std::env::temp_dir().join(format!("kfc-log-test-t-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("t.mcap");
        let track = kfc_trajectory::builtin::by_name("loop").unwrap();
        let header = LogHeader { track: &track, reference_path: None, laps: 1, metadata: BTreeMap::new(), start_ns: 0 };
        let rec = Recorder::create(&path, &header, &RecorderSettings::default()).unwrap();
        for k in 0..50 {
            rec.record(&record(k, 0.0));
        }
        rec.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() * 2 / 3]).unwrap();
        let s = summarize(&path).unwrap();
        assert!(s.truncated);
        assert_eq!(s.messages["/track"], 1);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn malformed_track_messages_are_named_errors() {
        let track = |n: usize| json::Track {
            name: "t".into(),
            laps: 1,
            x_m: (0..n).map(|i| 5.0 * (std::f64::consts::TAU * i as f64 / n as f64).cos()).collect(),
            y_m: (0..n).map(|i| 5.0 * (std::f64::consts::TAU * i as f64 / n as f64).sin()).collect(),
            w_right_m: vec![1.0; n],
            w_left_m: vec![1.0; n],
            reference_x_m: None,
            reference_y_m: None,
            reference_closed: None,
        };
        assert!(check_track(&track(5)).is_ok());
        assert!(check_track(&track(0)).unwrap_err().contains("0 point(s)"));
        assert!(check_track(&track(1)).unwrap_err().contains("1 point(s)"));
        let mut t = track(5);
        t.y_m.pop();
        assert!(check_track(&t).unwrap_err().contains("different lengths"));
        let mut t = track(5);
        t.w_left_m[2] = -1.0;
        assert!(check_track(&t).unwrap_err().contains("width at point 2"));
        let mut t = track(5);
        t.x_m = vec![1.0; 5];
        t.y_m = vec![1.0; 5];
        assert!(check_track(&t).unwrap_err().contains("repeats"));
        let mut t = track(5);
        t.reference_x_m = Some(vec![0.0, 1.0]);
        t.reference_y_m = Some(vec![0.0, 1.0]);
        assert!(check_track(&t).unwrap_err().contains("reference path: 2 point(s)"));
        // Out and back along a line: the centre line folds back at its ends.
        let mut t = track(6);
        t.x_m = vec![0.0, 10.0, 20.0, 30.0, 20.0, 10.0];
        t.y_m = vec![0.0, 0.0, 0.0, 0.0, 1e-4, 1e-4];
        let e = check_track(&t).unwrap_err();
        assert!(e.starts_with("centre line: point 0: the track turns by 180.0°"), "{e}");
        let mut t = track(5);
        t.reference_x_m = Some(vec![0.0, 1.0, 2.0, 1.0]);
        t.reference_y_m = Some(vec![0.0, 0.0, 0.0, 0.001]);
        t.reference_closed = Some(false);
        assert!(check_track(&t).unwrap_err().contains("reference path: point 2: the track turns"));
    }

    #[test]
    fn compressed_logs_read_back_like_plain_ones_and_a_corrupted_one_says_so() {
        let dir = std::env::temp_dir().join(format!("kfc-log-test-c-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let track = kfc_trajectory::builtin::by_name("loop").unwrap();
        let mut counts = Vec::new();
        for compression in [LogCompression::None, LogCompression::Zstd, LogCompression::Lz4] {
            let path = dir.join(format!("{compression:?}.mcap"));
            let header =
                LogHeader { track: &track, reference_path: None, laps: 1, metadata: BTreeMap::new(), start_ns: 0 };
            let rec =
                Recorder::create(&path, &header, &RecorderSettings { compression, ..Default::default() }).unwrap();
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
        let dir = std::env::temp_dir().join(format!("kfc-log-test-r-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.mcap");
        let track = kfc_trajectory::builtin::by_name("loop").unwrap();
        let header = LogHeader { track: &track, reference_path: None, laps: 1, metadata: BTreeMap::new(), start_ns: 0 };
        let settings = RecorderSettings { max_bytes: Some(64 * 1024), ..Default::default() };
        let rec = Recorder::create(&path, &header, &settings).unwrap();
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
            ticks += s.ticks;
            assert!(std::fs::metadata(f).unwrap().len() < 64 * 1024 + 64 * 1024, "{}", f.display());
        }
        assert_eq!(ticks, 3000);
        assert_eq!(part_path(Path::new("/x/log"), 2), Path::new("/x/log.2"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_write_error_is_reported_with_the_os_reason_and_records_are_still_accepted() {
        let track = kfc_trajectory::builtin::by_name("loop").unwrap();
        let header = LogHeader { track: &track, reference_path: None, laps: 1, metadata: BTreeMap::new(), start_ns: 0 };
        let rec = Recorder::create(Path::new("/dev/full"), &header, &RecorderSettings::default()).unwrap();
        let end = Instant::now() + Duration::from_secs(5);
        while rec.write_errors() == 0 && Instant::now() < end {
            std::thread::sleep(Duration::from_millis(5));
        }
        let reason = rec.first_error().unwrap();
        assert!(reason.contains("/dev/full") && reason.contains("os error 28"), "{reason}");
        for k in 0..10 {
            rec.record(&record(k, 0.0));
        }
        let stats = rec.finish().unwrap();
        assert_eq!(stats.ticks_written, 0);
        assert_eq!(stats.ticks_dropped, 10);
        assert!(stats.write_errors >= 1);
    }
}
