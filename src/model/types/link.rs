//! Gross links, their classes, connectivity functions, plasticity and
//! learning.

use super::*;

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
