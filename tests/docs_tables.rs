//! The parameter tables of docs/equations.md against the code: every
//! default a table states is the value `Model::resolved()` writes for a
//! model that leaves the key out, and the neuron table lists every neuron
//! parameter the model has. So the docs cannot drift from the defaults.

use nsp::model::Model;
use serde_json::Value;

const EQUATIONS: &str = include_str!("../docs/equations.md");

/// A model that leaves every optional key out, except what makes the
/// tables' sections apply: a plain area `w` fed by a plain class, and a
/// homeostatic area `v` with one subnode and a class that feeds it.
const MINIMAL: &str = r#"{
  "areas": [
    {"name": "inp", "size": [2, 2], "kind": "input"},
    {"name": "w", "size": [2, 2]},
    {"name": "v", "size": [2, 2],
     "calibration": {"mode": "homeostatic"},
     "subnodes": [{"name": "distal"}]}
  ],
  "links": [
    {"name": "ff", "from": "inp", "to": "v", "connectivity": {"type": "one_to_one"},
     "classes": [{"name": "c", "subnode": "distal"}]},
    {"name": "plain", "from": "inp", "to": "w", "connectivity": {"type": "one_to_one"},
     "classes": [{"name": "c"}]}
  ]
}"#;

/// The rows of the first table after `heading`: (key, default cell), the
/// key's backticks removed; `default_col` is the column's header name.
fn table(doc: &str, heading: &str) -> Vec<(String, String)> {
    let start = doc
        .find(heading)
        .unwrap_or_else(|| panic!("no heading {heading:?}"));
    let lines: Vec<&str> = doc[start..]
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        .collect();
    let cells = |l: &str| -> Vec<String> {
        l.trim_matches('|')
            .split('|')
            .map(|c| c.trim().to_string())
            .collect()
    };
    let header = cells(lines[0]);
    let key = header
        .iter()
        .position(|h| h == "key")
        .expect("a key column");
    let default = header
        .iter()
        .position(|h| h == "default")
        .expect("a default column");
    lines[2..]
        .iter()
        .map(|l| {
            let c = cells(l);
            (c[key].trim_matches('`').to_string(), c[default].clone())
        })
        .collect()
}

/// A default cell as JSON: the cell (backticks removed), or its first word
/// (`null (= theta_D)`); `None` for a cell that states no value
/// (`required`).
fn default_value(cell: &str) -> Option<Value> {
    let cell = cell.trim_matches('`');
    serde_json::from_str(cell)
        .ok()
        .or_else(|| serde_json::from_str(cell.split_whitespace().next()?).ok())
        .or_else(|| {
            // A bare word such as `cortical` or `net_input`.
            (!cell.is_empty() && cell.chars().all(|c| c.is_ascii_lowercase() || c == '_'))
                .then(|| Value::String(cell.to_string()))
                .filter(|_| cell != "required")
        })
}

/// `obj` at a dotted key (`noise.mean`).
fn at<'a>(obj: &'a Value, key: &str) -> Option<&'a Value> {
    key.split('.').try_fold(obj, |v, k| v.get(k))
}

/// Numbers compare as f32 (the model stores f32); an object in the docs
/// states some of the code's keys (`{"start": 0, "every": 10}`, the rest
/// at their own defaults); everything else exactly.
fn same(doc: &Value, code: &Value) -> bool {
    match (doc, code) {
        (Value::Object(d), Value::Object(c)) => d
            .iter()
            .all(|(k, v)| c.get(k).is_some_and(|cv| same(v, cv))),
        _ => match (doc.as_f64(), code.as_f64()) {
            (Some(a), Some(b)) => a as f32 == b as f32,
            _ => doc == code,
        },
    }
}

/// Where a table's keys are looked up: keys starting with `prefix` (then
/// removed; `""` takes any key) in `resolved`, which is the resolved model
/// at `source` (a JSON pointer into [`MINIMAL`]; `None` for objects not
/// taken from it).
struct Scope<'a> {
    prefix: &'a str,
    resolved: &'a Value,
    source: Option<&'a str>,
}

