//! Weight maps of gross-links.
//!
//! * The mesh-of-meshes (thesis Figure 24): one small mesh per sink node,
//!   laid out on the sink sheet; cell `(x, y)` of a mesh is the weight of
//!   the link from source node `(x, y)` to that sink node. A 20x20 sheet
//!   fully connected to itself (160,000 links) is 400 meshes of 20x20 cells.
//! * The connectivity matrix (Figure 39): sink nodes down, source nodes
//!   across, one pixel block per link; large matrices are binned (each pixel
//!   shows the strongest link of its block).
//!
//! Colours: the thesis grey (no link white, stronger excitatory links
//! darker; once inhibitory weights appear, no link is mid grey, excitatory
//! darker and inhibitory lighter), or a diverging blue-white-red map
//! (inhibitory blue, excitatory red), chosen by default when an excitatory
//! and an inhibitory class are drawn together as signed weights.
//!
//! Pure pixels: reading a weight file and writing figures is
//! `crate::draw::weights`'.

use super::colormap::{diverging, grey, Rgb};
use super::density::{fmt_range, LABEL_PX, PAD, PANEL_BG, RAMP_H, TEXT_COLOUR};
use super::raster::{canvas, fill_rect};
use super::text::{draw_text, line_height, text_width};
use crate::csr::Csr;
use crate::model::Sign;
use crate::network::Network;
use image::RgbaImage;

/// Colour scheme of a weight map.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum WeightMap {
    /// Diverging when excitatory and inhibitory classes are drawn together,
    /// thesis grey otherwise.
    #[default]
    Auto,
    /// Thesis grey: excitatory dark, inhibitory light.
    Grey,
    /// Blue (inhibitory), white, red (excitatory).
    Diverging,
}

/// How weight maps look.
#[derive(Clone, Debug, PartialEq)]
pub struct WeightStyle {
    pub map: WeightMap,
    /// Legend text before the statistics, e.g. `r2vc.exc initial`.
    pub title: Option<String>,
    /// Largest side the grid aims for, in pixels.
    pub max_px: u32,
    /// The link weight drawn at full colour (e.g. `1.0`, the learning rule's
    /// ceiling, to compare initial and final maps); `None`: each sign's
    /// largest weight.
    pub scale: Option<f32>,
}

impl Default for WeightStyle {
    fn default() -> Self {
        WeightStyle {
            map: WeightMap::Auto,
            title: None,
            max_px: 1280,
            scale: None,
        }
    }
}

impl WeightStyle {
    pub fn titled(title: impl Into<String>) -> Self {
        WeightStyle {
            title: Some(title.into()),
            ..WeightStyle::default()
        }
    }
}

/// The colours actually used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scheme {
    /// Only non-negative weights: no link white, strong black.
    GreyExcitatory,
    /// Signed grey: no link mid grey, excitatory darker, inhibitory lighter.
    GreySigned,
    Diverging,
}

impl Scheme {
    /// Background of cells without a link.
    pub fn background(self) -> Rgb {
        match self {
            Scheme::GreyExcitatory => [255, 255, 255],
            Scheme::GreySigned => [128, 128, 128],
            Scheme::Diverging => diverging(0.0),
        }
    }

    /// Colour between meshes.
    pub fn gap(self) -> Rgb {
        match self {
            Scheme::GreyExcitatory => [175, 175, 188],
            Scheme::GreySigned => [150, 170, 215],
            Scheme::Diverging => [150, 150, 160],
        }
    }

    /// Colour of a normalised signed weight `v` in `[-1, 1]`.
    pub fn colour(self, v: f32) -> Rgb {
        match self {
            Scheme::GreyExcitatory => grey(v),
            Scheme::GreySigned => grey(0.5 + 0.5 * v),
            Scheme::Diverging => diverging(v),
        }
    }

    /// The legend ramp's span of normalised weight.
    fn ramp_range(self) -> (f32, f32) {
        match self {
            Scheme::GreyExcitatory => (0.0, 1.0),
            _ => (-1.0, 1.0),
        }
    }
}

