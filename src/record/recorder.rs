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
    /// A recording file could not be written; names the file and the
    /// OS error once.
    #[error("recording {}: {}", path.display(), npy_reason(source))]
    Npy { path: PathBuf, source: NpyError },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Engine(#[from] EngineError),
}

/// What went wrong with a file, without repeating its path.
fn npy_reason(e: &NpyError) -> String {
    match e {
        NpyError::Io { source, .. } => source.to_string(),
        other => other.to_string(),
    }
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

    /// Records the state after cycle `t` if the schedule fires. On a write
    /// error every file is rolled back to the frames all of them hold.
    pub fn record(
        &mut self,
        t: u64,
        engine: &mut dyn Engine,
        world: &World,
    ) -> Result<(), RecordError> {
        if !self.fires(t) {
            return Ok(());
        }
        let result = self.append(t, engine, world);
        if result.is_err() {
            self.roll_back();
        }
        result
    }

    fn append(
        &mut self,
        t: u64,
        engine: &mut dyn Engine,
        world: &World,
    ) -> Result<(), RecordError> {
        let asked: Vec<_> = self.items.iter().map(|(i, _)| (i.area, i.stage)).collect();
        let values = engine.read_stages(&asked)?;
        for ((_, app), values) in self.items.iter_mut().zip(values) {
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

    /// Makes every file a consistent array of the frames recorded so far:
    /// first all frames onto disk, then all headers. If any step fails, every
    /// file goes back to the frames all of them hold whole, so the
    /// recordings agree with each other and with `cycles.npy` whatever the
    /// fault (a full disk, a file size limit).
    pub fn flush(&mut self) -> Result<(), RecordError> {
        let result = self.try_flush();
        if result.is_err() {
            self.roll_back();
        }
        self.last_flush = Instant::now();
        result
    }

    fn try_flush(&mut self) -> Result<(), RecordError> {
        for_each_file(self, |f| f.write_frames())?;
        for_each_file(self, |f| f.commit())
    }

    /// After a failed append or flush: every file to the frames all of
    /// them hold whole on disk. Best effort; a file whose roll-back fails
    /// still loads with the frames its header counts.
    pub fn roll_back(&mut self) {
        let mut common = u64::MAX;
        let _ = for_each_file(self, |f| {
            common = common.min(f.frames_on_disk());
            Ok(())
        });
        let _ = for_each_file(self, |f| {
            let _ = f.roll_back(common);
            Ok(())
        });
    }

    /// Frames recorded so far.
    pub fn frames(&self) -> u64 {
        self.cycles.frames()
    }
}

impl Drop for Recorder {
    /// A recorder dropped on any path (an error, a panic's unwinding)
    /// leaves consistent files.
    fn drop(&mut self) {
        let _ = self.flush();
    }
}

/// A file of the recording, whatever its element type.
trait RecordingFile {
    fn write_frames(&mut self) -> Result<(), NpyError>;
    fn commit(&mut self) -> Result<(), NpyError>;
    fn frames_on_disk(&mut self) -> u64;
    fn roll_back(&mut self, frames: u64) -> Result<(), NpyError>;
    fn path(&self) -> &Path;
}

impl<T: super::npy::NpyElement> RecordingFile for NpyAppender<T> {
    fn write_frames(&mut self) -> Result<(), NpyError> {
        NpyAppender::write_frames(self)
    }
    fn commit(&mut self) -> Result<(), NpyError> {
        NpyAppender::commit(self)
    }
    fn frames_on_disk(&mut self) -> u64 {
        NpyAppender::frames_on_disk(self)
    }
    fn roll_back(&mut self, frames: u64) -> Result<(), NpyError> {
        NpyAppender::roll_back(self, frames)
    }
    fn path(&self) -> &Path {
        NpyAppender::path(self)
    }
}

/// Calls `f` on every file, `cycles.npy` last (a reader that trusts it sees
/// only frames whose stages were all written); stops at the first error.
fn for_each_file(
    r: &mut Recorder,
    mut f: impl FnMut(&mut dyn RecordingFile) -> Result<(), NpyError>,
) -> Result<(), RecordError> {
    let mut files: Vec<&mut dyn RecordingFile> = Vec::new();
    for (_, app) in &mut r.items {
        files.push(app);
    }
    if let Some(app) = &mut r.angles {
        files.push(app);
    }
    files.push(&mut r.cycles);
    for file in files {
        f(&mut *file).map_err(|source| RecordError::Npy {
            path: file.path().to_path_buf(),
            source,
        })?;
    }
    Ok(())
}
