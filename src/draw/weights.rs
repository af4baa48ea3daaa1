//! Weight pictures from and to files: a saved `LINK.CLASS.npz` as a PNG
//! (`nsp render weights`), with the sheet shapes from the run's manifest,
//! and every class of a network written as figures. The pixels are
//! `render::weights`'.

use super::save_png;
use crate::csr::Csr;
use crate::model::Sign;
use crate::network::{AreaNet, Network};
use crate::render::weights::{
    connectivity_matrix_styled, mesh_of_meshes_styled, mesh_picture_size, square_sheet, WeightStyle,
};
use crate::render::{self, RenderError};
use std::path::{Path, PathBuf};

/// A sheet's `(width, height)` in nodes.
type Sheet = (usize, usize);

/// The largest `manifest.json` [`render_weights_file`] reads for sheet
/// shapes (a manifest is a few KB).
const MAX_MANIFEST_BYTES: u64 = crate::record::manifest::MAX_BYTES;

/// What a run's `manifest.json` says about a weight file `LINK.CLASS.npz`:
/// source and sink sheet sizes and the class' sign. Read loosely, as JSON
/// (not as [`crate::record::manifest::Manifest`]), so that the manifests
/// of older nsp versions and hand-written ones still give their shapes.
fn manifest_info(npz: &Path) -> Option<(Sheet, Sheet, Sign)> {
    let stem = npz.file_stem()?.to_str()?;
    let (link, class) = stem.split_once('.')?;
    let manifest = npz
        .ancestors()
        .skip(1)
        .take(4)
        .map(|d| d.join("manifest.json"))
        .find(|p| p.is_file())?;
    // A manifest nsp wrote, typed.
    if let Ok(m) = crate::record::manifest::Manifest::read(&manifest) {
        let model = m.model;
        let l = model.links.iter().find(|l| l.name == link)?;
        let size = |area: &str| {
            let a = model.areas.iter().find(|a| a.name == area)?;
            Some((a.size[0] as usize, a.size[1] as usize))
        };
        let sign = l
            .classes
            .iter()
            .find(|c| c.name == class)
            .map_or(Sign::Excitatory, |c| c.sign);
        return Some((size(&l.from)?, size(&l.to)?, sign));
    }
    // Otherwise loosely: an older nsp's manifest, or a hand-written one.
    // A manifest is a few KB; something huge in its place is not one.
    if std::fs::metadata(&manifest).ok()?.len() > MAX_MANIFEST_BYTES {
        return None;
    }
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(manifest).ok()?).ok()?;
    let model = if v.get("areas").is_some() {
        &v
    } else {
        v.get("model")?
    };
    let l = model
        .get("links")?
        .as_array()?
        .iter()
        .find(|l| l.get("name").and_then(|n| n.as_str()) == Some(link))?;
    let size = |area: &str| -> Option<(usize, usize)> {
        let a = model
            .get("areas")?
            .as_array()?
            .iter()
            .find(|a| a.get("name").and_then(|n| n.as_str()) == Some(area))?;
        let s = a.get("size")?.as_array()?;
        Some((s.first()?.as_u64()? as usize, s.get(1)?.as_u64()? as usize))
    };
    let src = size(l.get("from")?.as_str()?)?;
    let sink = size(l.get("to")?.as_str()?)?;
    let sign = l
        .get("classes")?
        .as_array()?
        .iter()
        .find(|c| c.get("name").and_then(|n| n.as_str()) == Some(class))
        .and_then(|c| c.get("sign")?.as_str().map(String::from));
    let sign = match sign.as_deref() {
        Some("inhibitory") => Sign::Inhibitory,
        _ => Sign::Excitatory,
    };
    Some((src, sink, sign))
}

