//! Scale factors `w_k = p_k g_k` (equations.md section 2): manual gains, or
//! fan-in calibration measured right after all growth.

use crate::model::{CalibrationMode, Model, Sign};
use crate::network::ClassNet;
use rayon::prelude::*;

/// `sum_ij c_ij` of a class, summed in fixed blocks so the result does not
/// depend on the thread count.
pub fn weight_sum(weights: &[f32]) -> f64 {
    let parts: Vec<f64> = weights
        .par_chunks(1 << 16)
        .map(|c| c.iter().map(|&w| w as f64).sum::<f64>())
        .collect();
    parts.iter().sum()
}

/// `F_a,sign`: the mean over the sink nodes of area `area` of
/// `sum over classes k of that sign into a of p_k sum_j c_ij`.
pub fn fan_in(classes: &[ClassNet], sums: &[f64], area: usize, nodes: usize, sign: Sign) -> f64 {
    let total: f64 = classes
        .iter()
        .zip(sums)
        .filter(|(c, _)| c.to == area && c.sign == sign)
        .map(|(c, s)| c.priority as f64 * s)
        .sum();
    total / nodes as f64
}

/// Sets `scale` of every class: `p_k * gain` in manual mode, else
/// `p_k * calibration_a / F_a,sign(k)`, 0 where the fan-in is 0.
pub fn calibrate(model: &Model, classes: &mut [ClassNet]) {
    let sums: Vec<f64> = classes.iter().map(|c| weight_sum(&c.csr.weights)).collect();
    let mut scales = Vec::with_capacity(classes.len());
    for c in classes.iter() {
        let area = &model.areas[c.to];
        let gain = match area.calibration.mode {
            CalibrationMode::Manual => model.links[c.link].classes[c.class].gain as f64,
            CalibrationMode::FanIn => {
                let target = match c.sign {
                    Sign::Excitatory => area.calibration.excitatory,
                    Sign::Inhibitory => area.calibration.inhibitory,
                } as f64;
                let f = fan_in(classes, &sums, c.to, area.nodes(), c.sign);
                if f > 0.0 && f.is_finite() {
                    target / f
                } else {
                    0.0
                }
            }
        };
        scales.push((c.priority as f64 * gain) as f32);
    }
    for (c, s) in classes.iter_mut().zip(scales) {
        c.scale = s;
    }
}
