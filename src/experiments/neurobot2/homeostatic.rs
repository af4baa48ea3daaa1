//! `nsp experiment neurobot2 --calibration homeostatic`: the brain that
//! calibrates itself (thesis 6.1; equations.md section 14). Every neural
//! area of Neurobot II is put in calibration mode `homeostatic` starting
//! from the thesis' estimated calibration `a` (both signs), for the
//! thesis' 0.1 and ten times above and below; each run is scored on the
//! second half of its cycles. The control is the same three calibrations in
//! mode `thesis` (the same starting scales, never adjusted): it shows what
//! the controller had to correct, and it can fail the same marks.

use super::{fraction_any, mean_sd, AreaMeans, ArmLog, DEAD, SATURATED};
use crate::engine;
use crate::experiments::data::MeasurementData;
use crate::experiments::{ExperimentError, ExperimentOptions};
use crate::model::{AreaKind, CalibrationMode, Model};
use crate::simulation::Simulation;
use serde::Serialize;
use serde_json::{Map, Value};
use std::sync::LazyLock;

/// The thesis' estimated calibration (Figure 26) and ten times below and
/// above it.
pub const CALIBRATIONS: [f32; 3] = [0.01, 0.1, 1.0];
/// The range of a working area's mean output (issue's mark, fixed before
/// any run).
pub const WORKING: [f64; 2] = [0.1, 0.5];
/// The scored keys of each calibration's run.
const KEYS: [&str; 6] = [
    "visual_mean_output",
    "motor_mean_output",
    "sender_mean_output",
    "fraction_saturated",
    "fraction_dead",
    "working",
];

/// `model` with every neural area in calibration `mode` at `a` (both
/// signs), the homeostatic keys at their defaults.
pub fn calibrated(model: &Model, mode: CalibrationMode, a: f32) -> Model {
    let mut m = model.clone();
    for area in m.areas.iter_mut().filter(|x| x.kind != AreaKind::Input) {
        area.calibration.mode = mode;
        area.calibration.excitatory = a;
        area.calibration.inhibitory = a;
    }
    m
}

/// One calibration's run, scored on its second half.
#[derive(Clone, Debug, Serialize)]
pub struct CalibrationRun {
    pub calibration: f64,
    pub mode: CalibrationMode,
    pub visual_mean_output: f64,
    pub motor_mean_output: f64,
    pub sender_mean_output: f64,
    /// The mean over cycles of the spatial standard deviation would need
    /// every node; the spread reported is max - min over the nodes.
    pub visual_spatial_spread: f64,
    pub motor_spatial_spread: f64,
    /// Fractions of second-half cycles with a neural area's mean above
    /// [`SATURATED`] / below [`DEAD`].
    pub fraction_saturated: f64,
    pub fraction_dead: f64,
    /// Visual and motor means in [`WORKING`], no area saturated or dead.
    pub working: bool,
    /// The joints' mean coverage of their range over the whole run.
    pub coverage: f64,
}

/// One calibration's run and its per-cycle area means (area x cycle).
fn run_one(
    model: &Model,
    opts: &ExperimentOptions,
    cycles: u64,
) -> Result<ScoredRun, ExperimentError> {
    let net = crate::growth::grow(model).map_err(ExperimentError::failed)?;
    let neural: Vec<usize> = (0..net.areas.len())
        .filter(|&a| net.areas[a].is_neural())
        .collect();
    let index = |name: &str| {
        net.area_index(name)
            .ok_or_else(|| ExperimentError::Failed(format!("Neurobot II has no area {name}")))
    };
    let (visual, motor, sender) = (index("visual")?, index("motor")?, index("sender")?);
    let limits = model
        .world
        .arm
        .as_ref()
        .map(|a| a.limits.clone())
        .unwrap_or_default();
    let (eng, _) = engine::select(opts.backend, net.clone()).map_err(ExperimentError::failed)?;
    let mut sim = Simulation::new(model, eng);
    let mut means = AreaMeans::new(net.areas.len(), cycles);
    let mut arm = ArmLog::new(limits.len(), cycles);
    sim.run_until(cycles, &mut [&mut means, &mut arm], |_| true)?;
    let half = (cycles / 2) as usize;
    let second = |a: usize| means.means[a][half..].to_vec();
    let neural_half: Vec<Vec<f64>> = neural.iter().map(|&a| second(a)).collect();
    let refs: Vec<&Vec<f64>> = neural_half.iter().collect();
    let m = |a: usize| mean_sd(&second(a)).0;
    let spread = |a: usize| mean_sd(&means.spreads[a][half..]).0;
    let (v, mo) = (m(visual), m(motor));
    let fraction_saturated = fraction_any(&refs, |x| x > SATURATED as f64);
    let fraction_dead = fraction_any(&refs, |x| x < DEAD as f64);
    let inside = |x: f64| (WORKING[0]..=WORKING[1]).contains(&x);
    let coverage = limits
        .iter()
        .zip(&arm.angles)
        .map(|([lo, hi], a)| crate::metrics::coverage(a, *lo, *hi))
        .sum::<f64>()
        / limits.len().max(1) as f64;
    let run = CalibrationRun {
        calibration: 0.0,
        mode: CalibrationMode::Homeostatic,
        visual_mean_output: v,
        motor_mean_output: mo,
        sender_mean_output: m(sender),
        visual_spatial_spread: spread(visual),
        motor_spatial_spread: spread(motor),
        fraction_saturated,
        fraction_dead,
        working: inside(v) && inside(mo) && fraction_saturated == 0.0 && fraction_dead == 0.0,
        coverage,
    };
    Ok((run, means.means))
}

