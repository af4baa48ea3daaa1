//! Hostile model files: a deterministic fuzz test that mutates valid models
//! (wrong types, missing and extra keys, huge / negative / zero / fractional
//! numbers, deep nesting, empty strings, unknown enum values, duplicate
//! names, invalid UTF-8, truncation, byte flips) and checks that every case
//! either parses to a valid model or is rejected with a `ModelError` that
//! names a JSON path, and that nothing panics: not parsing, not validation,
//! not growth, not the first cycles of a simulation. A smaller sample goes
//! through the real binary (`nsp run`, `nsp inspect`): exit 2, one `error: `
//! line naming the path, no panic, no output directory.
//!
//! The seed models are the cargo-fuzz seeds (`tests/fuzz/seeds/`). The
//! library cases are proptest cases: a tape of choices drives the
//! mutators, so a failing case is shrunk to a small mutation before it is
//! reported. Everything is seeded: a failure names its case number and
//! writes the offending input under `target/tmp/hostile-failures/` for
//! replay. `NSP_HOSTILE_CASES=N` runs N library cases instead of the
//! default; `NSP_KEEP_SCRATCH=1` keeps the binary sample's files.

mod common;

use assert_cmd::Command;
use common::cli::scratch;
use nsp::model::{Model, ModelError, NEUROBOT2_JSON};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

// ------------------------------------------------------------ seed models

/// The seed models: every `.json` in the cargo-fuzz seed folder
/// (`tests/fuzz/seeds/`, the one copy, which `cargo fuzz` also starts
/// from), by file stem, in name order. Between them they cover every
/// connectivity type, both growth modes and borders, learning, the world's
/// arm, eye, objects and oscillators, recording and drawing.
fn seeds() -> Vec<(String, String)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz/seeds");
    let mut out: Vec<(String, String)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .map(|p| {
            let name = p.file_stem().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read_to_string(&p).unwrap())
        })
        .collect();
    out.sort();
    out
}

// ------------------------------------------------------------- mutations

/// One step into a JSON document.
#[derive(Clone, Debug)]
enum Seg {
    Key(String),
    Idx(usize),
}

fn all_paths(v: &Value, here: &mut Vec<Seg>, out: &mut Vec<Vec<Seg>>) {
    out.push(here.clone());
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                here.push(Seg::Key(k.clone()));
                all_paths(x, here, out);
                here.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                here.push(Seg::Idx(i));
                all_paths(x, here, out);
                here.pop();
            }
        }
        _ => {}
    }
}

fn node_mut<'a>(v: &'a mut Value, path: &[Seg]) -> Option<&'a mut Value> {
    let mut cur = v;
    for s in path {
        cur = match (s, cur) {
            (Seg::Key(k), Value::Object(m)) => m.get_mut(k)?,
            (Seg::Idx(i), Value::Array(a)) => a.get_mut(*i)?,
            _ => return None,
        };
    }
    Some(cur)
}

fn pick<'a, T>(rng: &mut impl Rng, items: &'a [T]) -> &'a T {
    &items[rng.random_range(0..items.len())]
}

/// Text spliced into the serialised document in place of a placeholder
/// string: things a `Value` cannot hold (deep nesting, `NaN`, `1e400`).
struct Raw(Vec<String>);

impl Raw {
    fn placeholder(&mut self, text: String) -> Value {
        self.0.push(text);
        Value::String(format!("\u{1}RAW{}\u{1}", self.0.len() - 1))
    }

    fn splice(&self, mut text: String) -> String {
        for (i, raw) in self.0.iter().enumerate() {
            let quoted = format!("\"\\u0001RAW{i}\\u0001\"");
            text = text.replacen(&quoted, raw, 1);
        }
        text
    }
}

fn misspell(rng: &mut impl Rng, word: &str) -> String {
    let mut c: Vec<char> = word.chars().collect();
    if c.is_empty() {
        return "x".into();
    }
    match rng.random_range(0..7) {
        0 if c.len() > 1 => {
            let i = rng.random_range(0..c.len() - 1);
            c.swap(i, i + 1);
        }
        1 => {
            c.remove(rng.random_range(0..c.len()));
        }
        2 => {
            let i = rng.random_range(0..c.len());
            c.insert(i, c[i]);
        }
        3 => return word.to_uppercase(),
        4 => return format!("{word}s"),
        5 => return format!(" {word}"),
        _ => {
            let i = rng.random_range(0..c.len());
            c[i] = (b'a' + rng.random_range(0..26u8)) as char;
        }
    }
    c.into_iter().collect()
}

const ODD_KEYS: &[&str] = &[
    "",
    " ",
    "a.b",
    "x[0]",
    "\n",
    "line\nbreak",
    "\u{0}",
    "é",
    "名前",
    "$ref",
    "__proto__",
    "areas",
    "type",
    "name",
    "NAME",
    "Size",
    "sizes",
    "colour",
    "sigma ",
    "1",
];

const ODD_STRINGS: &[&str] = &[
    "",
    " ",
    "\n",
    "\t",
    "\u{0}",
    "a\u{0}b",
    "UPPER",
    "Input",
    "gaussain",
    "inptu",
    "excitatory ",
    "exc",
    "all",
    "all,all",
    ",",
    ".",
    "visual.",
    ".output",
    "visual.outptu",
    "retina.net_input",
    "nonexistent",
    "-",
    "a-b",
    "ünïcödé",
    "名前",
    "\u{202e}",
    "\u{feff}",
    "4",
    "1e3",
    "null",
    "true",
    "x.y.z",
    "retina,visual,motor,sender,oscillator",
];

