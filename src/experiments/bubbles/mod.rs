//! The `bubbles` experiment (thesis Section 5.2.2 and 5.3.1, Figures 1
//! and 2): a retina projecting with a moderate Gaussian onto a visual sheet
//! with difference-of-Gaussians lateral links. The eye looks at a large disc
//! that drifts to the right; the sheet breaks the broad input into several
//! evenly spaced activity bubbles that move with it. The same input through
//! the Kohonen abstraction (one winner and its neighbourhood) gives one
//! bubble.
//!
//! Measured (see docs/experiments.md, `## bubbles`):
//! - `bubbles`: 4-connected regions of the final output above half its
//!   maximum ([`metrics::half_max_regions`]);
//! - `spacing`, `spacing_cv`: mean nearest-neighbour distance of their
//!   value-weighted centroids (nodes) and its coefficient of variation;
//! - `predicted_spacing`: `2 pi / k*`, `k* != 0` the peak of the real
//!   Fourier transform of the mean lateral kernel measured from the grown
//!   links and their scale factors ([`metrics::MeanKernel`]);
//! - `drift`: how far the lattice moved while the input moved, by tracking
//!   bubbles from sample to sample.
//!
//! Both growth modes of equations.md section 7 are run: `weighted` (the
//! main result) and `probabilistic` (reported under `probabilistic`).

use super::metrics::{self, MeanKernel, Region};
use super::observers::{FrameGrabber, Panel};
use super::round_to;
use super::{ExperimentError, ExperimentOptions};
use crate::draw::LazyGif;
use crate::model::{Connectivity, GrowthMode, Model, NodeShape, Sign};
use crate::network::Network;
use crate::render::compose::{image_grid, stack_vertically};
use crate::render::{
    density::density_layout, density_plot, plot, raster, DensityStyle, FrameStyle, ValueRange,
};
use crate::simulation::{Observer, Simulation};
use crate::state::Stage;
use image::RgbaImage;

mod figures;
mod report;
use figures::*;
use report::{drift, history, mode_name, summary, tracked};
pub mod stability;
pub mod uniform;
mod uniform_report;
pub use report::{Drift, HistoryEntry, KernelReport, ModeSummary, Report, Targets};
pub use uniform_report::{probabilistic_ok, UniformReport};

/// Retina 48x48 -> visual 48x48 (Gaussian, range 4, sigma 2), visual ->
/// visual difference of Gaussians (range 8, sigma_e 2.4, sigma_i 4.8),
/// leaky integration (decay 0.5), fan-in calibration 1.5 / 12; the eye sees a
/// disc of radius 2.8 world units (19 retina nodes) drifting right at
/// 0.004 units (0.027 nodes) per cycle.
pub const MODEL_JSON: &str = include_str!("../../../assets/experiments/bubbles.json");

/// Cycles between tracked samples.
const TRACK_EVERY: u64 = 5;
/// Cycles before bubbles are tracked and frames are drawn.
pub(super) const SETTLE: u64 = 100;

/// The name of an area's gross-link by role, from the model.
const FEED: &str = "r2vc";
const LATERAL: &str = "vc2vc";

/// The Kohonen abstraction of the same sheet: the winner is the node with
/// the largest feed-forward net input (nodes within `1e-4` relative of the
/// largest count as tied, since a flat input gives equal sums up to float
/// rounding; the winner is the tied node nearest their centroid); the output is the neighbourhood
/// `exp(-d^2 / (2 sigma^2))` for `d <= radius` around it, 0 elsewhere.
pub fn kohonen(
    net_input: &[f32],
    width: usize,
    height: usize,
    sigma: f64,
    radius: f64,
) -> Vec<f32> {
    let n = width * height;
    let max = metrics::finite_max(&net_input[..n]).unwrap_or(0.0);
    let tol = 1e-4 * max.abs();
    let tied: Vec<usize> = (0..n).filter(|&i| net_input[i] >= max - tol).collect();
    let (cx, cy) = (
        tied.iter().map(|&i| (i % width) as f64).sum::<f64>() / tied.len().max(1) as f64,
        tied.iter().map(|&i| (i / width) as f64).sum::<f64>() / tied.len().max(1) as f64,
    );
    let d2 = |i: usize, x: f64, y: f64| {
        let (dx, dy) = ((i % width) as f64 - x, (i / width) as f64 - y);
        dx * dx + dy * dy
    };
    let winner = tied
        .iter()
        .copied()
        .min_by(|&a, &b| d2(a, cx, cy).total_cmp(&d2(b, cx, cy)))
        .unwrap_or(0);
    let (wx, wy) = ((winner % width) as f64, (winner / width) as f64);
    (0..n)
        .map(|i| {
            let d = d2(i, wx, wy);
            if d <= radius * radius {
                (-d / (2.0 * sigma * sigma)).exp() as f32
            } else {
                0.0
            }
        })
        .collect()
}

