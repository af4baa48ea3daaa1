//! Cycles per second of the GPU engine (and the CPU reference, for scale)
//! on the default model and on a 128 x 128 lateral-inhibition sheet. Not a
//! check: run it in release and copy the figures into docs/gpu.md:
//!
//! `cargo test --release --test gpu_timing -- --ignored --nocapture`

use nsp::engine::cpu::CpuEngine;
use nsp::engine::gpu::{GpuEngine, GpuOptions};
use nsp::engine::Engine;
use nsp::model::Model;
use std::time::Instant;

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

#[test]
#[ignore]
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
