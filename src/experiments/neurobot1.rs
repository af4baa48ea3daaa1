//! The `neurobot1` experiment (thesis Section 2.5.1, Figures 13-15): the
//! Kohonen self-organising map of Neurobot I, learning the 4-D input of a
//! two-joint arm: the end effector's Cartesian position (x, y), as a camera
//! sees it, and the two joint angles. The configuration is
//! `assets/experiments/neurobot1.json`.
//!
//! Data. `samples` postures drawn uniformly in joint space within the joint
//! limits (seeded ChaCha8); x and y by the forward kinematics of Figure 14:
//! `x = L1 cos t1 + L2 cos(t1 + t2)`, `y = L1 sin t1 + L2 sin(t1 + t2)`.
//! Every dimension is normalised to [0, 1] by the sample's own minimum and
//! maximum; the map learns, and is measured on, the normalised data.
//!
//! The map (the Kohonen abstraction; deterministic for a seed). A
//! `width x height` lattice of 4-D weight vectors, initialised to randomly
//! chosen samples. Each of `iterations` steps draws a sample x at random,
//! finds the best-matching unit c (smallest Euclidean distance) and moves
//! every node k by `w_k += lr(t) h_ck(t) (x - w_k)` with the Gaussian
//! neighbourhood `h_ck = exp(-|r_c - r_k|^2 / (2 sigma(t)^2))` over lattice
//! positions r. Both `lr` and `sigma` decay exponentially from their first
//! to their second value: `v(t) = v0 (v1 / v0)^(t / T)`.
//!
//! Measures (the standard definitions, as MiniSom computes them):
//! * quantization error: the mean Euclidean distance from each sample to
//!   its best-matching unit's weight vector;
//! * topographic error: the fraction of samples whose best and second-best
//!   matching units are not lattice neighbours, where neighbours are the 8
//!   nodes around a node (Chebyshev distance 1, MiniSom's rectangular rule
//!   "distance > 1.42"); `topographic_error_4` counts only the 4 nodes that
//!   share an edge.
//! * the fold: each lattice cell (four neighbouring nodes) has an
//!   orientation, the sign of its signed area, in image space (x, y) and in
//!   configuration space (t1, t2). `flipped` is the fraction of cells whose
//!   orientation differs from the majority's. In configuration space the
//!   map has no fold (flipped near 0); in image space the cells with
//!   t2 < 0 (elbow one way) lie mirrored over those with t2 > 0, so about
//!   half are flipped: the fold along t2 = 0, where two postures reach the
//!   same point (the degeneracy of Figure 15).

use super::{ExperimentError, ExperimentOptions};
use crate::record::npy;
use crate::render::plot::line_plot;
use crate::render::text::FONT_BYTES;
use image::RgbaImage;
use plotters::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

mod report;
pub use report::{Criteria, Files, Report, Spread, TrainingStreams};

/// The experiment's configuration.
pub const CONFIG_JSON: &str = include_str!("../../assets/experiments/neurobot1.json");

/// The two-joint arm of Figure 14.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Arm2 {
    pub lengths: [f64; 2],
    /// `[lo, hi]` of each joint angle (radians).
    pub limits: [[f64; 2]; 2],
}

/// `assets/experiments/neurobot1.json`.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    pub arm: Arm2,
    pub samples: usize,
    pub seed: u64,
    /// `[width, height]` of the lattice.
    pub map: [usize; 2],
    pub iterations: usize,
    /// Iterations with `--quick`.
    pub quick_iterations: usize,
    /// `[first, last]` learning rate.
    pub learning_rate: [f64; 2],
    /// `[first, last]` neighbourhood width (lattice units).
    pub sigma: [f64; 2],
    /// Weight initialisation: `random_samples` (MiniSom's
    /// `random_weights_init`).
    pub init: String,
}

impl Config {
    pub fn builtin() -> Config {
        serde_json::from_str(CONFIG_JSON).expect("assets/experiments/neurobot1.json parses")
    }
}

/// Input dimensions: end effector x, y, joint angles t1, t2.
pub const DIM: usize = 4;

/// The forward kinematics of Figure 14.
pub fn forward(arm: &Arm2, t1: f64, t2: f64) -> [f64; 2] {
    let [l1, l2] = arm.lengths;
    [
        l1 * t1.cos() + l2 * (t1 + t2).cos(),
        l1 * t1.sin() + l2 * (t1 + t2).sin(),
    ]
}

