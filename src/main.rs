//! The `nsp` command line: parse flags, call the library, map errors to exit
//! codes (0 success, 2 bad input, 1 anything else).

use clap::{Parser, Subcommand, ValueEnum};
use nsp::engine::Backend;
use std::path::PathBuf;
use std::process::ExitCode;

mod cli;

#[derive(Parser)]
#[command(
    name = "nsp",
    version,
    about = "Neurobotics Simulation Package: neural fields after Saxon (1991)"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Clone, Copy, Default, ValueEnum)]
enum BackendArg {
    #[default]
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

#[derive(clap::Args, Default)]
struct RunArgs {
    /// Model file (JSON); the built-in Neurobot II when absent.
    model: Option<PathBuf>,
    /// Seed of growth and noise (default: the model's `seed`).
    #[arg(long, allow_negative_numbers = true)]
    seed: Option<u64>,
    #[command(flatten)]
    job: JobArgs,
}

/// Flags shared by `run` and `resume`.
#[derive(clap::Args, Default)]
struct JobArgs {
    /// Cycles to simulate (default: the model's `cycles`, 2000 for the built-in Neurobot II; on resume, the rest of the original run).
    #[arg(long, allow_negative_numbers = true)]
    cycles: Option<u64>,
    /// Engine: auto (GPU if any, else CPU), gpu, or cpu.
    #[arg(long, value_enum, default_value = "auto")]
    backend: BackendArg,
    /// Output directory (default nsp-out/, which is replaced on every run).
    #[arg(long)]
    out: Option<PathBuf>,
    /// What to record: comma-separated AREA.STAGE, AREA, or all.
    #[arg(long)]
    record: Option<String>,
    /// Record every N cycles (from cycle 0).
    #[arg(long, allow_negative_numbers = true)]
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
    /// Write DIR/checkpoints/cycle_NNNNNN/ every N cycles.
    #[arg(long, allow_negative_numbers = true)]
    checkpoint_every: Option<u64>,
    /// Save the weights of the classes that learn every N cycles, in DIR/links/cycle_NNNNNN/ (for `nsp render weights DIR --animate`).
    #[arg(long, allow_negative_numbers = true)]
    weights_every: Option<u64>,
}

#[derive(Subcommand)]
enum Command {
    /// Grow and simulate a model, writing the output directory.
    Run(RunArgs),
    /// Continue a run from a checkpoint directory.
    Resume {
        /// A checkpoint directory (DIR/checkpoints/cycle_NNNNNN).
        checkpoint: PathBuf,
        #[command(flatten)]
        job: JobArgs,
    },
    /// Run a thesis experiment and write DIR/report.json and its figures.
    Experiment(ExperimentArgs),
    /// Time models on engines and print a table (with --json, one object per row).
    Bench(BenchArgs),
    /// Render pictures from saved files.
    #[command(subcommand)]
    Render(RenderCommand),
    /// Print areas, link classes, synapse counts and a memory estimate.
    Inspect(InspectArgs),
    /// Work with model files.
    #[command(subcommand)]
    Model(ModelCommand),
    /// Run a parameter sweep (SPEC.json, docs/sweeps.md) into DIR/results.csv and results.parquet; `nsp sweep merge` joins shards.
    Sweep(SweepArgs),
    /// Run a model with a live view and controls in the browser (docs/live.md).
    Live(LiveArgs),
    /// Write DIR/view.html: one self-contained page to scrub through a finished run.
    View {
        /// A run's output directory (with manifest.json and record/).
        dir: PathBuf,
    },
}

// `nsp experiment`'s flags (the variant's doc line is the command's help).
#[derive(clap::Args)]
struct ExperimentArgs {
    /// node, bubbles, tracing, self_org, neurobot1, neurobot2, thesis_calibration,
    /// calibration or development.
    name: String,
    /// Output directory (default nsp-out/experiments/NAME).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Engine for the parts that run on an engine.
    #[arg(long, value_enum, default_value = "auto")]
    backend: BackendArg,
    /// A shorter run for a quick look.
    #[arg(long)]
    quick: bool,
    /// The first seed (default: the experiment model's seed, 1991).
    #[arg(long)]
    seed: Option<u64>,
    /// How many seeds, S, S+1, ... (default 5; --quick may use fewer and says so).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1000))]
    seeds: Option<u64>,
    /// Replace earlier output in a non-empty --out directory.
    #[arg(long)]
    force: bool,
    /// No progress notes on stderr (the report is still printed on stdout).
    #[arg(long, short)]
    quiet: bool,
    /// neurobot2 only: run every neural area self-calibrating
    /// (equations.md section 14) and add the calibration study.
    #[arg(long, value_enum)]
    calibration: Option<CalibrationArg>,
    /// [FILE:]PATH=VALUE: run on the experiment's configuration
    /// (assets/experiments/FILE.json; FILE defaults to the experiment's
    /// first) with the value at PATH replaced, e.g.
    /// `--set model.areas.visual.size=[20,20]` for self_org (repeatable;
    /// node, bubbles, tracing, self_org, neurobot2 and thesis_calibration).
    #[arg(long = "set", value_name = "[FILE:]PATH=VALUE")]
    set: Vec<String>,
}

/// A calibration mode an experiment may be run in.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum CalibrationArg {
    Homeostatic,
}

