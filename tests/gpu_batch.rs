//! Batched instances in one GPU engine (`nsp::engine::gpu::batch`): each
//! instance of a batch equals its own single GPU run and the CPU reference
//! cycle by cycle within the tolerances of tests/gpu_equivalence.rs; the
//! comparison catches instances whose parameters were swapped; batches
//! refuse instances that cannot share dispatches; `nsp sweep --backend
//! gpu` batches a topology and its rows equal the CPU's; the memory
//! estimate `nsp inspect --batch` prints is what the engine allocates.
//!
//! Without an adapter the GPU tests print why and pass, unless
//! `NSP_REQUIRE_GPU=1`, which makes a missing adapter a failure.

mod common;

use nsp::engine::cpu::CpuEngine;
use nsp::engine::gpu::batch::{self, GpuBatch, GpuInstance};
use nsp::engine::gpu::compare::{compare_states, Tolerance};
use nsp::engine::gpu::{GpuEngine, GpuOptions};
use nsp::engine::Engine;
use nsp::model::Model;
use nsp::network::Network;
use nsp::state::State;
use serde_json::Value;

/// Learning fused and in its own kernel, noise, refractoriness, areas on
/// different schedules; the sender's class learns nowhere, so its weights
/// are shared by a batch while the others' are per instance.
const MODEL: &str = r#"{
  "name": "batch_test",
  "seed": 77,
  "neuron": {"decay": 0.5, "depression_growth": 0.3, "depression_decay": 0.7,
             "depression_threshold": 0.9, "refractory_cycles": 3},
  "areas": [
    {"name": "in", "size": [9, 9], "kind": "input"},
    {"name": "a", "size": [9, 9], "neuron": {"noise": {"mean": 0.0, "sd": 0.05}}},
    {"name": "b", "size": [6, 6], "schedule": {"start": 1, "every": 2},
     "calibration": {"mode": "manual"}},
    {"name": "s", "size": [4, 1], "kind": "sender"}
  ],
  "links": [
    {"name": "in2a", "from": "in", "to": "a", "connectivity": {"type": "gaussian", "range": 2.5, "sigma": 1.5},
     "classes": [{"name": "exc", "weight": {"uniform": [0.3, 0.7]},
                  "learn": {"schedule": {"start": 2, "every": 3}}}]},
    {"name": "a2a", "from": "a", "to": "a", "border": "wrap",
     "connectivity": {"type": "lateral_inhibition", "range": 4.0, "sigma_e": 1.2, "sigma_i": 2.4},
     "classes": [{"name": "exc", "priority": 0.5, "threshold": 0.1, "weight": {"constant": 0.9}},
                 {"name": "inh", "sign": "inhibitory", "priority": 0.5, "threshold": 0.1, "weight": {"constant": 0.3},
                  "learn": {"rate": 0.2, "theta_pre": 0.25}}]},
    {"name": "a2b", "from": "a", "to": "b", "connectivity": {"type": "full", "probability": 0.3},
     "classes": [{"name": "exc", "gain": 0.05, "threshold": 0.3, "weight": {"uniform": [0.1, 0.9]},
                  "learn": {"schedule": {"start": 1, "every": 4}, "rule": [1.0, -0.5, 0.5, 0.0]}}]},
    {"name": "b2s", "from": "b", "to": "s", "connectivity": {"type": "segmented", "axis": "y"},
     "classes": [{"name": "exc", "weight": {"constant": 0.7}}]}
  ]
}"#;

const CYCLES: u64 = 24;

fn base() -> (Model, Network) {
    let model = Model::from_json(MODEL).expect("model");
    let net = nsp::growth::grow(&model).expect("growth");
    (model, net)
}

/// Instance `b`'s model: its own calibration, decay, learning rate and
/// class threshold (the topology stays).
fn model_of(base: &Model, b: usize) -> Model {
    let f = b as f64;
    let set = |m: Model, path: &str, v: f64| m.with_path(path, Value::from(v)).expect(path);
    let m = set(
        base.clone(),
        "areas.a.calibration.excitatory",
        1.2 + 0.6 * f,
    );
    let m = set(m, "neuron.decay", 0.35 + 0.1 * f);
    let m = set(m, "links.a2a.classes.inh.learn.rate", 0.1 + 0.15 * f);
    set(m, "links.a2b.classes.exc.threshold", 0.2 + 0.05 * f)
}

/// Four instances of one topology: parameters as [`model_of`], and each
/// its own noise seed.
fn instances() -> Vec<Network> {
    let (model, grown) = base();
    (0..4)
        .map(|b| {
            let mut net = nsp::sweep::batch::instance(&grown, &model_of(&model, b));
            net.seed = 1000 + 7 * b as u64;
            net
        })
        .collect()
}

