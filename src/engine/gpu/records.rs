//! The kernels' parameter records made from a network: the area record of
//! a row chunk, a class' learning record and class-table entry, where a
//! batch's instance lies ([`InstanceAt`]), the dynamic-offset record
//! buffer they are packed into, and their re-upload when
//! [`Engine::set_parameters`](super::Engine::set_parameters) changes them.

use super::params::{AreaParams, ClassEntry, LearnDispatch, LearnRule};
use super::{batch, sliced, EngineError, GpuEngine};
use crate::model::Sign;
use crate::network::{Network, Parameters};

/// Where a row chunk lies: its area, first row and rows, and its area's
/// classes in the class table.
#[derive(Clone, Copy, Debug)]
pub(super) struct ChunkPlace {
    pub(super) area: usize,
    pub(super) start: usize,
    pub(super) rows: usize,
    pub(super) class_first: u32,
    pub(super) class_count: u32,
}

/// Whether class `k` learns inside its sink area's kernel: it learns on
/// the area's own schedule, learning is on and the area updates (any other
/// learning runs in its own kernel, as the reference runs it regardless of
/// the area's update). Never with subnodes, delays or sleeping nodes
/// (their learning runs in `learn_extras`, [`extras`]).
pub(super) fn fused_of(net: &Network, k: usize) -> bool {
    let c = &net.classes[k];
    let area = &net.areas[c.to];
    !net.uses_extras()
        && c.learning
        && area.updating
        && c.learn
            .as_ref()
            .is_some_and(|l| area.is_neural() && l.schedule == area.schedule)
}

/// The class table entry of class `k`.
pub(super) fn class_entry(net: &Network, node_offset: &[u64], k: usize) -> ClassEntry {
    let c = &net.classes[k];
    ClassEntry {
        source_node: node_offset[c.from] as u32,
        sign: (c.sign == Sign::Inhibitory) as u32,
        threshold: c.threshold,
        scale: c.scale,
        learn: learn_rule(c, fused_of(net, k)),
    }
}

/// A class' learning rule as the kernels read it (zero if it has none).
pub(super) fn learn_rule(c: &crate::network::ClassNet, fused: bool) -> LearnRule {
    c.learn
        .as_ref()
        .map_or(LearnRule::default(), |l| LearnRule {
            rule: l.rule,
            rate: l.rate,
            theta_post: l.theta_post,
            theta_pre: l.theta_pre,
            fused: fused as u32,
        })
}

/// The area kernel's record of one row chunk.
pub(super) fn area_record(
    net: &Network,
    node_offset: &[u64],
    total: u64,
    at: &ChunkPlace,
) -> AreaParams {
    let a = at.area;
    let p = &net.areas[a].neuron;
    AreaParams {
        node_offset: (node_offset[a] + at.start as u64) as u32,
        rows: at.rows as u32,
        first_node: at.start as u32,
        area_index: a as u32,
        total_nodes: total as u32,
        class_first: at.class_first,
        class_count: at.class_count,
        seed_lo: net.seed as u32,
        seed_hi: (net.seed >> 32) as u32,
        theta_inhibition: p.theta_inhibition,
        eps_inhibition: p.eps_inhibition,
        theta_output: p.theta_output,
        eps_output: p.eps_output,
        decay: p.decay,
        depression_growth: p.depression_growth,
        depression_decay: p.depression_decay,
        depression_threshold: p.depression_threshold,
        refractory_cycles: p.refractory_cycles,
        refractory_gain: p.refractory_gain(),
        average_damping: p.average_damping,
        noise_mean: p.noise.mean,
        noise_sd: p.noise.sd,
        _pad0: 0,
        _pad1: 0,
    }
}

/// The learning kernel's record of class `k` (slot pointers at
/// `row_ptr_base`) in one row chunk.
pub(super) fn learn_record(
    net: &Network,
    node_offset: &[u64],
    at: &ChunkPlace,
    k: usize,
    row_ptr_base: usize,
) -> LearnDispatch {
    let c = &net.classes[k];
    LearnDispatch {
        sink_node: (node_offset[at.area] + at.start as u64) as u32,
        source_node: node_offset[c.from] as u32,
        rows: at.rows as u32,
        row_ptr_base: row_ptr_base as u32,
        learn: learn_rule(c, false),
    }
}

/// Where instance `b` of a batch of `batch` lies ([`batch`] describes the
/// layout): its nodes after `b` instances' `nodes`, its class-table entries
/// after `b` instances' `classes` (the kernels find its weights from the
/// buffers' lengths: `instance_weight_base` in common.wgsl). Applied to the
/// records of one instance's network, so instance 0 of a batch of one is
/// the single engine's records unchanged.
#[derive(Clone, Copy, Debug)]
pub(super) struct InstanceAt {
    pub(super) b: u64,
    pub(super) batch: u64,
    pub(super) nodes: u64,
    pub(super) classes: u64,
}

