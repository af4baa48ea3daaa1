//! The `calibration` experiment (thesis 5.2.3: "it was difficult
//! ... to determine the correct multiplicative values for gross-links"):
//! Neurobot II's visual-area excitatory x inhibitory fan-in calibration
//! swept on a grid (12 x 12, `--quick` 4 x 4) with one `nsp sweep` per
//! seed, and a map of where the brain is silent, saturated or working.
//!
//! A run is classed from the mean output of the visual and motor areas
//! over the second half of the run, with neurobot2's limits (one source):
//! *saturated* when either mean is above [`SATURATED`], *silent* when both
//! are below [`DEAD`], *working* otherwise. A second map (`homeostatic`,
//! `calibration_map_homeostatic.png`) sweeps the same two keys with every
//! neural area self-calibrating (equations.md section 14), where they are
//! the thesis' estimated calibration the controller starts from.

use super::{ExperimentError, ExperimentOptions};
use crate::draw::heat_map;
use crate::engine::Backend;
use crate::experiments::neurobot2::{DEAD, SATURATED};
use crate::render::{Colormap, HeatMap};
use crate::sweep::{self, Shard, Spec, SweepOptions};
use serde::Serialize;
use serde_json::json;

/// The report keys averaged over seeds.
pub const MARKS: &[&str] = &[
    "fraction_silent",
    "fraction_saturated",
    "fraction_working",
    "homeostatic.fraction_silent",
    "homeostatic.fraction_saturated",
    "homeostatic.fraction_working",
];

pub const EXC_PATH: &str = "areas.visual.calibration.excitatory";
pub const INH_PATH: &str = "areas.visual.calibration.inhibitory";

#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub experiment: &'static str,
    pub seed: u64,
    pub grid: [usize; 2],
    pub limits: Limits,
    /// The model's own `fan_in` calibration, swept.
    #[serde(flatten)]
    pub fixed: ClassMap,
    pub self_calibration: &'static str,
    /// The same map with every neural area self-calibrating.
    pub homeostatic: ClassMap,
}

#[derive(Clone, Debug, Serialize)]
pub struct Limits {
    pub silent_below: f32,
    pub saturated_above: f32,
}

/// A run's class from its visual and motor mean outputs.
pub fn class(visual: f64, motor: f64) -> &'static str {
    if visual > SATURATED as f64 || motor > SATURATED as f64 {
        "saturated"
    } else if visual < DEAD as f64 && motor < DEAD as f64 {
        "silent"
    } else {
        "working"
    }
}

pub fn run(opts: &ExperimentOptions) -> Result<serde_json::Value, ExperimentError> {
    super::to_report(report(opts)?)
}

/// One class map: a sweep of the visual area's excitatory x inhibitory
/// calibration over `exc` x `inh`, each point classed by [`class`].
#[derive(Clone, Debug, Serialize)]
pub struct ClassMap {
    pub excitatory: Vec<f64>,
    pub inhibitory: Vec<f64>,
    pub cycles: u64,
    pub window_from: u64,
    /// Row-major over (inhibitory, excitatory): `silent`, `saturated`, `working`.
    pub map: Vec<Vec<&'static str>>,
    pub fraction_silent: f64,
    pub fraction_saturated: f64,
    pub fraction_working: f64,
    pub sweep_seconds: f64,
    pub growths: usize,
    pub figure: &'static str,
}

/// What a map sweeps: the base model (`null`: the built-in), the values of
/// the two calibrations, the cycles, the figure and its title.
struct MapSpec<'a> {
    model: Option<std::path::PathBuf>,
    exc: Vec<f64>,
    inh: Vec<f64>,
    cycles: u64,
    folder: &'a str,
    figure: &'static str,
    title: &'a str,
    /// The values are spaced evenly in their logarithm (the axes say log10).
    log: bool,
}

