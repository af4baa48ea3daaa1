//! The `neurobot2` experiment: the full closed loop of the built-in Neurobot
//! II model (`assets/neurobot2.json`, `Model::load(None)`): the eye sees the
//! arm and the object, the visual and motor cortices and the sender area
//! run their dynamics, the oscillator drives the motor cortex, and the arm
//! babbles. The run is long enough to settle (4000 cycles; `--quick` 1000).
//!
//! Measures:
//! * per area, the mean output over the area's nodes at every cycle; its
//!   mean and standard deviation over time (`mean`, `sd_over_time`), its
//!   range, and the mean over time of the spatial spread (max - min over
//!   the nodes);
//! * `fraction_saturated` / `fraction_dead`: the fraction of cycles in
//!   which any neural area (cortical or sender; input areas are set by the
//!   world) has a mean output above 0.9 / below 0.02, also per area and
//!   for the second half of the run;
//! * per joint, the range of angles the babbling covered as a fraction of
//!   the joint's range, and the counts of moves refused (by self-contact or
//!   an object) and of joint stops at a limit, from the cycle events
//!   ([`Simulation::events`]).
//!
//! The run is one [`Simulation::run_until`] with three observers: the area
//! means, the arm's log and the frame grabber.

use super::observers::{FrameGrabber, Panel};
use super::{ExperimentError, ExperimentOptions};
use crate::draw::line_plot;
use crate::draw::save_png;
use crate::engine;
use crate::experiments::data::MeasurementData;
use crate::model::{CalibrationMode, Model};
use crate::render::frame::FrameStyle;
use crate::simulation::{Observer, Simulation};
use crate::state::Stage;
use crate::world::{MoveOutcome, RefuseReason};
use std::collections::BTreeMap;

pub mod controls;
pub mod homeostatic;
pub mod readout;
mod report;
pub use report::{AreaReport, ArmReport, Fractions, JointReport, MeanSd, Report};

/// Cycles of the full run and of `--quick`.
pub const CYCLES: u64 = 4000;
pub const QUICK_CYCLES: u64 = 1000;
/// Mean output above which an area counts as saturated, below which dead.
pub const SATURATED: f32 = 0.9;
pub const DEAD: f32 = 0.02;

fn failed(e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::failed(e)
}

/// Mean and population standard deviation.
pub fn mean_sd(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0);
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64;
    (m, var.sqrt())
}

/// Fraction of cycles `t` in which any of `series[a][t]` passes `test`.
pub fn fraction_any(series: &[&Vec<f64>], test: impl Fn(f64) -> bool) -> f64 {
    let n = series.iter().map(|s| s.len()).min().unwrap_or(0);
    if n == 0 {
        return 0.0;
    }
    (0..n)
        .filter(|&t| series.iter().any(|s| test(s[t])))
        .count() as f64
        / n as f64
}

pub use crate::metrics::coverage;

/// An `f32` as the shortest decimal that reads back to it (so 0.2 is
/// written 0.2, not 0.20000000298023224).
fn short(x: f32) -> f64 {
    format!("{x}").parse().unwrap_or(x as f64)
}

/// The report keys averaged over seeds (see [`super::run`]).
pub const MARKS: &[&str] = &[
    "fraction_saturated",
    "fraction_dead",
    "areas.visual.mean",
    "areas.motor.mean",
    "areas.sender.mean",
    "arm.moves",
    "arm.refused",
    "oscillator_off_unexplained",
    "oscillator_on_unexplained",
    "readout_r2",
    "readout_r2_shuffled",
    "weights_above_095_at_20k",
    "negative_change_fraction",
    "no_learning.oscillator_off_unexplained",
    "no_learning.readout_r2",
    "no_learning.readout_r2_shuffled",
    "no_learning.weights_above_095_at_20k",
    "no_learning.negative_change_fraction",
    "built_in_rule.oscillator_off_unexplained",
    "built_in_rule.readout_r2",
    "built_in_rule.weights_above_095_at_20k",
    "built_in_rule.negative_change_fraction",
];

