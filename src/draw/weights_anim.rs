//! The mesh-of-meshes flip-book (thesis 3.2: "animation of these maps ...
//! can demonstrate the evolution of learning over time"): one animated GIF
//! per class that learns, from the weights `nsp run --weights-every N`
//! saved. Frames: `links/initial` (the run's first cycle), every
//! `links/cycle_C/` the manifest lists, and `links/final` when the run
//! ended after the last of them. Every frame is drawn on the same scale,
//! 1.0, the learning rule's ceiling, so that its colours compare across
//! frames.

use super::files::LazyGif;
use crate::model::Sign;
use crate::record::manifest::{Manifest, WeightsOverTime};
use crate::render::weights::{mesh_of_meshes_styled, mesh_picture_size, WeightStyle};
use crate::render::RenderError;
use image::RgbaImage;
use std::path::{Path, PathBuf};

/// How long each frame shows.
pub const FRAME_MS: u32 = 250;

/// One class' flip-book: the GIF written and its frames.
#[derive(Clone, Debug, PartialEq)]
pub struct Animation {
    pub class: String,
    pub gif: PathBuf,
    /// The cycle of each frame, in order.
    pub cycles: Vec<u64>,
}

/// Where a class' flip-book goes when no `--out` is given.
pub fn default_gif(run: &Path, class: &str) -> PathBuf {
    run.join("figures").join(format!("{class}.weights.gif"))
}

/// The weight files of `class`, `(cycle, file)` in cycle order.
pub fn frames(run: &Path, m: &Manifest, w: &WeightsOverTime, class: &str) -> Vec<(u64, PathBuf)> {
    let file = format!("{class}.npz");
    let links = run.join("links");
    let end = m.start_cycle + m.cycles_planned;
    let mut out = vec![(m.start_cycle, links.join("initial").join(&file))];
    for &c in &w.cycles {
        let dir = WeightsOverTime::dir_name(c, end);
        out.push((c, links.join(dir).join(&file)));
    }
    let last = m.start_cycle + m.cycles;
    let final_file = links.join("final").join(&file);
    if out.last().is_some_and(|&(c, _)| c < last) && final_file.is_file() {
        out.push((last, final_file));
    }
    out
}

fn invalid(message: String) -> RenderError {
    RenderError::Invalid(message)
}

/// Refuses a GIF path whose writing would destroy something: a directory,
/// or an existing non-empty file that is not a GIF.
fn check_gif_output(out: &Path) -> Result<(), RenderError> {
    let Ok(meta) = std::fs::metadata(out) else {
        return Ok(());
    };
    if meta.is_dir() {
        return Err(invalid(format!(
            "--out {} is a directory; give a file name ending in .gif",
            out.display()
        )));
    }
    let mut head = [0u8; 4];
    let is_gif = std::fs::File::open(out)
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut head))
        .is_ok()
        && &head == b"GIF8";
    if !meta.is_file() || (meta.len() > 0 && !is_gif) {
        return Err(invalid(format!(
            "--out {} exists and is not a GIF picture; refusing to replace it \
             (remove it or choose another --out)",
            out.display()
        )));
    }
    Ok(())
}

/// A sheet's `(width, height)` in nodes.
type Sheet = (usize, usize);

/// The source sheet, sink sheet and sign of `class` (`LINK.CLASS`) in the
/// run's model.
fn class_sheets(m: &Manifest, class: &str) -> Option<(Sheet, Sheet, Sign)> {
    let (link, name) = class.split_once('.')?;
    let l = m.model.links.iter().find(|l| l.name == link)?;
    let size = |area: &str| {
        let a = m.model.areas.iter().find(|a| a.name == area)?;
        Some((a.size[0] as usize, a.size[1] as usize))
    };
    let sign = l.classes.iter().find(|c| c.name == name)?.sign;
    Some((size(&l.from)?, size(&l.to)?, sign))
}

/// A frame brought to the first frame's size (a longer legend line may
/// make one wider): cropped or padded with white on the right and bottom.
fn fit(img: RgbaImage, w: u32, h: u32) -> RgbaImage {
    if img.dimensions() == (w, h) {
        return img;
    }
    let mut out = crate::render::raster::canvas(w, h, [255, 255, 255]);
    image::imageops::replace(&mut out, &img, 0, 0);
    out
}

