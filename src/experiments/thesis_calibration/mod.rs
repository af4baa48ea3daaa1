//! The `thesis_calibration` experiment (thesis Section 3.5, Figure 26 and
//! Appendix C): which fan-in/calibration formula gives the
//! EXCITATORY-SCALE-FACTOR the thesis prints for its 8x8 Neurobot II
//! set-up at ESTIMATED-CALIBRATION 0.1: 0.546237 (Figure 26) and
//! 0.53601044 (Appendix C)?
//!
//! The set-up (`assets/experiments/thesis_calibration.json`) is grown from
//! Appendix C's growth log: an 8x8 retina, visual cortex and motor cortex;
//! Visual1>>Visual1 `lateral_inhibition` range 2.4, varlist (0.3 0.6 1.0)
//! (sigma_e 0.72, sigma_i 1.44, peak 1), classes VC-LI-LINK (weight 0.9)
//! and VC-LI-INHIB-LINK (0.3), priority 0.5 each; Retinal>>Visual1
//! `2d-gaussian` range 2.4, varlist (2.0 1.0), weights uniform in
//! [0.3, 0.7] (*DEFAULT-INITIAL-RETINA-VC-LINK*); Motor1>>>Visual1
//! `2d-gaussian` range 4.0, varlist (5.0 0.5); the motor cortex' own links
//! (they do not enter the visual cortex' scale). The thesis' probabilistic
//! growth and mirror borders. Not printed by the thesis, and so assumptions
//! of the set-up: the priority of the retinal and motor links (1) and the
//! initial weights of MC-VC-LINK (uniform in [0.3, 0.7], as the retinal
//! link's); the report gives the best formula's value without the motor
//! link and at other such choices (`assumption_sensitivity`).
//!
//! For the visual cortex (the area Figure 26 and Appendix C display), with
//! `a = 0.1` and, per sink node `i`, `F_i = sum_{exc k} p_k sum_j c_ij`
//! (the initial weights), `N_i = sum_{exc k} p_k n_ik` (link counts),
//! `U_i = sum_{exc k} sum_j c_ij` (no priorities), the candidates
//! ([`candidates`]):
//!
//! * `fan_in` (nsp's `fan_in` mode): `a / mean_i F_i`;
//! * `inverse`: `1 / (a mean_i F_i)`: the fan-in method "estimates the
//!   strength of activation that all incoming links will have" at an
//!   estimated mean presynaptic activity `a`, and the scale normalises it
//!   to 1;
//! * `inverse_unprioritised`: `1 / (a mean_i U_i)`: calibration mode
//!   `thesis` and the reported `scale_factor` (the closest candidate);
//! * `inverse_link_count`: `1 / (a mean_i N_i)`;
//! * `inverse_centre_node`: `1 / (a F_c)`, `c` = node (4, 4), the node
//!   Appendix C's SCALING-FACTOR slot names;
//! * `inverse_max_node`: `1 / (a max_i F_i)`;
//! * `fan_in_sqrt`: `a / sqrt(mean_i F_i)`.
//!
//! A candidate *reproduces* the printed values when its mean over the seeds
//! is within 5 % of both (the two printed values are 1.9 % apart). The
//! report also checks each candidate against what the thesis prints of
//! the same run: Appendix C lists the 26 RETINA>VC-LINK weights of node
//! Vc-4x4, which sum to 13.3245: a formula whose printed scale implies a
//! total excitatory fan-in below that sum (with the retinal link's
//! priority 1) contradicts the thesis' own numbers.

use super::{ExperimentError, ExperimentOptions};
use crate::model::{Model, Sign};
use crate::network::Network;
use serde_json::{json, Value};
use std::collections::BTreeMap;

mod report;
pub use report::{Candidate, FirstSeedVerdict, OnMean, Printed, Report, Sensitivity, ThesisVc44};

/// The set-up.
pub const MODEL_JSON: &str = include_str!("../../../assets/experiments/thesis_calibration.json");

