//! Running a sweep's shard: the output directory (fresh, resumed or
//! replaced), the runs grouped by topology and spread over the cores, one
//! row and one manifest per finished run, the table rewritten whole after
//! each so a killed shard resumes from its finished rows.

use super::batch;
use super::measures::Measures;
use super::points::{self, Point};
use super::spec::Checked;
use super::table::{self, Columns, Row};
use super::{Shard, SweepError, SweepOptions, SweepSummary};
use crate::engine::{self, Backend};
use crate::model::Model;
use crate::network::Network;
use crate::record::lock::OutputLock;
use crate::record::outdir;
use crate::record::recorder::Recorder;
use crate::run::RunError;
use crate::simulation::{Observer, Simulation};
use rayon::prelude::*;
use serde_json::{json, Value};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

/// The file that says which sweep and shard a directory holds.
pub const SWEEP_FILE: &str = "sweep.json";
pub const RESULTS_CSV: &str = "results.csv";
pub const RESULTS_PARQUET: &str = "results.parquet";
pub const RUNS: &str = "runs";

/// The columns of a checked spec's table.
pub fn columns(c: &Checked) -> Columns {
    Columns {
        params: c.params.iter().map(|(p, _)| p.clone()).collect(),
        measures: c.measures.iter().map(|(m, _)| m.name.clone()).collect(),
    }
}

/// The model of one run: the base with the point's values, its seed and
/// the sweep's cycles. A `seed` parameter wins over the seed list.
pub fn model_of(c: &Checked, p: &Point) -> Result<Model, SweepError> {
    let mut m = c.base.clone();
    m.seed = p.seed;
    for ((path, _), v) in c.params.iter().zip(&p.values) {
        m = m.with_path(path, v.clone()).map_err(|e| SweepError::Spec {
            path: format!("parameters.{path}"),
            message: format!("value {v}: {}: {}", e.path, e.message),
        })?;
    }
    m.cycles = c.cycles;
    Ok(m)
}

/// What `sweep.json` holds: the spec as checked and the shard.
fn identity(c: &Checked, shard: Shard) -> Value {
    json!({"nsp_version": env!("CARGO_PKG_VERSION"), "spec": c.spec, "shard": shard, "runs": points::points(c).len()})
}

/// Makes `out` ready: a fresh directory, the same sweep's earlier output
/// (resumed), or, with `force`, an earlier sweep's output cleared. Returns
/// the rows already done.
fn prepare_out(
    c: &Checked,
    opts: &SweepOptions,
    cols: &Columns,
) -> Result<Vec<table::ReadRow>, SweepError> {
    let out = &opts.out;
    let id = identity(c, opts.shard);
    let sweep_file = out.join(SWEEP_FILE);
    let earlier = nsp_sweep_file(out);
    if earlier.is_some() {
        foreign_manifest(out)?;
    }
    let same = |e: &Value| same_spec(&e["spec"], &id["spec"]) && e.get("shard") == id.get("shard");
    match earlier {
        Some(e) if same(&e) && !opts.force => {
            let csv = out.join(RESULTS_CSV);
            return if csv.exists() { table::read_csv(&csv, cols) } else { Ok(Vec::new()) };
        }
        Some(_) if opts.force => clear(out)?,
        Some(_) => {
            return Err(SweepError::Input(format!(
                "{} holds another sweep or shard (its {SWEEP_FILE} differs); use --force to replace it, or choose another --out",
                out.display()
            )))
        }
        None if outdir::is_non_empty(out) => return Err(outdir::OutDirError::NotEmpty(out.clone()).into()),
        None => {}
    }
    let text = serde_json::to_string_pretty(&id).expect("json");
    outdir::write_whole(&sweep_file, text.as_bytes())?;
    Ok(Vec::new())
}

/// Refuses a `manifest.json` nsp did not write in a sweep's folder: the
/// sweep would write its own over it.
pub(super) fn foreign_manifest(dir: &Path) -> Result<(), SweepError> {
    let m = dir.join(outdir::MANIFEST);
    if m.symlink_metadata().is_ok() && !outdir::is_nsp_manifest(dir) {
        return Err(SweepError::Input(format!(
            "{} is not nsp's (no nsp_version) and a sweep writes its own manifest.json there: \
             move it out first, or choose another --out",
            m.display()
        )));
    }
    Ok(())
}

