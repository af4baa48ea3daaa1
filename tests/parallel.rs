//! The multi-core engine against the reference, bit for bit: grown models
//! (the built-in Neurobot II with its world, and models with learning,
//! noise, refractoriness and schedules), on 1, 2 and 3 threads, with the
//! default work split and with one cut into tiny chunks.

mod common;

use common::state::first_difference;
use nsp::csr::Csr;
use nsp::engine::cpu::CpuEngine;
use nsp::engine::parallel::{Kernel, ParallelEngine, ParallelOptions};
use nsp::engine::{Engine, NonFinite};
use nsp::equations::hash_uniform;
use nsp::equations::mix32;
use nsp::model::{AreaKind, Learn, Model, NeuronParams, Sign};
use nsp::network::{AreaNet, ClassNet, Network};
use nsp::schedule::Schedule;
use nsp::simulation::Simulation;
use nsp::state::{Stage, State};
use nsp::world::{MoveOutcome, World};

fn assert_same(reference: &mut dyn Engine, other: &mut dyn Engine, what: &str) {
    let (a, b) = (reference.state().unwrap(), other.state().unwrap());
    if let Some(d) = first_difference(&a, &b) {
        panic!("{what}: {d}");
    }
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

/// Work splits to test: every kernel this CPU has (the vector ones with
/// and without the transposing input kernel), and tiny chunks that always
/// run in parallel (many chunk boundaries, rows split mid-area, groups cut
/// short).
fn splits() -> Vec<ParallelOptions> {
    let mut v = vec![
        ParallelOptions {
            kernel: Kernel::Scalar,
            ..ParallelOptions::default()
        },
        ParallelOptions {
            kernel: Kernel::Scalar,
            narrow_columns: false,
            ..ParallelOptions::default()
        },
    ];
    for kernel in Kernel::VECTOR {
        if !kernel.available() {
            continue;
        }
        // The `-loads` kernels differ only in the sliced copies' fetch of
        // `t_j`: the CSR and transposing kernels are their instruction
        // set's.
        if kernel.loads() {
            v.push(ParallelOptions {
                kernel,
                ..ParallelOptions::default()
            });
        } else {
            // The transposing kernel for every class, and for none; 16-bit
            // columns (the default) and 32-bit ones.
            for transpose_min_fan_in in [0, usize::MAX] {
                for narrow_columns in [true, false] {
                    v.push(ParallelOptions {
                        kernel,
                        transpose_min_fan_in,
                        narrow_columns,
                        ..ParallelOptions::default()
                    });
                }
            }
            // The CSR kernels for the classes that have a sliced copy too.
            v.push(ParallelOptions {
                kernel,
                sliced: false,
                ..ParallelOptions::default()
            });
        }
        // Sliced copies with 32-bit columns.
        v.push(ParallelOptions {
            kernel,
            narrow_slices: false,
            ..ParallelOptions::default()
        });
        // Small chunks on slice boundaries (windows of 32 rows): learning
        // classes learn in their sliced copies, several chunks an area.
        v.push(ParallelOptions {
            kernel,
            chunk_links: 400,
            chunk_rows: 32,
            sequential_below: 0,
            ..ParallelOptions::default()
        });
        // Windows of 16 rows (48 is no multiple of 32) and of 128 (256),
        // several chunks an area: learning classes learn in their copies.
        for chunk_rows in [48, 256] {
            v.push(ParallelOptions {
                kernel,
                chunk_links: 400,
                chunk_rows,
                sequential_below: 0,
                ..ParallelOptions::default()
            });
        }
        // Chunks that cut slices: the sliced kernel's scalar head and tail.
        v.push(ParallelOptions {
            kernel,
            chunk_links: 400,
            chunk_rows: 45,
            sequential_below: 0,
            ..ParallelOptions::default()
        });
    }
    v.push(ParallelOptions {
        chunk_links: 37,
        chunk_rows: 21,
        sequential_below: 0,
        ..ParallelOptions::default()
    });
    v
}

/// Deterministic input outputs in [0, 1] for area `a` at cycle `t`, with
/// some exact zeros and values at and below typical thresholds.
fn input_pattern(nodes: usize, a: usize, t: u64) -> Vec<f32> {
    (0..nodes)
        .map(|i| {
            let h = mix32(mix32(i as u32 ^ 0x51ed) ^ (t as u32).wrapping_mul(0x9e37) ^ a as u32);
            match h % 7 {
                0 => 0.0,
                1 => 0.1,
                _ => hash_uniform(h),
            }
        })
        .collect()
}

/// Runs `cycles` cycles of both engines with fresh input patterns on every
/// input area each cycle, comparing full states every `every` cycles.
fn run_both(net: &Network, cycles: u64, every: u64, what: &str) {
    let mut reference = CpuEngine::new(net.clone());
    let mut engines: Vec<(String, usize, ParallelEngine)> = Vec::new();
    for threads in [1, 2, 3] {
        for opts in splits() {
            let e = ParallelEngine::try_new(net.clone(), opts).unwrap();
            engines.push((format!("{what}, {threads} threads, {opts:?}"), threads, e));
        }
    }
    let pools: Vec<rayon::ThreadPool> = [1, 2, 3].into_iter().map(pool).collect();
    for t in 0..cycles {
        let inputs: Vec<(usize, Vec<f32>)> = net
            .areas
            .iter()
            .enumerate()
            .filter(|(_, a)| a.kind == AreaKind::Input)
            .map(|(i, a)| (i, input_pattern(a.nodes(), i, t)))
            .collect();
        for (i, v) in &inputs {
            reference.set_output(*i, v).unwrap();
        }
        reference.step(t).unwrap();
        for (name, threads, e) in engines.iter_mut() {
            pools[*threads - 1].install(|| {
                for (i, v) in &inputs {
                    e.set_output(*i, v).unwrap();
                }
                e.step(t).unwrap();
            });
            if (t + 1) % every == 0 || t + 1 == cycles {
                assert_same(&mut reference, e, &format!("{name}, after cycle {t}"));
            }
        }
    }
}

#[test]
fn comparator_catches_a_one_ulp_difference() {
    let model = Model::load(None).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    let mut e = CpuEngine::new(net);
    for t in 0..10 {
        e.step(t).unwrap();
    }
    let s = e.state().unwrap();
    assert_eq!(first_difference(&s, &s.clone()), None);
    let ulp = |x: f32| f32::from_bits(x.to_bits() + 1);
    // One ulp in one stage of one node.
    let mut b = s.clone();
    b.areas[1].activation[17] = ulp(b.areas[1].activation[17]);
    let d = first_difference(&s, &b).expect("a one-ulp stage change is caught");
    assert!(d.contains("area 1 activation node 17"), "{d}");
    // One ulp in one weight.
    let mut b = s.clone();
    let last = b.weights[0].len() - 1;
    b.weights[0][last] = ulp(b.weights[0][last]);
    let d = first_difference(&s, &b).expect("a one-ulp weight change is caught");
    assert!(d.contains(&format!("class 0 link {last}")), "{d}");
    // The sign of zero and the refractory counter count too.
    let mut b = s.clone();
    b.areas[0].net_input[0] = -0.0;
    assert!(first_difference(&s, &b).is_some());
    let mut b = s.clone();
    b.areas[2].refractory[3] += 1;
    assert!(first_difference(&s, &b).is_some());
    // The added parts too: subnode states, delay history and rho one ulp
    // apart, a moved cycle one apart.
    let mut x = s.clone();
    x.areas[0].subnodes = vec![vec![1.0; 3]];
    x.areas[0].history = vec![vec![1.0; 3]; 2];
    x.areas[0].rho = vec![1.0; 3];
    x.areas[0].moved = vec![1; 3];
    assert_eq!(first_difference(&x, &x.clone()), None);
    let mut y = x.clone();
    y.areas[0].subnodes[0][2] = ulp(1.0);
    let d = first_difference(&x, &y).expect("a one-ulp subnode change is caught");
    assert!(d.contains("area 0 subnode[0] node 2"), "{d}");
    let mut y = x.clone();
    y.areas[0].history[1][0] = ulp(1.0);
    let d = first_difference(&x, &y).expect("a one-ulp history change is caught");
    assert!(d.contains("area 0 history[1] node 0"), "{d}");
    let mut y = x.clone();
    y.areas[0].rho[1] = ulp(1.0);
    assert!(first_difference(&x, &y).is_some_and(|d| d.contains("rho node 1")));
    let mut y = x.clone();
    y.areas[0].moved[2] += 1;
    assert!(first_difference(&x, &y).is_some_and(|d| d.contains("moved node 2")));
    // And the engines' own states go through it: a perturbed engine state
    // differs from the reference's.
    let mut p = ParallelEngine::new(e.network().clone());
    let mut b = s.clone();
    b.areas[1].output[0] = ulp(b.areas[1].output[0]);
    p.set_state(&b).unwrap();
    assert!(first_difference(&e.state().unwrap(), &p.state().unwrap()).is_some());
}

/// One closed-loop cycle (the phases of `Simulation::step`) on an engine
/// that runs inside a given thread pool.
fn world_cycle(
    world: &mut World,
    engine: &mut ParallelEngine,
    pool: &rayon::ThreadPool,
    t: u64,
) -> Option<MoveOutcome> {
    for (area, values) in world.input_phase(t) {
        engine.set_output(area, &values).unwrap();
    }
    pool.install(|| engine.step(t).unwrap());
    if world.arm_fires(t) {
        if let Some(sender) = world.sender_area() {
            let out = engine.read_stage(sender, Stage::Output).unwrap();
            return world.output_effect(&out);
        }
    }
    None
}

#[test]
fn neurobot2_closed_loop_is_bit_identical_on_1_2_3_threads() {
    let model = Model::load(None).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    assert!(net.learning_synapses() > 0);
    let cycles = 400;
    let mut reference = Simulation::new(&model, Box::new(CpuEngine::new(net.clone())));
    let mut runs: Vec<(String, usize, World, ParallelEngine)> = Vec::new();
    for threads in [1, 2, 3] {
        for opts in splits() {
            let e = ParallelEngine::try_new(net.clone(), opts).unwrap();
            runs.push((
                format!("neurobot2, {threads} threads, {opts:?}"),
                threads,
                World::new(&model),
                e,
            ));
        }
    }
    let pools: Vec<rayon::ThreadPool> = [1, 2, 3].into_iter().map(pool).collect();
    let mut moves = 0;
    for t in 0..cycles {
        let ev = reference.step().unwrap();
        moves += ev.arm.is_some() as usize;
        for (name, threads, world, e) in runs.iter_mut() {
            let m = world_cycle(world, e, &pools[*threads - 1], t);
            assert_eq!(ev.arm, m, "{name}: arm moves differ at cycle {t}");
            if t % 10 == 9 {
                assert_same(reference.engine.as_mut(), e, &format!("{name}, cycle {t}"));
            }
        }
    }
    assert!(moves > 0, "the arm never moved");
    // The run did something: weights learned.
    let w0 = &net.classes[0].csr.weights;
    let w1 = reference.engine.read_weights(0).unwrap();
    assert!(
        w0.iter().zip(&w1).any(|(a, b)| a != b),
        "no learning happened"
    );
}

/// A model with everything the engines branch on: several areas with their
/// own schedules (one with an end), noise, refractoriness, thresholds per
/// class, excitatory and inhibitory classes, learning from an input area,
/// from a neural area updated in the same cycle, and into an area on a
/// schedule of its own; mirror, wrap and clip borders.
const RICH_MODEL: &str = r#"{
  "name": "rich",
  "seed": 4242,
  "neuron": {"decay": 0.6, "depression_growth": 0.4, "depression_decay": 0.6,
             "depression_threshold": 0.5, "refractory_cycles": 3},
  "areas": [
    {"name": "in", "size": [24, 20], "kind": "input"},
    {"name": "a", "size": [20, 18], "schedule": {"start": 0, "every": 1},
     "neuron": {"noise": {"mean": 0.01, "sd": 0.05}}},
    {"name": "b", "size": [16, 16], "schedule": {"start": 1, "every": 2, "end": 150},
     "calibration": {"mode": "manual"}},
    {"name": "c", "size": [4, 2], "kind": "sender", "schedule": {"start": 2, "every": 3},
     "neuron": {"refractory_cycles": 0, "decay": 0.2}}
  ],
  "links": [
    {"name": "in2a", "from": "in", "to": "a", "border": "mirror",
     "connectivity": {"type": "gaussian", "range": 3.5, "sigma": 1.5},
     "classes": [{"name": "e", "priority": 2.0, "threshold": 0.1, "weight": {"uniform": [0.2, 0.9]},
                  "learn": {"schedule": {"start": 1, "every": 1}, "rate": 0.3, "theta_post": 0.05,
                            "theta_pre": 0.2, "rule": [1, -1, 0.5, -0.25]}}]},
    {"name": "a2a", "from": "a", "to": "a", "border": "wrap",
     "connectivity": {"type": "lateral_inhibition", "range": 4.0, "sigma_e": 1.2, "sigma_i": 2.4},
     "classes": [{"name": "e", "sign": "excitatory", "priority": 0.5, "weight": {"constant": 0.9}},
                 {"name": "i", "sign": "inhibitory", "priority": 0.7, "threshold": 0.3, "weight": {"constant": 0.3}}]},
    {"name": "a2b", "from": "a", "to": "b", "border": "clip",
     "connectivity": {"type": "gaussian", "range": 5.0, "sigma": 3.0, "peak": 0.7},
     "classes": [{"name": "e", "gain": 0.8, "weight": {"uniform": [0.1, 0.6]},
                  "learn": {"schedule": {"start": 0, "every": 2}, "rate": 0.2}}]},
    {"name": "b2a", "from": "b", "to": "a",
     "connectivity": {"type": "inhibitory_gaussian", "range": 3.0, "sigma": 2.0, "peak": 0.5},
     "classes": [{"name": "i", "sign": "inhibitory", "threshold": 0.05, "weight": {"constant": 0.5},
                  "learn": {"schedule": {"start": 3, "every": 4, "end": 120}}}]},
    {"name": "b2b", "from": "b", "to": "b", "growth": "weighted",
     "connectivity": {"type": "lateral_inhibition_rings", "range": 3.0,
                      "radii": [0.3, 0.6, 1.0], "probabilities": [1.0, -0.6, -0.3]},
     "classes": [{"name": "e", "sign": "excitatory", "gain": 0.5, "weight": {"constant": 0.8},
                  "learn": {"schedule": {"start": 2, "every": 1}, "rate": 0.05}},
                 {"name": "i", "sign": "inhibitory", "gain": 0.9, "weight": {"constant": 0.4}}]},
    {"name": "b2c", "from": "b", "to": "c", "connectivity": {"type": "segmented", "axis": "y"},
     "classes": [{"name": "e", "weight": {"constant": 0.7}}]},
    {"name": "in2c", "from": "in", "to": "c", "connectivity": {"type": "full", "probability": 0.2},
     "classes": [{"name": "e", "threshold": 0.5, "weight": {"uniform": [0.0, 1.0]},
                  "learn": {"schedule": {"start": 2, "every": 3}}}]}
  ]
}"#;

