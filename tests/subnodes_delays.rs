//! Subnodes and transmission delays (equations.md sections 10 and 11): a
//! pulse through a delayed chain arrives exactly d cycles later, subnode
//! sums match a hand computation from the recorded stages, the multi-core
//! engine equals the reference bit for bit on a grown model with learning
//! and noise that uses both, the model keys are checked with their JSON
//! paths, and checkpoints carry the new state.

mod common;

use nsp::engine::cpu::CpuEngine;
use nsp::engine::parallel::{Kernel, ParallelEngine, ParallelOptions};
use nsp::engine::Engine;
use nsp::model::Model;
use nsp::network::Network;
use nsp::state::{Stage, State};

fn grow(json: &str) -> Network {
    nsp::growth::grow(&Model::from_json(json).unwrap()).unwrap()
}

/// The engines to check: the reference, the multi-core engine with its
/// default split and with tiny always-parallel chunks, and the GPU engine
/// (where there is an adapter).
fn engines(net: &Network) -> Vec<(String, Box<dyn Engine>)> {
    let mut v: Vec<(String, Box<dyn Engine>)> = vec![
        ("cpu".into(), Box::new(CpuEngine::new(net.clone()))),
        (
            "parallel".into(),
            Box::new(ParallelEngine::try_new(net.clone(), ParallelOptions::default()).unwrap()),
        ),
        (
            "parallel tiny chunks".into(),
            Box::new(
                ParallelEngine::try_new(
                    net.clone(),
                    ParallelOptions {
                        chunk_links: 3,
                        chunk_rows: 2,
                        sequential_below: 0,
                        ..ParallelOptions::default()
                    },
                )
                .unwrap(),
            ),
        ),
    ];
    // Where there is no adapter, a visible skip (a failure with
    // NSP_REQUIRE_GPU=1); any other error of the GPU engine fails.
    if let Some(g) = common::gpu_or_skip(net.clone(), Default::default()) {
        v.push(("gpu".into(), Box::new(g)));
    }
    v
}

/// A chain `inp -> mid -> out`, one-to-one, weights 1, manual gain 1,
/// delays `d1` and `d2`; `mid` updates every `mid_every` cycles. A pulse
/// of 1 gives mid `A = 0.5`, gate 0.5, `o = sigma(0.25) = 0.38`, above the
/// second link's threshold 0.2; mid's resting output 0.047 is below it.
fn chain(d1: u32, d2: u32, mid_every: u32) -> String {
    format!(
        r#"{{"name": "chain", "seed": 5,
        "areas": [
          {{"name": "inp", "size": [3, 1], "kind": "input"}},
          {{"name": "mid", "size": [3, 1], "schedule": {{"start": 0, "every": {mid_every}}},
            "calibration": {{"mode": "manual"}}}},
          {{"name": "out", "size": [3, 1], "calibration": {{"mode": "manual"}}}}
        ],
        "links": [
          {{"name": "a", "from": "inp", "to": "mid", "connectivity": {{"type": "one_to_one"}},
            "classes": [{{"name": "c", "threshold": 0.5, "delay": {d1}}}]}},
          {{"name": "b", "from": "mid", "to": "out", "connectivity": {{"type": "one_to_one"}},
            "classes": [{{"name": "c", "threshold": 0.2, "delay": {d2}}}]}}
        ]}}"#
    )
}

/// Runs `cycles` cycles with a pulse of 1 on node 1 of `inp` in cycle
/// `pulse` (0 otherwise) and returns `net_input` of `area` per cycle.
fn pulse_run(
    e: &mut dyn Engine,
    net: &Network,
    area: &str,
    pulse: u64,
    cycles: u64,
) -> Vec<Vec<f32>> {
    let inp = net.area_index("inp").unwrap();
    let a = net.area_index(area).unwrap();
    (0..cycles)
        .map(|t| {
            let v = if t == pulse { 1.0 } else { 0.0 };
            e.set_output(inp, &[0.0, v, 0.0]).unwrap();
            e.step(t).unwrap();
            e.read_stage(a, Stage::NetInput).unwrap()
        })
        .collect()
}

/// The cycles in which node 1's recorded net input is above zero.
fn arrivals(series: &[Vec<f32>]) -> Vec<usize> {
    (0..series.len()).filter(|&t| series[t][1] > 0.0).collect()
}

