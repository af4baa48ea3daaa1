//! Reading model text into a JSON value, with a JSON path for every fault
//! the parser finds: a syntax error or invalid UTF-8 names the innermost
//! value being read (`links[2].classes[0]: not valid JSON at line 40,
//! column 12: EOF while parsing an object`), and an object that repeats a
//! key is refused rather than silently keeping the last one.

use super::ModelError;
use serde::de::{self, DeserializeSeed, MapAccess, SeqAccess, Visitor};
use serde_json::{Map, Value};
use std::cell::RefCell;
use std::fmt;
use std::path::Path;

/// Largest model file `Model::load` reads (a guard against `/dev/zero`).
pub const MAX_MODEL_BYTES: u64 = 64 << 20;

/// The JSON path (`areas[1].size`) of the innermost value being read at
/// byte `offset` of `text`, or `.` at the top level.
pub fn path_at(text: &str, offset: usize) -> String {
    enum Frame {
        /// An object, its last key, and whether that key's value is being
        /// read (its `:` was seen).
        Obj(Option<String>, bool),
        /// An array and the index of the element being read.
        Arr(usize),
    }
    let b = text.as_bytes();
    let end = offset.min(b.len());
    let mut stack: Vec<Frame> = Vec::new();
    let mut want_key = false;
    let mut i = 0;
    while i < end {
        match b[i] {
            b'"' => {
                let mut j = i + 1;
                while j < end && b[j] != b'"' {
                    j += if b[j] == b'\\' { 2 } else { 1 };
                }
                if j >= end {
                    break; // the fault is inside this string
                }
                if want_key {
                    if let Some(Frame::Obj(k, _)) = stack.last_mut() {
                        let raw = &text[i..=j];
                        *k = Some(
                            serde_json::from_str(raw)
                                .unwrap_or_else(|_| raw[1..raw.len() - 1].to_string()),
                        );
                    }
                    want_key = false;
                }
                i = j + 1;
                continue;
            }
            b'{' => {
                stack.push(Frame::Obj(None, false));
                want_key = true;
            }
            b'[' => {
                stack.push(Frame::Arr(0));
                want_key = false;
            }
            b'}' | b']' => {
                stack.pop();
                want_key = false;
            }
            b',' => match stack.last_mut() {
                Some(Frame::Arr(n)) => *n += 1,
                Some(Frame::Obj(k, entered)) => {
                    *k = None;
                    *entered = false;
                    want_key = true;
                }
                None => {}
            },
            b':' => {
                if let Some(Frame::Obj(_, entered)) = stack.last_mut() {
                    *entered = true;
                }
                want_key = false;
            }
            _ => {}
        }
        i += 1;
    }
    let mut path = String::new();
    for f in &stack {
        match f {
            Frame::Obj(Some(k), true) => {
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(k);
            }
            Frame::Obj(..) => break,
            Frame::Arr(n) => path.push_str(&format!("[{n}]")),
        }
    }
    if path.is_empty() {
        ".".into()
    } else {
        path
    }
}

/// Byte offset of serde_json's (1-based line, 1-based column) position.
fn offset_of(text: &str, line: usize, column: usize) -> usize {
    let start: usize = text
        .split_inclusive('\n')
        .take(line.saturating_sub(1))
        .map(str::len)
        .sum();
    (start + column.saturating_sub(1)).min(text.len())
}

/// Line and column (both 1-based) of byte `offset`.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text.as_bytes()[..offset.min(text.len())];
    let line = before.iter().filter(|&&c| c == b'\n').count() + 1;
    let col = offset
        - before
            .iter()
            .rposition(|&c| c == b'\n')
            .map_or(0, |p| p + 1)
        + 1;
    (line, col)
}

/// Builds a `Value` like serde_json does, noting where a key repeats.
struct Strict<'a> {
    dup: &'a RefCell<Option<(String, String)>>,
    path: String,
}

impl Strict<'_> {
    fn child(&self, path: String) -> Self {
        Strict {
            dup: self.dup,
            path,
        }
    }
}

