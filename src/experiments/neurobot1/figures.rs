//! The figures and files of `neurobot1`: the trained mesh over the arm's\nworkspace, and the minisom script that reruns the training in Python.

use super::*;

/// The lattice drawn in one plane: the samples as grey dots, each cell
/// filled by its orientation (red one way, blue the other), the lattice
/// lines on top.
#[allow(clippy::too_many_arguments)]
pub(super) fn mesh_figure(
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
    crate::draw::save_png(&img, path).map_err(failed)
}

/// The MiniSom comparison script written next to the data. It is run by
/// hand (`python3 DIR/minisom_compare.py`); no test depends on Python.
pub(super) fn minisom_script(cfg: &Config, iterations: usize) -> String {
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

/// The data for MiniSom, and ours.
pub(super) fn write_files(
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
pub(super) fn figures(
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
