//! Serde types of a model file. Every field carries its default here, so the
//! resolved model written to `manifest.json` shows every value that was used.
//! Symbols refer to `docs/equations.md`.

use crate::schedule::Schedule;
use serde::{Deserialize, Serialize};

/// A whole model: areas, gross-links, world, recording and drawing.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Model {
    #[serde(default = "default_name")]
    pub name: String,
    /// Seed of growth (link placement, initial weights) and of node noise.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Cycles `nsp run` simulates unless `--cycles` says otherwise.
    #[serde(default = "default_cycles")]
    pub cycles: u64,
    /// Neuron parameters shared by every area unless an area overrides them.
    #[serde(default)]
    pub neuron: NeuronParams,
    pub areas: Vec<Area>,
    #[serde(default)]
    pub links: Vec<GrossLink>,
    #[serde(default)]
    pub world: World,
    #[serde(default)]
    pub record: Record,
    #[serde(default)]
    pub draw: Draw,
    /// Node outputs held at a value (equations.md section 9); absent from
    /// a resolved model that has none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub clamps: Vec<ModelClamp>,
}

/// One clamp of a model (equations.md section 9): the nodes of `area` in
/// `rect` or `nodes` have output `value` after every cycle `schedule`
/// fires on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelClamp {
    pub area: String,
    /// `[x0, y0, x1, y1]`: the nodes with `x0 <= x <= x1`, `y0 <= y <= y1`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rect: Option<[u32; 4]>,
    /// `[[x, y], ...]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nodes: Option<Vec<[u32; 2]>>,
    pub value: f32,
    #[serde(default)]
    pub schedule: Schedule,
}

impl ModelClamp {
    /// The node indices (`y * width + x`) it holds in an area `width`
    /// wide, in the order given (a rectangle row by row).
    pub fn node_indices(&self, width: usize) -> Vec<usize> {
        let at = |x: u32, y: u32| y as usize * width + x as usize;
        match (&self.rect, &self.nodes) {
            (Some([x0, y0, x1, y1]), _) => (*y0..=*y1)
                .flat_map(|y| (*x0..=*x1).map(move |x| at(x, y)))
                .collect(),
            (None, Some(nodes)) => nodes.iter().map(|&[x, y]| at(x, y)).collect(),
            (None, None) => Vec::new(),
        }
    }
}

fn default_name() -> String {
    "model".into()
}
fn default_seed() -> u64 {
    1991
}
fn default_cycles() -> u64 {
    400
}

