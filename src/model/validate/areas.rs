//! Areas: neuron parameters, subnodes, calibration; and the clamps that
//! hold their nodes.

use super::*;

/// Area `i`: its name (unique, with file names that fit), size, schedule,
/// subnodes, neuron parameters and calibration.
pub(super) fn check_area(model: &Model, i: usize) -> R {
    let a = &model.areas[i];
    let path = format!("areas[{i}]");
    check_name(&format!("{path}.name"), &a.name)?;
    check_file_name(
        &format!("{path}.name"),
        &a.name,
        longest_area_file_name(&a.name),
        "its recording AREA.refractory.npy",
    )?;
    if model.areas[..i].iter().any(|o| o.name == a.name) {
        return err(
            format!("{path}.name"),
            format!("duplicate area name \"{}\"", a.name),
        );
    }
    for (d, &s) in a.size.iter().enumerate() {
        if s == 0 || s > MAX_SIDE {
            return err(
                format!("{path}.size[{d}]"),
                format!("expected 1..={MAX_SIDE} nodes, got {s}"),
            );
        }
    }
    let nodes = a.size[0] as u64 * a.size[1] as u64;
    if nodes > MAX_AREA_NODES {
        return err(
            format!("{path}.size"),
            format!("{nodes} nodes is more than the {MAX_AREA_NODES} an area may have"),
        );
    }
    check_schedule(&format!("{path}.schedule"), &a.schedule)?;
    check_area_extras(&path, a)?;
    check_neuron(&format!("{path}.neuron"), &a.neuron.apply(&model.neuron))?;
    if a.calibration.excitatory < 0.0 || a.calibration.inhibitory < 0.0 {
        return err(
            format!("{path}.calibration"),
            "calibration values must be >= 0",
        );
    }
    check_calibration(&format!("{path}.calibration"), &a.calibration)?;
    Ok(())
}

/// The checks of a neuron parameter set at `path` (also what a run-time
/// parameter change must pass: [`crate::network::Parameters::check`]).
pub(crate) fn check_neuron(path: &str, p: &NeuronParams) -> R {
    if p.eps_inhibition == 0.0 {
        return err(format!("{path}.eps_inhibition"), "must not be 0");
    }
    if p.eps_output == 0.0 {
        return err(format!("{path}.eps_output"), "must not be 0");
    }
    // Fractions: the part of the previous value a node keeps.
    check_range(&format!("{path}.decay"), p.decay, 0.0, 1.0)?;
    check_range(
        &format!("{path}.depression_decay"),
        p.depression_decay,
        0.0,
        1.0,
    )?;
    check_range(
        &format!("{path}.average_damping"),
        p.average_damping,
        0.0,
        1.0,
    )?;
    if p.noise.sd < 0.0 {
        return err(
            format!("{path}.noise.sd"),
            format!("must be >= 0, got {}", p.noise.sd),
        );
    }
    Ok(())
}

/// An area's subnodes and sleeping-node threshold (equations.md sections
/// 10 and 12).
fn check_area_extras(path: &str, a: &Area) -> R {
    for (m, sub) in a.subnodes.iter().enumerate() {
        let p = format!("{path}.subnodes[{m}]");
        check_name(&format!("{p}.name"), &sub.name)?;
        if sub.name.len() > MAX_SUBNODE_NAME {
            return err(
                format!("{p}.name"),
                format!("at most {MAX_SUBNODE_NAME} bytes, got {}", sub.name.len()),
            );
        }
        if a.subnodes[..m].iter().any(|o| o.name == sub.name) {
            return err(
                format!("{p}.name"),
                format!("duplicate subnode name \"{}\"", sub.name),
            );
        }
        if !sub.gain.is_finite() {
            return err(
                format!("{p}.gain"),
                format!("must be finite, got {}", sub.gain),
            );
        }
        check_range(&format!("{p}.decay"), sub.decay, 0.0, 1.0)?;
    }
    if !a.subnodes.is_empty() && a.kind == AreaKind::Input {
        return err(
            format!("{path}.subnodes"),
            "an input area is set by the world; it has no subnodes",
        );
    }
    if let Some(eps) = a.stable_difference {
        if !eps.is_finite() {
            return err(
                format!("{path}.stable_difference"),
                format!("expected a finite positive number, got {eps}"),
            );
        }
        check_positive(&format!("{path}.stable_difference"), eps)?;
    }
    Ok(())
}

/// The calibration keys of an area: the thesis' factor is 1 / (a U), so
/// its modes need a > 0; the homeostatic controller's keys in their ranges
/// (equations.md section 14).
fn check_calibration(path: &str, c: &crate::model::Calibration) -> R {
    use crate::model::CalibrationMode::{Homeostatic, Thesis};
    if matches!(c.mode, Thesis | Homeostatic) {
        for (key, v) in [("excitatory", c.excitatory), ("inhibitory", c.inhibitory)] {
            if !(v > 0.0 && v.is_finite()) {
                return err(
                    format!("{path}.{key}"),
                    "calibration modes thesis and homeostatic divide by the calibration: it must be > 0",
                );
            }
        }
    }
    if c.mode != Homeostatic {
        return Ok(());
    }
    let ranges = [
        ("target", c.target, 0.0, 1.0, "in (0, 1)"),
        ("rate", c.rate, 0.0, 1.0, "in (0, 1]"),
        ("max_error", c.max_error, 0.0, 10.0, "in (0, 10]"),
    ];
    for (key, v, lo, hi, what) in ranges {
        let inside = v > lo && (v < hi || (v == hi && key != "target"));
        if !inside {
            return err(format!("{path}.{key}"), format!("must be {what} (got {v})"));
        }
    }
    check_schedule(&format!("{path}.schedule"), &c.schedule)
}

/// The model's clamps: a known area, exactly one of `rect` (inside the
/// area, `x0 <= x1`, `y0 <= y1`) and `nodes` (each inside it), a schedule.
pub(super) fn check_clamps(model: &Model) -> R {
    for (i, c) in model.clamps.iter().enumerate() {
        let path = format!("clamps[{i}]");
        let a = &model.areas[area_ref(model, &format!("{path}.area"), &c.area)?];
        let (w, h) = (a.size[0], a.size[1]);
        match (&c.rect, &c.nodes) {
            (Some(_), Some(_)) | (None, None) => {
                return err(path, "give exactly one of \"rect\" and \"nodes\"");
            }
            (Some([x0, y0, x1, y1]), None) => {
                if x0 > x1 || y0 > y1 || *x1 >= w || *y1 >= h {
                    return err(
                        format!("{path}.rect"),
                        format!(
                            "[x0, y0, x1, y1] = [{x0}, {y0}, {x1}, {y1}] must have x0 <= x1 < {w} and y0 <= y1 < {h} (area {} is {w} x {h})",
                            a.name
                        ),
                    );
                }
            }
            (None, Some(nodes)) => {
                if let Some(j) = nodes.iter().position(|&[x, y]| x >= w || y >= h) {
                    let [x, y] = nodes[j];
                    return err(
                        format!("{path}.nodes[{j}]"),
                        format!("node ({x}, {y}) is outside area {} ({w} x {h})", a.name),
                    );
                }
            }
        }
        check_schedule(&format!("{path}.schedule"), &c.schedule)?;
    }
    Ok(())
}
