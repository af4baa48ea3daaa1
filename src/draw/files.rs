//! Pictures as files: PNGs and GIFs written whole (a temporary file
//! renamed into place), the checks that an output path destroys nothing,
//! and the plots saved. `crate::render` makes the pixels and bytes; this is
//! where they meet the file system.

use crate::render::gif::GifEncoder;
use crate::render::plot::{heat_map_image, line_plot_image, HeatMap};
use crate::render::{encode_png_with, PngSpeed, RenderError};
use image::RgbaImage;
use std::fs::File;
use std::io::{self, BufWriter};
use std::path::{Path, PathBuf};

/// Writes an image as a PNG through a temporary file and a rename, so a
/// reader never sees half a picture.
pub fn save_png(img: &RgbaImage, path: &Path) -> Result<(), RenderError> {
    save_png_with(img, path, PngSpeed::Compact)
}

/// [`save_png`] with a choice of compression.
pub fn save_png_with(img: &RgbaImage, path: &Path, speed: PngSpeed) -> Result<(), RenderError> {
    let bytes = encode_png_with(img, speed).map_err(|e| RenderError::Image {
        path: path.to_path_buf(),
        source: e,
    })?;
    crate::record::npy::write_atomic(path, &bytes).map_err(|e| RenderError::io(path, e))
}

/// Whether `a` and `b` name the same existing file: the same canonical
/// path, or (on Unix) the same device and inode, as a hard link does.
pub fn same_file(a: &Path, b: &Path) -> bool {
    if let (Ok(x), Ok(y)) = (a.canonicalize(), b.canonicalize()) {
        if x == y {
            return true;
        }
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.dev() == y.dev() && x.ino() == y.ino();
        }
    }
    false
}

/// The first bytes of every PNG file.
const PNG_SIGNATURE: &[u8; 8] = b"\x89PNG\r\n\x1a\n";

/// Refuses an output path whose writing would destroy something: the input
/// file itself (by any path to it), a directory, or an existing non-empty
/// file that is not a PNG picture (a recording, a weight file, notes). An
/// earlier picture at `out` is replaced, as a re-render should.
pub fn check_output(input: &Path, out: &Path) -> Result<(), RenderError> {
    if same_file(input, out) {
        return Err(RenderError::Invalid(format!(
            "--out {} is the input file {}; refusing to overwrite it (choose another --out)",
            out.display(),
            input.display()
        )));
    }
    let Ok(meta) = std::fs::metadata(out) else {
        return Ok(());
    };
    if meta.is_dir() {
        return Err(RenderError::Invalid(format!(
            "--out {} is a directory; give a file name ending in .png",
            out.display()
        )));
    }
    if meta.is_file() && meta.len() > 0 {
        let mut head = [0u8; 8];
        let is_png = File::open(out)
            .and_then(|mut f| io::Read::read_exact(&mut f, &mut head))
            .is_ok()
            && &head == PNG_SIGNATURE;
        if !is_png {
            return Err(RenderError::Invalid(format!(
                "--out {} exists and is not a PNG picture; refusing to replace it \
                 (remove it or choose another --out)",
                out.display()
            )));
        }
    } else if !meta.is_file() {
        return Err(RenderError::Invalid(format!(
            "--out {} is not a regular file",
            out.display()
        )));
    }
    Ok(())
}

/// Writes an animated GIF frame by frame, through a temporary file renamed
/// into place by [`GifWriter::finish`].
pub struct GifWriter {
    enc: GifEncoder<BufWriter<File>>,
    tmp: TempFile,
    out: PathBuf,
}

/// A temporary file removed when dropped, unless [`TempFile::keep`] was
/// called: a writer that fails or is dropped half-way (a bad frame, an
/// error in the loop that feeds it) leaves nothing behind.
struct TempFile(Option<PathBuf>);

impl TempFile {
    fn path(&self) -> &Path {
        self.0.as_deref().unwrap_or(Path::new(""))
    }

    /// The file stays (it was renamed into place).
    fn keep(mut self) {
        self.0 = None;
    }
}

impl Drop for TempFile {
    fn drop(&mut self) {
        if let Some(p) = self.0.take() {
            let _ = std::fs::remove_file(p);
        }
    }
}

