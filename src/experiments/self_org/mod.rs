//! The `self_org` experiment (thesis Section 5.3.2, Figures 42-45):
//! distributed self-organisation without the Kohonen abstraction.
//!
//! Sixteen 8x8 retinal images of the arm in sixteen postures (scan-converted
//! by the world's [`Eye`] from [`ArmState`] postures) are stored and cycled
//! through. The retina is fully connected (`full`) to a visual cortex with
//! uniform random weights; the cortex has difference-of-Gaussians lateral
//! excitation and shunting inhibition; the retina->cortex links learn with
//! the pseudo-Hebbian rule of equations.md section 4. The model and the
//! protocol are `assets/experiments/self_org.json`.
//!
//! Protocol. An *epoch-set* presents each image once, in a fixed order, for
//! `present_cycles` cycles (the retina clamped to the image; every cycle a
//! neural update and a learn-cycle). Before each presentation the cortex is
//! reset (`reset`): `rest` puts every stage of the cortex back to its
//! cycle-0 value (activations 0, outputs sigma(0)), `random` to a random
//! activation pattern (uniform in `[0, random_amplitude)`), `none` keeps
//! it. The links learn from cycle `learn_from` of each presentation on
//! (0: every cycle). Weights are never reset. A homeostatic cortex
//! (equations.md section 14) adjusts its scales in training and, unless
//! `calibrate_in_tests` is false, in tests; a test's adjustments are
//! undone with the rest of its state.
//!
//! Responses (Figure 45). After epoch-sets `compare[0]` and `compare[1]`
//! (thesis: 30 and 35) every image is passed through the network from a
//! saved copy of the trained state: the cortex starts from a random
//! activation pattern (`test_start`, uniform in [0, 1), a fresh pattern for
//! every test), the retina is clamped to the image for `test_cycles`
//! cycles, and the cortex's net input A_i at the end is the response. The
//! saved state is then restored, so tests change nothing (their learning is
//! undone).
//!
//! Measures (see [`compare_responses`], [`count_bubbles`]):
//! * `same_image_corr`: mean over images of the Pearson correlation (over
//!   cortex nodes) of its two responses;
//! * `cross_image_corr`: mean over the 240 ordered pairs `i != j` of the
//!   correlation of image i's second response with image j's first;
//! * `nn_accuracy`: how many of the second responses are most correlated
//!   with their own image's first response (nearest neighbour in
//!   correlation);
//! * `bubbles_per_response`: mean number of 4-connected regions of cortex
//!   output above half its maximum, over all test responses.
//!
//! Figure 43 ([`failures`]): the configuration's `failures` are run with
//! the same seed and protocol, and their numbers reported under
//! `failures`.

use super::data::{DataIndex, MeasurementData};
use super::{ExperimentError, ExperimentOptions};
use crate::model;
use crate::world::{ArmState, Eye, Shape};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use serde_json::json;

pub mod failures;
mod figures;
mod report;
mod train;
pub use failures::{distinct_peak_nodes, set_path, with_changes, FailureCase, FailureReport};
use figures::write_figures;
pub use report::{Control, Controls, Correlations, Criteria, FinalWeights, Report};
pub use train::simulate;

/// The experiment's model and protocol.
pub const CONFIG_JSON: &str = include_str!("../../../assets/experiments/self_org.json");

/// `assets/experiments/self_org.json`: a protocol and an nsp model.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    pub protocol: Protocol,
    pub model: serde_json::Value,
    /// Figure 43's failing configurations (see [`failures`]).
    #[serde(default)]
    pub failures: Vec<FailureCase>,
}

impl Config {
    /// The shipped configuration.
    pub fn builtin() -> Config {
        serde_json::from_str(CONFIG_JSON).expect("assets/experiments/self_org.json parses")
    }
}

