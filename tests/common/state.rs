//! The one comparator of engine states the tests use: bit for bit, so
//! `-0.0` against `0.0`, or two NaN payloads, differ too (`State`'s
//! `PartialEq` would let the first pass and fail the second).

use nsp::state::{Stage, State};

/// The first float that differs bitwise between `u` and `v`, as
/// "WHAT i: a vs b", or a length difference.
fn floats(what: &str, u: &[f32], v: &[f32]) -> Option<String> {
    if u.len() != v.len() {
        return Some(format!("{what}: lengths differ"));
    }
    let i = (0..u.len()).find(|&i| u[i].to_bits() != v[i].to_bits())?;
    Some(format!("{what} {i}: {:e} vs {:e}", u[i], v[i]))
}

/// The first integer that differs between `u` and `v`.
fn counts<T: PartialEq + std::fmt::Display>(what: &str, u: &[T], v: &[T]) -> Option<String> {
    if u.len() != v.len() {
        return Some(format!("{what}: lengths differ"));
    }
    let i = (0..u.len()).find(|&i| u[i] != v[i])?;
    Some(format!("{what} {i}: {} vs {}", u[i], v[i]))
}

/// Float rows (subnodes, delay history), each compared bitwise.
fn rows(what: &str, u: &[Vec<f32>], v: &[Vec<f32>]) -> Option<String> {
    if u.len() != v.len() {
        return Some(format!("{what}: counts differ"));
    }
    u.iter()
        .zip(v)
        .enumerate()
        .find_map(|(m, (x, y))| floats(&format!("{what}[{m}] node"), x, y))
}

/// The first difference between two states, bit for bit: every stage of
/// every area, its subnode states, delay history, sleeping flags, rho and
/// moved cycles, and every weight; or `None` when they are the same.
pub fn first_difference(a: &State, b: &State) -> Option<String> {
    if a.areas.len() != b.areas.len() || a.weights.len() != b.weights.len() {
        return Some("different shapes".into());
    }
    for (ai, (x, y)) in a.areas.iter().zip(&b.areas).enumerate() {
        for stage in Stage::ALL {
            let what = format!("area {ai} {stage} node");
            let d = match (x.float_stage(stage), y.float_stage(stage)) {
                (Some(u), Some(v)) => floats(&what, u, v),
                // The refractory counter is the one integer stage.
                _ => counts(&what, &x.refractory, &y.refractory),
            };
            if d.is_some() {
                return d;
            }
        }
        let d = rows(&format!("area {ai} subnode"), &x.subnodes, &y.subnodes)
            .or_else(|| rows(&format!("area {ai} history"), &x.history, &y.history))
            .or_else(|| counts(&format!("area {ai} asleep node"), &x.asleep, &y.asleep))
            .or_else(|| floats(&format!("area {ai} rho node"), &x.rho, &y.rho))
            .or_else(|| counts(&format!("area {ai} moved node"), &x.moved, &y.moved));
        if d.is_some() {
            return d;
        }
    }
    a.weights
        .iter()
        .zip(&b.weights)
        .enumerate()
        .find_map(|(k, (u, v))| floats(&format!("class {k} link"), u, v))
}