/// Compares a table's defaults with the code's: a key the resolved model
/// states must hold the docs' default; a key it leaves out (a default it
/// does not write, such as a delay of 0) must change nothing when the
/// model states it with the docs' default. Returns the rows checked and
/// the mismatches.
fn compare(rows: &[(String, String)], scopes: &[Scope]) -> (usize, Vec<String>) {
    let mut checked = 0;
    let mut bad = Vec::new();
    for (key, cell) in rows {
        let Some(want) = default_value(cell) else {
            continue;
        };
        let Some(scope) = scopes.iter().find(|s| key.starts_with(s.prefix)) else {
            bad.push(format!("{key}: no scope for it"));
            continue;
        };
        let rel = &key[scope.prefix.len()..];
        match (at(scope.resolved, rel), scope.source) {
            (Some(got), _) if same(&want, got) => checked += 1,
            (None, Some(source)) if stating_it_changes_nothing(source, rel, &want) => checked += 1,
            (got, _) => bad.push(format!("{key}: docs say {want}, the code {got:?}")),
        }
    }
    (checked, bad)
}

/// Whether [`MINIMAL`] with `key` set to `value` at `source` resolves to
/// the same model as without it.
fn stating_it_changes_nothing(source: &str, key: &str, value: &Value) -> bool {
    let mut v: Value = serde_json::from_str(MINIMAL).unwrap();
    let mut obj = v.pointer_mut(source).expect("the source exists");
    let (path, last) = key
        .rsplit_once('.')
        .map_or((None, key), |(p, l)| (Some(p), l));
    for k in path.into_iter().flat_map(|p| p.split('.')) {
        obj = obj
            .as_object_mut()
            .unwrap()
            .entry(k)
            .or_insert_with(|| serde_json::json!({}));
    }
    obj.as_object_mut()
        .unwrap()
        .insert(last.to_string(), value.clone());
    match Model::from_value(v) {
        Ok(m) => serde_json::to_value(m.resolved()).unwrap() == resolved(),
        Err(_) => false,
    }
}

/// A scope for every key of `obj`, with no source.
fn whole(obj: &Value) -> Scope<'_> {
    Scope {
        prefix: "",
        resolved: obj,
        source: None,
    }
}

fn resolved() -> Value {
    let m = Model::from_json(MINIMAL).expect("the minimal model loads");
    serde_json::to_value(m.resolved()).unwrap()
}

/// The homeostatic area's calibration keys as the model holds them
/// (`resolved()` leaves them out while they are at their defaults, so
/// that models without self-calibration keep their manifests).
fn homeostasis() -> Value {
    let m = Model::from_json(MINIMAL).expect("the minimal model loads");
    let c = &m.areas[2].calibration;
    serde_json::json!({"calibration": {
        "target": c.target,
        "rate": c.rate,
        "max_error": c.max_error,
        "schedule": c.schedule,
    }})
}

#[test]
fn the_neuron_table_states_every_default_and_every_parameter() {
    let r = resolved();
    let rows = table(EQUATIONS, "## Neuron parameters");
    // The table gives g_ref's thesis default, `null` (= theta_D); the
    // resolved model writes the number that means.
    let mut defaults = r["neuron"].clone();
    assert!(same(
        &defaults["refractory_gain"],
        &defaults["depression_threshold"]
    ));
    defaults["refractory_gain"] = Value::Null;
    let (checked, bad) = compare(&rows, &[whole(&defaults)]);
    assert!(bad.is_empty(), "{bad:#?}");
    assert_eq!(checked, rows.len(), "every row states its default");
    let missing = unlisted(&rows, &defaults);
    assert!(
        missing.is_empty(),
        "no row in the neuron table for {missing:?}"
    );
    assert_eq!(
        leaf_keys(&defaults).len(),
        rows.len(),
        "a row without a parameter"
    );
}

/// The dotted keys of an object's leaves, one level of nesting deep
/// (`noise.mean`).
fn leaf_keys(obj: &Value) -> Vec<String> {
    let mut keys = Vec::new();
    for (k, v) in obj.as_object().expect("an object") {
        match v.as_object() {
            Some(inner) => keys.extend(inner.keys().map(|i| format!("{k}.{i}"))),
            None => keys.push(k.clone()),
        }
    }
    keys
}

/// The leaves of `obj` that have no row in the table.
fn unlisted(rows: &[(String, String)], obj: &Value) -> Vec<String> {
    leaf_keys(obj)
        .into_iter()
        .filter(|k| !rows.iter().any(|(key, _)| key == k))
        .collect()
}

