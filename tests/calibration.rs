//! Calibration mode `thesis`, the `calibration` block of `nsp inspect
//! --json`, and the neurobot2 controls (short variants).

use nsp::engine::Backend;
use nsp::experiments::thesis_calibration as tc;
use nsp::experiments::ExperimentOptions;
use nsp::model::{Model, Sign};
use std::path::PathBuf;

struct TempOut(PathBuf);
impl TempOut {
    fn new(name: &str) -> Self {
        let p = std::env::temp_dir().join(format!("nsp-calib-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        TempOut(p)
    }
}
impl Drop for TempOut {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn setup(seed: u64) -> Model {
    let mut v: serde_json::Value = serde_json::from_str(tc::MODEL_JSON).unwrap();
    v["seed"] = serde_json::json!(seed);
    Model::from_value(v).unwrap()
}

/// `p_k / (a U)` recomputed from the grown weights, independently of the
/// library's calibration code.
fn expected_scale(net: &nsp::network::Network, class: usize, a: f64) -> f64 {
    let c = &net.classes[class];
    let nodes = net.areas[c.to].nodes() as f64;
    let u: f64 = net
        .classes
        .iter()
        .filter(|k| k.to == c.to && k.sign == c.sign)
        .flat_map(|k| k.csr.weights.iter())
        .map(|&w| w as f64)
        .sum::<f64>()
        / nodes;
    c.priority as f64 / (a * u)
}

fn close(x: f64, y: f64, rel: f64) -> bool {
    (x / y - 1.0).abs() <= rel
}

#[test]
fn thesis_mode_sets_priority_over_calibration_times_weight_in() {
    for seed in [3, 1991] {
        let m = setup(seed);
        let net = nsp::growth::grow(&m).unwrap();
        for (k, c) in net.classes.iter().enumerate() {
            let e = expected_scale(&net, k, 0.1);
            assert!(
                close(c.scale as f64, e, 1e-5),
                "{}: {} vs {e}",
                c.name,
                c.scale
            );
        }
        // The comparator rejects a wrong scale: nsp's fan_in formula
        // (a / F) on the same class is 100x off.
        let v = net.area_index("visual").unwrap();
        let k = net
            .classes
            .iter()
            .position(|c| c.name == "r2vc.exc")
            .unwrap();
        let f = nsp::growth::calibration::area_factors(&m, &net.classes)[v].excitatory;
        assert!(!close(0.1 / f.fan_in, expected_scale(&net, k, 0.1), 0.05));
    }
}

#[test]
fn thesis_mode_refuses_a_zero_calibration_with_its_path() {
    let mut v: serde_json::Value = serde_json::from_str(tc::MODEL_JSON).unwrap();
    v["areas"][1]["calibration"]["inhibitory"] = serde_json::json!(0.0);
    let e = Model::from_value(v).unwrap_err().to_string();
    assert!(e.contains("areas[1].calibration.inhibitory"), "{e}");
    // The same value is fine in fan_in mode.
    let mut v: serde_json::Value = serde_json::from_str(tc::MODEL_JSON).unwrap();
    v["areas"][1]["calibration"] = serde_json::json!({"mode": "fan_in", "inhibitory": 0.0});
    assert!(Model::from_value(v).is_ok());
}

fn inspect_json(model: &std::path::Path, seed: u64) -> serde_json::Value {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_nsp"))
        .args(["inspect", "--json", "--seed", &seed.to_string()])
        .arg(model)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn inspect_json_reports_the_thesis_scale_factor() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("assets/experiments/thesis_calibration.json");
    let seeds = [1991u64, 1992, 1993, 1994, 1995];
    let mut values = Vec::new();
    for &seed in &seeds {
        let j = inspect_json(&path, seed);
        let cal = &j["calibration"];
        let s = cal["scale_factor"].as_f64().unwrap();
        assert_eq!(cal["areas"]["visual"]["mode"], "thesis");
        assert_eq!(cal["areas"]["visual"]["scale_factor"].as_f64().unwrap(), s);
        // Per class: w_k = p_k * g.
        let r2vc = &cal["classes"]["r2vc.exc"];
        let vc = &cal["classes"]["vc2vc.exc"];
        assert!(close(r2vc["scale"].as_f64().unwrap(), s, 1e-6));
        assert!(close(vc["scale"].as_f64().unwrap(), 0.5 * s, 1e-6));
        assert_eq!(vc["sign"], "excitatory");
        // Independently: the grown network's 1 / (a U).
        let m = setup(seed);
        let net = nsp::growth::grow(&m).unwrap();
        let k = net
            .classes
            .iter()
            .position(|c| c.name == "r2vc.exc")
            .unwrap();
        assert!(close(s, expected_scale(&net, k, 0.1), 1e-5));
        values.push(s);
    }
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    for printed in [tc::FIGURE_26, tc::APPENDIX_C] {
        assert!(
            tc::relative_error(mean, printed) <= 0.02,
            "{mean} vs {printed}"
        );
    }
    // The same bound rejects the fan_in mode's factor of the same set-up.
    let fan_in: serde_json::Value = {
        let mut v: serde_json::Value = serde_json::from_str(tc::MODEL_JSON).unwrap();
        for a in v["areas"].as_array_mut().unwrap().iter_mut().skip(1) {
            a["calibration"]["mode"] = serde_json::json!("fan_in");
        }
        v
    };
    let out = TempOut::new("inspect");
    let p = out.0.join("fan_in.json");
    std::fs::write(&p, fan_in.to_string()).unwrap();
    let f = inspect_json(&p, 1991)["calibration"]["scale_factor"]
        .as_f64()
        .unwrap();
    assert!(tc::relative_error(f, tc::FIGURE_26) > 0.5, "{f}");
    // A manual area has no factor: null, not a number.
    let mut manual = fan_in.clone();
    manual["areas"][1]["calibration"]["mode"] = serde_json::json!("manual");
    std::fs::write(&p, manual.to_string()).unwrap();
    assert!(inspect_json(&p, 1991)["calibration"]["scale_factor"].is_null());
}

#[test]
fn the_experiment_reports_what_inspect_reports() {
    let out = TempOut::new("experiment");
    let mut o = ExperimentOptions::new(&out.0, Backend::Cpu);
    o.quiet = true;
    o.seed = Some(7);
    let r = tc::report(&o).unwrap();
    let m = setup(7);
    let net = nsp::growth::grow(&m).unwrap();
    let j = nsp::inspect::calibration_json(&m, &net);
    assert_eq!(r.scale_factor, j["scale_factor"].as_f64().unwrap());
    assert_eq!(r.scale_factor_formula, tc::BEST);
    let _ = Sign::Excitatory;
}

#[test]
fn neurobot2_controls_measure_learning_against_no_learning() {
    use nsp::experiments::neurobot2::controls;
    let out = TempOut::new("nb2");
    let mut o = ExperimentOptions::new(&out.0, Backend::Cpu);
    o.quick = true;
    o.quiet = true;
    let learn = controls::run_controls(&o, 5, &controls::Variant::BUILT_IN).unwrap();
    let fixed = controls::run_controls(&o, 5, &controls::Variant::BUILT_IN.no_learning()).unwrap();
    for c in [&learn, &fixed] {
        for v in [
            c.oscillator_off_unexplained,
            c.oscillator_on_unexplained,
            c.readout_r2,
            c.readout_r2_shuffled,
            c.weights_above_095_at_20k,
            c.negative_change_fraction,
        ] {
            assert!((0.0..=1.0).contains(&v), "{c:?}");
        }
        assert_eq!(c.train_cycles, controls::QUICK_TRAIN);
    }
    // Without learning no weight moves; the initial weights are <= 0.7.
    assert_eq!(fixed.weight_changes, 0);
    assert_eq!(fixed.weights_above_095_at_20k, 0.0);
    assert_eq!(fixed.mean_weight_initial, fixed.mean_weight_final);
    // With learning they do, and the count of changes matches the sign
    // split (a fraction of a non-empty set).
    assert!(learn.weight_changes > 0);
    assert_ne!(learn.mean_weight_final, learn.mean_weight_initial);
    // The learning variant makes vc2mc learn too; the comparison nothing.
    let m = controls::control_model(5, &controls::Variant::BUILT_IN).unwrap();
    assert!(
        m.links.iter().find(|l| l.name == "vc2mc").unwrap().classes[0]
            .learn
            .is_some()
    );
    let m = controls::control_model(5, &controls::Variant::BUILT_IN.no_learning()).unwrap();
    assert!(m
        .links
        .iter()
        .all(|l| l.classes.iter().all(|c| c.learn.is_none())));
    // Same seed, same numbers (determinism of the whole control).
    let again = controls::run_controls(&o, 5, &controls::Variant::BUILT_IN).unwrap();
    assert_eq!(again.readout_r2_raw, learn.readout_r2_raw);
    assert_eq!(
        again.negative_change_fraction,
        learn.negative_change_fraction
    );
}
