//! One writer per output directory: `DIR/.nsp.lock`, exclusively locked
//! (`flock`) for the lifetime of a run and naming its holder.
//!
//! The operating system drops the lock when its process dies, however it
//! dies, so a lock file left by a killed run is stale by construction: the
//! next run takes it over. The file is removed when the run ends; a run
//! that locked a file another process has just removed notices (the path
//! no longer names the file it locked) and tries again.

use super::outdir::OutDirError;
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// The lock file's name in an output directory.
pub const LOCK_FILE: &str = ".nsp.lock";

/// A held lock; released (and its file removed) on drop.
#[derive(Debug)]
pub struct OutputLock {
    path: PathBuf,
    file: File,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> OutDirError + '_ {
    move |source| OutDirError::Io {
        path: path.to_path_buf(),
        source,
    }
}

impl OutputLock {
    /// Creates `dir` if needed and locks it for this process, or fails at
    /// once with [`OutDirError::Busy`] naming the process that holds it.
    pub fn acquire(dir: &Path) -> Result<OutputLock, OutDirError> {
        std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        let path = dir.join(LOCK_FILE);
        refuse_odd_lock_file(dir, &path)?;
        // A few tries cover the race with a holder removing its file.
        for _ in 0..8 {
            let mut file = OpenOptions::new()
                .create(true)
                .truncate(false)
                .read(true)
                .write(true)
                .open(&path)
                .map_err(io_err(&path))?;
            match file.try_lock() {
                Ok(()) => {}
                Err(TryLockError::WouldBlock) => {
                    return Err(OutDirError::Busy {
                        path: dir.to_path_buf(),
                        holder: holder(&mut file),
                    })
                }
                Err(TryLockError::Error(e)) => return Err(io_err(&path)(e)),
            }
            if !same_file(&file, &path) {
                continue;
            }
            let me = format!(
                "pid {} (`{}`, started at unix time {})\n",
                std::process::id(),
                command_line(),
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.as_secs())
            );
            file.set_len(0)
                .and_then(|_| file.seek(SeekFrom::Start(0)))
                .and_then(|_| file.write_all(me.as_bytes()))
                .map_err(io_err(&path))?;
            return Ok(OutputLock { path, file });
        }
        Err(OutDirError::Busy {
            path: dir.to_path_buf(),
            holder: "another nsp process (its lock file keeps changing)".into(),
        })
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        // Remove the file while still holding the lock, so a process that
        // opens it now finds, after locking, that the path names another
        // file (or none) and starts over.
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

/// Fails with [`OutDirError::Busy`] if a live process holds `dir`'s lock;
/// creates nothing (for the checks made before a run writes anything).
pub fn check_free(dir: &Path) -> Result<(), OutDirError> {
    let path = dir.join(LOCK_FILE);
    refuse_odd_lock_file(dir, &path)?;
    let Ok(mut file) = File::open(path) else {
        return Ok(());
    };
    match file.try_lock_shared() {
        Err(TryLockError::WouldBlock) => Err(OutDirError::Busy {
            path: dir.to_path_buf(),
            holder: holder(&mut file),
        }),
        _ => Ok(()),
    }
}

/// A lock file that is not a plain file (a symlink, which opening would
/// follow and overwrite; a FIFO, which would block; a folder) is refused:
/// nsp did not make it.
fn refuse_odd_lock_file(dir: &Path, path: &Path) -> Result<(), OutDirError> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if !m.file_type().is_file() => Err(OutDirError::Unsafe {
            path: dir.to_path_buf(),
            reason: format!(
                "{} is not a regular file (nsp's lock file is); remove it if it is not yours",
                path.display()
            ),
        }),
        _ => Ok(()),
    }
}

/// What the holder wrote into the lock file.
fn holder(file: &mut File) -> String {
    let mut text = String::new();
    let _ = file.read_to_string(&mut text);
    let text = text.trim();
    if text.is_empty() {
        "another nsp process".into()
    } else {
        format!("another nsp process, {text}")
    }
}

/// Whether `path` still names the open `file`.
fn same_file(file: &File, path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (file.metadata(), std::fs::metadata(path)) {
            (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (file, path);
        true
    }
}

fn command_line() -> String {
    // `args_os`: `args` panics on an argument that is not UTF-8 (a path).
    let args: Vec<String> = std::env::args_os()
        .map(|a| a.to_string_lossy().into_owned())
        .collect();
    let mut line = args.join(" ");
    if line.len() > 200 {
        let cut = (0..=200)
            .rev()
            .find(|&i| line.is_char_boundary(i))
            .unwrap_or(0);
        line.truncate(cut);
        line.push_str("...");
    }
    line.replace(['\n', '\r'], " ")
}
