//! The output directory: refuse to clobber a user's results, remove under
//! `--force` only the files nsp itself writes, hold one writer per
//! directory (see [`super::lock`]), and write every file whole (temp file +
//! rename). The guarantees are listed in docs/reliability.md.

use std::io;
use std::path::{Path, PathBuf};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum OutDirError {
    #[error("output directory {0} is not empty (use --force to replace its nsp output, or choose another --out)")]
    NotEmpty(PathBuf),
    #[error("output directory {} exists and is not a directory", .0.display())]
    NotADirectory(PathBuf),
    /// `--force` at a directory nsp must never clear.
    #[error("refusing to clear {}: {reason}", path.display())]
    Unsafe { path: PathBuf, reason: String },
    /// `--force` at a non-empty directory with no nsp manifest in it.
    #[error("{} does not look like nsp output (no manifest.json) and is not empty; --force replaces only nsp output: choose another --out", .0.display())]
    NotNspOutput(PathBuf),
    /// Another process holds the directory's lock.
    #[error("output directory {} is in use by {holder}; wait for it to finish or choose another --out", path.display())]
    Busy { path: PathBuf, holder: String },
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: io::Error },
}

impl OutDirError {
    /// Whether the fault is in what the user asked for (exit code 2).
    pub fn is_input(&self) -> bool {
        !matches!(self, OutDirError::Io { .. })
    }
}

/// The file that marks a directory as nsp output: `nsp run` writes it when
/// the run starts and rewrites it when the run ends; an experiment writes
/// one beside its `report.json`.
pub const MANIFEST: &str = "manifest.json";

fn io_err(path: &Path) -> impl FnOnce(io::Error) -> OutDirError + '_ {
    move |source| OutDirError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Whether `dir` holds anything but nsp's own lock file.
pub fn is_non_empty(dir: &Path) -> bool {
    std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(Result::ok)
                .any(|e| e.file_name() != super::lock::LOCK_FILE)
        })
        .unwrap_or(false)
}

/// Checks that `dir` may be written: absent or empty, or, when `replace`
/// is set, an earlier nsp output that is not a system or home directory.
/// Creates nothing (so a later input error leaves no trace).
pub fn check(dir: &Path, replace: bool) -> Result<(), OutDirError> {
    if dir.exists() && !dir.is_dir() {
        return Err(OutDirError::NotADirectory(dir.to_path_buf()));
    }
    super::lock::check_free(dir)?;
    check_held(dir, replace)
}

/// [`check`] for the process that holds `dir`'s lock.
pub fn check_held(dir: &Path, replace: bool) -> Result<(), OutDirError> {
    if !is_non_empty(dir) {
        return Ok(());
    }
    if !replace {
        return Err(OutDirError::NotEmpty(dir.to_path_buf()));
    }
    refuse_linked_folders(dir)?;
    refuse_protected(dir)?;
    // A manifest that is not nsp's (a web app's) is never replaced; without
    // one, an earlier output set aside whole still marks the directory.
    let foreign = dir.join(MANIFEST).symlink_metadata().is_ok() && !is_nsp_manifest(dir);
    if foreign || !(is_nsp_manifest(dir) || super::previous::holds_previous_output(dir)) {
        return Err(OutDirError::NotNspOutput(dir.to_path_buf()));
    }
    super::previous::check_previous(dir)?;
    refuse_links_named_like_nsp_files(dir)?;
    // A checkpoint folder with a user's file in it would stay, and a new
    // checkpoint of that cycle could not take its place.
    if let Some(file) = foreign_checkpoint_file(&dir.join("checkpoints")) {
        return Err(OutDirError::Unsafe {
            path: dir.to_path_buf(),
            reason: format!(
                "{} is not nsp's; move it out of the checkpoint folder first",
                file.display()
            ),
        });
    }
    Ok(())
}

