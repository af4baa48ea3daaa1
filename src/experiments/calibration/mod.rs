//! The `calibration` experiment (thesis 5.2.3: "it was difficult
//! ... to determine the correct multiplicative values for gross-links"):
//! Neurobot II's visual-area excitatory x inhibitory fan-in calibration
//! swept on a grid (12 x 12, `--quick` 4 x 4) with one `nsp sweep` per
//! seed, and a map of where the brain is silent, saturated or working.
//!
//! A run is classed from the mean output of the visual and motor areas
//! over the second half of the run, with neurobot2's limits (one source):
//! *saturated* when either mean is above [`SATURATED`], *silent* when both
//! are below [`DEAD`], *working* otherwise. The model has no
//! self-calibration mode (only `fan_in` and `manual`), so there is no map
//! with one.

use super::{ExperimentError, ExperimentOptions};
use crate::engine::Backend;
use crate::experiments::neurobot2::{DEAD, SATURATED};
use crate::render::{heat_map, Colormap, HeatMap};
use crate::sweep::{self, Shard, Spec, SweepOptions};
use serde::Serialize;
use serde_json::json;

/// The report keys averaged over seeds.
pub const MARKS: &[&str] = &["fraction_silent", "fraction_saturated", "fraction_working"];

pub const EXC_PATH: &str = "areas.visual.calibration.excitatory";
pub const INH_PATH: &str = "areas.visual.calibration.inhibitory";

#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub experiment: &'static str,
    pub seed: u64,
    pub grid: [usize; 2],
    pub excitatory: Vec<f64>,
    pub inhibitory: Vec<f64>,
    pub cycles: u64,
    pub window_from: u64,
    pub limits: Limits,
    /// Row-major over (inhibitory, excitatory): `silent`, `saturated`, `working`.
    pub map: Vec<Vec<&'static str>>,
    pub fraction_silent: f64,
    pub fraction_saturated: f64,
    pub fraction_working: f64,
    pub sweep_seconds: f64,
    pub growths: usize,
    pub self_calibration: &'static str,
    pub figure: &'static str,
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

pub fn report(opts: &ExperimentOptions) -> Result<Report, ExperimentError> {
    let seed = opts.seed_or(1991);
    let (n, cycles) = if opts.quick { (4, 120) } else { (12, 400) };
    let from = cycles / 2;
    let spec = Spec::from_json(
        &json!({
            "model": null,
            "mode": "grid",
            "parameters": {
                EXC_PATH: {"from": 0.5, "to": 6.0, "steps": n},
                INH_PATH: {"from": 0.0, "to": 12.0, "steps": n},
            },
            "seeds": [seed],
            "cycles": cycles,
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
    let sweep_out = opts.out.join("sweep");
    let backend = match opts.backend {
        Backend::Gpu => Backend::Gpu,
        _ => Backend::Cpu,
    };
    let so = SweepOptions {
        out: sweep_out,
        backend,
        shard: Shard::WHOLE,
        force: true,
        quiet: opts.quiet,
        stop: None,
    };
    let summary = sweep::run(spec, &so).map_err(ExperimentError::failed)?;
    let text = std::fs::read_to_string(so.out.join(sweep::runner::RESULTS_CSV))
        .map_err(ExperimentError::failed)?;
    let cols = sweep::runner::columns(&checked);
    let rows = sweep::table::read_csv(&so.out.join(sweep::runner::RESULTS_CSV), &cols)
        .map_err(ExperimentError::failed)?;
    drop(text);
    let pts = sweep::points::points(&checked);
    // Points run excitatory-major (the first parameter outermost).
    let mut map = vec![vec!["working"; n]; n];
    let mut codes = vec![0f32; n * n];
    let (mut silent, mut sat) = (0usize, 0usize);
    for (p, r) in pts.iter().zip(&rows) {
        let (e, i) = (p.index / n, p.index % n);
        let c = if r.status == "ok" {
            class(r.measures[0], r.measures[1])
        } else {
            "saturated"
        };
        map[i][e] = c;
        codes[i * n + e] = match c {
            "silent" => 0.0,
            "working" => 1.0,
            _ => 2.0,
        };
        silent += (c == "silent") as usize;
        sat += (c == "saturated") as usize;
    }
    let total = (n * n) as f64;
    let values = |v: &sweep::spec::Values| match v {
        sweep::spec::Values::Range { from, to, steps } => (0..*steps)
            .map(|k| from + (to - from) * k as f64 / (*steps - 1) as f64)
            .collect::<Vec<f64>>(),
        _ => Vec::new(),
    };
    let exc: Vec<f64> = values(&checked.params[0].1);
    let inh: Vec<f64> = values(&checked.params[1].1);
    let h = HeatMap {
        title: "Neurobot II visual calibration: 0 silent, 1 working, 2 saturated",
        x_label: "excitatory calibration",
        y_label: "inhibitory calibration",
        value_label: "class",
        values: &codes,
        cols: n,
        rows: n,
        x_range: (exc[0], exc[n - 1]),
        y_range: (inh[0], inh[n - 1]),
        colormap: Colormap::Viridis,
        range: Some((0.0, 2.0)),
    };
    heat_map(&opts.out.join("calibration_map.png"), &h).map_err(ExperimentError::failed)?;
    Ok(Report {
        experiment: "calibration",
        seed,
        grid: [n, n],
        excitatory: exc,
        inhibitory: inh,
        cycles,
        window_from: from,
        limits: Limits {
            silent_below: DEAD,
            saturated_above: SATURATED,
        },
        map,
        fraction_silent: silent as f64 / total,
        fraction_saturated: sat as f64 / total,
        fraction_working: (total - silent as f64 - sat as f64) / total,
        sweep_seconds: summary.seconds,
        growths: summary.growths,
        self_calibration: "none: the model has fan_in and manual calibration only",
        figure: "calibration_map.png",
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
