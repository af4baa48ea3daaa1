//! Subnodes, transmission delays and sleeping nodes (equations.md sections
//! 10-12) on the GPU: the device twin of `engine::extras`, which
//! the CPU engines share. A network that uses any of them runs its own
//! kernels (`shaders/extras.wgsl` with `area_extras.wgsl`,
//! `learn_extras.wgsl`, `watch.wgsl`); a network without them runs the
//! kernels of `mod.rs` unchanged. The fused fast path (learning inside the
//! area kernel) is not used with extras: their learning needs the delayed
//! presynaptic values and wakes sleeping nodes, so it runs in
//! `learn_extras` after every area has updated, as the reference runs it.
//!
//! Device state: one float buffer with each delayed source area's ring of
//! `D_a + 1` rows (rotated by a per-cycle head, never by copying rows), each
//! area's subnode states and the watch references rho; one u32 buffer with
//! the asleep flags and moved cycles of every node (as `1 + cycle`, so a
//! run with sleeping areas stops below 2^32 - 2048 cycles); one atomic
//! counter of computed nodes per area. A batch of more than one instance
//! refuses a network with extras (`mod.rs`).

use super::pipelines::{compute_pipeline, sized, whole, Layouts};
use super::upload::Alloc;
use super::{align_up, GpuEngine, WORKGROUP};
use crate::engine::EngineError;
use crate::model::SubnodeTarget;
use crate::network::Network;
use crate::state::{AreaState, State};

/// The complete WGSL source of each extras kernel, by name, from the one
/// kernel table ([`super::shaders::KERNELS`]).
pub fn shader_sources() -> Vec<(&'static str, String)> {
    super::shaders::sources(true)
}

/// Storage buffers an extras kernel binds: the area kernel's 13 and the
/// extras' 5 (group 3).
pub const STORAGE_BUFFERS_NEEDED: u32 = super::STORAGE_BUFFERS_NEEDED + 5;

/// Words of the table's header and of one area's record (extras.wgsl).
const HEADER_WORDS: usize = 8;
const AREA_WORDS: usize = 10;
const NO_SUBNODE: u32 = u32::MAX;

/// The last cycle a run of cycles may reach with sleeping areas: asleep
/// and moved hold `1 + cycle` in a u32, plus a delay of at most 1024.
const LAST_SLEEPING_CYCLE: u64 = u32::MAX as u64 - 2048;

/// The extras' device state and kernels of one engine.
pub(super) struct Extras {
    fstate: wgpu::Buffer,
    sleep: wgpu::Buffer,
    awake: wgpu::Buffer,
    cycle: wgpu::Buffer,
    /// Stride of the per-cycle records in `cycle`.
    stride: u64,
    bind: wgpu::BindGroup,
    area: wgpu::ComputePipeline,
    learn: wgpu::ComputePipeline,
    watch: wgpu::ComputePipeline,
    /// Per area: first float of its ring and its rows (0: no ring).
    ring_base: Vec<u64>,
    ring_rows: Vec<u32>,
    /// Per area: first float of its subnode states.
    sub_base: Vec<u64>,
    rho_base: u64,
    /// Per area the physical ring row of the newest snapshot.
    heads: Vec<u32>,
    /// Per area whether a sleeping area reads it.
    watched: Vec<bool>,
    /// Per class its class-table entry (the learn flags' order).
    table_index: Vec<u32>,
    /// Which areas fired in the last cycle run ([`GpuEngine::awake_counts`]).
    last_fired: Option<Vec<bool>>,
}

fn storage(binding: u32, read_only: bool, dynamic: Option<u64>) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: dynamic.is_some(),
            min_binding_size: dynamic.and_then(wgpu::BufferSize::new),
        },
        count: None,
    }
}

/// Where the extras' floats lie: per area its ring (first float, rows;
/// 0 rows: no ring) and its subnode states, then rho by global node.
struct FloatLayout {
    ring_base: Vec<u64>,
    ring_rows: Vec<u32>,
    sub_base: Vec<u64>,
    rho_base: u64,
    floats: u64,
}

