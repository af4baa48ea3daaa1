//! The `tracing` experiment (thesis Section 5.2.1, Figure 41): the arm
//! turns counter-clockwise in front of the eye and leaves a fading
//! impression on the visual cortex ("temporal tracing", "induced by
//! feedback").
//!
//! Joint 0 is driven by a constant agonist signal: a 6x1 input area,
//! clamped once to `[1, 0, 0, 0, 0, 0]` with [`crate::engine::Engine::set_output`],
//! feeds the sender area one-to-one, so joint 0's agonist is near 1 and
//! every other node rests (joints 1 and 2 get equal agonist and antagonist
//! and stay put). The retina (32x32) projects with a narrow Gaussian onto
//! the visual cortex (32x32).
//!
//! Two things can hold an impression after the arm has left a node: the
//! node's own *decay* term (the activation keeps `omega_S` of its previous
//! value, equations.md section 3, step 4) and *feedback*: links that carry
//! the cortex' output back into it. The experiment runs the same arm under
//! four conditions ([`Condition`]):
//!
//! * `feedback` (the main run): decay 0 plus a visual->visual excitatory
//!   gross-link (`vc2vc`, the same Gaussian as the retinal projection,
//!   self links allowed, threshold at the resting output so only
//!   activity above rest is fed back), fan-in calibrated together with the
//!   retinal projection so that the retinal drive is the same as in every
//!   other condition and a fully active neighbourhood feeds back
//!   [`feedback_gain`] per unit;
//! * `decay_only`: decay 0.9, no feedback link (the old model);
//! * `neither`: decay 0, no feedback link: only the spatial fall-off of the
//!   Gaussian projection is left;
//! * `both`: decay 0.9 and the feedback link.
//!
//! The feedback gain is set by a rule fixed before any run (not tuned on the
//! result): the loop's slope at the output threshold, `phi sigma'(theta_O)
//! = phi / (4 eps_O)`, equals the retained fraction of the decay run, 0.9;
//! with the thesis' theta_O = 0.3, eps_O = 0.1 that is `phi = 0.36`. A sweep
//! of the gain shows where the loop stops fading and latches.
//!
//! Probes (see [`probe_traces`]): every visual node whose retinal cell the
//! arm covered (coverage >= 0.5) and then left (coverage back to 0, staying
//! 0 for at least [`HOLD`] cycles), from the first uncovered cycle `t0`:
//! its half-life (the smallest `d >= 1` with `a(t0 + d) <= a(t0) / 2`,
//! baseline 0) and its *trace length* `L = sum_{d=0}^{HOLD} a(t0 + d) /
//! a(t0)` in cycles (1 for activity that vanishes at once, `1 / (1 - r)`
//! for a geometric fade by `r` a cycle, `HOLD + 1` for activity that never
//! fades). Conditions are compared by the median trace length over their
//! probes.
//!
//! `feedback_share = (L_feedback - L_neither) / L_feedback`: the share of
//! the feedback run's trace that is not there without feedback (the rest
//! is the projection's spatial fall-off, which the `neither` run has too);
//! `decay_share = (L_decay_only - L_neither) / L_decay_only` likewise for
//! the decay run, and `feedback_share_with_decay = (L_both - L_decay_only) /
//! (L_both - L_neither)`: of what decay and feedback together add, the
//! share that feedback adds on top of decay. Shares are clamped to [0, 1]
//! (the raw trace lengths are in the report).

use super::data::{DataIndex, MeasurementData};
use super::metrics;
use super::observers::{FrameGrabber, Panel};
use super::round_to;
use super::{ExperimentError, ExperimentOptions};
use crate::draw::LazyGif;
use crate::equations::sigmoid;
use crate::model::{Model, NodeShape};
use crate::render::compose::image_grid;
use crate::render::FrameStyle;
use crate::simulation::{Observer, Simulation};
use crate::state::Stage;
use serde_json::{json, Value};

mod figures;
mod report;
use figures::*;
pub use report::{
    ArmSummary, ConditionSummary, Conditions, HalfLifeStats, Report, ShareDefinitions, SweepEntry,
};

