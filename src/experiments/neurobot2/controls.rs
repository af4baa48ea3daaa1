//! The neurobot2 controls: does the closed loop do more than
//! follow its oscillator, and does learning both strengthen and weaken?
//!
//! One model (the built-in Neurobot II, with its visual->motor link
//! `vc2mc` given the retinal link's learning rule, so that vision-to-motor
//! links learn too) runs in one [`Simulation`] through two calls of
//! [`Simulation::run_until`]: `train` cycles with the oscillator, then
//! `off` cycles with the oscillator area clamped to 0 (switched off). The
//! same runs without any learning are the comparison (`no_learning`).
//!
//! * `oscillator_off_unexplained`: after the switch (skipping one
//!   oscillator period of transient), the share of the sender's variance
//!   (pooled over its nodes) that a least-squares fit on the oscillator's
//!   would-be phase (`[1, sin, cos]` at its period) leaves unexplained;
//!   `oscillator_on_unexplained` the same over the second half of
//!   training. Beside it `sender_sd_oscillator_off` and
//!   `angle_range_oscillator_off` (the largest joint's range, radians):
//!   a silent arm leaves everything "unexplained".
//! * `readout_r2`: the out-of-fold R^2 (5 contiguous folds, ridge, see
//!   [`readout`](super::readout)) of each joint angle from the visual
//!   cortex' output, over the second half of training (the last 4000
//!   visual updates at most), mean over joints and clamped to [0, 1]
//!   (`readout_r2_raw` unclamped); `readout_r2_shuffled` the same with the
//!   angles' time order permuted.
//! * `weights_above_095_at_20k`: the fraction of retina->visual weights
//!   above 0.95 at the end of training (20,000 cycles in the full run).
//! * `negative_change_fraction`: of every retina->visual weight change
//!   during training (each synapse at each learn update that changed it),
//!   the fraction that were decreases.

use super::readout::{cross_validated_r2, unexplained_by_period};
use crate::engine;
use crate::experiments::{ExperimentError, ExperimentOptions};
use crate::model::Model;
use crate::simulation::{Clamp, Observer, Simulation};
use crate::state::Stage;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Training and oscillator-off cycles of the full run and of `--quick`.
pub const TRAIN: u64 = 20_000;
pub const OFF: u64 = 4_000;
pub const QUICK_TRAIN: u64 = 2_000;
pub const QUICK_OFF: u64 = 1_000;
/// Visual updates at most that the readout uses.
pub const READOUT_SAMPLES: usize = 4000;
/// Weights above it count as saturated.
pub const HIGH_WEIGHT: f32 = 0.95;

/// One run's control measures (the report keys docs/experiments.md names).
#[derive(Clone, Debug, Serialize)]
pub struct Controls {
    pub oscillator_off_unexplained: f64,
    pub oscillator_on_unexplained: f64,
    pub sender_sd_oscillator_off: f64,
    pub angle_range_oscillator_off: f64,
    pub readout_r2: f64,
    pub readout_r2_raw: f64,
    pub readout_r2_shuffled: f64,
    pub readout_r2_shuffled_raw: f64,
    pub weights_above_095_at_20k: f64,
    pub negative_change_fraction: f64,
    pub weight_changes: u64,
    pub mean_weight_initial: f64,
    pub mean_weight_final: f64,
    pub train_cycles: u64,
    pub off_cycles: u64,
}

/// After every visual update (even cycles): the visual output, the sender
/// output and the joint angles.
struct Samples {
    visual: usize,
    sender: usize,
    cycles: Vec<u64>,
    vis: Vec<Vec<f32>>,
    send: Vec<Vec<f32>>,
    angles: Vec<Vec<f32>>,
}

impl Observer for Samples {
    type Error = ExperimentError;
    fn fires(&self, t: u64) -> bool {
        t.is_multiple_of(2)
    }
    fn observe(&mut self, t: u64, sim: &mut Simulation) -> Result<(), ExperimentError> {
        let o = sim
            .engine
            .read_stages(&[(self.visual, Stage::Output), (self.sender, Stage::Output)])?;
        self.cycles.push(t);
        self.vis.push(o[0].clone());
        self.send.push(o[1].clone());
        self.angles
            .push(sim.world.arm().map_or(Vec::new(), |a| a.angles().to_vec()));
        Ok(())
    }
}

/// The sign of every change of one class' weights between two reads.
struct WeightChanges {
    class: usize,
    until: u64,
    last: Vec<f32>,
    negative: u64,
    positive: u64,
}

impl Observer for WeightChanges {
    type Error = ExperimentError;
    fn fires(&self, t: u64) -> bool {
        t.is_multiple_of(2) && t < self.until
    }
    fn observe(&mut self, _t: u64, sim: &mut Simulation) -> Result<(), ExperimentError> {
        let w = sim.engine.read_weights(self.class)?;
        for (a, b) in self.last.iter().zip(&w) {
            if b < a {
                self.negative += 1;
            } else if b > a {
                self.positive += 1;
            }
        }
        self.last = w;
        Ok(())
    }
}

/// The model of the learning run (`learning`) or of the comparison.
pub fn control_model(seed: u64, learning: bool) -> Result<Model, ExperimentError> {
    let mut m = Model::load(None).map_err(ExperimentError::failed)?;
    m.seed = seed;
    let rule = m
        .links
        .iter()
        .find(|l| l.name == "r2vc")
        .and_then(|l| l.classes[0].learn.clone());
    for l in m.links.iter_mut() {
        for c in l.classes.iter_mut() {
            if !learning {
                c.learn = None;
            } else if l.name == "vc2mc" {
                c.learn = rule.clone();
            }
        }
    }
    Ok(m)
}

