//! The engine's state to and from the device: where each stage of each
//! area of each instance lies, the weights of a class chunk by chunk in
//! their sliced layout, and the reads and writes of
//! [`Engine::state`](super::Engine::state),
//! [`Engine::set_state`](super::Engine::set_state) and their relatives,
//! each in one round trip.

use super::sliced::Sliced;
use super::{EngineError, GpuEngine};
use crate::engine::cpu::check_state_shape;
use crate::state::{AreaState, Stage, State};

/// The constructor's step that fills the device: written whole for
/// instance 0, only what is per instance for the others (the shared
/// weights are instance 0's, which [`batch::check`] found equal to all).
#[derive(Clone, Copy, PartialEq)]
pub(super) enum Weights {
    All,
    PerInstanceOnly,
}

impl GpuEngine {
    /// The sliced layout of one class' links in each chunk (as
    /// [`weight_regions`](Self::weight_regions) lists the chunks), rebuilt
    /// from the host CSR: O(rows), so it need not be kept.
    pub(super) fn weight_layouts(&self, class: usize) -> Vec<Sliced> {
        let c = &self.classes[class];
        let row_ptr = &self.nets[0].classes[class].csr.row_ptr;
        self.areas[c.area]
            .chunks
            .iter()
            .map(|ch| Sliced::new(&row_ptr[ch.first_row..=ch.first_row + ch.rows as usize]))
            .collect()
    }

    /// Device values of one class' weights, region by region as
    /// [`weight_regions`](Self::weight_regions) reads them, in CSR order.
    pub(super) fn weights_from_device(&self, class: usize, regions: &[Vec<u8>]) -> Vec<f32> {
        self.weight_layouts(class)
            .iter()
            .zip(regions)
            .flat_map(|(layout, bytes)| layout.from_device(&floats(bytes)))
            .collect()
    }

    /// The device regions `(buffer, byte offset, bytes)` of one class'
    /// weights as instance `b` sees them, one per chunk in row order;
    /// within a region the links lie in the chunk's sliced layout.
    pub(super) fn weight_regions(&self, b: usize, class: usize) -> Vec<(wgpu::Buffer, u64, u64)> {
        let c = &self.classes[class];
        self.areas[c.area]
            .chunks
            .iter()
            .map(|ch| {
                let (base, len) = ch.slots[c.slot];
                let at = base + b as u64 * ch.weight_stride;
                (ch.weights.clone(), 4 * at, 4 * len)
            })
            .collect()
    }

    /// Whether the instances of the batch share class `class`' weights
    /// (one copy on the device).
    pub(super) fn shared_weights(&self, class: usize) -> bool {
        let c = &self.classes[class];
        self.batch > 1
            && self.areas[c.area]
                .chunks
                .iter()
                .any(|ch| ch.weight_stride == 0 && ch.links > 0)
    }

    pub(super) fn area_check(&self, area: usize) -> Result<(), EngineError> {
        if area >= self.nets[0].areas.len() {
            return Err(EngineError::BadState(format!("no area {area}")));
        }
        Ok(())
    }

    pub(super) fn instance_check(&self, b: usize) -> Result<(), EngineError> {
        if b as u64 >= self.batch {
            return Err(EngineError::BadState(format!(
                "no instance {b} (the batch has {})",
                self.batch
            )));
        }
        Ok(())
    }

    /// The buffer and byte offset of one stage of one area of instance `b`.
    pub(super) fn stage_region(
        &self,
        b: usize,
        area: usize,
        stage: Stage,
    ) -> (&wgpu::Buffer, u64, u64) {
        let off = 4 * (b as u64 * self.total_nodes + self.node_offset[area]);
        let n = 4 * self.nets[0].areas[area].nodes() as u64;
        let s = &self.state;
        match stage {
            Stage::NetInput => (&s.sums, off, n),
            Stage::Inhibition => (&s.sums, 4 * self.batch * self.total_nodes + off, n),
            Stage::Activation => (&s.activation, off, n),
            Stage::Output => (&s.output, off, n),
            Stage::Depression => (&s.depression, off, n),
            Stage::Average => (&s.average, off, n),
            Stage::Refractory => (&s.refractory, off, n),
        }
    }

