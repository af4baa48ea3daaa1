//! The device's copy bandwidth, the roofline `nsp bench` measures the GPU
//! engine against on a hardware adapter (`src/bench.rs`). A measurement on
//! an engine's device, not part of the engine: it dispatches its own kernel
//! (`shaders/probe.wgsl`) on the engine's queue.

use super::{shaders, whole, EngineError, GpuEngine};
use std::time::Instant;

/// The device's copy bandwidth in GB/s (1e9 bytes, read plus written):
/// a copy kernel over a buffer of `mib` MiB (at most the binding
/// limit), best of `reps` timed submissions after one untimed one.
pub fn copy_probe(e: &mut GpuEngine, mib: u64, reps: usize) -> Result<f64, EngineError> {
    e.check()?;
    let limits = e.device.limits();
    let bytes = (mib << 20)
        .min(limits.max_storage_buffer_binding_size)
        .min(limits.max_buffer_size)
        / 16
        * 16;
    let words = (bytes / 16) as u32;
    if words == 0 {
        return Err(EngineError::Device("copy probe of 0 bytes".into()));
    }
    let pipeline = probe_pipeline(&e.device);
    let (a, b) = (
        probe_buffer(&e.device, "probe src", bytes, true),
        probe_buffer(&e.device, "probe dst", bytes, false),
    );
    let bind = e.device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("probe"),
        layout: &pipeline.get_bind_group_layout(0),
        entries: &[whole(&a, 0), whole(&b, 1)],
    });
    let best = best_copy_seconds(e, &pipeline, &bind, words, reps)?;
    // The first and the last word arrived.
    let last = bytes - 16;
    let got = e.read_regions(&[(&b, 0, 16), (&b, last, 16)])?;
    let want = |at: u64| -> Vec<u8> {
        let w: Vec<u32> = (0..4).map(|j| (at / 4 + j) as u32).collect();
        bytemuck::cast_slice(&w).to_vec()
    };
    if got != [want(0), want(last)] {
        return Err(e.poison_with("the copy probe's kernel did not copy".into()));
    }
    Ok(2.0 * bytes as f64 / best / 1e9)
}

/// The copy kernel, its bind group layout derived from the shader.
fn probe_pipeline(device: &wgpu::Device) -> wgpu::ComputePipeline {
    let kernel = shaders::kernel("probe").expect("the probe kernel is listed");
    let src = shaders::kernel_source(kernel).unwrap_or_default();
    let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some("probe"),
        source: wgpu::ShaderSource::Wgsl(src.into()),
    });
    device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
        label: Some("probe"),
        layout: None,
        module: &module,
        entry_point: Some(kernel.entry),
        compilation_options: Default::default(),
        cache: None,
    })
}

/// A probe buffer of `bytes`; `filled`: word i holds i, so the check of
/// [`copy_probe`] sees a real copy.
fn probe_buffer(device: &wgpu::Device, label: &str, bytes: u64, filled: bool) -> wgpu::Buffer {
    let b = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: bytes,
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
        mapped_at_creation: filled,
    });
    if filled {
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
}

/// The shortest of `reps` timed submissions of the copy (after one
/// untimed one), in seconds.
fn best_copy_seconds(
    e: &mut GpuEngine,
    pipeline: &wgpu::ComputePipeline,
    bind: &wgpu::BindGroup,
    words: u32,
    reps: usize,
) -> Result<f64, EngineError> {
    let mut best = f64::INFINITY;
    for rep in 0..=reps.max(1) {
        let mut enc = e
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                label: Some("probe"),
            });
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("probe"),
                timestamp_writes: None,
            });
            pass.set_pipeline(pipeline);
            pass.set_bind_group(0, bind, &[]);
            e.dispatch(&mut pass, words);
        }
        if let Some(prev) = e.in_flight.take() {
            e.wait(prev)?;
        }
        let t0 = Instant::now();
        let idx = e.queue.submit(Some(enc.finish()));
        e.wait(idx)?;
        if rep > 0 {
            best = best.min(t0.elapsed().as_secs_f64());
        }
    }
    Ok(best)
}
