//! `--set`: an experiment run on its configuration with values replaced
//! by path, so that it can be re-run on other sizes and parameters
//! without editing and rebuilding its files in `assets/experiments/`.
//!
//! A setting is `[FILE:]PATH=VALUE`. `FILE` names one of the experiment's
//! files by its stem (`bubbles_uniform` for
//! `assets/experiments/bubbles_uniform.json`); without it, the
//! experiment's first file. `PATH` walks the file's JSON as model paths do
//! (`model.areas.visual.size`, `model.areas[1].size`: a list element by
//! index or by its `name`). `VALUE` is JSON (`[20, 20]`, `0.3`, `true`);
//! anything that is not JSON is taken as a string. Every setting is
//! checked before the experiment runs: the path must exist (or be a new
//! last key of an object) and the file must still be a valid configuration,
//! or the error names the JSON path.

use super::{ExperimentError, ExperimentOptions};
use serde_json::Value;

/// One of an experiment's configuration files.
pub struct Document {
    /// The file's stem in `assets/experiments/`.
    pub name: &'static str,
    pub json: &'static str,
    /// Whether a (changed) file is still a valid configuration; the error
    /// names the JSON path.
    check: fn(&Value) -> Result<(), String>,
    /// Places the experiment sets itself (a `*` segment: any element), so
    /// a setting there, or above or below one, would have no effect.
    fixed: &'static [&'static str],
    /// Keys the experiment never reads (a file's `cycles`, where the
    /// protocol decides how long it runs): a setting there or below is
    /// refused; one above (a whole model replaced) has its other effects
    /// and is taken.
    unused: &'static [&'static str],
}

/// Whether one resolved path lies on the other (equal, above or below),
/// a `*` matching any segment.
fn overlaps(a: &[String], b: &[String]) -> bool {
    a.iter().zip(b).all(|(x, y)| x == y || x == "*" || y == "*")
}

/// The configuration as its type; the error names the JSON path.
fn typed<T: serde::de::DeserializeOwned>(v: &Value) -> Result<T, String> {
    serde_path_to_error::deserialize::<_, T>(v.clone())
        .map_err(|e| format!("{}: {}", e.path(), e.inner()))
}

/// A valid model that fits this host's memory (the same guard as `nsp
/// run`'s, so a setting of a huge size is exit 2, not an out-of-memory
/// kill).
fn model(v: &Value) -> Result<crate::model::Model, String> {
    let m = crate::model::Model::from_value(v.clone()).map_err(|e| e.to_string())?;
    crate::resources::check_fits(&m, None).map_err(|e| e.to_string())?;
    Ok(m)
}

/// [`model`], as a [`Document`]'s check.
fn valid_model(v: &Value) -> Result<(), String> {
    model(v).map(|_| ())
}

/// A model held at `key` of a configuration (its errors' paths start
/// with the key).
fn model_at(v: &Value, key: &str) -> Result<(), String> {
    valid_model(v.get(key).unwrap_or(&Value::Null)).map_err(|e| format!("{key}.{e}"))
}

/// The self_org file's keys the experiment never reads (its protocol
/// decides how long it runs): refused as settings and in failure cases.
const SELF_ORG_UNUSED: &[&str] = &["model.cycles"];

fn self_org_config(v: &Value) -> Result<(), String> {
    let c: super::self_org::Config = typed(v)?;
    c.protocol.check()?;
    model_at(v, "model")?;
    // Each failure case is the configuration with its own changes, run on
    // --seed: the changed configuration must be valid too, and its changes
    // may not set what a setting may not.
    for (i, f) in c.failures.iter().enumerate() {
        let at = |key: &str| format!("failures[{i}].set.{key}");
        for key in f.set.keys() {
            if key.rsplit('/').next() == Some("seed") {
                return Err(format!("{}: the seed is --seed's", at(key)));
            }
            let dotted = key.replace('/', ".");
            let at_or_below = |u: &&&str| dotted == **u || dotted.starts_with(&format!("{u}."));
            if let Some(u) = SELF_ORG_UNUSED.iter().find(at_or_below) {
                return Err(format!(
                    "{}: self_org does not read {u}, so this setting would have no effect",
                    at(key)
                ));
            }
        }
        let changed = super::self_org::with_changes(&c, &f.set)
            .map_err(|e| format!("failures[{i}].set: {e}"))?;
        changed
            .protocol
            .check()
            .map_err(|e| format!("failures[{i}].set: {e}"))?;
        let value = serde_json::to_value(&changed).map_err(|e| e.to_string())?;
        model_at(&value, "model").map_err(|e| format!("failures[{i}].set: {e}"))?;
    }
    Ok(())
}

