//! Run-time parameters from an edited model, without regrowing: what the
//! live view and self-calibration use to move thresholds, gains, schedules
//! or neuron parameters of a running network.

use super::{calibration, GrowthError};
use crate::model::Model;
use crate::network::{AreaParameters, ClassParameters, Network, Parameters};
use serde_json::Value;

/// The parts of a model that a [`Parameters`] set cannot carry, as JSON
/// for comparison: the seed, every area but its schedule, its neuron
/// parameters and its calibration scales (subnodes, sleeping, the
/// calibration mode and the homeostatic controller's settings stay: the
/// engine or the simulation take them from the model when they are
/// built), and every gross-link but its classes' threshold, priority,
/// gain and learning rule.
fn topology(model: &Model) -> Value {
    let mut v = serde_json::to_value(model).unwrap_or(Value::Null);
    let mut areas = v["areas"].take();
    for a in areas.as_array_mut().into_iter().flatten() {
        if let Some(a) = a.as_object_mut() {
            a.remove("schedule");
            a.remove("neuron");
            if let Some(c) = a.get_mut("calibration").and_then(Value::as_object_mut) {
                c.remove("excitatory");
                c.remove("inhibitory");
            }
        }
    }
    if let Some(links) = v["links"].as_array_mut() {
        for l in links {
            if let Some(classes) = l["classes"].as_array_mut() {
                for c in classes.iter_mut().filter_map(Value::as_object_mut) {
                    for key in ["threshold", "priority", "gain", "learn"] {
                        c.remove(key);
                    }
                }
            }
        }
    }
    serde_json::json!({"seed": v["seed"], "areas": areas, "links": v["links"]})
}

/// The run-time parameters of `after`, an edit of `before`, for `net`, the
/// network grown from `before` (with its grown weights: fan-in
/// calibration measures them). Schedules, neuron parameters, thresholds,
/// priorities, learning rules and the scales `w_k` (calibrated again, by
/// [`calibration::calibrate`]) come from `after`; the updating and
/// learning switches stay as `net` has them.
///
/// Errors, at the first differing key, when the edit changes what a
/// parameter set cannot carry (seed, area sizes or kinds, subnodes,
/// sleeping, calibration mode, connectivity, borders, growth, initial
/// weights, delays, classes): that needs [`super::grow`] and a new engine. Errors too when `net`
/// holds no weights ([`Network::without_weights`]).
pub fn parameters_for(
    before: &Model,
    after: &Model,
    net: &Network,
) -> Result<Parameters, GrowthError> {
    let (tb, ta) = (topology(before), topology(after));
    if tb != ta {
        return Err(GrowthError::Invalid {
            path: first_difference(&tb, &ta, String::new()).unwrap_or_default(),
            message: "this edit changes the grown links; the network must be regrown".into(),
        });
    }
    if net.areas.len() != after.areas.len()
        || net
            .classes
            .iter()
            .any(|c| c.csr.weights.len() != c.csr.nnz())
    {
        return Err(GrowthError::Invalid {
            path: String::new(),
            message: "the network is not the one grown from this model, with its weights".into(),
        });
    }
    let mut classes = net.classes.clone();
    for c in &mut classes {
        let mc = &after.links[c.link].classes[c.class];
        c.threshold = mc.threshold;
        c.priority = mc.priority;
        c.learn = mc.learn.clone();
    }
    calibration::calibrate(after, &mut classes);
    Ok(Parameters {
        areas: after
            .areas
            .iter()
            .zip(&net.areas)
            .map(|(a, an)| AreaParameters {
                schedule: a.schedule,
                neuron: a.neuron.apply(&after.neuron),
                updating: an.updating,
            })
            .collect(),
        classes: classes.iter().map(ClassParameters::of).collect(),
    })
}

/// The JSON path of the first place two values differ.
fn first_difference(a: &Value, b: &Value, path: String) -> Option<String> {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            keys.into_iter().find_map(|k| {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                first_difference(
                    x.get(k).unwrap_or(&Value::Null),
                    y.get(k).unwrap_or(&Value::Null),
                    p,
                )
            })
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (u, v))| first_difference(u, v, format!("{path}[{i}]"))),
        _ if a == b => None,
        _ => Some(path),
    }
}
