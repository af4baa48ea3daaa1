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
//! activation pattern, `none` keeps it. Weights are never reset.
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

use super::{ExperimentError, ExperimentOptions};
use crate::engine::{self, Engine};
use crate::equations::sigmoid;
use crate::model::{self, Model};
use crate::network::Network;
use crate::render::density::{density_plot, DensityStyle, ValueRange, PANEL_BG, TEXT_COLOUR};
use crate::render::raster::{blit, canvas};
use crate::render::text::{draw_text, line_height, text_width};
use crate::render::weights::class_figure;
use crate::render::{heat_map, save_png, Colormap, HeatMap};
use crate::state::{AreaState, Stage, State};
use crate::world::{ArmState, Eye, Shape};
use image::RgbaImage;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::path::Path;

/// The experiment's model and protocol.
pub const CONFIG_JSON: &str = include_str!("../../assets/experiments/self_org.json");

/// `assets/experiments/self_org.json`: a protocol and an nsp model.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    pub protocol: Protocol,
    pub model: serde_json::Value,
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
    /// Activations uniform in [0, 1), outputs their sigmoid, other stages 0.
    Random,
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
    pub arm: ArmGeometry,
    pub view: View,
    /// Joint angles of each posture (radians, each relative to the previous
    /// segment); one image per posture.
    pub postures: Vec<Vec<f64>>,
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
    /// The retina->cortex part of `net_input` (see [`feedforward_input`]).
    pub feedforward: Vec<f32>,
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
/// with `weights` in CSR order and `pre` the source area's output.
pub fn feedforward_input(
    class: &crate::network::ClassNet,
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
            (class.scale as f64 * s) as f32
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
}

/// Indices the experiment needs from the grown network.
struct Parts {
    retina: usize,
    visual: usize,
    r2vc: usize,
}

fn parts(net: &Network) -> Result<Parts, ExperimentError> {
    let missing = |w: &str| ExperimentError::Failed(format!("self_org model has no {w}"));
    let retina = net.area_index("retina").ok_or_else(|| missing("retina"))?;
    let visual = net.area_index("visual").ok_or_else(|| missing("visual"))?;
    let r2vc = net
        .classes
        .iter()
        .position(|c| c.from == retina && c.to == visual && c.learn.is_some())
        .ok_or_else(|| missing("learning retina->visual class"))?;
    Ok(Parts {
        retina,
        visual,
        r2vc,
    })
}

/// The cortex area state a presentation starts from.
fn start_state(net: &Network, area: usize, how: Reset, rng: &mut ChaCha8Rng) -> Option<AreaState> {
    let a = &net.areas[area];
    let p = &a.neuron;
    match how {
        Reset::None => None,
        Reset::Rest => Some(AreaState::new(
            a.nodes(),
            sigmoid(0.0, p.theta_output, p.eps_output),
        )),
        Reset::Random => {
            let mut s = AreaState::new(a.nodes(), 0.0);
            for i in 0..a.nodes() {
                let act: f32 = rng.random();
                s.activation[i] = act;
                s.output[i] = sigmoid(act, p.theta_output, p.eps_output);
            }
            Some(s)
        }
    }
}

fn failed(e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::failed(e)
}

/// Replaces one area's state in the engine.
fn set_area(engine: &mut dyn Engine, area: usize, s: AreaState) -> Result<(), ExperimentError> {
    let mut state: State = engine.state().map_err(failed)?;
    state.areas[area] = s;
    engine.set_state(&state).map_err(failed)
}

