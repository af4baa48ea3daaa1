//! Gross links, their classes and connectivity functions, plasticity.

use super::*;

/// Which link signs a connectivity function grows; `None` for the
/// sign-neutral functions (one_to_one, full, segmented), whose links all go
/// to the gross-link's single class.
fn signs_grown(c: &Connectivity) -> Option<(bool, bool)> {
    match c {
        Connectivity::Gaussian { .. } => Some((true, false)),
        Connectivity::InhibitoryGaussian { .. } => Some((false, true)),
        Connectivity::LateralInhibition { .. } => Some((true, true)),
        Connectivity::LateralInhibitionRings { probabilities, .. } => Some((
            probabilities.iter().any(|&p| p > 0.0),
            probabilities.iter().any(|&p| p < 0.0),
        )),
        _ => None,
    }
}

fn check_connectivity(path: &str, c: &Connectivity, from: &Area, to: &Area) -> R {
    let p = format!("{path}.connectivity");
    match c {
        Connectivity::Gaussian { range, sigma, peak }
        | Connectivity::InhibitoryGaussian { range, sigma, peak } => {
            check_positive(&format!("{p}.range"), *range)?;
            check_positive(&format!("{p}.sigma"), *sigma)?;
            check_range(&format!("{p}.peak"), *peak, -1.0, 1.0)?;
            if *peak < 0.0 {
                return err(
                    format!("{p}.peak"),
                    "must be >= 0 (use inhibitory_gaussian for inhibition)",
                );
            }
        }
        Connectivity::LateralInhibition {
            range,
            sigma_e,
            sigma_i,
            peak,
        } => {
            check_positive(&format!("{p}.range"), *range)?;
            check_positive(&format!("{p}.sigma_e"), *sigma_e)?;
            check_positive(&format!("{p}.sigma_i"), *sigma_i)?;
            if sigma_e >= sigma_i {
                return err(
                    format!("{p}.sigma_i"),
                    format!("must be larger than sigma_e ({sigma_e}), got {sigma_i}"),
                );
            }
            check_range(&format!("{p}.peak"), *peak, 0.0, 1.0)?;
        }
        Connectivity::LateralInhibitionRings {
            range,
            radii,
            probabilities,
        } => {
            check_positive(&format!("{p}.range"), *range)?;
            if radii.is_empty() || radii.len() != probabilities.len() {
                return err(
                    format!("{p}.probabilities"),
                    format!(
                        "needs one probability per ring: {} radii, {} probabilities",
                        radii.len(),
                        probabilities.len()
                    ),
                );
            }
            let mut last = 0.0;
            for (i, &r) in radii.iter().enumerate() {
                if r <= last || r > 1.0 {
                    return err(
                        format!("{p}.radii[{i}]"),
                        format!("radii must increase within (0, 1] (fractions of range), got {r}"),
                    );
                }
                last = r;
            }
            for (i, &q) in probabilities.iter().enumerate() {
                check_range(&format!("{p}.probabilities[{i}]"), q, -1.0, 1.0)?;
            }
        }
        Connectivity::OneToOne { probability } => {
            if from.size != to.size {
                return err(
                    format!("{p}.type"),
                    format!(
                        "one_to_one needs areas of the same size: {} is {:?}, {} is {:?}",
                        from.name, from.size, to.name, to.size
                    ),
                );
            }
            check_range(&format!("{p}.probability"), *probability, 0.0, 1.0)?;
        }
        Connectivity::Full { probability } => {
            check_range(&format!("{p}.probability"), *probability, 0.0, 1.0)?;
        }
        Connectivity::Segmented { axis, probability } => {
            check_range(&format!("{p}.probability"), *probability, 0.0, 1.0)?;
            let (big, small) = if from.nodes() >= to.nodes() {
                (from, to)
            } else {
                (to, from)
            };
            let extent = match axis {
                Axis::X => big.width(),
                Axis::Y => big.height(),
            };
            if extent < small.nodes() {
                return err(
                    format!("{p}.axis"),
                    format!(
                        "{} has {extent} nodes along {axis:?}, fewer than the {} stripes {} needs",
                        big.name,
                        small.nodes(),
                        small.name
                    ),
                );
            }
        }
    }
    Ok(())
}

fn check_class(path: &str, c: &LinkClass) -> R {
    check_name(&format!("{path}.name"), &c.name)?;
    match c.weight {
        WeightInit::Uniform([lo, hi]) => {
            if lo > hi {
                return err(
                    format!("{path}.weight.uniform"),
                    format!("lo {lo} > hi {hi}"),
                );
            }
            check_range(&format!("{path}.weight.uniform[0]"), lo, 0.0, 1.0)?;
            check_range(&format!("{path}.weight.uniform[1]"), hi, 0.0, 1.0)?;
        }
        WeightInit::Constant(w) => check_range(&format!("{path}.weight.constant"), w, 0.0, 1.0)?,
    }
    // Outputs lie in (0, 1): a threshold below 0 would pass more than the
    // output, one above 1 nothing at all.
    check_range(&format!("{path}.threshold"), c.threshold, 0.0, 1.0)?;
    if c.priority < 0.0 {
        return err(
            format!("{path}.priority"),
            format!("must be >= 0, got {}", c.priority),
        );
    }
    if c.gain < 0.0 {
        return err(
            format!("{path}.gain"),
            format!("must be >= 0, got {}", c.gain),
        );
    }
    if let Some(l) = &c.learn {
        check_schedule(&format!("{path}.learn.schedule"), &l.schedule)?;
        if l.rate < 0.0 {
            return err(
                format!("{path}.learn.rate"),
                format!("must be >= 0, got {}", l.rate),
            );
        }
    }
    if let Some(p) = &c.plasticity {
        check_plasticity(&format!("{path}.plasticity"), p)?;
    }
    Ok(())
}

