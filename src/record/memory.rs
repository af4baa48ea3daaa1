//! Recordings kept in memory: what the library and the Python package
//! return from a run, the same frames `nsp run --record` writes to `.npy`.

use crate::engine::{Engine, EngineError};
use crate::model::RecordItem;
use crate::network::Network;
use crate::schedule::Schedule;
use crate::simulation::{Observer, Simulation};
use crate::world::World;

/// The stages of some areas after every cycle a schedule fires on, frame
/// after frame (C order, `[frames, height, width]` per item).
pub struct MemoryRecorder {
    schedule: Schedule,
    /// Each item with its frames, concatenated.
    pub items: Vec<(RecordItem, Vec<f32>)>,
    /// The cycle of each frame.
    pub cycles: Vec<i64>,
    /// The arm's joint angles per frame, when the world has an arm.
    pub angles: Option<Vec<f32>>,
}

impl MemoryRecorder {
    pub fn new(items: &[RecordItem], schedule: Schedule, world: &World) -> Self {
        MemoryRecorder {
            schedule,
            items: items.iter().map(|&i| (i, Vec::new())).collect(),
            cycles: Vec::new(),
            angles: world.arm().map(|_| Vec::new()),
        }
    }

    /// Bytes that recording `cycles` cycles from `start` would hold: to
    /// refuse a request that cannot fit before running it.
    pub fn bytes_for(
        items: &[RecordItem],
        schedule: Schedule,
        net: &Network,
        start: u64,
        cycles: u64,
    ) -> u128 {
        let frames = (start..start.saturating_add(cycles))
            .take(1 << 24)
            .filter(|&t| schedule.fires(t))
            .count() as u128;
        // Beyond 2^24 cycles, scale the count found in the first 2^24.
        let frames = if cycles > 1 << 24 {
            frames * cycles as u128 / (1u128 << 24)
        } else {
            frames
        };
        let per_frame: u128 = items
            .iter()
            .map(|i| net.areas[i.area].nodes() as u128 * 4)
            .sum::<u128>()
            + 8;
        frames * per_frame
    }

    /// Frames recorded so far.
    pub fn frames(&self) -> usize {
        self.cycles.len()
    }

    fn record(
        &mut self,
        t: u64,
        engine: &mut dyn Engine,
        world: &World,
    ) -> Result<(), EngineError> {
        let asked: Vec<_> = self.items.iter().map(|(i, _)| (i.area, i.stage)).collect();
        for ((_, frames), values) in self.items.iter_mut().zip(engine.read_stages(&asked)?) {
            frames.extend_from_slice(&values);
        }
        if let (Some(angles), Some(arm)) = (&mut self.angles, world.arm()) {
            angles.extend_from_slice(arm.angles());
        }
        self.cycles.push(t as i64);
        Ok(())
    }
}

impl Observer for MemoryRecorder {
    type Error = EngineError;
    fn fires(&self, t: u64) -> bool {
        self.schedule.fires(t)
    }
    fn observe(&mut self, t: u64, sim: &mut Simulation) -> Result<(), EngineError> {
        self.record(t, sim.engine.as_mut(), &sim.world)
    }
}