/// The feed-forward net input `sum_k w_k sum_j c_ij (o_j - theta_k)+` of
/// the classes of gross-link `link` into their sink, from source outputs
/// `pre`.
pub fn feed_net_input(net: &Network, link: usize, pre: &[f32]) -> Vec<f32> {
    let mut out: Vec<f32> = Vec::new();
    for c in net.classes.iter().filter(|c| c.link == link) {
        if out.is_empty() {
            out = vec![0.0; c.csr.rows];
        }
        let sign = if c.sign == Sign::Excitatory {
            1.0
        } else {
            -1.0
        };
        for (i, acc) in out.iter_mut().enumerate() {
            let mut s = 0.0f32;
            for l in c.csr.row(i) {
                let o = pre[c.csr.col_idx[l] as usize];
                if o > c.threshold {
                    s += c.csr.weights[l] * (o - c.threshold);
                }
            }
            *acc += sign * c.scale * s;
        }
    }
    out
}

/// One sample of a run.
struct Sample {
    cycle: u64,
    retina: Vec<f32>,
    output: Vec<f32>,
    /// The disc's centre in retina node coordinates `[x, y]`.
    input_centre: [f64; 2],
}

/// One growth mode's run.
struct ModeRun {
    mode: GrowthMode,
    engine: String,
    net: Network,
    samples: Vec<Sample>,
    kernel: MeanKernel,
    k_star: f64,
    spectrum: Vec<(f64, f64)>,
    width: usize,
    height: usize,
}

impl ModeRun {
    fn last(&self) -> &Sample {
        self.samples.last().expect("at least one sample")
    }
    fn regions(&self, s: &Sample) -> Vec<Region> {
        metrics::half_max_regions(&s.output, self.width, self.height)
    }
    fn predicted_spacing(&self) -> f64 {
        2.0 * std::f64::consts::PI / self.k_star
    }
}

fn centroids(r: &[Region]) -> Vec<[f64; 2]> {
    r.iter().map(|r| r.centroid).collect()
}

/// The model with every gross-link grown in `mode`.
fn with_mode(model: &Model, mode: GrowthMode) -> Model {
    let mut m = model.clone();
    for l in &mut m.links {
        l.growth = mode;
    }
    m
}

fn link_index(model: &Model, name: &str) -> Result<usize, ExperimentError> {
    model
        .links
        .iter()
        .position(|l| l.name == name)
        .ok_or_else(|| ExperimentError::Failed(format!("the bubbles model has no link {name}")))
}

fn lateral_range(model: &Model) -> Result<(f64, f64), ExperimentError> {
    let l = &model.links[link_index(model, LATERAL)?];
    match l.connectivity {
        Connectivity::LateralInhibition { range, sigma_e, .. } => {
            Ok((range as f64, sigma_e as f64))
        }
        _ => Err(ExperimentError::Failed(
            "the lateral link of the bubbles model must be lateral_inhibition".into(),
        )),
    }
}

/// Samples the retina and the visual sheet every [`TRACK_EVERY`] cycles
/// from [`SETTLE`] on and after the last cycle, with the disc's centre.
struct Sampler<F> {
    retina: usize,
    visual: usize,
    /// One past the last cycle.
    end: u64,
    /// World coordinates to retina node coordinates.
    to_nodes: F,
    samples: Vec<Sample>,
}

impl<F: Fn([f32; 2]) -> [f64; 2]> Observer for Sampler<F> {
    type Error = ExperimentError;

