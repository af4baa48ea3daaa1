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

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Read, Seek, SeekFrom, Write};
use std::marker::PhantomData;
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
fn header_padded(descr: &str, shape: &[usize], min_total: usize) -> Vec<u8> {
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

/// Parses a header: `(descr, fortran_order, shape, data offset)`.
fn parse_header(bytes: &[u8]) -> Result<(String, bool, Vec<usize>, usize), NpyError> {
    let bad = |m: &str| NpyError::Format(m.to_string());
    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err(bad("missing magic string"));
    }
    let (len, start) = match bytes[6] {
        1 => (u16::from_le_bytes([bytes[8], bytes[9]]) as usize, 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err(bad("truncated header"));
            }
            (
                u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]) as usize,
                12,
            )
        }
        v => return Err(NpyError::Format(format!("unknown version {v}"))),
    };
    let end = start + len;
    if bytes.len() < end {
        return Err(bad("truncated header"));
    }
    let text = std::str::from_utf8(&bytes[start..end]).map_err(|_| bad("header not text"))?;
    let descr = dict_value(text, "descr")
        .and_then(|v| {
            let v = v.trim();
            let q = v.chars().next()?;
            if q != '\'' && q != '"' {
                return None;
            }
            let rest = &v[1..];
            Some(rest[..rest.find(q)?].to_string())
        })
        .ok_or_else(|| bad("no descr"))?;
    let fortran = dict_value(text, "fortran_order")
        .map(|v| v.trim_start().starts_with("True"))
        .ok_or_else(|| bad("no fortran_order"))?;
    let shape_text = dict_value(text, "shape").ok_or_else(|| bad("no shape"))?;
    let shape_text = shape_text.trim_start();
    if !shape_text.starts_with('(') {
        return Err(bad("shape is not a tuple"));
    }
    let close = shape_text
        .find(')')
        .ok_or_else(|| bad("shape is not a tuple"))?;
    let shape = shape_text[1..close]
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.trim_end_matches('L').parse::<usize>())
        .collect::<Result<Vec<_>, _>>()
        .map_err(|_| bad("bad shape"))?;
    if checked_element_count(&shape).is_none() {
        return Err(NpyError::Format(format!(
            "shape {shape:?} has more elements than memory can address"
        )));
    }
    Ok((descr, fortran, shape, end))
}

/// The text after `'key':` in a header dictionary.
fn dict_value<'a>(text: &'a str, key: &str) -> Option<&'a str> {
    for q in ['\'', '"'] {
        let pat = format!("{q}{key}{q}");
        if let Some(i) = text.find(&pat) {
            let rest = &text[i + pat.len()..];
            let colon = rest.find(':')?;
            return Some(&rest[colon + 1..]);
        }
    }
    None
}

/// Reverses C-order data of `shape` stored in Fortran order.
fn fortran_to_c<T: Copy>(shape: &[usize], data: Vec<T>) -> Vec<T> {
    if shape.len() < 2 {
        return data;
    }
    let n = data.len();
    let mut out = Vec::with_capacity(n);
    // Fortran strides: first index fastest.
    let mut fstride = vec![1usize; shape.len()];
    for d in 1..shape.len() {
        fstride[d] = fstride[d - 1] * shape[d - 1];
    }
    let mut idx = vec![0usize; shape.len()];
    for _ in 0..n {
        let off: usize = idx.iter().zip(&fstride).map(|(i, s)| i * s).sum();
        out.push(data[off]);
        for d in (0..shape.len()).rev() {
            idx[d] += 1;
            if idx[d] < shape[d] {
                break;
            }
            idx[d] = 0;
        }
    }
    out
}

