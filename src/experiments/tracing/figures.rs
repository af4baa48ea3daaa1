//! The figures of `tracing`: the traces of each condition side by side.

use super::*;

/// Figure 41 (the main and the decay-only run), the main run's frames and
/// its flip-book.
pub(super) fn figures(
    opts: &ExperimentOptions,
    runs: &Runs,
    frame_cycles: &[u64],
    phi: f32,
    drive: f32,
) -> Result<Vec<String>, ExperimentError> {
    let mut figures = Vec::new();
    let joined = frame_cycles
        .iter()
        .map(|c| c.to_string())
        .collect::<Vec<_>>()
        .join(", ");
    for (imgs, file, what) in [
        (
            &runs.frames,
            "tracing_frames.png",
            format!(
                "feedback: decay 0, retinal drive {}, feedback gain {}",
                round_to(drive as f64, 3),
                round_to(phi as f64, 3)
            ),
        ),
        (
            &runs.decay_frames,
            "tracing_frames_decay_only.png",
            format!("decay only: decay {DECAY}, retinal drive 1, no feedback link"),
        ),
    ] {
        if imgs.len() < 4 {
            continue;
        }
        let grid = image_grid(
            &[
                (
                    Some(format!(
                        "Four sequential frames (cycles {joined}), {what}: the arm turns counter-clockwise"
                    )),
                    imgs[..2].to_vec(),
                ),
                (None, imgs[2..].to_vec()),
            ],
            6,
        );
        crate::draw::save_png(&grid, &opts.out.join(file)).map_err(ExperimentError::failed)?;
        figures.push(file.to_string());
    }
    for (k, f) in runs.frames.iter().enumerate() {
        let name = format!("tracing_frame_{}.png", frame_cycles[k]);
        crate::draw::save_png(f, &opts.out.join(&name)).map_err(ExperimentError::failed)?;
        figures.push(name);
    }
    figures.push("tracing.gif".into());
    Ok(figures)
}
