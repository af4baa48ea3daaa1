//! The world: bounds, arm, eye, oscillators, objects.

use super::*;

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
