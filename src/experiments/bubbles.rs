//! The `bubbles` experiment.

use super::{ExperimentError, ExperimentOptions};

pub fn run(_opts: &ExperimentOptions) -> Result<serde_json::Value, ExperimentError> {
    Err(ExperimentError::Failed(
        "the bubbles experiment is not implemented yet".into(),
    ))
}
