//! Density plots of a stage of an area (thesis Figures 21-22): one square or
//! circle per node, coloured by value, with a legend strip naming the area,
//! the stage and the value range (`Visual-Out: [0.15, 1.00]`) over a small
//! colour ramp from the low end (left) to the high end (right).
//!
//! Node `i = y * width + x` is drawn in column `x`, row `y` from the top,
//! the retina's convention (row 0 is the top of the eye's view).

use super::colormap::{Colormap, Lut, Rgb};
use super::raster::{canvas, fill_rect};
use super::text::{draw_text, line_height, text_width};
use crate::model::NodeShape;
use crate::state::Stage;
use image::RgbaImage;

/// Background of panels.
pub const PANEL_BG: Rgb = [236, 236, 240];
/// Colour of label text.
pub const TEXT_COLOUR: Rgb = [25, 25, 30];
/// Pixel size of label text.
pub const LABEL_PX: f32 = 12.0;
/// Outer padding of a panel.
pub const PAD: u32 = 4;
/// Height of the colour ramp under the label.
pub const RAMP_H: u32 = 4;
/// Longest side of a density grid chosen by [`auto_cell`], in pixels.
pub const TARGET_GRID_PX: u32 = 128;

/// How values are mapped to colours.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum ValueRange {
    /// Each frame's own finite minimum and maximum.
    #[default]
    PerFrame,
    /// `[lo, hi]`, values outside clamped.
    Fixed(f32, f32),
}

impl From<Option<[f32; 2]>> for ValueRange {
    fn from(r: Option<[f32; 2]>) -> Self {
        match r {
            Some([lo, hi]) => ValueRange::Fixed(lo, hi),
            None => ValueRange::PerFrame,
        }
    }
}

/// How a density plot looks.
#[derive(Clone, Debug, PartialEq)]
pub struct DensityStyle {
    pub shape: NodeShape,
    pub colormap: Colormap,
    pub range: ValueRange,
    /// Legend text before the range, e.g. `Visual-Out` (see [`stage_label`]);
    /// `None` shows the range alone.
    pub label: Option<String>,
    /// Pixels per node; `None` picks [`auto_cell`].
    pub cell: Option<u32>,
}

impl Default for DensityStyle {
    fn default() -> Self {
        DensityStyle {
            shape: NodeShape::Circle,
            colormap: Colormap::Grey,
            range: ValueRange::PerFrame,
            label: None,
            cell: None,
        }
    }
}

/// Where things are in a density plot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DensityLayout {
    pub width: u32,
    pub height: u32,
    /// Pixels per node.
    pub cell: u32,
    /// Top-left of the node grid.
    pub grid_x: u32,
    pub grid_y: u32,
    /// Height of the legend strip at the top (label and ramp).
    pub label_h: u32,
}

impl DensityLayout {
    /// Top-left pixel of node `(x, y)`'s cell.
    pub fn cell_origin(&self, x: usize, y: usize) -> (u32, u32) {
        (
            self.grid_x + x as u32 * self.cell,
            self.grid_y + y as u32 * self.cell,
        )
    }
    /// Centre pixel of node `(x, y)`'s cell.
    pub fn cell_centre(&self, x: usize, y: usize) -> (u32, u32) {
        let (cx, cy) = self.cell_origin(x, y);
        (cx + self.cell / 2, cy + self.cell / 2)
    }
}

/// Pixels per node so the longer side is about [`TARGET_GRID_PX`] (1 to 20).
pub fn auto_cell(width: usize, height: usize) -> u32 {
    let n = width.max(height).clamp(1, u32::MAX as usize) as u32;
    (TARGET_GRID_PX / n).clamp(1, 20)
}

/// Thesis-style panel name: `visual` + output gives `Visual-Out`,
/// `motor_cortex` + net input gives `Motor-Cortex-Net`.
pub fn stage_label(area: &str, stage: Stage) -> String {
    let area: Vec<String> = area
        .split('_')
        .filter(|w| !w.is_empty())
        .map(|w| {
            let mut c = w.chars();
            match c.next() {
                Some(f) => f.to_uppercase().chain(c).collect(),
                None => String::new(),
            }
        })
        .collect();
    let st = match stage {
        Stage::NetInput => "Net",
        Stage::Inhibition => "Inh",
        Stage::Activation => "Act",
        Stage::Output => "Out",
        Stage::Depression => "Dep",
        Stage::Average => "Avg",
        Stage::Refractory => "Ref",
    };
    format!("{}-{st}", area.join("-"))
}

