//! Structural plasticity (equations.md section 13): the rewired topology
//! is the same link by link on the reference, the multi-core engine (any
//! thread count) and the GPU; the pruning rule against a hand computation;
//! the fan-in budget; checkpoint resume; models without plasticity
//! unchanged; bad fields refused with their JSON path.

mod common;

use nsp::csr::Csr;
use nsp::engine::cpu::CpuEngine;
use nsp::engine::gpu::GpuOptions;
use nsp::engine::parallel::{ParallelEngine, ParallelOptions};
use nsp::engine::Engine;
use nsp::growth::plasticity::{count_below, prune_row, rewire};
use nsp::model::{Model, Plasticity};
use nsp::network::Network;
use nsp::schedule::Schedule;
use nsp::simulation::{Observer, Simulation};
use nsp::state::State;
use serde_json::json;
use std::path::Path;
use std::process::Command;

/// A retina pulsed in two places (clamps) feeding an 8x8 sheet through a
/// learning, plastic gaussian class, plus a fixed lateral class.
fn model_json(seed: u64, plastic: serde_json::Value) -> serde_json::Value {
    json!({
        "name": "plastic_test",
        "seed": seed,
        "neuron": {"decay": 0.3},
        "areas": [
            {"name": "retina", "size": [8, 8], "kind": "input"},
            {"name": "sheet", "size": [8, 8], "kind": "cortical",
             "calibration": {"mode": "fan_in", "excitatory": 4.0, "inhibitory": 4.0}}
        ],
        "links": [
            {"name": "r2s", "from": "retina", "to": "sheet",
             "connectivity": {"type": "gaussian", "range": 3.0, "sigma": 2.0, "peak": 0.9},
             "classes": [{"name": "exc", "weight": {"uniform": [0.0, 0.4]},
                          "learn": {"rate": 0.3, "theta_post": 0.05, "theta_pre": 0.1,
                                    "rule": [1.0, -1.0, 0.0, -0.5]},
                          "plasticity": plastic}]},
            {"name": "s2s", "from": "sheet", "to": "sheet",
             "connectivity": {"type": "inhibitory_gaussian", "range": 2.0, "sigma": 1.5},
             "classes": [{"name": "inh", "sign": "inhibitory", "weight": {"constant": 0.5}}]}
        ],
        "clamps": [
            {"area": "retina", "rect": [0, 0, 7, 7], "value": 0.0},
            {"area": "retina", "rect": [1, 1, 3, 3], "value": 1.0, "schedule": {"start": 0, "every": 6}},
            {"area": "retina", "rect": [4, 3, 6, 6], "value": 1.0, "schedule": {"start": 3, "every": 6}}
        ]
    })
}

fn rule_json() -> serde_json::Value {
    json!({"schedule": {"start": 0, "every": 10, "end": 120}, "prune_below": 0.15,
           "for_cycles": 5, "fan_in": 14, "grow_per_event": 3})
}

fn model(seed: u64) -> Model {
    Model::from_value(model_json(seed, rule_json())).expect("valid model")
}

/// Runs `cycles` cycles of `model` on `engine`; returns the simulation.
fn run(model: &Model, engine: Box<dyn Engine>, cycles: u64) -> Simulation {
    let mut sim = Simulation::new(model, engine);
    let none: &mut [&mut dyn Observer<Error = nsp::EngineError>] = &mut [];
    sim.run_until(cycles, none, |_| true).expect("runs");
    sim
}

/// Each class' links as the simulation holds them now: topology from the
/// simulation, weights from its engine.
fn links_now(sim: &mut Simulation, net: &Network) -> Vec<Csr> {
    let now = sim.network_now(net).into_owned();
    now.classes
        .iter()
        .enumerate()
        .map(|(k, c)| Csr {
            weights: sim.engine.read_weights(k).expect("weights"),
            ..c.csr.clone()
        })
        .collect()
}

/// The first difference in topology (row pointers, columns) between two
/// sets of classes, or `None`.
fn first_link_difference(a: &[Csr], b: &[Csr]) -> Option<String> {
    if a.len() != b.len() {
        return Some(format!("{} classes vs {}", a.len(), b.len()));
    }
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        if x.row_ptr != y.row_ptr {
            let r = (0..x.rows.min(y.rows))
                .find(|&i| x.row(i) != y.row(i))
                .unwrap_or(0);
            return Some(format!("class {k}: row {r} differs in its link count"));
        }
        if let Some(l) = (0..x.col_idx.len()).find(|&l| x.col_idx[l] != y.col_idx[l]) {
            return Some(format!(
                "class {k} link {l}: column {} vs {}",
                x.col_idx[l], y.col_idx[l]
            ));
        }
    }
    None
}