fn float_layout(net: &Network, total: u64) -> FloatLayout {
    let depths = net.delay_depths();
    let mut cursor = 0u64;
    let (mut ring_base, mut ring_rows, mut sub_base) = (vec![], vec![], vec![]);
    for (a, area) in net.areas.iter().enumerate() {
        ring_base.push(cursor);
        let rows = if depths[a] > 0 {
            depths[a] as u32 + 1
        } else {
            0
        };
        ring_rows.push(rows);
        cursor += rows as u64 * area.nodes() as u64;
    }
    for area in &net.areas {
        sub_base.push(cursor);
        cursor += (area.subnodes.len() * area.nodes()) as u64;
    }
    let rho_base = cursor;
    if net.watch_eps().iter().any(|w| w.is_some()) {
        cursor += total;
    }
    FloatLayout {
        ring_base,
        ring_rows,
        sub_base,
        rho_base,
        floats: cursor,
    }
}

/// The table extras.wgsl reads: header, areas, class entries, subnodes.
fn table(
    net: &Network,
    node_offset: &[u64],
    total: u64,
    f: &FloatLayout,
    index: &[u32],
) -> Vec<u32> {
    let areas = net.areas.len();
    let entries = index.len();
    let class_base = HEADER_WORDS + AREA_WORDS * areas;
    let sub_base = class_base + 4 * entries;
    let mut t = vec![
        total as u32,
        areas as u32,
        class_base as u32,
        sub_base as u32,
        f.rho_base as u32,
        areas as u32,
        0,
        0,
    ];
    let watch = net.watch_eps();
    let mut sub_first = 0u32;
    for (a, area) in net.areas.iter().enumerate() {
        t.extend([
            area.nodes() as u32,
            node_offset[a] as u32,
            f.sub_base[a] as u32,
            area.subnodes.len() as u32,
            sub_first,
            area.stable_difference.is_some() as u32,
            area.stable_difference.unwrap_or(0.0).to_bits(),
            watch[a].unwrap_or(0.0).to_bits(),
            f.ring_base[a] as u32,
            f.ring_rows[a].max(1),
        ]);
        sub_first += area.subnodes.len() as u32;
    }
    let mut classes = vec![[0u32; 4]; entries];
    for (k, c) in net.classes.iter().enumerate() {
        classes[index[k] as usize] = [
            c.subnode.map_or(NO_SUBNODE, |m| m as u32),
            c.delay,
            c.from as u32,
            0,
        ];
    }
    t.extend(classes.iter().flatten());
    for area in &net.areas {
        for s in &area.subnodes {
            let target = (s.target == SubnodeTarget::Inhibition) as u32;
            t.extend([s.gain.to_bits(), s.decay.to_bits(), target, 0]);
        }
    }
    t
}

