//! The grown network: areas with resolved neuron parameters and one CSR
//! matrix per link class. Built once on the CPU by [`crate::growth::grow`]
//! and handed to every engine, so all engines simulate the same links.

use crate::csr::Csr;
use crate::model::{AreaKind, Learn, Model, NeuronParams, Sign};
use crate::schedule::Schedule;

/// An area as the engines see it.
#[derive(Clone, Debug)]
pub struct AreaNet {
    pub name: String,
    pub width: usize,
    pub height: usize,
    pub kind: AreaKind,
    pub schedule: Schedule,
    /// The model's neuron parameters with the area's overrides applied.
    pub neuron: NeuronParams,
}

impl AreaNet {
    pub fn nodes(&self) -> usize {
        self.width * self.height
    }
    /// Whether the equations update this area (cortical and sender areas).
    pub fn is_neural(&self) -> bool {
        self.kind != AreaKind::Input
    }
}

/// One link class: its CSR weights and everything a cycle needs of it.
#[derive(Clone, Debug)]
pub struct ClassNet {
    /// `LINK.CLASS`, the name used for weight files.
    pub name: String,
    /// Index of the gross-link in `model.links` and of the class in it.
    pub link: usize,
    pub class: usize,
    /// Source and sink area indices.
    pub from: usize,
    pub to: usize,
    pub sign: Sign,
    /// theta_E,k.
    pub threshold: f32,
    /// p_k.
    pub priority: f32,
    /// w_k = p_k * g_k after calibration.
    pub scale: f32,
    pub learn: Option<Learn>,
    /// Rows = sink nodes, columns = source nodes.
    pub csr: Csr,
}

/// The grown network.
#[derive(Clone, Debug)]
pub struct Network {
    pub seed: u64,
    pub areas: Vec<AreaNet>,
    pub classes: Vec<ClassNet>,
}

impl Network {
    /// Index of an area by name.
    pub fn area_index(&self, name: &str) -> Option<usize> {
        self.areas.iter().position(|a| a.name == name)
    }

    /// Total links over all classes.
    pub fn synapses(&self) -> usize {
        self.classes.iter().map(|c| c.csr.nnz()).sum()
    }

    /// Links of learning classes.
    pub fn learning_synapses(&self) -> usize {
        self.classes
            .iter()
            .filter(|c| c.learn.is_some())
            .map(|c| c.csr.nnz())
            .sum()
    }

    pub fn nodes(&self) -> usize {
        self.areas.iter().map(|a| a.nodes()).sum()
    }

    /// Bytes of state an engine holds: 6 float stages + 1 counter per node,
    /// the start-of-phase output snapshot, and each class' CSR arrays.
    pub fn memory_estimate(&self) -> usize {
        let node_bytes = self.nodes() * 4 * 8;
        // From the link counts, so it holds for a network whose weights
        // have moved into an engine.
        let link_bytes: usize = self
            .classes
            .iter()
            .map(|c| 4 * (c.csr.rows + 1) + 8 * c.csr.nnz())
            .sum();
        node_bytes + link_bytes
    }

    /// The network without its weights, for a caller whose engine holds
    /// them: areas and the shared topology only (no array is copied).
    pub fn without_weights(&self) -> Network {
        let classes = self
            .classes
            .iter()
            .map(|c| ClassNet {
                name: c.name.clone(),
                link: c.link,
                class: c.class,
                from: c.from,
                to: c.to,
                sign: c.sign,
                threshold: c.threshold,
                priority: c.priority,
                scale: c.scale,
                learn: c.learn.clone(),
                csr: crate::csr::Csr {
                    rows: c.csr.rows,
                    cols: c.csr.cols,
                    row_ptr: c.csr.row_ptr.clone(),
                    col_idx: c.csr.col_idx.clone(),
                    weights: Vec::new(),
                },
            })
            .collect();
        Network {
            seed: self.seed,
            areas: self.areas.clone(),
            classes,
        }
    }

    /// The areas of a model, with neuron overrides applied (no links).
    pub fn areas_of(model: &Model) -> Vec<AreaNet> {
        model
            .areas
            .iter()
            .map(|a| AreaNet {
                name: a.name.clone(),
                width: a.width(),
                height: a.height(),
                kind: a.kind,
                schedule: a.schedule,
                neuron: a.neuron.apply(&model.neuron),
            })
            .collect()
    }
}