/// The first weight that differs by more than `tol` (0: bit for bit).
fn first_weight_difference(a: &[Csr], b: &[Csr], tol: f32) -> Option<String> {
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        if x.weights.len() != y.weights.len() {
            return Some(format!("class {k}: weight counts differ"));
        }
        for (l, (u, v)) in x.weights.iter().zip(&y.weights).enumerate() {
            let same = if tol == 0.0 {
                u.to_bits() == v.to_bits()
            } else {
                (u - v).abs() <= tol
            };
            if !same {
                return Some(format!("class {k} link {l}: {u:e} vs {v:e}"));
            }
        }
    }
    None
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool")
}

const CYCLES: u64 = 125;

#[test]
fn rewiring_happens_and_the_other_class_keeps_its_links() {
    let m = model(7);
    let net = nsp::growth::grow(&m).unwrap();
    let mut sim = run(&m, Box::new(CpuEngine::new(net.clone())), CYCLES);
    let links = links_now(&mut sim, &net);
    let p = sim.plasticity.as_ref().expect("plastic");
    let counts = &p.classes[0].link_counts;
    // Events after cycles 0, 10, ..., 120.
    assert_eq!(
        counts.iter().map(|c| c[0]).collect::<Vec<_>>(),
        (0..=120).step_by(10).collect::<Vec<u64>>()
    );
    assert_eq!(counts.last().unwrap()[1] as usize, links[0].nnz());
    assert_ne!(links[0].col_idx, net.classes[0].csr.col_idx, "no rewiring");
    assert!(
        counts
            .iter()
            .any(|c| (c[1] as usize) < net.classes[0].csr.nnz()),
        "no attrition: {counts:?}"
    );
    assert_eq!(links[1].row_ptr, net.classes[1].csr.row_ptr);
    assert_eq!(links[1].col_idx, net.classes[1].csr.col_idx);
}

#[test]
fn engines_give_the_reference_links() {
    for seed in [7, 8] {
        let m = model(seed);
        let net = nsp::growth::grow(&m).unwrap();
        let mut reference = run(&m, Box::new(CpuEngine::new(net.clone())), CYCLES);
        let want = links_now(&mut reference, &net);
        let want_counts = reference.plasticity.as_ref().unwrap().classes[0]
            .link_counts
            .clone();
        for threads in [1, 2, 3] {
            let tiny = ParallelOptions {
                chunk_rows: 3,
                sequential_below: 0,
                ..ParallelOptions::default()
            };
            for opts in [ParallelOptions::default(), tiny] {
                let mut sim = pool(threads).install(|| {
                    let e = ParallelEngine::try_new(net.clone(), opts).unwrap();
                    run(&m, Box::new(e), CYCLES)
                });
                let got = links_now(&mut sim, &net);
                assert_eq!(
                    first_link_difference(&want, &got),
                    None,
                    "{threads} threads"
                );
                assert_eq!(first_weight_difference(&want, &got, 0.0), None);
                assert_eq!(
                    sim.plasticity.as_ref().unwrap().classes[0].link_counts,
                    want_counts
                );
            }
        }
        let Some(gpu) = common::gpu_or_skip(net.clone(), GpuOptions::default()) else {
            return;
        };
        let mut sim = run(&m, Box::new(gpu), CYCLES);
        let got = links_now(&mut sim, &net);
        assert_eq!(first_link_difference(&want, &got), None, "gpu, seed {seed}");
        assert_eq!(first_weight_difference(&want, &got, 1e-4), None, "gpu");
        assert_eq!(
            sim.plasticity.as_ref().unwrap().classes[0].link_counts,
            want_counts
        );
    }
}

#[test]
fn comparators_catch_a_wrong_input() {
    let m = model(7);
    let net = nsp::growth::grow(&m).unwrap();
    let mut sim = run(&m, Box::new(CpuEngine::new(net.clone())), 30);
    let want = links_now(&mut sim, &net);
    assert_eq!(first_link_difference(&want, &want.clone()), None);
    // A column moved.
    let mut cols = want.clone();
    let mut c: Vec<u32> = cols[0].col_idx.to_vec();
    c[5] = (c[5] + 1) % 64;
    cols[0].col_idx = c.into();
    assert!(first_link_difference(&want, &cols).is_some());
    // A link moved from one row to the next.
    let mut rows = want.clone();
    let mut rp: Vec<u32> = rows[0].row_ptr.to_vec();
    rp[1] -= 1;
    rows[0].row_ptr = rp.into();
    assert!(first_link_difference(&want, &rows).is_some());
    // Weights: one ulp for bits, 1e-3 for the tolerance.
    let mut w = want.clone();
    w[0].weights[3] = f32::from_bits(w[0].weights[3].to_bits() + 1);
    assert!(first_weight_difference(&want, &w, 0.0).is_some());
    w[0].weights[3] += 1e-3;
    assert!(first_weight_difference(&want, &w, 1e-4).is_some());
}

