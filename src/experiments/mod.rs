//! The thesis' experiments as one-command scenarios: each builds its
//! model(s), runs them, measures, draws its figures into the output
//! directory and returns a report that `nsp experiment` writes as
//! `DIR/report.json`.
//!
//! Seeds. [`run`] runs an experiment once per seed, `S, S + 1, ...,
//! S + N - 1` (`S` = [`ExperimentOptions::seed`], by default the seed of
//! the experiment's model, 1991; `N` = [`ExperimentOptions::seeds`], by
//! default [`DEFAULT_SEEDS`], under `--quick` the experiment's
//! [`Spec::quick_seeds`]). The report is that of the first seed (its
//! figures, its details) with every *mark* of the experiment
//! ([`Spec::marks`]) replaced by its mean over the seeds, `MARK_sd` (the
//! sample standard deviation, `n - 1` in the denominator, 0 for one seed)
//! beside it, and `per_seed`: one object per seed holding `seed` and the
//! same mark keys. A mark read from a nested key (`drift.ratio_x`) is
//! reported at the top level with the dots turned into underscores
//! (`drift_ratio_x`). A mark that some seed does not give (null) has a
//! null mean.
//!
//! Reports. Each experiment builds its report as a typed struct (its
//! `Report`, returned by its `report` function) whose fields are the keys
//! of `report.json`; its `run` gives that report's JSON, which [`run`]
//! merges over the seeds.
//!
//! Runs. Every experiment that simulates does it with
//! [`crate::simulation::Simulation::run_until`], the one run loop: what it
//! measures or draws is an observer ([`crate::simulation::Observer`]; the
//! shared ones are in [`observers`]) firing on the cycles it looks at, so
//! the cycles between run in one go.

use crate::engine::Backend;
use serde::Serialize;
use serde_json::{json, Map, Value};
use std::path::PathBuf;
use thiserror::Error;

pub mod bubbles;
pub mod calibration;
pub use crate::metrics;
pub mod config;
pub mod data;
pub mod development;
pub mod neurobot1;
pub mod neurobot2;
pub mod node;
pub mod observers;
pub mod self_org;
pub mod thesis_calibration;
pub mod tracing;

/// Seeds per experiment unless `--seeds` says otherwise.
pub const DEFAULT_SEEDS: usize = 5;

/// What every experiment is told.
#[derive(Clone, Debug)]
pub struct ExperimentOptions {
    /// Output directory (created by the caller, empty or replaceable).
    pub out: PathBuf,
    pub backend: Backend,
    /// Fewer cycles/epochs for a quick look (tests use it).
    pub quick: bool,
    pub quiet: bool,
    /// The first seed (`--seed`); `None`: the experiment's model seed.
    /// An experiment's own `run` uses it as its one seed.
    pub seed: Option<u64>,
    /// How many seeds (`--seeds`); `None`: [`DEFAULT_SEEDS`], or the
    /// experiment's [`Spec::quick_seeds`] under `quick`. Only [`run`] reads it.
    pub seeds: Option<usize>,
    /// `--calibration`: a calibration mode the experiment runs its model
    /// in (neurobot2 takes `homeostatic`); `None`: the model's own.
    pub calibration: Option<crate::model::CalibrationMode>,
    /// The folder for this seed's measurement data ([`data`]); [`run`]
    /// sets it to `OUT/data/seed_S` for every seed. `None`: none written.
    pub data: Option<PathBuf>,
    /// `--set`: values of the experiment's configuration files replaced
    /// ([`config`]).
    pub set: Vec<config::Setting>,
}

impl ExperimentOptions {
    /// Options with every default: `quick` and `quiet` off, the
    /// experiment's seeds.
    pub fn new(out: impl Into<PathBuf>, backend: Backend) -> Self {
        ExperimentOptions {
            out: out.into(),
            backend,
            quick: false,
            quiet: false,
            seed: None,
            seeds: None,
            calibration: None,
            data: None,
            set: Vec::new(),
        }
    }

