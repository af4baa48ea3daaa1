//! `nsp inspect`: what a model grows into, before running it.

use crate::model::Model;
use crate::network::Network;
use std::fmt::Write;

fn human_bytes(b: usize) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = b as f64;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < units.len() {
        v /= 1024.0;
        u += 1;
    }
    format!("{v:.1} {}", units[u])
}

/// A human-readable description of a grown model.
pub fn describe(model: &Model, net: &Network) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "model {} (seed {}, {} cycles)",
        model.name, model.seed, model.cycles
    );
    let _ = writeln!(s, "\nareas:");
    let _ = writeln!(
        s,
        "  {:<14} {:>11} {:>9} {:>9}  schedule",
        "name", "size", "kind", "nodes"
    );
    for a in &net.areas {
        let sch = &a.schedule;
        let end = sch.end.map(|e| e.to_string()).unwrap_or_else(|| "-".into());
        let _ = writeln!(
            s,
            "  {:<14} {:>11} {:>9} {:>9}  start {} every {} end {}",
            a.name,
            format!("{}x{}", a.width, a.height),
            format!("{:?}", a.kind).to_lowercase(),
            a.nodes(),
            sch.start,
            sch.every,
            end
        );
    }
    let _ = writeln!(s, "\nlink classes:");
    let _ = writeln!(
        s,
        "  {:<16} {:<24} {:>11} {:>9} {:>9} {:>9}  learns",
        "class", "from -> to", "sign", "synapses", "fan-in", "w_k"
    );
    for c in &net.classes {
        let rows = c.csr.rows.max(1);
        let _ = writeln!(
            s,
            "  {:<16} {:<24} {:>11} {:>9} {:>9.2} {:>9.4}  {}",
            c.name,
            format!("{} -> {}", net.areas[c.from].name, net.areas[c.to].name),
            format!("{:?}", c.sign).to_lowercase(),
            c.csr.nnz(),
            c.csr.nnz() as f64 / rows as f64,
            c.scale,
            if c.learn.is_some() { "yes" } else { "no" }
        );
    }
    let mem = net.memory_estimate();
    let _ = writeln!(
        s,
        "\ntotal: {} nodes, {} synapses ({} learning), memory estimate {} ({} bytes)",
        net.nodes(),
        net.synapses(),
        net.learning_synapses(),
        human_bytes(mem),
        mem
    );
    s
}

/// Memory of `b` instances of `net` run as one batch (`nsp inspect
/// --batch B`, `nsp sweep`): the topology (`row_ptr`, `col_idx`) once,
/// node stages and weights per instance ([`crate::sweep::batch`]).
pub fn describe_batch(net: &Network, b: usize) -> String {
    let per = crate::sweep::batch::instance_bytes(net);
    let shared = net.memory_estimate().saturating_sub(per);
    let total = shared + per * b;
    format!(
        "batch of {b}: {} per instance (node stages and weights), {} shared topology, {} in all ({} bytes; {} as {b} separate runs)\n",
        human_bytes(per),
        human_bytes(shared),
        human_bytes(total),
        total,
        human_bytes(net.memory_estimate() * b)
    )
}
