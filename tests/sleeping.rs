//! Sleeping nodes (equations.md section 12): the stated bound holds every
//! cycle against a full update from the same state, the awake fraction
//! falls on a quiet model and reaches the manifest, the multi-core engine
//! equals the reference bit for bit, and a model that cannot sleep gives
//! exactly the results of one without the key.

mod common;

use nsp::engine::cpu::CpuEngine;
use nsp::engine::parallel::{ParallelEngine, ParallelOptions};
use nsp::engine::Engine;
use nsp::model::{Model, Sign};
use nsp::network::Network;
use nsp::state::{Stage, State};

/// `inp` (set by the test) into `v`, with lateral inhibition in `v`.
fn quiet_model(eps: f64, noise: f64, learn: bool) -> String {
    quiet_model_of(Some(eps), noise, learn)
}

/// [`quiet_model`], with `stable_difference` absent for `None`.
fn quiet_model_of(eps: Option<f64>, noise: f64, learn: bool) -> String {
    let eps = eps.map_or(String::new(), |e| format!(r#""stable_difference": {e}, "#));
    // Learning that changes a weight wakes its node: it stops at cycle 20.
    let learn = if learn {
        r#", "learn": {"rate": 0.1, "schedule": {"start": 0, "every": 1, "end": 20}}"#
    } else {
        ""
    };
    format!(
        r#"{{"name": "quiet", "seed": 13,
        "neuron": {{"decay": 0.5}},
        "areas": [
          {{"name": "inp", "size": [10, 8], "kind": "input"}},
          {{"name": "v", "size": [9, 9], {eps}
            "neuron": {{"noise": {{"sd": {noise}}}}}}}
        ],
        "links": [
          {{"name": "ff", "from": "inp", "to": "v",
            "connectivity": {{"type": "gaussian", "range": 2.5, "sigma": 1.2}},
            "classes": [{{"name": "c", "weight": {{"uniform": [0.2, 0.9]}}{learn}}}]}},
          {{"name": "li", "from": "v", "to": "v",
            "connectivity": {{"type": "lateral_inhibition", "range": 2.4, "sigma_e": 0.72, "sigma_i": 1.44}},
            "classes": [{{"name": "e", "sign": "excitatory"}}, {{"name": "i", "sign": "inhibitory"}}]}}
        ]}}"#
    )
}

fn grow(json: &str) -> Network {
    nsp::growth::grow(&Model::from_json(json).unwrap()).unwrap()
}

/// A mostly quiet input: a fixed pattern, drifting by less than `drift`
/// per cycle, with a few nodes switched at cycles 25 and 50.
fn input(t: u64, drift: f32) -> Vec<f32> {
    (0..80)
        .map(|i| {
            let h = nsp::equations::mix32(i as u32 ^ 0xabc);
            let mut x = 0.2 + 0.6 * nsp::equations::hash_uniform(h);
            x += drift * ((t as f32 * 0.37 + i as f32).sin());
            if (t >= 25 && i % 17 == 3) || (t >= 50 && i % 23 == 5) {
                x = 1.0 - x;
            }
            x
        })
        .collect()
}

/// The stated bound for node i of area `a`: `(Delta_A, Delta_I)`.
fn input_bounds(net: &Network, a: usize, i: usize, eps: f32) -> (f32, f32) {
    let (mut da, mut di) = (0.0, 0.0);
    for c in net.classes.iter().filter(|c| c.to == a) {
        let row: f32 = c.csr.row(i).map(|l| c.csr.weights[l].abs()).sum();
        let d = 2.0 * eps * c.scale.abs() * row;
        match c.sign {
            Sign::Excitatory => da += d,
            Sign::Inhibitory => di += d,
        }
    }
    (da, di)
}