/// Per cycle, every area's mean output over its nodes and its spatial
/// spread (max - min).
struct AreaMeans {
    areas: Vec<(usize, Stage)>,
    means: Vec<Vec<f64>>,
    spreads: Vec<Vec<f64>>,
}

impl AreaMeans {
    fn new(areas: usize, cycles: u64) -> Self {
        AreaMeans {
            areas: (0..areas).map(|a| (a, Stage::Output)).collect(),
            means: vec![Vec::with_capacity(cycles as usize); areas],
            spreads: vec![Vec::with_capacity(cycles as usize); areas],
        }
    }
}

impl Observer for AreaMeans {
    type Error = ExperimentError;

    fn fires(&self, _t: u64) -> bool {
        true
    }

    fn observe(&mut self, _t: u64, sim: &mut Simulation) -> Result<(), ExperimentError> {
        let outputs = sim.engine.read_stages(&self.areas)?;
        for (a, o) in outputs.iter().enumerate() {
            let n = o.len().max(1) as f64;
            self.means[a].push(o.iter().map(|&v| v as f64).sum::<f64>() / n);
            let (lo, hi) = o
                .iter()
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &v| {
                    (l.min(v), h.max(v))
                });
            self.spreads[a].push((hi - lo).max(0.0) as f64);
        }
        Ok(())
    }
}

/// The arm's moves (from each cycle's [`crate::simulation::CycleEvents`])
/// and its joint angles after every cycle.
struct ArmLog {
    moves: u64,
    refused_self: u64,
    refused_object: u64,
    limit_stops: Vec<u64>,
    angles: Vec<Vec<f32>>,
}

impl ArmLog {
    fn new(joints: usize, cycles: u64) -> Self {
        ArmLog {
            moves: 0,
            refused_self: 0,
            refused_object: 0,
            limit_stops: vec![0; joints],
            angles: vec![Vec::with_capacity(cycles as usize); joints],
        }
    }
}

impl Observer for ArmLog {
    type Error = ExperimentError;

    fn fires(&self, _t: u64) -> bool {
        true
    }

    fn observe(&mut self, _t: u64, sim: &mut Simulation) -> Result<(), ExperimentError> {
        match &sim.events.arm {
            Some(MoveOutcome::Moved) => self.moves += 1,
            Some(MoveOutcome::StoppedAtLimit(js)) => {
                self.moves += 1;
                for &j in js {
                    if let Some(c) = self.limit_stops.get_mut(j) {
                        *c += 1;
                    }
                }
            }
            Some(MoveOutcome::Refused(RefuseReason::SelfIntersection { .. })) => {
                self.refused_self += 1
            }
            Some(MoveOutcome::Refused(
                RefuseReason::Object { .. } | RefuseReason::Bounds { .. },
            )) => self.refused_object += 1,
            None => {}
        }
        if let Some(arm) = sim.world.arm() {
            for (j, a) in arm.angles().iter().enumerate() {
                self.angles[j].push(*a);
            }
        }
        Ok(())
    }
}

/// What the closed loop did.
struct Run {
    areas: Vec<(String, bool)>,
    means: AreaMeans,
    arm: ArmLog,
    limits: Vec<[f32; 2]>,
    engine: String,
    /// The frame files written.
    frames: Vec<String>,
}

fn simulate(model: &Model, opts: &ExperimentOptions, cycles: u64) -> Result<Run, ExperimentError> {
    let net = crate::growth::grow(model).map_err(failed)?;
    let limits = model
        .world
        .arm
        .as_ref()
        .map(|a| a.limits.clone())
        .unwrap_or_default();
    let panels: Vec<Panel> = net
        .areas
        .iter()
        .enumerate()
        .map(|(k, a)| {
            Panel::new(
                a.name.clone(),
                k,
                Stage::Output,
                (a.width, a.height),
                [0.0, 1.0],
            )
        })
        .collect();
    let areas: Vec<(String, bool)> = net
        .areas
        .iter()
        .map(|a| (a.name.clone(), a.is_neural()))
        .collect();
    let (eng, note) = engine::select(opts.backend, net).map_err(failed)?;
    let mut sim = Simulation::new(model, eng);
    let mut means = AreaMeans::new(areas.len(), cycles);
    let mut arm = ArmLog::new(limits.len(), cycles);
    let frame_at: Vec<u64> = [1, 2, 3, 4].iter().map(|k| k * cycles / 4 - 1).collect();
    let style = FrameStyle::from_draw(&model.draw).with_title(model.name.clone());
    let mut grabber = FrameGrabber::new(panels, style, |t| frame_at.contains(&t));
    sim.run_until(cycles, &mut [&mut means, &mut arm, &mut grabber], |_| true)?;
    let mut frames = Vec::new();
    for (t, img) in grabber.finish()? {
        let name = format!("neurobot2_frame_{t:05}.png");
        save_png(&img, &opts.out.join(&name)).map_err(failed)?;
        frames.push(name);
    }
    Ok(Run {
        areas,
        means,
        arm,
        limits,
        engine: note,
        frames,
    })
}