/// Whether two specs (as `sweep.json` keeps them) are one sweep: equal, or
/// equal but for a `model` path that names the same file (an earlier nsp
/// kept a spec's relative model path as it was; Python makes it absolute
/// its own way).
pub(super) fn same_spec(a: &Value, b: &Value) -> bool {
    if a == b {
        return true;
    }
    let file = |v: &Value| {
        v.get("model")
            .and_then(Value::as_str)
            .and_then(|m| std::fs::canonicalize(m).ok())
    };
    let without = |v: &Value| {
        let mut v = v.clone();
        if let Some(o) = v.as_object_mut() {
            o.remove("model");
        }
        v
    };
    matches!((file(a), file(b)), (Some(x), Some(y)) if x == y) && without(a) == without(b)
}

/// `dir/sweep.json` when nsp wrote it: a regular file (not a FIFO, not
/// larger than a manifest may be) holding an object with `nsp_version`,
/// `spec` and `shard`. A user's spec that happens to be named `sweep.json`
/// is not, so `--force` never takes its folder for a sweep's.
pub(super) fn nsp_sweep_file(dir: &Path) -> Option<Value> {
    let path = dir.join(SWEEP_FILE);
    let meta = std::fs::symlink_metadata(&path).ok()?;
    if !meta.is_file() || meta.len() > crate::record::manifest::MAX_BYTES {
        return None;
    }
    let v: Value = serde_json::from_slice(&std::fs::read(&path).ok()?).ok()?;
    let ours = v.get("nsp_version").is_some_and(Value::is_string)
        && v.get("spec").is_some()
        && v.get("shard").is_some();
    ours.then_some(v)
}

