//! The GPU engine against the CPU reference (equations.md sections 3-5).
//!
//! Without an adapter these tests print why and pass, unless
//! `NSP_REQUIRE_GPU=1`, which makes a missing adapter a failure.

use nsp::csr::Csr;
use nsp::engine::cpu::{initial_state, CpuEngine};
use nsp::engine::gpu::compare::{compare_states, Tolerance};
use nsp::engine::gpu::{GpuEngine, GpuOptions};
use nsp::engine::{Engine, EngineError};
use nsp::model::{AreaKind, Learn, NeuronParams, Noise, Sign};
use nsp::network::{AreaNet, ClassNet, Network};
use nsp::schedule::Schedule;
use nsp::state::{Stage, State};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;
use common::area;

/// The GPU engine, or `None` with a visible skip ([`common::gpu_or_skip`]).
fn gpu(net: Network, opts: GpuOptions) -> Option<GpuEngine> {
    common::gpu_or_skip(net, opts)
}

// ---- hand-built networks ----------------------------------------------

fn cortex() -> NeuronParams {
    NeuronParams {
        decay: 0.5,
        depression_growth: 0.3,
        depression_decay: 0.7,
        depression_threshold: 0.9,
        refractory_cycles: 4,
        ..NeuronParams::default()
    }
}

/// How a hand-built class picks its links (the growth connectivity types).
enum Conn {
    /// Source positions within `range` of the mapped sink position, each
    /// with probability `exp(-d^2 / 2 sigma^2)`; `ring` keeps only
    /// `d > ring` (an inhibitory surround).
    Local {
        range: f32,
        sigma: f32,
        ring: f32,
        self_links: bool,
    },
    Full {
        p: f32,
    },
    OneToOne,
    /// Stripes of the larger (source) area along x, one per sink node.
    Segmented,
}

fn grow_csr(
    rng: &mut ChaCha8Rng,
    from: &AreaNet,
    to: &AreaNet,
    conn: &Conn,
    w: [f32; 2],
    same: bool,
) -> Csr {
    let mut rows = Vec::with_capacity(to.nodes());
    for y in 0..to.height {
        for x in 0..to.width {
            let i = y * to.width + x;
            let mut row = Vec::new();
            let xs = (x as f32 + 0.5) * from.width as f32 / to.width as f32 - 0.5;
            let ys = (y as f32 + 0.5) * from.height as f32 / to.height as f32 - 0.5;
            for j in 0..from.nodes() {
                let (jx, jy) = ((j % from.width) as f32, (j / from.width) as f32);
                let grow = match *conn {
                    Conn::Local {
                        range,
                        sigma,
                        ring,
                        self_links,
                    } => {
                        let d = ((jx - xs).powi(2) + (jy - ys).powi(2)).sqrt();
                        d <= range
                            && d > ring
                            && (self_links || !same || j != i)
                            && rng.random::<f32>() < (-d * d / (2.0 * sigma * sigma)).exp()
                    }
                    Conn::Full { p } => rng.random::<f32>() < p,
                    Conn::OneToOne => j == i,
                    Conn::Segmented => j * to.nodes() / from.nodes() == i,
                };
                if grow {
                    row.push((j as u32, rng.random_range(w[0]..=w[1])));
                }
            }
            rows.push(row);
        }
    }
    Csr::from_rows(from.nodes(), &rows)
}

struct ClassSpec {
    name: &'static str,
    from: usize,
    to: usize,
    sign: Sign,
    threshold: f32,
    conn: Conn,
    weights: [f32; 2],
    learn: Option<Learn>,
}

fn build(seed: u64, areas: Vec<AreaNet>, specs: Vec<ClassSpec>) -> Network {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut classes = Vec::new();
    for (k, s) in specs.into_iter().enumerate() {
        let csr = grow_csr(
            &mut rng,
            &areas[s.from],
            &areas[s.to],
            &s.conn,
            s.weights,
            s.from == s.to,
        );
        // Fan-in calibration: w_k = 1 / mean row sum (0 without links).
        let fan = csr.weights.iter().sum::<f32>() / csr.rows.max(1) as f32;
        classes.push(ClassNet {
            name: s.name.into(),
            link: k,
            class: 0,
            from: s.from,
            to: s.to,
            sign: s.sign,
            threshold: s.threshold,
            priority: 1.0,
            scale: if fan > 0.0 { 1.5 / fan } else { 0.0 },
            learn: s.learn,
            csr,
            learning: true,
            delay: 0,
            subnode: None,
        });
    }
    Network {
        seed,
        areas,
        classes,
    }
}

