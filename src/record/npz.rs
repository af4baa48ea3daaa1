//! Sparse weight files: `.npz` archives exactly as `scipy.sparse.save_npz`
//! writes a CSR matrix, so `scipy.sparse.load_npz` reads them.
//!
//! Members (each a `.npy` file): `indices.npy` (int32 `[nnz]`), `indptr.npy`
//! (int32 `[rows + 1]`), `format.npy` (0-d `|S3` `b'csr'`, what scipy
//! writes), `shape.npy` (int64 `[2]`: sink nodes, source nodes) and
//! `data.npy` (float32 `[nnz]`), deflated like `save_npz`'s default
//! `compressed=True`. [`read_csr_npz`] also accepts int64 indices, float64
//! data, a unicode `format` and stored (uncompressed) archives.

use super::npy::{self, NpyAny, NpyData, NpyError};
use crate::csr::Csr;
use std::fs::File;
use std::io::{self, Cursor, Read, Write};
use std::path::{Path, PathBuf};
use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, ZipArchive, ZipWriter};

/// Errors of `.npz` reading and writing.
#[derive(Debug, thiserror::Error)]
pub enum NpzError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("{path}: {source}")]
    Zip {
        path: PathBuf,
        #[source]
        source: zip::result::ZipError,
    },
    #[error("{path}: member {member}: {source}")]
    Npy {
        path: PathBuf,
        member: String,
        #[source]
        source: NpyError,
    },
    #[error("{path}: not a CSR matrix file: {reason}")]
    Invalid { path: PathBuf, reason: String },
}

/// A CSR matrix as stored in a weight file: rows = sink nodes, columns =
/// source nodes.
#[derive(Clone, Debug, PartialEq)]
pub struct CsrFile {
    pub rows: usize,
    pub cols: usize,
    pub indptr: Vec<u32>,
    pub indices: Vec<u32>,
    pub data: Vec<f32>,
}

impl CsrFile {
    /// Number of stored links.
    pub fn nnz(&self) -> usize {
        self.indices.len()
    }

    /// Into the crate's [`Csr`] without copying.
    pub fn into_csr(self) -> Csr {
        Csr {
            rows: self.rows,
            cols: self.cols,
            row_ptr: self.indptr.into(),
            col_idx: self.indices.into(),
            weights: self.data,
        }
    }
}

impl From<&Csr> for CsrFile {
    fn from(m: &Csr) -> Self {
        CsrFile {
            rows: m.rows,
            cols: m.cols,
            indptr: m.row_ptr.to_vec(),
            indices: m.col_idx.to_vec(),
            data: m.weights.clone(),
        }
    }
}

/// Whether members are deflated (scipy's default) or stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum NpzCompression {
    #[default]
    Deflate,
    Store,
}

/// `.npy` bytes of a 0-d `|S` byte-string array, what scipy stores as
/// `format` (`matrix.format.encode('ascii')`).
fn bytes_scalar(s: &str) -> Vec<u8> {
    let mut out = npy::header(&format!("|S{}", s.len().max(1)), &[]);
    out.extend_from_slice(s.as_bytes());
    if s.is_empty() {
        out.push(0);
    }
    out
}

