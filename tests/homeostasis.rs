//! Calibration mode `homeostatic` (equations.md section 14): the
//! adjustment recomputed from the engine's outputs by a formula written
//! here; the CPU reference and the multi-core engine bit for bit on any
//! thread count, the GPU within the one-step tolerance; a checkpoint
//! resumed equals the run uninterrupted; models of the other modes read
//! and run as before; bad keys exit 2 with their path.

mod common;

use common::cli::scratch;
use nsp::engine::cpu::CpuEngine;
use nsp::engine::gpu::compare::{compare_states, Tolerance};
use nsp::engine::gpu::GpuOptions;
use nsp::engine::parallel::{ParallelEngine, ParallelOptions};
use nsp::engine::Engine;
use nsp::experiments::neurobot2::homeostatic::calibrated;
use nsp::model::{CalibrationMode, Model, Sign};
use nsp::record::checkpoint::{self, Switches};
use nsp::{growth, Simulation, Stage};

/// Neurobot II with every neural area homeostatic from the thesis'
/// estimated calibration `a`, adjusting every `every` cycles.
fn model(a: f32, every: u64, seed: u64) -> Model {
    let mut m = calibrated(&Model::load(None).unwrap(), CalibrationMode::Homeostatic, a);
    for area in &mut m.areas {
        area.calibration.schedule = nsp::Schedule::new(0, every, None);
    }
    m.seed = seed;
    m
}

fn scales(e: &dyn Engine) -> Vec<f32> {
    e.parameters().classes.iter().map(|c| c.scale).collect()
}

/// `w * exp(+-eta clip((m* - m) / m*, -r, r))` in f64, stored as f32.
fn expected_scale(w: f32, mean: f64, sign: Sign, target: f64, rate: f64, clip: f64) -> f32 {
    let r = ((target - mean) / target).clamp(-clip, clip);
    let f = match sign {
        Sign::Excitatory => (rate * r).exp(),
        Sign::Inhibitory => (-rate * r).exp(),
    };
    (w as f64 * f) as f32
}

#[test]
fn each_adjustment_follows_the_formula_from_the_outputs() {
    let m = model(0.1, 5, 1993);
    let net = growth::grow(&m).unwrap();
    let mut sim = Simulation::new(&m, Box::new(CpuEngine::new(net.clone())));
    let (mut adjusted, mut moved_both_ways) = (0, [false, false]);
    for t in 0..60u64 {
        let before = scales(&*sim.engine);
        sim.step().unwrap();
        let after = scales(&*sim.engine);
        if t % 5 != 0 {
            assert_eq!(before, after, "cycle {t}: no adjustment off the schedule");
            continue;
        }
        adjusted += 1;
        for (k, c) in net.classes.iter().enumerate() {
            let cal = &m.areas[c.to].calibration;
            let out = sim.engine.read_stage(c.to, Stage::Output).unwrap();
            let mean = out.iter().map(|&s| s as f64).sum::<f64>() / out.len() as f64;
            let want = expected_scale(before[k], mean, c.sign, 0.25, 0.1, 5.0);
            assert_eq!(cal.mode, CalibrationMode::Homeostatic);
            assert_eq!(
                after[k].to_bits(),
                want.to_bits(),
                "cycle {t} class {}",
                c.name
            );
            // The check can fail: a wrong target gives another scale.
            let wrong = expected_scale(before[k], mean, c.sign, 0.3, 0.1, 5.0);
            if mean != 0.25 {
                assert_ne!(after[k].to_bits(), wrong.to_bits());
            }
            if c.sign == Sign::Excitatory {
                moved_both_ways[usize::from(after[k] > before[k])] = true;
            }
        }
    }
    assert_eq!(adjusted, 12);
    // From the thesis' 0.1 the areas overshoot and are corrected: the
    // excitatory scales went down and up.
    assert!(
        moved_both_ways[0] && moved_both_ways[1],
        "{moved_both_ways:?}"
    );
}

/// Runs `cycles` of `m` on `engine` and returns the state and the scales.
fn run(m: &Model, engine: Box<dyn Engine>, cycles: u64) -> (nsp::state::State, Vec<f32>) {
    let mut sim = Simulation::new(m, engine);
    sim.run_until::<nsp::engine::EngineError>(cycles, &mut [], |_| true)
        .unwrap();
    let s = scales(&*sim.engine);
    (sim.engine.state().unwrap(), s)
}