/// The neuron parameters, once: this list makes [`NeuronParams`] (with its
/// defaults), the per-area [`NeuronOverrides`] and their `apply` and `full`.
/// A new parameter is one line here (plus its row in the docs' neuron table,
/// which `tests/docs_tables.rs` holds to these defaults, its use in
/// `equations.rs` and the GPU record, `engine/gpu/params.rs`). The one
/// parameter whose override is not "this value or the model's" is g_ref,
/// whose own default (`None`, meaning theta_D) is written by hand below.
macro_rules! neuron_parameters {
    ($($(#[doc = $doc:literal])* $name:ident: $ty:ty = $default:expr,)*) => {
        /// Parameters of the activation equations (equations.md section 3).
        /// A missing field takes its default ([`NeuronParams::default`]).
        #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct NeuronParams {
            $($(#[doc = $doc])* pub $name: $ty,)*
            /// g_ref: gain phi_D during refractoriness; `null` means theta_D (thesis).
            pub refractory_gain: Option<f32>,
        }

        impl Default for NeuronParams {
            fn default() -> Self {
                NeuronParams {
                    $($name: $default,)*
                    refractory_gain: None,
                }
            }
        }

        /// Per-area overrides of [`NeuronParams`]; absent fields take the model's.
        #[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct NeuronOverrides {
            $(
                #[serde(default, skip_serializing_if = "Option::is_none")]
                pub $name: Option<$ty>,
            )*
            #[serde(default, skip_serializing_if = "Option::is_none")]
            pub refractory_gain: Option<f32>,
        }

        impl NeuronOverrides {
            /// The area's parameters: each override, else the model-wide value.
            pub fn apply(&self, base: &NeuronParams) -> NeuronParams {
                NeuronParams {
                    $($name: self.$name.unwrap_or(base.$name),)*
                    refractory_gain: self.refractory_gain.or(base.refractory_gain),
                }
            }

            /// Overrides that set every field, so a resolved model is
            /// explicit (g_ref as the number it means).
            pub fn full(p: &NeuronParams) -> Self {
                NeuronOverrides {
                    $($name: Some(p.$name),)*
                    refractory_gain: Some(p.refractory_gain()),
                }
            }
        }
    };
}

neuron_parameters! {
    /// theta_I: threshold of the shunting gate sigmoid.
    theta_inhibition: f32 = 0.0,
    /// eps_I: steepness of the gate sigmoid; negative so inhibition closes it.
    eps_inhibition: f32 = -2.0,
    /// theta_O: threshold of the output sigmoid.
    theta_output: f32 = 0.3,
    /// eps_O: steepness of the output sigmoid.
    eps_output: f32 = 0.1,
    /// omega_S: fraction of the previous activation kept (decay term W).
    decay: f32 = 0.0,
    /// v_D: growth coefficient of depression.
    depression_growth: f32 = 0.0,
    /// omega_D: decay coefficient of depression.
    depression_decay: f32 = 0.0,
    /// theta_D: depression level that starts a refractory period.
    depression_threshold: f32 = 1.0,
    /// n_ref: refractory cycles (0 switches refractoriness off).
    refractory_cycles: u32 = 0,
    /// lambda: damping of the running average s*.
    average_damping: f32 = 0.2,
    /// Gaussian node noise added to the activation.
    noise: Noise = Noise { mean: 0.0, sd: 0.0 },
}

impl NeuronParams {
    /// g_ref with its thesis default (theta_D) filled in.
    pub fn refractory_gain(&self) -> f32 {
        self.refractory_gain.unwrap_or(self.depression_threshold)
    }

    /// The model's checks of a neuron parameter set, errors at `path`
    /// (also what a run-time parameter change must pass).
    pub fn check(&self, path: &str) -> Result<(), super::ModelError> {
        super::validate::check_neuron(path, self)
    }
}

/// Gaussian node noise `mean + sd * n` added to the activation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Noise {
    #[serde(default)]
    pub mean: f32,
    #[serde(default)]
    pub sd: f32,
}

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
fn one_f() -> f32 {
    1.0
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

/// Border handling of a gross-link's candidate source positions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Border {
    /// Thesis "bounce-back": -1 maps to 1, width maps to width-2.
    Mirror,
    /// Torus.
    Wrap,
    /// Candidates outside the sheet are dropped.
    Clip,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GrowthMode {
    /// Each candidate grows with probability |p(d)| (the thesis).
    Probabilistic,
    /// Every candidate grows one link whose weight is scaled by |p(d)|.
    Weighted,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Axis {
    X,
    Y,
}

/// Connectivity functions of the thesis' Table 2. Distances and sigmas are in
/// source node units.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Connectivity {
    /// `p = peak * exp(-d^2 / (2 sigma^2))`, excitatory.
    Gaussian {
        range: f32,
        sigma: f32,
        #[serde(default = "one_f")]
        peak: f32,
    },
    /// The same, inhibitory.
    InhibitoryGaussian {
        range: f32,
        sigma: f32,
        #[serde(default = "one_f")]
        peak: f32,
    },
    /// Difference of Gaussians normalised so `p(0) = peak`; negative p grows
    /// an inhibitory link.
    LateralInhibition {
        range: f32,
        sigma_e: f32,
        sigma_i: f32,
        #[serde(default = "one_f")]
        peak: f32,
    },
    /// Rings with outer radii `radii[m] * range` and probability
    /// `probabilities[m]` (negative = inhibitory).
    LateralInhibitionRings {
        range: f32,
        radii: Vec<f32>,
        probabilities: Vec<f32>,
    },
    /// Node i to node i (areas of the same size).
    OneToOne {
        #[serde(default = "one_f")]
        probability: f32,
    },
    /// Every source node to every sink node.
    Full {
        #[serde(default = "one_f")]
        probability: f32,
    },
    /// The larger area is cut into as many stripes along `axis` as the
    /// smaller has nodes; stripe m connects to node m.
    Segmented {
        #[serde(default = "d_axis")]
        axis: Axis,
        #[serde(default = "one_f")]
        probability: f32,
    },
}

fn d_axis() -> Axis {
    Axis::X
}

impl Connectivity {
    pub fn type_name(&self) -> &'static str {
        match self {
            Connectivity::Gaussian { .. } => "gaussian",
            Connectivity::InhibitoryGaussian { .. } => "inhibitory_gaussian",
            Connectivity::LateralInhibition { .. } => "lateral_inhibition",
            Connectivity::LateralInhibitionRings { .. } => "lateral_inhibition_rings",
            Connectivity::OneToOne { .. } => "one_to_one",
            Connectivity::Full { .. } => "full",
            Connectivity::Segmented { .. } => "segmented",
        }
    }
}

/// A gross-link: a patterned projection from one area to another, growing
/// links of one or more classes.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GrossLink {
    pub name: String,
    pub from: String,
    pub to: String,
    #[serde(default = "d_border")]
    pub border: Border,
    pub connectivity: Connectivity,
    #[serde(default = "d_growth")]
    pub growth: GrowthMode,
    /// Whether a self gross-link may link a node to itself.
    #[serde(default)]
    pub self_links: bool,
    pub classes: Vec<LinkClass>,
}