#[test]
fn the_area_subnode_delay_and_homeostasis_tables_match_the_resolved_model() {
    let r = resolved();
    let plain = &r["areas"][1];
    let h = homeostasis();
    let sub = &r["areas"][2]["subnodes"][0];
    let class = &r["links"][1]["classes"][0];
    let scope = |prefix, resolved, source| Scope {
        prefix,
        resolved,
        source: Some(source),
    };
    let cases: [(&str, Vec<Scope>); 4] = [
        ("## Areas (`areas[i]`)", vec![scope("", plain, "/areas/1")]),
        (
            "## 10. Subnodes",
            vec![
                scope("areas[i].", plain, "/areas/1"),
                scope("subnodes[m].", sub, "/areas/2/subnodes/0"),
                scope("classes[k].", class, "/links/1/classes/0"),
            ],
        ),
        (
            "## 11. Transmission delays",
            vec![scope("classes[k].", class, "/links/1/classes/0")],
        ),
        ("## 14. Calibration mode `homeostatic`", vec![whole(&h)]),
    ];
    for (heading, scopes) in cases {
        let rows = table(EQUATIONS, heading);
        let (checked, bad) = compare(&rows, &scopes);
        assert!(bad.is_empty(), "{heading}: {bad:#?}");
        assert!(checked > 0, "{heading}: no default checked");
    }
}

#[test]
fn a_wrong_default_or_a_missing_row_in_the_docs_is_caught() {
    let r = resolved();
    let wrong = EQUATIONS.replacen(
        "| output sigmoid threshold (thesis, confirmed by Appendix C) | 0.3 |",
        "| output sigmoid threshold (thesis, confirmed by Appendix C) | 0.35 |",
        1,
    );
    assert_ne!(wrong, EQUATIONS, "the row to falsify exists");
    let mut defaults = r["neuron"].clone();
    defaults["refractory_gain"] = Value::Null;
    let (_, bad) = compare(&table(&wrong, "## Neuron parameters"), &[whole(&defaults)]);
    assert_eq!(bad.len(), 1, "{bad:?}");
    assert!(bad[0].starts_with("theta_output"), "{bad:?}");
    // A row dropped: the parameter is reported as unlisted.
    let rows = table(EQUATIONS, "## Neuron parameters");
    let fewer: Vec<_> = rows.iter().filter(|(k, _)| k != "decay").cloned().collect();
    assert_eq!(unlisted(&fewer, &r["neuron"]), vec!["decay".to_string()]);
    // The homeostatic rate: a wrong value in the docs is a mismatch too.
    let wrong = EQUATIONS.replacen(
        "| 0.1 | 1 |\n| `calibration.max_error`",
        "| 0.2 | 1 |\n| `calibration.max_error`",
        1,
    );
    assert_ne!(wrong, EQUATIONS);
    let (_, bad) = compare(
        &table(&wrong, "## 14. Calibration mode `homeostatic`"),
        &[whole(&homeostasis())],
    );
    assert_eq!(bad.len(), 1, "{bad:?}");
    // A default the resolved model does not write (a delay of 0): a wrong
    // one in the docs changes the model when stated, so it is caught.
    let wrong = EQUATIONS.replacen(
        "| transmission delay, 0..=1024 | 0 |",
        "| transmission delay, 0..=1024 | 3 |",
        1,
    );
    assert_ne!(wrong, EQUATIONS);
    let class = &r["links"][1]["classes"][0];
    let scopes = [Scope {
        prefix: "classes[k].",
        resolved: class,
        source: Some("/links/1/classes/0"),
    }];
    let (checked, bad) = compare(&table(&wrong, "## 11. Transmission delays"), &scopes);
    assert_eq!((checked, bad.len()), (0, 1), "{bad:?}");
}

/// The first column of the stage table in docs/equations.md, backticks
/// removed.
fn stage_rows(doc: &str) -> Vec<String> {
    let start = doc.find("| stage ").expect("the stage table");
    doc[start..]
        .lines()
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| {
            l.trim_matches('|')
                .split('|')
                .next()
                .unwrap_or("")
                .trim()
                .trim_matches('`')
                .to_string()
        })
        .collect()
}

#[test]
fn the_stage_table_lists_every_stage_in_order() {
    let names: Vec<String> = nsp::Stage::ALL
        .iter()
        .map(|s| s.name().to_string())
        .collect();
    assert_eq!(stage_rows(EQUATIONS), names);
    // A row dropped or two swapped is caught.
    let swapped = EQUATIONS.replacen("| `depression` |", "| `depressionX` |", 1);
    assert_ne!(stage_rows(&swapped), names);
}
