//! `nsp run`: grow a model, simulate it closed-loop on an engine, and write
//! the output directory (formats.md), losing nothing on the way: one writer
//! per directory, a manifest from the first moment, consistent recordings
//! after any fault, a clean stop on request (docs/reliability.md).

mod awake;
mod observers;
pub mod resume;
pub mod weights_over_time;

use crate::engine::{self, Backend, Engine};
use crate::growth;
use crate::interrupt::StopFlag;
use crate::model::{parse_record_spec, Model, ModelError};
use crate::network::Network;
use crate::record::lock::OutputLock;
use crate::record::outdir::{self, OutDirError};
use crate::record::recorder::{RecordError, Recorder};
use crate::schedule::Schedule;
use crate::simulation::{Observer, Simulation};
use observers::{Checkpointer, Drawing, Guard, Snapshot};
use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::time::Instant;
use thiserror::Error;

/// Everything `nsp run` can be told.
#[derive(Clone, Debug)]
pub struct RunOptions {
    pub model: Option<PathBuf>,
    pub cycles: Option<u64>,
    pub backend: Backend,
    pub seed: Option<u64>,
    /// `None`: the default `nsp-out/`, which is replaced freely.
    pub out: Option<PathBuf>,
    pub record: Option<String>,
    pub record_every: Option<u64>,
    pub no_frames: bool,
    pub force: bool,
    pub quiet: bool,
    /// Write a checkpoint every N cycles.
    pub checkpoint_every: Option<u64>,
    /// Save the weights of the classes that learn every N cycles, into
    /// `DIR/links/cycle_N/` (see [`weights_over_time`]).
    pub weights_every: Option<u64>,
    /// Continue from this checkpoint instead of starting a model at cycle 0.
    pub resume: Option<PathBuf>,
    /// Raised, the run stops after its current cycle and ends cleanly.
    pub stop: Option<StopFlag>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            model: None,
            cycles: None,
            backend: Backend::Auto,
            seed: None,
            out: None,
            record: None,
            record_every: None,
            no_frames: false,
            force: false,
            quiet: false,
            checkpoint_every: None,
            weights_every: None,
            resume: None,
            stop: None,
        }
    }
}

/// What a finished run reports.
#[derive(Clone, Debug)]
pub struct RunSummary {
    pub out: PathBuf,
    pub engine: String,
    pub device: String,
    pub cycles: u64,
    pub growth_s: f64,
    pub simulate_s: f64,
    pub synapses: usize,
    /// Set when a stop request ended the run early: the signal, if one asked.
    pub interrupted: Option<Interrupted>,
}

/// How a run that was asked to stop ended.
#[derive(Clone, Debug)]
pub struct Interrupted {
    pub signal: Option<i32>,
    /// The last cycle run.
    pub last_cycle: Option<u64>,
    /// The checkpoint written at the stop, to resume from.
    pub checkpoint: Option<PathBuf>,
}

