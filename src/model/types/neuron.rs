//! The neuron parameters (one line each in `neuron_parameters!`) and the
//! node noise.

use super::*;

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
    pub fn check(&self, path: &str) -> Result<(), crate::model::ModelError> {
        crate::model::validate::check_neuron(path, self)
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
