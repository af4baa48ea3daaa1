//! Semantic validation of a parsed model. Every fault names its JSON path.

use super::*;
use crate::schedule::Schedule;
use crate::state::Stage;

/// Largest side of an area, and largest area, that validation accepts.
pub const MAX_SIDE: u32 = 1 << 16;
pub const MAX_AREA_NODES: u64 = 1 << 27;
/// Largest transmission delay a class may have (equations.md section 11).
pub const MAX_DELAY: u32 = 1024;
/// Longest subnode name.
const MAX_SUBNODE_NAME: usize = 64;

/// The longest file name, in bytes, that nsp may derive from a name. 255 is
/// the limit of a path component on ext4, XFS, btrfs, tmpfs and most other
/// file systems (`NAME_MAX`): an area, link or class name whose files would
/// not fit is refused at validation, before anything is written, instead of
/// failing a run midway with partial output.
pub const MAX_FILE_NAME_BYTES: usize = 255;

/// What a temporary name adds to the file it stands in for:
/// `.NAME.tmpPID` (`record::npy::temp_path`), with room for a 10-digit pid.
const TEMP_NAME_EXTRA: usize = ".".len() + ".tmp".len() + 10;

/// The longest file name nsp writes for area `name`, temporary names
/// included: `AREA.STAGE.npy` (recordings, `checkpoints/*/areas/`) with the
/// longest stage name.
pub fn longest_area_file_name(name: &str) -> usize {
    let stage = Stage::ALL.iter().map(|s| s.name().len()).max().unwrap_or(0);
    name.len() + ".".len() + stage + ".npy".len() + TEMP_NAME_EXTRA
}

/// The longest file name nsp writes for class `class` of gross-link `link`,
/// temporary names included: `LINK.CLASS.npz` (weights, checkpoints) and
/// `LINK.CLASS.initial.png` / `LINK.CLASS.final.png` (figures), the longest.
pub fn longest_class_file_name(link: &str, class: &str) -> usize {
    let suffix = [".npz", ".initial.png", ".final.png"]
        .iter()
        .map(|s| s.len())
        .max()
        .unwrap_or(0);
    link.len() + ".".len() + class.len() + suffix + TEMP_NAME_EXTRA
}

/// A name as shown in a message: at most 24 characters of it.
fn shown(name: &str) -> String {
    if name.chars().count() <= 24 {
        name.to_string()
    } else {
        format!("{}...", name.chars().take(24).collect::<String>())
    }
}

/// Refuses a name whose longest derived file name (`longest`, for a name of
/// `len` bytes) would not fit [`MAX_FILE_NAME_BYTES`].
fn check_file_name(path: &str, name: &str, longest: usize, what: &str) -> R {
    if longest > MAX_FILE_NAME_BYTES {
        let most = name.len() - (longest - MAX_FILE_NAME_BYTES);
        return err(
            path,
            format!(
                "name \"{}\" ({} bytes) is too long: {what} would be {longest} bytes with its \
                 temporary name, over the file system's {MAX_FILE_NAME_BYTES}-byte limit \
                 (at most {most} bytes here)",
                shown(name),
                name.len()
            ),
        );
    }
    Ok(())
}

type R = Result<(), ModelError>;

fn err(path: impl Into<String>, message: impl Into<String>) -> R {
    Err(ModelError::new(path, message))
}

/// Rejects numbers an f32 cannot hold (JSON has no NaN or infinity, but
/// `1e300` would silently become infinity as f32).
pub(super) fn check_numbers(v: &serde_json::Value, path: &mut String) -> R {
    match v {
        serde_json::Value::Number(n) => {
            if let Some(f) = n.as_f64() {
                // Judged by the f32 it becomes: a value that rounds to
                // f32::MAX (as the resolved model in manifest.json writes
                // it) is fine; one that becomes infinity is not.
                if !f.is_finite() || !(f as f32).is_finite() {
                    let p = if path.is_empty() { "." } else { path.as_str() };
                    return err(p, format!("number {n} is not a finite 32-bit float"));
                }
            }
            Ok(())
        }
        serde_json::Value::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                let len = path.len();
                path.push_str(&format!("[{i}]"));
                check_numbers(item, path)?;
                path.truncate(len);
            }
            Ok(())
        }
        serde_json::Value::Object(map) => {
            for (k, item) in map {
                let len = path.len();
                if !path.is_empty() {
                    path.push('.');
                }
                path.push_str(k);
                check_numbers(item, path)?;
                path.truncate(len);
            }
            Ok(())
        }
        _ => Ok(()),
    }
}

/// The closest of `options` to `word`, if it is close enough to suggest.
pub fn did_you_mean<'a>(word: &str, options: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    options
        .into_iter()
        .map(|o| (strsim::jaro_winkler(word, o), o))
        .filter(|(score, _)| *score > 0.8)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, o)| o)
}

/// Adds a did-you-mean to serde's "unknown field/variant" messages.
pub(super) fn explain_serde(msg: &str) -> String {
    for kind in ["unknown field `", "unknown variant `"] {
        if let Some(rest) = msg.strip_prefix(kind) {
            if let Some((word, tail)) = rest.split_once('`') {
                let options: Vec<&str> = tail.split('`').skip(1).step_by(2).collect();
                if let Some(best) = did_you_mean(word, options.iter().copied()) {
                    return format!("{msg} (did you mean `{best}`?)");
                }
            }
        }
    }
    msg.to_string()
}