const ENUM_KEYS: &[&str] = &[
    "kind", "type", "border", "sign", "mode", "axis", "growth", "shape", "colormap", "stage",
    "spec",
];

fn odd_number(rng: &mut impl Rng, raw: &mut Raw, old: Option<f64>) -> Value {
    let v = match rng.random_range(0..43) {
        0 => Value::from(0),
        1 => serde_json::json!(-0.0),
        2 => Value::from(-1),
        3 => serde_json::json!(-1e10),
        4 => serde_json::json!(1e10),
        5 => serde_json::json!(1e20),
        6 => serde_json::json!(3.4e38),
        7 => serde_json::json!(3.5e38),
        8 => serde_json::json!(1e39),
        9 => serde_json::json!(1e308),
        10 => Value::from(4294967295u64),
        11 => Value::from(4294967296u64),
        12 => Value::from(65536),
        13 => Value::from(65537),
        14 => Value::from(u64::MAX),
        15 => Value::from(i64::MIN),
        16 => serde_json::json!(0.5),
        17 => serde_json::json!(2.7),
        18 => serde_json::json!(1e-45),
        19 => serde_json::json!(-1e-30),
        20 => serde_json::json!(1e5),
        21 => Value::from(1),
        22 => Value::from(2),
        23 => Value::from(1000000),
        24 => Value::from(100000),
        25 => serde_json::json!(-0.5),
        26 => serde_json::json!(1.0000001),
        27 => serde_json::json!(0.9999999),
        28 => Value::from(64),
        29 => Value::from(65),
        // Around f32::MAX: the first two round to it, the last to infinity.
        30 => serde_json::json!(3.4028235e38),
        31 => serde_json::json!(-3.40282346e38),
        32 => serde_json::json!(3.4028236e38),
        33..=36 => {
            let text = *pick(
                rng,
                &[
                    "1e400",
                    "-1e400",
                    "NaN",
                    "Infinity",
                    "-Infinity",
                    "18446744073709551616",
                    "-9223372036854775809",
                    "1e-400",
                    "00",
                    "-0",
                    "1.",
                    ".5",
                    "+1",
                    "0x10",
                    "1e",
                    "123456789012345678901234567890",
                    "1E+2",
                    "-",
                    "--1",
                ],
            );
            raw.placeholder(text.to_string())
        }
        _ => {
            let o = old.unwrap_or(1.0);
            let f = *pick(rng, &[-1.0, 0.0, 0.5, 2.0, 10.0, 1e3, 1e6, -1e6, 1.5]);
            serde_json::Number::from_f64(o * f)
                .map(Value::Number)
                .unwrap_or(Value::Null)
        }
    };
    v
}

fn deep(rng: &mut impl Rng, raw: &mut Raw) -> Value {
    let depth = *pick(rng, &[64, 126, 127, 128, 129, 200, 1000, 10_000, 100_000]);
    let text = match rng.random_range(0..4) {
        0 => format!("{}{}", "[".repeat(depth), "]".repeat(depth)),
        1 => format!("{}1{}", "[".repeat(depth), "]".repeat(depth)),
        2 => format!("{}{}{}", "{\"a\":".repeat(depth), "0", "}".repeat(depth)),
        // Unclosed: never ends.
        _ => "[{\"a\":".repeat(depth / 2),
    };
    raw.placeholder(text)
}

fn wrong_type(rng: &mut impl Rng) -> Value {
    pick(
        rng,
        &[
            Value::Null,
            Value::Bool(true),
            Value::Bool(false),
            Value::from(0),
            Value::from(-1),
            serde_json::json!(1.5),
            Value::from("x"),
            Value::from(""),
            serde_json::json!([]),
            serde_json::json!({}),
            serde_json::json!([1, 2]),
            serde_json::json!([1, 2, 3]),
            serde_json::json!({"a": 1}),
            serde_json::json!([[]]),
            serde_json::json!([null]),
        ],
    )
    .clone()
}

/// Enum-valued keys and their valid values.
const ENUM_VALUES: &[(&str, &[&str])] = &[
    ("kind", &["input", "cortical", "sender"]),
    ("border", &["mirror", "wrap", "clip"]),
    ("sign", &["excitatory", "inhibitory"]),
    ("mode", &["fan_in", "manual"]),
    ("axis", &["x", "y"]),
    ("growth", &["probabilistic", "weighted"]),
    ("shape", &["disc", "rect", "square", "circle"]),
    ("colormap", &["grey", "viridis"]),
    (
        "stage",
        &[
            "net_input",
            "inhibition",
            "activation",
            "output",
            "depression",
            "average",
            "refractory",
        ],
    ),
    (
        "type",
        &[
            "gaussian",
            "inhibitory_gaussian",
            "lateral_inhibition",
            "lateral_inhibition_rings",
            "one_to_one",
            "full",
            "segmented",
        ],
    ),
];