fn class_map(opts: &ExperimentOptions, seed: u64, m: MapSpec) -> Result<ClassMap, ExperimentError> {
    let from = m.cycles / 2;
    let spec = Spec::from_json(
        &json!({
            "model": m.model,
            "mode": "grid",
            "parameters": {EXC_PATH: m.exc, INH_PATH: m.inh},
            "seeds": [seed],
            "cycles": m.cycles,
            "measures": [
                {"name": "visual_mean", "area": "visual", "stage": "output", "stat": "mean", "from": from},
                {"name": "motor_mean", "area": "motor", "stage": "output", "stat": "mean", "from": from},
            ],
            "record": null
        })
        .to_string(),
    )
    .map_err(ExperimentError::failed)?;
    let checked = spec.clone().check().map_err(ExperimentError::failed)?;
    let backend = match opts.backend {
        Backend::Gpu => Backend::Gpu,
        _ => Backend::Cpu,
    };
    let so = SweepOptions {
        out: opts.out.join(m.folder),
        backend,
        shard: Shard::WHOLE,
        force: true,
        quiet: opts.quiet,
        stop: None,
    };
    let summary = sweep::run(spec, &so).map_err(ExperimentError::failed)?;
    let cols = sweep::runner::columns(&checked);
    let rows = sweep::table::read_csv(&so.out.join(sweep::runner::RESULTS_CSV), &cols)
        .map_err(ExperimentError::failed)?;
    let pts = sweep::points::points(&checked);
    let (ne, ni) = (m.exc.len(), m.inh.len());
    // Points run excitatory-major (the first parameter outermost).
    let mut map = vec![vec!["working"; ne]; ni];
    let mut codes = vec![0f32; ne * ni];
    let (mut silent, mut sat) = (0usize, 0usize);
    for (p, r) in pts.iter().zip(&rows) {
        let (e, i) = (p.index / ni, p.index % ni);
        let c = if r.status == "ok" {
            class(r.measures[0], r.measures[1])
        } else {
            "saturated"
        };
        map[i][e] = c;
        codes[i * ne + e] = match c {
            "silent" => 0.0,
            "working" => 1.0,
            _ => 2.0,
        };
        silent += (c == "silent") as usize;
        sat += (c == "saturated") as usize;
    }
    let total = (ne * ni) as f64;
    let axis = |v: &[f64]| {
        let (a, b) = (v[0], v[v.len() - 1]);
        if m.log {
            (a.log10(), b.log10())
        } else {
            (a, b)
        }
    };
    let (x_label, y_label) = if m.log {
        (
            "log10 excitatory calibration",
            "log10 inhibitory calibration",
        )
    } else {
        ("excitatory calibration", "inhibitory calibration")
    };
    let h = HeatMap {
        title: m.title,
        x_label,
        y_label,
        value_label: "class",
        values: &codes,
        cols: ne,
        rows: ni,
        x_range: axis(&m.exc),
        y_range: axis(&m.inh),
        colormap: Colormap::Viridis,
        range: Some((0.0, 2.0)),
    };
    heat_map(&opts.out.join(m.figure), &h).map_err(ExperimentError::failed)?;
    Ok(ClassMap {
        excitatory: m.exc,
        inhibitory: m.inh,
        cycles: m.cycles,
        window_from: from,
        map,
        fraction_silent: silent as f64 / total,
        fraction_saturated: sat as f64 / total,
        fraction_working: (total - silent as f64 - sat as f64) / total,
        sweep_seconds: summary.seconds,
        growths: summary.growths,
        figure: m.figure,
    })
}

/// `steps` values from `from` to `to`, both included, evenly spaced (or
/// evenly in the logarithm).
fn spaced(from: f64, to: f64, steps: usize, log: bool) -> Vec<f64> {
    (0..steps)
        .map(|k| {
            let f = k as f64 / (steps - 1).max(1) as f64;
            if log {
                (from.ln() + (to.ln() - from.ln()) * f).exp()
            } else {
                from + (to - from) * f
            }
        })
        .collect()
}

pub fn report(opts: &ExperimentOptions) -> Result<Report, ExperimentError> {
    let seed = opts.seed_or(1991);
    let (n, cycles) = if opts.quick { (4, 120) } else { (12, 400) };
    let fixed = class_map(
        opts,
        seed,
        MapSpec {
            model: None,
            exc: spaced(0.5, 6.0, n, false),
            inh: spaced(0.0, 12.0, n, false),
            cycles,
            folder: "sweep",
            figure: "calibration_map.png",
            title: "Neurobot II visual calibration: 0 silent, 1 working, 2 saturated",
            log: false,
        },
    )?;
    // With self-calibration: every neural area homeostatic (equations.md
    // section 14), the visual area's starting point (the thesis' estimated
    // calibration a, 1 / (a U)) swept over two decades each way of the
    // thesis' 0.1, long enough for the controller to act (it needs about
    // 460 cycles from silence).
    let base = crate::model::Model::load(None).map_err(ExperimentError::failed)?;
    let mut homeostatic = super::neurobot2::homeostatic::calibrated(
        &base,
        crate::model::CalibrationMode::Homeostatic,
        0.1,
    );
    homeostatic.name = "neurobot2_homeostatic".into();
    let model_path = opts.out.join("homeostatic_model.json");
    let text = serde_json::to_string_pretty(&homeostatic).map_err(ExperimentError::failed)?;
    crate::record::outdir::write_whole(&model_path, text.as_bytes())
        .map_err(ExperimentError::failed)?;
    let self_calibrated = class_map(
        opts,
        seed,
        MapSpec {
            model: Some(model_path),
            exc: spaced(0.001, 10.0, n, true),
            inh: spaced(0.001, 10.0, n, true),
            cycles: if opts.quick { 600 } else { 1200 },
            folder: "sweep_homeostatic",
            figure: "calibration_map_homeostatic.png",
            title: "Self-calibrating (homeostatic): 0 silent, 1 working, 2 saturated",
            log: true,
        },
    )?;
    Ok(Report {
        experiment: "calibration",
        seed,
        grid: [n, n],
        limits: Limits {
            silent_below: DEAD,
            saturated_above: SATURATED,
        },
        fixed,
        self_calibration: "homeostatic (equations.md section 14): every neural area, the visual area's starting calibration swept",
        homeostatic: self_calibrated,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_follow_the_limits() {
        assert_eq!(class(0.0, 0.0), "silent");
        assert_eq!(class(0.95, 0.1), "saturated");
        assert_eq!(class(0.1, 0.95), "saturated");
        assert_eq!(class(0.3, 0.0), "working");
        assert_eq!(class(DEAD as f64 * 0.5, DEAD as f64 * 2.0), "working");
    }
}