/// Removes what `nsp sweep` wrote in `dir`, and nothing else: its tables,
/// figures and manifests, and `runs/NNNNNN/` folders that hold only a
/// manifest and recordings. Refuses when a run folder holds anything else.
pub(super) fn clear(dir: &Path) -> Result<(), SweepError> {
    let runs = dir.join(RUNS);
    if let Ok(entries) = std::fs::read_dir(&runs) {
        for e in entries.filter_map(Result::ok) {
            let p = e.path();
            let name = e.file_name().to_string_lossy().to_string();
            let ours = name.len() == 6 && name.bytes().all(|b| b.is_ascii_digit()) && only_ours(&p);
            if !ours {
                return Err(SweepError::Input(format!(
                    "refusing to clear {}: {} is not nsp's; move it out first",
                    dir.display(),
                    p.display()
                )));
            }
        }
        std::fs::remove_dir_all(&runs).map_err(|e| SweepError::io(&runs, e))?;
    }
    // A manifest.json only when it is nsp's (a web app's stays).
    let manifest = outdir::is_nsp_manifest(dir).then_some(outdir::MANIFEST);
    for f in [SWEEP_FILE, RESULTS_CSV, RESULTS_PARQUET]
        .into_iter()
        .chain(manifest)
    {
        let p = dir.join(f);
        if p.is_file() {
            std::fs::remove_file(&p).map_err(|e| SweepError::io(&p, e))?;
        }
    }
    if let Ok(entries) = std::fs::read_dir(dir) {
        for e in entries.filter_map(Result::ok) {
            let n = e.file_name().to_string_lossy().to_string();
            if n.starts_with("figure_") && n.ends_with(".png") {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
    Ok(())
}

/// Whether a run folder holds only `manifest.json` and `record/*.npy`.
fn only_ours(run: &Path) -> bool {
    let Ok(entries) = std::fs::read_dir(run) else {
        return false;
    };
    entries.filter_map(Result::ok).all(|e| {
        let n = e.file_name();
        if n == outdir::MANIFEST && e.path().is_file() {
            return true;
        }
        n == "record"
            && !e.path().is_symlink()
            && std::fs::read_dir(e.path()).is_ok_and(|d| {
                d.filter_map(Result::ok).all(|f| {
                    f.path().is_file() && f.file_name().to_string_lossy().ends_with(".npy")
                })
            })
    })
}

/// Runs `opts.shard` of the sweep into `opts.out`.
pub fn run(c: Checked, opts: &SweepOptions) -> Result<SweepSummary, SweepError> {
    let t0 = Instant::now();
    let cols = columns(&c);
    let mine = points::shard(points::points(&c), opts.shard.index, opts.shard.count);
    // Every run's model is built before anything is written: a value the
    // model refuses leaves no sweep folder behind.
    let models = mine
        .iter()
        .map(|p| model_of(&c, p))
        .collect::<Result<Vec<_>, _>>()?;
    outdir::check(&opts.out, true).or_else(|e| match e {
        // A sweep's folder is not `nsp run` output; prepare_out decides.
        outdir::OutDirError::NotNspOutput(_) | outdir::OutDirError::NotEmpty(_) => Ok(()),
        e => Err(e),
    })?;
    let _lock = OutputLock::acquire(&opts.out)?;
    let done = prepare_out(&c, opts, &cols)?;
    let by_key: HashMap<String, &Point> = mine
        .iter()
        .map(|p| (table::run_key(&p.values, p.seed), p))
        .collect();
    let mut rows: BTreeMap<usize, Row> = BTreeMap::new();
    for r in done {
        if let Some(p) = by_key.get(&r.key) {
            rows.insert(
                p.index,
                Row {
                    index: p.index,
                    values: p.values.clone(),
                    seed: p.seed,
                    measures: r.measures,
                    status: r.status,
                    seconds: r.seconds,
                },
            );
        }
    }
    let resumed = rows.len();
    write_manifest(&opts.out, &c, opts.shard, "running")?;
    let (todo, models): (Vec<&Point>, Vec<Model>) = mine
        .iter()
        .zip(models)
        .filter(|(p, _)| !rows.contains_key(&p.index))
        .unzip();
    let table = Mutex::new(rows);
    let (growths, engine) = run_points(&c, &todo, models, opts, &cols, &table)?;
    let rows: Vec<Row> = table
        .into_inner()
        .expect("no panic holds the table")
        .into_values()
        .collect();
    let complete = rows.len() == mine.len();
    table::write_parquet(&opts.out.join(RESULTS_PARQUET), &cols, &rows)?;
    outdir::write_whole(
        &opts.out.join(RESULTS_CSV),
        table::to_csv(&cols, &rows).as_bytes(),
    )?;
    if complete {
        super::figure::draw(&opts.out, &c, &cols, &rows)?;
    }
    write_manifest(
        &opts.out,
        &c,
        opts.shard,
        if complete { "completed" } else { "interrupted" },
    )?;
    Ok(SweepSummary {
        out: opts.out.clone(),
        runs: mine.len(),
        resumed,
        growths,
        seconds: t0.elapsed().as_secs_f64(),
        engine,
        complete,
    })
}

pub(super) fn write_manifest(
    out: &Path,
    c: &Checked,
    shard: Shard,
    status: &str,
) -> Result<(), SweepError> {
    let m = json!({"nsp_version": env!("CARGO_PKG_VERSION"), "sweep": c.spec, "shard": shard, "status": status});
    Ok(outdir::write_whole(
        &out.join(outdir::MANIFEST),
        m.to_string().as_bytes(),
    )?)
}

/// Grows each topology once and runs its instances: on the CPU spread over
/// rayon's threads, one whole run per task; on a GPU as batches in one
/// engine ([`run_gpu_batches`]); `models[k]` is `todo[k]`'s. Returns the
/// growths done and the first engine note.
fn run_points(
    c: &Checked,
    todo: &[&Point],
    models: Vec<Model>,
    opts: &SweepOptions,
    cols: &Columns,
    table: &Mutex<BTreeMap<usize, Row>>,
) -> Result<(usize, String), SweepError> {
    let mut groups: BTreeMap<String, Vec<usize>> = BTreeMap::new();
    for (k, m) in models.iter().enumerate() {
        groups.entry(batch::topology_key(m)).or_default().push(k);
    }
    let on_cpu = match opts.backend {
        Backend::Cpu => true,
        Backend::Gpu => false,
        // What `nsp run` would pick.
        Backend::Auto => engine::gpu::request_adapter().map_or(true, |(a, _)| {
            a.get_info().device_type == wgpu::DeviceType::Cpu
                && std::env::var_os("NSP_AUTO_SOFTWARE").is_none()
        }),
    };
    let backend = if on_cpu { Backend::Cpu } else { opts.backend };
    let grown: Vec<(Network, &Vec<usize>)> = groups
        .values()
        .map(|ks| {
            crate::resources::check_fits(&models[ks[0]], None)
                .map_err(|e| SweepError::Input(e.to_string()))?;
            Ok((batch::grow(&models[ks[0]])?, ks))
        })
        .collect::<Result<_, SweepError>>()?;
    let jobs: Vec<(&Network, usize)> = grown
        .iter()
        .flat_map(|(n, ks)| ks.iter().map(move |&k| (n, k)))
        .collect();
    let note = Mutex::new(String::new());
    let finish = |row: Option<(Row, String)>| -> Result<(), SweepError> {
        let Some((row, engine_note)) = row else {
            return Ok(());
        };
        let mut n = note.lock().expect("note");
        if n.is_empty() {
            *n = engine_note;
        }
        drop(n);
        finish_row(opts, cols, table, row)
    };
    let stopped = || opts.stop.as_ref().is_some_and(|s| s.is_raised());
    let one = |&(net, k): &(&Network, usize)| -> Result<(), SweepError> {
        if stopped() {
            return Ok(());
        }
        let net = batch::instance(net, &models[k]);
        let shape = c.spec.record.as_ref().map(|_| net.without_weights());
        let (engine, note) = if backend == Backend::Cpu {
            let e = batch::cpu_engine(net)?;
            let note = format!("engine: cpu ({}, one instance per thread)", e.device_name());
            (e, note)
        } else {
            engine::select(backend, net)?
        };
        let run = Run {
            c,
            p: todo[k],
            model: &models[k],
            shape,
        };
        finish(run_one(run, engine, note, &opts.out, opts.stop.as_ref())?)
    };
    if on_cpu {
        jobs.par_iter().with_max_len(1).try_for_each(one)?;
    } else {
        for (net, ks) in &grown {
            let runs: Vec<Run> = ks
                .iter()
                .map(|&k| Run {
                    c,
                    p: todo[k],
                    model: &models[k],
                    shape: c.spec.record.as_ref().map(|_| net.without_weights()),
                })
                .collect();
            run_gpu_batches(net, runs, opts, &finish)?;
        }
    }
    Ok((grown.len(), note.into_inner().expect("note")))
}

/// Instances a GPU batch holds at most (the mark is B = 256).
pub const MAX_GPU_BATCH: usize = 256;

/// Runs one topology's instances on the GPU, grouped by what decides the
/// dispatches ([`engine::gpu::batch::dispatch_key`]: schedules and
/// switches) in batches of at most [`MAX_GPU_BATCH`]. Each batch is one
/// engine; each of its instances runs on the one run loop
/// (`Simulation::run_until` in [`run_one`], with its own world, clamps and
/// observers) on a thread of its own, through its
/// [`engine::gpu::batch::GpuInstance`] handle: the handles' `run` calls
/// meet in lockstep, so the batch runs every stretch for all instances in
/// one dispatch per stage, and no second cycle loop exists.
fn run_gpu_batches(
    grown: &Network,
    runs: Vec<Run<'_>>,
    opts: &SweepOptions,
    finish: &(dyn Fn(Option<(Row, String)>) -> Result<(), SweepError> + Sync),
) -> Result<(), SweepError> {
    use engine::gpu::batch::{dispatch_key, GpuBatch};
    let mut groups: BTreeMap<String, Vec<(Run, Network)>> = BTreeMap::new();
    for r in runs {
        let net = batch::instance(grown, r.model);
        groups.entry(dispatch_key(&net)).or_default().push((r, net));
    }
    for group in groups.into_values() {
        let mut group = group.into_iter().peekable();
        while group.peek().is_some() {
            if opts.stop.as_ref().is_some_and(|s| s.is_raised()) {
                return Ok(());
            }
            let (runs, nets): (Vec<Run>, Vec<Network>) = group.by_ref().take(MAX_GPU_BATCH).unzip();
            let b = nets.len();
            let gpu = GpuBatch::new(nets, engine::gpu::GpuOptions::default())?;
            let note = format!("engine: gpu ({}, batch of {b})", gpu.device_name());
            let results: Vec<Result<(), SweepError>> = std::thread::scope(|scope| {
                let threads: Vec<_> = runs
                    .into_iter()
                    .zip(gpu.instances())
                    .map(|(run, handle)| {
                        let note = note.clone();
                        scope.spawn(move || {
                            let row = run_one(
                                run,
                                Box::new(handle),
                                note,
                                &opts.out,
                                opts.stop.as_ref(),
                            )?;
                            finish(row)
                        })
                    })
                    .collect();
                threads
                    .into_iter()
                    .map(|t| {
                        t.join().unwrap_or_else(|_| {
                            Err(SweepError::Io("a batch instance's thread panicked".into()))
                        })
                    })
                    .collect()
            });
            results
                .into_iter()
                .collect::<Result<Vec<()>, SweepError>>()?;
        }
    }
    Ok(())
}

/// One run's inputs: the checked spec, its point and model, and (when the
/// spec records) the network's shape for the recorder.
struct Run<'a> {
    c: &'a Checked,
    p: &'a Point,
    model: &'a Model,
    shape: Option<Network>,
}

/// Adds a finished row and rewrites the table whole (temp + rename), so a
/// kill at any moment leaves the rows finished so far.
fn finish_row(
    opts: &SweepOptions,
    cols: &Columns,
    table: &Mutex<BTreeMap<usize, Row>>,
    row: Row,
) -> Result<(), SweepError> {
    let mut t = table.lock().expect("no panic holds the table");
    t.insert(row.index, row);
    let rows: Vec<Row> = t.values().cloned().collect();
    outdir::write_whole(
        &opts.out.join(RESULTS_CSV),
        table::to_csv(cols, &rows).as_bytes(),
    )?;
    Ok(())
}

/// One run on the one run loop: the measures (and the recorder, when the
/// spec records) as observers. A run whose state turns NaN or infinite is
/// a row with status `non_finite` (its measures as they came out).
fn run_one(
    run: Run<'_>,
    engine: Box<dyn engine::Engine>,
    note: String,
    out: &Path,
    stop: Option<&crate::interrupt::StopFlag>,
) -> Result<Option<(Row, String)>, SweepError> {
    let Run { c, p, model, shape } = run;
    let t0 = Instant::now();
    let mut measures = Measures::new(c.measures.iter().map(|(_, t)| t.in_model(model)).collect());
    let run_dir = out.join(RUNS).join(format!("{:06}", p.index));
    let mut sim = Simulation::new(model, engine);
    let mut recorder = match &c.spec.record {
        Some(r) => {
            let items = crate::model::parse_record_spec(model, r, "record").map_err(|e| {
                SweepError::Spec {
                    path: e.path,
                    message: e.message,
                }
            })?;
            let net = shape.as_ref().expect("made when recording");
            Some(
                Recorder::create(
                    &run_dir.join("record"),
                    net,
                    &sim.world,
                    &items,
                    crate::schedule::Schedule::new(0, 1, None),
                )
                .map_err(|e| SweepError::Io(e.to_string()))?,
            )
        }
        None => None,
    };
    let result = {
        let mut obs: Vec<&mut dyn Observer<Error = RunError>> = vec![&mut measures];
        if let Some(r) = recorder.as_mut() {
            obs.push(r);
        }
        sim.run_until(c.cycles, &mut obs, |_| !stop.is_some_and(|s| s.is_raised()))
    };
    if let Some(r) = recorder.as_mut() {
        r.flush().map_err(|e| SweepError::Io(e.to_string()))?;
    }
    if matches!(result, Ok(false)) {
        // Stopped part-way: no row, so a rerun runs it again.
        return Ok(None);
    }
    let status = match (&result, measures.non_finite) {
        (Err(RunError::Engine(engine::EngineError::NonFinite(_))), _) | (Ok(_), Some(_)) => {
            "non_finite".to_string()
        }
        (Ok(_), None) => "ok".to_string(),
        (Err(e), _) => return Err(SweepError::Io(format!("run {}: {e}", p.index))),
    };
    let row = Row {
        index: p.index,
        values: p.values.clone(),
        seed: model.seed,
        measures: measures.values(),
        status,
        seconds: t0.elapsed().as_secs_f64(),
    };
    let manifest = json!({
        "nsp_version": env!("CARGO_PKG_VERSION"),
        "sweep_run": p.index,
        "parameters": c.params.iter().map(|(k, _)| k.clone()).zip(p.values.iter().cloned()).collect::<serde_json::Map<_, _>>(),
        "seed": model.seed,
        "cycles": c.cycles,
        "engine": note,
        "status": row.status,
        "measures": c.measures.iter().map(|(m, _)| m.name.clone()).zip(row.measures.iter().map(|v| json!(v))).collect::<serde_json::Map<_, _>>(),
        "seconds": row.seconds,
        "model": model.resolved(),
    });
    outdir::write_whole(
        &run_dir.join(outdir::MANIFEST),
        serde_json::to_string_pretty(&manifest)
            .expect("json")
            .as_bytes(),
    )?;
    Ok(Some((row, note)))
}
