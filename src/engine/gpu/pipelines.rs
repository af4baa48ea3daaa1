//! The kernels as wgpu pipelines: the bind group layouts every kernel
//! shares (group 0 state, group 1 a chunk's links, group 2 the dynamic
//! parameter records), the pipelines of the kernels without extras, and the
//! one builder every pipeline of the engine is compiled with (the sources
//! come from [`super::shaders`]).

use super::params::{AreaParams, CycleParams, LearnDispatch, ScanParams};
use super::{shaders, EngineError};

/// The bind group layouts of the engine, `l_<group>` as the kernels bind
/// them; the extras kernels add their own group 3 ([`super::extras`]).
pub(super) struct Layouts {
    /// Snapshot, class table, sums, activation, output, depression,
    /// average, refractory (area kernels).
    pub(super) area_state: wgpu::BindGroupLayout,
    /// Snapshot and average (learning kernel).
    pub(super) learn_state: wgpu::BindGroupLayout,
    /// Row pointers, columns, read-only weights.
    pub(super) csr_read: wgpu::BindGroupLayout,
    /// Row pointers, columns, writable weights.
    pub(super) csr_learn: wgpu::BindGroupLayout,
    /// A chunk's [`AreaParams`] (one per instance) and the cycle record.
    pub(super) area_params: wgpu::BindGroupLayout,
    /// A learning class chunk's [`LearnDispatch`] (one per instance).
    pub(super) learn_params: wgpu::BindGroupLayout,
    /// A scan region's data and the found indices.
    pub(super) scan_data: wgpu::BindGroupLayout,
    /// A scan region's [`ScanParams`].
    pub(super) scan_params: wgpu::BindGroupLayout,
}

fn layout(
    device: &wgpu::Device,
    label: &str,
    entries: &[wgpu::BindGroupLayoutEntry],
) -> wgpu::BindGroupLayout {
    device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some(label),
        entries,
    })
}

impl Layouts {
    /// The layouts for a batch of `bsize` instances (the parameter
    /// bindings hold one record per instance).
    pub(super) fn new(device: &wgpu::Device, bsize: u64) -> Layouts {
        let area_size = std::mem::size_of::<AreaParams>() as u64;
        let learn_size = std::mem::size_of::<LearnDispatch>() as u64;
        let cycle_size = std::mem::size_of::<CycleParams>() as u64;
        let scan_size = std::mem::size_of::<ScanParams>() as u64;
        let mut state: Vec<_> = (0..2).map(|b| storage_entry(b, true)).collect();
        state.extend((2..8).map(|b| storage_entry(b, false)));
        let csr = |weights_read_only| {
            [
                storage_entry(0, true),
                storage_entry(1, true),
                storage_entry(2, weights_read_only),
            ]
        };
        Layouts {
            area_state: layout(device, "area state", &state),
            learn_state: layout(
                device,
                "learn state",
                &[storage_entry(0, true), storage_entry(1, true)],
            ),
            csr_read: layout(device, "csr read", &csr(true)),
            csr_learn: layout(device, "csr learn", &csr(false)),
            area_params: layout(
                device,
                "area params",
                &[
                    params_entry(0, area_size * bsize),
                    params_entry(1, cycle_size),
                ],
            ),
            learn_params: layout(
                device,
                "learn params",
                &[params_entry(0, learn_size * bsize)],
            ),
            scan_data: layout(
                device,
                "scan data",
                &[storage_entry(0, true), storage_entry(1, false)],
            ),
            scan_params: layout(device, "scan params", &[params_entry(0, scan_size)]),
        }
    }
}

/// The pipelines of a network without extras.
pub(super) struct Pipelines {
    pub(super) area: wgpu::ComputePipeline,
    pub(super) area_learning: wgpu::ComputePipeline,
    pub(super) learn: wgpu::ComputePipeline,
    pub(super) scan: wgpu::ComputePipeline,
}

impl Pipelines {
    pub(super) fn new(device: &wgpu::Device, l: &Layouts) -> Result<Pipelines, EngineError> {
        Ok(Pipelines {
            area: compute_pipeline(
                device,
                "area",
                &[Some(&l.area_state), Some(&l.csr_read), Some(&l.area_params)],
            )?,
            area_learning: compute_pipeline(
                device,
                "area_learning",
                &[
                    Some(&l.area_state),
                    Some(&l.csr_learn),
                    Some(&l.area_params),
                ],
            )?,
            learn: compute_pipeline(
                device,
                "learn",
                &[
                    Some(&l.learn_state),
                    Some(&l.csr_learn),
                    Some(&l.learn_params),
                ],
            )?,
            scan: compute_pipeline(device, "scan", &[Some(&l.scan_data), Some(&l.scan_params)])?,
        })
    }
}

/// The compute pipeline of kernel `name` ([`shaders::KERNELS`]): its
/// source as the resolver assembles it, its entry point (named as its CPU
/// twin). What every kernel of the engine is built with.
pub(super) fn compute_pipeline(
    device: &wgpu::Device,
    name: &str,
    layouts: &[Option<&wgpu::BindGroupLayout>],
) -> Result<wgpu::ComputePipeline, EngineError> {
    let kernel = shaders::kernel(name)
        .ok_or_else(|| EngineError::Device(format!("no kernel named {name:?}")))?;
    let src = shaders::kernel_source(kernel)
        .map_err(|e| EngineError::Device(format!("kernel {name}: {e}")))?;
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(name),
        source: wgpu::ShaderSource::Wgsl(src.into()),
    });
    let layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some(name),
        bind_group_layouts: layouts,
        immediate_size: 0,
    });
    Ok(
        device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(name),
            layout: Some(&layout),
            module: &module,
            entry_point: Some(kernel.entry),
            compilation_options: Default::default(),
            cache: None,
        }),
    )
}

/// A storage buffer binding without a dynamic offset.
pub(super) fn storage_entry(binding: u32, read_only: bool) -> wgpu::BindGroupLayoutEntry {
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

/// A read-only parameter record array at a dynamic offset.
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

/// A whole buffer at `binding`.
pub(super) fn whole(b: &wgpu::Buffer, binding: u32) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry {
        binding,
        resource: b.as_entire_binding(),
    }
}

/// The first `size` bytes of a buffer at `binding` (a dynamic-offset
/// window).
pub(super) fn sized(b: &wgpu::Buffer, binding: u32, size: u64) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry {
        binding,
        resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
            buffer: b,
            offset: 0,
            size: wgpu::BufferSize::new(size),
        }),
    }
}
