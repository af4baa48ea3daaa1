//! Collisions of the arm, at one configuration and along the path of a move
//! (equations.md section 6, "Collisions along the path").
//!
//! The rule looks at pairs, always in one fixed order: every two
//! non-adjacent segments, every segment against every object, every segment
//! against the world bounds. Each pair has a *clearance*, a distance minus
//! what the pair may come to, and touches when its clearance is below 0.
//!
//! A move turns the joints from their current angles to the proposed ones.
//! Its path is taken as the straight line in angle space,
//! `angle(s) = from + s (to - from)` for `s` in `[0, 1]`. Along it, no point of segment `j`
//! moves faster (per unit of `s`) than `sum_k |to_k - from_k| * reach(k, j)`
//! over the joints `k` that carry it, `reach(k, j)` being the arm's length
//! from joint `k` to the end of segment `j`. So a pair whose clearance is
//! `c` cannot touch before `s` has grown by `c / speed`: the sweep advances
//! by the smallest such step over all pairs (conservative advancement),
//! never by less than [`MIN_STEP`], and always ends on the proposed
//! configuration itself, so every contact the end configuration has is
//! found as before.

use super::geometry::{dist_point_segment, dist_segment_rect, dist_segment_segment, Point};
use super::{ObjectNow, RefuseReason};
use crate::model::ObjectShape;

/// The smallest advance of the sweep parameter. Between two looks the
/// clearance of a pair falls by at most `speed * MIN_STEP`, so a contact
/// shallower than half of that may go unseen (for the built-in arm, whose
/// joints turn at most 0.1 rad a move, under 7e-5 world units); it also bounds a move's looks to 4097.
pub const MIN_STEP: f32 = 1.0 / 4096.0;

/// What the arm may run into besides itself.
#[derive(Clone, Copy, Debug)]
pub struct Surroundings<'a> {
    pub objects: &'a [ObjectNow],
    /// `[x0, y0, x1, y1]`: the arm's capsules must stay inside.
    pub bounds: [f32; 4],
}

/// The arm's shape, without its angles.
#[derive(Clone, Copy, Debug)]
pub struct Body<'a> {
    pub base: Point,
    pub lengths: &'a [f32],
    /// Segment thickness (each segment a capsule of radius `width / 2`).
    pub width: f32,
}

/// One pair the collision rule looks at.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Pair {
    /// Segments `i < j`, `j >= i + 2`.
    Segments(usize, usize),
    /// Segment and object.
    Object(usize, usize),
    /// Segment and the world bounds.
    Bounds(usize),
}

impl Pair {
    fn reason(self) -> RefuseReason {
        match self {
            Pair::Segments(i, j) => RefuseReason::SelfIntersection { segments: [i, j] },
            Pair::Object(segment, object) => RefuseReason::Object { segment, object },
            Pair::Bounds(segment) => RefuseReason::Bounds { segment },
        }
    }
}

/// Every pair of an arm of `n` segments among `objects` objects, in the
/// rule's order.
fn pairs(n: usize, objects: usize) -> Vec<Pair> {
    let mut out = Vec::new();
    for i in 0..n {
        out.extend((i + 2..n).map(|j| Pair::Segments(i, j)));
    }
    for i in 0..n {
        out.extend((0..objects).map(|k| Pair::Object(i, k)));
    }
    out.extend((0..n).map(Pair::Bounds));
    out
}

/// The pair's clearance in the configuration whose joint positions are
/// `pos`: below 0 when it touches.
fn clearance(pair: Pair, pos: &[Point], width: f32, around: &Surroundings) -> f32 {
    let half = 0.5 * width;
    match pair {
        Pair::Segments(i, j) => {
            dist_segment_segment(pos[i], pos[i + 1], pos[j], pos[j + 1]) - width
        }
        Pair::Object(i, k) => {
            let (a, b, o) = (pos[i], pos[i + 1], &around.objects[k]);
            match o.shape {
                ObjectShape::Disc => dist_point_segment(o.center, a, b) - (o.radius + half),
                ObjectShape::Rect => {
                    let h = o.half_extent();
                    let min = [o.center[0] - h[0], o.center[1] - h[1]];
                    let max = [o.center[0] + h[0], o.center[1] + h[1]];
                    dist_segment_rect(a, b, min, max) - half
                }
            }
        }
        Pair::Bounds(i) => {
            // The box is convex, so the capsule is inside when both ends
            // of its centre line are at least `half` from every wall.
            let [x0, y0, x1, y1] = around.bounds;
            [pos[i], pos[i + 1]]
                .iter()
                .map(|p| (p[0] - x0).min(x1 - p[0]).min(p[1] - y0).min(y1 - p[1]))
                .fold(f32::INFINITY, f32::min)
                - half
        }
    }
}

/// Whether a clearance means contact. NaN (a non-finite configuration)
/// touches nothing, as the distance tests always had it.
fn touches(c: f32) -> bool {
    c < 0.0
}

/// Base, every joint after it, and the tip: `joints + 1` points.
pub fn positions(base: Point, lengths: &[f32], angles: &[f32]) -> Vec<Point> {
    let mut p = glam::Vec2::from(base);
    let mut theta = 0.0f32;
    let mut out = Vec::with_capacity(lengths.len() + 1);
    out.push(p.to_array());
    for (&l, &a) in lengths.iter().zip(angles) {
        theta += a;
        p += l * glam::Vec2::from_angle(theta);
        out.push(p.to_array());
    }
    out
}

