//! What a model will cost before it is grown: an upper bound on the links
//! of every gross-link, from the areas' sizes and the connectivity alone.

use crate::model::{Connectivity, GrowthMode, Model};

/// Upper bound on the links gross-link `link` of `model` grows.
pub fn max_links(model: &Model, link: usize) -> f64 {
    let l = &model.links[link];
    let area = |name: &str| model.areas.iter().find(|a| a.name == name);
    let (Some(from), Some(to)) = (area(&l.from), area(&l.to)) else {
        return 0.0;
    };
    let (src, sink) = (from.nodes() as f64, to.nodes() as f64);
    // Candidates of a distance-based function: the integer points of a
    // square around the mapped position, but never more than the source has
    // (times four for the mirror images near corners).
    let disc = |range: f32| {
        let side = 2.0 * range as f64 + 1.0;
        (side * side).min(4.0 * src)
    };
    let weighted = l.growth == GrowthMode::Weighted;
    let grows = |p: f32| {
        if weighted {
            1.0
        } else {
            p.abs().min(1.0) as f64
        }
    };
    match &l.connectivity {
        Connectivity::Gaussian { range, peak, .. }
        | Connectivity::InhibitoryGaussian { range, peak, .. } => {
            sink * disc(*range) * grows(*peak)
        }
        Connectivity::LateralInhibition { range, peak, .. } => sink * disc(*range) * grows(*peak),
        Connectivity::LateralInhibitionRings {
            range,
            probabilities,
            ..
        } => {
            let p = probabilities.iter().fold(0.0f32, |m, p| m.max(p.abs()));
            sink * disc(*range) * grows(p)
        }
        Connectivity::OneToOne { probability } => sink * grows(*probability),
        Connectivity::Full { probability } => sink * src * grows(*probability),
        Connectivity::Segmented { probability, .. } => src.max(sink) * grows(*probability),
    }
}

/// Upper bound on the bytes growing and simulating `model` takes: links at
/// 8 bytes (column + weight) twice over (growth builds rows before packing
/// them), row pointers, and 8 words of state per node.
pub fn max_bytes(model: &Model) -> (f64, Vec<(String, f64)>) {
    let mut parts: Vec<(String, f64)> = (0..model.links.len())
        .map(|i| {
            (
                format!("links[{i}] ({})", model.links[i].name),
                16.0 * max_links(model, i),
            )
        })
        .collect();
    let nodes: f64 = model.areas.iter().map(|a| a.nodes() as f64).sum();
    parts.push((
        "area state".into(),
        32.0 * nodes + 4.0 * nodes * model.links.len() as f64,
    ));
    parts.sort_by(|a, b| b.1.total_cmp(&a.1));
    (parts.iter().map(|p| p.1).sum(), parts)
}