/// Signed weights of one or more classes of the same shape, summed per
/// `(sink, source)` pair and normalised to `[-1, 1]`.
#[derive(Clone, Debug)]
pub struct SignedWeights {
    pub rows: usize,
    pub cols: usize,
    /// `rows * cols` normalised signed weights: excitatory weights divided
    /// by the excitatory scale, inhibitory ones by the inhibitory scale and
    /// negated, summed per pair and clamped to `[-1, 1]`.
    pub values: Vec<f32>,
    /// Whether a link exists at each pair.
    pub present: Vec<bool>,
    pub links: usize,
    pub has_excitatory: bool,
    pub has_inhibitory: bool,
    /// Range of the stored excitatory and inhibitory link weights
    /// (magnitudes), `None` where a sign has no link.
    pub excitatory: Option<(f32, f32)>,
    pub inhibitory: Option<(f32, f32)>,
    /// What a weight of full colour is, per sign.
    pub scale: (f32, f32),
}

impl SignedWeights {
    /// Excitatory weights count as they are (a negative one is drawn as
    /// inhibitory), inhibitory ones as `-|w|`. `scale`: the weight drawn at
    /// full colour for both signs; `None`: each sign's largest link weight,
    /// so a pattern of weak inhibitory links shows as clearly as one of
    /// strong excitatory links.
    pub fn new(classes: &[(&Csr, Sign)], scale: Option<f32>) -> Self {
        let rows = classes.iter().map(|c| c.0.rows).max().unwrap_or(0);
        let cols = classes.iter().map(|c| c.0.cols).max().unwrap_or(0);
        let signed = |w: f32, sign: &Sign| match sign {
            Sign::Excitatory => w,
            Sign::Inhibitory => -w.abs(),
        };
        let mut exc: Option<(f32, f32)> = None;
        let mut inh: Option<(f32, f32)> = None;
        let widen = |r: &mut Option<(f32, f32)>, v: f32| {
            let (lo, hi) = r.unwrap_or((v, v));
            *r = Some((lo.min(v), hi.max(v)));
        };
        let mut links = 0;
        for (m, sign) in classes {
            for &w in &m.weights {
                let v = signed(w, sign);
                if v.is_finite() {
                    if v < 0.0 {
                        widen(&mut inh, -v);
                    } else {
                        widen(&mut exc, v);
                    }
                }
            }
            links += m.nnz();
        }
        let pos = |s: f32| if s > 0.0 && s.is_finite() { s } else { 1.0 };
        let scale = match scale {
            Some(s) => (pos(s), pos(s)),
            None => (pos(exc.map_or(1.0, |r| r.1)), pos(inh.map_or(1.0, |r| r.1))),
        };
        let mut values = vec![0.0f32; rows * cols];
        let mut present = vec![false; rows * cols];
        for (m, sign) in classes {
            for r in 0..m.rows {
                for k in m.row(r) {
                    let i = r * cols + m.col_idx[k] as usize;
                    let v = signed(m.weights[k], sign);
                    values[i] += if v < 0.0 { v / scale.1 } else { v / scale.0 };
                    present[i] = true;
                }
            }
        }
        for v in &mut values {
            *v = v.clamp(-1.0, 1.0);
        }
        SignedWeights {
            rows,
            cols,
            values,
            present,
            links,
            has_excitatory: exc.is_some(),
            has_inhibitory: inh.is_some(),
            excitatory: exc,
            inhibitory: inh,
            scale,
        }
    }

    /// The colours a style gives these weights.
    pub fn scheme(&self, map: WeightMap) -> Scheme {
        match map {
            WeightMap::Diverging => Scheme::Diverging,
            WeightMap::Auto if self.has_excitatory && self.has_inhibitory => Scheme::Diverging,
            _ if self.has_inhibitory => Scheme::GreySigned,
            _ => Scheme::GreyExcitatory,
        }
    }
}

fn legend_h() -> u32 {
    PAD + line_height(LABEL_PX) + 2 + RAMP_H + 4
}

fn legend_text(title: Option<&str>, w: &SignedWeights, what: &str) -> String {
    let mut stats = format!("{what}, {} links", w.links);
    if let Some((lo, hi)) = w.excitatory {
        stats += &format!(", exc {}", fmt_range(lo, hi));
    }
    if let Some((lo, hi)) = w.inhibitory {
        stats += &format!(", inh {}", fmt_range(lo, hi));
    }
    match title {
        Some(t) => format!("{t}: {stats}"),
        None => stats,
    }
}

