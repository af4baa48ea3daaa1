//! Border handling of candidate source positions (equations.md section 7).

use crate::model::Border;

/// Maps an integer candidate position along one axis of a sheet `width`
/// nodes wide to a node coordinate, or `None` when `clip` drops it.
///
/// - `mirror` reflects about the edge nodes without repeating them
///   (-1 -> 1, width -> width - 2), repeatedly for far-out positions: the
///   reflection has period `2 (width - 1)`. A sheet of width 1 maps
///   everything to 0.
/// - `wrap` is a torus: the position modulo `width`.
/// - `clip` keeps positions inside `[0, width)` and drops the rest.
pub fn map(pos: i64, width: usize, border: Border) -> Option<u32> {
    let w = width as i64;
    if (0..w).contains(&pos) {
        return Some(pos as u32);
    }
    match border {
        Border::Clip => None,
        Border::Wrap => Some(pos.rem_euclid(w) as u32),
        Border::Mirror => {
            if w <= 1 {
                return Some(0);
            }
            let period = 2 * (w - 1);
            let m = pos.rem_euclid(period);
            Some(if m >= w { period - m } else { m } as u32)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reflection done the slow way: bounce off the edges until inside.
    fn bounce(mut p: i64, w: i64) -> i64 {
        if w == 1 {
            return 0;
        }
        while p < 0 || p >= w {
            if p < 0 {
                p = -p;
            }
            if p >= w {
                p = 2 * (w - 1) - p;
            }
        }
        p
    }

    #[test]
    fn mirror_reflects_without_repeating_the_edge() {
        assert_eq!(map(-1, 5, Border::Mirror), Some(1));
        assert_eq!(map(-2, 5, Border::Mirror), Some(2));
        assert_eq!(map(5, 5, Border::Mirror), Some(3));
        assert_eq!(map(6, 5, Border::Mirror), Some(2));
        for w in 1..7 {
            for p in -40..40 {
                assert_eq!(
                    map(p, w as usize, Border::Mirror),
                    Some(bounce(p, w) as u32),
                    "p={p} w={w}"
                );
            }
        }
    }

    #[test]
    fn wrap_and_clip() {
        assert_eq!(map(-1, 5, Border::Wrap), Some(4));
        assert_eq!(map(5, 5, Border::Wrap), Some(0));
        assert_eq!(map(-11, 5, Border::Wrap), Some(4));
        assert_eq!(map(-1, 5, Border::Clip), None);
        assert_eq!(map(5, 5, Border::Clip), None);
        assert_eq!(map(4, 5, Border::Clip), Some(4));
        assert_eq!(map(3, 1, Border::Wrap), Some(0));
    }
}