/// Renders a saved weight file (`LINK.CLASS.npz`) as a PNG: the
/// mesh-of-meshes when the source and sink sheet shapes are known (given,
/// read from the run's `manifest.json` next to `links/`, or guessed as
/// square sheets from the matrix shape), else the connectivity matrix.
/// The class' sign comes from the manifest when there is one; without it
/// the stored values are drawn as they are (negative ones as inhibitory).
///
/// Nothing is destroyed and nothing huge is allocated: `out` is checked
/// with [`crate::draw::check_output`]; the matrix shape is read first, and a
/// matrix of more than [`render::MAX_WEIGHT_PAIRS`] node pairs or a picture
/// larger than [`render::MAX_PICTURE_SIDE`] on a side is refused before the
/// links are read.
pub fn render_weights_file(
    npz: &Path,
    out: &Path,
    src_shape: Option<(usize, usize)>,
    sink_shape: Option<(usize, usize)>,
) -> Result<(), RenderError> {
    crate::draw::check_output(npz, out)?;
    let (rows, cols) = crate::record::npz::read_csr_shape(npz)?;
    let info = manifest_info(npz);
    let fits = |s: (usize, usize), n: usize| s.0.checked_mul(s.1) == Some(n);
    let pick = |given: Option<(usize, usize)>, from_manifest: Option<(usize, usize)>, n: usize| {
        given
            .or(from_manifest.filter(|&s| fits(s, n)))
            .or_else(|| square_sheet(n))
            .filter(|&s| fits(s, n))
    };
    if let Some(s) = src_shape.filter(|&s| !fits(s, cols)) {
        return Err(RenderError::Invalid(format!(
            "source shape {}x{} does not match the file's {cols} columns",
            s.0, s.1
        )));
    }
    if let Some(s) = sink_shape.filter(|&s| !fits(s, rows)) {
        return Err(RenderError::Invalid(format!(
            "sink shape {}x{} does not match the file's {rows} rows",
            s.0, s.1
        )));
    }
    // What drawing needs, before reading the links: a value and a flag per
    // node pair, and the picture.
    let pairs = rows.max(1) as u128 * cols.max(1) as u128;
    if pairs > render::MAX_WEIGHT_PAIRS as u128 {
        let bytes = (pairs * 5).min(u64::MAX as u128) as u64;
        return Err(RenderError::Invalid(format!(
            "{}: a {rows} x {cols} weight matrix would need {} of memory to draw; \
             nsp draws weight maps of at most {} node pairs",
            npz.display(),
            crate::record::npy::fmt_bytes(bytes),
            render::MAX_WEIGHT_PAIRS
        )));
    }
    let src = pick(src_shape, info.map(|i| i.0), cols);
    let sink = pick(sink_shape, info.map(|i| i.1), rows);
    let sign = info.map_or(Sign::Excitatory, |i| i.2);
    let title = npz
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let style = WeightStyle::titled(title);
    if let (Some(s), Some(k)) = (src, sink) {
        let (w, h) = mesh_picture_size(s.0, s.1, k.0, k.1, &style);
        render::check_picture_size(
            &format!(
                "{}: the mesh-of-meshes of a {}x{} source onto a {}x{} sink",
                npz.display(),
                s.0,
                s.1,
                k.0,
                k.1
            ),
            w,
            h,
        )?;
    }
    // Up to 8 links per node pair (mirrored borders grow several), stored
    // as 8-byte values at most.
    let member_limit = 64 * pairs.max(rows as u128 + 1) + (1 << 20);
    let member_limit = member_limit.min(u64::MAX as u128) as u64;
    let m = crate::record::npz::read_csr_npz_limited(npz, member_limit)?.into_csr();
    let img = match (src, sink) {
        (Some(s), Some(k)) => mesh_of_meshes_styled(&[(&m, sign)], s.0, s.1, k.0, k.1, &style),
        _ => connectivity_matrix_styled(&[(&m, sign)], &style),
    };
    save_png(&img, out)
}

/// Writes `DIR/LINK.CLASS.TAG.png` for every class of `net` (and
/// `DIR/LINK.TAG.png`, the classes drawn together as signed weights, for
/// every gross-link with both an excitatory and an inhibitory class).
/// `weights[k]` replaces class `k`'s grown weights when present. Returns the
/// files written. A mesh-of-meshes larger than
/// [`render::MAX_PICTURE_SIDE`] on a side is left out (edelman's lgn ->
/// v1 would be 33031 x 33053 pixels, 3.3 GB in memory, and a run drawing
/// them all was killed for memory). `nsp weights` on such a class'
/// `.npz` refuses with the size.
pub fn write_weight_figures(
    net: &Network,
    weights: Option<&[Vec<f32>]>,
    dir: &Path,
    tag: &str,
) -> Result<Vec<PathBuf>, RenderError> {
    std::fs::create_dir_all(dir).map_err(|e| RenderError::io(dir, e))?;
    let mut written = Vec::new();
    let mut mats: Vec<Csr> = Vec::with_capacity(net.classes.len());
    for (k, c) in net.classes.iter().enumerate() {
        let mut m = c.csr.clone();
        if let Some(w) = weights
            .and_then(|w| w.get(k))
            .filter(|w| w.len() == m.nnz())
        {
            // (The network may hold no weights of its own: an engine has them.)
            m.weights = w.to_vec();
        }
        mats.push(m);
    }
    let fits = |src: &AreaNet, sink: &AreaNet, style: &WeightStyle| {
        let (w, h) = mesh_picture_size(src.width, src.height, sink.width, sink.height, style);
        render::check_picture_size("", w, h).is_ok()
    };
    for (k, c) in net.classes.iter().enumerate() {
        let (src, sink) = (&net.areas[c.from], &net.areas[c.to]);
        let style = WeightStyle::titled(format!("{} {tag}", c.name));
        if !fits(src, sink, &style) {
            continue;
        }
        let img = mesh_of_meshes_styled(
            &[(&mats[k], c.sign)],
            src.width,
            src.height,
            sink.width,
            sink.height,
            &style,
        );
        let p = dir.join(format!("{}.{tag}.png", c.name));
        save_png(&img, &p)?;
        written.push(p);
    }
    let mut links: Vec<usize> = net.classes.iter().map(|c| c.link).collect();
    links.dedup();
    for link in links {
        let members: Vec<usize> = (0..net.classes.len())
            .filter(|&k| net.classes[k].link == link)
            .collect();
        let signs = |s: Sign| members.iter().any(|&k| net.classes[k].sign == s);
        if !(signs(Sign::Excitatory) && signs(Sign::Inhibitory)) {
            continue;
        }
        let c0 = &net.classes[members[0]];
        let name = c0.name.split('.').next().unwrap_or(&c0.name).to_string();
        let (src, sink) = (&net.areas[c0.from], &net.areas[c0.to]);
        let style = WeightStyle::titled(format!("{name} {tag}"));
        if !fits(src, sink, &style) {
            continue;
        }
        let classes: Vec<(&Csr, Sign)> = members
            .iter()
            .map(|&k| (&mats[k], net.classes[k].sign))
            .collect();
        let img = mesh_of_meshes_styled(
            &classes,
            src.width,
            src.height,
            sink.width,
            sink.height,
            &style,
        );
        let p = dir.join(format!("{name}.{tag}.png"));
        save_png(&img, &p)?;
        written.push(p);
    }
    Ok(written)
}
