//! The recorder: a bounded queue from the loop to a logger thread that writes MCAP files,
//! chooses a file name no other run has, rotates, and resumes after write errors.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, ErrorKind, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::record::{LogHeader, TickRecord};
use super::schema::{TOPICS, json, schema_of, topic};
use super::{LogError, error_reason, part_path};

/// Settings of a [`Recorder`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RecorderSettings {
    /// Records the queue holds before new ones are dropped (default 4096: 41 s at 100 Hz).
    pub queue: usize,
    /// Flush this often, s (default 1): what a SIGKILL can lose, and with compression the
    /// length of a chunk.
    pub flush_every_s: f64,
    /// Chunk compression (default none; zstd makes the log several times smaller, and every
    /// MCAP reader, Foxglove and `kfc log summary` included, reads all three). An uncompressed
    /// log has no chunks (its messages follow each other); a compressed one has a chunk per
    /// flush and rotates every [`CHUNKS_PER_FILE`] chunks.
    pub compression: LogCompression,
    /// Start a new file when the current one reaches this many bytes (default none: one
    /// file). The files are `run.mcap`, `run.1.mcap`, `run.2.mcap`, ... (see [`part_path`]),
    /// each a complete MCAP with its own header messages; a file ends within one flush (a
    /// quarter of `max_bytes`, at most 1 MiB, uncompressed) past the limit. At least 4096.
    pub max_bytes: Option<u64>,
    /// Start a new file after this many seconds of log time in the current one (default none).
    pub max_s: Option<f64>,
}

/// Chunk compression of an MCAP log.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LogCompression {
    /// Uncompressed, without chunks.
    #[default]
    None,
    /// Zstandard chunks.
    Zstd,
    /// LZ4-frame chunks.
    Lz4,
}

impl Default for RecorderSettings {
    fn default() -> Self {
        Self { queue: 4096, flush_every_s: 1.0, compression: LogCompression::None, max_bytes: None, max_s: None }
    }
}

/// Chunks a compressed log file holds before the recorder goes on in the next part: the MCAP
/// writer keeps an index entry of about 250 bytes per chunk in memory until the file is
/// finished, so an endless file would grow the process by that much per flush (measured: 235 B
/// per chunk, `cargo test -p kfc-sim --test log_memory -- --nocapture`). At the default flush
/// of 1 s this is a new part about every minute, and memory is flat from then on. Uncompressed
/// logs have no chunks and no such limit.
pub const CHUNKS_PER_FILE: u32 = 60;

/// How often the recorder tries to open the next part after a write error stopped a file.
pub const RETRY_INTERVAL: Duration = Duration::from_millis(500);

/// Bytes of log messages after which the logger flushes even before `flush_every_s` (a chunk's
/// uncompressed size): a quarter of `max_bytes`, at most the MCAP default of 1 MiB.
fn flush_bytes(settings: &RecorderSettings) -> u64 {
    let max = mcap::WriteOptions::DEFAULT_CHUNK_SIZE;
    settings.max_bytes.map_or(max, |m| (m / 4).clamp(1024, max))
}

/// Counts of a finished log.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct LogStats {
    /// Ticks that reached a file (handed to the OS by a successful flush), over all files.
    pub ticks_written: u64,
    /// Every other tick recorded: the queue was full, no file was open (after a write error,
    /// until the next part opened), or it was buffered when a write failed. `ticks_written +
    /// ticks_dropped` is the number of [`Recorder::record`] calls.
    pub ticks_dropped: u64,
    /// Write errors that stopped a file (failed attempts to open the next one are not counted).
    pub write_errors: u64,
    /// The first write error: the file and the OS's reason.
    pub first_error: Option<String>,
    /// Parts opened after a write error: logging resumed.
    pub resumes: u64,
    /// The files written, in order; the first is [`Recorder::path`].
    pub files: Vec<PathBuf>,
}

