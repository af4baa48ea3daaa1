//! One closed-loop simulation: an engine, the world, and the phase order of
//! a cycle (equations.md section 5). Recording and drawing (phase 5) are the
//! caller's: it reads the state after [`Simulation::step`] returns.

use crate::engine::{Engine, EngineError};
use crate::homeostasis::Homeostasis;
use crate::model::Model;
use crate::network::Network;
use crate::schedule::Schedule;
use crate::state::Stage;
use crate::world::{MoveOutcome, World};
use thiserror::Error;

/// What happened in the world during one cycle, for reports and tests.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CycleEvents {
    /// The arm's move, if its output-effect cycle fired.
    pub arm: Option<MoveOutcome>,
}

/// Node outputs held at a value (thesis 3.2: "clamping the nodes to a
/// specific output"; equations.md section 9). In every cycle its schedule
/// fires on, a clamp overrides the nodes' output after the world input and
/// after the cycle's update, so the next cycle's links, the arm and the
/// recorded `output` stage all see the clamped value; the other stages
/// keep what the update computed.
#[derive(Clone, Debug, PartialEq)]
pub struct Clamp {
    pub area: usize,
    /// Node indices (`y * width + x`) in the area.
    pub nodes: Vec<usize>,
    pub value: f32,
    /// The cycles it holds (every cycle for [`Clamp::new`]).
    pub schedule: Schedule,
}

/// A clamp that does not fit the network.
#[derive(Debug, Error)]
#[error("{0}")]
pub struct ClampError(pub String);

impl Clamp {
    /// A clamp of `nodes` of area `area` (by name) checked against `net`.
    pub fn new(
        net: &Network,
        area: &str,
        nodes: Vec<usize>,
        value: f32,
    ) -> Result<Clamp, ClampError> {
        let Some(a) = net.area_index(area) else {
            let names: Vec<_> = net.areas.iter().map(|a| a.name.as_str()).collect();
            return Err(ClampError(format!(
                "no area named \"{area}\" (areas: {})",
                names.join(", ")
            )));
        };
        let n = net.areas[a].nodes();
        if let Some(bad) = nodes.iter().find(|&&i| i >= n) {
            return Err(ClampError(format!(
                "node {bad} is outside area {area}, which has {n} nodes"
            )));
        }
        if !value.is_finite() {
            return Err(ClampError(format!(
                "a clamp value must be finite (got {value})"
            )));
        }
        Ok(Clamp {
            area: a,
            nodes,
            value,
            schedule: Schedule::every_cycle(),
        })
    }

    /// The same clamp, holding only on the cycles `schedule` fires on.
    pub fn on(self, schedule: Schedule) -> Clamp {
        Clamp { schedule, ..self }
    }
}

/// The clamps of a validated model by the model's own areas (the engine's
/// network is grown from it, so area indices and widths agree).
fn model_clamps(model: &Model) -> Vec<Clamp> {
    model
        .clamps
        .iter()
        .filter_map(|c| {
            let a = model.area_index(&c.area)?;
            Some(Clamp {
                area: a,
                nodes: c.node_indices(model.areas[a].width()),
                value: c.value,
                schedule: c.schedule,
            })
        })
        .collect()
}

/// An engine coupled to its world.
pub struct Simulation {
    pub engine: Box<dyn Engine>,
    pub world: World,
    /// The next cycle to run.
    pub cycle: u64,
    /// Outputs held at a value, applied in order (a later clamp of the
    /// same node wins).
    pub clamps: Vec<Clamp>,
    /// The self-calibration of the model's homeostatic areas (equations.md
    /// section 14): after the cycles it fires on, it adjusts class scales.
    pub homeostasis: Homeostasis,
    /// What happened in the world during the last cycle run (`cycle - 1`):
    /// what an [`Observer`] reads of the world's events, since every cycle
    /// whose arm moves ends a stretch of [`Simulation::advance`].
    pub events: CycleEvents,
    /// The model's structural plasticity (equations.md section 13), run
    /// after the cycles it watches; `None` when no class has a rule.
    pub plasticity: Option<crate::growth::plasticity::Plasticity>,
}

impl Simulation {
    /// A simulation at cycle 0. The world comes from the (validated) model;
    /// the engine must have been built from the same model's network.
    /// The model's `clamps` (checked by its validation) become
    /// [`Simulation::clamps`].
    pub fn new(model: &Model, engine: Box<dyn Engine>) -> Self {
        let clamps = model_clamps(model);
        Simulation {
            engine,
            world: World::new(model),
            cycle: 0,
            clamps,
            homeostasis: Homeostasis::of(model),
            events: CycleEvents::default(),
            plasticity: crate::growth::plasticity::Plasticity::of(model),
        }
    }

