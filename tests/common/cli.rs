//! Shared by the test binaries that run the `nsp` binary: scratch
//! directories and a listing to show a tree untouched.

use std::path::{Path, PathBuf};

/// A fresh, empty scratch directory under the target's temporary folder
/// (a `tempfile::TempDir`, so it is removed when the value is dropped,
/// whether the test passes or panics). It derefs to a `Path`, so `&dir`
/// and `dir.join(..)` read as they did with a `PathBuf`.
/// `NSP_KEEP_SCRATCH=1` keeps the directories for a post-mortem.
pub struct Scratch(Option<tempfile::TempDir>);

/// The one maker of scratch directories: a new [`Scratch`] whose name
/// starts with `tag`.
pub fn scratch(tag: &str) -> Scratch {
    let dir = tempfile::Builder::new()
        .prefix(&format!("{tag}-"))
        .tempdir_in(env!("CARGO_TARGET_TMPDIR"))
        .expect("create a scratch directory");
    Scratch(Some(dir))
}

impl Scratch {
    pub fn path(&self) -> &Path {
        self.0.as_ref().expect("scratch directory").path()
    }
}

impl std::ops::Deref for Scratch {
    type Target = Path;
    fn deref(&self) -> &Path {
        self.path()
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        self.path()
    }
}

impl AsRef<std::ffi::OsStr> for Scratch {
    fn as_ref(&self) -> &std::ffi::OsStr {
        self.path().as_os_str()
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::env::var_os("NSP_KEEP_SCRATCH").is_some() {
            if let Some(d) = self.0.take() {
                let _ = d.keep();
            }
        }
    }
}

/// Everything under `dir`, sorted, with file sizes (0 for folders and
/// links): to show that nothing was written or removed.
pub fn listing(dir: &Path) -> Vec<(PathBuf, u64)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let e = e.unwrap();
            let m = std::fs::symlink_metadata(e.path()).unwrap();
            if m.is_dir() {
                stack.push(e.path());
            }
            out.push((e.path(), if m.is_file() { m.len() } else { 0 }));
        }
    }
    out.sort();
    out
}

/// `nsp run` of the model `json` (written to a scratch file) with `args`
/// after `--out`, asserting exit 0; returns the run's manifest.
pub fn run_manifest(tag: &str, json: &str, args: &[&str]) -> serde_json::Value {
    let dir = scratch(tag);
    let file = dir.join("model.json");
    std::fs::write(&file, json).unwrap();
    let out = dir.join("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_nsp"))
        .arg("run")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .args(args)
        .output()
        .unwrap();
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap()
}
