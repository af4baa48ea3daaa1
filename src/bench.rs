//! `nsp bench`: grow, warm up and time models on engines.
//!
//! Per model: grow it (timed), then per engine: build it, put a fixed
//! pattern on the input areas (the world's first input phase where the
//! model has a world, a hashed pattern in [0, 1] elsewhere), run the
//! warm-up cycles, then time `Engine::run(warmup, warmup + cycles)`, the
//! engine's own cycles with no world exchange between them, up to a final
//! small readback so a GPU has finished. `bytes` is what the equations have
//! to move per cycle (see [`traffic`]), the same for every engine, so
//! `gb_per_s / probe_gb_per_s` is the fraction of the memory roofline
//! reached, with `probe_gb_per_s` the copy bandwidth of the memory the
//! engine runs on, measured in the same run: [`copy_probe`] on the host for
//! the CPU engines and a software adapter (a 256 MiB buffer, or
//! `NSP_BENCH_PROBE_MIB`), [`crate::engine::gpu::probe::copy_probe`] (a copy kernel over as
//! much, up to the binding limit) for a hardware GPU. `probe` says which.
//!
//! With `profile`, a row of the multi-core engine also gets a [`Profile`]:
//! the same cycles run again on a fresh engine with its time counters on
//! (so the row's own timing is of the engine without them), split into
//! the pass' parts per area and class, and the time threads wait.

use crate::engine::gpu::{GpuEngine, GpuOptions};
use crate::engine::parallel::{LinkBytes, ParallelEngine, ParallelOptions, Profile};
use crate::engine::{Backend, Engine, EngineError};
use crate::equations;
use crate::growth;
use crate::model::Model;
use crate::network::Network;
use crate::state::Stage;
use crate::world::World;
use rayon::prelude::*;
use std::path::PathBuf;
use std::time::Instant;

/// What `nsp bench` is told.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Model files; empty means the built-in Neurobot II.
    pub models: Vec<PathBuf>,
    pub engines: Vec<Backend>,
    pub cycles: u64,
    pub warmup: u64,
    /// Profile the multi-core engine's rows too (see the module notes).
    pub profile: bool,
    /// How the `cpu` engine is built (kernel, link layout, column width;
    /// none of it changes a result): for A/B measurements.
    pub cpu: ParallelOptions,
}

/// Why `nsp bench` stopped.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A model that cannot be read, validated, fitted or grown: bad input.
    #[error("{0}")]
    Input(String),
    /// An engine fault while timing.
    #[error("{0}")]
    Engine(String),
}

impl BenchError {
    /// Whether the fault is the user's input (exit code 2).
    pub fn is_input(&self) -> bool {
        matches!(self, BenchError::Input(_))
    }
}

/// One row of the table.
#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchRow {
    pub model: String,
    pub engine: String,
    pub adapter: String,
    pub nodes: usize,
    pub synapses: usize,
    pub learning_synapses: usize,
    pub bytes: usize,
    pub growth_s: f64,
    pub s_per_cycle: f64,
    pub synapse_updates_per_s: f64,
    pub gb_per_s: f64,
    pub probe_gb_per_s: f64,
    /// Which memory `probe_gb_per_s` measured: `host` or `device`.
    pub probe: String,
    /// With `--profile`, the multi-core engine's breakdown of the same
    /// cycles (run again with the counters on).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub profile: Option<Profile>,
    /// Seconds one cycle of the model's world takes on the CPU alone (the
    /// input phase, and the arm's move with its path checked when it
    /// fires; see [`world_s_per_cycle`]); 0 without a world.
    pub world_s_per_cycle: f64,
    /// With `--batch B`, the instances run side by side ([`run_batch`]);
    /// `s_per_cycle` is then wall time per instance-cycle.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub batch: Option<usize>,
    /// For a model with sleeping nodes (equations.md section 12), on the
    /// CPU engine: what sleeping saves ([`sleeping_saves`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sleeping: Option<SleepingBench>,
}

