//! The GPU engine: equations.md sections 3-5 as WGSL compute kernels on
//! wgpu, equal to the CPU reference ([`super::cpu::CpuEngine`]) to float
//! rounding. `docs/gpu.md` describes the buffers, the passes of a cycle,
//! chunking and synchronisation; `docs/architecture.md` lists each kernel
//! beside its CPU twin.
//!
//! State lives on the device: one storage buffer per stage holding every
//! area's nodes back to back (A and I share one `sums` buffer), a snapshot
//! of every output, and per sink area its incoming classes' CSR links packed
//! class by class into one set of buffers per row chunk. A cycle is one
//! command encoder: snapshot copy, one kernel per scheduled area chunk (net
//! input of every class, then the node update), learning per class chunk.
//! `run` encodes many cycles per submission; reads happen only on request.
//!
//! The rooms: [`adapter`] (which adapter), [`shaders`] (the WGSL files and
//! their checked imports) and `pipelines.rs` (layouts and pipelines),
//! `upload.rs` (buffers and chunk packing) with `records.rs` (the parameter
//! records), `cycle.rs` (encoding cycles), `state_io.rs` (state to and from
//! the device), `scan.rs` (the non-finite guard), `device.rs` (submit, wait,
//! poison, reads); [`extras`] (subnodes, delays, sleeping nodes),
//! [`batch`] (many instances), [`probe`] (`nsp bench`'s copy bandwidth).
//! This file: the engine, its construction in named steps and its
//! [`Engine`] impl.

pub mod adapter;
pub mod batch;
pub mod compare;
mod cycle;
mod device;
pub mod extras;
pub mod params;
mod pipelines;
pub mod probe;
mod records;
mod scan;
pub mod shaders;
pub mod sliced;
mod state_io;
mod upload;

pub use adapter::request_adapter;

use super::cpu::initial_state;
use super::{Engine, EngineError, NonFinite};
use crate::network::{Network, Parameters};
use crate::state::{Stage, State};
use params::{AreaParams, CycleParams, LearnDispatch, ScanParams};
use pipelines::{sized, whole, Layouts, Pipelines};
use records::Records;
use state_io::Weights;
use std::sync::Arc;
use std::time::Duration;
use upload::{Alloc, AreaGpu, ClassGpu, Packer, StateBuffers};

/// Threads per workgroup of every kernel (`WG` in common.wgsl).
pub const WORKGROUP: u32 = 64;

/// Storage buffers the area kernel binds (8 of state, 3 of links, 2 of
/// parameters); an adapter must allow this many per shader stage (WebGPU's
/// default is 8; native adapters allow 16 or more; lavapipe 32).
pub const STORAGE_BUFFERS_NEEDED: u32 = 13;

/// The complete WGSL source of every kernel without extras as the engine
/// compiles it, by name ([`shaders::KERNELS`]). `area` and
/// `area_learning` are one kernel, with read-only weights and with
/// learning fused in.
pub fn shader_sources() -> Vec<(&'static str, String)> {
    shaders::sources(false)
}

/// Options of the GPU engine.
#[derive(Clone, Debug)]
pub struct GpuOptions {
    /// Largest CSR column or weight buffer of one chunk, in bytes. `None`:
    /// the adapter's `max_storage_buffer_binding_size`. A smaller value
    /// (tests) splits each area's links into more row chunks; the adapter's limit
    /// always applies on top.
    pub max_binding_bytes: Option<u64>,
    /// Most cycles [`Engine::run`] encodes into one submission.
    pub max_cycles_per_submission: u32,
    /// Longest wait for one submission or readback before the engine gives
    /// up with an error (and refuses further work).
    pub timeout: Duration,
}

impl Default for GpuOptions {
    fn default() -> Self {
        GpuOptions {
            max_binding_bytes: None,
            max_cycles_per_submission: 64,
            timeout: Duration::from_secs(120),
        }
    }
}

