//! `nsp bench`: the traffic model, the copy probe, the rows, the table and
//! the CLI's JSON lines. (The profiling runs are in benches/timing.rs, see
//! docs/benchmarks.md.)

use nsp::bench::{self, BenchOptions};
use nsp::csr::Csr;
use nsp::engine::parallel::{Kernel, LinkBytes, ParallelEngine, ParallelOptions};
use nsp::engine::{Backend, Engine};
use nsp::model::{AreaKind, Learn, Model, NeuronParams, Sign};
use nsp::network::{AreaNet, ClassNet, Network};
use nsp::schedule::Schedule;

/// in (4 nodes, input) -> a (3 nodes, every 2 cycles from 0) with 5 links
/// that learn every 3 cycles from 0; a -> a with 2 links.
fn tiny() -> Network {
    let area = |name: &str, n: usize, kind, schedule| AreaNet {
        name: name.into(),
        width: n,
        height: 1,
        kind,
        schedule,
        neuron: NeuronParams::default(),
        updating: true,
        subnodes: vec![],
        stable_difference: None,
    };
    let class = |name: &str, from, to, csr: Csr, learn: Option<Learn>| ClassNet {
        name: name.into(),
        link: 0,
        class: 0,
        from,
        to,
        sign: Sign::Excitatory,
        threshold: 0.0,
        priority: 1.0,
        scale: 1.0,
        learn,
        csr,
        learning: true,
        delay: 0,
        subnode: None,
    };
    let in2a = Csr::from_rows(
        4,
        &[
            vec![(0, 0.5), (1, 0.5)],
            vec![(2, 0.5)],
            vec![(1, 0.5), (3, 0.5)],
        ],
    );
    let a2a = Csr::from_rows(3, &[vec![(1, 0.5)], vec![], vec![(0, 0.5)]]);
    Network {
        seed: 1,
        areas: vec![
            area("in", 4, AreaKind::Input, Schedule::every_cycle()),
            area("a", 3, AreaKind::Cortical, Schedule::new(0, 2, None)),
        ],
        classes: vec![
            class(
                "in2a",
                0,
                1,
                in2a,
                Some(Learn {
                    schedule: Schedule::new(0, 3, None),
                    rate: 0.1,
                    theta_post: 0.04,
                    theta_pre: 0.1,
                    rule: [1.0, -1.0, 0.0, 0.0],
                }),
            ),
            class("a2a", 1, 1, a2a, None),
        ],
    }
}

#[test]
fn traffic_counts_what_a_cycle_must_move() {
    let net = tiny();
    // t = 0: a updates and in2a learns. CSR of both classes (8 B a link,
    // 4 B a row pointer), in2a's weights written, a's 3 nodes (44 B each),
    // the outputs of in (4 nodes) and a (3 nodes) read.
    let csr = 8 * 5 + 4 * 4 + 8 * 2 + 4 * 4;
    let t0 = bench::traffic(&net, 0);
    assert_eq!(t0.bytes, csr + 4 * 5 + 44 * 3 + 4 * (4 + 3));
    assert_eq!(t0.synapse_updates, 5 + 2 + 5);
    // t = 1: nothing fires.
    assert_eq!(bench::traffic(&net, 1), bench::Traffic::default());
    // t = 2: a updates, no learning.
    let t2 = bench::traffic(&net, 2);
    assert_eq!(t2.bytes, csr + 44 * 3 + 4 * (4 + 3));
    assert_eq!(t2.synapse_updates, 7);
    // t = 3: only learning: its CSR is read as well, and its source.
    let t3 = bench::traffic(&net, 3);
    assert_eq!(t3.bytes, 8 * 5 + 4 * 4 + 4 * 5 + 4 * 4);
    assert_eq!(t3.synapse_updates, 5);
    let (b, u) = bench::mean_traffic(&net, 0, 4);
    assert_eq!(b, (t0.bytes + t2.bytes + t3.bytes) as f64 / 4.0);
    assert_eq!(u, 24.0 / 4.0);
}

#[test]
fn traffic_counts_the_column_bytes_an_engine_reads() {
    let net = tiny();
    // t = 0 with 2-byte columns for class 0 (in2a, 5 links) only: 2 bytes
    // less for each of its links, read once (input and learning share it).
    let wide = bench::traffic(&net, 0).bytes;
    let lb = |column, weight| LinkBytes { column, weight };
    let narrow = bench::traffic_with(&net, 0, &|k| lb(if k == 0 { 2 } else { 4 }, 4)).bytes;
    assert_eq!(wide - narrow, 2 * 5);
    // A wrong count is seen: every class narrow is 2 bytes a link less.
    let all = bench::traffic_with(&net, 0, &|_| lb(2, 4)).bytes;
    assert_eq!(wide - all, 2 * (5 + 2));
    assert_ne!(all, narrow);
    // A class multiplied by one shared weight streams no weights: class 1
    // (2 links) 4 bytes a link less.
    let shared = bench::traffic_with(&net, 0, &|k| lb(4, if k == 1 { 0 } else { 4 })).bytes;
    assert_eq!(wide - shared, 4 * 2);
}