/// What sleeping nodes save on a model: the same cycles timed again with
/// every `stable_difference` removed, and the awake fraction of the
/// sleeping areas' nodes over cycles like the timed ones.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SleepingBench {
    /// Mean over the cycles and sleeping areas of the nodes recomputed /
    /// the nodes, in the cycles after the timed ones (cycles the areas do
    /// not fire count 0).
    pub awake_fraction: f64,
    /// s/cycle of the same network with sleeping off.
    pub s_per_cycle_without: f64,
}

/// [`SleepingBench`] of `net` on the CPU engine: `engine` has run the
/// timed cycles; it runs `cycles` more, one by one, for the awake counts.
pub fn sleeping_saves(
    engine: &mut dyn Engine,
    net: &Network,
    inputs: &[(usize, Vec<f32>)],
    warmup: u64,
    cycles: u64,
) -> Result<SleepingBench, EngineError> {
    let sleeping: Vec<usize> = (0..net.areas.len())
        .filter(|&a| net.areas[a].stable_difference.is_some())
        .collect();
    let (mut awake, mut total) = (0usize, 0usize);
    for t in warmup + cycles..warmup + 2 * cycles {
        engine.step(t)?;
        let counts = engine.awake()?;
        for &a in &sleeping {
            awake += counts.get(a).copied().unwrap_or(0);
            total += net.areas[a].nodes();
        }
    }
    let mut full = net.clone();
    for a in &mut full.areas {
        a.stable_difference = None;
    }
    let mut e = build_engine(Backend::Cpu, full, &ParallelOptions::default())?;
    for (a, v) in inputs {
        e.set_output(*a, v)?;
    }
    Ok(SleepingBench {
        awake_fraction: awake as f64 / total.max(1) as f64,
        s_per_cycle_without: time_cycles(e.as_mut(), warmup, cycles)?,
    })
}

/// Bytes and link updates of one cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Traffic {
    pub bytes: usize,
    /// Links whose term enters an input sum plus links learned.
    pub synapse_updates: usize,
}

/// [`traffic_with`] with 4-byte columns and weights (the network's CSR,
/// as the GPU engine reads it).
pub fn traffic(net: &Network, t: u64) -> Traffic {
    traffic_with(net, t, &|_| LinkBytes::CSR)
}

/// Bytes a cycle of the equations has to move through memory at least, and
/// its link updates, at cycle `t`, with `link_bytes(k)` the bytes of one
/// of class `k`'s column indices and weights as the engine reads them (4
/// and 4, or 2 where the multi-core engine keeps 16-bit columns and 0
/// where it multiplies a class by its one shared weight:
/// [`crate::engine::parallel::link_bytes`]):
/// - every class into an area updated at `t`: its columns and weights
///   (`column + weight` bytes a link) and row pointers (4 bytes a row),
///   read once;
/// - every learning class learning at `t`: 4 bytes a link written (and its
///   columns, weights and row pointers read, unless the input pass of the
///   same cycle already counted them: an engine can learn a row while its
///   links are in cache);
/// - every updated node: its previous activation, depression, average and
///   counter read (16 bytes) and its seven stages written (28 bytes);
/// - every source area read at `t`: its outputs, 4 bytes a node, once.
pub fn traffic_with(net: &Network, t: u64, link_bytes: &dyn Fn(usize) -> LinkBytes) -> Traffic {
    let fires: Vec<bool> = net
        .areas
        .iter()
        .map(|a| a.is_neural() && a.schedule.fires(t))
        .collect();
    let mut bytes = 0;
    let mut updates = 0;
    let mut source_read = vec![false; net.areas.len()];
    for (k, c) in net.classes.iter().enumerate() {
        let lb = link_bytes(k);
        let csr_bytes = (lb.column + lb.weight) * c.csr.nnz() + 4 * (c.csr.rows + 1);
        if fires[c.to] {
            bytes += csr_bytes;
            updates += c.csr.nnz();
            source_read[c.from] = true;
        }
        if c.learn.as_ref().is_some_and(|l| l.schedule.fires(t)) {
            bytes += 4 * c.csr.nnz();
            updates += c.csr.nnz();
            if !fires[c.to] {
                bytes += csr_bytes;
                source_read[c.from] = true;
            }
        }
    }
    for (a, area) in net.areas.iter().enumerate() {
        if fires[a] {
            bytes += 44 * area.nodes();
        }
        if source_read[a] {
            bytes += 4 * area.nodes();
        }
    }
    Traffic {
        bytes,
        synapse_updates: updates,
    }
}