/// Checks that `delayed` is `undelayed` moved `d` cycles later: the same
/// arrival cycles plus d, and the same values there.
fn check_shift(undelayed: &[Vec<f32>], delayed: &[Vec<f32>], d: usize) -> Result<(), String> {
    let (a0, ad) = (arrivals(undelayed), arrivals(delayed));
    if a0.is_empty() {
        return Err("no pulse arrived without delay".into());
    }
    let want: Vec<usize> = a0
        .iter()
        .map(|t| t + d)
        .filter(|&t| t < delayed.len())
        .collect();
    if ad != want {
        return Err(format!("arrivals {ad:?}, expected {want:?}"));
    }
    for (&t0, &td) in a0.iter().zip(&ad) {
        if undelayed[t0] != delayed[td] {
            return Err(format!(
                "cycle {td}: {:?} vs {:?}",
                delayed[td], undelayed[t0]
            ));
        }
    }
    Ok(())
}

fn engine_named(net: &Network, name: &str) -> Box<dyn Engine> {
    engines(net).into_iter().find(|(n, _)| n == name).unwrap().1
}

#[test]
fn a_delayed_chain_delivers_a_pulse_exactly_d_cycles_later_on_every_engine() {
    // (d1, d2, mid's every, pulse cycle): mid is the sink of delay d1 and
    // the source of delay d2. With mid on a schedule, a pulse that reaches
    // it in a cycle it fires in is shifted alike, and its held output is
    // delivered d2 cycles late to `out`, which fires every cycle.
    let cases = [
        (3, 0, 1, 2),
        (0, 4, 1, 0),
        (2, 5, 1, 7),
        (0, 3, 2, 4),
        (6, 2, 3, 3),
        (4, 1, 2, 2),
    ];
    let cycles = 30;
    for (d1, d2, every, pulse) in cases {
        let base = grow(&chain(0, 0, every));
        let delayed = grow(&chain(d1, d2, every));
        // The engines that run the delayed network (each also runs the base).
        for (name, _) in engines(&delayed) {
            for (area, d) in [("mid", d1), ("out", d1 + d2)] {
                let s0 = pulse_run(
                    engine_named(&base, &name).as_mut(),
                    &base,
                    area,
                    pulse,
                    cycles,
                );
                let sd = pulse_run(
                    engine_named(&delayed, &name).as_mut(),
                    &delayed,
                    area,
                    pulse,
                    cycles,
                );
                check_shift(&s0, &sd, d as usize).unwrap_or_else(|m| {
                    panic!("{name}, {area}, delays {d1}+{d2}, every {every}, pulse {pulse}: {m}")
                });
            }
        }
    }
}

#[test]
fn a_sink_that_does_not_fire_when_the_pulse_arrives_does_not_read_it() {
    // mid fires on even cycles; the pulse of cycle 4 reaches it in cycle 5.
    let net = grow(&chain(1, 0, 2));
    for (name, mut e) in engines(&net) {
        let s = pulse_run(e.as_mut(), &net, "mid", 4, 20);
        assert!(arrivals(&s).is_empty(), "{name}: {:?}", arrivals(&s));
    }
}

#[test]
fn the_shift_check_catches_a_wrong_delay() {
    let base = grow(&chain(0, 0, 1));
    let delayed = grow(&chain(3, 0, 1));
    let mut e0 = CpuEngine::new(base.clone());
    let mut ed = CpuEngine::new(delayed.clone());
    let s0 = pulse_run(&mut e0, &base, "mid", 2, 20);
    let sd = pulse_run(&mut ed, &delayed, "mid", 2, 20);
    assert!(check_shift(&s0, &sd, 3).is_ok());
    for wrong in [2, 4, 0] {
        assert!(
            check_shift(&s0, &sd, wrong).is_err(),
            "shift {wrong} accepted"
        );
    }
    // A wrong value at the right cycle is caught too.
    let mut bad = sd.clone();
    let t = arrivals(&sd)[0];
    bad[t][1] *= 1.5;
    assert!(check_shift(&s0, &bad, 3).is_err());
}

