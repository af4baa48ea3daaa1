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

use super::readout::{folds, unexplained_by_period};
use crate::engine;
use crate::experiments::data::MeasurementData;
use crate::experiments::{ExperimentError, ExperimentOptions};
use crate::model::{CalibrationMode, Model};
use crate::simulation::{Clamp, Observer, Simulation};
use crate::state::Stage;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Training and oscillator-off cycles of the full run and of `--quick`.
pub const TRAIN: u64 = 20_000;
pub const OFF: u64 = 4_000;
pub const QUICK_TRAIN: u64 = 2_000;
pub const QUICK_OFF: u64 = 1_000;
/// Visual updates at most that the readout uses.
pub const READOUT_SAMPLES: usize = 4000;
/// Weights above it count as saturated.
pub const HIGH_WEIGHT: f32 = 0.95;
/// A joint this close to a limit (radians) sits at it.
pub const AT_LIMIT: f32 = 0.01;

/// One run's control measures (the report keys docs/experiments.md names).
#[derive(Clone, Debug, Serialize)]
pub struct Controls {
    pub variant: Variant,
    pub oscillator_off_unexplained: f64,
    pub oscillator_on_unexplained: f64,
    pub sender_sd_oscillator_on: f64,
    pub angle_range_oscillator_on: f64,
    /// Share of (sample, joint) pairs of the second half of training with
    /// the joint within [`AT_LIMIT`] of a limit: whether the oscillator
    /// drives the arm into its limits.
    pub limit_share_oscillator_on: f64,
    /// The same per joint.
    pub limit_share_per_joint_oscillator_on: Vec<f64>,
    pub sender_sd_oscillator_off: f64,
    pub angle_range_oscillator_off: f64,
    pub sender_sd_vc2mc_cut: f64,
    pub angle_range_vc2mc_cut: f64,
    pub moves_under_visual_control: bool,
    pub readout_r2: f64,
    pub readout_r2_raw: f64,
    pub readout_r2_shuffled: f64,
    pub readout_r2_shuffled_raw: f64,
    pub readout_r2_retina_raw: f64,
    pub visual_readout: Readout,
    pub retina_readout: Readout,
    pub weights_above_095_at_20k: f64,
    pub negative_change_fraction: f64,
    pub weight_changes: u64,
    pub mean_weight_initial: f64,
    pub mean_weight_final: f64,
    pub vc2mc_mean_weight_final: f64,
    /// [`share_of_oscillator`] of this network (applied only when the
    /// variant rescales at the switch).
    pub vc2mc_share_of_oscillator: f64,
    pub post_above_theta_fraction: f64,
    pub post_average_quantiles: [f64; 3],
    pub motor_post_above_theta_fraction: f64,
    pub motor_post_average_quantiles: [f64; 3],
    pub train_cycles: u64,
    pub off_cycles: u64,
}

/// After every visual update (even cycles): the visual output and
/// running average, the retina, the sender output and the joint angles.
struct Samples {
    visual: usize,
    sender: usize,
    retina: usize,
    motor: usize,
    cycles: Vec<u64>,
    vis: Vec<Vec<f32>>,
    avg: Vec<Vec<f32>>,
    motor_avg: Vec<Vec<f32>>,
    ret: Vec<Vec<f32>>,
    send: Vec<Vec<f32>>,
    angles: Vec<Vec<f32>>,
}

/// Per joint, the share of the samples at `ix` with the joint within
/// [`AT_LIMIT`] of one of its `limits`.
pub fn limit_shares(angles: &[Vec<f32>], ix: &[usize], limits: &[[f32; 2]]) -> Vec<f64> {
    limits
        .iter()
        .enumerate()
        .map(|(j, [lo, hi])| {
            let at = ix
                .iter()
                .filter_map(|&i| angles[i].get(j))
                .filter(|&&a| a - lo <= AT_LIMIT || hi - a <= AT_LIMIT)
                .count();
            at as f64 / ix.len().max(1) as f64
        })
        .collect()
}

