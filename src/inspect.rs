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
/// --batch B`, `nsp sweep`): on the CPU the topology (`row_ptr`,
/// `col_idx`) once, node stages, weights and the engine's link copies per
/// instance
/// ([`crate::sweep::batch`]); on the GPU the links' structure and the
/// weights of classes into areas where nothing learns once, node stages,
/// parameter records and learned weights per instance
/// ([`crate::engine::gpu::batch::memory`]).
pub fn describe_batch(net: &Network, b: usize) -> String {
    let per = crate::sweep::batch::instance_bytes(net);
    let shared = crate::sweep::batch::shared_bytes(net);
    let total = crate::sweep::batch::batch_bytes(net, b);
    let gpu = crate::engine::gpu::batch::memory(net, b);
    format!(
        "batch of {b}: {} per instance (node stages, weights, link copies), {} shared topology, {} in all ({} bytes; {} as {b} separate runs)\n\
         gpu batch of {b}: {} per instance (node stages, records, learned weights), {} shared (links, unlearned weights), {} in all ({} bytes)\n",
        human_bytes(per),
        human_bytes(shared),
        human_bytes(total),
        total,
        human_bytes((per + shared).saturating_mul(b)),
        human_bytes(gpu.per_instance),
        human_bytes(gpu.shared),
        human_bytes(gpu.total(b)),
        gpu.total(b)
    )
}

/// The `batch` block of `nsp inspect --json --batch B`: the CPU's bytes
/// per instance and the GPU's per instance and shared.
pub fn batch_json(net: &Network, b: usize) -> serde_json::Value {
    let gpu = crate::engine::gpu::batch::memory(net, b);
    serde_json::json!({
        "instances": b,
        "bytes_per_instance": crate::sweep::batch::instance_bytes(net),
        "gpu_bytes_per_instance": gpu.per_instance,
        "gpu_bytes_shared": gpu.shared,
    })
}

/// The `calibration` block of `nsp inspect --json`: per area the mode, the
/// measured fan-ins and the factor `g` per sign (`scale_factor` is the
/// excitatory one, the thesis' EXCITATORY-SCALE-FACTOR), per class its
/// scale `w_k`; the top-level `scale_factor` is the visual cortex' (the
/// area Figure 26 displays), null when the model has no area `visual` or
/// it is in manual mode. The factors come from
/// [`crate::growth::calibration::area_factors`], the function growth set
/// the scales with.
pub fn calibration_json(model: &Model, net: &Network) -> serde_json::Value {
    use crate::growth::calibration::{area_factors, SignFactor};
    use serde_json::json;
    let factors = area_factors(model, &net.classes);
    let sign = |s: &SignFactor| {
        json!({
            // The model's f32, as the decimal that reads back to it.
            "calibration": format!("{}", s.calibration as f32).parse::<f64>().unwrap_or(s.calibration),
            "fan_in": s.fan_in,
            "weight_in": s.weight_in,
            "scale_factor": s.factor,
        })
    };
    let mut areas = serde_json::Map::new();
    for (a, f) in net.areas.iter().zip(&factors) {
        areas.insert(
            a.name.clone(),
            json!({
                "mode": f.mode,
                "scale_factor": f.excitatory.factor,
                "inhibitory_scale_factor": f.inhibitory.factor,
                "excitatory": sign(&f.excitatory),
                "inhibitory": sign(&f.inhibitory),
            }),
        );
    }
    let mut classes = serde_json::Map::new();
    for c in &net.classes {
        classes.insert(
            c.name.clone(),
            json!({
                "area": net.areas[c.to].name,
                "sign": c.sign,
                "priority": c.priority,
                "scale": c.scale,
            }),
        );
    }
    let visual = net
        .area_index("visual")
        .and_then(|v| factors[v].excitatory.factor);
    json!({"scale_factor": visual, "areas": areas, "classes": classes})
}

/// `nsp inspect --json`: what [`describe`] prints, as JSON, with the
/// [`calibration_json`] block.
pub fn describe_json(model: &Model, net: &Network) -> serde_json::Value {
    use serde_json::json;
    let areas: Vec<_> = net
        .areas
        .iter()
        .map(|a| {
            json!({
                "name": a.name,
                "size": [a.width, a.height],
                "kind": format!("{:?}", a.kind).to_lowercase(),
                "nodes": a.nodes(),
            })
        })
        .collect();
    let classes: Vec<_> = net
        .classes
        .iter()
        .map(|c| {
            json!({
                "name": c.name,
                "from": net.areas[c.from].name,
                "to": net.areas[c.to].name,
                "sign": c.sign,
                "synapses": c.csr.nnz(),
                "scale": c.scale,
                "learns": c.learn.is_some(),
            })
        })
        .collect();
    json!({
        "model": model.name,
        "seed": model.seed,
        "cycles": model.cycles,
        "areas": areas,
        "classes": classes,
        "nodes": net.nodes(),
        "synapses": net.synapses(),
        "memory_estimate_bytes": net.memory_estimate(),
        "calibration": calibration_json(model, net),
        "delays": delays_json(net),
    })
}

/// The `delays` block of `nsp inspect --json` (equations.md section 11):
/// per area read with a delay, the depth of its ring of past outputs (the
/// largest delay) and its bytes (`D_a + 1` rows of float32, one of them
/// the cycle's scratch).
fn delays_json(net: &Network) -> serde_json::Value {
    let rings: serde_json::Map<String, serde_json::Value> = net
        .delay_depths()
        .iter()
        .zip(&net.areas)
        .filter(|(&d, _)| d > 0)
        .map(|(&d, a)| {
            (
                a.name.clone(),
                serde_json::json!({"depth": d, "bytes": 4 * (d + 1) * a.nodes()}),
            )
        })
        .collect();
    serde_json::Value::Object(rings)
}
