//! The sweep spec (docs/sweeps.md): a base model, parameters by JSON path,
//! seeds, cycles and measures. Its keys are fixed (docs/sweeps.md) so that specs
//! can be written against it.

use super::measures::{Reads, Target};
use super::SweepError;
use crate::model::Model;
use crate::state::Stage;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// `grid`: every combination of the parameters' values; `random`:
/// `samples` independent draws.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    Grid,
    Random,
}

/// The values a parameter takes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Values {
    /// Exactly these values (numbers or any JSON the path accepts).
    List(Vec<Value>),
    /// `steps` evenly spaced numbers from `from` to `to`, both included.
    Range { from: f64, to: f64, steps: usize },
    /// A uniform draw from `[lo, hi)` (random mode only).
    Uniform { uniform: [f64; 2] },
}

/// Statistic of a measure over all nodes and all cycles in its window (a
/// stage measure), over a class' weights after the last cycle (a weight
/// measure), or over a joint's angles in the window (`coverage`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stat {
    Mean,
    /// Population standard deviation (NumPy's default, ddof = 0).
    Std,
    Max,
    Min,
    /// The fraction of values strictly above `threshold`.
    FractionAbove,
    /// The fraction of values strictly below `threshold`.
    FractionBelow,
    /// Activity bubbles: the number of 4-connected regions of the area's
    /// sheet above half its maximum, averaged over the window's cycles.
    Bubbles,
    /// The covered fraction of a joint's range: (largest - smallest angle
    /// seen in the window) / (upper - lower limit), at most 1.
    Coverage,
}

impl Stat {
    fn needs_threshold(self) -> bool {
        matches!(self, Stat::FractionAbove | Stat::FractionBelow)
    }
}

/// One measure. Exactly one of `area` (a stage's values over all nodes
/// and all cycles from `from` to the end of the run), `class` (a class'
/// weights, `LINK.CLASS`, after the last cycle) or `joint` (the arm's
/// joint, by index, over the cycles from `from`) says what it reads.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Measure {
    pub name: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub area: Option<String>,
    #[serde(default = "default_stage")]
    pub stage: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub class: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint: Option<usize>,
    pub stat: Stat,
    /// For `fraction_above` and `fraction_below`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub threshold: Option<f64>,
    #[serde(default)]
    pub from: u64,
}

fn default_stage() -> String {
    "output".into()
}

/// A sweep spec as written.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Spec {
    /// A model file or run manifest; `null`: the built-in Neurobot II.
    #[serde(default)]
    pub model: Option<PathBuf>,
    #[serde(default = "default_mode")]
    pub mode: Mode,
    /// Draws in random mode.
    #[serde(default)]
    pub samples: Option<usize>,
    /// Parameter path -> values (serde_json keeps them sorted by path: the
    /// columns and the grid follow that order).
    pub parameters: serde_json::Map<String, Value>,
    /// Model seeds (growth and noise); default: the model's own.
    #[serde(default)]
    pub seeds: Option<Vec<u64>>,
    /// Cycles per run; default: the model's `cycles`.
    #[serde(default)]
    pub cycles: Option<u64>,
    #[serde(default)]
    pub measures: Vec<Measure>,
    /// A record spec (`AREA.STAGE,...` as `nsp run --record`): each run's
    /// recordings under `runs/NNNNNN/record/`. `null`: none.
    #[serde(default)]
    pub record: Option<String>,
}

fn default_mode() -> Mode {
    Mode::Grid
}

/// A spec checked against its base model.
#[derive(Clone, Debug)]
pub struct Checked {
    pub spec: Spec,
    pub base: Model,
    /// Parameter paths and their values, sorted by path.
    pub params: Vec<(String, Values)>,
    pub seeds: Vec<u64>,
    pub cycles: u64,
    /// Measures as written and resolved against the base model.
    pub measures: Vec<(Measure, Target)>,
}

fn bad(path: impl Into<String>, message: impl Into<String>) -> SweepError {
    SweepError::Spec {
        path: path.into(),
        message: message.into(),
    }
}