fn d_border() -> Border {
    Border::Mirror
}
fn d_growth() -> GrowthMode {
    GrowthMode::Probabilistic
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sign {
    Excitatory,
    Inhibitory,
}

/// Initial weight rule of a class.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum WeightInit {
    /// Uniform in `[lo, hi]`.
    Uniform([f32; 2]),
    /// Every link the same.
    Constant(f32),
}

impl Default for WeightInit {
    fn default() -> Self {
        WeightInit::Constant(1.0)
    }
}

/// One link class of a gross-link (thesis `VC-LI-LINK`, `VC-LI-INHIB-LINK`).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LinkClass {
    pub name: String,
    #[serde(default = "d_sign")]
    pub sign: Sign,
    /// p_k: the class' priority in the scale factor `w_k = p_k g_k`.
    #[serde(default = "one_f")]
    pub priority: f32,
    /// theta_E,k: presynaptic outputs at or below it are ignored.
    #[serde(default)]
    pub threshold: f32,
    #[serde(default)]
    pub weight: WeightInit,
    /// g_k in `manual` calibration mode.
    #[serde(default = "one_f")]
    pub gain: f32,
    #[serde(default)]
    pub learn: Option<Learn>,
    /// d: transmission delay in cycles (equations.md section 11).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub delay: u32,
    /// The sink area's subnode this class feeds; `None` = the main node.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub subnode: Option<String>,
    /// Structural plasticity (equations.md section 13); absent = the links
    /// stay as grown.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plasticity: Option<Plasticity>,
}

fn is_zero(d: &u32) -> bool {
    *d == 0
}

/// Structural plasticity of a class (equations.md section 13): on its
/// schedule, links whose weight stayed below `prune_below` for `for_cycles`
/// cycles die, and new ones grow by the class' connectivity function up to
/// a fan-in budget.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plasticity {
    /// The rewiring events (after the cycles it fires on); its span
    /// `[start, end]` is the development period over which weights are
    /// watched.
    pub schedule: Schedule,
    /// theta_P: a link is "below" in a cycle when c_ij < theta_P.
    #[serde(default = "d_prune_below")]
    pub prune_below: f32,
    /// n_P: consecutive cycles below that make a link die.
    #[serde(default = "d_for_cycles")]
    pub for_cycles: u32,
    /// B: most links per sink node after an event; `None` = no budget.
    #[serde(default)]
    pub fan_in: Option<u32>,
    /// G: most links grown per sink node per event.
    #[serde(default)]
    pub grow_per_event: u32,
    /// c_new: the weight of a grown link; `None` = as growth draws it.
    #[serde(default)]
    pub initial_weight: Option<f32>,
}