/// A plausible edit that often keeps the model valid, so that growth and
/// the engine see many different valid models: numbers nudged (integers stay
/// integers), enum values swapped for other valid ones, optional keys
/// dropped.
fn tweak_value(rng: &mut impl Rng, doc: &mut Value, paths: &[Vec<Seg>]) {
    // Now and then an area becomes huge but valid (up to the 2^27-node
    // limit), for the resource guard and the growth limits.
    let sizes: Vec<&Vec<Seg>> = paths
        .iter()
        .filter(|p| p.len() == 3 && matches!(&p[2], Seg::Key(k) if k == "size"))
        .collect();
    if !sizes.is_empty() && rng.random_bool(0.06) {
        let path = (*pick(rng, &sizes)).clone();
        let big = *pick(
            rng,
            &[
                [65536, 1],
                [65536, 2048],
                [1, 65536],
                [4096, 4096],
                [11585, 11585],
                [300, 300],
            ],
        );
        if let Some(node) = node_mut(doc, &path) {
            *node = serde_json::json!(big);
        }
        return;
    }
    let path = pick(rng, paths).clone();
    let key = match path.last() {
        Some(Seg::Key(k)) => k.clone(),
        _ => String::new(),
    };
    let Some(node) = node_mut(doc, &path) else {
        return;
    };
    match node {
        Value::Number(n) => {
            *node = if let Some(u) = n.as_u64() {
                let v = match rng.random_range(0..6) {
                    0 => u.saturating_sub(1),
                    1 => u.saturating_add(1),
                    2 => u.saturating_mul(2),
                    3 => u / 2,
                    4 => rng.random_range(0..4),
                    _ => rng.random_range(1..24),
                };
                Value::from(v)
            } else {
                let f = n.as_f64().unwrap_or(0.0);
                let v = match rng.random_range(0..5) {
                    0 => f * rng.random_range(0.0..2.0),
                    1 => f + rng.random_range(-1.0..1.0),
                    2 => -f,
                    3 => rng.random_range(0.0..1.0),
                    _ => rng.random_range(-10.0..10.0),
                };
                serde_json::json!(v)
            };
        }
        Value::String(_) => {
            if let Some((_, values)) = ENUM_VALUES.iter().find(|(k, _)| *k == key) {
                *node = Value::from(*pick(rng, values));
            }
        }
        Value::Bool(b) => *b = !*b,
        Value::Object(m) if !m.is_empty() => {
            let k = m.keys().nth(rng.random_range(0..m.len())).unwrap().clone();
            m.remove(&k);
        }
        _ => {}
    }
}

/// Applies one random structural mutation to `doc`.
fn mutate_value(rng: &mut impl Rng, doc: &mut Value, raw: &mut Raw) {
    let mut paths = Vec::new();
    all_paths(doc, &mut Vec::new(), &mut paths);
    if rng.random_bool(0.35) {
        tweak_value(rng, doc, &paths);
        return;
    }
    let path = pick(rng, &paths).clone();
    // Names present in the document, for duplicate and cross-reference faults.
    let names: Vec<String> = paths
        .iter()
        .filter(|p| matches!(p.last(), Some(Seg::Key(k)) if k == "name" || k == "from" || k == "to" || k == "area"))
        .filter_map(|p| node_mut(doc, p).and_then(|v| v.as_str().map(String::from)))
        .collect();
    let op = rng.random_range(0..100);
    if op >= 93 {
        if op <= 96 {
            // Swap in another node (plausible type confusion).
            let other = pick(rng, &paths).clone();
            let copy = node_mut(doc, &other).cloned();
            if let (Some(copy), Some(node)) = (copy, node_mut(doc, &path)) {
                *node = copy;
            }
        } else {
            // Replace the whole document.
            let whole = doc.clone();
            *doc = pick(
                rng,
                &[
                    Value::Null,
                    serde_json::json!([]),
                    serde_json::json!({}),
                    Value::from(1),
                    Value::from("model"),
                    serde_json::json!([whole.clone()]),
                    serde_json::json!({ "model": whole }),
                ],
            )
            .clone();
        }
        return;
    }
    let Some(node) = node_mut(doc, &path) else {
        return;
    };
    match op {
        // Wrong type anywhere.
        0..=11 => *node = wrong_type(rng),
        // Missing key.
        12..=23 => {
            if let Some(m) = node.as_object_mut() {
                if !m.is_empty() {
                    let k = m.keys().nth(rng.random_range(0..m.len())).unwrap().clone();
                    m.remove(&k);
                }
            } else {
                *node = wrong_type(rng);
            }
        }
        // Extra or misspelt key, or a renamed one.
        24..=33 => {
            if let Some(m) = node.as_object_mut() {
                let existing: Vec<String> = m.keys().cloned().collect();
                let key = if existing.is_empty() || rng.random_bool(0.3) {
                    pick(rng, ODD_KEYS).to_string()
                } else {
                    let k = pick(rng, &existing).clone();
                    misspell(rng, &k)
                };
                let value = if rng.random_bool(0.5) && !existing.is_empty() {
                    m[pick(rng, &existing)].clone()
                } else {
                    wrong_type(rng)
                };
                if rng.random_bool(0.4) && !existing.is_empty() {
                    let old = pick(rng, &existing).clone();
                    let v = m.remove(&old).unwrap();
                    m.insert(misspell(rng, &old), v);
                } else {
                    m.insert(key, value);
                }
            } else {
                *node = wrong_type(rng);
            }
        }
        // Odd numbers, preferably where a number was.
        34..=53 => {
            let old = node.as_f64();
            *node = odd_number(rng, raw, old);
        }
        // Odd strings, names of other things, misspelt enum values.
        54..=65 => {
            *node = match (node.as_str(), rng.random_range(0..3)) {
                (Some(s), 0) => Value::from(misspell(rng, s)),
                (_, 1) if !names.is_empty() => Value::from(pick(rng, &names).clone()),
                (_, 2) if rng.random_bool(0.1) => Value::from("a".repeat(100_000)),
                _ => Value::from(*pick(rng, ODD_STRINGS)),
            };
        }
        // Unknown enum values where enums live.
        66..=71 => {
            if let Some(m) = node.as_object_mut() {
                let k = *pick(rng, ENUM_KEYS);
                let v = match m.get(k).and_then(Value::as_str) {
                    Some(s) => misspell(rng, s),
                    None => pick(rng, ODD_STRINGS).to_string(),
                };
                m.insert(k.to_string(), Value::from(v));
            } else {
                *node = Value::from(*pick(rng, ODD_STRINGS));
            }
        }
        // Arrays: empty, shortened, duplicated elements (duplicate names),
        // reversed, blown up.
        72..=83 => {
            if let Some(a) = node.as_array_mut() {
                match rng.random_range(0..6) {
                    0 => a.clear(),
                    1 if !a.is_empty() => {
                        a.remove(rng.random_range(0..a.len()));
                    }
                    2 | 3 if !a.is_empty() => {
                        let x = a[rng.random_range(0..a.len())].clone();
                        a.insert(rng.random_range(0..=a.len()), x);
                    }
                    4 => a.reverse(),
                    _ if !a.is_empty() => {
                        let x = a[0].clone();
                        let n = *pick(rng, &[10, 100, 2000]);
                        a.extend(std::iter::repeat_n(x, n));
                    }
                    _ => a.push(Value::Null),
                }
            } else if let Some(m) = node.as_object_mut() {
                if let Some(Value::String(s)) = m.get("name") {
                    let s = s.clone();
                    m.insert("name".into(), Value::from(misspell(rng, &s)));
                }
            } else {
                *node = serde_json::json!([]);
            }
        }
        // Duplicate names.
        84..=88 => {
            if !names.is_empty() {
                *node = Value::from(pick(rng, &names).clone());
            }
        }
        // Deep nesting.
        89..=92 => *node = deep(rng, raw),
        _ => unreachable!(),
    }
}