/// `<stem>-<k>.<ext>` beside `path` (`run.mcap` gives `run-1.mcap`; `run` gives `run-1`).
fn numbered_path(path: &Path, k: u32) -> PathBuf {
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name = match path.extension() {
        Some(ext) => format!("{stem}-{k}.{}", ext.to_string_lossy()),
        None => format!("{stem}-{k}"),
    };
    path.with_file_name(name)
}

/// `name` is the file name of a rotation part `k >= 1` of `base` ([`part_path`]).
fn is_part_name(name: &str, base: &Path) -> bool {
    let stem = base.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let Some(rest) = name.strip_prefix(&format!("{stem}.")) else { return false };
    let k = match base.extension() {
        Some(ext) => rest.strip_suffix(&format!(".{}", ext.to_string_lossy())),
        None => Some(rest),
    };
    k.is_some_and(|k| !k.is_empty() && k.bytes().all(|b| b.is_ascii_digit()))
}

/// The names in the directory of `path` (`None` when it cannot be listed).
fn names_beside(path: &Path) -> Option<BTreeSet<String>> {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let entries = std::fs::read_dir(dir).ok()?;
    Some(entries.filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().into_owned()).collect())
}

/// `path` or one of its rotation parts exists (as anything: a file, a link, a directory).
fn taken(path: &Path, names: Option<&BTreeSet<String>>) -> bool {
    if path.symlink_metadata().is_ok() {
        return true;
    }
    match names {
        Some(names) => names.iter().any(|n| is_part_name(n, path)),
        // Unlistable directory: look for the first parts one by one.
        None => (1..=64).any(|k| part_path(path, k).symlink_metadata().is_ok()),
    }
}

/// Most names tried for a new log beside existing ones (`run-1.mcap` ... `run-9999.mcap`).
const MAX_NUMBERED: u32 = 9999;

/// The file a run asked to log at `path` writes, opened: `path` itself when neither it nor any
/// of its rotation parts exists, else the first free `<stem>-<k>.<ext>`, created with
/// `O_EXCL`; or `path` opened in place when it exists and is not a regular file (`/dev/null`,
/// a FIFO). Returns the path, the file and whether it is a regular file of ours.
fn open_first(path: &Path) -> Result<(PathBuf, File, bool), LogError> {
    fn io(path: &Path) -> impl FnOnce(std::io::Error) -> LogError + '_ {
        move |source| LogError::Io { path: path.to_path_buf(), source }
    }
    if let Ok(meta) = std::fs::metadata(path)
        && !meta.is_file()
    {
        let file = OpenOptions::new().write(true).open(path).map_err(io(path))?;
        return Ok((path.to_path_buf(), file, false));
    }
    let names = names_beside(path);
    for k in 0..=MAX_NUMBERED {
        let candidate = if k == 0 { path.to_path_buf() } else { numbered_path(path, k) };
        if taken(&candidate, names.as_ref()) {
            continue;
        }
        match OpenOptions::new().write(true).create_new(true).open(&candidate) {
            Ok(file) => return Ok((candidate, file, true)),
            // Created by someone else since the listing: the next name.
            Err(e) if e.kind() == ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(io(&candidate)(e)),
        }
    }
    Err(LogError::Io {
        path: path.to_path_buf(),
        source: std::io::Error::new(
            ErrorKind::AlreadyExists,
            format!("it and every name up to {} exist", numbered_path(path, MAX_NUMBERED).display()),
        ),
    })
}

/// The file under the buffer. In unit tests a file under a directory registered with
/// [`test_disk::fill`] fails its writes with ENOSPC while the disk is "full".
struct Disk {
    file: File,
    #[cfg(test)]
    full: Option<Arc<std::sync::atomic::AtomicBool>>,
}

impl Disk {
    fn new(file: File, _path: &Path) -> Self {
        Self {
            file,
            #[cfg(test)]
            full: test_disk::flag(_path),
        }
    }
}

