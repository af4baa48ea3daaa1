//! Run-time parameters and switches (equations.md section "Run-time
//! parameters and switches"): a change between cycles takes effect from
//! the next cycle on every engine, identically; the reference's own
//! behaviour under each switch is checked from its stages.

use nsp::engine::cpu::CpuEngine;
use nsp::engine::gpu::compare::{compare_states, Tolerance};
use nsp::engine::gpu::GpuOptions;
use nsp::engine::parallel::{ParallelEngine, ParallelOptions};
use nsp::engine::Engine;
use nsp::model::{Model, Noise};
use nsp::network::{Network, Parameters};
use nsp::simulation::Simulation;
use nsp::state::State;

mod common;

/// The built-in model and its grown network.
fn builtin() -> (Model, Network) {
    let model = Model::load(None).expect("built-in model");
    let net = nsp::growth::grow(&model).expect("growth");
    (model, net)
}

fn class(net: &Network, name: &str) -> usize {
    net.classes.iter().position(|c| c.name == name).expect(name)
}

/// The changes of the scripted run, by the cycle before which they are
/// made: decay and noise of `visual` (k = 12), the scale of `vc2mc.exc`
/// and the learning of `r2vc.exc` off (k = 20), `motor` stops updating
/// (k = 30) and starts again (k = 44), a new threshold of `mc2as.exc` and
/// learning on again (k = 50).
fn change(net: &Network, t: u64, p: &mut Parameters) -> bool {
    let visual = net.area_index("visual").unwrap();
    let motor = net.area_index("motor").unwrap();
    match t {
        12 => {
            p.areas[visual].neuron.decay = 0.8;
            p.areas[visual].neuron.noise = Noise {
                mean: 0.0,
                sd: 0.05,
            };
        }
        20 => {
            p.classes[class(net, "vc2mc.exc")].scale *= 1.7;
            p.classes[class(net, "r2vc.exc")].learning = false;
        }
        30 => p.areas[motor].updating = false,
        44 => p.areas[motor].updating = true,
        50 => {
            p.classes[class(net, "mc2as.exc")].threshold = 0.4;
            p.classes[class(net, "r2vc.exc")].learning = true;
        }
        _ => return false,
    }
    true
}

/// Runs the built-in model's closed loop for `cycles` on `engine`, making
/// `change`'s changes (when `changes`), and returns the state after every
/// cycle.
fn scripted(
    model: &Model,
    net: &Network,
    engine: Box<dyn Engine>,
    cycles: u64,
    changes: bool,
) -> Vec<State> {
    let mut sim = Simulation::new(model, engine);
    let mut out = Vec::new();
    for t in 0..cycles {
        let mut p = sim.engine.parameters();
        if changes && change(net, t, &mut p) {
            sim.engine.set_parameters(&p).unwrap();
        }
        sim.step().unwrap();
        out.push(sim.engine.state().unwrap());
    }
    out
}

const CYCLES: u64 = 64;

#[test]
fn parameter_changes_take_effect_from_the_next_cycle_on_the_reference() {
    let (model, net) = builtin();
    let changed = scripted(
        &model,
        &net,
        Box::new(CpuEngine::new(net.clone())),
        CYCLES,
        true,
    );
    let plain = scripted(
        &model,
        &net,
        Box::new(CpuEngine::new(net.clone())),
        CYCLES,
        false,
    );
    // Identical until the first change, different from the cycle after it
    // (visual updates on even cycles from 2; the change before cycle 12
    // shows in cycle 12's update).
    for t in 0..12 {
        assert_eq!(changed[t], plain[t], "cycle {t}");
    }
    let visual = net.area_index("visual").unwrap();
    assert_ne!(
        changed[12].areas[visual].activation, plain[12].areas[visual].activation,
        "the decay change did not show in cycle 12"
    );
    // Learning of r2vc.exc off before cycle 20 ... on again before 50:
    // its weights hold exactly from the state after cycle 19 to that after
    // cycle 49, and move again after.
    let k = class(&net, "r2vc.exc");
    for t in 20..50 {
        assert_eq!(changed[t].weights[k], changed[19].weights[k], "cycle {t}");
    }
    assert_ne!(
        changed[CYCLES as usize - 1].weights[k],
        changed[49].weights[k]
    );
    // Meanwhile the plain run's weights do move.
    assert_ne!(plain[49].weights[k], plain[19].weights[k]);
    // Motor holds every stage from cycle 30 to 43, while its output still
    // feeds the sender (whose net input is not zero) ...
    let motor = net.area_index("motor").unwrap();
    let sender = net.area_index("sender").unwrap();
    for t in 30..44 {
        assert_eq!(
            changed[t].areas[motor], changed[29].areas[motor],
            "cycle {t}"
        );
    }
    assert!(changed[40].areas[sender].net_input.iter().any(|&x| x > 0.0));
    // ... and moves again from cycle 44.
    assert_ne!(changed[44].areas[motor], changed[43].areas[motor]);
}