/// The mean bytes and link updates a cycle of the timed cycles of `opts`
/// on the multi-core CPU engine (`cpu`, with its sliced copies' 16-bit
/// columns and shared weights) or the GPU engine (the network's CSR).
fn engine_traffic(net: &Network, cpu: bool, opts: &BenchOptions) -> (f64, f64) {
    // Once per class: it looks at every weight.
    let per_class: Vec<LinkBytes> = (0..net.classes.len())
        .map(|k| {
            if cpu {
                crate::engine::parallel::link_bytes_with(net, k, &opts.cpu)
            } else {
                LinkBytes::CSR
            }
        })
        .collect();
    let (from, to) = (opts.warmup, opts.warmup + opts.cycles);
    mean_traffic_with(net, from, to, &|k| per_class[k])
}

/// The mean [`traffic`] over cycles `from..to`.
pub fn mean_traffic(net: &Network, from: u64, to: u64) -> (f64, f64) {
    mean_traffic_with(net, from, to, &|_| LinkBytes::CSR)
}

/// The mean [`traffic_with`] over cycles `from..to`.
pub fn mean_traffic_with(
    net: &Network,
    from: u64,
    to: u64,
    link_bytes: &dyn Fn(usize) -> LinkBytes,
) -> (f64, f64) {
    let n = to.saturating_sub(from).max(1) as f64;
    let (mut b, mut u) = (0.0, 0.0);
    for t in from..to {
        let x = traffic_with(net, t, link_bytes);
        b += x.bytes as f64;
        u += x.synapse_updates as f64;
    }
    (b / n, u / n)
}

/// Copy bandwidth of this machine in GB/s (1e9 bytes): a `mib` MiB buffer
/// copied into another by all of rayon's threads, `reps` times; the best
/// time counts the bytes read plus the bytes written.
pub fn copy_probe(mib: usize, reps: usize) -> f64 {
    let n = (mib << 20) / 8;
    let src: Vec<u64> = (0..n as u64).into_par_iter().collect();
    let mut dst = vec![0u64; n];
    // Touch the destination so page faults are not timed.
    dst.par_chunks_mut(1 << 14).for_each(|c| c.fill(1));
    let mut best = f64::INFINITY;
    for _ in 0..reps.max(1) {
        let t0 = Instant::now();
        dst.par_chunks_mut(1 << 17)
            .zip(src.par_chunks(1 << 17))
            .for_each(|(d, s)| d.copy_from_slice(s));
        best = best.min(t0.elapsed().as_secs_f64());
    }
    std::hint::black_box(&dst);
    2.0 * (n * 8) as f64 / best / 1e9
}

/// The input a benchmark runs with: the world's first input phase where
/// the model has a world, and a fixed hashed pattern in [0, 1] on every
/// other input area.
pub fn bench_inputs(model: &Model, net: &Network) -> Vec<(usize, Vec<f32>)> {
    let mut world = World::new(model);
    let mut out = world.input_phase(0);
    for (a, area) in net.areas.iter().enumerate() {
        if area.is_neural() || out.iter().any(|(i, _)| *i == a) {
            continue;
        }
        let v = (0..area.nodes() as u32)
            .map(|i| equations::hash_uniform(equations::mix32(i ^ equations::mix32(a as u32))))
            .collect();
        out.push((a, v));
    }
    out
}