#[test]
fn rich_model_is_bit_identical_on_1_2_3_threads() {
    let model = Model::from_json(RICH_MODEL).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    assert!(net.classes.iter().filter(|c| c.learn.is_some()).count() >= 4);
    assert!(net.areas.iter().any(|a| a.neuron.noise.sd > 0.0));
    run_both(&net, 200, 7, "rich model");
}

#[test]
fn default_split_runs_in_parallel_on_a_bigger_model() {
    // Enough links that the default options take the parallel path and cut
    // areas into several chunks.
    let text = RICH_MODEL
        .replace("[24, 20]", "[96, 80]")
        .replace("[20, 18]", "[90, 84]")
        .replace("[16, 16]", "[64, 64]");
    let model = Model::from_json(&text).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    let e = ParallelEngine::new(net.clone());
    assert!(net.synapses() > 4 * ParallelOptions::default().chunk_links);
    assert!(e.chunk_count() > 8, "{} chunks", e.chunk_count());
    run_both(&net, 40, 10, "bigger rich model");
}

/// A hand-built network with what models cannot say but networks can: a
/// learning class into an input area, an empty class, empty rows, a class
/// from an area into itself that learns while the area updates.
fn odd_network() -> Network {
    let area = |name: &str, w, h, kind, schedule| AreaNet {
        name: String::from(name),
        width: w,
        height: h,
        kind,
        schedule,
        neuron: NeuronParams {
            decay: 0.3,
            ..NeuronParams::default()
        },
        updating: true,
        subnodes: vec![],
        stable_difference: None,
    };
    let learn = |every| {
        Some(Learn {
            schedule: Schedule::new(0, every, None),
            rate: 0.4,
            theta_post: 0.02,
            theta_pre: 0.1,
            rule: [1.0, -1.0, 0.0, 0.0],
        })
    };
    // Rows with 0..=9 links to scattered columns.
    let rows = |n: usize, cols: usize, salt: u32| -> Csr {
        let r: Vec<Vec<(u32, f32)>> = (0..n)
            .map(|i| {
                let len = mix32(i as u32 ^ salt) % 10;
                (0..len)
                    .map(|j| {
                        let h = mix32(i as u32 * 31 + j + salt);
                        (h % cols as u32, hash_uniform(mix32(h)))
                    })
                    .collect()
            })
            .collect();
        Csr::from_rows(cols, &r)
    };
    let class = |name: &str, from, to, sign, csr: Csr, learn: Option<Learn>| ClassNet {
        name: String::from(name),
        link: 0,
        class: 0,
        from,
        to,
        sign,
        threshold: 0.15,
        priority: 1.0,
        scale: 0.37,
        learn,
        csr,
        learning: true,
        delay: 0,
        subnode: None,
    };
    Network {
        seed: 3,
        areas: vec![
            area("in", 11, 3, AreaKind::Input, Schedule::every_cycle()),
            area("x", 13, 5, AreaKind::Cortical, Schedule::every_cycle()),
        ],
        classes: vec![
            class("in2x", 0, 1, Sign::Excitatory, rows(65, 33, 1), learn(1)),
            class("x2x", 1, 1, Sign::Excitatory, rows(65, 65, 2), learn(2)),
            class("x2xi", 1, 1, Sign::Inhibitory, rows(65, 65, 3), None),
            class("x2in", 1, 0, Sign::Excitatory, rows(33, 65, 4), learn(1)),
            class(
                "empty",
                0,
                1,
                Sign::Inhibitory,
                Csr::empty(65, 33),
                learn(3),
            ),
        ],
    }
}