fn uniform_config(v: &Value) -> Result<(), String> {
    let c: super::bubbles::uniform::Config = typed(v)?;
    c.protocol.check()?;
    model_at(v, "model")?;
    model_at(v, "kohonen")?;
    // The sheet and its probabilistic twin grown, and their kernels
    // predicted, as the run will (a few milliseconds).
    super::bubbles::uniform::predict(&c, 1).map_err(|e| format!("model: {e}"))?;
    super::bubbles::uniform::predict_twin(&c, 1)
        .map(|_| ())
        .map_err(|e| match e.to_string() {
            // A link's fault already names its place in probabilistic_links.
            m if m.starts_with("probabilistic_links[") => m,
            m => format!("probabilistic_links: {m}"),
        })
}

/// The drifting disc's model: it tracks the sheet from cycle
/// [`super::bubbles::SETTLE`] / 2 on and draws its frames from `SETTLE`
/// on, so it must run at least `SETTLE` cycles (0 left it no sample).
fn bubbles_model(v: &Value) -> Result<(), String> {
    let m = model(v)?;
    let least = super::bubbles::SETTLE;
    if m.cycles < least {
        return Err(format!(
            "cycles: the drifting disc runs at least {least} cycles (it tracks the sheet after it settles), got {}",
            m.cycles
        ));
    }
    Ok(())
}

/// The tracing model: a valid model whose probes can pair each retinal
/// cell with its visual node (the two sheets alike in size).
fn tracing_model(v: &Value) -> Result<(), String> {
    let m = model(v)?;
    let size = |name: &str| {
        m.area_index(name)
            .map(|i| (m.areas[i].width(), m.areas[i].height()))
            .ok_or_else(|| format!("areas: the tracing model needs an area {name}"))
    };
    let least = super::tracing::least_cycles();
    if m.cycles < least {
        return Err(format!(
            "cycles: tracing's full run draws Figure 41's frames up to cycle {}, so it runs at least {least} cycles (--quick runs its own {}), got {}",
            least - 1,
            super::tracing::QUICK_CYCLES,
            m.cycles
        ));
    }
    let (r, vis) = (size("retina")?, size("visual")?);
    size("drive")?;
    if r != vis {
        return Err(format!(
            "areas: the retina ({}x{}) and the visual area ({}x{}) must be alike in size: each probe pairs a retinal cell with its visual node",
            r.0, r.1, vis.0, vis.1
        ));
    }
    Ok(())
}

/// The files an experiment's settings may change (none: it takes no
/// `--set`).
pub fn documents(experiment: &str) -> &'static [Document] {
    use super::{bubbles, node, self_org, thesis_calibration, tracing};
    match experiment {
        "node" => &[Document {
            name: "node",
            json: node::MODEL_JSON,
            check: valid_model,
            fixed: &[],
            unused: &["cycles"],
        }],
        "bubbles" => &[
            Document {
                name: "bubbles",
                json: bubbles::MODEL_JSON,
                check: bubbles_model,
                fixed: &[],
                unused: &[],
            },
            Document {
                name: "bubbles_uniform",
                json: bubbles::uniform::CONFIG_JSON,
                check: uniform_config,
                fixed: &[],
                unused: &["model.cycles", "kohonen.cycles"],
            },
        ],
        "tracing" => &[Document {
            name: "tracing",
            json: tracing::MODEL_JSON,
            check: tracing_model,
            fixed: &[
                "areas.visual.neuron.decay",
                "links.r2vc.classes.*.priority",
                "links.vc2vc",
            ],
            unused: &[],
        }],
        "self_org" => &[Document {
            name: "self_org",
            json: self_org::CONFIG_JSON,
            check: self_org_config,
            fixed: &[],
            unused: SELF_ORG_UNUSED,
        }],
        "neurobot2" => &[Document {
            name: "neurobot2",
            json: crate::model::NEUROBOT2_JSON,
            check: valid_model,
            fixed: &[],
            unused: &["cycles"],
        }],
        "thesis_calibration" => &[Document {
            name: "thesis_calibration",
            json: thesis_calibration::MODEL_JSON,
            check: valid_model,
            fixed: &[],
            unused: &["cycles"],
        }],
        _ => &[],
    }
}