/// Seconds a cycle of `model`'s world takes, over `cycles` cycles: the
/// input phase (objects, oscillators, the eye) and, when the arm fires, its
/// move with collisions checked along the path. The sender drive swings
/// every joint back and forth (period 50 cycles, joints out of phase), so
/// the arm moves, meets its limits and, in a crowded world, its obstacles.
pub fn world_s_per_cycle(model: &Model, cycles: u64) -> f64 {
    let mut world = World::new(model);
    let joints = world.arm().map_or(0, |a| a.joints());
    let t0 = Instant::now();
    for t in 0..cycles {
        std::hint::black_box(world.input_phase(t));
        if world.arm_fires(t) {
            let drive: Vec<f32> = (0..joints)
                .flat_map(|j| {
                    let phase = std::f32::consts::TAU * (t % 50) as f32 / 50.0 + j as f32;
                    let ag = 0.5 + 0.5 * phase.sin();
                    [ag, 1.0 - ag]
                })
                .collect();
            std::hint::black_box(world.output_effect(&drive));
        }
    }
    t0.elapsed().as_secs_f64() / cycles.max(1) as f64
}

/// Builds the engine a row asks for: `cpu` is the multi-core engine,
/// `gpu` the wgpu engine, `auto` what `nsp run` would choose.
pub fn build_engine(
    backend: Backend,
    net: Network,
    cpu: &ParallelOptions,
) -> Result<Box<dyn Engine>, EngineError> {
    match backend {
        Backend::Cpu => Ok(Box::new(ParallelEngine::try_new(net, *cpu)?)),
        Backend::Gpu => Ok(Box::new(GpuEngine::new(net, GpuOptions::default())?)),
        Backend::Auto => crate::engine::select(Backend::Auto, net).map(|(e, _)| e),
    }
}

/// The engine of a row, the copy bandwidth of the memory it runs on and
/// which probe measured it: the device's for the GPU engine on a hardware
/// adapter, the host's (`host`, measured once per run) otherwise, and also
/// where the device probe fails (say, no room for its buffers beside the
/// model), with a note.
fn engine_and_probe(
    backend: Backend,
    net: &Network,
    host: f64,
    mib: u64,
    cpu: &ParallelOptions,
) -> Result<(Box<dyn Engine>, f64, &'static str), EngineError> {
    if backend == Backend::Gpu {
        let mut g = GpuEngine::new(net.clone(), GpuOptions::default())?;
        if g.is_software() {
            return Ok((Box::new(g), host, "host"));
        }
        return match crate::engine::gpu::probe::copy_probe(&mut g, mib, 5) {
            Ok(p) => Ok((Box::new(g), p, "device")),
            Err(e) => {
                eprintln!("nsp bench: the device copy probe failed ({e}); the roofline is against the host's");
                // A failed probe may have poisoned that engine: a fresh one.
                drop(g);
                Ok((
                    Box::new(GpuEngine::new(net.clone(), GpuOptions::default())?),
                    host,
                    "host",
                ))
            }
        };
    }
    Ok((build_engine(backend, net.clone(), cpu)?, host, "host"))
}

fn backend_name(b: Backend) -> &'static str {
    match b {
        Backend::Cpu => "cpu",
        Backend::Gpu => "gpu",
        Backend::Auto => "auto",
    }
}

/// Times `cycles` cycles after `warmup` on an engine already fed its input;
/// returns seconds per cycle. Ends with a one-area readback, so an engine
/// that queues work (the GPU) has done it.
pub fn time_cycles(engine: &mut dyn Engine, warmup: u64, cycles: u64) -> Result<f64, EngineError> {
    engine.run(0, warmup)?;
    engine.read_stage(0, Stage::Output)?;
    let t0 = Instant::now();
    engine.run(warmup, warmup + cycles)?;
    engine.read_stage(0, Stage::Output)?;
    Ok(t0.elapsed().as_secs_f64() / cycles.max(1) as f64)
}

/// The multi-core engine's [`Profile`] of `cycles` cycles after `warmup`,
/// on a fresh engine fed `inputs`, with its counters on for the timed
/// cycles only.
pub fn profile_cpu(
    net: &Network,
    inputs: &[(usize, Vec<f32>)],
    warmup: u64,
    cycles: u64,
    cpu: &ParallelOptions,
) -> Result<Profile, EngineError> {
    let mut engine = ParallelEngine::try_new(net.clone(), *cpu)?;
    for (a, v) in inputs {
        engine.set_output(*a, v)?;
    }
    engine.run(0, warmup)?;
    engine.set_profiling(true);
    engine.run(warmup, warmup + cycles)?;
    Ok(engine.profile().expect("profiling is on"))
}

