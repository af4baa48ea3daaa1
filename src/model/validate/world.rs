//! The world: bounds, arm, eye, oscillators, objects.

use super::*;

pub(super) fn check_world(model: &Model) -> R {
    let w = &model.world;
    let [x0, y0, x1, y1] = w.bounds;
    if x0 >= x1 || y0 >= y1 {
        return err(
            "world.bounds",
            format!(
                "expected [x0, y0, x1, y1] with x0 < x1 and y0 < y1, got {:?}",
                w.bounds
            ),
        );
    }
    if let Some(arm) = &w.arm {
        check_arm(model, arm)?;
    }
    if let Some(eye) = &w.eye {
        check_eye(model, eye)?;
    }
    check_oscillators(model)?;
    check_objects(&w.objects)
}

/// The arm: a sender area of two nodes per joint, one angle and one limit
/// per joint, positive lengths, its velocity keys in order.
fn check_arm(model: &Model, arm: &Arm) -> R {
    let a = &model.areas[area_ref(model, "world.arm.sender", &arm.sender)?];
    if a.kind != AreaKind::Sender {
        return err(
            "world.arm.sender",
            format!("area \"{}\" must have kind \"sender\"", a.name),
        );
    }
    let j = arm.joints();
    if j == 0 {
        return err("world.arm.lengths", "the arm needs at least one segment");
    }
    if a.nodes() != 2 * j {
        return err(
            "world.arm.sender",
            format!(
                "sender area \"{}\" has {} nodes; an arm of {j} joints needs {} (agonist and antagonist per joint)",
                a.name,
                a.nodes(),
                2 * j
            ),
        );
    }
    for (i, &l) in arm.lengths.iter().enumerate() {
        check_positive(&format!("world.arm.lengths[{i}]"), l)?;
    }
    check_positive("world.arm.width", arm.width)?;
    if arm.angles.len() != j {
        return err(
            "world.arm.angles",
            format!(
                "expected {j} angles (one per joint), got {}",
                arm.angles.len()
            ),
        );
    }
    if arm.limits.len() != j {
        return err(
            "world.arm.limits",
            format!(
                "expected {j} limits (one per joint), got {}",
                arm.limits.len()
            ),
        );
    }
    for (i, [lo, hi]) in arm.limits.iter().enumerate() {
        if lo > hi {
            return err(
                format!("world.arm.limits[{i}]"),
                format!("lo {lo} > hi {hi}"),
            );
        }
        check_range(&format!("world.arm.angles[{i}]"), arm.angles[i], *lo, *hi)?;
    }
    // The part of the velocity kept from one move to the next.
    check_range("world.arm.decay", arm.decay, 0.0, 1.0)?;
    if arm.gain.is_nan() || arm.gain < 0.0 {
        return err(
            "world.arm.gain",
            format!(
                "expected a number >= 0 (a negative gain swaps agonist and antagonist), got {}",
                arm.gain
            ),
        );
    }
    if arm.v_floor > arm.v_ceiling {
        return err(
            "world.arm.v_floor",
            format!("v_floor {} > v_ceiling {}", arm.v_floor, arm.v_ceiling),
        );
    }
    check_schedule("world.arm.schedule", &arm.schedule)?;
    Ok(())
}

/// The eye: an input area as retina, a positive field of view.
fn check_eye(model: &Model, eye: &Eye) -> R {
    let a = &model.areas[area_ref(model, "world.eye.retina", &eye.retina)?];
    if a.kind != AreaKind::Input {
        return err(
            "world.eye.retina",
            format!("area \"{}\" must have kind \"input\"", a.name),
        );
    }
    check_positive("world.eye.size[0]", eye.size[0])?;
    check_positive("world.eye.size[1]", eye.size[1])?;
    if eye.supersample > 64 {
        return err(
            "world.eye.supersample",
            format!("at most 64 samples per side, got {}", eye.supersample),
        );
    }
    check_schedule("world.eye.schedule", &eye.schedule)?;
    Ok(())
}

/// Oscillators: each drives an input area no other source drives, with one
/// phase per node when phases are given.
fn check_oscillators(model: &Model) -> R {
    let w = &model.world;
    let mut driven: Vec<(usize, String)> = w
        .eye
        .as_ref()
        .and_then(|e| model.area_index(&e.retina))
        .map(|i| (i, "world.eye".to_string()))
        .into_iter()
        .collect();
    for (i, o) in w.oscillators.iter().enumerate() {
        let path = format!("world.oscillators[{i}]");
        let ai = area_ref(model, &format!("{path}.area"), &o.area)?;
        let a = &model.areas[ai];
        if a.kind != AreaKind::Input {
            return err(
                format!("{path}.area"),
                format!("area \"{}\" must have kind \"input\"", a.name),
            );
        }
        if let Some((_, by)) = driven.iter().find(|(d, _)| *d == ai) {
            return err(
                format!("{path}.area"),
                format!("area \"{}\" is already driven by {by}", a.name),
            );
        }
        driven.push((ai, path.clone()));
        check_positive(&format!("{path}.period"), o.period)?;
        // Its outputs are area outputs, in [0, 1].
        check_range(&format!("{path}.amplitude"), o.amplitude, 0.0, 1.0)?;
        if let Some(ph) = &o.phases {
            if ph.len() != a.nodes() {
                return err(
                    format!("{path}.phases"),
                    format!(
                        "expected {} phases (one per node of \"{}\"), got {}",
                        a.nodes(),
                        a.name,
                        ph.len()
                    ),
                );
            }
        }
        check_schedule(&format!("{path}.schedule"), &o.schedule)?;
    }
    Ok(())
}

/// Objects: positive radius or sides.
fn check_objects(objects: &[Object]) -> R {
    for (i, o) in objects.iter().enumerate() {
        let path = format!("world.objects[{i}]");
        match o.shape {
            ObjectShape::Disc => check_positive(&format!("{path}.radius"), o.radius)?,
            ObjectShape::Rect => {
                check_positive(&format!("{path}.size[0]"), o.size[0])?;
                check_positive(&format!("{path}.size[1]"), o.size[1])?;
            }
        }
    }
    Ok(())
}
