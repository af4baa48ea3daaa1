//! The `nsp` command line: parse flags, call the library, map errors to exit
//! codes (0 success, 2 bad input, 1 anything else).

use anyhow::Context;
use clap::{Parser, Subcommand, ValueEnum};
use nsp::engine::Backend;
use nsp::run::{RunError, RunOptions};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "nsp", version, about = "Neurobotics Simulation Package: neural fields after Saxon (1991)")]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Clone, Copy, ValueEnum)]
enum BackendArg {
    Auto,
    Gpu,
    Cpu,
}

impl From<BackendArg> for Backend {
    fn from(b: BackendArg) -> Self {
        match b {
            BackendArg::Auto => Backend::Auto,
            BackendArg::Gpu => Backend::Gpu,
            BackendArg::Cpu => Backend::Cpu,
        }
    }
}

#[derive(clap::Args)]
struct RunArgs {
    /// Model file (JSON); the built-in Neurobot II when absent.
    model: Option<PathBuf>,
    /// Cycles to simulate (default: the model's `cycles`).
    #[arg(long)]
    cycles: Option<u64>,
    /// Engine: auto (GPU if any, else CPU), gpu, or cpu.
    #[arg(long, value_enum, default_value = "auto")]
    backend: BackendArg,
    /// Seed of growth and noise (default: the model's `seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// Output directory (default nsp-out/, which is replaced on every run).
    #[arg(long)]
    out: Option<PathBuf>,
    /// What to record: comma-separated AREA.STAGE, AREA, or all.
    #[arg(long)]
    record: Option<String>,
    /// Record every N cycles (from cycle 0).
    #[arg(long)]
    record_every: Option<u64>,
    /// Do not draw environment frames.
    #[arg(long)]
    no_frames: bool,
    /// Replace earlier nsp output in a non-empty --out directory.
    #[arg(long)]
    force: bool,
    /// No progress bar or notes on stderr.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Grow and simulate a model, writing the output directory.
    Run(RunArgs),
    /// Print areas, link classes, synapse counts and a memory estimate.
    Inspect {
        /// Model file (JSON); the built-in Neurobot II when absent.
        model: Option<PathBuf>,
        /// Seed of growth (default: the model's `seed`).
        #[arg(long)]
        seed: Option<u64>,
    },
}

/// A fault in what the user gave us: exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct InputError(String);

fn run_cmd(args: RunArgs) -> anyhow::Result<()> {
    let opts = RunOptions {
        model: args.model,
        cycles: args.cycles,
        backend: args.backend.into(),
        seed: args.seed,
        out: args.out,
        record: args.record,
        record_every: args.record_every,
        no_frames: args.no_frames,
        force: args.force,
        quiet: args.quiet,
    };
    match nsp::run::run(&opts) {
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
        Err(e @ RunError::Engine(nsp::engine::EngineError::NoAdapter(_))) => Err(e.into()),
        Err(e) => Err(e.into()),
    }
}

fn inspect_cmd(model: Option<PathBuf>, seed: Option<u64>) -> anyhow::Result<()> {
    let mut m = nsp::model::Model::load(model.as_deref()).map_err(|e| InputError(e.to_string()))?;
    if let Some(s) = seed {
        m.seed = s;
    }
    let net = nsp::growth::grow(&m).context("growing the network")?;
    print!("{}", nsp::inspect::describe(&m, &net));
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => run_cmd(RunArgs {
            model: None,
            cycles: None,
            backend: BackendArg::Auto,
            seed: None,
            out: None,
            record: None,
            record_every: None,
            no_frames: false,
            force: false,
            quiet: false,
        }),
        Some(Command::Run(args)) => run_cmd(args),
        Some(Command::Inspect { model, seed }) => inspect_cmd(model, seed),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            if e.downcast_ref::<InputError>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}