const BAD_UTF8: &[&[u8]] = &[
    &[0xff],
    &[0xfe, 0xff],
    &[0xc3],
    &[0xc0, 0x80],
    &[0xe2, 0x82],
    &[0xed, 0xa0, 0x80],
    &[0xf4, 0x90, 0x80, 0x80],
    &[0xf8, 0x88, 0x80, 0x80, 0x80],
    &[0x80],
    &[0xef, 0xbb, 0xbf],
    &[0x00],
    &[0xc3, 0xa9],
];

/// Applies one random byte-level mutation.
fn mutate_bytes(rng: &mut impl Rng, b: &mut Vec<u8>) {
    let n = b.len();
    match rng.random_range(0..10) {
        // Truncated at a random offset.
        0..=2 => b.truncate(rng.random_range(0..=n)),
        // Bit flips.
        3 if n > 0 => {
            for _ in 0..rng.random_range(1..=8) {
                let i = rng.random_range(0..n);
                b[i] ^= 1 << rng.random_range(0..8);
            }
        }
        // Random bytes.
        4 if n > 0 => {
            for _ in 0..rng.random_range(1..=4) {
                let i = rng.random_range(0..n);
                b[i] = rng.random();
            }
        }
        // Invalid (or surprising) UTF-8 spliced in.
        5 | 6 => {
            let i = rng.random_range(0..=n);
            let seq = pick(rng, BAD_UTF8);
            b.splice(i..i, seq.iter().copied());
        }
        // A range deleted or duplicated.
        7 if n > 1 => {
            let i = rng.random_range(0..n);
            let j = (i + rng.random_range(1..=64)).min(n);
            if rng.random_bool(0.5) {
                b.drain(i..j);
            } else {
                let copy: Vec<u8> = b[i..j].to_vec();
                b.splice(j..j, copy);
            }
        }
        // Structural characters where they do not belong.
        8 => {
            let i = rng.random_range(0..=n);
            let c = *pick(rng, b"{}[],:\"\\ ");
            b.insert(i, c);
        }
        // Duplicate a key's line (JSON with duplicate keys).
        _ => {
            if let Some(i) = (0..n).rev().take(n).find(|&i| b[i] == b',') {
                let k = rng.random_range(0..=i);
                let start = b[..k]
                    .iter()
                    .rposition(|&c| c == b'\n')
                    .map_or(0, |p| p + 1);
                let end = b[k..]
                    .iter()
                    .position(|&c| c == b'\n')
                    .map_or(n, |p| k + p + 1);
                let copy: Vec<u8> = b[start..end].to_vec();
                b.splice(start..start, copy);
            }
        }
    }
}

/// One hostile case: a seed model mutated by value and / or byte mutations.
fn make_case(rng: &mut impl Rng, seeds: &[(String, String)]) -> (String, Vec<u8>) {
    let (name, text) = pick(rng, seeds);
    let mode = rng.random_range(0..100);
    let mut how = name.clone();
    let mut bytes = if mode < 70 {
        let mut doc: Value = serde_json::from_str(text).unwrap();
        let mut raw = Raw(Vec::new());
        let n = *pick(rng, &[1, 1, 1, 2, 2, 3, 5]);
        for _ in 0..n {
            mutate_value(rng, &mut doc, &mut raw);
        }
        how.push_str(&format!(" +{n} value"));
        let text = if rng.random_bool(0.5) {
            serde_json::to_string_pretty(&doc).unwrap()
        } else {
            serde_json::to_string(&doc).unwrap()
        };
        raw.splice(text).into_bytes()
    } else {
        text.as_bytes().to_vec()
    };
    if mode >= 55 {
        let n = *pick(rng, &[1, 1, 1, 2, 3]);
        for _ in 0..n {
            mutate_bytes(rng, &mut bytes);
        }
        how.push_str(&format!(" +{n} byte"));
    }
    (how, bytes)
}

