//! Phase 5 drawing: environment frames on the draw-cycle (and the flip-book
//! assembled from them as they are drawn), and weight maps of every class
//! after growth and at the end of a run.

use crate::engine::{Engine, EngineError};
use crate::model::Model;
use crate::network::Network;
use crate::render::frame::{environment_frame_styled, FrameStyle, PanelImage};
use crate::render::gif::LazyGif;
use crate::render::{save_png, RenderError};
use crate::schedule::Schedule;
use crate::state::Stage;
use crate::world::World;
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

/// Draws `DIR/frames/frame_NNNNNN.png` on every draw-cycle and streams the
/// same frames into `DIR/animation.gif`.
pub struct FrameDrawer {
    dir: PathBuf,
    schedule: Schedule,
    panels: Vec<PanelSpec>,
    style: FrameStyle,
    gif: LazyGif,
    frames: usize,
}

impl FrameDrawer {
    /// A drawer for a validated model: its `draw` panels, or every area's
    /// output when it names none. `out` is the run's output directory.
    pub fn new(model: &Model, net: &Network, out: &Path) -> Self {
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
        FrameDrawer {
            dir: out.join("frames"),
            schedule: model.draw.schedule,
            panels,
            style: FrameStyle::from_draw(&model.draw).with_title(model.name.clone()),
            gif: LazyGif::new(&out.join("animation.gif"), GIF_DELAY_MS),
            frames: 0,
        }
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
        let mut panels = Vec::with_capacity(self.panels.len());
        for p in &self.panels {
            let a = &net.areas[p.area];
            let values = engine.read_stage(p.area, p.stage)?;
            panels.push(
                PanelImage::new(a.name.clone(), p.stage, a.width, a.height, values)
                    .with_range(p.range),
            );
        }
        let img = environment_frame_styled(&world.scene(), &panels, t, &self.style);
        if self.frames == 0 {
            std::fs::create_dir_all(&self.dir).map_err(|e| RenderError::io(&self.dir, e))?;
        }
        save_png(&img, &self.dir.join(format!("frame_{t:06}.png")))?;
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
    Ok(crate::render::weights::write_weight_figures(
        net,
        Some(&weights),
        dir,
        tag,
    )?)
}

/// Renders frame `frame` (negative: from the end) of a recording
/// `DIR/record/AREA.STAGE.npy` (float32 `[frames, height, width]`) as a
/// density plot, labelled with the area, stage, range and recorded cycle.
pub fn density_from_recording(
    npy: &Path,
    frame: i64,
    style: &crate::render::density::DensityStyle,
    out: &Path,
) -> Result<(), String> {
    let a = crate::record::npy::read_npy::<f32>(npy).map_err(|e| e.to_string())?;
    let [frames, height, width] = a.shape[..] else {
        return Err(format!(
            "{}: expected a [frames, height, width] recording, got shape {:?}",
            npy.display(),
            a.shape
        ));
    };
    if frames == 0 {
        return Err(format!("{}: the recording has no frames", npy.display()));
    }
    let index = if frame < 0 {
        frames as i64 + frame
    } else {
        frame
    };
    if index < 0 || index >= frames as i64 {
        return Err(format!(
            "--frame {frame}: the recording has {frames} frames"
        ));
    }
    let i = index as usize;
    let n = width * height;
    let values = &a.data[i * n..(i + 1) * n];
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
    let cycle = npy
        .parent()
        .map(|d| d.join("cycles.npy"))
        .and_then(|p| crate::record::npy::read_npy::<i64>(&p).ok())
        .and_then(|c| c.data.get(i).copied());
    if let (Some(c), Some(label)) = (cycle, style.label.as_mut()) {
        label.push_str(&format!(" (cycle {c})"));
    }
    let img = crate::render::density::density_plot(values, width, height, &style);
    save_png(&img, out).map_err(|e| e.to_string())
}