impl Write for Disk {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        #[cfg(test)]
        if self.full.as_ref().is_some_and(|f| f.load(Ordering::SeqCst)) {
            return Err(std::io::Error::from_raw_os_error(28));
        }
        self.file.write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

impl Seek for Disk {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        self.file.seek(to)
    }
}

/// A file writer that counts the bytes given to it, and answers its position without a
/// system call (the MCAP writer asks for it often).
struct Counting {
    inner: BufWriter<Disk>,
    pos: u64,
    /// The largest position written: the file's length once the buffer is flushed.
    end: Arc<AtomicU64>,
}

impl Write for Counting {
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

impl Seek for Counting {
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        if to != SeekFrom::Current(0) {
            self.pos = self.inner.seek(to)?;
        }
        Ok(self.pos)
    }

    fn stream_position(&mut self) -> std::io::Result<u64> {
        Ok(self.pos)
    }
}

/// Unit tests' full disks: directories whose files fail every write while their flag is set.
#[cfg(test)]
pub(crate) mod test_disk;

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
            .filter_map(|i| {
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
            track: serde_json::to_vec(&track_msg).map_err(json_err(TOPICS[topic::TRACK].0))?,
            reference_path: serde_json::to_vec(&path_msg).map_err(json_err(TOPICS[topic::REFERENCE_PATH].0))?,
            start_ns: t,
        })
    }
}

/// Approximate bytes of a message record around its data (opcode, length, header).
const MESSAGE_OVERHEAD: u64 = 31;

/// The open MCAP file, its channel ids and what of it reached the OS (owned by the logger
/// thread).
struct Sink {
    path: PathBuf,
    writer: mcap::Writer<Counting>,
    channels: [u16; TOPICS.len()],
    sequence: u32,
    /// Bytes given to the file (buffered or not).
    bytes: Arc<AtomicU64>,
    /// A regular file of ours (it can be truncated; it has parts).
    regular: bool,
    /// Messages go into compressed chunks (one per flush).
    chunked: bool,
    /// The file's length at the last successful flush.
    flushed_len: u64,
    /// Ticks handed to the OS by a successful flush.
    ticks_flushed: u64,
    /// Ticks given to the writer since the last successful flush.
    ticks_pending: u64,
    /// Bytes of messages since the last successful flush.
    bytes_pending: u64,
    /// Chunks finished (with compression).
    chunks: u32,
    /// Log time of this file's first record, ns.
    start_ns: u64,
}

/// Which part a file is, and the log time of its header records.
#[derive(Clone, Copy)]
struct Part {
    number: u32,
    /// Opened after a write error stopped the part before.
    resumed: bool,
    t: u64,
}

/// What a writer that failed leaves: the error, and the ticks it held that did not reach the
/// file.
struct Failed {
    error: LogError,
    lost: u64,
}

impl Sink {
    /// Write the header records of part `part` (schemas, channels, `kfc.run` metadata, `/track`,
    /// `/reference/path`, at log time `t`) to `file`, and flush them. On failure the file is
    /// left as it was before (truncated back to empty when it is regular).
    fn open(
        path: &Path,
        file: File,
        regular: bool,
        header: &Header,
        settings: &RecorderSettings,
        part: Part,
    ) -> Result<Self, LogError> {
        let mcap_err = |source| LogError::Mcap { path: path.to_path_buf(), source };
        let compression = match settings.compression {
            LogCompression::None => None,
            LogCompression::Zstd => Some(mcap::Compression::Zstd),
            LogCompression::Lz4 => Some(mcap::Compression::Lz4),
        };
        let chunked = compression.is_some();
        // Chunks only with compression, closed only by our own flushes (so what reached the OS
        // is known exactly), built in memory (nothing of an open chunk is in the file), and
        // zstd on this thread alone (no worker threads beside a real-time loop).
        let options = mcap::WriteOptions::new()
            .compression(compression)
            .use_chunks(chunked)
            .chunk_size(None)
            .disable_seeking(true)
            .compression_threads(0)
            .profile("")
            .library(concat!("kfc-sim ", env!("CARGO_PKG_VERSION")));
        let bytes = Arc::new(AtomicU64::new(0));
        let out = Counting { inner: BufWriter::new(Disk::new(file, path)), pos: 0, end: Arc::clone(&bytes) };
        let writer = options.create(out).map_err(mcap_err)?;
        let mut sink = Sink {
            path: path.to_path_buf(),
            writer,
            channels: [0; TOPICS.len()],
            sequence: 0,
            bytes,
            regular,
            chunked,
            flushed_len: 0,
            ticks_flushed: 0,
            ticks_pending: 0,
            bytes_pending: 0,
            chunks: 0,
            start_ns: part.t,
        };
        match sink.write_header(header, part) {
            Ok(()) => Ok(sink),
            Err(e) => {
                sink.abandon();
                Err(e)
            }
        }
    }

