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
use crate::draw::line_plot;
use crate::record::npy;
use crate::render::text::FONT_BYTES;
use image::RgbaImage;
use plotters::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

mod figures;
mod report;
use figures::*;
pub use report::{Criteria, Files, Report, Spread, TrainingStreams};

/// The experiment's configuration.
pub const CONFIG_JSON: &str = include_str!("../../../assets/experiments/neurobot1.json");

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
