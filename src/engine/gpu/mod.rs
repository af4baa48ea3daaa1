//! The GPU engine: equations.md sections 3-5 as WGSL compute kernels on
//! wgpu, equal to the CPU reference ([`super::cpu::CpuEngine`]) to float
//! rounding. `docs/gpu.md` describes the buffers, the passes of a cycle,
//! chunking and synchronisation.
//!
//! State lives on the device: one storage buffer per stage holding every
//! area's nodes back to back (A and I share one `sums` buffer), a snapshot
//! of every output, and per sink area its incoming classes' CSR links packed
//! class by class into one set of buffers per row chunk. A cycle is one
//! command encoder: snapshot copy, one kernel per scheduled area chunk (net
//! input of every class, then the node update), learning per class chunk.
//! `run` encodes many cycles per submission; reads happen only on request.

pub mod batch;
pub mod compare;
pub mod extras;
pub mod params;
pub mod sliced;

use super::cpu::{check_state_shape, initial_state};
use super::{Engine, EngineError, NonFinite};
use crate::model::Sign;
use crate::network::{Network, Parameters};
use crate::state::{AreaState, Stage, State};
use params::{AreaParams, ClassEntry, CycleParams, LearnDispatch, LearnRule, ScanParams};
use sliced::Sliced;
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

/// WGSL shared by every kernel (structs, hash, sigmoid, ...).
pub const COMMON_WGSL: &str = include_str!("../../../shaders/common.wgsl");
/// The sliced link layout: row pointers, columns, link order.
pub const LINKS_WGSL: &str = include_str!("../../../shaders/links.wgsl");
/// Read-only weights, for the area kernel without fused learning.
pub const WEIGHTS_READ_WGSL: &str = include_str!("../../../shaders/weights_read.wgsl");
/// Writable weights and the learning of one row.
pub const WEIGHTS_LEARN_WGSL: &str = include_str!("../../../shaders/weights_learn.wgsl");
/// Learning fused into the area kernel.
pub const FUSED_WGSL: &str = include_str!("../../../shaders/fused.wgsl");
/// Net input and node update of one area chunk.
pub const AREA_WGSL: &str = include_str!("../../../shaders/area.wgsl");
/// Learning over the links of one class chunk.
pub const LEARN_WGSL: &str = include_str!("../../../shaders/learn.wgsl");
/// The non-finite guard.
pub const SCAN_WGSL: &str = include_str!("../../../shaders/scan.wgsl");
/// The device copy-bandwidth probe (`nsp bench`).
pub const PROBE_WGSL: &str = include_str!("../../../shaders/probe.wgsl");

/// Threads per workgroup of every kernel (`WG` in common.wgsl).
pub const WORKGROUP: u32 = 64;

/// Storage buffers the area kernel binds (8 of state, 3 of links, 2 of
/// parameters); an adapter must allow this many per shader stage (WebGPU's
/// default is 8; native adapters allow 16 or more; lavapipe 32).
pub const STORAGE_BUFFERS_NEEDED: u32 = 13;

/// The complete WGSL source of every kernel as the engine compiles it, by
/// name: `common.wgsl` and the snippets each kernel uses, then its own
/// file. `area` and `area_learning` are one kernel, with read-only weights
/// and with learning fused in.
pub fn shader_sources() -> Vec<(&'static str, String)> {
    let kernels: [(&str, &[&str]); 5] = [
        ("area", &[LINKS_WGSL, WEIGHTS_READ_WGSL, AREA_WGSL]),
        (
            "area_learning",
            &[LINKS_WGSL, WEIGHTS_LEARN_WGSL, FUSED_WGSL, AREA_WGSL],
        ),
        ("learn", &[LINKS_WGSL, WEIGHTS_LEARN_WGSL, LEARN_WGSL]),
        ("scan", &[SCAN_WGSL]),
        ("probe", &[PROBE_WGSL]),
    ];
    kernels
        .into_iter()
        .map(|(name, parts)| (name, assemble(parts)))
        .collect()
}

/// `common.wgsl` and then `parts`, one kernel's source.
fn assemble(parts: &[&str]) -> String {
    let mut src = COMMON_WGSL.to_string();
    for p in parts {
        src.push('\n');
        src.push_str(p);
    }
    src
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

const NO_ADAPTER_HINT: &str = "for the software adapter install lavapipe \
     (`apt-get install mesa-vulkan-drivers`), or run with `--backend cpu`";

fn type_rank(t: wgpu::DeviceType) -> u32 {
    match t {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Other => 3,
        wgpu::DeviceType::Cpu => 4,
    }
}

fn backend_rank(b: wgpu::Backend) -> u32 {
    match b {
        wgpu::Backend::Vulkan | wgpu::Backend::Metal | wgpu::Backend::Dx12 => 0,
        _ => 1,
    }
}

/// Whether an adapter can run the kernels at all.
fn usable(adapter: &wgpu::Adapter) -> bool {
    let down = adapter.get_downlevel_capabilities();
    let limits = adapter.limits();
    down.flags.contains(wgpu::DownlevelFlags::COMPUTE_SHADERS)
        && limits.max_storage_buffers_per_shader_stage >= STORAGE_BUFFERS_NEEDED
        && limits.max_dynamic_storage_buffers_per_pipeline_layout >= 2
        && limits.max_compute_workgroup_size_x >= WORKGROUP
        && limits.max_compute_invocations_per_workgroup >= WORKGROUP
}

/// Mesa's Vulkan drivers probe for a Wayland display when an instance is
/// created and print "error: XDG_RUNTIME_DIR is invalid or not set" on a
/// headless machine, though compute needs no display. Pointing the variable
/// at the temporary directory (only when it is unset and there is no
/// Wayland display) keeps stderr for nsp's own messages. It runs before any
/// thread of ours reads the environment.
fn quiet_headless_wsi() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        if std::env::var_os("XDG_RUNTIME_DIR").is_none()
            && std::env::var_os("WAYLAND_DISPLAY").is_none()
        {
            std::env::set_var("XDG_RUNTIME_DIR", std::env::temp_dir());
        }
    });
}

