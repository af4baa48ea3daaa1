//! `receptive_fields.png`: the receptive fields of a 4x4 sample of map
//! nodes as grown (left), after development with attrition (middle) and
//! after the same run without plasticity (right). Each field is the
//! node's weights drawn on the retina (white = 1, black = no link), the
//! node's own place marked red.

use super::ExperimentError;
use crate::csr::Csr;
use image::{Rgba, RgbaImage};
use std::path::Path;

const SAMPLES: usize = 4;
const SCALE: u32 = 4;
const GAP: u32 = 4;
const PANEL_GAP: u32 = 16;

/// The map nodes drawn: a 4x4 grid spread over the map.
fn sample_nodes(size: usize) -> Vec<usize> {
    let at = |k: usize| (2 * k + 1) * size / (2 * SAMPLES);
    (0..SAMPLES)
        .flat_map(|y| (0..SAMPLES).map(move |x| at(y) * size + at(x)))
        .collect()
}

fn draw_field(img: &mut RgbaImage, csr: &Csr, node: usize, size: usize, (ox, oy): (u32, u32)) {
    let mut w = vec![0.0f32; size * size];
    for l in csr.row(node) {
        w[csr.col_idx[l] as usize] += csr.weights[l];
    }
    for (j, &v) in w.iter().enumerate() {
        let g = (v.clamp(0.0, 1.0) * 255.0) as u8;
        let mut px = Rgba([g, g, g, 255]);
        if j == node {
            px = Rgba([255, 40, 40, 255]);
        }
        let (x, y) = ((j % size) as u32, (j / size) as u32);
        for dy in 0..SCALE {
            for dx in 0..SCALE {
                img.put_pixel(ox + x * SCALE + dx, oy + y * SCALE + dy, px);
            }
        }
    }
}

/// Draws the three panels into `dir/receptive_fields.png`; returns its
/// name.
pub fn write(dir: &Path, size: usize, panels: [&Csr; 3]) -> Result<String, ExperimentError> {
    let field = size as u32 * SCALE;
    let panel = SAMPLES as u32 * (field + GAP) - GAP;
    let width = 3 * panel + 2 * PANEL_GAP;
    let mut img = RgbaImage::from_pixel(width, panel, Rgba([60, 60, 90, 255]));
    let nodes = sample_nodes(size);
    for (p, csr) in panels.iter().enumerate() {
        let px = p as u32 * (panel + PANEL_GAP);
        for (k, &node) in nodes.iter().enumerate() {
            let (gx, gy) = ((k % SAMPLES) as u32, (k / SAMPLES) as u32);
            draw_field(
                &mut img,
                csr,
                node,
                size,
                (px + gx * (field + GAP), gy * (field + GAP)),
            );
        }
    }
    let name = "receptive_fields.png".to_string();
    crate::draw::save_png(&img, &dir.join(&name)).map_err(ExperimentError::failed)?;
    Ok(name)
}