fn rule(fan_in: Option<u32>, grow: u32) -> Plasticity {
    Plasticity {
        schedule: Schedule::new(0, 1, None),
        prune_below: 0.1,
        for_cycles: 3,
        fan_in,
        grow_per_event: grow,
        initial_weight: None,
    }
}

#[test]
fn pruning_matches_a_hand_computation() {
    let r = rule(None, 0);
    // Counting: below (c < 0.1) adds one, at or above resets.
    let mut z = vec![0, 2, 5, 1];
    count_below(&r, &[0.05, 0.1, 0.0999, 0.5], &mut z);
    assert_eq!(z, vec![1, 0, 6, 0]);
    // Attrition: z >= 3 dies, in order.
    let mut row = vec![(0, 0.0, 3), (2, 0.9, 0), (3, 0.01, 2), (5, 0.05, 7)];
    prune_row(&r, &mut row);
    assert_eq!(row, vec![(2, 0.9, 0), (3, 0.01, 2)]);
    // Budget 2: the two largest weights stay (a tie keeps the earlier).
    let b = rule(Some(2), 0);
    let mut row = vec![(0, 0.3, 0), (1, 0.5, 0), (2, 0.3, 0), (4, 0.2, 0)];
    prune_row(&b, &mut row);
    assert_eq!(row, vec![(0, 0.3, 0), (1, 0.5, 0)]);
    // The same through `rewire` on a model's class: row 0 loses its
    // link with z = 3, row 1 keeps both.
    let mut m = model(7);
    m.links[0].classes[0].plasticity = Some(r);
    let mut rows: Vec<Vec<(u32, f32)>> = vec![Vec::new(); 64];
    rows[0] = vec![(0, 0.0), (9, 0.5)];
    rows[1] = vec![(1, 0.02), (2, 0.2)];
    let csr = Csr::from_rows(64, &rows);
    let (new, z) = rewire(&m, (0, 0), 0, &csr, &[3, 0, 2, 0]).unwrap();
    assert_eq!(&new.row_ptr[..3], &[0, 1, 3]);
    assert_eq!(&new.col_idx[..], &[9, 1, 2]);
    assert_eq!(new.weights, vec![0.5, 0.02, 0.2]);
    assert_eq!(z, vec![0, 2, 0]);
}

#[test]
fn growth_is_the_connectivity_function_and_keeps_the_budget() {
    // A class with no links (all pruned) regrows: every new link is one
    // initial growth could make (within range), no column twice, at most
    // G per row per event and B per row.
    let mut m = model(9);
    m.links[0].classes[0].plasticity = Some(rule(Some(5), 4));
    let net = nsp::growth::grow(&m).unwrap();
    let grown = &net.classes[0].csr;
    let empty = Csr::empty(64, 64);
    let (new, z) = rewire(&m, (0, 0), 42, &empty, &[]).unwrap();
    assert!(new.nnz() > 0);
    assert!(z.iter().all(|&z| z == 0));
    for i in 0..64 {
        let cols: Vec<u32> = new.row(i).map(|l| new.col_idx[l]).collect();
        assert!(cols.len() <= 4, "row {i}: {cols:?}");
        assert!(cols.windows(2).all(|w| w[0] < w[1]), "row {i}: {cols:?}");
        let (x, y) = ((i % 8) as f64, (i / 8) as f64);
        for &c in &cols {
            let (u, v) = ((c % 8) as f64, (c / 8) as f64);
            assert!(
                (x - u).abs() <= 3.0 && (y - v).abs() <= 3.0,
                "row {i} col {c}"
            );
        }
    }
    // Deterministic, and another event draws other links.
    let (again, _) = rewire(&m, (0, 0), 42, &empty, &[]).unwrap();
    assert_eq!(again, new);
    let (other, _) = rewire(&m, (0, 0), 43, &empty, &[]).unwrap();
    assert_ne!(other.col_idx, new.col_idx);
    // Budget: rows already at B grow nothing; rows over B are cut to B.
    let below = vec![0; grown.nnz()];
    let (cut, _) = rewire(&m, (0, 0), 42, grown, &below).unwrap();
    assert!((0..64).all(|i| cut.row(i).len() <= 5));
}