impl<'de> DeserializeSeed<'de> for Strict<'_> {
    type Value = Value;
    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for Strict<'_> {
    type Value = Value;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_bool<E>(self, v: bool) -> Result<Value, E> {
        Ok(Value::Bool(v))
    }
    fn visit_i64<E>(self, v: i64) -> Result<Value, E> {
        Ok(v.into())
    }
    fn visit_u64<E>(self, v: u64) -> Result<Value, E> {
        Ok(v.into())
    }
    fn visit_f64<E>(self, v: f64) -> Result<Value, E> {
        Ok(serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number))
    }
    fn visit_str<E>(self, v: &str) -> Result<Value, E> {
        Ok(Value::String(v.to_string()))
    }
    fn visit_string<E>(self, v: String) -> Result<Value, E> {
        Ok(Value::String(v))
    }
    fn visit_unit<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }
    fn visit_none<E>(self) -> Result<Value, E> {
        Ok(Value::Null)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
        let mut items = Vec::new();
        while let Some(x) =
            seq.next_element_seed(self.child(format!("{}[{}]", self.path, items.len())))?
        {
            items.push(x);
        }
        Ok(Value::Array(items))
    }
    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
        let mut m = Map::new();
        while let Some(k) = map.next_key::<String>()? {
            let path = if self.path.is_empty() {
                k.clone()
            } else {
                format!("{}.{k}", self.path)
            };
            if m.contains_key(&k) {
                // An empty key at the top level has no path of its own.
                let path = if path.is_empty() { ".".into() } else { path };
                *self.dup.borrow_mut() = Some((path, k));
                return Err(de::Error::custom("duplicate key"));
            }
            let v = map.next_value_seed(self.child(path))?;
            m.insert(k, v);
        }
        Ok(Value::Object(m))
    }
}

/// Parses model text into a JSON value; every fault names a JSON path.
pub fn parse(text: &str) -> Result<Value, ModelError> {
    // A byte order mark (some Windows editors write one) is not content.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let dup = RefCell::new(None);
    let mut de = serde_json::Deserializer::from_str(text);
    let r = Strict {
        dup: &dup,
        path: String::new(),
    }
    .deserialize(&mut de)
    .and_then(|v| de.end().map(|()| v));
    r.map_err(|e| {
        if let Some((path, key)) = dup.into_inner() {
            return ModelError::new(
                path,
                format!("duplicate key \"{key}\" (line {}, column {}): each key may appear once per object", e.line(), e.column()),
            );
        }
        // serde_json ends its message with the position; say it once.
        let msg = e.to_string();
        let suffix = format!(" at line {} column {}", e.line(), e.column());
        let what = msg.strip_suffix(&suffix).unwrap_or(&msg);
        // At EOF the position is the last byte read; otherwise the byte at fault.
        let at = match e.classify() {
            serde_json::error::Category::Eof => text.len(),
            _ => offset_of(text, e.line(), e.column()),
        };
        ModelError::new(
            path_at(text, at),
            format!("not valid JSON at line {}, column {}: {what}", e.line(), e.column()),
        )
    })
}

/// Makes a fault inside an internally tagged object (`connectivity`) name
/// its field: serde buffers such objects, so its path stops at the object.
/// `segments` is the path serde gave, `path` its text, `message` its error.
pub fn refine_tagged(
    root: &Value,
    segments: &serde_path_to_error::Path,
    path: &str,
    message: &str,
) -> Option<String> {
    use serde_path_to_error::Segment;
    let mut node = root;
    for s in segments.iter() {
        node = match s {
            Segment::Seq { index } => node.get(index)?,
            Segment::Map { key } => node.get(key)?,
            _ => return None,
        };
    }
    let obj = node.as_object()?;
    if !matches!(segments.iter().next_back(), Some(Segment::Map { key }) if key == "connectivity")
        || !obj.contains_key("type")
        || message.starts_with("missing field")
    {
        return None;
    }
    if let Some(rest) = message.strip_prefix("unknown field `") {
        return rest.split_once('`').map(|(k, _)| format!("{path}.{k}"));
    }
    // The culprit is the first field whose removal changes the error.
    obj.keys().filter(|k| *k != "type").find_map(|k| {
        let mut without = obj.clone();
        without.remove(k);
        match serde_json::from_value::<super::Connectivity>(Value::Object(without)) {
            Err(e) if e.to_string() == message => None,
            _ => Some(format!("{path}.{k}")),
        }
    })
}

/// What kind of special file `meta` describes, for a message.
pub fn special_kind(meta: &std::fs::Metadata) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        if t.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if t.is_socket() {
            return "a socket";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
    }
    let _ = meta;
    "a special file"
}

