//! The `nsp` command line: parse flags, call the library, map errors to exit
//! codes (0 success, 2 bad input, 1 anything else).

use clap::{Parser, Subcommand, ValueEnum};
use nsp::engine::Backend;
use nsp::run::RunOptions;
use std::path::PathBuf;
use std::process::ExitCode;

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
    Experiment {
        /// node, bubbles, tracing, self_org, neurobot1, neurobot2 or thesis_calibration.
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
    },
    /// Time models on engines and print a table (with --json, one object per row).
    Bench {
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
    },
    /// Render pictures from saved files.
    #[command(subcommand)]
    Render(RenderCommand),
    /// Print areas, link classes, synapse counts and a memory estimate.
    Inspect {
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
    },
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
        #[arg(long, value_name = "LO,HI", allow_hyphen_values = true, value_parser = parse_range)]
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
        #[arg(long, value_parser = parse_shape)]
        source: Option<(usize, usize)>,
        /// Sink sheet WxH (default: from the run's manifest, or square).
        #[arg(long, value_parser = parse_shape)]
        sink: Option<(usize, usize)>,
    },
}

fn parse_shape(s: &str) -> Result<(usize, usize), String> {
    let (w, h) = s
        .split_once('x')
        .ok_or_else(|| format!("expected WxH, got \"{s}\""))?;
    let p = |v: &str| {
        v.parse::<usize>()
            .ok()
            .filter(|&n| n > 0)
            .ok_or_else(|| format!("expected WxH with positive sizes, got \"{s}\""))
    };
    Ok((p(w)?, p(h)?))
}

/// `--range LO,HI`: two finite numbers, LO below HI.
fn parse_range(s: &str) -> Result<(f32, f32), String> {
    let bad = || format!("expected LO,HI with LO < HI, e.g. 0,1 or -1,1; got \"{s}\"");
    let (lo, hi) = s.split_once(',').ok_or_else(bad)?;
    let num = |v: &str| v.trim().parse::<f32>().ok().filter(|x| x.is_finite());
    match (num(lo), num(hi)) {
        (Some(lo), Some(hi)) if lo < hi => Ok((lo, hi)),
        _ => Err(bad()),
    }
}

/// `render density ... --range LO HI` (two numbers, the older form) as
/// `--range LO,HI`, the one value clap parses.
fn join_range_pair(args: Vec<std::ffi::OsString>) -> Vec<std::ffi::OsString> {
    let word = |i: usize| args.get(i).and_then(|a| a.to_str());
    if word(1) != Some("render") || word(2) != Some("density") {
        return args;
    }
    let number = |a: Option<&str>| a.is_some_and(|s| !s.contains(',') && s.parse::<f32>().is_ok());
    let mut out = Vec::with_capacity(args.len());
    let mut i = 0;
    while i < args.len() {
        if word(i) == Some("--") {
            out.extend_from_slice(&args[i..]);
            break;
        }
        if word(i) == Some("--range") && number(word(i + 1)) && number(word(i + 2)) {
            out.push(args[i].clone());
            let (lo, hi) = (word(i + 1).unwrap_or(""), word(i + 2).unwrap_or(""));
            out.push(format!("{lo},{hi}").into());
            i += 3;
            continue;
        }
        out.push(args[i].clone());
        i += 1;
    }
    out
}

/// A calibration mode an experiment may be run in.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
enum CalibrationArg {
    Homeostatic,
}

/// `nsp experiment`'s switches.
struct ExperimentFlags {
    quick: bool,
    seeds: (Option<u64>, Option<u64>),
    force: bool,
    quiet: bool,
    calibration: Option<CalibrationArg>,
}

