//! Upload and chunk packing: the device buffers of a network (the state,
//! and per sink area its incoming classes' links packed class by class
//! into row chunks no larger than the binding limit), with their bind
//! groups and parameter records ([`super::records`]). Every buffer made
//! here is counted ([`GpuEngine::allocated_bytes`](super::GpuEngine::allocated_bytes)).

use super::params::{AreaParams, ClassEntry, LearnDispatch};
use super::pipelines::{whole, Layouts};
use super::records::{self, ChunkPlace, InstanceAt, Records};
use super::sliced::{self, Sliced};
use super::{batch, EngineError};
use crate::network::Network;
use std::cell::Cell;

/// Makes the engine's storage buffers and counts their bytes.
pub(super) struct Alloc<'a> {
    pub(super) device: &'a wgpu::Device,
    pub(super) queue: &'a wgpu::Queue,
    /// Bytes of every buffer made so far.
    pub(super) bytes: Cell<u64>,
}

impl<'a> Alloc<'a> {
    pub(super) fn new(device: &'a wgpu::Device, queue: &'a wgpu::Queue) -> Alloc<'a> {
        Alloc {
            device,
            queue,
            bytes: Cell::new(0),
        }
    }

    /// An empty storage buffer of `bytes` (at least 4), copyable both ways.
    pub(super) fn buffer(&self, label: &str, bytes: u64) -> wgpu::Buffer {
        self.bytes.set(self.bytes.get() + bytes.max(4));
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: bytes.max(4),
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_DST
                | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        })
    }

    /// A storage buffer holding `data`.
    pub(super) fn upload(&self, label: &str, data: &[u8]) -> wgpu::Buffer {
        let b = self.buffer(label, data.len() as u64);
        if !data.is_empty() {
            self.queue.write_buffer(&b, 0, data);
        }
        b
    }
}

/// One row chunk of one sink area's incoming links on the device, each
/// class' links in the sliced layout ([`sliced`]).
pub(super) struct Chunk {
    /// What its parameter records are made from.
    pub(super) place: ChunkPlace,
    /// The area's first row in the chunk.
    pub(super) first_row: usize,
    /// Sink rows in the chunk.
    pub(super) rows: u32,
    pub(super) weights: wgpu::Buffer,
    /// Links of the chunk (all its classes).
    pub(super) links: u64,
    /// Weights between two instances' copies: `links` where a batch's
    /// instances learn these weights, 0 where they share one copy.
    pub(super) weight_stride: u64,
    /// Row pointers, columns, weights (read-only): the area kernel.
    pub(super) bind_read: wgpu::BindGroup,
    /// The same with writable weights: learning (if a class learns).
    pub(super) bind_learn: Option<wgpu::BindGroup>,
    /// Dynamic offset of the chunk's [`AreaParams`] records, one per
    /// instance.
    pub(super) param_offset: u32,
    /// Per class slot: first link in the chunk and links.
    pub(super) slots: Vec<(u64, u64)>,
}

/// A sink area's incoming links: the row chunks, and whether a class
/// learns inside the area kernel (the `area_learning` pipeline).
pub(super) struct AreaGpu {
    pub(super) chunks: Vec<Chunk>,
    pub(super) fused: bool,
}

/// Where a class lives: its sink area, its slot there, whether its
/// learning is fused into the area kernel, and per chunk the dynamic
/// offset of its [`LearnDispatch`] records (one per instance).
pub(super) struct ClassGpu {
    pub(super) area: usize,
    pub(super) slot: usize,
    /// Its entry in the class table.
    pub(super) table_index: u32,
    pub(super) fused: bool,
    pub(super) learn_offsets: Vec<u32>,
}

/// Storage buffers of the state, each covering every area's nodes of
/// every instance (instance `b`'s nodes from `b * N`).
pub(super) struct StateBuffers {
    pub(super) snapshot: wgpu::Buffer,
    /// A_i at `[0, B N)`, I_i at `[B N, 2 B N)` (B instances of N nodes).
    pub(super) sums: wgpu::Buffer,
    pub(super) activation: wgpu::Buffer,
    pub(super) output: wgpu::Buffer,
    pub(super) depression: wgpu::Buffer,
    pub(super) average: wgpu::Buffer,
    pub(super) refractory: wgpu::Buffer,
}

impl StateBuffers {
    /// The state buffers of `nb` bytes a stage (B instances of N nodes).
    pub(super) fn new(alloc: &Alloc<'_>, nb: u64) -> StateBuffers {
        StateBuffers {
            snapshot: alloc.buffer("snapshot", nb),
            sums: alloc.buffer("sums", 2 * nb),
            activation: alloc.buffer("activation", nb),
            output: alloc.buffer("output", nb),
            depression: alloc.buffer("depression", nb),
            average: alloc.buffer("average", nb),
            refractory: alloc.buffer("refractory", nb),
        }
    }
}

