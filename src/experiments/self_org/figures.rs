//! The `self_org` figures (Figures 42, 44 and 45 and the correlation
//! matrix behind `nn_accuracy`).

use super::train::parts;
use super::{Config, Outcome, Protocol, Response};
use crate::draw::{heat_map, save_png};
use crate::experiments::ExperimentError;
use crate::model::{self, Model};
use crate::network::Network;
use crate::render::density::{density_plot, DensityStyle, ValueRange, PANEL_BG, TEXT_COLOUR};
use crate::render::raster::{blit, canvas};
use crate::render::text::{draw_text, line_height, text_width};
use crate::render::weights::class_figure;
use crate::render::{Colormap, HeatMap};
use image::RgbaImage;
use std::path::Path;

fn failed(e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::failed(e)
}

/// Labelled density plots in a grid: `cells[r][c] = (label, values)`.
fn panel_grid(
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

/// Images per row of the image and response grids.
const COLS: usize = 8;

/// Writes the figures into `out`; their file names.
pub(super) fn write_figures(
    out: &Path,
    cfg: &Config,
    o: &Outcome,
) -> Result<Vec<String>, ExperimentError> {
    let model = Model::from_value(cfg.model.clone()).map_err(failed)?;
    let net = crate::growth::grow(&model).map_err(failed)?;
    let ix = parts(&net)?;
    let (rw, rh) = (net.areas[ix.retina].width, net.areas[ix.retina].height);
    let (vw, vh) = (net.areas[ix.visual].width, net.areas[ix.visual].height);
    let p = &cfg.protocol;
    let mut figures: Vec<(RgbaImage, String)> = Vec::new();
    // Figure 42: the sixteen retinal images.
    let cells: Vec<Vec<(String, Vec<f32>)>> = o
        .images
        .chunks(COLS)
        .enumerate()
        .map(|(r, ch)| {
            ch.iter()
                .enumerate()
                .map(|(c, v)| (format!("image {}", r * COLS + c), v.clone()))
                .collect()
        })
        .collect();
    figures.push((
        panel_grid(
            "self_org: the retinal images of the arm postures (Figure 42)",
            &cells,
            rw,
            rh,
            Some((0.0, 1.0)),
            10,
        ),
        "self_org_retina.png".into(),
    ));
    figures.extend(link_maps(&net, ix.r2vc, (rw, rh), p, o));
    figures.extend(response_grids(p, o, (vw, vh)));
    let mut files = Vec::new();
    for (img, name) in &figures {
        save_png(img, &out.join(name)).map_err(failed)?;
        files.push(name.clone());
    }
    correlation_figure(&out.join("self_org_correlation.png"), p, o)?;
    files.push("self_org_correlation.png".into());
    Ok(files)
}

/// Figure 44: the retina->cortex link maps, grown and at both compared
/// epoch-sets, and the last one restricted to the retina cells some image
/// covers.
fn link_maps(
    net: &Network,
    r2vc: usize,
    (rw, rh): (usize, usize),
    p: &Protocol,
    o: &Outcome,
) -> Vec<(RgbaImage, String)> {
    let mut out = Vec::new();
    let tags = [
        (
            "grown".to_string(),
            "self_org_links_initial.png".to_string(),
        ),
        (
            format!("epoch-set {}", p.compare[0]),
            format!("self_org_links_e{}.png", p.compare[0]),
        ),
        (
            format!("epoch-set {}", p.compare[1]),
            format!("self_org_links_e{}.png", p.compare[1]),
        ),
    ];
    for (k, (what, name)) in tags.into_iter().enumerate() {
        let img = class_figure(net, r2vc, Some(&o.weights[k]), &format!("r2vc.exc {what}"));
        out.push((img, name));
    }
    // The cells no image drives keep their random initial weights and hide
    // the learned structure.
    let theta_pre = net.classes[r2vc]
        .learn
        .as_ref()
        .map_or(0.0, |l| l.theta_pre);
    let used: Vec<bool> = (0..rw * rh)
        .map(|j| o.images.iter().any(|im| im[j] > theta_pre))
        .collect();
    let csr = &net.classes[r2vc].csr;
    let masked: Vec<f32> = o.weights[2]
        .iter()
        .zip(csr.col_idx.iter())
        .map(|(&w, &c)| if used[c as usize] { w } else { 0.0 })
        .collect();
    let img = class_figure(
        net,
        r2vc,
        Some(&masked),
        &format!(
            "r2vc.exc epoch-set {}, cells no image drives above theta_pre blanked",
            p.compare[1]
        ),
    );
    out.push((img, format!("self_org_links_e{}_covered.png", p.compare[1])));
    out
}

/// The cells of a response grid: per block of [`COLS`] images, one row per
/// compared epoch-set.
fn response_cells(
    p: &Protocol,
    o: &Outcome,
    values: fn(&Response) -> &Vec<f32>,
) -> Vec<Vec<(String, Vec<f32>)>> {
    let mut cells = Vec::new();
    for block in 0..o.images.len().div_ceil(COLS) {
        for (k, e) in p.compare.iter().enumerate() {
            cells.push(
                (block * COLS..((block + 1) * COLS).min(o.images.len()))
                    .map(|i| (format!("img {i} e{e}"), values(&o.responses[k][i]).clone()))
                    .collect(),
            );
        }
    }
    cells
}

/// Figure 45: the net-input responses of every image at both compared
/// epoch-sets, and the outputs of the same tests (the bubbles counted).
fn response_grids(p: &Protocol, o: &Outcome, (vw, vh): (usize, usize)) -> Vec<(RgbaImage, String)> {
    let all = o
        .responses
        .iter()
        .flatten()
        .flat_map(|r| r.net_input.iter());
    let (lo, hi) = all.fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &v| {
        (l.min(v), h.max(v))
    });
    let responses = panel_grid(
        &format!(
            "self_org: net-input responses at epoch-sets {} and {} (Figure 45)",
            p.compare[0], p.compare[1]
        ),
        &response_cells(p, o, |r| &r.net_input),
        vw,
        vh,
        Some((lo, hi)),
        6,
    );
    let outputs = panel_grid(
        "self_org: cortex output at the end of each test",
        &response_cells(p, o, |r| &r.output),
        vw,
        vh,
        Some((0.0, 1.0)),
        6,
    );
    vec![
        (responses, "self_org_responses.png".into()),
        (outputs, "self_org_outputs.png".into()),
    ]
}