/// Inputs `p`, `q`, `r` into `s` through the main node, a leaky distal
/// subnode and a shunting subnode.
const SUBNODES: &str = r#"{"name": "subnodes", "seed": 9,
  "areas": [
    {"name": "p", "size": [4, 2], "kind": "input"},
    {"name": "q", "size": [4, 2], "kind": "input"},
    {"name": "r", "size": [4, 2], "kind": "input"},
    {"name": "s", "size": [4, 2], "calibration": {"mode": "manual"},
     "subnodes": [
       {"name": "distal", "gain": 0.5, "decay": 0.6, "target": "net_input"},
       {"name": "shunt", "gain": 2.0, "target": "inhibition"}
     ]}
  ],
  "links": [
    {"name": "main", "from": "p", "to": "s", "connectivity": {"type": "one_to_one"},
     "classes": [{"name": "c", "gain": 0.8, "threshold": 0.1}]},
    {"name": "dist", "from": "q", "to": "s", "connectivity": {"type": "one_to_one"},
     "classes": [{"name": "c", "gain": 1.5, "subnode": "distal", "delay": 2}]},
    {"name": "sh", "from": "r", "to": "s", "connectivity": {"type": "one_to_one"},
     "classes": [{"name": "c", "sign": "inhibitory", "subnode": "shunt"}]}
  ]}"#;

fn pattern(n: usize, area: usize, t: u64) -> Vec<f32> {
    (0..n)
        .map(|i| {
            let h = nsp::equations::mix32((i as u32) ^ ((t as u32) << 8) ^ ((area as u32) << 20));
            nsp::equations::hash_uniform(h)
        })
        .collect()
}

/// The recorded stages of a subnode run: per cycle the outputs of p, q, r
/// and the net input and inhibition of s.
struct Recorded {
    p: Vec<Vec<f32>>,
    q: Vec<Vec<f32>>,
    r: Vec<Vec<f32>>,
    a: Vec<Vec<f32>>,
    i: Vec<Vec<f32>>,
}

fn record_subnodes(e: &mut dyn Engine, net: &Network, cycles: u64) -> Recorded {
    let idx = |n: &str| net.area_index(n).unwrap();
    let mut rec = Recorded {
        p: vec![],
        q: vec![],
        r: vec![],
        a: vec![],
        i: vec![],
    };
    for t in 0..cycles {
        for (k, name) in ["p", "q", "r"].iter().enumerate() {
            e.set_output(idx(name), &pattern(8, k, t)).unwrap();
        }
        e.step(t).unwrap();
        rec.p.push(e.read_stage(idx("p"), Stage::Output).unwrap());
        rec.q.push(e.read_stage(idx("q"), Stage::Output).unwrap());
        rec.r.push(e.read_stage(idx("r"), Stage::Output).unwrap());
        rec.a.push(e.read_stage(idx("s"), Stage::NetInput).unwrap());
        rec.i
            .push(e.read_stage(idx("s"), Stage::Inhibition).unwrap());
    }
    rec
}

/// Section 10 by hand from the recorded stages: weights 1 (one-to-one,
/// constant 1), scales = the manual gains; the distal class reads q of
/// two cycles before (its initial output, 0, before cycle 0).
// The nodes index several recorded series at once.
#[allow(clippy::needless_range_loop)]
fn check_by_hand(rec: &Recorded, decay: f32, gain_d: f32) -> Result<(), String> {
    let thr = |o: f32, th: f32| if o > th { o - th } else { 0.0 };
    let mut u = [0.0f64; 8];
    for t in 0..rec.a.len() {
        for n in 0..8 {
            let q = if t >= 2 { rec.q[t - 2][n] } else { 0.0 };
            u[n] = 1.5 * thr(q, 0.0) as f64 + decay as f64 * u[n];
            let a = 0.8 * thr(rec.p[t][n], 0.1) as f64 + gain_d as f64 * u[n];
            let i = 2.0 * thr(rec.r[t][n], 0.0) as f64;
            for (what, want, got) in [
                ("net_input", a, rec.a[t][n]),
                ("inhibition", i, rec.i[t][n]),
            ] {
                if (want - got as f64).abs() > 1e-5 * (1.0 + want.abs()) {
                    return Err(format!(
                        "cycle {t} node {n} {what}: {got} by the engine, {want} by hand"
                    ));
                }
            }
        }
    }
    Ok(())
}

#[test]
fn subnode_gain_decay_and_target_match_a_hand_computation_on_every_engine() {
    let net = grow(SUBNODES);
    for (name, mut e) in engines(&net) {
        let rec = record_subnodes(e.as_mut(), &net, 25);
        check_by_hand(&rec, 0.6, 0.5).unwrap_or_else(|m| panic!("{name}: {m}"));
    }
}

