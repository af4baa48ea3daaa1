//! Observers the experiments share. Every experiment that runs a
//! simulation runs it with [`Simulation::run_until`], the one run loop;
//! what it measures is an [`Observer`] that fires on the cycles it looks
//! at, so the cycles between run in one go.

use super::ExperimentError;
use crate::draw::LazyGif;
use crate::render::frame::{environment_frame_styled, FrameStyle, PanelImage};
use crate::simulation::{Observer, Simulation};
use crate::state::Stage;
use image::RgbaImage;

/// Which cycles something happens on.
pub type Cycles<'a> = Box<dyn Fn(u64) -> bool + 'a>;

/// One panel of an environment frame: a stage of an area, in a fixed range.
#[derive(Clone, Debug)]
pub struct Panel {
    pub label: String,
    pub area: usize,
    pub stage: Stage,
    /// Width and height in nodes.
    pub size: (usize, usize),
    pub range: [f32; 2],
}

impl Panel {
    pub fn new(
        label: impl Into<String>,
        area: usize,
        stage: Stage,
        size: (usize, usize),
        range: [f32; 2],
    ) -> Self {
        Panel {
            label: label.into(),
            area,
            stage,
            size,
            range,
        }
    }
}

/// Draws environment frames (the scene and some panels): keeps the
/// frames of the cycles `keep` names and pushes those of the cycles the
/// flip-book's schedule names onto the flip-book.
pub struct FrameGrabber<'a> {
    panels: Vec<Panel>,
    style: FrameStyle,
    keep: Cycles<'a>,
    flip_book: Option<(LazyGif, Cycles<'a>)>,
    /// The kept frames with their cycles.
    frames: Vec<(u64, RgbaImage)>,
}

impl<'a> FrameGrabber<'a> {
    pub fn new(panels: Vec<Panel>, style: FrameStyle, keep: impl Fn(u64) -> bool + 'a) -> Self {
        FrameGrabber {
            panels,
            style,
            keep: Box::new(keep),
            flip_book: None,
            frames: Vec::new(),
        }
    }

    /// Also writes a flip-book of the cycles `every` names.
    pub fn with_flip_book(mut self, gif: LazyGif, every: impl Fn(u64) -> bool + 'a) -> Self {
        self.flip_book = Some((gif, Box::new(every)));
        self
    }

    fn flips(&self, t: u64) -> bool {
        self.flip_book.as_ref().is_some_and(|(_, every)| every(t))
    }

    /// Finishes the flip-book; the kept frames with their cycles.
    pub fn finish(self) -> Result<Vec<(u64, RgbaImage)>, ExperimentError> {
        if let Some((gif, _)) = self.flip_book {
            gif.finish().map_err(ExperimentError::failed)?;
        }
        Ok(self.frames)
    }
}

impl Observer for FrameGrabber<'_> {
    type Error = ExperimentError;

    fn fires(&self, t: u64) -> bool {
        (self.keep)(t) || self.flips(t)
    }

    fn observe(&mut self, t: u64, sim: &mut Simulation) -> Result<(), ExperimentError> {
        let asked: Vec<_> = self.panels.iter().map(|p| (p.area, p.stage)).collect();
        let values = sim.engine.read_stages(&asked)?;
        let panels: Vec<PanelImage> = self
            .panels
            .iter()
            .zip(values)
            .map(|(p, v)| {
                PanelImage::new(p.label.clone(), p.stage, p.size.0, p.size.1, v)
                    .with_range(Some(p.range))
            })
            .collect();
        let img = environment_frame_styled(&sim.world.scene(), &panels, t, &self.style);
        if self.flips(t) {
            if let Some((gif, _)) = &mut self.flip_book {
                gif.push(&img).map_err(ExperimentError::failed)?;
            }
        }
        if (self.keep)(t) {
            self.frames.push((t, img));
        }
        Ok(())
    }
}