/// The names of an experiment's seed folders, `data/seed_S` (none when
/// `data` is absent or not a folder).
fn seed_folders(dir: &Path) -> Vec<String> {
    named_entries(&dir.join("data"))
        .unwrap_or_default()
        .into_iter()
        .map(|(n, _)| n)
        .filter(|n| numbered(n, "seed_", ""))
        .collect()
}

/// Refuses a directory one of whose nsp folders is a symbolic link: nsp
/// clears and writes its folders in place, and one that is a link to
/// somewhere else would make it delete and write there.
fn refuse_linked_folders(dir: &Path) -> Result<(), OutDirError> {
    let seeds = seed_folders(dir).into_iter().map(|n| format!("data/{n}"));
    let folders: Vec<String> = FOLDERS
        .iter()
        .map(|f| f.path.to_string())
        .chain(["checkpoints".into(), "data".into()])
        .chain(seeds)
        .collect();
    // The folder an earlier output is set aside in (what lies below it:
    // super::previous::check_previous).
    let previous = super::previous::PREVIOUS;
    let folders: Vec<String> = folders.into_iter().chain([previous.to_string()]).collect();
    if dir.join(previous).exists() && !dir.join(previous).is_dir() {
        return Err(OutDirError::Unsafe {
            path: dir.to_path_buf(),
            reason: format!("{previous} is not a folder; nsp keeps an earlier output there"),
        });
    }
    for folder in folders.iter().filter(|f| !f.is_empty()) {
        let mut sub = dir.to_path_buf();
        for part in folder.split('/') {
            sub.push(part);
            if is_symlink(&sub) {
                return Err(OutDirError::Unsafe {
                    path: dir.to_path_buf(),
                    reason: format!(
                        "{} is a symbolic link; nsp clears and writes only real folders of its output",
                        sub.display()
                    ),
                });
            }
        }
    }
    Ok(())
}

/// Refuses an entry of nsp's folders that is a symbolic link named like
/// one of nsp's files or folders (`record/cycles.npy`,
/// `checkpoints/cycle_N`, `data/seed_S/...`): nsp would write through it,
/// to wherever it points.
fn refuse_links_named_like_nsp_files(dir: &Path) -> Result<(), OutDirError> {
    let seeds = seed_folders(dir)
        .into_iter()
        .map(|n| dir.join("data").join(n));
    let mut places: Vec<(PathBuf, NameTest)> = FOLDERS
        .iter()
        .map(|f| (dir.join(f.path), f.owns))
        .chain(seeds.map(|d| (d, crate::experiments::data::is_data_file as NameTest)))
        .collect();
    let cycle_folder: NameTest = |n| numbered(n, "cycle_", "");
    places.push((dir.join("checkpoints"), cycle_folder));
    places.push((dir.join("links"), cycle_folder));
    for (folder, owns) in places {
        // A file where a folder of nsp's would be holds no links.
        for (name, entry) in named_entries(&folder).unwrap_or_default() {
            if entry.file_type().is_ok_and(|t| t.is_symlink()) && owns(&name) {
                return Err(OutDirError::Unsafe {
                    path: dir.to_path_buf(),
                    reason: format!(
                        "{} is a symbolic link named like nsp's output; nsp would write through it",
                        entry.path().display()
                    ),
                });
            }
        }
    }
    Ok(())
}

/// Whether a file name is one nsp writes.
type NameTest = fn(&str) -> bool;

/// The first file in an nsp checkpoint folder that nsp did not write.
fn foreign_checkpoint_file(checkpoints: &Path) -> Option<PathBuf> {
    let entries = std::fs::read_dir(checkpoints).ok()?;
    for e in entries.filter_map(Result::ok) {
        let name = e.file_name();
        let name = name.to_string_lossy();
        if !(numbered(&name, "cycle_", "") && e.path().is_dir()) {
            continue;
        }
        let ck = e.path();
        let known: [(&str, NameTest); 3] = [
            ("", |n| {
                n == "checkpoint.json" || n == "areas" || n == "links"
            }),
            ("areas", |n| n.ends_with(".npy")),
            ("links", |n| n.ends_with(".npz")),
        ];
        for (sub, owns) in known {
            for f in std::fs::read_dir(ck.join(sub))
                .into_iter()
                .flatten()
                .filter_map(Result::ok)
            {
                let n = f.file_name();
                if !owns(&n.to_string_lossy()) {
                    return Some(f.path());
                }
            }
        }
    }
    None
}

