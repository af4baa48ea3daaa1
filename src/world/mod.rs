//! The world on the CPU (equations.md section 6): arm, eye, oscillators and
//! objects. It talks to an engine through two narrow doors: input areas it
//! writes, and the sender area it reads.
//!
//! The simulation loop drives it per cycle t: [`World::input_phase`] in
//! phase 1 (objects step, oscillators and the eye give input areas), and in
//! phase 4, when [`World::arm_fires`], [`World::output_effect`] with the
//! outputs of [`World::sender_area`].

pub mod arm;
pub mod eye;
pub mod geometry;
pub mod objects;
pub mod oscillator;
pub mod sweep;

pub use arm::{ArmState, MoveOutcome, RefuseReason};
pub use eye::Eye;
pub use geometry::Shape;
pub use oscillator::Oscillator;
pub use sweep::Surroundings;

use crate::model::{Model, ObjectShape};
use crate::schedule::Schedule;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// An object as it stands now.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectNow {
    pub shape: ObjectShape,
    pub center: [f32; 2],
    /// Disc radius (discs only).
    pub radius: f32,
    /// Rectangle width and height (rectangles only).
    pub size: [f32; 2],
    pub velocity: [f32; 2],
}

/// What there is to see: the geometry the eye scan-converts and the
/// environment frame draws. World units, y up.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scene {
    /// `[x0, y0, x1, y1]`.
    pub bounds: [f32; 4],
    /// Arm segments from base to tip, each `[start, end]`.
    pub arm_segments: Vec<[[f32; 2]; 2]>,
    /// Thickness of the arm's segments.
    pub arm_width: f32,
    pub objects: Vec<ObjectNow>,
    /// The eye's view rectangle `(origin, size)`, if there is an eye.
    pub view: Option<([f32; 2], [f32; 2])>,
}

impl Scene {
    /// The shapes the eye sees: one capsule per arm segment (radius
    /// `arm_width / 2`), then the objects.
    pub fn shapes(&self) -> Vec<Shape> {
        let r = 0.5 * self.arm_width;
        self.arm_segments
            .iter()
            .map(|&[a, b]| Shape::Capsule { a, b, radius: r })
            .chain(self.objects.iter().map(ObjectNow::shape))
            .collect()
    }
}

/// An object's moving part, for checkpoints.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ObjectMotion {
    pub center: [f32; 2],
    pub velocity: [f32; 2],
}

/// Everything of the world that changes during a run (the eye and the
/// oscillators are functions of the cycle and the scene). Empty `angles`
/// and `velocities` when there is no arm.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WorldState {
    pub angles: Vec<f32>,
    pub velocities: Vec<f32>,
    pub objects: Vec<ObjectMotion>,
}

/// A [`WorldState`] that does not fit this world.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("world state mismatch: {0}")]
pub struct WorldStateError(pub String);

/// The arm with the area it reads and its output-effect cycle.
#[derive(Clone, Debug)]
struct ArmSlot {
    state: ArmState,
    sender: usize,
    schedule: Schedule,
}

/// The running world: arm, eye, oscillators and objects.
#[derive(Clone, Debug)]
pub struct World {
    bounds: [f32; 4],
    arm: Option<ArmSlot>,
    eye: Option<Eye>,
    oscillators: Vec<Oscillator>,
    objects: Vec<ObjectNow>,
}

impl World {
    /// The world of a (validated) model at cycle 0. A reference to an area
    /// that does not exist (which validation rejects) drops that part.
    pub fn new(model: &Model) -> World {
        let w = &model.world;
        let arm = w.arm.as_ref().and_then(|a| {
            Some(ArmSlot {
                state: ArmState::new(a),
                sender: model.area_index(&a.sender)?,
                schedule: a.schedule,
            })
        });
        let eye = w.eye.as_ref().and_then(|e| {
            let i = model.area_index(&e.retina)?;
            let area = &model.areas[i];
            Some(Eye::new(i, e, area.width(), area.height()))
        });
        let oscillators = w
            .oscillators
            .iter()
            .filter_map(|o| {
                let i = model.area_index(&o.area)?;
                Some(Oscillator::new(i, o, model.areas[i].nodes()))
            })
            .collect();
        World {
            bounds: w.bounds,
            arm,
            eye,
            oscillators,
            objects: w.objects.iter().map(ObjectNow::from_model).collect(),
        }
    }

