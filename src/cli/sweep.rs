//! `nsp sweep` and `nsp sweep merge`: a parameter sweep (or one shard of
//! it, or its Slurm script) and the join of shard folders.

use super::{regular_input, InputError, Stopped};
use crate::{BackendArg, SweepArgs, SweepCommand};
use std::path::PathBuf;

/// A sweep error as the CLI reports it: input faults exit 2.
fn sweep_err(e: nsp::sweep::SweepError) -> anyhow::Error {
    if e.is_input() {
        InputError(e.to_string()).into()
    } else {
        e.into()
    }
}

/// Runs, shards, scripts or merges a sweep as the flags say.
pub fn sweep(a: SweepArgs) -> anyhow::Result<()> {
    use nsp::sweep::{Shard, Spec, SweepOptions};
    if let Some(SweepCommand::Merge { dirs, out, force }) = a.command {
        let s = nsp::sweep::merge::merge(&dirs, &out, force).map_err(sweep_err)?;
        eprintln!(
            "nsp: merged {} runs from {} shards -> {}",
            s.runs,
            s.shards,
            s.out.display()
        );
        return Ok(());
    }
    let Some(spec_path) = a.spec else {
        return Err(InputError(
            "nsp sweep: give a SPEC.json (or `nsp sweep merge DIR... --out DIR`)".into(),
        )
        .into());
    };
    regular_input(&spec_path)?;
    let spec = Spec::read(&spec_path).map_err(sweep_err)?;
    let out = a.out.unwrap_or_else(|| PathBuf::from("nsp-out/sweep"));
    if a.slurm {
        let runs = nsp::sweep::points::points(&spec.clone().check().map_err(sweep_err)?).len();
        let tasks = (a.tasks as usize).min(runs.max(1));
        let exe = std::env::current_exe()?;
        let spec_abs = std::fs::canonicalize(&spec_path)?;
        let file = slurm_folder(&out, a.force)?;
        let out_abs = std::fs::canonicalize(&out)?;
        let backend = match a.backend {
            BackendArg::Auto => "auto",
            BackendArg::Gpu => "gpu",
            BackendArg::Cpu => "cpu",
        };
        let text = nsp::sweep::slurm::script(&exe, &spec_abs, &out_abs, tasks, backend);
        nsp::record::outdir::write_whole(&file, text.as_bytes())?;
        eprintln!(
            "nsp: {runs} runs in {tasks} array tasks: sbatch {}",
            file.display()
        );
        return Ok(());
    }
    let shard = match a.shard {
        Some(s) => Shard::parse(&s).map_err(sweep_err)?,
        None => Shard::from_slurm()
            .map_err(sweep_err)?
            .unwrap_or(Shard::WHOLE),
    };
    let opts = SweepOptions {
        out,
        backend: a.backend.into(),
        shard,
        force: a.force,
        quiet: a.quiet,
        stop: nsp::interrupt::StopFlag::on_signals().ok(),
    };
    let s = nsp::sweep::run(spec, &opts).map_err(sweep_err)?;
    if !a.quiet {
        eprintln!(
            "nsp: sweep shard {}/{}: {} runs ({} from an earlier run), {} growths, {:.2} s on {} -> {}",
            shard.index, shard.count, s.runs, s.resumed, s.growths, s.seconds, s.engine, s.out.display()
        );
    }
    if !s.complete {
        eprintln!(
            "nsp: sweep stopped before all runs finished; rerun the same command to finish it"
        );
        return Err(Stopped(130).into());
    }
    Ok(())
}

/// Makes `out` for `--slurm` and returns its `sweep.sbatch`: an `--out`
/// that is no folder, or a script already there (without `--force`), is
/// bad input.
fn slurm_folder(out: &std::path::Path, force: bool) -> Result<PathBuf, InputError> {
    let bad = |why: String| InputError(format!("--out {}: {why}", out.display()));
    std::fs::create_dir_all(out).map_err(|e| bad(format!("cannot be made a folder ({e})")))?;
    if !out.is_dir() {
        return Err(bad("is not a folder".into()));
    }
    let file = out.join("sweep.sbatch");
    if file.symlink_metadata().is_ok() {
        // --force replaces only a script nsp wrote (a regular file with its
        // header), never a user's own sweep.sbatch.
        let ours =
            file.symlink_metadata().is_ok_and(|m| m.is_file()) && nsp::sweep::slurm::is_ours(&file);
        if !ours {
            return Err(bad(
                "holds a sweep.sbatch nsp did not write: move it out, or choose another --out"
                    .into(),
            ));
        }
        if !force {
            return Err(bad(
                "already holds sweep.sbatch: use --force to replace it, or choose another --out"
                    .into(),
            ));
        }
    }
    Ok(file)
}
