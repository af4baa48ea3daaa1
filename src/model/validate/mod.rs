//! Semantic validation of a parsed model. Every fault names its JSON path.
//!
//! This file holds the shared checks (names, numbers, schedules, ranges)
//! and the order of the whole; each concept checks itself: areas and
//! clamps ([`areas`]), links, classes and their connectivity ([`links`]),
//! the world ([`world`]), record specs ([`record`]).

mod areas;
mod links;
mod record;
mod world;

pub(crate) use areas::check_neuron;
pub use record::{parse_record_spec, RecordItem};

use areas::{check_area, check_clamps};
use links::check_link;
use world::check_world;

use super::*;
use crate::schedule::Schedule;
use crate::state::Stage;

/// Largest side of an area, and largest area, that validation accepts.
pub const MAX_SIDE: u32 = 1 << 16;
pub const MAX_AREA_NODES: u64 = 1 << 27;
/// Largest transmission delay a class may have (equations.md section 11).
pub const MAX_DELAY: u32 = 1024;
/// Longest subnode name.
const MAX_SUBNODE_NAME: usize = 64;

/// The longest file name, in bytes, that nsp may derive from a name. 255 is
/// the limit of a path component on ext4, XFS, btrfs, tmpfs and most other
/// file systems (`NAME_MAX`): an area, link or class name whose files would
/// not fit is refused at validation, before anything is written, instead of
/// failing a run midway with partial output.
pub const MAX_FILE_NAME_BYTES: usize = 255;

/// What a temporary name adds to the file it stands in for:
/// `.NAME.tmpPID` (`record::npy::temp_path`), with room for a 10-digit pid.
const TEMP_NAME_EXTRA: usize = ".".len() + ".tmp".len() + 10;

/// The longest file name nsp writes for area `name`, temporary names
/// included: `AREA.STAGE.npy` (recordings, `checkpoints/*/areas/`) with the
/// longest stage name.
pub fn longest_area_file_name(name: &str) -> usize {
    let stage = Stage::ALL.iter().map(|s| s.name().len()).max().unwrap_or(0);
    name.len() + ".".len() + stage + ".npy".len() + TEMP_NAME_EXTRA
}

/// The longest file name nsp writes for class `class` of gross-link `link`,
/// temporary names included: `LINK.CLASS.npz` (weights, checkpoints) and
/// `LINK.CLASS.initial.png` / `LINK.CLASS.final.png` (figures), the longest.
pub fn longest_class_file_name(link: &str, class: &str) -> usize {
    let suffix = [".npz", ".initial.png", ".final.png"]
        .iter()
        .map(|s| s.len())
        .max()
        .unwrap_or(0);
    link.len() + ".".len() + class.len() + suffix + TEMP_NAME_EXTRA
}

/// A name as shown in a message: at most 24 characters of it.
fn shown(name: &str) -> String {
    if name.chars().count() <= 24 {
        name.to_string()
    } else {
        format!("{}...", name.chars().take(24).collect::<String>())
    }
}

/// Refuses a name whose longest derived file name (`longest`, for a name of
/// `len` bytes) would not fit [`MAX_FILE_NAME_BYTES`].
fn check_file_name(path: &str, name: &str, longest: usize, what: &str) -> R {
    if longest > MAX_FILE_NAME_BYTES {
        let most = name.len() - (longest - MAX_FILE_NAME_BYTES);
        return err(
            path,
            format!(
                "name \"{}\" ({} bytes) is too long: {what} would be {longest} bytes with its \
                 temporary name, over the file system's {MAX_FILE_NAME_BYTES}-byte limit \
                 (at most {most} bytes here)",
                shown(name),
                name.len()
            ),
        );
    }
    Ok(())
}

type R = Result<(), ModelError>;

fn err(path: impl Into<String>, message: impl Into<String>) -> R {
    Err(ModelError::new(path, message))
}

/// Rejects numbers an f32 cannot hold (JSON has no NaN or infinity, but
/// `1e300` would silently become infinity as f32).
pub(super) fn check_numbers(v: &serde_json::Value, path: &mut String) -> R {
    match v {
        serde_json::Value::Number(n) => {
            if let Some(f) = n.as_f64() {
                // Judged by the f32 it becomes: a value that rounds to
                // f32::MAX (as the resolved model in manifest.json writes
                // it) is fine; one that becomes infinity is not.
                if !f.is_finite() || !(f as f32).is_finite() {
                    let p = if path.is_empty() { "." } else { path.as_str() };
                    return err(p, format!("number {n} is not a finite 32-bit float"));
                }
            }
            Ok(())
        }
        serde_json::Value::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                let len = path.len();
                path.push_str(&format!("[{i}]"));
                check_numbers(item, path)?;
                path.truncate(len);
            }
            Ok(())
        }
        serde_json::Value::Object(map) => {
            for (k, item) in map {
                let len = path.len();
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(k);
                check_numbers(item, path)?;
                path.truncate(len);
            }
            Ok(())
        }
        _ => Ok(()),
    }
}