pub fn run(opts: &ExperimentOptions) -> Result<serde_json::Value, ExperimentError> {
    super::to_report(report(opts)?)
}

/// Per-area statistics, whole run and second half.
fn area_reports(run: &Run, half: usize) -> BTreeMap<String, AreaReport> {
    let mut per_area = BTreeMap::new();
    for (a, (name, neural)) in run.areas.iter().enumerate() {
        let means = &run.means.means[a];
        let (m, sd) = mean_sd(means);
        let (m2, sd2) = mean_sd(&means[half..]);
        let (lo, hi) = means
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                (l.min(v), h.max(v))
            });
        per_area.insert(
            name.clone(),
            AreaReport {
                neural: *neural,
                mean: m,
                sd_over_time: sd,
                min_mean: lo,
                max_mean: hi,
                mean_spatial_spread: mean_sd(&run.means.spreads[a]).0,
                second_half: MeanSd {
                    mean: m2,
                    sd_over_time: sd2,
                },
                fraction_saturated: fraction_any(&[means], |v| v > SATURATED as f64),
                fraction_dead: fraction_any(&[means], |v| v < DEAD as f64),
            },
        );
    }
    per_area
}

/// Per joint: the range the babbling covered and the stops at a limit.
fn joint_reports(run: &Run) -> Vec<JointReport> {
    run.limits
        .iter()
        .enumerate()
        .map(|(j, [lo, hi])| {
            let a = &run.arm.angles[j];
            let (min, max) = a
                .iter()
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &v| {
                    (l.min(v), h.max(v))
                });
            JointReport {
                joint: j,
                limits: [short(*lo), short(*hi)],
                min: short(min),
                max: short(max),
                coverage: coverage(a, *lo, *hi),
                limit_stops: run.arm.limit_stops[j],
            }
        })
        .collect()
}