    /// [`Engine::set_output`](crate::engine::Engine::set_output) of instance `b` (a batch's instances get
    /// their own inputs; `nsp bench --batch`).
    pub fn set_output_of(
        &mut self,
        b: usize,
        area: usize,
        values: &[f32],
    ) -> Result<(), EngineError> {
        self.check()?;
        self.instance_check(b)?;
        self.area_check(area)?;
        let a = &self.nets[0].areas[area];
        if values.len() != a.nodes() {
            return Err(EngineError::BadState(format!(
                "area {} has {} nodes, got {} values",
                a.name,
                a.nodes(),
                values.len()
            )));
        }
        if !values.is_empty() {
            let (buf, off, _) = self.stage_region(b, area, Stage::Output);
            self.queue
                .write_buffer(buf, off, bytemuck::cast_slice(values));
        }
        self.check()
    }

    /// [`Engine::read_stages`] of instance `b`: one copy and one map.
    pub(super) fn read_stages_of(
        &mut self,
        b: usize,
        items: &[(usize, Stage)],
    ) -> Result<Vec<Vec<f32>>, EngineError> {
        self.instance_check(b)?;
        for &(area, _) in items {
            self.area_check(area)?;
        }
        let owned: Vec<(wgpu::Buffer, u64, u64)> = items
            .iter()
            .map(|&(area, stage)| {
                let (buf, off, n) = self.stage_region(b, area, stage);
                (buf.clone(), off, n)
            })
            .collect();
        let regions: Vec<(&wgpu::Buffer, u64, u64)> =
            owned.iter().map(|(b, o, n)| (b, *o, *n)).collect();
        let bytes = self.read_regions(&regions)?;
        Ok(items
            .iter()
            .zip(bytes)
            .map(|(&(_, stage), bytes)| stage_values(stage, &bytes))
            .collect())
    }

    /// [`Engine::read_weights`] of instance `b`.
    pub(super) fn read_weights_of(
        &mut self,
        b: usize,
        class: usize,
    ) -> Result<Vec<f32>, EngineError> {
        self.instance_check(b)?;
        if class >= self.classes.len() {
            return Err(EngineError::BadState(format!("no class {class}")));
        }
        let bufs = self.weight_regions(b, class);
        let regions: Vec<(&wgpu::Buffer, u64, u64)> =
            bufs.iter().map(|(b, o, n)| (b, *o, *n)).collect();
        let bytes = self.read_regions(&regions)?;
        Ok(self.weights_from_device(class, &bytes))
    }

    /// [`Engine::state`] of instance `b`, in one round trip.
    pub(super) fn state_of(&mut self, b: usize) -> Result<State, EngineError> {
        self.instance_check(b)?;
        let s = &self.state;
        let nb = 4 * self.total_nodes;
        let at = b as u64 * nb;
        let mut bufs: Vec<(wgpu::Buffer, u64, u64)> = vec![
            (s.sums.clone(), at, nb),
            (s.sums.clone(), self.batch * nb + at, nb),
            (s.activation.clone(), at, nb),
            (s.output.clone(), at, nb),
            (s.depression.clone(), at, nb),
            (s.average.clone(), at, nb),
            (s.refractory.clone(), at, nb),
        ];
        let per_class: Vec<usize> = (0..self.classes.len())
            .map(|k| {
                let r = self.weight_regions(b, k);
                let n = r.len();
                bufs.extend(r);
                n
            })
            .collect();
        let regions: Vec<(&wgpu::Buffer, u64, u64)> =
            bufs.iter().map(|(b, o, n)| (b, *o, *n)).collect();
        let mut data = self.read_regions(&regions)?.into_iter();
        let mut next = || floats(&data.next().unwrap_or_default());
        let (net_input, inhibition, act, out, dep, avg) =
            (next(), next(), next(), next(), next(), next());
        let refr: Vec<u32> = bytemuck::pod_collect_to_vec(&data.next().unwrap_or_default());
        let mut areas: Vec<AreaState> = self.nets[0]
            .areas
            .iter()
            .enumerate()
            .map(|(a, area)| {
                let r = self.node_offset[a] as usize..self.node_offset[a] as usize + area.nodes();
                AreaState {
                    net_input: net_input[r.clone()].to_vec(),
                    inhibition: inhibition[r.clone()].to_vec(),
                    activation: act[r.clone()].to_vec(),
                    output: out[r.clone()].to_vec(),
                    depression: dep[r.clone()].to_vec(),
                    average: avg[r.clone()].to_vec(),
                    refractory: refr[r].to_vec(),
                    ..AreaState::new(0, 0.0)
                }
            })
            .collect();
        let weights = per_class
            .iter()
            .enumerate()
            .map(|(k, &n)| {
                let chunks: Vec<Vec<u8>> =
                    (0..n).map(|_| data.next().unwrap_or_default()).collect();
                self.weights_from_device(k, &chunks)
            })
            .collect();
        self.read_extras(&mut areas)?;
        Ok(State { areas, weights })
    }

