//! The eye (thesis Section 4.1.1, Figures 32-33; equations.md section 6): a
//! view rectangle of the world scan-converted onto a retina of any size.
//!
//! Orientation: retina node `(x, y)` has index `y * width + x`; column
//! `x = 0` is the left of the view and row `y = 0` its **top** (image
//! convention), so the retina shown as an image looks like the world.
//!
//! Coverage: each node's output is the fraction of its view-space cell
//! covered by the union of the shapes (arm capsules, discs, rectangles), in
//! [0, 1]. It is computed by scan lines, the thesis' "scan-line
//! conversion": every sample row crosses each convex shape in one interval;
//! the intervals of a row are clipped to the view, sorted and merged (so
//! overlaps count once), and only the cells under a merged interval are
//! touched. Shapes are skipped on rows outside their bounding box.
//! - `supersample = s >= 1`: `s x s` point samples per cell at the centres
//!   of an `s x s` stratification of the cell; the output is the fraction of
//!   samples inside.
//! - `supersample = 0` **\[decision\]**: [`EXACT_ROWS`] sample rows per cell
//!   (midpoint rule in y), each row's covered length computed exactly in x.
//!   The error is far below 1% of a cell for shapes wider than a few rows.

use super::geometry::Shape;
use crate::model;
use crate::schedule::Schedule;

/// Sample rows per cell of the `supersample = 0` ("exact") mode.
pub const EXACT_ROWS: usize = 32;

/// An eye bound to its retina area.
#[derive(Clone, Debug)]
pub struct Eye {
    /// Index of the retina (input) area.
    pub area: usize,
    /// Lower-left corner of the view rectangle (world units).
    pub origin: [f32; 2],
    /// Width and height of the view rectangle (world units).
    pub size: [f32; 2],
    /// Retina width and height in nodes.
    pub width: usize,
    pub height: usize,
    /// Samples per cell side; 0 means exact-x scan lines.
    pub supersample: u32,
    pub schedule: Schedule,
}

impl Eye {
    pub fn new(area: usize, cfg: &model::Eye, width: usize, height: usize) -> Eye {
        Eye {
            area,
            origin: cfg.origin,
            size: cfg.size,
            width,
            height,
            supersample: cfg.supersample,
            schedule: cfg.schedule,
        }
    }

    /// An eye with explicit geometry (tests, tools).
    pub fn with_view(
        origin: [f32; 2],
        size: [f32; 2],
        width: usize,
        height: usize,
        supersample: u32,
    ) -> Eye {
        Eye {
            area: 0,
            origin,
            size,
            width,
            height,
            supersample,
            schedule: Schedule::every_cycle(),
        }
    }

    /// World-space rectangle `[x0, y0, x1, y1]` of retina cell `(x, y)`.
    pub fn cell_rect(&self, x: usize, y: usize) -> [f32; 4] {
        let cw = self.size[0] / self.width as f32;
        let ch = self.size[1] / self.height as f32;
        let top = self.origin[1] + self.size[1];
        [
            self.origin[0] + x as f32 * cw,
            top - (y + 1) as f32 * ch,
            self.origin[0] + (x + 1) as f32 * cw,
            top - y as f32 * ch,
        ]
    }

    /// The retina image of `shapes`: `width * height` values in [0, 1].
    pub fn image(&self, shapes: &[Shape]) -> Vec<f32> {
        let mut out = vec![0.0; self.width * self.height];
        self.scan(shapes, &mut out);
        out
    }