#[test]
fn cpu_engines_agree_bit_for_bit_on_any_thread_count() {
    let m = model(0.01, 10, 2024);
    let net = growth::grow(&m).unwrap();
    let (want, want_scales) = run(&m, Box::new(CpuEngine::new(net.clone())), 300);
    for threads in [1, 3] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let (got, got_scales) = pool.install(|| {
            let opts = ParallelOptions {
                sequential_below: 0,
                ..Default::default()
            };
            let e = ParallelEngine::try_new(net.clone(), opts).unwrap();
            run(&m, Box::new(e), 300)
        });
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&got_scales), bits(&want_scales), "{threads} threads");
        compare_states(&net, &want, &got, Tolerance { abs: 0.0, rel: 0.0 })
            .unwrap_or_else(|e| panic!("{threads} threads: {e}"));
    }
    // The scales moved (from 100x the drive of a = 1): the comparison is of
    // a run the controller changed, and it tells runs apart.
    let plain = growth::grow(&calibrated(&m, CalibrationMode::Thesis, 0.01)).unwrap();
    let start: Vec<f32> = plain.classes.iter().map(|c| c.scale).collect();
    assert_ne!(start, want_scales);
    let thesis = calibrated(&m, CalibrationMode::Thesis, 0.01);
    let (other, _) = run(&thesis, Box::new(CpuEngine::new(plain.clone())), 300);
    assert!(compare_states(&net, &want, &other, Tolerance { abs: 0.0, rel: 0.0 }).is_err());
}

#[test]
fn gpu_steps_within_the_one_step_tolerance() {
    let m = model(0.1, 3, 1991);
    let net = growth::grow(&m).unwrap();
    let Some(gpu) = common::gpu_or_skip(net.clone(), GpuOptions::default()) else {
        return;
    };
    let mut c = Simulation::new(&m, Box::new(CpuEngine::new(net.clone())));
    let mut g = Simulation::new(&m, Box::new(gpu));
    for t in 0..40u64 {
        // The CPU's state and parameters in, one cycle on both.
        let s = c.engine.state().unwrap();
        g.engine.set_state(&s).unwrap();
        g.engine.set_parameters(&c.engine.parameters()).unwrap();
        g.world.set_state(&c.world.state());
        g.cycle = c.cycle;
        c.step().unwrap();
        g.step().unwrap();
        let (cs, gs) = (c.engine.state().unwrap(), g.engine.state().unwrap());
        compare_states(&net, &cs, &gs, Tolerance::ONE_STEP)
            .unwrap_or_else(|e| panic!("cycle {t}: {e}"));
        for (k, (a, b)) in scales(&*c.engine)
            .iter()
            .zip(scales(&*g.engine))
            .enumerate()
        {
            assert!(
                Tolerance::ONE_STEP.accepts(*a, b),
                "cycle {t} class {k}: {a} vs {b}"
            );
        }
    }
}