impl InstanceAt {
    pub(super) fn area(&self, mut ap: AreaParams) -> AreaParams {
        ap.node_offset += (self.b * self.nodes) as u32;
        ap.total_nodes = (self.batch * self.nodes) as u32;
        ap.class_first += (self.b * self.classes) as u32;
        ap
    }

    pub(super) fn learn(&self, mut lp: LearnDispatch) -> LearnDispatch {
        lp.sink_node += (self.b * self.nodes) as u32;
        lp.source_node += (self.b * self.nodes) as u32;
        lp
    }

    pub(super) fn class(&self, mut e: ClassEntry) -> ClassEntry {
        e.source_node += (self.b * self.nodes) as u32;
        e
    }
}

/// Every dynamic-offset record (area chunks, learning, scan) of one
/// engine, each at a multiple of `stride` (the adapter's offset
/// alignment).
pub(super) struct Records {
    pub(super) bytes: Vec<u8>,
    stride: u64,
}

impl Records {
    pub(super) fn new(stride: u64) -> Records {
        Records {
            bytes: Vec::new(),
            stride,
        }
    }

    /// Appends one record (or a batch's array of them); its offset.
    pub(super) fn push(&mut self, bytes: &[u8]) -> u32 {
        let off = self.bytes.len() as u64;
        self.bytes.extend_from_slice(bytes);
        let end = super::align_up(self.bytes.len() as u64, self.stride);
        self.bytes.resize(end as usize, 0);
        off as u32
    }
}

impl GpuEngine {
    pub(super) fn instance(&self, b: usize) -> InstanceAt {
        InstanceAt {
            b: b as u64,
            batch: self.batch,
            nodes: self.total_nodes,
            classes: self.class_entries,
        }
    }

    /// Every parameter record of instance `b` that `set_parameters` may
    /// change, as `(buffer offset, bytes)` made from its network as it
    /// stands: the area chunk records and learning records (in `params`),
    /// then the class table entries (in `class_table`, `table` true).
    pub(super) fn parameter_records(&self, b: usize) -> Vec<(bool, u64, Vec<u8>)> {
        let net = &self.nets[b];
        let inst = self.instance(b);
        let area_size = std::mem::size_of::<AreaParams>() as u64;
        let learn_size = std::mem::size_of::<LearnDispatch>() as u64;
        let mut out = Vec::new();
        for area in &self.areas {
            for ch in &area.chunks {
                let ap = area_record(net, &self.node_offset, self.total_nodes, &ch.place);
                let ap = inst.area(ap);
                out.push((
                    false,
                    ch.param_offset as u64 + b as u64 * area_size,
                    bytemuck::bytes_of(&ap).to_vec(),
                ));
            }
        }
        for (k, c) in self.classes.iter().enumerate() {
            let chunks = &self.areas[c.area].chunks;
            for (ch, &off) in chunks.iter().zip(&c.learn_offsets) {
                let words = sliced::pointer_words(ch.place.rows);
                let lp = learn_record(net, &self.node_offset, &ch.place, k, c.slot * words);
                let lp = inst.learn(lp);
                let off = off as u64 + b as u64 * learn_size;
                out.push((false, off, bytemuck::bytes_of(&lp).to_vec()));
            }
            let entry = inst.class(class_entry(net, &self.node_offset, k));
            let index = b as u64 * self.class_entries + c.table_index as u64;
            let at = index * std::mem::size_of::<ClassEntry>() as u64;
            out.push((true, at, bytemuck::bytes_of(&entry).to_vec()));
        }
        out
    }

    /// [`Engine::set_parameters`] of instance `b`: into its network, and
    /// only the records whose bytes changed re-uploaded; queued before the
    /// next cycle's submission, so they hold from the next cycle on. In a
    /// batch, what decides the dispatches (schedules, switches, which
    /// classes have a rule) must stay the instances' common one.
    pub(super) fn set_parameters_of(
        &mut self,
        b: usize,
        p: &Parameters,
    ) -> Result<(), EngineError> {
        self.check()?;
        self.instance_check(b)?;
        p.check(&self.nets[b])?;
        if self.batch > 1 {
            batch::check_dispatch_unchanged(&self.nets[b], p)?;
        }
        let before = self.parameter_records(b);
        self.nets[b].set_parameters(p)?;
        for (k, c) in self.classes.iter_mut().enumerate() {
            c.fused = fused_of(&self.nets[0], k);
        }
        for (a, area) in self.areas.iter_mut().enumerate() {
            area.fused = self.classes.iter().any(|c| c.area == a && c.fused);
        }
        let after = self.parameter_records(b);
        for (old, (table, off, bytes)) in before.iter().zip(&after) {
            if old.2 != *bytes {
                let buf = if *table {
                    &self.class_table
                } else {
                    &self.params
                };
                self.queue.write_buffer(buf, *off, bytes);
            }
        }
        self.check()
    }
}