#[derive(Debug, Error)]
pub enum RunError {
    /// Bad input (model or flags): exit code 2.
    #[error(transparent)]
    Input(#[from] ModelError),
    #[error(transparent)]
    OutDir(#[from] OutDirError),
    #[error(transparent)]
    Growth(#[from] growth::GrowthError),
    #[error(transparent)]
    Engine(#[from] engine::EngineError),
    #[error(transparent)]
    Record(#[from] RecordError),
    #[error("{0}")]
    Output(String),
    #[error(transparent)]
    Draw(#[from] crate::draw::DrawError),
    #[error(transparent)]
    Checkpoint(#[from] crate::record::checkpoint::CheckpointError),
    /// A NaN or infinity appeared in the state.
    #[error("numeric fault: {0}")]
    NonFinite(String),
}

impl RunError {
    /// Whether the fault is the user's input (exit code 2).
    pub fn is_input(&self) -> bool {
        use crate::record::checkpoint::CheckpointError as C;
        if let RunError::OutDir(e) = self {
            return e.is_input();
        }
        matches!(
            self,
            RunError::Input(_)
                | RunError::Growth(growth::GrowthError::Invalid { .. })
                // Reading a checkpoint reports every fault of its files as
                // Invalid, naming the file; Io is a failed write (exit 1).
                | RunError::Checkpoint(C::Invalid { .. } | C::Model(_))
        )
    }
}

/// The default output directory.
pub const DEFAULT_OUT: &str = "nsp-out";

/// A model with the run's flags applied, checked before anything is written.
pub struct Prepared {
    pub model: Model,
    /// The checkpoint to continue from, if resuming.
    pub resume: Option<(PathBuf, crate::record::checkpoint::Checkpoint)>,
    /// The first cycle to run.
    pub start: u64,
    pub cycles: u64,
    pub record: Vec<crate::model::RecordItem>,
    pub record_schedule: Schedule,
    pub out: PathBuf,
    /// Whether earlier nsp output in `out` is replaced (`--force`, or the
    /// default `nsp-out/` of a fresh run).
    pub replace: bool,
}

/// Loads the model and applies and checks every flag; writes nothing.
pub fn prepare(opts: &RunOptions) -> Result<Prepared, RunError> {
    let (mut model, resume) = match &opts.resume {
        None => (Model::load(opts.model.as_deref())?, None),
        Some(path) => {
            if opts.seed.is_some() {
                return Err(
                    ModelError::new("--seed", "a resumed run keeps its checkpoint's seed").into(),
                );
            }
            let ck = crate::record::checkpoint::read(path)?;
            (ck.model.clone(), Some((path.clone(), ck)))
        }
    };
    if let Some(seed) = opts.seed {
        model.seed = seed;
    }
    let start = resume.as_ref().map_or(0, |(_, ck)| ck.cycle);
    let cycles = cycles_to_run(
        opts,
        &model,
        resume.as_ref().map(|(p, _)| p.as_path()),
        start,
    )?;
    // The model's `cycles` is where this run ends, so that resuming one of
    // its checkpoints finishes it.
    model.cycles = start.checked_add(cycles).ok_or_else(|| {
        ModelError::new(
            "--cycles",
            format!("{cycles} cycles from cycle {start} would end past cycle 2^64 - 1"),
        )
    })?;
    if opts.checkpoint_every == Some(0) {
        return Err(ModelError::new("--checkpoint-every", "must be at least 1 (got 0)").into());
    }
    if opts.weights_every == Some(0) {
        return Err(ModelError::new("--weights-every", "must be at least 1 (got 0)").into());
    }
    let (spec, spec_path) = match &opts.record {
        Some(s) => (s.clone(), "--record"),
        None => (model.record.spec.clone(), "record.spec"),
    };
    let record = parse_record_spec(&model, &spec, spec_path)?;
    let mut record_schedule = model.record.schedule;
    if let Some(every) = opts.record_every {
        if every == 0 {
            return Err(ModelError::new("--record-every", "must be at least 1 (got 0)").into());
        }
        record_schedule = Schedule::new(0, every, None);
    }
    model.record.spec = spec;
    model.record.schedule = record_schedule;
    let out = match (&opts.out, &resume) {
        (Some(out), _) => out.clone(),
        (None, Some((path, ck))) => resume::default_out(path, ck.cycle),
        (None, None) => PathBuf::from(DEFAULT_OUT),
    };
    check_out_path(&out)?;
    if let Some((path, _)) = &resume {
        resume::refuse_out_holding(&out, path)?;
    }
    let replace = opts.force || (opts.out.is_none() && resume.is_none());
    outdir::check(&out, replace)?;
    Ok(Prepared {
        model,
        resume,
        start,
        cycles,
        record,
        record_schedule,
        out,
        replace,
    })
}

/// `--cycles`, or what is left of the run a checkpoint was taken in.
fn cycles_to_run(
    opts: &RunOptions,
    model: &Model,
    resume: Option<&Path>,
    start: u64,
) -> Result<u64, RunError> {
    if let Some(n) = opts.cycles {
        if n == 0 && resume.is_some() {
            return Err(ModelError::new(
                "--cycles",
                "a resume must run at least 1 cycle (got 0); leave --cycles out to finish the original run",
            )
            .into());
        }
        return Ok(n);
    }
    let Some(path) = resume else {
        return Ok(model.cycles);
    };
    match model.cycles.saturating_sub(start) {
        0 => Err(ModelError::new(
            "--cycles",
            format!(
                "{} is at cycle {start}, where its run of {} cycles ended, so nothing is left to \
                 run; give --cycles N to continue for N more cycles",
                path.display(),
                model.cycles
            ),
        )
        .into()),
        left => Ok(left),
    }
}

/// `--out` at (or under) something that is not a directory is bad input.
fn check_out_path(out: &Path) -> Result<(), RunError> {
    if let Some(f) = out.ancestors().find(|a| a.exists()).filter(|a| !a.is_dir()) {
        let message = if f == out {
            format!("{} is a file, not a directory", out.display())
        } else {
            format!(
                "{} is under {}, which is a file",
                out.display(),
                f.display()
            )
        };
        return Err(ModelError::new("--out", message).into());
    }
    Ok(())
}

fn io_out(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |e| RunError::Output(format!("{}: {e}", path.display()))
}

/// Writes every class' weights as SciPy CSR `.npz` files into `dir`.
pub fn write_weights(dir: &Path, net: &Network, engine: &mut dyn Engine) -> Result<(), RunError> {
    std::fs::create_dir_all(dir).map_err(io_out(dir))?;
    for (k, class) in net.classes.iter().enumerate() {
        let w = engine.read_weights(k)?;
        let path = dir.join(format!("{}.npz", class.name));
        crate::record::npz::write_csr_npz(
            &path,
            class.csr.rows,
            class.csr.cols,
            &class.csr.row_ptr,
            &class.csr.col_idx,
            &w,
        )
        // The npz error names the file already.
        .map_err(|e| RunError::Output(e.to_string()))?;
    }
    Ok(())
}

/// The parts of a run its stages share.
struct Job<'a> {
    opts: &'a RunOptions,
    model: &'a Model,
    net: &'a Network,
    out: &'a Path,
    start: u64,
    cycles: u64,
    record: &'a [crate::model::RecordItem],
    record_schedule: Schedule,
    resumed_from: Option<PathBuf>,
    engine: String,
    device: String,
    growth_s: f64,
    t0: Instant,
    /// The cycles whose weights `--weights-every` saved so far.
    weights_saved: RefCell<Vec<u64>>,
    /// The awake fractions of sleeping areas, once the run has them.
    awake:
        RefCell<Option<std::collections::BTreeMap<String, crate::record::manifest::AwakeFraction>>>,
    /// Per plastic class, `[cycle, links]` after each event (set when the
    /// simulation ends).
    link_counts: RefCell<Option<std::collections::BTreeMap<String, Vec<[u64; 2]>>>>,
}

/// Runs a whole job: grow, simulate, record, draw, write the manifest.
///
/// Nothing is written before every input is checked. The output directory
/// is locked for the run's lifetime, marked by a manifest with `"status":
/// "running"` from the start, and ends with a manifest whose `status` is
/// `completed`, `interrupted` or `failed`.
pub fn run(opts: &RunOptions) -> Result<RunSummary, RunError> {
    let Prepared {
        model,
        resume,
        start,
        cycles,
        record,
        record_schedule,
        out,
        replace,
    } = prepare(opts)?;

    crate::resources::check_fits(&model, None)?;
    let t0 = Instant::now();
    let net = growth::grow(&model)?;
    let growth_s = t0.elapsed().as_secs_f64();
    if let Some((path, ck)) = &resume {
        crate::record::checkpoint::check_fits(ck, &net, path)?;
    }
    // The engine takes the weights; the run keeps the areas and the shared
    // topology (no second copy of the links beside the engine).
    let topology = net.without_weights();
    let (mut engine, note) = engine::select(opts.backend, net)?;
    let net = topology;
    if !opts.quiet {
        eprintln!("nsp: {note}");
    }
    if let Some((path, ck)) = &resume {
        restore_engine(engine.as_mut(), &net, ck)?;
        if !opts.quiet {
            eprintln!(
                "nsp: resuming {} at cycle {start} for {cycles} cycles into {} (the run it came from is left as it is)",
                path.display(),
                out.display()
            );
        }
    }
    let mut sim = Simulation::new(&model, engine);
    sim.cycle = start;
    if let Some((path, ck)) = &resume {
        restore_simulation(&mut sim, &net, path, ck)?;
    }

    // One writer: the lock first, then the checks again under it (another
    // run may have filled the directory since `prepare`).
    let _lock = OutputLock::acquire(&out)?;
    outdir::check_held(&out, replace)?;
    // The earlier output stays (set aside) until this run has completed.
    let previous = crate::record::previous::set_aside(&out)?;
    let job = Job {
        opts,
        model: &model,
        net: &net,
        out: &out,
        start,
        cycles,
        record: &record,
        record_schedule,
        resumed_from: resume
            .as_ref()
            .map(|(p, _)| p.canonicalize().unwrap_or_else(|_| p.clone())),
        engine: sim.engine.kind().to_string(),
        device: sim.engine.device_name(),
        growth_s,
        t0,
        weights_saved: RefCell::new(Vec::new()),
        awake: RefCell::new(None),
        link_counts: RefCell::new(None),
    };
    match write_manifest(&job, &Ending::Running)
        .and_then(|()| simulate_and_write_ending(&job, &mut sim))
    {
        Ok(ending @ Ending::Completed(_)) => {
            previous.discard_after_success();
            Ok(job.summary(&ending))
        }
        Ok(ending) => {
            previous.say_kept(true);
            Ok(job.summary(&ending))
        }
        Err(e) => {
            previous.say_kept(false);
            Err(e)
        }
    }
}

/// Simulates the job and writes the manifest of how it ended. Whatever
/// failed, the directory says so; a manifest that cannot be written (a
/// full disk) leaves the "running" one.
fn simulate_and_write_ending(job: &Job, sim: &mut Simulation) -> Result<Ending, RunError> {
    match simulate(job, sim) {
        Ok(ending) => {
            write_manifest(job, &ending)?;
            Ok(ending)
        }
        Err(e) => {
            let _ = write_manifest(job, &Ending::Failed(e.to_string()));
            Err(e)
        }
    }
}

/// A checkpoint's links, state and switches into a new engine: rewired
/// classes first, since the state's weights are laid out by them.
fn restore_engine(
    engine: &mut dyn Engine,
    net: &Network,
    ck: &crate::record::checkpoint::Checkpoint,
) -> Result<(), RunError> {
    for c in &ck.plasticity {
        if let Some(t) = &c.topology {
            let csr = crate::csr::Csr {
                cols: net.classes.get(c.class).map_or(0, |n| n.csr.cols),
                weights: ck.state.weights.get(c.class).cloned().unwrap_or_default(),
                ..t.clone()
            };
            engine.set_class_links(c.class, &csr)?;
        }
    }
    engine.set_state(&ck.state)?;
    ck.switches.apply(engine)?;
    Ok(())
}

/// A checkpoint's plasticity counters and world into the simulation.
fn restore_simulation(
    sim: &mut Simulation,
    net: &Network,
    path: &Path,
    ck: &crate::record::checkpoint::Checkpoint,
) -> Result<(), RunError> {
    if let Some(p) = sim.plasticity.as_mut() {
        p.restore(&ck.plasticity, net)?;
    }
    sim.world.try_set_state(&ck.world).map_err(|e| {
        crate::record::checkpoint::CheckpointError::Invalid {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    })?;
    Ok(())
}

/// How a run ended, for its manifest.
enum Ending {
    Running,
    Completed(Finished),
    Interrupted(Finished, Interrupted),
    Failed(String),
}

/// What a run that ended (completed or stopped) did.
struct Finished {
    cycles_run: u64,
    simulate_s: f64,
    frames: usize,
    recorded: u64,
}

impl Job<'_> {
    fn summary(&self, ending: &Ending) -> RunSummary {
        let (cycles, simulate_s, interrupted) = match ending {
            Ending::Completed(f) => (f.cycles_run, f.simulate_s, None),
            Ending::Interrupted(f, i) => (f.cycles_run, f.simulate_s, Some(i.clone())),
            _ => (0, 0.0, None),
        };
        RunSummary {
            out: self.out.to_path_buf(),
            engine: self.engine.clone(),
            device: self.device.clone(),
            cycles,
            growth_s: self.growth_s,
            simulate_s,
            synapses: self.net.synapses(),
            interrupted,
        }
    }
}

/// The simulation proper, with its observers; on any error the temporary
/// files are removed and the recordings left consistent (their `Drop`).
fn simulate(job: &Job, sim: &mut Simulation) -> Result<Ending, RunError> {
    let result = simulate_observed(job, sim);
    if result.is_err() {
        outdir::remove_temp_files(job.out);
    }
    result
}

fn simulate_observed(job: &Job, sim: &mut Simulation) -> Result<Ending, RunError> {
    let (opts, net, out) = (job.opts, job.net, job.out);
    let (mut recorder, mut drawer) = start_outputs(job, sim)?;
    let end = job.start + job.cycles;
    let snapshot = Rc::new(RefCell::new(Snapshot::take(sim)?));
    let mut guard = Guard::new(net, end, opts.checkpoint_every, Rc::clone(&snapshot));
    let mut checkpointer = Checkpointer {
        dir: out.join("checkpoints"),
        model: job.model,
        net,
        every: opts.checkpoint_every,
        snapshot,
        end,
        last: None,
    };
    let mut weight_saver = opts.weights_every.map(|every| weights_over_time::Saver {
        links: out.join("links"),
        net,
        every,
        end,
        saved: &job.weights_saved,
    });
    let mut awake = awake::Awake::new(net);
    let progress = crate::progress::Progress::new(job.cycles, opts.quiet);
    let t1 = Instant::now();
    let stop = opts.stop.clone().unwrap_or_default();
    let reached = {
        let mut drawing = drawer.as_mut().map(|drawer| Drawing { drawer, net });
        let mut observers: Vec<&mut dyn Observer<Error = RunError>> = Vec::new();
        if let Some(r) = recorder.as_mut() {
            observers.push(r);
        }
        observers.push(&mut guard);
        if let Some(d) = drawing.as_mut() {
            observers.push(d);
        }
        observers.push(&mut checkpointer);
        if let Some(w) = weight_saver.as_mut() {
            observers.push(w);
        }
        if let Some(a) = awake.as_mut() {
            observers.push(a);
        }
        sim.run_until(end, &mut observers, |cycle| {
            progress.tick(cycle - job.start);
            !stop.is_raised()
        })?
    };
    let simulate_s = t1.elapsed().as_secs_f64();
    progress.finish();
    if let Some(r) = &mut recorder {
        r.flush()?;
    }
    let interrupted = if reached {
        None
    } else {
        Some(interruption(&mut checkpointer, sim, &stop)?)
    };
    if let Some(a) = &awake {
        *job.awake.borrow_mut() = Some(a.finish(out)?);
    }
    let frames = drawer.as_ref().map_or(0, |d| d.frames());
    finish_outputs(job, sim, drawer)?;
    let finished = Finished {
        cycles_run: sim.cycle - job.start,
        simulate_s,
        frames,
        recorded: recorder.as_ref().map_or(0, |r| r.frames()),
    };
    Ok(match interrupted {
        None => Ending::Completed(finished),
        Some(i) => Ending::Interrupted(finished, i),
    })
}

/// What a run writes before its first cycle: the initial weights, the
/// recorder and the frame drawer (with the initial weight figures).
fn start_outputs(
    job: &Job,
    sim: &mut Simulation,
) -> Result<(Option<Recorder>, Option<crate::draw::FrameDrawer>), RunError> {
    let (net, out) = (job.net, job.out);
    // A resumed plastic run starts from its checkpoint's links.
    let start_net = sim.network_now(net).into_owned();
    write_weights(&out.join("links/initial"), &start_net, sim.engine.as_mut())?;
    let recorder = if job.record.is_empty() {
        None
    } else {
        Some(Recorder::create(
            &out.join("record"),
            net,
            &sim.world,
            job.record,
            job.record_schedule,
        )?)
    };
    let drawer = if job.opts.no_frames {
        None
    } else {
        crate::draw::weight_figures(
            &out.join("figures"),
            &start_net,
            sim.engine.as_mut(),
            "initial",
        )?;
        Some(crate::draw::FrameDrawer::new(job.model, net, out))
    };
    Ok((recorder, drawer))
}

/// A stopped run: a checkpoint to resume from (unless the last one is of
/// this cycle) and what the stop says.
fn interruption(
    checkpointer: &mut Checkpointer,
    sim: &mut Simulation,
    stop: &StopFlag,
) -> Result<Interrupted, RunError> {
    let current = checkpointer.last.is_some() && checkpointer.snapshot.borrow().cycle == sim.cycle;
    if !current {
        checkpointer.write(sim)?;
    }
    Ok(Interrupted {
        signal: stop.signal(),
        last_cycle: sim.cycle.checked_sub(1),
        checkpoint: checkpointer.last.clone(),
    })
}

/// What a run writes after its last cycle: the link counts of plastic
/// classes (for the manifest), the final weights, the flip-book and the
/// final weight figures.
fn finish_outputs(
    job: &Job,
    sim: &mut Simulation,
    drawer: Option<crate::draw::FrameDrawer>,
) -> Result<(), RunError> {
    let (net, out) = (job.net, job.out);
    // Plasticity may have rewired classes: their final weights are laid out
    // by the links the engine holds now.
    let now = sim.network_now(net).into_owned();
    *job.link_counts.borrow_mut() = sim.plasticity.as_ref().map(|p| {
        p.classes
            .iter()
            .map(|c| (net.classes[c.class].name.clone(), c.link_counts.clone()))
            .collect()
    });
    write_weights(&out.join("links/final"), &now, sim.engine.as_mut())?;
    if let Some(d) = drawer {
        d.finish()?;
        crate::draw::weight_figures(&out.join("figures"), &now, sim.engine.as_mut(), "final")?;
    }
    Ok(())
}

/// Writes `DIR/manifest.json` for a run in the state `ending` says.
fn write_manifest(job: &Job, ending: &Ending) -> Result<(), RunError> {
    use crate::record::manifest::*;
    let net = job.net;
    let status = match ending {
        Ending::Running => Status::Running,
        Ending::Completed(_) => Status::Completed,
        Ending::Interrupted(..) => Status::Interrupted,
        Ending::Failed(_) => Status::Failed,
    };
    let finished = match ending {
        Ending::Completed(f) | Ending::Interrupted(f, _) => Some(f),
        _ => None,
    };
    let stopped = match ending {
        Ending::Interrupted(_, i) => Some(i),
        _ => None,
    };
    let cycles_run = finished.map_or(0, |f| f.cycles_run);
    let manifest = Manifest {
        nsp_version: env!("CARGO_PKG_VERSION").into(),
        status,
        interrupted: stopped.is_some(),
        model: job.model.resolved(),
        seed: job.model.seed,
        backend: job.opts.backend,
        engine: job.engine.clone(),
        adapter: job.device.clone(),
        start_cycle: job.start,
        cycles: cycles_run,
        cycles_planned: job.cycles,
        resumed_from: job.resumed_from.as_ref().map(|p| p.display().to_string()),
        timing: Timing {
            growth_s: job.growth_s,
            simulate_s: finished.map_or(0.0, |f| f.simulate_s),
            cycles: cycles_run,
        },
        wall_s: job.t0.elapsed().as_secs_f64(),
        network: NetworkSummary {
            nodes: net.nodes(),
            synapses: net.synapses(),
            learning_synapses: net.learning_synapses(),
            memory_estimate_bytes: net.memory_estimate(),
            classes: net
                .classes
                .iter()
                .map(|c| ClassSummary {
                    name: c.name.clone(),
                    synapses: c.csr.nnz(),
                    scale: c.scale,
                })
                .collect(),
        },
        frames: finished.map_or(0, |f| f.frames),
        recorded: Recorded {
            frames: finished.map_or(0, |f| f.recorded),
            schedule: job.record_schedule,
            items: job
                .record
                .iter()
                .map(|i| format!("{}.{}", net.areas[i.area].name, i.stage))
                .collect(),
        },
        signal: stopped.and_then(|i| i.signal),
        last_cycle: stopped.and_then(|i| i.last_cycle),
        resume_from: stopped.and_then(|i| i.checkpoint.as_ref().map(|p| p.display().to_string())),
        error: match ending {
            Ending::Failed(message) => Some(message.clone()),
            _ => None,
        },
        weights_over_time: job.opts.weights_every.map(|every| WeightsOverTime {
            every,
            classes: weights_over_time::learning_classes(net)
                .map(|c| c.name.clone())
                .collect(),
            cycles: job.weights_saved.borrow().clone(),
        }),
        awake_fraction: job.awake.borrow().clone(),
        link_counts: job.link_counts.borrow().clone(),
    };
    let text = manifest
        .to_json()
        .map_err(|e| RunError::Output(e.to_string()))?;
    outdir::write_whole(&job.out.join(outdir::MANIFEST), text.as_bytes())?;
    Ok(())
}