/// Runs the benchmark. An engine that cannot be built (no GPU adapter) is
/// left out with a note on stderr; a model that cannot be read or grown is
/// an error ([`BenchError::Input`]).
pub fn run(opts: &BenchOptions) -> Result<Vec<BenchRow>, BenchError> {
    let mib = std::env::var("NSP_BENCH_PROBE_MIB")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(256)
        .max(1);
    let probe = copy_probe(mib, 5);
    let paths: Vec<Option<&std::path::Path>> = if opts.models.is_empty() {
        vec![None]
    } else {
        opts.models.iter().map(|p| Some(p.as_path())).collect()
    };
    let mut rows = Vec::new();
    for path in paths {
        let shown = path.map_or("built-in neurobot2".into(), |p| p.display().to_string());
        let input = |e: &dyn std::fmt::Display| BenchError::Input(format!("{shown}: {e}"));
        let model = Model::load(path).map_err(|e| input(&e))?;
        crate::resources::check_fits(&model, None).map_err(|e| input(&e))?;
        let t0 = Instant::now();
        let net = growth::grow(&model).map_err(|e| input(&e))?;
        let growth_s = t0.elapsed().as_secs_f64();
        let inputs = bench_inputs(&model, &net);
        let has_world = model.world.arm.is_some()
            || model.world.eye.is_some()
            || !model.world.oscillators.is_empty()
            || !model.world.objects.is_empty();
        let world_s = if has_world {
            world_s_per_cycle(&model, opts.cycles.max(100))
        } else {
            0.0
        };
        let grown = Grown {
            model: &model,
            net: &net,
            inputs: &inputs,
            growth_s,
            world_s,
        };
        for &backend in &opts.engines {
            match engine_and_probe(backend, &net, probe, mib as u64, &opts.cpu) {
                Ok((engine, gb_per_s, kind)) => rows.push(bench_engine(
                    &grown,
                    backend,
                    engine,
                    (gb_per_s, kind),
                    opts,
                )?),
                Err(e) => eprintln!(
                    "nsp bench: {} on {}: skipped ({e})",
                    model.name,
                    backend_name(backend)
                ),
            }
        }
    }
    Ok(rows)
}

/// A grown model, ready for its engines' rows.
struct Grown<'a> {
    model: &'a Model,
    net: &'a Network,
    inputs: &'a [(usize, Vec<f32>)],
    growth_s: f64,
    world_s: f64,
}

/// One engine's row: its cycles timed on the bench's inputs, with the
/// traffic model, the sleeping areas' savings and the profile (`--profile`,
/// cpu only) beside; `probe` is the copy probe's GB/s and kind.
fn bench_engine(
    g: &Grown,
    backend: Backend,
    mut engine: Box<dyn Engine>,
    (probe_gb_per_s, probe_kind): (f64, &str),
    opts: &BenchOptions,
) -> Result<BenchRow, BenchError> {
    let (model, net, inputs) = (g.model, g.net, g.inputs);
    let fault = |e: EngineError| {
        BenchError::Engine(format!("{} on {}: {e}", model.name, backend_name(backend)))
    };
    let (bytes, updates) = engine_traffic(net, engine.kind() == "cpu", opts);
    for (a, v) in inputs {
        engine.set_output(*a, v).map_err(fault)?;
    }
    let s = time_cycles(engine.as_mut(), opts.warmup, opts.cycles).map_err(fault)?;
    let sleeping =
        if backend == Backend::Cpu && net.areas.iter().any(|a| a.stable_difference.is_some()) {
            Some(
                sleeping_saves(engine.as_mut(), net, inputs, opts.warmup, opts.cycles)
                    .map_err(fault)?,
            )
        } else {
            None
        };
    let adapter = engine.device_name();
    let kind = engine.kind().to_string();
    let profile = if opts.profile && backend == Backend::Cpu {
        // One engine at a time: the row's goes first.
        drop(engine);
        Some(profile_cpu(net, inputs, opts.warmup, opts.cycles, &opts.cpu).map_err(fault)?)
    } else {
        if opts.profile {
            eprintln!(
                "nsp bench: {} on {}: --profile profiles the cpu engine only",
                model.name,
                backend_name(backend)
            );
        }
        None
    };
    Ok(BenchRow {
        model: model.name.clone(),
        engine: kind,
        adapter,
        nodes: net.nodes(),
        synapses: net.synapses(),
        learning_synapses: net.learning_synapses(),
        bytes: bytes.round() as usize,
        growth_s: g.growth_s,
        s_per_cycle: s,
        synapse_updates_per_s: updates / s,
        gb_per_s: bytes / s / 1e9,
        probe_gb_per_s,
        probe: probe_kind.to_string(),
        profile,
        world_s_per_cycle: g.world_s,
        batch: None,
        sleeping,
    })
}

