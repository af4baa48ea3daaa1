//! One closed-loop simulation: an engine, the world, and the phase order of
//! a cycle (equations.md section 5). Recording and drawing (phase 5) are the
//! caller's: it reads the state after [`Simulation::step`] returns.

use crate::engine::{Engine, EngineError};
use crate::model::Model;
use crate::state::Stage;
use crate::world::{MoveOutcome, World};

/// What happened in the world during one cycle, for reports and tests.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CycleEvents {
    /// The arm's move, if its output-effect cycle fired.
    pub arm: Option<MoveOutcome>,
}

/// An engine coupled to its world.
pub struct Simulation {
    pub engine: Box<dyn Engine>,
    pub world: World,
    /// The next cycle to run.
    pub cycle: u64,
}

impl Simulation {
    /// A simulation at cycle 0. The world comes from the (validated) model;
    /// the engine must have been built from the same model's network.
    pub fn new(model: &Model, engine: Box<dyn Engine>) -> Self {
        Simulation {
            engine,
            world: World::new(model),
            cycle: 0,
        }
    }

    /// Phases 1-4 of the next cycle: world input, neural, learning, output
    /// effect. Advances `cycle`.
    pub fn step(&mut self) -> Result<CycleEvents, EngineError> {
        let t = self.cycle;
        // 1. World input: oscillators and the eye write their input areas.
        for (area, values) in self.world.input_phase(t) {
            self.engine.set_output(area, &values)?;
        }
        // 2-3. Neural and learning phases on the engine.
        self.engine.step(t)?;
        // 4. Output effect: the arm reads its sender area and moves.
        let mut events = CycleEvents::default();
        if self.world.arm_fires(t) {
            if let Some(sender) = self.world.sender_area() {
                let out = self.engine.read_stage(sender, Stage::Output)?;
                events.arm = self.world.output_effect(&out);
            }
        }
        self.cycle = t + 1;
        Ok(events)
    }
}