/// The packed links of every sink area, where each class lives, and the
/// class table of every instance (instance 0's entries first).
pub(super) struct Packed {
    pub(super) areas: Vec<AreaGpu>,
    pub(super) classes: Vec<ClassGpu>,
    pub(super) class_table: Vec<ClassEntry>,
}

/// What packing a batch's links needs to know.
pub(super) struct Packer<'a> {
    pub(super) nets: &'a [Network],
    pub(super) node_offset: &'a [u64],
    /// Nodes of one instance (N).
    pub(super) total: u64,
    /// Largest column or weight buffer of one chunk, in bytes.
    pub(super) chunk_limit: u64,
    pub(super) binding_limit: u64,
    pub(super) adapter_name: &'a str,
    pub(super) alloc: &'a Alloc<'a>,
    pub(super) layouts: &'a Layouts,
}

impl Packer<'_> {
    fn at(&self, b: usize) -> InstanceAt {
        InstanceAt {
            b: b as u64,
            batch: self.nets.len() as u64,
            nodes: self.total,
            classes: self.nets[0].classes.len() as u64,
        }
    }

    /// Per sink area: its classes in network order (slots), their
    /// class-table entries, and the packed links per row chunk; then the
    /// other instances' class tables in instance 0's order.
    pub(super) fn pack(&self, records: &mut Records) -> Result<Packed, EngineError> {
        let net = &self.nets[0];
        let mut class_table: Vec<ClassEntry> = Vec::new();
        let mut classes: Vec<Option<ClassGpu>> = (0..net.classes.len()).map(|_| None).collect();
        let mut areas = Vec::with_capacity(net.areas.len());
        for a in 0..net.areas.len() {
            let slots: Vec<usize> = (0..net.classes.len())
                .filter(|&k| net.classes[k].to == a)
                .collect();
            let class_first = class_table.len() as u32;
            for (j, &k) in slots.iter().enumerate() {
                class_table.push(records::class_entry(net, self.node_offset, k));
                classes[k] = Some(ClassGpu {
                    area: a,
                    slot: j,
                    table_index: class_table.len() as u32 - 1,
                    fused: records::fused_of(net, k),
                    learn_offsets: Vec::new(),
                });
            }
            let chunks = self.pack_area(a, &slots, class_first, &mut classes, records)?;
            let fused = slots
                .iter()
                .any(|&k| classes[k].as_ref().is_some_and(|c| c.fused));
            areas.push(AreaGpu { chunks, fused });
        }
        let classes: Vec<ClassGpu> = classes
            .into_iter()
            .map(|c| c.expect("every class has a sink"))
            .collect();
        self.other_instances(&classes, &mut class_table);
        Ok(Packed {
            areas,
            classes,
            class_table,
        })
    }

    /// The class-table entries of instances 1.. after instance 0's, in
    /// instance 0's table order.
    fn other_instances(&self, classes: &[ClassGpu], class_table: &mut Vec<ClassEntry>) {
        let mut ks: Vec<(u32, usize)> = classes
            .iter()
            .enumerate()
            .map(|(k, c)| (c.table_index, k))
            .collect();
        ks.sort_unstable();
        for (b, inst) in self.nets.iter().enumerate().skip(1) {
            for &(_, k) in &ks {
                let e = records::class_entry(inst, self.node_offset, k);
                class_table.push(self.at(b).class(e));
            }
        }
    }

    /// Area `a`'s row chunks over the links of all its classes (`slots`)
    /// together, each no larger than the chunk limit.
    fn pack_area(
        &self,
        a: usize,
        slots: &[usize],
        class_first: u32,
        classes: &mut [Option<ClassGpu>],
        records: &mut Records,
    ) -> Result<Vec<Chunk>, EngineError> {
        let net = &self.nets[0];
        let n = net.areas[a].nodes();
        let mut merged_ptr = vec![0u32; n + 1];
        for &k in slots {
            for (m, r) in merged_ptr.iter_mut().zip(net.classes[k].csr.row_ptr.iter()) {
                *m += r;
            }
        }
        let mut merged = crate::csr::Csr::empty(n, 0);
        merged.row_ptr = merged_ptr.into();
        let mut chunks = Vec::new();
        for (start, end) in merged.chunks(self.chunk_limit as usize) {
            let place = ChunkPlace {
                area: a,
                start,
                rows: end - start,
                class_first,
                class_count: slots.len() as u32,
            };
            chunks.push(self.pack_chunk(&place, slots, classes, records)?);
        }
        Ok(chunks)
    }

    /// The row pointers (each class' sliced pointer words, absolute in the
    /// chunk) and columns of one chunk, and per class slot its first link
    /// and links.
    fn chunk_links(
        &self,
        place: &ChunkPlace,
        slots: &[usize],
    ) -> (Vec<u32>, Vec<u32>, Vec<(u64, u64)>) {
        let (start, end) = (place.start, place.start + place.rows);
        let words = sliced::pointer_words(place.rows);
        let mut row_ptr: Vec<u32> = Vec::with_capacity(slots.len() * words);
        let mut cols: Vec<u32> = Vec::new();
        let mut chunk_slots = Vec::with_capacity(slots.len());
        for &k in slots {
            let csr = &self.nets[0].classes[k].csr;
            let (lo, hi) = (csr.row_ptr[start] as usize, csr.row_ptr[end] as usize);
            let base = cols.len() as u32;
            let layout = Sliced::new(&csr.row_ptr[start..=end]);
            row_ptr.extend(layout.pointers.iter().map(|&p| base + p));
            chunk_slots.push((base as u64, (hi - lo) as u64));
            cols.extend(layout.to_device(&csr.col_idx[lo..hi]));
        }
        (row_ptr, cols, chunk_slots)
    }

    /// One chunk on the device: its links, its weights (filled by the
    /// initial `set_state`: one copy, or one per instance where a batch
    /// learns them), bind groups and records.
    fn pack_chunk(
        &self,
        place: &ChunkPlace,
        slots: &[usize],
        classes: &mut [Option<ClassGpu>],
        records: &mut Records,
    ) -> Result<Chunk, EngineError> {
        let (net, a) = (&self.nets[0], place.area);
        let (row_ptr, cols, chunk_slots) = self.chunk_links(place, slots);
        let biggest = 4 * (cols.len().max(row_ptr.len()) as u64);
        if biggest > self.binding_limit || cols.len() as u64 > u32::MAX as u64 / 2 {
            return Err(EngineError::Device(format!(
                "area {} has a row chunk of {} links ({} pointer words), above {}'s binding limit of {} bytes",
                net.areas[a].name,
                cols.len(),
                row_ptr.len(),
                self.adapter_name,
                self.binding_limit
            )));
        }
        let rp = self.alloc.upload("row_ptr", bytemuck::cast_slice(&row_ptr));
        let ci = self.alloc.upload("col_idx", bytemuck::cast_slice(&cols));
        let bsize = self.nets.len() as u64;
        let links = cols.len() as u64;
        let weight_stride = if batch::per_instance_weights(net, a, bsize as usize) {
            links
        } else {
            0
        };
        let copies = if weight_stride > 0 { bsize } else { 1 };
        let wt = self.alloc.buffer("weights", 4 * links * copies);
        self.push_learn_records(place, slots, classes, records);
        let ap: Vec<AreaParams> = (0..self.nets.len())
            .map(|b| {
                let r = records::area_record(&self.nets[b], self.node_offset, self.total, place);
                self.at(b).area(r)
            })
            .collect();
        let device = self.alloc.device;
        let bind = |layout: &wgpu::BindGroupLayout, label: &str| {
            device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(label),
                layout,
                entries: &[whole(&rp, 0), whole(&ci, 1), whole(&wt, 2)],
            })
        };
        Ok(Chunk {
            place: *place,
            first_row: place.start,
            rows: place.rows as u32,
            bind_read: bind(&self.layouts.csr_read, "csr read"),
            // Made for every chunk: learning switched on at run time
            // needs it.
            bind_learn: Some(bind(&self.layouts.csr_learn, "csr learn")),
            weights: wt,
            links,
            weight_stride,
            param_offset: records.push(bytemuck::cast_slice(&ap)),
            slots: chunk_slots,
        })
    }

    /// Every class of the chunk gets a learning record, so that a rule
    /// given at run time (`set_parameters`) needs no new record.
    fn push_learn_records(
        &self,
        place: &ChunkPlace,
        slots: &[usize],
        classes: &mut [Option<ClassGpu>],
        records: &mut Records,
    ) {
        let words = sliced::pointer_words(place.rows);
        for (j, &k) in slots.iter().enumerate() {
            let lp: Vec<LearnDispatch> = (0..self.nets.len())
                .map(|b| {
                    let lp =
                        records::learn_record(&self.nets[b], self.node_offset, place, k, j * words);
                    self.at(b).learn(lp)
                })
                .collect();
            let off = records.push(bytemuck::cast_slice(&lp));
            if let Some(cg) = classes[k].as_mut() {
                cg.learn_offsets.push(off);
            }
        }
    }
}
