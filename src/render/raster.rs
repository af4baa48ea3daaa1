//! Small software rasteriser for opaque RGBA images: rectangles, antialiased
//! discs and thick segments, dashed outlines.

use super::colormap::Rgb;
use image::{Rgba, RgbaImage};

/// A pixel rectangle: left, top, width, height.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct PxRect {
    pub x: u32,
    pub y: u32,
    pub w: u32,
    pub h: u32,
}

impl PxRect {
    pub fn new(x: u32, y: u32, w: u32, h: u32) -> Self {
        PxRect { x, y, w, h }
    }
    /// Whether pixel `(px, py)` lies inside.
    pub fn contains(&self, px: u32, py: u32) -> bool {
        px >= self.x && py >= self.y && px < self.x + self.w && py < self.y + self.h
    }
}

/// An opaque image filled with `colour`.
pub fn canvas(w: u32, h: u32, colour: Rgb) -> RgbaImage {
    RgbaImage::from_pixel(w, h, Rgba([colour[0], colour[1], colour[2], 255]))
}

/// Fills the part of `[x, x + w) x [y, y + h)` inside the image.
pub fn fill_rect(img: &mut RgbaImage, x: i64, y: i64, w: i64, h: i64, colour: Rgb) {
    let x0 = x.max(0);
    let y0 = y.max(0);
    let x1 = (x + w).min(img.width() as i64);
    let y1 = (y + h).min(img.height() as i64);
    if x0 >= x1 || y0 >= y1 {
        return;
    }
    let px = [colour[0], colour[1], colour[2], 255];
    let stride = img.width() as usize * 4;
    let buf: &mut [u8] = img.as_mut();
    for yy in y0..y1 {
        let row = &mut buf[yy as usize * stride..(yy as usize + 1) * stride];
        for p in row[x0 as usize * 4..x1 as usize * 4].chunks_exact_mut(4) {
            p.copy_from_slice(&px);
        }
    }
}

/// Blends `colour` with coverage `a` in `[0, 1]` over pixel `(x, y)`.
#[inline]
pub fn blend(img: &mut RgbaImage, x: i64, y: i64, colour: Rgb, a: f32) {
    if a <= 0.0 || x < 0 || y < 0 || x >= img.width() as i64 || y >= img.height() as i64 {
        return;
    }
    let p = img.get_pixel_mut(x as u32, y as u32);
    let a = a.min(1.0);
    for (d, &c) in p.0.iter_mut().zip(&colour) {
        *d = (*d as f32 + (c as f32 - *d as f32) * a + 0.5) as u8;
    }
}

/// A one-colour outline `t` pixels thick just inside the rectangle.
pub fn rect_outline(img: &mut RgbaImage, x: i64, y: i64, w: i64, h: i64, t: i64, colour: Rgb) {
    fill_rect(img, x, y, w, t, colour);
    fill_rect(img, x, y + h - t, w, t, colour);
    fill_rect(img, x, y, t, h, colour);
    fill_rect(img, x + w - t, y, t, h, colour);
}

/// A dashed outline of the rectangle with corners `(x0, y0)`, `(x1, y1)`.
pub fn dashed_rect(
    img: &mut RgbaImage,
    p0: [f32; 2],
    p1: [f32; 2],
    dash: u32,
    t: u32,
    colour: Rgb,
) {
    let (x0, x1) = (
        p0[0].min(p1[0]).round() as i64,
        p0[0].max(p1[0]).round() as i64,
    );
    let (y0, y1) = (
        p0[1].min(p1[1]).round() as i64,
        p0[1].max(p1[1]).round() as i64,
    );
    let d = dash.max(1) as i64;
    let t = t.max(1) as i64;
    let mut x = x0;
    while x <= x1 {
        let len = d.min(x1 - x + 1);
        fill_rect(img, x, y0, len, t, colour);
        fill_rect(img, x, y1 - t + 1, len, t, colour);
        x += 2 * d;
    }
    let mut y = y0;
    while y <= y1 {
        let len = d.min(y1 - y + 1);
        fill_rect(img, x0, y, t, len, colour);
        fill_rect(img, x1 - t + 1, y, t, len, colour);
        y += 2 * d;
    }
}

/// An antialiased disc of radius `r` centred at `c` (pixel units, pixel
/// centres at `+0.5`).
pub fn disc(img: &mut RgbaImage, c: [f32; 2], r: f32, colour: Rgb) {
    let x0 = (c[0] - r - 1.0).floor() as i64;
    let x1 = (c[0] + r + 1.0).ceil() as i64;
    let y0 = (c[1] - r - 1.0).floor() as i64;
    let y1 = (c[1] + r + 1.0).ceil() as i64;
    for y in y0..=y1 {
        for x in x0..=x1 {
            let dx = x as f32 + 0.5 - c[0];
            let dy = y as f32 + 0.5 - c[1];
            let d = (dx * dx + dy * dy).sqrt();
            blend(img, x, y, colour, (r + 0.5 - d).clamp(0.0, 1.0));
        }
    }
}

/// An antialiased thick segment from `a` to `b` with round caps: every
/// pixel within `r` of the segment.
pub fn capsule(img: &mut RgbaImage, a: [f32; 2], b: [f32; 2], r: f32, colour: Rgb) {
    let x0 = (a[0].min(b[0]) - r - 1.0).floor() as i64;
    let x1 = (a[0].max(b[0]) + r + 1.0).ceil() as i64;
    let y0 = (a[1].min(b[1]) - r - 1.0).floor() as i64;
    let y1 = (a[1].max(b[1]) + r + 1.0).ceil() as i64;
    let (vx, vy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = vx * vx + vy * vy;
    for y in y0.max(0)..=y1.min(img.height() as i64 - 1) {
        for x in x0.max(0)..=x1.min(img.width() as i64 - 1) {
            let px = x as f32 + 0.5 - a[0];
            let py = y as f32 + 0.5 - a[1];
            let s = if len2 > 0.0 {
                ((px * vx + py * vy) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let dx = px - s * vx;
            let dy = py - s * vy;
            let d = (dx * dx + dy * dy).sqrt();
            blend(img, x, y, colour, (r + 0.5 - d).clamp(0.0, 1.0));
        }
    }
}

/// Copies `src` into `dst` with its top-left at `(x, y)` (clipped).
pub fn blit(dst: &mut RgbaImage, src: &RgbaImage, x: u32, y: u32) {
    let w = src.width().min(dst.width().saturating_sub(x)) as usize;
    if w == 0 {
        return;
    }
    let h = src.height().min(dst.height().saturating_sub(y)) as usize;
    let ds = dst.width() as usize * 4;
    let ss = src.width() as usize * 4;
    let sbuf: &[u8] = src.as_raw();
    let dbuf: &mut [u8] = dst.as_mut();
    for row in 0..h {
        let d0 = (y as usize + row) * ds + x as usize * 4;
        let s0 = row * ss;
        dbuf[d0..d0 + w * 4].copy_from_slice(&sbuf[s0..s0 + w * 4]);
    }
}