impl GifWriter {
    /// A GIF of `width x height` (at most 65535 each) showing each frame for
    /// `delay_ms` (rounded to GIF's hundredths of a second, at least 20 ms).
    pub fn create(out: &Path, width: u32, height: u32, delay_ms: u32) -> Result<Self, RenderError> {
        crate::render::gif::check_size(width, height)?;
        let path = crate::record::npy::temp_path(out);
        let file = File::create(&path).map_err(|e| RenderError::io(&path, e))?;
        let tmp = TempFile(Some(path));
        let enc = GifEncoder::new(BufWriter::new(file), width, height, delay_ms)?;
        Ok(GifWriter {
            enc,
            tmp,
            out: out.to_path_buf(),
        })
    }

    /// Frames written so far.
    pub fn frames(&self) -> usize {
        self.enc.frames()
    }

    /// Appends a frame.
    pub fn push(&mut self, img: &RgbaImage) -> Result<(), RenderError> {
        self.enc.push(img)
    }

    /// Ends the file and moves it into place; returns the frame count.
    pub fn finish(self) -> Result<usize, RenderError> {
        let GifWriter { enc, tmp, out } = self;
        let (w, frames) = enc.finish()?;
        w.into_inner()
            .map_err(|e| RenderError::io(tmp.path(), e.into_error()))?;
        std::fs::rename(tmp.path(), &out).map_err(|e| RenderError::io(&out, e))?;
        tmp.keep();
        Ok(frames)
    }
}

/// A [`GifWriter`] made when the first frame is pushed, at that frame's
/// size: for drawing loops that learn the size from their first frame.
/// Without a frame nothing is written.
pub struct LazyGif {
    out: PathBuf,
    delay_ms: u32,
    writer: Option<GifWriter>,
}

impl LazyGif {
    pub fn new(out: &Path, delay_ms: u32) -> Self {
        LazyGif {
            out: out.to_path_buf(),
            delay_ms,
            writer: None,
        }
    }

    /// Appends a frame (the first one creates the file).
    pub fn push(&mut self, img: &RgbaImage) -> Result<(), RenderError> {
        let w = match &mut self.writer {
            Some(w) => w,
            None => self.writer.insert(GifWriter::create(
                &self.out,
                img.width(),
                img.height(),
                self.delay_ms,
            )?),
        };
        w.push(img)
    }

    /// Finishes the file, if a frame was pushed; the frames written.
    pub fn finish(self) -> Result<usize, RenderError> {
        self.writer.map_or(Ok(0), GifWriter::finish)
    }
}

/// Assembles PNG (or any image) frames into an animated GIF at `out`, each
/// shown `delay_ms`. The first frame sets the size. Frames are read one at
/// a time, so memory stays small however long the run.
pub fn write_gif(frame_paths: &[PathBuf], out: &Path, delay_ms: u32) -> Result<(), RenderError> {
    let Some(first) = frame_paths.first() else {
        return Err(RenderError::Invalid("no frames for the GIF".into()));
    };
    let load = |p: &Path| -> Result<RgbaImage, RenderError> {
        Ok(image::open(p)
            .map_err(|e| RenderError::Image {
                path: p.to_path_buf(),
                source: e,
            })?
            .to_rgba8())
    };
    let img = load(first)?;
    let mut w = GifWriter::create(out, img.width(), img.height(), delay_ms)?;
    w.push(&img)?;
    for p in &frame_paths[1..] {
        w.push(&load(p)?)?;
    }
    w.finish().map(|_| ())
}

/// [`write_gif`] for frames already in memory.
pub fn write_gif_images(
    frames: &[RgbaImage],
    out: &Path,
    delay_ms: u32,
) -> Result<(), RenderError> {
    let Some(first) = frames.first() else {
        return Err(RenderError::Invalid("no frames for the GIF".into()));
    };
    let mut w = GifWriter::create(out, first.width(), first.height(), delay_ms)?;
    for f in frames {
        w.push(f)?;
    }
    w.finish().map(|_| ())
}

/// Writes a line plot as a PNG (see [`line_plot_image`]).
pub fn line_plot<S: AsRef<str>>(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[(S, Vec<(f64, f64)>)],
) -> Result<(), RenderError> {
    save_png(&line_plot_image(title, x_label, y_label, series)?, path)
}

/// Writes a heat map as a PNG (see [`heat_map_image`]).
pub fn heat_map(path: &Path, h: &HeatMap) -> Result<(), RenderError> {
    save_png(&heat_map_image(h)?, path)
}