#[test]
fn the_multi_core_engine_makes_the_same_changes_bit_for_bit() {
    let (model, net) = builtin();
    let reference = scripted(
        &model,
        &net,
        Box::new(CpuEngine::new(net.clone())),
        CYCLES,
        true,
    );
    for threads in [1, 2, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let opts = ParallelOptions {
            chunk_rows: 37,
            sequential_below: 0,
            ..ParallelOptions::default()
        };
        let got = pool.install(|| {
            let e = ParallelEngine::try_new(net.clone(), opts).unwrap();
            scripted(&model, &net, Box::new(e), CYCLES, true)
        });
        for (t, (a, b)) in reference.iter().zip(&got).enumerate() {
            assert!(
                a == b,
                "{threads} threads: cycle {t} differs from the reference"
            );
        }
    }
}

#[test]
fn a_change_made_on_one_engine_only_is_caught() {
    // The comparison above catches an engine that misses a change: the
    // reference with its changes against one without them.
    let (model, net) = builtin();
    let changed = scripted(
        &model,
        &net,
        Box::new(CpuEngine::new(net.clone())),
        CYCLES,
        true,
    );
    let plain = scripted(
        &model,
        &net,
        Box::new(ParallelEngine::new(net.clone())),
        CYCLES,
        false,
    );
    let first = changed.iter().zip(&plain).position(|(a, b)| a != b);
    assert_eq!(first, Some(12));
    assert!(compare_states(&net, &changed[20], &plain[20], Tolerance::FREE_RUN).is_err());
}

#[test]
fn the_gpu_engine_makes_the_same_changes() {
    let (model, net) = builtin();
    let Some(g) = common::gpu_or_skip(net.clone(), GpuOptions::default()) else {
        return;
    };
    let reference = scripted(
        &model,
        &net,
        Box::new(CpuEngine::new(net.clone())),
        CYCLES,
        true,
    );
    let got = scripted(&model, &net, Box::new(g), CYCLES, true);
    for (t, (a, b)) in reference.iter().zip(&got).enumerate() {
        if let Err(m) = compare_states(&net, a, b, Tolerance::FREE_RUN) {
            panic!("cycle {t}: {m}");
        }
    }
    // Learning was off on the GPU too: exactly the same weights.
    let k = class(&net, "r2vc.exc");
    for t in 20..50 {
        assert_eq!(got[t].weights[k], got[19].weights[k], "cycle {t}");
    }
}

#[test]
fn the_switches_through_the_simulation() {
    let (model, net) = builtin();
    let motor = net.area_index("motor").unwrap();
    let k = class(&net, "r2vc.exc");
    let mut sim = Simulation::new(&model, Box::new(ParallelEngine::new(net.clone())));
    assert!(net.areas.iter().all(|a| a.updating));
    assert!(net.classes.iter().all(|c| c.learning));
    for _ in 0..10 {
        sim.step().unwrap();
    }
    sim.set_updating(motor, false).unwrap();
    sim.set_learning(k, false).unwrap();
    let before = sim.engine.state().unwrap();
    for _ in 0..6 {
        sim.step().unwrap();
    }
    let after = sim.engine.state().unwrap();
    assert_eq!(after.areas[motor], before.areas[motor]);
    assert_eq!(after.weights[k], before.weights[k]);
    let p = sim.engine.parameters();
    assert!(!p.areas[motor].updating && !p.classes[k].learning);
    // Indices out of range are errors, not panics, and change nothing.
    assert!(sim.set_updating(99, true).is_err());
    assert!(sim.set_learning(99, true).is_err());
    assert_eq!(sim.engine.parameters(), p);
}

