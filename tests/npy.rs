//! `.npy` and `.npz` files: round trips, the appender's crash consistency,
//! and the exact layout `numpy.load` / `scipy.sparse.load_npz` expect.

mod common;

use common::cli::scratch;

use nsp::csr::Csr;
use nsp::record::npy::{self, NpyAppender, NpyData};
use nsp::record::npz::{self, CsrFile, NpzCompression};
use std::io::{Read, Write};
use std::path::PathBuf;

#[test]
fn f32_and_i64_round_trip_any_shape() {
    let d = scratch("rt");
    let p = d.join("a.npy");
    let vals: Vec<f32> = (0..24).map(|i| i as f32 * 0.5 - 3.0).collect();
    npy::write_f32(&p, &[2, 3, 4], &vals).unwrap();
    let back = npy::read_npy::<f32>(&p).unwrap();
    assert_eq!(back.shape, vec![2, 3, 4]);
    assert_eq!(back.data, vals);

    let q = d.join("c.npy");
    let cycles: Vec<i64> = vec![0, 2, 4, -7, i64::MAX];
    npy::write_i64(&q, &[5], &cycles).unwrap();
    let back = npy::read_npy::<i64>(&q).unwrap();
    assert_eq!(back.shape, vec![5]);
    assert_eq!(back.data, cycles);

    // 0-d and empty arrays.
    npy::write_f32(&p, &[], &[1.5]).unwrap();
    let back = npy::read_npy::<f32>(&p).unwrap();
    assert!(back.shape.is_empty());
    assert_eq!(back.data, vec![1.5]);
    npy::write_f32(&p, &[0, 3], &[]).unwrap();
    assert_eq!(npy::read_npy::<f32>(&p).unwrap().shape, vec![0, 3]);
    // No temporary file is left behind.
    let names: Vec<_> = std::fs::read_dir(&d).unwrap().collect();
    assert_eq!(names.len(), 2);
}

#[test]
fn header_is_numpy_format_1_0() {
    let bytes = npy::encode(&[3, 1], &[1.0f32, 2.0, 3.0]).unwrap();
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00");
    let hlen = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    assert_eq!((10 + hlen) % 64, 0, "header padded to 64 bytes");
    let text = std::str::from_utf8(&bytes[10..10 + hlen]).unwrap();
    assert!(text.starts_with("{'descr': '<f4', 'fortran_order': False, 'shape': (3, 1), }"));
    assert!(text.ends_with('\n'));
    assert_eq!(bytes.len(), 10 + hlen + 12);
    assert_eq!(&bytes[10 + hlen..10 + hlen + 4], &1.0f32.to_le_bytes());
    // One-element tuples keep their comma.
    let one = npy::encode(&[7], &[0i64; 7]).unwrap();
    assert!(String::from_utf8_lossy(&one).contains("'shape': (7,)"));
    assert!(String::from_utf8_lossy(&one).contains("'<i8'"));
}

#[test]
fn shape_mismatch_is_an_error() {
    let e = npy::encode(&[2, 2], &[1.0f32; 3]).unwrap_err();
    assert!(e.to_string().contains("needs 4"), "{e}");
}

#[test]
fn appender_grows_and_loads_with_flushed_frames_only() {
    let d = scratch("app");
    let p = d.join("visual.output.npy");
    let mut app = NpyAppender::<f32>::create(&p, &[2, 3]).unwrap();
    // Fresh file: a valid empty array.
    let empty = npy::read_npy::<f32>(&p).unwrap();
    assert_eq!(empty.shape, vec![0, 2, 3]);
    let header_len = std::fs::metadata(&p).unwrap().len();
    assert_eq!(header_len % 64, 0);

    for f in 0..3 {
        let frame: Vec<f32> = (0..6).map(|i| (f * 10 + i) as f32).collect();
        app.append(&frame).unwrap();
    }
    app.flush().unwrap();
    let a = npy::read_npy::<f32>(&p).unwrap();
    assert_eq!(a.shape, vec![3, 2, 3]);
    assert_eq!(a.data[6..12], [10.0, 11.0, 12.0, 13.0, 14.0, 15.0]);
    assert_eq!(npy::read_shape(&p).unwrap(), vec![3, 2, 3]);

    // Frames appended but not flushed: the file still reads as 3 frames
    // (the header is rewritten only after the data, and trailing bytes,
    // even a partial frame, are ignored).
    for _ in 0..5 {
        app.append(&[9.0; 6]).unwrap();
    }
    let snapshot = std::fs::read(&p).unwrap();
    let partial = &snapshot[..snapshot.len().min(header_len as usize + 3 * 24 + 10)];
    let a = npy::decode::<f32>(partial).unwrap();
    assert_eq!(a.shape, vec![3, 2, 3]);

    // The header never changes size, so data offsets stay put.
    app.flush().unwrap();
    let a = npy::read_npy::<f32>(&p).unwrap();
    assert_eq!(a.shape, vec![8, 2, 3]);
    assert_eq!(a.data.len(), 48);
    assert_eq!(
        std::fs::metadata(&p).unwrap().len(),
        header_len + 8 * 6 * 4,
        "header size fixed"
    );

    // Wrong frame size is refused and does not corrupt the file.
    assert!(app.append(&[1.0; 5]).is_err());
    app.finish().unwrap();
    assert_eq!(npy::read_npy::<f32>(&p).unwrap().shape, vec![8, 2, 3]);
}

