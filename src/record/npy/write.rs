//! Whole arrays to bytes and to files (through a temporary file and a
//! rename).

use super::{element_count, NpyElement, NpyError, MAGIC};
use std::fs::{self, File};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// The shape as a Python tuple: `()`, `(3,)`, `(3, 4)`.
fn shape_tuple(shape: &[usize]) -> String {
    match shape {
        [] => "()".into(),
        [n] => format!("({n},)"),
        _ => {
            let parts: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
            format!("({})", parts.join(", "))
        }
    }
}

/// The header dictionary text, without padding.
fn header_dict(descr: &str, shape: &[usize]) -> String {
    format!(
        "{{'descr': '{descr}', 'fortran_order': False, 'shape': {}, }}",
        shape_tuple(shape)
    )
}

/// A complete format 1.0 header (magic, version, length, dictionary, spaces
/// and a newline), padded to a multiple of 64 bytes and to at least
/// `min_total` bytes.
pub(super) fn header_padded(descr: &str, shape: &[usize], min_total: usize) -> Vec<u8> {
    let dict = header_dict(descr, shape);
    // 6 magic + 2 version + 2 length + dict + '\n'
    let unpadded = 10 + dict.len() + 1;
    let total = unpadded.max(min_total).div_ceil(64) * 64;
    let header_len = total - 10;
    assert!(header_len <= u16::MAX as usize, "npy header too long");
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    out.extend_from_slice(&(header_len as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.resize(total - 1, b' ');
    out.push(b'\n');
    out
}

/// The header of an array: what [`encode`] puts before the data.
pub fn header(descr: &str, shape: &[usize]) -> Vec<u8> {
    header_padded(descr, shape, 0)
}

/// A whole `.npy` file's bytes.
pub fn encode<T: NpyElement>(shape: &[usize], data: &[T]) -> Result<Vec<u8>, NpyError> {
    let expected = element_count(shape);
    if expected != data.len() {
        return Err(NpyError::Shape {
            shape: shape.to_vec(),
            expected,
            got: data.len(),
        });
    }
    let mut out = header(T::DESCR, shape);
    T::extend_le(data, &mut out);
    Ok(out)
}

/// A 0-d unicode array (`<Un`) holding `s`, e.g. the `format` entry of a
/// sparse `.npz`.
pub fn encode_unicode_scalar(s: &str) -> Vec<u8> {
    let chars: Vec<char> = s.chars().collect();
    let n = chars.len().max(1);
    let mut out = header(&format!("<U{n}"), &[]);
    for i in 0..n {
        let c = chars.get(i).map_or(0, |&c| c as u32);
        out.extend_from_slice(&c.to_le_bytes());
    }
    out
}

/// A temporary path next to `path` (same directory, so a rename is atomic).
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    let tmp = format!(".{name}.tmp{}", std::process::id());
    match path.parent() {
        Some(dir) => dir.join(tmp),
        None => PathBuf::from(tmp),
    }
}

/// Writes `bytes` to `path` through a temporary file in the same directory
/// and a rename, so `path` either keeps its old content or has the new one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let tmp = temp_path(path);
    let result = (|| {
        let mut f = File::create(&tmp)?;
        f.write_all(bytes)?;
        f.flush()?;
        drop(f);
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Writes an array of any shape (C order) as a `.npy` file, atomically.
pub fn write_npy<T: NpyElement>(path: &Path, shape: &[usize], data: &[T]) -> Result<(), NpyError> {
    let bytes = encode(shape, data)?;
    write_atomic(path, &bytes).map_err(|e| NpyError::io(path, e))
}

/// [`write_npy`] for float32 arrays.
pub fn write_f32(path: &Path, shape: &[usize], data: &[f32]) -> Result<(), NpyError> {
    write_npy(path, shape, data)
}

/// [`write_npy`] for int64 arrays.
pub fn write_i64(path: &Path, shape: &[usize], data: &[i64]) -> Result<(), NpyError> {
    write_npy(path, shape, data)
}