/// Checks after every cycle that no row of the plastic class holds more
/// than the budget once an event has run.
struct Budget<'a> {
    net: &'a Network,
    fan_in: usize,
    events: usize,
}

impl Observer for Budget<'_> {
    type Error = nsp::EngineError;
    fn fires(&self, _t: u64) -> bool {
        true
    }
    fn observe(&mut self, t: u64, sim: &mut Simulation) -> Result<(), Self::Error> {
        if t.is_multiple_of(10) && t <= 120 {
            self.events += 1;
            let now = sim.network_now(self.net);
            let csr = &now.classes[0].csr;
            let worst = (0..csr.rows).map(|i| csr.row(i).len()).max().unwrap();
            assert!(
                worst <= self.fan_in,
                "after cycle {t}: a row of {worst} links"
            );
        }
        Ok(())
    }
}

#[test]
fn fan_in_budget_is_never_exceeded() {
    for (seed, fan_in) in [(3u64, 14u32), (4, 9)] {
        let mut j = rule_json();
        j["fan_in"] = json!(fan_in);
        j["grow_per_event"] = json!(6);
        let m = Model::from_value(model_json(seed, j)).unwrap();
        let net = nsp::growth::grow(&m).unwrap();
        let start_max = (0..64)
            .map(|i| net.classes[0].csr.row(i).len())
            .max()
            .unwrap();
        assert!(
            start_max > fan_in as usize,
            "the budget must bind at the start"
        );
        let mut sim = Simulation::new(&m, Box::new(CpuEngine::new(net.clone())));
        let mut b = Budget {
            net: &net,
            fan_in: fan_in as usize,
            events: 0,
        };
        sim.run_until(CYCLES, &mut [&mut b], |_| true).unwrap();
        assert_eq!(b.events, 13);
    }
}

fn states_equal(a: &State, b: &State) -> bool {
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    a.areas.len() == b.areas.len()
        && a.areas.iter().zip(&b.areas).all(|(x, y)| {
            nsp::Stage::ALL
                .iter()
                .all(|&s| bits(&x.stage(s)) == bits(&y.stage(s)))
        })
        && a.weights.len() == b.weights.len()
        && a.weights
            .iter()
            .zip(&b.weights)
            .all(|(x, y)| bits(x) == bits(y))
}

#[test]
fn a_model_without_plasticity_runs_as_before() {
    // The same model with no rule, and with a rule whose development
    // period starts after the run: bit-identical, and the first one has
    // no plasticity at all.
    let plain = {
        let mut j = model_json(5, json!(null));
        j["links"][0]["classes"][0]
            .as_object_mut()
            .unwrap()
            .remove("plasticity");
        Model::from_value(j).unwrap()
    };
    let mut late = rule_json();
    late["schedule"] = json!({"start": 1000, "every": 10});
    let late = Model::from_value(model_json(5, late)).unwrap();
    let net = nsp::growth::grow(&plain).unwrap();
    let mut a = run(&plain, Box::new(CpuEngine::new(net.clone())), 60);
    assert!(a.plasticity.is_none());
    let mut b = run(&late, Box::new(CpuEngine::new(net.clone())), 60);
    assert!(b.plasticity.is_some());
    let (sa, sb) = (a.engine.state().unwrap(), b.engine.state().unwrap());
    assert!(states_equal(&sa, &sb));
    // The check sees a difference: the plastic run differs.
    let m = model(5);
    let mut c = run(&m, Box::new(CpuEngine::new(net.clone())), 60);
    assert!(!states_equal(&sa, &c.engine.state().unwrap()));
    // The resolved model of a plain run keeps no plasticity key.
    let text = serde_json::to_string(&plain.resolved()).unwrap();
    assert!(!text.contains("plasticity"));
}