#[test]
fn bad_parameters_are_refused_and_change_nothing() {
    let (_, net) = builtin();
    let mut engines: Vec<Box<dyn Engine>> = vec![
        Box::new(CpuEngine::new(net.clone())),
        Box::new(ParallelEngine::new(net.clone())),
    ];
    if let Some(g) = common::gpu_or_skip(net.clone(), GpuOptions::default()) {
        engines.push(Box::new(g));
    }
    for e in &mut engines {
        let p = e.parameters();
        assert_eq!(p, net.parameters());
        let mut fewer = p.clone();
        fewer.classes.pop();
        assert!(e.set_parameters(&fewer).is_err());
        let mut nan = p.clone();
        nan.areas[1].neuron.decay = f32::NAN;
        assert!(e.set_parameters(&nan).is_err());
        let mut zero = p.clone();
        zero.areas[1].neuron.eps_output = 0.0;
        assert!(e.set_parameters(&zero).is_err());
        let mut inf = p.clone();
        inf.classes[0].scale = f32::INFINITY;
        assert!(e.set_parameters(&inf).is_err());
        for t in [-0.1, 1.5] {
            let mut outside = p.clone();
            outside.classes[0].threshold = t;
            assert!(e.set_parameters(&outside).is_err(), "threshold {t}");
        }
        assert_eq!(e.parameters(), p, "{}", e.device_name());
    }
}

#[test]
fn parameters_from_an_edited_model_without_regrowing() {
    let (model, net) = builtin();
    // The same model gives the network's own parameters, bit for bit.
    let same = nsp::growth::parameters_for(&model, &model, &net).unwrap();
    assert_eq!(same, net.parameters());
    // A threshold, a priority (the fan-in calibration moves the scales of
    // every class of that sign into the area) and a decay.
    let mut edited = model.clone();
    let (li, ci) = (net.classes[0].link, net.classes[0].class);
    edited.links[li].classes[ci].threshold = 0.25;
    edited.links[li].classes[ci].priority *= 2.0;
    edited.neuron.decay = 0.6;
    let p = nsp::growth::parameters_for(&model, &edited, &net).unwrap();
    assert_eq!(p.classes[0].threshold, 0.25);
    let regrown = nsp::growth::grow(&edited).unwrap();
    // The scales are those growth would calibrate for the edited model.
    assert_eq!(p, regrown.parameters());
    assert_ne!(p.classes[0].scale, same.classes[0].scale);
    // An edit of the topology is refused at its path.
    let mut moved = model.clone();
    moved.seed += 1;
    let e = nsp::growth::parameters_for(&model, &moved, &net).unwrap_err();
    assert!(e.to_string().contains("seed"), "{e}");
    let mut resized = model.clone();
    resized.areas[1].size[0] += 1;
    let e = nsp::growth::parameters_for(&model, &resized, &net).unwrap_err();
    assert!(e.to_string().contains("areas[1].size"), "{e}");
    // What a parameter set cannot carry is refused, not dropped: a
    // subnode, sleeping, the calibration mode.
    let with = |path: &str, v: serde_json::Value| model.with_path(path, v).unwrap();
    let edits = [
        (
            "areas.visual.subnodes",
            serde_json::json!([{"name": "distal"}]),
            "subnodes",
        ),
        (
            "areas.visual.stable_difference",
            serde_json::json!(0.001),
            "stable_difference",
        ),
        (
            "areas.visual.calibration.mode",
            serde_json::json!("homeostatic"),
            "calibration.mode",
        ),
    ];
    for (path, v, key) in edits {
        let e = nsp::growth::parameters_for(&model, &with(path, v), &net).unwrap_err();
        assert!(e.to_string().contains(key), "{path}: {e}");
    }
    // The calibration scales are carried (recalibrated), so they pass.
    let scaled = with(
        "areas.visual.calibration.excitatory",
        serde_json::json!(0.2),
    );
    assert!(nsp::growth::parameters_for(&model, &scaled, &net).is_ok());
    // A network without its weights cannot be calibrated again.
    assert!(nsp::growth::parameters_for(&model, &model, &net.without_weights()).is_err());
}

