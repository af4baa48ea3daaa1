//! `nsp bench`: grow, warm up and time models on engines (issue 6).

use crate::engine::Backend;
use std::path::PathBuf;

/// What `nsp bench` is told.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Model files; empty means the built-in Neurobot II.
    pub models: Vec<PathBuf>,
    pub engines: Vec<Backend>,
    pub cycles: u64,
    pub warmup: u64,
}

/// One row of the table.
#[derive(Clone, Debug, serde::Serialize)]
pub struct BenchRow {
    pub model: String,
    pub engine: String,
    pub adapter: String,
    pub nodes: usize,
    pub synapses: usize,
    pub learning_synapses: usize,
    pub bytes: usize,
    pub growth_s: f64,
    pub s_per_cycle: f64,
    pub synapse_updates_per_s: f64,
    pub gb_per_s: f64,
    pub probe_gb_per_s: f64,
}

/// Runs the benchmark.
pub fn run(_opts: &BenchOptions) -> Result<Vec<BenchRow>, String> {
    Err("nsp bench is not implemented yet".into())
}

/// The rows as an aligned text table.
pub fn table(rows: &[BenchRow]) -> String {
    let mut s = format!(
        "{:<14} {:<6} {:>9} {:>11} {:>12} {:>11} {:>14} {:>8} {:>9}\n",
        "model",
        "engine",
        "nodes",
        "synapses",
        "s/cycle",
        "cycles/s",
        "syn-updates/s",
        "GB/s",
        "roofline"
    );
    for r in rows {
        s += &format!(
            "{:<14} {:<6} {:>9} {:>11} {:>12.3e} {:>11.1} {:>14.3e} {:>8.2} {:>8.0}%\n",
            r.model,
            r.engine,
            r.nodes,
            r.synapses,
            r.s_per_cycle,
            1.0 / r.s_per_cycle,
            r.synapse_updates_per_s,
            r.gb_per_s,
            100.0 * r.gb_per_s / r.probe_gb_per_s.max(1e-9)
        );
    }
    s
}