/// Decodes a whole `.npy` file of any supported type.
pub fn decode_any(bytes: &[u8]) -> Result<NpyAny, NpyError> {
    let (descr, fortran, shape, offset) = parse_header(bytes)?;
    let data = decode_data(&descr, fortran, &shape, &bytes[offset..])?;
    Ok(NpyAny { descr, shape, data })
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

/// The data of an array of `shape` stored as `descr` at the start of
/// `body` (C order, or Fortran order when `fortran`). Allocates only after
/// checking that `body` holds every byte the shape declares.
fn decode_data(
    descr: &str,
    fortran: bool,
    shape: &[usize],
    body: &[u8],
) -> Result<NpyData, NpyError> {
    let n = checked_element_count(shape)
        .ok_or_else(|| NpyError::Format(format!("shape {shape:?} is too large")))?;
    let kind = descr.trim_start_matches(['<', '|', '=']);
    if descr.starts_with('>') {
        return Err(NpyError::Dtype(descr.to_string()));
    }
    let need = |size: usize| -> Result<&[u8], NpyError> {
        let len = n
            .checked_mul(size)
            .ok_or_else(|| NpyError::Format(format!("shape {shape:?} of {descr} is too large")))?;
        body.get(..len).ok_or_else(|| {
            NpyError::Format(format!(
                "data truncated: shape {shape:?} of {descr} needs {}, the file holds {}",
                fmt_bytes(len as u64),
                fmt_bytes(body.len() as u64)
            ))
        })
    };
    macro_rules! numeric {
        ($t:ty, $variant:ident) => {{
            const S: usize = std::mem::size_of::<$t>();
            let raw = need(S)?;
            let v: Vec<$t> = raw
                .chunks_exact(S)
                .map(|c| <$t>::from_le_bytes(c.try_into().unwrap()))
                .collect();
            NpyData::$variant(if fortran { fortran_to_c(shape, v) } else { v })
        }};
    }
    let data = match kind {
        "f4" => numeric!(f32, F32),
        "f8" => numeric!(f64, F64),
        "i4" => numeric!(i32, I32),
        "i8" => numeric!(i64, I64),
        "u1" => numeric!(u8, U8),
        "b1" => {
            let raw = need(1)?;
            NpyData::Bool(raw.iter().map(|&b| b != 0).collect())
        }
        k if k.starts_with('U') => {
            let w: usize = k[1..]
                .parse()
                .map_err(|_| NpyError::Dtype(descr.to_string()))?;
            let raw = need(
                w.checked_mul(4)
                    .ok_or_else(|| NpyError::Dtype(descr.to_string()))?,
            )?;
            let strings = raw
                .chunks_exact(4 * w.max(1))
                .take(n)
                .map(|c| {
                    c.chunks_exact(4)
                        .map(|b| u32::from_le_bytes(b.try_into().unwrap()))
                        .take_while(|&u| u != 0)
                        .filter_map(char::from_u32)
                        .collect::<String>()
                })
                .collect();
            NpyData::Unicode(strings)
        }
        k if k.starts_with('S') => {
            let w: usize = k[1..]
                .parse()
                .map_err(|_| NpyError::Dtype(descr.to_string()))?;
            let raw = need(w)?;
            let strings = raw
                .chunks_exact(w.max(1))
                .take(n)
                .map(|c| {
                    let end = c.iter().rposition(|&b| b != 0).map_or(0, |i| i + 1);
                    c[..end].to_vec()
                })
                .collect();
            NpyData::Bytes(strings)
        }
        _ => return Err(NpyError::Dtype(descr.to_string())),
    };
    Ok(data)
}

/// Decodes a whole `.npy` file, converting its values to `T`.
pub fn decode<T: NpyElement>(bytes: &[u8]) -> Result<NpyArray<T>, NpyError> {
    let any = decode_any(bytes)?;
    let descr = any.descr.clone();
    let data = T::from_data(any.data).ok_or(NpyError::Dtype(descr))?;
    Ok(NpyArray {
        shape: any.shape,
        data,
    })
}

/// Reads a `.npy` file, converting its values to `T`.
pub fn read_npy<T: NpyElement>(path: &Path) -> Result<NpyArray<T>, NpyError> {
    let bytes = fs::read(path).map_err(|e| NpyError::io(path, e))?;
    decode(&bytes)
}

/// Header size an appender reserves: room for the largest frame count.
fn appender_header(descr: &str, frame_shape: &[usize], frames: u64) -> Vec<u8> {
    let mut max_shape = vec![usize::MAX];
    max_shape.extend_from_slice(frame_shape);
    let room = header_padded(descr, &max_shape, 128).len();
    let mut shape = vec![frames as usize];
    shape.extend_from_slice(frame_shape);
    let h = header_padded(descr, &shape, room);
    debug_assert_eq!(h.len(), room);
    h
}

/// A `.npy` file of shape `[frames, ...frame_shape]` that grows frame by
/// frame and loads at any moment with the frames last flushed.
pub struct NpyAppender<T: NpyElement> {
    path: PathBuf,
    out: BufWriter<File>,
    frame_shape: Vec<usize>,
    frame_len: usize,
    /// Frames handed to [`NpyAppender::append`].
    frames: u64,
    /// Frames the header on disk counts.
    flushed: u64,
    scratch: Vec<u8>,
    _t: PhantomData<T>,
}

impl<T: NpyElement> NpyAppender<T> {
    /// Creates (or truncates) `path` with zero frames.
    pub fn create(path: &Path, frame_shape: &[usize]) -> Result<Self, NpyError> {
        let file = OpenOptions::new()
            .create(true)
            .write(true)
            .truncate(true)
            .open(path)
            .map_err(|e| NpyError::io(path, e))?;
        let mut out = BufWriter::with_capacity(1 << 16, file);
        let h = appender_header(T::DESCR, frame_shape, 0);
        out.write_all(&h)
            .and_then(|_| out.flush())
            .map_err(|e| NpyError::io(path, e))?;
        Ok(NpyAppender {
            path: path.to_path_buf(),
            out,
            frame_shape: frame_shape.to_vec(),
            frame_len: element_count(frame_shape),
            frames: 0,
            flushed: 0,
            scratch: Vec::new(),
            _t: PhantomData,
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Shape of one frame.
    pub fn frame_shape(&self) -> &[usize] {
        &self.frame_shape
    }

    /// Frames appended so far (flushed or not).
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Appends one frame of `frame_shape` values (C order). The header is
    /// updated by the next [`NpyAppender::flush`].
    pub fn append(&mut self, frame: &[T]) -> Result<(), NpyError> {
        if frame.len() != self.frame_len {
            return Err(NpyError::Shape {
                shape: self.frame_shape.clone(),
                expected: self.frame_len,
                got: frame.len(),
            });
        }
        self.scratch.clear();
        T::extend_le(frame, &mut self.scratch);
        self.out
            .write_all(&self.scratch)
            .map_err(|e| NpyError::io(&self.path, e))?;
        self.frames += 1;
        Ok(())
    }

    /// Frames the header on disk counts.
    pub fn committed(&self) -> u64 {
        self.flushed
    }

    /// Writes every appended frame to the file, then rewrites the header's
    /// frame count, so the file on disk is a consistent array.
    pub fn flush(&mut self) -> Result<(), NpyError> {
        self.write_frames()?;
        self.commit()
    }

    /// Puts the appended frames' bytes into the file; the header still
    /// counts the frames of the last [`commit`](Self::commit).
    pub fn write_frames(&mut self) -> Result<(), NpyError> {
        let path = self.path.clone();
        self.out.flush().map_err(|e| NpyError::io(&path, e))
    }

    /// Rewrites the header to count every frame written. Call after
    /// [`write_frames`](Self::write_frames) succeeded.
    pub fn commit(&mut self) -> Result<(), NpyError> {
        if self.flushed == self.frames {
            return Ok(());
        }
        self.write_header(self.frames)?;
        self.flushed = self.frames;
        Ok(())
    }

    /// Whole frames the file holds now, after trying to write out what is
    /// buffered (which may fail half-way on a full disk).
    pub fn frames_on_disk(&mut self) -> u64 {
        let _ = self.out.flush();
        let header = appender_header(T::DESCR, &self.frame_shape, 0).len() as u64;
        let frame_bytes = (self.frame_len * std::mem::size_of::<T>()).max(1) as u64;
        let len = self.out.get_ref().metadata().map_or(0, |m| m.len());
        (len.saturating_sub(header) / frame_bytes).min(self.frames)
    }

    /// Goes back to `frames` whole frames (at most those the file holds,
    /// see [`frames_on_disk`](Self::frames_on_disk)): drops what is
    /// buffered, rewrites the header and cuts the file after the last of
    /// them. After a write error this leaves a file that agrees with its
    /// siblings; neither step needs free space.
    pub fn roll_back(&mut self, frames: u64) -> Result<(), NpyError> {
        let path = self.path.clone();
        let io = |e| NpyError::io(&path, e);
        let frames = frames.min(self.frames);
        // Discard the buffer without writing it (into_parts does not flush).
        let file = self.out.get_ref().try_clone().map_err(io)?;
        let old = std::mem::replace(&mut self.out, BufWriter::with_capacity(1 << 16, file));
        drop(old.into_parts());
        self.write_header(frames)?;
        let header = appender_header(T::DESCR, &self.frame_shape, frames).len() as u64;
        let bytes = header + frames * (self.frame_len * std::mem::size_of::<T>()) as u64;
        let file = self.out.get_mut();
        file.set_len(bytes).map_err(io)?;
        file.seek(SeekFrom::End(0)).map_err(io)?;
        self.frames = frames;
        self.flushed = frames;
        Ok(())
    }

    fn write_header(&mut self, frames: u64) -> Result<(), NpyError> {
        let path = self.path.clone();
        let io = |e| NpyError::io(&path, e);
        let h = appender_header(T::DESCR, &self.frame_shape, frames);
        let file = self.out.get_mut();
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        file.write_all(&h).map_err(io)?;
        file.seek(SeekFrom::End(0)).map_err(io)?;
        Ok(())
    }

    /// Flushes and asks the OS to put the file on disk.
    pub fn finish(mut self) -> Result<(), NpyError> {
        self.flush()?;
        self.out
            .get_ref()
            .sync_all()
            .map_err(|e| NpyError::io(&self.path, e))
    }
}

/// An appender dropped on its own commits what it holds. Files that must
/// agree with each other (a recording) are flushed or rolled back together
/// by their owner before they drop, which leaves this nothing to do.
impl<T: NpyElement> Drop for NpyAppender<T> {
    fn drop(&mut self) {
        let _ = self.flush();
    }
}

/// Reads the frame count a header on disk states, without reading the data
/// (to check an appender's file while it grows).
pub fn read_shape(path: &Path) -> Result<Vec<usize>, NpyError> {
    Ok(read_header(path)?.shape)
}

/// The longest header [`read_header`] reads (numpy writes a few hundred
/// bytes; nsp's appender 128).
pub const MAX_HEADER_BYTES: usize = 1 << 20;

/// What a `.npy` file's header says, read without its data.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NpyHeader {
    /// The type descriptor, e.g. `<f4`.
    pub descr: String,
    pub fortran_order: bool,
    pub shape: Vec<usize>,
    /// Where the data starts.
    pub data_offset: u64,
    /// The length of the whole file.
    pub file_len: u64,
}

impl NpyHeader {
    /// Bytes of data the header declares; `None` for an unknown type or a
    /// size that overflows.
    pub fn data_len(&self) -> Option<u64> {
        let n = checked_element_count(&self.shape)? as u64;
        n.checked_mul(item_size(&self.descr)? as u64)
    }

    /// Bytes after the header.
    pub fn held(&self) -> u64 {
        self.file_len.saturating_sub(self.data_offset)
    }

    /// Checks that the type is known and the file holds every byte of data
    /// the header declares (a file an appender is still growing holds
    /// more, never less).
    pub fn check_complete(&self, path: &Path) -> Result<(), NpyError> {
        let item = item_size(&self.descr).ok_or_else(|| NpyError::Dtype(self.descr.clone()))?;
        let need = self.data_len().ok_or_else(|| {
            NpyError::Truncated(format!(
                "{}: shape {:?} of {} is too large",
                path.display(),
                self.shape,
                self.descr
            ))
        })?;
        if need > self.held() {
            return Err(NpyError::Truncated(format!(
                "{}: data truncated: the header declares shape {:?} of {} ({item} bytes each), \
                 which needs {}, but the file holds {} after its {}-byte header",
                path.display(),
                self.shape,
                self.descr,
                fmt_bytes(need),
                fmt_bytes(self.held()),
                self.data_offset
            )));
        }
        Ok(())
    }
}

/// Reads and parses the header of a `.npy` file, reading no data: the
/// header's declared length is checked against the file's length and
/// [`MAX_HEADER_BYTES`] before anything is allocated.
pub fn read_header(path: &Path) -> Result<NpyHeader, NpyError> {
    let io = |e| NpyError::io(path, e);
    let mut f = File::open(path).map_err(io)?;
    let file_len = f.metadata().map_err(io)?.len();
    let mut head = Vec::with_capacity(12);
    (&mut f).take(12).read_to_end(&mut head).map_err(io)?;
    if head.len() < 10 || &head[..6] != MAGIC {
        return Err(NpyError::Format("missing magic string".into()));
    }
    let (len, start) = match head[6] {
        1 => (u16::from_le_bytes([head[8], head[9]]) as u64, 10u64),
        2 | 3 if head.len() == 12 => (
            u32::from_le_bytes([head[8], head[9], head[10], head[11]]) as u64,
            12,
        ),
        2 | 3 => return Err(NpyError::Format("truncated header".into())),
        v => return Err(NpyError::Format(format!("unknown version {v}"))),
    };
    let total = start + len;
    if total > file_len {
        return Err(NpyError::Format(format!(
            "truncated header: it declares {} bytes, the file has {file_len}",
            total
        )));
    }
    if total > MAX_HEADER_BYTES as u64 {
        return Err(NpyError::Format(format!(
            "a header of {} is longer than any .npy header ({} at most)",
            fmt_bytes(total),
            fmt_bytes(MAX_HEADER_BYTES as u64)
        )));
    }
    let mut all = Vec::with_capacity(total as usize);
    f.seek(SeekFrom::Start(0)).map_err(io)?;
    (&mut f).take(total).read_to_end(&mut all).map_err(io)?;
    if (all.len() as u64) < total {
        return Err(NpyError::Format("truncated header".into()));
    }
    let (descr, fortran_order, shape, end) = parse_header(&all)?;
    Ok(NpyHeader {
        descr,
        fortran_order,
        shape,
        data_offset: end as u64,
        file_len,
    })
}

/// Reads frame `index` (along the first dimension) of a `.npy` file whose
/// header is `header`, converting its values to `T`: only that frame's
/// bytes are read, after checking that the file holds all the data its
/// header declares.
pub fn read_frame<T: NpyElement>(
    path: &Path,
    header: &NpyHeader,
    index: usize,
) -> Result<Vec<T>, NpyError> {
    header.check_complete(path)?;
    let Some((&frames, frame_shape)) = header.shape.split_first() else {
        return Err(NpyError::Format(format!(
            "{}: a 0-d array has no frames",
            path.display()
        )));
    };
    if index >= frames {
        return Err(NpyError::Format(format!(
            "{}: frame {index} of {frames}",
            path.display()
        )));
    }
    let values = if header.fortran_order && !frame_shape.is_empty() {
        // A frame is not contiguous: read the whole array (at most the
        // file's length), which comes back in C order.
        let a = read_npy::<T>(path)?;
        let n = element_count(frame_shape);
        a.data
            .get(index * n..(index + 1) * n)
            .map(<[T]>::to_vec)
            .unwrap_or_default()
    } else {
        // check_complete bounded every product here by the file's length.
        let item = item_size(&header.descr).unwrap_or(1) as u64;
        let n = element_count(frame_shape);
        let bytes = n as u64 * item;
        let mut f = File::open(path).map_err(|e| NpyError::io(path, e))?;
        f.seek(SeekFrom::Start(header.data_offset + index as u64 * bytes))
            .map_err(|e| NpyError::io(path, e))?;
        let mut raw = Vec::with_capacity(bytes as usize);
        f.take(bytes)
            .read_to_end(&mut raw)
            .map_err(|e| NpyError::io(path, e))?;
        let data = decode_data(&header.descr, false, &[n], &raw)?;
        T::from_data(data).ok_or_else(|| NpyError::Dtype(header.descr.clone()))?
    };
    Ok(values)
}
