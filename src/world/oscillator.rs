//! Motor oscillators (thesis Section 4.2.3.3): an input area whose node m
//! outputs `amplitude * (0.5 + 0.5 * sin(2 pi t / period + phase_m))`.

use crate::model;
use crate::schedule::Schedule;
use std::f64::consts::PI;

/// An oscillator bound to its input area.
#[derive(Clone, Debug, PartialEq)]
pub struct Oscillator {
    /// Index of the driven input area.
    pub area: usize,
    pub period: f32,
    pub amplitude: f32,
    /// Phase of every node (radians).
    pub phases: Vec<f32>,
    pub schedule: Schedule,
}

impl Oscillator {
    /// `nodes` is the size of the driven area. Phases the model gives are
    /// used as they are (validation checks their count); a count that does
    /// not match is padded with the default phases or cut.
    pub fn new(area: usize, cfg: &model::Oscillator, nodes: usize) -> Oscillator {
        let mut phases = default_phases(nodes);
        if let Some(given) = &cfg.phases {
            for (p, &g) in phases.iter_mut().zip(given) {
                *p = g;
            }
        }
        Oscillator {
            area,
            period: cfg.period,
            amplitude: cfg.amplitude,
            phases,
            schedule: cfg.schedule,
        }
    }

    /// The outputs of every node at cycle `t`. Computed in f64 so that late
    /// cycles keep their phase precision.
    pub fn outputs(&self, t: u64) -> Vec<f32> {
        let period = self.period as f64;
        let base = if period > 0.0 {
            2.0 * PI * ((t as f64 % period) / period)
        } else {
            0.0
        };
        let amp = self.amplitude as f64;
        self.phases
            .iter()
            .map(|&p| (amp * (0.5 + 0.5 * (base + p as f64).sin())) as f32)
            .collect()
    }
}

/// Default phases of `nodes` oscillator nodes: for an even count, node
/// `m = 2j + k` (joint j, k = 0 agonist, 1 antagonist) has phase
/// `j * 2 pi / joints + k * pi` with `joints = nodes / 2`, so the agonist and
/// antagonist of a joint are in opposite phase and the joints are spread
/// evenly over the cycle. For an odd count, node m has phase `m * pi`.
pub fn default_phases(nodes: usize) -> Vec<f32> {
    if nodes.is_multiple_of(2) {
        let joints = (nodes / 2).max(1) as f64;
        (0..nodes)
            .map(|m| ((m / 2) as f64 * 2.0 * PI / joints + (m % 2) as f64 * PI) as f32)
            .collect()
    } else {
        (0..nodes).map(|m| (m as f64 * PI) as f32).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_phases_pair_and_spread() {
        let p = default_phases(6);
        let tau = 2.0 * std::f32::consts::PI;
        let expect = [
            0.0,
            0.5,
            1.0 / 3.0,
            1.0 / 3.0 + 0.5,
            2.0 / 3.0,
            2.0 / 3.0 + 0.5,
        ];
        for (a, e) in p.iter().zip(expect) {
            assert!((a - e * tau).abs() < 1e-5, "{p:?}");
        }
        assert_eq!(default_phases(3).len(), 3);
    }
}