/// The rows as an aligned text table.
pub fn table(rows: &[BenchRow]) -> String {
    let mut s = format!(
        "{:<14} {:<6} {:>9} {:>11} {:>12} {:>11} {:>14} {:>8} {:>9}\n",
        "model",
        "engine",
        "nodes",
        "synapses",
        "s/cycle",
        "cycles/s",
        "syn-updates/s",
        "GB/s",
        "roofline"
    );
    for r in rows {
        s += &format!(
            "{:<14} {:<6} {:>9} {:>11} {:>12.3e} {:>11.1} {:>14.3e} {:>8.2} {:>8.0}%\n",
            r.model,
            r.engine,
            r.nodes,
            r.synapses,
            r.s_per_cycle,
            1.0 / r.s_per_cycle,
            r.synapse_updates_per_s,
            r.gb_per_s,
            100.0 * r.gb_per_s / r.probe_gb_per_s.max(1e-9)
        );
    }
    for r in rows {
        if let Some(z) = &r.sleeping {
            s += &format!(
                "{}: sleeping nodes: awake fraction {:.3}; {:.3e} s/cycle with, {:.3e} without stable_difference ({:.2}x)\n",
                r.model,
                z.awake_fraction,
                r.s_per_cycle,
                z.s_per_cycle_without,
                z.s_per_cycle_without / r.s_per_cycle.max(1e-12)
            );
        }
    }
    // The world runs on the CPU whatever the engine: one line per model.
    let mut seen = Vec::new();
    for r in rows.iter().filter(|r| r.world_s_per_cycle > 0.0) {
        if !seen.contains(&&r.model) {
            seen.push(&r.model);
            s += &format!(
                "{}: world step {:.3e} s/cycle on the CPU (input phase + arm move, path checked)\n",
                r.model, r.world_s_per_cycle
            );
        }
    }
    s
}