/// Chooses an adapter: `WGPU_BACKEND` restricts the backends (default:
/// Vulkan, Metal, DX12), `WGPU_ADAPTER_NAME` picks the first adapter whose
/// name contains it (case-insensitive); otherwise a hardware adapter is
/// preferred (discrete, integrated, virtual, other) and a software one
/// (lavapipe) is the fallback. Returns the adapter and its name.
pub fn request_adapter() -> Result<(wgpu::Adapter, String), EngineError> {
    quiet_headless_wsi();
    let backends = wgpu::Backends::from_env().unwrap_or(wgpu::Backends::PRIMARY);
    let mut desc = wgpu::InstanceDescriptor::new_without_display_handle().with_env();
    desc.backends = backends;
    let instance = wgpu::Instance::new(desc);
    let adapters = pollster::block_on(instance.enumerate_adapters(backends));
    let infos: Vec<String> = adapters
        .iter()
        .map(|a| {
            let i = a.get_info();
            format!("{} ({:?}, {:?})", i.name, i.backend, i.device_type)
        })
        .collect();
    let mut usable: Vec<wgpu::Adapter> = adapters.into_iter().filter(usable).collect();
    let chosen = match std::env::var("WGPU_ADAPTER_NAME") {
        Ok(want) if !want.is_empty() => {
            let want = want.to_lowercase();
            let pos = usable
                .iter()
                .position(|a| a.get_info().name.to_lowercase().contains(&want));
            match pos {
                Some(p) => usable.swap_remove(p),
                None => {
                    return Err(EngineError::NoAdapter(format!(
                        "WGPU_ADAPTER_NAME={want:?} matches no usable adapter (found: {}); {NO_ADAPTER_HINT}",
                        if infos.is_empty() { "none".to_string() } else { infos.join(", ") }
                    )))
                }
            }
        }
        _ => {
            usable.sort_by_key(|a| {
                let i = a.get_info();
                (type_rank(i.device_type), backend_rank(i.backend))
            });
            if usable.is_empty() {
                return Err(EngineError::NoAdapter(format!(
                    "no usable adapter for backends {backends:?} (found: {}); {NO_ADAPTER_HINT}",
                    if infos.is_empty() {
                        "none".to_string()
                    } else {
                        infos.join(", ")
                    }
                )));
            }
            usable.remove(0)
        }
    };
    let name = chosen.get_info().name;
    Ok((chosen, name))
}

/// Where a row chunk lies: its area, first row and rows, and its area's
/// classes in the class table.
#[derive(Clone, Copy, Debug)]
struct ChunkPlace {
    area: usize,
    start: usize,
    rows: usize,
    class_first: u32,
    class_count: u32,
}

/// Whether class `k` learns inside its sink area's kernel: it learns on
/// the area's own schedule, learning is on and the area updates (any other
/// learning runs in its own kernel, as the reference runs it regardless of
/// the area's update). Never with subnodes, delays or sleeping nodes
/// (their learning runs in `learn_extras`, [`extras`]).
fn fused_of(net: &Network, k: usize) -> bool {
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
fn class_entry(net: &Network, node_offset: &[u64], k: usize) -> ClassEntry {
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
fn learn_rule(c: &crate::network::ClassNet, fused: bool) -> LearnRule {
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
fn area_record(net: &Network, node_offset: &[u64], total: u64, at: &ChunkPlace) -> AreaParams {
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
fn learn_record(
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
struct InstanceAt {
    b: u64,
    batch: u64,
    nodes: u64,
    classes: u64,
}

impl InstanceAt {
    fn area(&self, mut ap: AreaParams) -> AreaParams {
        ap.node_offset += (self.b * self.nodes) as u32;
        ap.total_nodes = (self.batch * self.nodes) as u32;
        ap.class_first += (self.b * self.classes) as u32;
        ap
    }

    fn learn(&self, mut lp: LearnDispatch) -> LearnDispatch {
        lp.sink_node += (self.b * self.nodes) as u32;
        lp.source_node += (self.b * self.nodes) as u32;
        lp
    }

    fn class(&self, mut e: ClassEntry) -> ClassEntry {
        e.source_node += (self.b * self.nodes) as u32;
        e
    }
}

/// One row chunk of one sink area's incoming links on the device, each
/// class' links in the sliced layout ([`sliced`]).
struct Chunk {
    /// What its parameter records are made from.
    place: ChunkPlace,
    /// The area's first row in the chunk.
    first_row: usize,
    /// Sink rows in the chunk.
    rows: u32,
    weights: wgpu::Buffer,
    /// Links of the chunk (all its classes).
    links: u64,
    /// Weights between two instances' copies: `links` where a batch's
    /// instances learn these weights, 0 where they share one copy.
    weight_stride: u64,
    /// Row pointers, columns, weights (read-only): the area kernel.
    bind_read: wgpu::BindGroup,
    /// The same with writable weights: learning (if a class learns).
    bind_learn: Option<wgpu::BindGroup>,
    /// Dynamic offset of the chunk's [`AreaParams`] records, one per
    /// instance.
    param_offset: u32,
    /// Per class slot: first link in the chunk and links.
    slots: Vec<(u64, u64)>,
}

/// A sink area's incoming links: the row chunks, and whether a class
/// learns inside the area kernel (the `area_learning` pipeline).
struct AreaGpu {
    chunks: Vec<Chunk>,
    fused: bool,
}

/// Where a class lives: its sink area, its slot there, whether its
/// learning is fused into the area kernel, and per chunk the dynamic
/// offset of its [`LearnDispatch`] records (one per instance).
struct ClassGpu {
    area: usize,
    slot: usize,
    /// Its entry in the class table.
    table_index: u32,
    fused: bool,
    learn_offsets: Vec<u32>,
}

/// Storage buffers of the state, each covering every area's nodes of
/// every instance (instance `b`'s nodes from `b * N`).
struct StateBuffers {
    snapshot: wgpu::Buffer,
    /// A_i at `[0, B N)`, I_i at `[B N, 2 B N)` (B instances of N nodes).
    sums: wgpu::Buffer,
    activation: wgpu::Buffer,
    output: wgpu::Buffer,
    depression: wgpu::Buffer,
    average: wgpu::Buffer,
    refractory: wgpu::Buffer,
}

struct Pipelines {
    area: wgpu::ComputePipeline,
    area_learning: wgpu::ComputePipeline,
    learn: wgpu::ComputePipeline,
    scan: wgpu::ComputePipeline,
}

/// What one region of the non-finite scan covers.
#[derive(Clone, Copy, Debug)]
enum ScanWhat {
    /// One float stage over every area.
    Stage(Stage),
    /// One weight chunk: its class and the chunk's first link (CSR order).
    Weights { class: usize, first_link: usize },
}

struct ScanRegion {
    what: ScanWhat,
    n: u32,
    bind: wgpu::BindGroup,
    param_offset: u32,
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
    poison: Arc<Mutex<Option<String>>>,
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
    scan_regions: Vec<ScanRegion>,
    /// Group 1 of the scan (region parameters).
    bind_scan_params: wgpu::BindGroup,
    /// One u32 per scan region: the first non-finite index or u32::MAX.
    found: wgpu::Buffer,
    /// Bytes of every device buffer the engine holds.
    device_bytes: u64,
    /// Subnodes, delays and sleeping nodes, for a network with any.
    extras: Option<extras::Extras>,
    /// Each class' columns as the network had them (shared with the
    /// caller's topology, so no second copy): what
    /// [`Engine::set_class_links`] builds the engine again from.
    host_cols: Vec<Arc<[u32]>>,
}

/// The constructor's step that fills the device: written whole for
/// instance 0, only what is per instance for the others (the shared
/// weights are instance 0's, which [`batch::check`] found equal to all).
#[derive(Clone, Copy, PartialEq)]
enum Weights {
    All,
    PerInstanceOnly,
}

fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

fn params_entry(binding: u32, size: u64) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only: true },
            has_dynamic_offset: true,
            min_binding_size: wgpu::BufferSize::new(size),
        },
        count: None,
    }
}

fn whole(b: &wgpu::Buffer, binding: u32) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry {
        binding,
        resource: b.as_entire_binding(),
    }
}

