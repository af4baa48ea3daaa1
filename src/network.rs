//! The grown network: areas with resolved neuron parameters and one CSR
//! matrix per link class. Built once on the CPU by [`crate::growth::grow`]
//! and handed to every engine, so all engines simulate the same links.

use crate::csr::Csr;
use crate::engine::EngineError;
use crate::model::{AreaKind, Learn, Model, NeuronParams, Sign};
use crate::schedule::Schedule;

/// What may change between cycles without regrowing: per area the schedule,
/// the neuron parameters and whether it updates; per class threshold,
/// priority, scale (w_k), the learning rule and whether it learns.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameters {
    pub areas: Vec<AreaParameters>,
    pub classes: Vec<ClassParameters>,
}

/// One area's part of [`Parameters`].
#[derive(Clone, Debug, PartialEq)]
pub struct AreaParameters {
    pub schedule: Schedule,
    pub neuron: NeuronParams,
    pub updating: bool,
}

/// One class' part of [`Parameters`].
#[derive(Clone, Debug, PartialEq)]
pub struct ClassParameters {
    pub threshold: f32,
    pub priority: f32,
    pub scale: f32,
    pub learn: Option<Learn>,
    pub learning: bool,
}

impl ClassParameters {
    /// What of a grown class may change between cycles.
    pub fn of(c: &ClassNet) -> ClassParameters {
        ClassParameters {
            threshold: c.threshold,
            priority: c.priority,
            scale: c.scale,
            learn: c.learn.clone(),
            learning: c.learning,
        }
    }
}

impl Parameters {
    /// Checks that the parameters fit `net` (counts) and hold finite
    /// numbers: what every engine checks before taking them, so a bad
    /// set changes nothing anywhere.
    pub fn check(&self, net: &Network) -> Result<(), EngineError> {
        if self.areas.len() != net.areas.len() || self.classes.len() != net.classes.len() {
            return Err(EngineError::BadState(format!(
                "parameters for {} areas and {} classes, network has {} and {}",
                self.areas.len(),
                self.classes.len(),
                net.areas.len(),
                net.classes.len()
            )));
        }
        for (i, (a, q)) in net.areas.iter().zip(&self.areas).enumerate() {
            let n = &q.neuron;
            let floats = [
                n.theta_inhibition,
                n.eps_inhibition,
                n.theta_output,
                n.eps_output,
                n.decay,
                n.depression_growth,
                n.depression_decay,
                n.depression_threshold,
                n.refractory_gain(),
                n.average_damping,
                n.noise.mean,
                n.noise.sd,
            ];
            if floats.iter().any(|x| !x.is_finite()) {
                return Err(EngineError::BadState(format!(
                    "area {}: neuron parameters must be finite",
                    a.name
                )));
            }
            n.check(&format!("areas[{i}].neuron"))
                .map_err(|e| EngineError::BadState(format!("area {}: {e}", a.name)))?;
        }
        for (c, q) in net.classes.iter().zip(&self.classes) {
            let mut floats = vec![q.threshold, q.priority, q.scale];
            if let Some(l) = &q.learn {
                floats.extend([l.rate, l.theta_post, l.theta_pre]);
                floats.extend(l.rule);
            }
            if floats.iter().any(|x| !x.is_finite()) {
                return Err(EngineError::BadState(format!(
                    "class {}: threshold, priority, scale and the learning rule must be finite",
                    c.name
                )));
            }
        }
        Ok(())
    }
}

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
    /// Whether the area is recomputed on its schedule (run-time switch,
    /// equations.md section "Run-time switches"); false holds its stages.
    pub updating: bool,
}

impl AreaNet {
    pub fn nodes(&self) -> usize {
        self.width * self.height
    }
    /// Whether the equations update this area (cortical and sender areas).
    pub fn is_neural(&self) -> bool {
        self.kind != AreaKind::Input
    }

    /// Whether cycle `t` recomputes the area: neural, scheduled and
    /// switched on. (Every engine asks this, so they agree.)
    pub fn updates_at(&self, t: u64) -> bool {
        self.updating && self.is_neural() && self.schedule.fires(t)
    }
}

impl ClassNet {
    /// Whether cycle `t` runs the class' learning: it has a rule, the rule's
    /// schedule fires and learning is switched on.
    pub fn learns_at(&self, t: u64) -> bool {
        self.learning && self.learn.as_ref().is_some_and(|l| l.schedule.fires(t))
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
    /// Whether the class' weights change on its learning schedule
    /// (run-time switch); false holds them.
    pub learning: bool,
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
    /// What may change between cycles, as it stands.
    pub fn parameters(&self) -> Parameters {
        Parameters {
            areas: self
                .areas
                .iter()
                .map(|a| AreaParameters {
                    schedule: a.schedule,
                    neuron: a.neuron.clone(),
                    updating: a.updating,
                })
                .collect(),
            classes: self.classes.iter().map(ClassParameters::of).collect(),
        }
    }

    /// Replaces what may change between cycles. Errors
    /// ([`EngineError::BadState`], naming the area or class) if the counts
    /// differ from the network's or a value is not finite; then nothing
    /// is changed.
    pub fn set_parameters(&mut self, p: &Parameters) -> Result<(), EngineError> {
        p.check(self)?;
        for (a, q) in self.areas.iter_mut().zip(&p.areas) {
            a.schedule = q.schedule;
            a.neuron = q.neuron.clone();
            a.updating = q.updating;
        }
        for (c, q) in self.classes.iter_mut().zip(&p.classes) {
            c.threshold = q.threshold;
            c.priority = q.priority;
            c.scale = q.scale;
            c.learn = q.learn.clone();
            c.learning = q.learning;
        }
        Ok(())
    }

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
                learning: c.learning,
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
                updating: true,
            })
            .collect()
    }
}
