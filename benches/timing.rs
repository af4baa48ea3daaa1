//! Timing runs that are not checks: each prints figures to copy into the
//! docs (docs/benchmarks.md, docs/gpu.md). Run one by name, in release:
//!
//! `cargo bench --bench timing -- NAME` with NAME one of `profile_parts`,
//! `profile_run_overheads`, `cycles_per_second`, `growth_speed`,
//! `frame_time`, `eye_speed` (no name lists them). Each reads the same
//! environment variables it read as an ignored test.
//!
//! They live here rather than in `tests/` so that `cargo test` never times
//! anything; the criterion benches beside this file measure the engines'
//! cycle, growth of big link classes and one rendered frame statistically.

use nsp::draw::GifWriter;
use nsp::engine::cpu::CpuEngine;
use nsp::engine::gpu::{GpuEngine, GpuOptions};
use nsp::engine::parallel::{Kernel, ParallelEngine, ParallelOptions};
use nsp::engine::Engine;
use nsp::growth::grow;
use nsp::model::Model;
use nsp::network::Network;
use nsp::render::*;
use nsp::world::{Eye, World};
use std::time::Instant;

#[path = "../tests/common/scene.rs"]
mod scene;
use scene::{panels, scene};

/// The measurements, by the name that selects them.
const RUNS: [(&str, fn()); 6] = [
    ("profile_parts", profile_parts),
    ("profile_run_overheads", profile_run_overheads),
    ("cycles_per_second", cycles_per_second),
    ("growth_speed", growth_speed),
    ("frame_time", frame_time),
    ("eye_speed", eye_speed),
];

fn main() {
    // `cargo bench` passes `--bench` (and any filter after `--`); the
    // names asked for are the arguments that are not flags.
    let asked: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    if asked.is_empty() {
        eprintln!("usage: cargo bench --bench timing -- NAME...");
        for (name, _) in RUNS {
            eprintln!("  {name}");
        }
        return;
    }
    for a in &asked {
        match RUNS.iter().find(|(n, _)| n == a) {
            Some((name, run)) => {
                println!("== {name}");
                run();
            }
            None => {
                eprintln!("timing: no measurement named {a:?}");
                std::process::exit(2);
            }
        }
    }
}

// ------------------------------------------------- the parallel engine's parts

fn time_parts(name: &str, net: Network, cycles: u64, opts: ParallelOptions) {
    let model_inputs: Vec<(usize, Vec<f32>)> = net
        .areas
        .iter()
        .enumerate()
        .filter(|(_, a)| !a.is_neural())
        .map(|(i, a)| (i, vec![0.5; a.nodes()]))
        .collect();
    let mut e = ParallelEngine::try_new(net, opts).unwrap();
    for (a, v) in &model_inputs {
        e.set_output(*a, v).unwrap();
    }
    e.run(0, 10).unwrap();
    let c0 = cpu_seconds();
    let t0 = std::time::Instant::now();
    e.run(10, 10 + cycles).unwrap();
    let wall = t0.elapsed().as_secs_f64() / cycles as f64;
    let cpu = (cpu_seconds() - c0) / cycles as f64;
    println!(
        "{name:<14} wall {:8.3} ms/cycle  cpu {:8.3} ms/cycle",
        wall * 1e3,
        cpu * 1e3
    );
}

/// Where a cycle's time goes: the full cycle, without learning, and the
/// node updates alone, in wall and process CPU time (CPU time is less
/// disturbed by other work on a shared machine). NSP_PROFILE_MODEL (default
/// assets/bench/darwin3.json), NSP_PROFILE_CYCLES (300), NSP_KERNEL
/// (auto, scalar, avx2, avx512), RAYON_NUM_THREADS.
fn profile_parts() {
    let path = std::env::var("NSP_PROFILE_MODEL").unwrap_or_else(|_| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/assets/bench/darwin3.json").into()
    });
    let cycles = std::env::var("NSP_PROFILE_CYCLES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(300);
    let named = std::env::var("NSP_KERNEL").unwrap_or_default();
    let kernel = Kernel::named(&named).unwrap_or(Kernel::Auto);
    let mut opts = ParallelOptions {
        kernel,
        ..ParallelOptions::default()
    };
    if let Some(n) = std::env::var("NSP_TRANSPOSE_MIN_FAN_IN")
        .ok()
        .and_then(|s| s.parse().ok())
    {
        opts.transpose_min_fan_in = n;
    }
    let model = Model::load(Some(std::path::Path::new(&path))).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    time_parts("full", net.clone(), cycles, opts);
    if std::env::var_os("NSP_PROFILE_FULL_ONLY").is_some() {
        return;
    }
    let mut n = net.clone();
    for c in &mut n.classes {
        c.learn = None;
    }
    time_parts("no learning", n.clone(), cycles, opts);
    n.classes.clear();
    time_parts("nodes only", n, cycles, opts);
}

