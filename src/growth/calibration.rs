//! Scale factors `w_k = p_k g_k` (equations.md "Scale factors"): manual
//! gains, or a factor per area and sign measured right after all growth
//! (`fan_in`: `g = a / F`; `thesis`: `g = 1 / (a U)`). The same factors
//! are what `nsp inspect --json` reports and what the `thesis_calibration`
//! experiment holds against the thesis' printed EXCITATORY-SCALE-FACTOR,
//! so all three read them from [`area_factors`].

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
    weighted_in(classes, sums, area, nodes, sign, true)
}

/// `U_a,sign`: as [`fan_in`] without the priorities, the mean total
/// initial weight of that sign a node of `area` receives.
pub fn weight_in(classes: &[ClassNet], sums: &[f64], area: usize, nodes: usize, sign: Sign) -> f64 {
    weighted_in(classes, sums, area, nodes, sign, false)
}

fn weighted_in(
    classes: &[ClassNet],
    sums: &[f64],
    area: usize,
    nodes: usize,
    sign: Sign,
    prioritised: bool,
) -> f64 {
    let total: f64 = classes
        .iter()
        .zip(sums)
        .filter(|(c, _)| c.to == area && c.sign == sign)
        .map(|(c, s)| {
            if prioritised {
                c.priority as f64 * s
            } else {
                *s
            }
        })
        .sum();
    total / nodes.max(1) as f64
}

/// The area-wide factor `g` of one sign: `a / F` (`fan_in`), `1 / (a U)`
/// (`thesis`); `None` in `manual` mode (each class has its own gain). A
/// zero or non-finite measure gives 0: an area without links of that sign
/// gets no drive from them anyway.
pub fn factor(mode: CalibrationMode, a: f64, f: f64, u: f64) -> Option<f64> {
    let guard = |x: f64| if x.is_finite() { x } else { 0.0 };
    match mode {
        CalibrationMode::Manual => None,
        CalibrationMode::FanIn => Some(if f > 0.0 { guard(a / f) } else { 0.0 }),
        // Homeostatic areas start from the thesis factors (section 14).
        CalibrationMode::Thesis | CalibrationMode::Homeostatic => Some(if u > 0.0 && a > 0.0 {
            guard(1.0 / (a * u))
        } else {
            0.0
        }),
    }
}

/// One sign's measures and factor for one area.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SignFactor {
    /// calibration_a of that sign.
    pub calibration: f64,
    /// `F_a,sign` (with priorities).
    pub fan_in: f64,
    /// `U_a,sign` (without priorities).
    pub weight_in: f64,
    /// `g`, `None` in manual mode.
    pub factor: Option<f64>,
}

/// What calibration measured for one area.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AreaFactors {
    pub mode: CalibrationMode,
    pub excitatory: SignFactor,
    pub inhibitory: SignFactor,
}

impl AreaFactors {
    pub fn of(&self, sign: Sign) -> &SignFactor {
        match sign {
            Sign::Excitatory => &self.excitatory,
            Sign::Inhibitory => &self.inhibitory,
        }
    }
}

/// Every area's measures and factors for the classes' current weights
/// (the initial weights when called right after growth).
pub fn area_factors(model: &Model, classes: &[ClassNet]) -> Vec<AreaFactors> {
    let sums: Vec<f64> = classes.iter().map(|c| weight_sum(&c.csr.weights)).collect();
    model
        .areas
        .iter()
        .enumerate()
        .map(|(ai, area)| {
            let cal = &area.calibration;
            let sign = |s: Sign, a: f32| {
                let f = fan_in(classes, &sums, ai, area.nodes(), s);
                let u = weight_in(classes, &sums, ai, area.nodes(), s);
                SignFactor {
                    calibration: a as f64,
                    fan_in: f,
                    weight_in: u,
                    factor: factor(cal.mode, a as f64, f, u),
                }
            };
            AreaFactors {
                mode: cal.mode,
                excitatory: sign(Sign::Excitatory, cal.excitatory),
                inhibitory: sign(Sign::Inhibitory, cal.inhibitory),
            }
        })
        .collect()
}

/// The scale `w_k` of each class: `p_k * gain` in manual mode, else
/// `p_k * g` of its sink area and sign.
pub fn class_scales(model: &Model, classes: &[ClassNet], areas: &[AreaFactors]) -> Vec<f32> {
    classes
        .iter()
        .map(|c| {
            let g = areas[c.to]
                .of(c.sign)
                .factor
                .unwrap_or(model.links[c.link].classes[c.class].gain as f64);
            (c.priority as f64 * g) as f32
        })
        .collect()
}

/// Sets `scale` of every class (see [`class_scales`]).
pub fn calibrate(model: &Model, classes: &mut [ClassNet]) {
    let areas = area_factors(model, classes);
    let scales = class_scales(model, classes, &areas);
    for (c, s) in classes.iter_mut().zip(scales) {
        c.scale = s;
    }
}