/// How the cortex starts a presentation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reset {
    /// Keep whatever the previous presentation left.
    None,
    /// Every stage back to its cycle-0 value.
    Rest,
    /// Activations uniform in [0, `random_amplitude`), outputs their
    /// sigmoid, other stages 0.
    Random,
}

fn one() -> f32 {
    1.0
}

fn yes() -> bool {
    true
}

/// The arm whose postures make the images.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmGeometry {
    pub lengths: Vec<f64>,
    /// Segment thickness (world units).
    pub width: f64,
    pub base: [f64; 2],
}

/// The eye's view rectangle.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct View {
    pub origin: [f64; 2],
    pub size: [f64; 2],
    pub supersample: u32,
}

/// The training and test protocol (see the module documentation).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Protocol {
    pub epoch_sets: u32,
    /// The two epoch-sets whose responses are compared (thesis: 30, 35).
    pub compare: [u32; 2],
    pub present_cycles: u64,
    pub test_cycles: u64,
    /// Cortex state at the start of each training presentation.
    pub reset: Reset,
    /// Cortex state at the start of each test presentation.
    pub test_start: Reset,
    /// `random` starts draw each activation uniform in `[0, amplitude)`
    /// (the thesis resets to "a random activation pattern" and leaves its
    /// size open; 1 is what the experiment has always used).
    #[serde(default = "one")]
    pub random_amplitude: f32,
    /// The first cycle of each training presentation (counted from 0) on
    /// which the retina->cortex links learn; before it the cortex settles
    /// from its reset without learning (the thesis' learn-cycle starts at
    /// cycle 4 of its runs, Section 3, `LEARN-CYCLE-START`). 0: every cycle.
    #[serde(default)]
    pub learn_from: u64,
    /// Whether a homeostatic cortex keeps adjusting its scales during the
    /// tests (undone after each test either way); false tests at the
    /// scales training left.
    #[serde(default = "yes")]
    pub calibrate_in_tests: bool,
    pub arm: ArmGeometry,
    pub view: View,
    /// Joint angles of each posture (radians, each relative to the previous
    /// segment); one image per posture.
    pub postures: Vec<Vec<f64>>,
}

impl Protocol {
    /// Whether the protocol can run: two increasing compared epoch-sets
    /// within the training, presentations of at least one cycle with
    /// learning starting inside them, at least one posture.
    pub fn check(&self) -> Result<(), String> {
        let p = self;
        if p.compare[0] == 0 || p.compare[0] >= p.compare[1] || p.compare[1] > p.epoch_sets {
            return Err(format!(
                "protocol.compare {:?} must be two increasing epoch-sets within 1..={}",
                p.compare, p.epoch_sets
            ));
        }
        if p.present_cycles == 0 || p.postures.is_empty() {
            return Err(
                "the protocol needs present_cycles of at least 1 and at least one posture".into(),
            );
        }
        if p.learn_from >= p.present_cycles {
            return Err(format!(
                "protocol.learn_from {} must be below protocol.present_cycles {}",
                p.learn_from, p.present_cycles
            ));
        }
        Ok(())
    }
}

/// The retinal images of the postures, `width * height` each, row 0 at the
/// top.
pub fn arm_images(p: &Protocol, width: usize, height: usize) -> Vec<Vec<f32>> {
    let f2 = |v: [f64; 2]| [v[0] as f32, v[1] as f32];
    let eye = Eye::with_view(
        f2(p.view.origin),
        f2(p.view.size),
        width,
        height,
        p.view.supersample,
    );
    p.postures
        .iter()
        .map(|angles| {
            let arm: model::Arm = serde_json::from_value(json!({
                "sender": "",
                "lengths": p.arm.lengths,
                "width": p.arm.width,
                "base": p.arm.base,
                "angles": angles,
                "limits": vec![[-10.0, 10.0]; p.arm.lengths.len()],
            }))
            .expect("arm geometry");
            let shapes: Vec<Shape> = ArmState::new(&arm)
                .segments()
                .into_iter()
                .map(|[a, b]| Shape::Capsule {
                    a,
                    b,
                    radius: 0.5 * p.arm.width as f32,
                })
                .collect();
            eye.image(&shapes)
        })
        .collect()
}

