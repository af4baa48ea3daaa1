//! The one schedule type: `{start, every, end}` (thesis: sa-cycle, learn-cycle,
//! external-input, output-effect, draw-cycle all share this shape).

use serde::{Deserialize, Serialize};

/// Fires at cycle `t` iff `t >= start`, `(t - start) % every == 0` and
/// (`end` absent or `t <= end`). `every` is validated to be at least 1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Schedule {
    #[serde(default)]
    pub start: u64,
    #[serde(default = "one")]
    pub every: u64,
    #[serde(default)]
    pub end: Option<u64>,
}

fn one() -> u64 {
    1
}

impl Default for Schedule {
    fn default() -> Self {
        Schedule::every_cycle()
    }
}

impl Schedule {
    pub const fn every_cycle() -> Self {
        Schedule {
            start: 0,
            every: 1,
            end: None,
        }
    }

    pub const fn new(start: u64, every: u64, end: Option<u64>) -> Self {
        Schedule { start, every, end }
    }

    /// Whether this schedule fires at cycle `t`. An `every` of 0 (rejected by
    /// validation) never fires rather than dividing by zero.
    pub fn fires(&self, t: u64) -> bool {
        if self.every == 0 || t < self.start {
            return false;
        }
        if let Some(end) = self.end {
            if t > end {
                return false;
            }
        }
        (t - self.start).is_multiple_of(self.every)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fires_on_start_every_and_end() {
        let s = Schedule::new(2, 3, Some(11));
        let fired: Vec<u64> = (0..20).filter(|&t| s.fires(t)).collect();
        assert_eq!(fired, vec![2, 5, 8, 11]);
        let open = Schedule::new(4, 2, None);
        assert!(!open.fires(3) && open.fires(4) && !open.fires(5) && open.fires(1000));
        assert!(!Schedule::new(0, 0, None).fires(0));
    }
}