/// ESTIMATED-CALIBRATION of Figure 26 and Appendix C.
pub const ESTIMATED_CALIBRATION: f64 = 0.1;
/// EXCITATORY-SCALE-FACTOR of Figure 26.
pub const FIGURE_26: f64 = 0.546237;
/// EXCITATORY-SCALE-FACTOR of Appendix C.
pub const APPENDIX_C: f64 = 0.53601044;
/// The 26 RETINA>VC-LINK weights of node Vc-4x4, Appendix C, cycle 7.
pub const VC44_RETINAL_WEIGHTS: [f64; 26] = [
    0.3315, 0.5704, 0.3316, 0.5418, 0.5618, 0.6709, 0.5520, 0.3156, 0.4550, 0.3802, 0.6308, 0.4477,
    0.6425, 0.6969, 0.3031, 0.3835, 0.5167, 0.5457, 0.4194, 0.4151, 0.6455, 0.5274, 0.6097, 0.6296,
    0.5727, 0.6274,
];
/// Relative error within which a candidate reproduces both printed values.
pub const TOLERANCE: f64 = 0.05;

/// The candidate that `scale_factor` reports and calibration mode `thesis`
/// computes (the closest of them by the larger of its two errors on the
/// seed mean of seeds 1991-1995: 1.4 %, against 3.0 % for `inverse`; see
/// docs/experiments.md).
pub const BEST: &str = "inverse_unprioritised";

/// The report keys averaged over seeds (see [`super::run`]).
pub const MARKS: &[&str] = &[
    "scale_factor",
    "fan_in_scale_factor",
    "relative_error_figure_26",
    "relative_error_appendix_c",
    "mean_fan_in",
    "mean_retinal_links",
    "candidates.fan_in.value",
    "candidates.inverse.value",
    "candidates.inverse_unprioritised.value",
    "candidates.inverse_link_count.value",
    "candidates.inverse_centre_node.value",
    "candidates.inverse_max_node.value",
    "candidates.fan_in_sqrt.value",
];

/// Per-node excitatory fan-in measures of one area.
#[derive(Clone, Debug, PartialEq)]
pub struct FanIn {
    /// `F_i = sum_{exc k} p_k sum_j c_ij`.
    pub weighted: Vec<f64>,
    /// `U_i = sum_{exc k} sum_j c_ij`.
    pub unprioritised: Vec<f64>,
    /// `N_i = sum_{exc k} p_k n_ik`.
    pub count: Vec<f64>,
    pub width: usize,
}

