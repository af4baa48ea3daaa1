//! The grown network: areas with resolved neuron parameters and one CSR
//! matrix per link class. Built once on the CPU by [`crate::growth::grow`]
//! and handed to every engine, so all engines simulate the same links.

use crate::csr::Csr;
use crate::engine::EngineError;
use crate::model::{AreaKind, Learn, Model, NeuronParams, Sign, SubnodeTarget};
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
            if !(0.0..=1.0).contains(&q.threshold) {
                return Err(EngineError::BadState(format!(
                    "class {}: threshold must be in [0, 1] (the output's range), got {}",
                    c.name, q.threshold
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
    /// The node's subnodes, in model order (equations.md section 10).
    pub subnodes: Vec<SubnodeNet>,
    /// eps of sleeping nodes (equations.md section 12); `None` = off.
    pub stable_difference: Option<f32>,
}

/// One subnode of an area's nodes (equations.md section 10).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SubnodeNet {
    /// g_m.
    pub gain: f32,
    /// omega_m.
    pub decay: f32,
    pub target: SubnodeTarget,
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
    /// d: the class reads its source's outputs of d cycles before
    /// (equations.md section 11).
    pub delay: u32,
    /// Index of the sink area's subnode this class feeds; `None` = the
    /// main node (equations.md section 10).
    pub subnode: Option<usize>,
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
        node_bytes + link_bytes + self.extras_bytes()
    }

    /// Bytes of the state of subnodes, delay rings and sleeping nodes
    /// (equations.md sections 10-12): 8 per subnode and node (its state
    /// and the cycle's sum), 4 per node and ring row (`D_a + 1` rows, one
    /// of them scratch), 8 per node of a sleeping area (its flag) and 12
    /// per watched source node (rho and m).
    pub fn extras_bytes(&self) -> usize {
        let depths = self.delay_depths();
        let watch = self.watch_eps();
        self.areas
            .iter()
            .enumerate()
            .map(|(i, a)| {
                let n = a.nodes();
                let ring = if depths[i] > 0 { depths[i] + 1 } else { 0 };
                8 * n * a.subnodes.len()
                    + 4 * n * ring
                    + if a.stable_difference.is_some() {
                        8 * n
                    } else {
                        0
                    }
                    + if watch[i].is_some() { 12 * n } else { 0 }
            })
            .sum()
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
                delay: c.delay,
                subnode: c.subnode,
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
                subnodes: a
                    .subnodes
                    .iter()
                    .map(|s| SubnodeNet {
                        gain: s.gain,
                        decay: s.decay,
                        target: s.target,
                    })
                    .collect(),
                stable_difference: a.stable_difference,
            })
            .collect()
    }

    /// The index of the subnode that class `class` of gross-link `link`
    /// feeds, in its sink area (validation made sure it exists).
    pub fn subnode_of(model: &Model, link: usize, class: usize) -> Option<usize> {
        let l = &model.links[link];
        let name = l.classes[class].subnode.as_ref()?;
        let to = model.areas.iter().find(|a| a.name == l.to)?;
        to.subnodes.iter().position(|s| &s.name == name)
    }

    /// Largest delay of the classes out of each area (0 for none): the
    /// depth of its ring of past outputs (equations.md section 11).
    pub fn delay_depths(&self) -> Vec<usize> {
        let mut d = vec![0usize; self.areas.len()];
        for c in &self.classes {
            d[c.from] = d[c.from].max(c.delay as usize);
        }
        d
    }

    /// Per area, the eps its outputs are watched with for sleeping areas
    /// that read it: the least `stable_difference` of those (equations.md
    /// section 12); `None` when no sleeping area reads it.
    pub fn watch_eps(&self) -> Vec<Option<f32>> {
        let mut w: Vec<Option<f32>> = vec![None; self.areas.len()];
        for c in &self.classes {
            if let Some(e) = self.areas[c.to].stable_difference {
                w[c.from] = Some(w[c.from].map_or(e, |x: f32| x.min(e)));
            }
        }
        w
    }

    /// Whether any area or class uses subnodes, delays or sleeping nodes.
    pub fn uses_extras(&self) -> bool {
        self.areas
            .iter()
            .any(|a| !a.subnodes.is_empty() || a.stable_difference.is_some())
            || self
                .classes
                .iter()
                .any(|c| c.delay > 0 || c.subnode.is_some())
    }
}