fn learn(schedule: Schedule, rule: [f32; 4]) -> Learn {
    Learn {
        schedule,
        rate: 0.1,
        theta_post: 0.04,
        theta_pre: 0.1,
        rule,
    }
}

/// Retina, a visual sheet with lateral excitation and inhibition (noisy,
/// refractory), a motor sheet on a skipping schedule, a sender: every
/// connectivity type, both signs, three learning classes with their own
/// schedules and rules, a high seed (both hash words non-zero).
fn sheet_net() -> Network {
    let every = Schedule::every_cycle();
    let visual = NeuronParams {
        noise: Noise {
            mean: 0.01,
            sd: 0.05,
        },
        ..cortex()
    };
    let motor = NeuronParams {
        refractory_gain: Some(0.2),
        ..cortex()
    };
    let areas = vec![
        area(
            "retina",
            10,
            10,
            AreaKind::Input,
            every,
            NeuronParams::default(),
        ),
        area("visual", 10, 10, AreaKind::Cortical, every, visual),
        area(
            "motor",
            8,
            6,
            AreaKind::Cortical,
            Schedule::new(1, 2, None),
            motor,
        ),
        area(
            "sender",
            6,
            1,
            AreaKind::Sender,
            Schedule::new(0, 3, Some(150)),
            cortex(),
        ),
        area(
            "idle",
            3,
            2,
            AreaKind::Cortical,
            Schedule::new(500, 1, None),
            cortex(),
        ),
    ];
    let local = |range, sigma, ring, self_links| Conn::Local {
        range,
        sigma,
        ring,
        self_links,
    };
    let specs = vec![
        ClassSpec {
            name: "r2v.exc",
            from: 0,
            to: 1,
            sign: Sign::Excitatory,
            threshold: 0.0,
            conn: local(2.5, 1.5, -1.0, true),
            weights: [0.3, 0.7],
            learn: Some(learn(every, [1.0, -1.0, 0.0, 0.0])),
        },
        ClassSpec {
            name: "r2v.inh",
            from: 0,
            to: 1,
            sign: Sign::Inhibitory,
            threshold: 0.2,
            conn: Conn::OneToOne,
            weights: [0.2, 0.4],
            learn: None,
        },
        ClassSpec {
            name: "v2v.exc",
            from: 1,
            to: 1,
            sign: Sign::Excitatory,
            threshold: 0.1,
            conn: local(1.5, 1.0, -1.0, false),
            weights: [0.9, 0.9],
            learn: None,
        },
        ClassSpec {
            name: "v2v.inh",
            from: 1,
            to: 1,
            sign: Sign::Inhibitory,
            threshold: 0.1,
            conn: local(3.5, 3.0, 1.5, false),
            weights: [0.3, 0.3],
            learn: None,
        },
        ClassSpec {
            name: "v2m.exc",
            from: 1,
            to: 2,
            sign: Sign::Excitatory,
            threshold: 0.3,
            conn: Conn::Full { p: 0.3 },
            weights: [0.1, 0.9],
            learn: Some(learn(Schedule::new(3, 4, None), [1.0, -0.5, 0.5, 0.0])),
        },
        ClassSpec {
            name: "m2m.inh",
            from: 2,
            to: 2,
            sign: Sign::Inhibitory,
            threshold: 0.0,
            conn: Conn::Full { p: 0.5 },
            weights: [0.2, 0.6],
            learn: Some(learn(Schedule::new(0, 5, Some(120)), [0.5, -1.0, 0.0, 0.2])),
        },
        ClassSpec {
            name: "m2s.exc",
            from: 2,
            to: 3,
            sign: Sign::Excitatory,
            threshold: 0.1,
            conn: Conn::Segmented,
            weights: [0.5, 1.0],
            learn: None,
        },
        ClassSpec {
            name: "v2m.inh",
            from: 1,
            to: 2,
            sign: Sign::Inhibitory,
            threshold: 0.5,
            conn: Conn::Full { p: 0.1 },
            weights: [0.5, 0.5],
            learn: None,
        },
    ];
    build(0x1234_5678_9abc_def0, areas, specs)
}