/// Passes every image through the network from state `start` (see the
/// module documentation) and puts the engine back into the state it was
/// in. The feed-forward part of each response is computed from the
/// weights of the test's last neural update.
#[allow(clippy::too_many_arguments)]
fn test_from(
    engine: &mut dyn Engine,
    net: &Network,
    ix: &Parts,
    p: &Protocol,
    images: &[Vec<f32>],
    rng: &mut ChaCha8Rng,
    t: u64,
    start: &State,
) -> Result<Vec<Response>, ExperimentError> {
    let saved = engine.state().map_err(failed)?;
    let mut out = Vec::with_capacity(images.len());
    for img in images {
        let mut s = start.clone();
        if let Some(a) = start_state(net, ix.visual, p.test_start, rng) {
            s.areas[ix.visual] = a;
        }
        engine.set_state(&s).map_err(failed)?;
        engine.set_output(ix.retina, img).map_err(failed)?;
        let last = t + p.test_cycles.max(1) - 1;
        engine.run(t, last).map_err(failed)?;
        let w = engine.read_weights(ix.r2vc).map_err(failed)?;
        let pre = engine
            .read_stage(ix.retina, Stage::Output)
            .map_err(failed)?;
        engine.run(last, last + 1).map_err(failed)?;
        out.push(Response {
            net_input: engine
                .read_stage(ix.visual, Stage::NetInput)
                .map_err(failed)?,
            output: engine
                .read_stage(ix.visual, Stage::Output)
                .map_err(failed)?,
            feedforward: feedforward_input(&net.classes[ix.r2vc], &w, &pre),
        });
    }
    engine.set_state(&saved).map_err(failed)?;
    Ok(out)
}

/// [`test_from`] the engine's current state.
fn test_all(
    engine: &mut dyn Engine,
    net: &Network,
    ix: &Parts,
    p: &Protocol,
    images: &[Vec<f32>],
    rng: &mut ChaCha8Rng,
    t: u64,
) -> Result<Vec<Response>, ExperimentError> {
    let start = engine.state().map_err(failed)?;
    test_from(engine, net, ix, p, images, rng, t, &start)
}

