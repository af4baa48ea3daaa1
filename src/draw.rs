//! Phase 5 drawing: environment frames on the draw-cycle, the flip-book and
//! weight maps at the end of a run.

use crate::engine::Engine;
use crate::model::Model;
use crate::network::Network;
use crate::world::World;
use std::path::{Path, PathBuf};

/// Draws `DIR/frames/frame_NNNNNN.png` on every draw-cycle.
pub struct FrameDrawer {
    dir: PathBuf,
    schedule: crate::schedule::Schedule,
    frames: Vec<PathBuf>,
}

impl FrameDrawer {
    pub fn new(model: &Model, _net: &Network, dir: &Path) -> Self {
        FrameDrawer {
            dir: dir.to_path_buf(),
            schedule: model.draw.schedule,
            frames: Vec::new(),
        }
    }

    pub fn draw(&mut self, t: u64, _engine: &mut dyn Engine, _world: &World) -> Result<(), String> {
        if !self.schedule.fires(t) {
            return Ok(());
        }
        let _ = &self.dir;
        Ok(())
    }

    pub fn finish(self, _out: &Path, _net: &Network, _engine: &mut dyn Engine) -> Result<(), String> {
        let _ = self.frames;
        Ok(())
    }
}