#[test]
fn odd_network_is_bit_identical() {
    run_both(&odd_network(), 60, 1, "odd network");
}

/// Activations whose rectified sum is `-0.0` (which models cannot make,
/// but networks can: a negative refractory gain and decay, noise of mean
/// `-0.0` with a subnormal spread): the vector node update hands such
/// blocks to the reference's code.
#[test]
fn negative_zero_activations_match_the_reference() {
    let neuron = NeuronParams {
        decay: -0.5,
        depression_growth: 1.0,
        depression_threshold: -1.0,
        refractory_cycles: 3,
        refractory_gain: Some(-0.5),
        noise: nsp::model::Noise {
            mean: -0.0,
            sd: 1e-45,
        },
        ..NeuronParams::default()
    };
    let net = Network {
        seed: 11,
        areas: vec![AreaNet {
            name: "z".into(),
            width: 64,
            height: 2,
            kind: AreaKind::Cortical,
            schedule: Schedule::every_cycle(),
            neuron,
            updating: true,
            subnodes: vec![],
            stable_difference: None,
        }],
        classes: vec![],
    };
    // At cycle 0 every node is refractory (phi = -0.5), so its sum is
    // (+0 * gate * -0.5) + (-0.5 * +0) + noise = -0.0 + noise, and the noise
    // is -0.0 + 1e-45 n = -0.0 wherever -0.5 < n < 0.
    // Two whole blocks of the vector node update, no tail.
    let hits = (0..128u32)
        .filter(|&i| {
            let n = nsp::equations::standard_normal(11, 0, 0, i);
            (-0.5..0.0).contains(&n)
        })
        .count();
    assert!(hits > 0, "no node reaches x = -0.0");
    run_both(&net, 12, 1, "negative zeros");
}