impl Spec {
    /// Parses spec JSON; a fault names its JSON path.
    pub fn from_json(text: &str) -> Result<Spec, SweepError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        serde_path_to_error::deserialize(de).map_err(|e| {
            let p = e.path().to_string();
            bad(
                if p.is_empty() { ".".into() } else { p },
                e.inner().to_string(),
            )
        })
    }

    /// Reads a spec file; a relative `model` path is taken from the spec's
    /// folder when it names a file there, else from the working directory.
    pub fn read(path: &Path) -> Result<Spec, SweepError> {
        let meta =
            std::fs::metadata(path).map_err(|e| bad(path.display().to_string(), e.to_string()))?;
        if !meta.is_file() {
            return Err(bad(path.display().to_string(), "not a regular file"));
        }
        let text = std::fs::read_to_string(path)
            .map_err(|e| bad(path.display().to_string(), e.to_string()))?;
        let mut spec = Spec::from_json(&text)?;
        if let (Some(m), Some(dir)) = (&spec.model, path.parent()) {
            let beside = dir.join(m);
            if m.is_relative() && beside.is_file() {
                spec.model = Some(beside);
            }
        }
        // Absolute, as shards, merges and Slurm tasks may run elsewhere
        // (their sweep.json keeps this path).
        if let Some(m) = spec.model.as_mut() {
            if let Ok(abs) = std::path::absolute(&*m) {
                *m = abs;
            }
        }
        Ok(spec)
    }

    /// Checks every key against the base model: paths exist, values fit,
    /// measures name areas and stages.
    pub fn check(self) -> Result<Checked, SweepError> {
        let base = Model::load(self.model.as_deref())
            .map_err(|e| bad(format!("model: {}", e.path), e.message))?;
        let mut params = Vec::new();
        for (path, v) in &self.parameters {
            let at = format!("parameters.{path}");
            if path == "seed" {
                // The table's own `seed` column comes from `seeds`.
                return Err(bad(
                    at,
                    "the seed is swept by `seeds` (a list), not as a parameter",
                ));
            }
            let values: Values = serde_json::from_value(v.clone()).map_err(|_| {
                bad(&at, "expected a list of values, {\"from\", \"to\", \"steps\"} or {\"uniform\": [lo, hi]}")
            })?;
            check_values(&at, &values, self.mode)?;
            base.get_path(path)
                .map_err(|e| bad(&at, format!("{}: {}", e.path, e.message)))?;
            params.push((path.clone(), values));
        }
        match (self.mode, self.samples) {
            (Mode::Random, None | Some(0)) => {
                return Err(bad("samples", "random mode needs samples >= 1"))
            }
            (Mode::Grid, Some(_)) => return Err(bad("samples", "samples is for random mode")),
            _ => {}
        }
        let seeds = self.seeds.clone().unwrap_or_else(|| vec![base.seed]);
        if seeds.is_empty() {
            return Err(bad(
                "seeds",
                "an empty list (leave it out for the model's seed)",
            ));
        }
        let mut sorted = seeds.clone();
        sorted.sort_unstable();
        if sorted.windows(2).any(|w| w[0] == w[1]) {
            return Err(bad("seeds", "a seed is listed twice"));
        }
        self.check_run_count(&params, seeds.len())?;
        let cycles = self.cycles.unwrap_or(base.cycles);
        if cycles == 0 {
            return Err(bad("cycles", "must be at least 1"));
        }
        let mut measures = Vec::new();
        for (k, m) in self.measures.iter().enumerate() {
            let at = format!("measures[{k}]");
            if m.name.is_empty()
                || self.parameters.contains_key(&m.name)
                || ["seed", "status", "seconds"].contains(&m.name.as_str())
            {
                return Err(bad(format!("{at}.name"), "a measure needs its own column name (not a parameter, seed, status or seconds)"));
            }
            if self.measures[..k].iter().any(|o| o.name == m.name) {
                return Err(bad(
                    format!("{at}.name"),
                    format!("\"{}\" is used twice", m.name),
                ));
            }
            let target = resolve_measure(&at, m, &base, cycles)?;
            measures.push((m.clone(), target));
        }
        if let Some(r) = &self.record {
            crate::model::parse_record_spec(&base, r, "record")
                .map_err(|e| bad(e.path, e.message))?;
        }
        Ok(Checked {
            params,
            seeds,
            cycles,
            measures,
            base,
            spec: self,
        })
    }
}

/// What measure `m` (at JSON path `at`) reads in a run of `cycles` cycles
/// of `base`.
fn resolve_measure(at: &str, m: &Measure, base: &Model, cycles: u64) -> Result<Target, SweepError> {
    let named = [m.area.is_some(), m.class.is_some(), m.joint.is_some()];
    if named.iter().filter(|&&b| b).count() != 1 {
        return Err(bad(
            at,
            "a measure reads exactly one of area, class or joint",
        ));
    }
    if m.stat.needs_threshold() != m.threshold.is_some() {
        return Err(bad(
            format!("{at}.threshold"),
            "fraction_above and fraction_below need a threshold; other stats take none",
        ));
    }
    if m.threshold.is_some_and(|x| !x.is_finite()) {
        return Err(bad(format!("{at}.threshold"), "must be finite"));
    }
    if m.from >= cycles {
        return Err(bad(
            format!("{at}.from"),
            format!("cycle {} is not before the end ({cycles})", m.from),
        ));
    }
    let wrong_stat = |what: &str| {
        bad(
            format!("{at}.stat"),
            format!("{:?} is not a {what} statistic", m.stat),
        )
    };
    let reads = if let Some(name) = &m.area {
        let area = base.area_index(name).ok_or_else(|| {
            let names: Vec<_> = base.areas.iter().map(|a| a.name.as_str()).collect();
            bad(
                format!("{at}.area"),
                format!("no area named \"{name}\" (areas: {})", names.join(", ")),
            )
        })?;
        let stage: Stage = m
            .stage
            .parse()
            .map_err(|e: String| bad(format!("{at}.stage"), e))?;
        if m.stat == Stat::Coverage {
            return Err(wrong_stat("stage"));
        }
        let a = &base.areas[area];
        Reads::Stage {
            area,
            stage,
            width: a.width(),
            height: a.height(),
        }
    } else if let Some(name) = &m.class {
        if matches!(m.stat, Stat::Coverage | Stat::Bubbles) {
            return Err(wrong_stat("weight"));
        }
        if m.from != 0 {
            return Err(bad(
                format!("{at}.from"),
                "a weight measure reads the weights after the last cycle; it takes no from",
            ));
        }
        let class = base.class_index(name).ok_or_else(|| {
            bad(
                format!("{at}.class"),
                format!(
                    "no class named \"{name}\" (LINK.CLASS, e.g. {})",
                    base.class_names().join(", ")
                ),
            )
        })?;
        Reads::Weights {
            class,
            last: cycles - 1,
        }
    } else {
        let joint = m.joint.expect("one of the three is named");
        if m.stat != Stat::Coverage {
            return Err(wrong_stat("joint (only coverage is)"));
        }
        let joints = base.world.arm.as_ref().map_or(0, |arm| arm.joints());
        if joint >= joints {
            return Err(bad(
                format!("{at}.joint"),
                format!("the model's arm has {joints} joints"),
            ));
        }
        Reads::Joint { joint }
    };
    Ok(Target {
        reads,
        from: m.from,
        stat: m.stat,
        threshold: m.threshold,
    })
}