#[test]
fn the_hand_computation_catches_a_wrong_decay_or_gain() {
    let net = grow(SUBNODES);
    let rec = record_subnodes(&mut CpuEngine::new(net.clone()), &net, 25);
    assert!(check_by_hand(&rec, 0.6, 0.5).is_ok());
    assert!(
        check_by_hand(&rec, 0.5, 0.5).is_err(),
        "wrong decay accepted"
    );
    assert!(
        check_by_hand(&rec, 0.6, 0.4).is_err(),
        "wrong gain accepted"
    );
}

/// A grown model with learning, noise, schedules, subnodes and delays.
const GROWN: &str = r#"{"name": "grown_extras", "seed": 77,
  "neuron": {"decay": 0.3, "noise": {"sd": 0.05}, "depression_growth": 0.2,
             "depression_decay": 0.5, "refractory_cycles": 2},
  "areas": [
    {"name": "retina", "size": [9, 7], "kind": "input"},
    {"name": "v1", "size": [8, 8],
     "subnodes": [{"name": "distal", "gain": 0.7, "decay": 0.4},
                  {"name": "shunt", "gain": 1.3, "decay": 0.2, "target": "inhibition"}]},
    {"name": "v2", "size": [6, 5], "schedule": {"start": 1, "every": 2},
     "subnodes": [{"name": "fb", "gain": 0.9, "decay": 0.5}]}
  ],
  "links": [
    {"name": "ff", "from": "retina", "to": "v1",
     "connectivity": {"type": "gaussian", "range": 2.5, "sigma": 1.2},
     "classes": [{"name": "c", "weight": {"uniform": [0.2, 0.9]},
                  "learn": {"rate": 0.2}}]},
    {"name": "far", "from": "retina", "to": "v1",
     "connectivity": {"type": "gaussian", "range": 3.0, "sigma": 2.0},
     "classes": [{"name": "c", "weight": {"uniform": [0.1, 0.6]}, "delay": 3, "subnode": "distal",
                  "learn": {"rate": 0.1, "schedule": {"start": 2, "every": 3}}}]},
    {"name": "li", "from": "v1", "to": "v1",
     "connectivity": {"type": "lateral_inhibition", "range": 2.4, "sigma_e": 0.72, "sigma_i": 1.44},
     "classes": [{"name": "e", "sign": "excitatory", "delay": 1},
                 {"name": "i", "sign": "inhibitory", "subnode": "shunt", "delay": 2}]},
    {"name": "up", "from": "v1", "to": "v2",
     "connectivity": {"type": "gaussian", "range": 2.0, "sigma": 1.0},
     "classes": [{"name": "c", "delay": 4, "learn": {"rate": 0.15}}]},
    {"name": "down", "from": "v2", "to": "v1",
     "connectivity": {"type": "gaussian", "range": 2.0, "sigma": 1.5},
     "classes": [{"name": "c", "subnode": "distal", "delay": 5}]}
  ]}"#;

/// Every value of two states, bit for bit, the added parts included.
fn bit_difference(a: &State, b: &State) -> Option<String> {
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<u32>>();
    for (n, (x, y)) in a.areas.iter().zip(&b.areas).enumerate() {
        for st in Stage::ALL {
            if bits(&x.stage(st)) != bits(&y.stage(st)) {
                return Some(format!("area {n} {st}"));
            }
        }
        let flat = |v: &[Vec<f32>]| bits(&v.concat());
        if flat(&x.subnodes) != flat(&y.subnodes) {
            return Some(format!("area {n} subnodes"));
        }
        if flat(&x.history) != flat(&y.history) {
            return Some(format!("area {n} history"));
        }
        if x.asleep != y.asleep || bits(&x.rho) != bits(&y.rho) || x.moved != y.moved {
            return Some(format!("area {n} sleeping state"));
        }
    }
    for (k, (u, v)) in a.weights.iter().zip(&b.weights).enumerate() {
        if bits(u) != bits(v) {
            return Some(format!("class {k} weights"));
        }
    }
    (a.areas.len() != b.areas.len()).then(|| "area counts".into())
}