#[test]
fn non_finite_weights_take_the_reference_branch() {
    // A NaN and an infinite weight on links whose presynaptic value is at
    // or below threshold contribute nothing in the reference; the fast
    // path's `c * 0` would make NaN. The engines must still agree, and
    // agree on where the fault is.
    for opts in splits() {
        non_finite_weights_case(opts);
    }
}

fn non_finite_weights_case(opts: ParallelOptions) {
    let net = odd_network();
    let mut reference = CpuEngine::new(net.clone());
    let mut p = ParallelEngine::try_new(net.clone(), opts).unwrap();
    let mut s = reference.state().unwrap();
    s.weights[2][3] = f32::NAN;
    s.weights[2][5] = f32::INFINITY;
    s.weights[1][0] = f32::NEG_INFINITY;
    reference.set_state(&s).unwrap();
    p.set_state(&s).unwrap();
    assert_eq!(
        p.find_non_finite().unwrap(),
        reference.find_non_finite().unwrap()
    );
    for t in 0..20 {
        reference.step(t).unwrap();
        p.step(t).unwrap();
        assert_same(
            &mut reference,
            &mut p,
            &format!("non-finite weights, cycle {t}"),
        );
        let (a, b) = (
            reference.find_non_finite().unwrap(),
            p.find_non_finite().unwrap(),
        );
        let same = match (&a, &b) {
            (
                Some(NonFinite::Stage {
                    area,
                    stage,
                    node,
                    value,
                }),
                Some(NonFinite::Stage {
                    area: a2,
                    stage: s2,
                    node: n2,
                    value: v2,
                }),
            ) => (area, stage, node, value.to_bits()) == (a2, s2, n2, v2.to_bits()),
            (
                Some(NonFinite::Weight { class, link, value }),
                Some(NonFinite::Weight {
                    class: c2,
                    link: l2,
                    value: v2,
                }),
            ) => (class, link, value.to_bits()) == (c2, l2, v2.to_bits()),
            (None, None) => true,
            _ => false,
        };
        assert!(same, "{opts:?}, cycle {t}: {a:?} vs {b:?}");
    }
}