    fn write_header(&mut self, header: &Header, part: Part) -> Result<(), LogError> {
        let t = part.t;
        let mut schemas: BTreeMap<&str, u16> = BTreeMap::new();
        for (i, (topic, schema)) in TOPICS.iter().enumerate() {
            let id = match schemas.get(schema) {
                Some(&id) => id,
                None => {
                    let id = self
                        .writer
                        .add_schema(schema, "jsonschema", schema_of(schema).as_bytes())
                        .map_err(|e| self.mcap_err(e))?;
                    schemas.insert(schema, id);
                    id
                }
            };
            self.channels[i] =
                self.writer.add_channel(id, topic, "json", &BTreeMap::new()).map_err(|e| self.mcap_err(e))?;
        }
        let mut metadata = header.metadata.clone();
        metadata.insert("part".into(), part.number.to_string());
        if part.resumed {
            metadata.insert("resumed_after_error".into(), "true".into());
        }
        self.writer
            .write_metadata(&mcap::records::Metadata { name: "kfc.run".into(), metadata })
            .map_err(|e| self.mcap_err(e))?;
        self.write_raw(topic::TRACK, t, &header.track)?;
        self.write_raw(topic::REFERENCE_PATH, t, &header.reference_path)?;
        self.flush()?;
        Ok(())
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
        self.bytes_pending += data.len() as u64 + MESSAGE_OVERHEAD;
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

    /// The messages of one tick, into the writer (not yet flushed: see [`Sink::flush`]).
    fn write_tick(&mut self, r: &TickRecord) -> Result<(), LogError> {
        let t = r.timing.deadline_ns;
        let tick = r.tick;
        let stamp = || json::Time::from_ns(t);
        if let Some(pose) = r.state.and_then(|s| json::Pose::planar(s.x_m, s.y_m, s.theta_rad)) {
            self.write(topic::CAR_POSE, t, &json::PoseInFrame { timestamp: stamp(), frame_id: "map", pose })?;
        }
        let f = &r.reference;
        if let Some(pose) = json::Pose::planar(f.x_m, f.y_m, f.heading_rad()) {
            self.write(topic::REFERENCE_POSE, t, &json::PoseInFrame { timestamp: stamp(), frame_id: "map", pose })?;
        }
        if let Some(state) = r.state {
            self.write(topic::CAR_STATE, t, &json::State { tick, state, accepted: r.state_accepted })?;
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
        self.write(topic::REFERENCE_SAMPLE, t, &sample)?;
        let c = &r.output.command;
        let command = json::Command {
            tick,
            speed_mps: c.speed_mps,
            steer_rad: c.steer_rad,
            accel_mps2: c.accel_mps2,
            mode: c.mode,
        };
        self.write(topic::COMMAND, t, &command)?;
        let status = json::ControllerStatus {
            tick,
            status: r.output.status,
            brake: r.brake.map(|b| b.to_string()),
            fault: r.brake.and_then(|b| b.state_fault()).map(|f| f.as_str().to_string()),
            stopping: r.stopping,
        };
        self.write(topic::CONTROLLER_STATUS, t, &status)?;
        self.write(topic::LOOP_TIMING, t, &json::TickTiming { tick, timing: r.timing })?;
        self.ticks_pending += 1;
        Ok(())
    }

    /// Finish the open chunk and hand everything to the OS; returns the ticks that reached
    /// the file with it.
    fn flush(&mut self) -> Result<u64, LogError> {
        let had_messages = self.bytes_pending > 0;
        self.writer.flush().map_err(|e| self.mcap_err(e))?;
        self.flushed_len = self.bytes.load(Ordering::Relaxed);
        self.chunks += u32::from(self.chunked && had_messages);
        let n = std::mem::take(&mut self.ticks_pending);
        self.ticks_flushed += n;
        self.bytes_pending = 0;
        Ok(n)
    }

    /// Write the `kfc.log` metadata (this file's counts) and the summary: a complete file.
    /// Returns the ticks that reached the file with it; on failure, the caller abandons it.
    fn finish(&mut self, dropped: u64, end_ns: u64) -> Result<u64, Failed> {
        let mut metadata = BTreeMap::new();
        metadata.insert("ticks_written".into(), (self.ticks_flushed + self.ticks_pending).to_string());
        metadata.insert("ticks_dropped".into(), dropped.to_string());
        metadata.insert("end_ns".into(), end_ns.to_string());
        let done = self
            .writer
            .write_metadata(&mcap::records::Metadata { name: "kfc.log".into(), metadata })
            // `finish` flushes the file at its end.
            .and_then(|()| self.writer.finish().map(drop));
        match done {
            Ok(()) => {
                let n = std::mem::take(&mut self.ticks_pending);
                self.ticks_flushed += n;
                Ok(n)
            }
            Err(e) => {
                let error = self.mcap_err(e);
                let lost = std::mem::take(&mut self.ticks_pending);
                Err(Failed { error, lost })
            }
        }
    }

    /// Give up on the file after a write error, without the writer's own `finish` on drop
    /// (which would write into the failed file again) and without flushing its buffers: a
    /// regular file is cut back to its last successful flush, so it holds exactly the ticks
    /// counted as written. Returns the ticks it held that are lost.
    fn abandon(self) -> u64 {
        let Counting { inner, .. } = self.writer.into_inner();
        let (Disk { file, .. }, _unwritten) = inner.into_parts();
        if self.regular {
            // Best effort: a file system that failed the write may fail this too.
            let _ = file.set_len(self.flushed_len);
        }
        self.ticks_pending
    }
}

/// State shared between the recorder and its logger thread.
#[derive(Default)]
struct Shared {
    written: AtomicU64,
    dropped: AtomicU64,
    errors: AtomicU64,
    resumes: AtomicU64,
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

    fn wrote_ticks(&self, n: u64) {
        self.written.fetch_add(n, Ordering::Relaxed);
    }

    fn drop_ticks(&self, n: u64) {
        self.dropped.fetch_add(n, Ordering::Relaxed);
    }
}

/// Writes [`TickRecord`]s to MCAP files from a logger thread.
///
/// # The file
///
/// A run never truncates, replaces or mixes with an existing log. When the path given to
/// [`Recorder::create`], or any of its rotation parts ([`part_path`]: `run.1.mcap`,
/// `run.2.mcap`, ...), already exists, the run writes to `<stem>-<k>.<ext>` (`run-1.mcap`,
/// `run-2.mcap`, ...) with the smallest `k >= 1` for which neither that file nor any of its
/// parts exist; [`Recorder::path`] says which. Every file is created with `O_EXCL`
/// (`create_new`), so two runs never share one. A path that exists and is not a regular file
/// (`/dev/null`, `/dev/full`, a FIFO) is written in place, never replaced; it has no rotation
/// parts, so there a write error stops the log for good and `max_bytes`, `max_s` and
/// [`CHUNKS_PER_FILE`] do not apply.
///
/// # Faults
///
/// Only choosing and creating the first file is an error of [`Recorder::create`]. A write
/// error after that (a full disk) never fails the caller: the recorder counts it
/// ([`Recorder::write_errors`]), keeps the first with its file and OS reason
/// ([`Recorder::first_error`]) for the caller to report at once, and abandons the file, cut
/// back to its last flush (readable up to there, holding exactly the ticks counted as
/// written). It then tries every [`RETRY_INTERVAL`] to open the next part
/// (`part_path(path, part + 1)`, with `O_EXCL`) and write its header records; when that
/// works, ticks are written again ([`Recorder::resumes`]; the part's `kfc.run` metadata says
/// `resumed_after_error`). A part that failed before it held a tick is removed and its number
/// tried again. With or without `max_bytes` / `max_s`.
///
/// # Counting
///
/// A tick counts as written only once a flush handed it to the OS; every other tick recorded
/// is dropped (full queue, no open file, or buffered when a write failed): `ticks_written +
/// ticks_dropped` is always the number of ticks recorded, and the files hold exactly
/// `ticks_written` ticks (each finished file's `kfc.log` metadata says how many it holds).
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
    /// Choose and create the log file for `path` (see [`Recorder`] for the rule) and start the
    /// logger thread, which writes the header records (schemas, channels, `/track`,
    /// `/reference/path`, `kfc.run` metadata) and then the ticks.
    ///
    /// # Errors
    /// [`LogError`] when no file can be created (naming it, with the OS's reason) or the thread
    /// cannot start. Errors writing it are faults (see [`Recorder`]).
    pub fn create(path: &Path, header: &LogHeader<'_>, settings: &RecorderSettings) -> Result<Self, LogError> {
        Self::create_with_thread_init(path, header, settings, || {})
    }

    /// [`Recorder::create`], with `init` run first thing on the logger thread, before it
    /// writes anything: for example to put the logger back on the normal scheduler when the
    /// creating thread runs `SCHED_FIFO` or is pinned to a CPU (a spawned thread inherits
    /// both).
    ///
    /// # Errors
    /// As [`Recorder::create`].
    pub fn create_with_thread_init(
        path: &Path,
        header: &LogHeader<'_>,
        settings: &RecorderSettings,
        init: impl FnOnce() + Send + 'static,
    ) -> Result<Self, LogError> {
        let (chosen, file, regular) = open_first(path)?;
        let header = Header::encode(&chosen, header)?;
        let (tx, rx) = sync_channel(settings.queue.max(1));
        let shared = Arc::new(Shared::default());
        let logger = Logger {
            base: chosen.clone(),
            regular,
            header,
            settings: *settings,
            flush_every: Duration::from_secs_f64(settings.flush_every_s.clamp(0.01, 3600.0)),
            flush_bytes: flush_bytes(settings),
            sink: None,
            part: 0,
            files: vec![chosen.clone()],
            written: 0,
            last_t: None,
            retry_at: None,
            shared: Arc::clone(&shared),
        };
        let thread = std::thread::Builder::new()
            .name("kfc-logger".into())
            .spawn(move || {
                init();
                logger.run(file, &rx)
            })
            .map_err(|source| LogError::Io { path: chosen.clone(), source })?;
        Ok(Self { path: chosen, tx: Some(tx), shared, thread: Some(thread) })
    }

    /// The file the log went to: the path given to [`Recorder::create`], or the free name
    /// chosen beside it (see [`Recorder`]). Later parts are in [`LogStats::files`].
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Queue one tick for the log. Returns false (and counts it as dropped) when the queue is
    /// full.
    ///
    /// # Panics
    /// Never.
    pub fn record(&self, record: &TickRecord) -> bool {
        let Some(tx) = &self.tx else { return false };
        match tx.try_send(*record) {
            Ok(()) => true,
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                self.shared.drop_ticks(1);
                false
            }
        }
    }