/// The contacts of the configuration `pos`, in the rule's order.
pub fn contacts(pos: &[Point], width: f32, around: &Surroundings) -> Vec<RefuseReason> {
    let n = pos.len().saturating_sub(1);
    pairs(n, around.objects.len())
        .into_iter()
        .filter(|&p| touches(clearance(p, pos, width, around)))
        .map(Pair::reason)
        .collect()
}

/// The fastest a point of any pair's two members can approach the other
/// per unit of `s`, per pair (see the module documentation). For two
/// segments only the joints between them count: the joints before both
/// carry them rigidly together.
fn closing_speed(pair: Pair, lengths: &[f32], turn: &[f32]) -> f32 {
    // Speed of segment j's points about joints lo..=j.
    let speed = |lo: usize, j: usize| -> f32 {
        (lo..=j)
            .map(|k| turn[k] * lengths[k..=j].iter().sum::<f32>())
            .sum()
    };
    match pair {
        Pair::Segments(i, j) => speed(i + 1, j),
        Pair::Object(i, _) | Pair::Bounds(i) => speed(0, i),
    }
}

/// The first contact the move from `from` to `to` (angles) runs into that
/// the arm did not already have at `from`, or `None` when the path is free.
/// It looks at `from`'s configuration, then along the path, and last at
/// `to` exactly. Also returns how many configurations it looked at.
pub fn first_new_contact(
    body: Body,
    from: &[f32],
    to: &[f32],
    around: &Surroundings,
) -> (Option<RefuseReason>, usize) {
    let n = body.lengths.len();
    let at = |angles: &[f32]| positions(body.base, body.lengths, angles);
    let start = at(from);
    // Pairs touching already may go on touching (an arm is never frozen).
    let open: Vec<Pair> = pairs(n, around.objects.len())
        .into_iter()
        .filter(|&p| !touches(clearance(p, &start, body.width, around)))
        .collect();
    let turn: Vec<f32> = from.iter().zip(to).map(|(a, b)| (b - a).abs()).collect();
    let speeds: Vec<f32> = open
        .iter()
        .map(|&p| closing_speed(p, body.lengths, &turn))
        .collect();
    let mut pos = start;
    let mut s = 0.0f32;
    let mut looks = 1;
    loop {
        let mut step = f32::INFINITY;
        for (&p, &v) in open.iter().zip(&speeds) {
            let c = clearance(p, &pos, body.width, around);
            if touches(c) {
                return (Some(p.reason()), looks);
            }
            if v > 0.0 {
                step = step.min(c / v);
            }
        }
        if s >= 1.0 {
            return (None, looks);
        }
        // NaN (an unreachable speed) ends the sweep at `to` as well.
        s = if step.is_nan() {
            1.0
        } else {
            s + step.max(MIN_STEP)
        };
        let angles: Vec<f32> = if s >= 1.0 {
            s = 1.0;
            to.to_vec()
        } else {
            from.iter().zip(to).map(|(a, b)| a + s * (b - a)).collect()
        };
        pos = at(&angles);
        looks += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wall(x: f32, thickness: f32) -> ObjectNow {
        ObjectNow {
            shape: ObjectShape::Rect,
            center: [x, 0.0],
            radius: 0.0,
            size: [thickness, 0.4],
            velocity: [0.0, 0.0],
        }
    }

    #[test]
    fn a_sweep_through_a_thin_wall_is_caught_where_the_ends_are_free() {
        // One segment of length 2 along +x swings from -0.5 to +0.5 rad;
        // a thin wall stands across its path at x = 1.5, y = 0.
        let lengths = [2.0];
        let body = Body {
            base: [0.0, 0.0],
            lengths: &lengths,
            width: 0.02,
        };
        let objects = [wall(1.5, 0.01)];
        let around = Surroundings {
            objects: &objects,
            bounds: [-4.0, -4.0, 4.0, 4.0],
        };
        let (from, to) = ([-0.5], [0.5]);
        assert!(contacts(&positions(body.base, &lengths, &from), 0.02, &around).is_empty());
        assert!(contacts(&positions(body.base, &lengths, &to), 0.02, &around).is_empty());
        let (hit, looks) = first_new_contact(body, &from, &to, &around);
        assert_eq!(
            hit,
            Some(RefuseReason::Object {
                segment: 0,
                object: 0
            })
        );
        assert!(looks > 2 && looks <= 4097, "{looks}");
        // Away from the path the same swing is free, and quick.
        let far = [wall(3.0, 0.01)];
        let around = Surroundings {
            objects: &far,
            ..around
        };
        let (hit, looks) = first_new_contact(body, &from, &to, &around);
        assert_eq!(hit, None);
        assert!(looks < 50, "{looks}");
    }

    #[test]
    fn bounds_are_a_contact_and_a_move_at_rest_looks_twice() {
        let lengths = [1.0, 1.0];
        let body = Body {
            base: [0.0, 0.0],
            lengths: &lengths,
            width: 0.2,
        };
        let around = Surroundings {
            objects: &[],
            bounds: [-1.5, -1.5, 1.95, 1.5],
        };
        // Straight along +x the tip (2.0) pokes out of x1 = 1.95.
        let out = contacts(&positions(body.base, &lengths, &[0.0, 0.0]), 0.2, &around);
        assert_eq!(out, vec![RefuseReason::Bounds { segment: 1 }]);
        // Unfolding into it from a bend is refused; staying bent is free.
        let (hit, _) = first_new_contact(body, &[0.0, 1.5], &[0.0, 0.0], &around);
        assert_eq!(hit, Some(RefuseReason::Bounds { segment: 1 }));
        let (hit, looks) = first_new_contact(body, &[0.0, 1.5], &[0.0, 1.5], &around);
        // Nothing turns: the start and the end, nothing between.
        assert_eq!((hit, looks), (None, 2));
    }
}