/// The model: drive -> sender (one-to-one, gain 8), arm (3 joints, joint 0
/// unlimited, v_ceiling 0.05 rad per cycle), eye -> retina 32x32 ->
/// visual 32x32 (Gaussian range 3, sigma 1.2, weighted growth), visual
/// decay 0.9 (the `decay_only` condition; the others are made from it).
pub const MODEL_JSON: &str = include_str!("../../../assets/experiments/tracing.json");

/// Cycles a probe's cell must stay uncovered after the arm left it.
pub const HOLD: usize = 40;

/// The decay of the `decay_only` and `both` conditions.
pub const DECAY: f32 = 0.9;

/// Feedback gains of the sweep.
pub const SWEEP: &[f32] = &[0.2, 0.4, 0.72, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0];

/// The report keys averaged over seeds (see [`super::run`]).
pub const MARKS: &[&str] = &[
    "feedback_share",
    "decay_share",
    "feedback_share_with_decay",
    "feedback_share_at_drive_1",
    "trace_length",
    "trace_half_life",
    "decay_only_trace_length",
    "decay_only_half_life",
    "neither_trace_length",
    "neither_half_life",
    "both_trace_length",
    "both_half_life",
];

/// The feedback gain `phi` of the main run: the loop's slope at the output
/// threshold, `g(0) phi sigma'(theta_O)`, equals [`DECAY`]; `g(0) =
/// sigma(0; theta_I, eps_I)` is the shunting gate without inhibition and
/// `sigma'(theta_O) = 1 / (4 eps_O)`.
pub fn feedback_gain(p: &crate::model::NeuronParams) -> f32 {
    let gate = sigmoid(0.0, p.theta_inhibition, p.eps_inhibition);
    DECAY * 4.0 * p.eps_output / gate
}

/// The retinal drive of the decay-free runs: `1 / (1 - DECAY)`, so that a
/// node under a steady input reaches the activation it reaches with decay
/// [`DECAY`] and drive 1 (`s* = g A / (1 - omega_S)`).
pub fn matched_drive() -> f32 {
    1.0 / (1.0 - DECAY)
}

/// One of the runs (see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Condition {
    pub decay: f32,
    /// Feedback gain `phi`; 0 = no feedback link.
    pub feedback: f32,
    /// Retinal drive per unit of coverage (the model's is 1).
    pub drive: f32,
}

impl Condition {
    pub fn name(&self) -> &'static str {
        match (self.decay > 0.0, self.feedback > 0.0) {
            (false, true) => "feedback",
            (true, false) => "decay_only",
            (false, false) => "neither",
            (true, true) => "both",
        }
    }
}

/// The tracing model under a condition: the visual decay set, and with a
/// feedback gain the `vc2vc` link added and the calibration raised by it.
/// The key of a condition in the report.
pub fn condition_key(c: &Condition) -> String {
    let mut k = c.name().to_string();
    if c.decay == 0.0 && c.drive == 1.0 {
        k.push_str("_at_drive_1");
    }
    k
}

pub fn condition_model(base: &Value, c: Condition) -> Result<Model, ExperimentError> {
    let mut m = base.clone();
    let areas = m["areas"]
        .as_array_mut()
        .ok_or_else(|| ExperimentError::Failed("tracing model: no areas".into()))?;
    let visual = areas
        .iter_mut()
        .find(|a| a["name"] == "visual")
        .ok_or_else(|| ExperimentError::Failed("tracing model: no area visual".into()))?;
    visual["neuron"]["decay"] = json!(c.decay);
    // Fan-in calibration shares `calibration` among the classes by
    // priority: r2vc gets priority `drive`, vc2vc `phi` (the same
    // Gaussian, so the same fan-in per unit priority), the calibration
    // `drive + phi` times the model's.
    let exc = visual["calibration"]["excitatory"].as_f64().unwrap_or(1.0);
    visual["calibration"]["excitatory"] = json!(exc * (c.drive + c.feedback) as f64);
    for l in m["links"].as_array_mut().into_iter().flatten() {
        if l["name"] == "r2vc" {
            for k in l["classes"].as_array_mut().into_iter().flatten() {
                k["priority"] = json!(c.drive);
            }
        }
    }
    if c.feedback > 0.0 {
        // The resting output: only activity above rest is fed back.
        let model = Model::from_value(base.clone()).map_err(ExperimentError::failed)?;
        let vi = model.area_index("visual").unwrap_or(0);
        let p = model.areas[vi].neuron.apply(&model.neuron);
        let rest = sigmoid(0.0, p.theta_output, p.eps_output);
        let r2vc = m["links"]
            .as_array()
            .and_then(|l| l.iter().find(|l| l["name"] == "r2vc"))
            .cloned()
            .ok_or_else(|| ExperimentError::Failed("tracing model: no link r2vc".into()))?;
        let link = json!({
            "name": "vc2vc",
            "from": "visual",
            "to": "visual",
            "border": r2vc["border"],
            "growth": r2vc["growth"],
            "self_links": true,
            "connectivity": r2vc["connectivity"],
            "classes": [{"name": "exc", "sign": "excitatory", "priority": c.feedback,
                         "threshold": rest, "weight": {"constant": 1.0}}]
        });
        m["links"].as_array_mut().unwrap().push(link);
    }
    Model::from_value(m).map_err(ExperimentError::failed)
}

