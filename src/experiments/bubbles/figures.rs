//! The figures of `bubbles`: the sheet with its bubbles marked, the drift\nstrip against the Kohonen abstraction, the measured kernel.

use super::*;

/// A density plot of a sheet with the centroids of its bubbles marked.
pub(super) fn marked_plot(
    values: &[f32],
    w: usize,
    h: usize,
    label: &str,
    cell: u32,
    mark: bool,
) -> RgbaImage {
    let style = grey_style(label, cell);
    let mut img = density_plot(values, w, h, &style);
    if mark {
        let regions = metrics::half_max_regions(values, w, h);
        mark_centres(&mut img, &density_layout(w, h, &style), &regions, cell);
    }
    img
}

/// A red disc at each region's centroid, on a density plot of `layout`.
fn mark_centres(
    img: &mut RgbaImage,
    layout: &crate::render::density::DensityLayout,
    regions: &[metrics::Region],
    cell: u32,
) {
    for r in regions {
        let px = layout.grid_x as f32 + (r.centroid[0] as f32 + 0.5) * cell as f32;
        let py = layout.grid_y as f32 + (r.centroid[1] as f32 + 0.5) * cell as f32;
        raster::disc(img, [px, py], cell as f32 * 0.6, [220, 40, 40]);
    }
}

/// The bubbles' density style: square nodes, grey, on [0, 1].
fn grey_style(label: &str, cell: u32) -> DensityStyle {
    DensityStyle {
        shape: NodeShape::Square,
        colormap: crate::model::Colormap::Grey,
        range: ValueRange::Fixed(0.0, 1.0),
        label: Some(label.to_string()),
        cell: Some(cell),
    }
}

/// A density plot of a torus sheet with the centres of its bubbles
/// ([`metrics::torus_bubbles`]) marked.
pub(super) fn marked_torus_plot(values: &[f32], w: usize, h: usize, label: &str) -> RgbaImage {
    let cell = 3;
    let style = grey_style(label, cell);
    let mut img = density_plot(values, w, h, &style);
    let regions = metrics::torus_bubbles(values, w, h);
    mark_centres(&mut img, &density_layout(w, h, &style), &regions, cell);
    img
}

/// Figures 1 and 2, the drift strip and the measured kernel.
pub(super) fn figures(
    opts: &ExperimentOptions,
    main: &ModeRun,
    prob: &ModeRun,
    koh: &Kohonen,
    koh_last: &[f32],
) -> Result<Vec<String>, ExperimentError> {
    let (w, h) = (main.width, main.height);
    let mut figures = vec![];
    let cell = 3;
    let last = main.last();
    let fig1 = image_grid(
        &[(
            Some(format!(
                "cycle {}: Kohonen abstraction (1 winner) | network, weighted growth | network, probabilistic growth",
                last.cycle
            )),
            vec![
                marked_plot(&last.retina, w, h, "Retina-Out", cell, false),
                marked_plot(koh_last, w, h, "Kohonen-Out", cell, true),
                marked_plot(&last.output, w, h, "Visual-Out (weighted)", cell, true),
                marked_plot(&prob.last().output, w, h, "Visual-Out (probabilistic)", cell, true),
            ],
        )],
        6,
    );
    crate::draw::save_png(&fig1, &opts.out.join("bubbles.png")).map_err(ExperimentError::failed)?;
    figures.push("bubbles.png".to_string());

    let strip = drift_strip(main, koh, cell);
    crate::draw::save_png(&strip, &opts.out.join("bubbles_drift.png"))
        .map_err(ExperimentError::failed)?;
    figures.push("bubbles_drift.png".into());
    figures.push("bubbles_drift.gif".into());

    let kernel = kernel_figure(main, prob)?;
    crate::draw::save_png(&kernel, &opts.out.join("bubbles_kernel.png"))
        .map_err(ExperimentError::failed)?;
    figures.push("bubbles_kernel.png".into());
    Ok(figures)
}

/// The drift strip: five moments after settling.
pub(super) fn drift_strip(main: &ModeRun, koh: &Kohonen, cell: u32) -> RgbaImage {
    let (w, h) = (main.width, main.height);
    let tracked = tracked(main);
    let picks: Vec<&Sample> = {
        let n = tracked.len();
        (0..5)
            .filter_map(|i| tracked.get(i * (n.max(1) - 1) / 4).copied())
            .collect()
    };
    image_grid(
        &[
            (
                Some("retina (the disc drifts right)".into()),
                picks
                    .iter()
                    .map(|s| {
                        marked_plot(
                            &s.retina,
                            w,
                            h,
                            &format!("Retina c{}", s.cycle),
                            cell,
                            false,
                        )
                    })
                    .collect(),
            ),
            (
                Some("visual output, weighted growth (red: bubble centroids)".into()),
                picks
                    .iter()
                    .map(|s| {
                        marked_plot(&s.output, w, h, &format!("Visual c{}", s.cycle), cell, true)
                    })
                    .collect(),
            ),
            (
                Some("Kohonen abstraction of the same input".into()),
                picks
                    .iter()
                    .map(|s| {
                        marked_plot(
                            &koh.of(s),
                            w,
                            h,
                            &format!("Kohonen c{}", s.cycle),
                            cell,
                            true,
                        )
                    })
                    .collect(),
            ),
        ],
        6,
    )
}

/// The measured kernel and its transform.
pub(super) fn kernel_figure(main: &ModeRun, prob: &ModeRun) -> Result<RgbaImage, ExperimentError> {
    let r = main.kernel.radius as i64;
    let profile = |k: &MeanKernel| -> Vec<(f64, f64)> {
        (-r..=r).map(|dx| (dx as f64, k.at(dx, 0))).collect()
    };
    let k_plot = plot::line_plot_image(
        "Mean lateral kernel K(dx, 0) from the grown links (w_k c_ij, exc - inh)",
        "offset dx (nodes)",
        "K",
        &[
            ("weighted growth", profile(&main.kernel)),
            ("probabilistic growth", profile(&prob.kernel)),
        ],
    )
    .map_err(ExperimentError::failed)?;
    let spec: Vec<(f64, f64)> = main.spectrum.clone();
    let fk = metrics::MeanKernel::radial_spectrum(&main.kernel, &[main.k_star], 12)[0];
    let s_plot = plot::line_plot_image(
        &format!(
            "Its real Fourier transform; peak k* = {:.3}, 2 pi / k* = {:.2} nodes",
            main.k_star,
            main.predicted_spacing()
        ),
        "k (radians per node)",
        "F(k)",
        &[
            ("F(k), direction-averaged".to_string(), spec),
            (
                "k*".to_string(),
                vec![(main.k_star, fk), (main.k_star, 0.0)],
            ),
        ],
    )
    .map_err(ExperimentError::failed)?;
    Ok(stack_vertically(&[k_plot, s_plot]))
}