fn experiment_cmd(
    name: String,
    out: Option<PathBuf>,
    backend: BackendArg,
    flags: ExperimentFlags,
) -> anyhow::Result<()> {
    let ExperimentFlags {
        quick,
        seeds,
        force,
        quiet,
        calibration,
    } = flags;
    if !nsp::experiments::NAMES.contains(&name.as_str()) {
        return Err(
            InputError(nsp::experiments::ExperimentError::Unknown(name).to_string()).into(),
        );
    }
    if calibration.is_some() && name != "neurobot2" {
        return Err(InputError(format!(
            "--calibration: only neurobot2 takes it, not {name}"
        ))
        .into());
    }
    let explicit = out.is_some();
    let out = out.unwrap_or_else(|| PathBuf::from("nsp-out/experiments").join(&name));
    use nsp::record::outdir;
    let replace = force || !explicit;
    let input = |e: outdir::OutDirError| -> anyhow::Error {
        if e.is_input() {
            InputError(e.to_string()).into()
        } else {
            e.into()
        }
    };
    outdir::check(&out, replace).map_err(input)?;
    let _lock = nsp::record::lock::OutputLock::acquire(&out).map_err(input)?;
    outdir::check_held(&out, replace).map_err(input)?;
    outdir::clear(&out)?;
    // The manifest marks the directory as nsp output from the start.
    let manifest = |status: &str| {
        let m = serde_json::json!({"nsp_version": env!("CARGO_PKG_VERSION"),
                                   "experiment": name, "quick": quick, "status": status});
        outdir::write_whole(&out.join(outdir::MANIFEST), m.to_string().as_bytes())
    };
    manifest("running")?;
    let opts = nsp::experiments::ExperimentOptions {
        out: out.clone(),
        backend: backend.into(),
        quick,
        quiet,
        seed: seeds.0,
        seeds: seeds.1.map(|n| n as usize),
        calibration: calibration
            .map(|CalibrationArg::Homeostatic| nsp::model::CalibrationMode::Homeostatic),
    };
    let report = match nsp::experiments::run(&name, &opts) {
        Ok(r) => r,
        Err(e) => {
            let _ = manifest("failed");
            return Err(e.into());
        }
    };
    let text = serde_json::to_string_pretty(&report)?;
    outdir::write_whole(&out.join("report.json"), text.as_bytes())?;
    manifest("completed")?;
    println!("{text}");
    if !quiet {
        eprintln!(
            "nsp: experiment {name} -> {}",
            out.join("report.json").display()
        );
    }
    Ok(())
}

fn bench_cmd(
    models: Vec<PathBuf>,
    engines: Vec<BackendArg>,
    cycles: u64,
    warmup: u64,
    json: bool,
    profile: bool,
    batch: Option<u64>,
) -> anyhow::Result<()> {
    if cycles == 0 {
        return Err(InputError("--cycles: must be at least 1 (got 0)".into()).into());
    }
    let opts = nsp::bench::BenchOptions {
        models,
        engines: engines.into_iter().map(Into::into).collect(),
        cycles,
        warmup,
        profile,
    };
    let rows = match batch {
        Some(b) => nsp::bench::run_batch(&opts, b as usize),
        None => nsp::bench::run(&opts),
    };
    let rows = rows.map_err(|e| -> anyhow::Error {
        if e.is_input() {
            InputError(e.to_string()).into()
        } else {
            anyhow::Error::msg(e.to_string())
        }
    })?;
    if json {
        for r in &rows {
            println!("{}", serde_json::to_string(r)?);
        }
    } else {
        print!("{}", nsp::bench::table(&rows));
        for r in &rows {
            if let Some(p) = &r.profile {
                print!("{}", nsp::bench::profile_table(&r.model, p));
            }
        }
    }
    Ok(())
}

fn render_weights_cmd(
    file: PathBuf,
    out: Option<PathBuf>,
    source: Option<(usize, usize)>,
    sink: Option<(usize, usize)>,
) -> anyhow::Result<()> {
    regular_input(&file)?;
    let out = out.unwrap_or_else(|| file.with_extension("png"));
    nsp::render::weights::render_weights_file(&file, &out, source, sink)
        .map_err(|e| InputError(e.to_string()))?;
    eprintln!("nsp: {}", out.display());
    Ok(())
}

fn render_weights_animate_cmd(
    run: PathBuf,
    out: Option<PathBuf>,
    class: Option<String>,
) -> anyhow::Result<()> {
    let made = nsp::render::weights_anim::animate_weights(&run, class.as_deref(), out.as_deref())
        .map_err(|e| InputError(e.to_string()))?;
    for a in made {
        eprintln!("nsp: {} ({} frames)", a.gif.display(), a.cycles.len());
    }
    Ok(())
}