/// Samples: raw `[x, y, t1, t2]` rows and the per-dimension `[min, max]`.
pub struct Data {
    pub raw: Vec<[f64; DIM]>,
    pub norm: Vec<[f64; DIM]>,
    pub ranges: [[f64; 2]; DIM],
}

impl Data {
    /// Undoes the normalisation of one vector.
    pub fn denorm(&self, v: &[f64; DIM]) -> [f64; DIM] {
        let mut out = [0.0; DIM];
        for d in 0..DIM {
            let [lo, hi] = self.ranges[d];
            out[d] = lo + v[d] * (hi - lo);
        }
        out
    }
}

/// Draws the samples (uniform in joint space) and normalises them.
pub fn sample(cfg: &Config) -> Data {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    let [[a0, a1], [b0, b1]] = cfg.arm.limits;
    let raw: Vec<[f64; DIM]> = (0..cfg.samples)
        .map(|_| {
            let t1 = a0 + (a1 - a0) * rng.random::<f64>();
            let t2 = b0 + (b1 - b0) * rng.random::<f64>();
            let [x, y] = forward(&cfg.arm, t1, t2);
            [x, y, t1, t2]
        })
        .collect();
    let mut ranges = [[f64::INFINITY, f64::NEG_INFINITY]; DIM];
    for r in &raw {
        for d in 0..DIM {
            ranges[d][0] = ranges[d][0].min(r[d]);
            ranges[d][1] = ranges[d][1].max(r[d]);
        }
    }
    let norm = raw
        .iter()
        .map(|r| {
            let mut v = [0.0; DIM];
            for d in 0..DIM {
                let [lo, hi] = ranges[d];
                v[d] = if hi > lo {
                    (r[d] - lo) / (hi - lo)
                } else {
                    0.0
                };
            }
            v
        })
        .collect();
    Data { raw, norm, ranges }
}

/// A rectangular self-organising map; node `k` sits at lattice position
/// `(k % width, k / width)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Som {
    pub width: usize,
    pub height: usize,
    pub weights: Vec<[f64; DIM]>,
}

fn dist2(a: &[f64; DIM], b: &[f64; DIM]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

impl Som {
    /// Every node a randomly chosen sample.
    pub fn random_samples(
        width: usize,
        height: usize,
        data: &[[f64; DIM]],
        rng: &mut ChaCha8Rng,
    ) -> Som {
        let weights = (0..width * height)
            .map(|_| data[rng.random_range(0..data.len())])
            .collect();
        Som {
            width,
            height,
            weights,
        }
    }

    /// The best and second-best matching units of `x`.
    pub fn best_two(&self, x: &[f64; DIM]) -> (usize, usize) {
        let (mut b, mut bd) = (0, f64::INFINITY);
        let (mut s, mut sd) = (0, f64::INFINITY);
        for (k, w) in self.weights.iter().enumerate() {
            let d = dist2(w, x);
            if d < bd {
                s = b;
                sd = bd;
                b = k;
                bd = d;
            } else if d < sd {
                s = k;
                sd = d;
            }
        }
        (b, s)
    }

    /// The best-matching unit of `x`.
    pub fn bmu(&self, x: &[f64; DIM]) -> usize {
        self.best_two(x).0
    }

    /// One learning step towards `x`.
    pub fn update(&mut self, x: &[f64; DIM], lr: f64, sigma: f64) {
        let c = self.bmu(x);
        let (cx, cy) = ((c % self.width) as f64, (c / self.width) as f64);
        let two_s2 = 2.0 * sigma * sigma;
        for (k, w) in self.weights.iter_mut().enumerate() {
            let (kx, ky) = ((k % self.width) as f64, (k / self.width) as f64);
            let d2 = (kx - cx).powi(2) + (ky - cy).powi(2);
            let h = lr * (-d2 / two_s2).exp();
            if h < 1e-12 {
                continue;
            }
            for d in 0..DIM {
                w[d] += h * (x[d] - w[d]);
            }
        }
    }
}

/// `v0 (v1 / v0)^frac`.
pub fn exp_decay(v: [f64; 2], frac: f64) -> f64 {
    v[0] * (v[1] / v[0]).powf(frac)
}

/// Trains a map; returns it and the quantization error at 21 points of
/// training (iteration, error).
pub fn train(cfg: &Config, data: &[[f64; DIM]], iterations: usize) -> (Som, Vec<(f64, f64)>) {
    train_seeded(cfg, data, iterations, 0)
}

/// [`train`] with another stream of random numbers (initialisation and
/// sample order) for `stream != 0`, on the same data.
pub fn train_seeded(
    cfg: &Config,
    data: &[[f64; DIM]],
    iterations: usize,
    stream: u64,
) -> (Som, Vec<(f64, f64)>) {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x0050_4d5f_736f_6d31);
    rng.set_stream(stream);
    let mut som = Som::random_samples(cfg.map[0], cfg.map[1], data, &mut rng);
    let mut curve = vec![(0.0, quantization_error(&som, data))];
    let checkpoints = 20;
    for t in 0..iterations {
        let frac = t as f64 / iterations as f64;
        let x = data[rng.random_range(0..data.len())];
        som.update(
            &x,
            exp_decay(cfg.learning_rate, frac),
            exp_decay(cfg.sigma, frac),
        );
        if (t + 1) % (iterations / checkpoints).max(1) == 0 {
            curve.push(((t + 1) as f64, quantization_error(&som, data)));
        }
    }
    (som, curve)
}

