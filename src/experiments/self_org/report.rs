//! The `self_org` experiment's report (`report.json`), key for key.

use super::{Comparison, Protocol};
use serde::Serialize;

/// The report of one seed (see the module documentation of [`super`]).
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub experiment: &'static str,
    pub thesis: &'static str,
    pub engine: String,
    pub protocol: Protocol,
    pub cycles: u64,
    pub compare_epoch_sets: [u32; 2],
    pub same_image_corr: f64,
    pub cross_image_corr: f64,
    pub corr_gap: f64,
    pub nn_accuracy: usize,
    pub shuffled_accuracy: usize,
    pub feedforward_removed_accuracy: usize,
    pub peak_over_half: usize,
    pub untrained_accuracy: usize,
    pub feedforward_only_accuracy: usize,
    pub nn_accuracy_fraction: f64,
    pub shuffled_accuracy_fraction: f64,
    pub feedforward_removed_accuracy_fraction: f64,
    pub peak_over_half_fraction: f64,
    pub peak_over_half_first: usize,
    pub mean_peak_output: f64,
    pub controls: Controls,
    pub peak_over_half_definition: String,
    pub images: usize,
    pub nearest: Vec<usize>,
    pub nn_margins: Vec<f64>,
    pub nn_margin_min: f64,
    pub bubbles_per_response: f64,
    pub responses_with_active_node: usize,
    pub responses: usize,
    pub untrained: Correlations,
    pub final_weights: FinalWeights,
    pub criteria: Criteria,
    pub figures: Vec<String>,
    /// The arrays the marks are computed from (see [`crate::experiments::data`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub data: Option<crate::experiments::data::DataIndex>,
    /// Figure 43's failure cases by name (the same seed and protocol).
    pub failures: std::collections::BTreeMap<String, super::FailureReport>,
}

/// The controls: the same tests with something taken away.
#[derive(Clone, Debug, Serialize)]
pub struct Controls {
    pub shuffled: Control,
    pub feedforward_removed: Control,
    pub feedforward_only: Control,
}

/// One control's comparison.
#[derive(Clone, Debug, Serialize)]
pub struct Control {
    pub what: &'static str,
    pub nn_accuracy: usize,
    pub same_image_corr: f64,
    pub cross_image_corr: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peak_over_half: Option<usize>,
}

impl Control {
    pub fn new(what: &'static str, c: &Comparison) -> Self {
        Control {
            what,
            nn_accuracy: c.nn_accuracy,
            same_image_corr: c.same_image_corr,
            cross_image_corr: c.cross_image_corr,
            peak_over_half: None,
        }
    }
}

/// A comparison's correlations and accuracy.
#[derive(Clone, Debug, Serialize)]
pub struct Correlations {
    pub same_image_corr: f64,
    pub cross_image_corr: f64,
    pub nn_accuracy: usize,
}

/// The retina->cortex weights after the last epoch-set.
#[derive(Clone, Debug, Serialize)]
pub struct FinalWeights {
    pub mean: f64,
    #[serde(rename = "below_0.05")]
    pub below_0_05: f64,
    #[serde(rename = "above_0.95")]
    pub above_0_95: f64,
}

/// The thesis' criteria on the first seed.
#[derive(Clone, Debug, Serialize)]
pub struct Criteria {
    pub nn_accuracy_at_least_14: bool,
    #[serde(rename = "corr_gap_at_least_0.2")]
    pub corr_gap_at_least_0_2: bool,
    pub shuffled_accuracy_at_most_8: bool,
    pub feedforward_removed_accuracy_at_least_12: bool,
    pub peak_over_half_at_least_14: bool,
}
