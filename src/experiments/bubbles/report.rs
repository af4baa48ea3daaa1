//! The `bubbles` experiment's report (`report.json`), key for key.

use super::*;
use serde::Serialize;

/// The report of one seed (see the module documentation of [`super`]).
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub experiment: &'static str,
    pub thesis: &'static str,
    /// The uniform sheet (see [`super::uniform`]): the marks.
    pub onset_predicted: Option<f64>,
    pub onset_measured: Option<f64>,
    pub onset_relative_error: Option<f64>,
    pub spacing: Option<f64>,
    pub spacing_hex_predicted: Option<f64>,
    pub spacing_hex_relative_error: Option<f64>,
    /// A diagnostic without a target: the spacing of a perfect triangular
    /// lattice with the lattice's bubble count on the sheet
    /// ([`super::stability::density_spacing`]).
    pub spacing_from_density: Option<f64>,
    /// `spacing_from_density` over the hexagonal prediction, minus 1.
    pub spacing_from_density_relative_error: Option<f64>,
    /// The spacing and bubbles of the torus' fastest growing lattice at
    /// the lattice's calibration ([`super::stability::TorusLattice`]): the
    /// linear prediction on the sheet's discrete modes.
    pub spacing_torus_predicted: Option<f64>,
    pub lattice_bubbles_torus_predicted: Option<u64>,
    /// `spacing` over `spacing_torus_predicted`, minus 1.
    pub spacing_torus_relative_error: Option<f64>,
    pub psi6: Option<f64>,
    pub stationary_drift_per_100: Option<f64>,
    pub probabilistic_cv: Option<f64>,
    /// 1 when this seed's probabilistic lattice has cv <= 0.3 (of at least
    /// seven bubbles); the merged report counts the seeds.
    pub probabilistic_seeds_ok: usize,
    /// Bubbles of the Kohonen-style network simulated by the engine.
    pub kohonen_bubbles: usize,
    /// Nodes of its largest bubble, and `1 - mean(rest) / mean(winner)`
    /// ([`super::uniform::Winner`]).
    pub kohonen_winner_size: usize,
    pub kohonen_contrast: f64,
    /// Bubbles of the thesis' network (the weighted lattice) on the same
    /// input.
    pub lattice_bubbles: usize,
    /// The drifting disc (Figures 1 and 2), below.
    pub sheet: [usize; 2],
    pub cycles: u64,
    pub measured_at_cycle: u64,
    pub growth: &'static str,
    pub engine: String,
    pub bubbles: usize,
    pub disc_spacing: Option<f64>,
    pub spacing_cv: Option<f64>,
    pub predicted_spacing: f64,
    pub k_star: f64,
    pub spacing_relative_error: Option<f64>,
    /// The Kohonen abstraction of the disc run (one Gaussian drawn at the
    /// winner: one bubble by construction).
    pub kohonen_abstraction_bubbles: usize,
    pub weighted: ModeSummary,
    pub probabilistic: ModeSummary,
    pub kernel: KernelReport,
    pub drift: Drift,
    pub history: Vec<HistoryEntry>,
    pub targets: Targets,
    pub uniform: super::UniformReport,
    pub figures: Vec<String>,
    /// The uniform sheet's arrays (see [`crate::experiments::data`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub data: Option<crate::experiments::data::DataIndex>,
}

/// One growth mode's sheet at the last sample.
#[derive(Clone, Debug, Serialize)]
pub struct ModeSummary {
    pub bubbles: usize,
    pub spacing: Option<f64>,
    pub spacing_cv: Option<f64>,
    pub predicted_spacing: f64,
    pub bubble_sizes: Vec<usize>,
    pub centroids: Vec<[f64; 2]>,
    pub engine: String,
    pub links: usize,
}

/// The mean lateral kernel measured from the grown links.
#[derive(Clone, Debug, Serialize)]
pub struct KernelReport {
    pub radius: usize,
    pub sinks_averaged: usize,
    pub sum: f64,
    pub centre_row: Vec<f64>,
}

/// How far the bubble lattice moved while the input moved.
#[derive(Clone, Debug, Serialize)]
pub struct Drift {
    pub cycles: u64,
    pub input_shift_nodes: [f64; 2],
    pub lattice_shift_nodes: [f64; 2],
    pub ratio_x: Option<f64>,
    pub matched_fraction: f64,
    pub max_step_nodes: f64,
    pub every_cycles: u64,
}

/// Bubble count and spacing at one tracked sample.
#[derive(Clone, Debug, Serialize)]
pub struct HistoryEntry {
    pub cycle: u64,
    pub bubbles: usize,
    pub spacing: Option<f64>,
    pub spacing_cv: Option<f64>,
}

/// The thesis' criteria.
#[derive(Clone, Debug, Serialize)]
pub struct Targets {
    pub bubbles_at_least_3: bool,
    #[serde(rename = "spacing_cv_at_most_0.3")]
    pub spacing_cv_at_most_0_3: bool,
    pub spacing_within_25_percent_of_predicted: bool,
    pub kohonen_bubbles_is_1: bool,
    pub onset_within_10_percent: bool,
    pub spacing_within_5_percent_of_hexagonal: bool,
    #[serde(rename = "psi6_at_least_0.8")]
    pub psi6_at_least_0_8: bool,
    #[serde(rename = "drift_at_most_0.1_per_100")]
    pub drift_at_most_0_1_per_100: bool,
    #[serde(rename = "probabilistic_cv_at_most_0.3")]
    pub probabilistic_cv_at_most_0_3: bool,
    pub kohonen_network_bubbles_is_1: bool,
    #[serde(rename = "kohonen_contrast_at_least_0.9")]
    pub kohonen_contrast_at_least_0_9: bool,
    pub lattice_bubbles_at_least_7: bool,
}