impl FanIn {
    /// Measures the excitatory classes into `area`.
    pub fn measure(net: &Network, area: usize) -> FanIn {
        let a = &net.areas[area];
        let n = a.nodes();
        let mut f = FanIn {
            weighted: vec![0.0; n],
            unprioritised: vec![0.0; n],
            count: vec![0.0; n],
            width: a.width,
        };
        for c in net
            .classes
            .iter()
            .filter(|c| c.to == area && c.sign == Sign::Excitatory)
        {
            let p = c.priority as f64;
            for i in 0..n {
                let r = c.csr.row(i);
                let s: f64 = c.csr.weights[r.clone()].iter().map(|&w| w as f64).sum();
                f.weighted[i] += p * s;
                f.unprioritised[i] += s;
                f.count[i] += p * r.len() as f64;
            }
        }
        f
    }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// Every candidate's area-wide excitatory scale factor at calibration `a`.
pub fn candidates(f: &FanIn, a: f64) -> Vec<(&'static str, &'static str, f64)> {
    let inv = |x: f64| if x > 0.0 { 1.0 / (a * x) } else { 0.0 };
    let fm = mean(&f.weighted);
    let centre = f.weighted.get(4 * f.width + 4).copied().unwrap_or(0.0);
    let max = f.weighted.iter().copied().fold(0.0, f64::max);
    vec![
        (
            "fan_in",
            "a / mean_i F_i (nsp's fan_in mode)",
            if fm > 0.0 { a / fm } else { 0.0 },
        ),
        ("inverse", "1 / (a mean_i F_i)", inv(fm)),
        (
            "inverse_unprioritised",
            "1 / (a mean_i U_i)",
            inv(mean(&f.unprioritised)),
        ),
        (
            "inverse_link_count",
            "1 / (a mean_i N_i)",
            inv(mean(&f.count)),
        ),
        ("inverse_centre_node", "1 / (a F_(4,4))", inv(centre)),
        ("inverse_max_node", "1 / (a max_i F_i)", inv(max)),
        (
            "fan_in_sqrt",
            "a / sqrt(mean_i F_i)",
            if fm > 0.0 { a / fm.sqrt() } else { 0.0 },
        ),
    ]
}

/// The total excitatory fan-in a formula implies from a printed scale
/// factor `w` (None for formulas that are not a function of F alone).
pub fn implied_fan_in(name: &str, w: f64, a: f64) -> Option<f64> {
    match name {
        "fan_in" => Some(a / w),
        "inverse" | "inverse_unprioritised" | "inverse_centre_node" | "inverse_max_node" => {
            Some(1.0 / (a * w))
        }
        "fan_in_sqrt" => Some((a / w).powi(2)),
        _ => None,
    }
}

/// `|x / reference - 1|`.
pub fn relative_error(x: f64, reference: f64) -> f64 {
    (x / reference - 1.0).abs()
}

fn grow(model_json: &Value, seed: u64) -> Result<(Network, usize), ExperimentError> {
    let mut m = model_json.clone();
    m["seed"] = json!(seed);
    let model = Model::from_value(m).map_err(ExperimentError::failed)?;
    let net = crate::growth::grow(&model).map_err(ExperimentError::failed)?;
    let visual = net
        .area_index("visual")
        .ok_or_else(|| ExperimentError::Failed("the set-up has no area visual".into()))?;
    Ok((net, visual))
}

/// The set-up with one gross-link changed (`None` removes it).
fn variant(base: &Value, link: &str, change: Option<Value>) -> Value {
    let mut m = base.clone();
    if let Some(links) = m["links"].as_array_mut() {
        match change {
            None => links.retain(|l| l["name"] != link),
            Some(patch) => {
                for l in links.iter_mut().filter(|l| l["name"] == link) {
                    for (k, v) in patch.as_object().into_iter().flatten() {
                        l["classes"][0][k] = v.clone();
                    }
                }
            }
        }
    }
    m
}

pub fn run(opts: &ExperimentOptions) -> Result<Value, ExperimentError> {
    super::to_report(report(opts)?)
}

/// Every candidate held against the printed values and the thesis'
/// retinal sum at Vc-4x4.
fn candidate_table(
    cands: &[(&'static str, &'static str, f64)],
    a: f64,
    vc44_sum: f64,
) -> BTreeMap<String, Candidate> {
    let mut table = BTreeMap::new();
    for (name, formula, value) in cands {
        let e26 = relative_error(*value, FIGURE_26);
        let ec = relative_error(*value, APPENDIX_C);
        let implied: Vec<Option<f64>> = [FIGURE_26, APPENDIX_C]
            .iter()
            .map(|&w| implied_fan_in(name, w, a))
            .collect();
        table.insert(
            name.to_string(),
            Candidate {
                formula,
                value: *value,
                relative_error_figure_26: e26,
                relative_error_appendix_c: ec,
                within_5_percent_of_both: e26 <= TOLERANCE && ec <= TOLERANCE,
                implied_fan_in_figure_26: implied[0],
                implied_fan_in_appendix_c: implied[1],
                consistent_with_vc44_retinal_sum: implied[1].map(|x| x >= vc44_sum),
            },
        );
    }
    table
}

/// The best formula under other choices of what the thesis does not print.
fn sensitivity(
    base: &Value,
    seed: u64,
    a: f64,
) -> Result<BTreeMap<String, Sensitivity>, ExperimentError> {
    let mut sensitivity = BTreeMap::new();
    let variants = [
        ("as_grown", base.clone()),
        ("without_motor_link", variant(base, "mc2vc", None)),
        (
            "motor_link_priority_0.5",
            variant(base, "mc2vc", Some(json!({"priority": 0.5}))),
        ),
        (
            "motor_link_weight_1",
            variant(base, "mc2vc", Some(json!({"weight": {"constant": 1.0}}))),
        ),
        (
            "retinal_link_priority_0.5",
            variant(base, "r2vc", Some(json!({"priority": 0.5}))),
        ),
    ];
    for (name, m) in variants {
        let (n, v) = grow(&m, seed)?;
        let fi = FanIn::measure(&n, v);
        let c = candidates(&fi, a);
        let x = c.iter().find(|c| c.0 == BEST).map_or(0.0, |c| c.2);
        sensitivity.insert(
            name.into(),
            Sensitivity {
                value: x,
                mean_fan_in: mean(&fi.weighted),
                relative_error_figure_26: relative_error(x, FIGURE_26),
                relative_error_appendix_c: relative_error(x, APPENDIX_C),
            },
        );
    }
    Ok(sensitivity)
}

/// The excitatory factor `g` that calibration mode `thesis` set for the
/// visual cortex (the set-up must use that mode).
fn thesis_mode_factor(base: &Value, net: &Network, visual: usize) -> Result<f64, ExperimentError> {
    let model = Model::from_value(base.clone()).map_err(ExperimentError::failed)?;
    if model.areas[visual].calibration.mode != crate::model::CalibrationMode::Thesis {
        return Err(ExperimentError::Failed(
            "the set-up's visual cortex is not in calibration mode thesis".into(),
        ));
    }
    let areas = crate::growth::calibration::area_factors(&model, &net.classes);
    Ok(areas[visual].excitatory.factor.unwrap_or(0.0))
}

/// One seed's run, as its typed report.
pub fn report(opts: &ExperimentOptions) -> Result<Report, ExperimentError> {
    let base = super::config::load(opts, "thesis_calibration", "thesis_calibration")?;
    let seed = opts.seed_or(base["seed"].as_u64().unwrap_or(1991));
    let a = ESTIMATED_CALIBRATION;
    let (net, visual) = grow(&base, seed)?;
    let f = FanIn::measure(&net, visual);
    let cands = candidates(&f, a);
    let vc44_sum: f64 = VC44_RETINAL_WEIGHTS.iter().sum();
    let table = candidate_table(&cands, a, vc44_sum);
    let reproducing: Vec<&'static str> = cands
        .iter()
        .filter(|c| table[c.0].within_5_percent_of_both)
        .map(|c| c.0)
        .collect();
    let closest = cands
        .iter()
        .min_by(|x, y| {
            let e = |v: f64| relative_error(v, FIGURE_26).max(relative_error(v, APPENDIX_C));
            e(x.2).total_cmp(&e(y.2))
        })
        .map(|c| c.0)
        .unwrap_or("");
    // `scale_factor` is what growth set in calibration mode `thesis` (the
    // set-up's mode), the number `nsp inspect --json` reports; the
    // candidate table recomputes it per node as a check.
    let best = thesis_mode_factor(&base, &net, visual)?;
    let candidate = cands.iter().find(|c| c.0 == BEST).map_or(0.0, |c| c.2);
    // Within f32 rounding: growth holds the calibration as f32.
    if relative_error(best, candidate) > 1e-6 {
        return Err(ExperimentError::Failed(format!(
            "calibration mode thesis gives {best}, the {BEST} candidate {candidate}"
        )));
    }
    let fan_in = cands.iter().find(|c| c.0 == "fan_in").map_or(0.0, |c| c.2);
    let r2vc = net
        .classes
        .iter()
        .find(|c| c.name == "r2vc.exc")
        .ok_or_else(|| ExperimentError::Failed("the set-up has no r2vc.exc".into()))?;
    let links = r2vc.csr.weights.len() as f64 / net.areas[visual].nodes() as f64;
    let centre_links = r2vc.csr.row(4 * f.width + 4).len();
    Ok(Report {
        experiment: "thesis_calibration",
        thesis: "Section 3.5, Figure 26 and Appendix C (EXCITATORY-SCALE-FACTOR at ESTIMATED-CALIBRATION 0.1)",
        seed,
        estimated_calibration: a,
        printed: Printed {
            figure_26: FIGURE_26,
            appendix_c: APPENDIX_C,
        },
        scale_factor: best,
        scale_factor_formula: BEST,
        fan_in_scale_factor: fan_in,
        relative_error_figure_26: relative_error(best, FIGURE_26),
        relative_error_appendix_c: relative_error(best, APPENDIX_C),
        closest_candidate: closest,
        reproduced_on_assumed_setup: !reproducing.is_empty(),
        reproducing_candidates: reproducing,
        tolerance: TOLERANCE,
        mean_fan_in: mean(&f.weighted),
        candidates: table,
        assumption_sensitivity: sensitivity(&base, seed, a)?,
        mean_retinal_links: links,
        retinal_links_at_vc44: centre_links,
        thesis_vc44: ThesisVc44 {
            retinal_links: VC44_RETINAL_WEIGHTS.len(),
            retinal_weight_sum: vc44_sum,
            note: "Appendix C prints 26 RETINA>VC-LINK weights for Vc-4x4; the printed connectivity (2d-gaussian, range 2.4) has at most 21 candidate sources within 2.4 of a node, so the thesis' growth differs from nsp's there and the grown fan-ins are not the thesis' own",
        },
        figures: Vec::new(),
    })
}

/// After the seeds are merged: which candidates reproduce the printed
/// values by their mean over the seeds (`reproducing_candidates` and
/// `reproduced` then refer to the means; the first seed's verdict stays
/// under `first_seed_verdict`).
pub fn finish(report: &mut serde_json::Map<String, Value>) {
    let first = FirstSeedVerdict {
        reproducing_candidates: report.get("reproducing_candidates").cloned(),
        closest_candidate: report.get("closest_candidate").cloned(),
    };
    let names: Vec<String> = report
        .get("candidates")
        .and_then(Value::as_object)
        .map(|c| c.keys().cloned().collect())
        .unwrap_or_default();
    let mut on_mean = BTreeMap::new();
    let mut reproducing = Vec::new();
    let mut closest: Option<(String, f64)> = None;
    for n in names {
        let Some(v) = report
            .get(&format!("candidates_{n}_value"))
            .and_then(Value::as_f64)
        else {
            continue;
        };
        let (e26, ec) = (relative_error(v, FIGURE_26), relative_error(v, APPENDIX_C));
        if e26 <= TOLERANCE && ec <= TOLERANCE {
            reproducing.push(n.clone());
        }
        if closest.as_ref().is_none_or(|c| e26.max(ec) < c.1) {
            closest = Some((n.clone(), e26.max(ec)));
        }
        on_mean.insert(
            n,
            OnMean {
                mean: v,
                relative_error_figure_26: e26,
                relative_error_appendix_c: ec,
            },
        );
    }
    report.insert("first_seed_verdict".into(), json!(first));
    report.insert("candidates_on_mean".into(), json!(on_mean));
    report.insert(
        "reproduced_on_assumed_setup".into(),
        json!(!reproducing.is_empty()),
    );
    report.insert("reconstructed".into(), json!(false));
    // How far the unprinted choices move the best formula (first seed).
    let moves: Vec<f64> = report
        .get("assumption_sensitivity")
        .and_then(Value::as_object)
        .map(|m| {
            let grown = m
                .get("as_grown")
                .and_then(|v| v["value"].as_f64())
                .unwrap_or(f64::NAN);
            m.iter()
                .filter(|(k, _)| k.as_str() != "as_grown")
                .filter_map(|(_, v)| v["value"].as_f64())
                .map(|x| relative_error(x, grown))
                .collect()
        })
        .unwrap_or_default();
    let lo = moves.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = moves.iter().copied().fold(0.0, f64::max);
    report.insert(
        "verdict".into(),
        json!(format!(
            "on this grown set-up {} within {:.0} % of both printed values by the seed mean; not a reconstruction: the agreement rests on the motor->visual link's priority and weights, which the thesis does not print (assumption_sensitivity moves the scale_factor formula by {:.0}-{:.0} %), and the thesis' own retinal link has 26 links at Vc-4x4 where the printed connectivity grows at most 21 here",
            if reproducing.is_empty() { "no candidate comes".to_string() } else { format!("{} come", reproducing.join(", ")) },
            TOLERANCE * 100.0,
            lo * 100.0,
            hi * 100.0
        )),
    );
    report.insert("reproducing_candidates".into(), json!(reproducing));
    report.insert("closest_candidate".into(), json!(closest.map(|c| c.0)));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(n: usize, value: f64) -> FanIn {
        FanIn {
            weighted: vec![value; n * n],
            unprioritised: vec![value; n * n],
            count: vec![value; n * n],
            width: n,
        }
    }

    #[test]
    fn candidates_follow_their_formulas() {
        let c = candidates(&flat(8, 20.0), 0.1);
        let get = |k: &str| c.iter().find(|x| x.0 == k).unwrap().2;
        assert!((get("fan_in") - 0.005).abs() < 1e-12);
        assert!((get("inverse") - 0.5).abs() < 1e-12);
        assert!((get("inverse_centre_node") - 0.5).abs() < 1e-12);
        assert!((implied_fan_in("inverse", 0.5, 0.1).unwrap() - 20.0).abs() < 1e-9);
        assert!((implied_fan_in("fan_in", 0.005, 0.1).unwrap() - 20.0).abs() < 1e-9);
    }

    #[test]
    fn the_printed_retinal_weights_sum_as_the_report_says() {
        let s: f64 = VC44_RETINAL_WEIGHTS.iter().sum();
        assert!((s - 13.3245).abs() < 1e-9);
        // nsp's own formula implies a total fan-in of 0.18 from the printed
        // scale: less than the retinal link of one node alone.
        assert!(implied_fan_in("fan_in", APPENDIX_C, 0.1).unwrap() < s);
        assert!(implied_fan_in("inverse", APPENDIX_C, 0.1).unwrap() > s);
    }
}