    /// Ticks written so far: handed to the OS by a successful flush (one atomic load).
    pub fn written(&self) -> u64 {
        self.shared.written.load(Ordering::Relaxed)
    }

    /// Ticks dropped so far: full queue, no open file, or lost with a failed write.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// Write errors so far (one atomic load: cheap enough to poll every tick).
    pub fn write_errors(&self) -> u64 {
        self.shared.errors.load(Ordering::Acquire)
    }

    /// Parts opened after a write error so far: logging resumed that many times (one atomic
    /// load).
    pub fn resumes(&self) -> u64 {
        self.shared.resumes.load(Ordering::Acquire)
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
            resumes: self.resumes(),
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

/// The logger thread's state: the open file, rotation, retries, counts.
struct Logger {
    /// The first file; parts are named after it.
    base: PathBuf,
    /// `base` is a regular file of ours: parts (rotation, resuming) are possible.
    regular: bool,
    header: Header,
    settings: RecorderSettings,
    flush_every: Duration,
    flush_bytes: u64,
    sink: Option<Sink>,
    /// The number of the newest part in `files`.
    part: u32,
    files: Vec<PathBuf>,
    written: u64,
    /// Log time of the newest tick.
    last_t: Option<u64>,
    /// When to try opening the next part (no file open after a write error).
    retry_at: Option<Instant>,
    shared: Arc<Shared>,
}

impl Logger {
    /// Write the first file's header, then records until the recorder closes the queue;
    /// returns the ticks written and the files.
    fn run(mut self, file: File, rx: &Receiver<TickRecord>) -> (u64, Vec<PathBuf>) {
        let t = self.header.start_ns;
        let first = Part { number: 0, resumed: false, t };
        match Sink::open(&self.base, file, self.regular, &self.header, &self.settings, first) {
            Ok(sink) => self.sink = Some(sink),
            Err(e) => {
                self.shared.fault(&e);
                self.retry_at = self.regular.then(|| Instant::now() + RETRY_INTERVAL);
            }
        }
        let mut last_flush = Instant::now();
        loop {
            let now = Instant::now();
            let next = match (&self.sink, self.retry_at) {
                (None, Some(at)) => at,
                _ => last_flush + self.flush_every,
            };
            match rx.recv_timeout(next.saturating_duration_since(now)) {
                Ok(r) => self.write(&r),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => break,
            }
            let now = Instant::now();
            if now.duration_since(last_flush) >= self.flush_every {
                self.flush();
                last_flush = now;
            }
            if self.sink.is_none() && self.retry_at.is_some_and(|at| now >= at) {
                self.resume();
            }
        }
        if let Some(mut sink) = self.sink.take() {
            let dropped = self.shared.dropped.load(Ordering::Relaxed);
            let end = self.last_t.unwrap_or(t);
            match sink.finish(dropped, end) {
                Ok(n) => self.wrote(n),
                Err(failed) => self.fail(failed, sink),
            }
        }
        (self.written, self.files)
    }

    fn wrote(&mut self, n: u64) {
        self.written += n;
        self.shared.wrote_ticks(n);
    }

    /// A write error stopped `sink`: count it and its lost ticks, abandon the file (removed if
    /// it is a later part that never held a tick), and schedule the next part.
    fn fail(&mut self, failed: Failed, sink: Sink) {
        self.shared.fault(&failed.error);
        let empty_part = sink.regular && self.part > 0 && sink.ticks_flushed == 0;
        let path = sink.path.clone();
        let lost = failed.lost + sink.abandon();
        self.shared.drop_ticks(lost);
        if empty_part && std::fs::remove_file(&path).is_ok() {
            self.files.pop();
            self.part -= 1;
        }
        self.retry_at = self.regular.then(|| Instant::now() + RETRY_INTERVAL);
    }

    fn flush(&mut self) {
        let Some(sink) = self.sink.as_mut() else { return };
        match sink.flush() {
            Ok(n) => self.wrote(n),
            Err(error) => {
                let Some(sink) = self.sink.take() else { return };
                self.fail(Failed { error, lost: 0 }, sink);
            }
        }
    }

    fn write(&mut self, r: &TickRecord) {
        let t = r.timing.deadline_ns;
        self.last_t = Some(t);
        self.rotate_if_due(t);
        let Some(sink) = self.sink.as_mut() else {
            self.shared.drop_ticks(1);
            return;
        };
        match sink.write_tick(r) {
            Ok(()) if sink.bytes_pending >= self.flush_bytes => self.flush(),
            Ok(()) => {}
            Err(error) => {
                let Some(sink) = self.sink.take() else { return };
                // This tick too: its messages may be in the writer's buffers.
                self.fail(Failed { error, lost: 1 }, sink);
            }
        }
    }

    /// Finish the current file and open the next part when it reached `max_bytes`, `max_s`
    /// or [`CHUNKS_PER_FILE`].
    fn rotate_if_due(&mut self, t: u64) {
        let Some(sink) = self.sink.as_ref() else { return };
        let full = self.settings.max_bytes.is_some_and(|m| sink.bytes.load(Ordering::Relaxed) >= m);
        let old = self.settings.max_s.is_some_and(|s| t.saturating_sub(sink.start_ns) as f64 * 1e-9 >= s);
        let chunks = sink.chunked && sink.chunks >= CHUNKS_PER_FILE;
        if !self.regular || !(full || old || chunks) || sink.ticks_flushed + sink.ticks_pending == 0 {
            return;
        }
        let Some(mut sink) = self.sink.take() else { return };
        let dropped = self.shared.dropped.load(Ordering::Relaxed);
        let after_error = match sink.finish(dropped, t) {
            Ok(n) => {
                self.wrote(n);
                false
            }
            Err(failed) => {
                // The next part is tried at once, as after any write error.
                self.fail(failed, sink);
                true
            }
        };
        match self.open_next(after_error, t) {
            Ok(()) => {
                self.retry_at = None;
                if after_error {
                    self.shared.resumes.fetch_add(1, Ordering::Release);
                }
            }
            Err(e) => {
                // A failure to open the next part after a finished one is a write error of its
                // own; after a failed one it is the same error.
                if !after_error {
                    self.shared.fault(&e);
                }
                self.retry_at = Some(Instant::now() + RETRY_INTERVAL);
            }
        }
    }

    /// After a write error: try the next part (another try in [`RETRY_INTERVAL`] if it fails).
    fn resume(&mut self) {
        let t = self.last_t.unwrap_or(self.header.start_ns);
        match self.open_next(true, t) {
            Ok(()) => {
                self.retry_at = None;
                self.shared.resumes.fetch_add(1, Ordering::Release);
            }
            Err(_) => self.retry_at = Some(Instant::now() + RETRY_INTERVAL),
        }
    }

    /// Create the next part (the first free number, `O_EXCL`) and write its header; on
    /// failure the file is removed again.
    fn open_next(&mut self, resumed: bool, t: u64) -> Result<(), LogError> {
        let mut k = self.part + 1;
        let (path, file) = loop {
            let path = part_path(&self.base, k);
            match OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(file) => break (path, file),
                // Never replace a file: skip a number someone else took.
                Err(e) if e.kind() == ErrorKind::AlreadyExists && k < self.part + 1000 => k += 1,
                Err(source) => return Err(LogError::Io { path, source }),
            }
        };
        match Sink::open(&path, file, true, &self.header, &self.settings, Part { number: k, resumed, t }) {
            Ok(sink) => {
                self.sink = Some(sink);
                self.part = k;
                self.files.push(path);
                Ok(())
            }
            Err(e) => {
                let _ = std::fs::remove_file(&path);
                Err(e)
            }
        }
    }
}

#[cfg(test)]
mod tests;