fn draw_weight_legend(img: &mut RgbaImage, text: &str, scheme: Scheme) {
    draw_text(img, PAD as i32, PAD as i32, LABEL_PX, TEXT_COLOUR, text);
    let ry = PAD + line_height(LABEL_PX) + 2;
    let w = img.width().saturating_sub(2 * PAD).clamp(1, 240);
    let (lo, hi) = scheme.ramp_range();
    for i in 0..w {
        let v = lo + (hi - lo) * i as f32 / (w - 1).max(1) as f32;
        fill_rect(
            img,
            (PAD + i) as i64,
            ry as i64,
            1,
            RAMP_H as i64,
            scheme.colour(v),
        );
    }
}

/// Where things are in a mesh-of-meshes picture.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MeshLayout {
    pub width: u32,
    pub height: u32,
    /// Pixels per link cell.
    pub cell: u32,
    /// Pixels between meshes.
    pub gap: u32,
    /// Top-left of the first mesh.
    pub grid_x: u32,
    pub grid_y: u32,
    pub src_w: usize,
    pub src_h: usize,
    pub sink_w: usize,
    pub sink_h: usize,
}

impl MeshLayout {
    /// Top-left pixel of the mesh of sink node `sink`.
    pub fn mesh_origin(&self, sink: usize) -> (u32, u32) {
        let (sx, sy) = ((sink % self.sink_w) as u32, (sink / self.sink_w) as u32);
        (
            self.grid_x + sx * (self.src_w as u32 * self.cell + self.gap),
            self.grid_y + sy * (self.src_h as u32 * self.cell + self.gap),
        )
    }

    /// Top-left pixel of the cell of the link from `source` to `sink`.
    pub fn cell_origin(&self, sink: usize, source: usize) -> (u32, u32) {
        let (mx, my) = self.mesh_origin(sink);
        let (x, y) = ((source % self.src_w) as u32, (source / self.src_w) as u32);
        (mx + x * self.cell, my + y * self.cell)
    }
}

/// Room for a typical mesh-of-meshes legend.
fn mesh_legend_w(style: &WeightStyle) -> u32 {
    text_width(
        &format!(
            "{}: sink 000x000 of source 000x000, 0000000 links, exc [0.00, 0.00], inh [0.00, 0.00]",
            style.title.as_deref().unwrap_or("")
        ),
        LABEL_PX,
    )
}

/// The layout of a mesh-of-meshes of a `src_w x src_h` source sheet into a
/// `sink_w x sink_h` sink sheet.
pub fn mesh_layout(
    src_w: usize,
    src_h: usize,
    sink_w: usize,
    sink_h: usize,
    style: &WeightStyle,
) -> MeshLayout {
    let (src_w, src_h, sink_w, sink_h) = (src_w.max(1), src_h.max(1), sink_w.max(1), sink_h.max(1));
    let across = (sink_w * src_w).max(sink_h * src_h) as u32;
    let cell = (style.max_px / across).clamp(1, 12);
    let gap = if cell >= 4 { 2 } else { 1 };
    let grid_w = sink_w as u32 * (src_w as u32 * cell + gap) - gap;
    let grid_h = sink_h as u32 * (src_h as u32 * cell + gap) - gap;
    let inner = grid_w.max(mesh_legend_w(style));
    MeshLayout {
        width: inner + 2 * PAD,
        height: legend_h() + grid_h + PAD,
        cell,
        gap,
        grid_x: PAD + (inner - grid_w) / 2,
        grid_y: legend_h(),
        src_w,
        src_h,
        sink_w,
        sink_h,
    }
}

/// The mesh-of-meshes of one or more classes (each with its sign) of one
/// gross-link, default style.
pub fn mesh_of_meshes(
    classes: &[(&Csr, Sign)],
    src_w: usize,
    src_h: usize,
    sink_w: usize,
    sink_h: usize,
) -> RgbaImage {
    mesh_of_meshes_styled(
        classes,
        src_w,
        src_h,
        sink_w,
        sink_h,
        &WeightStyle::default(),
    )
}