/// What `nsp run` adds to the engine's cycles on a model with nothing
/// recorded: its loop (`Simulation::run_until` with a scan for NaN and
/// infinity every 16 cycles, as the guard does, so stretches of 16 cycles
/// on the engine) against `Engine::run` of as many cycles, on the same
/// engine, block by block alternately (so both see the same machine);
/// and the scan alone. NSP_PROFILE_MODEL (default
/// assets/bench/darwin3.json), NSP_PROFILE_CYCLES (160 a block),
/// NSP_PROFILE_BLOCKS (20).
fn profile_run_overheads() {
    use nsp::simulation::{Observer, Simulation};
    let path = std::env::var("NSP_PROFILE_MODEL").unwrap_or_else(|_| {
        concat!(env!("CARGO_MANIFEST_DIR"), "/assets/bench/darwin3.json").into()
    });
    let env = |k: &str, d: u64| -> u64 {
        std::env::var(k)
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(d)
    };
    let (block, blocks) = (
        env("NSP_PROFILE_CYCLES", 160),
        env("NSP_PROFILE_BLOCKS", 20),
    );
    let model = Model::load(Some(std::path::Path::new(&path))).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    struct Scan;
    impl Observer for Scan {
        type Error = nsp::engine::EngineError;
        fn fires(&self, t: u64) -> bool {
            (t + 1).is_multiple_of(16)
        }
        fn observe(&mut self, _t: u64, sim: &mut Simulation) -> Result<(), Self::Error> {
            assert!(sim.engine.find_non_finite()?.is_none());
            Ok(())
        }
    }
    let mut sim = Simulation::new(&model, Box::new(ParallelEngine::new(net)));
    sim.engine.run(0, 32).unwrap();
    sim.cycle = 32;
    let (mut plain, mut looped) = (0.0, 0.0);
    for b in 0..blocks {
        for k in 0..2 {
            let t0 = std::time::Instant::now();
            let end = sim.cycle + block;
            if (k + b) % 2 == 0 {
                sim.engine.run(sim.cycle, end).unwrap();
                sim.cycle = end;
                plain += t0.elapsed().as_secs_f64();
            } else {
                let mut scan = Scan;
                let mut observers: Vec<&mut dyn Observer<Error = nsp::engine::EngineError>> =
                    vec![&mut scan];
                sim.run_until(end, &mut observers, |_| true).unwrap();
                looped += t0.elapsed().as_secs_f64();
            }
        }
    }
    let n = (block * blocks) as f64;
    let t0 = std::time::Instant::now();
    for _ in 0..50 {
        assert!(sim.engine.find_non_finite().unwrap().is_none());
    }
    let scan = t0.elapsed().as_secs_f64() / 50.0;
    println!(
        "Engine::run {:.1} µs/cycle, the run loop with the scan every 16 cycles {:.1} µs/cycle ({:+.1}%); one scan {:.1} µs",
        plain / n * 1e6,
        looped / n * 1e6,
        100.0 * (looped / plain - 1.0),
        scan * 1e6
    );
}

// ------------------------------------------------------------- GPU cycles

const SHEET: &str = r#"{
  "name": "sheet128",
  "seed": 5,
  "neuron": {"decay": 0.5},
  "areas": [
    {"name": "in", "size": [128, 128], "kind": "input"},
    {"name": "sheet", "size": [128, 128]}
  ],
  "links": [
    {"name": "in2s", "from": "in", "to": "sheet", "connectivity": {"type": "gaussian", "range": 2.4, "sigma": 2.0},
     "classes": [{"name": "exc", "weight": {"uniform": [0.3, 0.7]}, "learn": {}}]},
    {"name": "s2s", "from": "sheet", "to": "sheet",
     "connectivity": {"type": "lateral_inhibition", "range": 4.0, "sigma_e": 1.2, "sigma_i": 2.4},
     "classes": [{"name": "exc", "priority": 0.5, "weight": {"constant": 0.9}},
                 {"name": "inh", "sign": "inhibitory", "priority": 0.5, "weight": {"constant": 0.3}}]}
  ]
}"#;