/// A blob moving across the retina: the world input of cycle `t`.
fn retina(t: u64) -> Vec<f32> {
    let (cx, cy) = (
        5.0 + 3.5 * (t as f32 * 0.11).sin(),
        5.0 + 3.5 * (t as f32 * 0.07).cos(),
    );
    (0..100)
        .map(|i| {
            let (x, y) = ((i % 10) as f32, (i / 10) as f32);
            let d2 = (x - cx).powi(2) + (y - cy).powi(2);
            (-d2 / 4.0).exp()
        })
        .collect()
}

fn assert_close(net: &Network, what: &str, cpu: &State, gpu: &State, tol: Tolerance) {
    if let Err(m) = compare_states(net, cpu, gpu, tol) {
        panic!("{what}: {m}");
    }
}

/// (a) For every cycle of a 200-cycle run: the CPU's state in, one step on
/// both engines, every stage and weight within 1e-5 + 1e-4 |x|.
fn one_step(
    net: Network,
    opts: GpuOptions,
    cycles: u64,
    drive: impl Fn(u64) -> Option<(usize, Vec<f32>)>,
) {
    let Some(mut g) = gpu(net.clone(), opts) else {
        return;
    };
    let mut c = CpuEngine::new(net.clone());
    let mut refractory_seen = false;
    for t in 0..cycles {
        if let Some((a, v)) = drive(t) {
            c.set_output(a, &v).unwrap();
        }
        let s = c.state().unwrap();
        g.set_state(&s).unwrap();
        c.step(t).unwrap();
        g.step(t).unwrap();
        let (sc, sg) = (c.state().unwrap(), g.state().unwrap());
        assert_close(&net, &format!("cycle {t}"), &sc, &sg, Tolerance::ONE_STEP);
        refractory_seen |= sc.areas.iter().any(|a| a.refractory.iter().any(|&r| r > 0));
    }
    if cycles >= 50
        && net
            .areas
            .iter()
            .any(|a| a.neuron.refractory_cycles > 0 && a.neuron.depression_growth > 0.0)
    {
        assert!(refractory_seen, "the run never went refractory");
    }
}

/// (b) Both engines from the same start, same inputs: within `1e-3` at
/// every checked cycle. Cycles with input use `step`, stretches without
/// use `run` (many cycles per submission).
fn free_run(
    net: Network,
    opts: GpuOptions,
    cycles: u64,
    drive: impl Fn(u64) -> Option<(usize, Vec<f32>)>,
) -> Option<State> {
    let mut g = gpu(net.clone(), opts)?;
    let mut c = CpuEngine::new(net.clone());
    assert_close(
        &net,
        "initial state",
        &c.state().unwrap(),
        &g.state().unwrap(),
        Tolerance::FREE_RUN,
    );
    let mut t = 0;
    while t < cycles {
        if let Some((a, v)) = drive(t) {
            c.set_output(a, &v).unwrap();
            g.set_output(a, &v).unwrap();
            c.step(t).unwrap();
            g.step(t).unwrap();
            t += 1;
        } else {
            let to = (t + 7).min(cycles);
            c.run(t, to).unwrap();
            g.run(t, to).unwrap();
            t = to;
        }
        let sc = c.state().unwrap();
        assert_close(
            &net,
            &format!("free run, cycle {t}"),
            &sc,
            &g.state().unwrap(),
            Tolerance::FREE_RUN,
        );
    }
    Some(c.state().unwrap())
}

/// Input on even cycles below 60 and from 100 on; none in between, so the
/// free run also exercises multi-cycle submissions.
fn sheet_drive(t: u64) -> Option<(usize, Vec<f32>)> {
    ((t < 60 && t.is_multiple_of(2)) || t >= 100).then(|| (0, retina(t)))
}

#[test]
fn one_step_matches_cpu_for_200_cycles() {
    one_step(sheet_net(), GpuOptions::default(), 200, sheet_drive);
}

#[test]
fn free_run_matches_cpu() {
    let net = sheet_net();
    let Some(end) = free_run(net.clone(), GpuOptions::default(), 120, sheet_drive) else {
        return;
    };
    // The run did something: learning moved weights, noise and input moved
    // the sheets.
    for k in [0, 4, 5] {
        let moved = end.weights[k]
            .iter()
            .zip(&net.classes[k].csr.weights)
            .filter(|(a, b)| a != b)
            .count();
        assert!(moved > 0, "class {} did not learn", net.classes[k].name);
    }
    assert!(end.areas[1].activation.iter().any(|&s| s > 0.1));
    assert!(end.areas[2].activation.iter().any(|&s| s > 0.1));
}