// ---------------------------------------------------------------- oracle

/// What the library made of a case.
enum Verdict {
    Valid(Box<Model>),
    Invalid(ModelError),
}

/// Parses like `Model::load` does: text through `from_json`, anything that
/// is not UTF-8 through a file and `Model::load`.
fn parse(bytes: &[u8], scratch: &Path) -> Verdict {
    let r = match std::str::from_utf8(bytes) {
        Ok(text) => Model::from_json(text),
        Err(_) => {
            std::fs::write(scratch, bytes).unwrap();
            Model::load(Some(scratch))
        }
    };
    match r {
        Ok(m) => Verdict::Valid(Box::new(m)),
        Err(e) => Verdict::Invalid(e),
    }
}

/// A rough count of what growing and simulating the model costs (nodes plus
/// candidates examined), to keep the run fast.
fn cost(m: &Model) -> f64 {
    let nodes: f64 = m.areas.iter().map(|a| a.nodes() as f64).sum();
    let mut c = nodes;
    for l in &m.links {
        let (Some(f), Some(t)) = (m.area_index(&l.from), m.area_index(&l.to)) else {
            continue;
        };
        let (from, to) = (&m.areas[f], &m.areas[t]);
        use nsp::model::Connectivity as C;
        let per_row = match &l.connectivity {
            C::Gaussian { range, .. }
            | C::InhibitoryGaussian { range, .. }
            | C::LateralInhibition { range, .. }
            | C::LateralInhibitionRings { range, .. } => (2.0 * *range as f64 + 2.0).powi(2),
            C::OneToOne { .. } => 1.0,
            C::Full { .. } | C::Segmented { .. } => from.nodes() as f64,
        };
        c += to.nodes() as f64 * per_row;
    }
    let eye = m
        .world
        .eye
        .as_ref()
        .map_or(0.0, |e| (e.supersample.max(1) as f64).powi(2) * 256.0);
    c + eye + 50.0 * (m.world.objects.len() + m.world.oscillators.len()) as f64
}

const SMALL: f64 = 2_000_000.0;

/// A JSON path as the error names it: `(file)` for an unreadable file, `.`
/// for the root, else `key`, `key.key`, `key[0]`... whose first key is one
/// of the document's (or of the model's) top-level keys.
fn names_a_path(e: &ModelError, bytes: &[u8]) -> bool {
    let p = e.path.as_str();
    if p.is_empty() || e.message.trim().is_empty() {
        return false;
    }
    if p == "(file)" || p == "." {
        return true;
    }
    let first = p.split(['.', '[']).next().unwrap_or("");
    const TOP: &[&str] = &[
        "name", "seed", "cycles", "neuron", "areas", "links", "world", "record", "draw",
    ];
    if TOP.contains(&first) || p.starts_with('[') {
        return true;
    }
    // An unknown top-level key names itself.
    let text = String::from_utf8_lossy(bytes);
    matches!(serde_json::from_str::<Value>(&text), Ok(Value::Object(m)) if m.keys().any(|k| p.starts_with(k.as_str())))
        || text.contains(&format!("\"{first}"))
        || {
            // The key as the file spells it (escaped).
            let quoted = serde_json::to_string(first).unwrap_or_default();
            text.contains(quoted.trim_end_matches('"'))
        }
}

/// Inputs that once broke a guarantee.
const REGRESSIONS: &[&[u8]] = &[
    // Duplicate empty key at the top level: an empty path (tests/fuzz).
    br#"{"": 1, "": 2}"#,
    br#"{"areas": [{"name": "x", "size": [1, 1]}], "": 0, "": 0}"#,
    // Rounds to f32::MAX: the resolved model did not re-parse.
    br#"{"areas": [{"name": "x", "size": [1, 1]}], "neuron": {"theta_output": 3.4028235e38}}"#,
    // A newline and a NUL in keys and names: a multi-line error.
    b"{\"areas\": [{\"name\": \"x\", \"size\": [1, 1], \"line\\nbreak\": 1}]}",
    b"{\"areas\": [{\"name\": \"a\\u0000b\", \"size\": [1, 1]}]}",
    // Truncated, empty, a BOM, a lone invalid byte.
    br#"{"areas": [{"name": "x", "si"#,
    b"",
    b"\xef\xbb\xbf{}",
    b"\xff",
];

#[derive(Default, Debug)]
struct Tally {
    cases: usize,
    valid: usize,
    invalid_file: usize,
    invalid_root: usize,
    invalid_path: usize,
    grown: usize,
    growth_refused: usize,
    simulated: usize,
    skipped_large: usize,
    non_utf8: usize,
    bad_error: Vec<(usize, String)>,
    panics: Vec<(usize, String, String)>,
}

fn failures_dir() -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join("hostile-failures");
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "(non-string panic)".into())
}

/// Grows a small valid model and runs a few CPU cycles; panics propagate.
fn grow_and_step(m: &Model, t: &mut Tally) {
    match nsp::growth::grow(m) {
        Ok(net) => {
            t.grown += 1;
            let (engine, _) =
                nsp::engine::select(nsp::engine::Backend::Cpu, net).expect("cpu engine");
            let mut sim = nsp::simulation::Simulation::new(m, engine);
            for _ in 0..3 {
                if sim.step().is_err() {
                    break;
                }
            }
            t.simulated += 1;
        }
        Err(_) => t.growth_refused += 1,
    }
}

