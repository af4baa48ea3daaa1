//! Whole pictures from smaller ones: rows with captions, stacks (the
//! experiments' multi-panel figures).

use super::raster::{blit, canvas};
use super::text::draw_text;
use image::RgbaImage;

/// Images in rows, left-aligned, with a gap, on a light background; an
/// optional caption line above each row.
pub fn image_grid(rows: &[(Option<String>, Vec<RgbaImage>)], gap: u32) -> RgbaImage {
    let cap_h = 18u32;
    let row_w = |r: &Vec<RgbaImage>| r.iter().map(|i| i.width() + gap).sum::<u32>() + gap;
    let row_h = |r: &Vec<RgbaImage>| r.iter().map(|i| i.height()).max().unwrap_or(0);
    let w = rows.iter().map(|r| row_w(&r.1)).max().unwrap_or(1);
    let h = rows
        .iter()
        .map(|r| row_h(&r.1) + gap + if r.0.is_some() { cap_h } else { 0 })
        .sum::<u32>()
        + gap;
    let mut out = canvas(w, h, [250, 250, 250]);
    let mut y = gap;
    for (cap, imgs) in rows {
        if let Some(c) = cap {
            draw_text(&mut out, gap as i32, y as i32, 14.0, [20, 20, 20], c);
            y += cap_h;
        }
        let mut x = gap;
        for img in imgs {
            blit(&mut out, img, x, y);
            x += img.width() + gap;
        }
        y += row_h(imgs) + gap;
    }
    out
}

/// Images stacked top to bottom on a white background, left-aligned.
pub fn stack_vertically(images: &[RgbaImage]) -> RgbaImage {
    let w = images.iter().map(|i| i.width()).max().unwrap_or(1);
    let h = images.iter().map(|i| i.height()).sum::<u32>().max(1);
    let mut out = canvas(w, h, [255, 255, 255]);
    let mut y = 0;
    for img in images {
        blit(&mut out, img, 0, y);
        y += img.height();
    }
    out
}
