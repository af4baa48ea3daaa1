//! Phase 5 drawing: environment frames on the draw-cycle (and the flip-book
//! assembled from them as they are drawn), and weight maps of every class
//! after growth and at the end of a run; [`weights`] the weight pictures
//! read from and written to files; [`files`] pictures as files (PNG, GIF,
//! the output checks); [`weights_anim`] the weights' flip-book of a run.

pub mod files;
pub mod weights;
pub mod weights_anim;

pub use files::{
    check_output, heat_map, line_plot, same_file, save_png, save_png_with, write_gif,
    write_gif_images, GifWriter, LazyGif,
};

use crate::engine::{Engine, EngineError};
use crate::model::Model;
use crate::network::Network;
use crate::render::frame::{environment_frame_styled, FrameStyle, PanelImage};
use crate::render::RenderError;
use crate::schedule::Schedule;
use crate::state::Stage;
use crate::world::World;
use image::RgbaImage;
use std::path::{Path, PathBuf};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum DrawError {
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error(transparent)]
    Engine(#[from] EngineError),
}

/// One panel to draw: area index, stage, fixed range.
#[derive(Clone, Debug)]
struct PanelSpec {
    area: usize,
    stage: Stage,
    range: Option<[f32; 2]>,
}

/// How long each frame shows in the flip-book.
const GIF_DELAY_MS: u32 = 80;

/// The file name of the environment frame of cycle `cycle` in a run whose
/// last cycle is `last_cycle`: `frame_NNNNNN.png`, the cycle zero-padded to
/// the digits of `last_cycle` (at least 6), so that the names of one run
/// sort in cycle order (`frame_0999990.png` before `frame_1000000.png`).
pub fn frame_file_name(cycle: u64, last_cycle: u64) -> String {
    let width = crate::record::cycle_digits(last_cycle);
    format!("frame_{cycle:0width$}.png")
}

/// What an environment frame shows: the world and a density plot per
/// panel (the model's `draw` panels, or every area's output).
pub struct FrameLayout {
    panels: Vec<PanelSpec>,
    style: FrameStyle,
}

impl FrameLayout {
    /// The layout of a validated model's frames.
    pub fn new(model: &Model, net: &Network) -> Self {
        let panels = if model.draw.panels.is_empty() {
            (0..net.areas.len())
                .map(|area| PanelSpec {
                    area,
                    stage: Stage::Output,
                    range: Some([0.0, 1.0]),
                })
                .collect()
        } else {
            model
                .draw
                .panels
                .iter()
                .filter_map(|p| {
                    Some(PanelSpec {
                        area: net.area_index(&p.area)?,
                        stage: p.stage.parse().ok()?,
                        range: p.range,
                    })
                })
                .collect()
        };
        FrameLayout {
            panels,
            style: FrameStyle::from_draw(&model.draw).with_title(model.name.clone()),
        }
    }

    /// The frame of the state after cycle `t` (all panels read at once).
    pub fn render(
        &self,
        t: u64,
        engine: &mut dyn Engine,
        world: &World,
        net: &Network,
    ) -> Result<RgbaImage, DrawError> {
        let items: Vec<_> = self.panels.iter().map(|p| (p.area, p.stage)).collect();
        let values = engine.read_stages(&items)?;
        let panels: Vec<_> = self
            .panels
            .iter()
            .zip(values)
            .map(|(p, values)| {
                let a = &net.areas[p.area];
                PanelImage::new(a.name.clone(), p.stage, a.width, a.height, values)
                    .with_range(p.range)
            })
            .collect();
        Ok(environment_frame_styled(
            &world.scene(),
            &panels,
            t,
            &self.style,
        ))
    }
}

/// Draws `DIR/frames/frame_NNNNNN.png` (see [`frame_file_name`]) on every
/// draw-cycle and streams the same frames into `DIR/animation.gif`.
pub struct FrameDrawer {
    dir: PathBuf,
    /// The run's last cycle, which sets the width of frame numbers.
    last_cycle: u64,
    schedule: Schedule,
    layout: FrameLayout,
    gif: LazyGif,
    frames: usize,
}

impl FrameDrawer {
    /// A drawer for a validated model: its `draw` panels, or every area's
    /// output when it names none. `out` is the run's output directory.
    pub fn new(model: &Model, net: &Network, out: &Path) -> Self {
        FrameDrawer {
            dir: out.join("frames"),
            last_cycle: model.cycles.saturating_sub(1),
            schedule: model.draw.schedule,
            layout: FrameLayout::new(model, net),
            gif: LazyGif::new(&out.join("animation.gif"), GIF_DELAY_MS),
            frames: 0,
        }
    }

