//! Pictures, drawn off-screen on the CPU (thesis Section 3.2, Figures 20-24
//! and 39): density plots of any stage, the environment frame, the
//! flip-book GIF, weight maps, and plots with axes. Text comes from the font
//! shipped in `assets/fonts/`. See `docs/pictures.md`.

pub mod colormap;
pub mod compose;
pub mod density;
pub mod frame;
pub mod gif;
pub mod plot;
pub mod raster;
pub mod text;
pub mod weights;

pub use colormap::{Colormap, Lut, Rgb};
pub use density::{density_plot, stage_label, DensityStyle, ValueRange};
pub use frame::{
    environment_frame, environment_frame_styled, frame_layout, world_view, FrameStyle, PanelImage,
    WorldTransform,
};
pub use gif::GifEncoder;
pub use plot::{heat_map_image, line_plot_image, HeatMap};
pub use weights::{
    connectivity_matrix, connectivity_matrix_styled, mesh_of_meshes, mesh_of_meshes_styled,
    WeightMap, WeightStyle,
};

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ImageEncoder, RgbaImage};
use std::io;
use std::path::{Path, PathBuf};

/// Errors of drawing and writing pictures.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("{path}: {source}")]
    Image {
        path: PathBuf,
        #[source]
        source: image::ImageError,
    },
    #[error("GIF: {0}")]
    Gif(String),
    #[error("plot: {0}")]
    Plot(String),
    #[error(transparent)]
    Npz(#[from] crate::record::npz::NpzError),
    #[error("{0}")]
    Invalid(String),
}

impl RenderError {
    pub(crate) fn io(path: &Path, source: io::Error) -> Self {
        RenderError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// The longest side, in pixels, of a picture rendered from a file (`nsp
/// render`): a larger one is refused before anything is drawn, so a file
/// declaring a huge sheet or matrix cannot ask for gigabytes of memory.
/// A picture of the limit takes 1 GiB as RGBA.
pub const MAX_PICTURE_SIDE: u64 = 16384;

/// The most `(sink, source)` node pairs a weight map is drawn for (it holds
/// a value and a flag per pair): as many as the pixels of the largest
/// picture.
pub const MAX_WEIGHT_PAIRS: u64 = MAX_PICTURE_SIDE * MAX_PICTURE_SIDE;

/// Refuses a `width x height` picture larger than [`MAX_PICTURE_SIDE`] on a
/// side, saying what it would need; `what` names it (`the density plot of
/// a 20000 x 1 sheet`).
pub fn check_picture_size(what: &str, width: u64, height: u64) -> Result<(), RenderError> {
    if width <= MAX_PICTURE_SIDE && height <= MAX_PICTURE_SIDE {
        return Ok(());
    }
    let bytes = (width as u128 * height as u128 * 4).min(u64::MAX as u128) as u64;
    Err(RenderError::Invalid(format!(
        "{what} would be {width} x {height} pixels and need {} of memory; \
         nsp draws pictures of at most {MAX_PICTURE_SIDE} x {MAX_PICTURE_SIDE} pixels",
        crate::record::npy::fmt_bytes(bytes)
    )))
}

/// How hard PNG writing compresses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum PngSpeed {
    /// zlib's default level with the Sub filter: about 4x smaller than
    /// `Fast` on environment frames, a few ms for an 836x352 frame.
    #[default]
    Compact,
    /// Fastest deflate with adaptive filtering (about 2 ms a frame).
    Fast,
}

/// PNG bytes of an opaque image (stored as 8-bit RGB).
pub fn encode_png_with(img: &RgbaImage, speed: PngSpeed) -> Result<Vec<u8>, image::ImageError> {
    let rgb: Vec<u8> = img
        .as_raw()
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    let (c, f) = match speed {
        PngSpeed::Compact => (CompressionType::Default, FilterType::Sub),
        PngSpeed::Fast => (CompressionType::Fast, FilterType::Adaptive),
    };
    let mut out = Vec::with_capacity(rgb.len() / 8);
    PngEncoder::new_with_quality(&mut out, c, f).write_image(
        &rgb,
        img.width(),
        img.height(),
        image::ExtendedColorType::Rgb8,
    )?;
    Ok(out)
}

/// [`encode_png_with`] at [`PngSpeed::Compact`].
pub fn encode_png(img: &RgbaImage) -> Result<Vec<u8>, image::ImageError> {
    encode_png_with(img, PngSpeed::Compact)
}