fn sized(b: &wgpu::Buffer, binding: u32, size: u64) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry {
        binding,
        resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
            buffer: b,
            offset: 0,
            size: wgpu::BufferSize::new(size),
        }),
    }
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
    /// everything but their parameters ([`batch::check`]).
    pub fn batch_with_adapter(
        mut nets: Vec<Network>,
        opts: GpuOptions,
        adapter: wgpu::Adapter,
        adapter_name: String,
    ) -> Result<GpuEngine, EngineError> {
        batch::check(&nets)?;
        // Subnodes, delays and sleeping nodes (equations.md sections 10-12)
        // run on a single GPU engine ([`extras`]), not in a batch: refused,
        // not run wrong.
        if nets.len() > 1 && nets.iter().any(|n| n.uses_extras()) {
            return Err(EngineError::BadState(
                "a GPU batch does not run subnodes, transmission delays or sleeping nodes \
                 (equations.md sections 10-12); run the instances one by one"
                    .into(),
            ));
        }
        let bsize = nets.len() as u64;
        let net = &nets[0];
        let limits = adapter.limits();
        let software = adapter.get_info().device_type == wgpu::DeviceType::Cpu;
        let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("nsp"),
            required_features: wgpu::Features::empty(),
            required_limits: limits.clone(),
            ..Default::default()
        }))
        .map_err(|e| EngineError::Device(format!("cannot open {adapter_name}: {e}")))?;

        let poison: Arc<Mutex<Option<String>>> = Arc::new(Mutex::new(None));
        {
            let p = poison.clone();
            device.set_device_lost_callback(move |reason, msg| {
                if reason != wgpu::DeviceLostReason::Destroyed {
                    let mut g = p.lock().unwrap_or_else(|e| e.into_inner());
                    g.get_or_insert(format!("device lost ({reason:?}): {msg}"));
                }
            });
            let p = poison.clone();
            device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
                let mut g = p.lock().unwrap_or_else(|e| e.into_inner());
                g.get_or_insert(format!("{e}"));
            }));
        }

        let binding_limit = limits
            .max_storage_buffer_binding_size
            .min(limits.max_buffer_size);
        let chunk_limit = opts
            .max_binding_bytes
            .unwrap_or(u64::MAX)
            .min(binding_limit)
            .max(4);
        let stride = align_up(
            256,
            (limits
                .min_uniform_buffer_offset_alignment
                .max(limits.min_storage_buffer_offset_alignment)) as u64,
        );

        // Node layout: areas back to back.
        let mut node_offset = Vec::with_capacity(net.areas.len());
        let mut total = 0u64;
        for a in &net.areas {
            node_offset.push(total);
            total += a.nodes() as u64;
        }
        if bsize * total > u32::MAX as u64 / 2 || 8 * bsize * total > binding_limit {
            return Err(EngineError::Device(format!(
                "{bsize} x {total} nodes need a {} byte state buffer, above {adapter_name}'s binding limit of {binding_limit} bytes",
                8 * bsize * total
            )));
        }

        // Every buffer made here is counted (`allocated_bytes`).
        let device_bytes = std::cell::Cell::new(0u64);
        let usage_state = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_DST
            | wgpu::BufferUsages::COPY_SRC;
        let mk = |label: &str, bytes: u64| {
            device_bytes.set(device_bytes.get() + bytes.max(4));
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes.max(4),
                usage: usage_state,
                mapped_at_creation: false,
            })
        };
        let nb = 4 * total * bsize;
        let state = StateBuffers {
            snapshot: mk("snapshot", nb),
            sums: mk("sums", 2 * nb),
            activation: mk("activation", nb),
            output: mk("output", nb),
            depression: mk("depression", nb),
            average: mk("average", nb),
            refractory: mk("refractory", nb),
        };

        // Bind group layouts and pipelines.
        let l_area_state = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("area state"),
            entries: &[
                storage_entry(0, true),
                storage_entry(1, true),
                storage_entry(2, false),
                storage_entry(3, false),
                storage_entry(4, false),
                storage_entry(5, false),
                storage_entry(6, false),
                storage_entry(7, false),
            ],
        });
        let l_learn_state = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("learn state"),
            entries: &[storage_entry(0, true), storage_entry(1, true)],
        });
        let l_csr_read = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("csr read"),
            entries: &[
                storage_entry(0, true),
                storage_entry(1, true),
                storage_entry(2, true),
            ],
        });
        let l_csr_learn = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("csr learn"),
            entries: &[
                storage_entry(0, true),
                storage_entry(1, true),
                storage_entry(2, false),
            ],
        });
        let area_size = std::mem::size_of::<AreaParams>() as u64;
        let learn_size = std::mem::size_of::<LearnDispatch>() as u64;
        let cycle_size = std::mem::size_of::<CycleParams>() as u64;
        let scan_size = std::mem::size_of::<ScanParams>() as u64;
        let l_area_params = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("area params"),
            entries: &[
                params_entry(0, area_size * bsize),
                params_entry(1, cycle_size),
            ],
        });
        let l_learn_params = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("learn params"),
            entries: &[params_entry(0, learn_size * bsize)],
        });
        let l_scan_data = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("scan data"),
            entries: &[storage_entry(0, true), storage_entry(1, false)],
        });
        let l_scan_params = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("scan params"),
            entries: &[params_entry(0, scan_size)],
        });
        let sources = shader_sources();
        let pipeline = |name: &str, layouts: &[Option<&wgpu::BindGroupLayout>]| {
            let src = &sources.iter().find(|s| s.0 == name).expect("kernel").1;
            compute_pipeline(&device, name, src, layouts)
        };
        let pipelines = Pipelines {
            area: pipeline(
                "area",
                &[Some(&l_area_state), Some(&l_csr_read), Some(&l_area_params)],
            ),
            area_learning: pipeline(
                "area_learning",
                &[
                    Some(&l_area_state),
                    Some(&l_csr_learn),
                    Some(&l_area_params),
                ],
            ),
            learn: pipeline(
                "learn",
                &[
                    Some(&l_learn_state),
                    Some(&l_csr_learn),
                    Some(&l_learn_params),
                ],
            ),
            scan: pipeline("scan", &[Some(&l_scan_data), Some(&l_scan_params)]),
        };

        // Parameter records (dynamic uniform offsets, `stride` apart).
        let mut records: Vec<u8> = Vec::new();
        let mut push_record = |bytes: &[u8]| -> u32 {
            let off = records.len() as u64;
            records.extend_from_slice(bytes);
            records.resize(align_up(records.len() as u64, stride) as usize, 0);
            off as u32
        };

        // Per sink area: its classes in network order (slots), the class
        // table, and the packed links per row chunk.
        let usage_csr = wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_DST
            | wgpu::BufferUsages::COPY_SRC;
        let upload = |label: &str, bytes: &[u8]| {
            device_bytes.set(device_bytes.get() + (bytes.len() as u64).max(4));
            let b = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: (bytes.len() as u64).max(4),
                usage: usage_csr,
                mapped_at_creation: false,
            });
            if !bytes.is_empty() {
                queue.write_buffer(&b, 0, bytes);
            }
            b
        };
        // The class table of instance 0; the other instances' follow it.
        let mut class_table: Vec<ClassEntry> = Vec::new();
        let mut classes: Vec<Option<ClassGpu>> = (0..net.classes.len()).map(|_| None).collect();
        let class_entries = net.classes.len() as u64;
        let at = |b: usize| InstanceAt {
            b: b as u64,
            batch: bsize,
            nodes: total,
            classes: class_entries,
        };
        let mut areas = Vec::with_capacity(net.areas.len());
        for (a, area) in net.areas.iter().enumerate() {
            let slots: Vec<usize> = (0..net.classes.len())
                .filter(|&k| net.classes[k].to == a)
                .collect();
            let class_first = class_table.len() as u32;
            for &k in &slots {
                let fused = fused_of(net, k);
                class_table.push(class_entry(net, &node_offset, k));
                classes[k] = Some(ClassGpu {
                    area: a,
                    slot: 0,
                    table_index: class_table.len() as u32 - 1,
                    fused,
                    learn_offsets: Vec::new(),
                });
            }
            for (j, &k) in slots.iter().enumerate() {
                if let Some(c) = classes[k].as_mut() {
                    c.slot = j;
                }
            }
            // Row chunks over the area's links of all its classes together.
            let n = area.nodes();
            let mut merged_ptr = vec![0u32; n + 1];
            for &k in &slots {
                for (m, r) in merged_ptr.iter_mut().zip(net.classes[k].csr.row_ptr.iter()) {
                    *m += r;
                }
            }
            let mut merged = crate::csr::Csr::empty(n, 0);
            merged.row_ptr = merged_ptr.into();
            let mut chunks = Vec::new();
            for (start, end) in merged.chunks(chunk_limit as usize) {
                let rows = end - start;
                let words = sliced::pointer_words(rows);
                let mut row_ptr: Vec<u32> = Vec::with_capacity(slots.len() * words);
                let mut cols: Vec<u32> = Vec::new();
                let mut chunk_slots = Vec::with_capacity(slots.len());
                for &k in &slots {
                    let csr = &net.classes[k].csr;
                    let (lo, hi) = (csr.row_ptr[start] as usize, csr.row_ptr[end] as usize);
                    let base = cols.len() as u32;
                    let layout = Sliced::new(&csr.row_ptr[start..=end]);
                    row_ptr.extend(layout.pointers.iter().map(|&p| base + p));
                    chunk_slots.push((base as u64, (hi - lo) as u64));
                    cols.extend(layout.to_device(&csr.col_idx[lo..hi]));
                }
                let biggest = 4 * (cols.len().max(row_ptr.len()) as u64);
                if biggest > binding_limit || cols.len() as u64 > u32::MAX as u64 / 2 {
                    return Err(EngineError::Device(format!(
                        "area {} has a row chunk of {} links ({} pointer words), above {adapter_name}'s binding limit of {binding_limit} bytes",
                        area.name,
                        cols.len(),
                        row_ptr.len()
                    )));
                }
                let rp = upload("row_ptr", bytemuck::cast_slice(&row_ptr));
                let ci = upload("col_idx", bytemuck::cast_slice(&cols));
                // Filled by `set_state` with the initial state below: one
                // copy, or one per instance where a batch learns them.
                let links = cols.len() as u64;
                let weight_stride = if batch::per_instance_weights(net, a, bsize as usize) {
                    links
                } else {
                    0
                };
                let copies = if weight_stride > 0 { bsize } else { 1 };
                let wt = mk("weights", 4 * links * copies);
                let place = ChunkPlace {
                    area: a,
                    start,
                    rows,
                    class_first,
                    class_count: slots.len() as u32,
                };
                let ap: Vec<AreaParams> = (0..nets.len())
                    .map(|b| at(b).area(area_record(&nets[b], &node_offset, total, &place)))
                    .collect();
                // Every class gets a learning record, so that a rule given
                // at run time (`set_parameters`) needs no new record.
                for (j, &k) in slots.iter().enumerate() {
                    let lp: Vec<LearnDispatch> = (0..nets.len())
                        .map(|b| {
                            let lp = learn_record(&nets[b], &node_offset, &place, k, j * words);
                            at(b).learn(lp)
                        })
                        .collect();
                    let off = push_record(bytemuck::cast_slice(&lp));
                    if let Some(cg) = classes[k].as_mut() {
                        cg.learn_offsets.push(off);
                    }
                }
                let bind_read = device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("csr read"),
                    layout: &l_csr_read,
                    entries: &[whole(&rp, 0), whole(&ci, 1), whole(&wt, 2)],
                });
                // Made for every chunk: learning switched on at run time
                // needs it.
                let bind_learn = Some(device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("csr learn"),
                    layout: &l_csr_learn,
                    entries: &[whole(&rp, 0), whole(&ci, 1), whole(&wt, 2)],
                }));
                chunks.push(Chunk {
                    place,
                    first_row: start,
                    rows: rows as u32,
                    weights: wt,
                    links,
                    weight_stride,
                    bind_read,
                    bind_learn,
                    param_offset: push_record(bytemuck::cast_slice(&ap)),
                    slots: chunk_slots,
                });
            }
            let fused = slots
                .iter()
                .any(|&k| classes[k].as_ref().is_some_and(|c| c.fused));
            areas.push(AreaGpu { chunks, fused });
        }
        let classes: Vec<ClassGpu> = classes
            .into_iter()
            .map(|c| c.expect("every class has a sink"))
            .collect();
        let table_ks: Vec<usize> = {
            let mut ks: Vec<(u32, usize)> = classes
                .iter()
                .enumerate()
                .map(|(k, c)| (c.table_index, k))
                .collect();
            ks.sort_unstable();
            ks.into_iter().map(|(_, k)| k).collect()
        };
        for (b, inst) in nets.iter().enumerate().skip(1) {
            for &k in &table_ks {
                class_table.push(at(b).class(class_entry(inst, &node_offset, k)));
            }
        }
        if class_table.is_empty() {
            class_table.push(ClassEntry::default());
        }
        let class_table_buf = upload("class table", bytemuck::cast_slice(&class_table));
        let extras = extras::Extras::new(
            &device,
            &queue,
            net,
            &node_offset,
            total,
            classes.iter().map(|c| c.table_index).collect(),
            &extras::Layouts {
                area_state: &l_area_state,
                csr_read: &l_csr_read,
                csr_learn: &l_csr_learn,
                area_params: &l_area_params,
            },
            opts.max_cycles_per_submission.max(1),
            binding_limit,
            &device_bytes,
        )?;

        let s = &state;
        let bind_area_state = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("area state"),
            layout: &l_area_state,
            entries: &[
                whole(&s.snapshot, 0),
                whole(&class_table_buf, 1),
                whole(&s.sums, 2),
                whole(&s.activation, 3),
                whole(&s.output, 4),
                whole(&s.depression, 5),
                whole(&s.average, 6),
                whole(&s.refractory, 7),
            ],
        });
        let bind_learn_state = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("learn state"),
            layout: &l_learn_state,
            entries: &[whole(&s.snapshot, 0), whole(&s.average, 1)],
        });

        // The non-finite scan: every float stage, then every class' weights
        // chunk by chunk, as (what, buffer, first value, values).
        let mut scan_list: Vec<(ScanWhat, &wgpu::Buffer, u64, u64)> = vec![
            (ScanWhat::Stage(Stage::NetInput), &state.sums, 0, total),
            (
                ScanWhat::Stage(Stage::Inhibition),
                &state.sums,
                total,
                total,
            ),
            (
                ScanWhat::Stage(Stage::Activation),
                &state.activation,
                0,
                total,
            ),
            (ScanWhat::Stage(Stage::Output), &state.output, 0, total),
            (
                ScanWhat::Stage(Stage::Depression),
                &state.depression,
                0,
                total,
            ),
            (ScanWhat::Stage(Stage::Average), &state.average, 0, total),
        ];
        for (k, c) in classes.iter().enumerate() {
            let mut first_link = 0;
            for ch in &areas[c.area].chunks {
                let (base, len) = ch.slots[c.slot];
                scan_list.push((
                    ScanWhat::Weights {
                        class: k,
                        first_link,
                    },
                    &ch.weights,
                    base,
                    len,
                ));
                first_link += len as usize;
            }
        }
        scan_list.retain(|r| r.3 > 0);
        if bsize > 1 {
            // A batch's instances are scanned from their read-back state
            // (`find_non_finite_of`): one scan slot cannot tell them apart.
            scan_list.clear();
        }
        let found = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("non-finite found"),
            size: 4 * (scan_list.len() as u64).max(1),
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let scan_regions: Vec<ScanRegion> = scan_list
            .iter()
            .enumerate()
            .map(|(slot, &(what, buf, start, n))| {
                let sp = ScanParams {
                    n: n as u32,
                    slot: slot as u32,
                    start: start as u32,
                    _pad0: 0,
                };
                ScanRegion {
                    what,
                    n: n as u32,
                    bind: device.create_bind_group(&wgpu::BindGroupDescriptor {
                        label: Some("scan data"),
                        layout: &l_scan_data,
                        entries: &[whole(buf, 0), whole(&found, 1)],
                    }),
                    param_offset: push_record(bytemuck::bytes_of(&sp)),
                }
            })
            .collect();

        let params = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("params"),
            size: (records.len() as u64).max(stride),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        if !records.is_empty() {
            queue.write_buffer(&params, 0, &records);
        }
        let cycle_slots = opts.max_cycles_per_submission.max(1);
        let cycles = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("cycles"),
            size: stride * cycle_slots as u64,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        device_bytes.set(device_bytes.get() + found.size() + params.size() + cycles.size());
        let bind_area_params = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("area params"),
            layout: &l_area_params,
            entries: &[
                sized(&params, 0, area_size * bsize),
                sized(&cycles, 1, cycle_size),
            ],
        });
        let bind_learn_params = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("learn params"),
            layout: &l_learn_params,
            entries: &[sized(&params, 0, learn_size * bsize)],
        });
        let bind_scan_params = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("scan params"),
            layout: &l_scan_params,
            entries: &[sized(&params, 0, scan_size)],
        });

        // The device holds the links now; the host keeps each class' row
        // pointers (shapes, the sliced layouts) and nothing per link.
        let host_cols = nets[0]
            .classes
            .iter()
            .map(|c| c.csr.col_idx.clone())
            .collect();
        let inits: Vec<State> = nets.iter().map(initial_state).collect();
        for net in &mut nets {
            for c in &mut net.classes {
                c.csr.col_idx = Vec::new().into();
                c.csr.weights = Vec::new();
            }
        }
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
            class_entries,
            state,
            areas,
            classes,
            pipelines,
            bind_area_state,
            bind_learn_state,
            bind_area_params,
            bind_learn_params,
            class_table: class_table_buf,
            params,
            cycles,
            cycle_slots,
            stride,
            max_groups: limits.max_compute_workgroups_per_dimension.max(1),
            in_flight: None,
            staging: None,
            scan_regions,
            bind_scan_params,
            found,
            device_bytes: device_bytes.get(),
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

    /// The network the engine was built from: its areas and classes, and
    /// per class only the row pointers (columns and weights live on the
    /// device: [`Engine::read_weights`]).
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

    /// The device's copy bandwidth in GB/s (1e9 bytes, read plus written):
    /// a copy kernel over a buffer of `mib` MiB (at most the binding
    /// limit), best of `reps` timed submissions after one untimed one.
    pub fn copy_probe(&mut self, mib: u64, reps: usize) -> Result<f64, EngineError> {
        self.check()?;
        let limits = self.device.limits();
        let bytes = (mib << 20)
            .min(limits.max_storage_buffer_binding_size)
            .min(limits.max_buffer_size)
            / 16
            * 16;
        let words = (bytes / 16) as u32;
        if words == 0 {
            return Err(EngineError::Device("copy probe of 0 bytes".into()));
        }
        let src = shader_sources()
            .into_iter()
            .find(|s| s.0 == "probe")
            .map(|s| s.1)
            .unwrap_or_default();
        let module = self
            .device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some("probe"),
                source: wgpu::ShaderSource::Wgsl(src.into()),
            });
        let pipeline = self
            .device
            .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some("probe"),
                layout: None,
                module: &module,
                entry_point: Some("main"),
                compilation_options: Default::default(),
                cache: None,
            });
        let buffer = |label, filled: bool| {
            let b = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: filled,
            });
            if filled {
                // Word i holds i, so the check below sees a real copy.
                if let Ok(mut view) = b.slice(..).get_mapped_range_mut() {
                    // The mapping is write-only: filled a piece at a time.
                    const PIECE: usize = 1 << 18;
                    let words = view.len() / 4;
                    let mut piece: Vec<u32> = Vec::with_capacity(PIECE);
                    for start in (0..words).step_by(PIECE) {
                        let end = words.min(start + PIECE);
                        piece.clear();
                        piece.extend((start..end).map(|i| i as u32));
                        view.slice(4 * start..4 * end)
                            .copy_from_slice(bytemuck::cast_slice(&piece));
                    }
                }
                b.unmap();
            }
            b
        };
        let (a, b) = (buffer("probe src", true), buffer("probe dst", false));
        let bind = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("probe"),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &[whole(&a, 0), whole(&b, 1)],
        });
        let mut best = f64::INFINITY;
        for rep in 0..=reps.max(1) {
            let mut enc = self
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("probe"),
                });
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("probe"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(&pipeline);
                pass.set_bind_group(0, &bind, &[]);
                self.dispatch(&mut pass, words);
            }
            if let Some(prev) = self.in_flight.take() {
                self.wait(prev)?;
            }
            let t0 = Instant::now();
            let idx = self.queue.submit(Some(enc.finish()));
            self.wait(idx)?;
            if rep > 0 {
                best = best.min(t0.elapsed().as_secs_f64());
            }
        }
        // The first and the last word arrived.
        let last = bytes - 16;
        let got = self.read_regions(&[(&b, 0, 16), (&b, last, 16)])?;
        let want = |at: u64| -> Vec<u8> {
            let w: Vec<u32> = (0..4).map(|j| (at / 4 + j) as u32).collect();
            bytemuck::cast_slice(&w).to_vec()
        };
        if got != [want(0), want(last)] {
            return Err(self.poison_with("the copy probe's kernel did not copy".into()));
        }
        Ok(2.0 * bytes as f64 / best / 1e9)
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

    /// The sliced layout of one class' links in each chunk (as
    /// [`weight_regions`](Self::weight_regions) lists the chunks), rebuilt
    /// from the host CSR: O(rows), so it need not be kept.
    fn weight_layouts(&self, class: usize) -> Vec<Sliced> {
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
    fn weights_from_device(&self, class: usize, regions: &[Vec<u8>]) -> Vec<f32> {
        self.weight_layouts(class)
            .iter()
            .zip(regions)
            .flat_map(|(layout, bytes)| layout.from_device(&floats(bytes)))
            .collect()
    }

    /// The device regions `(buffer, byte offset, bytes)` of one class'
    /// weights as instance `b` sees them, one per chunk in row order;
    /// within a region the links lie in the chunk's sliced layout.
    fn weight_regions(&self, b: usize, class: usize) -> Vec<(wgpu::Buffer, u64, u64)> {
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
    fn shared_weights(&self, class: usize) -> bool {
        let c = &self.classes[class];
        self.batch > 1
            && self.areas[c.area]
                .chunks
                .iter()
                .any(|ch| ch.weight_stride == 0 && ch.links > 0)
    }

    fn instance(&self, b: usize) -> InstanceAt {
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
    fn parameter_records(&self, b: usize) -> Vec<(bool, u64, Vec<u8>)> {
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

    /// Err once a callback or a timeout has poisoned the engine.
    fn check(&self) -> Result<(), EngineError> {
        let g = self.poison.lock().unwrap_or_else(|e| e.into_inner());
        match g.as_ref() {
            Some(msg) => Err(EngineError::Device(msg.clone())),
            None => Ok(()),
        }
    }

    fn poison_with(&self, msg: String) -> EngineError {
        let mut g = self.poison.lock().unwrap_or_else(|e| e.into_inner());
        g.get_or_insert(msg.clone());
        EngineError::Device(msg)
    }

    /// Waits (at most `opts.timeout`) until submission `idx` has finished.
    fn wait(&mut self, idx: wgpu::SubmissionIndex) -> Result<(), EngineError> {
        let r = self.device.poll(wgpu::PollType::Wait {
            submission_index: Some(idx),
            timeout: Some(self.opts.timeout),
        });
        self.check()?;
        match r {
            Ok(_) => Ok(()),
            Err(e) => Err(self.poison_with(format!(
                "waiting for the GPU on {} failed: {e}",
                self.adapter_name
            ))),
        }
    }

    /// Submits one encoder; keeps at most two submissions in flight.
    fn submit(&mut self, enc: wgpu::CommandEncoder) -> Result<(), EngineError> {
        let idx = self.queue.submit(Some(enc.finish()));
        self.check()?;
        if let Some(prev) = self.in_flight.replace(idx) {
            self.wait(prev)?;
        }
        Ok(())
    }

    fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, threads: u32) {
        self.dispatch_instances(pass, threads, 1);
    }

    /// `threads` threads for each of `instances` instances (workgroup z).
    fn dispatch_instances(&self, pass: &mut wgpu::ComputePass<'_>, threads: u32, instances: u32) {
        if threads == 0 {
            return;
        }
        let groups = threads.div_ceil(WORKGROUP);
        let x = groups.min(self.max_groups);
        pass.dispatch_workgroups(x, groups.div_ceil(x), instances);
    }

    /// Encodes the neural and learning phases of cycle `t`, whose cycle
    /// record is in slot `slot`. Returns false if nothing fires.
    fn encode_cycle(&self, enc: &mut wgpu::CommandEncoder, t: u64, slot: u32) -> bool {
        // The instances share schedules and switches (batch::check).
        let net = &self.nets[0];
        let fires: Vec<bool> = net.areas.iter().map(|a| a.updates_at(t)).collect();
        let learns: Vec<bool> = net.classes.iter().map(|c| c.learns_at(t)).collect();
        if !fires.iter().any(|&f| f) && !learns.iter().any(|&l| l) {
            return false;
        }
        // Neural phase: snapshot every output (of every instance) ...
        enc.copy_buffer_to_buffer(
            &self.state.output,
            0,
            &self.state.snapshot,
            0,
            4 * self.total_nodes * self.batch,
        );
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("cycle"),
            timestamp_writes: None,
        });
        // ... then every scheduled area from the snapshot: net input of all
        // its classes and the node update, one dispatch per row chunk.
        // Areas with fused learning use the kernel with writable weights.
        let cycle_offset = (slot as u64 * self.stride) as u32;
        let mut bound: Option<bool> = None;
        for (a, area) in self.areas.iter().enumerate() {
            if !fires[a] {
                continue;
            }
            if bound != Some(area.fused) {
                pass.set_pipeline(if area.fused {
                    &self.pipelines.area_learning
                } else {
                    &self.pipelines.area
                });
                pass.set_bind_group(0, &self.bind_area_state, &[]);
                bound = Some(area.fused);
            }
            for ch in &area.chunks {
                let links = match (&ch.bind_learn, area.fused) {
                    (Some(bg), true) => bg,
                    _ => &ch.bind_read,
                };
                pass.set_bind_group(1, links, &[]);
                pass.set_bind_group(2, &self.bind_area_params, &[ch.param_offset, cycle_offset]);
                self.dispatch_instances(&mut pass, ch.rows, self.batch as u32);
            }
        }
        // Learning not fused into the area kernel: post = the averages as
        // they stand now, pre = snapshot.
        let mut bound = false;
        for (k, c) in self.classes.iter().enumerate() {
            if !learns[k] || c.fused {
                continue;
            }
            if !bound {
                pass.set_pipeline(&self.pipelines.learn);
                pass.set_bind_group(0, &self.bind_learn_state, &[]);
                bound = true;
            }
            for (ch, &off) in self.areas[c.area].chunks.iter().zip(&c.learn_offsets) {
                if let Some(bg) = &ch.bind_learn {
                    pass.set_bind_group(1, bg, &[]);
                    pass.set_bind_group(2, &self.bind_learn_params, &[off]);
                    self.dispatch_instances(&mut pass, ch.rows, self.batch as u32);
                }
            }
        }
        true
    }

    /// The cycle records of cycles `t..t + n`, `stride` apart.
    fn cycle_records(&self, t: u64, n: u32) -> Vec<u8> {
        let mut records = vec![0u8; (n as u64 * self.stride) as usize];
        for i in 0..n {
            let c = t + i as u64;
            let rec = CycleParams {
                cycle_lo: c as u32,
                cycle_hi: (c >> 32) as u32,
                ..CycleParams::default()
            };
            let off = (i as u64 * self.stride) as usize;
            records[off..off + std::mem::size_of::<CycleParams>()]
                .copy_from_slice(bytemuck::bytes_of(&rec));
        }
        records
    }

    /// Cycles `from..to` in submissions of at most `max_cycles_per_submission`.
    fn run_cycles(&mut self, from: u64, to: u64) -> Result<(), EngineError> {
        if self.extras.is_some() {
            return self.run_extras_cycles(from, to);
        }
        self.check()?;
        let mut t = from;
        while t < to {
            let n = (to - t).min(self.cycle_slots as u64) as u32;
            let records = self.cycle_records(t, n);
            let mut enc = self
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("cycles"),
                });
            let mut any = false;
            for i in 0..n {
                any |= self.encode_cycle(&mut enc, t + i as u64, i);
            }
            if any {
                self.queue.write_buffer(&self.cycles, 0, &records);
                self.submit(enc)?;
            }
            t += n as u64;
        }
        self.check()
    }

    /// Copies buffer regions `(buffer, byte offset, bytes)` back to the CPU
    /// in one submission and one mapping.
    fn read_regions(
        &mut self,
        regions: &[(&wgpu::Buffer, u64, u64)],
    ) -> Result<Vec<Vec<u8>>, EngineError> {
        self.check()?;
        let total: u64 = regions.iter().map(|r| r.2).sum();
        let staging = match self.staging.take() {
            Some(b) if b.size() >= total.max(4) => b,
            _ => self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("readback"),
                size: total.max(4),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
        };
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("readback"),
            });
        let mut at = 0;
        for &(buf, off, size) in regions {
            if size > 0 {
                enc.copy_buffer_to_buffer(buf, off, &staging, at, size);
            }
            at += size;
        }
        let idx = self.queue.submit(Some(enc.finish()));
        self.check()?;
        let (tx, rx) = mpsc::channel();
        staging
            .slice(..total.max(4))
            .map_async(wgpu::MapMode::Read, move |r| {
                let _ = tx.send(r);
            });
        self.in_flight = None;
        self.wait(idx)?;
        let deadline = Instant::now() + self.opts.timeout;
        let mapped = loop {
            match rx.try_recv() {
                Ok(r) => break r,
                Err(mpsc::TryRecvError::Disconnected) => {
                    return Err(self.poison_with("readback mapping was dropped".into()))
                }
                Err(mpsc::TryRecvError::Empty) => {
                    if Instant::now() > deadline {
                        return Err(self.poison_with(format!(
                            "readback did not map within {:?}",
                            self.opts.timeout
                        )));
                    }
                    let _ = self.device.poll(wgpu::PollType::Poll);
                    self.check()?;
                    std::thread::sleep(Duration::from_millis(1));
                }
            }
        };
        mapped.map_err(|e| self.poison_with(format!("readback mapping failed: {e}")))?;
        let out = {
            let view = staging
                .slice(..total.max(4))
                .get_mapped_range()
                .map_err(|e| self.poison_with(format!("readback mapping failed: {e:?}")))?;
            let mut out = Vec::with_capacity(regions.len());
            let mut at = 0usize;
            for r in regions {
                out.push(view[at..at + r.2 as usize].to_vec());
                at += r.2 as usize;
            }
            out
        };
        staging.unmap();
        self.check()?;
        self.staging = Some(staging);
        Ok(out)
    }

    fn area_check(&self, area: usize) -> Result<(), EngineError> {
        if area >= self.nets[0].areas.len() {
            return Err(EngineError::BadState(format!("no area {area}")));
        }
        Ok(())
    }

    fn instance_check(&self, b: usize) -> Result<(), EngineError> {
        if b as u64 >= self.batch {
            return Err(EngineError::BadState(format!(
                "no instance {b} (the batch has {})",
                self.batch
            )));
        }
        Ok(())
    }

    /// The buffer and byte offset of one stage of one area of instance `b`.
    fn stage_region(&self, b: usize, area: usize, stage: Stage) -> (&wgpu::Buffer, u64, u64) {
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

    /// [`Engine::set_output`] of instance `b` (a batch's instances get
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
    fn read_stages_of(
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
    fn read_weights_of(&mut self, b: usize, class: usize) -> Result<Vec<f32>, EngineError> {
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
    fn state_of(&mut self, b: usize) -> Result<State, EngineError> {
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
    fn write_state(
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
    fn set_state_of(&mut self, b: usize, state: &State) -> Result<(), EngineError> {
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

    /// [`Engine::set_parameters`] of instance `b`: into its network, and
    /// only the records whose bytes changed re-uploaded; queued before the
    /// next cycle's submission, so they hold from the next cycle on. In a
    /// batch, what decides the dispatches (schedules, switches, which
    /// classes have a rule) must stay the instances' common one.
    fn set_parameters_of(&mut self, b: usize, p: &Parameters) -> Result<(), EngineError> {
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

    /// A scan kernel over every float stage and weight on the device; only
    /// one u32 per region (and the offending value) comes back. Reports
    /// what [`NonFinite::find`] reports on the full state.
    fn scan_non_finite(&mut self) -> Result<Option<NonFinite>, EngineError> {
        self.check()?;
        if self.scan_regions.is_empty() {
            return Ok(None);
        }
        let none = vec![u32::MAX; self.scan_regions.len()];
        self.queue
            .write_buffer(&self.found, 0, bytemuck::cast_slice(&none));
        let mut enc = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("scan"),
            });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("scan"),
                timestamp_writes: None,
            });
            pass.set_pipeline(&self.pipelines.scan);
            for r in &self.scan_regions {
                pass.set_bind_group(0, &r.bind, &[]);
                pass.set_bind_group(1, &self.bind_scan_params, &[r.param_offset]);
                self.dispatch(&mut pass, r.n);
            }
        }
        self.submit(enc)?;
        let found = self.found.clone();
        let bytes = self.read_regions(&[(&found, 0, 4 * self.scan_regions.len() as u64)])?;
        let found: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes[0]);
        // The state scan's order: the first area with a bad node, in it the
        // first stage (Stage order), in that the first node; then weights.
        let mut best: Option<(usize, usize, Stage, usize)> = None;
        for (r, &idx) in self.scan_regions.iter().zip(&found) {
            let (ScanWhat::Stage(stage), false) = (r.what, idx == u32::MAX) else {
                continue;
            };
            let global = idx as u64;
            let area = self.node_offset.partition_point(|&o| o <= global) - 1;
            let rank = Stage::ALL.iter().position(|&s| s == stage).unwrap_or(0);
            if best.is_none_or(|b| (area, rank) < (b.0, b.1)) {
                best = Some((
                    area,
                    rank,
                    stage,
                    (global - self.node_offset[area]) as usize,
                ));
            }
        }
        if let Some((area, _, stage, node)) = best {
            let value = self.read_stage(area, stage)?[node];
            return Ok(Some(NonFinite::Stage {
                area,
                stage,
                node,
                value,
            }));
        }
        for (r, &idx) in self.scan_regions.iter().zip(&found) {
            if let (ScanWhat::Weights { class, first_link }, false) = (r.what, idx == u32::MAX) {
                // idx is the lowest position in the chunk's sliced layout,
                // not necessarily the first link in CSR order: look there.
                let w = self.read_weights(class)?;
                let link = w[first_link..]
                    .iter()
                    .position(|x| !x.is_finite())
                    .map_or(first_link + idx as usize, |p| first_link + p);
                let value = w[link];
                return Ok(Some(NonFinite::Weight { class, link, value }));
            }
        }
        Ok(None)
    }

    /// [`Engine::find_non_finite`] of instance `b`: the scan kernel for a
    /// single engine, the read-back state for a batch's instance.
    fn find_non_finite_of(&mut self, b: usize) -> Result<Option<NonFinite>, EngineError> {
        if self.batch == 1 {
            return self.scan_non_finite();
        }
        Ok(NonFinite::find(&self.state_of(b)?))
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

/// A compute pipeline of one kernel (entry point `main`) from its WGSL
/// source: what every kernel of the engine is built with.
pub(crate) fn compute_pipeline(
    device: &wgpu::Device,
    name: &str,
    src: &str,
    layouts: &[Option<&wgpu::BindGroupLayout>],
) -> wgpu::ComputePipeline {
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(name),
        source: wgpu::ShaderSource::Wgsl(src.into()),
    });
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(name),
        bind_group_layouts: layouts,
        immediate_size: 0,
    });
    device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some(name),
        layout: Some(&layout),
        module: &module,
        entry_point: Some("main"),
        compilation_options: Default::default(),
        cache: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{AreaKind, NeuronParams};
    use crate::network::AreaNet;
    use crate::schedule::Schedule;

    fn tiny() -> Network {
        Network {
            seed: 3,
            areas: vec![AreaNet {
                name: "a".into(),
                width: 4,
                height: 4,
                kind: AreaKind::Cortical,
                schedule: Schedule::every_cycle(),
                neuron: NeuronParams::default(),
                updating: true,
                subnodes: vec![],
                stable_difference: None,
            }],
            classes: vec![],
        }
    }

    fn engine() -> Option<GpuEngine> {
        match GpuEngine::new(tiny(), GpuOptions::default()) {
            Ok(e) => Some(e),
            Err(EngineError::NoAdapter(m))
                if std::env::var("NSP_REQUIRE_GPU").as_deref() != Ok("1") =>
            {
                // Straight to stderr, past the test harness' capture, so the skip
                // shows in a normal `cargo test` run.
                use std::io::Write;
                let _ = writeln!(
                    std::io::stderr(),
                    "SKIPPED GPU unit test (no GPU adapter; NSP_REQUIRE_GPU=1 makes this a failure): {m}"
                );
                None
            }
            Err(e) => panic!("{e}"),
        }
    }

    #[test]
    fn shader_sources_include_the_common_code() {
        for (name, src) in shader_sources() {
            assert!(src.contains("fn mix32"), "{name}");
            assert!(src.contains("fn main"), "{name}");
        }
    }

    #[test]
    fn a_device_error_poisons_the_engine() {
        let Some(mut e) = engine() else { return };
        e.step(0).unwrap();
        assert_eq!(e.read_stage(0, Stage::Output).unwrap().len(), 16);
        // An out-of-bounds write is a validation error: the uncaptured-error
        // callback poisons the engine and every later call fails.
        e.queue.write_buffer(&e.state.output, 1 << 20, &[0u8; 4]);
        for r in [
            e.step(1).map(|_| ()),
            e.read_stage(0, Stage::Output).map(|_| ()),
            e.set_output(0, &[0.0; 16]),
            e.state().map(|_| ()),
        ] {
            match r {
                Err(EngineError::Device(m)) => assert!(!m.is_empty()),
                other => panic!("expected a device error, got {other:?}"),
            }
        }
    }

    #[test]
    fn a_timeout_is_an_error_not_a_hang() {
        let Some(mut e) = engine() else { return };
        e.opts.timeout = Duration::ZERO;
        // Either the work finished at once or the wait timed out; with a
        // zero timeout a wait must never block, and a timeout poisons.
        let t0 = Instant::now();
        let r = e.run(0, 500);
        assert!(t0.elapsed() < Duration::from_secs(30));
        if let Err(err) = r {
            assert!(matches!(err, EngineError::Device(_)), "{err}");
            assert!(e.step(0).is_err());
        }
    }
}