impl Observer for Samples {
    type Error = ExperimentError;
    fn fires(&self, t: u64) -> bool {
        t.is_multiple_of(2)
    }
    fn observe(&mut self, t: u64, sim: &mut Simulation) -> Result<(), ExperimentError> {
        let o = sim.engine.read_stages(&[
            (self.visual, Stage::Output),
            (self.sender, Stage::Output),
            (self.retina, Stage::Output),
            (self.visual, Stage::Average),
            (self.motor, Stage::Average),
        ])?;
        self.cycles.push(t);
        let mut o = o.into_iter();
        let mut next = || o.next().unwrap_or_default();
        self.vis.push(next());
        self.send.push(next());
        self.ret.push(next());
        self.avg.push(next());
        self.motor_avg.push(next());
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

/// What one control arm changes in the built-in model: the rule family of
/// equations.md section 4 for r2vc (and vc2mc, which gets the same
/// rule), and whether the neural areas self-calibrate (section 14).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Variant {
    /// false: no class learns (the comparison).
    pub learning: bool,
    /// R of r2vc and vc2mc.
    pub rule: [f32; 4],
    /// theta_post of r2vc and of vc2mc (activation units).
    pub theta_post: [f32; 2],
    /// Every neural area in calibration mode `homeostatic` from the
    /// thesis' calibration [`HOMEOSTATIC_A`], section 14's defaults.
    pub homeostatic: bool,
    /// false: the disc stands still where the built-in model starts it,
    /// so the scene changes only with the arm.
    pub disc_moves: bool,
    /// R of vc2mc when it is not r2vc's (`None`: `rule`).
    #[serde(default)]
    pub vc2mc_rule: Option<[f32; 4]>,
    /// Transmission delay of vc2mc (equations.md section 11), cycles: the
    /// motor cortex reads, and learns from, the visual output of that many
    /// cycles before.
    #[serde(default)]
    pub vc2mc_delay: u32,
    /// At the switch, vc2mc's scale takes the oscillator's share of the
    /// motor cortex' fan-in ([`share_of_oscillator`]).
    #[serde(default)]
    pub rescale_at_switch: bool,
    /// At the switch, the motor and sender areas start the homeostatic
    /// controller (section 14's defaults) from their current scales.
    #[serde(default)]
    pub homeostatic_after_switch: bool,
    /// From the switch on, the disc moves with the built-in model's
    /// velocity (the eye sees an object move).
    #[serde(default)]
    pub disc_moves_after_switch: bool,
    /// Priority of mc2vc (the motor cortex' feedback onto the visual
    /// cortex); `None`: the built-in 0.3. 0 takes it out of the visual
    /// cortex' fan-in, so the retina's share grows.
    #[serde(default)]
    pub mc2vc_priority: Option<f32>,
    /// The arm's `gain` (target velocity per unit of agonist-antagonist
    /// difference); `None`: the built-in 0.2. Lower: the oscillator moves
    /// the arm less far per half period, off its limits.
    #[serde(default)]
    pub arm_gain: Option<f32>,
    /// The oscillator's `amplitude`; `None`: the built-in 1.0.
    #[serde(default)]
    pub oscillator_amplitude: Option<f32>,
    /// Priority of osc2mc (the oscillator's drive of the motor cortex);
    /// `None`: the built-in 20.
    #[serde(default)]
    pub oscillator_priority: Option<f32>,
    /// vc2mc from every visual node to every motor node (`full`) instead
    /// of the built-in Gaussian, so that learning, not the map's
    /// geometry, decides which posture drives which stripe.
    #[serde(default)]
    pub vc2mc_full: bool,
    /// theta_pre of vc2mc (output units); `None`: r2vc's (the thesis'
    /// 0.1). At the visual output's typical value a link also learns when
    /// its visual node is below it, so the rule's last two branches apply.
    #[serde(default)]
    pub vc2mc_theta_pre: Option<f32>,
    /// At the switch, vc2mc's scale is also multiplied by this (after
    /// the share, if any): how strong the visual drive must be to steer
    /// the motor cortex. `None`: 1.
    #[serde(default)]
    pub vc2mc_gain_at_switch: Option<f32>,
    /// vc2mc's presynaptic threshold theta_E (equations.md, link
    /// classes; output units); `None`: the built-in 0. Above the visual
    /// output's typical value only the visual nodes a posture drives
    /// strongly reach the motor cortex (the fourth search).
    #[serde(default)]
    pub vc2mc_threshold: Option<f32>,
}

/// The thesis' estimated calibration the homeostatic variants start from.
pub const HOMEOSTATIC_A: f32 = 0.1;

impl Variant {
    /// The built-in rule (`[1, -1, 0, 0]`, theta_post 0.04), fixed
    /// calibration: what issue 12 measured.
    pub const BUILT_IN: Variant = Variant {
        learning: true,
        rule: [1.0, -1.0, 0.0, 0.0],
        theta_post: [0.04, 0.04],
        homeostatic: false,
        disc_moves: true,
        vc2mc_rule: None,
        vc2mc_delay: 0,
        rescale_at_switch: false,
        homeostatic_after_switch: false,
        disc_moves_after_switch: false,
        mc2vc_priority: None,
        arm_gain: None,
        oscillator_amplitude: None,
        oscillator_priority: None,
        vc2mc_full: false,
        vc2mc_theta_pre: None,
        vc2mc_gain_at_switch: None,
        vc2mc_threshold: None,
    };
    /// The variant chosen on seeds 1-3 by the rule written down before
    /// the runs (docs/experiments.md, "neurobot2 controls"): the rule
    /// family's heterosynaptic branch (`pre_below_post_above` = -1), so
    /// that a link from a silent retinal cell onto an active visual node
    /// weakens, and the disc standing still, so that the retinal image is
    /// a function of the arm's posture alone.
    pub const CHOSEN: Variant = Variant::V1;
    /// V1 of the first search: the rule family's heterosynaptic branch on
    /// r2vc and vc2mc, the disc still.
    pub const V1: Variant = Variant {
        learning: true,
        rule: [1.0, -1.0, -1.0, 0.0],
        theta_post: [0.04, 0.04],
        homeostatic: false,
        disc_moves: false,
        vc2mc_rule: None,
        vc2mc_delay: 0,
        rescale_at_switch: false,
        homeostatic_after_switch: false,
        disc_moves_after_switch: false,
        mc2vc_priority: None,
        arm_gain: None,
        oscillator_amplitude: None,
        oscillator_priority: None,
        vc2mc_full: false,
        vc2mc_theta_pre: None,
        vc2mc_gain_at_switch: None,
        vc2mc_threshold: None,
    };
    /// N1 of the second search (docs/experiments.md): vc2mc learns the
    /// thesis' rule at the motor s* median, a quarter period late (a
    /// posture learns the motion that followed it).
    pub const N1: Variant = Variant {
        theta_post: [0.04, 0.25],
        vc2mc_rule: Some([1.0, -1.0, 0.0, 0.0]),
        vc2mc_delay: 50,
        ..Variant::V1
    };
    /// N2: N1, and vc2mc takes the oscillator's share at the switch.
    pub const N2: Variant = Variant {
        rescale_at_switch: true,
        ..Variant::N1
    };
    /// N3: N1, and the motor and sender areas self-calibrate after the
    /// switch.
    pub const N3: Variant = Variant {
        homeostatic_after_switch: true,
        ..Variant::N1
    };
    /// N4: N2, and the disc moves after the switch.
    pub const N4: Variant = Variant {
        disc_moves_after_switch: true,
        ..Variant::N2
    };
    /// N5: N2 without the delay (the control for the lag).
    pub const N5: Variant = Variant {
        vc2mc_delay: 0,
        ..Variant::N2
    };
    /// The second search's candidates, by their names in
    /// docs/experiments.md.
    pub const CANDIDATES: [(&'static str, Variant); 6] = [
        ("N0", Variant::V1),
        ("N1", Variant::N1),
        ("N2", Variant::N2),
        ("N3", Variant::N3),
        ("N4", Variant::N4),
        ("N5", Variant::N5),
    ];
    /// `base` with a gentler training motion (the third search): the
    /// arm's gain, the oscillator's amplitude, osc2mc's priority (`None`
    /// keeps the built-in value).
    const fn gentle(
        base: Variant,
        arm_gain: Option<f32>,
        oscillator_amplitude: Option<f32>,
        oscillator_priority: Option<f32>,
    ) -> Variant {
        Variant {
            arm_gain,
            oscillator_amplitude,
            oscillator_priority,
            ..base
        }
    }
    /// The third search's candidates, by their names in
    /// docs/experiments.md ("third search").
    pub const GENTLE: [(&'static str, Variant); 12] = [
        ("N10", Variant::gentle(Variant::N1, Some(0.1), None, None)),
        ("N11", Variant::N11),
        ("N12", Variant::gentle(Variant::N2, Some(0.05), None, None)),
        ("N13", Variant::gentle(Variant::N1, None, Some(0.5), None)),
        ("N14", Variant::gentle(Variant::N1, None, Some(0.25), None)),
        ("N15", Variant::gentle(Variant::N2, None, Some(0.5), None)),
        ("N16", Variant::gentle(Variant::N1, None, None, Some(10.0))),
        ("N17", Variant::gentle(Variant::N1, None, None, Some(5.0))),
        ("N18", Variant::gentle(Variant::N2, None, None, Some(5.0))),
        (
            "N19",
            Variant::gentle(Variant::N1, Some(0.05), None, Some(5.0)),
        ),
        (
            "N20",
            Variant {
                vc2mc_delay: 100,
                ..Variant::N11
            },
        ),
        (
            "N21",
            Variant {
                vc2mc_delay: 0,
                ..Variant::N11
            },
        ),
    ];
    /// `base` with vc2mc's presynaptic threshold at `threshold`, its
    /// theta_pre at `theta_pre` (`None`: r2vc's), and at the switch its
    /// scale times `gain` (the fourth search).
    const fn thresholded(
        base: Variant,
        threshold: f32,
        theta_pre: Option<f32>,
        gain: f32,
    ) -> Variant {
        Variant {
            vc2mc_threshold: Some(threshold),
            vc2mc_theta_pre: theta_pre,
            vc2mc_gain_at_switch: Some(gain),
            ..base
        }
    }
    /// The fourth search's candidates, by their names in
    /// docs/experiments.md ("fourth search"). The gains are the built-in
    /// model's `mean(o) / mean(max(o - threshold, 0))` over the visual
    /// nodes and cycles 1,000-3,999 of `nsp run --cycles 4000`: 5.5 at
    /// 0.3, 14.1 at 0.5.
    pub const THRESHOLDED: [(&'static str, Variant); 6] = [
        ("P1", Variant::thresholded(Variant::N2, 0.3, None, 5.5)),
        ("P2", Variant::thresholded(Variant::N2, 0.5, None, 14.1)),
        ("P3", Variant::P3),
        (
            "P4",
            Variant::thresholded(Variant::N2, 0.5, Some(0.5), 14.1),
        ),
        (
            "P5",
            Variant {
                mc2vc_priority: Some(0.0),
                ..Variant::P3
            },
        ),
        (
            "P6",
            Variant {
                vc2mc_delay: 0,
                ..Variant::P3
            },
        ),
    ];
    /// The fifth search's candidates (docs/experiments.md, "fifth
    /// search"): higher thresholds on P2's form, and P2's gain doubled and
    /// halved. The gains as for [`Variant::THRESHOLDED`]: 24.9 at 0.6,
    /// 49.8 at 0.7, 127.4 at 0.8.
    pub const HIGHER_THRESHOLDS: [(&'static str, Variant); 5] = [
        ("P7", Variant::thresholded(Variant::N2, 0.6, None, 24.9)),
        ("P8", Variant::thresholded(Variant::N2, 0.7, None, 49.8)),
        ("P9", Variant::thresholded(Variant::N2, 0.8, None, 127.4)),
        ("P10", Variant::thresholded(Variant::N2, 0.5, None, 28.2)),
        ("P11", Variant::thresholded(Variant::N2, 0.5, None, 7.05)),
    ];
    /// P3: N2 with vc2mc's threshold and theta_pre at 0.3, its scale
    /// times 5.5 at the switch.
    pub const P3: Variant = Variant::thresholded(Variant::N2, 0.3, Some(0.3), 5.5);
    /// N11: N1 with the arm at a quarter of its gain (0.05), so that the
    /// oscillator moves it a quarter as far per half period.
    pub const N11: Variant = Variant::gentle(Variant::N1, Some(0.05), None, None);
    /// The same model without learning.
    pub const fn no_learning(self) -> Variant {
        Variant {
            learning: false,
            ..self
        }
    }
}

/// The model of one control arm: the built-in model changed by `v`.
pub fn control_model(seed: u64, v: &Variant) -> Result<Model, ExperimentError> {
    let built_in = Model::load(None).map_err(ExperimentError::failed)?;
    control_model_of(built_in, seed, v)
}

/// The model of one control arm: `base` (the built-in model, or the one
/// `--set` changed) changed by `v`.
pub fn control_model_of(base: Model, seed: u64, v: &Variant) -> Result<Model, ExperimentError> {
    let mut m = base;
    m.seed = seed;
    let rule = |theta_post: f32| {
        m.links
            .iter()
            .find(|l| l.name == "r2vc")
            .and_then(|l| l.classes[0].learn.clone())
            .map(|mut r| {
                r.rule = v.rule;
                r.theta_post = theta_post;
                r
            })
    };
    let r2vc = rule(v.theta_post[0]);
    let vc2mc = rule(v.theta_post[1]).map(|mut r| {
        r.rule = v.vc2mc_rule.unwrap_or(v.rule);
        r.theta_pre = v.vc2mc_theta_pre.unwrap_or(r.theta_pre);
        r
    });
    for l in m.links.iter_mut() {
        if v.vc2mc_full && l.name == "vc2mc" {
            l.connectivity = crate::model::Connectivity::Full { probability: 1.0 };
        }
        for c in l.classes.iter_mut() {
            if l.name == "vc2mc" {
                c.delay = v.vc2mc_delay;
                c.threshold = v.vc2mc_threshold.unwrap_or(c.threshold);
            }
            if let (Some(p), "mc2vc") = (v.mc2vc_priority, l.name.as_str()) {
                c.priority = p;
            }
            if let (Some(p), "osc2mc") = (v.oscillator_priority, l.name.as_str()) {
                c.priority = p;
            }
            c.learn = match (v.learning, l.name.as_str()) {
                (false, _) => None,
                (true, "r2vc") => r2vc.clone(),
                (true, "vc2mc") => vc2mc.clone(),
                (true, _) => c.learn.clone(),
            };
        }
    }
    if !v.disc_moves {
        for o in m.world.objects.iter_mut() {
            o.velocity = [0.0, 0.0];
        }
    }
    if let (Some(g), Some(arm)) = (v.arm_gain, m.world.arm.as_mut()) {
        arm.gain = g;
    }
    if let Some(a) = v.oscillator_amplitude {
        m.world.oscillators.iter_mut().for_each(|o| o.amplitude = a);
    }
    // A variant read from JSON (the diagnose) may set a value the model
    // refuses: the edited model is validated as a file would be.
    let mut m = Model::from_value(m.to_value()).map_err(ExperimentError::failed)?;
    if v.homeostatic {
        m = super::homeostatic::calibrated(&m, CalibrationMode::Homeostatic, HOMEOSTATIC_A);
    }
    Ok(m)
}

fn mean_f64(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

fn mean(v: &[f32]) -> f64 {
    v.iter().map(|&x| x as f64).sum::<f64>() / v.len().max(1) as f64
}

/// One readout: R^2 (mean over joints), and per fold its R^2 and the
/// share of its samples with a joint angle outside the training folds'.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Readout {
    pub r2: f64,
    pub fold_r2: Vec<f64>,
    pub fold_outside: Vec<f64>,
}

/// The samples whose angles a readout of the samples `idx` fits: `idx`
/// itself, or shuffled in time by `shuffle`'s seed (the control).
fn readout_order(idx: &[usize], shuffle: Option<u64>) -> Vec<usize> {
    let mut order: Vec<usize> = idx.to_vec();
    if let Some(seed) = shuffle {
        order.shuffle(&mut ChaCha8Rng::seed_from_u64(seed));
    }
    order
}

/// What one arm recorded, for its measurement data.
struct Recorded<'a> {
    samples: &'a Samples,
    initial: &'a [f32],
    trained: &'a [f32],
    read_ix: &'a [usize],
    shuffle_seed: u64,
    /// `[lo, hi)` cycles of the oscillator-on, oscillator-off and
    /// vc2mc-cut windows the motion and variance marks read.
    windows: [[u64; 2]; 3],
    /// The oscillator's period, cycles (the phase the variance marks fit).
    period: f64,
}

/// One arm's samples as `.npy` (see [`crate::experiments::data`]): the
/// sender, the joint angles, the readout's visual outputs and its
/// shuffled order, the r2vc weights, the windows. Every mark but
/// `negative_change_fraction` (which counts changes between every learn
/// cycle) follows from them.
fn write_data(d: &mut MeasurementData, p: &str, r: &Recorded) -> Result<(), ExperimentError> {
    let s = r.samples;
    let cycles: Vec<i64> = s.cycles.iter().map(|&c| c as i64).collect();
    let every =
        "sample (every visual update, even cycles, through training, oscillator off and vc2mc cut)";
    d.array(
        &format!("{p}cycles.npy"),
        &[cycles.len()],
        &cycles,
        &format!("{every}: its cycle"),
    )?;
    d.rows(
        &format!("{p}sender.npy"),
        &s.send,
        &format!("{every} x sender node (agonist 2j, antagonist 2j+1): output"),
    )?;
    d.rows(
        &format!("{p}angles.npy"),
        &s.angles,
        &format!("{every} x joint: angle, rad"),
    )?;
    let visual: Vec<Vec<f32>> = r.read_ix.iter().map(|&i| s.vis[i].clone()).collect();
    d.rows(&format!("{p}readout_visual.npy"), &visual, "readout sample (the last samples before the switch, in time order) x visual node: output; the readout's angles are angles.npy at the same samples")?;
    let start = r.read_ix.first().copied().unwrap_or(0);
    let order: Vec<i64> = readout_order(r.read_ix, Some(r.shuffle_seed))
        .iter()
        .map(|&i| (i - start) as i64)
        .collect();
    d.array(
        &format!("{p}readout_shuffled_order.npy"),
        &[order.len()],
        &order,
        "readout sample: which readout sample's angles the time-shuffled control fits to it",
    )?;
    d.array(
        &format!("{p}readout_start.npy"),
        &[1],
        &[start as i64],
        "the sample index (into cycles.npy) of the first readout sample",
    )?;
    let w: Vec<f32> = r.initial.iter().chain(r.trained).copied().collect();
    d.array(
        &format!("{p}r2vc_weights.npy"),
        &[2, r.initial.len()],
        &w,
        "[grown, after training] x r2vc link (CSR order)",
    )?;
    let win: Vec<i64> = r.windows.iter().flatten().map(|&c| c as i64).collect();
    d.array(&format!("{p}windows.npy"), &[3, 2], &win, "[oscillator on, oscillator off, vc2mc cut] x [first cycle, end cycle): the samples each motion mark reads")?;
    d.array(&format!("{p}period.npy"), &[1], &[r.period], "the oscillator's period, cycles: the phase 2 pi (t mod period) / period whose [1, sin, cos] the variance marks fit")?;
    Ok(())
}

/// The readout of the angles at `idx` from the features `feat` (the
/// visual output, or the retina as a control).
fn readout(s: &Samples, feat: &[Vec<f32>], idx: &[usize], shuffle: Option<u64>) -> Readout {
    let x: Vec<Vec<f64>> = idx
        .iter()
        .map(|&i| feat[i].iter().map(|&v| v as f64).collect())
        .collect();
    let order = readout_order(idx, shuffle);
    let joints = s.angles.first().map_or(0, |a| a.len());
    let per_joint: Vec<Vec<super::readout::Fold>> = (0..joints)
        .map(|j| {
            let y: Vec<f64> = order.iter().map(|&i| s.angles[i][j] as f64).collect();
            folds(&x, &y)
        })
        .collect();
    let jn = per_joint.len().max(1) as f64;
    let r2_of = |f: &[super::readout::Fold]| {
        let sst: f64 = f.iter().map(|f| f.sst).sum();
        if sst > 0.0 {
            1.0 - f.iter().map(|f| f.sse).sum::<f64>() / sst
        } else {
            0.0
        }
    };
    let nf = per_joint.first().map_or(0, |f| f.len());
    Readout {
        r2: per_joint.iter().map(|f| r2_of(f)).sum::<f64>() / jn,
        fold_r2: (0..nf)
            .map(|k| per_joint.iter().map(|f| r2_of(&f[k..k + 1])).sum::<f64>() / jn)
            .collect(),
        fold_outside: (0..nf)
            .map(|k| per_joint.iter().map(|f| f[k].outside).fold(0.0, f64::max))
            .collect(),
    }
}

/// The arm's motion over the samples `ix`: the sender's sd over time
/// (mean over its nodes) and the largest joint's angle range (radians).
fn motion(s: &Samples, ix: &[usize]) -> (f64, f64) {
    let n = s.send.first().map_or(0, |v| v.len());
    let sd = (0..n)
        .map(|k| {
            let v: Vec<f64> = ix.iter().map(|&i| s.send[i][k] as f64).collect();
            super::mean_sd(&v).1
        })
        .sum::<f64>()
        / n.max(1) as f64;
    let joints = s.angles.first().map_or(0, |a| a.len());
    let range = (0..joints)
        .map(|j| {
            let v = ix.iter().map(|&i| s.angles[i][j] as f64);
            let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
                (l.min(x), h.max(x))
            });
            (hi - lo).max(0.0)
        })
        .fold(0.0, f64::max);
    (sd, range)
}

/// Whether the arm moves under visual control once the oscillator is off
/// (criterion fixed before the runs): the sender varies at least half as
/// much as with the oscillator, and the arm turns at least twice as far as
/// with vc2mc cut.
pub fn moves_under_visual_control(sd_on: f64, sd_off: f64, range_off: f64, range_cut: f64) -> bool {
    sd_off >= 0.5 * sd_on && range_off >= 2.0 * range_cut && range_off > 0.0
}

/// The sender's signals (one series per node) and their cycles at `ix`.
fn sender_series(s: &Samples, ix: &[usize]) -> (Vec<Vec<f64>>, Vec<u64>) {
    let n = s.send.first().map_or(0, |v| v.len());
    let series = (0..n)
        .map(|k| ix.iter().map(|&i| s.send[i][k] as f64).collect())
        .collect();
    (series, ix.iter().map(|&i| s.cycles[i]).collect())
}

/// The share of the visual area's running averages s* above `theta` over
/// the samples `ix`, and their 10th, 50th and 90th percentiles: whether
/// the rule's post-below branch can fire at all.
fn post_averages(avg: &[Vec<f32>], ix: &[usize], theta: f32) -> (f64, [f64; 3]) {
    let mut v: Vec<f32> = ix.iter().flat_map(|&i| avg[i].iter().copied()).collect();
    if v.is_empty() {
        return (0.0, [0.0; 3]);
    }
    let above = v.iter().filter(|&&x| x > theta).count() as f64 / v.len() as f64;
    v.sort_by(f32::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p) as usize] as f64;
    (above, [q(0.1), q(0.5), q(0.9)])
}

/// The index of class `name` of the grown network.
fn class_index(net: &crate::network::Network, name: &str) -> Result<usize, ExperimentError> {
    net.classes
        .iter()
        .position(|c| c.name == name)
        .ok_or_else(|| ExperimentError::Failed(format!("neurobot2 has no class {name}")))
}

/// `(F_vc2mc + F_osc2mc) / F_vc2mc`: the factor by which vc2mc's scale
/// takes the oscillator's share of the motor cortex' excitatory fan-in
/// (equations.md "Scale factors": `F = mean_i sum_k p_k sum_j c_ij` over
/// the initial weights; the mean over the sink nodes cancels in the
/// ratio). 1 when vc2mc has no weight.
pub fn share_of_oscillator(net: &crate::network::Network, vc2mc: usize, osc2mc: usize) -> f64 {
    let f = |k: usize| {
        let c = &net.classes[k];
        c.priority as f64 * c.csr.weights.iter().map(|&w| w as f64).sum::<f64>()
    };
    let fv = f(vc2mc);
    if fv > 0.0 {
        (fv + f(osc2mc)) / fv
    } else {
        1.0
    }
}

/// What the variant changes at the switch, after the oscillator's clamp:
/// vc2mc's scale times `share` (when it rescales), the motor and sender
/// areas' homeostatic controllers, the disc's motion.
fn at_switch(
    sim: &mut Simulation,
    model: &Model,
    v: &Variant,
    vc2mc: usize,
    share: f64,
) -> Result<(), ExperimentError> {
    let share = if v.rescale_at_switch { share } else { 1.0 };
    let factor = share * v.vc2mc_gain_at_switch.unwrap_or(1.0) as f64;
    if factor != 1.0 {
        let mut p = sim.engine.parameters();
        p.classes[vc2mc].scale = (p.classes[vc2mc].scale as f64 * factor) as f32;
        sim.engine.set_parameters(&p)?;
    }
    if v.homeostatic_after_switch {
        let mut m = model.clone();
        for a in m.areas.iter_mut() {
            if a.name == "motor" || a.name == "sender" {
                a.calibration.mode = CalibrationMode::Homeostatic;
            }
        }
        sim.homeostasis = crate::homeostasis::Homeostasis::of(&m);
    }
    if v.disc_moves_after_switch {
        let built_in = Model::load(None).map_err(ExperimentError::failed)?;
        let mut w = sim.world.state();
        for (o, b) in w.objects.iter_mut().zip(&built_in.world.objects) {
            o.velocity = b.velocity;
        }
        sim.world
            .try_set_state(&w)
            .map_err(ExperimentError::failed)?;
    }
    Ok(())
}

/// Runs one control arm and measures it: `train` cycles with the
/// oscillator, `off` with it clamped to 0, then `off` more with vc2mc's
/// scale also 0 (the visual drive of the motor cortex cut).
pub fn run_controls(
    opts: &ExperimentOptions,
    seed: u64,
    variant: &Variant,
) -> Result<Controls, ExperimentError> {
    run_controls_recorded(opts, seed, variant, None)
}

/// [`run_controls`], also writing the arm's measurement data to `data`
/// under file names that start with `prefix` (the sender, angles, readout samples, r2vc weights and windows).
pub fn run_controls_recorded(
    opts: &ExperimentOptions,
    seed: u64,
    variant: &Variant,
    data: Option<(&mut MeasurementData, &str)>,
) -> Result<Controls, ExperimentError> {
    let (train, off) = if opts.quick {
        (QUICK_TRAIN, QUICK_OFF)
    } else {
        (TRAIN, OFF)
    };
    let run = run_phases(opts, seed, variant, train, off)?;
    let windows = run.windows(train, off);
    let on = run.samples.indices(windows[0]);
    let read_ix: Vec<usize> = on[on.len().saturating_sub(READOUT_SAMPLES)..].to_vec();
    if let Some((d, prefix)) = data {
        let recorded = Recorded {
            samples: &run.samples,
            initial: &run.initial,
            trained: &run.trained,
            read_ix: &read_ix,
            shuffle_seed: seed,
            windows,
            period: run.period,
        };
        write_data(d, prefix, &recorded)?;
    }
    Ok(measure(
        &run,
        variant,
        seed,
        windows,
        &read_ix,
        [train, off],
    ))
}

/// What a control arm's three phases leave for its measures.
struct Phases {
    samples: Samples,
    changes: WeightChanges,
    /// r2vc's weights as grown and after training; vc2mc's after training.
    initial: Vec<f32>,
    trained: Vec<f32>,
    vc2mc_trained: Vec<f32>,
    /// vc2mc's share of the motor drive the oscillator gives.
    share: f64,
    /// The oscillator's period, cycles.
    period: f64,
    /// The arm's joint limits.
    limits: Vec<[f32; 2]>,
}

impl Phases {
    /// The oscillator-on, oscillator-off and vc2mc-cut windows, `[lo, hi)`
    /// cycles (each switch's first period left out).
    fn windows(&self, train: u64, off: u64) -> [[u64; 2]; 3] {
        let period = self.period as u64;
        [
            [train / 2, train],
            [train + period, train + off],
            [train + off + period, train + 2 * off],
        ]
    }
}

impl Samples {
    /// The samples taken at cycles `[lo, hi)`.
    fn indices(&self, [lo, hi]: [u64; 2]) -> Vec<usize> {
        (0..self.cycles.len())
            .filter(|&i| self.cycles[i] >= lo && self.cycles[i] < hi)
            .collect()
    }
}

/// One control arm's run: `train` cycles with the oscillator, `off` with
/// it clamped to 0, `off` more with vc2mc's scale also 0, each phase one
/// `Simulation::run_until`, sampled throughout.
fn run_phases(
    opts: &ExperimentOptions,
    seed: u64,
    variant: &Variant,
    train: u64,
    off: u64,
) -> Result<Phases, ExperimentError> {
    let base = crate::experiments::config::load(opts, "neurobot2", "neurobot2")?;
    let base = Model::from_value(base).map_err(ExperimentError::failed)?;
    let model = control_model_of(base, seed, variant)?;
    let net = crate::growth::grow(&model).map_err(ExperimentError::failed)?;
    let area = |n: &str| {
        net.area_index(n)
            .ok_or_else(|| ExperimentError::Failed(format!("neurobot2 has no area {n}")))
    };
    let (visual, sender, osc) = (area("visual")?, area("sender")?, area("oscillator")?);
    let (retina, motor) = (area("retina")?, area("motor")?);
    let (r2vc, vc2mc) = (
        class_index(&net, "r2vc.exc")?,
        class_index(&net, "vc2mc.exc")?,
    );
    let share = share_of_oscillator(&net, vc2mc, class_index(&net, "osc2mc.exc")?);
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
        retina,
        motor,
        cycles: Vec::new(),
        vis: Vec::new(),
        avg: Vec::new(),
        motor_avg: Vec::new(),
        ret: Vec::new(),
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
    let vc2mc_trained = sim.engine.read_weights(vc2mc)?;
    sim.clamps.push(switch_off);
    at_switch(&mut sim, &model, variant, vc2mc, share)?;
    sim.run_until(train + off, &mut [&mut samples], |_| true)?;
    let mut p = sim.engine.parameters();
    p.classes[vc2mc].scale = 0.0;
    sim.engine.set_parameters(&p)?;
    sim.run_until(train + 2 * off, &mut [&mut samples], |_| true)?;
    let limits = sim.world.arm().map_or(Vec::new(), |a| a.limits().to_vec());
    Ok(Phases {
        samples,
        changes,
        initial,
        trained,
        vc2mc_trained,
        share,
        period,
        limits,
    })
}

/// The control arm's measures from its run: motion and variance in the
/// three `windows`, the readout over the samples `read_ix`, the weights and
/// their changes, the postsynaptic averages.
fn measure(
    run: &Phases,
    variant: &Variant,
    seed: u64,
    windows: [[u64; 2]; 3],
    read_ix: &[usize],
    [train, off]: [u64; 2],
) -> Controls {
    let samples = &run.samples;
    let [on, off_ix, cut_ix] = windows.map(|w| samples.indices(w));
    let (s_on, t_on) = sender_series(samples, &on);
    let (s_off, t_off) = sender_series(samples, &off_ix);
    let (sd_off, range_off) = motion(samples, &off_ix);
    let (sd_cut, range_cut) = motion(samples, &cut_ix);
    let (sd_on, range_on) = motion(samples, &on);
    let limit_by_joint = limit_shares(&samples.angles, &on, &run.limits);
    let visual_readout = readout(samples, &samples.vis, read_ix, None);
    let r2 = visual_readout.r2;
    let r2_shuffled = readout(samples, &samples.vis, read_ix, Some(seed)).r2;
    let retina_readout = readout(samples, &samples.ret, read_ix, None);
    let (post_above, post_q) = post_averages(&samples.avg, &on, variant.theta_post[0]);
    let (motor_above, motor_q) = post_averages(&samples.motor_avg, &on, variant.theta_post[1]);
    let changes = &run.changes;
    let total = changes.negative + changes.positive;
    let period = run.period;
    Controls {
        variant: *variant,
        oscillator_off_unexplained: unexplained_by_period(&s_off, &t_off, period),
        oscillator_on_unexplained: unexplained_by_period(&s_on, &t_on, period),
        sender_sd_oscillator_on: sd_on,
        angle_range_oscillator_on: range_on,
        limit_share_oscillator_on: mean_f64(&limit_by_joint),
        limit_share_per_joint_oscillator_on: limit_by_joint,
        sender_sd_oscillator_off: sd_off,
        angle_range_oscillator_off: range_off,
        sender_sd_vc2mc_cut: sd_cut,
        moves_under_visual_control: moves_under_visual_control(sd_on, sd_off, range_off, range_cut),
        angle_range_vc2mc_cut: range_cut,
        readout_r2: r2.clamp(0.0, 1.0),
        readout_r2_raw: r2,
        readout_r2_shuffled: r2_shuffled.clamp(0.0, 1.0),
        readout_r2_shuffled_raw: r2_shuffled,
        readout_r2_retina_raw: retina_readout.r2,
        visual_readout,
        retina_readout,
        weights_above_095_at_20k: run.trained.iter().filter(|&&w| w > HIGH_WEIGHT).count() as f64
            / run.trained.len().max(1) as f64,
        negative_change_fraction: if total > 0 {
            changes.negative as f64 / total as f64
        } else {
            0.0
        },
        weight_changes: total,
        mean_weight_initial: mean(&run.initial),
        mean_weight_final: mean(&run.trained),
        vc2mc_mean_weight_final: mean(&run.vc2mc_trained),
        vc2mc_share_of_oscillator: run.share,
        post_above_theta_fraction: post_above,
        post_average_quantiles: post_q,
        motor_post_above_theta_fraction: motor_above,
        motor_post_average_quantiles: motor_q,
        train_cycles: train,
        off_cycles: off,
    }
}
