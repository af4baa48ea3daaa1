//! The phase-5 observers of `nsp run`: the numeric guard, the recorder, the
//! frame drawer and the checkpointer, each an [`Observer`] of the one run
//! loop ([`Simulation::run_until`]).

use super::RunError;
use crate::draw::FrameDrawer;
use crate::engine::NonFinite;
use crate::model::Model;
use crate::network::Network;
use crate::record::recorder::Recorder;
use crate::simulation::{Observer, Simulation};
use crate::state::State;
use crate::world::WorldState;
use std::cell::RefCell;
use std::path::PathBuf;
use std::rc::Rc;

impl Observer for Recorder {
    type Error = RunError;
    fn fires(&self, t: u64) -> bool {
        Recorder::fires(self, t)
    }
    fn observe(&mut self, t: u64, sim: &mut Simulation) -> Result<(), RunError> {
        Ok(self.record(t, sim.engine.as_mut(), &sim.world)?)
    }
}

/// The frame drawer with the network it draws.
pub struct Drawing<'a> {
    pub drawer: &'a mut FrameDrawer,
    pub net: &'a Network,
}

impl Observer for Drawing<'_> {
    type Error = RunError;
    fn fires(&self, t: u64) -> bool {
        self.drawer.fires(t)
    }
    fn observe(&mut self, t: u64, sim: &mut Simulation) -> Result<(), RunError> {
        Ok(self
            .drawer
            .draw(t, sim.engine.as_mut(), &sim.world, self.net)?)
    }
}

/// How often the state is scanned for NaN and infinity.
pub const GUARD_EVERY: u64 = 16;

/// A state the run can go back to: the one it started from, or the last
/// checkpoint's.
pub struct Snapshot {
    /// The next cycle to run from it.
    pub cycle: u64,
    pub state: State,
    pub world: WorldState,
}

impl Snapshot {
    pub fn take(sim: &mut Simulation) -> Result<Snapshot, RunError> {
        Ok(Snapshot {
            cycle: sim.cycle,
            state: sim.engine.state()?,
            world: sim.world.state(),
        })
    }
}

/// Scans the state every [`GUARD_EVERY`] cycles, at the end and before
/// every checkpoint. When it finds a NaN or infinity it goes back to the
/// last snapshot and replays (the engines are deterministic, so the replay
/// is the same run) one cycle at a time from the last clean scan, to name
/// the first cycle, area, stage and node that went bad.
pub struct Guard<'a> {
    pub net: &'a Network,
    /// The first cycle of the run and one past its last.
    pub start: u64,
    pub end: u64,
    pub checkpoint_every: Option<u64>,
    /// The last state known clean, to replay from (the checkpointer
    /// renews it).
    pub snapshot: Rc<RefCell<Snapshot>>,
    /// The last cycle after which a scan found the state clean.
    clean_after: Option<u64>,
}

impl<'a> Guard<'a> {
    pub fn new(
        net: &'a Network,
        end: u64,
        checkpoint_every: Option<u64>,
        snapshot: Rc<RefCell<Snapshot>>,
    ) -> Self {
        let start = snapshot.borrow().cycle;
        Guard {
            net,
            start,
            end,
            checkpoint_every,
            snapshot,
            clean_after: None,
        }
    }

    /// Replays from the snapshot to find the first cycle after which the
    /// state holds a non-finite value; `bad_after` is one it is known to.
    fn first_bad_cycle(
        &self,
        sim: &mut Simulation,
        bad_after: u64,
    ) -> Result<(u64, NonFinite), RunError> {
        let snapshot = self.snapshot.borrow();
        sim.engine.set_state(&snapshot.state)?;
        sim.world
            .try_set_state(&snapshot.world)
            .map_err(|e| RunError::Output(e.to_string()))?;
        sim.cycle = snapshot.cycle;
        // Up to the last clean scan in one go, then cycle by cycle.
        if let Some(clean) = self.clean_after.filter(|&c| c >= sim.cycle) {
            while sim.cycle <= clean {
                sim.advance(clean + 1, |_| false)?;
            }
        }
        while sim.cycle <= bad_after {
            sim.step()?;
            if let Some(f) = sim.engine.find_non_finite()? {
                return Ok((sim.cycle - 1, f));
            }
        }
        Err(RunError::Output(format!(
            "the replay from cycle {} did not reproduce the non-finite value seen after cycle {bad_after}",
            snapshot.cycle
        )))
    }
}

impl Observer for Guard<'_> {
    type Error = RunError;
    fn fires(&self, t: u64) -> bool {
        (t + 1 - self.start).is_multiple_of(GUARD_EVERY)
            || t + 1 == self.end
            || self
                .checkpoint_every
                .is_some_and(|n| (t + 1).is_multiple_of(n))
    }
    fn observe(&mut self, t: u64, sim: &mut Simulation) -> Result<(), RunError> {
        if sim.engine.find_non_finite()?.is_none() {
            self.clean_after = Some(t);
            return Ok(());
        }
        let (first, f) = self.first_bad_cycle(sim, t)?;
        Err(RunError::NonFinite(f.describe(self.net, first)))
    }
}

/// Writes `DIR/checkpoints/cycle_N/` every `every` cycles (when set) and
/// when asked to, and keeps the state it wrote as the guard's snapshot.
pub struct Checkpointer<'a> {
    pub dir: PathBuf,
    pub model: &'a Model,
    pub net: &'a Network,
    pub every: Option<u64>,
    pub snapshot: Rc<RefCell<Snapshot>>,
    /// One past the run's last cycle (the width of the names).
    pub end: u64,
    /// The newest checkpoint written.
    pub last: Option<PathBuf>,
}

impl Checkpointer<'_> {
    /// Writes a checkpoint of the state before cycle `sim.cycle`.
    pub fn write(&mut self, sim: &mut Simulation) -> Result<(), RunError> {
        let snap = Snapshot::take(sim)?;
        // The engine's switches, not the run's copy of the network (whose
        // switches are all on): learning or updating turned off through
        // the library stays off on resume.
        let switches = crate::record::checkpoint::Switches::of(&sim.engine.parameters());
        // Rewired classes are written with the links the engine holds.
        let net = sim.network_now(self.net);
        let plastic = sim.plasticity.as_ref().map_or(&[][..], |p| &p.classes[..]);
        let name = crate::record::checkpoint::dir_name(snap.cycle, self.end);
        let path = self.dir.join(name);
        crate::record::checkpoint::write_at_plastic(
            &path,
            self.model,
            &net,
            (snap.cycle, &snap.state, &snap.world),
            &switches,
            plastic,
        )?;
        self.last = Some(path);
        *self.snapshot.borrow_mut() = snap;
        Ok(())
    }
}

impl Observer for Checkpointer<'_> {
    type Error = RunError;
    fn fires(&self, t: u64) -> bool {
        self.every.is_some_and(|n| (t + 1).is_multiple_of(n))
    }
    fn observe(&mut self, _t: u64, sim: &mut Simulation) -> Result<(), RunError> {
        self.write(sim)
    }
}