#[test]
fn a_resumed_checkpoint_equals_the_run_uninterrupted() {
    let m = model(1.0, 10, 7);
    let net = growth::grow(&m).unwrap();
    let (want, want_scales) = run(&m, Box::new(CpuEngine::new(net.clone())), 200);
    let mut sim = Simulation::new(&m, Box::new(CpuEngine::new(net.clone())));
    sim.run_until::<nsp::engine::EngineError>(95, &mut [], |_| true)
        .unwrap();
    let dir = scratch("homeostasis-ck");
    let at = dir.join("cycle_95");
    let switches = Switches::of(&sim.engine.parameters());
    let state = sim.engine.state().unwrap();
    checkpoint::write_at_switched(&at, &m, &net, 95, &state, &sim.world.state(), &switches)
        .unwrap();
    let ck = checkpoint::read(&at).unwrap();
    assert_eq!(
        ck.switches.scales, switches.scales,
        "the scales are carried"
    );
    let mut fresh = Simulation::new(
        &ck.model,
        Box::new(CpuEngine::new(growth::grow(&ck.model).unwrap())),
    );
    fresh.engine.set_state(&ck.state).unwrap();
    fresh.world.set_state(&ck.world);
    fresh.cycle = ck.cycle;
    ck.switches.apply(&mut *fresh.engine).unwrap();
    fresh
        .run_until::<nsp::engine::EngineError>(200, &mut [], |_| true)
        .unwrap();
    assert_eq!(scales(&*fresh.engine), want_scales);
    compare_states(
        &net,
        &want,
        &fresh.engine.state().unwrap(),
        Tolerance { abs: 0.0, rel: 0.0 },
    )
    .unwrap();
    // Without the carried scales the resumed run differs (the check can
    // fail): calibration's starting scales are not where the run was.
    let mut lost = Simulation::new(
        &ck.model,
        Box::new(CpuEngine::new(growth::grow(&ck.model).unwrap())),
    );
    lost.engine.set_state(&ck.state).unwrap();
    lost.world.set_state(&ck.world);
    lost.cycle = ck.cycle;
    lost.run_until::<nsp::engine::EngineError>(200, &mut [], |_| true)
        .unwrap();
    assert_ne!(scales(&*lost.engine), want_scales);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn other_modes_write_no_homeostatic_keys_and_bad_keys_exit_2() {
    let written = serde_json::to_value(Model::load(None).unwrap()).unwrap();
    for area in written["areas"].as_array().unwrap() {
        let cal = area["calibration"].as_object().unwrap();
        for key in ["target", "rate", "max_error", "schedule"] {
            assert!(!cal.contains_key(key), "{key} in a fan_in area: {cal:?}");
        }
    }
    // A homeostatic area away from the defaults writes them.
    let mut h = model(0.1, 7, 1);
    h.areas[1].calibration.rate = 0.2;
    let cal = serde_json::to_value(&h).unwrap()["areas"][1]["calibration"].clone();
    assert_eq!(cal["rate"], 0.2f32 as f64);
    assert_eq!(cal["schedule"]["every"], 7);
    let dir = scratch("homeostasis-bad");
    let cases = [
        ("target", serde_json::json!(1.0)),
        ("target", serde_json::json!(0.0)),
        ("rate", serde_json::json!(1.5)),
        ("max_error", serde_json::json!(-1.0)),
        ("excitatory", serde_json::json!(0.0)),
    ];
    for (k, (key, v)) in cases.iter().enumerate() {
        let mut m = serde_json::to_value(model(0.1, 10, 1)).unwrap();
        m["areas"][1]["calibration"][key] = v.clone();
        let p = dir.join(format!("m{k}.json"));
        std::fs::write(&p, m.to_string()).unwrap();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_nsp"))
            .args(["inspect", p.to_str().unwrap()])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{key} = {v}: {err}");
        assert!(
            err.contains(&format!("areas[1].calibration.{key}")),
            "{err}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The experiment's mark on seeds it was not written on: with the
/// controller every calibration works; the control (the same starting
/// scales, never adjusted) is scored by the same rule and fails.
#[test]
fn neurobot2_calibrates_itself_from_every_thesis_calibration() {
    let dir = scratch("homeostasis-experiment");
    let out = dir.join("nb2");
    let run = |args: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_nsp"))
            .args(args)
            .output()
            .unwrap()
    };
    let o = run(&[
        "experiment",
        "neurobot2",
        "--quick",
        "--seed",
        "3001",
        "--seeds",
        "2",
        "--calibration",
        "homeostatic",
        "--backend",
        "cpu",
        "-q",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let per = r["per_calibration"].as_array().unwrap();
    let cals: Vec<f64> = per
        .iter()
        .map(|e| e["calibration"].as_f64().unwrap())
        .collect();
    assert_eq!(cals, [0.01, 0.1, 1.0]);
    for e in per {
        for key in ["visual_mean_output", "motor_mean_output"] {
            let v = e[key].as_f64().unwrap();
            assert!(
                (0.1..=0.5).contains(&v),
                "{key} at {}: {v}",
                e["calibration"]
            );
        }
        assert_eq!(e["fraction_saturated"], 0.0, "{e}");
        assert_eq!(e["fraction_dead"], 0.0, "{e}");
    }
    assert_eq!(r["calibrations_working"], 3.0);
    // The same rule fails the unadjusted control somewhere.
    assert!(
        r["control_calibrations_working"].as_f64().unwrap() < 3.0,
        "{r}"
    );
    // Each seed's values are kept and their mean is the entry's.
    let seeds = r["per_seed"].as_array().unwrap();
    let key = "per_calibration_1_visual_mean_output";
    let mean = (seeds[0][key].as_f64().unwrap() + seeds[1][key].as_f64().unwrap()) / 2.0;
    assert!((per[1]["visual_mean_output"].as_f64().unwrap() - mean).abs() < 1e-12);
    // Only neurobot2 takes --calibration.
    let o = run(&[
        "experiment",
        "node",
        "--quick",
        "--calibration",
        "homeostatic",
        "--out",
        dir.join("node").to_str().unwrap(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The calibration map with and without self-calibration (quick: 4 x 4):
/// the fixed fan-in map has silent or saturated corners; the homeostatic
/// map is read from its own sweep's table and works on more of its grid.
#[test]
fn the_calibration_map_has_a_self_calibrating_twin() {
    let dir = scratch("homeostasis-map");
    let out = dir.join("cal");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_nsp"))
        .args([
            "experiment",
            "calibration",
            "--quick",
            "--seeds",
            "1",
            "--seed",
            "4242",
        ])
        .args(["--backend", "cpu", "-q", "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let h = &r["homeostatic"];
    assert_eq!(h["map"].as_array().unwrap().len(), 4);
    assert!(out.join("calibration_map_homeostatic.png").is_file());
    // The map's fraction is the table's: recount from results.csv.
    let text = std::fs::read_to_string(out.join("sweep_homeostatic/results.csv")).unwrap();
    let rows = nsp::sweep::table::parse_csv(&text);
    let k = |name: &str| rows[0].iter().position(|c| c == name).unwrap();
    let (v, m) = (k("visual_mean"), k("motor_mean"));
    let working = rows[1..]
        .iter()
        .filter(|r| {
            let (v, m): (f64, f64) = (r[v].parse().unwrap(), r[m].parse().unwrap());
            nsp::experiments::calibration::class(v, m) == "working"
        })
        .count() as f64
        / 16.0;
    assert_eq!(h["fraction_working"].as_f64().unwrap(), working);
    assert!(working > r["fraction_working"].as_f64().unwrap(), "{r}");
    std::fs::remove_dir_all(&dir).unwrap();
}