/// Pearson correlation of two equally long vectors. A vector with no
/// variance has no correlation: the result is 1 when both vectors are
/// equal and 0 otherwise, so the measure stays finite.
pub fn pearson(a: &[f32], b: &[f32]) -> f64 {
    let n = a.len().min(b.len());
    if n == 0 {
        return 0.0;
    }
    let ma = a[..n].iter().map(|&x| x as f64).sum::<f64>() / n as f64;
    let mb = b[..n].iter().map(|&x| x as f64).sum::<f64>() / n as f64;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (&x, &y) in a[..n].iter().zip(&b[..n]) {
        let (dx, dy) = (x as f64 - ma, y as f64 - mb);
        sab += dx * dy;
        saa += dx * dx;
        sbb += dy * dy;
    }
    if saa <= 0.0 || sbb <= 0.0 {
        return if a[..n] == b[..n] { 1.0 } else { 0.0 };
    }
    (sab / (saa * sbb).sqrt()).clamp(-1.0, 1.0)
}

/// How two sets of responses to the same images compare.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Comparison {
    /// Mean of `corr(second[i], first[i])`.
    pub same_image_corr: f64,
    /// Mean of `corr(second[i], first[j])` over `i != j`.
    pub cross_image_corr: f64,
    /// How many `i` have `first[i]` as the most correlated first response.
    pub nn_accuracy: usize,
    /// For each `i`, the index of the most correlated first response.
    pub nearest: Vec<usize>,
    /// `corr(second[i], first[j])`, row-major `[i][j]`.
    pub matrix: Vec<Vec<f64>>,
}

/// Compares responses `second[i]` with `first[j]` (see the module
/// documentation). Ties in the nearest-neighbour search go to the lowest
/// index, so equal responses to different images count against accuracy.
pub fn compare_responses(first: &[Vec<f32>], second: &[Vec<f32>]) -> Comparison {
    let n = first.len().min(second.len());
    let matrix: Vec<Vec<f64>> = (0..n)
        .map(|i| (0..n).map(|j| pearson(&second[i], &first[j])).collect())
        .collect();
    let mut same = 0.0;
    let mut cross = 0.0;
    let mut nearest = Vec::with_capacity(n);
    for (i, row) in matrix.iter().enumerate() {
        same += row[i];
        cross += row
            .iter()
            .enumerate()
            .filter(|&(j, _)| j != i)
            .map(|(_, r)| r)
            .sum::<f64>();
        let mut best = 0;
        for (j, &r) in row.iter().enumerate() {
            if r > row[best] {
                best = j;
            }
        }
        nearest.push(best);
    }
    let pairs = (n * n.saturating_sub(1)).max(1) as f64;
    Comparison {
        same_image_corr: if n > 0 { same / n as f64 } else { 0.0 },
        cross_image_corr: cross / pairs,
        nn_accuracy: nearest.iter().enumerate().filter(|(i, &j)| *i == j).count(),
        nearest,
        matrix,
    }
}

/// Activity bubbles of a response: the shared definition (4-connected
/// regions above half the sheet's maximum).
pub use super::metrics::count_bubbles;

/// One test presentation's result.
#[derive(Clone, Debug)]
pub struct Response {
    pub net_input: Vec<f32>,
    pub output: Vec<f32>,
    /// The retina->cortex class' scale `w_k` in the test's last update.
    pub scale: f32,
    /// The retina->cortex part of `net_input` (see [`feedforward_input`]).
    pub feedforward: Vec<f32>,
    /// The retina->cortex weights of that update (a test learns as
    /// training does; its changes are undone after it).
    pub weights: Vec<f32>,
}

