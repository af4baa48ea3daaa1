//! The `thesis_calibration` experiment's report (`report.json`), key for
//! key; [`super::finish`] adds the verdict on the seed means.

use serde::Serialize;
use serde_json::Value;
use std::collections::BTreeMap;

/// The report of one seed (see the module documentation of [`super`]).
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub experiment: &'static str,
    pub thesis: &'static str,
    pub seed: u64,
    pub estimated_calibration: f64,
    pub printed: Printed,
    pub scale_factor: f64,
    pub scale_factor_formula: &'static str,
    pub fan_in_scale_factor: f64,
    pub relative_error_figure_26: f64,
    pub relative_error_appendix_c: f64,
    pub closest_candidate: &'static str,
    pub reproducing_candidates: Vec<&'static str>,
    pub reproduced_on_assumed_setup: bool,
    pub tolerance: f64,
    pub mean_fan_in: f64,
    /// Per candidate formula, by name.
    pub candidates: BTreeMap<String, Candidate>,
    /// The best formula under other choices of the set-up, by name.
    pub assumption_sensitivity: BTreeMap<String, Sensitivity>,
    pub mean_retinal_links: f64,
    pub retinal_links_at_vc44: usize,
    pub thesis_vc44: ThesisVc44,
    pub figures: Vec<String>,
}

/// The scale factors the thesis prints.
#[derive(Clone, Debug, Serialize)]
pub struct Printed {
    pub figure_26: f64,
    pub appendix_c: f64,
}

/// One candidate formula.
#[derive(Clone, Debug, Serialize)]
pub struct Candidate {
    pub formula: &'static str,
    pub value: f64,
    pub relative_error_figure_26: f64,
    pub relative_error_appendix_c: f64,
    pub within_5_percent_of_both: bool,
    pub implied_fan_in_figure_26: Option<f64>,
    pub implied_fan_in_appendix_c: Option<f64>,
    pub consistent_with_vc44_retinal_sum: Option<bool>,
}

/// The best formula on a variant of the set-up.
#[derive(Clone, Debug, Serialize)]
pub struct Sensitivity {
    pub value: f64,
    pub mean_fan_in: f64,
    pub relative_error_figure_26: f64,
    pub relative_error_appendix_c: f64,
}

/// What the thesis prints of node Vc-4x4.
#[derive(Clone, Debug, Serialize)]
pub struct ThesisVc44 {
    pub retinal_links: usize,
    pub retinal_weight_sum: f64,
    pub note: &'static str,
}

/// The first seed's verdict, kept when the verdict is taken on the means.
#[derive(Clone, Debug, Serialize)]
pub struct FirstSeedVerdict {
    pub reproducing_candidates: Option<Value>,
    pub closest_candidate: Option<Value>,
}

/// A candidate's mean over the seeds against the printed values.
#[derive(Clone, Debug, Serialize)]
pub struct OnMean {
    pub mean: f64,
    pub relative_error_figure_26: f64,
    pub relative_error_appendix_c: f64,
}