/// Equations.md section 13's ranges.
fn check_plasticity(path: &str, p: &crate::model::Plasticity) -> R {
    check_schedule(&format!("{path}.schedule"), &p.schedule)?;
    check_range(&format!("{path}.prune_below"), p.prune_below, 0.0, 1.0)?;
    if p.for_cycles == 0 {
        return err(format!("{path}.for_cycles"), "must be at least 1 (got 0)");
    }
    if let Some(w) = p.initial_weight {
        check_range(&format!("{path}.initial_weight"), w, 0.0, 1.0)?;
    }
    Ok(())
}

/// A class' delay and subnode (equations.md sections 10 and 11).
fn check_class_extras(path: &str, c: &LinkClass, to: &Area) -> R {
    if c.delay > MAX_DELAY {
        return err(
            format!("{path}.delay"),
            format!("at most {MAX_DELAY} cycles, got {}", c.delay),
        );
    }
    if let Some(name) = &c.subnode {
        if !to.subnodes.iter().any(|s| &s.name == name) {
            let names: Vec<&str> = to.subnodes.iter().map(|s| s.name.as_str()).collect();
            let hint = did_you_mean(name, names.iter().copied())
                .map(|b| format!("did you mean \"{b}\"? "))
                .unwrap_or_default();
            return err(
                format!("{path}.subnode"),
                format!(
                    "area \"{}\" has no subnode named \"{name}\" ({hint}subnodes: {})",
                    to.name,
                    if names.is_empty() {
                        "none".to_string()
                    } else {
                        names.join(", ")
                    }
                ),
            );
        }
    }
    Ok(())
}

pub(super) fn check_link(model: &Model, i: usize, link: &GrossLink) -> R {
    let path = format!("links[{i}]");
    check_name(&format!("{path}.name"), &link.name)?;
    check_file_name(
        &format!("{path}.name"),
        &link.name,
        longest_class_file_name(&link.name, "c"),
        "its weight files LINK.CLASS.npz and figures LINK.CLASS.initial.png",
    )?;
    let from = &model.areas[area_ref(model, &format!("{path}.from"), &link.from)?];
    let to = &model.areas[area_ref(model, &format!("{path}.to"), &link.to)?];
    if to.kind == AreaKind::Input {
        return err(
            format!("{path}.to"),
            format!(
                "area \"{}\" is an input area; links can only feed cortical or sender areas",
                to.name
            ),
        );
    }
    check_connectivity(&path, &link.connectivity, from, to)?;
    if link.classes.is_empty() {
        return err(format!("{path}.classes"), "needs at least one link class");
    }
    for (k, c) in link.classes.iter().enumerate() {
        check_class(&format!("{path}.classes[{k}]"), c)?;
        check_class_extras(&format!("{path}.classes[{k}]"), c, to)?;
        check_file_name(
            &format!("{path}.classes[{k}].name"),
            &c.name,
            longest_class_file_name(&link.name, &c.name),
            &format!(
                "with link \"{}\" ({} bytes), its figure LINK.CLASS.initial.png",
                shown(&link.name),
                link.name.len()
            ),
        )?;
        if link.classes[..k].iter().any(|o| o.name == c.name) {
            return err(
                format!("{path}.classes[{k}].name"),
                format!("duplicate class name \"{}\"", c.name),
            );
        }
    }
    let count = |s: Sign| link.classes.iter().filter(|c| c.sign == s).count();
    match signs_grown(&link.connectivity) {
        None => {
            if link.classes.len() != 1 {
                return err(
                    format!("{path}.classes"),
                    format!(
                        "{} grows one class of links; give exactly one class",
                        link.connectivity.type_name()
                    ),
                );
            }
        }
        Some((exc, inh)) => {
            for (grows, sign, word) in [
                (exc, Sign::Excitatory, "excitatory"),
                (inh, Sign::Inhibitory, "inhibitory"),
            ] {
                let n = count(sign);
                if grows && n != 1 {
                    return err(
                        format!("{path}.classes"),
                        format!(
                            "{} grows {word} links: give exactly one class with sign {word} (found {n})",
                            link.connectivity.type_name()
                        ),
                    );
                }
                if !grows && n > 0 {
                    return err(
                        format!("{path}.classes"),
                        format!(
                            "{} grows no {word} links, but a class has sign {word}",
                            link.connectivity.type_name()
                        ),
                    );
                }
            }
        }
    }
    Ok(())
}