// `nsp bench`'s flags.
#[derive(clap::Args)]
struct BenchArgs {
    /// Model files; the built-in Neurobot II when none.
    models: Vec<PathBuf>,
    /// Engines to time, comma-separated: cpu, gpu, or auto (the engine `nsp run` picks: the GPU if there is one, else the CPU).
    #[arg(long, value_delimiter = ',', default_value = "cpu")]
    engines: Vec<BackendArg>,
    /// Timed cycles per row.
    #[arg(long, default_value_t = 200, allow_negative_numbers = true)]
    cycles: u64,
    /// Untimed cycles before timing.
    #[arg(long, default_value_t = 20, allow_negative_numbers = true)]
    warmup: u64,
    /// Print one JSON object per row instead of a table.
    #[arg(long)]
    json: bool,
    /// Also profile the cpu engine (the same cycles again with its time
    /// counters on): input, node update and learning per area and class,
    /// and the time threads wait.
    #[arg(long)]
    profile: bool,
    /// Time B instances of each model side by side on the CPU, as a
    /// sweep batch runs them (one row per model, instance-cycles/s).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=100_000))]
    batch: Option<u64>,
    /// The cpu engine's link kernels (auto: the fastest of the vector
    /// kernels this CPU has, measured on the model where it has two or
    /// more and the model has at most 2^24 links, else the widest;
    /// `-loads`: the sliced copies' presynaptic values by scalar loads
    /// instead of the gather instruction); a kernel this CPU lacks is
    /// refused. No choice changes a result.
    #[arg(long, default_value = "auto", value_parser = kernel_names())]
    kernel: nsp::engine::parallel::Kernel,
    /// The cpu engine's links: `sliced` (the default) gives classes a
    /// sliced copy for the vector kernels, with 16-bit columns where the
    /// source has at most 65536 nodes; `sliced-wide` the same with 32-bit
    /// columns; `csr` reads every class from its CSR arrays.
    #[arg(long, value_enum, default_value = "sliced")]
    layout: LayoutArg,
    /// Read 16-bit column indices where a class allows (off by default).
    #[arg(long)]
    narrow_columns: bool,
}

/// `nsp bench --kernel`: the library's kernel names
/// ([`nsp::engine::parallel::Kernel::name`]).
fn kernel_names() -> impl clap::builder::TypedValueParser<Value = nsp::engine::parallel::Kernel> {
    use clap::builder::TypedValueParser;
    use nsp::engine::parallel::Kernel;
    clap::builder::PossibleValuesParser::new(Kernel::ALL.map(Kernel::name))
        // Only the names offered get here.
        .map(|name| Kernel::named(&name).unwrap_or(Kernel::Auto))
}

/// `nsp bench --layout`.
#[derive(Clone, Copy, clap::ValueEnum)]
enum LayoutArg {
    Sliced,
    SlicedWide,
    Csr,
}

// `nsp inspect`'s flags.
#[derive(clap::Args)]
struct InspectArgs {
    /// Model file (JSON); the built-in Neurobot II when absent.
    model: Option<PathBuf>,
    /// Seed of growth (default: the model's `seed`).
    #[arg(long, allow_negative_numbers = true)]
    seed: Option<u64>,
    /// Also print the memory of B instances run as one sweep batch.
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1_000_000))]
    batch: Option<u64>,
    /// Print JSON (with the `calibration` block) instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(clap::Args)]
#[command(args_conflicts_with_subcommands = true)]
struct SweepArgs {
    #[command(subcommand)]
    command: Option<SweepCommand>,
    /// The sweep spec (JSON).
    spec: Option<PathBuf>,
    /// Output directory (default nsp-out/sweep); a rerun into it resumes.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Engine, as for `nsp run`.
    #[arg(long, value_enum, default_value = "auto")]
    backend: BackendArg,
    /// Run only shard I of N (I from 0 to N-1); default: from SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT, else all.
    #[arg(long, value_name = "I/N")]
    shard: Option<String>,
    /// Write DIR/sweep.sbatch, a Slurm array script of --tasks shards, instead of running.
    #[arg(long)]
    slurm: bool,
    /// Array tasks (shards) of the --slurm script.
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u64).range(1..=100000))]
    tasks: u64,
    /// Replace an earlier sweep's output in --out instead of resuming it.
    #[arg(long)]
    force: bool,
    /// No notes on stderr.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Subcommand)]
enum SweepCommand {
    /// Merge shard folders into one table, checking no run is missing or duplicated.
    Merge {
        /// Shard output folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// The merged folder.
        #[arg(long)]
        out: PathBuf,
        /// Replace an earlier sweep's output in --out.
        #[arg(long)]
        force: bool,
    },
}