/// CPU seconds (user + system, all threads) this process has used so far
/// (Linux; 0 elsewhere). Lavapipe runs on the CPU, so on a loaded machine
/// cycles per CPU second is the steadier figure.
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // After the ")" that ends the command name, utime and stime are the
    // 12th and 13th fields, in clock ticks (100 per second).
    let rest = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

fn rate(what: &str, cycles: u64, f: impl FnOnce()) {
    let (t0, c0) = (Instant::now(), cpu_seconds());
    f();
    let (s, c) = (t0.elapsed().as_secs_f64(), cpu_seconds() - c0);
    println!(
        "{what}: {:.0} cycles/s wall, {:.0} per CPU second ({cycles} cycles, {s:.2} s, {c:.2} CPU s)",
        cycles as f64 / s,
        cycles as f64 / c.max(0.01)
    );
}

fn measure(name: &str, model: &Model, cycles: u64) {
    let net = nsp::growth::grow(model).expect("growth");
    println!(
        "{name}: {} nodes, {} links ({} learning)",
        net.nodes(),
        net.synapses(),
        net.learning_synapses()
    );
    let mut g = match GpuEngine::new(net.clone(), GpuOptions::default()) {
        Ok(g) => g,
        Err(e) => {
            println!("SKIPPED: {e}");
            return;
        }
    };
    println!("adapter: {}", g.device_name());
    g.run(0, 8).unwrap();
    g.state().unwrap();
    rate(&format!("{name} gpu run()"), cycles, || {
        g.run(8, 8 + cycles).unwrap();
        g.state().unwrap();
    });
    rate(&format!("{name} gpu step() each cycle"), cycles, || {
        for t in 0..cycles {
            g.step(t).unwrap();
        }
        g.state().unwrap();
    });
    let mut sim = nsp::simulation::Simulation::new(model, Box::new(g));
    rate(
        &format!("{name} gpu closed loop (world on the CPU)"),
        cycles,
        || {
            for _ in 0..cycles {
                sim.step().unwrap();
            }
            sim.engine.state().unwrap();
        },
    );
    let mut c = CpuEngine::new(net);
    // Enough cycles for about a second of CPU time.
    let t0 = Instant::now();
    c.run(0, 10).unwrap();
    let per = t0.elapsed().as_secs_f64().max(1e-7) / 10.0;
    let cpu_cycles = ((1.0 / per) as u64).clamp(10, 1_000_000);
    rate(&format!("{name} cpu reference run()"), cpu_cycles, || {
        c.run(10, 10 + cpu_cycles).unwrap()
    });
}

fn cycles_per_second() {
    measure(
        "default model (Neurobot II)",
        &Model::load(None).unwrap(),
        2000,
    );
    measure(
        "128x128 lateral-inhibition sheet",
        &Model::from_json(SHEET).unwrap(),
        200,
    );
}

// ----------------------------------------------------------------- growth

/// Links per second of growth: lateral inhibition (probabilistic and
/// weighted) on a 256x256 sheet and a full 64x64 -> 64x64 projection.
fn growth_speed() {
    for (name, link) in [
        (
            "256x256 lateral inhibition range 6, probabilistic",
            r#"{"name": "li", "from": "b", "to": "b",
               "connectivity": {"type": "lateral_inhibition", "range": 6.0, "sigma_e": 1.8, "sigma_i": 3.6},
               "classes": [{"name": "exc", "weight": {"uniform": [0.3, 0.7]}}, {"name": "inh", "sign": "inhibitory"}]}"#,
        ),
        (
            "256x256 lateral inhibition range 6, weighted",
            r#"{"name": "li", "from": "b", "to": "b", "growth": "weighted",
               "connectivity": {"type": "lateral_inhibition", "range": 6.0, "sigma_e": 1.8, "sigma_i": 3.6},
               "classes": [{"name": "exc"}, {"name": "inh", "sign": "inhibitory"}]}"#,
        ),
        (
            "64x64 -> 64x64 full",
            r#"{"name": "f", "from": "a", "to": "b",
               "connectivity": {"type": "full"}, "classes": [{"name": "exc"}]}"#,
        ),
    ] {
        let (a, b) = if name.contains("full") {
            ([64, 64], [64, 64])
        } else {
            ([4, 4], [256, 256])
        };
        let m = Model::from_json(&model_json(a, b, "", link)).unwrap();
        let _ = grow(&m).unwrap();
        let t = std::time::Instant::now();
        let reps = 3;
        let mut links = 0;
        for _ in 0..reps {
            links = grow(&m).unwrap().synapses();
        }
        let s = t.elapsed().as_secs_f64() / reps as f64;
        println!(
            "{name}: {links} links in {:.1} ms = {:.1} M links/s ({} threads)",
            s * 1e3,
            links as f64 / s / 1e6,
            rayon::current_num_threads()
        );
    }
}

