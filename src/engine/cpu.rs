//! The CPU reference engine: equations.md sections 3-5, written for clarity.
//! Every step calls the scalar functions of [`crate::equations`].

use super::{Engine, EngineError};
use crate::equations::{self, LearnParams, NodePrev};
use crate::model::Sign;
use crate::network::Network;
use crate::state::{AreaState, Stage, State};

/// The reference engine. It owns the network; learning updates the CSR
/// weights in place.
pub struct CpuEngine {
    net: Network,
    areas: Vec<AreaState>,
    /// Start-of-phase output snapshot, reused every cycle.
    snapshot: Vec<Vec<f32>>,
    /// Per-area scratch for A_i and I_i.
    exc: Vec<f32>,
    inh: Vec<f32>,
}

/// The state every engine starts from: zeros, neural outputs at
/// `sigma(0; theta_O, eps_O)`, input outputs at 0, weights as grown.
pub fn initial_state(net: &Network) -> State {
    State {
        areas: net
            .areas
            .iter()
            .map(|a| {
                let o0 = if a.is_neural() {
                    equations::sigmoid(0.0, a.neuron.theta_output, a.neuron.eps_output)
                } else {
                    0.0
                };
                AreaState::new(a.nodes(), o0)
            })
            .collect(),
        weights: net.classes.iter().map(|c| c.csr.weights.clone()).collect(),
    }
}

// What the engines that keep their state on the host (this one and the
// multi-core one) read out the same way.

/// Writes one area's outputs of a host-side state.
pub(super) fn host_set_output(
    areas: &mut [AreaState],
    net: &Network,
    area: usize,
    values: &[f32],
) -> Result<(), EngineError> {
    let out = &mut areas
        .get_mut(area)
        .ok_or_else(|| EngineError::BadState(format!("no area {area}")))?
        .output;
    if out.len() != values.len() {
        return Err(EngineError::BadState(format!(
            "area {} has {} nodes, got {} values",
            net.areas[area].name,
            out.len(),
            values.len()
        )));
    }
    out.copy_from_slice(values);
    Ok(())
}

/// One stage of one area of a host-side state.
pub(super) fn host_stage(
    areas: &[AreaState],
    area: usize,
    stage: Stage,
) -> Result<Vec<f32>, EngineError> {
    areas
        .get(area)
        .map(|a| a.stage(stage))
        .ok_or_else(|| EngineError::BadState(format!("no area {area}")))
}

/// One class' weights of a host-side network.
pub(super) fn host_weights(net: &Network, class: usize) -> Result<Vec<f32>, EngineError> {
    net.classes
        .get(class)
        .map(|c| c.csr.weights.clone())
        .ok_or_else(|| EngineError::BadState(format!("no class {class}")))
}

/// The whole state of a host-side engine.
pub(super) fn host_state(areas: &[AreaState], net: &Network) -> State {
    State {
        areas: areas.to_vec(),
        weights: net.classes.iter().map(|c| c.csr.weights.clone()).collect(),
    }
}

/// Checks that a state has the network's shapes.
pub fn check_state_shape(net: &Network, state: &State) -> Result<(), EngineError> {
    if state.areas.len() != net.areas.len() || state.weights.len() != net.classes.len() {
        return Err(EngineError::BadState(format!(
            "state has {} areas and {} classes, network {} and {}",
            state.areas.len(),
            state.weights.len(),
            net.areas.len(),
            net.classes.len()
        )));
    }
    for (a, s) in net.areas.iter().zip(&state.areas) {
        let n = a.nodes();
        let lens = [
            s.net_input.len(),
            s.inhibition.len(),
            s.activation.len(),
            s.output.len(),
            s.depression.len(),
            s.average.len(),
            s.refractory.len(),
        ];
        if lens.iter().any(|&l| l != n) {
            return Err(EngineError::BadState(format!(
                "area {} has {n} nodes, state stages have lengths {lens:?}",
                a.name
            )));
        }
    }
    for (c, w) in net.classes.iter().zip(&state.weights) {
        if w.len() != c.csr.nnz() {
            return Err(EngineError::BadState(format!(
                "class {} has {} links, state has {} weights",
                c.name,
                c.csr.nnz(),
                w.len()
            )));
        }
    }
    Ok(())
}

impl CpuEngine {
    pub fn new(net: Network) -> Self {
        let state = initial_state(&net);
        let max_nodes = net.areas.iter().map(|a| a.nodes()).max().unwrap_or(0);
        CpuEngine {
            snapshot: state.areas.iter().map(|a| a.output.clone()).collect(),
            areas: state.areas,
            net,
            exc: vec![0.0; max_nodes],
            inh: vec![0.0; max_nodes],
        }
    }

    pub fn network(&self) -> &Network {
        &self.net
    }

    /// The state of one area, borrowed.
    pub fn area(&self, area: usize) -> &AreaState {
        &self.areas[area]
    }

