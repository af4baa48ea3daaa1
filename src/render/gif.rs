//! The flip-book: environment frames assembled into an animated GIF that
//! loops forever. Frames are mapped to a fixed 256-colour palette (a 6x6x6
//! colour cube plus 40 extra greys, so the thesis grey scale keeps 46
//! levels) through a lookup table, which costs about a millisecond a frame
//! where a learned palette would cost tens; only the rectangle that changed
//! since the previous frame is stored, so static parts (world bounds,
//! labels) cost nothing after the first frame. This module encodes into
//! any writer; the files are `crate::draw`'s.

use super::frame::FRAME_BG;
use super::RenderError;
use image::RgbaImage;
use std::borrow::Cow;
use std::io::Write;
use std::sync::OnceLock;

struct Palette {
    /// 256 RGB triples.
    rgb: Vec<u8>,
    /// Nearest index for 5-bit-per-channel colours.
    lut: Vec<u8>,
    /// Nearest index for exact greys.
    grey: [u8; 256],
}

fn nearest(rgb: &[u8], c: [i32; 3]) -> u8 {
    let mut best = (i32::MAX, 0u8);
    for (i, p) in rgb.chunks_exact(3).enumerate() {
        let d: i32 = (0..3).map(|k| (p[k] as i32 - c[k]).pow(2)).sum();
        if d < best.0 {
            best = (d, i as u8);
        }
    }
    best.1
}

fn palette() -> &'static Palette {
    static P: OnceLock<Palette> = OnceLock::new();
    P.get_or_init(|| {
        let mut rgb = Vec::with_capacity(768);
        for r in 0..6u32 {
            for g in 0..6u32 {
                for b in 0..6u32 {
                    rgb.extend_from_slice(&[(r * 51) as u8, (g * 51) as u8, (b * 51) as u8]);
                }
            }
        }
        for i in 0..46u32 {
            if i % 9 != 0 {
                let v = ((i * 255) as f32 / 45.0).round() as u8;
                rgb.extend_from_slice(&[v, v, v]);
            }
        }
        debug_assert_eq!(rgb.len(), 768);
        let mut lut = vec![0u8; 1 << 15];
        for (i, slot) in lut.iter_mut().enumerate() {
            let c = [(i >> 10) & 31, (i >> 5) & 31, i & 31].map(|v| ((v << 3) | 4) as i32);
            *slot = nearest(&rgb, c);
        }
        let mut grey = [0u8; 256];
        for (v, slot) in grey.iter_mut().enumerate() {
            *slot = nearest(&rgb, [v as i32; 3]);
        }
        Palette { rgb, lut, grey }
    })
}

/// Palette indices of an image (`w x h` of the first frame: larger images
/// are cropped, smaller ones padded with the frame background).
fn indices(img: &RgbaImage, w: u32, h: u32) -> Vec<u8> {
    let p = palette();
    let bg = {
        let [r, g, b] = FRAME_BG;
        p.lut[((r as usize >> 3) << 10) | ((g as usize >> 3) << 5) | (b as usize >> 3)]
    };
    let mut out = vec![bg; (w * h) as usize];
    let cw = img.width().min(w) as usize;
    let ch = img.height().min(h) as usize;
    let raw = img.as_raw();
    let stride = img.width() as usize * 4;
    for y in 0..ch {
        let src = &raw[y * stride..y * stride + cw * 4];
        let dst = &mut out[y * w as usize..y * w as usize + cw];
        for (d, s) in dst.iter_mut().zip(src.chunks_exact(4)) {
            *d = if s[0] == s[1] && s[1] == s[2] {
                p.grey[s[0] as usize]
            } else {
                p.lut[((s[0] as usize >> 3) << 10)
                    | ((s[1] as usize >> 3) << 5)
                    | (s[2] as usize >> 3)]
            };
        }
    }
    out
}