/// Instance `b`'s retina at cycle `t`: a blob on its own path.
fn retina(b: usize, t: u64) -> Vec<f32> {
    let p = t as f32 + 5.0 * b as f32;
    let (cx, cy) = (4.0 + 3.0 * (p * 0.13).sin(), 4.0 + 3.0 * (p * 0.09).cos());
    (0..81)
        .map(|i| {
            let (x, y) = ((i % 9) as f32, (i / 9) as f32);
            (-((x - cx).powi(2) + (y - cy).powi(2)) / 3.0).exp()
        })
        .collect()
}

/// Input on even cycles, none on odd ones (those run as stretches of two).
fn drive(b: usize, t: u64) -> Option<Vec<f32>> {
    t.is_multiple_of(2).then(|| retina(b, t))
}

/// Runs instance `b` on `engine` for [`CYCLES`] cycles; its state after
/// every cycle.
fn run(engine: &mut dyn Engine, b: usize) -> Vec<State> {
    let mut states = Vec::new();
    for t in 0..CYCLES {
        if let Some(v) = drive(b, t) {
            engine.set_output(0, &v).unwrap();
        }
        engine.step(t).unwrap();
        states.push(engine.state().unwrap());
    }
    states
}

/// Every instance of a batch on its own thread, as the sweep runs them.
fn run_batch(handles: Vec<GpuInstance>) -> Vec<Vec<State>> {
    std::thread::scope(|s| {
        let threads: Vec<_> = handles
            .into_iter()
            .map(|mut h| {
                s.spawn(move || {
                    let b = h.index();
                    run(&mut h, b)
                })
            })
            .collect();
        threads.into_iter().map(|t| t.join().unwrap()).collect()
    })
}

/// The batch, or `None` with a visible skip.
fn gpu_batch(nets: Vec<Network>) -> Option<GpuBatch> {
    common::built_or_skip("GPU batch", || GpuBatch::new(nets, GpuOptions::default()))
}

/// The first cycle at which `got` leaves `want` by more than `tol`.
fn first_mismatch(net: &Network, want: &[State], got: &[State], tol: Tolerance) -> Option<String> {
    want.iter().zip(got).enumerate().find_map(|(t, (w, g))| {
        compare_states(net, w, g, tol)
            .err()
            .map(|m| format!("cycle {t}: {m}"))
    })
}

#[test]
fn batch_instances_equal_their_single_runs_and_the_cpu() {
    let nets = instances();
    let Some(gpu) = gpu_batch(nets.clone()) else {
        return;
    };
    let batched = run_batch(gpu.instances());
    for (b, net) in nets.iter().enumerate() {
        let single = run(
            &mut common::gpu_or_skip(net.clone(), GpuOptions::default()).unwrap(),
            b,
        );
        let cpu = run(&mut CpuEngine::new(net.clone()), b);
        if let Some(m) = first_mismatch(net, &single, &batched[b], Tolerance::ONE_STEP) {
            panic!("instance {b} against its single GPU run: {m}");
        }
        if let Some(m) = first_mismatch(net, &cpu, &batched[b], Tolerance::FREE_RUN) {
            panic!("instance {b} against the CPU reference: {m}");
        }
    }
    // The instances are not one run four times: their ends differ, and
    // learning moved weights in every per-instance class.
    let ends: Vec<&State> = batched.iter().map(|s| s.last().unwrap()).collect();
    for b in 1..ends.len() {
        assert!(
            compare_states(&nets[0], ends[0], ends[b], Tolerance::FREE_RUN).is_err(),
            "instance {b} ended as instance 0"
        );
    }
    for (k, c) in nets[0]
        .classes
        .iter()
        .enumerate()
        .filter(|(_, c)| c.learn.is_some())
    {
        for (b, end) in ends.iter().enumerate() {
            assert_ne!(
                end.weights[k], c.csr.weights,
                "{} did not learn in instance {b}",
                c.name
            );
        }
    }

    // The comparison catches wrong input: a batch with instances 0 and 1
    // swapped gives slot 0 instance 1's run, which is not instance 0's.
    let mut swapped = nets.clone();
    swapped.swap(0, 1);
    let wrong = run_batch(gpu_batch(swapped).unwrap().instances());
    let cpu0 = run(&mut CpuEngine::new(nets[0].clone()), 0);
    assert!(first_mismatch(&nets[0], &cpu0, &wrong[0], Tolerance::FREE_RUN).is_some());
}

#[test]
fn a_batch_refuses_instances_that_cannot_share_its_dispatches() {
    let nets = instances();
    batch::check(&nets).expect("one topology, one schedule");
    // Another growth seed is another topology.
    let (mut model, _) = base();
    model.seed += 1;
    let other = nsp::growth::grow(&model).unwrap();
    let err = batch::check(&[nets[0].clone(), other]).unwrap_err();
    assert!(err.to_string().contains("links differ"), "{err}");
    // Another schedule of one area dispatches differently.
    let mut late = nets[1].clone();
    late.areas[1].schedule.start = 3;
    let err = batch::check(&[nets[0].clone(), late]).unwrap_err();
    assert!(err.to_string().contains("schedules"), "{err}");
    // The shared (unlearned) weights must agree.
    let mut heavy = nets[1].clone();
    let s = heavy
        .classes
        .iter()
        .position(|c| c.name == "b2s.exc")
        .unwrap();
    heavy.classes[s].csr.weights[0] += 0.25;
    assert!(batch::check(&[nets[0].clone(), heavy]).is_err());
    // An instance cannot change a schedule alone; its own rule rate it can.
    let mut p = nets[0].parameters();
    p.classes[2].learn.as_mut().unwrap().rate = 0.9;
    batch::check_dispatch_unchanged(&nets[0], &p).unwrap();
    p.areas[1].schedule.every = 2;
    assert!(batch::check_dispatch_unchanged(&nets[0], &p).is_err());
}