    fn fires(&self, t: u64) -> bool {
        (t >= SETTLE && (t - SETTLE).is_multiple_of(TRACK_EVERY)) || t + 1 == self.end
    }

    fn observe(&mut self, t: u64, sim: &mut Simulation) -> Result<(), ExperimentError> {
        let mut v = sim
            .engine
            .read_stages(&[(self.retina, Stage::Output), (self.visual, Stage::Output)])?;
        let output = v.pop().unwrap_or_default();
        let retina = v.pop().unwrap_or_default();
        let c = sim
            .world
            .objects()
            .first()
            .map(|o| o.center)
            .unwrap_or([0.0, 0.0]);
        self.samples.push(Sample {
            cycle: t,
            retina,
            output,
            input_centre: (self.to_nodes)(c),
        });
        Ok(())
    }
}

/// Runs one growth mode for `cycles`, sampling every [`TRACK_EVERY`]
/// cycles from [`SETTLE`] on (and the last cycle); writes the flip-book
/// when `gif` is given.
fn run_mode(
    model: &Model,
    mode: GrowthMode,
    opts: &ExperimentOptions,
    cycles: u64,
    gif: Option<(&std::path::Path, u64)>,
) -> Result<ModeRun, ExperimentError> {
    let m = with_mode(model, mode);
    let net = crate::growth::grow(&m).map_err(ExperimentError::failed)?;
    let (range, _) = lateral_range(&m)?;
    let lateral = link_index(&m, LATERAL)?;
    let classes: Vec<usize> = (0..net.classes.len())
        .filter(|&k| net.classes[k].link == lateral)
        .collect();
    let r = range.ceil() as usize;
    let kernel = MeanKernel::measure(&net, &classes, r, r);
    let (k_star, _, spectrum) = metrics::spectrum_peak(&kernel, 720, 12);

    let retina = m
        .area_index("retina")
        .ok_or_else(|| ExperimentError::Failed("no retina".into()))?;
    let visual = m
        .area_index("visual")
        .ok_or_else(|| ExperimentError::Failed("no visual".into()))?;
    let (width, height) = (m.areas[visual].width(), m.areas[visual].height());
    let (engine, note) =
        crate::engine::select(opts.backend, net.clone()).map_err(ExperimentError::failed)?;
    let mut sim = Simulation::new(&m, engine);
    let eye = m
        .world
        .eye
        .clone()
        .ok_or_else(|| ExperimentError::Failed("no eye".into()))?;
    let (rw, rh) = (m.areas[retina].width(), m.areas[retina].height());
    let mut sampler = Sampler {
        retina,
        visual,
        end: cycles,
        to_nodes: |c: [f32; 2]| {
            [
                (c[0] - eye.origin[0]) as f64 / eye.size[0] as f64 * rw as f64 - 0.5,
                (eye.origin[1] + eye.size[1] - c[1]) as f64 / eye.size[1] as f64 * rh as f64 - 0.5,
            ]
        },
        samples: Vec::new(),
    };
    let style = FrameStyle {
        shape: NodeShape::Square,
        ..FrameStyle::from_draw(&m.draw)
    }
    .with_title(format!("bubbles ({})", mode_name(mode)));
    let panels = vec![
        Panel::new("retina", retina, Stage::Output, (rw, rh), [0.0, 1.0]),
        Panel::new("visual", visual, Stage::Output, (width, height), [0.0, 1.0]),
    ];
    let mut frames = FrameGrabber::new(panels, style, |_| false);
    if let Some((path, every)) = gif {
        frames = frames.with_flip_book(LazyGif::new(path, 120), move |t| {
            t >= SETTLE / 2 && t.is_multiple_of(every)
        });
    }
    sim.run_until(cycles, &mut [&mut frames, &mut sampler], |_| true)?;
    frames.finish()?;
    Ok(ModeRun {
        mode,
        engine: note,
        net,
        samples: sampler.samples,
        kernel,
        k_star,
        spectrum,
        width,
        height,
    })
}

