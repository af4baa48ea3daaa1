//! Non-self objects: discs and rectangles moving at a constant velocity and
//! bouncing off the world bounds (equations.md section 6).

use super::geometry::Shape;
use super::ObjectNow;
use crate::model::{Object, ObjectShape};

impl ObjectNow {
    /// The object as the model places it at cycle 0.
    pub fn from_model(o: &Object) -> ObjectNow {
        ObjectNow {
            shape: o.shape,
            center: o.center,
            radius: o.radius,
            size: o.size,
            velocity: o.velocity,
        }
    }

    /// Half the object's extent along x and y.
    pub fn half_extent(&self) -> [f32; 2] {
        match self.shape {
            ObjectShape::Disc => [self.radius, self.radius],
            ObjectShape::Rect => [0.5 * self.size[0], 0.5 * self.size[1]],
        }
    }

    /// The object's shape where it stands now.
    pub fn shape(&self) -> Shape {
        match self.shape {
            ObjectShape::Disc => Shape::Disc {
                center: self.center,
                radius: self.radius,
            },
            ObjectShape::Rect => {
                let h = self.half_extent();
                Shape::Rect {
                    min: [self.center[0] - h[0], self.center[1] - h[1]],
                    max: [self.center[0] + h[0], self.center[1] + h[1]],
                }
            }
        }
    }

    /// One cycle of motion inside `bounds = [x0, y0, x1, y1]`.
    ///
    /// Per axis: the centre moves by the velocity; if that would carry the
    /// shape's edge past a wall it is moving towards, that velocity
    /// component is reflected and the position mirrored at the wall, so an
    /// object that starts inside stays inside. An object placed partly
    /// outside to begin with is never pushed further out: it turns and
    /// drifts back in. Objects wider than the bounds simply turn at each
    /// wall.
    pub fn step(&mut self, bounds: [f32; 4]) {
        let h = self.half_extent();
        for axis in 0..2 {
            let lo = bounds[axis] + h[axis];
            let hi = bounds[axis + 2] - h[axis];
            let (c, v) = bounce(self.center[axis], self.velocity[axis], lo, hi);
            self.center[axis] = c;
            self.velocity[axis] = v;
        }
    }
}

/// One axis of [`ObjectNow::step`]: `lo..=hi` is the allowed centre range.
fn bounce(c: f32, v: f32, lo: f32, hi: f32) -> (f32, f32) {
    let n = c + v;
    if v < 0.0 && n < lo {
        if c < lo {
            return (c, -v);
        }
        let m = 2.0 * lo - n;
        return (if lo <= hi { m.min(hi) } else { m }, -v);
    }
    if v > 0.0 && n > hi {
        if c > hi {
            return (c, -v);
        }
        let m = 2.0 * hi - n;
        return (if lo <= hi { m.max(lo) } else { m }, -v);
    }
    (n, v)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: (f32, f32), b: (f32, f32)) -> bool {
        (a.0 - b.0).abs() < 1e-6 && (a.1 - b.1).abs() < 1e-6
    }

    #[test]
    fn bounce_mirrors_at_the_wall() {
        assert!(close(bounce(0.5, 0.3, -1.0, 0.6), (0.4, -0.3)));
        assert!(close(bounce(-0.9, -0.3, -1.0, 1.0), (-0.8, 0.3)));
        // Outside already: turn, do not move further out.
        assert!(close(bounce(-2.0, -0.3, -1.0, 1.0), (-2.0, 0.3)));
        assert!(close(bounce(0.0, 0.0, -1.0, 1.0), (0.0, 0.0)));
        assert!(close(bounce(0.25, 0.5, -1.0, 1.0), (0.75, 0.5)));
        // Faster than the bounds are wide: clamped inside.
        assert!(close(bounce(0.0, 5.0, -1.0, 1.0), (-1.0, -5.0)));
    }
}