/// Trains and tests (no figures). `backend` picks the engine.
pub fn simulate(cfg: &Config, backend: engine::Backend) -> Result<Outcome, ExperimentError> {
    let p = &cfg.protocol;
    if p.compare[0] == 0 || p.compare[0] >= p.compare[1] || p.compare[1] > p.epoch_sets {
        return Err(ExperimentError::Failed(format!(
            "compare {:?} must be two increasing epoch-sets within 1..={}",
            p.compare, p.epoch_sets
        )));
    }
    let model = Model::from_value(cfg.model.clone()).map_err(failed)?;
    let net = crate::growth::grow(&model).map_err(failed)?;
    let ix = parts(&net)?;
    let (rw, rh) = (net.areas[ix.retina].width, net.areas[ix.retina].height);
    let (vw, vh) = (net.areas[ix.visual].width, net.areas[ix.visual].height);
    let images = arm_images(p, rw, rh);
    let grown = net.classes[ix.r2vc].csr.weights.clone();
    let (mut engine, note) = engine::select(backend, net.clone()).map_err(failed)?;
    let mut rng = ChaCha8Rng::seed_from_u64(model.seed ^ 0x05e1_f0e6);
    // The shuffled control's permutations and its own random starts.
    let mut shuffle_rng = ChaCha8Rng::seed_from_u64(model.seed ^ 0x5bff_1ed0);
    let perm = row_permutations(&net.classes[ix.r2vc].csr, &mut shuffle_rng);
    let mut t = 0u64;
    let mut responses: [Vec<Response>; 2] = [Vec::new(), Vec::new()];
    let mut shuffled: [Vec<Response>; 2] = [Vec::new(), Vec::new()];
    let mut weights = [grown.clone(), Vec::new(), Vec::new()];
    let mut weight_trace = Vec::new();
    let mut untrained = [Vec::new(), Vec::new()];
    for set in untrained.iter_mut() {
        *set = test_all(engine.as_mut(), &net, &ix, p, &images, &mut rng, t)?;
    }
    for epoch in 1..=p.epoch_sets {
        for img in &images {
            if let Some(s) = start_state(&net, ix.visual, p.reset, &mut rng) {
                set_area(engine.as_mut(), ix.visual, s)?;
            }
            engine.set_output(ix.retina, img).map_err(failed)?;
            engine.run(t, t + p.present_cycles).map_err(failed)?;
            t += p.present_cycles;
        }
        let w = engine.read_weights(ix.r2vc).map_err(failed)?;
        let n = w.len().max(1) as f64;
        weight_trace.push([
            w.iter().map(|&x| x as f64).sum::<f64>() / n,
            w.iter().filter(|&&x| x < 0.05).count() as f64 / n,
            w.iter().filter(|&&x| x > 0.95).count() as f64 / n,
        ]);
        if let Some(k) = p.compare.iter().position(|&e| e == epoch) {
            responses[k] = test_all(engine.as_mut(), &net, &ix, p, &images, &mut rng, t)?;
            let mut start = engine.state().map_err(failed)?;
            start.weights[ix.r2vc] = permute_rows(&net.classes[ix.r2vc].csr, &w, &perm);
            shuffled[k] = test_from(
                engine.as_mut(),
                &net,
                &ix,
                p,
                &images,
                &mut shuffle_rng,
                t,
                &start,
            )?;
            weights[k + 1] = w;
        }
    }
    let net_of =
        |r: &[Response]| -> Vec<Vec<f32>> { r.iter().map(|r| r.net_input.clone()).collect() };
    let comparison = compare_responses(&net_of(&responses[0]), &net_of(&responses[1]));
    let shuffled_comparison = compare_responses(&net_of(&shuffled[0]), &net_of(&shuffled[1]));
    let lat =
        |r: &[Response]| -> Vec<Vec<f32>> { r.iter().map(Response::without_feedforward).collect() };
    let feedforward_removed = compare_responses(&lat(&responses[0]), &lat(&responses[1]));
    let ff =
        |r: &[Response]| -> Vec<Vec<f32>> { r.iter().map(|r| r.feedforward.clone()).collect() };
    let feedforward_only = compare_responses(&ff(&responses[0]), &ff(&responses[1]));
    let untrained = compare_responses(&net_of(&untrained[0]), &net_of(&untrained[1]));
    let all: Vec<&Response> = responses.iter().flatten().collect();
    let bubbles_per_response = all
        .iter()
        .map(|r| count_bubbles(&r.output, vw, vh) as f64)
        .sum::<f64>()
        / all.len().max(1) as f64;
    Ok(Outcome {
        images,
        responses,
        shuffled,
        weights,
        comparison,
        shuffled_comparison,
        feedforward_removed,
        feedforward_only,
        untrained,
        bubbles_per_response,
        weight_trace,
        engine: note,
        cycles: t,
    })
}

/// Labelled density plots in a grid: `cells[r][c] = (label, values)`.
pub(crate) fn panel_grid(
    title: &str,
    cells: &[Vec<(String, Vec<f32>)>],
    width: usize,
    height: usize,
    range: Option<(f32, f32)>,
    cell_px: u32,
) -> RgbaImage {
    let style = |label: &str| DensityStyle {
        shape: model::NodeShape::Square,
        colormap: Colormap::Grey,
        range: match range {
            Some((lo, hi)) => ValueRange::Fixed(lo, hi),
            None => ValueRange::PerFrame,
        },
        label: Some(label.to_string()),
        cell: Some(cell_px),
    };
    let plots: Vec<Vec<RgbaImage>> = cells
        .iter()
        .map(|row| {
            row.iter()
                .map(|(l, v)| density_plot(v, width, height, &style(l)))
                .collect()
        })
        .collect();
    let pw = plots.iter().flatten().map(|p| p.width()).max().unwrap_or(1);
    let ph = plots
        .iter()
        .flatten()
        .map(|p| p.height())
        .max()
        .unwrap_or(1);
    let cols = cells.iter().map(|r| r.len()).max().unwrap_or(1) as u32;
    let gap = 4;
    let head = line_height(14.0) + 8;
    let w = (cols * (pw + gap) + gap).max(text_width(title, 14.0) + 2 * gap);
    let h = head + cells.len() as u32 * (ph + gap) + gap;
    let mut img = canvas(w, h, [200, 202, 208]);
    draw_text(&mut img, gap as i32, 4, 14.0, TEXT_COLOUR, title);
    for (r, row) in plots.iter().enumerate() {
        for (c, p) in row.iter().enumerate() {
            blit(
                &mut img,
                p,
                gap + c as u32 * (pw + gap),
                head + r as u32 * (ph + gap),
            );
        }
    }
    let _ = PANEL_BG;
    img
}