#[test]
fn learning_nan_is_found_and_switches_the_class_to_the_exact_path() {
    // A NaN presynaptic output makes learning write NaN weights; the
    // engine must report them (it skips classes it knows are finite).
    for opts in splits() {
        learning_nan_case(opts);
    }
}

fn learning_nan_case(opts: ParallelOptions) {
    let net = odd_network();
    let mut reference = CpuEngine::new(net.clone());
    let mut p = ParallelEngine::try_new(net, opts).unwrap();
    let mut v = input_pattern(33, 0, 0);
    v[4] = f32::NAN;
    v[9] = f32::INFINITY;
    for t in 0..6 {
        reference.set_output(0, &v).unwrap();
        p.set_output(0, &v).unwrap();
        reference.step(t).unwrap();
        p.step(t).unwrap();
        assert_same(
            &mut reference,
            &mut p,
            &format!("NaN input, {opts:?}, cycle {t}"),
        );
    }
    let (a, b) = (
        reference.find_non_finite().unwrap(),
        p.find_non_finite().unwrap(),
    );
    assert!(a.is_some());
    assert_eq!(format!("{a:?}"), format!("{b:?}"));
}

#[test]
fn state_round_trip_and_reads_match_the_reference() {
    let model = Model::from_json(RICH_MODEL).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    let mut reference = CpuEngine::new(net.clone());
    let mut p = ParallelEngine::new(net.clone());
    assert_same(&mut reference, &mut p, "initial state");
    for t in 0..30 {
        reference.step(t).unwrap();
        p.step(t).unwrap();
    }
    // Resume a fresh engine from the state at cycle 30 and go on.
    let s = p.state().unwrap();
    let mut q = ParallelEngine::new(net.clone());
    q.set_state(&s).unwrap();
    for t in 30..60 {
        reference.step(t).unwrap();
        q.step(t).unwrap();
    }
    assert_same(&mut reference, &mut q, "resumed at 30");
    for a in 0..net.areas.len() {
        for stage in Stage::ALL {
            assert_eq!(
                reference.read_stage(a, stage).unwrap(),
                q.read_stage(a, stage).unwrap()
            );
        }
    }
    for k in 0..net.classes.len() {
        assert_eq!(
            reference.read_weights(k).unwrap(),
            q.read_weights(k).unwrap()
        );
    }
    assert!(q.read_stage(99, Stage::Output).is_err());
    assert!(q.set_output(1, &[0.0]).is_err());
    assert!(q
        .set_state(&State {
            areas: vec![],
            weights: vec![]
        })
        .is_err());
    assert_eq!(q.kind(), "cpu");
}