/// A calibration's run and its per-cycle area means (area x cycle).
pub type ScoredRun = (CalibrationRun, Vec<Vec<f64>>);

/// The three calibrations in `mode` for the seed of `base`, each with its
/// per-cycle area means.
pub fn study(
    base: &Model,
    mode: CalibrationMode,
    opts: &ExperimentOptions,
    cycles: u64,
) -> Result<Vec<ScoredRun>, ExperimentError> {
    CALIBRATIONS
        .iter()
        .map(|&a| {
            let (r, means) = run_one(&calibrated(base, mode, a), opts, cycles)?;
            let r = CalibrationRun {
                calibration: super::short(a),
                mode,
                ..r
            };
            Ok((r, means))
        })
        .collect()
}

/// What `--calibration homeostatic` adds to a seed's report.
#[derive(Clone, Debug, Serialize)]
pub struct Study {
    pub calibration_mode: CalibrationMode,
    pub per_calibration: Vec<CalibrationRun>,
    /// The same calibrations in mode `thesis`, never adjusted.
    pub per_calibration_control: Vec<CalibrationRun>,
    /// How many of the three calibrations work, with and without the
    /// controller.
    pub calibrations_working: f64,
    pub control_calibrations_working: f64,
}

/// The study for the seed of `base` (whose areas are as the model has
/// them: the study sets their calibration itself).
///
/// Every run's per-cycle area means go to `data` (`calibration_area_means.npy`).
pub fn run(
    base: &Model,
    opts: &ExperimentOptions,
    cycles: u64,
    data: &mut MeasurementData,
) -> Result<Study, ExperimentError> {
    let homeostatic = study(base, CalibrationMode::Homeostatic, opts, cycles)?;
    let control = study(base, CalibrationMode::Thesis, opts, cycles)?;
    if data.enabled() {
        let runs: Vec<&Vec<Vec<f64>>> =
            homeostatic.iter().chain(&control).map(|(_, m)| m).collect();
        let (areas, len) = (runs[0].len(), runs[0].first().map_or(0, Vec::len));
        let flat: Vec<f64> = runs
            .iter()
            .flat_map(|m| m.iter().flatten().copied())
            .collect();
        let names: Vec<&str> = base.areas.iter().map(|a| a.name.as_str()).collect();
        data.array(
            "calibration_area_means.npy",
            &[2, CALIBRATIONS.len(), areas, len],
            &flat,
            &format!(
                "[homeostatic, thesis (the control)] x calibration {CALIBRATIONS:?} x area ({}) x cycle: the area's mean output",
                names.join(", ")
            ),
        )?;
    }
    let strip =
        |v: Vec<ScoredRun>| -> Vec<CalibrationRun> { v.into_iter().map(|(r, _)| r).collect() };
    let (per_calibration, per_calibration_control) = (strip(homeostatic), strip(control));
    let working = |v: &[CalibrationRun]| v.iter().filter(|r| r.working).count() as f64;
    Ok(Study {
        calibration_mode: CalibrationMode::Homeostatic,
        calibrations_working: working(&per_calibration),
        control_calibrations_working: working(&per_calibration_control),
        per_calibration,
        per_calibration_control,
    })
}

/// The marks of `--calibration homeostatic`: the experiment's own, the two
/// counts, and every scored key of every calibration (`per_calibration.K.KEY`).
pub static MARKS: LazyLock<Vec<&'static str>> = LazyLock::new(|| {
    let mut marks: Vec<&'static str> = super::MARKS.to_vec();
    marks.extend(["calibrations_working", "control_calibrations_working"]);
    for list in ["per_calibration", "per_calibration_control"] {
        for k in 0..CALIBRATIONS.len() {
            for key in KEYS {
                marks.push(Box::leak(format!("{list}.{k}.{key}").into_boxed_str()));
            }
        }
    }
    marks
});

/// After the seeds are merged: each calibration's entry holds the means
/// over the seeds (its `KEY_sd` beside it) instead of the first seed's.
pub fn finish(report: &mut Map<String, Value>) {
    for list in ["per_calibration", "per_calibration_control"] {
        let Some(Value::Array(entries)) = report.get(list).cloned() else {
            continue;
        };
        let merged: Vec<Value> = entries
            .into_iter()
            .enumerate()
            .map(|(k, mut e)| {
                for key in KEYS {
                    let mark = crate::experiments::mark_key(&format!("{list}.{k}.{key}"));
                    if let (Some(obj), Some(mean)) = (e.as_object_mut(), report.get(&mark)) {
                        obj.insert(key.into(), mean.clone());
                        let sd = report.get(&format!("{mark}_sd")).cloned();
                        obj.insert(format!("{key}_sd"), sd.unwrap_or(Value::Null));
                    }
                }
                e
            })
            .collect();
        report.insert(list.into(), Value::Array(merged));
    }
}