fn write_figures(out: &Path, cfg: &Config, o: &Outcome) -> Result<Vec<String>, ExperimentError> {
    let model = Model::from_value(cfg.model.clone()).map_err(failed)?;
    let net = crate::growth::grow(&model).map_err(failed)?;
    let ix = parts(&net)?;
    let (rw, rh) = (net.areas[ix.retina].width, net.areas[ix.retina].height);
    let (vw, vh) = (net.areas[ix.visual].width, net.areas[ix.visual].height);
    let p = &cfg.protocol;
    let mut files = Vec::new();
    let mut save = |img: &RgbaImage, name: &str| -> Result<(), ExperimentError> {
        save_png(img, &out.join(name)).map_err(failed)?;
        files.push(name.to_string());
        Ok(())
    };
    // Figure 42: the sixteen retinal images.
    let cols = 8usize;
    let cells: Vec<Vec<(String, Vec<f32>)>> = o
        .images
        .chunks(cols)
        .enumerate()
        .map(|(r, ch)| {
            ch.iter()
                .enumerate()
                .map(|(c, v)| (format!("image {}", r * cols + c), v.clone()))
                .collect()
        })
        .collect();
    save(
        &panel_grid(
            "self_org: the retinal images of the arm postures (Figure 42)",
            &cells,
            rw,
            rh,
            Some((0.0, 1.0)),
            10,
        ),
        "self_org_retina.png",
    )?;
    // Figure 44: link maps.
    let tags = [
        ("initial", "grown".to_string()),
        ("e1", format!("epoch-set {}", p.compare[0])),
        ("e2", format!("epoch-set {}", p.compare[1])),
    ];
    for (k, (tag, what)) in tags.iter().enumerate() {
        let img = class_figure(
            &net,
            ix.r2vc,
            Some(&o.weights[k]),
            &format!("r2vc.exc {what}"),
        );
        let name = match *tag {
            "initial" => "self_org_links_initial.png".to_string(),
            "e1" => format!("self_org_links_e{}.png", p.compare[0]),
            _ => format!("self_org_links_e{}.png", p.compare[1]),
        };
        save(&img, &name)?;
    }
    // The learned map of the last epoch-set restricted to the retina cells
    // some image covers (the others keep their random initial weights and
    // hide the learned structure).
    let theta_pre = net.classes[ix.r2vc]
        .learn
        .as_ref()
        .map_or(0.0, |l| l.theta_pre);
    let used: Vec<bool> = (0..rw * rh)
        .map(|j| o.images.iter().any(|im| im[j] > theta_pre))
        .collect();
    let csr = &net.classes[ix.r2vc].csr;
    let masked: Vec<f32> = o.weights[2]
        .iter()
        .zip(&csr.col_idx)
        .map(|(&w, &c)| if used[c as usize] { w } else { 0.0 })
        .collect();
    let img = class_figure(
        &net,
        ix.r2vc,
        Some(&masked),
        &format!(
            "r2vc.exc epoch-set {}, cells no image drives above theta_pre blanked",
            p.compare[1]
        ),
    );
    save(
        &img,
        &format!("self_org_links_e{}_covered.png", p.compare[1]),
    )?;
    // Figure 45: net-input responses of every image at both epoch-sets.
    let all = o
        .responses
        .iter()
        .flatten()
        .flat_map(|r| r.net_input.iter());
    let (lo, hi) = all.fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &v| {
        (l.min(v), h.max(v))
    });
    let mut cells = Vec::new();
    for block in 0..o.images.len().div_ceil(cols) {
        for (k, e) in p.compare.iter().enumerate() {
            cells.push(
                (block * cols..((block + 1) * cols).min(o.images.len()))
                    .map(|i| (format!("img {i} e{e}"), o.responses[k][i].net_input.clone()))
                    .collect(),
            );
        }
    }
    save(
        &panel_grid(
            &format!(
                "self_org: net-input responses at epoch-sets {} and {} (Figure 45)",
                p.compare[0], p.compare[1]
            ),
            &cells,
            vw,
            vh,
            Some((lo, hi)),
            6,
        ),
        "self_org_responses.png",
    )?;
    // Outputs of the same tests (the bubbles that were counted).
    let mut cells = Vec::new();
    for block in 0..o.images.len().div_ceil(cols) {
        for (k, e) in p.compare.iter().enumerate() {
            cells.push(
                (block * cols..((block + 1) * cols).min(o.images.len()))
                    .map(|i| (format!("img {i} e{e}"), o.responses[k][i].output.clone()))
                    .collect(),
            );
        }
    }
    save(
        &panel_grid(
            "self_org: cortex output at the end of each test",
            &cells,
            vw,
            vh,
            Some((0.0, 1.0)),
            6,
        ),
        "self_org_outputs.png",
    )?;
    // The correlation matrix behind nn_accuracy.
    let n = o.comparison.matrix.len();
    let values: Vec<f32> = o
        .comparison
        .matrix
        .iter()
        .flatten()
        .map(|&r| r as f32)
        .collect();
    let title = format!(
        "corr(epoch-set {} response i, epoch-set {} response j)",
        p.compare[1], p.compare[0]
    );
    let path = out.join("self_org_correlation.png");
    heat_map(
        &path,
        &HeatMap {
            title: &title,
            x_label: "j (earlier epoch-set)",
            y_label: "i (later epoch-set)",
            value_label: "r",
            values: &values,
            cols: n,
            rows: n,
            x_range: (-0.5, n as f64 - 0.5),
            y_range: (-0.5, n as f64 - 0.5),
            colormap: Colormap::Viridis,
            range: Some((-1.0, 1.0)),
        },
    )
    .map_err(failed)?;
    files.push("self_org_correlation.png".into());
    Ok(files)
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
];