    /// The seed an experiment's own run uses: `seed`, else `default`.
    pub fn seed_or(&self, default: u64) -> u64 {
        self.seed.unwrap_or(default)
    }
}

#[derive(Debug, Error)]
pub enum ExperimentError {
    #[error("unknown experiment \"{0}\" (experiments: {names})", names = NAMES.join(", "))]
    Unknown(String),
    #[error("{0}")]
    Failed(String),
    /// What the caller asked for is invalid (a bad `--set`): exit 2.
    #[error("{0}")]
    Input(String),
}

impl From<crate::engine::EngineError> for ExperimentError {
    fn from(e: crate::engine::EngineError) -> Self {
        ExperimentError::failed(e)
    }
}

impl ExperimentError {
    /// Wraps any error of the library as a failure of the experiment.
    pub fn failed(e: impl std::fmt::Display) -> Self {
        ExperimentError::Failed(e.to_string())
    }
}

/// Every experiment, by name.
pub const NAMES: &[&str] = &[
    "node",
    "bubbles",
    "tracing",
    "self_org",
    "neurobot1",
    "neurobot2",
    "thesis_calibration",
    "calibration",
    "development",
];

/// How an experiment runs over seeds.
#[derive(Clone, Copy, Debug)]
pub struct Spec {
    /// The first seed when `--seed` is not given (its model's seed).
    pub default_seed: u64,
    /// Seeds under `--quick` when `--seeds` is not given.
    pub quick_seeds: usize,
    /// The report keys averaged over seeds (`a.b` reads a nested key).
    pub marks: &'static [&'static str],
    /// What the seed changes (said in the report).
    pub seed_changes: &'static str,
    /// One seed's run.
    pub run: fn(&ExperimentOptions) -> Result<Value, ExperimentError>,
    /// Derives keys from the means after aggregation (e.g. a verdict that
    /// must be taken on the mean, not on the first seed).
    pub finish: Option<fn(&mut Map<String, Value>)>,
}

/// The [`Spec`] of an experiment.
pub fn spec(name: &str) -> Result<Spec, ExperimentError> {
    Ok(match name {
        "node" => Spec {
            default_seed: 1991,
            quick_seeds: 2,
            marks: node::MARKS,
            seed_changes: "the model seed; the node model has no random growth and no noise, so every seed gives the same numbers",
            run: node::run,
            finish: None,
        },
        "bubbles" => Spec {
            default_seed: 1991,
            quick_seeds: 3,
            marks: bubbles::MARKS,
            seed_changes: "the model seed: the growth of every gross-link and the uniform sheet's node noise (the disc's weighted run grows constant weights without random draws and gives the same numbers on every seed; the uniform sheets differ by their noise, the probabilistic twins by their links)",
            run: bubbles::run,
            finish: Some(bubbles::finish),
        },
        "tracing" => Spec {
            default_seed: 1991,
            quick_seeds: 3,
            marks: tracing::MARKS,
            seed_changes: "the model seed; the tracing model grows its links `weighted` with constant weights and has no noise, so every seed gives the same numbers",
            run: tracing::run,
            finish: None,
        },
        "self_org" => Spec {
            default_seed: 1991,
            quick_seeds: 5,
            marks: self_org::MARKS,
            seed_changes: "the model seed: the initial random weights and lateral links, the random starts of training and tests, the shuffling of the control",
            run: self_org::run,
            finish: None,
        },
        "neurobot1" => Spec {
            default_seed: 1991,
            quick_seeds: 3,
            marks: neurobot1::MARKS,
            seed_changes: "the data sample, the map's initialisation and the sample order",
            run: neurobot1::run,
            finish: None,
        },
        "neurobot2" => Spec {
            default_seed: 1991,
            quick_seeds: 3,
            marks: neurobot2::MARKS,
            seed_changes: "the model seed: the growth of every gross-link",
            run: neurobot2::run,
            finish: None,
        },
        "thesis_calibration" => Spec {
            default_seed: 1991,
            quick_seeds: 5,
            marks: thesis_calibration::MARKS,
            seed_changes: "the model seed: the probabilistic growth of the 8x8 set-up and its initial weights",
            run: thesis_calibration::run,
            finish: Some(thesis_calibration::finish),
        },
        "calibration" => Spec {
            default_seed: 1991,
            quick_seeds: 2,
            marks: calibration::MARKS,
            seed_changes: "the model seed: the growth of every gross-link and the noise",
            run: calibration::run,
            finish: None,
        },
        "development" => Spec {
            default_seed: development::DEFAULT_SEED,
            quick_seeds: 2,
            marks: development::MARKS,
            seed_changes: "the model seed: the random growth and initial weights of the retina->map links, the blobs' places",
            run: development::run,
            finish: None,
        },
        other => return Err(ExperimentError::Unknown(other.to_string())),
    })
}