pub(super) fn mode_name(m: GrowthMode) -> &'static str {
    match m {
        GrowthMode::Weighted => "weighted",
        GrowthMode::Probabilistic => "probabilistic",
    }
}

/// Bubble tracking from sample to sample: each bubble is matched to the
/// nearest bubble of the next sample if that is closer than `max_step`;
/// the mean displacement of the matched bubbles is summed over the steps.
/// Returns `([dx, dy] lattice shift, matched fraction)`.
pub(super) fn track(run: &ModeRun, max_step: f64) -> ([f64; 2], f64) {
    let mut shift = [0.0, 0.0];
    let (mut matched, mut total) = (0usize, 0usize);
    let cents: Vec<Vec<[f64; 2]>> = run
        .samples
        .iter()
        .filter(|s| s.cycle >= SETTLE)
        .map(|s| centroids(&run.regions(s)))
        .collect();
    for pair in cents.windows(2) {
        let (a, b) = (&pair[0], &pair[1]);
        let mut d = [0.0, 0.0];
        let mut n = 0usize;
        for p in a {
            total += 1;
            let best = b
                .iter()
                .map(|q| ([q[0] - p[0], q[1] - p[1]], (q[0] - p[0]).hypot(q[1] - p[1])))
                .min_by(|x, y| x.1.total_cmp(&y.1));
            if let Some((v, dist)) = best {
                if dist < max_step {
                    d[0] += v[0];
                    d[1] += v[1];
                    n += 1;
                }
            }
        }
        matched += n;
        if n > 0 {
            shift[0] += d[0] / n as f64;
            shift[1] += d[1] / n as f64;
        }
    }
    (
        shift,
        if total > 0 {
            matched as f64 / total as f64
        } else {
            0.0
        },
    )
}

pub(super) fn summary(run: &ModeRun) -> ModeSummary {
    let last = run.last();
    let regions = run.regions(last);
    let sp = metrics::spacing(&centroids(&regions));
    ModeSummary {
        bubbles: regions.len(),
        spacing: sp.map(|s| round_to(s.mean, 3)),
        spacing_cv: sp.map(|s| round_to(s.cv, 4)),
        predicted_spacing: round_to(run.predicted_spacing(), 3),
        bubble_sizes: regions.iter().map(|r| r.size()).collect(),
        centroids: regions
            .iter()
            .map(|r| [round_to(r.centroid[0], 2), round_to(r.centroid[1], 2)])
            .collect(),
        engine: run.engine.clone(),
        links: run.net.synapses(),
    }
}

/// Over the tracked samples: bubble count and spacing at each.
pub(super) fn history(run: &ModeRun, every: u64) -> Vec<HistoryEntry> {
    run.samples
        .iter()
        .filter(|s| (s.cycle - SETTLE).is_multiple_of(every) || s.cycle == run.last().cycle)
        .map(|s| {
            let r = run.regions(s);
            let sp = metrics::spacing(&centroids(&r));
            HistoryEntry {
                cycle: s.cycle,
                bubbles: r.len(),
                spacing: sp.map(|s| round_to(s.mean, 3)),
                spacing_cv: sp.map(|s| round_to(s.cv, 4)),
            }
        })
        .collect()
}

/// The samples after settling.
pub(super) fn tracked(run: &ModeRun) -> Vec<&Sample> {
    run.samples.iter().filter(|s| s.cycle >= SETTLE).collect()
}

/// Drift: the lattice shift against the input shift, in nodes.
pub(super) fn drift(main: &ModeRun) -> Drift {
    let spacing_now = metrics::spacing(&centroids(&main.regions(main.last())));
    let max_step = spacing_now.map_or(4.0, |s| 0.4 * s.mean);
    let (shift, matched) = track(main, max_step);
    let tracked = tracked(main);
    let input_shift = match (tracked.first(), tracked.last()) {
        (Some(a), Some(b)) => [
            b.input_centre[0] - a.input_centre[0],
            b.input_centre[1] - a.input_centre[1],
        ],
        _ => [0.0, 0.0],
    };
    let drift_cycles = match (tracked.first(), tracked.last()) {
        (Some(a), Some(b)) => b.cycle - a.cycle,
        _ => 0,
    };
    Drift {
        cycles: drift_cycles,
        input_shift_nodes: [round_to(input_shift[0], 2), round_to(input_shift[1], 2)],
        lattice_shift_nodes: [round_to(shift[0], 2), round_to(shift[1], 2)],
        ratio_x: if input_shift[0].abs() > 0.0 {
            Some(round_to(shift[0] / input_shift[0], 3))
        } else {
            None
        },
        matched_fraction: round_to(matched, 3),
        max_step_nodes: round_to(max_step, 2),
        every_cycles: TRACK_EVERY,
    }
}