/// The retina->cortex links' layout and the shuffled control's row
/// permutations (for the measurement data).
#[derive(Clone, Debug)]
pub struct FeedForwardLinks {
    pub row_ptr: Vec<u32>,
    pub col_idx: Vec<u32>,
    /// The class' presynaptic threshold theta_E.
    pub threshold: f32,
    /// The shuffled control's weights at the two compared epoch-sets
    /// (each row of the trained weights permuted, [`permute_rows`]).
    pub shuffled_weights: [Vec<f32>; 2],
}

impl Response {
    /// The net input minus its feed-forward part: what the cortex' own
    /// (lateral) links contribute.
    pub fn without_feedforward(&self) -> Vec<f32> {
        self.net_input
            .iter()
            .zip(&self.feedforward)
            .map(|(a, f)| a - f)
            .collect()
    }

    /// The largest output of the test.
    pub fn peak_output(&self) -> f32 {
        super::metrics::finite_max(&self.output).unwrap_or(0.0)
    }
}

/// The net input one excitatory class gives its sink area: `w_k sum_j
/// c_ij (o_j - theta_E) [o_j > theta_E]` for every sink row `i` of `class`,
/// with `weights` in CSR order, `pre` the source area's output and `scale`
/// the class' current `w_k` (a homeostatic area changes it during the run).
pub fn feedforward_input(
    class: &crate::network::ClassNet,
    scale: f32,
    weights: &[f32],
    pre: &[f32],
) -> Vec<f32> {
    let csr = &class.csr;
    let rows = csr.row_ptr.len().saturating_sub(1);
    (0..rows)
        .map(|i| {
            let s: f64 = csr
                .row(i)
                .map(|l| {
                    let o = pre[csr.col_idx[l] as usize];
                    if o > class.threshold {
                        weights[l] as f64 * (o - class.threshold) as f64
                    } else {
                        0.0
                    }
                })
                .sum();
            (scale as f64 * s) as f32
        })
        .collect()
}

/// The weights of a class with every sink row's entries permuted by
/// `perm[i]` (a permutation of `0..row length`): entry `k` of row `i`
/// gets the weight of entry `perm[i][k]`.
pub fn permute_rows(csr: &crate::csr::Csr, weights: &[f32], perm: &[Vec<usize>]) -> Vec<f32> {
    let mut out = weights.to_vec();
    for (i, p) in perm.iter().enumerate() {
        let r = csr.row(i);
        for (k, &src) in p.iter().enumerate() {
            out[r.start + k] = weights[r.start + src];
        }
    }
    out
}

/// One random permutation per sink row of `csr`.
pub fn row_permutations(csr: &crate::csr::Csr, rng: &mut ChaCha8Rng) -> Vec<Vec<usize>> {
    use rand::seq::SliceRandom;
    let rows = csr.row_ptr.len().saturating_sub(1);
    (0..rows)
        .map(|i| {
            let mut p: Vec<usize> = (0..csr.row(i).len()).collect();
            p.shuffle(rng);
            p
        })
        .collect()
}

/// Everything one run measured.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub images: Vec<Vec<f32>>,
    /// Responses after `compare[0]` and `compare[1]`.
    pub responses: [Vec<Response>; 2],
    /// The same tests with the trained retina->cortex weights permuted
    /// within each sink row (one permutation, the same at both epoch-sets).
    pub shuffled: [Vec<Response>; 2],
    /// Learned retina->cortex weights after growth, `compare[0]`, `compare[1]`.
    pub weights: [Vec<f32>; 3],
    pub links: FeedForwardLinks,
    pub comparison: Comparison,
    /// The comparison of the shuffled-weight responses.
    pub shuffled_comparison: Comparison,
    /// The comparison of the net inputs minus their feed-forward parts.
    pub feedforward_removed: Comparison,
    /// The comparison of the feed-forward parts alone.
    pub feedforward_only: Comparison,
    /// The same comparison for the grown, untrained network: two test sets
    /// before any training, from different random starts (a control).
    pub untrained: Comparison,
    pub bubbles_per_response: f64,
    /// Per epoch-set: mean retina->cortex weight and the fraction of
    /// weights below 0.05 or above 0.95.
    pub weight_trace: Vec<[f64; 3]>,
    pub engine: String,
    pub cycles: u64,
    /// The cortex' width and height.
    pub cortex_size: (usize, usize),
}

