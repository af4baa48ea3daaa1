//! `nsp run`: grow a model, simulate it closed-loop on an engine, and write
//! the output directory (formats.md).

use crate::engine::{self, Backend, Engine};
use crate::growth;
use crate::model::{parse_record_spec, Model, ModelError};
use crate::network::Network;
use crate::record::outdir::{self, OutDirError};
use crate::record::recorder::{RecordError, Recorder};
use crate::schedule::Schedule;
use crate::simulation::Simulation;
use serde_json::json;
use std::path::{Path, PathBuf};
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
    /// Continue from this checkpoint instead of starting a model at cycle 0.
    pub resume: Option<PathBuf>,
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
            resume: None,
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
        matches!(
            self,
            RunError::Input(_)
                | RunError::OutDir(OutDirError::NotEmpty(_))
                | RunError::Growth(growth::GrowthError::Invalid { .. })
                | RunError::Checkpoint(C::Invalid { .. } | C::Model(_) | C::Io { .. })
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
    // A resumed run finishes the original run unless told otherwise.
    let cycles = opts.cycles.unwrap_or(model.cycles.saturating_sub(start));
    if resume.is_none() {
        model.cycles = cycles;
    }
    if opts.checkpoint_every == Some(0) {
        return Err(ModelError::new("--checkpoint-every", "must be at least 1 (got 0)").into());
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
    let out = opts
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(DEFAULT_OUT));
    // `--out` at (or under) something that is not a directory is bad input.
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
    outdir::check(&out, opts.force || opts.out.is_none())?;
    Ok(Prepared {
        model,
        resume,
        start,
        cycles,
        record,
        record_schedule,
        out,
    })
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
        .map_err(|e| RunError::Output(format!("{}: {e}", path.display())))?;
    }
    Ok(())
}

/// How often the state is scanned for NaN and infinity.
const GUARD_EVERY: u64 = 16;

/// Runs a whole job: grow, simulate, record, draw, write the manifest.
pub fn run(opts: &RunOptions) -> Result<RunSummary, RunError> {
    let Prepared {
        model,
        resume,
        start,
        cycles,
        record,
        record_schedule,
        out,
    } = prepare(opts)?;

    crate::resources::check_fits(&model, None)?;
    let t0 = Instant::now();
    let net = growth::grow(&model)?;
    let growth_s = t0.elapsed().as_secs_f64();
    if let Some((path, ck)) = &resume {
        crate::record::checkpoint::check_fits(ck, &net, path)?;
    }

    let (mut engine, note) = engine::select(opts.backend, net.clone())?;
    if !opts.quiet {
        eprintln!("nsp: {note}");
    }
    let kind = engine.kind().to_string();
    let device = engine.device_name();
    if let Some((_, ck)) = &resume {
        engine.set_state(&ck.state)?;
    }

    outdir::prepare(&out)?;
    let mut sim = Simulation::new(&model, engine);
    sim.cycle = start;
    if let Some((path, ck)) = &resume {
        sim.world.try_set_state(&ck.world).map_err(|e| {
            crate::record::checkpoint::CheckpointError::Invalid {
                path: path.clone(),
                message: e.to_string(),
            }
        })?;
    }
    write_weights(&out.join("links/initial"), &net, sim.engine.as_mut())?;
    let mut recorder = if record.is_empty() {
        None
    } else {
        Some(Recorder::create(
            &out.join("record"),
            &net,
            &sim.world,
            &record,
            record_schedule,
        )?)
    };
    let mut drawer = if opts.no_frames {
        None
    } else {
        crate::draw::weight_figures(&out.join("figures"), &net, sim.engine.as_mut(), "initial")?;
        Some(crate::draw::FrameDrawer::new(&model, &net, &out))
    };

    let progress = crate::progress::Progress::new(cycles, opts.quiet);
    let t1 = Instant::now();
    let end = start + cycles;
    let mut fault = None;
    let guard_at = |t: u64| (t + 1 - start).is_multiple_of(GUARD_EVERY) || t + 1 == end;
    while sim.cycle < end {
        // The cycles up to the next one something below looks at run in
        // one go (the world permitting): a GPU gets them in one submission.
        let observed = |t: u64| {
            guard_at(t)
                || recorder.as_ref().is_some_and(|r| r.fires(t))
                || drawer.as_ref().is_some_and(|d| d.fires(t))
                || opts
                    .checkpoint_every
                    .is_some_and(|n| (t + 1).is_multiple_of(n))
        };
        sim.advance(end, observed)?;
        let t = sim.cycle - 1;
        if guard_at(t) {
            if let Some(f) = sim.engine.find_non_finite()? {
                fault = Some(f.describe(&net, t));
            }
        }
        if let Some(r) = &mut recorder {
            r.record(t, sim.engine.as_mut(), &sim.world)?;
        }
        if fault.is_some() {
            break;
        }
        if let Some(d) = &mut drawer {
            d.draw(t, sim.engine.as_mut(), &sim.world, &net)?;
        }
        if let Some(n) = opts.checkpoint_every {
            if (t + 1).is_multiple_of(n) {
                let state = sim.engine.state()?;
                crate::record::checkpoint::write(
                    &out.join("checkpoints"),
                    &model,
                    &net,
                    t + 1,
                    &state,
                    &sim.world.state(),
                )?;
            }
        }
        progress.tick(t + 1 - start);
    }
    let simulate_s = t1.elapsed().as_secs_f64();
    progress.finish();
    if let Some(r) = &mut recorder {
        r.flush()?;
    }
    if let Some(f) = fault {
        // What was recorded so far stays on disk, whole.
        return Err(RunError::NonFinite(f));
    }
    write_weights(&out.join("links/final"), &net, sim.engine.as_mut())?;
    let frames = drawer.as_ref().map_or(0, |d| d.frames());
    if let Some(d) = drawer {
        d.finish()?;
        crate::draw::weight_figures(&out.join("figures"), &net, sim.engine.as_mut(), "final")?;
    }

    let manifest = json!({
        "nsp_version": env!("CARGO_PKG_VERSION"),
        "model": model.resolved(),
        "seed": model.seed,
        "backend": opts.backend,
        "engine": kind,
        "adapter": device,
        "start_cycle": start,
        "cycles": cycles,
        "resumed_from": resume.as_ref().map(|(p, _)| p.display().to_string()),
        "timing": {"growth_s": growth_s, "simulate_s": simulate_s, "cycles": cycles},
        "wall_s": t0.elapsed().as_secs_f64(),
        "network": {
            "nodes": net.nodes(),
            "synapses": net.synapses(),
            "learning_synapses": net.learning_synapses(),
            "memory_estimate_bytes": net.memory_estimate(),
            "classes": net.classes.iter().map(|c| json!({
                "name": c.name, "synapses": c.csr.nnz(), "scale": c.scale
            })).collect::<Vec<_>>(),
        },
        "frames": frames,
        "recorded": {
            "frames": recorder.as_ref().map(|r| r.frames()).unwrap_or(0),
            "schedule": record_schedule,
            "items": record.iter().map(|i| format!("{}.{}", net.areas[i.area].name, i.stage)).collect::<Vec<_>>(),
        },
    });
    let text =
        serde_json::to_string_pretty(&manifest).map_err(|e| RunError::Output(e.to_string()))?;
    outdir::write_whole(&out.join("manifest.json"), text.as_bytes())?;
    Ok(RunSummary {
        out,
        engine: kind,
        device,
        cycles,
        growth_s,
        simulate_s,
        synapses: net.synapses(),
    })
}