impl Extras {
    /// The extras of `net` (single instance), or `None` for a network
    /// without them. `table_index`: per class its class-table entry.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        alloc: &Alloc<'_>,
        net: &Network,
        node_offset: &[u64],
        total: u64,
        table_index: Vec<u32>,
        layouts: &Layouts,
        cycle_slots: u32,
        binding_limit: u64,
    ) -> Result<Option<Extras>, EngineError> {
        if !net.uses_extras() {
            return Ok(None);
        }
        let (device, queue) = (alloc.device, alloc.queue);
        let limits = device.limits();
        if limits.max_storage_buffers_per_shader_stage < STORAGE_BUFFERS_NEEDED
            || limits.max_bind_groups < 4
        {
            return Err(EngineError::Device(format!(
                "subnodes, delays and sleeping nodes need {STORAGE_BUFFERS_NEEDED} storage buffers \
                 per shader stage and 4 bind groups; this adapter allows {} and {}",
                limits.max_storage_buffers_per_shader_stage, limits.max_bind_groups
            )));
        }
        let f = float_layout(net, total);
        if 4 * f.floats > binding_limit || f.floats > u32::MAX as u64 / 2 {
            return Err(EngineError::Device(format!(
                "the delay rings and subnode states need {} bytes, above the adapter's binding limit of {binding_limit} bytes",
                4 * f.floats
            )));
        }
        let mk = |label: &str, bytes: u64| alloc.buffer(label, bytes);
        let align = limits.min_storage_buffer_offset_alignment as u64;
        let stride = align_up(4 * (net.areas.len() + table_index.len()) as u64, align);
        let fstate = mk("extras floats", 4 * f.floats);
        let sleep = mk("extras sleep", 8 * total);
        let awake = mk("extras awake", 4 * net.areas.len() as u64);
        let cycle = mk("extras cycles", stride * cycle_slots as u64);
        let words = table(net, node_offset, total, &f, &table_index);
        let table_buf = mk("extras table", 4 * words.len() as u64);
        queue.write_buffer(&table_buf, 0, bytemuck::cast_slice(&words));
        let l_extras = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("extras"),
            entries: &[
                storage(0, true, None),
                storage(1, true, Some(stride)),
                storage(2, false, None),
                storage(3, false, None),
                storage(4, false, None),
            ],
        });
        let bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("extras"),
            layout: &l_extras,
            entries: &[
                whole(&table_buf, 0),
                sized(&cycle, 1, stride),
                whole(&fstate, 2),
                whole(&sleep, 3),
                whole(&awake, 4),
            ],
        });
        let read = [
            Some(&layouts.area_state),
            Some(&layouts.csr_read),
            Some(&layouts.area_params),
            Some(&l_extras),
        ];
        let mut learn = read;
        learn[1] = Some(&layouts.csr_learn);
        Ok(Some(Extras {
            area: compute_pipeline(device, "area_extras", &read)?,
            learn: compute_pipeline(device, "learn_extras", &learn)?,
            watch: compute_pipeline(device, "watch", &read)?,
            fstate,
            sleep,
            awake,
            cycle,
            stride,
            bind,
            heads: vec![0; net.areas.len()],
            watched: net.watch_eps().iter().map(|w| w.is_some()).collect(),
            table_index,
            last_fired: None,
            ring_base: f.ring_base,
            ring_rows: f.ring_rows,
            sub_base: f.sub_base,
            rho_base: f.rho_base,
        }))
    }

    /// Start of a cycle: each ring's head moves back one row, which the
    /// snapshot then overwrites (the oldest, no longer read).
    fn advance(&self, heads: &mut [u32]) {
        for (h, &rows) in heads.iter_mut().zip(&self.ring_rows) {
            if rows > 0 {
                *h = (*h + rows - 1) % rows;
            }
        }
    }
}