/// The report keys averaged over seeds (see [`super::run`]).
pub const MARKS: &[&str] = &[
    "nn_accuracy",
    "shuffled_accuracy",
    "feedforward_removed_accuracy",
    "peak_over_half",
    "untrained_accuracy",
    "feedforward_only_accuracy",
    "nn_accuracy_fraction",
    "shuffled_accuracy_fraction",
    "feedforward_removed_accuracy_fraction",
    "peak_over_half_fraction",
    "same_image_corr",
    "cross_image_corr",
    "bubbles_per_response",
    "mean_peak_output",
    "nn_margin_min",
    "final_weights.mean",
    "failures.strong_lateral.nn_accuracy",
    "failures.strong_lateral.peak_over_half",
    "failures.strong_lateral.distinct_peak_nodes",
    "failures.weak_lateral.nn_accuracy",
    "failures.weak_lateral.peak_over_half",
    "failures.weak_lateral.mean_peak_output",
];

/// How many of the responses have a peak output above 0.5.
pub fn peak_over_half_of(responses: &[Response]) -> usize {
    responses.iter().filter(|r| r.peak_output() > 0.5).count()
}

/// Mean over the responses of the peak output.
pub fn mean_peak(responses: &[Response]) -> f64 {
    responses
        .iter()
        .map(|r| r.peak_output() as f64)
        .sum::<f64>()
        / responses.len().max(1) as f64
}

pub fn run(opts: &ExperimentOptions) -> Result<serde_json::Value, ExperimentError> {
    super::to_report(report(opts)?)
}

/// One seed's run of the shipped configuration, as its typed report.
pub fn report(opts: &ExperimentOptions) -> Result<Report, ExperimentError> {
    let cfg = super::config::load(opts, "self_org", "self_org")?;
    let mut cfg: Config = serde_json::from_value(cfg).map_err(ExperimentError::failed)?;
    if let Some(s) = opts.seed {
        cfg.model["seed"] = json!(s);
    }
    report_with(opts, &cfg)
}

/// Runs the experiment with a given configuration (the shipped one is
/// [`Config::builtin`]); `quick` changes nothing here, the whole run takes
/// a few seconds.
pub fn run_with(
    opts: &ExperimentOptions,
    cfg: &Config,
) -> Result<serde_json::Value, ExperimentError> {
    super::to_report(report_with(opts, cfg)?)
}

/// [`run_with`], as its typed report.
pub fn report_with(opts: &ExperimentOptions, cfg: &Config) -> Result<Report, ExperimentError> {
    let o = simulate(cfg, opts.backend)?;
    let mut files = write_figures(&opts.out, cfg, &o)?;
    let cases = failures::run_failures(cfg, opts.backend)?;
    if !cases.is_empty() {
        let (vw, vh) = o.cortex_size;
        let name = "self_org_failures.png";
        figures::failure_figure(&opts.out.join(name), &cfg.protocol, &cases, (vw, vh))?;
        files.push(name.into());
    }
    let mut r = report_of(cfg, &o, files);
    r.data = write_data(opts, &o)?;
    r.failures = cases
        .iter()
        .map(|(c, o)| (c.name.clone(), FailureReport::of(c, o)))
        .collect();
    Ok(r)
}