    /// Phase 1 of cycle `t`: the objects move one step (when `t > 0`), then
    /// every oscillator whose schedule fires gives `(area, outputs)` and the
    /// eye, if it fires, `(retina area, image)` of the scene as it now is.
    pub fn input_phase(&mut self, t: u64) -> Vec<(usize, Vec<f32>)> {
        if t > 0 {
            self.step_objects();
        }
        let mut out: Vec<(usize, Vec<f32>)> = self
            .oscillators
            .iter()
            .filter(|o| o.schedule.fires(t))
            .map(|o| (o.area, o.outputs(t)))
            .collect();
        if self.eye.as_ref().is_some_and(|e| e.schedule.fires(t)) {
            if let Some((area, image)) = self.eye_image() {
                out.push((area, image));
            }
        }
        out
    }

    /// Whether the input phase of cycle `t` writes an input area (an
    /// oscillator or the eye fires); if not, it only moves the objects.
    pub fn input_fires(&self, t: u64) -> bool {
        self.oscillators.iter().any(|o| o.schedule.fires(t))
            || self.eye.as_ref().is_some_and(|e| e.schedule.fires(t))
    }

    /// Moves every object one cycle, bouncing off the bounds.
    pub fn step_objects(&mut self) {
        let bounds = self.bounds;
        self.objects.iter_mut().for_each(|o| o.step(bounds));
    }

    /// The eye's image of the current scene, `(retina area, image)`,
    /// whatever its schedule.
    pub fn eye_image(&self) -> Option<(usize, Vec<f32>)> {
        let eye = self.eye.as_ref()?;
        let shapes = self.scene().shapes();
        Some((eye.area, eye.image(&shapes)))
    }

    /// The sender area the arm reads, if there is an arm.
    pub fn sender_area(&self) -> Option<usize> {
        self.arm.as_ref().map(|a| a.sender)
    }

    /// Whether the arm's output-effect schedule fires at cycle `t`.
    pub fn arm_fires(&self, t: u64) -> bool {
        self.arm.as_ref().is_some_and(|a| a.schedule.fires(t))
    }

    /// Phase 4: the arm reads the sender area's outputs and moves (see
    /// [`ArmState::step`]), its path checked against the objects, itself
    /// and the bounds. `None` when there is no arm.
    pub fn output_effect(&mut self, sender_output: &[f32]) -> Option<MoveOutcome> {
        let around = Surroundings {
            objects: &self.objects,
            bounds: self.bounds,
        };
        self.arm
            .as_mut()
            .map(|a| a.state.step(sender_output, &around))
    }