impl GpuEngine {
    /// [`GpuEngine::run_cycles`] of a network with extras: every cycle is
    /// encoded, fired or not, since the snapshot, the rings and the watch
    /// move in every cycle (equations.md section 11).
    pub(super) fn run_extras_cycles(&mut self, from: u64, to: u64) -> Result<(), EngineError> {
        self.check()?;
        let Some(x) = self.extras.as_ref() else {
            return Ok(());
        };
        let net = &self.nets[0];
        if to > LAST_SLEEPING_CYCLE && net.areas.iter().any(|a| a.stable_difference.is_some()) {
            return Err(EngineError::BadState(format!(
                "the GPU engine keeps sleeping nodes' cycles in 32 bits: cycle {to} is past {LAST_SLEEPING_CYCLE}"
            )));
        }
        let mut heads = x.heads.clone();
        let mut t = from;
        while t < to {
            let n = (to - t).min(self.cycle_slots as u64) as u32;
            let records = self.cycle_records(t, n);
            let x = self.extras.as_ref().expect("extras");
            let mut xrecords = vec![0u32; (n as u64 * x.stride / 4) as usize];
            let mut enc = self
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("cycles with extras"),
                });
            for i in 0..n {
                let c = t + i as u64;
                x.advance(&mut heads);
                let at = (i as u64 * x.stride / 4) as usize;
                let areas = heads.len();
                xrecords[at..at + areas].copy_from_slice(&heads);
                for (k, class) in self.nets[0].classes.iter().enumerate() {
                    xrecords[at + areas + x.table_index[k] as usize] = class.learns_at(c) as u32;
                }
                self.encode_extras_cycle(x, &mut enc, c, i, &heads);
            }
            self.queue.write_buffer(&self.cycles, 0, &records);
            self.queue
                .write_buffer(&x.cycle, 0, bytemuck::cast_slice(&xrecords));
            let last: Vec<bool> = self.nets[0]
                .areas
                .iter()
                .map(|a| a.updates_at(t + n as u64 - 1))
                .collect();
            let x = self.extras.as_mut().expect("extras");
            x.heads.clone_from(&heads);
            x.last_fired = Some(last);
            self.submit(enc)?;
            t += n as u64;
        }
        self.check()
    }

    /// Encodes cycle `t` (cycle record slot `slot`, ring heads `heads`):
    /// snapshot, ring rows, watch, the areas that fire, learning.
    fn encode_extras_cycle(
        &self,
        x: &Extras,
        enc: &mut wgpu::CommandEncoder,
        t: u64,
        slot: u32,
        heads: &[u32],
    ) {
        let net = &self.nets[0];
        let s = &self.state;
        enc.copy_buffer_to_buffer(&s.output, 0, &s.snapshot, 0, 4 * self.total_nodes);
        for (a, area) in net.areas.iter().enumerate() {
            if x.ring_rows[a] > 0 {
                let n = area.nodes() as u64;
                let row = x.ring_base[a] + heads[a] as u64 * n;
                enc.copy_buffer_to_buffer(
                    &s.output,
                    4 * self.node_offset[a],
                    &x.fstate,
                    4 * row,
                    4 * n,
                );
            }
        }
        enc.clear_buffer(&x.awake, 0, None);
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("cycle with extras"),
            timestamp_writes: None,
        });
        let cycle_offset = (slot as u64 * self.stride) as u32;
        let x_offset = (slot as u64 * x.stride) as u32;
        // One kernel over the row chunks of the areas `which` picks.
        let mut run =
            |pipe: &wgpu::ComputePipeline, learning: bool, which: &dyn Fn(usize) -> bool| {
                pass.set_pipeline(pipe);
                pass.set_bind_group(0, &self.bind_area_state, &[]);
                pass.set_bind_group(3, &x.bind, &[x_offset]);
                for (a, area) in self.areas.iter().enumerate() {
                    if !which(a) {
                        continue;
                    }
                    for ch in &area.chunks {
                        let links = match (&ch.bind_learn, learning) {
                            (Some(bg), true) => bg,
                            _ => &ch.bind_read,
                        };
                        pass.set_bind_group(1, links, &[]);
                        pass.set_bind_group(
                            2,
                            &self.bind_area_params,
                            &[ch.param_offset, cycle_offset],
                        );
                        let groups = ch.rows.div_ceil(WORKGROUP);
                        let gx = groups.min(self.max_groups);
                        if groups > 0 {
                            pass.dispatch_workgroups(gx, groups.div_ceil(gx), 1);
                        }
                    }
                }
            };
        // The watch reads this cycle's snapshot (section 12) ...
        if x.watched.iter().any(|&w| w) {
            run(&x.watch, false, &|a| x.watched[a]);
        }
        // ... the areas that fire read it, the rings and the watch ...
        run(&x.area, false, &|a| net.areas[a].updates_at(t));
        // ... and learning reads the averages they left.
        let learns = |a: usize| net.classes.iter().any(|c| c.to == a && c.learns_at(t));
        if (0..net.areas.len()).any(learns) {
            run(&x.learn, true, &learns);
        }
    }

    /// Per area the nodes the last cycle computed: every node of a firing
    /// area without sleeping, the device's count for a sleeping one.
    pub(super) fn awake_counts(&mut self) -> Result<Vec<usize>, EngineError> {
        let Some(fired) = self.extras.as_ref().and_then(|x| x.last_fired.clone()) else {
            return Ok(Vec::new());
        };
        let buf = self.extras.as_ref().expect("extras").awake.clone();
        let bytes = self.read_regions(&[(&buf, 0, 4 * fired.len() as u64)])?;
        let counts: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes[0]);
        Ok(self.nets[0]
            .areas
            .iter()
            .zip(fired.iter().zip(counts))
            .map(|(a, (&f, c))| match (f, a.stable_difference) {
                (false, _) => 0,
                (true, Some(_)) => c as usize,
                (true, None) => a.nodes(),
            })
            .collect())
    }

    /// The extras' part of [`GpuEngine::state_of`]: the rings as histories
    /// (`D_a` rows, `o^(t-1)` first, as [`crate::engine::extras::with_history`]
    /// gives them), the subnode states, asleep flags, rho and moved.
    pub(super) fn read_extras(&mut self, areas: &mut [AreaState]) -> Result<(), EngineError> {
        let Some(x) = self.extras.as_ref() else {
            return Ok(());
        };
        let (fbuf, sbuf) = (x.fstate.clone(), x.sleep.clone());
        let data = self.read_regions(&[(&fbuf, 0, fbuf.size()), (&sbuf, 0, sbuf.size())])?;
        let f: Vec<f32> = bytemuck::pod_collect_to_vec(&data[0]);
        let sl: Vec<u32> = bytemuck::pod_collect_to_vec(&data[1]);
        let x = self.extras.as_ref().expect("extras");
        let total = self.total_nodes as usize;
        for (a, (area, st)) in self.nets[0].areas.iter().zip(areas.iter_mut()).enumerate() {
            let n = area.nodes();
            let at = |base: u64, row: u64| (base + row * n as u64) as usize;
            let rows = x.ring_rows[a];
            st.history = (0..rows.saturating_sub(1))
                .map(|d| {
                    let row = (x.heads[a] + d) % rows;
                    f[at(x.ring_base[a], row as u64)..][..n].to_vec()
                })
                .collect();
            st.subnodes = (0..area.subnodes.len())
                .map(|m| f[at(x.sub_base[a], m as u64)..][..n].to_vec())
                .collect();
            let g = self.node_offset[a] as usize;
            if area.stable_difference.is_some() {
                st.asleep = sl[g..g + n].iter().map(|&v| v as u64).collect();
            }
            if x.watched[a] {
                st.rho = f[x.rho_base as usize + g..][..n].to_vec();
                st.moved = sl[total + g..total + g + n]
                    .iter()
                    .map(|&v| v as u64)
                    .collect();
            }
        }
        Ok(())
    }

    /// The extras' part of writing a state (shapes checked): what it
    /// lacks is filled in as the CPU engines fill it in
    /// ([`crate::engine::extras::complete`]); the rings start at head 0.
    pub(super) fn write_extras(&mut self, state: &State) -> Result<(), EngineError> {
        let Some(x) = self.extras.as_ref() else {
            return Ok(());
        };
        let net = &self.nets[0];
        let mut st = state.clone();
        crate::engine::extras::complete(net, &mut st);
        let narrow = |v: &[u64], what: &str| -> Result<Vec<u32>, EngineError> {
            v.iter()
                .map(|&c| {
                    u32::try_from(c)
                        .ok()
                        .filter(|&c| c as u64 <= LAST_SLEEPING_CYCLE)
                        .ok_or_else(|| {
                            EngineError::BadState(format!(
                                "{what} {c} is past the GPU engine's 32-bit cycles"
                            ))
                        })
                })
                .collect()
        };
        let total = self.total_nodes as usize;
        let mut f = vec![0f32; (x.fstate.size() / 4) as usize];
        let mut sl = vec![0u32; 2 * total];
        for (a, (area, s)) in net.areas.iter().zip(&st.areas).enumerate() {
            let n = area.nodes();
            let rb = x.ring_base[a] as usize;
            for (d, h) in s.history.iter().enumerate() {
                f[rb + d * n..][..n].copy_from_slice(h);
            }
            if x.ring_rows[a] > 0 {
                let d = s.history.len();
                f[rb + d * n..][..n].copy_from_slice(&s.output);
            }
            for (m, u) in s.subnodes.iter().enumerate() {
                f[x.sub_base[a] as usize + m * n..][..n].copy_from_slice(u);
            }
            let g = self.node_offset[a] as usize;
            if !s.asleep.is_empty() {
                sl[g..g + n].copy_from_slice(&narrow(&s.asleep, "an asleep flag's cycle")?);
            }
            if x.watched[a] {
                f[x.rho_base as usize + g..][..n].copy_from_slice(&s.rho);
                sl[total + g..total + g + n].copy_from_slice(&narrow(&s.moved, "a moved cycle")?);
            }
        }
        self.queue
            .write_buffer(&x.fstate, 0, bytemuck::cast_slice(&f));
        self.queue
            .write_buffer(&x.sleep, 0, bytemuck::cast_slice(&sl));
        let areas = net.areas.len();
        if let Some(x) = self.extras.as_mut() {
            x.heads = vec![0; areas];
        }
        self.check()
    }
}