    /// `net` (the network the engine was built from) with the links the
    /// engine holds now: plasticity may have rewired some classes.
    pub fn network_now<'n>(&self, net: &'n Network) -> std::borrow::Cow<'n, Network> {
        match &self.plasticity {
            Some(p) => std::borrow::Cow::Owned(p.network(net)),
            None => std::borrow::Cow::Borrowed(net),
        }
    }

    /// Switches the learning of class `class` off or on from the next
    /// cycle (thesis 3.2, "toggling the learning"); its weights hold while
    /// it is off.
    pub fn set_learning(&mut self, class: usize, on: bool) -> Result<(), EngineError> {
        let mut p = self.engine.parameters();
        let n = p.classes.len();
        let c = p.classes.get_mut(class).ok_or_else(|| {
            EngineError::BadState(format!("no class {class} (the network has {n})"))
        })?;
        c.learning = on;
        self.engine.set_parameters(&p)
    }

    /// Switches the updating of area `area` off or on from the next cycle
    /// ("toggling the cycling"); while off its stages hold and its output
    /// still feeds its links.
    pub fn set_updating(&mut self, area: usize, on: bool) -> Result<(), EngineError> {
        let mut p = self.engine.parameters();
        let n = p.areas.len();
        let a = p.areas.get_mut(area).ok_or_else(|| {
            EngineError::BadState(format!("no area {area} (the network has {n})"))
        })?;
        a.updating = on;
        self.engine.set_parameters(&p)
    }

    /// Writes the outputs of the clamps that hold in cycle `t` into the
    /// engine.
    fn apply_clamps(&mut self, t: u64) -> Result<(), EngineError> {
        let active = |c: &&Clamp| c.schedule.fires(t);
        let mut areas: Vec<usize> = self.clamps.iter().filter(active).map(|c| c.area).collect();
        areas.sort_unstable();
        areas.dedup();
        for area in areas {
            let mut out = self.engine.read_stage(area, Stage::Output)?;
            for c in self.clamps.iter().filter(active).filter(|c| c.area == area) {
                for &i in &c.nodes {
                    if let Some(o) = out.get_mut(i) {
                        *o = c.value;
                    }
                }
            }
            self.engine.set_output(area, &out)?;
        }
        Ok(())
    }

    /// Phases 1-4 of the next cycle: world input, neural, learning, output
    /// effect. Advances `cycle`.
    pub fn step(&mut self) -> Result<CycleEvents, EngineError> {
        self.advance(self.cycle + 1, |_| true)
    }

    /// Phases 1-4 of the next cycles, as many as can run on the engine in
    /// one go, up to `end` (exclusive): the run stops after a cycle whose
    /// arm moves (the arm reads the engine), after one `observed` names
    /// (the caller reads the state after it), and before one whose input
    /// phase writes the engine (an oscillator or the eye fires). Cycles
    /// between need the CPU only to move the objects, so the engine gets
    /// them as one [`Engine::run`] (on a GPU, one submission per 64
    /// cycles). The results are those of as many [`step`](Self::step)s.
    /// Returns the events of the last cycle run; `cycle` is then one past
    /// it. Runs at least one cycle if `cycle < end`.
    pub fn advance(
        &mut self,
        end: u64,
        observed: impl Fn(u64) -> bool,
    ) -> Result<CycleEvents, EngineError> {
        let t0 = self.cycle;
        if t0 >= end {
            return Ok(CycleEvents::default());
        }
        // 1. World input of the first cycle.
        for (area, values) in self.world.input_phase(t0) {
            self.engine.set_output(area, &values)?;
        }
        let clamped = !self.clamps.is_empty();
        if clamped {
            self.apply_clamps(t0)?;
        }
        // The cycles after it whose input phase only moves the objects
        // (clamps are applied between every two cycles, plasticity after
        // every cycle it watches).
        let watched = |t: u64| self.plasticity.as_ref().is_some_and(|p| p.watches(t));
        let mut last = t0;
        while last + 1 < end
            && !clamped
            && !observed(last)
            && !watched(last)
            && !self.world.arm_fires(last)
            && !self.homeostasis.fires(last)
            && !self.world.input_fires(last + 1)
        {
            last += 1;
            let none = self.world.input_phase(last);
            debug_assert!(none.is_empty());
        }
        // 2-3. Neural and learning phases on the engine.
        self.engine.run(t0, last + 1)?;
        if clamped {
            self.apply_clamps(last)?;
        }
        // Self-calibration sees the cycle's outputs as the links will.
        if self.homeostasis.fires(last) {
            self.homeostasis.adjust(last, &mut *self.engine)?;
        }
        // 4. Output effect of the last cycle (no earlier one moved the arm).
        let mut events = CycleEvents::default();
        if self.world.arm_fires(last) {
            if let Some(sender) = self.world.sender_area() {
                let out = self.engine.read_stage(sender, Stage::Output)?;
                events.arm = self.world.output_effect(&out);
            }
        }
        // 4b. Structural plasticity between this cycle and the next.
        if let Some(p) = self.plasticity.as_mut() {
            p.after_cycle(last, self.engine.as_mut())?;
        }
        self.cycle = last + 1;
        self.events = events.clone();
        Ok(events)
    }
}

/// Phase 5: something that looks at (or writes) the state after the cycles
/// it fires on: the numeric guard, the recorder, the frame drawer, the
/// checkpointer. [`Simulation::run_until`] runs the cycles between the ones
/// some observer fires on in one go.
pub trait Observer {
    type Error;
    /// Whether it looks at the state after cycle `t`.
    fn fires(&self, t: u64) -> bool;
    /// Looks at the state after cycle `t` (`sim.cycle` is `t + 1`).
    fn observe(&mut self, t: u64, sim: &mut Simulation) -> Result<(), Self::Error>;
}

impl Simulation {
    /// Runs up to cycle `end` (exclusive), calling every observer that
    /// fires after each cycle, in order. After each stretch `keep_going`
    /// is told the cycle reached and may stop the run early (an interrupt,
    /// a progress bar's tick). Returns whether `end` was reached.
    pub fn run_until<E: From<EngineError>>(
        &mut self,
        end: u64,
        observers: &mut [&mut dyn Observer<Error = E>],
        mut keep_going: impl FnMut(u64) -> bool,
    ) -> Result<bool, E> {
        while self.cycle < end {
            self.advance(end, |t| observers.iter().any(|o| o.fires(t)))?;
            let t = self.cycle - 1;
            for o in observers.iter_mut() {
                if o.fires(t) {
                    o.observe(t, self)?;
                }
            }
            if !keep_going(self.cycle) {
                return Ok(self.cycle >= end);
            }
        }
        Ok(true)
    }
}