/// A value for a legend: two decimals, or an exponent when large.
pub fn fmt_value(v: f32) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v.abs() < 1000.0 {
        let s = format!("{v:.2}");
        if s == "-0.00" {
            "0.00".into()
        } else {
            s
        }
    } else {
        format!("{v:.1e}")
    }
}

/// `[lo, hi]` as legends show it.
pub fn fmt_range(lo: f32, hi: f32) -> String {
    format!("[{}, {}]", fmt_value(lo), fmt_value(hi))
}

/// Finite minimum and maximum of `values` (`(0, 0)` when none is finite).
pub fn finite_range(values: &[f32]) -> (f32, f32) {
    let mut lo = f32::INFINITY;
    let mut hi = f32::NEG_INFINITY;
    for &v in values {
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if lo > hi {
        (0.0, 0.0)
    } else {
        (lo, hi)
    }
}

/// The range a style gives `values`.
pub fn resolve_range(range: ValueRange, values: &[f32]) -> (f32, f32) {
    match range {
        ValueRange::Fixed(lo, hi) => (lo, hi),
        ValueRange::PerFrame => finite_range(values),
    }
}

/// `v` in `[lo, hi]` mapped to `[0, 1]`; a degenerate range maps `v`
/// itself, clamped to `[0, 1]` (all-zero sheets stay light, saturated ones
/// dark).
#[inline]
pub fn normalise(v: f32, lo: f32, hi: f32) -> f32 {
    if hi > lo {
        (v - lo) / (hi - lo)
    } else {
        v.clamp(0.0, 1.0)
    }
}

/// The legend text of a plot.
pub fn legend_text(label: Option<&str>, lo: f32, hi: f32) -> String {
    match label {
        Some(l) => format!("{l}: {}", fmt_range(lo, hi)),
        None => fmt_range(lo, hi),
    }
}

/// The widest legend a label can have, so panels keep their size from frame
/// to frame whatever the range.
fn widest_legend(label: Option<&str>) -> String {
    legend_text(label, -999.99, -999.99)
}

/// The layout of a density plot of a `width x height` sheet.
pub fn density_layout(width: usize, height: usize, style: &DensityStyle) -> DensityLayout {
    let cell = style
        .cell
        .unwrap_or_else(|| auto_cell(width, height))
        .max(1);
    let grid_w = width as u32 * cell;
    let grid_h = height as u32 * cell;
    let label_w = text_width(&widest_legend(style.label.as_deref()), LABEL_PX);
    let inner_w = grid_w.max(label_w);
    let label_h = PAD + line_height(LABEL_PX) + 2 + RAMP_H + 4;
    DensityLayout {
        width: inner_w + 2 * PAD,
        height: label_h + grid_h + PAD,
        cell,
        grid_x: PAD + (inner_w - grid_w) / 2,
        grid_y: label_h,
        label_h,
    }
}

/// The `(width, height)` in pixels [`density_layout`] gives a `width x
/// height` sheet, computed without overflow for any sheet (to check a
/// picture's size before drawing it).
pub fn density_picture_size(width: usize, height: usize, style: &DensityStyle) -> (u64, u64) {
    let cell = style
        .cell
        .unwrap_or_else(|| auto_cell(width, height))
        .max(1) as u64;
    let grid_w = (width as u64).saturating_mul(cell);
    let grid_h = (height as u64).saturating_mul(cell);
    let label_w = text_width(&widest_legend(style.label.as_deref()), LABEL_PX) as u64;
    let label_h = (PAD + line_height(LABEL_PX) + 2 + RAMP_H + 4) as u64;
    (
        grid_w.max(label_w).saturating_add(2 * PAD as u64),
        grid_h.saturating_add(label_h + PAD as u64),
    )
}

/// Per-pixel coverage of a circle filling a `cell x cell` square.
fn circle_mask(cell: u32) -> Vec<f32> {
    let c = cell as f32 / 2.0;
    let r = c - 0.5;
    let mut m = Vec::with_capacity((cell * cell) as usize);
    for y in 0..cell {
        for x in 0..cell {
            let dx = x as f32 + 0.5 - c;
            let dy = y as f32 + 0.5 - c;
            m.push((r + 0.5 - (dx * dx + dy * dy).sqrt()).clamp(0.0, 1.0));
        }
    }
    m
}

/// Draws the nodes of a `width x height` sheet with cells of `cell` pixels
/// from `(x0, y0)`, over background `bg`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn draw_grid(
    img: &mut RgbaImage,
    x0: u32,
    y0: u32,
    values: &[f32],
    width: usize,
    cell: u32,
    shape: NodeShape,
    lut: &Lut,
    (lo, hi): (f32, f32),
    bg: Rgb,
) {
    let mask = (shape == NodeShape::Circle && cell >= 3).then(|| circle_mask(cell));
    let stride = img.width() as usize * 4;
    let (iw, ih) = (img.width(), img.height());
    let buf: &mut [u8] = img.as_mut();
    for (i, &v) in values.iter().enumerate() {
        let (x, y) = ((i % width) as u32, (i / width) as u32);
        let px = x0 + x * cell;
        let py = y0 + y * cell;
        let col = lut.get(normalise(v, lo, hi));
        match &mask {
            None => {
                for yy in py..(py + cell).min(ih) {
                    let row = yy as usize * stride;
                    for xx in px..(px + cell).min(iw) {
                        let o = row + xx as usize * 4;
                        buf[o..o + 3].copy_from_slice(&col);
                        buf[o + 3] = 255;
                    }
                }
            }
            Some(m) => {
                for dy in 0..cell {
                    let yy = py + dy;
                    if yy >= ih {
                        break;
                    }
                    let row = yy as usize * stride;
                    for dx in 0..cell {
                        let xx = px + dx;
                        if xx >= iw {
                            break;
                        }
                        let a = m[(dy * cell + dx) as usize];
                        let o = row + xx as usize * 4;
                        for (k, (&b, &c)) in bg.iter().zip(&col).enumerate() {
                            buf[o + k] = (b as f32 + (c as f32 - b as f32) * a + 0.5) as u8;
                        }
                        buf[o + 3] = 255;
                    }
                }
            }
        }
    }
}

