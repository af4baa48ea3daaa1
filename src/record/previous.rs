//! The earlier output kept while a new run replaces it (`--force`, and the
//! default folders, which every run replaces). When the run starts, nsp's
//! files are moved, not removed, into `DIR/.nsp-previous/`, each to the
//! same place below it; they are removed only once the new run has
//! completed. A run that fails, is killed or is interrupted loses nothing:
//! the earlier output is still there. The next run keeps it until it
//! completes in turn, unless the run before ended with output of its own
//! (interrupted, with a checkpoint to resume from): that output is then the
//! one kept.

use super::outdir::{self, Disposal, OutDirError, MANIFEST};
use std::path::{Path, PathBuf};

/// The folder, inside an output directory, that holds its earlier output
/// while a new run writes it.
pub const PREVIOUS: &str = ".nsp-previous";

/// The earlier output of a directory a run is replacing, if it had one.
#[derive(Debug)]
#[must_use = "discard the earlier output once the run has completed"]
pub struct Previous {
    kept: Option<PathBuf>,
}

impl Previous {
    /// Where the earlier output waits (`None`: the directory had none).
    pub fn kept(&self) -> Option<&Path> {
        self.kept.as_deref()
    }

    /// Says on stderr where the earlier output is kept, for a run that
    /// failed (`resumable: false`) or was interrupted with a checkpoint
    /// (`true`: the next run sets this run's output aside in its place);
    /// nothing when there was none.
    pub fn say_kept(&self, resumable: bool) {
        let Some(kept) = &self.kept else {
            return;
        };
        let until = if resumable {
            "until the next run into this directory starts (it then keeps this interrupted run's output instead; move the earlier one out to keep both)"
        } else {
            "until a run into this directory completes"
        };
        eprintln!(
            "nsp: the earlier output is kept in {} {until}",
            kept.display()
        );
    }

    /// [`Previous::discard`] for a run that has completed: an earlier output
    /// that cannot be removed does not fail it, and stderr says where it is.
    pub fn discard_after_success(self) {
        let kept = self.kept.clone();
        if let (Err(e), Some(kept)) = (self.discard(), kept) {
            eprintln!(
                "nsp: warning: the earlier output in {} could not be removed ({e}); it is no longer needed",
                kept.display()
            );
        }
    }

    /// The new run has completed: the earlier output is removed (nsp's
    /// files by name; anything else in the folder stays, and with it the
    /// folder).
    pub fn discard(self) -> Result<(), OutDirError> {
        let Some(kept) = self.kept else {
            return Ok(());
        };
        outdir::clear(&kept)?;
        outdir::remove_if_empty(&kept)
    }
}