/// The [`Spec`] of an experiment run with `opts`: `--calibration` adds the
/// calibration study's marks (neurobot2 only; the others refuse it).
pub fn spec_for(name: &str, opts: &ExperimentOptions) -> Result<Spec, ExperimentError> {
    let mut s = spec(name)?;
    match (name, opts.calibration) {
        (_, None) => {}
        ("neurobot2", Some(_)) => {
            s.marks = &neurobot2::homeostatic::MARKS;
            s.finish = Some(neurobot2::homeostatic::finish);
        }
        (_, Some(_)) => {
            return Err(ExperimentError::Failed(format!(
                "--calibration: only neurobot2 takes it, not {name}"
            )))
        }
    }
    Ok(s)
}

/// The seeds `run` uses for an experiment: `(first, count)`.
pub fn seeds_of(spec: &Spec, opts: &ExperimentOptions) -> (u64, usize) {
    let first = opts.seed.unwrap_or(spec.default_seed);
    let n = opts.seeds.unwrap_or(if opts.quick {
        spec.quick_seeds
    } else {
        DEFAULT_SEEDS
    });
    (first, n)
}

/// Runs one experiment over its seeds and returns its report (the JSON of
/// `report.json`; see the module documentation).
///
/// With `--set` settings, a run that fails, or an internal check that
/// fails (a panic), is the settings' fault: an [`ExperimentError::Input`]
/// naming them. (Their common faults are caught before any run by
/// [`config::check`]; this covers what only the run finds out.)
pub fn run(name: &str, opts: &ExperimentOptions) -> Result<Value, ExperimentError> {
    if opts.set.is_empty() {
        return run_seeds(name, opts);
    }
    config::check(name, &opts.set)?;
    let settings = config::describe(name, &opts.set).join(" --set ");
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| run_seeds(name, opts)));
    match outcome {
        Ok(Err(ExperimentError::Failed(m))) => Err(ExperimentError::Input(format!(
            "with --set {settings}: {m}"
        ))),
        Ok(other) => other,
        Err(panic) => {
            let what = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "an internal check failed".into());
            Err(ExperimentError::Input(format!(
                "with --set {settings}, the experiment cannot run: {what}"
            )))
        }
    }
}

