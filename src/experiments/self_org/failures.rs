//! Figure 43: the thesis' two common failure cases, regenerated from two
//! documented failing configurations (`failures` in
//! `assets/experiments/self_org.json`): each is the shipped configuration
//! with a few keys changed, run with the same seed and protocol.

use super::{mean_peak, peak_over_half_of, Config, Outcome};
use crate::experiments::ExperimentError;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// One failing configuration: the changes to the experiment's
/// configuration that make it fail the thesis' way.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FailureCase {
    /// `[a-z_]+`: the key of its block in the report.
    pub name: String,
    /// What the thesis calls this failure.
    pub what: String,
    /// `path -> value`, each path `/`-separated keys and list indices into
    /// the configuration (`model/links/1/classes/0/priority`).
    pub set: Map<String, Value>,
}

/// Sets the value at a `/`-separated path of `v`: an object key is
/// created if missing, a list index must exist.
pub fn set_path(v: &mut Value, path: &str, x: Value) -> Result<(), ExperimentError> {
    let bad = |why: &str| ExperimentError::Failed(format!("self_org: path {path}: {why}"));
    let mut cur = v;
    for part in path.split('/') {
        cur = match cur {
            Value::Array(items) => {
                let i: usize = part.parse().map_err(|_| bad("not a list index"))?;
                items
                    .get_mut(i)
                    .ok_or_else(|| bad("list index out of range"))?
            }
            Value::Object(m) => m.entry(part.to_string()).or_insert(Value::Null),
            _ => {
                return Err(bad(
                    "runs into a value that is neither an object nor a list",
                ))
            }
        };
    }
    *cur = x;
    Ok(())
}

/// `cfg` with `changes` applied (and no failure cases of its own).
pub fn with_changes(cfg: &Config, changes: &Map<String, Value>) -> Result<Config, ExperimentError> {
    let mut v = serde_json::to_value(cfg).map_err(ExperimentError::failed)?;
    for (k, x) in changes {
        set_path(&mut v, k, x.clone())?;
    }
    let mut c: Config = serde_json::from_value(v)
        .map_err(|e| ExperimentError::Failed(format!("self_org: changed configuration: {e}")))?;
    c.failures.clear();
    Ok(c)
}

/// How many different nodes carry the peak output of the responses: 1 is a
/// bubble that does not move whatever the image.
pub fn distinct_peak_nodes(outputs: &[&[f32]]) -> usize {
    let mut nodes: Vec<usize> = outputs
        .iter()
        .filter_map(|o| {
            o.iter()
                .enumerate()
                .filter(|(_, v)| v.is_finite())
                .max_by(|a, b| a.1.total_cmp(b.1))
                .map(|(i, _)| i)
        })
        .collect();
    nodes.sort_unstable();
    nodes.dedup();
    nodes.len()
}

/// One failure case's numbers in the report.
#[derive(Clone, Debug, Serialize)]
pub struct FailureReport {
    pub what: String,
    pub set: Map<String, Value>,
    pub nn_accuracy: usize,
    pub peak_over_half: usize,
    pub mean_peak_output: f64,
    pub same_image_corr: f64,
    pub cross_image_corr: f64,
    pub bubbles_per_response: f64,
    /// Different nodes holding the peak output over the last tests.
    pub distinct_peak_nodes: usize,
    pub untrained_accuracy: usize,
}

impl FailureReport {
    pub fn of(case: &FailureCase, o: &Outcome) -> FailureReport {
        let last: Vec<&[f32]> = o.responses[1].iter().map(|r| &r.output[..]).collect();
        FailureReport {
            what: case.what.clone(),
            set: case.set.clone(),
            nn_accuracy: o.comparison.nn_accuracy,
            peak_over_half: peak_over_half_of(&o.responses[1]),
            mean_peak_output: mean_peak(&o.responses[1]),
            same_image_corr: o.comparison.same_image_corr,
            cross_image_corr: o.comparison.cross_image_corr,
            bubbles_per_response: o.bubbles_per_response,
            distinct_peak_nodes: distinct_peak_nodes(&last),
            untrained_accuracy: o.untrained.nn_accuracy,
        }
    }
}

/// Runs every failure case of `cfg` (same seed, same protocol).
pub fn run_failures(
    cfg: &Config,
    backend: crate::engine::Backend,
) -> Result<Vec<(FailureCase, Outcome)>, ExperimentError> {
    cfg.failures
        .iter()
        .map(|case| {
            let c = with_changes(cfg, &case.set)?;
            Ok((case.clone(), super::simulate(&c, backend)?))
        })
        .collect()
}
