//! The output directory: refuse to clobber a user's results, clear stale nsp
//! output under `--force`, and write every file whole (temp file + rename).

use std::io;
use std::path::{Path, PathBuf};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum OutDirError {
    #[error("output directory {0} is not empty (use --force to replace its nsp output, or choose another --out)")]
    NotEmpty(PathBuf),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: io::Error },
}

/// What `nsp run` writes into an output directory; `--force` removes these
/// and nothing else.
pub const NSP_ENTRIES: &[&str] = &[
    "manifest.json",
    "record",
    "links",
    "frames",
    "figures",
    "checkpoints",
    "animation.gif",
    "report.json",
];

fn io_err(path: &Path) -> impl FnOnce(io::Error) -> OutDirError + '_ {
    move |source| OutDirError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Whether `dir` exists and holds anything.
pub fn is_non_empty(dir: &Path) -> bool {
    std::fs::read_dir(dir)
        .map(|mut d| d.next().is_some())
        .unwrap_or(false)
}

/// Checks that `dir` may be written: it must be absent or empty unless
/// `replace` is set. Creates nothing (so a later input error leaves no trace).
pub fn check(dir: &Path, replace: bool) -> Result<(), OutDirError> {
    if dir.exists() && !dir.is_dir() {
        return Err(OutDirError::Io {
            path: dir.to_path_buf(),
            source: io::Error::new(
                io::ErrorKind::AlreadyExists,
                "exists and is not a directory",
            ),
        });
    }
    if !replace && is_non_empty(dir) {
        return Err(OutDirError::NotEmpty(dir.to_path_buf()));
    }
    Ok(())
}

/// Creates `dir`, removing earlier nsp output in it first.
pub fn prepare(dir: &Path) -> Result<(), OutDirError> {
    for entry in NSP_ENTRIES {
        let p = dir.join(entry);
        if p.is_dir() {
            std::fs::remove_dir_all(&p).map_err(io_err(&p))?;
        } else if p.exists() {
            std::fs::remove_file(&p).map_err(io_err(&p))?;
        }
    }
    std::fs::create_dir_all(dir).map_err(io_err(dir))
}

/// Writes `bytes` to `path` whole: a temporary file beside it, then rename.
pub fn write_whole(path: &Path, bytes: &[u8]) -> Result<(), OutDirError> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(io_err(parent))?;
    }
    super::npy::write_atomic(path, bytes).map_err(io_err(path))
}
