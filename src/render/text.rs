//! Text in pictures, from DejaVu Sans shipped in `assets/fonts/` and
//! embedded in the binary, rasterised with `ab_glyph`. Rasterised glyphs
//! are cached per size, so labels cost a few microseconds each.

use super::colormap::Rgb;
use ab_glyph::{Font, FontRef, GlyphId, PxScale, ScaleFont};
use image::RgbaImage;
use std::collections::HashMap;
use std::sync::{Arc, Mutex, OnceLock};

/// DejaVu Sans 2.37 (Bitstream Vera licence, `assets/fonts/LICENSE-DejaVu.txt`).
pub static FONT_BYTES: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// The shipped font.
pub fn font() -> &'static FontRef<'static> {
    static FONT: OnceLock<FontRef<'static>> = OnceLock::new();
    FONT.get_or_init(|| FontRef::try_from_slice(FONT_BYTES).expect("shipped font parses"))
}

struct Glyph {
    id: GlyphId,
    advance: f32,
    /// Left and top of the bitmap relative to the pen on the baseline.
    left: i32,
    top: i32,
    w: u32,
    h: u32,
    coverage: Vec<u8>,
}

type Cache = Mutex<HashMap<(char, u32), Arc<Glyph>>>;

fn cache() -> &'static Cache {
    static CACHE: OnceLock<Cache> = OnceLock::new();
    CACHE.get_or_init(|| Mutex::new(HashMap::new()))
}

fn glyph(c: char, px: f32) -> Arc<Glyph> {
    let key = (c, px.to_bits());
    if let Some(g) = cache().lock().unwrap().get(&key) {
        return g.clone();
    }
    let f = font();
    let scale = PxScale::from(px);
    let id = f.glyph_id(c);
    let advance = f.as_scaled(scale).h_advance(id);
    let mut g = Glyph {
        id,
        advance,
        left: 0,
        top: 0,
        w: 0,
        h: 0,
        coverage: Vec::new(),
    };
    if let Some(outline) =
        f.outline_glyph(id.with_scale_and_position(scale, ab_glyph::point(0.0, 0.0)))
    {
        let bb = outline.px_bounds();
        g.left = bb.min.x.floor() as i32;
        g.top = bb.min.y.floor() as i32;
        g.w = (bb.max.x.ceil() - bb.min.x.floor()).max(0.0) as u32;
        g.h = (bb.max.y.ceil() - bb.min.y.floor()).max(0.0) as u32;
        g.coverage = vec![0; (g.w * g.h) as usize];
        let (w, h) = (g.w, g.h);
        let cov = &mut g.coverage;
        outline.draw(|x, y, c| {
            if x < w && y < h {
                cov[(y * w + x) as usize] = (c.clamp(0.0, 1.0) * 255.0).round() as u8;
            }
        });
    }
    let g = Arc::new(g);
    cache().lock().unwrap().insert(key, g.clone());
    g
}

/// Height of a line of text of pixel size `px` (ascent + descent).
pub fn line_height(px: f32) -> u32 {
    let s = font().as_scaled(PxScale::from(px));
    (s.ascent() - s.descent()).ceil() as u32
}

/// Width in pixels of `text` at pixel size `px`.
pub fn text_width(text: &str, px: f32) -> u32 {
    let s = font().as_scaled(PxScale::from(px));
    let mut pen = 0.0f32;
    let mut prev: Option<GlyphId> = None;
    for c in text.chars() {
        let g = glyph(c, px);
        if let Some(p) = prev {
            pen += s.kern(p, g.id);
        }
        pen = pen.round() + g.advance;
        prev = Some(g.id);
    }
    pen.ceil() as u32
}

/// Draws `text` with its line box's top-left at `(x, y)`, blending `colour`
/// over the image; parts outside the image are clipped. Returns the width
/// drawn.
pub fn draw_text(img: &mut RgbaImage, x: i32, y: i32, px: f32, colour: Rgb, text: &str) -> u32 {
    let s = font().as_scaled(PxScale::from(px));
    let baseline = y + s.ascent().round() as i32;
    let (iw, ih) = (img.width() as i32, img.height() as i32);
    let mut pen = 0.0f32;
    let mut prev: Option<GlyphId> = None;
    for c in text.chars() {
        let g = glyph(c, px);
        if let Some(p) = prev {
            pen += s.kern(p, g.id);
        }
        pen = pen.round();
        let gx = x + pen as i32 + g.left;
        let gy = baseline + g.top;
        for row in 0..g.h as i32 {
            let py = gy + row;
            if py < 0 || py >= ih {
                continue;
            }
            for col in 0..g.w as i32 {
                let px_ = gx + col;
                if px_ < 0 || px_ >= iw {
                    continue;
                }
                let a = g.coverage[(row as u32 * g.w + col as u32) as usize];
                if a == 0 {
                    continue;
                }
                let p = img.get_pixel_mut(px_ as u32, py as u32);
                let a = a as u32;
                for (d, &c) in p.0.iter_mut().zip(&colour) {
                    *d = ((*d as u32 * (255 - a) + c as u32 * a + 127) / 255) as u8;
                }
            }
        }
        pen += g.advance;
        prev = Some(g.id);
    }
    pen.ceil() as u32
}