fn render_density_cmd(
    file: PathBuf,
    frame: i64,
    out: Option<PathBuf>,
    shape: ShapeArg,
    colormap: ColormapArg,
    range: Option<(f32, f32)>,
) -> anyhow::Result<()> {
    regular_input(&file)?;
    use nsp::render::density::{DensityStyle, ValueRange};
    let range = match range {
        None => ValueRange::PerFrame,
        Some((lo, hi)) => ValueRange::Fixed(lo, hi),
    };
    let style = DensityStyle {
        shape: match shape {
            ShapeArg::Circle => nsp::model::NodeShape::Circle,
            ShapeArg::Square => nsp::model::NodeShape::Square,
        },
        colormap: match colormap {
            ColormapArg::Grey => nsp::model::Colormap::Grey,
            ColormapArg::Viridis => nsp::model::Colormap::Viridis,
        },
        range,
        label: None,
        cell: None,
    };
    let out = out.unwrap_or_else(|| file.with_extension("png"));
    nsp::draw::density_from_recording(&file, frame, &style, &out).map_err(InputError)?;
    eprintln!("nsp: {}", out.display());
    Ok(())
}

/// Refuses an input that is not a regular file (a FIFO would block the
/// read, a device never end).
fn regular_input(file: &std::path::Path) -> Result<(), InputError> {
    match std::fs::metadata(file) {
        Ok(m) if !m.is_file() => Err(InputError(format!(
            "{}: not a regular file",
            file.display()
        ))),
        _ => Ok(()),
    }
}

/// A run stopped by a signal: its exit code (128 + signal), no error line.
#[derive(Debug, thiserror::Error)]
#[error("stopped")]
struct Stopped(u8);

/// A fault in what the user gave us: exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct InputError(String);