/// Mean distance from each sample to its best-matching unit.
pub fn quantization_error(som: &Som, data: &[[f64; DIM]]) -> f64 {
    if data.is_empty() {
        return 0.0;
    }
    data.iter()
        .map(|x| dist2(&som.weights[som.bmu(x)], x).sqrt())
        .sum::<f64>()
        / data.len() as f64
}

/// Fraction of samples whose two best-matching units are not neighbours:
/// with `diagonal`, the 8 surrounding nodes count as neighbours (MiniSom's
/// rule), without it only the 4 that share an edge.
pub fn topographic_error(som: &Som, data: &[[f64; DIM]], diagonal: bool) -> f64 {
    if data.is_empty() || som.weights.len() < 2 {
        return 0.0;
    }
    let w = som.width;
    let errors = data
        .iter()
        .filter(|x| {
            let (a, b) = som.best_two(x);
            let dx = (a % w).abs_diff(b % w);
            let dy = (a / w).abs_diff(b / w);
            if diagonal {
                dx.max(dy) > 1
            } else {
                dx + dy > 1
            }
        })
        .count();
    errors as f64 / data.len() as f64
}

/// Signed area of each lattice cell (nodes `(i, j)`, `(i+1, j)`,
/// `(i+1, j+1)`, `(i, j+1)`) in the plane of dimensions `dims`, row-major
/// `[(height - 1), (width - 1)]`.
pub fn cell_orientations(som: &Som, dims: [usize; 2]) -> Vec<f64> {
    let (w, h) = (som.width, som.height);
    let p = |i: usize, j: usize| {
        let v = &som.weights[j * w + i];
        (v[dims[0]], v[dims[1]])
    };
    let mut out = Vec::with_capacity(w.saturating_sub(1) * h.saturating_sub(1));
    for j in 0..h.saturating_sub(1) {
        for i in 0..w.saturating_sub(1) {
            let q = [p(i, j), p(i + 1, j), p(i + 1, j + 1), p(i, j + 1)];
            let mut a = 0.0;
            for k in 0..4 {
                let (x0, y0) = q[k];
                let (x1, y1) = q[(k + 1) % 4];
                a += x0 * y1 - x1 * y0;
            }
            out.push(0.5 * a);
        }
    }
    out
}

/// Fraction of cells whose orientation differs from the majority's.
pub fn flipped_fraction(areas: &[f64]) -> f64 {
    if areas.is_empty() {
        return 0.0;
    }
    let pos = areas.iter().filter(|&&a| a > 0.0).count();
    let neg = areas.iter().filter(|&&a| a < 0.0).count();
    pos.min(neg) as f64 / areas.len() as f64
}

fn failed(e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::failed(e)
}

fn plot_err(e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::Failed(format!("plot: {e}"))
}