fn invalid(path: &Path, reason: impl Into<String>) -> NpzError {
    NpzError::Invalid {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// Checks the CSR invariants: `indptr` of `rows + 1` non-decreasing offsets
/// from 0 to `nnz`, every index below `cols`, as many weights as indices.
fn check(
    path: &Path,
    rows: usize,
    cols: usize,
    indptr: &[u32],
    indices: &[u32],
    data: &[f32],
) -> Result<(), NpzError> {
    if indptr.len() != rows + 1 {
        return Err(invalid(
            path,
            format!("indptr has {} entries for {rows} rows", indptr.len()),
        ));
    }
    if indices.len() != data.len() {
        return Err(invalid(
            path,
            format!("{} indices but {} weights", indices.len(), data.len()),
        ));
    }
    if indptr[0] != 0 || indptr[rows] as usize != indices.len() {
        return Err(invalid(path, "indptr does not span the links"));
    }
    if indptr.windows(2).any(|w| w[1] < w[0]) {
        return Err(invalid(path, "indptr decreases"));
    }
    if let Some(&c) = indices.iter().find(|&&c| c as usize >= cols) {
        return Err(invalid(path, format!("column {c} outside {cols} columns")));
    }
    Ok(())
}

/// Writes a CSR matrix of shape `[rows, cols]` as scipy's `save_npz` does
/// (deflated), through a temporary file and a rename.
pub fn write_csr_npz(
    path: &Path,
    rows: usize,
    cols: usize,
    indptr: &[u32],
    indices: &[u32],
    data: &[f32],
) -> Result<(), NpzError> {
    write_csr_npz_with(
        path,
        rows,
        cols,
        indptr,
        indices,
        data,
        NpzCompression::Deflate,
    )
}

/// [`write_csr_npz`] for a [`Csr`].
pub fn write_csr(path: &Path, m: &Csr) -> Result<(), NpzError> {
    write_csr_npz(path, m.rows, m.cols, &m.row_ptr, &m.col_idx, &m.weights)
}

/// [`write_csr_npz`] with a choice of compression.
pub fn write_csr_npz_with(
    path: &Path,
    rows: usize,
    cols: usize,
    indptr: &[u32],
    indices: &[u32],
    data: &[f32],
    compression: NpzCompression,
) -> Result<(), NpzError> {
    check(path, rows, cols, indptr, indices, data)?;
    let npy_err = |member: &str, source| NpzError::Npy {
        path: path.to_path_buf(),
        member: member.into(),
        source,
    };
    let to_i32 = |v: &[u32], member: &str| -> Result<Vec<i32>, NpzError> {
        v.iter()
            .map(|&x| i32::try_from(x))
            .collect::<Result<_, _>>()
            .map_err(|_| invalid(path, format!("{member} exceeds int32")))
    };
    let indices32 = to_i32(indices, "indices")?;
    let indptr32 = to_i32(indptr, "indptr")?;
    // scipy's order: indices, indptr, format, shape, data.
    let members: Vec<(&str, Vec<u8>)> = vec![
        (
            "indices.npy",
            npy::encode(&[indices32.len()], &indices32).map_err(|e| npy_err("indices", e))?,
        ),
        (
            "indptr.npy",
            npy::encode(&[indptr32.len()], &indptr32).map_err(|e| npy_err("indptr", e))?,
        ),
        ("format.npy", bytes_scalar("csr")),
        (
            "shape.npy",
            npy::encode(&[2], &[rows as i64, cols as i64]).map_err(|e| npy_err("shape", e))?,
        ),
        (
            "data.npy",
            npy::encode(&[data.len()], data).map_err(|e| npy_err("data", e))?,
        ),
    ];
    let method = match compression {
        NpzCompression::Deflate => CompressionMethod::Deflated,
        NpzCompression::Store => CompressionMethod::Stored,
    };
    let zip_err = |source| NpzError::Zip {
        path: path.to_path_buf(),
        source,
    };
    let mut zip = ZipWriter::new(Cursor::new(Vec::new()));
    for (name, bytes) in &members {
        let opts = SimpleFileOptions::default()
            .compression_method(method)
            .large_file(bytes.len() as u64 >= u32::MAX as u64);
        zip.start_file(*name, opts).map_err(zip_err)?;
        zip.write_all(bytes).map_err(|e| NpzError::Io {
            path: path.to_path_buf(),
            source: e,
        })?;
    }
    let buf = zip.finish().map_err(zip_err)?.into_inner();
    npy::write_atomic(path, &buf).map_err(|e| NpzError::Io {
        path: path.to_path_buf(),
        source: e,
    })
}

/// Deflate expands a stream at most about 1032-fold; a member declaring
/// more than this many bytes per compressed byte lies about its size.
const MAX_DEFLATE_RATIO: u64 = 1032;

/// An open `.npz` whose members are read with their declared sizes checked
/// before anything is allocated.
struct NpzReader<'p> {
    path: &'p Path,
    zip: ZipArchive<File>,
    file_len: u64,
    max_member_bytes: u64,
}

impl<'p> NpzReader<'p> {
    fn open(path: &'p Path, max_member_bytes: u64) -> Result<Self, NpzError> {
        let io = |e| NpzError::Io {
            path: path.to_path_buf(),
            source: e,
        };
        let file = File::open(path).map_err(io)?;
        let file_len = file.metadata().map_err(io)?.len();
        let zip = ZipArchive::new(file).map_err(|e| NpzError::Zip {
            path: path.to_path_buf(),
            source: e,
        })?;
        Ok(NpzReader {
            path,
            zip,
            file_len,
            max_member_bytes,
        })
    }

    /// Member `NAME.npy`, decoded. Its declared size must agree with its
    /// compressed size, the file's length and the reader's limit.
    fn member(&mut self, name: &str) -> Result<NpyAny, NpzError> {
        let path = self.path;
        let mut f = self
            .zip
            .by_name(&format!("{name}.npy"))
            .map_err(|_| invalid(path, format!("no {name} member")))?;
        let (declared, compressed) = (f.size(), f.compressed_size());
        if compressed > self.file_len {
            return Err(invalid(
                path,
                format!(
                    "member {name} claims {compressed} compressed bytes in a file of {}",
                    self.file_len
                ),
            ));
        }
        let bound = match f.compression() {
            CompressionMethod::Stored => compressed,
            _ => compressed
                .saturating_mul(MAX_DEFLATE_RATIO)
                .saturating_add(1024),
        };
        if declared > bound {
            return Err(invalid(
                path,
                format!(
                    "member {name} declares {} from {compressed} compressed bytes, \
                     more than they can hold",
                    npy::fmt_bytes(declared)
                ),
            ));
        }
        if declared > self.max_member_bytes {
            return Err(invalid(
                path,
                format!(
                    "member {name} needs {}, more than the {} allowed here",
                    npy::fmt_bytes(declared),
                    npy::fmt_bytes(self.max_member_bytes)
                ),
            ));
        }
        let mut bytes = Vec::with_capacity(declared as usize);
        (&mut f)
            .take(declared.saturating_add(1))
            .read_to_end(&mut bytes)
            .map_err(|e| NpzError::Io {
                path: path.to_path_buf(),
                source: e,
            })?;
        if bytes.len() as u64 > declared {
            return Err(invalid(
                path,
                format!("member {name} holds more than the {declared} bytes it declares"),
            ));
        }
        npy::decode_any(&bytes).map_err(|e| NpzError::Npy {
            path: path.to_path_buf(),
            member: name.into(),
            source: e,
        })
    }

    /// The matrix shape `(rows, cols)`, after checking the `format` member.
    fn shape(&mut self) -> Result<(usize, usize), NpzError> {
        let path = self.path;
        let format = self.member("format")?;
        let fmt = match &format.data {
            NpyData::Unicode(v) => v.first().cloned(),
            NpyData::Bytes(v) => v.first().map(|b| String::from_utf8_lossy(b).into_owned()),
            _ => None,
        }
        .ok_or_else(|| invalid(path, "format is not a string"))?;
        if fmt != "csr" {
            return Err(invalid(path, format!("format is {fmt:?}, not \"csr\"")));
        }
        let shape = self.member("shape")?;
        let shape: Vec<i64> = match shape.data {
            NpyData::I64(v) => v,
            NpyData::I32(v) => v.into_iter().map(i64::from).collect(),
            _ => return Err(invalid(path, "shape is not an integer array")),
        };
        if shape.len() != 2 || shape.iter().any(|&d| d < 0) {
            return Err(invalid(path, format!("shape {shape:?} is not 2-d")));
        }
        let dim = |d: i64| {
            usize::try_from(d).map_err(|_| invalid(path, format!("shape {shape:?} is too large")))
        };
        Ok((dim(shape[0])?, dim(shape[1])?))
    }
}

/// Reads a CSR `.npz` written by [`write_csr_npz`] or `scipy.sparse.save_npz`.
/// Every member's declared size is checked against its compressed size and
/// the file's length before it is read, so a small hostile file cannot ask
/// for a huge allocation.
pub fn read_csr_npz(path: &Path) -> Result<CsrFile, NpzError> {
    read_csr_npz_limited(path, u64::MAX)
}

/// The `(rows, cols)` shape of a CSR `.npz`, reading only its `format` and
/// `shape` members (to size what a caller will allocate before reading the
/// rest).
pub fn read_csr_shape(path: &Path) -> Result<(usize, usize), NpzError> {
    NpzReader::open(path, u64::MAX)?.shape()
}

/// [`read_csr_npz`], refusing any member whose data would take more than
/// `max_member_bytes`.
pub fn read_csr_npz_limited(path: &Path, max_member_bytes: u64) -> Result<CsrFile, NpzError> {
    let mut zip = NpzReader::open(path, max_member_bytes)?;
    let (rows, cols) = zip.shape()?;
    let to_u32 = |a: NpyAny, name: &str| -> Result<Vec<u32>, NpzError> {
        let bad = || invalid(path, format!("{name} is not a non-negative int32 array"));
        match a.data {
            NpyData::I32(v) => v
                .into_iter()
                .map(|x| u32::try_from(x).map_err(|_| bad()))
                .collect(),
            NpyData::I64(v) => v
                .into_iter()
                .map(|x| u32::try_from(x).map_err(|_| bad()))
                .collect(),
            _ => Err(bad()),
        }
    };
    let indptr = to_u32(zip.member("indptr")?, "indptr")?;
    let indices = to_u32(zip.member("indices")?, "indices")?;
    let data = match zip.member("data")?.data {
        NpyData::F32(v) => v,
        NpyData::F64(v) => v.into_iter().map(|x| x as f32).collect(),
        _ => return Err(invalid(path, "data is not a float array")),
    };
    check(path, rows, cols, &indptr, &indices, &data)?;
    Ok(CsrFile {
        rows,
        cols,
        indptr,
        indices,
        data,
    })
}