/// `/`, the home directory and the directories above the current one are
/// never cleared, whatever they hold.
fn refuse_protected(dir: &Path) -> Result<(), OutDirError> {
    let unsafe_because = |reason: &str| OutDirError::Unsafe {
        path: dir.to_path_buf(),
        reason: reason.into(),
    };
    // By device and inode, not by path: a bind mount or a symlink of a
    // protected directory is the same directory.
    let me = identity(dir).ok_or_else(|| unsafe_because("it cannot be examined"))?;
    if identity(Path::new("/")) == Some(me) {
        return Err(unsafe_because("it is the root directory"));
    }
    if let Some(home) = std::env::var_os("HOME").map(PathBuf::from) {
        if identity(&home) == Some(me) {
            return Err(unsafe_because("it is the home directory"));
        }
    }
    if let Ok(cwd) = std::env::current_dir() {
        if cwd.ancestors().skip(1).any(|a| identity(a) == Some(me)) {
            return Err(unsafe_because("it holds the current directory"));
        }
    }
    Ok(())
}

/// A directory's (device, inode): the same for every path to it, bind
/// mounts and symlinks included.
pub fn identity(path: &Path) -> Option<(u64, u64)> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        std::fs::metadata(path).ok().map(|m| (m.dev(), m.ino()))
    }
    #[cfg(not(unix))]
    {
        path.canonicalize().ok().map(|p| {
            use std::hash::{Hash, Hasher};
            let mut h = std::collections::hash_map::DefaultHasher::new();
            p.hash(&mut h);
            (0, h.finish())
        })
    }
}

/// Whether `dir/MANIFEST` is one nsp wrote: a JSON object with an
/// `nsp_version` (a web app's `manifest.json` is not).
pub fn is_nsp_manifest(dir: &Path) -> bool {
    nsp_manifest(dir).is_some()
}

/// `dir/MANIFEST` when it is one nsp wrote (see [`is_nsp_manifest`]).
pub(super) fn nsp_manifest(dir: &Path) -> Option<serde_json::Value> {
    let path = dir.join(MANIFEST);
    let small = std::fs::symlink_metadata(&path)
        .is_ok_and(|m| m.is_file() && m.len() <= super::manifest::MAX_BYTES);
    if !small {
        return None;
    }
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&path).ok()?).ok()?;
    v.get("nsp_version")
        .is_some_and(|n| n.is_string())
        .then_some(v)
}

/// What nsp writes in one folder of an output directory.
struct Folder {
    /// Path below the output directory ("" for the top).
    path: &'static str,
    /// Whether a file name there is one nsp writes.
    owns: NameTest,
}

/// The folders of an output directory and the files nsp writes in each.
/// `checkpoints/` is handled by [`clear_checkpoints`].
const FOLDERS: &[Folder] = &[
    Folder {
        path: "",
        owns: top_level_file,
    },
    Folder {
        path: "record",
        owns: |n| n.ends_with(".npy"),
    },
    Folder {
        path: "links/initial",
        owns: |n| n.ends_with(".npz"),
    },
    Folder {
        path: "links/final",
        owns: |n| n.ends_with(".npz"),
    },
    Folder {
        path: "links",
        owns: |_| false,
    },
    Folder {
        path: "frames",
        owns: |n| numbered(n, "frame_", ".png"),
    },
    Folder {
        path: "figures",
        owns: |n| {
            n.ends_with(".initial.png") || n.ends_with(".final.png") || n.ends_with(".weights.gif")
        },
    },
];

