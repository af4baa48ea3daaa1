//! The thesis' experiments as one-command scenarios: each builds its
//! model(s), runs them, measures, draws its figures into the output
//! directory and returns a report that `nsp experiment` writes as
//! `DIR/report.json`.

use crate::engine::Backend;
use std::path::PathBuf;
use thiserror::Error;

pub mod bubbles;
pub mod metrics;
pub mod neurobot1;
pub mod neurobot2;
pub mod node;
pub mod self_org;
pub mod tracing;

/// What every experiment is told.
#[derive(Clone, Debug)]
pub struct ExperimentOptions {
    /// Output directory (created by the caller, empty or replaceable).
    pub out: PathBuf,
    pub backend: Backend,
    /// Fewer cycles/epochs for a quick look (tests use it).
    pub quick: bool,
    pub quiet: bool,
}

#[derive(Debug, Error)]
pub enum ExperimentError {
    #[error("unknown experiment \"{0}\" (experiments: {names})", names = NAMES.join(", "))]
    Unknown(String),
    #[error("{0}")]
    Failed(String),
}

impl ExperimentError {
    /// Wraps any error of the library as a failure of the experiment.
    pub fn failed(e: impl std::fmt::Display) -> Self {
        ExperimentError::Failed(e.to_string())
    }
}

/// Every experiment, by name.
pub const NAMES: &[&str] = &[
    "node",
    "bubbles",
    "tracing",
    "self_org",
    "neurobot1",
    "neurobot2",
];

/// Runs one experiment and returns its report (the JSON of `report.json`).
pub fn run(name: &str, opts: &ExperimentOptions) -> Result<serde_json::Value, ExperimentError> {
    match name {
        "node" => node::run(opts),
        "bubbles" => bubbles::run(opts),
        "tracing" => tracing::run(opts),
        "self_org" => self_org::run(opts),
        "neurobot1" => neurobot1::run(opts),
        "neurobot2" => neurobot2::run(opts),
        other => Err(ExperimentError::Unknown(other.to_string())),
    }
}
