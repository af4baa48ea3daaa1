//! The device: opening it with the callbacks that poison the engine on a
//! lost device or a validation error, submissions and waits bounded by
//! [`GpuOptions::timeout`](super::GpuOptions::timeout), dispatch sizes and
//! reads of buffer regions back to the host. Once poisoned, every call
//! returns the first error.

use super::{EngineError, GpuEngine, WORKGROUP};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

/// The first device error, shared with the device's callbacks.
pub(super) type Poison = Arc<Mutex<Option<String>>>;

/// Opens a device on `adapter` with the adapter's own limits, whose
/// device-lost and uncaptured-error callbacks record the first error in
/// the returned [`Poison`].
pub(super) fn open(
    adapter: &wgpu::Adapter,
    adapter_name: &str,
) -> Result<(wgpu::Device, wgpu::Queue, Poison), EngineError> {
    let limits = adapter.limits();
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("nsp"),
        required_features: wgpu::Features::empty(),
        required_limits: limits,
        ..Default::default()
    }))
    .map_err(|e| EngineError::Device(format!("cannot open {adapter_name}: {e}")))?;
    let poison: Poison = Arc::new(Mutex::new(None));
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
    Ok((device, queue, poison))
}

impl GpuEngine {
    /// Err once a callback or a timeout has poisoned the engine.
    pub(super) fn check(&self) -> Result<(), EngineError> {
        let g = self.poison.lock().unwrap_or_else(|e| e.into_inner());
        match g.as_ref() {
            Some(msg) => Err(EngineError::Device(msg.clone())),
            None => Ok(()),
        }
    }

    pub(super) fn poison_with(&self, msg: String) -> EngineError {
        let mut g = self.poison.lock().unwrap_or_else(|e| e.into_inner());
        g.get_or_insert(msg.clone());
        EngineError::Device(msg)
    }

    /// Waits (at most `opts.timeout`) until submission `idx` has finished.
    pub(super) fn wait(&mut self, idx: wgpu::SubmissionIndex) -> Result<(), EngineError> {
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
    pub(super) fn submit(&mut self, enc: wgpu::CommandEncoder) -> Result<(), EngineError> {
        let idx = self.queue.submit(Some(enc.finish()));
        self.check()?;
        if let Some(prev) = self.in_flight.replace(idx) {
            self.wait(prev)?;
        }
        Ok(())
    }

    pub(super) fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, threads: u32) {
        self.dispatch_instances(pass, threads, 1);
    }

    /// `threads` threads for each of `instances` instances (workgroup z).
    pub(super) fn dispatch_instances(
        &self,
        pass: &mut wgpu::ComputePass<'_>,
        threads: u32,
        instances: u32,
    ) {
        if threads == 0 {
            return;
        }
        let groups = threads.div_ceil(WORKGROUP);
        let x = groups.min(self.max_groups);
        pass.dispatch_workgroups(x, groups.div_ceil(x), instances);
    }

    /// Copies buffer regions `(buffer, byte offset, bytes)` back to the CPU
    /// in one submission and one mapping.
    pub(super) fn read_regions(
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::gpu::GpuOptions;
    use crate::engine::Engine;
    use crate::model::{AreaKind, NeuronParams};
    use crate::network::AreaNet;
    use crate::network::Network;
    use crate::schedule::Schedule;
    use crate::state::Stage;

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