fn run_cmd(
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

fn live_cmd(a: LiveArgs) -> anyhow::Result<()> {
    let opts = nsp::live::LiveOptions {
        model: a.model,
        seed: a.seed,
        backend: a.backend.into(),
        listen: a.listen.unwrap_or(std::net::Ipv4Addr::LOCALHOST.into()),
        port: a.port,
        out: a.out.unwrap_or_else(|| PathBuf::from("nsp-live")),
        paused: a.paused,
    };
    let live = nsp::live::start(&opts).map_err(|e| {
        if e.is_input() {
            anyhow::Error::from(InputError(e.to_string()))
        } else {
            anyhow::Error::from(e)
        }
    })?;
    // The first line is the URL (scripts and tests read it).
    println!("{}", live.url);
    if let Some(t) = &live.token {
        println!("token: {t}");
    }
    use std::io::Write;
    std::io::stdout().flush()?;
    live.serve();
    Ok(())
}

fn view_cmd(dir: PathBuf) -> anyhow::Result<()> {
    match nsp::live::view::write(&dir) {
        Ok(path) => {
            println!("{}", path.display());
            Ok(())
        }
        Err(e) if e.is_input() => Err(InputError(e.to_string()).into()),
        Err(e) => Err(e.into()),
    }
}

fn model_dump_cmd(model: Option<PathBuf>) -> anyhow::Result<()> {
    let m = nsp::model::Model::load(model.as_deref()).map_err(|e| InputError(e.to_string()))?;
    println!("{}", serde_json::to_string_pretty(&m.resolved())?);
    Ok(())
}

fn inspect_cmd(
    model: Option<PathBuf>,
    seed: Option<u64>,
    batch: Option<u64>,
    json: bool,
) -> anyhow::Result<()> {
    let mut m = nsp::model::Model::load(model.as_deref()).map_err(|e| InputError(e.to_string()))?;
    if let Some(s) = seed {
        m.seed = s;
    }
    // Growth refuses some valid-looking models (too many candidates); that
    // is the model's fault, with its JSON path.
    nsp::resources::check_fits(&m, None).map_err(|e| InputError(e.to_string()))?;
    let net = nsp::growth::grow(&m).map_err(|e| InputError(e.to_string()))?;
    if json {
        let mut v = nsp::inspect::describe_json(&m, &net);
        if let Some(b) = batch {
            v["batch"] = nsp::inspect::batch_json(&net, b as usize);
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", nsp::inspect::describe(&m, &net));
        if let Some(b) = batch {
            print!("{}", nsp::inspect::describe_batch(&net, b as usize));
        }
    }
    Ok(())
}

/// A sweep error as the CLI reports it: input faults exit 2.
fn sweep_err(e: nsp::sweep::SweepError) -> anyhow::Error {
    if e.is_input() {
        InputError(e.to_string()).into()
    } else {
        e.into()
    }
}

fn sweep_cmd(a: SweepArgs) -> anyhow::Result<()> {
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
        std::fs::create_dir_all(&out)?;
        let out_abs = std::fs::canonicalize(&out)?;
        let backend = match a.backend {
            BackendArg::Auto => "auto",
            BackendArg::Gpu => "gpu",
            BackendArg::Cpu => "cpu",
        };
        let text = nsp::sweep::slurm::script(&exe, &spec_abs, &out_abs, tasks, backend);
        let file = out.join("sweep.sbatch");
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

fn main() -> ExitCode {
    let cli = match Cli::try_parse_from(join_range_pair(std::env::args_os().collect())) {
        Ok(cli) => cli,
        Err(e) if !e.use_stderr() => e.exit(), // --help, --version: exit 0
        Err(e) => {
            eprintln!("error: {}", one_line(&clap_message(&e)));
            return ExitCode::from(2);
        }
    };
    let result = match cli.command {
        None => run_cmd(None, None, None, JobArgs::default()),
        Some(Command::Run(a)) => run_cmd(a.model, a.seed, None, a.job),
        Some(Command::Resume { checkpoint, job }) => run_cmd(None, None, Some(checkpoint), job),
        Some(Command::Inspect {
            model,
            seed,
            batch,
            json,
        }) => inspect_cmd(model, seed, batch, json),
        Some(Command::Model(ModelCommand::Dump { model })) => model_dump_cmd(model),
        Some(Command::Sweep(a)) => sweep_cmd(a),
        Some(Command::Live(a)) => live_cmd(a),
        Some(Command::View { dir }) => view_cmd(dir),
        Some(Command::Experiment {
            name,
            out,
            backend,
            quick,
            seed,
            seeds,
            force,
            quiet,
            calibration,
        }) => experiment_cmd(
            name,
            out,
            backend,
            ExperimentFlags {
                quick,
                seeds: (seed, seeds),
                force,
                quiet,
                calibration,
            },
        ),
        Some(Command::Bench {
            models,
            engines,
            cycles,
            warmup,
            json,
            profile,
            batch,
        }) => bench_cmd(models, engines, cycles, warmup, json, profile, batch),
        Some(Command::Render(RenderCommand::Weights {
            file,
            out,
            animate: true,
            class,
            ..
        })) => render_weights_animate_cmd(file, out, class),
        Some(Command::Render(RenderCommand::Weights {
            file,
            out,
            source,
            sink,
            ..
        })) => render_weights_cmd(file, out, source, sink),
        Some(Command::Render(RenderCommand::Density {
            file,
            frame,
            out,
            shape,
            colormap,
            range,
        })) => render_density_cmd(file, frame, out, shape, colormap, range),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if let Some(Stopped(code)) = e.downcast_ref::<Stopped>() {
                return ExitCode::from(*code);
            }
            eprintln!("error: {}", one_line(&error_chain(&e)));
            if e.downcast_ref::<InputError>().is_some() {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}

/// An error and its causes joined by ": ", each cause only if the
/// message so far does not already say it (our errors name their source).
fn error_chain(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if !line.contains(&text) {
            if !line.is_empty() {
                line.push_str(": ");
            }
            line.push_str(&text);
        }
    }
    line
}

/// A clap error as one line: its message, tips and usage joined, without
/// clap's "error: " prefix and "For more information" footer.
fn clap_message(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let usage = text
        .lines()
        .find_map(|l| l.trim().strip_prefix("Usage: "))
        .map(|u| format!("usage: {u}"));
    if e.kind() == clap::error::ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand {
        // clap would print the whole help here.
        return match usage {
            Some(u) => format!("a subcommand is required; {u}"),
            None => "a subcommand is required".into(),
        };
    }
    let mut line = String::new();
    for l in text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with("For more information"))
    {
        let l = l.strip_prefix("error: ").unwrap_or(l);
        let l = l
            .strip_prefix("Usage: ")
            .map_or(l.to_string(), |u| format!("usage: {u}"));
        if !line.is_empty() {
            line.push_str(if line.ends_with(':') { " " } else { "; " });
        }
        line.push_str(&l);
    }
    line
}

/// Error text as one terminal line: control characters (a newline in a key
/// of a hostile model file, an escape sequence) are shown escaped.
fn one_line(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_default().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}
