//! Shared by the test binaries: a hand-built area, the GPU engine or a
//! visible skip, the bit-for-bit state comparator (`state`), and (in
//! `cli`) scratch directories and listings for the binaries that run
//! `nsp`. Each binary uses part of it, hence the `dead_code` allowance.
#![allow(dead_code)]

pub mod cli;
pub mod scene;
pub mod state;

use nsp::engine::gpu::{GpuEngine, GpuOptions};
use nsp::engine::EngineError;
use nsp::model::{AreaKind, NeuronParams};
use nsp::network::{AreaNet, Network};
use nsp::schedule::Schedule;

/// An area of a hand-built network.
pub fn area(
    name: &str,
    w: usize,
    h: usize,
    kind: AreaKind,
    schedule: Schedule,
    neuron: NeuronParams,
) -> AreaNet {
    AreaNet {
        name: name.into(),
        width: w,
        height: h,
        kind,
        schedule,
        neuron,
        updating: true,
        subnodes: vec![],
        stable_difference: None,
    }
}

/// The GPU engine, or `None` (with a message) where there is no adapter and
/// `NSP_REQUIRE_GPU` is not `1`, which makes a missing adapter a failure.
pub fn gpu_or_skip(net: Network, opts: GpuOptions) -> Option<GpuEngine> {
    built_or_skip("GPU engine", || GpuEngine::new(net, opts))
}

/// What `make` builds on the GPU (an engine, a batch), or `None` with the
/// skip message of [`gpu_or_skip`] where there is no adapter.
pub fn built_or_skip<T>(what: &str, make: impl FnOnce() -> Result<T, EngineError>) -> Option<T> {
    match make() {
        Ok(e) => Some(e),
        Err(EngineError::NoAdapter(m))
            if std::env::var("NSP_REQUIRE_GPU").as_deref() != Ok("1") =>
        {
            // Straight to stderr, past the test harness' capture, so the skip
            // shows in a normal `cargo test` run.
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr(),
                "SKIPPED GPU test (no GPU adapter; NSP_REQUIRE_GPU=1 makes this a failure): {m}"
            );
            None
        }
        Err(e) => panic!("{what}: {e}"),
    }
}