#[test]
fn appender_of_scalars_writes_a_vector() {
    let d = scratch("cyc");
    let p = d.join("cycles.npy");
    {
        let mut app = NpyAppender::<i64>::create(&p, &[]).unwrap();
        for c in [0i64, 2, 4, 6] {
            app.append(&[c]).unwrap();
        }
        // Dropping flushes.
    }
    let a = npy::read_npy::<i64>(&p).unwrap();
    assert_eq!(a.shape, vec![4]);
    assert_eq!(a.data, vec![0, 2, 4, 6]);
}

#[test]
fn appender_header_has_room_for_huge_counts() {
    let d = scratch("big");
    let p = d.join("wide.npy");
    let app = NpyAppender::<f32>::create(&p, &[1000, 1000, 1000]).unwrap();
    drop(app);
    let len0 = std::fs::metadata(&p).unwrap().len();
    assert!(len0 >= 128);
    assert_eq!(npy::read_shape(&p).unwrap(), vec![0, 1000, 1000, 1000]);
}

fn sample_csr() -> Csr {
    Csr::from_rows(
        4,
        &[
            vec![(0, 0.25), (3, 1.0)],
            vec![],
            vec![(1, -0.5), (2, 0.75), (3, 0.125)],
        ],
    )
}

#[test]
fn csr_npz_round_trip_deflated_and_stored() {
    let d = scratch("npz");
    let m = sample_csr();
    for (i, c) in [NpzCompression::Deflate, NpzCompression::Store]
        .into_iter()
        .enumerate()
    {
        let p = d.join(format!("l{i}.npz"));
        npz::write_csr_npz_with(&p, 3, 4, &m.row_ptr, &m.col_idx, &m.weights, c).unwrap();
        let back = npz::read_csr_npz(&p).unwrap();
        assert_eq!(back.rows, 3);
        assert_eq!(back.cols, 4);
        assert_eq!(back.into_csr(), m);
    }
    let p = d.join("w.npz");
    npz::write_csr(&p, &m).unwrap();
    assert_eq!(npz::read_csr_npz(&p).unwrap(), CsrFile::from(&m));
}

#[test]
fn csr_npz_members_are_what_scipy_writes() {
    let d = scratch("npzlayout");
    let m = sample_csr();
    let p = d.join("w.npz");
    npz::write_csr(&p, &m).unwrap();
    let mut zip = zip::ZipArchive::new(std::fs::File::open(&p).unwrap()).unwrap();
    let names: Vec<String> = zip.file_names().map(String::from).collect();
    for want in [
        "indices.npy",
        "indptr.npy",
        "format.npy",
        "shape.npy",
        "data.npy",
    ] {
        assert!(names.iter().any(|n| n == want), "{want} missing: {names:?}");
    }
    let mut read = |name: &str| {
        let mut f = zip.by_name(name).unwrap();
        assert_eq!(f.compression(), zip::CompressionMethod::Deflated);
        let mut b = Vec::new();
        f.read_to_end(&mut b).unwrap();
        npy::decode_any(&b).unwrap()
    };
    let indices = read("indices.npy");
    assert_eq!(indices.descr, "<i4");
    assert_eq!(indices.data, NpyData::I32(vec![0, 3, 1, 2, 3]));
    let indptr = read("indptr.npy");
    assert_eq!(indptr.descr, "<i4");
    assert_eq!(indptr.data, NpyData::I32(vec![0, 2, 2, 5]));
    let shape = read("shape.npy");
    assert_eq!(shape.descr, "<i8");
    assert_eq!(shape.data, NpyData::I64(vec![3, 4]));
    let data = read("data.npy");
    assert_eq!(data.descr, "<f4");
    let format = read("format.npy");
    assert_eq!(format.descr, "|S3");
    assert!(format.shape.is_empty(), "0-d");
    assert_eq!(format.data, NpyData::Bytes(vec![b"csr".to_vec()]));
}

