//! NumPy `.npy` files, format version 1.0 (what `numpy.load` reads).
//!
//! * [`write_npy`] (and [`write_f32`], [`write_i64`]) write a whole array of
//!   any shape through a temporary file and a rename, so a reader never sees
//!   a half-written file.
//! * [`NpyAppender`] grows a `[frames, ...frame_shape]` array frame by frame.
//!   Its header is padded to a fixed size with room for any frame count;
//!   [`NpyAppender::flush`] first writes the frames, then rewrites the
//!   header's first dimension, so a file killed at any moment still loads,
//!   with the whole frames the header counts (trailing bytes are ignored by
//!   `numpy.load`).
//! * [`read_npy`] / [`decode`] read files back (little-endian `f4`, `f8`,
//!   `i4`, `i8`, `u1`, `b1` and `U` unicode strings), for tests and for the
//!   `.npz` reader.

mod append;
mod read;
mod write;

pub use append::NpyAppender;
pub use read::{
    decode, decode_any, read_frame, read_header, read_npy, read_shape, NpyHeader, MAX_HEADER_BYTES,
};
pub use write::{
    encode, encode_unicode_scalar, header, temp_path, write_atomic, write_f32, write_i64, write_npy,
};

use std::io;
use std::path::{Path, PathBuf};

/// The magic string every `.npy` file starts with.
pub const MAGIC: &[u8; 6] = b"\x93NUMPY";

/// Errors of `.npy` reading and writing.
#[derive(Debug, thiserror::Error)]
pub enum NpyError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("not a .npy file: {0}")]
    Format(String),
    /// A header declaring more data than the file holds, or more than
    /// memory can address; the text names the file and both sizes.
    #[error("{0}")]
    Truncated(String),
    #[error("unsupported .npy data type {0:?}")]
    Dtype(String),
    #[error("shape {shape:?} needs {expected} values, got {got}")]
    Shape {
        shape: Vec<usize>,
        expected: usize,
        got: usize,
    },
}