/// Makes `dir` ready for a new run (creating it if absent) and keeps its
/// earlier nsp output in `dir/.nsp-previous/`. Call it after
/// [`outdir::check_held`] has allowed the replacement, under the lock.
///
/// When `.nsp-previous` is already there, the run after it did not
/// complete, or died before removing it: if that run ended with output of
/// its own (completed, or interrupted with a checkpoint), its output is the
/// one kept now; if it did not (killed, or failed), its partial output is
/// removed and the output before it stays kept. A `.nsp-previous`
/// without a manifest was being filled when its process died (the manifest
/// moves last), so the rest of that output joins it.
pub fn set_aside(dir: &Path) -> Result<Previous, OutDirError> {
    std::fs::create_dir_all(dir).map_err(|source| OutDirError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let kept = dir.join(PREVIOUS);
    let kept_whole = outdir::is_nsp_manifest(&kept);
    if kept_whole && !ended_with_output(dir) {
        outdir::clear(dir)?;
    } else {
        if kept_whole {
            outdir::clear(&kept)?;
        }
        let how = Disposal::Move {
            from: dir,
            to: &kept,
        };
        outdir::dispose(dir, how)?;
    }
    outdir::remove_if_empty(&kept)?;
    Ok(Previous {
        kept: kept.is_dir().then_some(kept),
    })
}

/// Whether `dir` holds an earlier output set aside whole (its manifest
/// moved last): a directory of nsp output even when a run killed at once,
/// or a disk that filled, left no manifest of its own at the top.
pub fn holds_previous_output(dir: &Path) -> bool {
    outdir::is_nsp_manifest(&dir.join(PREVIOUS))
}

/// Refuses a `.nsp-previous` that is not nsp's to fill: one holding a
/// `manifest.json` nsp did not write (a rename would replace it), or a
/// symbolic link anywhere below it (a move would go behind it).
pub(super) fn check_previous(dir: &Path) -> Result<(), OutDirError> {
    let kept = dir.join(PREVIOUS);
    let unsafe_because = |reason: String| OutDirError::Unsafe {
        path: dir.to_path_buf(),
        reason,
    };
    if !kept.is_dir() {
        return Ok(());
    }
    let manifest = kept.join(MANIFEST);
    if manifest.symlink_metadata().is_ok() && !outdir::is_nsp_manifest(&kept) {
        return Err(unsafe_because(format!(
            "{} is not nsp's; move it out of {PREVIOUS} first",
            manifest.display()
        )));
    }
    let mut folders = vec![kept];
    while let Some(folder) = folders.pop() {
        let entries = std::fs::read_dir(&folder).map_err(|source| OutDirError::Io {
            path: folder.clone(),
            source,
        })?;
        for e in entries.filter_map(Result::ok) {
            let kind = e.file_type().map_err(|source| OutDirError::Io {
                path: e.path(),
                source,
            })?;
            if kind.is_symlink() {
                return Err(unsafe_because(format!(
                    "{} is a symbolic link; nsp moves its earlier output only into real folders",
                    e.path().display()
                )));
            }
            if kind.is_dir() {
                folders.push(e.path());
            }
        }
    }
    Ok(())
}

/// Whether the run whose manifest is in `dir` ended with output a user
/// keeps: `completed`, or `interrupted` (which can be resumed).
fn ended_with_output(dir: &Path) -> bool {
    let manifest = outdir::nsp_manifest(dir);
    let status = manifest.as_ref().and_then(|m| m.get("status")?.as_str());
    matches!(status, Some("completed" | "interrupted"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(path: &Path, text: &str) {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, text).unwrap();
    }

    fn manifest(status: &str) -> String {
        format!(r#"{{"nsp_version": "0", "status": "{status}"}}"#)
    }

    fn read(path: &Path) -> String {
        std::fs::read_to_string(path).unwrap_or_default()
    }

    #[test]
    fn a_run_that_ended_replaces_the_kept_output_and_one_that_did_not_is_dropped() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let kept = dir.join(PREVIOUS);
        write(&kept.join(MANIFEST), &manifest("completed"));
        write(&kept.join("report.json"), "oldest");
        // The run after it was killed: its partial output goes.
        write(&dir.join(MANIFEST), &manifest("running"));
        write(&dir.join("report.json"), "partial");
        write(&dir.join("notes.txt"), "mine");
        let p = set_aside(dir).unwrap();
        assert_eq!(p.kept(), Some(kept.as_path()));
        assert_eq!(read(&kept.join("report.json")), "oldest");
        assert!(!dir.join("report.json").exists() && !dir.join(MANIFEST).exists());
        // The run after it completed but died before removing it: its
        // output is the one kept.
        write(&dir.join(MANIFEST), &manifest("completed"));
        write(&dir.join("report.json"), "newer");
        write(&dir.join("data/seed_1/readout_visual.npy"), "newer data");
        write(&kept.join("data/seed_2/readout_visual.npy"), "oldest data");
        let p = set_aside(dir).unwrap();
        assert_eq!(read(&kept.join("report.json")), "newer");
        assert_eq!(
            read(&kept.join("data/seed_1/readout_visual.npy")),
            "newer data"
        );
        assert!(
            !kept.join("data/seed_2").exists(),
            "the oldest output stayed"
        );
        assert_eq!(read(&dir.join("notes.txt")), "mine");
        p.discard().unwrap();
        assert!(!kept.exists());
        assert_eq!(read(&dir.join("notes.txt")), "mine");
    }

    #[test]
    fn a_set_aside_cut_short_is_completed_and_a_directory_of_none_keeps_nothing() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let kept = dir.join(PREVIOUS);
        // Killed while moving: the manifest, which moves last, is still at
        // the top, with part of the output.
        write(&kept.join("report.json"), "moved");
        write(&dir.join(MANIFEST), &manifest("completed"));
        write(&dir.join("tracing.gif"), "not yet moved");
        let p = set_aside(dir).unwrap();
        assert_eq!(read(&kept.join("report.json")), "moved");
        assert_eq!(read(&kept.join("tracing.gif")), "not yet moved");
        assert!(outdir::is_nsp_manifest(&kept));
        assert!(holds_previous_output(dir));
        p.discard().unwrap();
        assert!(!holds_previous_output(dir));
        let p = set_aside(dir).unwrap();
        assert_eq!(p.kept(), None);
        assert!(!kept.exists());
    }

    #[test]
    fn the_manifest_moves_last() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let kept = dir.join(PREVIOUS);
        write(&dir.join(MANIFEST), &manifest("completed"));
        write(&dir.join("report.json"), "report");
        write(&dir.join("record/visual.output.npy"), "frames");
        // A move that fails half-way (the record folder cannot be made):
        // the directory is still marked as nsp output.
        write(&kept.join("record"), "a file in the way");
        let how = Disposal::Move {
            from: dir,
            to: &kept,
        };
        assert!(outdir::dispose(dir, how).is_err());
        assert!(outdir::is_nsp_manifest(dir));
        assert!(!outdir::is_nsp_manifest(&kept));
    }
}