/// The tests' stages and the weights, as `.npy` (see
/// [`crate::experiments::data`]): every count mark follows from them.
fn write_data(opts: &ExperimentOptions, o: &Outcome) -> Result<Option<DataIndex>, ExperimentError> {
    let mut d = MeasurementData::new(opts);
    if !d.enabled() {
        return Ok(None);
    }
    let (w, h) = o.cortex_size;
    let n = o.images.len();
    let stack = |sets: &[Vec<Response>; 2], part: fn(&Response) -> Vec<f32>| -> Vec<f32> {
        sets.iter().flatten().flat_map(part).collect()
    };
    let shape = [2, n, w * h];
    let tests = "the two compared epoch-sets x image x cortex node (node y * width + x)";
    d.rows(
        "images.npy",
        &o.images,
        "image x retina cell: the clamped retina of each test",
    )?;
    d.array(
        "net_input.npy",
        &shape,
        &stack(&o.responses, |r| r.net_input.clone()),
        &format!("{tests}: the cortex' net input at the end of each test (the response)"),
    )?;
    d.array(
        "feedforward.npy",
        &shape,
        &stack(&o.responses, |r| r.feedforward.clone()),
        &format!("{tests}: the retina->cortex part of that net input"),
    )?;
    d.array(
        "output.npy",
        &shape,
        &stack(&o.responses, |r| r.output.clone()),
        &format!("{tests}: the cortex output at the end of each test"),
    )?;
    d.array(
        "shuffled_net_input.npy",
        &shape,
        &stack(&o.shuffled, |r| r.net_input.clone()),
        &format!("{tests}: the net input with the trained weights permuted within each row"),
    )?;
    let links = o.weights[0].len();
    let weights: Vec<f32> = o.weights.iter().flatten().copied().collect();
    d.array(
        "weights.npy",
        &[3, links],
        &weights,
        "after growth, after the first and after the second compared epoch-set x retina->cortex link (CSR order: by cortex node, see row_ptr.npy and columns.npy)",
    )?;
    let l = &o.links;
    let shuffled: Vec<f32> = l.shuffled_weights.iter().flatten().copied().collect();
    d.array(
        "shuffled_weights.npy",
        &[2, links],
        &shuffled,
        "the two compared epoch-sets x link: the shuffled control's weights (each cortex node's row of weights.npy permuted)",
    )?;
    let wide = |v: &[u32]| -> Vec<i64> { v.iter().map(|&x| x as i64).collect() };
    d.array(
        "row_ptr.npy",
        &[l.row_ptr.len()],
        &wide(&l.row_ptr),
        "cortex node + 1: where each node's links start in the link arrays",
    )?;
    d.array(
        "columns.npy",
        &[links],
        &wide(&l.col_idx),
        "link: its retina cell",
    )?;
    d.array(
        "threshold.npy",
        &[1],
        &[l.threshold],
        "the retina->cortex class' presynaptic threshold theta_E",
    )?;
    let test_weights: Vec<f32> = o
        .responses
        .iter()
        .flatten()
        .flat_map(|r| r.weights.iter().copied())
        .collect();
    d.array(
        "test_weights.npy",
        &[2, n, links],
        &test_weights,
        &format!("{tests}: the retina->cortex weights of the test's last update (tests learn; their changes are undone after them)"),
    )?;
    let scales: Vec<f32> = o.responses.iter().flatten().map(|r| r.scale).collect();
    d.array(
        "scale.npy",
        &[2, n],
        &scales,
        "the two compared epoch-sets x image: the class' scale w_k in the test's last update (feedforward = w_k sum_j c_ij (o_j - theta_E) [o_j > theta_E], o the image)",
    )?;
    Ok(d.finish())
}

/// How far each image's own response stands above its nearest rival.
fn nn_margins(c: &Comparison) -> Vec<f64> {
    c.matrix
        .iter()
        .enumerate()
        .map(|(i, row)| {
            let rival = row
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(_, &r)| r)
                .fold(f64::NEG_INFINITY, f64::max);
            row[i] - rival
        })
        .collect()
}