/// The lattice drawn in one plane: the samples as grey dots, each cell
/// filled by its orientation (red one way, blue the other), the lattice
/// lines on top.
#[allow(clippy::too_many_arguments)]
fn mesh_figure(
    path: &Path,
    title: &str,
    labels: [&str; 2],
    som_pts: &[(f64, f64)],
    width: usize,
    height: usize,
    orient: &[f64],
    samples: &[(f64, f64)],
) -> Result<(), ExperimentError> {
    let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT_BYTES);
    let size = (720u32, 720u32);
    let mut buf = vec![255u8; (size.0 * size.1 * 3) as usize];
    let all = som_pts.iter().chain(samples);
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, y) in all {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let (px, py) = (0.04 * (x1 - x0).max(1e-9), 0.04 * (y1 - y0).max(1e-9));
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(56)
            .build_cartesian_2d(x0 - px..x1 + px, y0 - py..y1 + py)
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc(labels[0])
            .y_desc(labels[1])
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .light_line_style(RGBColor(240, 240, 240))
            .draw()
            .map_err(plot_err)?;
        chart
            .draw_series(
                samples
                    .iter()
                    .map(|&p| Circle::new(p, 1, RGBColor(170, 170, 170).filled())),
            )
            .map_err(plot_err)?;
        let red = RGBColor(230, 90, 70);
        let blue = RGBColor(60, 110, 220);
        let mut cells = Vec::new();
        for j in 0..height.saturating_sub(1) {
            for i in 0..width.saturating_sub(1) {
                let a = orient[j * (width - 1) + i];
                let q = vec![
                    som_pts[j * width + i],
                    som_pts[j * width + i + 1],
                    som_pts[(j + 1) * width + i + 1],
                    som_pts[(j + 1) * width + i],
                ];
                let c = if a >= 0.0 { red } else { blue };
                cells.push(Polygon::new(q, c.mix(0.35).filled()));
            }
        }
        chart.draw_series(cells).map_err(plot_err)?;
        let line = RGBColor(30, 30, 30).stroke_width(1);
        for j in 0..height {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    (0..width)
                        .map(|i| som_pts[j * width + i])
                        .collect::<Vec<_>>(),
                    line,
                )))
                .map_err(plot_err)?;
        }
        for i in 0..width {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    (0..height)
                        .map(|j| som_pts[j * width + i])
                        .collect::<Vec<_>>(),
                    line,
                )))
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    let mut rgba = Vec::with_capacity(buf.len() / 3 * 4);
    for p in buf.chunks_exact(3) {
        rgba.extend_from_slice(&[p[0], p[1], p[2], 255]);
    }
    let img = RgbaImage::from_raw(size.0, size.1, rgba).expect("buffer size");
    crate::render::save_png(&img, path).map_err(failed)
}