/// Writes one class' flip-book to `out`.
fn animate_class(
    run: &Path,
    m: &Manifest,
    w: &WeightsOverTime,
    class: &str,
    out: &Path,
) -> Result<Animation, RenderError> {
    let (src, sink, sign) = class_sheets(m, class).ok_or_else(|| {
        invalid(format!(
            "{}: the manifest's model has no class {class}",
            run.display()
        ))
    })?;
    let frames = frames(run, m, w, class);
    let last = frames.last().map_or(0, |f| f.0);
    let digits = last.to_string().len();
    let style = |c: u64| WeightStyle {
        scale: Some(1.0),
        ..WeightStyle::titled(format!("{class} cycle {c:0digits$}"))
    };
    let (pw, ph) = mesh_picture_size(src.0, src.1, sink.0, sink.1, &style(last));
    crate::render::check_picture_size(&format!("the flip-book of {class}"), pw, ph)?;
    // A folder made here for the GIF goes again if the GIF fails (when
    // nothing else was put in it meanwhile).
    let made = out
        .parent()
        .filter(|d| !d.as_os_str().is_empty() && !d.exists());
    if let Some(dir) = made {
        std::fs::create_dir_all(dir).map_err(|e| RenderError::io(dir, e))?;
    }
    let written = write_frames(out, &frames, src, sink, sign, class, &style);
    if let (Err(_), Some(dir)) = (&written, made) {
        let _ = std::fs::remove_dir(dir);
    }
    written?;
    Ok(Animation {
        class: class.to_string(),
        gif: out.to_path_buf(),
        cycles: frames.iter().map(|f| f.0).collect(),
    })
}

/// Draws each saved cycle of `class` into the GIF `out`, whole or not at
/// all.
fn write_frames(
    out: &Path,
    frames: &[(u64, PathBuf)],
    src: (usize, usize),
    sink: (usize, usize),
    sign: crate::model::Sign,
    class: &str,
    style: &dyn Fn(u64) -> WeightStyle,
) -> Result<(), RenderError> {
    let mut gif = LazyGif::new(out, FRAME_MS);
    let mut size = None;
    for (cycle, file) in frames {
        let csr = crate::record::npz::read_csr_npz_limited(file, 1 << 30)?.into_csr();
        if csr.rows != sink.0 * sink.1 || csr.cols != src.0 * src.1 {
            return Err(invalid(format!(
                "{}: a {} x {} matrix, but {class} links {} source nodes to {} sink nodes",
                file.display(),
                csr.rows,
                csr.cols,
                src.0 * src.1,
                sink.0 * sink.1
            )));
        }
        let img = mesh_of_meshes_styled(
            &[(&csr, sign)],
            src.0,
            src.1,
            sink.0,
            sink.1,
            &style(*cycle),
        );
        let (fw, fh) = *size.get_or_insert(img.dimensions());
        gif.push(&fit(img, fw, fh))?;
    }
    gif.finish()?;
    Ok(())
}

/// `nsp render weights RUN --animate`: the flip-book of every class that
/// learns (or of `class` alone) of the run in directory `run`, written to
/// `out` or to `RUN/figures/LINK.CLASS.weights.gif`.
pub fn animate_weights(
    run: &Path,
    class: Option<&str>,
    out: Option<&Path>,
) -> Result<Vec<Animation>, RenderError> {
    if !run.is_dir() {
        return Err(invalid(format!(
            "{}: --animate takes a run's output directory",
            run.display()
        )));
    }
    let m = Manifest::read(&run.join(crate::record::outdir::MANIFEST))
        .map_err(|e| invalid(e.to_string()))?;
    let w = m.weights_over_time.clone().ok_or_else(|| {
        invalid(format!(
            "{}: this run saved no weights over time (run it with --weights-every N)",
            run.display()
        ))
    })?;
    let classes: Vec<&str> = match class {
        Some(c) if w.classes.iter().any(|k| k == c) => vec![c],
        Some(c) => {
            return Err(invalid(format!(
                "--class {c}: not a class whose weights were saved (these were: {})",
                w.classes.join(", ")
            )))
        }
        None => w.classes.iter().map(String::as_str).collect(),
    };
    if classes.is_empty() {
        return Err(invalid(format!(
            "{}: no class of this run learns, so no weights were saved over time",
            run.display()
        )));
    }
    if out.is_some() && classes.len() > 1 {
        return Err(invalid(format!(
            "--out names one file, but {} classes learn ({}); give --class",
            classes.len(),
            classes.join(", ")
        )));
    }
    classes
        .into_iter()
        .map(|c| {
            let gif = out.map_or_else(|| default_gif(run, c), Path::to_path_buf);
            check_gif_output(&gif)?;
            animate_class(run, &m, &w, c, &gif)
        })
        .collect()
}
