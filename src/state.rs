//! Node state ("stages") of every area and the full simulation state that
//! engines expose for equivalence tests and checkpoints.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The stages, once: each line is a variant of [`Stage`], its field of
/// [`AreaState`] (which is also its name in recordings, checkpoints and
/// the API) and its meaning. Every float stage comes first; the refractory
/// counter, the one integer stage, last. [`Stage::ALL`], [`Stage::FLOAT`],
/// [`Stage::name`], the fields of [`AreaState`] and
/// [`AreaState::float_stage`]/[`AreaState::float_stage_mut`] are made from
/// this list, so a new stage is one line here (and its equation, and its
/// place in each engine's buffers).
macro_rules! stages {
    (
        floats { $( $(#[$doc:meta])* $variant:ident => $field:ident, )* }
        counter { $(#[$cdoc:meta])* $cvariant:ident => $cfield:ident, }
    ) => {
        /// A recordable stage of a node.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
        #[serde(rename_all = "snake_case")]
        pub enum Stage {
            $( $(#[$doc])* $variant, )*
            $(#[$cdoc])* $cvariant,
        }

        impl Stage {
            /// Every stage, in recording order.
            pub const ALL: [Stage; [$(Stage::$variant,)* Stage::$cvariant].len()] =
                [$(Stage::$variant,)* Stage::$cvariant];

            /// The stages held as floats: every stage but the refractory counter.
            pub const FLOAT: [Stage; [$(Stage::$variant,)*].len()] = [$(Stage::$variant,)*];

            pub fn name(self) -> &'static str {
                match self {
                    $( Stage::$variant => stringify!($field), )*
                    Stage::$cvariant => stringify!($cfield),
                }
            }
        }

        /// Every stage of one area, each `nodes` long, row-major `[height, width]`.
        #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
        pub struct AreaState {
            $( $(#[$doc])* pub $field: Vec<f32>, )*
            $(#[$cdoc])* pub $cfield: Vec<u32>,
            /// u_m,i of each subnode (equations.md section 10), `nodes` long each;
            /// empty for an area without subnodes.
            #[serde(default, skip_serializing_if = "Vec::is_empty")]
            pub subnodes: Vec<Vec<f32>>,
            /// The outputs of the cycles before, most recent first
            /// (`history[d - 1]` is what a class with delay d reads in the next
            /// cycle; equations.md section 11), as many as the largest delay out of
            /// the area; empty when no class out of it is delayed.
            #[serde(default, skip_serializing_if = "Vec::is_empty")]
            pub history: Vec<Vec<f32>>,
            /// Sleeping nodes (equations.md section 12): per node 0 when awake,
            /// else 1 + the cycle it was last computed in; empty for an area
            /// without `stable_difference`.
            #[serde(default, skip_serializing_if = "Vec::is_empty")]
            pub asleep: Vec<u64>,
            /// rho_j of an area read by a sleeping area; empty otherwise.
            #[serde(default, skip_serializing_if = "Vec::is_empty")]
            pub rho: Vec<f32>,
            /// Per node 0 if it never moved, else 1 + m_j, the cycle it last moved
            /// by more than the watching eps; empty with `rho`.
            #[serde(default, skip_serializing_if = "Vec::is_empty")]
            pub moved: Vec<u64>,
        }

        impl AreaState {
            /// All zeros, with every output at `output0`.
            pub fn new(nodes: usize, output0: f32) -> Self {
                let mut s = AreaState {
                    $( $field: vec![0.0; nodes], )*
                    $cfield: vec![0; nodes],
                    subnodes: Vec::new(),
                    history: Vec::new(),
                    asleep: Vec::new(),
                    rho: Vec::new(),
                    moved: Vec::new(),
                };
                s.output = vec![output0; nodes];
                s
            }

            /// A float stage by reference; `None` for the refractory counter, which
            /// is not one ([`AreaState::stage`] converts it).
            pub fn float_stage(&self, stage: Stage) -> Option<&[f32]> {
                match stage {
                    $( Stage::$variant => Some(&self.$field), )*
                    Stage::$cvariant => None,
                }
            }

            /// A float stage to change in place; `None` for the refractory
            /// counter.
            pub fn float_stage_mut(&mut self, stage: Stage) -> Option<&mut Vec<f32>> {
                match stage {
                    $( Stage::$variant => Some(&mut self.$field), )*
                    Stage::$cvariant => None,
                }
            }
        }
    };
}

stages! {
    floats {
        /// A_i, the summed, scaled excitatory input.
        NetInput => net_input,
        /// I_i, the summed, scaled shunting-inhibitory input.
        Inhibition => inhibition,
        /// s_i, the internal state (rectified activation).
        Activation => activation,
        /// o_i, the axonal signal in (0, 1); what links carry.
        Output => output,
        /// D_i, the depression accumulator.
        Depression => depression,
        /// s*_i, the running average of the activation.
        Average => average,
    }
    counter {
        /// r_i, the refractory cycles left (u32; recorded as float).
        Refractory => refractory,
    }
}

impl Stage {
    /// Names of every stage, for error messages.
    pub fn names() -> Vec<&'static str> {
        Stage::ALL.iter().map(|s| s.name()).collect()
    }
}

impl fmt::Display for Stage {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Stage {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Stage::ALL
            .iter()
            .copied()
            .find(|st| st.name() == s)
            .ok_or_else(|| {
                format!(
                    "unknown stage \"{s}\" (stages: {})",
                    Stage::names().join(", ")
                )
            })
    }
}

impl AreaState {
    pub fn nodes(&self) -> usize {
        self.output.len()
    }

    /// One stage as floats (the counter converted).
    pub fn stage(&self, stage: Stage) -> Vec<f32> {
        match self.float_stage(stage) {
            Some(v) => v.to_vec(),
            None => self.refractory.iter().map(|&r| r as f32).collect(),
        }
    }

    /// Every float stage ([`Stage::FLOAT`]) with its values.
    pub fn float_stages(&self) -> impl Iterator<Item = (Stage, &[f32])> {
        Stage::FLOAT
            .into_iter()
            .filter_map(move |s| Some((s, self.float_stage(s)?)))
    }
}

/// The whole dynamic state of a network: every area's stages and every link
/// class' weights (in the class' CSR order).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct State {
    pub areas: Vec<AreaState>,
    pub weights: Vec<Vec<f32>>,
}