#[test]
fn the_memory_estimate_is_what_the_engine_allocates() {
    let nets = instances();
    let Some(one) = gpu_batch(nets[..1].to_vec()) else {
        return;
    };
    let one = one.allocated_bytes();
    let three = GpuEngine::new_batch(nets[..3].to_vec(), GpuOptions::default())
        .unwrap()
        .allocated_bytes();
    let net = &nets[0];
    let close = |est: usize, got: usize| est == got;
    let est = batch::memory(net, 3);
    assert!(
        close(batch::memory(net, 1).total(1), one),
        "one: {one} vs {:?}",
        batch::memory(net, 1)
    );
    assert!(close(est.total(3), three), "three: {three} vs {est:?}");
    // The check catches a wrong estimate: one that shares the learned
    // weights (what a batch of one would count) misses the copies.
    let wrong = batch::memory(net, 1);
    assert!(
        !close(wrong.total(3), three),
        "{wrong:?} passed for {three}"
    );
}

/// Neurobot II (its eye, arm and oscillators in the loop, per instance on
/// the CPU) over two calibrations and two decays: four instances of one
/// topology.
fn sweep_spec() -> nsp::sweep::spec::Spec {
    let spec = serde_json::json!({
        "model": null,
        "mode": "grid",
        "parameters": {
            "areas.visual.calibration.excitatory": [1.5, 2.5],
            "neuron.decay": [0.4, 0.55]
        },
        "seeds": [3],
        "cycles": 30,
        "measures": [
            {"name": "visual_mean", "area": "visual", "stage": "output", "stat": "mean", "from": 10},
            {"name": "motor_std", "area": "motor", "stage": "activation", "stat": "std", "from": 0}
        ],
        "record": null
    });
    nsp::sweep::spec::Spec::from_json(&spec.to_string()).unwrap()
}

fn sweep(
    dir: &std::path::Path,
    backend: nsp::Backend,
) -> (nsp::sweep::SweepSummary, Vec<Vec<String>>) {
    let out = dir.join(format!("{backend:?}"));
    let opts = nsp::sweep::SweepOptions {
        out: out.clone(),
        backend,
        shard: nsp::sweep::Shard::WHOLE,
        force: false,
        quiet: true,
        stop: None,
    };
    let summary = nsp::sweep::run(sweep_spec(), &opts).unwrap();
    let text = std::fs::read_to_string(out.join("results.csv")).unwrap();
    (summary, nsp::sweep::table::parse_csv(&text))
}

#[test]
fn a_gpu_sweep_runs_a_topology_as_one_batch_with_the_cpu_rows() {
    if gpu_batch(instances()[..1].to_vec()).is_none() {
        return;
    }
    let dir = common::cli::scratch("gpu-batch-sweep");
    let (gpu, gpu_rows) = sweep(&dir, nsp::Backend::Gpu);
    let (_, cpu_rows) = sweep(&dir, nsp::Backend::Cpu);
    assert!(gpu.engine.contains("batch of 4"), "{}", gpu.engine);
    assert_eq!(gpu.growths, 1);
    assert_eq!(gpu_rows.len(), 5, "header and four rows");
    let header = &gpu_rows[0];
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    let measures = ["visual_mean", "motor_std"];
    let close = |g: &[Vec<String>], c: &[Vec<String>]| {
        g.iter().zip(c).skip(1).all(|(g, c)| {
            measures.iter().all(|m| {
                let (x, y): (f64, f64) = (g[col(m)].parse().unwrap(), c[col(m)].parse().unwrap());
                (x - y).abs() <= 1e-3
            }) && g[col("status")] == "ok"
                && g[..col("seed") + 1] == c[..col("seed") + 1]
        })
    };
    assert!(
        close(&gpu_rows, &cpu_rows),
        "gpu {gpu_rows:?}\ncpu {cpu_rows:?}"
    );
    // The comparison catches measures of the wrong run: each row given the
    // next row's measures (the runs' measures differ).
    let mut shifted = cpu_rows.clone();
    for i in 1..shifted.len() {
        let from = 1 + i % (shifted.len() - 1);
        for m in measures {
            shifted[i][col(m)] = cpu_rows[from][col(m)].clone();
        }
    }
    assert!(
        !close(&gpu_rows, &shifted),
        "the runs' measures do not differ"
    );
}
