//! The `tracing` experiment's report (`report.json`), key for key.

use serde::Serialize;

/// The report of one seed (see the module documentation of [`super`]).
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub experiment: &'static str,
    pub thesis: &'static str,
    pub seed: u64,
    pub cycles: u64,
    pub engine: String,
    pub main_condition: &'static str,
    pub feedback_gain: f64,
    pub feedback_gain_rule: &'static str,
    pub matched_drive: f64,
    pub matched_drive_rule: &'static str,
    pub feedback_share: f64,
    pub decay_share: f64,
    pub feedback_share_at_drive_1: f64,
    pub feedback_share_with_decay: f64,
    pub share_definitions: ShareDefinitions,
    pub trace_length: Option<f64>,
    pub trace_half_life: Option<u64>,
    pub trace_half_life_stats: Option<HalfLifeStats>,
    pub probes_not_halving: usize,
    pub decay_only_trace_length: Option<f64>,
    pub decay_only_half_life: Option<u64>,
    pub neither_trace_length: Option<f64>,
    pub neither_half_life: Option<u64>,
    pub both_trace_length: Option<f64>,
    pub both_half_life: Option<u64>,
    pub conditions: Conditions,
    pub feedback_gain_sweep: Vec<SweepEntry>,
    pub trace_half_life_definition: String,
    pub pure_decay_half_life: f64,
    pub arm: ArmSummary,
    pub frame_cycles: Vec<u64>,
    pub figures: Vec<String>,
    /// Every condition's stages (see [`crate::experiments::data`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub data: Option<crate::experiments::data::DataIndex>,
}

/// What the shares measure.
#[derive(Clone, Debug, Serialize)]
pub struct ShareDefinitions {
    pub feedback_share: &'static str,
    pub decay_share: &'static str,
    pub feedback_share_with_decay: &'static str,
    #[serde(rename = "L")]
    pub l: &'static str,
}

/// Median, quartiles, extremes and mean of the probes' half-lives.
#[derive(Clone, Debug, Serialize)]
pub struct HalfLifeStats {
    pub median: usize,
    pub quartiles: [usize; 2],
    pub min: usize,
    pub max: usize,
    pub mean: f64,
    pub probes: usize,
}

/// One condition's run.
#[derive(Clone, Debug, Serialize)]
pub struct ConditionSummary {
    pub visual_decay: f32,
    pub feedback_gain: f32,
    pub trace_length: Option<f64>,
    pub trace_half_life: Option<u64>,
    pub trace_half_life_stats: Option<HalfLifeStats>,
    pub probes: usize,
    pub probes_not_halving: usize,
    pub peak_activation: f64,
}

/// Every condition, by its key.
#[derive(Clone, Debug, Serialize)]
pub struct Conditions {
    pub feedback: ConditionSummary,
    pub decay_only: ConditionSummary,
    pub neither: ConditionSummary,
    pub both: ConditionSummary,
    pub feedback_at_drive_1: ConditionSummary,
    pub neither_at_drive_1: ConditionSummary,
}

/// One feedback gain of the sweep.
#[derive(Clone, Debug, Serialize)]
pub struct SweepEntry {
    pub feedback_gain: f32,
    pub trace_length: f64,
    pub trace_half_life: Option<u64>,
    pub probes: usize,
    pub probes_not_halving: usize,
    pub feedback_share: f64,
}

/// How joint 0 turned in the main run.
#[derive(Clone, Debug, Serialize)]
pub struct ArmSummary {
    pub joint0_speed_rad_per_cycle: f64,
    pub revolutions: f64,
    pub direction: &'static str,
}