/// One probe: a node the arm covered and left (see [`probe_traces`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Probe {
    pub node: usize,
    pub t0: usize,
    /// `None` when the activation at `t0` is not positive or does not halve
    /// within [`HOLD`] cycles.
    pub half_life: Option<usize>,
    /// `sum_{d=0}^{HOLD} a(t0 + d) / a(t0)` (0 when `a(t0)` is not positive).
    pub length: f64,
}

/// The probes of a run: `retina[t][i]` the retinal coverage and `act[t][i]`
/// the visual activation of node `i` after cycle `t`. A probe is a node
/// whose coverage reached 0.5 and then fell to exactly 0 at some cycle `t0`
/// (the arm left), staying 0 for [`HOLD`] cycles. Each node counts once per
/// pass.
pub fn probe_traces(retina: &[Vec<f32>], act: &[Vec<f32>]) -> Vec<Probe> {
    let cycles = retina.len().min(act.len());
    let nodes = retina.first().map_or(0, |r| r.len());
    let mut out = Vec::new();
    for i in 0..nodes {
        let mut covered = false;
        let mut t = 0;
        while t < cycles {
            let c = retina[t][i];
            if c >= 0.5 {
                covered = true;
            } else if covered && c == 0.0 {
                covered = false;
                let t0 = t;
                if t0 + HOLD >= cycles {
                    break;
                }
                if (t0..=t0 + HOLD).all(|s| retina[s][i] == 0.0) {
                    let trace: Vec<f64> = (t0..=t0 + HOLD).map(|s| act[s][i] as f64).collect();
                    let a0 = trace[0];
                    let length = if a0 > 0.0 {
                        trace.iter().map(|a| a / a0).sum()
                    } else {
                        0.0
                    };
                    out.push(Probe {
                        node: i,
                        t0,
                        half_life: metrics::half_life(&trace, 0, 0.0),
                        length,
                    });
                }
            }
            t += 1;
        }
    }
    out
}

/// The half-lives of the probes of a run and how many did not halve (see
/// [`probe_traces`]).
pub fn probe_half_lives(retina: &[Vec<f32>], act: &[Vec<f32>]) -> (Vec<usize>, usize) {
    let probes = probe_traces(retina, act);
    let lives: Vec<usize> = probes.iter().filter_map(|p| p.half_life).collect();
    let failed = probes.len() - lives.len();
    (lives, failed)
}

/// `(x - base) / x` clamped to [0, 1]; 0 when `x` is not positive.
pub fn share(x: f64, base: f64) -> f64 {
    if x > 0.0 && x.is_finite() && base.is_finite() {
        ((x - base) / x).clamp(0.0, 1.0)
    } else {
        0.0
    }
}

