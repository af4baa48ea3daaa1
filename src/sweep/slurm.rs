//! `nsp sweep SPEC --slurm`: an `sbatch` script for a Slurm job array, one
//! task per shard, each running `nsp sweep SPEC --shard` from the array's
//! variables, and the merge to run after the array.

use std::path::Path;

/// The script for `shards` tasks writing `out/shard_I`.
pub fn script(nsp: &Path, spec: &Path, out: &Path, shards: usize, backend: &str) -> String {
    let q = |p: &Path| format!("'{}'", p.display().to_string().replace('\'', r"'\''"));
    format!(
        "#!/bin/bash\n\
         # Written by nsp sweep --slurm. Submit: sbatch THIS_FILE\n\
         # Each task runs one shard; a task that is requeued or rerun skips its finished rows.\n\
         # After the array: {nsp} sweep merge {out}/shard_* --out {out}/merged\n\
         #SBATCH --job-name=nsp-sweep\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --output={outq}/slurm-%A_%a.log\n\
         set -euo pipefail\n\
         # nsp reads SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT (ids 0..{last}).\n\
         exec {nsp} sweep {spec} --backend {backend} --out {out}/shard_\"$SLURM_ARRAY_TASK_ID\" --quiet\n",
        nsp = q(nsp),
        spec = q(spec),
        out = q(out),
        outq = out.display(),
        last = shards.saturating_sub(1),
    )
}