    /// Writes instance `b`'s state; its weights only where they are its
    /// own, unless `weights` is [`Weights::All`].
    pub(super) fn write_state(
        &mut self,
        b: usize,
        state: &State,
        weights: Weights,
    ) -> Result<(), EngineError> {
        self.check()?;
        self.instance_check(b)?;
        check_state_shape(&self.nets[b], state)?;
        // First, as it is the one part that may still refuse the state.
        self.write_extras(state)?;
        let n = self.total_nodes as usize;
        let mut sums = vec![0f32; 2 * n];
        let mut act = vec![0f32; n];
        let mut out = vec![0f32; n];
        let mut dep = vec![0f32; n];
        let mut avg = vec![0f32; n];
        let mut refr = vec![0u32; n];
        for (a, st) in state.areas.iter().enumerate() {
            let o = self.node_offset[a] as usize;
            let m = st.nodes();
            sums[o..o + m].copy_from_slice(&st.net_input);
            sums[n + o..n + o + m].copy_from_slice(&st.inhibition);
            act[o..o + m].copy_from_slice(&st.activation);
            out[o..o + m].copy_from_slice(&st.output);
            dep[o..o + m].copy_from_slice(&st.depression);
            avg[o..o + m].copy_from_slice(&st.average);
            refr[o..o + m].copy_from_slice(&st.refractory);
        }
        if n > 0 {
            let s = &self.state;
            let q = &self.queue;
            let at = 4 * (b * n) as u64;
            let inh = 4 * (self.batch as usize * n) as u64 + at;
            q.write_buffer(&s.sums, at, bytemuck::cast_slice(&sums[..n]));
            q.write_buffer(&s.sums, inh, bytemuck::cast_slice(&sums[n..]));
            q.write_buffer(&s.activation, at, bytemuck::cast_slice(&act));
            q.write_buffer(&s.output, at, bytemuck::cast_slice(&out));
            q.write_buffer(&s.depression, at, bytemuck::cast_slice(&dep));
            q.write_buffer(&s.average, at, bytemuck::cast_slice(&avg));
            q.write_buffer(&s.refractory, at, bytemuck::cast_slice(&refr));
        }
        for (k, w) in state.weights.iter().enumerate() {
            if weights == Weights::PerInstanceOnly && self.shared_weights(k) {
                continue;
            }
            let mut at = 0usize;
            let layouts = self.weight_layouts(k);
            for ((buf, off, bytes), layout) in self.weight_regions(b, k).into_iter().zip(&layouts) {
                let m = bytes as usize / 4;
                if m > 0 {
                    let device = layout.to_device(&w[at..at + m]);
                    self.queue
                        .write_buffer(&buf, off, bytemuck::cast_slice(&device));
                }
                at += m;
            }
        }
        self.check()
    }

    /// [`Engine::set_state`] of instance `b`. In a batch, weights the
    /// instances share (their classes do not learn) must be given as they
    /// are: one instance cannot change them for all.
    pub(super) fn set_state_of(&mut self, b: usize, state: &State) -> Result<(), EngineError> {
        self.instance_check(b)?;
        check_state_shape(&self.nets[b], state)?;
        if self.batch == 1 {
            return self.write_state(b, state, Weights::All);
        }
        for k in 0..self.classes.len() {
            if self.shared_weights(k) {
                let now = self.read_weights_of(b, k)?;
                let same = now.len() == state.weights[k].len()
                    && now
                        .iter()
                        .zip(&state.weights[k])
                        .all(|(x, y)| x.to_bits() == y.to_bits());
                if !same {
                    return Err(EngineError::BadState(format!(
                        "class {}: the batch's instances share its weights (it does not learn); one instance cannot set them",
                        self.nets[0].classes[k].name
                    )));
                }
            }
        }
        self.write_state(b, state, Weights::PerInstanceOnly)
    }
}

fn floats(bytes: &[u8]) -> Vec<f32> {
    bytemuck::pod_collect_to_vec(bytes)
}

/// A stage's values as read back (the refractory counter is a u32).
fn stage_values(stage: Stage, bytes: &[u8]) -> Vec<f32> {
    match stage {
        Stage::Refractory => bytemuck::pod_collect_to_vec::<u8, u32>(bytes)
            .into_iter()
            .map(|r| r as f32)
            .collect(),
        _ => floats(bytes),
    }
}