/// Checks equations.md section 12's bound for every node of `v` that slept
/// in a cycle: `held` is the sleeping engine's state after it, `full` one
/// full update from the state before it. Returns the nodes checked.
fn check_bound(
    net: &Network,
    eps: f32,
    before: &State,
    held: &State,
    full: &State,
) -> Result<usize, String> {
    let a = net.area_index("v").unwrap();
    let p = &net.areas[a].neuron;
    let (b, h, f) = (&before.areas[a], &held.areas[a], &full.areas[a]);
    let mut checked = 0;
    for i in 0..h.output.len() {
        if !(b.asleep[i] != 0 && b.asleep[i] == h.asleep[i]) {
            continue; // computed this cycle
        }
        checked += 1;
        let (da, di) = input_bounds(net, a, i, eps);
        let ds = da + h.net_input[i].abs() * di / (4.0 * p.eps_inhibition.abs()) + p.decay * eps;
        let do_ = ds / (4.0 * p.eps_output);
        let slack = |x: f32| 1e-6 + 1e-5 * x.abs();
        for (what, bound, x, y) in [
            ("net_input", da, h.net_input[i], f.net_input[i]),
            ("inhibition", di, h.inhibition[i], f.inhibition[i]),
            ("activation", ds, h.activation[i], f.activation[i]),
            ("output", do_, h.output[i], f.output[i]),
        ] {
            if (x - y).abs() > bound + slack(y) {
                return Err(format!(
                    "node {i} {what}: held {x}, full {y}, bound {bound}"
                ));
            }
        }
    }
    Ok(checked)
}

/// Runs the sleeping engine, and after each cycle a full update from the
/// state before it; returns (cycle, before, held, full) per cycle.
fn run_with_full(eps: f32, cycles: u64) -> (Network, Vec<(State, State, State)>) {
    let net = grow(&quiet_model(eps as f64, 0.0, false));
    let full_net = grow(&quiet_model_of(None, 0.0, false));
    assert!(full_net.areas[1].stable_difference.is_none());
    let inp = net.area_index("inp").unwrap();
    let mut e = CpuEngine::new(net.clone());
    let mut out = Vec::new();
    for t in 0..cycles {
        let x = input(t, eps / 4.0);
        let before = e.state().unwrap();
        e.set_output(inp, &x).unwrap();
        e.step(t).unwrap();
        let mut full = CpuEngine::new(full_net.clone());
        full.set_state(&before).unwrap();
        full.set_output(inp, &x).unwrap();
        full.step(t).unwrap();
        out.push((before, e.state().unwrap(), full.state().unwrap()));
    }
    (net, out)
}

#[test]
fn the_stated_bound_holds_every_cycle_against_a_full_update() {
    for eps in [1e-3f32, 1e-4, 5e-3] {
        let (net, runs) = run_with_full(eps, 80);
        let mut slept = 0;
        for (t, (before, held, full)) in runs.iter().enumerate() {
            slept += check_bound(&net, eps, before, held, full)
                .unwrap_or_else(|m| panic!("eps {eps}, cycle {t}: {m}"));
        }
        assert!(slept > 81 * 20, "eps {eps}: only {slept} node-cycles slept");
    }
}

#[test]
fn the_bound_check_catches_a_held_value_outside_the_bound() {
    let eps = 1e-3;
    let (net, runs) = run_with_full(eps, 60);
    let a = net.area_index("v").unwrap();
    let (before, held, full) = runs.last().unwrap();
    assert!(check_bound(&net, eps, before, held, full).unwrap() > 0);
    let i = (0..81)
        .find(|&i| {
            before.areas[a].asleep[i] != 0 && before.areas[a].asleep[i] == held.areas[a].asleep[i]
        })
        .unwrap();
    for stage in ["activation", "net_input", "output"] {
        let mut wrong = full.clone();
        let s = &mut wrong.areas[a];
        match stage {
            "activation" => s.activation[i] += 0.01,
            "net_input" => s.net_input[i] -= 0.01,
            _ => s.output[i] += 0.01,
        }
        assert!(
            check_bound(&net, eps, before, held, &wrong).is_err(),
            "{stage} accepted"
        );
    }
}

#[test]
fn the_awake_fraction_falls_on_a_quiet_model() {
    let eps = 1e-3;
    let net = grow(&quiet_model(eps, 0.0, true));
    let inp = net.area_index("inp").unwrap();
    let v = net.area_index("v").unwrap();
    let mut e = ParallelEngine::new(net.clone());
    let mut fractions = Vec::new();
    for t in 0..80 {
        e.set_output(inp, &input(t, 0.0)).unwrap();
        e.step(t).unwrap();
        fractions.push(e.awake().unwrap()[v] as f64 / 81.0);
    }
    assert_eq!(fractions[0], 1.0);
    let late: f64 = fractions[40..50].iter().sum::<f64>() / 10.0;
    assert!(
        late < 0.3,
        "awake fraction {late} on cycles 40-49: {fractions:?}"
    );
    // The switch at cycle 50 wakes nodes again.
    assert!(fractions[50] > fractions[49], "{fractions:?}");
}

