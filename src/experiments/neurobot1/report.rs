//! The `neurobot1` experiment's report (`report.json`), key for key.

use super::{Config, DIM};
use serde::Serialize;

/// The report of one seed (see the module documentation of [`super`]).
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub experiment: &'static str,
    pub thesis: &'static str,
    pub config: Config,
    pub iterations: usize,
    pub quantization_error: f64,
    pub topographic_error: f64,
    pub topographic_error_4: f64,
    pub training_streams: TrainingStreams,
    pub image_space_flipped_cells: f64,
    pub config_space_flipped_cells: f64,
    pub normalisation_ranges: [[f64; 2]; DIM],
    /// `(iteration, quantization error)` during training.
    pub learning_curve: Vec<(f64, f64)>,
    pub criteria: Criteria,
    pub files: Files,
    pub figures: Vec<String>,
}

/// The errors of the same training from five random streams.
#[derive(Clone, Debug, Serialize)]
pub struct TrainingStreams {
    pub quantization_error: Spread,
    pub topographic_error: Spread,
}

/// Values with their mean and population standard deviation.
#[derive(Clone, Debug, Serialize)]
pub struct Spread {
    pub values: Vec<f64>,
    pub mean: f64,
    pub sd: f64,
}

/// The thesis' criterion.
#[derive(Clone, Debug, Serialize)]
pub struct Criteria {
    #[serde(rename = "topographic_error_at_most_0.05")]
    pub topographic_error_at_most_0_05: bool,
}

/// The data files written next to the report.
#[derive(Clone, Debug, Serialize)]
pub struct Files {
    pub data: &'static str,
    pub data_raw: &'static str,
    pub weights: &'static str,
    pub minisom_script: &'static str,
}
