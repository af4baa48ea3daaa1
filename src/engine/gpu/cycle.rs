//! One cycle on the device (equations.md sections 3-4, `docs/gpu.md`): the
//! snapshot copy, the area kernels of every scheduled area chunk, the
//! learning kernels not fused into them, and runs of many cycles encoded
//! into few submissions.

use super::params::CycleParams;
use super::{EngineError, GpuEngine};

impl GpuEngine {
    /// Encodes the neural and learning phases of cycle `t`, whose cycle
    /// record is in slot `slot`. Returns false if nothing fires.
    pub(super) fn encode_cycle(&self, enc: &mut wgpu::CommandEncoder, t: u64, slot: u32) -> bool {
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
    pub(super) fn cycle_records(&self, t: u64, n: u32) -> Vec<u8> {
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
    pub(super) fn run_cycles(&mut self, from: u64, to: u64) -> Result<(), EngineError> {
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
}
