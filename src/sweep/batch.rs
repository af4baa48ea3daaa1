//! Batched instances on the CPU: runs whose models grow the same links
//! (same seed, areas and gross-links up to the class fields growth does not
//! read) grow once; each instance gets the shared topology (the CSR
//! `row_ptr`/`col_idx` are `Arc`s, not copied), its own copy of the grown
//! weights, its own neuron parameters and class fields, and its own
//! calibration, exactly what [`growth::grow`] of its model would give.

use crate::growth::{self, calibration};
use crate::model::Model;
use crate::network::{ClassNet, Network};
use serde_json::Value;

/// The part of a model growth reads, as text: the seed, the areas' names
/// and sizes, and every gross-link with its classes' `threshold`,
/// `priority`, `gain` and `learn` left out (growth reads only their
/// `name`, `sign` and `weight`). Models with equal keys grow equal links.
pub fn topology_key(model: &Model) -> String {
    let v = model.to_value();
    let areas: Vec<Value> = model
        .areas
        .iter()
        .map(|a| serde_json::json!([a.name, a.width(), a.height()]))
        .collect();
    let mut links = v.get("links").cloned().unwrap_or(Value::Null);
    if let Some(links) = links.as_array_mut() {
        for l in links {
            if let Some(classes) = l.get_mut("classes").and_then(Value::as_array_mut) {
                for c in classes.iter_mut().filter_map(Value::as_object_mut) {
                    for k in ["threshold", "priority", "gain", "learn"] {
                        c.remove(k);
                    }
                }
            }
        }
    }
    serde_json::json!({"seed": model.seed, "areas": areas, "links": links}).to_string()
}

/// The network of `model`, from `grown`, the network of a model with the
/// same [`topology_key`]: topology shared, weights copied, areas, class
/// fields and scales from `model`.
pub fn instance(grown: &Network, model: &Model) -> Network {
    let mut classes: Vec<ClassNet> = grown
        .classes
        .iter()
        .map(|c| {
            let class = &model.links[c.link].classes[c.class];
            ClassNet {
                threshold: class.threshold,
                priority: class.priority,
                learn: class.learn.clone(),
                scale: 0.0,
                ..c.clone()
            }
        })
        .collect();
    calibration::calibrate(model, &mut classes);
    Network {
        seed: model.seed,
        areas: Network::areas_of(model),
        classes,
    }
}

/// The CPU engine of one batch instance: the multi-core engine `nsp run
/// --backend cpu` uses (bit for bit the reference on any thread count),
/// with every cycle on its calling thread: the batch already keeps the
/// cores busy one instance each, and splitting a small model's cycle
/// across them as well costs more than it saves.
pub fn cpu_engine(
    net: Network,
) -> Result<Box<dyn crate::engine::Engine>, crate::engine::EngineError> {
    Ok(Box::new(crate::engine::parallel::ParallelEngine::try_new(
        net,
        engine_options(),
    )?))
}

/// The options of [`cpu_engine`].
fn engine_options() -> crate::engine::parallel::ParallelOptions {
    crate::engine::parallel::ParallelOptions {
        sequential_below: usize::MAX,
        ..Default::default()
    }
}

/// Grows `model` (the first instance of a topology).
pub fn grow(model: &Model) -> Result<Network, growth::GrowthError> {
    growth::grow(model)
}

/// Bytes one more instance of `net` adds in a batch: its node stages, the
/// state of its subnodes, delays and sleeping nodes, its weights, and its
/// engine's copies of the links (sliced copies, 16-bit columns: made per
/// engine, so per instance). Only the CSR topology is shared.
pub fn instance_bytes(net: &Network) -> usize {
    let links: usize = net.classes.iter().map(|c| c.csr.nnz()).sum();
    net.nodes() * 4 * 8
        + net.extras_bytes()
        + links * 4
        + crate::engine::parallel::copy_bytes(net, &engine_options())
}

/// Bytes of `b` instances of `net` in one CPU batch: the topology once and
/// [`instance_bytes`] per instance (`nsp inspect --batch B`).
pub fn batch_bytes(net: &Network, b: usize) -> usize {
    instance_bytes(net)
        .saturating_mul(b)
        .saturating_add(shared_bytes(net))
}

/// Bytes the instances of a batch share: the CSR topology (`row_ptr`,
/// `col_idx`), once.
pub fn shared_bytes(net: &Network) -> usize {
    net.classes
        .iter()
        .map(|c| 4 * (c.csr.rows + 1) + 4 * c.csr.nnz())
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn same(a: &Network, b: &Network) -> bool {
        a.seed == b.seed
            && a.classes.len() == b.classes.len()
            && a.classes.iter().zip(&b.classes).all(|(x, y)| {
                x.csr.row_ptr == y.csr.row_ptr
                    && x.csr.col_idx == y.csr.col_idx
                    && x.csr.weights == y.csr.weights
                    && x.scale.to_bits() == y.scale.to_bits()
                    && x.threshold.to_bits() == y.threshold.to_bits()
            })
            && a.areas
                .iter()
                .zip(&b.areas)
                .all(|(x, y)| format!("{:?}", x) == format!("{:?}", y))
    }

    #[test]
    fn an_instance_is_what_growth_gives() {
        let base = Model::load(None).unwrap();
        let grown = grow(&base).unwrap();
        let exc = base
            .get_path("areas.visual.calibration.excitatory")
            .unwrap()
            .as_f64()
            .unwrap();
        let m = base
            .with_path(
                "areas.visual.calibration.excitatory",
                Value::from(exc * 1.7 + 0.1),
            )
            .unwrap()
            .with_path("neuron.decay", Value::from(0.37))
            .unwrap();
        assert_eq!(topology_key(&m), topology_key(&base));
        let inst = instance(&grown, &m);
        assert!(same(&inst, &growth::grow(&m).unwrap()));
        // The topology is shared, not copied.
        assert!(std::sync::Arc::ptr_eq(
            &inst.classes[0].csr.col_idx,
            &grown.classes[0].csr.col_idx
        ));
        // The comparison catches a wrong instance: the base's own network.
        assert!(!same(&grown, &growth::grow(&m).unwrap()));
        // Another seed is another topology.
        let mut s = base.clone();
        s.seed += 1;
        assert_ne!(topology_key(&s), topology_key(&base));
    }

    /// What one more instance holds, measured on its engine (its buffers'
    /// capacities less the shared topology), is what `instance_bytes`
    /// says, within 10 %, on a model with sliced copies (Neurobot II) and
    /// on darwin3; the old count of node stages and weights alone was
    /// 2.5x short on Neurobot II.
    #[test]
    fn an_instance_holds_what_instance_bytes_says() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let darwin3 = dir.join("assets/bench/darwin3.json");
        for m in [
            Model::load(None).unwrap(),
            Model::load(Some(&darwin3)).unwrap(),
        ] {
            let grown = grow(&m).unwrap();
            let est = instance_bytes(&grown) as f64;
            let engine = crate::engine::parallel::ParallelEngine::try_new(
                instance(&grown, &m),
                engine_options(),
            )
            .unwrap();
            let held = (engine.allocated_bytes() - shared_bytes(&grown)) as f64;
            assert!(
                (est / held - 1.0).abs() <= 0.10,
                "{}: instance_bytes {est}, an instance's engine holds {held}",
                m.name
            );
        }
    }
}