/// Encodes an animated GIF frame by frame into any writer (the file
/// around it is the command layer's: `crate::draw::GifWriter`).
pub struct GifEncoder<W: Write> {
    enc: gif::Encoder<W>,
    width: u32,
    height: u32,
    delay: u16,
    prev: Option<Vec<u8>>,
    frames: usize,
}

impl<W: Write> GifEncoder<W> {
    /// A GIF of `width x height` (at most 65535 each) showing each frame for
    /// `delay_ms` (rounded to GIF's hundredths of a second, at least 20 ms).
    pub fn new(sink: W, width: u32, height: u32, delay_ms: u32) -> Result<Self, RenderError> {
        check_size(width, height)?;
        let gif_err = |e: gif::EncodingError| RenderError::Gif(e.to_string());
        let mut enc = gif::Encoder::new(sink, width as u16, height as u16, &palette().rgb)
            .map_err(gif_err)?;
        enc.set_repeat(gif::Repeat::Infinite).map_err(gif_err)?;
        Ok(GifEncoder {
            enc,
            width,
            height,
            delay: (delay_ms.div_ceil(10)).clamp(2, u16::MAX as u32) as u16,
            prev: None,
            frames: 0,
        })
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Appends a frame.
    pub fn push(&mut self, img: &RgbaImage) -> Result<(), RenderError> {
        let (w, h) = (self.width, self.height);
        let idx = indices(img, w, h);
        // The rectangle that differs from the previous frame.
        let (mut x0, mut y0, mut x1, mut y1) = (0u32, 0u32, w, h);
        if let Some(prev) = &self.prev {
            let (mut ax, mut ay, mut bx, mut by) = (w, h, 0u32, 0u32);
            for y in 0..h {
                let r = (y * w) as usize..((y + 1) * w) as usize;
                let (a, b) = (&idx[r.clone()], &prev[r]);
                if a == b {
                    continue;
                }
                let first = a.iter().zip(b).position(|(p, q)| p != q).unwrap() as u32;
                let last = a.iter().zip(b).rposition(|(p, q)| p != q).unwrap() as u32;
                ax = ax.min(first);
                bx = bx.max(last + 1);
                ay = ay.min(y);
                by = y + 1;
            }
            if bx == 0 {
                (ax, ay, bx, by) = (0, 0, 1, 1);
            }
            (x0, y0, x1, y1) = (ax, ay, bx, by);
        }
        let buf: Vec<u8> = if (x0, y0, x1, y1) == (0, 0, w, h) {
            idx.clone()
        } else {
            (y0..y1)
                .flat_map(|y| {
                    idx[(y * w + x0) as usize..(y * w + x1) as usize]
                        .iter()
                        .copied()
                })
                .collect()
        };
        let frame = gif::Frame {
            delay: self.delay,
            dispose: gif::DisposalMethod::Keep,
            left: x0 as u16,
            top: y0 as u16,
            width: (x1 - x0) as u16,
            height: (y1 - y0) as u16,
            buffer: Cow::Owned(buf),
            ..gif::Frame::default()
        };
        self.enc
            .write_frame(&frame)
            .map_err(|e| RenderError::Gif(e.to_string()))?;
        self.prev = Some(idx);
        self.frames += 1;
        Ok(())
    }

    /// Ends the GIF; the writer and the frame count.
    pub fn finish(self) -> Result<(W, usize), RenderError> {
        let frames = self.frames;
        let w = self
            .enc
            .into_inner()
            .map_err(|e| RenderError::Gif(e.to_string()))?;
        Ok((w, frames))
    }
}

/// Refuses a GIF size GIF cannot hold (each side 1..=65535).
pub fn check_size(width: u32, height: u32) -> Result<(), RenderError> {
    if width == 0 || height == 0 || width > u16::MAX as u32 || height > u16::MAX as u32 {
        return Err(RenderError::Invalid(format!("GIF size {width}x{height}")));
    }
    Ok(())
}