/// The correlation matrix behind `nn_accuracy`.
fn correlation_figure(path: &Path, p: &Protocol, o: &Outcome) -> Result<(), ExperimentError> {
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
    heat_map(
        path,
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
    .map_err(failed)
}

/// Figure 43: per failure case, its title with its numbers and the cortex
/// output of the last test of every image (one colour scale, 0 to 1).
pub(super) fn failure_figure(
    path: &Path,
    p: &Protocol,
    cases: &[(super::FailureCase, Outcome)],
    (vw, vh): (usize, usize),
) -> Result<(), ExperimentError> {
    let panels: Vec<RgbaImage> = cases
        .iter()
        .enumerate()
        .map(|(k, (case, o))| {
            let r = super::FailureReport::of(case, o);
            let cells: Vec<Vec<(String, Vec<f32>)>> = o.responses[1]
                .chunks(COLS)
                .enumerate()
                .map(|(row, ch)| {
                    ch.iter()
                        .enumerate()
                        .map(|(c, resp)| (format!("img {}", row * COLS + c), resp.output.clone()))
                        .collect()
                })
                .collect();
            let title = format!(
                "{}) {}: output at epoch-set {}; nn_accuracy {}/{}, peak > 0.5 in {}, mean peak {:.2}, {} peak node(s)",
                (b'A' + k as u8) as char,
                case.what,
                p.compare[1],
                r.nn_accuracy,
                o.images.len(),
                r.peak_over_half,
                r.mean_peak_output,
                r.distinct_peak_nodes
            );
            panel_grid(&title, &cells, vw, vh, Some((0.0, 1.0)), 6)
        })
        .collect();
    let gap = 6;
    let head = line_height(15.0) + 10;
    let title = "self_org: the two common failure cases (thesis Figure 43)";
    let w = panels
        .iter()
        .map(|p| p.width())
        .max()
        .unwrap_or(1)
        .max(text_width(title, 15.0) + 2 * gap);
    let h = head + panels.iter().map(|p| p.height() + gap).sum::<u32>();
    let mut img = canvas(w, h, [200, 202, 208]);
    draw_text(&mut img, gap as i32, 4, 15.0, TEXT_COLOUR, title);
    let mut y = head;
    for panel in &panels {
        blit(&mut img, panel, 0, y);
        y += panel.height() + gap;
    }
    save_png(&img, path).map_err(failed)
}