/// The GPU engine. It owns the network (for schedules and shapes); the
/// weights that count are on the device.
pub struct GpuEngine {
    /// One network per instance (a batch of one: the engine's network);
    /// they share areas, classes, schedules and links ([`batch::check`]).
    nets: Vec<Network>,
    opts: GpuOptions,
    adapter_name: String,
    /// The adapter is a CPU (lavapipe): its memory is the host's.
    software: bool,
    device: wgpu::Device,
    queue: wgpu::Queue,
    /// Set by the device-lost and uncaptured-error callbacks or a timeout;
    /// once set, every call returns an error.
    poison: device::Poison,
    /// Nodes of one instance (N).
    total_nodes: u64,
    node_offset: Vec<u64>,
    /// Instances (B; 1 for a single run).
    batch: u64,
    /// Class table entries of one instance.
    class_entries: u64,
    state: StateBuffers,
    areas: Vec<AreaGpu>,
    classes: Vec<ClassGpu>,
    pipelines: Pipelines,
    bind_area_state: wgpu::BindGroup,
    bind_learn_state: wgpu::BindGroup,
    /// Group 2 of the area kernel (area chunk and cycle parameters).
    bind_area_params: wgpu::BindGroup,
    /// Group 2 of learning (learning class chunk parameters).
    bind_learn_params: wgpu::BindGroup,
    /// The class table (bound in `bind_area_state`), rewritten by
    /// `set_parameters`.
    class_table: wgpu::Buffer,
    /// Every dynamic uniform record (area chunks, learning, scan).
    params: wgpu::Buffer,
    cycles: wgpu::Buffer,
    cycle_slots: u32,
    /// Stride of the dynamic uniform records.
    stride: u64,
    max_groups: u32,
    /// The newest submission not yet waited for.
    in_flight: Option<wgpu::SubmissionIndex>,
    /// The readback buffer, kept for the next read of at most its size
    /// (an observer reads the same stages after every observed cycle).
    staging: Option<wgpu::Buffer>,
    /// The non-finite scan's regions and found indices.
    scan: scan::Scan,
    /// Group 1 of the scan (region parameters).
    bind_scan_params: wgpu::BindGroup,
    /// Bytes of every device buffer the engine holds.
    device_bytes: u64,
    /// Subnodes, delays and sleeping nodes, for a network with any.
    extras: Option<extras::Extras>,
    /// Each class' columns as the network had them (shared with the
    /// caller's topology, so no second copy): what
    /// [`Engine::set_class_links`] builds the engine again from.
    host_cols: Vec<Arc<[u32]>>,
}

/// The sizes the adapter's limits and the options decide.
struct Sizes {
    /// The largest storage binding (and buffer).
    binding_limit: u64,
    /// Largest column or weight buffer of one chunk, in bytes.
    chunk_limit: u64,
    /// Stride of the dynamic-offset records.
    stride: u64,
    max_groups: u32,
}

impl Sizes {
    fn of(limits: &wgpu::Limits, opts: &GpuOptions) -> Sizes {
        let binding_limit = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size);
        let chunk_limit = opts
            .max_binding_bytes
            .unwrap_or(u64::MAX)
            .min(binding_limit)
            .max(4);
        let align = limits
            .min_uniform_buffer_offset_alignment
            .max(limits.min_storage_buffer_offset_alignment);
        Sizes {
            binding_limit,
            chunk_limit,
            stride: align_up(256, align as u64),
            max_groups: limits.max_compute_workgroups_per_dimension.max(1),
        }
    }
}

/// The parameter buffers (every dynamic-offset record; the cycle records
/// of one submission) and their bind groups.
struct ParamBuffers {
    params: wgpu::Buffer,
    cycles: wgpu::Buffer,
    cycle_slots: u32,
    bind_area: wgpu::BindGroup,
    bind_learn: wgpu::BindGroup,
    bind_scan: wgpu::BindGroup,
}

impl ParamBuffers {
    fn new(
        alloc: &Alloc<'_>,
        l: &Layouts,
        records: &Records,
        stride: u64,
        opts: &GpuOptions,
        bsize: u64,
    ) -> ParamBuffers {
        let (device, queue) = (alloc.device, alloc.queue);
        let params = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("params"),
            size: (records.bytes.len() as u64).max(stride),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        if !records.bytes.is_empty() {
            queue.write_buffer(&params, 0, &records.bytes);
        }
        let cycle_slots = opts.max_cycles_per_submission.max(1);
        let cycles = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("cycles"),
            size: stride * cycle_slots as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        alloc
            .bytes
            .set(alloc.bytes.get() + params.size() + cycles.size());
        let size = |n: usize| n as u64;
        let bind =
            |label: &str, layout: &wgpu::BindGroupLayout, entries: &[wgpu::BindGroupEntry<'_>]| {
                device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some(label),
                    layout,
                    entries,
                })
            };
        ParamBuffers {
            bind_area: bind(
                "area params",
                &l.area_params,
                &[
                    sized(&params, 0, size(std::mem::size_of::<AreaParams>()) * bsize),
                    sized(&cycles, 1, size(std::mem::size_of::<CycleParams>())),
                ],
            ),
            bind_learn: bind(
                "learn params",
                &l.learn_params,
                &[sized(
                    &params,
                    0,
                    size(std::mem::size_of::<LearnDispatch>()) * bsize,
                )],
            ),
            bind_scan: bind(
                "scan params",
                &l.scan_params,
                &[sized(&params, 0, size(std::mem::size_of::<ScanParams>()))],
            ),
            params,
            cycles,
            cycle_slots,
        }
    }
}