    /// Scan-converts `shapes` into `out` (`width * height` values; a
    /// shorter slice gets only its first rows).
    pub fn scan(&self, shapes: &[Shape], out: &mut [f32]) {
        out.iter_mut().for_each(|o| *o = 0.0);
        let (w, h) = (self.width, self.height);
        if w == 0 || h == 0 || !(self.size[0] > 0.0 && self.size[1] > 0.0) {
            return;
        }
        let exact = self.supersample == 0;
        let s = if exact {
            EXACT_ROWS
        } else {
            self.supersample as usize
        };
        let x0 = self.origin[0] as f64;
        let x1 = x0 + self.size[0] as f64;
        let top = self.origin[1] as f64 + self.size[1] as f64;
        let row_step = self.size[1] as f64 / (h * s) as f64;
        let cw = self.size[0] as f64 / w as f64;
        // Point-sample columns: x_k = x0 + (k + 0.5) * col_step.
        let cols = w * s;
        let col_step = cw / s as f64;
        let boxes: Vec<[f32; 4]> = shapes.iter().map(Shape::bbox).collect();
        let rows = (h * s).min(out.len() / w * s);
        let mut spans: Vec<(f32, f32)> = Vec::with_capacity(2 * shapes.len());
        for r in 0..rows {
            let y = (top - (r as f64 + 0.5) * row_step) as f32;
            spans.clear();
            for (shape, b) in shapes.iter().zip(&boxes) {
                if y < b[1] || y > b[3] || b[2] < x0 as f32 || b[0] > x1 as f32 {
                    continue;
                }
                if let Some((a, b)) = shape.row_span(y) {
                    let a = (a as f64).max(x0);
                    let b = (b as f64).min(x1);
                    if a <= b {
                        spans.push((a as f32, b as f32));
                    }
                }
            }
            if spans.is_empty() {
                continue;
            }
            spans.sort_by(|p, q| p.0.total_cmp(&q.0));
            let row = &mut out[(r / s) * w..(r / s + 1) * w];
            let mut cur = spans[0];
            for i in 1..=spans.len() {
                if i < spans.len() && spans[i].0 <= cur.1 {
                    cur.1 = cur.1.max(spans[i].1);
                    continue;
                }
                let (a, b) = (cur.0 as f64, cur.1 as f64);
                if exact {
                    add_length(row, (a - x0) / cw, (b - x0) / cw);
                } else {
                    let ka = ((a - x0) / col_step - 0.5).ceil().max(0.0);
                    let kb = ((b - x0) / col_step - 0.5).floor().min(cols as f64 - 1.0);
                    if ka <= kb {
                        add_samples(row, ka as usize, kb as usize, s);
                    }
                }
                if i < spans.len() {
                    cur = spans[i];
                }
            }
        }
        let norm = if exact {
            1.0 / s as f32
        } else {
            1.0 / (s * s) as f32
        };
        for o in out.iter_mut() {
            *o = (*o * norm).min(1.0);
        }
    }
}

/// Adds the covered length of `[fa, fb]` (in cell units, `0..=w`) to each
/// cell of a row.
fn add_length(row: &mut [f32], fa: f64, fb: f64) {
    let w = row.len();
    let fa = fa.clamp(0.0, w as f64);
    let fb = fb.clamp(0.0, w as f64);
    if fb <= fa {
        return;
    }
    let ca = (fa.floor() as usize).min(w - 1);
    let cb = (fb.floor() as usize).min(w - 1);
    if ca == cb {
        row[ca] += (fb - fa) as f32;
        return;
    }
    row[ca] += (ca as f64 + 1.0 - fa) as f32;
    for c in row.iter_mut().take(cb).skip(ca + 1) {
        *c += 1.0;
    }
    row[cb] += (fb - cb as f64) as f32;
}

/// Adds one count per covered sample column `ka..=kb` (`s` columns a cell).
fn add_samples(row: &mut [f32], ka: usize, kb: usize, s: usize) {
    let w = row.len();
    let (ca, cb) = ((ka / s).min(w - 1), (kb / s).min(w - 1));
    for (c, cell) in row.iter_mut().enumerate().take(cb + 1).skip(ca) {
        let first = ka.max(c * s);
        let last = kb.min(c * s + s - 1);
        if last >= first {
            *cell += (last - first + 1) as f32;
        }
    }
}
