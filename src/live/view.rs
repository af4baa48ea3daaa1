//! `nsp view DIR`: one self-contained `DIR/view.html` to scrub through a
//! finished run, with the run's data embedded (no network needed): the
//! environment frames, every recorded stage per area, the arm angles,
//! the initial and final weight maps. The page is
//! `assets/live/view.html`; the data goes into its `nsp-data` script.

use crate::record::manifest::Manifest;
use crate::record::npy::{self, NpyError};
use crate::record::outdir::{self, OutDirError};
use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};
use thiserror::Error;

const PAGE: &str = include_str!("../../assets/live/view.html");
const PLACEHOLDER: &str = "/*NSP_DATA*/null";

/// Frames embedded at most (evenly picked from the run's frames).
pub const MAX_FRAMES: usize = 200;
/// Bytes of recordings embedded at most (values as text); a larger run
/// gets every k-th recorded frame, and the page says so.
pub const MAX_RECORD_VALUES: usize = 4_000_000;

#[derive(Debug, Error)]
pub enum ViewError {
    /// Not a run's output directory, or one missing what the page needs.
    #[error("{0}")]
    Input(String),
    #[error(transparent)]
    Npy(#[from] NpyError),
    #[error(transparent)]
    Write(#[from] OutDirError),
}

impl ViewError {
    pub fn is_input(&self) -> bool {
        matches!(self, ViewError::Input(_) | ViewError::Npy(_))
    }
}

/// Writes `dir/view.html` (whole or not at all) and returns its path.
pub fn write(dir: &Path) -> Result<PathBuf, ViewError> {
    let manifest_path = dir.join("manifest.json");
    let m = Manifest::read(&manifest_path).map_err(|e| {
        ViewError::Input(format!(
            "{}: not a run's output directory: {e}",
            dir.display()
        ))
    })?;
    let data = collect(dir, &m)?;
    // "</" inside the JSON would end the script element early.
    let text = data.to_string().replace("</", "<\\/");
    let page = PAGE.replacen(PLACEHOLDER, &text, 1);
    let out = dir.join("view.html");
    outdir::write_whole(&out, page.as_bytes())?;
    Ok(out)
}

/// One recording; a fault names its file (I/O and truncation errors
/// already do).
fn read<T: npy::NpyElement>(path: &Path) -> Result<npy::NpyArray<T>, ViewError> {
    npy::read_npy::<T>(path).map_err(|e| match e {
        NpyError::Io { .. } | NpyError::Truncated(_) => ViewError::Npy(e),
        e => ViewError::Input(format!("{}: {e}", path.display())),
    })
}

/// Everything the page shows, as one JSON value.
pub fn collect(dir: &Path, m: &Manifest) -> Result<Value, ViewError> {
    let rec = dir.join("record");
    let cycles_path = rec.join("cycles.npy");
    let cycles: Vec<i64> = if cycles_path.is_file() {
        read(&cycles_path)?.data
    } else {
        Vec::new()
    };
    let items = &m.recorded.items;
    let per_frame: usize = items
        .iter()
        .filter_map(|it| item_size(m, it))
        .sum::<usize>()
        .max(1);
    let every = (cycles.len() * per_frame)
        .div_ceil(MAX_RECORD_VALUES)
        .max(1);
    let picked: Vec<usize> = (0..cycles.len()).step_by(every).collect();
    let mut areas = Map::new();
    let mut other = Map::new();
    for it in items {
        let path = rec.join(format!("{it}.npy"));
        if !path.is_file() {
            continue;
        }
        let a = read::<f32>(&path)?;
        let frame = a.shape.iter().skip(1).product::<usize>().max(1);
        let rows: Vec<Value> = picked
            .iter()
            .filter(|&&f| (f + 1) * frame <= a.data.len())
            .map(|&f| {
                json!(a.data[f * frame..(f + 1) * frame]
                    .iter()
                    .map(|&v| round(v))
                    .collect::<Vec<_>>())
            })
            .collect();
        let (name, stage) = it.split_once('.').unwrap_or((it, ""));
        if m.model.area_index(name).is_some() {
            let entry = areas
                .entry(name.to_string())
                .or_insert_with(|| json!({"shape": &a.shape[1..], "stages": {}}));
            entry["stages"][stage] = Value::Array(rows);
        } else {
            other.insert(it.clone(), json!({"shape": &a.shape[1..], "values": rows}));
        }
    }
    Ok(json!({
        "name": m.model.name,
        "seed": m.seed,
        "engine": m.engine,
        "cycles_run": m.cycles,
        "status": m.status,
        "cycles": picked.iter().map(|&f| cycles[f]).collect::<Vec<_>>(),
        "every_kth_recording": every,
        "areas": areas,
        "series": other,
        "frames": frames(&dir.join("frames"))?,
        "weights": weights(&dir.join("figures"))?,
    }))
}

/// Values of one recorded frame of `item` (`AREA.STAGE` or `arm.angles`).
fn item_size(m: &Manifest, item: &str) -> Option<usize> {
    let (name, _) = item.split_once('.')?;
    let i = m.model.area_index(name)?;
    Some(m.model.areas[i].nodes())
}

/// Four significant digits are enough to see; they keep the page small.
fn round(v: f32) -> f64 {
    if !v.is_finite() || v == 0.0 {
        return if v.is_finite() { 0.0 } else { f64::NAN };
    }
    let mag = 10f64.powi(3 - (v.abs() as f64).log10().floor() as i32);
    (v as f64 * mag).round() / mag
}

/// The environment frames (`frames/frame_NNNNNN.png`), at most
/// [`MAX_FRAMES`] of them, as `{cycle, png}` with the PNG as a data URL.
fn frames(dir: &Path) -> Result<Vec<Value>, ViewError> {
    let mut names = pngs(dir)?;
    names.retain(|(n, _)| n.starts_with("frame_"));
    let step = names.len().div_ceil(MAX_FRAMES).max(1);
    let mut out = Vec::new();
    for (name, path) in names.into_iter().step_by(step) {
        let cycle: Option<u64> = name
            .trim_start_matches("frame_")
            .trim_end_matches(".png")
            .parse()
            .ok();
        out.push(json!({"cycle": cycle, "png": data_url(&path)?}));
    }
    Ok(out)
}

/// The weight figures (`figures/CLASS.initial.png`, `.final.png`).
fn weights(dir: &Path) -> Result<Vec<Value>, ViewError> {
    let mut by_class: std::collections::BTreeMap<String, Map<String, Value>> = Default::default();
    for (name, path) in pngs(dir)? {
        let stem = name.trim_end_matches(".png");
        for when in ["initial", "final"] {
            if let Some(class) = stem.strip_suffix(&format!(".{when}")) {
                by_class
                    .entry(class.to_string())
                    .or_default()
                    .insert(when.into(), Value::String(data_url(&path)?));
            }
        }
    }
    Ok(by_class
        .into_iter()
        .map(|(class, mut m)| {
            m.insert("class".into(), Value::String(class));
            Value::Object(m)
        })
        .collect())
}

/// The `.png` regular files of `dir`, sorted by name (none if no `dir`).
fn pngs(dir: &Path) -> Result<Vec<(String, PathBuf)>, ViewError> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Ok(Vec::new());
    };
    let mut out: Vec<(String, PathBuf)> = rd
        .filter_map(|e| e.ok())
        .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
        .filter_map(|e| Some((e.file_name().into_string().ok()?, e.path())))
        .filter(|(n, _)| n.ends_with(".png"))
        .collect();
    out.sort();
    Ok(out)
}

fn data_url(path: &Path) -> Result<String, ViewError> {
    let bytes =
        std::fs::read(path).map_err(|e| ViewError::Input(format!("{}: {e}", path.display())))?;
    Ok(format!("data:image/png;base64,{}", base64(&bytes)))
}

/// Standard base64 with padding (RFC 4648), for the embedded images.
pub fn base64(bytes: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= chunk.len() {
                s.push(T[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc4648_vectors() {
        for (i, o) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(i.as_bytes()), o, "{i}");
        }
        assert_ne!(base64(b"foo"), base64(b"fop"));
    }

    #[test]
    fn round_keeps_four_digits() {
        assert_eq!(round(0.123456), 0.1235);
        assert_eq!(round(1234.5678), 1235.0);
        assert_eq!(round(0.0), 0.0);
        assert!(round(f32::NAN).is_nan());
    }
}
