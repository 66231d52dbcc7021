//! Writing results: JSON or text on stdout, files written atomically.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;

/// Print `value` as pretty JSON on stdout.
pub fn print_json<T: Serialize>(value: &T) -> Result<(), Box<dyn std::error::Error>> {
    let mut out = std::io::stdout().lock();
    serde_json::to_writer_pretty(&mut out, value)?;
    writeln!(out)?;
    Ok(())
}

/// Error writing an output file.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {path}: {source}")]
pub struct WriteError {
    /// The file.
    pub path: String,
    /// Why.
    #[source]
    pub source: std::io::Error,
}

/// Write `contents` to `path` through a temporary file and a rename, so a failure never leaves
/// a half-written file in place of a good one.
///
/// A symbolic link is followed: the file it points to is replaced and the link stays (a link
/// whose target does not exist yet creates the target). The temporary file sits beside that
/// target, so the rename never crosses a file system. An existing target that is not a regular
/// file (`/dev/null`, a FIFO, a terminal) is written in place, never replaced; a directory is
/// refused.
pub fn write_atomically(path: &Path, contents: &[u8]) -> Result<(), WriteError> {
    let err = |source| WriteError { path: path.display().to_string(), source };
    let target = follow_links(path).map_err(err)?;
    if let Ok(meta) = std::fs::metadata(&target)
        && !meta.is_file()
    {
        if meta.is_dir() {
            return Err(err(std::io::Error::other("it is a directory")));
        }
        return std::fs::OpenOptions::new()
            .write(true)
            .open(&target)
            .and_then(|mut f| f.write_all(contents))
            .map_err(err);
    }
    let file_name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = target.with_file_name(format!(".{file_name}.tmp{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(contents)?;
        f.sync_all()?;
        std::fs::rename(&tmp, &target)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(err)
}

/// Most links followed in a chain, as Linux's `MAXSYMLINKS`.
const MAX_LINKS: usize = 40;

/// The file `path` names once every symbolic link on its last component is followed (a
/// relative link target is taken from the link's folder); `path` itself when it is no link or
/// does not exist. A dangling link gives the path of its missing target.
fn follow_links(path: &Path) -> std::io::Result<PathBuf> {
    let mut p = path.to_path_buf();
    for _ in 0..MAX_LINKS {
        match std::fs::symlink_metadata(&p) {
            Ok(m) if m.file_type().is_symlink() => {
                let target = std::fs::read_link(&p)?;
                p = match p.parent() {
                    Some(dir) if target.is_relative() => dir.join(target),
                    _ => target,
                };
            }
            _ => return Ok(p),
        }
    }
    Err(std::io::Error::other(format!("more than {MAX_LINKS} symbolic links in a chain")))
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("kfc-output-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn writing_onto_a_link_replaces_its_target_and_keeps_the_link() {
        let d = dir("link");
        std::fs::create_dir(d.join("sub")).unwrap();
        std::fs::write(d.join("sub/real.csv"), "old").unwrap();
        std::os::unix::fs::symlink("sub/real.csv", d.join("link.csv")).unwrap();
        std::os::unix::fs::symlink("link.csv", d.join("link2.csv")).unwrap();
        write_atomically(&d.join("link2.csv"), b"new").unwrap();
        assert!(std::fs::symlink_metadata(d.join("link.csv")).unwrap().file_type().is_symlink());
        assert!(std::fs::symlink_metadata(d.join("link2.csv")).unwrap().file_type().is_symlink());
        assert_eq!(std::fs::read_to_string(d.join("sub/real.csv")).unwrap(), "new");
        let leftovers = std::fs::read_dir(d.join("sub")).unwrap().count();
        assert_eq!(leftovers, 1, "no temporary file left");
    }

    #[test]
    fn a_dangling_link_creates_its_target() {
        let d = dir("dangling");
        std::os::unix::fs::symlink(d.join("missing.csv"), d.join("link.csv")).unwrap();
        write_atomically(&d.join("link.csv"), b"made").unwrap();
        assert!(std::fs::symlink_metadata(d.join("link.csv")).unwrap().file_type().is_symlink());
        assert_eq!(std::fs::read_to_string(d.join("missing.csv")).unwrap(), "made");
    }

    #[test]
    fn a_device_or_a_fifo_is_written_in_place_never_replaced() {
        write_atomically(Path::new("/dev/null"), b"gone").unwrap();
        let meta = std::fs::metadata("/dev/null").unwrap();
        assert!(std::os::unix::fs::FileTypeExt::is_char_device(&meta.file_type()));
        let d = dir("dir");
        let e = write_atomically(&d, b"x").unwrap_err();
        assert!(e.to_string().contains("directory"), "{e}");
    }

    #[test]
    fn a_link_loop_is_an_error_not_a_hang() {
        let d = dir("loop");
        std::os::unix::fs::symlink("b", d.join("a")).unwrap();
        std::os::unix::fs::symlink("a", d.join("b")).unwrap();
        let e = write_atomically(&d.join("a"), b"x").unwrap_err();
        assert!(e.to_string().contains("symbolic links"), "{e}");
    }
}