    /// Section 3 for area `a` at cycle `t`, reading the snapshot.
    fn update_area(&mut self, a: usize, t: u64) {
        let area = &self.net.areas[a];
        let n = area.nodes();
        let (exc, inh) = (&mut self.exc[..n], &mut self.inh[..n]);
        exc.fill(0.0);
        inh.fill(0.0);
        // 1. Input: per class, the thresholded weighted sum, scaled by w_k.
        for class in self.net.classes.iter().filter(|c| c.to == a) {
            let pre = &self.snapshot[class.from];
            let csr = &class.csr;
            let sum = match class.sign {
                Sign::Excitatory => &mut *exc,
                Sign::Inhibitory => &mut *inh,
            };
            for (i, acc) in sum.iter_mut().enumerate() {
                let mut s = 0.0f32;
                for l in csr.row(i) {
                    let o = pre[csr.col_idx[l] as usize];
                    s += equations::thresholded(csr.weights[l], o, class.threshold);
                }
                *acc += class.scale * s;
            }
        }
        // 2-6. The node update.
        let p = &area.neuron;
        let st = &mut self.areas[a];
        for i in 0..n {
            let noise = if p.noise.sd > 0.0 {
                p.noise.mean
                    + p.noise.sd * equations::standard_normal(self.net.seed, t, a as u32, i as u32)
            } else {
                0.0
            };
            let prev = NodePrev {
                activation: st.activation[i],
                depression: st.depression[i],
                average: st.average[i],
                refractory: st.refractory[i],
            };
            let next = equations::update_node(p, prev, exc[i], inh[i], noise);
            st.net_input[i] = exc[i];
            st.inhibition[i] = inh[i];
            st.activation[i] = next.activation;
            st.output[i] = next.output;
            st.depression[i] = next.depression;
            st.average[i] = next.average;
            st.refractory[i] = next.refractory;
        }
    }

    /// Section 4 for class `k`: post = s*_i as it stands now, pre = the
    /// start-of-phase snapshot.
    fn learn_class(&mut self, k: usize) {
        let class = &mut self.net.classes[k];
        let Some(learn) = class.learn.as_ref() else {
            return;
        };
        let l = LearnParams::from(learn);
        let post = &self.areas[class.to].average;
        let pre = &self.snapshot[class.from];
        let csr = &mut class.csr;
        for (i, &post_i) in post.iter().enumerate().take(csr.rows) {
            for idx in csr.row_ptr[i] as usize..csr.row_ptr[i + 1] as usize {
                let o = pre[csr.col_idx[idx] as usize];
                csr.weights[idx] = equations::learn_weight(&l, csr.weights[idx], post_i, o);
            }
        }
    }
}

impl Engine for CpuEngine {
    fn kind(&self) -> &'static str {
        "cpu"
    }

    fn device_name(&self) -> String {
        "cpu reference".into()
    }

    fn set_output(&mut self, area: usize, values: &[f32]) -> Result<(), EngineError> {
        host_set_output(&mut self.areas, &self.net, area, values)
    }

    fn step(&mut self, t: u64) -> Result<(), EngineError> {
        // Neural phase: snapshot every output, then update every scheduled
        // neural area from the snapshot (Jacobi).
        for (snap, st) in self.snapshot.iter_mut().zip(&self.areas) {
            snap.copy_from_slice(&st.output);
        }
        for a in 0..self.net.areas.len() {
            let area = &self.net.areas[a];
            if area.updates_at(t) {
                self.update_area(a, t);
            }
        }
        // Learning phase.
        for k in 0..self.net.classes.len() {
            if self.net.classes[k].learns_at(t) {
                self.learn_class(k);
            }
        }
        Ok(())
    }

    fn parameters(&self) -> crate::network::Parameters {
        self.net.parameters()
    }

    fn set_parameters(&mut self, p: &crate::network::Parameters) -> Result<(), EngineError> {
        self.net.set_parameters(p)
    }

    fn read_stage(&mut self, area: usize, stage: Stage) -> Result<Vec<f32>, EngineError> {
        host_stage(&self.areas, area, stage)
    }

    fn read_weights(&mut self, class: usize) -> Result<Vec<f32>, EngineError> {
        host_weights(&self.net, class)
    }

    fn state(&mut self) -> Result<State, EngineError> {
        Ok(host_state(&self.areas, &self.net))
    }

    fn find_non_finite(&mut self) -> Result<Option<super::NonFinite>, EngineError> {
        for (a, s) in self.areas.iter().enumerate() {
            if let Some(f) = super::NonFinite::in_area(a, s) {
                return Ok(Some(f));
            }
        }
        for (k, c) in self.net.classes.iter().enumerate() {
            if let Some(l) = c.csr.weights.iter().position(|x| !x.is_finite()) {
                return Ok(Some(super::NonFinite::Weight {
                    class: k,
                    link: l,
                    value: c.csr.weights[l],
                }));
            }
        }
        Ok(None)
    }

    fn set_state(&mut self, state: &State) -> Result<(), EngineError> {
        check_state_shape(&self.net, state)?;
        self.areas = state.areas.clone();
        for (c, w) in self.net.classes.iter_mut().zip(&state.weights) {
            c.csr.weights.copy_from_slice(w);
        }
        Ok(())
    }

    fn set_class_links(&mut self, class: usize, csr: &crate::csr::Csr) -> Result<(), EngineError> {
        super::check_class_links(&self.net, class, csr)?;
        // Every step reads the CSR afresh; nothing else depends on it.
        self.net.classes[class].csr = csr.clone();
        Ok(())
    }
}
