//! `nsp run`, `nsp resume` and plain `nsp`: one run into an output
//! directory, with the line a stopped run leaves.

use super::{InputError, Stopped};
use crate::JobArgs;
use nsp::run::RunOptions;
use std::path::PathBuf;

/// One run of MODEL (or the checkpoint RESUME continues) with JOB's flags.
pub fn run(
    model: Option<PathBuf>,
    seed: Option<u64>,
    resume: Option<PathBuf>,
    job: JobArgs,
) -> anyhow::Result<()> {
    let opts = RunOptions {
        model,
        cycles: job.cycles,
        backend: job.backend.into(),
        seed,
        out: job.out,
        record: job.record,
        record_every: job.record_every,
        no_frames: job.no_frames,
        force: job.force,
        quiet: job.quiet,
        checkpoint_every: job.checkpoint_every,
        weights_every: job.weights_every,
        resume,
        // SIGINT and SIGTERM stop the run after its current cycle.
        stop: nsp::interrupt::StopFlag::on_signals().ok(),
    };
    match nsp::run::run(&opts) {
        Ok(nsp::run::RunSummary {
            interrupted: Some(i),
            out,
            ..
        }) => {
            let signal = i.signal.unwrap_or(2);
            let name = if signal == 15 { "SIGTERM" } else { "SIGINT" };
            let at = i.last_cycle.map_or("before the first cycle".into(), |c| {
                format!("after cycle {c}")
            });
            let resume = i.checkpoint.map_or(String::new(), |c| {
                format!("; continue with: nsp resume {}", c.display())
            });
            eprintln!(
                "nsp: stopped by {name} {at}; {} is complete up to there{resume}",
                out.display()
            );
            Err(Stopped(128 + signal as u8).into())
        }
        Ok(s) => {
            if !opts.quiet {
                eprintln!(
                    "nsp: {} cycles of {} synapses on {} ({}) in {:.3} s (growth {:.3} s) -> {}",
                    s.cycles,
                    s.synapses,
                    s.engine,
                    s.device,
                    s.simulate_s,
                    s.growth_s,
                    s.out.display()
                );
            }
            Ok(())
        }
        Err(e) if e.is_input() => Err(InputError(e.to_string()).into()),
        Err(e) => Err(e.into()),
    }
}
