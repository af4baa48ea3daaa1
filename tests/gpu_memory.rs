//! What the GPU engine holds: its device buffers and the host's row
//! pointers come within 10% of `nsp inspect`'s estimate (8 bytes a link,
//! 4 a row pointer, 32 a node), and the host keeps no per-link copy; the
//! device's copy-bandwidth probe copies and reports a rate.

use nsp::engine::gpu::{GpuEngine, GpuOptions};
use nsp::engine::Engine;
use nsp::model::Model;

mod common;

fn gpu(net: nsp::network::Network) -> Option<GpuEngine> {
    common::gpu_or_skip(net, GpuOptions::default())
}

#[test]
fn gpu_memory_is_within_ten_percent_of_the_estimate() {
    let darwin3 = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/bench/darwin3.json"
    ))
    .unwrap();
    for text in [nsp::model::NEUROBOT2_JSON, darwin3.as_str()] {
        let model = Model::from_json(text).unwrap();
        let net = nsp::growth::grow(&model).unwrap();
        let est = net.memory_estimate() as f64;
        let links = 8 * net.synapses();
        let grown: Vec<Vec<f32>> = net.classes.iter().map(|c| c.csr.weights.clone()).collect();
        let Some(mut g) = gpu(net) else { return };
        let held = g.allocated_bytes() as f64;
        eprintln!(
            "{}: estimate {est}, GPU engine {held} ({:+.1}%)",
            model.name,
            100.0 * (held / est - 1.0)
        );
        assert!(
            (held / est - 1.0).abs() <= 0.10,
            "{}: estimate {est}, GPU engine holds {held}",
            model.name
        );
        // The links are counted once: a second copy would be 8 bytes a
        // link over the estimate.
        assert!(held < est + 0.5 * links as f64, "{}", model.name);
        for c in &g.network().classes {
            assert!(c.csr.col_idx.is_empty() && c.csr.weights.is_empty());
            assert_eq!(c.csr.nnz() as u32, *c.csr.row_ptr.last().unwrap());
        }
        // The weights are on the device, in CSR order.
        for (k, w) in grown.iter().enumerate() {
            assert_eq!(&g.read_weights(k).unwrap(), w, "{} class {k}", model.name);
        }
    }
}

#[test]
fn the_device_copy_probe_copies_and_reports_a_rate() {
    let model = Model::from_json(nsp::model::NEUROBOT2_JSON).unwrap();
    let net = nsp::growth::grow(&model).unwrap();
    let Some(mut g) = gpu(net) else { return };
    // Two sizes: the dispatch folds into y only for the larger one.
    for mib in [8, 1] {
        let gbs = nsp::engine::gpu::probe::copy_probe(&mut g, mib, 2).unwrap();
        assert!(gbs.is_finite() && gbs > 0.01, "{mib} MiB: {gbs} GB/s");
    }
    // The engine still runs afterwards.
    g.step(0).unwrap();
}
