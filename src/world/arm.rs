//! The planar arm (thesis Section 4.1.2, Figures 34-35; equations.md
//! section 6): n joints, each driven by an agonist/antagonist node pair of
//! the sender area, velocity based, limited and collision checked.
//!
//! Geometry. Joint 0 sits at `base`; segment j runs from joint j to joint
//! j + 1 (the last one ends at the tip) at the absolute angle
//! `angle_0 + ... + angle_j` from the +x axis, so each angle is relative to
//! the previous segment and joint 0's to the +x axis.
//!
//! Collisions, a **\[decision\]**: every segment is a capsule, the points
//! within `width / 2` of its centre line (what the eye sees as well).
//! - two non-adjacent segments (`|i - j| >= 2`) collide when their centre
//!   lines come closer than `width`; adjacent segments share a joint and
//!   never collide;
//! - a segment collides with a disc when its centre line comes closer than
//!   `radius + width / 2` to the disc's centre, and with a rectangle when it
//!   comes closer than `width / 2` to the filled rectangle.
//!
//! - a segment collides with the world bounds when its capsule reaches
//!   outside `bounds`.
//!
//! A move is refused when it runs into a collision (a pair of segments, a
//! segment and an object, or a segment and the bounds) that the current
//! configuration does not have, anywhere along its path: the swept path of
//! the move is checked, not only where it ends (see [`super::sweep`]), so a
//! fast segment cannot pass through a thin object. An arm that already
//! touches something (it started that way, or an object drifted onto it)
//! is not frozen: it may move, but never into a new contact.

use super::geometry::Point;
use super::sweep::{self, positions, Body, Surroundings};
use crate::model;
use serde::{Deserialize, Serialize};

/// What one output-effect cycle did.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MoveOutcome {
    /// The arm took its new configuration (possibly unchanged, at rest).
    Moved,
    /// It moved, but these joints (ascending) stopped at a limit and had
    /// their velocity set to 0.
    StoppedAtLimit(Vec<usize>),
    /// The move was not taken: angles unchanged, every velocity 0.
    Refused(RefuseReason),
}

/// Why a move was refused: the first new contact found.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RefuseReason {
    /// Two non-adjacent segments, `[i, j]` with `i < j`.
    SelfIntersection { segments: [usize; 2] },
    /// A segment and an object (index into the world's objects).
    Object { segment: usize, object: usize },
    /// A segment reaching outside the world bounds.
    Bounds { segment: usize },
}

/// The arm's parameters and its moving state.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmState {
    lengths: Vec<f32>,
    width: f32,
    base: Point,
    limits: Vec<[f32; 2]>,
    gain: f32,
    decay: f32,
    change: f32,
    v_floor: f32,
    v_ceiling: f32,
    angles: Vec<f32>,
    velocities: Vec<f32>,
}

impl ArmState {
    /// The arm at rest in its initial angles. Missing angles or limits (a
    /// model validation rejects) are taken as 0 and unlimited.
    pub fn new(arm: &model::Arm) -> ArmState {
        let n = arm.joints();
        let angles = (0..n)
            .map(|j| arm.angles.get(j).copied().unwrap_or(0.0))
            .collect();
        let limits = (0..n)
            .map(|j| {
                arm.limits
                    .get(j)
                    .copied()
                    .unwrap_or([f32::NEG_INFINITY, f32::INFINITY])
            })
            .collect();
        ArmState {
            lengths: arm.lengths.clone(),
            width: arm.width,
            base: arm.base,
            limits,
            gain: arm.gain,
            decay: arm.decay,
            change: arm.change,
            v_floor: arm.v_floor,
            v_ceiling: arm.v_ceiling,
            angles,
            velocities: vec![0.0; n],
        }
    }