#[test]
fn chunked_classes_match_cpu() {
    let net = sheet_net();
    // Each area's incoming links, all classes together.
    let merged: Vec<Csr> = (0..net.areas.len())
        .map(|a| {
            let mut ptr = vec![0u32; net.areas[a].nodes() + 1];
            for c in net.classes.iter().filter(|c| c.to == a) {
                for (x, r) in ptr.iter_mut().zip(c.csr.row_ptr.iter()) {
                    *x += r;
                }
            }
            let mut m = Csr::empty(net.areas[a].nodes(), 0);
            m.row_ptr = ptr.into();
            m
        })
        .collect();
    let most = merged.iter().map(|m| m.row_ptr[m.rows]).max().unwrap() as u64;
    // A limit that cuts the busiest area into about 8 chunks, and one of
    // 64 bytes (16 links) that gives nearly every row a chunk of its own
    // (rows longer than the limit included).
    for (limit, cycles) in [(4 * most.div_ceil(8), 60), (64, 4)] {
        let opts = GpuOptions {
            max_binding_bytes: Some(limit),
            max_cycles_per_submission: 5,
            ..GpuOptions::default()
        };
        let Some(g) = gpu(net.clone(), opts.clone()) else {
            return;
        };
        // r2v.exc learns on its sink's schedule (fused), v2m.exc and
        // m2m.inh on their own (the learning kernel).
        let learning: Vec<(bool, bool)> = net
            .classes
            .iter()
            .zip(g.fused_learning())
            .map(|(c, f)| (c.learn.is_some(), f))
            .collect();
        assert_eq!(learning[0], (true, true));
        assert_eq!(learning[4], (true, false));
        assert_eq!(learning[5], (true, false));
        let counts = g.chunk_counts();
        for ((area, m), n) in net.areas.iter().zip(&merged).zip(&counts) {
            assert_eq!(*n, m.chunks(limit as usize).len(), "{}", area.name);
            if 4 * m.row_ptr[m.rows] as u64 > 3 * limit {
                assert!(*n > 3, "{}: {n} chunks at {limit} bytes", area.name);
            }
        }
        assert!(counts.iter().any(|&n| n >= 8), "{counts:?}");
        drop(g);
        one_step(net.clone(), opts.clone(), cycles, sheet_drive);
        free_run(net.clone(), opts, cycles, sheet_drive);
    }
}

#[test]
fn comparator_reports_a_perturbed_kernel_parameter() {
    // Cycle 11: the visual and the motor sheet fire.
    let net = sheet_net();
    let mut c = CpuEngine::new(net.clone());
    c.set_output(0, &retina(0)).unwrap();
    c.run(0, 11).unwrap();
    let start = c.state().unwrap();
    c.step(11).unwrap();
    let want = c.state().unwrap();

    // The unperturbed engine agrees ...
    let Some(mut g) = gpu(net.clone(), GpuOptions::default()) else {
        return;
    };
    g.set_state(&start).unwrap();
    g.step(11).unwrap();
    assert_close(
        &net,
        "unperturbed",
        &want,
        &g.state().unwrap(),
        Tolerance::ONE_STEP,
    );

    // ... theta_O of the visual sheet off by 1e-3 in the kernel parameters ...
    let mut bent = net.clone();
    bent.areas[1].neuron.theta_output += 1e-3;
    let mut g = gpu(bent, GpuOptions::default()).unwrap();
    g.set_state(&start).unwrap();
    g.step(11).unwrap();
    let m = compare_states(&net, &want, &g.state().unwrap(), Tolerance::ONE_STEP)
        .expect_err("theta_O perturbation");
    assert!(m.location.starts_with("visual."), "{m}");

    // ... and one class' scale w_k off by 0.1 %.
    let mut bent = net.clone();
    bent.classes[4].scale *= 1.001;
    let mut g = gpu(bent, GpuOptions::default()).unwrap();
    g.set_state(&start).unwrap();
    g.step(11).unwrap();
    let m = compare_states(&net, &want, &g.state().unwrap(), Tolerance::ONE_STEP)
        .expect_err("scale perturbation");
    assert!(m.location.starts_with("motor."), "{m}");
}

