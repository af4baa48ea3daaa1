//! Measures of a run, computed while it runs: an [`Observer`] of the one
//! run loop that reads what each measure needs after every cycle of its
//! window (a stage, the arm's joint angles) or after the last cycle (a
//! class' weights) and folds it into one [`Accum`] per measure.

use super::spec::Stat;
use crate::metrics;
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
    /// Values strictly above and below `threshold` (when there is one).
    threshold: Option<f64>,
    above: u64,
    below: u64,
}

impl Default for Accum {
    fn default() -> Self {
        Accum::with_threshold(None)
    }
}

impl Accum {
    /// An empty accumulator that also counts values beyond `threshold`.
    pub fn with_threshold(threshold: Option<f64>) -> Self {
        Accum {
            n: 0,
            sum: 0.0,
            sum_sq: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            threshold,
            above: 0,
            below: 0,
        }
    }

    /// Folds in one cycle's values.
    pub fn add(&mut self, values: &[f32]) {
        for &v in values {
            let x = v as f64;
            self.n += 1;
            self.sum += x;
            self.sum_sq += x * x;
            self.min = self.min.min(x);
            self.max = self.max.max(x);
            if let Some(th) = self.threshold {
                self.above += u64::from(x > th);
                self.below += u64::from(x < th);
            }
        }
    }

    /// The statistic; NaN with no values (and for the statistics an
    /// accumulator of values does not hold: bubbles, coverage).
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
            Stat::FractionAbove if self.threshold.is_some() => self.above as f64 / n,
            Stat::FractionBelow if self.threshold.is_some() => self.below as f64 / n,
            _ => f64::NAN,
        }
    }
}

/// What a measure reads.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reads {
    /// A stage of an area (`width x height` nodes), every cycle of the
    /// window.
    Stage {
        area: usize,
        stage: Stage,
        width: usize,
        height: usize,
    },
    /// A class' weights after cycle `last` (the run's last).
    Weights { class: usize, last: u64 },
    /// The arm's joint angle, every cycle of the window.
    Joint { joint: usize },
}

/// One measure as the run computes it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Target {
    pub reads: Reads,
    /// The window's first cycle.
    pub from: u64,
    pub stat: Stat,
    pub threshold: Option<f64>,
}

impl Target {
    /// The measure as it reads `model`, one run's model: a sweep may set an
    /// area's size, so a stage measure takes the run's width and height,
    /// not the base model's the spec was checked against.
    pub fn in_model(self, model: &crate::model::Model) -> Target {
        let reads = match self.reads {
            Reads::Stage { area, stage, .. } if area < model.areas.len() => Reads::Stage {
                area,
                stage,
                width: model.areas[area].width(),
                height: model.areas[area].height(),
            },
            r => r,
        };
        Target { reads, ..self }
    }

    /// Whether the measure reads anything after cycle `t`.
    fn reads_at(&self, t: u64) -> bool {
        match self.reads {
            Reads::Weights { last, .. } => t == last,
            _ => t >= self.from,
        }
    }
}

/// One measure's running state.
#[derive(Clone, Debug)]
enum Folded {
    /// Values of a stage or of weights (for `bubbles`: the cycles' counts).
    Values(Accum),
    /// The joint angles seen (coverage needs the limits, read at the end).
    Angles(Vec<f32>, Option<[f32; 2]>),
}

/// The measures of one run.
pub struct Measures {
    targets: Vec<Target>,
    folded: Vec<Folded>,
    /// The first cycle after which a measured value was NaN or infinite.
    pub non_finite: Option<u64>,
}

impl Measures {
    pub fn new(targets: Vec<Target>) -> Self {
        let folded = targets
            .iter()
            .map(|t| match t.reads {
                Reads::Joint { .. } => Folded::Angles(Vec::new(), None),
                _ => Folded::Values(Accum::with_threshold(t.threshold)),
            })
            .collect();
        Measures {
            targets,
            folded,
            non_finite: None,
        }
    }

    /// Each measure's value, in order (NaN for a measure that saw nothing,
    /// such as a joint of a model without an arm).
    pub fn values(&self) -> Vec<f64> {
        self.targets
            .iter()
            .zip(&self.folded)
            .map(|(t, f)| match f {
                Folded::Values(a) if t.stat == Stat::Bubbles => a.value(Stat::Mean),
                Folded::Values(a) => a.value(t.stat),
                Folded::Angles(seen, Some([lo, hi])) if !seen.is_empty() => {
                    metrics::coverage(seen, *lo, *hi)
                }
                Folded::Angles(..) => f64::NAN,
            })
            .collect()
    }

    fn note(&mut self, t: u64, values: &[f32]) {
        if self.non_finite.is_none() && values.iter().any(|v| !v.is_finite()) {
            self.non_finite = Some(t);
        }
    }
}

impl Observer for Measures {
    type Error = RunError;
    fn fires(&self, t: u64) -> bool {
        self.targets.iter().any(|m| m.reads_at(t))
    }
    fn observe(&mut self, t: u64, sim: &mut Simulation) -> Result<(), RunError> {
        let live: Vec<usize> = (0..self.targets.len())
            .filter(|&k| self.targets[k].reads_at(t))
            .collect();
        let stages: Vec<(usize, Stage)> = live
            .iter()
            .filter_map(|&k| match self.targets[k].reads {
                Reads::Stage { area, stage, .. } => Some((area, stage)),
                _ => None,
            })
            .collect();
        let mut read = sim.engine.read_stages(&stages)?.into_iter();
        for k in live {
            let target = self.targets[k];
            match target.reads {
                Reads::Stage { width, height, .. } => {
                    let values = read.next().expect("one read per stage measure");
                    self.note(t, &values);
                    let Folded::Values(acc) = &mut self.folded[k] else {
                        continue;
                    };
                    if target.stat == Stat::Bubbles {
                        acc.add(&[metrics::count_bubbles(&values, width, height) as f32]);
                    } else {
                        acc.add(&values);
                    }
                }
                Reads::Weights { class, .. } => {
                    let w = sim.engine.read_weights(class)?;
                    self.note(t, &w);
                    if let Folded::Values(acc) = &mut self.folded[k] {
                        acc.add(&w);
                    }
                }
                Reads::Joint { joint } => {
                    let Some(arm) = sim.world.arm() else { continue };
                    let (Some(&angle), Some(&limits)) =
                        (arm.angles().get(joint), arm.limits().get(joint))
                    else {
                        continue;
                    };
                    self.note(t, &[angle]);
                    if let Folded::Angles(seen, lim) = &mut self.folded[k] {
                        seen.push(angle);
                        *lim = Some(limits);
                    }
                }
            }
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