#[test]
fn checkpoints_carry_the_switches() {
    use nsp::record::checkpoint::{self, Switches};
    let (model, net) = builtin();
    let scratch_dir = common::cli::scratch("switches");
    let dir = scratch_dir.join("switches");
    let mut sim = Simulation::new(&model, Box::new(CpuEngine::new(net.clone())));
    sim.step().unwrap();
    let motor = net.area_index("motor").unwrap();
    let k = class(&net, "r2vc.exc");
    sim.set_updating(motor, false).unwrap();
    sim.set_learning(k, false).unwrap();
    let state = sim.engine.state().unwrap();
    let switches = Switches::of(&sim.engine.parameters());
    let world = sim.world.state();
    // Switched: written and read back.
    let on = dir.join("switched");
    checkpoint::write_at_switched(&on, &model, &net, 1, &state, &world, &switches).unwrap();
    let ck = checkpoint::read(&on).unwrap();
    assert_eq!(ck.switches, switches);
    assert!(!ck.switches.updating[motor] && !ck.switches.learning[k]);
    // Resuming applies them to a fresh engine.
    let mut fresh = ParallelEngine::new(net.clone());
    fresh.set_state(&ck.state).unwrap();
    ck.switches.apply(&mut fresh).unwrap();
    let p = fresh.parameters();
    assert!(!p.areas[motor].updating && !p.classes[k].learning);
    assert_eq!(Switches::of(&p), switches);
    // A checkpoint with every switch on (or an older one) has no
    // `switches` key and reads as all on.
    let plain = dir.join("plain");
    checkpoint::write_at(&plain, &model, &net, 1, &state, &world).unwrap();
    let text = std::fs::read_to_string(plain.join("checkpoint.json")).unwrap();
    assert!(!text.contains("\"switches\""));
    let ck = checkpoint::read(&plain).unwrap();
    assert_eq!(
        ck.switches,
        Switches::all_on(net.areas.len(), net.classes.len())
    );
    // Switches of the wrong length are refused on reading.
    let bad = dir.join("bad");
    let short = Switches {
        updating: vec![false],
        learning: vec![],
        scales: vec![],
    };
    checkpoint::write_at_switched(&bad, &model, &net, 1, &state, &world, &short).unwrap();
    let e = checkpoint::read(&bad).err().expect("refused");
    assert!(e.to_string().contains("switches"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---- clamps in the model (equations.md section 9) ----------------------

/// The built-in model with two clamps: a rectangle of `visual` at 0.9
/// every cycle, and two retina nodes at 1.0 on even cycles from 4 to 30.
fn clamped_model() -> Model {
    let mut v = serde_json::to_value(Model::load(None).unwrap()).unwrap();
    v["clamps"] = serde_json::json!([
        {"area": "visual", "rect": [2, 3, 5, 4], "value": 0.9},
        {"area": "retina", "nodes": [[0, 0], [15, 15]], "value": 1.0,
         "schedule": {"start": 4, "every": 2, "end": 30}}
    ]);
    Model::from_value(v).unwrap()
}

#[test]
fn model_clamps_hold_the_recorded_output_on_every_engine() {
    let model = clamped_model();
    let net = nsp::growth::grow(&model).unwrap();
    let visual = net.area_index("visual").unwrap();
    let retina = net.area_index("retina").unwrap();
    let rect: Vec<usize> = (3..=4)
        .flat_map(|y| (2..=5).map(move |x| y * 16 + x))
        .collect();
    assert_eq!(rect.len(), 8);
    let reference = scripted(
        &model,
        &net,
        Box::new(CpuEngine::new(net.clone())),
        40,
        false,
    );
    for (t, s) in reference.iter().enumerate() {
        let out = &s.areas[visual].output;
        for (i, &o) in out.iter().enumerate() {
            // The rectangle holds 0.9 after every cycle; no other node has
            // exactly 0.9 (a sigmoid output of an update).
            assert_eq!(o == 0.9, rect.contains(&i), "cycle {t} node {i}");
        }
        // The retina clamp holds on its cycles; between them the retina
        // keeps the clamped value until the eye next writes it.
        let r = &s.areas[retina].output;
        if (4..=30).contains(&t) && t % 2 == 0 {
            assert!(r[0] == 1.0 && r[255] == 1.0, "cycle {t}");
        }
        if t < 4 {
            assert!(r[0] != 1.0 || r[255] != 1.0, "cycle {t}");
        }
    }
    let last = &reference[39].areas[retina].output;
    assert!(
        last[0] != 1.0 || last[255] != 1.0,
        "the clamp outlived its schedule"
    );
    // The clamped visual nodes feed their links: with the clamp removed
    // the motor area's input differs.
    let mut free = model.clone();
    free.clamps.clear();
    let plain = scripted(
        &free,
        &net,
        Box::new(CpuEngine::new(net.clone())),
        40,
        false,
    );
    let motor = net.area_index("motor").unwrap();
    assert_ne!(
        plain[10].areas[motor].net_input,
        reference[10].areas[motor].net_input
    );
    // The multi-core engine, bit for bit; the GPU within the free-run
    // tolerance.
    let par = scripted(
        &model,
        &net,
        Box::new(ParallelEngine::new(net.clone())),
        40,
        false,
    );
    assert!(par == reference);
    if let Some(g) = common::gpu_or_skip(net.clone(), GpuOptions::default()) {
        let got = scripted(&model, &net, Box::new(g), 40, false);
        for (t, (a, b)) in reference.iter().zip(&got).enumerate() {
            if let Err(m) = compare_states(&net, a, b, Tolerance::FREE_RUN) {
                panic!("cycle {t}: {m}");
            }
        }
    }
}

#[test]
fn bad_model_clamps_are_refused_at_their_path() {
    let base = serde_json::to_value(Model::load(None).unwrap()).unwrap();
    let refused = |clamp: serde_json::Value, path: &str| {
        let mut v = base.clone();
        v["clamps"] = serde_json::json!([clamp]);
        let e = Model::from_value(v).expect_err("refused");
        assert!(e.to_string().contains(path), "{e} (expected {path})");
    };
    refused(
        serde_json::json!({"area": "visul", "rect": [0, 0, 1, 1], "value": 1.0}),
        "clamps[0].area",
    );
    refused(
        serde_json::json!({"area": "visual", "rect": [0, 0, 16, 1], "value": 1.0}),
        "clamps[0].rect",
    );
    refused(
        serde_json::json!({"area": "visual", "rect": [3, 0, 2, 1], "value": 1.0}),
        "clamps[0].rect",
    );
    refused(
        serde_json::json!({"area": "visual", "nodes": [[1, 1], [0, 16]], "value": 1.0}),
        "clamps[0].nodes[1]",
    );
    refused(
        serde_json::json!({"area": "visual", "value": 1.0}),
        "clamps[0]",
    );
    refused(
        serde_json::json!({"area": "visual", "nodes": [[1, 1]], "rect": [0, 0, 1, 1], "value": 1.0}),
        "clamps[0]",
    );
    refused(
        serde_json::json!({"area": "visual", "nodes": [[1, 1]], "value": 1.0,
                           "schedule": {"every": 0}}),
        "clamps[0].schedule",
    );
    // A model without clamps writes no `clamps` key (resolved models and
    // manifests unchanged).
    let m = Model::load(None).unwrap();
    assert!(serde_json::to_value(&m).unwrap().get("clamps").is_none());
}