/// The mesh-of-meshes with a style. Rows of the matrices are sink nodes
/// (`sink_w * sink_h`), columns source nodes (`src_w * src_h`).
pub fn mesh_of_meshes_styled(
    classes: &[(&Csr, Sign)],
    src_w: usize,
    src_h: usize,
    sink_w: usize,
    sink_h: usize,
    style: &WeightStyle,
) -> RgbaImage {
    let w = SignedWeights::new(classes, style.scale);
    let l = mesh_layout(src_w, src_h, sink_w, sink_h, style);
    let scheme = w.scheme(style.map);
    let mut img = canvas(l.width, l.height, PANEL_BG);
    let what = format!("sink {sink_w}x{sink_h} of source {src_w}x{src_h}");
    draw_weight_legend(
        &mut img,
        &legend_text(style.title.as_deref(), &w, &what),
        scheme,
    );
    let grid_w = l.sink_w as u32 * (l.src_w as u32 * l.cell + l.gap) - l.gap;
    let grid_h = l.sink_h as u32 * (l.src_h as u32 * l.cell + l.gap) - l.gap;
    fill_rect(
        &mut img,
        l.grid_x as i64,
        l.grid_y as i64,
        grid_w as i64,
        grid_h as i64,
        scheme.gap(),
    );
    let (mw, mh) = (
        l.src_w as i64 * l.cell as i64,
        l.src_h as i64 * l.cell as i64,
    );
    let bg = scheme.background();
    let sinks = l.sink_w * l.sink_h;
    for s in 0..sinks {
        let (mx, my) = l.mesh_origin(s);
        fill_rect(&mut img, mx as i64, my as i64, mw, mh, bg);
    }
    let src_n = l.src_w * l.src_h;
    for r in 0..w.rows.min(sinks) {
        for c in 0..w.cols.min(src_n) {
            let i = r * w.cols + c;
            if !w.present[i] {
                continue;
            }
            let (x, y) = l.cell_origin(r, c);
            let col = scheme.colour(w.values[i]);
            fill_rect(
                &mut img,
                x as i64,
                y as i64,
                l.cell as i64,
                l.cell as i64,
                col,
            );
        }
    }
    img
}

/// Where things are in a connectivity matrix picture.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MatrixLayout {
    pub width: u32,
    pub height: u32,
    /// Pixels per node (1 when binned).
    pub cell: u32,
    /// Nodes per pixel (1 unless the matrix is larger than the picture).
    pub bin: u32,
    pub grid_x: u32,
    pub grid_y: u32,
    pub rows: usize,
    pub cols: usize,
}

impl MatrixLayout {
    /// Top-left pixel of link `(sink, source)`'s block.
    pub fn cell_origin(&self, sink: usize, source: usize) -> (u32, u32) {
        (
            self.grid_x + source as u32 / self.bin * self.cell,
            self.grid_y + sink as u32 / self.bin * self.cell,
        )
    }
}

/// The layout of a `rows x cols` connectivity matrix.
pub fn matrix_layout(rows: usize, cols: usize, style: &WeightStyle) -> MatrixLayout {
    let n = rows.max(cols).max(1) as u32;
    let max_px = style.max_px.max(16);
    let (cell, bin) = if n <= max_px {
        ((max_px / n).clamp(1, 12), 1)
    } else {
        (1, n.div_ceil(max_px))
    };
    let grid_w = (cols.max(1) as u32).div_ceil(bin) * cell;
    let grid_h = (rows.max(1) as u32).div_ceil(bin) * cell;
    let legend_w = text_width(
        &format!(
            "{}: sink 000000 x source 000000, 0000000 links, exc [0.00, 0.00], inh [0.00, 0.00]",
            style.title.as_deref().unwrap_or("")
        ),
        LABEL_PX,
    );
    let inner = grid_w.max(legend_w);
    MatrixLayout {
        width: inner + 2 * PAD,
        height: legend_h() + grid_h + PAD,
        cell,
        bin,
        grid_x: PAD + (inner - grid_w) / 2,
        grid_y: legend_h(),
        rows,
        cols,
    }
}

