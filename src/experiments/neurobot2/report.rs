//! The `neurobot2` experiment's report (`report.json`), key for key.

use serde::Serialize;
use std::collections::BTreeMap;

/// The report of one seed (see the module documentation of [`super`]).
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub experiment: &'static str,
    pub model: &'static str,
    pub engine: String,
    pub cycles: u64,
    pub saturated_above: f32,
    pub dead_below: f32,
    /// Per area, by name.
    pub areas: BTreeMap<String, AreaReport>,
    /// The model's areas in its order: the rows of `area_means.npy` (and
    /// the area axis of `calibration_area_means.npy`), for scripts that
    /// read the data by area.
    pub area_order: Vec<String>,
    pub fraction_saturated: f64,
    pub fraction_dead: f64,
    pub second_half: Fractions,
    pub joints: Vec<JointReport>,
    /// Each joint's coverage, in joint order.
    pub coverage: Vec<f64>,
    pub arm: ArmReport,
    /// The controls of the learning run, as top-level keys
    /// (see [`super::controls`]).
    #[serde(flatten)]
    pub controls: super::controls::Controls,
    /// The same controls without any learning.
    pub no_learning: super::controls::Controls,
    /// The controls of the built-in rule and scene (what issue 12
    /// measured), for comparison.
    pub built_in_rule: super::controls::Controls,
    /// With `--calibration homeostatic`: the self-calibration study, as
    /// top-level keys (see [`super::homeostatic`]).
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub homeostatic: Option<super::homeostatic::Study>,
    pub figures: Vec<String>,
    /// The arrays the marks are computed from (see [`crate::experiments::data`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub data: Option<crate::experiments::data::DataIndex>,
}

/// One area's mean output over time.
#[derive(Clone, Debug, Serialize)]
pub struct AreaReport {
    pub neural: bool,
    pub mean: f64,
    pub sd_over_time: f64,
    pub min_mean: f64,
    pub max_mean: f64,
    pub mean_spatial_spread: f64,
    pub second_half: MeanSd,
    pub fraction_saturated: f64,
    pub fraction_dead: f64,
}

/// Mean and standard deviation over time.
#[derive(Clone, Debug, Serialize)]
pub struct MeanSd {
    pub mean: f64,
    pub sd_over_time: f64,
}

/// The fractions of cycles with a saturated or a dead neural area.
#[derive(Clone, Debug, Serialize)]
pub struct Fractions {
    pub fraction_saturated: f64,
    pub fraction_dead: f64,
}

/// One joint's babbling.
#[derive(Clone, Debug, Serialize)]
pub struct JointReport {
    pub joint: usize,
    pub limits: [f64; 2],
    pub min: f64,
    pub max: f64,
    pub coverage: f64,
    pub limit_stops: u64,
}

/// The arm's moves over the run.
#[derive(Clone, Debug, Serialize)]
pub struct ArmReport {
    pub moves: u64,
    pub refused: u64,
    pub refused_self_contact: u64,
    pub refused_object: u64,
    pub limit_stops: u64,
}
