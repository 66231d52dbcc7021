//! The files of a log: names no other run has (`run.mcap`, `run-1.mcap`, ...), the numbered
//! parts of a rotating log, and the writers that count bytes and report the OS's errors.

use std::collections::BTreeSet;
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, ErrorKind, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use super::super::{LogError, part_path};
#[cfg(test)]
use super::test_disk;

/// `<stem>-<k>.<ext>` beside `path` (`run.mcap` gives `run-1.mcap`; `run` gives `run-1`).
pub(super) fn numbered_path(path: &Path, k: u32) -> PathBuf {
    let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name = match path.extension() {
        Some(ext) => format!("{stem}-{k}.{}", ext.to_string_lossy()),
        None => format!("{stem}-{k}"),
    };
    path.with_file_name(name)
}

/// `name` is the file name of a rotation part `k >= 1` of `base` ([`part_path`]).
pub(super) fn is_part_name(name: &str, base: &Path) -> bool {
    let stem = base.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let Some(rest) = name.strip_prefix(&format!("{stem}.")) else { return false };
    let k = match base.extension() {
        Some(ext) => rest.strip_suffix(&format!(".{}", ext.to_string_lossy())),
        None => Some(rest),
    };
    k.is_some_and(|k| !k.is_empty() && k.bytes().all(|b| b.is_ascii_digit()))
}

/// The names in the directory of `path` (`None` when it cannot be listed).
pub(super) fn names_beside(path: &Path) -> Option<BTreeSet<String>> {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let entries = std::fs::read_dir(dir).ok()?;
    Some(entries.filter_map(|e| e.ok()).map(|e| e.file_name().to_string_lossy().into_owned()).collect())
}

/// `path` or one of its rotation parts exists (as anything: a file, a link, a directory).
pub(super) fn taken(path: &Path, names: Option<&BTreeSet<String>>) -> bool {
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
pub(super) const MAX_NUMBERED: u32 = 9999;

/// The file a run asked to log at `path` writes, opened: `path` itself when neither it nor any
/// of its rotation parts exists, else the first free `<stem>-<k>.<ext>`, created with
/// `O_EXCL`; or `path` opened in place when it exists and is not a regular file (`/dev/null`,
/// a FIFO). Returns the path, the file and whether it is a regular file of ours.
pub(super) fn open_first(path: &Path) -> Result<(PathBuf, File, bool), LogError> {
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
pub(super) struct Disk {
    pub(super) file: File,
    #[cfg(test)]
    pub(super) full: Option<Arc<std::sync::atomic::AtomicBool>>,
}

impl Disk {
    pub(super) fn new(file: File, _path: &Path) -> Self {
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
pub(super) struct Counting {
    pub(super) inner: BufWriter<Disk>,
    pub(super) pos: u64,
    /// The largest position written: the file's length once the buffer is flushed.
    pub(super) end: Arc<AtomicU64>,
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