/// A model with input area `a` and cortical area `b` (as tests/growth.rs
/// builds them) and the given links.
fn model_json(a: [u32; 2], b: [u32; 2], extra_areas: &str, links: &str) -> String {
    format!(
        r#"{{"seed": 7, "areas": [
            {{"name": "a", "size": [{}, {}], "kind": "input"}},
            {{"name": "b", "size": [{}, {}], "kind": "cortical"}}{extra_areas}
        ], "links": [{links}]}}"#,
        a[0], a[1], b[0], b[1]
    )
}

// ---------------------------------------------------------------- render

/// Frame drawing time for the default model's five areas (16x16 retina,
/// visual, motor; 6x1 sender and oscillator).
fn frame_time() {
    let s = scene([0.6, 0.6, 0.6]);
    let ps = panels(0.0);
    let n = 200;
    for _ in 0..5 {
        std::hint::black_box(environment_frame(&s, &ps, 0));
    }
    let t = Instant::now();
    let mut bytes = 0;
    for k in 0..n {
        let f = environment_frame(&scene([0.6 + 0.01 * k as f32, 0.6, 0.6]), &ps, k);
        bytes += f.as_raw().len();
    }
    let draw = t.elapsed().as_secs_f64() / n as f64;
    let f = environment_frame(&s, &ps, 0);
    let png_time = |speed| {
        let t = Instant::now();
        let mut size = 0;
        for _ in 0..n {
            size = std::hint::black_box(encode_png_with(&f, speed).unwrap()).len();
        }
        (t.elapsed().as_secs_f64() / n as f64, size)
    };
    let (png, png_bytes) = png_time(PngSpeed::Compact);
    let (png_fast, png_fast_bytes) = png_time(PngSpeed::Fast);
    let d = tempfile::tempdir().unwrap();
    let t = Instant::now();
    let mut w = GifWriter::create(&d.path().join("a.gif"), f.width(), f.height(), 100).unwrap();
    for k in 0..n {
        w.push(&environment_frame(
            &scene([0.6 + 0.01 * k as f32, 0.6, 0.6]),
            &ps,
            k,
        ))
        .unwrap();
    }
    w.finish().unwrap();
    let gif = t.elapsed().as_secs_f64() / n as f64 - draw;
    println!(
        "frame {}x{} ({} bytes RGBA): draw {:.2} ms; PNG compact {:.2} ms ({png_bytes} bytes), \
         fast {:.2} ms ({png_fast_bytes} bytes); GIF frame {:.2} ms",
        f.width(),
        f.height(),
        bytes / n as usize,
        draw * 1e3,
        png * 1e3,
        png_fast * 1e3,
        gif * 1e3,
    );
    // The live view's and flip-books' budget: 20 ms a frame (a note, not
    // a failure: timings depend on the machine).
    if draw + png >= 0.020 {
        println!("over the 20 ms budget of a frame");
    }
}

// ------------------------------------------------------------------ world

/// Speed of the eye: one scan of the default model's scene at
/// several sizes and supersampling factors.
fn eye_speed() {
    let m = Model::from_json(nsp::model::NEUROBOT2_JSON).unwrap();
    let shapes = World::new(&m).scene().shapes();
    for (size, s) in [(16, 4), (64, 4), (64, 0), (256, 4)] {
        let eye = Eye::with_view([-3.5, -3.5], [7.0, 7.0], size, size, s);
        let mut out = vec![0.0; size * size];
        let n = 2000;
        let start = std::time::Instant::now();
        for _ in 0..n {
            eye.scan(&shapes, &mut out);
        }
        let per = start.elapsed().as_secs_f64() / n as f64;
        println!("eye {size}x{size} supersample {s}: {:.2} us", per * 1e6);
    }
}