#[test]
fn multi_core_engine_equals_the_reference_with_sleeping_and_learning() {
    let net = grow(&quiet_model(2e-3, 0.0, true));
    let inp = net.area_index("inp").unwrap();
    let mut r = CpuEngine::new(net.clone());
    let mut others: Vec<(usize, ParallelEngine)> = [1usize, 2, 3]
        .iter()
        .flat_map(|&n| {
            [
                ParallelOptions::default(),
                ParallelOptions {
                    chunk_links: 11,
                    chunk_rows: 3,
                    sequential_below: 0,
                    ..Default::default()
                },
            ]
            .map(|o| (n, ParallelEngine::try_new(net.clone(), o).unwrap()))
        })
        .collect();
    let pools: Vec<rayon::ThreadPool> = (1..=3)
        .map(|n| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(n)
                .build()
                .unwrap()
        })
        .collect();
    for t in 0..70 {
        let x = input(t, 5e-4);
        r.set_output(inp, &x).unwrap();
        r.step(t).unwrap();
        let want = r.state().unwrap();
        let awake = r.awake().unwrap();
        for (n, e) in others.iter_mut() {
            pools[*n - 1].install(|| {
                e.set_output(inp, &x).unwrap();
                e.step(t).unwrap();
            });
            let got = e.state().unwrap();
            assert!(same_bits(&want, &got), "{n} threads, cycle {t}");
            assert_eq!(e.awake().unwrap(), awake, "{n} threads, cycle {t}");
        }
    }
    let s = r.state().unwrap();
    assert!(s.areas[1].asleep.iter().any(|&a| a != 0), "nothing slept");
}

/// Every stage, added part and weight, bit for bit (the shared
/// comparator).
fn same_bits(a: &State, b: &State) -> bool {
    common::state::first_difference(a, b).is_none()
}

#[test]
fn the_bit_comparator_catches_a_changed_flag_or_value() {
    let net = grow(&quiet_model(2e-3, 0.0, false));
    let mut e = CpuEngine::new(net);
    for t in 0..30 {
        e.set_output(0, &input(t, 0.0)).unwrap();
        e.step(t).unwrap();
    }
    let s = e.state().unwrap();
    assert!(same_bits(&s, &s));
    let mut b = s.clone();
    b.areas[1].asleep[4] ^= 1;
    assert!(!same_bits(&s, &b));
    let mut b = s.clone();
    b.areas[1].average[4] = f32::from_bits(b.areas[1].average[4].to_bits() ^ 1);
    assert!(!same_bits(&s, &b));
}

#[test]
fn an_area_that_cannot_sleep_computes_exactly_what_it_does_without_the_key() {
    // Noise is an input that changes every cycle: nothing sleeps, and the
    // results are those of the model without stable_difference.
    let with = grow(&quiet_model(1e-3, 0.05, true));
    let without = grow(&quiet_model_of(None, 0.05, true));
    assert!(without.areas[1].stable_difference.is_none());
    let (mut a, mut b) = (ParallelEngine::new(with), CpuEngine::new(without));
    for t in 0..40 {
        let x = input(t, 1e-4);
        a.set_output(0, &x).unwrap();
        b.set_output(0, &x).unwrap();
        a.step(t).unwrap();
        b.step(t).unwrap();
        assert_eq!(a.awake().unwrap()[1], 81);
        let (sa, sb) = (a.state().unwrap(), b.state().unwrap());
        for st in Stage::ALL {
            let bits = |v: Vec<f32>| v.into_iter().map(f32::to_bits).collect::<Vec<_>>();
            assert_eq!(
                bits(sa.areas[1].stage(st)),
                bits(sb.areas[1].stage(st)),
                "cycle {t} {st}"
            );
        }
        assert_eq!(sa.weights, sb.weights);
    }
}

