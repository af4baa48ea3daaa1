//! Planar geometry of the world: the three convex shapes the eye sees and the
//! arm collides with, distances between segments and shapes, and the one
//! query the eye's scan conversion needs (the span a shape covers on a
//! horizontal line).

use glam::Vec2;

/// A point or vector in world units, y up (plain arrays in the API, glam's
/// `Vec2` for the arithmetic).
pub type Point = [f32; 2];

/// A convex shape in world units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// Every point within `radius` of the segment `a`-`b`: an arm segment of
    /// thickness `2 * radius` with round ends (so joints are round too).
    Capsule {
        a: Point,
        b: Point,
        radius: f32,
    },
    Disc {
        center: Point,
        radius: f32,
    },
    /// Axis-aligned rectangle `[min, max]`.
    Rect {
        min: Point,
        max: Point,
    },
}

impl Shape {
    /// `[x0, y0, x1, y1]`.
    pub fn bbox(&self) -> [f32; 4] {
        match *self {
            Shape::Capsule { a, b, radius } => [
                a[0].min(b[0]) - radius,
                a[1].min(b[1]) - radius,
                a[0].max(b[0]) + radius,
                a[1].max(b[1]) + radius,
            ],
            Shape::Disc { center, radius } => [
                center[0] - radius,
                center[1] - radius,
                center[0] + radius,
                center[1] + radius,
            ],
            Shape::Rect { min, max } => [min[0], min[1], max[0], max[1]],
        }
    }

    /// The area of the shape alone (overlaps with others not removed).
    pub fn area(&self) -> f32 {
        match *self {
            Shape::Capsule { a, b, radius } => {
                2.0 * radius * dist(a, b) + std::f32::consts::PI * radius * radius
            }
            Shape::Disc { radius, .. } => std::f32::consts::PI * radius * radius,
            Shape::Rect { min, max } => (max[0] - min[0]) * (max[1] - min[1]),
        }
    }

    /// The closed interval `[x_lo, x_hi]` the shape covers on the horizontal
    /// line at height `y`, if any. Every shape is convex, so it is one
    /// interval.
    pub fn row_span(&self, y: f32) -> Option<(f32, f32)> {
        match *self {
            Shape::Disc { center, radius } => disc_span(center, radius, y),
            Shape::Rect { min, max } => (y >= min[1] && y <= max[1]).then_some((min[0], max[0])),
            Shape::Capsule { a, b, radius } => capsule_span(a, b, radius, y),
        }
    }

    /// Whether the shape contains point `p` (boundary included).
    pub fn contains(&self, p: Point) -> bool {
        match *self {
            Shape::Capsule { a, b, radius } => dist_point_segment(p, a, b) <= radius,
            Shape::Disc { center, radius } => dist(p, center) <= radius,
            Shape::Rect { min, max } => {
                p[0] >= min[0] && p[0] <= max[0] && p[1] >= min[1] && p[1] <= max[1]
            }
        }
    }
}

fn disc_span(c: Point, r: f32, y: f32) -> Option<(f32, f32)> {
    let dy = y - c[1];
    if dy.abs() > r {
        return None;
    }
    let h = (r * r - dy * dy).max(0.0).sqrt();
    Some((c[0] - h, c[0] + h))
}

/// `{x : lo <= c*x + k <= hi}` as an interval (infinite when `c` is ~0 and
/// the constant part lies inside).
fn slab(c: f32, k: f32, lo: f32, hi: f32) -> Option<(f32, f32)> {
    if c.abs() < 1e-9 {
        return (k >= lo && k <= hi).then_some((f32::NEG_INFINITY, f32::INFINITY));
    }
    let p = (lo - k) / c;
    let q = (hi - k) / c;
    Some((p.min(q), p.max(q)))
}

fn capsule_span(a: Point, b: Point, r: f32, y: f32) -> Option<(f32, f32)> {
    let mut lo = f32::INFINITY;
    let mut hi = f32::NEG_INFINITY;
    for c in [a, b] {
        if let Some((p, q)) = disc_span(c, r, y) {
            lo = lo.min(p);
            hi = hi.max(q);
        }
    }
    let d = [b[0] - a[0], b[1] - a[1]];
    let len = (d[0] * d[0] + d[1] * d[1]).sqrt();
    if len > 0.0 {
        // The body: 0 <= (p - a).u <= len and |(p - a).n| <= r, linear in x.
        let u = [d[0] / len, d[1] / len];
        let n = [-u[1], u[0]];
        let ry = y - a[1];
        let s1 = slab(u[0], ry * u[1] - a[0] * u[0], 0.0, len);
        let s2 = slab(n[0], ry * n[1] - a[0] * n[0], -r, r);
        if let (Some((p1, q1)), Some((p2, q2))) = (s1, s2) {
            let (p, q) = (p1.max(p2), q1.min(q2));
            if p <= q {
                lo = lo.min(p);
                hi = hi.max(q);
            }
        }
    }
    (lo <= hi).then_some((lo, hi))
}

