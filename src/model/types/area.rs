//! Areas: kind, size, subnodes, calibration.

use super::*;

/// What drives an area.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AreaKind {
    /// Output set by the world (retina, oscillator) or clamped by the caller.
    Input,
    /// Updated by the activation equations.
    Cortical,
    /// Cortical, and read by the arm.
    Sender,
}

/// A pseudo-brain area: a `width x height` sheet of nodes.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Area {
    pub name: String,
    /// `[width, height]` in nodes.
    pub size: [u32; 2],
    #[serde(default = "d_kind")]
    pub kind: AreaKind,
    /// The sa-cycle: when the area's neural update runs.
    #[serde(default)]
    pub schedule: Schedule,
    #[serde(default)]
    pub calibration: Calibration,
    #[serde(default)]
    pub neuron: NeuronOverrides,
    /// The node's subnodes (equations.md section 10); absent when none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub subnodes: Vec<Subnode>,
    /// eps of sleeping nodes (equations.md section 12); `None` = off.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stable_difference: Option<f32>,
}

/// What a subnode feeds in the main node (equations.md section 10).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SubnodeTarget {
    /// Adds `g_m u_m,i` to A_i.
    NetInput,
    /// Adds `g_m u_m,i` to I_i (the shunting gate).
    Inhibition,
}

/// One subnode of an area's nodes: a leaky sum of the classes naming it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Subnode {
    pub name: String,
    /// g_m.
    #[serde(default = "one_f")]
    pub gain: f32,
    /// omega_m, in [0, 1].
    #[serde(default)]
    pub decay: f32,
    #[serde(default = "d_target")]
    pub target: SubnodeTarget,
}

fn d_target() -> SubnodeTarget {
    SubnodeTarget::NetInput
}

fn d_kind() -> AreaKind {
    AreaKind::Cortical
}

impl Area {
    pub fn width(&self) -> usize {
        self.size[0] as usize
    }
    pub fn height(&self) -> usize {
        self.size[1] as usize
    }
    pub fn nodes(&self) -> usize {
        self.width() * self.height()
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CalibrationMode {
    /// `g_k = calibration / F_a,sign` from the fan-in measured after growth.
    FanIn,
    /// `g_k` = the class' own `gain`.
    Manual,
    /// `g_k = 1 / (calibration * U_a,sign)`, `U` the mean total initial
    /// weight of that sign into a node: the reconstruction of the thesis'
    /// EXCITATORY-SCALE-FACTOR (equations.md "Calibration mode thesis").
    Thesis,
    /// The `thesis` factors at the start, then adjusted on the
    /// calibration's schedule toward a target mean output (equations.md
    /// section 14, [`crate::homeostasis`]).
    Homeostatic,
}

/// How the scale factors w_k of the classes into this area are set.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    #[serde(default = "d_cal_mode")]
    pub mode: CalibrationMode,
    /// calibration_a: target mean excitatory drive (thesis estimated-calibration).
    #[serde(default = "one_f")]
    pub excitatory: f32,
    /// inhibitory_calibration_a: target mean inhibitory drive.
    #[serde(default = "one_f")]
    pub inhibitory: f32,
    /// m*: the target mean output (mode `homeostatic` only).
    // The homeostatic keys are left out of written models at their
    // defaults, so models of the other modes read as before.
    #[serde(
        default = "d_homeostasis_target",
        skip_serializing_if = "is_d_homeostasis_target"
    )]
    pub target: f32,
    /// eta: log-change of the scales per unit relative error.
    #[serde(
        default = "d_homeostasis_rate",
        skip_serializing_if = "is_d_homeostasis_rate"
    )]
    pub rate: f32,
    /// r_max: the clip of the relative error.
    #[serde(default = "d_max_error", skip_serializing_if = "is_d_max_error")]
    pub max_error: f32,
    /// The cycles after which the area adjusts its scales.
    #[serde(
        default = "d_homeostasis_schedule",
        skip_serializing_if = "is_d_homeostasis_schedule"
    )]
    pub schedule: Schedule,
}

fn d_homeostasis_target() -> f32 {
    0.25
}
fn d_homeostasis_rate() -> f32 {
    0.1
}
fn d_max_error() -> f32 {
    5.0
}
fn d_homeostasis_schedule() -> Schedule {
    Schedule::new(0, 10, None)
}
fn is_d_homeostasis_target(x: &f32) -> bool {
    x.to_bits() == d_homeostasis_target().to_bits()
}
fn is_d_homeostasis_rate(x: &f32) -> bool {
    x.to_bits() == d_homeostasis_rate().to_bits()
}
fn is_d_max_error(x: &f32) -> bool {
    x.to_bits() == d_max_error().to_bits()
}
fn is_d_homeostasis_schedule(s: &Schedule) -> bool {
    *s == d_homeostasis_schedule()
}

fn d_cal_mode() -> CalibrationMode {
    CalibrationMode::FanIn
}
impl Default for Calibration {
    fn default() -> Self {
        Calibration {
            mode: CalibrationMode::FanIn,
            excitatory: 1.0,
            inhibitory: 1.0,
            target: d_homeostasis_target(),
            rate: d_homeostasis_rate(),
            max_error: d_max_error(),
            schedule: d_homeostasis_schedule(),
        }
    }
}