fn nsp(dir: &Path, args: &[&str]) -> (i32, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_nsp"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("nsp runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_plasticity_fields_exit_2_with_their_path() {
    let dir = common::cli::scratch("plasticity_bad");
    let path = "links[0].classes[0].plasticity";
    let cases = [
        (
            json!({"schedule": {"every": 0}}),
            format!("{path}.schedule.every"),
        ),
        (
            json!({"schedule": {"every": 5}, "prune_below": 1.5}),
            format!("{path}.prune_below"),
        ),
        (
            json!({"schedule": {"every": 5}, "for_cycles": 0}),
            format!("{path}.for_cycles"),
        ),
        (
            json!({"schedule": {"every": 5}, "initial_weight": -0.1}),
            format!("{path}.initial_weight"),
        ),
        (
            json!({"schedule": {"every": 5}, "fan_in": -3}),
            format!("{path}.fan_in"),
        ),
        (
            json!({"schedule": {"every": 5}, "grow": 3}),
            path.to_string(),
        ),
        (json!({"prune_below": 0.1}), path.to_string()),
    ];
    for (i, (rule, want)) in cases.iter().enumerate() {
        let file = dir.join(format!("bad{i}.json"));
        std::fs::write(&file, model_json(1, rule.clone()).to_string()).unwrap();
        let (code, err) = nsp(&dir, &["inspect", file.to_str().unwrap()]);
        assert_eq!(code, 2, "case {i}: {err}");
        assert!(
            err.contains(want.as_str()),
            "case {i}: want {want} in {err}"
        );
    }
    // The good rule passes the same check.
    let file = dir.join("good.json");
    std::fs::write(&file, model_json(1, rule_json()).to_string()).unwrap();
    let (code, err) = nsp(&dir, &["inspect", file.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}

fn file(dir: &Path, rel: &str) -> Vec<u8> {
    std::fs::read(dir.join(rel)).unwrap_or_else(|e| panic!("{}: {e}", dir.join(rel).display()))
}

fn manifest_counts(dir: &Path) -> serde_json::Value {
    let m: serde_json::Value = serde_json::from_slice(&file(dir, "manifest.json")).unwrap();
    m["link_counts"].clone()
}

#[test]
fn checkpoint_resume_equals_an_uninterrupted_run() {
    let dir = common::cli::scratch("plasticity_resume");
    let model = dir.join("model.json");
    // Counters that span several events, so the checkpoint's matter.
    let mut rule = rule_json();
    rule["for_cycles"] = json!(25);
    std::fs::write(&model, model_json(7, rule).to_string()).unwrap();
    let m = model.to_str().unwrap();
    let whole = dir.join("whole");
    let args = ["--cycles", "125", "--backend", "cpu", "--no-frames", "-q"];
    let mut a = vec!["run", m, "--checkpoint-every", "55", "--out"];
    a.push(whole.to_str().unwrap());
    a.extend(args);
    let (code, err) = nsp(&dir, &a);
    assert_eq!(code, 0, "{err}");
    // Cycle 55: between two events, with counters under way.
    let ck = whole.join("checkpoints/cycle_000055");
    let below = file(&ck, "links/r2s.exc.below.npy");
    assert!(below.len() > 128);
    let resumed = dir.join("resumed");
    let (code, err) = nsp(
        &dir,
        &[
            "resume",
            ck.to_str().unwrap(),
            "-q",
            "--backend",
            "cpu",
            "--no-frames",
            "--out",
            resumed.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{err}");
    for f in ["links/final/r2s.exc.npz", "links/final/s2s.inh.npz"] {
        assert!(
            file(&whole, f) == file(&resumed, f),
            "{f} differs after resume"
        );
    }
    let counts = manifest_counts(&whole);
    assert_eq!(counts["r2s.exc"].as_array().unwrap().len(), 13);
    assert_eq!(counts, manifest_counts(&resumed));
    // The comparison catches a wrong checkpoint: with the counters zeroed
    // the resumed run prunes later and ends with other links.
    let bad = dir.join("bad_ck");
    std::fs::create_dir_all(bad.join("areas")).unwrap();
    std::fs::create_dir_all(bad.join("links")).unwrap();
    for e in walk(&ck) {
        let rel = e.strip_prefix(&ck).unwrap();
        std::fs::copy(&e, bad.join(rel)).unwrap();
    }
    let z = nsp::record::npy::read_npy::<i64>(&ck.join("links/r2s.exc.below.npy")).unwrap();
    assert!(
        z.data.iter().any(|&v| v > 0),
        "no counter under way at the checkpoint"
    );
    let zeros = vec![0i64; z.data.len()];
    let p = bad.join("links/r2s.exc.below.npy");
    std::fs::remove_file(&p).unwrap();
    nsp::record::npy::write_i64(&p, &[zeros.len()], &zeros).unwrap();
    let wrong = dir.join("wrong");
    let (code, err) = nsp(
        &dir,
        &[
            "resume",
            bad.to_str().unwrap(),
            "-q",
            "--backend",
            "cpu",
            "--no-frames",
            "--out",
            wrong.to_str().unwrap(),
        ],
    );
    assert_eq!(code, 0, "{err}");
    assert!(file(&whole, "links/final/r2s.exc.npz") != file(&wrong, "links/final/r2s.exc.npz"));
    let _ = std::fs::remove_dir_all(&dir);
}

fn walk(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}
