//! `nsp sweep SPEC --slurm`: an `sbatch` script for a Slurm job array, one
//! task per shard, each running `nsp sweep SPEC --shard` from the array's
//! variables, and the merge to run after the array.
//!
//! Paths go into the script exactly, whatever bytes they hold: plain ones
//! in single quotes, others (newlines, quotes, bytes that are not UTF-8)
//! as bash's `$'...'` with every other byte escaped, so that no path can
//! end a comment line or a word and run as a command.

use std::path::Path;

/// The first two lines of every script nsp writes: how `--force` knows a
/// `sweep.sbatch` for nsp's own.
const HEADER: &str = "#!/bin/bash\n# Written by nsp sweep --slurm.";

/// Whether the file at `path` is a script nsp wrote (by its header).
pub fn is_ours(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; HEADER.len()];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok_and(|()| head == HEADER.as_bytes())
}

/// The script for `shards` tasks writing `out/shard_I`.
pub fn script(nsp: &Path, spec: &Path, out: &Path, shards: usize, backend: &str) -> String {
    let last = shards.saturating_sub(1);
    // sbatch reads `#SBATCH` lines itself, with its own rules for quotes,
    // blanks and `%` patterns: only a plain path is given to it; another
    // leaves the log where Slurm puts it by default.
    let log = match plain(out) {
        Some(dir) => format!("#SBATCH --output={dir}/slurm-%A_%a.log\n"),
        None => "# Logs: Slurm's default (slurm-%A_%a.out where sbatch runs), since the output \
                 folder's name holds characters an #SBATCH line cannot carry.\n"
            .to_string(),
    };
    format!(
        "{HEADER} Submit: sbatch THIS_FILE\n\
         # Each task runs one shard; a task that is requeued or rerun skips its finished rows.\n\
         # After the array: {nsp} sweep merge {out}/shard_* --out {out}/merged\n\
         #SBATCH --job-name=nsp-sweep\n\
         #SBATCH --array=0-{last}\n\
         {log}\
         set -euo pipefail\n\
         # nsp reads SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT (ids 0..{last}).\n\
         exec {nsp} sweep {spec} --backend {backend} --out {out}/shard_\"$SLURM_ARRAY_TASK_ID\" --quiet\n",
        nsp = quoted(nsp),
        spec = quoted(spec),
        out = quoted(out),
    )
}

/// Bytes a path may hold to be written bare (in an `#SBATCH` line) or in
/// single quotes: letters, digits and `/._-+,=@~:`.
fn is_plain(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b"/._-+,=@~:".contains(&b)
}

/// The path as text when every byte of it is plain.
fn plain(p: &Path) -> Option<&str> {
    let s = p.to_str()?;
    s.bytes().all(is_plain).then_some(s)
}

/// One shell word that is exactly the path's bytes.
fn quoted(p: &Path) -> String {
    if let Some(s) = plain(p) {
        return format!("'{s}'");
    }
    let mut w = String::from("$'");
    for &b in bytes(p) {
        match b {
            b'\'' | b'\\' => {
                w.push('\\');
                w.push(b as char);
            }
            b' '..=b'~' => w.push(b as char),
            _ => w.push_str(&format!("\\x{b:02x}")),
        }
    }
    w.push('\'');
    w
}

#[cfg(unix)]
fn bytes(p: &Path) -> &[u8] {
    use std::os::unix::ffi::OsStrExt;
    p.as_os_str().as_bytes()
}

#[cfg(not(unix))]
fn bytes(p: &Path) -> &[u8] {
    p.as_os_str().as_encoded_bytes()
}