#[test]
fn run_equals_steps_and_select_cpu_is_the_parallel_engine() {
    let model = Model::load(None).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    let mut a = ParallelEngine::new(net.clone());
    let mut b = CpuEngine::new(net.clone());
    a.run(0, 50).unwrap();
    b.run(0, 50).unwrap();
    assert_same(&mut b, &mut a, "run(0, 50)");
    let (mut e, note) = nsp::engine::select(nsp::engine::Backend::Cpu, net).unwrap();
    assert!(note.contains("parallel"), "{note}");
    e.run(0, 50).unwrap();
    assert_same(&mut b, e.as_mut(), "select(cpu)");
}

#[test]
fn inconsistent_networks_are_refused() {
    let mut net = odd_network();
    std::sync::Arc::make_mut(&mut net.classes[0].csr.col_idx)[0] = 1000;
    assert!(ParallelEngine::try_new(net, ParallelOptions::default()).is_err());
    let mut net = odd_network();
    std::sync::Arc::make_mut(&mut net.classes[1].csr.row_ptr)[3] = 0;
    assert!(ParallelEngine::try_new(net, ParallelOptions::default()).is_err());
    let mut net = odd_network();
    net.classes[2].csr.rows = 3;
    assert!(ParallelEngine::try_new(net, ParallelOptions::default()).is_err());
}

#[test]
fn memory_estimate_is_within_ten_percent_of_what_the_engines_hold() {
    let darwin3 = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bench/darwin3.json"
    ))
    .unwrap();
    for text in [nsp::model::NEUROBOT2_JSON, RICH_MODEL, darwin3.as_str()] {
        let model = Model::from_json(text).unwrap();
        let net = nsp::growth::grow(&model).unwrap();
        let est = net.memory_estimate() as f64;
        // The reference: seven stages and the snapshot per node, A and I
        // scratch for the largest area, the CSR arrays.
        let max_nodes = net.areas.iter().map(|a| a.nodes()).max().unwrap_or(0);
        let csr: usize = net.classes.iter().map(|c| c.csr.bytes()).sum();
        let reference = (32 * net.nodes() + 8 * max_nodes + csr) as f64;
        assert!(
            (reference / est - 1.0).abs() <= 0.10,
            "{}: estimate {est}, reference engine {reference}",
            model.name
        );
        // The multi-core engine, built from the grown network itself (not a
        // clone, which would have exact capacities already), holds copies
        // of some classes' links beyond the estimate (16-bit columns,
        // sliced links): `copy_bytes` says how much.
        let est = est + nsp::engine::parallel::copy_bytes(&net, &ParallelOptions::default()) as f64;
        let held = ParallelEngine::new(net).allocated_bytes() as f64;
        assert!(
            (held / est - 1.0).abs() <= 0.10,
            "{}: estimate {est}, parallel engine {held}",
            model.name
        );
    }
}

#[test]
fn the_guard_scan_finds_what_the_reference_finds_in_large_states() {
    // Two areas of 40,000 nodes: 480,000 float stage values, so the
    // engine's one-pass scan runs in parallel pieces. A NaN or infinity in
    // any stage, area or position is found, and reported as the reference
    // reports it (the first in its order), also with two of them.
    let area = |name: &str, kind| AreaNet {
        name: String::from(name),
        width: 200,
        height: 200,
        kind,
        schedule: Schedule::every_cycle(),
        neuron: NeuronParams::default(),
        updating: true,
        subnodes: vec![],
        stable_difference: None,
    };
    let net = Network {
        seed: 5,
        areas: vec![area("in", AreaKind::Input), area("x", AreaKind::Cortical)],
        classes: vec![ClassNet {
            name: String::from("in2x"),
            link: 0,
            class: 0,
            from: 0,
            to: 1,
            sign: Sign::Excitatory,
            threshold: 0.0,
            priority: 1.0,
            scale: 1.0,
            learn: None,
            csr: Csr::from_rows(
                40_000,
                &(0..40_000u32).map(|i| vec![(i, 0.5)]).collect::<Vec<_>>(),
            ),
            learning: true,
            delay: 0,
            subnode: None,
        }],
    };
    let mut reference = CpuEngine::new(net.clone());
    let mut p = ParallelEngine::new(net);
    for e in [&mut reference as &mut dyn Engine, &mut p] {
        e.set_output(0, &input_pattern(40_000, 0, 0)).unwrap();
        e.run(0, 3).unwrap();
    }
    assert_eq!(p.find_non_finite().unwrap(), None);
    assert_eq!(reference.find_non_finite().unwrap(), None);
    let clean = reference.state().unwrap();
    let places: [&[(usize, Stage, usize, f32)]; 6] = [
        &[(1, Stage::Average, 39_999, f32::NAN)],
        &[(0, Stage::NetInput, 0, f32::INFINITY)],
        &[(1, Stage::Output, 20_000, f32::NEG_INFINITY)],
        &[(1, Stage::Depression, 25_536, f32::NAN)],
        &[
            (1, Stage::Activation, 7, f32::INFINITY),
            (1, Stage::Inhibition, 30_000, f32::NAN),
        ],
        &[
            (1, Stage::Average, 3, f32::NAN),
            (0, Stage::Output, 39_000, f32::INFINITY),
        ],
    ];
    for place in places {
        let mut s = clean.clone();
        for &(a, stage, node, value) in place {
            let st = &mut s.areas[a];
            st.float_stage_mut(stage).expect("a float stage")[node] = value;
        }
        reference.set_state(&s).unwrap();
        p.set_state(&s).unwrap();
        let (a, b) = (
            reference.find_non_finite().unwrap(),
            p.find_non_finite().unwrap(),
        );
        assert!(a.is_some(), "{place:?}");
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "{place:?}");
    }
}

