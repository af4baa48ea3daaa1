//! The `node` experiment's report (`report.json`), key for key.

use serde::Serialize;
use std::collections::BTreeMap;

/// The report of one seed (see the module documentation of
/// [`super`]).
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub experiment: &'static str,
    pub thesis: &'static str,
    pub ramp: Ramp,
    pub link: Link,
    /// The model's neuron parameters as written in the model file.
    pub neuron: serde_json::Value,
    /// Per engine (`cpu`, `gpu`, `selected`): how it matched the
    /// stand-alone node on the ramp.
    pub engines: BTreeMap<String, EngineCheck>,
    pub engines_ran: Vec<String>,
    pub max_abs_diff: f64,
    pub oscillation_onset: Option<f64>,
    pub oscillation_onset_predicted: f64,
    pub oscillation_definition: String,
    pub oscillation_sweep_monotone: bool,
    pub oscillation_above_onset: AboveOnset,
    pub characterisation: CharacterisationReport,
    pub figures: Vec<String>,
}

/// Figure 40's input ramp.
#[derive(Clone, Debug, Serialize)]
pub struct Ramp {
    pub cycles: usize,
    pub input: [f32; 2],
}

/// The node's one link.
#[derive(Clone, Debug, Serialize)]
pub struct Link {
    pub weight: f32,
    pub scale: f32,
    pub threshold: f32,
}

/// The largest absolute differences per stage.
#[derive(Clone, Debug, Serialize)]
pub struct StageDiffs {
    pub net_input: f64,
    pub activation: f64,
    pub output: f64,
    pub depression: f64,
}

/// One engine on the ramp: `ran` with its device and differences, or not
/// with why.
#[derive(Clone, Debug, Serialize)]
pub struct EngineCheck {
    pub ran: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub device: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_abs_diff: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub by_stage: Option<StageDiffs>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub why: Option<String>,
}

impl EngineCheck {
    pub fn ran(
        device: String,
        note: Option<String>,
        max_abs_diff: f64,
        by_stage: StageDiffs,
    ) -> Self {
        EngineCheck {
            ran: true,
            device: Some(device),
            note,
            max_abs_diff: Some(max_abs_diff),
            by_stage: Some(by_stage),
            why: None,
        }
    }

    pub fn skipped(why: String) -> Self {
        EngineCheck {
            ran: false,
            device: None,
            note: None,
            max_abs_diff: None,
            by_stage: None,
            why: Some(why),
        }
    }
}

/// The node held a little above its oscillation onset.
#[derive(Clone, Debug, Serialize)]
pub struct AboveOnset {
    pub input: Option<f64>,
    pub period: Option<usize>,
    pub peak_to_peak: Option<f64>,
}

/// Figure 23's row of nodes.
#[derive(Clone, Debug, Serialize)]
pub struct CharacterisationReport {
    pub levels: usize,
    pub cycles: usize,
    pub input: [f32; 2],
    pub engine: String,
    pub max_abs_diff_vs_standalone: f64,
}
