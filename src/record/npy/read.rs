//! Headers and data back from bytes and files, checked before anything
//! is allocated.

use super::{
    checked_element_count, element_count, fmt_bytes, item_size, NpyAny, NpyArray, NpyData,
    NpyElement, NpyError, MAGIC,
};
use std::fs::{self, File};
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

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