/// One `--set`.
#[derive(Clone, Debug, PartialEq)]
pub struct Setting {
    /// The file's stem; `None`: the experiment's first file.
    pub document: Option<String>,
    pub path: String,
    pub value: Value,
}

impl Setting {
    /// Reads `[FILE:]PATH=VALUE` (see the module documentation).
    pub fn parse(text: &str) -> Result<Setting, String> {
        let (target, value) = text
            .split_once('=')
            .ok_or_else(|| format!("--set {text}: expected [FILE:]PATH=VALUE"))?;
        let (document, path) = match target.split_once(':') {
            Some((d, p)) => (Some(d.trim().to_string()), p.trim()),
            None => (None, target.trim()),
        };
        if path.is_empty() {
            return Err(format!("--set {text}: the path is empty"));
        }
        let value = value.trim();
        let value =
            serde_json::from_str(value).unwrap_or_else(|_| Value::String(value.to_string()));
        Ok(Setting {
            document,
            path: path.to_string(),
            value,
        })
    }

    /// Whether the path's last segment is `seed` (however it is
    /// spelled: `model.seed`, `model[seed]`, `seed.`).
    fn is_seed(&self) -> bool {
        crate::model::path_segments(&self.path)
            .last()
            .map(String::as_str)
            == Some("seed")
    }
}

fn input(e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::Input(e.to_string())
}

/// The file `name` of `opts`'s experiment with its settings applied.
fn apply(experiment: &str, doc: &Document, sets: &[Setting]) -> Result<Value, ExperimentError> {
    let mut v: Value = serde_json::from_str(doc.json).map_err(ExperimentError::failed)?;
    let first = documents(experiment).first().map(|d| d.name);
    for s in sets {
        let target = s.document.as_deref().or(first);
        if target != Some(doc.name) {
            continue;
        }
        let at = format!("--set {}:{}", doc.name, s.path);
        crate::model::set_json_path(&mut v, &s.path, s.value.clone())
            .map_err(|e| input(format!("{at}: {e}")))?;
    }
    Ok(v)
}

/// The settings as report.json's `settings` lists them,
/// `FILE:PATH=VALUE` with the file named.
pub fn describe(experiment: &str, sets: &[Setting]) -> Vec<String> {
    let first = documents(experiment).first().map_or("", |d| d.name);
    sets.iter()
        .map(|s| {
            let doc = s.document.as_deref().unwrap_or(first);
            format!("{doc}:{}={}", s.path, s.value)
        })
        .collect()
}

/// Checks `sets` for `experiment` before anything runs (see the module
/// documentation).
pub fn check(experiment: &str, sets: &[Setting]) -> Result<(), ExperimentError> {
    if sets.is_empty() {
        return Ok(());
    }
    let docs = documents(experiment);
    if docs.is_empty() {
        let takers: Vec<&str> = super::NAMES
            .iter()
            .copied()
            .filter(|n| !documents(n).is_empty())
            .collect();
        return Err(input(format!(
            "--set: experiment {experiment} takes no settings ({} do)",
            takers.join(", ")
        )));
    }
    let names: Vec<&str> = docs.iter().map(|d| d.name).collect();
    for s in sets {
        if let Some(d) = &s.document {
            if !names.contains(&d.as_str()) {
                return Err(input(format!(
                    "--set {d}:{}: {experiment} has no file {d} (its files: {})",
                    s.path,
                    names.join(", ")
                )));
            }
        }
        if s.is_seed() {
            return Err(input(format!(
                "--set {}: the seed is --seed's (and --seeds')",
                s.path
            )));
        }
    }
    let first = docs[0].name;
    for doc in docs {
        let original: Value = serde_json::from_str(doc.json).map_err(ExperimentError::failed)?;
        for s in sets
            .iter()
            .filter(|s| s.document.as_deref().unwrap_or(first) == doc.name)
        {
            let at = crate::model::resolved_segments(&original, &s.path);
            if let Some(u) = doc.unused.iter().find(|u| {
                let u = crate::model::resolved_segments(&original, u);
                at.len() >= u.len() && overlaps(&at, &u)
            }) {
                return Err(input(format!(
                    "--set {}:{}: {experiment} does not read {u}, so this setting would have no effect",
                    doc.name, s.path
                )));
            }
            if let Some(f) = doc
                .fixed
                .iter()
                .find(|f| overlaps(&at, &crate::model::resolved_segments(&original, f)))
            {
                return Err(input(format!(
                    "--set {}:{}: {experiment} sets {f} itself, so this setting would have no effect",
                    doc.name, s.path
                )));
            }
        }
        let v = apply(experiment, doc, sets)?;
        (doc.check)(&v).map_err(|e| input(format!("--set, file {}: {e}", doc.name)))?;
    }
    Ok(())
}

