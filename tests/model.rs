//! Model files: defaults, resolution, and a JSON-path error for every fault.

mod common;

use assert_cmd::Command;
use common::cli::scratch;
use nsp::model::{Model, ModelError};
use predicates::prelude::*;
use rstest::{rstest, Context};
use serde_json::{json, Value};

fn base() -> Value {
    json!({
        "name": "t",
        "areas": [
            {"name": "retina", "size": [4, 4], "kind": "input"},
            {"name": "visual", "size": [8, 8], "kind": "cortical"},
            {"name": "sender", "size": [6, 1], "kind": "sender"}
        ],
        "links": [
            {"name": "r2v", "from": "retina", "to": "visual",
             "connectivity": {"type": "gaussian", "range": 2.0, "sigma": 1.0},
             "classes": [{"name": "exc", "weight": {"uniform": [0.3, 0.7]}}]},
            {"name": "v2v", "from": "visual", "to": "visual",
             "connectivity": {"type": "lateral_inhibition", "range": 3.0, "sigma_e": 0.9, "sigma_i": 1.8},
             "classes": [{"name": "exc", "sign": "excitatory"}, {"name": "inh", "sign": "inhibitory"}]},
            {"name": "v2s", "from": "visual", "to": "sender",
             "connectivity": {"type": "segmented", "axis": "x"},
             "classes": [{"name": "exc"}]}
        ],
        "world": {"arm": {"sender": "sender"}, "eye": {"retina": "retina"}}
    })
}

/// Applies `edit` to the base model and returns the validation error.
fn fault(edit: impl FnOnce(&mut Value)) -> ModelError {
    let mut v = base();
    edit(&mut v);
    Model::from_value(v).expect_err("the broken model was accepted")
}

#[test]
fn the_base_model_and_the_builtin_model_are_valid() {
    let m = Model::from_value(base()).expect("base model");
    assert_eq!(m.seed, 1991);
    assert_eq!(m.areas[1].schedule.every, 1);
    let nb = Model::load(None).expect("built-in Neurobot II");
    assert_eq!(nb.name, "neurobot2");
    assert!(nb.areas.iter().all(|a| a.size[0] * a.size[1] >= 6));
}

#[test]
fn the_resolved_model_states_every_neuron_parameter_and_reparses() {
    let m = Model::from_value(base()).unwrap();
    let r = m.resolved();
    let text = serde_json::to_string(&r).unwrap();
    let v: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(v["areas"][1]["neuron"]["theta_output"].as_f64(), Some(0.3));
    assert!(v["areas"][1]["neuron"]["refractory_gain"].is_number());
    let again = Model::from_json(&text).expect("resolved model re-parses");
    assert_eq!(serde_json::to_string(&again.resolved()).unwrap(), text);
}

#[test]
fn area_overrides_replace_only_what_they_name() {
    let mut v = base();
    v["neuron"] = json!({"decay": 0.25});
    v["areas"][1]["neuron"] = json!({"theta_output": 0.5});
    let m = Model::from_value(v).unwrap();
    let p = m.areas[1].neuron.apply(&m.neuron);
    assert_eq!((p.theta_output, p.decay), (0.5, 0.25));
}

/// Each case breaks the base model in one way: the library's error names
/// the JSON path of the fault, and `nsp inspect` of the file exits 2 with
/// that error as its one stderr line, pinned as a snapshot
/// (`tests/snapshots/model__refusal_CASE.snap`; review changes with
/// `cargo insta review`, or `INSTA_UPDATE=always` and `git diff`).
#[rstest]
#[case::to_unknown_area("links[0].to", |v: &mut Value| v["links"][0]["to"] = json!("visul"))]
#[case::from_unknown_area("links[0].from", |v: &mut Value| v["links"][0]["from"] = json!("nowhere"))]
#[case::duplicate_area_name("areas[1].name", |v: &mut Value| v["areas"][1]["name"] = json!("retina"))]
#[case::duplicate_link_name("links[1].name", |v: &mut Value| v["links"][1]["name"] = json!("r2v"))]
#[case::zero_size("areas[0].size[0]", |v: &mut Value| v["areas"][0]["size"] = json!([0, 4]))]
#[case::negative_size("areas[0].size", |v: &mut Value| v["areas"][0]["size"] = json!([-3, 4]))]
#[case::schedule_every_zero("areas[1].schedule.every", |v: &mut Value| v["areas"][1]["schedule"] = json!({"every": 0}))]
#[case::one_to_one_sizes_differ("links[0].connectivity.type", |v: &mut Value| {
                v["links"][0]["connectivity"] = json!({"type": "one_to_one"});
                v["areas"][0]["size"] = json!([5, 4]);
            })]