#[test]
fn nsp_run_writes_the_awake_fraction_to_the_manifest() {
    // A model the world leaves alone: src settles, v follows.
    let model = SETTLE;
    let dir = common::cli::scratch("sleeping_run");
    let file = dir.join("settle.json");
    std::fs::write(&file, model).unwrap();
    let out = dir.join("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_nsp"))
        .args([
            "run",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--backend",
            "cpu",
            "--no-frames",
            "--quiet",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    let v = &m["awake_fraction"]["v"];
    assert_eq!(v["max"], 1.0);
    assert!(v["mean"].as_f64().unwrap() < 0.7, "{v}");
    assert!(v["min"].as_f64().unwrap() < 0.05, "{v}");
    let npy = nsp::record::npy::read_npy::<f32>(&out.join("awake_fraction.npy")).unwrap();
    assert_eq!(npy.shape, vec![60, 2]);
    assert_eq!(npy.data[1], 1.0); // v, cycle 0
    assert!(npy.data[119] < 0.05, "v's last cycle {}", npy.data[119]);
    let _ = std::fs::remove_dir_all(&dir);
}

// The GPU engine (equations.md section 12 on the device). A sleep decision
// is a threshold, so the GPU and the CPU may decide differently for a
// node whose change lies within float rounding of eps: the GPU is checked
// against the reference's full update with the stated bound, and against
// the sleeping reference exactly only where no decision is near eps.

use nsp::engine::gpu::compare::{compare_states, Tolerance};

/// [`run_with_full`] with the sleeping engine `e` (of `net`): after each of
/// its cycles, the reference's full update from the state before it.
fn run_engine_with_full(
    e: &mut dyn Engine,
    eps: f32,
    learn: bool,
    cycles: u64,
) -> Vec<(State, State, State)> {
    let full_net = grow(&quiet_model_of(None, 0.0, learn));
    let mut out = Vec::new();
    for t in 0..cycles {
        let x = input(t, eps / 4.0);
        let before = e.state().unwrap();
        e.set_output(0, &x).unwrap();
        e.step(t).unwrap();
        let mut full = CpuEngine::new(full_net.clone());
        full.set_state(&before).unwrap();
        full.set_output(0, &x).unwrap();
        full.step(t).unwrap();
        out.push((before, e.state().unwrap(), full.state().unwrap()));
    }
    out
}

#[test]
fn on_the_gpu_the_stated_bound_holds_every_cycle_against_the_reference_full_update() {
    for (eps, learn) in [(1e-3f32, false), (1e-4, false), (5e-3, false), (1e-3, true)] {
        let net = grow(&quiet_model(eps as f64, 0.0, learn));
        let Some(mut g) = common::gpu_or_skip(net.clone(), Default::default()) else {
            return;
        };
        let runs = run_engine_with_full(&mut g, eps, learn, 80);
        let mut slept = 0;
        for (t, (before, held, full)) in runs.iter().enumerate() {
            slept += check_bound(&net, eps, before, held, full)
                .unwrap_or_else(|m| panic!("gpu, eps {eps}, learn {learn}, cycle {t}: {m}"));
        }
        assert!(
            slept > 81 * 20,
            "gpu, eps {eps}: only {slept} node-cycles slept"
        );
    }
}

/// `inp` into `v` alone, with no decay, s* = s and an input that is
/// constant but for switches: every node's stages either stay exactly
/// where they are or move by far more than eps, so no sleep decision lies
/// near the threshold and the GPU must decide as the reference does.
fn crisp_model() -> String {
    r#"{"name": "crisp", "seed": 31,
      "neuron": {"decay": 0.0, "average_damping": 1.0},
      "areas": [
        {"name": "inp", "size": [10, 8], "kind": "input"},
        {"name": "v", "size": [9, 9], "stable_difference": 0.001,
         "subnodes": [{"name": "late", "gain": 0.5}]}
      ],
      "links": [
        {"name": "ff", "from": "inp", "to": "v",
         "connectivity": {"type": "gaussian", "range": 2.5, "sigma": 1.2},
         "classes": [{"name": "c", "weight": {"uniform": [0.2, 0.9]}}]},
        {"name": "fd", "from": "inp", "to": "v",
         "connectivity": {"type": "gaussian", "range": 2.5, "sigma": 1.2},
         "classes": [{"name": "d", "weight": {"uniform": [0.2, 0.9]}, "delay": 2, "subnode": "late"}]}
      ]}"#
    .into()
}

/// The crisp model's input: [`input`] without drift, held from each
/// switch on.
fn crisp_input(t: u64) -> Vec<f32> {
    input(t, 0.0)
}

/// The smallest `| |new - old| - eps |` over every float stage (subnodes
/// included) of every node computed between two states: how near the
/// threshold the reference's sleep decisions were.
fn decision_margin(net: &Network, a: usize, before: &State, after: &State, eps: f32) -> f32 {
    let (b, h) = (&before.areas[a], &after.areas[a]);
    let mut margin = f32::INFINITY;
    for i in 0..h.output.len() {
        let mut pairs: Vec<(f32, f32)> = Stage::ALL
            .iter()
            .filter(|&&s| s != Stage::Refractory)
            .map(|&s| (b.stage(s)[i], h.stage(s)[i]))
            .collect();
        pairs.extend(
            b.subnodes
                .iter()
                .zip(&h.subnodes)
                .map(|(x, y)| (x[i], y[i])),
        );
        for (x, y) in pairs {
            margin = margin.min(((y - x).abs() - eps).abs());
        }
    }
    let _ = net;
    margin
}

