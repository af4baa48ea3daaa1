//! Measures of a run, computed while it runs: an [`Observer`] of the one
//! run loop that reads the measured stages after every cycle of their
//! windows and folds them into one [`Accum`] per measure.

use super::spec::Stat;
use crate::run::RunError;
use crate::simulation::{Observer, Simulation};
use crate::state::Stage;

/// Running sums of values, in the order they come (node order within a
/// cycle, cycles in order): the same values in the same order give the
/// same bits, so a recording of the run reproduces the measure exactly.
#[derive(Clone, Debug)]
pub struct Accum {
    n: u64,
    sum: f64,
    sum_sq: f64,
    min: f64,
    max: f64,
}

impl Default for Accum {
    fn default() -> Self {
        Accum {
            n: 0,
            sum: 0.0,
            sum_sq: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
        }
    }
}

impl Accum {
    /// Folds in one cycle's values.
    pub fn add(&mut self, values: &[f32]) {
        for &v in values {
            let x = v as f64;
            self.n += 1;
            self.sum += x;
            self.sum_sq += x * x;
            self.min = self.min.min(x);
            self.max = self.max.max(x);
        }
    }

    /// The statistic; NaN with no values.
    pub fn value(&self, stat: Stat) -> f64 {
        if self.n == 0 {
            return f64::NAN;
        }
        let n = self.n as f64;
        let mean = self.sum / n;
        match stat {
            Stat::Mean => mean,
            // Population variance, floored at 0 against rounding.
            Stat::Std => (self.sum_sq / n - mean * mean).max(0.0).sqrt(),
            Stat::Min => self.min,
            Stat::Max => self.max,
        }
    }
}

/// What a measure reads: area index, stage, first cycle, statistic.
#[derive(Clone, Copy, Debug)]
pub struct Target {
    pub area: usize,
    pub stage: Stage,
    pub from: u64,
    pub stat: Stat,
}

/// The measures of one run.
pub struct Measures {
    targets: Vec<Target>,
    accums: Vec<Accum>,
    /// The first cycle after which a measured value was NaN or infinite.
    pub non_finite: Option<u64>,
}

impl Measures {
    pub fn new(targets: Vec<Target>) -> Self {
        let accums = vec![Accum::default(); targets.len()];
        Measures {
            targets,
            accums,
            non_finite: None,
        }
    }

    /// Each measure's value, in order.
    pub fn values(&self) -> Vec<f64> {
        self.targets
            .iter()
            .zip(&self.accums)
            .map(|(t, a)| a.value(t.stat))
            .collect()
    }
}

impl Observer for Measures {
    type Error = RunError;
    fn fires(&self, t: u64) -> bool {
        self.targets.iter().any(|m| t >= m.from)
    }
    fn observe(&mut self, t: u64, sim: &mut Simulation) -> Result<(), RunError> {
        let items: Vec<(usize, Stage)> = self
            .targets
            .iter()
            .filter(|m| t >= m.from)
            .map(|m| (m.area, m.stage))
            .collect();
        let read = sim.engine.read_stages(&items)?;
        let live = self
            .targets
            .iter()
            .zip(self.accums.iter_mut())
            .filter(|(m, _)| t >= m.from);
        for ((_, acc), values) in live.zip(&read) {
            if self.non_finite.is_none() && values.iter().any(|v| !v.is_finite()) {
                self.non_finite = Some(t);
            }
            acc.add(values);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_match_a_two_pass_computation() {
        let data: Vec<f32> = (0..97)
            .map(|i| ((i * 37) % 11) as f32 * 0.25 - 1.0)
            .collect();
        let mut a = Accum::default();
        a.add(&data[..40]);
        a.add(&data[40..]);
        let n = data.len() as f64;
        let mean = data.iter().map(|&x| x as f64).sum::<f64>() / n;
        let var = data.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / n;
        assert!((a.value(Stat::Mean) - mean).abs() < 1e-12);
        assert!((a.value(Stat::Std) - var.sqrt()).abs() < 1e-9);
        assert_eq!(a.value(Stat::Min), -1.0);
        assert_eq!(a.value(Stat::Max), 1.5);
        // A wrong input moves every statistic the check reads.
        let mut b = Accum::default();
        b.add(&data[1..]);
        assert!((b.value(Stat::Mean) - mean).abs() > 1e-6);
        assert!(Accum::default().value(Stat::Mean).is_nan());
    }
}