/// Median of a sample (the mean of the two middle values for an even
/// count); `None` when empty.
pub fn median(v: &[f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let n = s.len();
    Some(if n % 2 == 1 {
        s[n / 2]
    } else {
        0.5 * (s[n / 2 - 1] + s[n / 2])
    })
}

/// Median, quartiles and mean of a sample of half-lives; `None` when
/// empty.
fn stats(h: &[usize]) -> Option<HalfLifeStats> {
    if h.is_empty() {
        return None;
    }
    let mut s = h.to_vec();
    s.sort_unstable();
    let q = |f: f64| s[((s.len() - 1) as f64 * f).round() as usize];
    Some(HalfLifeStats {
        median: q(0.5),
        quartiles: [q(0.25), q(0.75)],
        min: s[0],
        max: s[s.len() - 1],
        mean: round_to(s.iter().sum::<usize>() as f64 / s.len() as f64, 3),
        probes: s.len(),
    })
}

/// What one run recorded.
struct Recorded {
    retina: Vec<Vec<f32>>,
    act: Vec<Vec<f32>>,
    angles: Vec<f32>,
    engine: String,
}

/// Records the retina's output, the visual activation and joint 0's angle
/// after every cycle.
struct Trace {
    retina: usize,
    visual: usize,
    rec: Recorded,
}

impl Observer for Trace {
    type Error = ExperimentError;

    fn fires(&self, _t: u64) -> bool {
        true
    }

    fn observe(&mut self, _t: u64, sim: &mut Simulation) -> Result<(), ExperimentError> {
        let mut v = sim.engine.read_stages(&[
            (self.retina, Stage::Output),
            (self.visual, Stage::Activation),
        ])?;
        let a = v.pop().unwrap_or_default();
        let r = v.pop().unwrap_or_default();
        self.rec.retina.push(r);
        self.rec.act.push(a);
        self.rec
            .angles
            .push(sim.world.arm().map_or(0.0, |arm| arm.angles()[0]));
        Ok(())
    }
}

/// Runs the model for `cycles`, recording retina output and visual
/// activation every cycle; `frames` draws environment frames at the given
/// cycles, `gif` writes a flip-book every `n` cycles.
fn simulate(
    model: &Model,
    opts: &ExperimentOptions,
    cycles: u64,
    frames: &[u64],
    gif: Option<(&std::path::Path, u64)>,
    act_range: f32,
) -> Result<(Recorded, Vec<image::RgbaImage>), ExperimentError> {
    let net = crate::growth::grow(model).map_err(ExperimentError::failed)?;
    let idx = |name: &str| {
        model
            .area_index(name)
            .ok_or_else(|| ExperimentError::Failed(format!("the tracing model has no area {name}")))
    };
    let (drive, retina, visual) = (idx("drive")?, idx("retina")?, idx("visual")?);
    let (rw, rh) = (model.areas[retina].width(), model.areas[retina].height());
    let (vw, vh) = (model.areas[visual].width(), model.areas[visual].height());
    let (engine, note) =
        crate::engine::select(opts.backend, net).map_err(ExperimentError::failed)?;
    let mut sim = Simulation::new(model, engine);
    // The constant agonist signal for joint 0.
    let mut signal = vec![0.0f32; model.areas[drive].nodes()];
    signal[0] = 1.0;
    sim.engine.set_output(drive, &signal)?;
    let mut trace = Trace {
        retina,
        visual,
        rec: Recorded {
            retina: Vec::new(),
            act: Vec::new(),
            angles: Vec::new(),
            engine: note,
        },
    };
    let style = FrameStyle {
        shape: NodeShape::Square,
        ..FrameStyle::from_draw(&model.draw)
    }
    .with_title("tracing");
    let panels = vec![
        Panel::new("retina", retina, Stage::Output, (rw, rh), [0.0, 1.0]),
        Panel::new(
            "visual",
            visual,
            Stage::Activation,
            (vw, vh),
            [0.0, act_range],
        ),
    ];
    let mut grabber = FrameGrabber::new(panels, style, |t| frames.contains(&t));
    if let Some((path, every)) = gif {
        // The flip-book covers one revolution (2 pi / 0.05 rad per cycle).
        grabber = grabber.with_flip_book(LazyGif::new(path, 80), move |t| {
            t.is_multiple_of(every) && t < 130
        });
    }
    sim.run_until(cycles, &mut [&mut trace, &mut grabber], |_| true)?;
    let images = grabber.finish()?.into_iter().map(|(_, img)| img).collect();
    Ok((trace.rec, images))
}

/// What one condition measured.
struct Measured {
    condition: Condition,
    probes: Vec<Probe>,
    rec: Recorded,
}

impl Measured {
    fn new(condition: Condition, rec: Recorded) -> Self {
        Measured {
            condition,
            probes: probe_traces(&rec.retina, &rec.act),
            rec,
        }
    }
    fn lengths(&self) -> Vec<f64> {
        self.probes.iter().map(|p| p.length).collect()
    }
    fn trace_length(&self) -> Option<f64> {
        median(&self.lengths())
    }
    /// The trace length, NaN without probes.
    fn length(&self) -> f64 {
        self.trace_length().unwrap_or(f64::NAN)
    }
    fn lives(&self) -> Vec<usize> {
        self.probes.iter().filter_map(|p| p.half_life).collect()
    }
    fn half_life(&self) -> Option<u64> {
        stats(&self.lives()).map(|s| s.median as u64)
    }
    fn not_halving(&self) -> usize {
        self.probes.len() - self.lives().len()
    }
    fn summary(&self) -> ConditionSummary {
        let peak = self
            .rec
            .act
            .iter()
            .filter_map(|a| metrics::finite_max(a))
            .fold(0.0f32, f32::max);
        ConditionSummary {
            visual_decay: self.condition.decay,
            feedback_gain: self.condition.feedback,
            trace_length: self.trace_length().map(|x| round_to(x, 4)),
            trace_half_life: self.half_life(),
            trace_half_life_stats: stats(&self.lives()),
            probes: self.probes.len(),
            probes_not_halving: self.not_halving(),
            peak_activation: round_to(peak as f64, 4),
        }
    }
}

fn measure(
    base: &Value,
    c: Condition,
    opts: &ExperimentOptions,
    cycles: u64,
) -> Result<Measured, ExperimentError> {
    let model = condition_model(base, c)?;
    let (rec, _) = simulate(&model, opts, cycles, &[], None, 1.0)?;
    Ok(Measured::new(c, rec))
}

/// `x` rounded to 4 places, `None` when not finite.
fn finite4(x: f64) -> Option<f64> {
    x.is_finite().then(|| round_to(x, 4))
}

pub fn run(opts: &ExperimentOptions) -> Result<Value, ExperimentError> {
    super::to_report(report(opts)?)
}

/// Every condition's run (see the module documentation).
struct Runs {
    main: Measured,
    decay_only: Measured,
    neither: Measured,
    both: Measured,
    feedback_1: Measured,
    neither_1: Measured,
    /// The frames of the main and the decay-only run.
    frames: Vec<image::RgbaImage>,
    decay_frames: Vec<image::RgbaImage>,
}

/// The frames drawn of the main and the decay-only run.
struct FramePlan {
    cycles: Vec<u64>,
    gif_every: u64,
}

impl FramePlan {
    /// Four sequential frames as in Figure 41, after the arm is up to
    /// speed; the flip-book's spacing.
    fn of(quick: bool) -> FramePlan {
        let first = if quick { 60 } else { 90 };
        FramePlan {
            cycles: (0..4).map(|k| first + 6 * k).collect(),
            gif_every: if quick { 8 } else { 2 },
        }
    }
}

/// The cycles of a `--quick` run, whatever the file says.
pub(crate) const QUICK_CYCLES: u64 = 160;

/// The fewest cycles a full run may be set to: its Figure 41 frames all
/// drawn (fewer left the figure out, and 0 every trace undefined).
pub(crate) fn least_cycles() -> u64 {
    FramePlan::of(false).cycles.last().map_or(0, |c| c + 1)
}

fn run_conditions(
    base: &Value,
    opts: &ExperimentOptions,
    cycles: u64,
    phi: f32,
    drive: f32,
    plan: &FramePlan,
) -> Result<Runs, ExperimentError> {
    let cond = |decay: f32, feedback: f32, drive: f32| Condition {
        decay,
        feedback,
        drive,
    };
    let act_range = 1.0;
    let main_c = cond(0.0, phi, drive);
    let gif_path = opts.out.join("tracing.gif");
    let (rec, frames) = simulate(
        &condition_model(base, main_c)?,
        opts,
        cycles,
        &plan.cycles,
        Some((&gif_path, plan.gif_every)),
        act_range,
    )?;
    let main = Measured::new(main_c, rec);
    let decay_c = cond(DECAY, 0.0, 1.0);
    let (rec, decay_frames) = simulate(
        &condition_model(base, decay_c)?,
        opts,
        cycles,
        &plan.cycles,
        None,
        act_range,
    )?;
    let decay_only = Measured::new(decay_c, rec);
    let neither = measure(base, cond(0.0, 0.0, drive), opts, cycles)?;
    let both = measure(base, cond(DECAY, phi, 1.0), opts, cycles)?;
    // The decay-free runs at the model's own drive (1): the cortex then
    // stays below the output threshold.
    let feedback_1 = measure(base, cond(0.0, phi, 1.0), opts, cycles)?;
    let neither_1 = measure(base, cond(0.0, 0.0, 1.0), opts, cycles)?;
    Ok(Runs {
        main,
        decay_only,
        neither,
        both,
        feedback_1,
        neither_1,
        frames,
        decay_frames,
    })
}

/// The gain sweep (decay 0, matched drive).
fn gain_sweep(
    base: &Value,
    opts: &ExperimentOptions,
    cycles: u64,
    drive: f32,
    l_nei: f64,
) -> Result<Vec<SweepEntry>, ExperimentError> {
    let mut sweep = Vec::new();
    for &g in SWEEP {
        let c = Condition {
            decay: 0.0,
            feedback: g,
            drive,
        };
        let m = measure(base, c, opts, cycles)?;
        let l = m.length();
        sweep.push(SweepEntry {
            feedback_gain: g,
            trace_length: round_to(l, 4),
            trace_half_life: m.half_life(),
            probes: m.probes.len(),
            probes_not_halving: m.not_halving(),
            feedback_share: round_to(share(l, l_nei), 4),
        });
    }
    Ok(sweep)
}

/// Joint 0 over the main run.
fn arm_summary(angles: &[f32]) -> ArmSummary {
    // Angular speed of joint 0 over the second half of the run.
    let n = angles.len();
    let speed = if n >= 4 {
        (angles[n - 1] - angles[n / 2]) as f64 / (n - 1 - n / 2) as f64
    } else {
        0.0
    };
    ArmSummary {
        joint0_speed_rad_per_cycle: round_to(speed, 5),
        revolutions: round_to(
            (angles.last().copied().unwrap_or(0.0) as f64) / (2.0 * std::f64::consts::PI),
            3,
        ),
        direction: if speed > 0.0 {
            "counter-clockwise"
        } else {
            "clockwise or still"
        },
    }
}

/// One seed's run, as its typed report.
pub fn report(opts: &ExperimentOptions) -> Result<Report, ExperimentError> {
    let mut base = super::config::load(opts, "tracing", "tracing")?;
    let seed = opts.seed_or(base["seed"].as_u64().unwrap_or(1991));
    base["seed"] = json!(seed);
    let model = Model::from_value(base.clone()).map_err(ExperimentError::failed)?;
    let cycles: u64 = if opts.quick {
        QUICK_CYCLES
    } else {
        model.cycles
    };
    let visual = model
        .area_index("visual")
        .ok_or_else(|| ExperimentError::Failed("the tracing model has no area visual".into()))?;
    let p = model.areas[visual].neuron.apply(&model.neuron);
    let phi = feedback_gain(&p);
    let drive = matched_drive();
    let plan = FramePlan::of(opts.quick);
    let runs = run_conditions(&base, opts, cycles, phi, drive, &plan)?;
    let (main, decay_only, neither, both) =
        (&runs.main, &runs.decay_only, &runs.neither, &runs.both);
    let (l_fb, l_dec, l_nei, l_both) = (
        main.length(),
        decay_only.length(),
        neither.length(),
        both.length(),
    );
    let l_nei_1 = runs.neither_1.length();
    let with_decay = if l_both - l_nei_1 > 0.0 {
        ((l_both - l_dec) / (l_both - l_nei_1)).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let sweep = gain_sweep(&base, opts, cycles, drive, l_nei)?;
    let figures = figures(opts, &runs, &plan.cycles, phi, drive)?;
    let data = write_data(opts, &runs)?;
    Ok(Report {
        experiment: "tracing",
        thesis: "Section 5.2.1, Figure 41",
        seed,
        cycles,
        engine: main.rec.engine.clone(),
        main_condition: "feedback: visual decay 0, retinal drive 10, plus the vc2vc feedback link",
        feedback_gain: round_to(phi as f64, 6),
        feedback_gain_rule: "g(0) * phi * sigma'(theta_O) = 0.9 (the decay run's retained fraction), g(0) = sigma(0; theta_I, eps_I) = 0.5 the open shunting gate, sigma'(theta_O) = 1 / (4 eps_O)",
        matched_drive: round_to(drive as f64, 6),
        matched_drive_rule: "the decay-free runs get retinal drive 1 / (1 - 0.9) = 10, so a covered node reaches the activation the decay run reaches with drive 1",
        feedback_share: round_to(share(l_fb, l_nei), 4),
        decay_share: round_to(share(l_dec, l_nei), 4),
        feedback_share_at_drive_1: round_to(share(runs.feedback_1.length(), l_nei_1), 4),
        feedback_share_with_decay: round_to(with_decay, 4),
        share_definitions: ShareDefinitions {
            feedback_share: "(L_feedback - L_neither) / L_feedback, clamped to [0, 1]",
            decay_share: "(L_decay_only - L_neither) / L_decay_only, clamped to [0, 1]",
            feedback_share_with_decay: "(L_both - L_decay_only) / (L_both - L_neither_at_drive_1), clamped to [0, 1] (both and decay_only run at drive 1)",
            l: "median over probes of the trace length sum_{d=0}^{40} a(t0 + d) / a(t0), cycles",
        },
        trace_length: finite4(l_fb),
        trace_half_life: main.half_life(),
        trace_half_life_stats: stats(&main.lives()),
        probes_not_halving: main.not_halving(),
        decay_only_trace_length: finite4(l_dec),
        decay_only_half_life: decay_only.half_life(),
        neither_trace_length: finite4(l_nei),
        neither_half_life: neither.half_life(),
        both_trace_length: finite4(l_both),
        both_half_life: both.half_life(),
        conditions: Conditions {
            feedback: main.summary(),
            decay_only: decay_only.summary(),
            neither: neither.summary(),
            both: both.summary(),
            feedback_at_drive_1: runs.feedback_1.summary(),
            neither_at_drive_1: runs.neither_1.summary(),
        },
        feedback_gain_sweep: sweep,
        trace_half_life_definition: format!(
            "median over visual nodes whose retinal cell the arm covered (>= 0.5) and then left (coverage 0 for \
             at least {HOLD} cycles from the first uncovered cycle t0) of the smallest d >= 1 with \
             activation(t0 + d) <= activation(t0) / 2"
        ),
        pure_decay_half_life: round_to((0.5f64).ln() / (DECAY as f64).ln(), 3),
        arm: arm_summary(&main.rec.angles),
        frame_cycles: plan.cycles,
        figures,
        data,
    })
}

/// Every condition's recorded stages, as `.npy` (see
/// [`crate::experiments::data`]): the probes, trace lengths and shares
/// follow from them.
fn write_data(opts: &ExperimentOptions, runs: &Runs) -> Result<Option<DataIndex>, ExperimentError> {
    let mut d = MeasurementData::new(opts);
    if !d.enabled() {
        return Ok(None);
    }
    let conditions = [
        ("feedback", &runs.main),
        ("decay_only", &runs.decay_only),
        ("neither", &runs.neither),
        ("both", &runs.both),
        ("feedback_at_drive_1", &runs.feedback_1),
        ("neither_at_drive_1", &runs.neither_1),
    ];
    // The arm moves alike in every condition, so one retina serves them
    // all unless one differs.
    let shared = conditions
        .iter()
        .all(|(_, m)| m.rec.retina == runs.main.rec.retina);
    let coverage = "the retina's output (the arm's coverage of each cell)";
    if shared {
        d.rows(
            "retina.npy",
            &runs.main.rec.retina,
            &format!("cycle x node, after every cycle of every condition's run: {coverage}"),
        )?;
    }
    for (name, m) in conditions {
        let c = m.condition;
        let what = format!(
            "cycle x node, after every cycle of the {name} run (visual decay {}, feedback gain {}, retinal drive {})",
            c.decay, c.feedback, c.drive
        );
        if !shared {
            d.rows(
                &format!("{name}_retina.npy"),
                &m.rec.retina,
                &format!("{what}: {coverage}"),
            )?;
        }
        d.rows(
            &format!("{name}_activation.npy"),
            &m.rec.act,
            &format!("{what}: the visual activation"),
        )?;
    }
    Ok(d.finish())
}