/// The most runs (points times seeds) one sweep may have: a sweep's
/// points, its table and its `runs/` folders are built whole, so a spec
/// asking for more (a typo'd `steps`, a grid of many parameters) is
/// refused before anything is allocated or written.
pub const MAX_RUNS: usize = 1_000_000;

impl Spec {
    /// Refuses a sweep of more than [`MAX_RUNS`] runs, naming the key that
    /// takes it there.
    fn check_run_count(&self, params: &[(String, Values)], seeds: usize) -> Result<(), SweepError> {
        let too_many = |at: String, runs: Option<usize>| {
            let runs = runs.map_or("more than 2^64".to_string(), |n| n.to_string());
            bad(
                at,
                format!("{runs} runs, more than the {MAX_RUNS} a sweep may have"),
            )
        };
        if seeds > MAX_RUNS {
            return Err(too_many("seeds".into(), Some(seeds)));
        }
        // A range's steps are capped in either mode: the grid lists its
        // values, and a draw's index goes up to it.
        for (path, v) in params {
            if let Values::Range { steps, .. } = v {
                if *steps > MAX_RUNS {
                    let at = format!("parameters.{path}.steps");
                    return Err(bad(
                        at,
                        format!("{steps} steps, more than the {MAX_RUNS} a sweep may have"),
                    ));
                }
            }
        }
        let mut runs = Some(seeds);
        if let (Mode::Random, Some(samples)) = (self.mode, self.samples) {
            runs = runs.and_then(|r| r.checked_mul(samples));
            if runs.is_none_or(|r| r > MAX_RUNS) {
                return Err(too_many("samples".into(), runs));
            }
            return Ok(());
        }
        for (path, v) in params {
            let count = match v {
                Values::List(items) => items.len(),
                Values::Range { steps, .. } => *steps,
                Values::Uniform { .. } => 1,
            };
            runs = runs.and_then(|r| r.checked_mul(count));
            if runs.is_none_or(|r| r > MAX_RUNS) {
                let key = match v {
                    Values::Range { .. } => format!("parameters.{path}.steps"),
                    _ => format!("parameters.{path}"),
                };
                return Err(too_many(key, runs));
            }
        }
        Ok(())
    }
}

fn check_values(at: &str, v: &Values, mode: Mode) -> Result<(), SweepError> {
    match v {
        Values::List(items) if items.is_empty() => Err(bad(at, "an empty list")),
        Values::List(items) => {
            for (i, a) in items.iter().enumerate() {
                if items[..i].contains(a) {
                    return Err(bad(at, format!("{a} is listed twice")));
                }
            }
            Ok(())
        }
        Values::Range { from, to, steps } => {
            // `(to - from) * (steps - 1)` finite: no step's value overflows
            // (they are `from + (to - from) * i / (steps - 1)`).
            if *steps == 0
                || !((to - from) * steps.saturating_sub(1).max(1) as f64).is_finite()
                || (*steps == 1 && from != to)
                || (*steps > 1 && from == to)
            {
                Err(bad(at, "a range needs finite from and to and steps >= 1 (steps 1 only when from == to)"))
            } else {
                Ok(())
            }
        }
        Values::Uniform { uniform: [lo, hi] } => {
            if mode != Mode::Random {
                Err(bad(at, "uniform draws are for random mode"))
            } else if !((hi - lo).is_finite() && lo < hi) {
                // `hi - lo` finite: the draw scales by it.
                Err(bad(
                    at,
                    "uniform needs finite lo < hi, less than 1.7e308 apart",
                ))
            } else {
                Ok(())
            }
        }
    }
}
