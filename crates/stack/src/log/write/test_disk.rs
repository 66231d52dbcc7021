//! Unit tests' full disks: directories whose files fail every write while their flag is set.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

static DISKS: Mutex<Vec<(PathBuf, Arc<AtomicBool>)>> = Mutex::new(Vec::new());

/// The flag of the disk holding `path`, if it is one.
pub fn flag(path: &Path) -> Option<Arc<AtomicBool>> {
    let disks = DISKS.lock().ok()?;
    disks.iter().find(|(dir, _)| path.starts_with(dir)).map(|(_, f)| Arc::clone(f))
}

/// Make `dir` a disk that is full (`true`) or not.
pub fn fill(dir: &Path, full: bool) {
    let mut disks = DISKS.lock().unwrap();
    match disks.iter().find(|(d, _)| d == dir) {
        Some((_, f)) => f.store(full, Ordering::SeqCst),
        None => disks.push((dir.to_path_buf(), Arc::new(AtomicBool::new(full)))),
    }
}