    pub fn joints(&self) -> usize {
        self.lengths.len()
    }
    /// Joint angles (radians), each relative to the previous segment.
    pub fn angles(&self) -> &[f32] {
        &self.angles
    }
    /// Joint velocities (radians per move).
    pub fn velocities(&self) -> &[f32] {
        &self.velocities
    }
    pub fn lengths(&self) -> &[f32] {
        &self.lengths
    }
    pub fn limits(&self) -> &[[f32; 2]] {
        &self.limits
    }
    /// Segment thickness.
    pub fn width(&self) -> f32 {
        self.width
    }
    pub fn base(&self) -> Point {
        self.base
    }

    /// Sets angles and velocities (checkpoints, tests). Values beyond the
    /// joint count are ignored; missing ones keep their current value.
    pub fn set_motion(&mut self, angles: &[f32], velocities: &[f32]) {
        for (a, &v) in self.angles.iter_mut().zip(angles) {
            *a = v;
        }
        for (a, &v) in self.velocities.iter_mut().zip(velocities) {
            *a = v;
        }
    }

    /// Base, every joint after it, and the tip: `joints + 1` points.
    pub fn joint_positions(&self) -> Vec<Point> {
        positions(self.base, &self.lengths, &self.angles)
    }

    /// Segments from base to tip, each `[start, end]`.
    pub fn segments(&self) -> Vec<[Point; 2]> {
        let p = self.joint_positions();
        p.windows(2).map(|w| [w[0], w[1]]).collect()
    }

    /// One output-effect cycle (equations.md section 6), given the sender
    /// area's outputs (node 2j agonist, 2j+1 antagonist of joint j):
    /// ```text
    /// target_j = clamp(gain * (o_ag - o_ant), v_floor, v_ceiling)
    /// v_j      = decay * v_j + change * target_j
    /// angle_j  = angle_j + v_j
    /// ```
    /// An angle that would pass its limit stops at it, with velocity 0. A
    /// joint whose outputs are NaN (or missing), or whose velocity would not
    /// be finite, does not move this cycle: angle kept, velocity 0. Then the
    /// collision rule of the module documentation, along the whole path,
    /// may refuse the whole move.
    pub fn step(&mut self, sender_output: &[f32], around: &Surroundings) -> MoveOutcome {
        let n = self.joints();
        let mut angles = self.angles.clone();
        let mut velocities = self.velocities.clone();
        let mut stopped = Vec::new();
        for j in 0..n {
            let ag = sender_output.get(2 * j).copied().unwrap_or(f32::NAN);
            let ant = sender_output.get(2 * j + 1).copied().unwrap_or(f32::NAN);
            let target = self.gain * (ag - ant);
            if target.is_nan() {
                velocities[j] = 0.0;
                continue;
            }
            // max/min rather than clamp: never panics, and maps +-inf inside.
            let target = target.max(self.v_floor).min(self.v_ceiling);
            let v = self.decay * velocities[j] + self.change * target;
            if !v.is_finite() {
                velocities[j] = 0.0;
                continue;
            }
            let [lo, hi] = self.limits[j];
            let a = angles[j] + v;
            if a > hi || a < lo {
                angles[j] = if a > hi { hi } else { lo };
                velocities[j] = 0.0;
                stopped.push(j);
            } else {
                angles[j] = a;
                velocities[j] = v;
            }
        }
        let (hit, _) = sweep::first_new_contact(self.body(), &self.angles, &angles, around);
        if let Some(new) = hit {
            self.velocities.iter_mut().for_each(|v| *v = 0.0);
            return MoveOutcome::Refused(new);
        }
        self.angles = angles;
        self.velocities = velocities;
        if stopped.is_empty() {
            MoveOutcome::Moved
        } else {
            MoveOutcome::StoppedAtLimit(stopped)
        }
    }

    /// The contacts of the current configuration (see the module
    /// documentation), in a fixed order: segment pairs, then segments
    /// against objects, then segments against the bounds.
    pub fn contacts(&self, around: &Surroundings) -> Vec<RefuseReason> {
        sweep::contacts(&self.joint_positions(), self.width, around)
    }

    /// The arm's shape without its angles.
    pub fn body(&self) -> Body<'_> {
        Body {
            base: self.base,
            lengths: &self.lengths,
            width: self.width,
        }
    }
}