#[test]
fn noise_matches_the_cpu_hash_exactly_enough() {
    // Pure noise: no links, no decay, a wide sd, so the activation is the
    // rectified noise itself; seed and cycle both above 2^32.
    let p = NeuronParams {
        noise: Noise { mean: 0.0, sd: 1.0 },
        ..NeuronParams::default()
    };
    let net = Network {
        seed: u64::MAX - 12345,
        areas: vec![area(
            "n",
            64,
            32,
            AreaKind::Cortical,
            Schedule::every_cycle(),
            p,
        )],
        classes: vec![],
    };
    let Some(mut g) = gpu(net.clone(), GpuOptions::default()) else {
        return;
    };
    let mut c = CpuEngine::new(net.clone());
    for t in [0, 1, 7, (1u64 << 32) + 3, u64::MAX - 1] {
        c.step(t).unwrap();
        g.step(t).unwrap();
        let (sc, sg) = (c.state().unwrap(), g.state().unwrap());
        assert_close(&net, &format!("cycle {t}"), &sc, &sg, Tolerance::ONE_STEP);
        assert!(sc.areas[0].activation.iter().filter(|&&s| s > 0.0).count() > 500);
    }
}

#[test]
fn reads_and_writes_address_the_right_area() {
    let net = sheet_net();
    let Some(mut g) = gpu(net.clone(), GpuOptions::default()) else {
        return;
    };
    assert_eq!(g.kind(), "gpu");
    assert!(!g.device_name().is_empty());
    assert_eq!(g.state().unwrap(), initial_state(&net));
    g.set_output(3, &[0.1, 0.2, 0.3, 0.4, 0.5, 0.6]).unwrap();
    assert_eq!(
        g.read_stage(3, Stage::Output).unwrap(),
        vec![0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    );
    assert_eq!(
        g.read_stage(2, Stage::Output).unwrap(),
        initial_state(&net).areas[2].output
    );
    let mut s = initial_state(&net);
    s.areas[2].refractory[5] = 3;
    s.areas[2].inhibition[1] = 0.25;
    s.weights[6][2] = 0.125;
    g.set_state(&s).unwrap();
    assert_eq!(g.read_stage(2, Stage::Refractory).unwrap()[5], 3.0);
    assert_eq!(g.read_stage(2, Stage::Inhibition).unwrap()[1], 0.25);
    assert_eq!(g.read_stage(1, Stage::Inhibition).unwrap(), vec![0.0; 100]);
    assert_eq!(g.read_weights(6).unwrap(), s.weights[6]);
    assert_eq!(g.state().unwrap(), s);
    // Bad requests are errors, and the engine still works after them.
    assert!(matches!(
        g.set_output(0, &[0.0; 3]),
        Err(EngineError::BadState(_))
    ));
    assert!(matches!(
        g.set_output(9, &[]),
        Err(EngineError::BadState(_))
    ));
    assert!(matches!(
        g.read_stage(9, Stage::Output),
        Err(EngineError::BadState(_))
    ));
    assert!(matches!(g.read_weights(99), Err(EngineError::BadState(_))));
    let mut bad = s.clone();
    bad.weights[0].pop();
    assert!(matches!(g.set_state(&bad), Err(EngineError::BadState(_))));
    g.step(0).unwrap();
}

#[test]
fn long_runs_batch_and_skip_idle_cycles() {
    // Cycles where nothing fires encode nothing; a long run equals the
    // CPU's (motor fires on odd cycles only, sender every third).
    let net = sheet_net();
    let opts = GpuOptions {
        max_cycles_per_submission: 16,
        ..GpuOptions::default()
    };
    let Some(mut g) = gpu(net.clone(), opts) else {
        return;
    };
    let mut c = CpuEngine::new(net.clone());
    for e in [&mut c as &mut dyn Engine, &mut g] {
        e.set_output(0, &retina(0)).unwrap();
        e.run(0, 37).unwrap();
        e.run(37, 38).unwrap();
        e.run(38, 38).unwrap();
        e.run(1000, 1003).unwrap();
    }
    assert_close(
        &net,
        "after 41 cycles",
        &c.state().unwrap(),
        &g.state().unwrap(),
        Tolerance::FREE_RUN,
    );
}

#[test]
fn random_states_one_step() {
    // Arbitrary (not dynamically reachable) states in: every branch of the
    // node update (refractory onset and end, rectification, the gate, all
    // four rule cases) sees many nodes.
    let net = sheet_net();
    let Some(mut g) = gpu(net.clone(), GpuOptions::default()) else {
        return;
    };
    let mut c = CpuEngine::new(net.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for t in 0..12 {
        let mut s = initial_state(&net);
        for a in &mut s.areas {
            for i in 0..a.nodes() {
                a.net_input[i] = rng.random_range(-1.0..1.0);
                a.inhibition[i] = rng.random_range(-1.0..1.0);
                a.activation[i] = rng.random_range(0.0..2.0);
                a.output[i] = rng.random_range(0.0..1.0);
                a.depression[i] = rng.random_range(0.0..2.0);
                a.average[i] = rng.random_range(0.0..0.2);
                a.refractory[i] = rng.random_range(0..5);
            }
        }
        for w in &mut s.weights {
            for x in w.iter_mut() {
                *x = rng.random_range(0.0..=1.0);
            }
        }
        c.set_state(&s).unwrap();
        g.set_state(&s).unwrap();
        c.step(t).unwrap();
        g.step(t).unwrap();
        assert_close(
            &net,
            &format!("random state {t}"),
            &c.state().unwrap(),
            &g.state().unwrap(),
            Tolerance::ONE_STEP,
        );
    }
}

// ---- grown models -----------------------------------------------------

/// A model with every connectivity type, both signs, each border mode,
/// both growth modes, learning on skipping schedules (its own kernel) and
/// on the sink area's schedule (fused into the area kernel, with clipped
/// rows of unequal length and mirrored ones of equal length),
/// refractoriness, noise and areas on different schedules.
const ALL_TYPES: &str = r#"{
  "name": "all_types",
  "seed": 77,
  "neuron": {"decay": 0.5, "depression_growth": 0.3, "depression_decay": 0.7,
             "depression_threshold": 0.9, "refractory_cycles": 3},
  "areas": [
    {"name": "in", "size": [9, 9], "kind": "input"},
    {"name": "a", "size": [9, 9], "neuron": {"noise": {"mean": 0.0, "sd": 0.05}}},
    {"name": "b", "size": [6, 6], "schedule": {"start": 1, "every": 2},
     "calibration": {"mode": "manual"}},
    {"name": "c", "size": [9, 9], "schedule": {"start": 0, "every": 3, "end": 150},
     "neuron": {"refractory_gain": 0.3}},
    {"name": "s", "size": [4, 1], "kind": "sender"}
  ],
  "links": [
    {"name": "in2a", "from": "in", "to": "a", "connectivity": {"type": "gaussian", "range": 2.5, "sigma": 1.5},
     "classes": [{"name": "exc", "weight": {"uniform": [0.3, 0.7]},
                  "learn": {"schedule": {"start": 2, "every": 3}}}]},
    {"name": "in2a_i", "from": "in", "to": "a", "border": "clip",
     "connectivity": {"type": "inhibitory_gaussian", "range": 1.5, "sigma": 1.0, "peak": 0.5},
     "classes": [{"name": "inh", "sign": "inhibitory", "threshold": 0.2, "weight": {"constant": 0.4},
                  "learn": {"rate": 0.2, "theta_pre": 0.25}}]},
    {"name": "a2a", "from": "a", "to": "a", "border": "wrap",
     "connectivity": {"type": "lateral_inhibition", "range": 4.0, "sigma_e": 1.2, "sigma_i": 2.4},
     "classes": [{"name": "exc", "priority": 0.5, "threshold": 0.1, "weight": {"constant": 0.9}},
                 {"name": "inh", "sign": "inhibitory", "priority": 0.5, "threshold": 0.1, "weight": {"constant": 0.3}}]},
    {"name": "a2b", "from": "a", "to": "b", "connectivity": {"type": "full", "probability": 0.3},
     "classes": [{"name": "exc", "gain": 0.05, "threshold": 0.3, "weight": {"uniform": [0.1, 0.9]},
                  "learn": {"schedule": {"start": 1, "every": 4}, "rule": [1.0, -0.5, 0.5, 0.0]}}]},
    {"name": "b2b", "from": "b", "to": "b", "border": "clip", "growth": "weighted",
     "connectivity": {"type": "lateral_inhibition_rings", "range": 3.0,
                      "radii": [0.2, 0.4, 0.6, 1.0], "probabilities": [1.0, 0.5, -0.8, -0.3]},
     "classes": [{"name": "exc", "gain": 0.3, "weight": {"constant": 0.8}},
                 {"name": "inh", "sign": "inhibitory", "gain": 0.5, "weight": {"constant": 0.5},
                  "learn": {"schedule": {"every": 5}}}]},
    {"name": "in2c", "from": "in", "to": "c", "border": "mirror",
     "connectivity": {"type": "gaussian", "range": 2.0, "sigma": 1.0},
     "classes": [{"name": "exc", "weight": {"uniform": [0.4, 0.8]},
                  "learn": {"schedule": {"start": 0, "every": 3, "end": 150}}}]},
    {"name": "a2c", "from": "a", "to": "c", "connectivity": {"type": "one_to_one"},
     "classes": [{"name": "inh", "sign": "inhibitory", "weight": {"constant": 0.6}}]},
    {"name": "b2s", "from": "b", "to": "s", "connectivity": {"type": "segmented", "axis": "y"},
     "classes": [{"name": "exc", "weight": {"constant": 0.7}}]}
  ]
}"#;

fn grown(json: &str) -> (nsp::model::Model, Network) {
    let model = nsp::model::Model::from_json(json).expect("model");
    let net = nsp::growth::grow(&model).expect("growth");
    (model, net)
}

#[test]
fn every_connectivity_type_matches_cpu() {
    let (_, net) = grown(ALL_TYPES);
    for c in &net.classes {
        assert!(c.csr.nnz() > 0, "{} grew nothing", c.name);
    }
    if let Some(g) = gpu(net.clone(), GpuOptions::default()) {
        let fused: Vec<&str> = net
            .classes
            .iter()
            .zip(g.fused_learning())
            .filter(|(_, f)| *f)
            .map(|(c, _)| c.name.as_str())
            .collect();
        assert_eq!(fused, ["in2a_i.inh", "in2c.exc"]);
    }
    let drive = |t: u64| Some((0, retina9(t)));
    one_step(net.clone(), GpuOptions::default(), 200, drive);
    let end = free_run(net.clone(), GpuOptions::default(), 80, |t| {
        (t < 40 || t.is_multiple_of(5)).then(|| (0, retina9(t)))
    });
    if let Some(end) = end {
        for (k, c) in net
            .classes
            .iter()
            .enumerate()
            .filter(|(_, c)| c.learn.is_some())
        {
            assert_ne!(end.weights[k], c.csr.weights, "{} did not learn", c.name);
        }
    }
}

/// The default model (Neurobot II) in its closed loop: eye, oscillator and
/// arm run on the CPU around either engine.
#[test]
fn default_model_matches_cpu() {
    let model = nsp::model::Model::load(None).expect("default model");
    let net = nsp::growth::grow(&model).expect("growth");
    // (a) one step from the CPU's state, every cycle of 200.
    let Some(mut g) = gpu(net.clone(), GpuOptions::default()) else {
        return;
    };
    let mut c = CpuEngine::new(net.clone());
    let mut world = nsp::world::World::new(&model);
    let mut moved = 0;
    for t in 0..200 {
        for (a, v) in world.input_phase(t) {
            c.set_output(a, &v).unwrap();
        }
        g.set_state(&c.state().unwrap()).unwrap();
        c.step(t).unwrap();
        g.step(t).unwrap();
        assert_close(
            &net,
            &format!("cycle {t}"),
            &c.state().unwrap(),
            &g.state().unwrap(),
            Tolerance::ONE_STEP,
        );
        if world.arm_fires(t) {
            if let Some(sender) = world.sender_area() {
                let out = c.read_stage(sender, Stage::Output).unwrap();
                moved += world.output_effect(&out).is_some() as u32;
            }
        }
    }
    assert!(moved > 0, "the arm never moved");
    drop(g);
    // (b) free run: two closed loops, one per engine, 100 cycles.
    let g = gpu(net.clone(), GpuOptions::default()).unwrap();
    let mut sc = nsp::simulation::Simulation::new(&model, Box::new(CpuEngine::new(net.clone())));
    let mut sg = nsp::simulation::Simulation::new(&model, Box::new(g));
    for t in 0..100 {
        sc.step().unwrap();
        sg.step().unwrap();
        let (a, b) = (sc.engine.state().unwrap(), sg.engine.state().unwrap());
        assert_close(
            &net,
            &format!("free run, cycle {t}"),
            &a,
            &b,
            Tolerance::FREE_RUN,
        );
    }
    // The arms moved alike.
    let (wa, wb) = (sc.world.state(), sg.world.state());
    assert_eq!(wa.angles.len(), 3);
    for (x, y) in wa.angles.iter().zip(&wb.angles) {
        assert!(
            (x - y).abs() < 1e-3,
            "arm angles {:?} vs {:?}",
            wa.angles,
            wb.angles
        );
    }
}

/// A moving blob on a 9 x 9 input.
fn retina9(t: u64) -> Vec<f32> {
    let (cx, cy) = (
        4.0 + 3.0 * (t as f32 * 0.13).sin(),
        4.0 + 3.0 * (t as f32 * 0.09).cos(),
    );
    (0..81)
        .map(|i| {
            let (x, y) = ((i % 9) as f32, (i / 9) as f32);
            (-((x - cx).powi(2) + (y - cy).powi(2)) / 3.0).exp()
        })
        .collect()
}

#[test]
fn the_non_finite_guard_finds_what_a_state_scan_finds() {
    use nsp::engine::NonFinite;
    let net = sheet_net();
    let opts = GpuOptions {
        max_binding_bytes: Some(256),
        ..GpuOptions::default()
    };
    let Some(mut g) = gpu(net.clone(), opts) else {
        return;
    };
    assert_eq!(g.find_non_finite().unwrap(), None);
    let base = initial_state(&net);
    type Poke = fn(&mut State);
    let pokes: [Poke; 7] = [
        |s| s.areas[2].inhibition[7] = f32::NAN,
        |s| s.areas[1].average[99] = f32::INFINITY,
        |s| {
            s.areas[3].net_input[0] = f32::NEG_INFINITY;
            s.areas[2].depression[3] = f32::NAN;
            s.areas[2].inhibition[40] = f32::NAN;
        },
        |s| {
            s.areas[4].activation[5] = f32::NAN;
            s.areas[4].output[1] = f32::NAN;
        },
        |s| s.weights[4][200] = f32::NAN,
        |s| {
            s.weights[5][3] = f32::INFINITY;
            s.weights[4][150] = f32::NAN;
        },
        |s| {
            s.weights[0][1] = f32::NAN;
            s.areas[0].output[50] = f32::INFINITY;
        },
    ];
    for (i, poke) in pokes.iter().enumerate() {
        let mut s = base.clone();
        poke(&mut s);
        g.set_state(&s).unwrap();
        let want = NonFinite::find(&s);
        assert!(want.is_some());
        let got = g.find_non_finite().unwrap();
        // NaN != NaN: compare the places and the values' kinds.
        assert_eq!(format!("{got:?}"), format!("{want:?}"), "poke {i}");
    }
    g.set_state(&base).unwrap();
    assert_eq!(g.find_non_finite().unwrap(), None);
    // Unchunked, rows 0 and 1 of r2v.exc share a slice: row 1's first link
    // lies before row 0's second on the device; CSR order decides.
    let Some(mut g) = gpu(net.clone(), GpuOptions::default()) else {
        return;
    };
    let r1 = net.classes[0].csr.row_ptr[1] as usize;
    assert!(r1 >= 2);
    let mut s = base.clone();
    s.weights[0][r1] = f32::INFINITY;
    s.weights[0][1] = f32::NAN;
    g.set_state(&s).unwrap();
    let want = NonFinite::find(&s);
    assert!(matches!(
        want,
        Some(NonFinite::Weight {
            class: 0,
            link: 1,
            ..
        })
    ));
    assert_eq!(
        format!("{:?}", g.find_non_finite().unwrap()),
        format!("{want:?}")
    );
}

#[test]
fn gpu_runs_are_bit_for_bit_reproducible() {
    let net = sheet_net();
    let mut states = Vec::new();
    for per in [64, 3] {
        let opts = GpuOptions {
            max_cycles_per_submission: per,
            ..GpuOptions::default()
        };
        let Some(mut g) = gpu(net.clone(), opts) else {
            return;
        };
        g.set_output(0, &retina(0)).unwrap();
        g.run(0, 30).unwrap();
        states.push(g.state().unwrap());
    }
    // Every thread sums its rows in a fixed order: no atomics, no races.
    assert!(states[0] == states[1], "two GPU runs differ");
}