fn d_prune_below() -> f32 {
    0.05
}
fn d_for_cycles() -> u32 {
    100
}

fn d_sign() -> Sign {
    Sign::Excitatory
}

/// The learn-cycle of a class and its rule (equations.md section 4).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Learn {
    #[serde(default)]
    pub schedule: Schedule,
    /// delta: link learn rate.
    #[serde(default = "d_rate")]
    pub rate: f32,
    /// theta_post: averaging threshold on s*.
    #[serde(default = "d_theta_post")]
    pub theta_post: f32,
    /// theta_pre: modifying threshold on the presynaptic output.
    #[serde(default = "d_theta_pre")]
    pub theta_pre: f32,
    /// R for `[both_above, pre_above_post_below, pre_below_post_above, both_below]`.
    #[serde(default = "d_rule")]
    pub rule: [f32; 4],
}

fn d_rate() -> f32 {
    0.1
}
fn d_theta_post() -> f32 {
    0.04
}
fn d_theta_pre() -> f32 {
    0.1
}
fn d_rule() -> [f32; 4] {
    [1.0, -1.0, 0.0, 0.0]
}

/// The world around the brain (equations.md section 6).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct World {
    /// `[x0, y0, x1, y1]`: where objects bounce and what the world view shows.
    #[serde(default = "d_bounds")]
    pub bounds: [f32; 4],
    #[serde(default)]
    pub arm: Option<Arm>,
    #[serde(default)]
    pub eye: Option<Eye>,
    #[serde(default)]
    pub oscillators: Vec<Oscillator>,
    #[serde(default)]
    pub objects: Vec<Object>,
}

fn d_bounds() -> [f32; 4] {
    [-4.0, -4.0, 4.0, 4.0]
}

impl Default for World {
    fn default() -> Self {
        World {
            bounds: d_bounds(),
            arm: None,
            eye: None,
            oscillators: Vec::new(),
            objects: Vec::new(),
        }
    }
}

/// A planar arm moved by agonist/antagonist node pairs of a sender area.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arm {
    /// The sender area; node 2j is joint j's agonist, 2j+1 its antagonist.
    pub sender: String,
    /// Segment lengths (world units); their count is the number of joints.
    #[serde(default = "d_lengths")]
    pub lengths: Vec<f32>,
    /// Segment thickness seen by the eye (world units).
    #[serde(default = "d_arm_width")]
    pub width: f32,
    #[serde(default)]
    pub base: [f32; 2],
    /// Initial joint angles (radians), each relative to the previous segment.
    #[serde(default = "d_angles")]
    pub angles: Vec<f32>,
    /// `[lo, hi]` joint limits (radians) per joint.
    #[serde(default = "d_limits")]
    pub limits: Vec<[f32; 2]>,
    /// Gain from the agonist-antagonist difference to the target velocity.
    #[serde(default = "d_arm_gain")]
    pub gain: f32,
    /// Velocity decay (thesis 0.7).
    #[serde(default = "d_arm_decay")]
    pub decay: f32,
    /// Velocity change (thesis 0.3).
    #[serde(default = "d_arm_change")]
    pub change: f32,
    /// Lower clamp of the target velocity (radians per move).
    #[serde(default = "d_v_floor")]
    pub v_floor: f32,
    /// Upper clamp of the target velocity (radians per move).
    #[serde(default = "d_v_ceiling")]
    pub v_ceiling: f32,
    /// The output-effect cycle.
    #[serde(default)]
    pub schedule: Schedule,
}

fn d_lengths() -> Vec<f32> {
    vec![1.2, 1.0, 0.8]
}
fn d_arm_width() -> f32 {
    0.25
}
fn d_angles() -> Vec<f32> {
    vec![0.6, 0.6, 0.6]
}
fn d_limits() -> Vec<[f32; 2]> {
    vec![[-0.2, 2.2], [-1.6, 1.6], [-1.6, 1.6]]
}
fn d_arm_gain() -> f32 {
    0.5
}
fn d_arm_decay() -> f32 {
    0.7
}
fn d_arm_change() -> f32 {
    0.3
}
fn d_v_floor() -> f32 {
    -0.2
}
fn d_v_ceiling() -> f32 {
    0.2
}