#[test]
fn weights_set_from_outside_reach_the_sliced_copies() {
    // A class whose weights no cycle writes is summed from the engine's
    // sliced copy: a `set_state` with other weights (a checkpoint loaded
    // into a running engine) must reach it, also after a non-finite
    // weight sent the class down the exact path and a finite one brought
    // it back, and where weights that were one shared value no longer
    // are.
    let model = Model::from_json(nsp::model::NEUROBOT2_JSON).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    for opts in splits() {
        let mut reference = CpuEngine::new(net.clone());
        let mut p = ParallelEngine::try_new(net.clone(), opts).unwrap();
        let inputs: Vec<(usize, Vec<f32>)> = net
            .areas
            .iter()
            .enumerate()
            .filter(|(_, a)| a.kind == AreaKind::Input)
            .map(|(a, area)| (a, input_pattern(area.nodes(), a, 0)))
            .collect();
        for (a, v) in &inputs {
            reference.set_output(*a, v).unwrap();
            p.set_output(*a, v).unwrap();
        }
        for (round, bad) in [(0, false), (1, true), (2, false)] {
            let mut s = reference.state().unwrap();
            for (i, w) in s.weights.iter_mut().flatten().enumerate() {
                *w = 0.5 * *w + 0.05 * (round + 1) as f32;
                // In the last round, weights that were all one value (the
                // lateral classes, multiplied by a shared weight) differ.
                if round == 2 {
                    *w += 1e-3 * (i % 3) as f32;
                }
            }
            if bad {
                s.weights[1][0] = f32::INFINITY;
            }
            reference.set_state(&s).unwrap();
            p.set_state(&s).unwrap();
            for t in 0..8 {
                reference.step(t).unwrap();
                p.step(t).unwrap();
            }
            assert_same(
                &mut reference,
                &mut p,
                &format!("weights set in round {round}, {opts:?}"),
            );
        }
    }
}

#[test]
fn a_reset_to_the_first_weights_reaches_learning_classes() {
    // Learning classes learn in the engine's sliced copy and write their
    // weights back into the network only when asked. A reset to the
    // weights the network started with (self_org's presentations) must
    // reach the copy even though the lagging network weights still equal
    // them.
    let model = Model::from_json(nsp::model::NEUROBOT2_JSON).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    let learning: Vec<usize> = (0..net.classes.len())
        .filter(|&k| net.classes[k].learn.is_some())
        .collect();
    assert!(!learning.is_empty());
    for opts in splits() {
        let mut reference = CpuEngine::new(net.clone());
        let mut p = ParallelEngine::try_new(net.clone(), opts).unwrap();
        let first = reference.state().unwrap();
        for round in 0..2u64 {
            step_both(&net, &mut reference, &mut p, 100 * round, 100 * round + 24);
            let learnt = reference.state().unwrap();
            assert!(
                learning
                    .iter()
                    .any(|&k| learnt.weights[k] != first.weights[k]),
                "the weights learn in 24 cycles"
            );
            if round == 1 {
                assert_same(
                    &mut reference,
                    &mut p,
                    &format!("after the reset, {opts:?}"),
                );
            } else {
                // No read of `p` before the reset: its network weights lag.
                reference.set_state(&first).unwrap();
                p.set_state(&first).unwrap();
            }
        }
    }
}

/// Neurobot II's network, an input pattern on every input area of both
/// engines for cycles `from..to`, stepped.
fn step_both(net: &Network, r: &mut CpuEngine, p: &mut ParallelEngine, from: u64, to: u64) {
    for t in from..to {
        for (a, area) in net.areas.iter().enumerate() {
            if area.kind == AreaKind::Input {
                let v = input_pattern(area.nodes(), a, t);
                r.set_output(a, &v).unwrap();
                p.set_output(a, &v).unwrap();
            }
        }
        r.step(t).unwrap();
        p.step(t).unwrap();
    }
}

#[test]
fn weights_read_after_learning_are_the_learnt_ones() {
    // `read_weights` alone (no `state` before it) writes a learning
    // class' sliced weights back.
    let model = Model::from_json(nsp::model::NEUROBOT2_JSON).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    for opts in splits() {
        let mut reference = CpuEngine::new(net.clone());
        let mut p = ParallelEngine::try_new(net.clone(), opts).unwrap();
        step_both(&net, &mut reference, &mut p, 0, 24);
        for (k, c) in net.classes.iter().enumerate() {
            let want = reference.read_weights(k).unwrap();
            if c.learn.is_some() {
                assert_ne!(want, c.csr.weights, "{} learns in 24 cycles", c.name);
            }
            assert_eq!(p.read_weights(k).unwrap(), want, "{}, {opts:?}", c.name);
        }
    }
}