/// Draws the legend strip (text and colour ramp) into `img` from `(x, y)`,
/// `w` pixels wide.
pub(crate) fn draw_legend(img: &mut RgbaImage, x: u32, y: u32, w: u32, text: &str, lut: &Lut) {
    draw_text(img, x as i32, y as i32, LABEL_PX, TEXT_COLOUR, text);
    let ry = y + line_height(LABEL_PX) + 2;
    let w = w.max(1);
    for i in 0..w {
        let c = lut.get(i as f32 / (w - 1).max(1) as f32);
        fill_rect(img, (x + i) as i64, ry as i64, 1, RAMP_H as i64, c);
    }
}

/// Draws a whole density plot into `img` at `(x, y)`; returns its layout
/// (offset by `(x, y)`).
#[allow(clippy::too_many_arguments)]
pub(crate) fn draw_density(
    img: &mut RgbaImage,
    x: u32,
    y: u32,
    values: &[f32],
    width: usize,
    height: usize,
    style: &DensityStyle,
    lut: &Lut,
) -> DensityLayout {
    let mut l = density_layout(width, height, style);
    let n = (width * height).min(values.len());
    let values = &values[..n];
    fill_rect(
        img,
        x as i64,
        y as i64,
        l.width as i64,
        l.height as i64,
        PANEL_BG,
    );
    let (lo, hi) = resolve_range(style.range, values);
    let text = legend_text(style.label.as_deref(), lo, hi);
    draw_legend(img, x + PAD, y + PAD, l.width - 2 * PAD, &text, lut);
    l.grid_x += x;
    l.grid_y += y;
    draw_grid(
        img,
        l.grid_x,
        l.grid_y,
        values,
        width.max(1),
        l.cell,
        style.shape,
        lut,
        (lo, hi),
        PANEL_BG,
    );
    l
}

/// A density plot of `values` (`width * height` nodes, row-major, row 0 at
/// the top) with a legend; the image size depends on the sheet size and the
/// label only, never on the values.
pub fn density_plot(
    values: &[f32],
    width: usize,
    height: usize,
    style: &DensityStyle,
) -> RgbaImage {
    let l = density_layout(width, height, style);
    let mut img = canvas(l.width, l.height, PANEL_BG);
    let lut = Lut::new(style.colormap);
    draw_density(&mut img, 0, 0, values, width, height, style, &lut);
    img
}
