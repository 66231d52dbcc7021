//! One log file being written: its MCAP writer, the header every part repeats, rotation by size
//! or time, and what a failed write leaves (the file closed, the error kept for the stats).

use std::collections::BTreeMap;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use super::super::LogError;
use super::super::record::{LogHeader, TickRecord};
use super::super::schema::{TOPICS, json, schema_of, topic};
use super::files::*;
use super::*;

/// The header records every file of a log starts with, encoded once.
pub(super) struct Header {
    pub(super) metadata: BTreeMap<String, String>,
    pub(super) track: Vec<u8>,
    pub(super) reference_path: Vec<u8>,
    pub(super) start_ns: u64,
}

impl Header {
    pub(super) fn encode(path: &Path, h: &LogHeader<'_>) -> Result<Self, LogError> {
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
pub(super) const MESSAGE_OVERHEAD: u64 = 31;

/// The open MCAP file, its channel ids and what of it reached the OS (owned by the logger
/// thread).
pub(super) struct Sink {
    pub(super) path: PathBuf,
    pub(super) writer: mcap::Writer<Counting>,
    pub(super) channels: [u16; TOPICS.len()],
    pub(super) sequence: u32,
    /// Bytes given to the file (buffered or not).
    pub(super) bytes: Arc<AtomicU64>,
    /// A regular file of ours (it can be truncated; it has parts).
    pub(super) regular: bool,
    /// Messages go into compressed chunks (one per flush).
    pub(super) chunked: bool,
    /// The file's length at the last successful flush.
    pub(super) flushed_len: u64,
    /// Ticks handed to the OS by a successful flush.
    pub(super) ticks_flushed: u64,
    /// Ticks given to the writer since the last successful flush.
    pub(super) ticks_pending: u64,
    /// Bytes of messages since the last successful flush.
    pub(super) bytes_pending: u64,
    /// Chunks finished (with compression).
    pub(super) chunks: u32,
    /// Log time of this file's first record, ns.
    pub(super) start_ns: u64,
}

/// Which part a file is, and the log time of its header records.
#[derive(Clone, Copy)]
pub(super) struct Part {
    pub(super) number: u32,
    /// Opened after a write error stopped the part before.
    pub(super) resumed: bool,
    pub(super) t: u64,
}

/// What a writer that failed leaves: the error, and the ticks it held that did not reach the
/// file.
pub(super) struct Failed {
    pub(super) error: LogError,
    pub(super) lost: u64,
}

impl Sink {
    /// Write the header records of part `part` (schemas, channels, `kfc.run` metadata, `/track`,
    /// `/reference/path`, at log time `t`) to `file`, and flush them. On failure the file is
    /// left as it was before (truncated back to empty when it is regular).
    pub(super) fn open(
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

    pub(super) fn write_header(&mut self, header: &Header, part: Part) -> Result<(), LogError> {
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

    pub(super) fn mcap_err(&self, source: mcap::McapError) -> LogError {
        LogError::Mcap { path: self.path.clone(), source }
    }

    pub(super) fn write_raw(&mut self, topic: usize, log_time: u64, data: &[u8]) -> Result<(), LogError> {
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

    pub(super) fn write<T: Serialize>(&mut self, topic: usize, log_time: u64, value: &T) -> Result<(), LogError> {
        let data = serde_json::to_vec(value).map_err(|source| LogError::Json {
            path: self.path.clone(),
            topic: TOPICS[topic].0.to_string(),
            source,
        })?;
        self.write_raw(topic, log_time, &data)
    }

    /// The messages of one tick, into the writer (not yet flushed: see [`Sink::flush`]).
    pub(super) fn write_tick(&mut self, r: &TickRecord) -> Result<(), LogError> {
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
    pub(super) fn flush(&mut self) -> Result<u64, LogError> {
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
    pub(super) fn finish(&mut self, dropped: u64, end_ns: u64) -> Result<u64, Failed> {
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
    pub(super) fn abandon(self) -> u64 {
        let Counting { inner, .. } = self.writer.into_inner();
        let (Disk { file, .. }, _unwritten) = inner.into_parts();
        if self.regular {
            // Best effort: a file system that failed the write may fail this too.
            let _ = file.set_len(self.flushed_len);
        }
        self.ticks_pending
    }
}
