//! Model values by path: `areas.visual.calibration.excitatory`,
//! `links.vc2vc.classes.exc.weight.constant`, `neuron.decay`, or the CLI's
//! form `areas[1].calibration.excitatory`. A list segment is an index or
//! the `name` of an element. One walker for the Python `Model.set`, sweeps
//! and the live view's `set` action.

use super::{Model, ModelError};
use serde_json::Value;

/// The segments of a path, as the walker reads them.
pub fn path_segments(path: &str) -> Vec<String> {
    segments(path)
}

/// The segments of a path.
fn segments(path: &str) -> Vec<String> {
    path.replace('[', ".")
        .replace(']', "")
        .split('.')
        .filter(|s| !s.is_empty())
        .map(str::to_string)
        .collect()
}

/// Walks `root` along `path`. Returns the slot, creating a missing last key
/// of an object when `create` is set; an error names the part walked.
fn slot<'v>(root: &'v mut Value, path: &str, create: bool) -> Result<&'v mut Value, ModelError> {
    let segs = segments(path);
    if segs.is_empty() {
        return Err(ModelError::new(path, "an empty path"));
    }
    let mut here = root;
    let mut walked = String::new();
    for (k, seg) in segs.iter().enumerate() {
        let last = k + 1 == segs.len();
        here = match here {
            Value::Array(items) => {
                let at = seg.parse::<usize>().ok().or_else(|| {
                    items
                        .iter()
                        .position(|v| v.get("name").and_then(Value::as_str) == Some(seg))
                });
                let n = items.len();
                match at {
                    Some(i) if i < n => {
                        walked = format!("{walked}[{i}]");
                        &mut items[i]
                    }
                    _ => {
                        let names: Vec<_> = items
                            .iter()
                            .filter_map(|v| v.get("name").and_then(Value::as_str))
                            .collect();
                        let what = if names.is_empty() {
                            format!("{n} elements")
                        } else {
                            format!("names: {}", names.join(", "))
                        };
                        return Err(ModelError::new(
                            walked,
                            format!("no element \"{seg}\" ({what})"),
                        ));
                    }
                }
            }
            Value::Object(map) => {
                walked = if walked.is_empty() {
                    seg.clone()
                } else {
                    format!("{walked}.{seg}")
                };
                if !map.contains_key(seg) {
                    if !(create && last) {
                        let keys: Vec<_> = map.keys().map(String::as_str).collect();
                        return Err(ModelError::new(
                            walked,
                            format!("no key \"{seg}\" (keys: {})", keys.join(", ")),
                        ));
                    }
                    map.insert(seg.clone(), Value::Null);
                }
                map.get_mut(seg).expect("inserted above")
            }
            _ => {
                return Err(ModelError::new(
                    walked,
                    format!("is a value, not an object or list, so it has no \"{seg}\""),
                ))
            }
        };
    }
    Ok(here)
}

/// The segments of `path` in `root` with every list element named by its
/// index (`areas.visual.size` -> `["areas", "1", "size"]`), as far as
/// the path exists; a `*` segment stays `*`. Two spellings of one place
/// give the same segments.
pub fn resolved_segments(root: &Value, path: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut here = Some(root);
    for seg in segments(path) {
        let next = match (here, seg.as_str()) {
            (_, "*") => None,
            (Some(Value::Array(items)), s) => {
                let at = s.parse::<usize>().ok().or_else(|| {
                    items
                        .iter()
                        .position(|v| v.get("name").and_then(Value::as_str) == Some(s))
                });
                out.push(at.map_or(seg.clone(), |i| i.to_string()));
                at.and_then(|i| items.get(i))
            }
            (Some(Value::Object(map)), s) => {
                out.push(seg.clone());
                map.get(s)
            }
            _ => {
                out.push(seg.clone());
                None
            }
        };
        if seg == "*" {
            out.push(seg);
        }
        here = next;
    }
    out
}

/// Replaces the value at `path` of any JSON document (a missing last key
/// of an object is added): the same walker as the model's, for the
/// experiments' configuration files.
pub fn set_json_path(root: &mut Value, path: &str, value: Value) -> Result<(), ModelError> {
    *slot(root, path, true)? = value;
    Ok(())
}

impl Model {
    /// The model as JSON values, its f32 numbers in their shortest form
    /// (through text: `serde_json::to_value` would widen 0.1f32 to
    /// 0.10000000149...).
    pub fn to_value(&self) -> Value {
        let text = serde_json::to_string(self).expect("a model always serialises");
        serde_json::from_str(&text).expect("serde_json reads what it wrote")
    }

    /// The value at `path`.
    pub fn get_path(&self, path: &str) -> Result<Value, ModelError> {
        let mut v = self.to_value();
        Ok(slot(&mut v, path, false)?.clone())
    }

    /// A copy with the value at `path` replaced (a missing last key of an
    /// object is added), validated again as a whole.
    pub fn with_path(&self, path: &str, value: Value) -> Result<Model, ModelError> {
        let mut v = self.to_value();
        *slot(&mut v, path, true)? = value;
        Model::from_value(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_name_elements_by_name_or_index() {
        let m = Model::load(None).unwrap();
        let by_name = m.get_path("areas.visual.size").unwrap();
        let i = m.area_index("visual").unwrap();
        let by_index = m.get_path(&format!("areas[{i}].size")).unwrap();
        assert_eq!(by_name, by_index);
        assert_eq!(by_name[0].as_u64(), Some(m.areas[i].width() as u64));
        assert!(m.get_path("areas.visual.nothing").is_err());
    }

    #[test]
    fn resolved_segments_name_one_place_however_spelled() {
        let v = Model::load(None).unwrap().to_value();
        let i = v["areas"]
            .as_array()
            .unwrap()
            .iter()
            .position(|a| a["name"] == "visual")
            .unwrap()
            .to_string();
        let by_name = resolved_segments(&v, "areas.visual.calibration");
        assert_eq!(by_name, ["areas", i.as_str(), "calibration"]);
        assert_eq!(
            resolved_segments(&v, &format!("areas[{i}].calibration")),
            by_name
        );
        assert_eq!(
            resolved_segments(&v, "areas.*.size"),
            ["areas", "*", "size"]
        );
        // A name that is not there stays as written.
        assert_eq!(
            resolved_segments(&v, "areas.nowhere.size"),
            ["areas", "nowhere", "size"]
        );
    }

    #[test]
    fn with_path_changes_one_value_and_validates() {
        let m = Model::load(None).unwrap();
        let new = if m.neuron.decay == 0.3 { 0.4 } else { 0.3 };
        let m2 = m.with_path("neuron.decay", Value::from(new)).unwrap();
        assert_eq!(m2.neuron.decay, new);
        assert_ne!(m.neuron.decay, new);
        let e = m
            .with_path("areas.nowhere.size", Value::from(3))
            .unwrap_err();
        assert_eq!(e.path, "areas");
        assert!(e.to_string().contains("nowhere"), "{e}");
        let e = m
            .with_path("neuron.decay", Value::from("fast"))
            .unwrap_err();
        assert!(e.path.contains("decay"), "{}", e.path);
    }
}