/// A later seed's scratch folder (named by this process and seed, so only
/// nsp's), removed when the seed ends: returning, failing or unwinding
/// from a panic that [`run`] catches.
struct Scratch(std::path::PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// [`run`] without the settings' guard.
fn run_seeds(name: &str, opts: &ExperimentOptions) -> Result<Value, ExperimentError> {
    let spec = spec_for(name, opts)?;
    let (first, n) = seeds_of(&spec, opts);
    if n == 0 {
        return Err(ExperimentError::Failed(
            "--seeds: must be at least 1".into(),
        ));
    }
    let mut reports = Vec::with_capacity(n);
    for k in 0..n {
        let seed = first.checked_add(k as u64).ok_or_else(|| {
            ExperimentError::Failed(format!("--seed {first} --seeds {n}: seeds past 2^64"))
        })?;
        let mut o = opts.clone();
        o.seed = Some(seed);
        o.seeds = Some(1);
        o.data = Some(opts.out.join(data::seed_folder(seed)));
        if k == 0 {
            reports.push((seed, (spec.run)(&o)?));
        } else {
            // Later seeds draw their figures into a scratch folder.
            let scratch = std::env::temp_dir().join(format!(
                "nsp-experiment-{}-{name}-{seed}",
                std::process::id()
            ));
            let _ = std::fs::remove_dir_all(&scratch);
            std::fs::create_dir_all(&scratch).map_err(ExperimentError::failed)?;
            let _scratch = Scratch(scratch.clone());
            o.out = scratch;
            reports.push((seed, (spec.run)(&o)?));
        }
    }
    let default_n = DEFAULT_SEEDS;
    let note = if n < default_n {
        Some(format!(
            "{n} seed{} ({}), fewer than the {default_n} of a full run",
            if n == 1 { "" } else { "s" },
            if opts.seeds.is_some() {
                "--seeds"
            } else {
                "--quick"
            }
        ))
    } else {
        None
    };
    let mut report = aggregate(reports, spec.marks, spec.seed_changes, note.as_deref());
    if let (false, Value::Object(m)) = (opts.set.is_empty(), &mut report) {
        m.insert("settings".into(), json!(config::describe(name, &opts.set)));
    }
    if let (Some(f), Value::Object(m)) = (spec.finish, &mut report) {
        f(m);
    }
    Ok(report)
}

/// Reads a mark (`a.b` = key `b` of object `a`) from a report.
pub fn mark_value(report: &Value, path: &str) -> Option<f64> {
    let mut v = report;
    for part in path.split('.') {
        // A number indexes a list (`per_calibration.0.working`).
        v = match (v, part.parse::<usize>()) {
            (Value::Array(items), Ok(k)) => items.get(k)?,
            _ => v.get(part)?,
        };
    }
    match v {
        Value::Bool(b) => Some(if *b { 1.0 } else { 0.0 }),
        other => other.as_f64().filter(|x| x.is_finite()),
    }
}

/// The top-level key of a mark: its path with dots as underscores.
pub fn mark_key(path: &str) -> String {
    path.replace('.', "_")
}

/// Mean and sample standard deviation (`n - 1`; 0 for one value).
pub fn mean_sample_sd(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    if v.len() < 2 {
        return (m, 0.0);
    }
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
    (m, var.sqrt())
}

/// A typed report as the JSON of `report.json` (what [`Spec::run`]
/// returns; the marks are then read from it).
pub fn to_report(report: impl Serialize) -> Result<Value, ExperimentError> {
    serde_json::to_value(report).map_err(ExperimentError::failed)
}

/// What `seed_statistics` of a merged report says.
#[derive(Clone, Debug, Serialize)]
pub struct SeedStatistics {
    pub marks: &'static str,
    pub other_keys: String,
    pub seed_changes: String,
}

fn number(x: f64) -> Value {
    serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)
}