fn check_case(i: usize, how: &str, bytes: &[u8], scratch: &Path, t: &mut Tally) {
    t.cases += 1;
    if std::str::from_utf8(bytes).is_err() {
        t.non_utf8 += 1;
    }
    let r = catch_unwind(AssertUnwindSafe(|| parse(bytes, scratch)));
    let verdict = match r {
        Ok(v) => v,
        Err(p) => {
            let file = failures_dir().join(format!("lib-case-{i}.json"));
            std::fs::write(&file, bytes).unwrap();
            t.panics.push((
                i,
                format!("{how} (parse)"),
                format!("{} -> {}", panic_text(&*p), file.display()),
            ));
            return;
        }
    };
    match verdict {
        Verdict::Invalid(e) => {
            if std::env::var("NSP_HOSTILE_SHOW").is_ok() {
                eprintln!(
                    "case {i} ({how}): {}",
                    e.to_string().chars().take(300).collect::<String>()
                );
            }
            if !names_a_path(&e, bytes) {
                let file = failures_dir().join(format!("lib-case-{i}.json"));
                std::fs::write(&file, bytes).unwrap();
                t.bad_error
                    .push((i, format!("{how}: {e:?} -> {}", file.display())));
            }
            match e.path.as_str() {
                "(file)" => t.invalid_file += 1,
                "." => t.invalid_root += 1,
                _ => t.invalid_path += 1,
            }
        }
        Verdict::Valid(m) => {
            t.valid += 1;
            // The resolved model (what manifest.json holds) parses back.
            let resolved = serde_json::to_string(&m.resolved()).unwrap();
            if let Err(e) = Model::from_json(&resolved) {
                let file = failures_dir().join(format!("lib-case-{i}.json"));
                std::fs::write(&file, bytes).unwrap();
                t.bad_error.push((
                    i,
                    format!(
                        "{how}: the resolved model does not re-parse: {e} -> {}",
                        file.display()
                    ),
                ));
            }
            // The resource guard's estimate copes with any valid model.
            match catch_unwind(AssertUnwindSafe(|| {
                nsp::resources::check_fits(&m, Some(1e9))
            })) {
                Ok(Err(e)) if e.path.is_empty() || e.message.is_empty() => t
                    .bad_error
                    .push((i, format!("{how}: resource guard: {e:?}"))),
                Ok(_) => {}
                Err(p) => {
                    let file = failures_dir().join(format!("lib-case-{i}.json"));
                    std::fs::write(&file, bytes).unwrap();
                    t.panics.push((
                        i,
                        format!("{how} (resource estimate)"),
                        format!("{} -> {}", panic_text(&*p), file.display()),
                    ));
                }
            }
            if cost(&m) > SMALL {
                t.skipped_large += 1;
                return;
            }
            let mut sub = Tally::default();
            let r = catch_unwind(AssertUnwindSafe(|| grow_and_step(&m, &mut sub)));
            t.grown += sub.grown;
            t.growth_refused += sub.growth_refused;
            t.simulated += sub.simulated;
            if let Err(p) = r {
                let file = failures_dir().join(format!("lib-case-{i}.json"));
                std::fs::write(&file, bytes).unwrap();
                t.panics.push((
                    i,
                    format!("{how} (growth/sim)"),
                    format!("{} -> {}", panic_text(&*p), file.display()),
                ));
            }
        }
    }
}

/// Choices read by the mutators in place of a random stream. proptest
/// draws the words; on a failure it shrinks them (fewer words, smaller
/// values), and since a smaller word picks an earlier option (the first
/// seed, one mutation, the first kind of fault), the case it reports is a
/// small one. Past the end the tape reads zeros.
#[derive(Debug)]
struct Tape {
    words: Vec<u64>,
    at: usize,
}

impl rand::RngCore for Tape {
    fn next_u64(&mut self) -> u64 {
        let w = self.words.get(self.at).copied().unwrap_or(0);
        self.at += 1;
        w
    }
    fn next_u32(&mut self) -> u32 {
        // The high half: halving a word while shrinking reaches 0 there first.
        (self.next_u64() >> 32) as u32
    }
    fn fill_bytes(&mut self, dst: &mut [u8]) {
        for chunk in dst.chunks_mut(8) {
            let w = self.next_u64().to_be_bytes();
            chunk.copy_from_slice(&w[..chunk.len()]);
        }
    }
}

/// The counts of `b` added to `a` (the failures are reported by proptest).
fn add_counts(a: &mut Tally, b: &Tally) {
    a.cases += b.cases;
    a.valid += b.valid;
    a.invalid_file += b.invalid_file;
    a.invalid_root += b.invalid_root;
    a.invalid_path += b.invalid_path;
    a.grown += b.grown;
    a.growth_refused += b.growth_refused;
    a.simulated += b.simulated;
    a.skipped_large += b.skipped_large;
    a.non_utf8 += b.non_utf8;
}