/// The MiniSom comparison script written next to the data. It is run by
/// hand (`python3 DIR/minisom_compare.py`); no test depends on Python.
fn minisom_script(cfg: &Config, iterations: usize) -> String {
    format!(
        r#"# MiniSom on the data of `nsp experiment neurobot1` (same map, same
# normalised samples, same initialisation rule, same number of steps).
# Run: pip install minisom numpy && python3 minisom_compare.py
import json, os, math
import numpy as np
import minisom
from minisom import MiniSom

here = os.path.dirname(os.path.abspath(__file__))
data = np.load(os.path.join(here, "data.npy")).astype(float)
W, H, T, SEED = {w}, {h}, {t}, {seed}
LR, SIGMA = ({lr0}, {lr1}), ({s0}, {s1})

def ours_lr(lr, t, T):
    return LR[0] * (LR[1] / LR[0]) ** (t / T)

def ours_sigma(s, t, T):
    return SIGMA[0] * (SIGMA[1] / SIGMA[0]) ** (t / T)

variants = {{
    "default (asymptotic decay of both)": dict(),
    "linear_decay_to_zero / linear_decay_to_one": dict(
        decay_function="linear_decay_to_zero", sigma_decay_function="linear_decay_to_one"),
    "inverse_decay_to_zero / inverse_decay_to_one": dict(
        decay_function="inverse_decay_to_zero", sigma_decay_function="inverse_decay_to_one"),
    "nsp's exponential schedule": "ours",
}}
results = {{}}
for name, kw in variants.items():
    qe, te = [], []
    for seed in range(SEED, SEED + 5):
        if kw == "ours":
            som = MiniSom(W, H, data.shape[1], sigma=SIGMA[0], learning_rate=LR[0],
                          decay_function=ours_lr, random_seed=seed)
            som._sigma_decay_function = ours_sigma
        else:
            som = MiniSom(W, H, data.shape[1], sigma=SIGMA[0], learning_rate=LR[0],
                          random_seed=seed, **kw)
        som.random_weights_init(data)
        som.train(data, T, random_order=True)
        qe.append(float(som.quantization_error(data)))
        te.append(float(som.topographic_error(data)))
    results[name] = dict(quantization_error=qe, topographic_error=te,
                         qe_mean=float(np.mean(qe)), qe_sd=float(np.std(qe)),
                         te_mean=float(np.mean(te)))
    print(f"{{name:45s}} QE {{np.mean(qe):.4f}} +- {{np.std(qe):.4f}} (seed {{SEED}}: {{qe[0]:.4f}})  TE {{np.mean(te):.4f}}")
from importlib.metadata import version
out = dict(minisom_version=version("minisom"),
           map=[W, H], iterations=T, samples=len(data), results=results)
with open(os.path.join(here, "minisom.json"), "w") as f:
    json.dump(out, f, indent=2)
print("wrote", os.path.join(here, "minisom.json"))
"#,
        w = cfg.map[0],
        h = cfg.map[1],
        t = iterations,
        seed = cfg.seed,
        lr0 = cfg.learning_rate[0],
        lr1 = cfg.learning_rate[1],
        s0 = cfg.sigma[0],
        s1 = cfg.sigma[1],
    )
}

/// The report keys averaged over seeds (see [`super::run`]).
pub const MARKS: &[&str] = &[
    "quantization_error",
    "topographic_error",
    "topographic_error_4",
    "config_space_flipped_cells",
    "image_space_flipped_cells",
];

pub fn run(opts: &ExperimentOptions) -> Result<serde_json::Value, ExperimentError> {
    super::to_report(report(opts)?)
}

/// One seed's run of the shipped configuration, as its typed report.
pub fn report(opts: &ExperimentOptions) -> Result<Report, ExperimentError> {
    let mut cfg = Config::builtin();
    cfg.seed = opts.seed_or(cfg.seed);
    report_with(opts, &cfg)
}

/// Runs the experiment with a given configuration.
pub fn run_with(
    opts: &ExperimentOptions,
    cfg: &Config,
) -> Result<serde_json::Value, ExperimentError> {
    super::to_report(report_with(opts, cfg)?)
}

/// Values with their mean and population standard deviation.
fn spread(v: &[f64]) -> Spread {
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let sd = (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64).sqrt();
    Spread {
        values: v.to_vec(),
        mean: m,
        sd,
    }
}

/// [`run_with`], as its typed report.
pub fn report_with(opts: &ExperimentOptions, cfg: &Config) -> Result<Report, ExperimentError> {
    if cfg.init != "random_samples" {
        return Err(ExperimentError::Failed(format!(
            "neurobot1: unknown init \"{}\" (random_samples)",
            cfg.init
        )));
    }
    if cfg.samples == 0 || cfg.map[0] < 2 || cfg.map[1] < 2 {
        return Err(ExperimentError::Failed(
            "neurobot1: needs samples and a map of at least 2x2".into(),
        ));
    }
    let iterations = if opts.quick {
        cfg.quick_iterations
    } else {
        cfg.iterations
    };
    let data = sample(cfg);
    let (som, curve) = train(cfg, &data.norm, iterations);
    let qe = quantization_error(&som, &data.norm);
    let te = topographic_error(&som, &data.norm, true);
    let te4 = topographic_error(&som, &data.norm, false);
    // The same training from four other random streams (initialisation
    // and sample order), on the same data: the spread of the errors.
    let mut qes = vec![qe];
    let mut tes = vec![te];
    for stream in 1..=4 {
        let (m, _) = train_seeded(cfg, &data.norm, iterations, stream);
        qes.push(quantization_error(&m, &data.norm));
        tes.push(topographic_error(&m, &data.norm, true));
    }
    let real: Vec<[f64; DIM]> = som.weights.iter().map(|w| data.denorm(w)).collect();
    let real_som = Som {
        weights: real.clone(),
        ..som.clone()
    };
    let image_orient = cell_orientations(&real_som, [0, 1]);
    let config_orient = cell_orientations(&real_som, [2, 3]);
    write_files(&opts.out, cfg, iterations, &data, &som)?;
    let orient = [&image_orient[..], &config_orient[..]];
    let figures = figures(&opts.out, cfg, &data, &real, orient, &curve)?;
    Ok(Report {
        experiment: "neurobot1",
        thesis: "Section 2.5.1, Figures 13-15",
        config: cfg.clone(),
        iterations,
        quantization_error: qe,
        topographic_error: te,
        topographic_error_4: te4,
        training_streams: TrainingStreams {
            quantization_error: spread(&qes),
            topographic_error: spread(&tes),
        },
        image_space_flipped_cells: flipped_fraction(&image_orient),
        config_space_flipped_cells: flipped_fraction(&config_orient),
        normalisation_ranges: data.ranges,
        learning_curve: curve,
        criteria: Criteria {
            topographic_error_at_most_0_05: te <= 0.05,
        },
        files: Files {
            data: "data.npy",
            data_raw: "data_raw.npy",
            weights: "som_weights.npy",
            minisom_script: "minisom_compare.py",
        },
        figures,
    })
}