#[test]
fn multi_core_engine_equals_the_reference_bit_for_bit_with_subnodes_and_delays() {
    let net = grow(GROWN);
    assert!(net.classes.iter().any(|c| c.delay > 0 && c.learn.is_some()));
    let retina = net.area_index("retina").unwrap();
    let mut reference = CpuEngine::new(net.clone());
    let mut others: Vec<(String, usize, ParallelEngine)> = Vec::new();
    for threads in [1, 2, 3] {
        for opts in [
            ParallelOptions::default(),
            ParallelOptions {
                kernel: Kernel::Scalar,
                ..Default::default()
            },
            ParallelOptions {
                chunk_links: 17,
                chunk_rows: 5,
                sequential_below: 0,
                ..Default::default()
            },
        ] {
            others.push((
                format!("{threads} threads {opts:?}"),
                threads,
                ParallelEngine::try_new(net.clone(), opts).unwrap(),
            ));
        }
    }
    let pools: Vec<rayon::ThreadPool> = (1..=3)
        .map(|n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
        })
        .collect();
    for t in 0..40 {
        let input = pattern(63, 0, t);
        reference.set_output(retina, &input).unwrap();
        reference.step(t).unwrap();
        let want = reference.state().unwrap();
        for (name, threads, e) in others.iter_mut() {
            pools[*threads - 1].install(|| {
                e.set_output(retina, &input).unwrap();
                e.step(t).unwrap();
            });
            if let Some(d) = bit_difference(&want, &e.state().unwrap()) {
                panic!("{name}, cycle {t}: {d}");
            }
        }
    }
    // The run did move the new state.
    let s = reference.state().unwrap();
    let v1 = net.area_index("v1").unwrap();
    assert!(s.areas[v1].subnodes[0].iter().any(|&u| u != 0.0));
    assert_eq!(s.areas[retina].history.len(), 3);
}

#[test]
fn the_bit_comparator_catches_one_ulp_in_every_added_part() {
    let net = grow(GROWN);
    let mut e = CpuEngine::new(net.clone());
    for t in 0..6 {
        e.set_output(0, &pattern(63, 0, t)).unwrap();
        e.step(t).unwrap();
    }
    let s = e.state().unwrap();
    assert_eq!(bit_difference(&s, &s), None);
    let ulp = |x: &mut f32| *x = f32::from_bits(x.to_bits() ^ 1);
    let mut b = s.clone();
    ulp(&mut b.areas[1].subnodes[1][5]);
    assert!(bit_difference(&s, &b).unwrap().contains("subnodes"));
    let mut b = s.clone();
    ulp(&mut b.areas[0].history[2][7]);
    assert!(bit_difference(&s, &b).unwrap().contains("history"));
    let mut b = s.clone();
    ulp(&mut b.areas[2].net_input[3]);
    assert!(bit_difference(&s, &b).is_some());
}

/// `GROWN` on the multi-core engine after 9 cycles of input, and its
/// checkpoint (cycle 9 of 20) in a scratch folder named `tag`: the
/// network, the engine, the folder and the checkpoint's path.
fn checkpointed_at_nine(
    tag: &str,
) -> (
    nsp::Network,
    ParallelEngine,
    common::cli::Scratch,
    std::path::PathBuf,
) {
    let model = Model::from_json(GROWN).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    let mut a = ParallelEngine::new(net.clone());
    for t in 0..9 {
        a.set_output(0, &pattern(63, 0, t)).unwrap();
        a.step(t).unwrap();
    }
    let dir = common::cli::scratch(tag);
    let world = nsp::world::World::new(&model).state();
    let path =
        nsp::record::checkpoint::write(&dir, &model, &net, (9, 20), &a.state().unwrap(), &world)
            .unwrap();
    (net, a, dir, path)
}

