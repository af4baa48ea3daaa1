//! Serde types of a model file. Every field carries its default here, so the
//! resolved model written to `manifest.json` shows every value that was used.
//! Symbols refer to `docs/equations.md`. By concept: the neuron
//! parameters ([`neuron`]), areas ([`area`]), links and classes
//! ([`link`]), the world ([`world`]), what a run records and draws
//! ([`output`]); the model itself here.

mod area;
mod link;
mod neuron;
mod output;
mod world;

pub use area::*;
pub use link::*;
pub use neuron::*;
pub use output::*;
pub use world::*;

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

/// The default of every factor that is 1 unless a model says otherwise
/// (calibrations, class scales), shared by the concept files.
fn one_f() -> f32 {
    1.0
}