/// The report keys averaged over seeds (see [`super::run`]).
pub const MARKS: &[&str] = &[
    "onset_predicted",
    "onset_measured",
    "onset_relative_error",
    "spacing",
    "spacing_hex_predicted",
    "spacing_hex_relative_error",
    "spacing_from_density",
    "spacing_from_density_relative_error",
    "spacing_torus_predicted",
    "lattice_bubbles_torus_predicted",
    "spacing_torus_relative_error",
    "psi6",
    "stationary_drift_per_100",
    "probabilistic_cv",
    "probabilistic_seeds_ok",
    "kohonen_bubbles",
    "kohonen_winner_size",
    "kohonen_contrast",
    "lattice_bubbles",
    "bubbles",
    "disc_spacing",
    "spacing_cv",
    "predicted_spacing",
    "kohonen_abstraction_bubbles",
    "drift.ratio_x",
    "probabilistic.bubbles",
    "probabilistic.spacing",
    "probabilistic.spacing_cv",
];

pub fn run(opts: &ExperimentOptions) -> Result<serde_json::Value, ExperimentError> {
    super::to_report(report(opts)?)
}

/// After the seeds are merged: `probabilistic_seeds_ok` is a count (how
/// many seeds reached cv <= 0.3), not the mean of the seeds' 0 / 1.
pub fn finish(m: &mut serde_json::Map<String, serde_json::Value>) {
    let n: f64 = m
        .get("per_seed")
        .and_then(|v| v.as_array())
        .map(|a| {
            a.iter()
                .filter_map(|s| s.get("probabilistic_seeds_ok").and_then(|v| v.as_f64()))
                .sum()
        })
        .unwrap_or(0.0);
    m.insert("probabilistic_seeds_ok".into(), serde_json::json!(n as u64));
    m.remove("probabilistic_seeds_ok_sd");
}

/// The Kohonen abstraction of a sample of the main run: the same retinal
/// image through the same feed-forward links.
struct Kohonen<'a> {
    main: &'a ModeRun,
    feed: usize,
    sigma_e: f64,
    range: f64,
}

impl Kohonen<'_> {
    fn of(&self, s: &Sample) -> Vec<f32> {
        let (w, h) = (self.main.width, self.main.height);
        kohonen(
            &feed_net_input(&self.main.net, self.feed, &s.retina),
            w,
            h,
            self.sigma_e,
            self.range,
        )
    }
}