/// The state bind groups of the area kernels (group 0, with the class
/// table) and of the learning kernel.
fn state_binds(
    device: &wgpu::Device,
    l: &Layouts,
    s: &StateBuffers,
    class_table: &wgpu::Buffer,
) -> (wgpu::BindGroup, wgpu::BindGroup) {
    let area = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("area state"),
        layout: &l.area_state,
        entries: &[
            whole(&s.snapshot, 0),
            whole(class_table, 1),
            whole(&s.sums, 2),
            whole(&s.activation, 3),
            whole(&s.output, 4),
            whole(&s.depression, 5),
            whole(&s.average, 6),
            whole(&s.refractory, 7),
        ],
    });
    let learn = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("learn state"),
        layout: &l.learn_state,
        entries: &[whole(&s.snapshot, 0), whole(&s.average, 1)],
    });
    (area, learn)
}

/// Refuses a batch the engine cannot run: instances that differ in more
/// than their parameters ([`batch::check`]), or a batch with subnodes,
/// delays or sleeping nodes (equations.md sections 10-12), which run on a
/// single GPU engine ([`extras`]): refused, not run wrong.
fn check_batch(nets: &[Network]) -> Result<(), EngineError> {
    batch::check(nets)?;
    if nets.len() > 1 && nets.iter().any(|n| n.uses_extras()) {
        return Err(EngineError::BadState(
            "a GPU batch does not run subnodes, transmission delays or sleeping nodes \
             (equations.md sections 10-12); run the instances one by one"
                .into(),
        ));
    }
    Ok(())
}

/// The node layout: areas back to back; each area's first node and N.
/// Refuses `bsize` instances whose state buffers would pass the binding
/// limit (or u32 node indices).
fn node_layout(
    net: &Network,
    bsize: u64,
    sizes: &Sizes,
    adapter_name: &str,
) -> Result<(Vec<u64>, u64), EngineError> {
    let mut node_offset = Vec::with_capacity(net.areas.len());
    let mut total = 0u64;
    for a in &net.areas {
        node_offset.push(total);
        total += a.nodes() as u64;
    }
    let limit = sizes.binding_limit;
    if bsize * total > u32::MAX as u64 / 2 || 8 * bsize * total > limit {
        return Err(EngineError::Device(format!(
            "{bsize} x {total} nodes need a {} byte state buffer, above {adapter_name}'s binding limit of {limit} bytes",
            8 * bsize * total
        )));
    }
    Ok((node_offset, total))
}

/// The device holds the links now; the host keeps each class' row
/// pointers (shapes, the sliced layouts) and nothing per link. Returns
/// instance 0's columns (for [`Engine::set_class_links`]) and every
/// instance's initial state.
fn strip_links(nets: &mut [Network]) -> (Vec<Arc<[u32]>>, Vec<State>) {
    let host_cols = nets[0]
        .classes
        .iter()
        .map(|c| c.csr.col_idx.clone())
        .collect();
    let inits: Vec<State> = nets.iter().map(initial_state).collect();
    for net in nets.iter_mut() {
        for c in &mut net.classes {
            c.csr.col_idx = Vec::new().into();
            c.csr.weights = Vec::new();
        }
    }
    (host_cols, inits)
}

fn align_up(x: u64, a: u64) -> u64 {
    x.div_ceil(a) * a
}

impl GpuEngine {
    /// Builds the engine on the adapter [`request_adapter`] chooses and
    /// uploads the network's initial state.
    pub fn new(net: Network, opts: GpuOptions) -> Result<GpuEngine, EngineError> {
        let (adapter, name) = request_adapter()?;
        GpuEngine::with_adapter(net, opts, adapter, name)
    }

    /// Builds the engine on a given adapter.
    pub fn with_adapter(
        net: Network,
        opts: GpuOptions,
        adapter: wgpu::Adapter,
        adapter_name: String,
    ) -> Result<GpuEngine, EngineError> {
        GpuEngine::batch_with_adapter(vec![net], opts, adapter, adapter_name)
    }