#[test]
fn copy_probe_measures_something() {
    let gbs = bench::copy_probe(8, 2);
    assert!(gbs.is_finite() && gbs > 0.01, "{gbs}");
}

#[test]
fn bench_inputs_cover_every_input_area_with_values_in_0_1() {
    let model = Model::load(None).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    let inputs = bench::bench_inputs(&model, &net);
    let inputs_areas: Vec<usize> = (0..net.areas.len())
        .filter(|&a| !net.areas[a].is_neural())
        .collect();
    let mut got: Vec<usize> = inputs.iter().map(|(a, _)| *a).collect();
    got.sort();
    assert_eq!(got, inputs_areas);
    for (a, v) in &inputs {
        assert_eq!(v.len(), net.areas[*a].nodes());
        assert!(v.iter().all(|x| (0.0..=1.0).contains(x)));
    }
    // Some retina cell sees the scene.
    assert!(inputs.iter().any(|(_, v)| v.iter().any(|&x| x > 0.0)));
}

#[test]
fn run_fills_every_field_of_a_row() {
    let opts = BenchOptions {
        models: vec![],
        engines: vec![Backend::Cpu],
        cycles: 20,
        warmup: 3,
        profile: false,
        cpu: ParallelOptions::default(),
    };
    let rows = bench::run(&opts).unwrap();
    assert_eq!(rows.len(), 1);
    let r = &rows[0];
    let model = Model::load(None).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    assert_eq!(r.model, "neurobot2");
    assert_eq!(r.engine, "cpu");
    assert!(r.adapter.contains("parallel"), "{}", r.adapter);
    assert_eq!(
        (r.nodes, r.synapses, r.learning_synapses),
        (net.nodes(), net.synapses(), net.learning_synapses())
    );
    // The multi-core engine's bytes: 16-bit columns and shared weights
    // where its sliced copies keep them.
    let links = |k: usize| nsp::engine::parallel::link_bytes(&net, k);
    let (bytes, updates) = bench::mean_traffic_with(&net, 3, 23, &links);
    assert_eq!(r.bytes, bytes.round() as usize);
    // Neurobot II's areas are small: with a vector kernel every class with
    // a whole slice of rows reads 2-byte columns from its sliced copy, and
    // no weights where they are all one value; the sender (6 rows) reads
    // its CSR arrays.
    if Kernel::Auto.resolve() != Kernel::Scalar {
        for (k, c) in net.classes.iter().enumerate() {
            let w = &c.csr.weights;
            let shared = c.learn.is_none() && w.iter().all(|x| x.to_bits() == w[0].to_bits());
            let want = if c.csr.rows >= 16 {
                LinkBytes {
                    column: 2,
                    weight: if shared { 0 } else { 4 },
                }
            } else {
                LinkBytes::CSR
            };
            assert_eq!(links(k), want, "{}", c.name);
        }
        assert!(bytes < bench::mean_traffic(&net, 3, 23).0);
    }
    for x in [
        r.growth_s,
        r.s_per_cycle,
        r.synapse_updates_per_s,
        r.gb_per_s,
        r.probe_gb_per_s,
    ] {
        assert!(x.is_finite() && x > 0.0, "{r:?}");
    }
    assert!((r.synapse_updates_per_s * r.s_per_cycle / updates - 1.0).abs() < 1e-9);
    assert!((r.gb_per_s * r.s_per_cycle * 1e9 / bytes - 1.0).abs() < 1e-9);
    let table = bench::table(&rows);
    assert!(
        table.lines().count() == 3 && table.contains("neurobot2") && table.contains("world step"),
        "{table}"
    );
}

