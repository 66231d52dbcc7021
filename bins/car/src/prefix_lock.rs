//! One loop per prefix: two `kfc-car run` on the same services would both command the car (their
//! commands alternate, and the car slows to a crawl), so the second refuses to start.
//!
//! The loop holds an exclusive `flock` on `<tmp>/kfc-car/<prefix>.lock` for its lifetime. The
//! kernel releases it when the process ends, however it ends (a killed loop does not leave a
//! stale lock behind), and the file records the holder's pid for the message.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::path::PathBuf;

use rustix::fs::{FlockOperation, flock};

/// The lock of a prefix, held until dropped (or the process ends).
#[derive(Debug)]
pub struct PrefixLock {
    _file: File,
    /// The lock file.
    pub path: PathBuf,
}

/// Why the lock could not be taken.
#[derive(Debug, thiserror::Error)]
pub enum PrefixLockError {
    /// Another process holds it.
    #[error(
        "another kfc-car run is already using prefix `{prefix}` (pid {pid}, lock {path}); stop it or choose another [transport] prefix"
    )]
    InUse {
        /// The prefix.
        prefix: String,
        /// The holder's pid as it recorded it.
        pid: String,
        /// The lock file.
        path: PathBuf,
    },
    /// The lock file could not be created or locked.
    #[error("cannot lock {path}: {source}")]
    Io {
        /// The lock file.
        path: PathBuf,
        /// The OS's reason.
        source: std::io::Error,
    },
}

impl PrefixLock {
    /// Take the lock of `prefix`, or say who holds it.
    ///
    /// # Errors
    /// [`PrefixLockError::InUse`] when another loop runs on the prefix; `Io` when the file fails.
    pub fn acquire(prefix: &str) -> Result<Self, PrefixLockError> {
        let dir = std::env::temp_dir().join("kfc-car");
        let path = dir.join(format!("{}.lock", prefix.replace('/', "_")));
        let io = |source| PrefixLockError::Io { path: path.clone(), source };
        std::fs::create_dir_all(&dir).map_err(io)?;
        let mut file =
            OpenOptions::new().read(true).write(true).create(true).truncate(false).open(&path).map_err(io)?;
        if flock(&file, FlockOperation::NonBlockingLockExclusive).is_err() {
            let mut pid = String::new();
            let _ = file.read_to_string(&mut pid);
            let pid = if pid.trim().is_empty() { "unknown".into() } else { pid.trim().to_string() };
            return Err(PrefixLockError::InUse { prefix: prefix.to_string(), pid, path });
        }
        file.set_len(0).map_err(io)?;
        file.rewind().map_err(io)?;
        write!(file, "{}", std::process::id()).map_err(io)?;
        Ok(Self { _file: file, path })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_on_a_prefix_is_refused_and_names_the_holder() {
        let prefix = format!("kfc-lock-test-{}", std::process::id());
        let first = PrefixLock::acquire(&prefix).unwrap();
        let e = PrefixLock::acquire(&prefix).unwrap_err();
        let text = e.to_string();
        assert!(text.contains(&format!("pid {}", std::process::id())), "{text}");
        assert!(text.contains("already using prefix"), "{text}");
        drop(first);
        let again = PrefixLock::acquire(&prefix).unwrap();
        let _ = std::fs::remove_file(&again.path);
    }
}
