//! The `bubbles` experiment's report (`report.json`), key for key.

use serde::Serialize;

/// The report of one seed (see the module documentation of [`super`]).
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub experiment: &'static str,
    pub thesis: &'static str,
    /// The uniform sheet (see [`super::uniform`]): the marks.
    pub onset_predicted: Option<f64>,
    pub onset_measured: Option<f64>,
    pub onset_relative_error: Option<f64>,
    pub spacing: Option<f64>,
    pub spacing_hex_predicted: Option<f64>,
    pub spacing_hex_relative_error: Option<f64>,
    pub psi6: Option<f64>,
    pub stationary_drift_per_100: Option<f64>,
    pub probabilistic_cv: Option<f64>,
    /// 1 when this seed's probabilistic lattice has cv <= 0.3 (of at least
    /// seven bubbles); the merged report counts the seeds.
    pub probabilistic_seeds_ok: usize,
    /// Bubbles of the Kohonen-style network simulated by the engine.
    pub kohonen_bubbles: usize,
    /// The drifting disc (Figures 1 and 2), below.
    pub sheet: [usize; 2],
    pub cycles: u64,
    pub measured_at_cycle: u64,
    pub growth: &'static str,
    pub engine: String,
    pub bubbles: usize,
    pub disc_spacing: Option<f64>,
    pub spacing_cv: Option<f64>,
    pub predicted_spacing: f64,
    pub k_star: f64,
    pub spacing_relative_error: Option<f64>,
    /// The Kohonen abstraction of the disc run (one Gaussian drawn at the
    /// winner: one bubble by construction).
    pub kohonen_abstraction_bubbles: usize,
    pub weighted: ModeSummary,
    pub probabilistic: ModeSummary,
    pub kernel: KernelReport,
    pub drift: Drift,
    pub history: Vec<HistoryEntry>,
    pub targets: Targets,
    pub uniform: super::UniformReport,
    pub figures: Vec<String>,
}

/// One growth mode's sheet at the last sample.
#[derive(Clone, Debug, Serialize)]
pub struct ModeSummary {
    pub bubbles: usize,
    pub spacing: Option<f64>,
    pub spacing_cv: Option<f64>,
    pub predicted_spacing: f64,
    pub bubble_sizes: Vec<usize>,
    pub centroids: Vec<[f64; 2]>,
    pub engine: String,
    pub links: usize,
}

/// The mean lateral kernel measured from the grown links.
#[derive(Clone, Debug, Serialize)]
pub struct KernelReport {
    pub radius: usize,
    pub sinks_averaged: usize,
    pub sum: f64,
    pub centre_row: Vec<f64>,
}

/// How far the bubble lattice moved while the input moved.
#[derive(Clone, Debug, Serialize)]
pub struct Drift {
    pub cycles: u64,
    pub input_shift_nodes: [f64; 2],
    pub lattice_shift_nodes: [f64; 2],
    pub ratio_x: Option<f64>,
    pub matched_fraction: f64,
    pub max_step_nodes: f64,
    pub every_cycles: u64,
}

/// Bubble count and spacing at one tracked sample.
#[derive(Clone, Debug, Serialize)]
pub struct HistoryEntry {
    pub cycle: u64,
    pub bubbles: usize,
    pub spacing: Option<f64>,
    pub spacing_cv: Option<f64>,
}

/// The thesis' criteria.
#[derive(Clone, Debug, Serialize)]
pub struct Targets {
    pub bubbles_at_least_3: bool,
    #[serde(rename = "spacing_cv_at_most_0.3")]
    pub spacing_cv_at_most_0_3: bool,
    pub spacing_within_25_percent_of_predicted: bool,
    pub kohonen_bubbles_is_1: bool,
    pub onset_within_10_percent: bool,
    pub spacing_within_5_percent_of_hexagonal: bool,
    #[serde(rename = "psi6_at_least_0.8")]
    pub psi6_at_least_0_8: bool,
    #[serde(rename = "drift_at_most_0.1_per_100")]
    pub drift_at_most_0_1_per_100: bool,
    #[serde(rename = "probabilistic_cv_at_most_0.3")]
    pub probabilistic_cv_at_most_0_3: bool,
    pub kohonen_network_bubbles_is_1: bool,
}
