//! Where a resumed run writes: never over the run it continues.
//!
//! `nsp resume RUN/checkpoints/cycle_N` without `--out` writes a new
//! directory beside `RUN`, `RUN-resumed-N` (`-2`, `-3`, ... when that one is
//! taken), and leaves `RUN` (its checkpoints, recordings and frames) as it
//! is. An `--out` that holds the checkpoint (`RUN` itself, `RUN/checkpoints`
//! or the checkpoint) is refused, with or without `--force`.

use crate::model::ModelError;
use std::path::{Path, PathBuf};

/// The checkpoint directory a path names (`CKPT` or `CKPT/checkpoint.json`).
fn checkpoint_dir(ckpt: &Path) -> PathBuf {
    if ckpt.file_name() == Some("checkpoint.json".as_ref()) {
        ckpt.parent().map(Path::to_path_buf).unwrap_or_default()
    } else {
        ckpt.to_path_buf()
    }
}

/// The run a checkpoint belongs to: `RUN` for `RUN/checkpoints/cycle_N`.
pub fn run_dir_of(ckpt: &Path) -> Option<PathBuf> {
    let dir = checkpoint_dir(ckpt).canonicalize().ok()?;
    let parent = dir.parent()?;
    (parent.file_name()? == "checkpoints").then(|| parent.parent().map(Path::to_path_buf))?
}

/// The default output of a resumed run: a directory beside the run (or
/// beside the checkpoint, when it is not inside a run) that is absent or
/// empty.
pub fn default_out(ckpt: &Path, cycle: u64) -> PathBuf {
    let dir = checkpoint_dir(ckpt);
    let mut base = run_dir_of(ckpt).unwrap_or_else(|| dir.canonicalize().unwrap_or(dir));
    let name_of = |p: &Path| p.file_name().map(|n| n.to_string_lossy().into_owned());
    let mut name = name_of(&base).unwrap_or_else(|| "nsp-out".into());
    // An earlier output set aside inside DIR (DIR/.nsp-previous): beside
    // DIR, as DIR-previous, not inside the directory a later run replaces.
    if name == crate::record::previous::PREVIOUS {
        if let Some(dir) = base.parent().map(Path::to_path_buf) {
            name = format!(
                "{}-previous",
                name_of(&dir).unwrap_or_else(|| "nsp-out".into())
            );
            base = dir;
        }
    }
    let beside = base.parent().map(Path::to_path_buf).unwrap_or_default();
    let stem = format!("{name}-resumed-{cycle:06}");
    let free = |p: &PathBuf| !crate::record::outdir::is_non_empty(p) && !p.is_file();
    std::iter::once(beside.join(&stem))
        .chain((2u32..).map(|k| beside.join(format!("{stem}-{k}"))))
        .find(free)
        .unwrap_or_else(|| beside.join(stem))
}

/// Refuses an output directory that holds the checkpoint being resumed
/// (clearing it would destroy what the run continues from) or lies inside
/// the run it continues (which stays as it was). Directories are compared
/// by device and inode, so a symlink or a bind mount of the run is the run.
pub fn refuse_out_holding(out: &Path, ckpt: &Path) -> Result<(), ModelError> {
    use crate::record::outdir::identity;
    let ck = checkpoint_dir(ckpt);
    let refuse = |why: String| {
        Err(ModelError::new(
            "--out",
            format!(
                "{} {why} ({}); a resumed run writes a new directory \
                 (leave out --out for one beside the run, or name another)",
                out.display(),
                ckpt.display()
            ),
        ))
    };
    if let Some(out_id) = identity(out) {
        let ck_real = ck.canonicalize().unwrap_or_else(|_| ck.clone());
        if ck_real.ancestors().any(|a| identity(a) == Some(out_id)) {
            return refuse("holds the checkpoint being resumed".into());
        }
    }
    // Inside the run (or inside the checkpoint): compare each existing
    // folder above `out` with them.
    let run = run_dir_of(ckpt).unwrap_or(ck);
    let guarded: Vec<_> = [identity(&run), identity(&checkpoint_dir(ckpt))]
        .into_iter()
        .flatten()
        .collect();
    let absolute = std::path::absolute(out).unwrap_or_else(|_| out.to_path_buf());
    if absolute
        .ancestors()
        .skip(1)
        .any(|a| identity(a).is_some_and(|id| guarded.contains(&id)))
    {
        return refuse(format!(
            "lies inside the run being continued, {}, which a resume leaves as it is",
            run.display()
        ));
    }
    Ok(())
}