pub fn dist(a: Point, b: Point) -> f32 {
    Vec2::from(a).distance(Vec2::from(b))
}

/// Distance from point `p` to the segment `a`-`b`.
pub fn dist_point_segment(p: Point, a: Point, b: Point) -> f32 {
    let (p, a, b) = (Vec2::from(p), Vec2::from(a), Vec2::from(b));
    let d = b - a;
    let l2 = d.length_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(d) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    p.distance(a + t * d)
}

fn cross(o: Point, a: Point, b: Point) -> f32 {
    let o = Vec2::from(o);
    (Vec2::from(a) - o).perp_dot(Vec2::from(b) - o)
}

/// Whether the closed segments `a`-`b` and `c`-`d` share a point.
pub fn segments_intersect(a: Point, b: Point, c: Point, d: Point) -> bool {
    let d1 = cross(c, d, a);
    let d2 = cross(c, d, b);
    let d3 = cross(a, b, c);
    let d4 = cross(a, b, d);
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    // Collinear or touching cases.
    let on = |p: Point, q: Point, r: Point| {
        r[0] >= p[0].min(q[0])
            && r[0] <= p[0].max(q[0])
            && r[1] >= p[1].min(q[1])
            && r[1] <= p[1].max(q[1])
    };
    (d1 == 0.0 && on(c, d, a))
        || (d2 == 0.0 && on(c, d, b))
        || (d3 == 0.0 && on(a, b, c))
        || (d4 == 0.0 && on(a, b, d))
}

/// Shortest distance between the segments `a`-`b` and `c`-`d`.
pub fn dist_segment_segment(a: Point, b: Point, c: Point, d: Point) -> f32 {
    if segments_intersect(a, b, c, d) {
        return 0.0;
    }
    dist_point_segment(a, c, d)
        .min(dist_point_segment(b, c, d))
        .min(dist_point_segment(c, a, b))
        .min(dist_point_segment(d, a, b))
}

/// Shortest distance between the segment `a`-`b` and the filled
/// axis-aligned rectangle `[min, max]` (0 when they overlap).
pub fn dist_segment_rect(a: Point, b: Point, min: Point, max: Point) -> f32 {
    let inside = |p: Point| p[0] >= min[0] && p[0] <= max[0] && p[1] >= min[1] && p[1] <= max[1];
    if inside(a) || inside(b) {
        return 0.0;
    }
    let corners = [min, [max[0], min[1]], max, [min[0], max[1]]];
    let mut best = f32::INFINITY;
    for i in 0..4 {
        let (p, q) = (corners[i], corners[(i + 1) % 4]);
        best = best.min(dist_segment_segment(a, b, p, q));
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances() {
        assert_eq!(dist_point_segment([0.0, 1.0], [-1.0, 0.0], [1.0, 0.0]), 1.0);
        assert_eq!(dist_point_segment([3.0, 0.0], [-1.0, 0.0], [1.0, 0.0]), 2.0);
        assert!(segments_intersect(
            [0.0, 0.0],
            [2.0, 2.0],
            [0.0, 2.0],
            [2.0, 0.0]
        ));
        assert!(!segments_intersect(
            [0.0, 0.0],
            [1.0, 0.0],
            [0.0, 1.0],
            [1.0, 1.0]
        ));
        assert_eq!(
            dist_segment_segment([0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]),
            1.0
        );
        let r = ([1.0, 1.0], [2.0, 2.0]);
        assert_eq!(dist_segment_rect([0.0, 0.0], [3.0, 3.0], r.0, r.1), 0.0);
        assert_eq!(dist_segment_rect([0.0, 1.5], [0.5, 1.5], r.0, r.1), 0.5);
        assert_eq!(dist_segment_rect([1.2, 1.2], [1.3, 1.3], r.0, r.1), 0.0);
    }

    #[test]
    fn capsule_span_matches_point_test() {
        let s = Shape::Capsule {
            a: [-1.0, -0.5],
            b: [0.7, 0.9],
            radius: 0.3,
        };
        for i in 0..200 {
            let y = -1.0 + i as f32 * 0.013;
            let span = s.row_span(y);
            for k in 0..400 {
                let x = -1.6 + k as f32 * 0.008;
                let inside = span.is_some_and(|(lo, hi)| x >= lo && x <= hi);
                let d = dist_point_segment([x, y], [-1.0, -0.5], [0.7, 0.9]);
                if (d - 0.3).abs() > 1e-4 {
                    assert_eq!(inside, d < 0.3, "x {x} y {y} d {d}");
                }
            }
        }
    }
}