#[test]
fn profile_splits_the_cycles_and_changes_no_result() {
    // Neurobot II's areas update every other cycle, so a cycle without
    // work (only some learning) is among the profiled ones.
    let model = Model::load(None).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    let inputs = bench::bench_inputs(&model, &net);
    for opts in [
        ParallelOptions::default(),
        // Tiny chunks and no sequential cycles: every cycle a parallel pass.
        ParallelOptions {
            chunk_links: 64,
            chunk_rows: 16,
            sequential_below: 0,
            ..ParallelOptions::default()
        },
    ] {
        let mut plain = ParallelEngine::try_new(net.clone(), opts).unwrap();
        let mut profiled = ParallelEngine::try_new(net.clone(), opts).unwrap();
        assert!(profiled.profile().is_none());
        for (a, v) in &inputs {
            plain.set_output(*a, v).unwrap();
            profiled.set_output(*a, v).unwrap();
        }
        plain.run(0, 5).unwrap();
        profiled.run(0, 5).unwrap();
        profiled.set_profiling(true);
        plain.run(5, 45).unwrap();
        profiled.run(5, 45).unwrap();
        let a = plain.state().unwrap();
        let b = profiled.state().unwrap();
        for (x, y) in a.areas.iter().zip(&b.areas) {
            assert_eq!(x.refractory, y.refractory);
            for ((_, u), (_, v)) in x.float_stages().zip(y.float_stages()) {
                let bits = |v: &[f32]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(u), bits(v));
            }
        }
        for (x, y) in a.weights.iter().zip(&b.weights) {
            assert!(x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()));
        }
        let p = profiled.profile().unwrap();
        assert_eq!(p.cycles, 40);
        assert_eq!(p.threads, rayon::current_num_threads());
        if opts.sequential_below == 0 {
            assert_eq!(p.sequential_cycles, 0);
        }
        assert!(p.step_s > 0.0 && p.pass_s > 0.0 && p.busy_s > 0.0, "{p:?}");
        assert!(p.prepare_s + p.pass_s <= p.step_s * (1.0 + 1e-9), "{p:?}");
        assert!(p.step_s >= p.prepare_s + p.pass_s - 1e-12, "{p:?}");
        assert!(
            (p.finish_s - (p.step_s - p.prepare_s - p.pass_s)).abs() < 1e-6,
            "{p:?}"
        );
        assert_eq!(p.areas.len(), net.areas.len());
        assert_eq!(p.classes.len(), net.classes.len());
        // Every neural area updated, and every class summed or learned.
        for (area, ap) in net.areas.iter().zip(&p.areas) {
            assert_eq!(ap.name, area.name);
            assert_eq!(ap.update_s > 0.0, area.is_neural(), "{ap:?}");
            assert!(ap.input_s >= 0.0 && ap.learn_s >= 0.0);
        }
        for (c, cp) in net.classes.iter().zip(&p.classes) {
            assert_eq!((cp.name.as_str(), cp.links), (c.name.as_str(), c.csr.nnz()));
            assert_eq!(cp.learn_s > 0.0, c.learn.is_some(), "{cp:?}");
            assert!(cp.input_s > 0.0, "{cp:?}");
        }
        let parts: f64 = p
            .areas
            .iter()
            .map(|a| a.input_s + a.update_s + a.learn_s)
            .sum();
        assert!(parts <= p.busy_s * (1.0 + 1e-9), "{parts} > {}", p.busy_s);
        let text = bench::profile_table("neurobot2", &p);
        assert!(
            text.contains("node update") && text.contains("visual"),
            "{text}"
        );
        // Off again: no counters.
        profiled.set_profiling(false);
        assert!(profiled.profile().is_none());
    }
}

#[test]
fn the_profile_names_the_loads_kernels() {
    // Each sliced class' kernel name says how its `t_j` are fetched.
    let model = Model::load(None).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    for kernel in Kernel::VECTOR {
        if !kernel.available() {
            continue;
        }
        let opts = ParallelOptions {
            kernel,
            ..ParallelOptions::default()
        };
        let mut e = ParallelEngine::try_new(net.clone(), opts).unwrap();
        e.set_profiling(true);
        e.run(0, 4).unwrap();
        let p = e.profile().unwrap();
        let sliced: Vec<&str> = p
            .classes
            .iter()
            .map(|c| c.kernel.as_str())
            .filter(|k| k.starts_with("sliced"))
            .collect();
        assert!(!sliced.is_empty(), "{kernel:?}");
        let width = if kernel.isa() == Kernel::Avx512 {
            "sliced512"
        } else {
            "sliced256"
        };
        for k in sliced {
            assert!(k.starts_with(width), "{kernel:?}: {k}");
            assert_eq!(k.ends_with("/ld"), kernel.loads(), "{kernel:?}: {k}");
        }
    }
}