/// One seed's run, as its typed report.
pub fn report(opts: &ExperimentOptions) -> Result<Report, ExperimentError> {
    let cycles = if opts.quick { QUICK_CYCLES } else { CYCLES };
    let model = super::config::load(opts, "neurobot2", "neurobot2")?;
    let mut model = Model::from_value(model).map_err(failed)?;
    model.seed = opts.seed_or(model.seed);
    let mut data = MeasurementData::new(opts);
    // Self-calibration: the closed loop runs from the thesis' estimated
    // calibration with every neural area homeostatic, and the calibration
    // study goes beside it.
    let study = match opts.calibration {
        Some(CalibrationMode::Homeostatic) => {
            let study = homeostatic::run(&model, opts, cycles, &mut data)?;
            model = homeostatic::calibrated(&model, CalibrationMode::Homeostatic, 0.1);
            Some(study)
        }
        Some(other) => {
            return Err(ExperimentError::Failed(format!(
                "--calibration: neurobot2 takes homeostatic, not {other:?}"
            )))
        }
        None => None,
    };
    let run = simulate(&model, opts, cycles)?;
    let half = (cycles / 2) as usize;
    let means = &run.means.means;
    let neural: Vec<&Vec<f64>> = (0..run.areas.len())
        .filter(|&a| run.areas[a].1)
        .map(|a| &means[a])
        .collect();
    let neural_half: Vec<Vec<f64>> = neural.iter().map(|s| s[half..].to_vec()).collect();
    let neural_half_ref: Vec<&Vec<f64>> = neural_half.iter().collect();
    let sat = |s: &[&Vec<f64>]| fraction_any(s, |v| v > SATURATED as f64);
    let dead = |s: &[&Vec<f64>]| fraction_any(s, |v| v < DEAD as f64);
    let joints = joint_reports(&run);
    let mut figures = figures(opts, &run)?;
    figures.extend(run.frames.iter().cloned());
    let arm = &run.arm;
    let chosen = controls::Variant::CHOSEN;
    write_area_means(&mut data, &run)?;
    let mut control_arm = |v: &controls::Variant, prefix: &str| {
        controls::run_controls_recorded(opts, model.seed, v, Some((&mut data, prefix)))
    };
    let learning = control_arm(&chosen, "")?;
    let no_learning = control_arm(&chosen.no_learning(), "no_learning_")?;
    let built_in_rule = control_arm(&controls::Variant::BUILT_IN, "built_in_rule_")?;
    Ok(Report {
        experiment: "neurobot2",
        model: "built-in neurobot2 (assets/neurobot2.json)",
        engine: run.engine.clone(),
        cycles,
        saturated_above: SATURATED,
        dead_below: DEAD,
        areas: area_reports(&run, half),
        area_order: run.areas.iter().map(|(name, _)| name.clone()).collect(),
        fraction_saturated: sat(&neural),
        fraction_dead: dead(&neural),
        second_half: Fractions {
            fraction_saturated: sat(&neural_half_ref),
            fraction_dead: dead(&neural_half_ref),
        },
        coverage: joints.iter().map(|j| j.coverage).collect(),
        joints,
        arm: ArmReport {
            moves: arm.moves,
            refused: arm.refused_self + arm.refused_object,
            refused_self_contact: arm.refused_self,
            refused_object: arm.refused_object,
            limit_stops: arm.limit_stops.iter().sum(),
        },
        controls: learning,
        no_learning,
        built_in_rule,
        homeostatic: study,
        figures,
        data: data.finish(),
    })
}

/// The closed loop's per-cycle area means, for the measurement data.
fn write_area_means(d: &mut MeasurementData, run: &Run) -> Result<(), ExperimentError> {
    let names: Vec<String> = run
        .areas
        .iter()
        .map(|(n, neural)| format!("{n}{}", if *neural { " (neural)" } else { "" }))
        .collect();
    d.rows(
        "area_means.npy",
        &run.means.means,
        &format!(
            "area ({}) x cycle of the closed-loop run: the area's mean output",
            names.join(", ")
        ),
    )
}

/// The area means and the joint angles over time.
fn figures(opts: &ExperimentOptions, run: &Run) -> Result<Vec<String>, ExperimentError> {
    let over_time = |v: &[f64]| -> Vec<(f64, f64)> {
        v.iter().enumerate().map(|(t, &v)| (t as f64, v)).collect()
    };
    let series: Vec<(String, Vec<(f64, f64)>)> = run
        .areas
        .iter()
        .zip(&run.means.means)
        .map(|((name, _), m)| (name.clone(), over_time(m)))
        .collect();
    line_plot(
        &opts.out.join("neurobot2_area_means.png"),
        "Neurobot II closed loop: mean output per area",
        "cycle",
        "mean output",
        &series,
    )
    .map_err(failed)?;
    let angle_series: Vec<(String, Vec<(f64, f64)>)> = run
        .arm
        .angles
        .iter()
        .enumerate()
        .map(|(j, a)| {
            (
                format!("joint {j}"),
                a.iter()
                    .enumerate()
                    .map(|(t, &v)| (t as f64, v as f64))
                    .collect(),
            )
        })
        .collect();
    line_plot(
        &opts.out.join("neurobot2_angles.png"),
        "Neurobot II closed loop: joint angles",
        "cycle",
        "angle (rad)",
        &angle_series,
    )
    .map_err(failed)?;
    Ok(vec![
        "neurobot2_area_means.png".to_string(),
        "neurobot2_angles.png".to_string(),
    ])
}