#[test]
fn a_class_that_starts_learning_learns_in_its_own_weights() {
    // A class whose weights are all one value is multiplied by that one
    // value and keeps no weights of its own; given a learning rule by
    // `set_parameters`, it must get them (and learn as the reference).
    let model = Model::from_json(nsp::model::NEUROBOT2_JSON).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    let shared = |c: &ClassNet| {
        let w = &c.csr.weights;
        c.learn.is_none() && c.csr.rows >= 16 && w.iter().all(|x| x.to_bits() == w[0].to_bits())
    };
    let k = net
        .classes
        .iter()
        .position(shared)
        .expect("a class with one weight");
    let rule = net
        .classes
        .iter()
        .find_map(|c| c.learn.clone())
        .expect("a rule");
    for opts in splits() {
        let mut reference = CpuEngine::new(net.clone());
        let mut p = ParallelEngine::try_new(net.clone(), opts).unwrap();
        step_both(&net, &mut reference, &mut p, 0, 4);
        let mut params = reference.parameters();
        params.classes[k].learn = Some(rule.clone());
        params.classes[k].learning = true;
        reference.set_parameters(&params).unwrap();
        p.set_parameters(&params).unwrap();
        step_both(&net, &mut reference, &mut p, 4, 24);
        let w = reference.read_weights(k).unwrap();
        assert!(w.iter().any(|x| x.to_bits() != w[0].to_bits()), "it learnt");
        assert_same(
            &mut reference,
            &mut p,
            &format!("{}, {opts:?}", net.classes[k].name),
        );
    }
}

#[test]
fn the_kernel_choice_takes_the_widest_unless_another_is_clearly_faster() {
    use nsp::engine::parallel::choose_kernel;
    assert_eq!(
        choose_kernel(&[(Kernel::Avx512, 1.0), (Kernel::Avx2, 0.97)]),
        Kernel::Avx512
    );
    assert_eq!(
        choose_kernel(&[(Kernel::Avx512, 1.0), (Kernel::Avx2, 0.90)]),
        Kernel::Avx2
    );
    assert_eq!(
        choose_kernel(&[(Kernel::Avx512, 0.5), (Kernel::Avx2, 1.0)]),
        Kernel::Avx512
    );
    assert_eq!(choose_kernel(&[]), Kernel::Scalar);
    // An engine left to choose runs a kernel this CPU has and, where there
    // were two to choose between, says what it measured.
    let net = nsp::growth::grow(&Model::load(None).unwrap()).unwrap();
    let e = ParallelEngine::new(net);
    let name = e.device_name();
    let vector = Kernel::VECTOR.iter().filter(|k| k.available()).count();
    assert_eq!(name.contains("(measured: "), vector >= 2, "{name}");
    // Every vector kernel this CPU has is timed, and no other.
    let timed: Vec<&str> = name
        .split_once("(measured: ")
        .and_then(|(_, rest)| rest.split_once(" ms a cycle"))
        .map(|(list, _)| {
            list.split(", ")
                .filter_map(|e| e.split(' ').next())
                .collect()
        })
        .unwrap_or_default();
    let expected: Vec<&str> = Kernel::VECTOR
        .iter()
        .filter(|k| k.available() && vector >= 2)
        .map(|k| k.name())
        .collect();
    assert_eq!(timed, expected, "{name}");
    let chosen = Kernel::ALL
        .into_iter()
        .find(|k| name.contains(&format!(" {} kernel", k.name())))
        .expect("the kernel is named");
    assert!(chosen.available(), "{name}");
}

#[test]
fn learning_sees_negative_and_nan_inputs_as_the_reference() {
    // A learning class with threshold 0 may read back the `t_j` its input
    // kernel gathered instead of its presynaptic outputs, which is exact
    // only while no output is below 0: an input area set to negative
    // values, -0.0 or a NaN must take the outputs themselves. An infinite
    // output at node 0 also reaches the padding lanes of the `-loads`
    // kernels (column 0), which must zero them as the masked gather does.
    let model = Model::from_json(nsp::model::NEUROBOT2_JSON).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    assert!(net.classes.iter().any(|c| {
        c.learn.is_some() && c.threshold == 0.0 && net.areas[c.from].kind == AreaKind::Input
    }));
    for bad in [-0.25, -0.0, f32::NAN, f32::INFINITY] {
        for opts in splits() {
            let mut reference = CpuEngine::new(net.clone());
            let mut p = ParallelEngine::try_new(net.clone(), opts).unwrap();
            for t in 0..12 {
                for (a, area) in net.areas.iter().enumerate() {
                    if area.kind == AreaKind::Input {
                        let mut v = input_pattern(area.nodes(), a, t);
                        // From cycle 4 on, every 7th value.
                        if t >= 4 {
                            v.iter_mut().step_by(7).for_each(|x| *x = bad);
                        }
                        reference.set_output(a, &v).unwrap();
                        p.set_output(a, &v).unwrap();
                    }
                }
                reference.step(t).unwrap();
                p.step(t).unwrap();
            }
            assert_same(&mut reference, &mut p, &format!("inputs {bad}, {opts:?}"));
        }
    }
}