    /// What the arm may run into: the objects as they stand and the bounds.
    pub fn surroundings(&self) -> Surroundings<'_> {
        Surroundings {
            objects: &self.objects,
            bounds: self.bounds,
        }
    }

    /// What there is to see now.
    pub fn scene(&self) -> Scene {
        let (arm_segments, arm_width) = match &self.arm {
            Some(a) => (a.state.segments(), a.state.width()),
            None => (Vec::new(), 0.0),
        };
        Scene {
            bounds: self.bounds,
            arm_segments,
            arm_width,
            objects: self.objects.clone(),
            view: self.eye.as_ref().map(|e| (e.origin, e.size)),
        }
    }

    pub fn arm(&self) -> Option<&ArmState> {
        self.arm.as_ref().map(|a| &a.state)
    }
    pub fn eye(&self) -> Option<&Eye> {
        self.eye.as_ref()
    }
    pub fn oscillators(&self) -> &[Oscillator] {
        &self.oscillators
    }
    pub fn objects(&self) -> &[ObjectNow] {
        &self.objects
    }
    pub fn bounds(&self) -> [f32; 4] {
        self.bounds
    }

    pub fn state(&self) -> WorldState {
        let (angles, velocities) = match &self.arm {
            Some(a) => (a.state.angles().to_vec(), a.state.velocities().to_vec()),
            None => (Vec::new(), Vec::new()),
        };
        WorldState {
            angles,
            velocities,
            objects: self
                .objects
                .iter()
                .map(|o| ObjectMotion {
                    center: o.center,
                    velocity: o.velocity,
                })
                .collect(),
        }
    }

    /// Restores a [`WorldState`]. It never panics: a state that does not fit
    /// (see [`World::try_set_state`]) is applied as far as it goes.
    pub fn set_state(&mut self, state: &WorldState) {
        if let Some(a) = &mut self.arm {
            a.state.set_motion(&state.angles, &state.velocities);
        }
        for (o, m) in self.objects.iter_mut().zip(&state.objects) {
            o.center = m.center;
            o.velocity = m.velocity;
        }
    }

    /// Restores a [`WorldState`] only if it fits this world: one angle and
    /// velocity per joint, one motion per object, all finite.
    pub fn try_set_state(&mut self, state: &WorldState) -> Result<(), WorldStateError> {
        let joints = self.arm.as_ref().map_or(0, |a| a.state.joints());
        let bad = |what: &str, got: usize, want: usize| {
            Err(WorldStateError(format!(
                "{got} {what}, this world has {want}"
            )))
        };
        if state.angles.len() != joints {
            return bad("angles", state.angles.len(), joints);
        }
        if state.velocities.len() != joints {
            return bad("velocities", state.velocities.len(), joints);
        }
        if state.objects.len() != self.objects.len() {
            return bad("objects", state.objects.len(), self.objects.len());
        }
        let finite = state
            .angles
            .iter()
            .chain(&state.velocities)
            .chain(
                state
                    .objects
                    .iter()
                    .flat_map(|m| m.center.iter().chain(&m.velocity)),
            )
            .all(|v| v.is_finite());
        if !finite {
            return Err(WorldStateError("a value is not finite".into()));
        }
        self.set_state(state);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> Model {
        Model::from_json(crate::model::NEUROBOT2_JSON).expect("built-in model")
    }

    #[test]
    fn fixed_drive_moves_joint_zero_up() {
        let mut w = World::new(&model());
        let before = w.arm().unwrap().angles().to_vec();
        // Agonist 1, antagonist 0 for joint 0; the other joints balanced.
        let drive = [1.0, 0.0, 0.5, 0.5, 0.5, 0.5];
        for _ in 0..5 {
            assert!(matches!(w.output_effect(&drive), Some(MoveOutcome::Moved)));
        }
        let after = w.arm().unwrap().angles();
        assert!(after[0] > before[0] + 0.1, "{before:?} -> {after:?}");
        assert_eq!(&after[1..], &before[1..]);
        assert!(w.arm().unwrap().velocities()[0] > 0.0);
    }

    #[test]
    fn neurobot2_input_phase_feeds_oscillator_and_retina() {
        let m = model();
        let mut w = World::new(&m);
        let inputs = w.input_phase(0);
        let osc = m.area_index("oscillator").unwrap();
        let retina = m.area_index("retina").unwrap();
        let areas: Vec<usize> = inputs.iter().map(|(a, _)| *a).collect();
        assert_eq!(areas, vec![osc, retina]);
        assert_eq!(inputs[0].1.len(), 6);
        assert_eq!(inputs[1].1.len(), 256);
        assert!(inputs[1].1.iter().sum::<f32>() > 1.0);
        // The eye fires every second cycle.
        assert_eq!(w.input_phase(1).len(), 1);
        assert_eq!(w.sender_area(), m.area_index("sender"));
        assert!(!w.arm_fires(3) && w.arm_fires(4));
    }

    #[test]
    fn nan_and_short_sender_outputs_do_not_panic() {
        let mut w = World::new(&model());
        let before = w.arm().unwrap().angles().to_vec();
        let nan = [
            f32::NAN,
            0.0,
            f32::INFINITY,
            f32::INFINITY,
            f32::NEG_INFINITY,
            1.0,
        ];
        w.output_effect(&nan);
        w.output_effect(&[]);
        let after = w.arm().unwrap().angles();
        assert_eq!(after[0], before[0]);
        assert!(after.iter().all(|a| a.is_finite()));
    }
}