#[test]
fn on_the_gpu_sleeping_decides_as_the_reference_where_no_decision_is_near_eps() {
    let eps = 1e-3;
    let net = grow(&crisp_model());
    let Some(mut g) = common::gpu_or_skip(net.clone(), Default::default()) else {
        return;
    };
    let mut c = CpuEngine::new(net.clone());
    let v = net.area_index("v").unwrap();
    let (mut slept, mut woke) = (0, 0);
    for t in 0..60 {
        let x = crisp_input(t);
        let before = c.state().unwrap();
        c.set_output(0, &x).unwrap();
        g.set_output(0, &x).unwrap();
        c.step(t).unwrap();
        g.step(t).unwrap();
        let (sc, sg) = (c.state().unwrap(), g.state().unwrap());
        // The premise: the reference decided far from eps.
        let margin = decision_margin(&net, v, &before, &sc, eps);
        assert!(margin > 1e-5, "cycle {t}: a decision {margin} from eps");
        if let Err(m) = compare_states(&net, &sc, &sg, Tolerance::ONE_STEP) {
            panic!("cycle {t}: {m}");
        }
        assert_eq!(sc.areas[v].asleep, sg.areas[v].asleep, "cycle {t} asleep");
        assert_eq!(sc.areas[0].moved, sg.areas[0].moved, "cycle {t} moved");
        assert_eq!(c.awake().unwrap(), g.awake().unwrap(), "cycle {t} awake");
        let awake = c.awake().unwrap()[v];
        slept += 81 - awake;
        woke += (t > 0 && awake > 0) as usize;
    }
    // Nodes slept, and the switches woke some again.
    assert!(slept > 81 * 20, "only {slept} node-cycles slept");
    assert!(woke >= 2, "the switches woke nothing");
}

#[test]
fn on_the_gpu_the_comparison_catches_a_wrong_sleep_flag_or_awake_count() {
    // The exact comparisons above are not vacuous: a flag the GPU set
    // wrong, or a count, is seen.
    let net = grow(&crisp_model());
    let Some(mut g) = common::gpu_or_skip(net.clone(), Default::default()) else {
        return;
    };
    let mut c = CpuEngine::new(net.clone());
    for t in 0..12 {
        c.set_output(0, &crisp_input(t)).unwrap();
        g.set_output(0, &crisp_input(t)).unwrap();
        c.step(t).unwrap();
        g.step(t).unwrap();
    }
    let (sc, mut sg) = (c.state().unwrap(), g.state().unwrap());
    assert_eq!(sc.areas[1].asleep, sg.areas[1].asleep);
    sg.areas[1].asleep[7] ^= 1;
    assert_ne!(sc.areas[1].asleep, sg.areas[1].asleep);
    // A wrong eps on the GPU side gives other awake counts.
    let mut wrong = net.clone();
    wrong.areas[1].stable_difference = Some(0.5);
    let mut gw = common::gpu_or_skip(wrong, Default::default()).unwrap();
    let mut c = CpuEngine::new(net.clone());
    let (mut want, mut got) = (vec![], vec![]);
    for t in 0..12 {
        for e in [&mut c as &mut dyn Engine, &mut gw] {
            e.set_output(0, &crisp_input(t)).unwrap();
            e.step(t).unwrap();
        }
        want.push(c.awake().unwrap());
        got.push(gw.awake().unwrap());
    }
    assert_ne!(want, got);
}

