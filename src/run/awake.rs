//! The awake fraction of sleeping areas (equations.md section 12): after
//! every cycle, per area with `stable_difference`, the fraction of its
//! nodes the cycle recomputed; `nsp run` writes them to
//! `DIR/awake_fraction.npy` (`[cycles, areas]`, float32) and sums them up
//! in the manifest's `awake_fraction`.

use super::RunError;
use crate::network::Network;
use crate::record::manifest::AwakeFraction;
use crate::simulation::{Observer, Simulation};
use std::collections::BTreeMap;
use std::path::Path;

/// File name of the per-cycle fractions, in the run's directory.
pub const FILE: &str = "awake_fraction.npy";

/// The observer: one row of fractions per cycle.
pub struct Awake {
    /// Indices of the sleeping areas, in network order.
    areas: Vec<usize>,
    nodes: Vec<usize>,
    names: Vec<String>,
    rows: Vec<f32>,
}

impl Awake {
    /// `None` for a network without sleeping areas (nothing is written).
    pub fn new(net: &Network) -> Option<Awake> {
        let areas: Vec<usize> = (0..net.areas.len())
            .filter(|&a| net.areas[a].stable_difference.is_some())
            .collect();
        if areas.is_empty() {
            return None;
        }
        Some(Awake {
            nodes: areas.iter().map(|&a| net.areas[a].nodes()).collect(),
            names: areas.iter().map(|&a| net.areas[a].name.clone()).collect(),
            areas,
            rows: Vec::new(),
        })
    }

    /// Writes the file and returns the manifest's summary.
    pub fn finish(&self, out: &Path) -> Result<BTreeMap<String, AwakeFraction>, RunError> {
        let k = self.areas.len();
        let cycles = self.rows.len() / k;
        crate::record::npy::write_f32(&out.join(FILE), &[cycles, k], &self.rows)
            .map_err(|e| RunError::Output(e.to_string()))?;
        let mut summary = BTreeMap::new();
        for (c, name) in self.names.iter().enumerate() {
            let col: Vec<f64> = (0..cycles).map(|t| self.rows[t * k + c] as f64).collect();
            let fold = |f: fn(f64, f64) -> f64, init: f64| col.iter().copied().fold(init, f);
            summary.insert(
                name.clone(),
                AwakeFraction {
                    mean: if cycles == 0 {
                        0.0
                    } else {
                        col.iter().sum::<f64>() / cycles as f64
                    },
                    min: if cycles == 0 {
                        0.0
                    } else {
                        fold(f64::min, f64::INFINITY)
                    },
                    max: if cycles == 0 {
                        0.0
                    } else {
                        fold(f64::max, f64::NEG_INFINITY)
                    },
                    file: FILE.into(),
                    column: c,
                },
            );
        }
        Ok(summary)
    }
}

impl Observer for Awake {
    type Error = RunError;
    fn fires(&self, _t: u64) -> bool {
        true
    }
    fn observe(&mut self, _t: u64, sim: &mut Simulation) -> Result<(), RunError> {
        let counts = sim.engine.awake()?;
        for (&a, &n) in self.areas.iter().zip(&self.nodes) {
            let c = counts.get(a).copied().unwrap_or(n);
            self.rows.push(c as f32 / n as f32);
        }
        Ok(())
    }
}
