//! Recorders (phase 5): stages of areas, cycle numbers and arm angles as
//! `.npy` files under `DIR/record/`, appended frame by frame and flushed in
//! chunks, so a killed run leaves files that load with a consistent shape.

use super::npy::{NpyAppender, NpyError};
use crate::engine::{Engine, EngineError};
use crate::model::RecordItem;
use crate::network::Network;
use crate::schedule::Schedule;
use crate::world::World;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum RecordError {
    #[error("recording {path}: {source}")]
    Npy { path: PathBuf, source: NpyError },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Engine(#[from] EngineError),
}

/// Flush the headers at least this often, so a killed run loses little.
const FLUSH_EVERY: Duration = Duration::from_secs(2);

/// Appends the recorded stages of every recorded cycle.
pub struct Recorder {
    schedule: Schedule,
    items: Vec<(RecordItem, NpyAppender<f32>)>,
    cycles: NpyAppender<i64>,
    angles: Option<NpyAppender<f32>>,
    last_flush: Instant,
}

fn npy_err(path: &Path) -> impl FnOnce(NpyError) -> RecordError + '_ {
    move |source| RecordError::Npy {
        path: path.to_path_buf(),
        source,
    }
}

impl Recorder {
    /// Creates `dir/cycles.npy`, one `AREA.STAGE.npy` per item and, when the
    /// world has an arm, `arm.angles.npy`.
    pub fn create(
        dir: &Path,
        net: &Network,
        world: &World,
        items: &[RecordItem],
        schedule: Schedule,
    ) -> Result<Self, RecordError> {
        std::fs::create_dir_all(dir).map_err(|source| RecordError::Io {
            path: dir.to_path_buf(),
            source,
        })?;
        let mut recorders = Vec::with_capacity(items.len());
        for &item in items {
            let area = &net.areas[item.area];
            let path = dir.join(format!("{}.{}.npy", area.name, item.stage));
            let app =
                NpyAppender::create(&path, &[area.height, area.width]).map_err(npy_err(&path))?;
            recorders.push((item, app));
        }
        let cpath = dir.join("cycles.npy");
        let cycles = NpyAppender::create(&cpath, &[]).map_err(npy_err(&cpath))?;
        let angles = match world.arm() {
            Some(arm) => {
                let p = dir.join("arm.angles.npy");
                Some(NpyAppender::create(&p, &[arm.angles().len()]).map_err(npy_err(&p))?)
            }
            None => None,
        };
        Ok(Recorder {
            schedule,
            items: recorders,
            cycles,
            angles,
            last_flush: Instant::now(),
        })
    }

    /// Whether cycle `t` is recorded.
    pub fn fires(&self, t: u64) -> bool {
        self.schedule.fires(t)
    }

    /// Records the state after cycle `t` if the schedule fires.
    pub fn record(
        &mut self,
        t: u64,
        engine: &mut dyn Engine,
        world: &World,
    ) -> Result<(), RecordError> {
        if !self.fires(t) {
            return Ok(());
        }
        for (item, app) in &mut self.items {
            let values = engine.read_stage(item.area, item.stage)?;
            app.append(&values).map_err(npy_err(app.path()))?;
        }
        if let (Some(app), Some(arm)) = (&mut self.angles, world.arm()) {
            app.append(arm.angles()).map_err(npy_err(app.path()))?;
        }
        // The cycle numbers go last: a reader that trusts cycles.npy sees only
        // frames whose stages were all written.
        self.cycles
            .append(&[t as i64])
            .map_err(npy_err(self.cycles.path()))?;
        if self.last_flush.elapsed() >= FLUSH_EVERY {
            self.flush()?;
        }
        Ok(())
    }

    /// Writes every file's header with the frames appended so far.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        for (_, app) in &mut self.items {
            app.flush().map_err(npy_err(app.path()))?;
        }
        if let Some(app) = &mut self.angles {
            app.flush().map_err(npy_err(app.path()))?;
        }
        self.cycles.flush().map_err(npy_err(self.cycles.path()))?;
        self.last_flush = Instant::now();
        Ok(())
    }

    /// Frames recorded so far.
    pub fn frames(&self) -> u64 {
        self.cycles.frames()
    }
}
