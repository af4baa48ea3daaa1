//! Plots with axes through `plotters` (bitmap backend; text through
//! `ab_glyph` with the shipped DejaVu Sans, never a system font): line
//! plots (a node's stages over time, learning curves) and heat maps with a
//! colour bar (e.g. stage value over nodes x cycles).

use super::colormap::{Colormap, Lut};
use super::text::FONT_BYTES;
use super::RenderError;
use image::RgbaImage;
use plotters::prelude::*;

use std::sync::Once;

/// Size of plots in pixels.
pub const PLOT_SIZE: (u32, u32) = (800, 500);

/// Series colours (Tableau 10).
const SERIES: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Makes the shipped font plotters' `sans-serif`.
fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT_BYTES);
    });
}

fn plot_err(e: impl std::fmt::Display) -> RenderError {
    RenderError::Plot(e.to_string())
}

/// A data range with some room, never empty.
fn padded(lo: f64, hi: f64, pad: f64) -> (f64, f64) {
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if hi - lo <= f64::EPSILON * lo.abs().max(1.0) {
        let d = if lo == 0.0 { 1.0 } else { lo.abs() * 0.1 };
        return (lo - d, hi + d);
    }
    let m = (hi - lo) * pad;
    (lo - m, hi + m)
}

/// Tick labels with as many decimals as the axis span needs, and no `-0`.
fn tick(v: f64, span: f64) -> String {
    let decimals = if span > 0.0 {
        (1.0 - span.log10().floor()).clamp(0.0, 6.0) as usize
    } else {
        2
    };
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

fn rgb_to_rgba(buf: &[u8], (w, h): (u32, u32)) -> RgbaImage {
    let mut out = Vec::with_capacity((w * h * 4) as usize);
    for p in buf.chunks_exact(3) {
        out.extend_from_slice(&[p[0], p[1], p[2], 255]);
    }
    RgbaImage::from_raw(w, h, out).expect("buffer size")
}

/// A line plot as an image: one line per `(name, points)` series, with a
/// legend when any series has a name.
pub fn line_plot_image<S: AsRef<str>>(
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(S, Vec<(f64, f64)>)],
) -> Result<RgbaImage, RenderError> {
    register_font();
    let size = PLOT_SIZE;
    let pts = series
        .iter()
        .flat_map(|s| s.1.iter())
        .filter(|p| p.0.is_finite() && p.1.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    let (x0, x1) = padded(x0, x1, 0.0);
    let (y0, y1) = padded(y0, y1, 0.05);
    let mut buf = vec![255u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(plot_err)?;
        let (xs, ys) = (x1 - x0, y1 - y0);
        let fx = move |v: &f64| tick(*v, xs);
        let fy = move |v: &f64| tick(*v, ys);
        chart
            .configure_mesh()
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .x_desc(x_label)
            .y_desc(y_label)
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(plot_err)?;
        let mut named = false;
        for (i, (name, points)) in series.iter().enumerate() {
            let colour = SERIES[i % SERIES.len()];
            let line = points
                .iter()
                .copied()
                .filter(|p| p.0.is_finite() && p.1.is_finite());
            let drawn = chart
                .draw_series(LineSeries::new(line, colour.stroke_width(2)))
                .map_err(plot_err)?;
            if !name.as_ref().is_empty() {
                named = true;
                drawn.label(name.as_ref()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
            }
        }
        if named {
            chart
                .configure_series_labels()
                .label_font(("sans-serif", 13))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .position(SeriesLabelPosition::UpperRight)
                .draw()
                .map_err(plot_err)?;
        }
        root.present().map_err(plot_err)?;
    }
    Ok(rgb_to_rgba(&buf, size))
}

/// A heat map: `values` row-major `[rows, cols]`; column `c` spans
/// `x_range` in equal steps left to right, row `r` spans `y_range` bottom
/// to top (row 0 at `y_range.0`).
#[derive(Clone, Debug)]
pub struct HeatMap<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    /// Name of the value on the colour bar.
    pub value_label: &'a str,
    pub values: &'a [f32],
    pub cols: usize,
    pub rows: usize,
    pub x_range: (f64, f64),
    pub y_range: (f64, f64),
    pub colormap: Colormap,
    /// Fixed colour range; `None`: the data's finite range.
    pub range: Option<(f32, f32)>,
}

/// A heat map with axes and a colour bar, as an image.
pub fn heat_map_image(h: &HeatMap) -> Result<RgbaImage, RenderError> {
    register_font();
    let size = PLOT_SIZE;
    let n = h.rows * h.cols;
    if h.values.len() < n || n == 0 {
        return Err(RenderError::Invalid(format!(
            "heat map of {}x{} needs {} values, got {}",
            h.rows,
            h.cols,
            n,
            h.values.len()
        )));
    }
    let (lo, hi) = h
        .range
        .unwrap_or_else(|| super::density::finite_range(&h.values[..n]));
    let lut = Lut::new(h.colormap);
    let colour_of = |v: f32| {
        let c = lut.get(super::density::normalise(v, lo, hi));
        RGBColor(c[0], c[1], c[2])
    };
    let (x0, x1) = padded(h.x_range.0, h.x_range.1, 0.0);
    let (y0, y1) = padded(h.y_range.0, h.y_range.1, 0.0);
    let dx = (x1 - x0) / h.cols as f64;
    let dy = (y1 - y0) / h.rows as f64;
    let mut buf = vec![255u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let root = root.titled(h.title, ("sans-serif", 20)).map_err(plot_err)?;
        let (main, bar) = root.split_horizontally(size.0 - 110);
        let mut chart = ChartBuilder::on(&main)
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(plot_err)?;
        let (xs, ys) = (x1 - x0, y1 - y0);
        let fx = move |v: &f64| tick(*v, xs);
        let fy = move |v: &f64| tick(*v, ys);
        chart
            .configure_mesh()
            .disable_mesh()
            .x_label_formatter(&fx)
            .y_label_formatter(&fy)
            .x_desc(h.x_label)
            .y_desc(h.y_label)
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 15))
            .draw()
            .map_err(plot_err)?;
        chart
            .draw_series((0..n).map(|i| {
                let (r, c) = (i / h.cols, i % h.cols);
                let (xa, ya) = (x0 + c as f64 * dx, y0 + r as f64 * dy);
                Rectangle::new(
                    [(xa, ya), (xa + dx, ya + dy)],
                    colour_of(h.values[i]).filled(),
                )
            }))
            .map_err(plot_err)?;
        let (blo, bhi) = padded(lo as f64, hi as f64, 0.0);
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(12)
            .margin_bottom(56)
            .margin_right(8)
            .y_label_area_size(58)
            .build_cartesian_2d(0.0..1.0, blo..bhi)
            .map_err(plot_err)?;
        let bs = bhi - blo;
        let fb = move |v: &f64| tick(*v, bs);
        cb.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_label_formatter(&fb)
            .y_desc(h.value_label)
            .label_style(("sans-serif", 12))
            .axis_desc_style(("sans-serif", 13))
            .draw()
            .map_err(plot_err)?;
        let steps = 128;
        cb.draw_series((0..steps).map(|k| {
            let a = blo + (bhi - blo) * k as f64 / steps as f64;
            let b = blo + (bhi - blo) * (k + 1) as f64 / steps as f64;
            Rectangle::new(
                [(0.0, a), (1.0, b)],
                colour_of(((a + b) / 2.0) as f32).filled(),
            )
        }))
        .map_err(plot_err)?;
        root.present().map_err(plot_err)?;
    }
    Ok(rgb_to_rgba(&buf, size))
}