/// The report of an outcome whose figures are `figures`.
fn report_of(cfg: &Config, o: &Outcome, figures: Vec<String>) -> Report {
    let c = &o.comparison;
    let p = &cfg.protocol;
    let last = o.weight_trace.last().copied().unwrap_or_default();
    let margins = nn_margins(c);
    let min_margin = margins.iter().copied().fold(f64::INFINITY, f64::min);
    // Tests in which some cortex node's output passed 0.5.
    let active = o
        .responses
        .iter()
        .flatten()
        .filter(|r| r.output.iter().any(|&v| v > 0.5))
        .count();
    let peak_over_half = peak_over_half_of(&o.responses[1]);
    let images = o.images.len();
    let frac = |n: usize| n as f64 / images.max(1) as f64;
    Report {
        experiment: "self_org",
        thesis: "Section 5.3.2, Figures 42-45",
        engine: o.engine.clone(),
        protocol: p.clone(),
        cycles: o.cycles,
        compare_epoch_sets: p.compare,
        same_image_corr: c.same_image_corr,
        cross_image_corr: c.cross_image_corr,
        corr_gap: c.same_image_corr - c.cross_image_corr,
        nn_accuracy: c.nn_accuracy,
        shuffled_accuracy: o.shuffled_comparison.nn_accuracy,
        feedforward_removed_accuracy: o.feedforward_removed.nn_accuracy,
        peak_over_half,
        untrained_accuracy: o.untrained.nn_accuracy,
        feedforward_only_accuracy: o.feedforward_only.nn_accuracy,
        nn_accuracy_fraction: frac(c.nn_accuracy),
        shuffled_accuracy_fraction: frac(o.shuffled_comparison.nn_accuracy),
        feedforward_removed_accuracy_fraction: frac(o.feedforward_removed.nn_accuracy),
        peak_over_half_fraction: frac(peak_over_half),
        peak_over_half_first: peak_over_half_of(&o.responses[0]),
        mean_peak_output: mean_peak(&o.responses[1]),
        controls: Controls {
            shuffled: Control {
                peak_over_half: Some(peak_over_half_of(&o.shuffled[1])),
                ..Control::new(
                    "the trained retina->cortex weights of both compared epoch-sets permuted within each cortex node's row (one permutation per row, the same at both epoch-sets), then the same tests",
                    &o.shuffled_comparison,
                )
            },
            feedforward_removed: Control::new(
                "the comparison on each response's net input minus its retina->cortex part (computed from the clamped image and the weights of the test's last update): what the lateral links bring",
                &o.feedforward_removed,
            ),
            feedforward_only: Control::new(
                "the comparison on the retina->cortex part alone (a fixed projection of the image: it discriminates whatever the cortex does)",
                &o.feedforward_only,
            ),
        },
        peak_over_half_definition: format!("tests at epoch-set {} (one per image) in which some cortex node's output exceeds 0.5", p.compare[1]),
        images,
        nearest: c.nearest.clone(),
        nn_margins: margins,
        nn_margin_min: min_margin,
        bubbles_per_response: o.bubbles_per_response,
        responses_with_active_node: active,
        responses: o.responses.iter().map(Vec::len).sum::<usize>(),
        untrained: Correlations {
            same_image_corr: o.untrained.same_image_corr,
            cross_image_corr: o.untrained.cross_image_corr,
            nn_accuracy: o.untrained.nn_accuracy,
        },
        final_weights: FinalWeights {
            mean: last[0],
            below_0_05: last[1],
            above_0_95: last[2],
        },
        criteria: Criteria {
            nn_accuracy_at_least_14: c.nn_accuracy >= 14,
            corr_gap_at_least_0_2: c.same_image_corr - c.cross_image_corr >= 0.2,
            shuffled_accuracy_at_most_8: o.shuffled_comparison.nn_accuracy <= 8,
            feedforward_removed_accuracy_at_least_12: o.feedforward_removed.nn_accuracy >= 12,
            peak_over_half_at_least_14: peak_over_half >= 14,
        },
        figures,
        data: None,
        failures: Default::default(),
    }
}