/// A [`Profile`] as text: the cycle's parts per cycle, then per area and
/// per class, in microseconds a cycle (thread time for the pass' parts).
pub fn profile_table(model: &str, p: &Profile) -> String {
    let n = p.cycles.max(1) as f64;
    let us = |x: f64| x / n * 1e6;
    let pct = |x: f64| 100.0 * x / p.step_s.max(1e-12);
    let mut s = format!(
        "{model}: {} cycles on {} threads ({} on one), µs a cycle\n",
        p.cycles, p.threads, p.sequential_cycles
    );
    s += &format!(
        "  step {:.1} = prepare {:.1} ({:.0}%) + pass {:.1} ({:.0}%) + finish {:.1}\n",
        us(p.step_s),
        us(p.prepare_s),
        pct(p.prepare_s),
        us(p.pass_s),
        pct(p.pass_s),
        us(p.finish_s)
    );
    let input = p.areas.iter().fold(0.0, |x, a| x + a.input_s);
    let update = p.areas.iter().fold(0.0, |x, a| x + a.update_s);
    let learn = p.areas.iter().fold(0.0, |x, a| x + a.learn_s);
    let thread_pass = p.busy_s + p.idle_s;
    let tp = |x: f64| 100.0 * x / thread_pass.max(1e-12);
    s += &format!(
        "  pass x threads {:.1} = input {:.1} ({:.0}%) + node update {:.1} ({:.0}%) + learning {:.1} ({:.0}%) + other {:.1} + idle {:.1} ({:.0}%)\n",
        us(thread_pass),
        us(input),
        tp(input),
        us(update),
        tp(update),
        us(learn),
        tp(learn),
        us((p.busy_s - input - update - learn).max(0.0)),
        us(p.idle_s),
        tp(p.idle_s)
    );
    s += &format!(
        "  {:<14} {:>9} {:>10} {:>10} {:>10}\n",
        "area", "nodes", "input", "update", "learn"
    );
    for a in &p.areas {
        if a.input_s + a.update_s + a.learn_s == 0.0 {
            continue;
        }
        s += &format!(
            "  {:<14} {:>9} {:>10.1} {:>10.1} {:>10.1}\n",
            a.name,
            a.nodes,
            us(a.input_s),
            us(a.update_s),
            us(a.learn_s)
        );
    }
    s += &format!(
        "  {:<22} {:>10} {:>18} {:>10} {:>10} {:>9}\n",
        "class", "links", "kernel", "input", "learn", "ns/link"
    );
    for c in &p.classes {
        if c.input_s + c.learn_s == 0.0 {
            continue;
        }
        let per_link = if c.links > 0 {
            (c.input_s + c.learn_s) / n / c.links as f64 * 1e9
        } else {
            0.0
        };
        s += &format!(
            "  {:<22} {:>10} {:>18} {:>10.1} {:>10.1} {:>9.2}\n",
            c.name,
            c.links,
            c.kernel,
            us(c.input_s),
            us(c.learn_s),
            per_link
        );
    }
    s
}