/// Files an experiment writes at its top level, besides those named after
/// the experiment (`node_ramp.png`, `bubbles_drift.gif`, ...).
const EXPERIMENT_FILES: &[&str] = &[
    "data.npy",
    "data_raw.npy",
    "som_weights.npy",
    "minisom_compare.py",
    "homeostatic_model.json",
];

fn top_level_file(n: &str) -> bool {
    const RUN_FILES: &[&str] = &[
        MANIFEST,
        "report.json",
        "animation.gif",
        "awake_fraction.npy",
    ];
    let named_after_experiment = crate::experiments::NAMES
        .iter()
        .any(|e| n.starts_with(e) && (n.ends_with(".png") || n.ends_with(".gif")));
    RUN_FILES.contains(&n) || EXPERIMENT_FILES.contains(&n) || named_after_experiment
}

/// `PREFIX<digits>SUFFIX`.
fn numbered(n: &str, prefix: &str, suffix: &str) -> bool {
    n.strip_prefix(prefix)
        .and_then(|r| r.strip_suffix(suffix))
        .is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
}

/// The target `NAME` of a temporary file nsp writes beside it
/// (`.NAME.tmpPID`: a name and a process id, neither empty); `None` for
/// any other name, such as a user's `.notes.tmp`.
pub fn temp_file_target(n: &str) -> Option<&str> {
    let (name, pid) = n.strip_prefix('.')?.rsplit_once(".tmp")?;
    let numbered = !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit());
    (numbered && !name.is_empty()).then_some(name)
}

/// A temporary file nsp writes beside a target (`.NAME.tmpPID`).
pub fn is_temp_file(n: &str) -> bool {
    temp_file_target(n).is_some()
}

/// What becomes of a file an earlier nsp run left: removed, or moved to
/// the same place below another folder (see [`super::previous`]).
#[derive(Clone, Copy)]
pub(super) enum Disposal<'a> {
    Remove,
    /// From below `from` to the same path below `to`.
    Move {
        from: &'a Path,
        to: &'a Path,
    },
}

impl Disposal<'_> {
    fn apply(self, file: &Path) -> Result<(), OutDirError> {
        let Disposal::Move { from, to } = self else {
            return std::fs::remove_file(file).map_err(io_err(file));
        };
        let below = file.strip_prefix(from).map_err(|_| OutDirError::Io {
            path: file.to_path_buf(),
            source: io::Error::other(format!("not below {}", from.display())),
        })?;
        let target = to.join(below);
        // Never through a link, never over what is not a plain file: the
        // checks refuse both first; this holds if something changed since.
        let mut at = to.to_path_buf();
        for part in below.iter() {
            if is_symlink(&at) {
                return Err(OutDirError::Unsafe {
                    path: to.to_path_buf(),
                    reason: format!("{} is a symbolic link", at.display()),
                });
            }
            at.push(part);
        }
        if target
            .symlink_metadata()
            .is_ok_and(|m| !m.file_type().is_file())
        {
            return Err(OutDirError::Unsafe {
                path: to.to_path_buf(),
                reason: format!("{} is in the way and not a file", target.display()),
            });
        }
        if let Some(parent) = target.parent() {
            std::fs::create_dir_all(parent).map_err(io_err(parent))?;
        }
        std::fs::rename(file, &target).map_err(io_err(file))
    }
}

/// Removes earlier nsp output from `dir` (creating it if absent): the
/// files nsp writes, by name, in the folders nsp writes, and those folders
/// when they are left empty. Anything else stays where it is.
pub fn clear(dir: &Path) -> Result<(), OutDirError> {
    dispose(dir, Disposal::Remove)
}