/// An `.npz` put together by hand, as other tools might write it.
fn handmade_npz(path: &std::path::Path, members: &[(&str, Vec<u8>)]) {
    let f = std::fs::File::create(path).unwrap();
    let mut z = zip::ZipWriter::new(f);
    for (name, bytes) in members {
        z.start_file(*name, zip::write::SimpleFileOptions::default())
            .unwrap();
        z.write_all(bytes).unwrap();
    }
    z.finish().unwrap();
}

#[test]
fn reader_accepts_int64_indices_float64_data_and_unicode_format() {
    let d = scratch("npz64");
    let p = d.join("w.npz");
    handmade_npz(
        &p,
        &[
            ("indices.npy", npy::encode(&[3], &[2i64, 0, 1]).unwrap()),
            ("indptr.npy", npy::encode(&[3], &[0i64, 1, 3]).unwrap()),
            ("format.npy", npy::encode_unicode_scalar("csr")),
            ("shape.npy", npy::encode(&[2], &[2i64, 3]).unwrap()),
            ("data.npy", npy::encode(&[3], &[0.5f64, 1.5, 2.5]).unwrap()),
        ],
    );
    let m = npz::read_csr_npz(&p).unwrap();
    assert_eq!(m.indices, vec![2, 0, 1]);
    assert_eq!(m.indptr, vec![0, 1, 3]);
    assert_eq!(m.data, vec![0.5, 1.5, 2.5]);
    assert_eq!((m.rows, m.cols), (2, 3));
}

#[test]
fn reader_rejects_broken_matrices() {
    let d = scratch("npzbad");
    let p = d.join("w.npz");
    // Column 5 outside a 3-column matrix.
    handmade_npz(
        &p,
        &[
            ("indices.npy", npy::encode(&[1], &[5i32]).unwrap()),
            ("indptr.npy", npy::encode(&[2], &[0i32, 1]).unwrap()),
            ("format.npy", npy::encode_unicode_scalar("csr")),
            ("shape.npy", npy::encode(&[2], &[1i64, 3]).unwrap()),
            ("data.npy", npy::encode(&[1], &[1.0f32]).unwrap()),
        ],
    );
    let e = npz::read_csr_npz(&p).unwrap_err();
    assert!(e.to_string().contains("column 5"), "{e}");
    // Not CSR.
    handmade_npz(
        &p,
        &[
            ("indices.npy", npy::encode(&[1], &[0i32]).unwrap()),
            ("indptr.npy", npy::encode(&[2], &[0i32, 1]).unwrap()),
            ("format.npy", npy::encode_unicode_scalar("csc")),
            ("shape.npy", npy::encode(&[2], &[1i64, 3]).unwrap()),
            ("data.npy", npy::encode(&[1], &[1.0f32]).unwrap()),
        ],
    );
    let e = npz::read_csr_npz(&p).unwrap_err();
    assert!(e.to_string().contains("csc"), "{e}");
    // Writer refuses an indptr of the wrong length.
    let e = npz::write_csr_npz(&p, 2, 3, &[0, 1], &[0], &[1.0]).unwrap_err();
    assert!(e.to_string().contains("indptr"), "{e}");
}

