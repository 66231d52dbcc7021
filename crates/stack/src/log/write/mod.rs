//! The recorder: a bounded queue from the loop to a logger thread that writes MCAP files,
//! chooses a file name no other run has, rotates, and resumes after write errors.

use std::fs::{File, OpenOptions};
use std::io::ErrorKind;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError, sync_channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::record::{LogHeader, TickRecord};
use super::{LogError, error_reason, part_path};

mod files;
mod sink;

use files::*;
use sink::*;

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

/// Unit tests' full disks: directories whose files fail every write while their flag is set.
#[cfg(test)]
pub(crate) mod test_disk;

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
