//! `nsp render density` and `nsp render weights`: pictures of saved
//! recordings and weight files.

use super::{regular_input, InputError};
use crate::{ColormapArg, RenderCommand, ShapeArg};
use std::path::PathBuf;

/// Renders what the subcommand names.
pub fn render(command: RenderCommand) -> anyhow::Result<()> {
    match command {
        RenderCommand::Weights {
            file,
            out,
            animate: true,
            class,
            ..
        } => weights_animate(file, out, class),
        RenderCommand::Weights {
            file,
            out,
            source,
            sink,
            ..
        } => weights(file, out, source, sink),
        RenderCommand::Density {
            file,
            frame,
            out,
            shape,
            colormap,
            range,
        } => density(file, frame, out, shape, colormap, range),
    }
}

fn weights(
    file: PathBuf,
    out: Option<PathBuf>,
    source: Option<(usize, usize)>,
    sink: Option<(usize, usize)>,
) -> anyhow::Result<()> {
    regular_input(&file)?;
    let out = out.unwrap_or_else(|| file.with_extension("png"));
    nsp::draw::weights::render_weights_file(&file, &out, source, sink)
        .map_err(|e| InputError(e.to_string()))?;
    eprintln!("nsp: {}", out.display());
    Ok(())
}

fn weights_animate(
    run: PathBuf,
    out: Option<PathBuf>,
    class: Option<String>,
) -> anyhow::Result<()> {
    let made = nsp::draw::weights_anim::animate_weights(&run, class.as_deref(), out.as_deref())
        .map_err(|e| InputError(e.to_string()))?;
    for a in made {
        eprintln!("nsp: {} ({} frames)", a.gif.display(), a.cycles.len());
    }
    Ok(())
}

fn density(
    file: PathBuf,
    frame: i64,
    out: Option<PathBuf>,
    shape: ShapeArg,
    colormap: ColormapArg,
    range: Option<(f32, f32)>,
) -> anyhow::Result<()> {
    regular_input(&file)?;
    use nsp::render::density::{DensityStyle, ValueRange};
    let range = match range {
        None => ValueRange::PerFrame,
        Some((lo, hi)) => ValueRange::Fixed(lo, hi),
    };
    let style = DensityStyle {
        shape: match shape {
            ShapeArg::Circle => nsp::model::NodeShape::Circle,
            ShapeArg::Square => nsp::model::NodeShape::Square,
        },
        colormap: match colormap {
            ColormapArg::Grey => nsp::model::Colormap::Grey,
            ColormapArg::Viridis => nsp::model::Colormap::Viridis,
        },
        range,
        label: None,
        cell: None,
    };
    let out = out.unwrap_or_else(|| file.with_extension("png"));
    nsp::draw::density_from_recording(&file, frame, &style, &out).map_err(InputError)?;
    eprintln!("nsp: {}", out.display());
    Ok(())
}
