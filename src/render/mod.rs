//! Pictures, drawn off-screen on the CPU (thesis Section 3.2, Figures 20-24
//! and 39): density plots of any stage, the environment frame, the
//! flip-book GIF, weight maps, and plots with axes. Text comes from the font
//! shipped in `assets/fonts/`. See `docs/pictures.md`.

pub mod colormap;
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
pub use gif::{write_gif, write_gif_images, GifWriter, LazyGif};
pub use plot::{heat_map, line_plot, HeatMap};
pub use weights::{
    connectivity_matrix, connectivity_matrix_styled, mesh_of_meshes, mesh_of_meshes_styled,
    render_weights_file, write_weight_figures, WeightMap, WeightStyle,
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