#[case::peak_above_one("links[0].connectivity.peak", |v: &mut Value| v["links"][0]["connectivity"]["peak"] = json!(1.5))]
#[case::uniform_reversed("links[0].classes[0].weight.uniform", |v: &mut Value| v["links"][0]["classes"][0]["weight"] = json!({"uniform": [0.8, 0.2]}))]
#[case::threshold_negative("links[0].classes[0].threshold", |v: &mut Value| v["links"][0]["classes"][0]["threshold"] = json!(-0.5))]
#[case::threshold_above_one("links[0].classes[0].threshold", |v: &mut Value| v["links"][0]["classes"][0]["threshold"] = json!(2.0))]
#[case::decay_huge("neuron.decay", |v: &mut Value| v["neuron"] = json!({"decay": 1e300}))]
#[case::misspelt_connectivity_type("links[0].connectivity", |v: &mut Value| v["links"][0]["connectivity"]["type"] = json!("gausian"))]
#[case::misspelt_record_stage("record.spec", |v: &mut Value| v["record"] = json!({"spec": "visual.outptu"}))]
#[case::sender_too_small_for_arm("world.arm.sender", |v: &mut Value| v["areas"][2]["size"] = json!([4, 1]))]
#[case::misspelt_area_key("areas[1]", |v: &mut Value| v["areas"][1]["sise"] = json!([4, 4]))]
#[case::sigma_i_below_sigma_e("links[1].connectivity.sigma_i", |v: &mut Value| v["links"][1]["connectivity"]["sigma_i"] = json!(0.5))]
#[case::lateral_inhibition_one_class("links[1].classes", |v: &mut Value| {
                v["links"][1]["classes"].as_array_mut().unwrap().pop();
            })]
#[case::eye_on_a_cortical_area("world.eye.retina", |v: &mut Value| v["world"]["eye"]["retina"] = json!("visual"))]
#[case::learn_every_zero("links[0].classes[0].learn.schedule.every", |v: &mut Value| v["links"][0]["classes"][0]["learn"] = json!({"schedule": {"every": 0}}))]
#[case::unknown_panel_stage("draw.panels[0].stage", |v: &mut Value| v["draw"] = json!({"panels": [{"area": "visual", "stage": "glow"}]}))]
#[case::misspelt_area_kind("areas[0].kind", |v: &mut Value| v["areas"][0]["kind"] = json!("inptu"))]
#[case::link_into_an_input_area("links[0].to", |v: &mut Value| v["links"][0]["to"] = json!("retina"))]
#[case::arm_limits_reversed("world.arm.limits[0]", |v: &mut Value| v["world"]["arm"]["limits"] = json!([[1.0, 0.0], [0, 1], [0, 1]]))]
#[case::area_too_large("areas[0].size", |v: &mut Value| v["areas"][0]["size"] = json!([65536, 65536]))]
fn every_fault_names_its_json_path(
    #[context] ctx: Context,
    #[case] path: &str,
    #[case] edit: fn(&mut Value),
) {
    let mut v = base();
    edit(&mut v);
    let e = Model::from_value(v.clone()).expect_err("the broken model was accepted");
    assert!(
        e.path.starts_with(path),
        "expected a fault at {path}, got `{e}`"
    );
    let dir = scratch("model-fault");
    std::fs::write(
        dir.join("m.json"),
        serde_json::to_string_pretty(&v).unwrap(),
    )
    .unwrap();
    let out = Command::cargo_bin("nsp")
        .unwrap()
        .current_dir(&dir)
        .env("NO_COLOR", "1")
        .args(["inspect", "m.json"])
        .assert()
        .code(2)
        .stdout(predicate::str::is_empty())
        .stderr(predicate::str::starts_with(format!("error: {e}")))
        .get_output()
        .clone();
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    let name = ctx.description.expect("every case is named");
    insta::assert_snapshot!(format!("refusal_{name}"), stderr);
}

#[test]
fn messages_say_what_was_expected() {
    let e = fault(|v| v["links"][0]["to"] = json!("visul"));
    assert_eq!(
        e.to_string(),
        "links[0].to: no area named \"visul\" (did you mean \"visual\"? areas: retina, visual, sender)"
    );
    let e = fault(|v| v["areas"][1]["sise"] = json!([4, 4]));
    assert!(e.message.contains("did you mean `size`"), "{e}");
    let e = fault(|v| v["links"][0]["connectivity"]["type"] = json!("gausian"));
    assert!(e.message.contains("did you mean `gaussian`"), "{e}");
    let e = Model::from_json("{\"areas\": [").unwrap_err();
    assert!(e.message.contains("line 1"), "{e}");
}
