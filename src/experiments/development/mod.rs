//! The `development` experiment (thesis 6.1: "a design would be given a
//! time period over which links go through growth or attrition"): a visual
//! map whose broad, random gaussian links learn from random blobs on the
//! retina refines under attrition (equations.md section 13). Measures,
//! marks and control: docs/experiments.md, "development".
//!
//! Per seed two runs of the same grown network and the same blobs: with
//! plasticity (links below `prune_below` for `for_cycles` cycles die) and
//! the control without it. Receptive-field size and topographic error
//! ([`report::measure`]) are taken from the links as grown and after the
//! run.

use super::{ExperimentError, ExperimentOptions};
use serde::{Deserialize, Serialize};

mod figures;
pub mod report;
pub mod simulate;

pub use report::{measure, Measures, Report};

/// The marks averaged over seeds.
pub const MARKS: &[&str] = &[
    "rf_size_initial",
    "rf_size_final",
    "topographic_error_initial",
    "topographic_error_final",
    "links_initial",
    "links_final",
    "control_rf_size_final",
    "control_topographic_error_final",
    "rf_shrinks",
    "topographic_error_falls",
    "control_refines_less",
    "reproduced",
];

/// The seed of the experiment's model unless `--seed` says otherwise.
pub const DEFAULT_SEED: u64 = 1991;

/// The protocol and the model's few numbers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Protocol {
    /// Retina and map side (nodes).
    pub size: usize,
    /// Cycles of development (the plasticity window) = cycles run.
    pub cycles: u64,
    /// Side of a stimulus square (retina nodes).
    pub blob: usize,
    /// Cycles a blob is shown, then cycles of blank retina.
    pub present: u64,
    pub blank: u64,
    /// Gaussian connectivity of the retina -> map links.
    pub range: f32,
    pub sigma: f32,
    /// The class' gain g_k (manual calibration).
    pub gain: f32,
    pub learn_rate: f32,
    pub theta_post: f32,
    /// The plasticity rule: theta_P, n_P and the events' period.
    pub prune_below: f32,
    pub for_cycles: u32,
    pub event_every: u64,
}

impl Protocol {
    /// The shipped protocol: a 16x16 retina and map, 4000 cycles
    /// (`--quick` runs fewer seeds, not fewer cycles).
    pub fn builtin() -> Protocol {
        Protocol::for_size(16)
    }

    /// The protocol on a `size x size` retina and map: the development
    /// period grows with the retina's area (4000 cycles at 16x16, in whole
    /// events), so every place of the retina sees as many blobs.
    pub fn for_size(size: usize) -> Protocol {
        let events = (40.0 * (size * size) as f64 / 256.0).round().max(1.0) as u64;
        Protocol {
            size,
            cycles: 100 * events,
            blob: 3,
            present: 5,
            blank: 3,
            range: 5.0,
            sigma: 3.5,
            gain: 0.25,
            learn_rate: 0.05,
            theta_post: 0.3,
            prune_below: 0.15,
            for_cycles: 100,
            event_every: 100,
        }
    }
}

/// One seed's report of the shipped protocol, as JSON.
pub fn run(opts: &ExperimentOptions) -> Result<serde_json::Value, ExperimentError> {
    super::to_report(report_with(opts, &Protocol::builtin())?)
}

/// One seed's report of protocol `p` (tests run other sizes).
pub fn report_with(opts: &ExperimentOptions, p: &Protocol) -> Result<Report, ExperimentError> {
    let seed = opts.seed_or(DEFAULT_SEED);
    let plastic = simulate::simulate(p, seed, true, opts.backend)?;
    let control = simulate::simulate(p, seed, false, opts.backend)?;
    let before = measure(&plastic.initial, p.size);
    let after = measure(&plastic.last, p.size);
    let ctrl = measure(&control.last, p.size);
    let figure = figures::write(
        &opts.out,
        p.size,
        [&plastic.initial, &plastic.last, &control.last],
    )?;
    // The marks, fixed before the runs were looked at.
    let rf_shrinks = after.rf_size <= 0.9 * before.rf_size;
    let topographic_error_falls = after.topographic_error < before.topographic_error;
    let control_refines_less = before.rf_size - ctrl.rf_size < before.rf_size - after.rf_size;
    Ok(Report {
        experiment: "development",
        claim: "under attrition a visual map's receptive fields shrink and its topographic error falls (thesis 6.1); without plasticity they refine less",
        seed,
        size: p.size,
        cycles: p.cycles,
        rf_size_initial: before.rf_size,
        rf_size_final: after.rf_size,
        topographic_error_initial: before.topographic_error,
        topographic_error_final: after.topographic_error,
        links_initial: before.links,
        links_final: after.links,
        nodes_without_links: after.nodes_without_links,
        link_counts: plastic.link_counts,
        control: report::Control {
            what: "the same grown network, blobs and learning without plasticity",
            rf_size_final: ctrl.rf_size,
            topographic_error_final: ctrl.topographic_error,
            links_final: ctrl.links,
        },
        control_rf_size_final: ctrl.rf_size,
        control_topographic_error_final: ctrl.topographic_error,
        rf_shrinks,
        topographic_error_falls,
        control_refines_less,
        reproduced: rf_shrinks && topographic_error_falls && control_refines_less,
        figures: vec![figure],
    })
}
