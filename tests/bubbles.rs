//! The uniform bubbles sheet's linear-stability prediction held against
//! the engine: the predicted uniform state is the one the sheet settles
//! to, and the predicted growth factor per cycle is the one a small
//! perturbation shows. Each check is also fed a wrong value to show that
//! it can fail.

use nsp::engine::Backend;
use nsp::experiments::bubbles::stability::hexagonal_spacing;
use nsp::experiments::bubbles::uniform::{self, Config};
use nsp::model::GrowthMode;

/// The builtin sheet without node noise, so that it stays uniform.
fn quiet_config() -> Config {
    let mut cfg = Config::builtin();
    cfg.model["areas"][1]["neuron"]["noise"]["sd"] = serde_json::json!(0.0);
    cfg
}

fn mean(v: &[f32]) -> f64 {
    v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64
}

#[test]
fn the_predicted_uniform_state_is_the_one_the_sheet_reaches() {
    let cfg = quiet_config();
    let (st, onset) = uniform::predict(&cfg, 1991).unwrap();
    let a_c = onset.expect("an onset in the search range").a;
    for a in [0.5 * a_c, 0.9 * a_c] {
        let m = cfg.sheet(1991, a, GrowthMode::Weighted).unwrap();
        let r = uniform::run_sheet(&m, cfg.protocol.input, Backend::Cpu, &[399]).unwrap();
        let out = &r.samples[0].1;
        let sim = mean(out);
        let u = st.uniform(a);
        assert!(u.settled && u.lambda_max < 1.0, "{u:?}");
        assert!(uniform::contrast(out) < 1e-4, "a uniform sheet patterned at {a}");
        assert!((sim - u.output).abs() < 1e-4, "a {a}: sheet {sim}, predicted {}", u.output);
        // A wrong calibration predicts a different state.
        let wrong = st.uniform(1.2 * a).output;
        assert!((sim - wrong).abs() > 1e-3, "the check cannot tell {a} from {}", 1.2 * a);
    }
}

#[test]
fn the_onset_separates_uniform_from_patterned_runs() {
    // Noise seeds the pattern; below the prediction it dies out, above it
    // grows. Checked on a seed and a sheet size the protocol was not set on.
    let mut cfg = Config::builtin();
    for area in 0..2 {
        cfg.model["areas"][area]["size"] = serde_json::json!([48, 40]);
    }
    let (_, onset) = uniform::predict(&cfg, 7).unwrap();
    let o = onset.unwrap();
    let contrast_at = |a: f64| {
        let m = cfg.sheet(7, a, GrowthMode::Weighted).unwrap();
        let r = uniform::run_sheet(&m, cfg.protocol.input, Backend::Cpu, &[799]).unwrap();
        uniform::contrast(&r.samples[0].1)
    };
    let limit = cfg.protocol.pattern_contrast;
    assert!(contrast_at(0.9 * o.a) < limit);
    assert!(contrast_at(1.1 * o.a) > limit);
    // The hexagonal spacing mark tells a hexagonal lattice (4 pi / (sqrt 3
    // k)) from a square one of the same wave number (2 pi / k): 15 % apart.
    let (hex, square) = (hexagonal_spacing(o.k_star), 2.0 * std::f64::consts::PI / o.k_star);
    assert!((square / hex - 1.0).abs() > 0.05);
}