/// The closest of `options` to `word`, if it is close enough to suggest.
pub fn did_you_mean<'a>(word: &str, options: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    options
        .into_iter()
        .map(|o| (strsim::jaro_winkler(word, o), o))
        .filter(|(score, _)| *score > 0.8)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, o)| o)
}

/// Adds a did-you-mean to serde's "unknown field/variant" messages.
pub(super) fn explain_serde(msg: &str) -> String {
    for kind in ["unknown field `", "unknown variant `"] {
        if let Some(rest) = msg.strip_prefix(kind) {
            if let Some((word, tail)) = rest.split_once('`') {
                let options: Vec<&str> = tail.split('`').skip(1).step_by(2).collect();
                if let Some(best) = did_you_mean(word, options.iter().copied()) {
                    return format!("{msg} (did you mean `{best}`?)");
                }
            }
        }
    }
    msg.to_string()
}

fn check_name(path: &str, name: &str) -> R {
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
    {
        return err(
            path,
            format!("name \"{name}\" must be non-empty [a-z0-9_]+"),
        );
    }
    Ok(())
}

fn check_schedule(path: &str, s: &Schedule) -> R {
    if s.every == 0 {
        return err(format!("{path}.every"), "must be at least 1 (got 0)");
    }
    if let Some(end) = s.end {
        if end < s.start {
            return err(
                format!("{path}.end"),
                format!("end {end} is before start {}", s.start),
            );
        }
    }
    Ok(())
}

fn check_range(path: &str, x: f32, lo: f32, hi: f32) -> R {
    if !(lo..=hi).contains(&x) {
        return err(path, format!("expected a value in [{lo}, {hi}], got {x}"));
    }
    Ok(())
}

fn check_positive(path: &str, x: f32) -> R {
    if x.is_nan() || x <= 0.0 {
        return err(path, format!("expected a positive number, got {x}"));
    }
    Ok(())
}

fn area_ref(model: &Model, path: &str, name: &str) -> Result<usize, ModelError> {
    model.area_index(name).ok_or_else(|| {
        let names: Vec<&str> = model.areas.iter().map(|a| a.name.as_str()).collect();
        let hint = did_you_mean(name, names.iter().copied())
            .map(|b| format!("did you mean \"{b}\"? "))
            .unwrap_or_default();
        ModelError::new(
            path,
            format!(
                "no area named \"{name}\" ({hint}areas: {})",
                names.join(", ")
            ),
        )
    })
}

/// Checks everything serde cannot: references, sizes, ranges, schedules.
pub(super) fn validate(model: &Model) -> R {
    check_name("name", &model.name.replace('-', "_"))?;
    check_neuron("neuron", &model.neuron)?;
    if model.areas.is_empty() {
        return err("areas", "a model needs at least one area");
    }
    for i in 0..model.areas.len() {
        check_area(model, i)?;
    }
    for (i, l) in model.links.iter().enumerate() {
        if model.links[..i].iter().any(|o| o.name == l.name) {
            return err(
                format!("links[{i}].name"),
                format!("duplicate link name \"{}\"", l.name),
            );
        }
        check_link(model, i, l)?;
    }
    check_world(model)?;
    check_clamps(model)?;
    check_schedule("record.schedule", &model.record.schedule)?;
    parse_record_spec(model, &model.record.spec, "record.spec")?;
    check_schedule("draw.schedule", &model.draw.schedule)?;
    check_draw(model)
}

/// The frame panels: known areas and stages, ranges with lo below hi.
fn check_draw(model: &Model) -> R {
    for (i, p) in model.draw.panels.iter().enumerate() {
        area_ref(model, &format!("draw.panels[{i}].area"), &p.area)?;
        p.stage
            .parse::<Stage>()
            .map_err(|m| ModelError::new(format!("draw.panels[{i}].stage"), m))?;
        if let Some([lo, hi]) = p.range {
            if lo >= hi {
                return err(
                    format!("draw.panels[{i}].range"),
                    format!("lo {lo} must be below hi {hi}"),
                );
            }
        }
    }
    Ok(())
}