/// Reads a model file as text: a regular file (a FIFO or device is refused
/// before it is opened), at most [`MAX_MODEL_BYTES`], UTF-8 (a byte order
/// mark is skipped), with the JSON path of an invalid byte.
pub fn read(p: &Path) -> Result<String, ModelError> {
    use std::io::Read;
    let cannot =
        |e: std::io::Error| ModelError::new("(file)", format!("cannot read {}: {e}", p.display()));
    // Judged before opening: opening a FIFO would wait for a writer, and a
    // device (`/dev/zero`, a terminal) is no model file either.
    let meta = std::fs::metadata(p).map_err(cannot)?;
    if meta.is_dir() {
        return Err(ModelError::new(
            "(file)",
            format!("{} is a directory, not a model file", p.display()),
        ));
    }
    if !meta.is_file() {
        return Err(ModelError::new(
            "(file)",
            format!(
                "{} is {}, not a regular file; give a model file",
                p.display(),
                special_kind(&meta)
            ),
        ));
    }
    let mut bytes = Vec::new();
    std::fs::File::open(p)
        .map_err(cannot)?
        .take(MAX_MODEL_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(cannot)?;
    if bytes.len() as u64 > MAX_MODEL_BYTES {
        return Err(ModelError::new(
            "(file)",
            format!(
                "{} is larger than {} MiB; that is no model file",
                p.display(),
                MAX_MODEL_BYTES >> 20
            ),
        ));
    }
    let bytes = bytes
        .strip_prefix(b"\xef\xbb\xbf")
        .map(<[u8]>::to_vec)
        .unwrap_or(bytes);
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let bytes = e.as_bytes();
        let text = std::str::from_utf8(&bytes[..at]).unwrap_or_default();
        let (line, col) = line_col(text, at);
        ModelError::new(
            path_at(text, at),
            format!(
                "{} is not UTF-8: invalid byte 0x{:02x} at line {line}, column {col} (byte {at})",
                p.display(),
                bytes[at]
            ),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_inside_connectivity_name_the_field() {
        let fault = |c: &str| {
            let text = format!(
                r#"{{"areas": [{{"name": "a", "size": [4, 4]}}], "links": [{{"name": "l",
                   "from": "a", "to": "a", "connectivity": {c}, "classes": [{{"name": "e"}}]}}]}}"#
            );
            crate::model::Model::from_json(&text).unwrap_err().path
        };
        let p = "links[0].connectivity";
        assert_eq!(
            fault(r#"{"type": "gaussian", "range": "x", "sigma": 1}"#),
            format!("{p}.range")
        );
        assert_eq!(
            fault(r#"{"type": "gaussian", "range": 1, "sigma": [1]}"#),
            format!("{p}.sigma")
        );
        assert_eq!(
            fault(r#"{"type": "gaussian", "range": 1, "sigma": 1, "sgima": 1}"#),
            format!("{p}.sgima")
        );
        assert_eq!(
            fault(r#"{"type": "segmented", "axis": "z"}"#),
            format!("{p}.axis")
        );
        assert_eq!(
            fault(r#"{"type": "gausian", "range": 1, "sigma": 1}"#),
            format!("{p}.type")
        );
        assert_eq!(fault(r#"{"type": "gaussian", "range": 1}"#), p);
    }

    #[test]
    fn the_path_at_a_fault_names_the_innermost_value() {
        let t = r#"{"areas": [{"name": "a"}, {"name": "b", "size": [1, "#;
        assert_eq!(path_at(t, t.len()), "areas[1].size[1]");
        assert_eq!(path_at(r#"{"a": {"b": 1}, "#, 16), ".");
        assert_eq!(path_at(r#"{"a": {"b": 1}, "c": "unterminated"#, 30), "c");
        assert_eq!(path_at(r#"{"a\"b": ["#, 10), "a\"b[0]");
        assert_eq!(path_at(r#"{"areas": [{"name" 1"#, 21), "areas[0]");
        assert_eq!(path_at("", 0), ".");
    }

    #[test]
    fn syntax_errors_duplicate_keys_and_bad_bytes_name_paths() {
        let e = parse("{\"areas\": [{\"name\": \"a\",\n \"size\": [1,").unwrap_err();
        assert_eq!(e.path, "areas[0].size[1]", "{e}");
        assert!(e.message.starts_with("not valid JSON at line 2"), "{e}");
        let e = parse(r#"{"seed": 1, "world": {"bounds": [], "bounds": []}}"#).unwrap_err();
        assert_eq!(e.path, "world.bounds", "{e}");
        assert!(e.message.contains("duplicate key \"bounds\""), "{e}");
        assert_eq!(parse(r#"{"": 1, "": 2}"#).unwrap_err().path, ".");
        assert_eq!(parse("[[[1]]]").unwrap(), serde_json::json!([[[1]]]));
        let deep = "[".repeat(10_000);
        assert!(parse(&deep)
            .unwrap_err()
            .message
            .contains("recursion limit"));
        let dir = std::env::temp_dir().join(format!("nsp-json-{}", std::process::id()));
        std::fs::write(&dir, b"{\"name\": \"a\xffb\"}").unwrap();
        let e = read(&dir).unwrap_err();
        let _ = std::fs::remove_file(&dir);
        assert_eq!(e.path, "name", "{e}");
        assert!(e.message.contains("0xff at line 1, column 12"), "{e}");
    }
}