/// Merges per-seed reports (see the module documentation): the first
/// seed's report with every mark replaced by its mean, `MARK_sd` beside it,
/// and `per_seed`.
pub fn aggregate(
    reports: Vec<(u64, Value)>,
    marks: &[&str],
    seed_changes: &str,
    note: Option<&str>,
) -> Value {
    let seeds: Vec<u64> = reports.iter().map(|(s, _)| *s).collect();
    let mut per_seed: Vec<Map<String, Value>> = seeds
        .iter()
        .map(|&s| {
            let mut m = Map::new();
            m.insert("seed".into(), json!(s));
            m
        })
        .collect();
    let mut out = match reports.first() {
        Some((_, Value::Object(m))) => m.clone(),
        _ => Map::new(),
    };
    for &path in marks {
        let key = mark_key(path);
        let vals: Vec<Option<f64>> = reports.iter().map(|(_, r)| mark_value(r, path)).collect();
        for (m, v) in per_seed.iter_mut().zip(&vals) {
            m.insert(key.clone(), v.map_or(Value::Null, number));
        }
        let (mean, sd) = if vals.iter().all(Option::is_some) {
            let v: Vec<f64> = vals.iter().flatten().copied().collect();
            let (m, sd) = mean_sample_sd(&v);
            (number(m), number(sd))
        } else {
            (Value::Null, Value::Null)
        };
        out.insert(key.clone(), mean);
        out.insert(format!("{key}_sd"), sd);
    }
    out.insert("seeds".into(), json!(seeds));
    out.insert(
        "per_seed".into(),
        Value::Array(per_seed.into_iter().map(Value::Object).collect()),
    );
    out.insert(
        "marks".into(),
        json!(marks.iter().map(|p| mark_key(p)).collect::<Vec<_>>()),
    );
    let statistics = SeedStatistics {
        marks: "each mark key is the mean over the seeds; KEY_sd is the sample standard deviation (n - 1 in the denominator, 0 for one seed); per_seed holds each seed's values",
        other_keys: format!("every key that is not a mark (and the figures) is from the first seed, {}", seeds.first().copied().unwrap_or(0)),
        seed_changes: seed_changes.to_string(),
    };
    out.insert("seed_statistics".into(), json!(statistics));
    if let Some(n) = note {
        out.insert("seeds_note".into(), json!(n));
    }
    Value::Object(out)
}

/// `x` rounded to `decimals` decimal places (reports show what was
/// resolved, not float noise).
pub(crate) fn round_to(x: f64, decimals: usize) -> f64 {
    // `+ 0.0` turns -0.0 into 0.0.
    format!("{x:.decimals$}").parse().unwrap_or(x) + 0.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aggregate_averages_marks_and_keeps_every_seed() {
        let reports = vec![
            (
                3,
                json!({"a": 1.0, "b": {"c": 2}, "x": "first", "flag": true}),
            ),
            (
                4,
                json!({"a": 3.0, "b": {"c": 4}, "x": "second", "flag": false}),
            ),
        ];
        let r = aggregate(reports, &["a", "b.c", "flag"], "nothing", Some("2 seeds"));
        assert_eq!(r["a"], 2.0);
        assert!((r["a_sd"].as_f64().unwrap() - 2f64.sqrt()).abs() < 1e-12);
        assert_eq!(r["b_c"], 3.0);
        assert_eq!(r["flag"], 0.5);
        assert_eq!(r["x"], "first");
        assert_eq!(r["seeds"], json!([3, 4]));
        assert_eq!(r["per_seed"][1]["seed"], 4);
        assert_eq!(r["per_seed"][1]["b_c"], 4.0);
        assert_eq!(r["seeds_note"], "2 seeds");
    }

    #[test]
    fn a_missing_mark_has_no_mean() {
        let reports = vec![(1, json!({"a": 1.0})), (2, json!({"a": null}))];
        let r = aggregate(reports, &["a"], "", None);
        assert!(r["a"].is_null() && r["a_sd"].is_null());
        assert_eq!(r["per_seed"][0]["a"], 1.0);
        assert!(r["per_seed"][1]["a"].is_null());
        // One seed: no spread.
        let r = aggregate(vec![(1, json!({"a": 5}))], &["a"], "", None);
        assert_eq!(
            (r["a"].as_f64(), r["a_sd"].as_f64()),
            (Some(5.0), Some(0.0))
        );
    }

    #[test]
    fn a_scratch_folder_goes_when_its_seed_panics() {
        let dir = std::env::temp_dir().join(format!("nsp-scratch-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("figure.png"), b"x").unwrap();
        let d = dir.clone();
        let caught = std::panic::catch_unwind(move || {
            let _scratch = Scratch(d);
            panic!("a seed's internal check");
        });
        assert!(caught.is_err());
        assert!(!dir.exists(), "the scratch folder outlived the panic");
    }
}
