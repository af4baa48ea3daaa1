//! Model files: defaults, resolution, and a JSON-path error for every fault.

use nsp::model::{Model, ModelError};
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

#[test]
fn every_fault_names_its_json_path() {
    type Edit = Box<dyn FnOnce(&mut Value)>;
    let cases: Vec<(&str, Edit)> = vec![
        (
            "links[0].to",
            Box::new(|v| v["links"][0]["to"] = json!("visul")),
        ),
        (
            "links[0].from",
            Box::new(|v| v["links"][0]["from"] = json!("nowhere")),
        ),
        (
            "areas[1].name",
            Box::new(|v| v["areas"][1]["name"] = json!("retina")),
        ),
        (
            "links[1].name",
            Box::new(|v| v["links"][1]["name"] = json!("r2v")),
        ),
        (
            "areas[0].size[0]",
            Box::new(|v| v["areas"][0]["size"] = json!([0, 4])),
        ),
        (
            "areas[0].size",
            Box::new(|v| v["areas"][0]["size"] = json!([-3, 4])),
        ),
        (
            "areas[1].schedule.every",
            Box::new(|v| v["areas"][1]["schedule"] = json!({"every": 0})),
        ),
        (
            "links[0].connectivity.type",
            Box::new(|v| {
                v["links"][0]["connectivity"] = json!({"type": "one_to_one"});
                v["areas"][0]["size"] = json!([5, 4]);
            }),
        ),
        (
            "links[0].connectivity.peak",
            Box::new(|v| v["links"][0]["connectivity"]["peak"] = json!(1.5)),
        ),
        (
            "links[0].classes[0].weight.uniform",
            Box::new(|v| v["links"][0]["classes"][0]["weight"] = json!({"uniform": [0.8, 0.2]})),
        ),
        (
            "neuron.decay",
            Box::new(|v| v["neuron"] = json!({"decay": 1e300})),
        ),
        (
            "links[0].connectivity",
            Box::new(|v| v["links"][0]["connectivity"]["type"] = json!("gausian")),
        ),
        (
            "record.spec",
            Box::new(|v| v["record"] = json!({"spec": "visual.outptu"})),
        ),
        (
            "world.arm.sender",
            Box::new(|v| v["areas"][2]["size"] = json!([4, 1])),
        ),
        (
            "areas[1]",
            Box::new(|v| v["areas"][1]["sise"] = json!([4, 4])),
        ),
        (
            "links[1].connectivity.sigma_i",
            Box::new(|v| v["links"][1]["connectivity"]["sigma_i"] = json!(0.5)),
        ),
        (
            "links[1].classes",
            Box::new(|v| {
                v["links"][1]["classes"].as_array_mut().unwrap().pop();
            }),
        ),
        (
            "world.eye.retina",
            Box::new(|v| v["world"]["eye"]["retina"] = json!("visual")),
        ),
        (
            "links[0].classes[0].learn.schedule.every",
            Box::new(|v| v["links"][0]["classes"][0]["learn"] = json!({"schedule": {"every": 0}})),
        ),
        (
            "draw.panels[0].stage",
            Box::new(|v| v["draw"] = json!({"panels": [{"area": "visual", "stage": "glow"}]})),
        ),
        (
            "areas[0].kind",
            Box::new(|v| v["areas"][0]["kind"] = json!("inptu")),
        ),
        (
            "links[0].to",
            Box::new(|v| v["links"][0]["to"] = json!("retina")),
        ),
        (
            "world.arm.limits[0]",
            Box::new(|v| v["world"]["arm"]["limits"] = json!([[1.0, 0.0], [0, 1], [0, 1]])),
        ),
        (
            "areas[0].size",
            Box::new(|v| v["areas"][0]["size"] = json!([65536, 65536])),
        ),
    ];
    for (path, edit) in cases {
        let e = fault(edit);
        assert!(
            e.path.starts_with(path),
            "expected a fault at {path}, got `{e}`"
        );
    }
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