/// One seed's run, as its typed report.
pub fn report(opts: &ExperimentOptions) -> Result<Report, ExperimentError> {
    let model = super::config::load(opts, "bubbles", "bubbles")?;
    let mut model = Model::from_value(model).map_err(ExperimentError::failed)?;
    model.seed = opts.seed_or(model.seed);
    let cycles: u64 = if opts.quick { 200 } else { model.cycles };
    let gif_every = if opts.quick { 25 } else { 6 };
    let gif_path = opts.out.join("bubbles_drift.gif");
    let main = run_mode(
        &model,
        GrowthMode::Weighted,
        opts,
        cycles,
        Some((&gif_path, gif_every)),
    )?;
    let prob = run_mode(&model, GrowthMode::Probabilistic, opts, cycles, None)?;
    let (w, h) = (main.width, main.height);
    let (range, sigma_e) = lateral_range(&model)?;
    let koh = Kohonen {
        main: &main,
        feed: link_index(&model, FEED)?,
        sigma_e,
        range,
    };
    let koh_last = koh.of(main.last());
    let koh_bubbles = metrics::count_bubbles(&koh_last, w, h);
    let drift = drift(&main);
    let mut figures = figures(opts, &main, &prob, &koh, &koh_last)?;
    let uni = uniform_report::run(opts, model.seed)?;
    figures.push(uni.figure.clone());
    let rel = |x: Option<f64>, y: Option<f64>| match (x, y) {
        (Some(x), Some(y)) if y != 0.0 => Some(round_to(x / y - 1.0, 4)),
        _ => None,
    };
    let ul = &uni.report.weighted;
    let torus = uni.report.torus_lattices.first();
    let onset_err = rel(uni.onset_measured, uni.onset_predicted);
    let hex_err = rel(ul.spacing, uni.spacing_hex_predicted);
    let [sw, sh] = uni.report.sheet;
    let from_density = stability::density_spacing(ul.bubbles, (sw * sh) as f64);
    let density_err = rel(from_density, uni.spacing_hex_predicted);
    let prob_ok = probabilistic_ok(&uni.report.probabilistic);

    let last = main.last();
    let regions = main.regions(last);
    let sp = metrics::spacing(&centroids(&regions));
    let predicted = main.predicted_spacing();
    let n_bubbles = regions.len();
    let spacing = sp.map(|s| s.mean);
    let cv = sp.map(|s| s.cv);
    let within = spacing.map(|s| (s / predicted - 1.0).abs());
    let r = main.kernel.radius as i64;
    Ok(Report {
        experiment: "bubbles",
        thesis: "Sections 1.1.3, 5.2.2 and 5.3.1, Figures 1 and 2",
        onset_predicted: uni.onset_predicted.map(|a| round_to(a, 5)),
        onset_measured: uni.onset_measured.map(|a| round_to(a, 5)),
        onset_relative_error: onset_err,
        spacing: ul.spacing.map(|s| round_to(s, 4)),
        spacing_hex_predicted: uni.spacing_hex_predicted.map(|s| round_to(s, 4)),
        spacing_hex_relative_error: hex_err,
        spacing_from_density: from_density.map(|s| round_to(s, 4)),
        spacing_from_density_relative_error: density_err,
        spacing_torus_predicted: torus.map(|t| round_to(t.spacing, 4)),
        lattice_bubbles_torus_predicted: torus.map(|t| t.bubbles),
        spacing_torus_relative_error: rel(ul.spacing, torus.map(|t| t.spacing)),
        psi6: ul.psi6.map(|p| round_to(p, 4)),
        stationary_drift_per_100: ul.drift_per_100.map(|d| round_to(d, 5)),
        probabilistic_cv: uni.report.probabilistic.spacing_cv.map(|c| round_to(c, 4)),
        probabilistic_seeds_ok: usize::from(prob_ok),
        kohonen_bubbles: uni.report.kohonen.bubbles,
        kohonen_winner_size: uni.report.kohonen.size,
        kohonen_contrast: round_to(uni.report.kohonen.contrast, 4),
        lattice_bubbles: ul.bubbles,
        sheet: [w, h],
        cycles,
        measured_at_cycle: last.cycle,
        growth: mode_name(main.mode),
        engine: main.engine.clone(),
        bubbles: n_bubbles,
        disc_spacing: spacing.map(|s| round_to(s, 3)),
        spacing_cv: cv.map(|c| round_to(c, 4)),
        predicted_spacing: round_to(predicted, 3),
        k_star: round_to(main.k_star, 5),
        spacing_relative_error: within.map(|e| round_to(e, 4)),
        kohonen_abstraction_bubbles: koh_bubbles,
        weighted: summary(&main),
        probabilistic: summary(&prob),
        kernel: KernelReport {
            radius: main.kernel.radius,
            sinks_averaged: main.kernel.sinks,
            sum: round_to(main.kernel.values.iter().sum::<f64>(), 5),
            centre_row: (-r..=r)
                .map(|dx| round_to(main.kernel.at(dx, 0), 6))
                .collect(),
        },
        drift,
        history: history(&main, 50),
        targets: Targets {
            bubbles_at_least_3: n_bubbles >= 3,
            spacing_cv_at_most_0_3: cv.is_some_and(|c| c <= 0.3),
            spacing_within_25_percent_of_predicted: within.is_some_and(|e| e <= 0.25),
            kohonen_bubbles_is_1: koh_bubbles == 1,
            onset_within_10_percent: onset_err.is_some_and(|e| e.abs() <= 0.1),
            spacing_within_5_percent_of_hexagonal: hex_err.is_some_and(|e| e.abs() <= 0.05),
            psi6_at_least_0_8: ul.psi6.is_some_and(|p| p >= 0.8),
            drift_at_most_0_1_per_100: ul.drift_per_100.is_some_and(|d| d <= 0.1),
            probabilistic_cv_at_most_0_3: prob_ok,
            kohonen_network_bubbles_is_1: uni.report.kohonen.bubbles == 1,
            kohonen_contrast_at_least_0_9: uni.report.kohonen.contrast >= 0.9,
            lattice_bubbles_at_least_7: ul.bubbles >= 7,
        },
        data: uni.data,
        uniform: uni.report,
        figures,
    })
}