impl Arm {
    pub fn joints(&self) -> usize {
        self.lengths.len()
    }
}

/// The eye: a view rectangle scan-converted onto a retina area.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Eye {
    /// The input area that receives the image.
    pub retina: String,
    /// Lower-left corner of the view rectangle (world units).
    #[serde(default = "d_view_origin")]
    pub origin: [f32; 2],
    /// Width and height of the view rectangle (world units).
    #[serde(default = "d_view_size")]
    pub size: [f32; 2],
    /// Samples per cell side; 0 means exact area coverage.
    #[serde(default = "d_supersample")]
    pub supersample: u32,
    /// The external-input cycle.
    #[serde(default)]
    pub schedule: Schedule,
}

fn d_view_origin() -> [f32; 2] {
    [-3.5, -3.5]
}
fn d_view_size() -> [f32; 2] {
    [7.0, 7.0]
}
fn d_supersample() -> u32 {
    4
}

/// A motor oscillator driving an input area.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Oscillator {
    pub area: String,
    /// Period in cycles.
    #[serde(default = "d_period")]
    pub period: f32,
    #[serde(default = "one_f")]
    pub amplitude: f32,
    /// Phase of node m (radians); absent: agonist 0, antagonist pi, and
    /// joint j shifted by j * 2pi / joints.
    #[serde(default)]
    pub phases: Option<Vec<f32>>,
    #[serde(default)]
    pub schedule: Schedule,
}

fn d_period() -> f32 {
    200.0
}

/// The shape of a world object.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObjectShape {
    Disc,
    Rect,
}

/// A non-self object: seen by the eye, not moved by the brain.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Object {
    #[serde(default = "d_object_shape")]
    pub shape: ObjectShape,
    pub center: [f32; 2],
    /// Radius of a disc (world units).
    #[serde(default = "d_object_radius")]
    pub radius: f32,
    /// Width and height of a rectangle (world units).
    #[serde(default = "d_object_size")]
    pub size: [f32; 2],
    /// World units per cycle; objects bounce off the world bounds.
    #[serde(default)]
    pub velocity: [f32; 2],
}

fn d_object_shape() -> ObjectShape {
    ObjectShape::Disc
}
fn d_object_radius() -> f32 {
    0.5
}
fn d_object_size() -> [f32; 2] {
    [1.0, 1.0]
}

/// What `nsp run` records unless flags say otherwise.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Record {
    /// `AREA.STAGE`, `AREA` or `all`, comma-separated; empty records nothing.
    #[serde(default)]
    pub spec: String,
    #[serde(default)]
    pub schedule: Schedule,
}

/// Node shape in density plots (thesis NODE-SHAPE).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NodeShape {
    Square,
    Circle,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Colormap {
    /// Thesis-like grey scale: high values dark.
    Grey,
    /// Perceptual, viridis-like.
    Viridis,
}

/// One panel of the environment frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Panel {
    pub area: String,
    #[serde(default = "d_stage")]
    pub stage: String,
    /// Fixed `[lo, hi]` value range; absent: each frame's own range.
    #[serde(default)]
    pub range: Option<[f32; 2]>,
}

fn d_stage() -> String {
    "output".into()
}

/// The draw-cycle and what the environment frame shows.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Draw {
    #[serde(default)]
    pub schedule: Schedule,
    /// Panels; empty means every area's output.
    #[serde(default)]
    pub panels: Vec<Panel>,
    #[serde(default = "d_shape")]
    pub shape: NodeShape,
    #[serde(default = "d_colormap")]
    pub colormap: Colormap,
}

fn d_shape() -> NodeShape {
    NodeShape::Circle
}
fn d_colormap() -> Colormap {
    Colormap::Grey
}

impl Default for Draw {
    fn default() -> Self {
        Draw {
            schedule: Schedule::every_cycle(),
            panels: Vec::new(),
            shape: d_shape(),
            colormap: d_colormap(),
        }
    }
}