#[test]
fn checkpoints_and_set_state_carry_subnodes_and_delay_rings() {
    let (net, mut a, dir, path) = checkpointed_at_nine("subnodes_checkpoint");
    let ck = nsp::record::checkpoint::read(&path).unwrap();
    assert_eq!(bit_difference(&a.state().unwrap(), &ck.state), None);
    // A reference engine continued from the checkpoint runs as the
    // engine that never stopped.
    let mut b = CpuEngine::new(net.clone());
    b.set_state(&ck.state).unwrap();
    for t in 9..20 {
        let input = pattern(63, 0, t);
        a.set_output(0, &input).unwrap();
        b.set_output(0, &input).unwrap();
        a.step(t).unwrap();
        b.step(t).unwrap();
    }
    assert_eq!(
        bit_difference(&a.state().unwrap(), &b.state().unwrap()),
        None
    );
    // Without the ring (a state that lacks it), the run differs: the
    // checkpoint's ring is what made them equal.
    let mut c = CpuEngine::new(net);
    let mut lacking = ck.state.clone();
    for s in &mut lacking.areas {
        s.history.clear();
    }
    c.set_state(&lacking).unwrap();
    let mut b2 = CpuEngine::new(grow(GROWN));
    b2.set_state(&ck.state).unwrap();
    for t in 9..14 {
        let input = pattern(63, 0, t);
        b2.set_output(0, &input).unwrap();
        c.set_output(0, &input).unwrap();
        b2.step(t).unwrap();
        c.step(t).unwrap();
    }
    assert!(bit_difference(&b2.state().unwrap(), &c.state().unwrap()).is_some());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A NaN or infinity in a checkpoint's subnode states or delay ring is
/// refused naming the file, as in its stages: nsp never writes one.
#[test]
fn a_checkpoint_with_a_non_finite_subnode_or_ring_value_is_refused() {
    let (_, _, dir, path) = checkpointed_at_nine("subnodes_checkpoint_nan");
    let mut spoiled = 0;
    for e in std::fs::read_dir(path.join("areas")).unwrap() {
        let file = e.unwrap().path();
        let name = file.file_name().unwrap().to_string_lossy().to_string();
        if !(name.ends_with(".subnode.npy") || name.ends_with(".history.npy")) {
            continue;
        }
        let good = std::fs::read(&file).unwrap();
        let arr = nsp::record::npy::read_npy::<f32>(&file).unwrap();
        for bad in [f32::NAN, f32::INFINITY] {
            let mut v = arr.data.clone();
            let mid = v.len() / 2;
            v[mid] = bad;
            nsp::record::npy::write_f32(&file, &arr.shape, &v).unwrap();
            let err = nsp::record::checkpoint::read(&path).err();
            let text = err.map(|e| e.to_string()).unwrap_or_default();
            assert!(
                text.contains(&name) && text.contains(&format!("{bad}")),
                "{name}: {text:?}"
            );
        }
        std::fs::write(&file, good).unwrap();
        spoiled += 1;
    }
    assert!(
        spoiled >= 2,
        "the model's checkpoint has {spoiled} subnode or ring files"
    );
    // Mended, it reads again.
    assert!(nsp::record::checkpoint::read(&path).is_ok());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A model with one key changed, its error path and message.
fn refusal(edit: impl Fn(&mut serde_json::Value)) -> nsp::ModelError {
    let mut v: serde_json::Value = serde_json::from_str(SUBNODES).unwrap();
    edit(&mut v);
    Model::from_json(&v.to_string()).unwrap_err()
}

#[test]
fn bad_subnode_and_delay_keys_are_refused_with_their_json_path() {
    let e = refusal(|v| v["links"][1]["classes"][0]["subnode"] = "distl".into());
    assert_eq!(e.path, "links[1].classes[0].subnode");
    assert!(
        e.message.contains("did you mean \"distal\""),
        "{}",
        e.message
    );
    let e = refusal(|v| v["links"][1]["classes"][0]["delay"] = (-1).into());
    assert_eq!(e.path, "links[1].classes[0].delay", "{e}");
    let e = refusal(|v| v["links"][1]["classes"][0]["delay"] = 5000.into());
    assert_eq!(e.path, "links[1].classes[0].delay", "{e}");
    let e = refusal(|v| v["areas"][3]["subnodes"][0]["target"] = "output".into());
    assert_eq!(e.path, "areas[3].subnodes[0].target", "{e}");
    let e = refusal(|v| v["areas"][3]["subnodes"][1]["name"] = "distal".into());
    assert_eq!(e.path, "areas[3].subnodes[1].name", "{e}");
    let e = refusal(|v| v["areas"][3]["subnodes"][0]["decay"] = 1.5.into());
    assert_eq!(e.path, "areas[3].subnodes[0].decay", "{e}");
    let e = refusal(|v| v["areas"][3]["stable_difference"] = (-1.0).into());
    assert_eq!(e.path, "areas[3].stable_difference", "{e}");
}

#[test]
fn the_cli_refuses_them_with_exit_2_and_inspect_reports_the_rings() {
    let dir = common::cli::scratch("subnodes_cli");
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.json");
    std::fs::write(
        &bad,
        SUBNODES.replace("\"subnode\": \"distal\"", "\"subnode\": \"nowhere\""),
    )
    .unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_nsp"))
        .args(["inspect", bad.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("links[1].classes[0].subnode"), "{err}");
    let good = dir.join("good.json");
    std::fs::write(&good, GROWN).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_nsp"))
        .args(["inspect", good.to_str().unwrap(), "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // retina: delays 3; v1: 2 (li) and 4 (up) -> 4; v2: 5.
    assert_eq!(v["delays"]["retina"]["depth"], 3);
    assert_eq!(v["delays"]["v1"]["depth"], 4);
    assert_eq!(v["delays"]["v2"]["depth"], 5);
    assert_eq!(v["delays"]["v1"]["bytes"], 4 * 5 * 64);
    let _ = std::fs::remove_dir_all(&dir);
}

// The GPU engine against the reference (equations.md sections 10 and 11
// on the device), within the tolerances of tests/gpu_equivalence.rs.

use nsp::engine::gpu::compare::{compare_states, Tolerance};

/// For `cycles` cycles: the reference's state (of `net`) into the GPU
/// engine of `gpu_net`, one step on both, every stage, subnode state,
/// history row and weight compared. `None` without an adapter; else the
/// values compared or the first cycle that differs.
fn gpu_one_step(net: &Network, gpu_net: &Network, cycles: u64) -> Option<Result<usize, String>> {
    let mut g = common::gpu_or_skip(gpu_net.clone(), Default::default())?;
    let mut c = CpuEngine::new(net.clone());
    let mut compared = 0;
    for t in 0..cycles {
        c.set_output(0, &pattern(63, 0, t)).unwrap();
        g.set_state(&c.state().unwrap()).unwrap();
        c.step(t).unwrap();
        g.step(t).unwrap();
        match compare_states(
            net,
            &c.state().unwrap(),
            &g.state().unwrap(),
            Tolerance::ONE_STEP,
        ) {
            Ok(n) => compared += n,
            Err(m) => return Some(Err(format!("cycle {t}: {m}"))),
        }
    }
    Some(Ok(compared))
}

#[test]
fn gpu_matches_the_reference_every_cycle_with_subnodes_and_delays() {
    let net = grow(GROWN);
    let Some(r) = gpu_one_step(&net, &net, 40) else {
        return;
    };
    let compared = r.unwrap_or_else(|m| panic!("one step: {m}"));
    assert!(compared > 40 * 1000, "{compared}");
    // A free run from the same start: cycles with input one by one,
    // stretches without in one submission of several cycles.
    let mut g = common::gpu_or_skip(net.clone(), Default::default()).unwrap();
    let mut c = CpuEngine::new(net.clone());
    let mut t = 0;
    while t < 40 {
        if t < 20 && t % 2 == 0 {
            for e in [&mut c as &mut dyn Engine, &mut g] {
                e.set_output(0, &pattern(63, 0, t)).unwrap();
                e.step(t).unwrap();
            }
            t += 1;
        } else {
            let to = (t + 5).min(40);
            c.run(t, to).unwrap();
            g.run(t, to).unwrap();
            t = to;
        }
        if let Err(m) = compare_states(
            &net,
            &c.state().unwrap(),
            &g.state().unwrap(),
            Tolerance::FREE_RUN,
        ) {
            panic!("free run, cycle {t}: {m}");
        }
    }
    // The run moved what the comparison covers.
    let s = g.state().unwrap();
    let v1 = net.area_index("v1").unwrap();
    assert!(s.areas[v1].subnodes[1].iter().any(|&u| u != 0.0));
    assert!(s.areas[v1].history[3]
        .iter()
        .any(|&o| o != s.areas[v1].output[0]));
}

#[test]
fn the_gpu_comparison_catches_a_wrong_delay_or_gain_on_the_gpu_side() {
    let net = grow(GROWN);
    let k = net
        .classes
        .iter()
        .position(|c| c.name == "li.e")
        .expect("li.e");
    assert_eq!(net.classes[k].delay, 1);
    // A delay of 3 keeps v1's ring depth (4), so the state still fits.
    let mut delay = net.clone();
    delay.classes[k].delay = 3;
    let v1 = net.area_index("v1").unwrap();
    let mut gain = net.clone();
    gain.areas[v1].subnodes[0].gain *= 1.01;
    let mut decay = net.clone();
    decay.areas[v1].subnodes[1].decay = 0.25;
    for (what, wrong) in [("delay", delay), ("gain", gain), ("decay", decay)] {
        let Some(r) = gpu_one_step(&net, &wrong, 40) else {
            return;
        };
        assert!(r.is_err(), "a wrong {what} on the GPU side was accepted");
    }
}

#[test]
fn a_checkpoint_written_on_one_engine_resumes_on_the_other() {
    let model = Model::from_json(GROWN).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    let Some(gpu) = common::gpu_or_skip(net.clone(), Default::default()) else {
        return;
    };
    let dir = common::cli::scratch("subnodes_checkpoint_gpu");
    let world = nsp::world::World::new(&model).state();
    let cpu: Box<dyn Engine> = Box::new(CpuEngine::new(net.clone()));
    let new_gpu = || -> Box<dyn Engine> {
        Box::new(common::gpu_or_skip(net.clone(), Default::default()).unwrap())
    };
    let new_cpu = || -> Box<dyn Engine> { Box::new(CpuEngine::new(net.clone())) };
    type Resume<'a> = (&'a str, Box<dyn Engine>, &'a dyn Fn() -> Box<dyn Engine>);
    let cases: [Resume<'_>; 2] = [
        ("cpu to gpu", cpu, &new_gpu),
        ("gpu to cpu", Box::new(gpu), &new_cpu),
    ];
    for (what, mut a, other) in cases {
        for t in 0..9 {
            a.set_output(0, &pattern(63, 0, t)).unwrap();
            a.step(t).unwrap();
        }
        let sub = dir.join(what.replace(' ', "_"));
        let path = nsp::record::checkpoint::write(
            &sub,
            &model,
            &net,
            (9, 20),
            &a.state().unwrap(),
            &world,
        )
        .unwrap();
        let ck = nsp::record::checkpoint::read(&path).unwrap();
        let mut b = other();
        b.set_state(&ck.state).unwrap();
        // The control: the same resume without the delay history.
        let mut c = other();
        let mut lacking = ck.state.clone();
        for s in &mut lacking.areas {
            s.history.clear();
        }
        c.set_state(&lacking).unwrap();
        for t in 9..20 {
            for e in [&mut a, &mut b, &mut c] {
                e.set_output(0, &pattern(63, 0, t)).unwrap();
                e.step(t).unwrap();
            }
        }
        let want = a.state().unwrap();
        if let Err(m) = compare_states(&net, &want, &b.state().unwrap(), Tolerance::FREE_RUN) {
            panic!("{what}: {m}");
        }
        assert!(
            compare_states(&net, &want, &c.state().unwrap(), Tolerance::FREE_RUN).is_err(),
            "{what}: the resume without the ring was accepted too"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn nsp_run_on_the_gpu_runs_subnodes_and_delays() {
    if common::gpu_or_skip(grow(GROWN), Default::default()).is_none() {
        return;
    }
    let m = common::cli::run_manifest(
        "subnodes_gpu_run",
        GROWN,
        &[
            "--backend",
            "gpu",
            "--cycles",
            "30",
            "--no-frames",
            "--quiet",
        ],
    );
    assert_eq!(m["engine"], "gpu");
}

#[test]
fn the_extras_kernels_parse_and_validate() {
    // As tests/gpu_layout.rs checks the other kernels; needs no adapter.
    let sources = nsp::engine::gpu::extras::shader_sources();
    let names: Vec<&str> = sources.iter().map(|s| s.0).collect();
    assert_eq!(names, ["area_extras", "learn_extras", "watch"]);
    for (name, src) in &sources {
        let module = naga::front::wgsl::parse_str(src)
            .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
        naga::valid::Validator::new(
            naga::valid::ValidationFlags::all(),
            naga::valid::Capabilities::empty(),
        )
        .validate(&module)
        .unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(src)));
        assert_eq!(module.entry_points.len(), 1, "{name}");
        assert_eq!(
            module.entry_points[0].workgroup_size,
            [nsp::engine::gpu::WORKGROUP, 1, 1],
            "{name}"
        );
    }
    // The validator is not vacuous: a kernel with a reserved word fails.
    let bad = sources[0].1.replace("to_inhibition", "target");
    assert!(naga::front::wgsl::parse_str(&bad).is_err());
}
