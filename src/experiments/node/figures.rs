//! The figures of `node`: the input ramp and the characterisation maps.

use super::*;

/// Figure 40: the ramp on the stand-alone node and on every engine.
pub(super) fn ramp_figure(
    opts: &ExperimentOptions,
    u_max: f32,
    alone: &[Sample],
    traces: &[(&'static str, Vec<Sample>)],
) -> Result<String, ExperimentError> {
    let series = |name: &str, tr: &[Sample], g: fn(&Sample) -> f32| {
        (
            name.to_string(),
            tr.iter()
                .enumerate()
                .map(|(t, s)| (t as f64, g(s) as f64))
                .collect::<Vec<_>>(),
        )
    };
    // An unnamed one-point series leaves headroom for the legend.
    let headroom = |tr: &[Sample]| {
        let top = tr
            .iter()
            .map(|s| s.activation.max(s.output))
            .fold(1.0f32, f32::max);
        (String::new(), vec![(0.0, 1.45 * top as f64)])
    };
    let ramp_series = |tr: &[Sample]| {
        vec![
            series("activation", tr, |s| s.activation),
            series("output", tr, |s| s.output),
            headroom(tr),
        ]
    };
    let top = plot::line_plot_image(
        &format!("Stand-alone single neuron, input ramp 0 to {u_max}"),
        "cycle",
        "value",
        &ramp_series(alone),
    )
    .map_err(ExperimentError::failed)?;
    let mut panels = vec![top];
    for (name, tr) in traces {
        panels.push(
            plot::line_plot_image(
                &format!(
                    "The same node in the NSP, {name} engine (max |diff| {:.1e})",
                    max_diff(alone, tr)
                ),
                "cycle",
                "value",
                &ramp_series(tr),
            )
            .map_err(ExperimentError::failed)?,
        );
    }
    let fig40 = stack_vertically(&panels);
    crate::draw::save_png(&fig40, &opts.out.join("node_ramp.png"))
        .map_err(ExperimentError::failed)?;
    Ok("node_ramp.png".into())
}

/// Figure 23: the heat map of the row of nodes and slices of the
/// stand-alone node at some constant inputs.
pub(super) fn characterisation_figures(
    opts: &ExperimentOptions,
    node: &Node,
    ch: &Characterisation,
) -> Result<Vec<String>, ExperimentError> {
    let title = format!(
        "Activation of {} nodes, each at a constant input ({})",
        ch.levels, ch.kind
    );
    crate::draw::heat_map(
        &opts.out.join("node_characterisation.png"),
        &HeatMap {
            title: &title,
            x_label: "cycle",
            y_label: "constant input",
            value_label: "activation",
            values: &ch.act,
            cols: ch.cycles,
            rows: ch.levels,
            x_range: (0.0, ch.cycles as f64),
            y_range: (0.0, ch.max as f64),
            colormap: crate::model::Colormap::Viridis,
            range: None,
        },
    )
    .map_err(ExperimentError::failed)?;

    let slice_inputs = [0.3f32, 0.6, 0.85, 0.95, 1.2, 1.5];
    let mut slices: Vec<(String, Vec<(f64, f64)>)> = slice_inputs
        .iter()
        .map(|&u| {
            let mut n = node.standalone();
            (
                format!("input {u:.2}"),
                (0..ch.cycles)
                    .map(|t| (t as f64, n.step(u).activation as f64))
                    .collect(),
            )
        })
        .collect();
    let top = slices
        .iter()
        .flat_map(|s| s.1.iter().map(|p| p.1))
        .fold(1.0, f64::max);
    slices.push((String::new(), vec![(0.0, 1.3 * top)]));
    crate::draw::line_plot(
        &opts.out.join("node_slices.png"),
        "Single-node activation over time at constant inputs",
        "cycle",
        "activation",
        &slices,
    )
    .map_err(ExperimentError::failed)?;
    Ok(vec![
        "node_characterisation.png".into(),
        "node_slices.png".into(),
    ])
}