    /// A batch of instances ([`batch`]) in one engine, on the adapter
    /// [`request_adapter`] chooses: every cycle is one dispatch per area
    /// chunk (and learning chunk) for all of them.
    pub fn new_batch(nets: Vec<Network>, opts: GpuOptions) -> Result<GpuEngine, EngineError> {
        let (adapter, name) = request_adapter()?;
        GpuEngine::batch_with_adapter(nets, opts, adapter, name)
    }

    /// A batch of instances on a given adapter; `nets` must agree in
    /// everything but their parameters ([`batch::check`]). The steps:
    /// open the device, lay out the nodes, make the state buffers and
    /// pipelines, pack every area's links, the extras, the scan, the
    /// parameter records; then upload each instance's initial state.
    pub fn batch_with_adapter(
        mut nets: Vec<Network>,
        opts: GpuOptions,
        adapter: wgpu::Adapter,
        adapter_name: String,
    ) -> Result<GpuEngine, EngineError> {
        check_batch(&nets)?;
        let bsize = nets.len() as u64;
        let software = adapter.get_info().device_type == wgpu::DeviceType::Cpu;
        let (device, queue, poison) = device::open(&adapter, &adapter_name)?;
        let sizes = Sizes::of(&adapter.limits(), &opts);
        let (node_offset, total) = node_layout(&nets[0], bsize, &sizes, &adapter_name)?;
        let binding_limit = sizes.binding_limit;
        let alloc = Alloc::new(&device, &queue);
        let state = StateBuffers::new(&alloc, 4 * total * bsize);
        let layouts = Layouts::new(&device, bsize);
        let pipelines = Pipelines::new(&device, &layouts)?;
        let mut records = Records::new(sizes.stride);
        let packer = Packer {
            nets: &nets,
            node_offset: &node_offset,
            total,
            chunk_limit: sizes.chunk_limit,
            binding_limit,
            adapter_name: &adapter_name,
            alloc: &alloc,
            layouts: &layouts,
        };
        let mut packed = packer.pack(&mut records)?;
        if packed.class_table.is_empty() {
            packed.class_table.push(params::ClassEntry::default());
        }
        let class_table = alloc.upload("class table", bytemuck::cast_slice(&packed.class_table));
        let (areas, classes) = (packed.areas, packed.classes);
        let extras = extras::Extras::new(
            &alloc,
            &nets[0],
            &node_offset,
            total,
            classes.iter().map(|c| c.table_index).collect(),
            &layouts,
            opts.max_cycles_per_submission.max(1),
            binding_limit,
        )?;
        let (bind_area_state, bind_learn_state) =
            state_binds(&device, &layouts, &state, &class_table);
        let scan = scan::Scan::new(
            &device,
            &layouts.scan_data,
            (&state, &areas, &classes),
            (total, bsize),
            &mut records,
        );
        alloc.bytes.set(alloc.bytes.get() + scan.found.size());
        let pb = ParamBuffers::new(&alloc, &layouts, &records, sizes.stride, &opts, bsize);
        let (host_cols, inits) = strip_links(&mut nets);
        let device_bytes = alloc.bytes.get();
        let mut engine = GpuEngine {
            opts,
            adapter_name,
            software,
            device,
            queue,
            poison,
            total_nodes: total,
            node_offset,
            batch: bsize,
            class_entries: nets[0].classes.len() as u64,
            state,
            areas,
            classes,
            pipelines,
            bind_area_state,
            bind_learn_state,
            bind_area_params: pb.bind_area,
            bind_learn_params: pb.bind_learn,
            class_table,
            params: pb.params,
            cycles: pb.cycles,
            cycle_slots: pb.cycle_slots,
            stride: sizes.stride,
            max_groups: sizes.max_groups,
            in_flight: None,
            staging: None,
            scan,
            bind_scan_params: pb.bind_scan,
            device_bytes,
            host_cols,
            extras,
            nets,
        };
        for (b, init) in inits.iter().enumerate() {
            let w = if b == 0 {
                Weights::All
            } else {
                Weights::PerInstanceOnly
            };
            engine.write_state(b, init, w)?;
        }
        engine.check()?;
        Ok(engine)
    }

    pub fn network(&self) -> &Network {
        &self.nets[0]
    }

    /// Instances the engine runs (1 unless built by [`GpuEngine::new_batch`]).
    pub fn batch_size(&self) -> usize {
        self.batch as usize
    }

