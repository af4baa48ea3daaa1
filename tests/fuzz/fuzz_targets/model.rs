//! Arbitrary bytes as a model file: parsing and validation must return a
//! model or a `ModelError` with a non-empty JSON path and message, and never
//! panic; a small valid model must also grow, and run a few CPU cycles,
//! without panicking.

#![no_main]

use libfuzzer_sys::fuzz_target;
use nsp::model::{Connectivity, Model};

/// Nodes plus growth candidates, roughly: what growing the model costs.
fn cost(m: &Model) -> f64 {
    let mut c: f64 = m.areas.iter().map(|a| a.nodes() as f64).sum();
    for l in &m.links {
        let (Some(f), Some(t)) = (m.area_index(&l.from), m.area_index(&l.to)) else {
            continue;
        };
        let per_row = match &l.connectivity {
            Connectivity::Gaussian { range, .. }
            | Connectivity::InhibitoryGaussian { range, .. }
            | Connectivity::LateralInhibition { range, .. }
            | Connectivity::LateralInhibitionRings { range, .. } => {
                (2.0 * *range as f64 + 2.0).powi(2)
            }
            Connectivity::OneToOne { .. } => 1.0,
            Connectivity::Full { .. } | Connectivity::Segmented { .. } => m.areas[f].nodes() as f64,
        };
        c += m.areas[t].nodes() as f64 * per_row;
    }
    let eye = m
        .world
        .eye
        .as_ref()
        .map_or(0.0, |e| (e.supersample.max(1) as f64).powi(2) * 256.0);
    c + eye + 50.0 * (m.world.objects.len() + m.world.oscillators.len()) as f64
}

fuzz_target!(|data: &[u8]| {
    // Model::load reads files; invalid UTF-8 is covered by tests/hostile.rs.
    let text = String::from_utf8_lossy(data);
    match Model::from_json(&text) {
        Err(e) => {
            assert!(!e.path.is_empty(), "error without a path: {e:?}");
            assert!(
                !e.message.trim().is_empty(),
                "error without a message: {e:?}"
            );
        }
        Ok(m) => {
            // The resolved model (manifest.json) must parse back.
            let resolved = serde_json::to_string(&m.resolved()).unwrap();
            Model::from_json(&resolved).expect("the resolved model re-parses");
            if cost(&m) <= 2e6 {
                if let Ok(net) = nsp::growth::grow(&m) {
                    let (engine, _) = nsp::engine::select(nsp::engine::Backend::Cpu, net).unwrap();
                    let mut sim = nsp::simulation::Simulation::new(&m, engine);
                    for _ in 0..3 {
                        if sim.step().is_err() {
                            break;
                        }
                    }
                }
            }
        }
    }
});