/// [`clear`], with each file removed or moved as `how` says. The manifest
/// goes last, so that a process killed half-way leaves a directory still
/// marked as nsp output.
pub(super) fn dispose(dir: &Path, how: Disposal) -> Result<(), OutDirError> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    clear_checkpoints(&dir.join("checkpoints"), how)?;
    clear_weights_over_time(&dir.join("links"), how)?;
    clear_measurement_data(&dir.join("data"), how)?;
    for folder in FOLDERS {
        let d = dir.join(folder.path);
        if folder.path.is_empty() {
            remove_owned_files(&d, |n| top_level_file(n) && n != MANIFEST, how)?;
        } else {
            remove_owned_files(&d, folder.owns, how)?;
            remove_if_empty(&d)?;
        }
    }
    remove_owned_files(dir, |n| n == MANIFEST, how)
}

/// Removes (or moves, as `how` says) the files in `dir` that `owns`
/// names; nsp's temporary files of those names are removed. Leaves
/// sub-folders and everything else.
fn remove_owned_files(dir: &Path, owns: NameTest, how: Disposal) -> Result<(), OutDirError> {
    if is_symlink(dir) {
        return Ok(()); // a folder elsewhere: not nsp's to clear
    }
    for (name, entry) in named_entries(dir)? {
        if !entry.file_type().is_ok_and(|t| t.is_file()) {
            continue;
        }
        if owns(&name) {
            how.apply(&entry.path())?;
        } else if temp_file_target(&name).is_some_and(owns) {
            Disposal::Remove.apply(&entry.path())?;
        }
    }
    Ok(())
}

/// The entries of `dir` whose names are UTF-8 (nsp writes no other
/// names); none when `dir` does not exist.
fn named_entries(dir: &Path) -> Result<Vec<(String, std::fs::DirEntry)>, OutDirError> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io_err(dir)(e)),
    };
    let mut named = Vec::new();
    for entry in entries {
        let entry = entry.map_err(io_err(dir))?;
        if let Some(name) = entry.file_name().to_str() {
            named.push((name.to_string(), entry));
        }
    }
    Ok(named)
}

/// Whether `path` itself is a symbolic link.
fn is_symlink(path: &Path) -> bool {
    std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink())
}

/// Removes `dir` if it exists and is empty.
pub(super) fn remove_if_empty(dir: &Path) -> Result<(), OutDirError> {
    if !is_symlink(dir) && dir.is_dir() && !is_non_empty(dir) && std::fs::read_dir(dir).is_ok() {
        match std::fs::remove_dir(dir) {
            Ok(()) => {}
            // Something appeared or stayed (a lock file): keep the folder.
            Err(e) if e.kind() == io::ErrorKind::DirectoryNotEmpty => {}
            Err(e) => return Err(io_err(dir)(e)),
        }
    }
    Ok(())
}

/// Removes (or moves) the checkpoints nsp wrote (`cycle_N/`; the
/// `.cycle_N.tmp/` of a killed run is removed): their known files, then
/// the folders if empty.
fn clear_checkpoints(dir: &Path, how: Disposal) -> Result<(), OutDirError> {
    if is_symlink(dir) {
        return Ok(());
    }
    for (name, entry) in named_entries(dir)? {
        let is_dir = entry.file_type().is_ok_and(|t| t.is_dir());
        let whole = numbered(&name, "cycle_", "");
        if is_dir && (whole || numbered(&name, ".cycle_", ".tmp")) {
            // A checkpoint left half-written is of no use: removed.
            let how = if whole { how } else { Disposal::Remove };
            let ck = entry.path();
            remove_owned_files(&ck.join("areas"), |n| n.ends_with(".npy"), how)?;
            remove_owned_files(&ck.join("links"), |n| n.ends_with(".npz"), how)?;
            remove_owned_files(&ck, |n| n == "checkpoint.json", how)?;
            remove_if_empty(&ck.join("areas"))?;
            remove_if_empty(&ck.join("links"))?;
            remove_if_empty(&ck)?;
        }
    }
    remove_if_empty(dir)
}