/// Writes sample files for a by-hand check with numpy/scipy:
/// `NSP_NPY_SAMPLES=/tmp/s cargo test --test npy -- --ignored samples`, then
/// `numpy.load` / `scipy.sparse.load_npz` each file.
#[test]
#[ignore]
fn samples_for_python() {
    let Some(dir) = std::env::var_os("NSP_NPY_SAMPLES") else {
        return;
    };
    let d = PathBuf::from(dir);
    std::fs::create_dir_all(&d).unwrap();
    let vals: Vec<f32> = (0..24).map(|i| i as f32 * 0.5).collect();
    npy::write_f32(&d.join("f32.npy"), &[2, 3, 4], &vals).unwrap();
    npy::write_i64(&d.join("i64.npy"), &[3], &[0, 2, 4]).unwrap();
    let mut app = NpyAppender::<f32>::create(&d.join("app.npy"), &[2, 2]).unwrap();
    app.append(&[1.0, 2.0, 3.0, 4.0]).unwrap();
    app.append(&[5.0, 6.0, 7.0, 8.0]).unwrap();
    app.flush().unwrap();
    app.append(&[9.0; 4]).unwrap();
    // Leave the third frame unflushed, as a killed run would.
    std::mem::forget(app);
    let m = sample_csr();
    npz::write_csr(&d.join("w.npz"), &m).unwrap();
    let mut z = nsp::record::npz::CsrFile::from(&m);
    z.rows = 3;
    npz::write_csr_npz_with(
        &d.join("stored.npz"),
        z.rows,
        z.cols,
        &z.indptr,
        &z.indices,
        &z.data,
        NpzCompression::Store,
    )
    .unwrap();
}

/// `scipy.sparse.save_npz("w.npz", csr_matrix([[0, 1.5], [2, 0]], dtype=float32))`
/// (scipy 1.17.1, numpy 2.4.6), as hex.
const SCIPY_NPZ_HEX: &[&str] = &[
    "504b03042d0000000800000021008031a387ffffffffffffffff0b001400696e64696365732e6e707901001000880000",
    "000000000048000000000000009bec17ea1b10c9c850c650ad9e925a9c5ca46ea5a06e9369a2aea3a09e965f54529498",
    "179f5f94920a12774bcc294e058a17672416a402f91a463a9a3a0ab50a14002e4606080000504b03042d000000080000",
    "00210002ecbda9ffffffffffffffff0a001400696e647074722e6e7079010010008c000000000000004c000000000000",
    "009bec17ea1b10c9c850c650ad9e925a9c5ca46ea5a06e9369a2aea3a09e965f54529498179f5f94920a12774bcc294e",
    "058a17672416a402f91ac63a9a3a0ab50a14002e062060046226200600504b03042d000000080000002100a3c37497ff",
    "ffffffffffffff0a001400666f726d61742e6e707901001000830000000000000045000000000000009bec17ea1b10c9",
    "c850c650ad9e925a9c5ca46ea5a05e136cacaea3a09e965f54529498179f5f94920a12774bcc294e058a17672416a402",
    "f91a9a3a0ab50a1401aee4e22200504b03042d000000080000002100fe48d4c0ffffffffffffffff0900140073686170",
    "652e6e707901001000900000000000000049000000000000009bec17ea1b10c9c850c650ad9e925a9c5ca46ea5a06e93",
    "69a1aea3a09e965f54529498179f5f94920a12774bcc294e058a17672416a402f91a463a9a3a0ab50a14002e26060880",
    "d100504b03042d000000080000002100f6c0f3e8ffffffffffffffff08001400646174612e6e70790100100088000000",
    "000000004c000000000000009bec17ea1b10c9c850c650ad9e925a9c5ca46ea5a06e9366a2aea3a09e965f5452949817",
    "9f5f94920a12774bcc294e058a17672416a402f91a463a9a3a0ab50a14002e068603f60c0c0c0e00504b01022d032d00",
    "00000800000021008031a38748000000880000000b0000000000000000000000800100000000696e64696365732e6e70",
    "79504b01022d032d00000008000000210002ecbda94c0000008c0000000a000000000000000000000080018500000069",
    "6e647074722e6e7079504b01022d032d000000080000002100a3c3749745000000830000000a00000000000000000000",
    "0080010d010000666f726d61742e6e7079504b01022d032d000000080000002100fe48d4c04900000090000000090000",
    "00000000000000000080018e01000073686170652e6e7079504b01022d032d000000080000002100f6c0f3e84c000000",
    "88000000080000000000000000000000800112020000646174612e6e7079504b05060000000005000500160100009802",
    "00000000",
];

#[test]
fn reads_a_file_scipy_wrote() {
    let hex: String = SCIPY_NPZ_HEX.concat();
    let bytes: Vec<u8> = (0..hex.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
        .collect();
    let d = scratch("scipy");
    let p = d.join("w.npz");
    std::fs::write(&p, bytes).unwrap();
    let m = npz::read_csr_npz(&p).unwrap();
    assert_eq!((m.rows, m.cols), (2, 2));
    assert_eq!(m.indptr, vec![0, 1, 2]);
    assert_eq!(m.indices, vec![1, 0]);
    assert_eq!(m.data, vec![1.5, 2.0]);
}
