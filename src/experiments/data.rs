//! Measurement data: the arrays an experiment's marks are computed from,
//! written as `.npy` beside its report so that its issue marks can be
//! recomputed without nsp (docs/experiments.md, "Measurement data", lists
//! those it cannot; `examples/recompute_marks.py` does it with NumPy alone).
//!
//! [`super::run`] gives each seed its own folder, `OUT/data/seed_S/`, and
//! the report lists the first seed's files under `data` (every seed's
//! folder holds the same names). An experiment called directly, with
//! [`ExperimentOptions::data`] unset, writes nothing.

use super::{ExperimentError, ExperimentOptions};
use crate::record::npy::{self, NpyElement};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Every name an experiment's data may have: `--force` removes only these
/// (a user's own `.npy` in a seed folder stays), and the writer refuses
/// any other, so the list cannot fall behind.
pub fn is_data_file(name: &str) -> bool {
    const NAMES: &[&str] = &[
        // self_org
        "images",
        "net_input",
        "feedforward",
        "output",
        "shuffled_net_input",
        "weights",
        "shuffled_weights",
        "test_weights",
        "scale",
        "row_ptr",
        "columns",
        "threshold",
        // bubbles
        "onset_runs",
        "onset_outputs",
        "lattice",
        "probabilistic",
        "kohonen",
        // tracing
        "retina",
        // neurobot2
        "area_means",
        "calibration_area_means",
    ];
    const CONDITIONS: &[&str] = &[
        "feedback_at_drive_1_",
        "neither_at_drive_1_",
        "feedback_",
        "decay_only_",
        "neither_",
        "both_",
    ];
    const ARM: &[&str] = &[
        "cycles",
        "sender",
        "angles",
        "readout_visual",
        "readout_shuffled_order",
        "readout_start",
        "r2vc_weights",
        "windows",
        "period",
    ];
    let Some(stem) = name.strip_suffix(".npy") else {
        return false;
    };
    let condition = CONDITIONS.iter().any(|c| {
        stem.strip_prefix(c)
            .is_some_and(|s| s == "retina" || s == "activation")
    });
    let arm = ["", "no_learning_", "built_in_rule_"]
        .iter()
        .any(|p| stem.strip_prefix(p).is_some_and(|s| ARM.contains(&s)));
    NAMES.contains(&stem) || condition || arm
}

/// The folder of one seed's data below the output directory.
pub fn seed_folder(seed: u64) -> String {
    format!("data/seed_{seed}")
}

/// `data` in report.json: where one seed's arrays are and what each holds.
#[derive(Clone, Debug, Default, Serialize, PartialEq)]
pub struct DataIndex {
    /// The folder, relative to the output directory (`data/seed_S`).
    pub dir: String,
    /// File name -> its shape, element type and meaning.
    pub files: BTreeMap<String, String>,
}

/// Writes one seed's arrays (see the module documentation).
pub struct MeasurementData {
    dir: Option<PathBuf>,
    index: DataIndex,
}

impl MeasurementData {
    /// The writer for the seed of `opts`: inert when `opts.data` is unset.
    pub fn new(opts: &ExperimentOptions) -> Self {
        let rel = opts.seed.map(seed_folder).unwrap_or_else(|| "data".into());
        MeasurementData {
            dir: opts.data.clone(),
            index: DataIndex {
                dir: rel,
                files: BTreeMap::new(),
            },
        }
    }

    /// Whether anything will be written (callers skip gathering otherwise).
    pub fn enabled(&self) -> bool {
        self.dir.is_some()
    }

    /// Writes `name` (row-major `shape`, whole: temp file and rename) and
    /// records `what` it holds.
    pub fn array<T: NpyElement>(
        &mut self,
        name: &str,
        shape: &[usize],
        values: &[T],
        what: &str,
    ) -> Result<(), ExperimentError> {
        let Some(dir) = &self.dir else {
            return Ok(());
        };
        if !is_data_file(name) {
            return Err(ExperimentError::Failed(format!(
                "measurement data {name}: not a name data::is_data_file knows (add it there)"
            )));
        }
        std::fs::create_dir_all(dir)
            .map_err(|e| ExperimentError::Failed(format!("{}: {e}", dir.display())))?;
        npy::write_npy(&dir.join(name), shape, values)
            .map_err(|e| ExperimentError::Failed(format!("{}: {e}", dir.join(name).display())))?;
        let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
        self.index.files.insert(
            name.to_string(),
            format!("{} [{}]: {what}", T::DESCR, dims.join(", ")),
        );
        Ok(())
    }

    /// Rows of equal length as one `[rows, len]` array.
    pub fn rows<T: NpyElement + Copy>(
        &mut self,
        name: &str,
        rows: &[Vec<T>],
        what: &str,
    ) -> Result<(), ExperimentError> {
        if !self.enabled() {
            return Ok(());
        }
        let len = rows.first().map_or(0, Vec::len);
        if rows.iter().any(|r| r.len() != len) {
            return Err(ExperimentError::Failed(format!(
                "measurement data {name}: rows of unequal length"
            )));
        }
        let flat: Vec<T> = rows.iter().flatten().copied().collect();
        self.array(name, &[rows.len(), len], &flat, what)
    }

    /// The index for the report; `None` when nothing was written.
    pub fn finish(self) -> Option<DataIndex> {
        (self.dir.is_some() && !self.index.files.is_empty()).then_some(self.index)
    }
}
