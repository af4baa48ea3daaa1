//! What a run records and draws by default.

use super::*;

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