/// How many of the responses have a peak output above 0.5.
pub fn peak_over_half_of(responses: &[Response]) -> usize {
    responses.iter().filter(|r| r.peak_output() > 0.5).count()
}

fn peak_over_half(responses: &[Response]) -> usize {
    peak_over_half_of(responses)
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
    let mut cfg = Config::builtin();
    if let Some(s) = opts.seed {
        cfg.model["seed"] = json!(s);
    }
    run_with(opts, &cfg)
}

/// Runs the experiment with a given configuration (the shipped one is
/// [`Config::builtin`]); `quick` changes nothing here, the whole run takes
/// a few seconds.
pub fn run_with(
    opts: &ExperimentOptions,
    cfg: &Config,
) -> Result<serde_json::Value, ExperimentError> {
    let o = simulate(cfg, opts.backend)?;
    let files = write_figures(&opts.out, cfg, &o)?;
    let c = &o.comparison;
    let p = &cfg.protocol;
    let last = o.weight_trace.last().copied().unwrap_or_default();
    // How far each image's own response stands above its nearest rival.
    let margins: Vec<f64> = c
        .matrix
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
        .collect();
    let min_margin = margins.iter().copied().fold(f64::INFINITY, f64::min);
    // Tests in which some cortex node's output passed 0.5.
    let active = o
        .responses
        .iter()
        .flatten()
        .filter(|r| r.output.iter().any(|&v| v > 0.5))
        .count();
    let peak_over_half = peak_over_half(&o.responses[1]);
    let images = o.images.len();
    let frac = |n: usize| n as f64 / images.max(1) as f64;
    Ok(json!({
        "experiment": "self_org",
        "thesis": "Section 5.3.2, Figures 42-45",
        "engine": o.engine,
        "protocol": p,
        "cycles": o.cycles,
        "compare_epoch_sets": p.compare,
        "same_image_corr": c.same_image_corr,
        "cross_image_corr": c.cross_image_corr,
        "corr_gap": c.same_image_corr - c.cross_image_corr,
        "nn_accuracy": c.nn_accuracy,
        "shuffled_accuracy": o.shuffled_comparison.nn_accuracy,
        "feedforward_removed_accuracy": o.feedforward_removed.nn_accuracy,
        "peak_over_half": peak_over_half,
        "untrained_accuracy": o.untrained.nn_accuracy,
        "feedforward_only_accuracy": o.feedforward_only.nn_accuracy,
        "nn_accuracy_fraction": frac(c.nn_accuracy),
        "shuffled_accuracy_fraction": frac(o.shuffled_comparison.nn_accuracy),
        "feedforward_removed_accuracy_fraction": frac(o.feedforward_removed.nn_accuracy),
        "peak_over_half_fraction": frac(peak_over_half),
        "peak_over_half_first": peak_over_half_of(&o.responses[0]),
        "mean_peak_output": mean_peak(&o.responses[1]),
        "controls": {
            "shuffled": {
                "what": "the trained retina->cortex weights of both compared epoch-sets permuted within each cortex node's row (one permutation per row, the same at both epoch-sets), then the same tests",
                "nn_accuracy": o.shuffled_comparison.nn_accuracy,
                "same_image_corr": o.shuffled_comparison.same_image_corr,
                "cross_image_corr": o.shuffled_comparison.cross_image_corr,
                "peak_over_half": peak_over_half_of(&o.shuffled[1]),
            },
            "feedforward_removed": {
                "what": "the comparison on each response's net input minus its retina->cortex part (computed from the clamped image and the weights of the test's last update): what the lateral links bring",
                "nn_accuracy": o.feedforward_removed.nn_accuracy,
                "same_image_corr": o.feedforward_removed.same_image_corr,
                "cross_image_corr": o.feedforward_removed.cross_image_corr,
            },
            "feedforward_only": {
                "what": "the comparison on the retina->cortex part alone (a fixed projection of the image: it discriminates whatever the cortex does)",
                "nn_accuracy": o.feedforward_only.nn_accuracy,
                "same_image_corr": o.feedforward_only.same_image_corr,
                "cross_image_corr": o.feedforward_only.cross_image_corr,
            },
        },
        "peak_over_half_definition": format!("tests at epoch-set {} (one per image) in which some cortex node's output exceeds 0.5", p.compare[1]),
        "images": o.images.len(),
        "nearest": c.nearest,
        "nn_margins": margins,
        "nn_margin_min": min_margin,
        "bubbles_per_response": o.bubbles_per_response,
        "responses_with_active_node": active,
        "responses": o.responses.iter().map(Vec::len).sum::<usize>(),
        "untrained": {
            "same_image_corr": o.untrained.same_image_corr,
            "cross_image_corr": o.untrained.cross_image_corr,
            "nn_accuracy": o.untrained.nn_accuracy,
        },
        "final_weights": {"mean": last[0], "below_0.05": last[1], "above_0.95": last[2]},
        "criteria": {
            "nn_accuracy_at_least_14": c.nn_accuracy >= 14,
            "corr_gap_at_least_0.2": c.same_image_corr - c.cross_image_corr >= 0.2,
            "shuffled_accuracy_at_most_8": o.shuffled_comparison.nn_accuracy <= 8,
            "feedforward_removed_accuracy_at_least_12": o.feedforward_removed.nn_accuracy >= 12,
            "peak_over_half_at_least_14": peak_over_half >= 14,
        },
        "figures": files,
    }))
}
