//! One cycle of the default model and the scale models, per engine: the
//! CPU reference, the multi-core engine, and the GPU engine when an adapter
//! exists (set NSP_BENCH_NO_GPU=1 to leave it out; on the software adapter
//! the large models are slow).
//!
//! `cargo bench --bench cycle -- --quick`, or a filter such as
//! `cargo bench --bench cycle -- darwin3`. Set NSP_BENCH_MODELS to a
//! comma-separated subset of neurobot2,darwin3,edelman,sheet1024.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use nsp::engine::cpu::CpuEngine;
use nsp::engine::parallel::ParallelEngine;
use nsp::engine::Engine;
use nsp::model::Model;
use std::time::Duration;

const MODELS: [(&str, Option<&str>); 4] = [
    ("neurobot2", None),
    ("darwin3", Some("assets/bench/darwin3.json")),
    ("edelman", Some("assets/bench/edelman.json")),
    ("sheet1024", Some("assets/bench/sheet1024.json")),
];

fn wanted(name: &str) -> bool {
    match std::env::var("NSP_BENCH_MODELS") {
        Ok(list) => list.split(',').any(|m| m.trim() == name),
        Err(_) => true,
    }
}

type Build = fn(nsp::network::Network) -> Option<Box<dyn Engine>>;

fn reference(net: nsp::network::Network) -> Option<Box<dyn Engine>> {
    Some(Box::new(CpuEngine::new(net)))
}

fn parallel(net: nsp::network::Network) -> Option<Box<dyn Engine>> {
    Some(Box::new(ParallelEngine::new(net)))
}

fn gpu(net: nsp::network::Network) -> Option<Box<dyn Engine>> {
    if std::env::var_os("NSP_BENCH_NO_GPU").is_some() {
        return None;
    }
    match nsp::engine::gpu::GpuEngine::new(net, Default::default()) {
        Ok(e) => Some(Box::new(e)),
        Err(e) => {
            eprintln!("cycle bench: no GPU engine ({e})");
            None
        }
    }
}

fn cycle(c: &mut Criterion) {
    let engines: [(&str, Build); 3] = [
        ("reference", reference),
        ("parallel", parallel),
        ("gpu", gpu),
    ];
    for (name, path) in MODELS {
        if !wanted(name) {
            continue;
        }
        let model = Model::load(path.map(std::path::Path::new)).expect("bench model");
        let net = nsp::growth::grow(&model).expect("growth");
        let inputs = nsp::bench::bench_inputs(&model, &net);
        let mut g = c.benchmark_group(format!("cycle/{name}"));
        g.throughput(Throughput::Elements(net.synapses() as u64));
        if net.synapses() > 1_000_000 {
            g.sample_size(10);
            g.measurement_time(Duration::from_secs(8));
        }
        for (ename, build) in engines {
            let Some(mut e) = build(net.clone()) else {
                continue;
            };
            for (a, v) in &inputs {
                e.set_output(*a, v).unwrap();
            }
            e.run(0, 4).unwrap();
            let mut t = 4;
            g.bench_function(BenchmarkId::from_parameter(ename), |b| {
                b.iter(|| {
                    e.step(t).unwrap();
                    t += 1;
                });
                // A GPU engine may still be working: wait for it.
                e.read_stage(0, nsp::state::Stage::Output).unwrap();
            });
        }
        g.finish();
    }
}

criterion_group!(benches, cycle);
criterion_main!(benches);
