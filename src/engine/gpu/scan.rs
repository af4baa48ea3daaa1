//! The non-finite guard on the device: a list of buffer regions (every
//! float stage, every class' weights chunk by chunk), one scan kernel over
//! them that leaves one u32 per region, and the answer in the reference's
//! order ([`NonFinite::find`]). Only the found indices and the offending
//! value come back to the host.

use super::params::ScanParams;
use super::records::Records;
use super::upload::{AreaGpu, ClassGpu, StateBuffers};
use super::{whole, Engine, EngineError, GpuEngine, NonFinite};
use crate::state::Stage;

/// What one region of the non-finite scan covers.
#[derive(Clone, Copy, Debug)]
enum ScanWhat {
    /// One float stage over every area.
    Stage(Stage),
    /// One weight chunk: its class and the chunk's first link (CSR order).
    Weights { class: usize, first_link: usize },
}

/// One region as the scan kernel sees it: its values, its bind group and
/// the dynamic offset of its [`ScanParams`] record.
struct ScanRegion {
    what: ScanWhat,
    n: u32,
    bind: wgpu::BindGroup,
    param_offset: u32,
}

/// The scan's regions and the buffer of their found indices.
pub(super) struct Scan {
    regions: Vec<ScanRegion>,
    /// One u32 per scan region: the first non-finite index or u32::MAX.
    pub(super) found: wgpu::Buffer,
}

/// The regions of the scan, as (what, buffer, first value, values): every
/// float stage, then every class' weights chunk by chunk; empty ones left
/// out.
fn scan_list<'a>(
    state: &'a StateBuffers,
    areas: &'a [AreaGpu],
    classes: &[ClassGpu],
    total: u64,
) -> Vec<(ScanWhat, &'a wgpu::Buffer, u64, u64)> {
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
    scan_list
}

impl Scan {
    /// The scan of a single engine's state (its records pushed to
    /// `records`). A batch's instances are scanned from their read-back
    /// state ([`GpuEngine::find_non_finite_of`]): one scan slot cannot tell
    /// them apart, so a batch gets no regions.
    pub(super) fn new(
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        (state, areas, classes): (&StateBuffers, &[AreaGpu], &[ClassGpu]),
        (total, bsize): (u64, u64),
        records: &mut Records,
    ) -> Scan {
        let mut scan_list = scan_list(state, areas, classes, total);
        if bsize > 1 {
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
                        layout,
                        entries: &[whole(buf, 0), whole(&found, 1)],
                    }),
                    param_offset: records.push(bytemuck::bytes_of(&sp)),
                }
            })
            .collect();
        Scan {
            regions: scan_regions,
            found,
        }
    }
}

impl GpuEngine {
    /// A scan kernel over every float stage and weight on the device; only
    /// one u32 per region (and the offending value) comes back. Reports
    /// what [`NonFinite::find`] reports on the full state.
    pub(super) fn scan_non_finite(&mut self) -> Result<Option<NonFinite>, EngineError> {
        self.check()?;
        if self.scan.regions.is_empty() {
            return Ok(None);
        }
        let none = vec![u32::MAX; self.scan.regions.len()];
        self.queue
            .write_buffer(&self.scan.found, 0, bytemuck::cast_slice(&none));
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
            for r in &self.scan.regions {
                pass.set_bind_group(0, &r.bind, &[]);
                pass.set_bind_group(1, &self.bind_scan_params, &[r.param_offset]);
                self.dispatch(&mut pass, r.n);
            }
        }
        self.submit(enc)?;
        let found = self.scan.found.clone();
        let bytes = self.read_regions(&[(&found, 0, 4 * self.scan.regions.len() as u64)])?;
        let found: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes[0]);
        // The state scan's order: the first area with a bad node, in it the
        // first stage (Stage order), in that the first node; then weights.
        let mut best: Option<(usize, usize, Stage, usize)> = None;
        for (r, &idx) in self.scan.regions.iter().zip(&found) {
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
        for (r, &idx) in self.scan.regions.iter().zip(&found) {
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
    pub(super) fn find_non_finite_of(
        &mut self,
        b: usize,
    ) -> Result<Option<NonFinite>, EngineError> {
        if self.batch == 1 {
            return self.scan_non_finite();
        }
        Ok(NonFinite::find(&self.state_of(b)?))
    }
}