#[test]
fn bench_profile_rows_carry_a_profile_in_json() {
    let out = assert_cmd::Command::cargo_bin("nsp")
        .unwrap()
        .args([
            "bench",
            "--cycles",
            "6",
            "--warmup",
            "2",
            "--json",
            "--profile",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let v: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    let p = &v["profile"];
    assert_eq!(p["cycles"], 6, "{v}");
    assert!(p["areas"].as_array().is_some_and(|a| !a.is_empty()), "{v}");
    assert!(p["idle_s"].as_f64().is_some(), "{v}");
    // Without --profile, no profile key.
    let plain = assert_cmd::Command::cargo_bin("nsp")
        .unwrap()
        .args(["bench", "--cycles", "2", "--warmup", "0", "--json"])
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_str(
        String::from_utf8(plain.stdout)
            .unwrap()
            .lines()
            .next()
            .unwrap(),
    )
    .unwrap();
    assert!(v.get("profile").is_none(), "{v}");
    // And the table form prints the breakdown.
    let table = assert_cmd::Command::cargo_bin("nsp")
        .unwrap()
        .args(["bench", "--cycles", "4", "--warmup", "1", "--profile"])
        .output()
        .unwrap();
    let text = String::from_utf8(table.stdout).unwrap();
    assert!(
        text.contains("node update") && text.contains("idle"),
        "{text}"
    );
}

/// A batch far past the memory (edelman x 100000: terabytes by the
/// estimate) is exit 2 before any instance is built.
#[test]
fn a_batch_that_cannot_fit_is_refused_before_it_is_built() {
    let model = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/bench/edelman.json");
    let out = assert_cmd::Command::cargo_bin("nsp")
        .unwrap()
        .args(["bench", model, "--cycles", "1", "--warmup", "0"])
        .args(["--batch", "100000"])
        .timeout(std::time::Duration::from_secs(60))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--batch 100000") && err.contains("memory"),
        "{err}"
    );
}

#[test]
fn a_model_that_cannot_be_read_is_an_error() {
    let opts = BenchOptions {
        models: vec!["/no/such/model.json".into()],
        engines: vec![Backend::Cpu],
        cycles: 1,
        warmup: 0,
        profile: false,
        cpu: ParallelOptions::default(),
    };
    let e = bench::run(&opts).unwrap_err();
    assert!(e.to_string().contains("/no/such/model.json"), "{e}");
    assert!(e.is_input(), "{e}");
}

#[test]
fn cli_prints_one_json_object_per_row() {
    let out = assert_cmd::Command::cargo_bin("nsp")
        .unwrap()
        .args(["bench", "--cycles", "5", "--warmup", "1", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1, "{text}");
    let v: serde_json::Value = serde_json::from_str(lines[0]).unwrap();
    for key in [
        "model",
        "engine",
        "adapter",
        "nodes",
        "synapses",
        "learning_synapses",
        "bytes",
        "growth_s",
        "s_per_cycle",
        "synapse_updates_per_s",
        "gb_per_s",
        "probe_gb_per_s",
    ] {
        assert!(v.get(key).is_some(), "no {key} in {v}");
    }
    let zero = assert_cmd::Command::cargo_bin("nsp")
        .unwrap()
        .args(["bench", "--cycles", "0"])
        .output()
        .unwrap();
    assert_eq!(zero.status.code(), Some(2));
}

#[test]
fn the_cpu_engine_is_built_as_the_bench_options_say() {
    // The A/B switches of `nsp bench --kernel/--layout/--narrow-columns`
    // reach the engine: its adapter line names the kernel and the sliced
    // classes, and the traffic model counts the columns it reads.
    let row = |cpu: ParallelOptions| {
        let opts = BenchOptions {
            models: vec![],
            engines: vec![Backend::Cpu],
            cycles: 5,
            warmup: 1,
            profile: false,
            cpu,
        };
        bench::run(&opts).unwrap().remove(0)
    };
    let csr = row(ParallelOptions {
        kernel: Kernel::Scalar,
        sliced: false,
        ..ParallelOptions::default()
    });
    assert!(csr.adapter.contains("scalar kernel"), "{}", csr.adapter);
    assert!(!csr.adapter.contains("sliced"), "{}", csr.adapter);
    let narrow = row(ParallelOptions {
        kernel: Kernel::Scalar,
        narrow_columns: true,
        ..ParallelOptions::default()
    });
    assert!(
        narrow.adapter.contains("16-bit columns"),
        "{}",
        narrow.adapter
    );
    assert!(
        narrow.bytes < csr.bytes,
        "{} vs {}",
        narrow.bytes,
        csr.bytes
    );
    for kernel in Kernel::VECTOR {
        if kernel.available() {
            let r = row(ParallelOptions {
                kernel,
                ..ParallelOptions::default()
            });
            assert!(r.adapter.contains("classes sliced"), "{}", r.adapter);
            // 16-bit columns in the sliced copies, and shared weights (a
            // lateral class' weights are all one value).
            assert!(r.bytes < csr.bytes, "{} vs {}", r.bytes, csr.bytes);
            let wide = row(ParallelOptions {
                kernel,
                narrow_slices: false,
                ..ParallelOptions::default()
            });
            assert!(r.bytes < wide.bytes && wide.bytes < csr.bytes);
        }
    }
}