/// Removes an experiment's measurement data, `data/seed_S/*.npy`, and
/// those folders when they are left empty.
fn clear_measurement_data(data: &Path, how: Disposal) -> Result<(), OutDirError> {
    if is_symlink(data) {
        return Ok(());
    }
    for (name, entry) in named_entries(data)? {
        let is_dir = entry.file_type().is_ok_and(|t| t.is_dir());
        if is_dir && numbered(&name, "seed_", "") {
            let d = entry.path();
            remove_owned_files(&d, crate::experiments::data::is_data_file, how)?;
            remove_if_empty(&d)?;
        }
    }
    remove_if_empty(data)
}

/// Removes the weights `--weights-every` saved, `links/cycle_N/*.npz` (and
/// a folder left half-written, `links/.cycle_N.tmp/`), and those folders
/// when they are left empty.
fn clear_weights_over_time(links: &Path, how: Disposal) -> Result<(), OutDirError> {
    if is_symlink(links) {
        return Ok(());
    }
    for (name, entry) in named_entries(links)? {
        let is_dir = entry.file_type().is_ok_and(|t| t.is_dir());
        let whole = numbered(&name, "cycle_", "");
        if is_dir && (whole || numbered(&name, ".cycle_", ".tmp")) {
            let how = if whole { how } else { Disposal::Remove };
            remove_owned_files(&entry.path(), |n| n.ends_with(".npz"), how)?;
            remove_if_empty(&entry.path())?;
        }
    }
    Ok(())
}

/// Removes the temporary files this process left in `dir`'s nsp folders
/// (a write that failed half-way); best effort, for error paths.
pub fn remove_temp_files(dir: &Path) {
    let mine = format!(".tmp{}", std::process::id());
    let folders = FOLDERS.iter().map(|f| dir.join(f.path));
    for d in folders.chain([dir.join("checkpoints")]) {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.filter_map(Result::ok) {
            let name = e.file_name();
            let name = name.to_string_lossy();
            if is_temp_file(&name) && name.ends_with(&mine) {
                let _ = std::fs::remove_file(e.path());
            }
            // A checkpoint being written (`.cycle_N.tmp/`).
            if numbered(&name, ".cycle_", ".tmp") {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
}

/// Writes `bytes` to `path` whole: a temporary file beside it, then rename.
pub fn write_whole(path: &Path, bytes: &[u8]) -> Result<(), OutDirError> {
    if let Some(parent) = path.parent() {
        std::fs::create_dir_all(parent).map_err(io_err(parent))?;
    }
    super::npy::write_atomic(path, bytes).map_err(io_err(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_nsp_writes_and_names_it_does_not() {
        assert!(numbered("frame_000012.png", "frame_", ".png"));
        assert!(numbered("frame_1000000.png", "frame_", ".png"));
        assert!(!numbered("frame_.png", "frame_", ".png"));
        assert!(!numbered("frame_12a.png", "frame_", ".png"));
        assert!(numbered("cycle_000050", "cycle_", ""));
        assert!(!numbered("cycle_000050_mine", "cycle_", ""));
        assert!(is_temp_file(".visual.output.npy.tmp1234"));
        assert!(!is_temp_file("visual.output.npy.tmp1234"));
        assert!(!is_temp_file(".notes.tmpfile"));
        // A user's names: no process id, or nothing before `.tmp`.
        assert!(!is_temp_file(".notes.tmp"));
        assert!(!is_temp_file(".tmp"));
        assert!(!is_temp_file("..tmp12"));
        assert_eq!(
            temp_file_target(".manifest.json.tmp77"),
            Some("manifest.json")
        );
        assert!(top_level_file("manifest.json"));
        assert!(top_level_file("bubbles_drift.gif"));
        assert!(!top_level_file("notes.txt"));
        assert!(!top_level_file("bubbles_notes.txt"));
    }
}