#[test]
fn the_seed_models_are_valid_and_grow() {
    let seeds = seeds();
    assert!(seeds.len() >= 5, "{} seeds", seeds.len());
    for (name, text) in &seeds {
        let m = Model::from_json(text).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(cost(&m) < SMALL, "{name} is small");
        nsp::growth::grow(&m).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    // The Neurobot II seed is the built-in default model.
    let nb2 = &seeds.iter().find(|(n, _)| n == "neurobot2").unwrap().1;
    assert_eq!(
        serde_json::to_value(Model::from_json(nb2).unwrap().resolved()).unwrap(),
        serde_json::to_value(Model::from_json(NEUROBOT2_JSON).unwrap().resolved()).unwrap()
    );
}

/// The regressions, then proptest's cases: tapes of choices that mutate a
/// seed model (see [`make_case`]); a case that panics or is refused without
/// a JSON path fails and is shrunk. Deterministic (a fixed ChaCha stream);
/// `NSP_HOSTILE_CASES=N` runs N cases instead of the default.
#[test]
fn ten_thousand_mutated_models_never_panic_and_always_name_a_path() {
    use proptest::collection::vec;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};
    let cases: usize = std::env::var("NSP_HOSTILE_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(10_000);
    let seeds = seeds();
    let dir = scratch("hostile-lib");
    let scratch_file = dir.join("case.json");
    let mut t = Tally::default();
    let start = std::time::Instant::now();
    // Inputs that once broke a guarantee (found by this test or by
    // tests/fuzz), then the random cases.
    for (i, bytes) in REGRESSIONS.iter().enumerate() {
        check_case(i, "regression", bytes, &scratch_file, &mut t);
    }
    let config = Config {
        cases: cases as u32,
        failure_persistence: None,
        max_shrink_iters: 4096,
        ..Config::default()
    };
    let rng = TestRng::deterministic_rng(RngAlgorithm::ChaCha);
    let mut runner = TestRunner::new_with_rng(config, rng);
    let counted = std::cell::RefCell::new(Tally::default());
    let n = std::cell::Cell::new(REGRESSIONS.len());
    let result = runner.run(&vec(any::<u64>(), 0..256), |words| {
        let mut tape = Tape { words, at: 0 };
        let (how, bytes) = make_case(&mut tape, &seeds);
        let mut one = Tally::default();
        check_case(n.get(), &how, &bytes, &scratch_file, &mut one);
        n.set(n.get() + 1);
        add_counts(&mut counted.borrow_mut(), &one);
        if one.panics.is_empty() && one.bad_error.is_empty() {
            return Ok(());
        }
        let text: String = String::from_utf8_lossy(&bytes).chars().take(2000).collect();
        Err(TestCaseError::fail(format!(
            "{how}: panics {:?}, errors without a JSON path or resolved models that do not re-parse {:?}\ninput: {text:?}",
            one.panics, one.bad_error
        )))
    });
    add_counts(&mut t, &counted.borrow());
    eprintln!(
        "hostile (library): {} cases in {:.1} s: {} valid ({} grown, {} refused by growth, {} simulated, {} too large to grow here), \
         rejected {} at (file), {} at the root, {} at a deeper path; {} not UTF-8; {} panics, {} errors without a path",
        t.cases,
        start.elapsed().as_secs_f64(),
        t.valid,
        t.grown,
        t.growth_refused,
        t.simulated,
        t.skipped_large,
        t.invalid_file,
        t.invalid_root,
        t.invalid_path,
        t.non_utf8,
        t.panics.len(),
        t.bad_error.len()
    );
    if let Err(e) = result {
        panic!("shrunk to the smallest failing case: {e}");
    }
    assert!(t.cases >= 10_000 || cases < 10_000);
    assert!(
        t.valid > 0 && t.grown > 0,
        "the mutations keep some models valid: {t:?}"
    );
    assert!(
        t.panics.is_empty() && t.bad_error.is_empty(),
        "panics: {:#?}\nerrors without a JSON path, or resolved models that do not re-parse: {:#?}",
        &t.panics[..t.panics.len().min(20)],
        &t.bad_error[..t.bad_error.len().min(20)]
    );
}

/// The fuzzer's machinery catches a wrong oracle and shrinks: with the
/// deliberately wrong property "every mutated model is valid", proptest
/// fails, and the case it reports is smaller than the first one that
/// failed and still fails.
#[test]
fn a_wrong_property_fails_and_is_shrunk() {
    use proptest::collection::vec;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, RngAlgorithm, TestError, TestRng, TestRunner};
    let seeds = seeds();
    let config = Config {
        cases: 200,
        failure_persistence: None,
        ..Config::default()
    };
    let mut runner =
        TestRunner::new_with_rng(config, TestRng::deterministic_rng(RngAlgorithm::ChaCha));
    let valid = |words: &[u64]| {
        let mut tape = Tape {
            words: words.to_vec(),
            at: 0,
        };
        let (_, bytes) = make_case(&mut tape, &seeds);
        std::str::from_utf8(&bytes).is_ok_and(|t| Model::from_json(t).is_ok())
    };
    let first_failure = std::cell::RefCell::new(None::<Vec<u64>>);
    let result = runner.run(&vec(any::<u64>(), 0..256), |words| {
        if valid(&words) {
            return Ok(());
        }
        first_failure.borrow_mut().get_or_insert(words.clone());
        Err(TestCaseError::fail("a mutated model was refused"))
    });
    let Err(TestError::Fail(_, minimal)) = result else {
        panic!("the wrong property was not caught: {result:?}");
    };
    let first = first_failure.borrow().clone().expect("a failing case");
    let sum = |w: &[u64]| w.iter().map(|&x| x as u128).sum::<u128>();
    assert!(!valid(&minimal), "the shrunk case no longer fails");
    assert!(
        minimal.len() < first.len() || sum(&minimal) < sum(&first),
        "not shrunk: {} words from {}",
        minimal.len(),
        first.len()
    );
}

// ------------------------------------------------------- through the binary

