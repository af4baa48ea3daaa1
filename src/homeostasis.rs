//! Self-calibration (calibration mode `homeostatic`, equations.md section
//! 14): between cycles, each homeostatic area nudges the scales of the
//! classes into it toward a target mean output. It is host code run by
//! [`crate::simulation::Simulation`] on every engine alike, so the engines
//! differ only as far as the outputs they computed differ.

use crate::engine::{Engine, EngineError};
use crate::model::{CalibrationMode, Model, Sign};
use crate::schedule::Schedule;
use crate::state::Stage;

/// One area's controller.
#[derive(Clone, Debug, PartialEq)]
pub struct AreaControl {
    pub area: usize,
    /// m*.
    pub target: f64,
    /// eta.
    pub rate: f64,
    /// r_max.
    pub max_error: f64,
    pub schedule: Schedule,
}

impl AreaControl {
    /// `exp(eta r)` for an area whose mean output is `mean`: the factor of
    /// its excitatory scales (its inhibitory scales take the inverse).
    pub fn excitatory_factor(&self, mean: f64) -> f64 {
        let r = ((self.target - mean) / self.target).clamp(-self.max_error, self.max_error);
        (self.rate * r).exp()
    }
}

/// The controllers of a model's homeostatic areas (none for the others).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Homeostasis {
    pub areas: Vec<AreaControl>,
    /// Each class' sink area and sign, in network order.
    sinks: Vec<(usize, Sign)>,
}

/// `m_a`: the mean of an area's outputs, summed in f64 in node order.
pub fn mean_output(output: &[f32]) -> f64 {
    if output.is_empty() {
        return 0.0;
    }
    output.iter().map(|&s| s as f64).sum::<f64>() / output.len() as f64
}

impl Homeostasis {
    /// The controllers of the areas of `model` in mode `homeostatic`.
    pub fn of(model: &Model) -> Homeostasis {
        let areas = model
            .areas
            .iter()
            .enumerate()
            .filter(|(_, a)| a.calibration.mode == CalibrationMode::Homeostatic)
            .map(|(area, a)| AreaControl {
                area,
                target: a.calibration.target as f64,
                rate: a.calibration.rate as f64,
                max_error: a.calibration.max_error as f64,
                schedule: a.calibration.schedule,
            })
            .collect();
        // Growth makes the network's classes in this order (links in
        // order, each link's classes in order).
        let sinks = model
            .links
            .iter()
            .flat_map(|l| {
                let to = model.area_index(&l.to).unwrap_or(usize::MAX);
                l.classes.iter().map(move |c| (to, c.sign))
            })
            .collect();
        Homeostasis { areas, sinks }
    }

    /// Whether some area adjusts after cycle `t`.
    pub fn fires(&self, t: u64) -> bool {
        self.areas.iter().any(|c| c.schedule.fires(t))
    }

    /// The adjustment after cycle `t`: each area whose schedule fires reads
    /// its output and multiplies the scales of the classes into it (one
    /// `set_parameters` for all of them).
    pub fn adjust(&self, t: u64, engine: &mut dyn Engine) -> Result<(), EngineError> {
        let firing: Vec<&AreaControl> = self.areas.iter().filter(|c| c.schedule.fires(t)).collect();
        if firing.is_empty() {
            return Ok(());
        }
        let items: Vec<(usize, Stage)> = firing.iter().map(|c| (c.area, Stage::Output)).collect();
        let outputs = engine.read_stages(&items)?;
        let mut p = engine.parameters();
        if p.classes.len() != self.sinks.len() {
            return Err(EngineError::BadState(format!(
                "homeostasis for {} classes, the engine has {}",
                self.sinks.len(),
                p.classes.len()
            )));
        }
        for (c, out) in firing.iter().zip(&outputs) {
            let f = c.excitatory_factor(mean_output(out));
            for (k, (to, sign)) in self.sinks.iter().enumerate() {
                if *to != c.area {
                    continue;
                }
                let by = match sign {
                    Sign::Excitatory => f,
                    Sign::Inhibitory => 1.0 / f,
                };
                let w = &mut p.classes[k].scale;
                *w = (*w as f64 * by) as f32;
            }
        }
        engine.set_parameters(&p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn control() -> AreaControl {
        AreaControl {
            area: 0,
            target: 0.25,
            rate: 0.1,
            max_error: 5.0,
            schedule: Schedule::new(0, 10, None),
        }
    }

    #[test]
    fn the_factor_moves_the_drive_toward_the_target() {
        let c = control();
        assert_eq!(c.excitatory_factor(0.25), 1.0);
        // Silent: the relative error is 1, the factor exp(0.1).
        assert_eq!(c.excitatory_factor(0.0), 0.1f64.exp());
        // Saturated: (0.25 - 1) / 0.25 = -3.
        assert!((c.excitatory_factor(1.0) - (-0.3f64).exp()).abs() < 1e-15);
        // The clip: an error of -39 is held at -5.
        assert!((c.excitatory_factor(10.0) - (-0.5f64).exp()).abs() < 1e-15);
        // A wrong sign would raise the drive of a saturated area.
        assert!(c.excitatory_factor(1.0) < 1.0 && c.excitatory_factor(0.1) > 1.0);
    }

    #[test]
    fn the_mean_is_in_node_order_in_f64() {
        assert_eq!(mean_output(&[]), 0.0);
        assert_eq!(mean_output(&[0.5, 0.25]), 0.375);
        let v = vec![0.1f32; 1000];
        assert!((mean_output(&v) - 0.1f32 as f64).abs() < 1e-12);
    }
}