#[derive(clap::Args)]
struct LiveArgs {
    /// Model file (JSON); the built-in Neurobot II when absent.
    model: Option<PathBuf>,
    /// Seed of growth and noise (default: the model's `seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// Port to serve on (0: any free port).
    #[arg(long, default_value_t = 8765)]
    port: u16,
    /// Engine: auto (GPU if any, else CPU), gpu, or cpu.
    #[arg(long, value_enum, default_value = "auto")]
    backend: BackendArg,
    /// Address to listen on (default 127.0.0.1); any other needs the token printed at start.
    #[arg(long, value_name = "ADDR")]
    listen: Option<std::net::IpAddr>,
    /// Where checkpoints go (default nsp-live/).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Start paused at cycle 0.
    #[arg(long)]
    paused: bool,
}

#[derive(Subcommand)]
enum ModelCommand {
    /// Print the resolved model (every default filled in) as JSON; it runs
    /// as the same network: `nsp model dump > m.json && nsp run m.json`.
    Dump {
        /// Model file or run manifest (DIR/manifest.json); the built-in
        /// Neurobot II when absent.
        model: Option<PathBuf>,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum ShapeArg {
    Circle,
    Square,
}

#[derive(Clone, Copy, ValueEnum)]
enum ColormapArg {
    Grey,
    Viridis,
}

#[derive(Subcommand)]
enum RenderCommand {
    /// One frame of a recording (DIR/record/AREA.STAGE.npy) as a density plot.
    Density {
        /// A recording of a run, DIR/record/AREA.STAGE.npy (float32 [frames, height, width]); the cycle of each frame comes from cycles.npy beside it.
        file: PathBuf,
        /// Frame index; negative counts from the end (-1: the last).
        #[arg(long, default_value_t = -1, allow_negative_numbers = true)]
        frame: i64,
        /// Output PNG (default: FILE with .png; never the input file itself).
        #[arg(long)]
        out: Option<PathBuf>,
        /// How each node is drawn: a filled circle or a square cell.
        #[arg(long, value_enum, default_value = "circle")]
        shape: ShapeArg,
        /// Colours from the low to the high end of the range: grey (the thesis' white to black) or viridis (dark purple to yellow).
        #[arg(long, value_enum, default_value = "grey")]
        colormap: ColormapArg,
        /// Fixed value range LO,HI, e.g. 0,1 or -1,1 (also LO HI); values outside are clamped (default: the frame's own range).
        #[arg(long, value_name = "LO,HI", allow_hyphen_values = true, value_parser = cli::parse::parse_range)]
        range: Option<(f32, f32)>,
    },
    /// A weight file (LINK.CLASS.npz) as a mesh-of-meshes PNG; with --animate, a run directory's weights over time as a GIF flip-book.
    Weights {
        /// A weight file, or with --animate a run's output directory.
        file: PathBuf,
        /// Output PNG (default: FILE with .png); with --animate, the GIF (default DIR/figures/LINK.CLASS.weights.gif).
        #[arg(long)]
        out: Option<PathBuf>,
        /// The flip-book of the weights `nsp run --weights-every N` saved, one GIF per class that learns.
        #[arg(long)]
        animate: bool,
        /// With --animate: only this class (LINK.CLASS).
        #[arg(long, requires = "animate")]
        class: Option<String>,
        /// Source sheet WxH (default: from the run's manifest, or square).
        #[arg(long, value_parser = cli::parse::parse_shape)]
        source: Option<(usize, usize)>,
        /// Sink sheet WxH (default: from the run's manifest, or square).
        #[arg(long, value_parser = cli::parse::parse_shape)]
        sink: Option<(usize, usize)>,
    },
}

fn main() -> ExitCode {
    let args = std::env::args_os().collect();
    let parsed = match Cli::try_parse_from(cli::parse::join_range_pair(args)) {
        Ok(parsed) => parsed,
        Err(e) if !e.use_stderr() => e.exit(), // --help, --version: exit 0
        Err(e) => return cli::exit::clap_failure(&e),
    };
    cli::exit::code(dispatch(parsed.command))
}

/// The command's body; no command is `nsp run` with every default.
fn dispatch(command: Option<Command>) -> anyhow::Result<()> {
    match command {
        None => cli::run::run(None, None, None, JobArgs::default()),
        Some(Command::Run(a)) => cli::run::run(a.model, a.seed, None, a.job),
        Some(Command::Resume { checkpoint, job }) => {
            cli::run::run(None, None, Some(checkpoint), job)
        }
        Some(Command::Experiment(a)) => cli::experiment::experiment(a),
        Some(Command::Bench(a)) => cli::bench::bench(a),
        Some(Command::Render(r)) => cli::render::render(r),
        Some(Command::Inspect(a)) => cli::inspect::inspect(a),
        Some(Command::Model(ModelCommand::Dump { model })) => cli::inspect::model_dump(model),
        Some(Command::Sweep(a)) => cli::sweep::sweep(a),
        Some(Command::Live(a)) => cli::live::live(a),
        Some(Command::View { dir }) => cli::live::view(dir),
    }
}
