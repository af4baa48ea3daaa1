//! The world on the CPU (equations.md section 6): arm, eye, oscillators and
//! objects. It talks to an engine through two narrow doors: input areas it
//! writes, and the sender area it reads.

use crate::model::ObjectShape;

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