/// `nsp bench --batch B`: B instances of each model grown once (as
/// `nsp sweep` runs a topology), fed the bench inputs, one row per model
/// and engine asked for: on `cpu` each instance on its own multi-core CPU
/// engine, run side by side over rayon's threads; on `gpu` all of them in
/// one batched GPU engine ([`crate::engine::gpu::batch`]), with a row for
/// the single instance on the GPU before it (the ratio is the
/// batch's instance-cycles/s over the single instance's cycles/s). `auto`
/// is the GPU where `nsp run` would pick it, else the CPU. `s_per_cycle`
/// is wall time per instance-cycle (so `cycles/s` is instance-cycles per
/// second over the batch).
pub fn run_batch(opts: &BenchOptions, b: usize) -> Result<Vec<BenchRow>, BenchError> {
    let paths: Vec<Option<&std::path::Path>> = if opts.models.is_empty() {
        vec![None]
    } else {
        opts.models.iter().map(|p| Some(p.as_path())).collect()
    };
    let probe = copy_probe(64, 3);
    let mut rows = Vec::new();
    for path in paths {
        let shown = path.map_or("built-in neurobot2".into(), |p| p.display().to_string());
        let input = |e: &dyn std::fmt::Display| BenchError::Input(format!("{shown}: {e}"));
        let model = Model::load(path).map_err(|e| input(&e))?;
        crate::resources::check_fits(&model, None).map_err(|e| input(&e))?;
        let t0 = Instant::now();
        let net = growth::grow(&model).map_err(|e| input(&e))?;
        let growth_s = t0.elapsed().as_secs_f64();
        crate::resources::check_batch_fits(&net, b).map_err(|e| input(&e))?;
        let inputs = bench_inputs(&model, &net);
        let row = |instances: usize, engine: &str, adapter: String, s: f64, probe: (f64, &str)| {
            let (bytes, updates) = engine_traffic(&net, engine == "cpu", opts);
            BenchRow {
                model: format!("{} x{instances}", model.name),
                engine: engine.into(),
                adapter,
                nodes: net.nodes(),
                synapses: net.synapses(),
                learning_synapses: net.learning_synapses(),
                bytes: bytes.round() as usize,
                growth_s,
                s_per_cycle: s,
                synapse_updates_per_s: updates / s,
                gb_per_s: bytes / s / 1e9,
                probe_gb_per_s: probe.0,
                probe: probe.1.into(),
                profile: None,
                world_s_per_cycle: 0.0,
                batch: Some(instances),
                sleeping: None,
            }
        };
        let mut engines = opts.engines.clone();
        if engines.is_empty() {
            engines.push(Backend::Cpu);
        }
        for backend in engines {
            let on_gpu = match backend {
                Backend::Cpu => false,
                Backend::Gpu => true,
                Backend::Auto => crate::engine::gpu::request_adapter().is_ok_and(|(a, _)| {
                    a.get_info().device_type != wgpu::DeviceType::Cpu
                        || std::env::var_os("NSP_AUTO_SOFTWARE").is_some()
                }),
            };
            if !on_gpu {
                let fault =
                    |e: EngineError| BenchError::Engine(format!("{} batch {b}: {e}", model.name));
                let (s, adapter) = time_cpu_batch(&model, &net, &inputs, b, opts).map_err(fault)?;
                rows.push(row(b, "cpu", adapter, s, (probe, "host")));
                continue;
            }
            let fault =
                |e: EngineError| BenchError::Engine(format!("{} gpu batch {b}: {e}", model.name));
            match time_gpu_batch(&model, &net, &inputs, 1, opts) {
                Err(EngineError::NoAdapter(why)) => {
                    eprintln!("nsp bench: {} on gpu: skipped ({why})", model.name);
                    continue;
                }
                r => {
                    let (s, adapter) = r.map_err(fault)?;
                    rows.push(row(1, "gpu", adapter, s, (probe, "host")));
                }
            }
            if b > 1 {
                let (s, adapter) = time_gpu_batch(&model, &net, &inputs, b, opts).map_err(fault)?;
                rows.push(row(b, "gpu", adapter, s, (probe, "host")));
            }
        }
    }
    Ok(rows)
}

/// Wall seconds per instance-cycle of `b` CPU instances side by side, and
/// the engine's description.
fn time_cpu_batch(
    model: &Model,
    net: &Network,
    inputs: &[(usize, Vec<f32>)],
    b: usize,
    opts: &BenchOptions,
) -> Result<(f64, String), EngineError> {
    let mut engines = Vec::with_capacity(b);
    for _ in 0..b {
        let inst = crate::sweep::batch::instance(net, model);
        let mut e = crate::sweep::batch::cpu_engine(inst)?;
        for (a, v) in inputs {
            e.set_output(*a, v)?;
        }
        engines.push(e);
    }
    let (w, c) = (opts.warmup, opts.cycles);
    engines
        .par_iter_mut()
        .with_max_len(1)
        .try_for_each(|e| e.run(0, w))?;
    let t1 = Instant::now();
    engines
        .par_iter_mut()
        .with_max_len(1)
        .try_for_each(|e| e.run(w, w + c))?;
    let s = t1.elapsed().as_secs_f64() / (c.max(1) as f64 * b as f64);
    Ok((s, engines[0].device_name()))
}

/// Wall seconds per instance-cycle of `b` instances in one batched GPU
/// engine (every instance fed the inputs), and the adapter's name.
fn time_gpu_batch(
    model: &Model,
    net: &Network,
    inputs: &[(usize, Vec<f32>)],
    b: usize,
    opts: &BenchOptions,
) -> Result<(f64, String), EngineError> {
    let nets = (0..b)
        .map(|_| crate::sweep::batch::instance(net, model))
        .collect();
    let mut e = GpuEngine::new_batch(nets, GpuOptions::default())?;
    for i in 0..b {
        for (a, v) in inputs {
            e.set_output_of(i, *a, v)?;
        }
    }
    let s = time_cycles(&mut e, opts.warmup, opts.cycles)? / b as f64;
    Ok((s, e.device_name()))
}