/// The configuration file `name` as the experiment of `opts` runs it: its
/// embedded JSON with `opts.set` applied.
pub fn load(
    opts: &ExperimentOptions,
    experiment: &str,
    name: &str,
) -> Result<Value, ExperimentError> {
    let doc = documents(experiment)
        .iter()
        .find(|d| d.name == name)
        .ok_or_else(|| ExperimentError::Failed(format!("{experiment} has no file {name}")))?;
    apply(experiment, doc, &opts.set)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn set(text: &str) -> Setting {
        Setting::parse(text).unwrap()
    }

    /// A file's unused `cycles` is refused where it is set, and a whole
    /// model replaced around it is taken (its other keys have effect).
    #[test]
    fn unused_cycles_refused_at_the_key_not_above() {
        let err = check("self_org", &[set("model.cycles=50")]).unwrap_err();
        assert!(
            err.to_string().contains("does not read model.cycles"),
            "{err}"
        );
        let whole: Value = serde_json::from_str(super::super::self_org::CONFIG_JSON).unwrap();
        let model = serde_json::to_string(&whole["model"]).unwrap();
        check("self_org", &[set(&format!("model={model}"))]).unwrap();
        let err = check("bubbles", &[set("bubbles_uniform:kohonen.cycles=9")]).unwrap_err();
        assert!(err.to_string().contains("kohonen.cycles"), "{err}");
        // The drifting disc's file reads its cycles: taken, if it runs
        // long enough to settle.
        check("bubbles", &[set("cycles=300")]).unwrap();
        let err = check("bubbles", &[set("cycles=0")]).unwrap_err();
        assert!(err.to_string().contains("at least 100"), "{err}");
        check("thesis_calibration", &[set("cycles=1")]).unwrap_err();
        // Tracing reads its cycles too: taken, if they cover its figure.
        let least = super::super::tracing::least_cycles();
        check("tracing", &[set(&format!("cycles={least}"))]).unwrap();
        for short in [0, least - 1] {
            let err = check("tracing", &[set(&format!("cycles={short}"))]).unwrap_err();
            assert!(err.to_string().contains("Figure 41"), "{err}");
        }
    }

    /// A fault in the probabilistic twin's links names the file's own
    /// path, not the index the twin model gives that link.
    #[test]
    fn twin_faults_name_probabilistic_links() {
        for i in 0..2 {
            let text = format!("bubbles_uniform:probabilistic_links[{i}].classes[0].priority=-1");
            let err = check("bubbles", &[set(&text)]).unwrap_err().to_string();
            assert!(
                err.contains(&format!("probabilistic_links[{i}].classes[0].priority")),
                "{err}"
            );
        }
    }

    /// A failure case's changes are checked as a setting is: no seed, no
    /// unused cycles, and a valid configuration after them.
    #[test]
    fn failure_cases_changes_are_checked() {
        for (text, needle) in [
            ("failures[0].set.model/seed=7", "--seed"),
            (
                "failures.strong_lateral.set.model/cycles=50",
                "model.cycles",
            ),
            ("failures[0].set.model/nowhere=7", "failures[0].set"),
            ("failures[1].set.protocol/epoch_sets=0", "failures[1].set"),
        ] {
            let err = check("self_org", &[set(text)]).unwrap_err().to_string();
            assert!(err.contains(needle), "{text}: {err}");
        }
        check(
            "self_org",
            &[set("failures[0].set.model/links/1/classes/0/priority=16")],
        )
        .unwrap();
    }
}