fn nsp(args: &[&str]) -> (i32, String, String) {
    let out = Command::cargo_bin("nsp")
        .unwrap()
        .args(args)
        .env("NO_COLOR", "1")
        .output()
        .expect("run nsp");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The stderr of a rejected model: one line, `error: PATH: message`, where
/// PATH is the path the library names, and no panic.
fn check_rejection(what: &str, e: &ModelError, code: i32, stderr: &str) -> Result<(), String> {
    if code != 2 {
        return Err(format!("{what}: exit {code}, expected 2; stderr: {stderr}"));
    }
    if stderr.contains("panicked") {
        return Err(format!("{what}: panicked: {stderr}"));
    }
    let lines: Vec<&str> = stderr.lines().collect();
    if lines.len() != 1 {
        return Err(format!(
            "{what}: {} lines on stderr, expected 1: {stderr:?}",
            lines.len()
        ));
    }
    // The line is the library's error, control characters escaped.
    let expected: String = format!("error: {e}")
        .chars()
        .map(|c| {
            if c.is_control() {
                c.escape_default().to_string()
            } else {
                c.to_string()
            }
        })
        .collect();
    if lines[0] != expected {
        return Err(format!("{what}: expected {expected:?}, got {:?}", lines[0]));
    }
    Ok(())
}

#[test]
fn a_sample_through_the_binary_exits_2_with_one_line_and_writes_nothing() {
    let seeds = seeds();
    let mut rng = ChaCha8Rng::seed_from_u64(0x6e73_7032);
    let dir = scratch("hostile-bin");
    let mut problems = Vec::new();
    let (mut invalid, mut valid, mut skipped) = (0, 0, 0);
    let start = std::time::Instant::now();
    // The regressions first: one `error:` line each (or a clean run).
    for (k, bytes) in REGRESSIONS.iter().enumerate() {
        let file = dir.join(format!("regression-{k}.json"));
        std::fs::write(&file, bytes).unwrap();
        let out = dir.join(format!("regression-out-{k}"));
        let (f, o) = (file.to_str().unwrap(), out.to_str().unwrap());
        let (code, _, stderr) = nsp(&[
            "run",
            f,
            "--out",
            o,
            "--cycles",
            "2",
            "--backend",
            "cpu",
            "--no-frames",
            "-q",
        ]);
        let what = format!("regression {k} {}", file.display());
        match parse(bytes, &file) {
            Verdict::Invalid(e) => {
                if let Err(p) = check_rejection(&what, &e, code, &stderr) {
                    problems.push(p);
                }
                if out.exists() {
                    problems.push(format!("{what}: --out directory was created"));
                }
            }
            Verdict::Valid(_) if code != 0 => {
                problems.push(format!("{what}: exit {code}: {stderr}"))
            }
            Verdict::Valid(_) => {}
        }
    }
    let mut i = 0;
    while invalid < 110 || valid < 40 {
        i += 1;
        let (how, bytes) = make_case(&mut rng, &seeds);
        let file = dir.join(format!("case-{i}.json"));
        std::fs::write(&file, &bytes).unwrap();
        let out = dir.join(format!("out-{i}"));
        let f = file.to_str().unwrap();
        let o = out.to_str().unwrap();
        let run_args = [
            "run",
            f,
            "--out",
            o,
            "--cycles",
            "2",
            "--backend",
            "cpu",
            "--no-frames",
            "-q",
        ];
        match parse(&bytes, &file) {
            Verdict::Invalid(_) if invalid >= 110 => continue,
            Verdict::Invalid(e) => {
                invalid += 1;
                let what = format!("case {i} ({how}) {}", file.display());
                let (code, _, stderr) = nsp(&run_args);
                if let Err(p) = check_rejection(&format!("{what} run"), &e, code, &stderr) {
                    problems.push(p);
                }
                if out.exists() {
                    problems.push(format!("{what} run: --out directory was created"));
                }
                let (code, stdout, stderr) = nsp(&["inspect", f]);
                if let Err(p) = check_rejection(&format!("{what} inspect"), &e, code, &stderr) {
                    problems.push(p);
                }
                if !stdout.is_empty() {
                    problems.push(format!("{what} inspect printed to stdout: {stdout}"));
                }
                if problems.is_empty() {
                    std::fs::remove_file(&file).unwrap();
                }
            }
            Verdict::Valid(m) => {
                if valid >= 40 || cost(&m) > SMALL / 4.0 {
                    skipped += 1;
                    continue;
                }
                valid += 1;
                let what = format!("case {i} ({how}) {}", file.display());
                let (code, _, stderr) = nsp(&run_args);
                if stderr.contains("panicked") || !(code == 0 || code == 1) {
                    problems.push(format!("{what} run: exit {code}: {stderr}"));
                }
                if code == 0 && !out.join("manifest.json").is_file() {
                    problems.push(format!("{what} run: exit 0 without manifest.json"));
                }
                let (code, _, stderr) = nsp(&["inspect", f]);
                if stderr.contains("panicked") || !(code == 0 || code == 1) {
                    problems.push(format!("{what} inspect: exit {code}: {stderr}"));
                }
                if problems.is_empty() {
                    let _ = std::fs::remove_dir_all(&out);
                    std::fs::remove_file(&file).unwrap();
                }
            }
        }
    }
    eprintln!(
        "hostile (binary): {} cases ({invalid} invalid, {valid} valid, {skipped} valid ones skipped) x run + inspect in {:.1} s",
        invalid + valid,
        start.elapsed().as_secs_f64()
    );
    assert!(
        problems.is_empty(),
        "{} problems:\n{}",
        problems.len(),
        problems.join("\n")
    );
    let _ = std::fs::remove_dir_all(&dir);
}
