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
//!   an object) and of joint stops at a limit, from the cycle events of
//!   [`Simulation::step`].

use super::{ExperimentError, ExperimentOptions};
use crate::engine;
use crate::model::Model;
use crate::render::frame::{environment_frame_styled, FrameStyle, PanelImage};
use crate::render::plot::line_plot;
use crate::render::save_png;
use crate::simulation::Simulation;
use crate::state::Stage;
use crate::world::{MoveOutcome, RefuseReason};
use serde_json::json;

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

/// The covered fraction of `[lo, hi]` by the values seen.
pub fn coverage(values: &[f32], lo: f32, hi: f32) -> f64 {
    let (min, max) = values
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if values.is_empty() || lo.is_nan() || hi.is_nan() || hi <= lo {
        return 0.0;
    }
    (((max - min) / (hi - lo)) as f64).clamp(0.0, 1.0)
}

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
];

pub fn run(opts: &ExperimentOptions) -> Result<serde_json::Value, ExperimentError> {
    let cycles = if opts.quick { QUICK_CYCLES } else { CYCLES };
    let mut model = Model::load(None).map_err(failed)?;
    model.seed = opts.seed_or(model.seed);
    let net = crate::growth::grow(&model).map_err(failed)?;
    let areas: Vec<(String, bool, usize, usize)> = net
        .areas
        .iter()
        .map(|a| (a.name.clone(), a.is_neural(), a.width, a.height))
        .collect();
    let limits = model
        .world
        .arm
        .as_ref()
        .map(|a| a.limits.clone())
        .unwrap_or_default();
    let (eng, note) = engine::select(opts.backend, net).map_err(failed)?;
    let mut sim = Simulation::new(&model, eng);
    let n_areas = areas.len();
    let mut means: Vec<Vec<f64>> = vec![Vec::with_capacity(cycles as usize); n_areas];
    let mut spreads: Vec<Vec<f64>> = vec![Vec::with_capacity(cycles as usize); n_areas];
    let joints = limits.len();
    let mut angles: Vec<Vec<f32>> = vec![Vec::with_capacity(cycles as usize); joints];
    let (mut moves, mut refused_self, mut refused_object) = (0u64, 0u64, 0u64);
    let mut limit_stops = vec![0u64; joints];
    let frame_at: Vec<u64> = [1, 2, 3, 4].iter().map(|k| k * cycles / 4 - 1).collect();
    let style = FrameStyle::from_draw(&model.draw).with_title(model.name.clone());
    let mut frames = Vec::new();
    for t in 0..cycles {
        let ev = sim.step().map_err(failed)?;
        match ev.arm {
            Some(MoveOutcome::Moved) => moves += 1,
            Some(MoveOutcome::StoppedAtLimit(js)) => {
                moves += 1;
                for j in js {
                    if let Some(c) = limit_stops.get_mut(j) {
                        *c += 1;
                    }
                }
            }
            Some(MoveOutcome::Refused(RefuseReason::SelfIntersection { .. })) => refused_self += 1,
            Some(MoveOutcome::Refused(RefuseReason::Object { .. })) => refused_object += 1,
            None => {}
        }
        let mut panels = Vec::new();
        for (a, (name, _, w, h)) in areas.iter().enumerate() {
            let o = sim.engine.read_stage(a, Stage::Output).map_err(failed)?;
            let n = o.len().max(1) as f64;
            means[a].push(o.iter().map(|&v| v as f64).sum::<f64>() / n);
            let (lo, hi) = o
                .iter()
                .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &v| {
                    (l.min(v), h.max(v))
                });
            spreads[a].push((hi - lo).max(0.0) as f64);
            if frame_at.contains(&t) {
                panels.push(
                    PanelImage::new(name.clone(), Stage::Output, *w, *h, o)
                        .with_range(Some([0.0, 1.0])),
                );
            }
        }
        if let Some(arm) = sim.world.arm() {
            for (j, a) in arm.angles().iter().enumerate() {
                angles[j].push(*a);
            }
        }
        if frame_at.contains(&t) {
            let img = environment_frame_styled(&sim.world.scene(), &panels, t, &style);
            let name = format!("neurobot2_frame_{t:05}.png");
            save_png(&img, &opts.out.join(&name)).map_err(failed)?;
            frames.push(name);
        }
    }
    // Per-area statistics, whole run and second half.
    let half = (cycles / 2) as usize;
    let mut per_area = serde_json::Map::new();
    for (a, (name, neural, _, _)) in areas.iter().enumerate() {
        let (m, sd) = mean_sd(&means[a]);
        let (m2, sd2) = mean_sd(&means[a][half..]);
        let (lo, hi) = means[a]
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                (l.min(v), h.max(v))
            });
        let sat = fraction_any(&[&means[a]], |v| v > SATURATED as f64);
        let dead = fraction_any(&[&means[a]], |v| v < DEAD as f64);
        per_area.insert(
            name.clone(),
            json!({
                "neural": neural,
                "mean": m,
                "sd_over_time": sd,
                "min_mean": lo,
                "max_mean": hi,
                "mean_spatial_spread": mean_sd(&spreads[a]).0,
                "second_half": {"mean": m2, "sd_over_time": sd2},
                "fraction_saturated": sat,
                "fraction_dead": dead,
            }),
        );
    }
    let neural: Vec<&Vec<f64>> = (0..n_areas)
        .filter(|&a| areas[a].1)
        .map(|a| &means[a])
        .collect();
    let neural_half: Vec<Vec<f64>> = neural.iter().map(|s| s[half..].to_vec()).collect();
    let neural_half_ref: Vec<&Vec<f64>> = neural_half.iter().collect();
    let sat = |s: &[&Vec<f64>]| fraction_any(s, |v| v > SATURATED as f64);
    let dead = |s: &[&Vec<f64>]| fraction_any(s, |v| v < DEAD as f64);
    let mut joint_report = Vec::new();
    for (j, [lo, hi]) in limits.iter().enumerate() {
        let a = &angles[j];
        let (min, max) = a
            .iter()
            .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &v| {
                (l.min(v), h.max(v))
            });
        joint_report.push(json!({
            "joint": j,
            "limits": [short(*lo), short(*hi)],
            "min": short(min),
            "max": short(max),
            "coverage": coverage(a, *lo, *hi),
            "limit_stops": limit_stops[j],
        }));
    }
    // Figures.
    let series: Vec<(String, Vec<(f64, f64)>)> = areas
        .iter()
        .enumerate()
        .map(|(a, (name, _, _, _))| {
            (
                name.clone(),
                means[a]
                    .iter()
                    .enumerate()
                    .map(|(t, &v)| (t as f64, v))
                    .collect(),
            )
        })
        .collect();
    line_plot(
        &opts.out.join("neurobot2_area_means.png"),
        "Neurobot II closed loop: mean output per area",
        "cycle",
        "mean output",
        &series,
    )
    .map_err(failed)?;
    let angle_series: Vec<(String, Vec<(f64, f64)>)> = angles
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
    let mut figures = vec![
        "neurobot2_area_means.png".to_string(),
        "neurobot2_angles.png".to_string(),
    ];
    figures.extend(frames);
    Ok(json!({
        "experiment": "neurobot2",
        "model": "built-in neurobot2 (assets/neurobot2.json)",
        "engine": note,
        "cycles": cycles,
        "saturated_above": SATURATED,
        "dead_below": DEAD,
        "areas": per_area,
        "fraction_saturated": sat(&neural),
        "fraction_dead": dead(&neural),
        "second_half": {
            "fraction_saturated": sat(&neural_half_ref),
            "fraction_dead": dead(&neural_half_ref),
        },
        "joints": joint_report,
        "coverage": joint_report.iter().map(|j| j["coverage"].clone()).collect::<Vec<_>>(),
        "arm": {
            "moves": moves,
            "refused": refused_self + refused_object,
            "refused_self_contact": refused_self,
            "refused_object": refused_object,
            "limit_stops": limit_stops.iter().sum::<u64>(),
        },
        "figures": figures,
    }))
}