/// The connectivity density plot (Figure 39) of one or more classes.
pub fn connectivity_matrix(classes: &[(&Csr, Sign)]) -> RgbaImage {
    connectivity_matrix_styled(classes, &WeightStyle::default())
}

/// [`connectivity_matrix`] with a style.
pub fn connectivity_matrix_styled(classes: &[(&Csr, Sign)], style: &WeightStyle) -> RgbaImage {
    let w = SignedWeights::new(classes, style.scale);
    let l = matrix_layout(w.rows, w.cols, style);
    let scheme = w.scheme(style.map);
    let mut img = canvas(l.width, l.height, PANEL_BG);
    let what = format!("sink {} x source {}", w.rows, w.cols);
    draw_weight_legend(
        &mut img,
        &legend_text(style.title.as_deref(), &w, &what),
        scheme,
    );
    let bw = w.cols.div_ceil(l.bin as usize).max(1);
    let bh = w.rows.div_ceil(l.bin as usize).max(1);
    // Strongest signed value of each block.
    let mut block = vec![f32::NAN; bw * bh];
    for r in 0..w.rows {
        for c in 0..w.cols {
            let i = r * w.cols + c;
            if !w.present[i] {
                continue;
            }
            let b = (r / l.bin as usize) * bw + c / l.bin as usize;
            let v = w.values[i];
            if block[b].is_nan() || v.abs() > block[b].abs() {
                block[b] = v;
            }
        }
    }
    let bg = scheme.background();
    for by in 0..bh {
        for bx in 0..bw {
            let v = block[by * bw + bx];
            let col = if v.is_nan() { bg } else { scheme.colour(v) };
            fill_rect(
                &mut img,
                (l.grid_x + bx as u32 * l.cell) as i64,
                (l.grid_y + by as u32 * l.cell) as i64,
                l.cell as i64,
                l.cell as i64,
                col,
            );
        }
    }
    img
}

/// A `(width, height)` square sheet of `n` nodes, if `n` is a square.
pub fn square_sheet(n: usize) -> Option<(usize, usize)> {
    let s = (n as f64).sqrt().round() as usize;
    (s * s == n && n > 0).then_some((s, s))
}

/// The `(width, height)` in pixels [`mesh_layout`] gives, computed without
/// overflow for any sheet sizes (to check a picture's size before drawing).
pub fn mesh_picture_size(
    src_w: usize,
    src_h: usize,
    sink_w: usize,
    sink_h: usize,
    style: &WeightStyle,
) -> (u64, u64) {
    let [src_w, src_h, sink_w, sink_h] = [src_w, src_h, sink_w, sink_h].map(|v| v.max(1) as u128);
    let across = (sink_w * src_w).max(sink_h * src_h);
    let cell = (style.max_px as u128 / across).clamp(1, 12);
    let gap = if cell >= 4 { 2 } else { 1 };
    let grid_w = sink_w * (src_w * cell + gap) - gap;
    let grid_h = sink_h * (src_h * cell + gap) - gap;
    let inner = grid_w.max(mesh_legend_w(style) as u128);
    let clamp = |v: u128| v.min(u64::MAX as u128) as u64;
    (
        clamp(inner + 2 * PAD as u128),
        clamp(legend_h() as u128 + grid_h + PAD as u128),
    )
}

/// The mesh-of-meshes of one class of a grown network, with `weights`
/// (in the class' CSR order, e.g. learned ones from an engine) in place of
/// the grown weights when given.
pub fn class_figure(
    net: &Network,
    class: usize,
    weights: Option<&[f32]>,
    title: &str,
) -> RgbaImage {
    let c = &net.classes[class];
    let (src, sink) = (&net.areas[c.from], &net.areas[c.to]);
    let owned;
    let m = match weights {
        Some(w) if w.len() == c.csr.nnz() => {
            let mut m = c.csr.clone();
            // (The network may hold no weights of its own: an engine has them.)
            m.weights = w.to_vec();
            owned = m;
            &owned
        }
        _ => &c.csr,
    };
    mesh_of_meshes_styled(
        &[(m, c.sign)],
        src.width,
        src.height,
        sink.width,
        sink.height,
        &WeightStyle::titled(title),
    )
}