#[test]
fn on_the_gpu_the_awake_fraction_falls_on_the_quiet_example() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/examples/quiet_sleeping.json"
    ))
    .unwrap();
    let net = grow(&text);
    let Some(mut g) = common::gpu_or_skip(net.clone(), Default::default()) else {
        return;
    };
    let mut c = ParallelEngine::new(net.clone());
    let cycles = 120;
    let (mut fg, mut fc) = (vec![], vec![]);
    for t in 0..cycles {
        g.step(t).unwrap();
        c.step(t).unwrap();
        let frac = |counts: Vec<usize>| -> Vec<f64> {
            net.areas
                .iter()
                .zip(counts)
                .map(|(a, n)| n as f64 / a.nodes() as f64)
                .collect()
        };
        fg.push(frac(g.awake().unwrap()));
        fc.push(frac(c.awake().unwrap()));
    }
    for (a, area) in net.areas.iter().enumerate() {
        assert_eq!(fg[0][a], 1.0, "{}", area.name);
        let mean = |f: &[Vec<f64>], r: std::ops::Range<usize>| {
            f[r.clone()].iter().map(|x| x[a]).sum::<f64>() / r.len() as f64
        };
        let late = mean(&fg, 100..120);
        assert!(late < 0.5, "{}: late awake fraction {late}", area.name);
        let (mg, mc) = (mean(&fg, 0..120), mean(&fc, 0..120));
        assert!(
            (mg - mc).abs() < 0.05,
            "{}: mean awake fraction {mg} on the GPU, {mc} on the CPU",
            area.name
        );
    }
}

#[test]
fn on_the_gpu_get_and_set_state_carry_the_sleeping_state() {
    let net = grow(&quiet_model(1e-3, 0.0, true));
    let Some(mut a) = common::gpu_or_skip(net.clone(), Default::default()) else {
        return;
    };
    for t in 0..30 {
        a.set_output(0, &input(t, 0.0)).unwrap();
        a.step(t).unwrap();
    }
    let s = a.state().unwrap();
    assert!(s.areas[1].asleep.iter().any(|&x| x != 0), "nothing slept");
    assert!(s.areas[0].moved.iter().any(|&x| x != 0));
    let mut b = common::gpu_or_skip(net.clone(), Default::default()).unwrap();
    b.set_state(&s).unwrap();
    assert!(same_bits(&s, &b.state().unwrap()), "round trip");
    for t in 30..45 {
        a.set_output(0, &input(t, 0.0)).unwrap();
        b.set_output(0, &input(t, 0.0)).unwrap();
        a.step(t).unwrap();
        b.step(t).unwrap();
        assert!(
            same_bits(&a.state().unwrap(), &b.state().unwrap()),
            "cycle {t}"
        );
        assert_eq!(a.awake().unwrap(), b.awake().unwrap());
    }
    // The sleeping state is what made them equal: all awake, b differs.
    let mut c = common::gpu_or_skip(net, Default::default()).unwrap();
    let mut awake = s.clone();
    for x in &mut awake.areas[1].asleep {
        *x = 0;
    }
    c.set_state(&awake).unwrap();
    c.set_output(0, &input(30, 0.0)).unwrap();
    c.step(30).unwrap();
    let mut d =
        common::gpu_or_skip(grow(&quiet_model(1e-3, 0.0, true)), Default::default()).unwrap();
    d.set_state(&s).unwrap();
    d.set_output(0, &input(30, 0.0)).unwrap();
    d.step(30).unwrap();
    assert_ne!(c.awake().unwrap(), d.awake().unwrap());
}

#[test]
fn nsp_run_on_the_gpu_writes_the_awake_fraction_to_the_manifest() {
    if common::gpu_or_skip(grow(&quiet_model(1e-3, 0.0, false)), Default::default()).is_none() {
        return;
    }
    let m = common::cli::run_manifest(
        "sleeping_run_gpu",
        SETTLE,
        &["--backend", "gpu", "--no-frames", "--quiet"],
    );
    assert_eq!(m["engine"], "gpu", "{}", m["engine"]);
    let v = &m["awake_fraction"]["v"];
    assert_eq!(v["max"], 1.0);
    assert!(v["mean"].as_f64().unwrap() < 0.7, "{v}");
    assert!(v["min"].as_f64().unwrap() < 0.05, "{v}");
}

/// The model of `nsp_run_writes_the_awake_fraction_to_the_manifest`.
const SETTLE: &str = r#"{"name": "settle", "seed": 4, "cycles": 60,
  "neuron": {"decay": 0.5},
  "areas": [
    {"name": "src", "size": [6, 6], "stable_difference": 0.0001},
    {"name": "v", "size": [7, 7], "stable_difference": 0.0001}
  ],
  "links": [
    {"name": "ff", "from": "src", "to": "v",
     "connectivity": {"type": "gaussian", "range": 2.0, "sigma": 1.0},
     "classes": [{"name": "c"}]},
    {"name": "li", "from": "v", "to": "v",
     "connectivity": {"type": "lateral_inhibition", "range": 2.4, "sigma_e": 0.72, "sigma_i": 1.44},
     "classes": [{"name": "e", "sign": "excitatory"}, {"name": "i", "sign": "inhibitory"}]}
  ]}"#;
