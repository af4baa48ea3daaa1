//! `DIR/manifest.json`: what a run was and how it ended, typed. `nsp run`
//! writes it (with `status: running` when it starts, and again when it
//! ends); `nsp render weights` reads it for sheet shapes; any model input
//! accepts it (its `model` is the resolved model).

use crate::engine::Backend;
use crate::model::Model;
use crate::schedule::Schedule;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// How a run stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    Running,
    Completed,
    Interrupted,
    Failed,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    pub growth_s: f64,
    pub simulate_s: f64,
    pub cycles: u64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClassSummary {
    pub name: String,
    pub synapses: usize,
    pub scale: f32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NetworkSummary {
    pub nodes: usize,
    pub synapses: usize,
    pub learning_synapses: usize,
    pub memory_estimate_bytes: usize,
    pub classes: Vec<ClassSummary>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Recorded {
    pub frames: u64,
    pub schedule: Schedule,
    /// `AREA.STAGE` names.
    pub items: Vec<String>,
}

/// The manifest of a run (formats.md): the keys users' scripts read.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Manifest {
    pub nsp_version: String,
    /// Manifests of nsp before 0.1's reliability work were written only
    /// when a run completed and lack the next three keys.
    #[serde(default = "completed")]
    pub status: Status,
    #[serde(default)]
    pub interrupted: bool,
    /// The resolved model (every default filled in).
    pub model: Model,
    pub seed: u64,
    pub backend: Backend,
    pub engine: String,
    pub adapter: String,
    pub start_cycle: u64,
    /// Cycles run.
    pub cycles: u64,
    /// Cycles the run was asked for.
    #[serde(default)]
    pub cycles_planned: u64,
    /// The checkpoint a resumed run continued (absolute path).
    pub resumed_from: Option<String>,
    pub timing: Timing,
    pub wall_s: f64,
    pub network: NetworkSummary,
    /// Environment frames drawn.
    pub frames: usize,
    pub recorded: Recorded,
    /// An interrupted run: the signal, the last cycle run and the
    /// checkpoint to continue from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub signal: Option<i32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last_cycle: Option<u64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resume_from: Option<String>,
    /// A failed run's error.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// With `--weights-every`: the weights saved during the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights_over_time: Option<WeightsOverTime>,
    /// Per area with `stable_difference` (equations.md section 12): the
    /// fraction of its nodes recomputed per cycle, summed up; the cycles
    /// are in `awake_fraction.npy`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub awake_fraction: Option<std::collections::BTreeMap<String, AwakeFraction>>,
    /// Structural plasticity (equations.md section 13): per plastic class
    /// `LINK.CLASS`, `[cycle, links]` after each event of the run (a
    /// resumed run starts with the events before its checkpoint).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub link_counts: Option<std::collections::BTreeMap<String, Vec<[u64; 2]>>>,
}

/// One sleeping area's awake fraction over a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AwakeFraction {
    pub mean: f64,
    pub min: f64,
    pub max: f64,
    /// The `.npy` (`[cycles, areas]`) and this area's column in it.
    pub file: String,
    pub column: usize,
}

/// The weights `nsp run --weights-every N` saved: `links/cycle_C/LINK.CLASS.npz`
/// for every listed cycle `C` (the cycles run before it was taken) and
/// class, beside `links/initial` (cycle `start_cycle`) and `links/final`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WeightsOverTime {
    pub every: u64,
    /// `LINK.CLASS` of the classes that learn (only those are saved).
    pub classes: Vec<String>,
    /// Ascending; each one's folder was complete when it was listed.
    pub cycles: Vec<u64>,
}

impl WeightsOverTime {
    /// The folder below `DIR/links` of the weights saved before cycle
    /// `cycle` in a run that ends at `end` (named like checkpoints, so
    /// they sort).
    pub fn dir_name(cycle: u64, end: u64) -> String {
        super::checkpoint::dir_name(cycle, end)
    }
}

fn completed() -> Status {
    Status::Completed
}

/// A manifest that cannot be read.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {message}")]
pub struct ManifestError {
    pub path: String,
    pub message: String,
}

/// The largest manifest read (a manifest is a few KB; something huge in
/// its place is not one).
pub const MAX_BYTES: u64 = 64 << 20;

impl Manifest {
    /// The manifest as JSON text, its f32 numbers in their shortest form.
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        // Through a value parsed from compact text, so that 0.1f32 is
        // written 0.1 and not 0.10000000149011612.
        let v: serde_json::Value = serde_json::from_str(&serde_json::to_string(self)?)?;
        serde_json::to_string_pretty(&v)
    }

    /// Reads `path` (a `manifest.json`).
    pub fn read(path: &Path) -> Result<Manifest, ManifestError> {
        let err = |message: String| ManifestError {
            path: path.display().to_string(),
            message,
        };
        let meta = std::fs::metadata(path).map_err(|e| err(e.to_string()))?;
        if !meta.is_file() || meta.len() > MAX_BYTES {
            return Err(err(
                "not a manifest (not a regular file of at most 64 MiB)".into()
            ));
        }
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        serde_json::from_str(&text).map_err(|e| err(format!("not an nsp manifest: {e}")))
    }
}