    /// The run's last cycle, when it is not the model's `cycles - 1` (a
    /// resumed run told to go on past the original end): frame numbers are
    /// padded to its digits.
    pub fn with_last_cycle(mut self, last_cycle: u64) -> Self {
        self.last_cycle = last_cycle;
        self
    }

    /// Whether the draw-cycle fires at cycle `t`.
    pub fn fires(&self, t: u64) -> bool {
        self.schedule.fires(t)
    }

    /// Draws the frame of cycle `t` if the draw-cycle fires.
    pub fn draw(
        &mut self,
        t: u64,
        engine: &mut dyn Engine,
        world: &World,
        net: &Network,
    ) -> Result<(), DrawError> {
        if !self.schedule.fires(t) {
            return Ok(());
        }
        let img = self.layout.render(t, engine, world, net)?;
        if self.frames == 0 {
            std::fs::create_dir_all(&self.dir).map_err(|e| RenderError::io(&self.dir, e))?;
        }
        save_png(&img, &self.dir.join(frame_file_name(t, self.last_cycle)))?;
        self.gif.push(&img)?;
        self.frames += 1;
        Ok(())
    }

    /// Frames drawn so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Closes the flip-book.
    pub fn finish(self) -> Result<usize, DrawError> {
        Ok(self.gif.finish()?)
    }
}

/// Writes `DIR/figures/LINK.CLASS.TAG.png` (and the signed pair maps) for
/// the weights an engine holds now.
pub fn weight_figures(
    dir: &Path,
    net: &Network,
    engine: &mut dyn Engine,
    tag: &str,
) -> Result<Vec<PathBuf>, DrawError> {
    let weights = (0..net.classes.len())
        .map(|k| engine.read_weights(k))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(weights::write_weight_figures(
        net,
        Some(&weights),
        dir,
        tag,
    )?)
}

/// Renders frame `frame` (negative: from the end) of a recording
/// `DIR/record/AREA.STAGE.npy` (float32 `[frames, height, width]`) as a
/// density plot, labelled with the area, stage, range and recorded cycle.
///
/// Nothing is destroyed and nothing huge is allocated: `out` is checked
/// with [`crate::draw::check_output`] (never the recording itself); the
/// header is read first and checked against the file's length, the
/// picture's size against [`crate::render::MAX_PICTURE_SIDE`], and only
/// then is the one frame read.
pub fn density_from_recording(
    npy: &Path,
    frame: i64,
    style: &crate::render::density::DensityStyle,
    out: &Path,
) -> Result<(), String> {
    use crate::record::npy as rec;
    crate::draw::check_output(npy, out).map_err(|e| e.to_string())?;
    let header = rec::read_header(npy).map_err(|e| format!("{}: {e}", npy.display()))?;
    let [frames, height, width] = header.shape[..] else {
        return Err(format!(
            "{}: expected a [frames, height, width] recording, got shape {:?}",
            npy.display(),
            header.shape
        ));
    };
    header.check_complete(npy).map_err(|e| e.to_string())?;
    if frames == 0 {
        return Err(format!("{}: the recording has no frames", npy.display()));
    }
    if width == 0 || height == 0 {
        return Err(format!(
            "{}: the recording's frames are empty (shape {:?})",
            npy.display(),
            header.shape
        ));
    }
    let index = if frame < 0 {
        frames as i128 + frame as i128
    } else {
        frame as i128
    };
    if index < 0 || index >= frames as i128 {
        return Err(format!(
            "--frame {frame}: the recording has {frames} frames"
        ));
    }
    let i = index as usize;
    // AREA.STAGE from the file name; the recorded cycle from cycles.npy beside it.
    let stem = npy
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let (area, stage) = stem.split_once('.').unwrap_or((stem.as_str(), ""));
    let mut style = style.clone();
    if style.label.is_none() {
        style.label = Some(match stage.parse::<Stage>() {
            Ok(st) => crate::render::density::stage_label(area, st),
            Err(_) => stem.clone(),
        });
    }
    let cycle = npy.parent().map(|d| d.join("cycles.npy")).and_then(|p| {
        let h = rec::read_header(&p).ok()?;
        let c = rec::read_frame::<i64>(&p, &h, i).ok()?;
        c.first().copied()
    });
    if let (Some(c), Some(label)) = (cycle, style.label.as_mut()) {
        label.push_str(&format!(" (cycle {c})"));
    }
    let (pw, ph) = crate::render::density::density_picture_size(width, height, &style);
    crate::render::check_picture_size(
        &format!(
            "{}: the density plot of a {width} x {height} sheet",
            npy.display()
        ),
        pw,
        ph,
    )
    .map_err(|e| e.to_string())?;
    let values = rec::read_frame::<f32>(npy, &header, i).map_err(|e| e.to_string())?;
    let img = crate::render::density::density_plot(&values, width, height, &style);
    save_png(&img, out).map_err(|e| e.to_string())
}
