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
    /// Per area its ring of past snapshots (equations.md section 11).
    rings: Vec<Vec<Vec<f32>>>,
    /// Per area the eps its outputs are watched with (section 12).
    watch: Vec<Option<f32>>,
    /// Scratch: which nodes of the area being updated are computed.
    compute: Vec<bool>,
    /// Nodes computed per area in the last cycle.
    awake: Vec<usize>,
}

/// The state every engine starts from: zeros, neural outputs at
/// `sigma(0; theta_O, eps_O)`, input outputs at 0, weights as grown.
pub fn initial_state(net: &Network) -> State {
    let mut state = State {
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
    };
    super::extras::complete(net, &mut state);
    state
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

/// The whole state of a host-side engine (`rings`: its delay rings).
pub(super) fn host_state(areas: &[AreaState], rings: &[Vec<Vec<f32>>], net: &Network) -> State {
    State {
        areas: super::extras::with_history(areas.to_vec(), rings),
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
    super::extras::check_shape(net, state)?;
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
        let mut state = initial_state(&net);
        let max_nodes = net.areas.iter().map(|a| a.nodes()).max().unwrap_or(0);
        let rings = super::extras::initial_rings(&net, &state);
        for s in &mut state.areas {
            s.history = Vec::new();
        }
        CpuEngine {
            snapshot: state.areas.iter().map(|a| a.output.clone()).collect(),
            areas: state.areas,
            rings,
            watch: net.watch_eps(),
            compute: vec![true; max_nodes],
            awake: vec![0; net.areas.len()],
            net,
            exc: vec![0.0; max_nodes],
            inh: vec![0.0; max_nodes],
        }
    }

    /// The presynaptic outputs class `k` reads in this cycle: the snapshot,
    /// or for a delayed class its ring's row d (equations.md section 11).
    fn pre_of(&self, k: usize) -> &[f32] {
        let c = &self.net.classes[k];
        if c.delay == 0 {
            &self.snapshot[c.from]
        } else {
            &self.rings[c.from][c.delay as usize]
        }
    }

    /// Which nodes of sleeping area `a` an update computes: the awake ones
    /// and those an input may have moved for (equations.md section 12).
    fn mark_awake(&mut self, a: usize) {
        let n = self.net.areas[a].nodes();
        let asleep = &self.areas[a].asleep;
        for (i, &s) in asleep.iter().enumerate().take(n) {
            self.compute[i] = s == 0
                || self.net.classes.iter().filter(|c| c.to == a).any(|c| {
                    let moved = &self.areas[c.from].moved;
                    c.csr.row(i).any(|l| {
                        super::extras::input_moved(moved[c.csr.col_idx[l] as usize], c.delay, s)
                    })
                });
        }
    }

    pub fn network(&self) -> &Network {
        &self.net
    }

    /// The state of one area, borrowed.
    pub fn area(&self, area: usize) -> &AreaState {
        &self.areas[area]
    }

    /// Section 3 for area `a` at cycle `t`, reading the snapshot (and the
    /// rings of delayed classes), with its subnodes (section 10) and
    /// sleeping nodes (section 12).
    fn update_area(&mut self, a: usize, t: u64) {
        let n = self.net.areas[a].nodes();
        let eps = self.net.areas[a].stable_difference;
        if eps.is_some() {
            self.mark_awake(a);
        } else {
            self.compute[..n].fill(true);
        }
        let mut exc = std::mem::take(&mut self.exc);
        let mut inh = std::mem::take(&mut self.inh);
        exc[..n].fill(0.0);
        inh[..n].fill(0.0);
        let subs = self.net.areas[a].subnodes.len();
        let mut x = vec![vec![0.0f32; n]; subs];
        // 1. Input: per class, the thresholded weighted sum, scaled by w_k,
        // into A_i, I_i or the class' subnode.
        for k in 0..self.net.classes.len() {
            let class = &self.net.classes[k];
            if class.to != a {
                continue;
            }
            let pre = self.pre_of(k);
            let csr = &class.csr;
            let sum = match (class.subnode, class.sign) {
                (Some(m), _) => &mut x[m][..],
                (None, Sign::Excitatory) => &mut exc[..n],
                (None, Sign::Inhibitory) => &mut inh[..n],
            };
            for (i, acc) in sum.iter_mut().enumerate() {
                if !self.compute[i] {
                    continue;
                }
                let mut s = 0.0f32;
                for l in csr.row(i) {
                    let o = pre[csr.col_idx[l] as usize];
                    s += equations::thresholded(csr.weights[l], o, class.threshold);
                }
                *acc += class.scale * s;
            }
        }
        // 2-6. The node update.
        let area = &self.net.areas[a];
        let p = &area.neuron;
        let st = &mut self.areas[a];
        let mut awake = 0;
        for i in 0..n {
            if !self.compute[i] {
                continue;
            }
            awake += 1;
            let before = eps.map(|_| node_stages(st, i));
            let (ai, ii) =
                equations::subnode_inputs(&area.subnodes, &mut st.subnodes, &x, i, exc[i], inh[i]);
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
            let r_before = st.refractory[i];
            let next = equations::update_node(p, prev, ai, ii, noise);
            st.net_input[i] = ai;
            st.inhibition[i] = ii;
            st.activation[i] = next.activation;
            st.output[i] = next.output;
            st.depression[i] = next.depression;
            st.average[i] = next.average;
            st.refractory[i] = next.refractory;
            if let (Some(eps), Some(before)) = (eps, before) {
                let stable = p.noise.sd <= 0.0
                    && r_before == next.refractory
                    && super::extras::changed_less_than(eps, &before, &node_stages(st, i));
                st.asleep[i] = if stable { t + 1 } else { 0 };
            }
        }
        self.awake[a] = awake;
        self.exc = exc;
        self.inh = inh;
    }

    /// Section 4 for class `k`: post = s*_i as it stands now, pre = the
    /// start-of-phase snapshot.
    fn learn_class(&mut self, k: usize) {
        let class = &mut self.net.classes[k];
        let Some(learn) = class.learn.as_ref() else {
            return;
        };
        let l = LearnParams::from(learn);
        let (from, to) = (class.from, class.to);
        let pre = if class.delay == 0 {
            &self.snapshot[from]
        } else {
            &self.rings[from][class.delay as usize]
        };
        let (post, asleep) = {
            let st = &mut self.areas[to];
            (&st.average, &mut st.asleep)
        };
        let csr = &mut class.csr;
        for (i, &post_i) in post.iter().enumerate().take(csr.rows) {
            let mut changed = false;
            for idx in csr.row_ptr[i] as usize..csr.row_ptr[i + 1] as usize {
                let o = pre[csr.col_idx[idx] as usize];
                let w = equations::learn_weight(&l, csr.weights[idx], post_i, o);
                changed |= w.to_bits() != csr.weights[idx].to_bits();
                csr.weights[idx] = w;
            }
            // A changed weight is a changed input: the node wakes (section 12).
            if changed && !asleep.is_empty() {
                asleep[i] = 0;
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
        // The rings take this cycle's snapshot; sleeping areas' sources
        // are watched (equations.md sections 11, 12).
        for a in 0..self.net.areas.len() {
            super::extras::rotate(&mut self.rings[a], &self.snapshot[a]);
            if let Some(eps) = self.watch[a] {
                let st = &mut self.areas[a];
                super::extras::watch(eps, &self.snapshot[a], &mut st.rho, &mut st.moved, t);
            }
        }
        for a in 0..self.net.areas.len() {
            let area = &self.net.areas[a];
            self.awake[a] = 0;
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
        Ok(host_state(&self.areas, &self.rings, &self.net))
    }

    fn awake(&mut self) -> Result<Vec<usize>, EngineError> {
        Ok(self.awake.clone())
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
        let mut state = state.clone();
        super::extras::complete(&self.net, &mut state);
        self.rings = super::extras::initial_rings(&self.net, &state);
        for s in &mut state.areas {
            s.history = Vec::new();
        }
        self.areas = state.areas;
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

/// Node i's float stages and subnode states, for the sleeping rule.
pub(super) fn node_stages(st: &AreaState, i: usize) -> Vec<f32> {
    let mut v = vec![
        st.net_input[i],
        st.inhibition[i],
        st.activation[i],
        st.output[i],
        st.depression[i],
        st.average[i],
    ];
    v.extend(st.subnodes.iter().map(|u| u[i]));
    v
}