impl NpyError {
    fn io(path: &Path, source: io::Error) -> Self {
        NpyError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// An element type `.npy` files can hold.
pub trait NpyElement: Copy + Sized + 'static {
    /// NumPy's type descriptor, e.g. `<f4`.
    const DESCR: &'static str;
    /// Appends the little-endian bytes of `values` to `out`.
    fn extend_le(values: &[Self], out: &mut Vec<u8>);
    /// The values of an array of any supported numeric type, converted;
    /// `None` where the conversion would lose the meaning (e.g. floats to
    /// integers).
    fn from_data(data: NpyData) -> Option<Vec<Self>>;
}

macro_rules! le_extend {
    ($values:expr, $out:expr) => {{
        $out.reserve($values.len() * std::mem::size_of::<Self>());
        for v in $values {
            $out.extend_from_slice(&v.to_le_bytes());
        }
    }};
}

impl NpyElement for f32 {
    const DESCR: &'static str = "<f4";
    fn extend_le(values: &[Self], out: &mut Vec<u8>) {
        le_extend!(values, out)
    }
    fn from_data(data: NpyData) -> Option<Vec<Self>> {
        match data {
            NpyData::F32(v) => Some(v),
            NpyData::F64(v) => Some(v.into_iter().map(|x| x as f32).collect()),
            NpyData::I32(v) => Some(v.into_iter().map(|x| x as f32).collect()),
            NpyData::I64(v) => Some(v.into_iter().map(|x| x as f32).collect()),
            NpyData::U8(v) => Some(v.into_iter().map(|x| x as f32).collect()),
            NpyData::Bool(v) => Some(v.into_iter().map(|x| x as u8 as f32).collect()),
            NpyData::Unicode(_) | NpyData::Bytes(_) => None,
        }
    }
}

impl NpyElement for f64 {
    const DESCR: &'static str = "<f8";
    fn extend_le(values: &[Self], out: &mut Vec<u8>) {
        le_extend!(values, out)
    }
    fn from_data(data: NpyData) -> Option<Vec<Self>> {
        match data {
            NpyData::F32(v) => Some(v.into_iter().map(f64::from).collect()),
            NpyData::F64(v) => Some(v),
            NpyData::I32(v) => Some(v.into_iter().map(f64::from).collect()),
            NpyData::I64(v) => Some(v.into_iter().map(|x| x as f64).collect()),
            NpyData::U8(v) => Some(v.into_iter().map(f64::from).collect()),
            NpyData::Bool(v) => Some(v.into_iter().map(|x| x as u8 as f64).collect()),
            NpyData::Unicode(_) | NpyData::Bytes(_) => None,
        }
    }
}

impl NpyElement for i32 {
    const DESCR: &'static str = "<i4";
    fn extend_le(values: &[Self], out: &mut Vec<u8>) {
        le_extend!(values, out)
    }
    fn from_data(data: NpyData) -> Option<Vec<Self>> {
        match data {
            NpyData::I32(v) => Some(v),
            NpyData::I64(v) => v.into_iter().map(|x| i32::try_from(x).ok()).collect(),
            NpyData::U8(v) => Some(v.into_iter().map(i32::from).collect()),
            NpyData::Bool(v) => Some(v.into_iter().map(i32::from).collect()),
            _ => None,
        }
    }
}

impl NpyElement for i64 {
    const DESCR: &'static str = "<i8";
    fn extend_le(values: &[Self], out: &mut Vec<u8>) {
        le_extend!(values, out)
    }
    fn from_data(data: NpyData) -> Option<Vec<Self>> {
        match data {
            NpyData::I32(v) => Some(v.into_iter().map(i64::from).collect()),
            NpyData::I64(v) => Some(v),
            NpyData::U8(v) => Some(v.into_iter().map(i64::from).collect()),
            NpyData::Bool(v) => Some(v.into_iter().map(i64::from).collect()),
            _ => None,
        }
    }
}

/// The values of a decoded array, by stored type.
#[derive(Clone, Debug, PartialEq)]
pub enum NpyData {
    F32(Vec<f32>),
    F64(Vec<f64>),
    I32(Vec<i32>),
    I64(Vec<i64>),
    U8(Vec<u8>),
    Bool(Vec<bool>),
    /// `<Un`: fixed-width UTF-32 strings, trailing NULs removed.
    Unicode(Vec<String>),
    /// `|Sn`: fixed-width byte strings, trailing NULs removed.
    Bytes(Vec<Vec<u8>>),
}

impl NpyData {
    /// Number of elements.
    pub fn len(&self) -> usize {
        match self {
            NpyData::F32(v) => v.len(),
            NpyData::F64(v) => v.len(),
            NpyData::I32(v) => v.len(),
            NpyData::I64(v) => v.len(),
            NpyData::U8(v) => v.len(),
            NpyData::Bool(v) => v.len(),
            NpyData::Unicode(v) => v.len(),
            NpyData::Bytes(v) => v.len(),
        }
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// An array read from a `.npy` file (C order).
#[derive(Clone, Debug, PartialEq)]
pub struct NpyArray<T> {
    pub shape: Vec<usize>,
    pub data: Vec<T>,
}

/// An array of any supported type, as stored.
#[derive(Clone, Debug, PartialEq)]
pub struct NpyAny {
    /// The type descriptor as written in the header, e.g. `<f4`.
    pub descr: String,
    pub shape: Vec<usize>,
    pub data: NpyData,
}

/// Number of elements of an array of `shape` (1 for a 0-d array).
pub fn element_count(shape: &[usize]) -> usize {
    shape.iter().product()
}

/// [`element_count`], `None` where it overflows (a hostile header).
pub fn checked_element_count(shape: &[usize]) -> Option<usize> {
    shape.iter().try_fold(1usize, |n, &d| n.checked_mul(d))
}

/// A byte count for messages: `274877906944 bytes (256.0 GiB)`.
pub fn fmt_bytes(n: u64) -> String {
    const UNITS: [&str; 5] = ["KiB", "MiB", "GiB", "TiB", "PiB"];
    if n < 1024 {
        return format!("{n} bytes");
    }
    let mut v = n as f64 / 1024.0;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < UNITS.len() {
        v /= 1024.0;
        u += 1;
    }
    format!("{n} bytes ({v:.1} {})", UNITS[u])
}

/// Bytes per element of a type descriptor (`<f4`: 4, `<U3`: 12); `None`
/// for a type this reader does not know or a width that overflows.
pub fn item_size(descr: &str) -> Option<usize> {
    if descr.starts_with('>') {
        return None;
    }
    match descr.trim_start_matches(['<', '|', '=']) {
        "f4" | "i4" => Some(4),
        "f8" | "i8" => Some(8),
        "u1" | "b1" => Some(1),
        k if k.starts_with('U') => k[1..].parse::<usize>().ok()?.checked_mul(4),
        k if k.starts_with('S') => k[1..].parse::<usize>().ok(),
        _ => None,
    }
}