    /// Bytes the engine holds: every device buffer (state, links, pointer
    /// words, parameters) and the host's row pointers. Compare
    /// [`Network::memory_estimate`].
    pub fn allocated_bytes(&self) -> usize {
        // The instances' row pointers are one `Arc` (batch::check).
        let host: usize = self.nets[0]
            .classes
            .iter()
            .map(|c| c.csr.allocated_bytes())
            .sum();
        self.device_bytes as usize + host
    }

    /// Whether the adapter is a software one running on the host's CPU
    /// (lavapipe), whose memory is the host's.
    pub fn is_software(&self) -> bool {
        self.software
    }

    /// Row chunks of each area's packed incoming links (more than one
    /// where they exceed the binding limit; one for an area without links).
    pub fn chunk_counts(&self) -> Vec<usize> {
        self.areas.iter().map(|a| a.chunks.len()).collect()
    }

    /// Which classes learn inside the area kernel (their learning runs on
    /// their sink area's schedule) rather than in a learning kernel of
    /// their own.
    pub fn fused_learning(&self) -> Vec<bool> {
        self.classes.iter().map(|c| c.fused).collect()
    }
}

/// A single engine, or instance 0 of a batch with [`Engine::run`] running
/// every instance ([`batch::GpuInstance`] is the per-instance handle).
impl Engine for GpuEngine {
    fn kind(&self) -> &'static str {
        "gpu"
    }

    fn device_name(&self) -> String {
        self.adapter_name.clone()
    }

    fn set_output(&mut self, area: usize, values: &[f32]) -> Result<(), EngineError> {
        self.set_output_of(0, area, values)
    }

    fn step(&mut self, t: u64) -> Result<(), EngineError> {
        self.run_cycles(t, t + 1)
    }

    fn run(&mut self, from: u64, to: u64) -> Result<(), EngineError> {
        self.run_cycles(from, to)
    }

    fn parameters(&self) -> Parameters {
        self.nets[0].parameters()
    }

    fn set_parameters(&mut self, p: &Parameters) -> Result<(), EngineError> {
        self.set_parameters_of(0, p)
    }

    fn read_stage(&mut self, area: usize, stage: Stage) -> Result<Vec<f32>, EngineError> {
        Ok(self.read_stages_of(0, &[(area, stage)])?.remove(0))
    }

    /// Every stage asked for in one copy and one map (one round trip).
    fn read_stages(&mut self, items: &[(usize, Stage)]) -> Result<Vec<Vec<f32>>, EngineError> {
        self.read_stages_of(0, items)
    }

    fn read_weights(&mut self, class: usize) -> Result<Vec<f32>, EngineError> {
        self.read_weights_of(0, class)
    }

    fn set_class_links(&mut self, class: usize, csr: &crate::csr::Csr) -> Result<(), EngineError> {
        self.check()?;
        if self.batch > 1 {
            return Err(EngineError::BadState(
                "a batch of instances shares its links: one instance cannot be rewired".into(),
            ));
        }
        super::check_class_links(&self.nets[0], class, csr)?;
        // The simplest correct way: the links of a sink area are packed
        // together per row chunk, so the engine is built again (buffers,
        // bind groups, parameter records) from the network with the new
        // class, and the state is uploaded to it. Rare: once per
        // plasticity event.
        let mut state = self.state()?;
        let mut net = self.nets[0].clone();
        for ((c, cols), w) in net
            .classes
            .iter_mut()
            .zip(&self.host_cols)
            .zip(&state.weights)
        {
            c.csr.col_idx = cols.clone();
            c.csr.weights = w.clone();
        }
        net.classes[class].csr = csr.clone();
        state.weights[class] = csr.weights.clone();
        let (adapter, name) = request_adapter()?;
        let mut fresh = GpuEngine::with_adapter(net, self.opts.clone(), adapter, name)?;
        fresh.set_state(&state)?;
        *self = fresh;
        Ok(())
    }

    fn state(&mut self) -> Result<State, EngineError> {
        self.state_of(0)
    }

    fn find_non_finite(&mut self) -> Result<Option<NonFinite>, EngineError> {
        self.find_non_finite_of(0)
    }

    fn awake(&mut self) -> Result<Vec<usize>, EngineError> {
        self.awake_counts()
    }

    fn set_state(&mut self, state: &State) -> Result<(), EngineError> {
        self.set_state_of(0, state)
    }
}