fn mean(v: &[f32]) -> f64 {
    v.iter().map(|&x| x as f64).sum::<f64>() / v.len().max(1) as f64
}

/// Mean over joints of the readout R^2 of the angles at `idx`.
fn readout(s: &Samples, idx: &[usize], shuffle: Option<u64>) -> f64 {
    let x: Vec<Vec<f64>> = idx
        .iter()
        .map(|&i| s.vis[i].iter().map(|&v| v as f64).collect())
        .collect();
    let mut order: Vec<usize> = idx.to_vec();
    if let Some(seed) = shuffle {
        order.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    }
    let joints = s.angles.first().map_or(0, |a| a.len());
    let r: Vec<f64> = (0..joints)
        .map(|j| {
            let y: Vec<f64> = order.iter().map(|&i| s.angles[i][j] as f64).collect();
            cross_validated_r2(&x, &y)
        })
        .collect();
    r.iter().sum::<f64>() / r.len().max(1) as f64
}

/// Runs one control arm and measures it.
pub fn run_controls(
    opts: &ExperimentOptions,
    seed: u64,
    learning: bool,
) -> Result<Controls, ExperimentError> {
    let (train, off) = if opts.quick {
        (QUICK_TRAIN, QUICK_OFF)
    } else {
        (TRAIN, OFF)
    };
    let model = control_model(seed, learning)?;
    let net = crate::growth::grow(&model).map_err(ExperimentError::failed)?;
    let area = |n: &str| {
        net.area_index(n)
            .ok_or_else(|| ExperimentError::Failed(format!("neurobot2 has no area {n}")))
    };
    let (visual, sender, osc) = (area("visual")?, area("sender")?, area("oscillator")?);
    let r2vc = net
        .classes
        .iter()
        .position(|c| c.name == "r2vc.exc")
        .ok_or_else(|| ExperimentError::Failed("neurobot2 has no r2vc.exc".into()))?;
    let initial = net.classes[r2vc].csr.weights.clone();
    let osc_nodes = net.areas[osc].nodes();
    let switch_off = Clamp::new(&net, "oscillator", (0..osc_nodes).collect(), 0.0)
        .map_err(ExperimentError::failed)?;
    let (eng, _) = engine::select(opts.backend, net).map_err(ExperimentError::failed)?;
    let mut sim = Simulation::new(&model, eng);
    let period = sim
        .world
        .oscillators()
        .first()
        .map_or(200.0, |o| o.period as f64);
    let mut samples = Samples {
        visual,
        sender,
        cycles: Vec::new(),
        vis: Vec::new(),
        send: Vec::new(),
        angles: Vec::new(),
    };
    let mut changes = WeightChanges {
        class: r2vc,
        until: train,
        last: initial.clone(),
        negative: 0,
        positive: 0,
    };
    sim.run_until(train, &mut [&mut samples, &mut changes], |_| true)?;
    let trained = sim.engine.read_weights(r2vc)?;
    sim.clamps.push(switch_off);
    sim.run_until(train + off, &mut [&mut samples], |_| true)?;
    let idx = |lo: u64, hi: u64| -> Vec<usize> {
        (0..samples.cycles.len())
            .filter(|&i| samples.cycles[i] >= lo && samples.cycles[i] < hi)
            .collect()
    };
    let sender_series = |ix: &[usize]| -> (Vec<Vec<f64>>, Vec<u64>) {
        let n = samples.send.first().map_or(0, |s| s.len());
        let series = (0..n)
            .map(|k| ix.iter().map(|&i| samples.send[i][k] as f64).collect())
            .collect();
        (series, ix.iter().map(|&i| samples.cycles[i]).collect())
    };
    let on = idx(train / 2, train);
    let off_ix = idx(train + period as u64, train + off);
    let (s_on, t_on) = sender_series(&on);
    let (s_off, t_off) = sender_series(&off_ix);
    let sd_off = s_off.iter().map(|s| super::mean_sd(s).1).sum::<f64>() / s_off.len().max(1) as f64;
    let joints = samples.angles.first().map_or(0, |a| a.len());
    let range_off = (0..joints)
        .map(|j| {
            let v: Vec<f64> = off_ix
                .iter()
                .map(|&i| samples.angles[i][j] as f64)
                .collect();
            let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            if hi >= lo {
                hi - lo
            } else {
                0.0
            }
        })
        .fold(0.0, f64::max);
    let read_ix: Vec<usize> = on[on.len().saturating_sub(READOUT_SAMPLES)..].to_vec();
    let r2 = readout(&samples, &read_ix, None);
    let r2_shuffled = readout(&samples, &read_ix, Some(seed));
    let total = changes.negative + changes.positive;
    Ok(Controls {
        oscillator_off_unexplained: unexplained_by_period(&s_off, &t_off, period),
        oscillator_on_unexplained: unexplained_by_period(&s_on, &t_on, period),
        sender_sd_oscillator_off: sd_off,
        angle_range_oscillator_off: range_off,
        readout_r2: r2.clamp(0.0, 1.0),
        readout_r2_raw: r2,
        readout_r2_shuffled: r2_shuffled.clamp(0.0, 1.0),
        readout_r2_shuffled_raw: r2_shuffled,
        weights_above_095_at_20k: trained.iter().filter(|&&w| w > HIGH_WEIGHT).count() as f64
            / trained.len().max(1) as f64,
        negative_change_fraction: if total > 0 {
            changes.negative as f64 / total as f64
        } else {
            0.0
        },
        weight_changes: total,
        mean_weight_initial: mean(&initial),
        mean_weight_final: mean(&trained),
        train_cycles: train,
        off_cycles: off,
    })
}