fn check_name(path: &str, name: &str) -> R {
    if name.is_empty()
        || !name
            .chars()
            .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
    {
        return err(
            path,
            format!("name \"{name}\" must be non-empty [a-z0-9_]+"),
        );
    }
    Ok(())
}

fn check_schedule(path: &str, s: &Schedule) -> R {
    if s.every == 0 {
        return err(format!("{path}.every"), "must be at least 1 (got 0)");
    }
    if let Some(end) = s.end {
        if end < s.start {
            return err(
                format!("{path}.end"),
                format!("end {end} is before start {}", s.start),
            );
        }
    }
    Ok(())
}

fn check_range(path: &str, x: f32, lo: f32, hi: f32) -> R {
    if !(lo..=hi).contains(&x) {
        return err(path, format!("expected a value in [{lo}, {hi}], got {x}"));
    }
    Ok(())
}

fn check_positive(path: &str, x: f32) -> R {
    if x.is_nan() || x <= 0.0 {
        return err(path, format!("expected a positive number, got {x}"));
    }
    Ok(())
}

fn area_ref(model: &Model, path: &str, name: &str) -> Result<usize, ModelError> {
    model.area_index(name).ok_or_else(|| {
        let names: Vec<&str> = model.areas.iter().map(|a| a.name.as_str()).collect();
        let hint = did_you_mean(name, names.iter().copied())
            .map(|b| format!("did you mean \"{b}\"? "))
            .unwrap_or_default();
        ModelError::new(
            path,
            format!(
                "no area named \"{name}\" ({hint}areas: {})",
                names.join(", ")
            ),
        )
    })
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

/// One item of a record spec.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct RecordItem {
    pub area: usize,
    pub stage: Stage,
}

/// Parses a record spec (`all`, `AREA`, `AREA.STAGE`, comma-separated) into
/// sorted, de-duplicated items. `path` names where the spec came from.
pub fn parse_record_spec(
    model: &Model,
    spec: &str,
    path: &str,
) -> Result<Vec<RecordItem>, ModelError> {
    let mut items = Vec::new();
    for part in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        if part == "all" {
            for area in 0..model.areas.len() {
                items.extend(Stage::ALL.iter().map(|&stage| RecordItem { area, stage }));
            }
            continue;
        }
        let (name, stage) = match part.split_once('.') {
            Some((a, s)) => (a, Some(s)),
            None => (part, None),
        };
        let area = area_ref(model, path, name)?;
        match stage {
            None => items.extend(Stage::ALL.iter().map(|&stage| RecordItem { area, stage })),
            Some(s) => {
                let stage: Stage = s.parse().map_err(|m: String| ModelError::new(path, m))?;
                items.push(RecordItem { area, stage });
            }
        }
    }
    items.sort();
    items.dedup();
    Ok(items)
}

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

fn check_link(model: &Model, i: usize, link: &GrossLink) -> R {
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

fn check_world(model: &Model) -> R {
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
        if arm.v_floor > arm.v_ceiling {
            return err(
                "world.arm.v_floor",
                format!("v_floor {} > v_ceiling {}", arm.v_floor, arm.v_ceiling),
            );
        }
        check_schedule("world.arm.schedule", &arm.schedule)?;
    }
    if let Some(eye) = &w.eye {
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
    }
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
    for (i, o) in w.objects.iter().enumerate() {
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

/// The model's clamps: a known area, exactly one of `rect` (inside the
/// area, `x0 <= x1`, `y0 <= y1`) and `nodes` (each inside it), a schedule.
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

fn check_clamps(model: &Model) -> R {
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

/// Checks everything serde cannot: references, sizes, ranges, schedules.
pub(super) fn validate(model: &Model) -> R {
    check_name("name", &model.name.replace('-', "_"))?;
    check_neuron("neuron", &model.neuron)?;
    if model.areas.is_empty() {
        return err("areas", "a model needs at least one area");
    }
    for (i, a) in model.areas.iter().enumerate() {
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
    }
    for (i, l) in model.links.iter().enumerate() {
        if model.links[..i].iter().any(|o| o.name == l.name) {
            return err(
                format!("links[{i}].name"),
                format!("duplicate link name \"{}\"", l.name),
            );
        }
        check_link(model, i, l)?;
    }
    check_world(model)?;
    check_clamps(model)?;
    check_schedule("record.schedule", &model.record.schedule)?;
    parse_record_spec(model, &model.record.spec, "record.spec")?;
    check_schedule("draw.schedule", &model.draw.schedule)?;
    for (i, p) in model.draw.panels.iter().enumerate() {
        area_ref(model, &format!("draw.panels[{i}].area"), &p.area)?;
        p.stage
            .parse::<Stage>()
            .map_err(|m| ModelError::new(format!("draw.panels[{i}].stage"), m))?;
        if let Some([lo, hi]) = p.range {
            if lo >= hi {
                return err(
                    format!("draw.panels[{i}].range"),
                    format!("lo {lo} must be below hi {hi}"),
                );
            }
        }
    }
    Ok(())
}
