//! Numeric and resource guards: a NaN or infinity stops the run with a
//! message naming area, stage, node and cycle after writing what was
//! recorded; a model too big for the host is refused before growth.

mod common;

use common::cli::scratch;

use nsp::engine::Backend;
use nsp::run::{run, RunError, RunOptions};

/// A scale factor w_k = p_k g_k so large that it overflows to infinity (and
/// infinity times a zero input is NaN).
const OVERFLOW: &str = r#"{
  "name": "overflow",
  "neuron": {"depression_growth": 1.0},
  "areas": [
    {"name": "input", "size": [3, 3], "kind": "input"},
    {"name": "hot", "size": [3, 3], "calibration": {"mode": "manual"}}
  ],
  "links": [{"name": "ih", "from": "input", "to": "hot", "connectivity": {"type": "one_to_one"},
             "classes": [{"name": "exc", "priority": 10.0, "gain": 3e38}]}],
  "world": {"oscillators": [{"area": "input", "period": 10}]}
}"#;

#[test]
fn a_non_finite_state_stops_the_run_and_says_where() {
    let scratch_dir = scratch("nan");
    let dir = scratch_dir.join("nan");
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("m.json");
    std::fs::write(&model, OVERFLOW).unwrap();
    let out = dir.join("out");
    let err = run(&RunOptions {
        model: Some(model),
        cycles: Some(100),
        backend: Backend::Cpu,
        out: Some(out.clone()),
        record: Some("hot".into()),
        no_frames: true,
        quiet: true,
        ..RunOptions::default()
    })
    .unwrap_err();
    assert!(matches!(err, RunError::NonFinite(_)), "{err}");
    let msg = err.to_string();
    assert!(msg.contains("area hot"), "{msg}");
    assert!(msg.contains("node ("), "{msg}");
    assert!(msg.contains("after cycle"), "{msg}");
    // What was recorded up to the fault is on disk, whole.
    let c = nsp::record::npy::read_npy::<i64>(&out.join("record/cycles.npy")).unwrap();
    assert!(
        !c.data.is_empty() && c.data.len() <= 16,
        "{} frames",
        c.data.len()
    );
    let a = nsp::record::npy::read_npy::<f32>(&out.join("record/hot.activation.npy")).unwrap();
    assert_eq!(a.shape, vec![c.data.len(), 3, 3]);
    // The manifest says the run failed, and why.
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["status"], "failed", "{m}");
    assert!(m["error"].as_str().unwrap().contains("area hot"), "{m}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_model_too_big_for_the_host_is_refused_before_growth() {
    let big = nsp::model::Model::from_json(
        r#"{"areas": [{"name": "a", "size": [4000, 4000], "kind": "input"}, {"name": "b", "size": [4000, 4000]}],
            "links": [{"name": "ab", "from": "a", "to": "b", "connectivity": {"type": "full"},
                       "classes": [{"name": "e"}]}]}"#,
    )
    .unwrap();
    let e = nsp::resources::check_fits(&big, Some(8.0 * (1u64 << 30) as f64)).unwrap_err();
    assert_eq!(e.path, "links[0]");
    assert!(e.message.contains("links[0] (ab)"), "{e}");
    // A small model fits in the same budget.
    let small = nsp::model::Model::load(None).unwrap();
    nsp::resources::check_fits(&small, Some(8.0 * (1u64 << 30) as f64)).unwrap();
}