/// The data for MiniSom, and ours.
fn write_files(
    out: &Path,
    cfg: &Config,
    iterations: usize,
    data: &Data,
    som: &Som,
) -> Result<(), ExperimentError> {
    let flat: Vec<f32> = data.norm.iter().flatten().map(|&v| v as f32).collect();
    npy::write_f32(&out.join("data.npy"), &[data.norm.len(), DIM], &flat).map_err(failed)?;
    let raw: Vec<f32> = data.raw.iter().flatten().map(|&v| v as f32).collect();
    npy::write_f32(&out.join("data_raw.npy"), &[data.raw.len(), DIM], &raw).map_err(failed)?;
    let wflat: Vec<f32> = som.weights.iter().flatten().map(|&v| v as f32).collect();
    npy::write_f32(
        &out.join("som_weights.npy"),
        &[cfg.map[1], cfg.map[0], DIM],
        &wflat,
    )
    .map_err(failed)?;
    std::fs::write(
        out.join("minisom_compare.py"),
        minisom_script(cfg, iterations),
    )
    .map_err(|e| failed(format!("{}: {e}", out.join("minisom_compare.py").display())))
}

/// The map in image and configuration space, and the learning curve.
fn figures(
    out: &Path,
    cfg: &Config,
    data: &Data,
    real: &[[f64; DIM]],
    [image_orient, config_orient]: [&[f64]; 2],
    curve: &[(f64, f64)],
) -> Result<Vec<String>, ExperimentError> {
    let pts =
        |d: [usize; 2]| -> Vec<(f64, f64)> { real.iter().map(|w| (w[d[0]], w[d[1]])).collect() };
    let spts = |d: [usize; 2]| -> Vec<(f64, f64)> {
        data.raw.iter().map(|r| (r[d[0]], r[d[1]])).collect()
    };
    let (w, h) = (cfg.map[0], cfg.map[1]);
    mesh_figure(
        &out.join("neurobot1_image_space.png"),
        "image space (x, y): red/blue = opposite cell orientation, overlap = fold",
        ["end effector x", "end effector y"],
        &pts([0, 1]),
        w,
        h,
        image_orient,
        &spts([0, 1]),
    )?;
    mesh_figure(
        &out.join("neurobot1_config_space.png"),
        "configuration space (t1, t2): one orientation, no fold",
        ["joint 1 angle t1 (rad)", "joint 2 angle t2 (rad)"],
        &pts([2, 3]),
        w,
        h,
        config_orient,
        &spts([2, 3]),
    )?;
    line_plot(
        &out.join("neurobot1_learning.png"),
        "Neurobot I map: quantization error during training",
        "iteration",
        "quantization error",
        &[("", curve.to_vec())],
    )
    .map_err(failed)?;
    Ok(vec![
        "neurobot1_image_space.png".into(),
        "neurobot1_config_space.png".into(),
        "neurobot1_learning.png".into(),
    ])
}
