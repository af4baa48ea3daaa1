//! What the CPU engines share of subnodes, transmission delays and sleeping
//! nodes (equations.md sections 10-12): the state they add, its checks, and
//! the scalar rules, once, so the reference and the multi-core engine apply
//! the very same ones.

use super::EngineError;
use crate::network::Network;
use crate::state::{AreaState, State};

/// A node's float stages and subnode states before or after its update,
/// for the sleeping rule.
pub(crate) fn changed_less_than(eps: f32, before: &[f32], after: &[f32]) -> bool {
    before.iter().zip(after).all(|(&b, &a)| (a - b).abs() < eps)
}

/// Per area: the ring of past snapshots of an engine, `D_a + 1` rows
/// (row d = `o^(t-d)` during cycle t; see [`rotate`]), empty for an area
/// no class reads with a delay.
pub(crate) fn initial_rings(net: &Network, state: &State) -> Vec<Vec<Vec<f32>>> {
    net.delay_depths()
        .iter()
        .zip(&state.areas)
        .map(|(&d, s)| {
            if d == 0 {
                return Vec::new();
            }
            // The history the state carries (D rows, o^(t-1) first), or the
            // current output for a state without one; row D is scratch.
            let mut ring: Vec<Vec<f32>> = if s.history.len() == d {
                s.history.clone()
            } else {
                vec![s.output.clone(); d]
            };
            ring.push(s.output.clone());
            ring
        })
        .collect()
}

/// Start of cycle t: the oldest row (no longer read) becomes row 0 and
/// takes the start-of-phase output `o^(t)`, so row d is `o^(t-d)`.
pub(crate) fn rotate(ring: &mut [Vec<f32>], output: &[f32]) {
    if ring.is_empty() {
        return;
    }
    ring.rotate_right(1);
    ring[0].copy_from_slice(output);
}

/// The watch of a source area in cycle t (after its snapshot): a node that
/// moved by more than `eps` from `rho_j` takes it as its new reference and
/// records the cycle.
pub(crate) fn watch(eps: f32, output: &[f32], rho: &mut [f32], moved: &mut [u64], t: u64) {
    for ((&o, r), m) in output.iter().zip(rho.iter_mut()).zip(moved.iter_mut()) {
        if (o - *r).abs() > eps {
            *r = o;
            *m = t + 1;
        }
    }
}

/// Whether source node j, read with delay `d` by a node asleep since its
/// computation in cycle `s` (`asleep = s + 1`), may have moved since:
/// `m_j + d > s`.
#[inline]
pub(crate) fn input_moved(moved_j: u64, d: u32, asleep: u64) -> bool {
    moved_j != 0 && moved_j + d as u64 > asleep
}

/// Fills in the added state of an engine's start (or of a state without
/// it): zero subnodes, awake nodes, references at the current output.
pub(crate) fn complete(net: &Network, state: &mut State) {
    let depths = net.delay_depths();
    let watch = net.watch_eps();
    for (i, (a, s)) in net.areas.iter().zip(state.areas.iter_mut()).enumerate() {
        let n = a.nodes();
        if s.subnodes.len() != a.subnodes.len() {
            s.subnodes = vec![vec![0.0; n]; a.subnodes.len()];
        }
        if s.history.len() != depths[i] {
            s.history = vec![s.output.clone(); depths[i]];
        }
        let sleeping = a.stable_difference.is_some();
        if s.asleep.len() != if sleeping { n } else { 0 } {
            s.asleep = if sleeping { vec![0; n] } else { Vec::new() };
        }
        if watch[i].is_some() {
            if s.rho.len() != n || s.moved.len() != n {
                s.rho = s.output.clone();
                s.moved = vec![0; n];
            }
        } else {
            s.rho = Vec::new();
            s.moved = Vec::new();
        }
    }
}

/// Checks the added parts of a state against the network: each is either
/// absent (then [`complete`] fills it in) or of the network's shape.
pub(crate) fn check_shape(net: &Network, state: &State) -> Result<(), EngineError> {
    let depths = net.delay_depths();
    for (i, (a, s)) in net.areas.iter().zip(&state.areas).enumerate() {
        let n = a.nodes();
        let bad = |what: &str| {
            Err(EngineError::BadState(format!(
                "area {}: {what} do not fit the network",
                a.name
            )))
        };
        if !s.subnodes.is_empty()
            && (s.subnodes.len() != a.subnodes.len() || s.subnodes.iter().any(|u| u.len() != n))
        {
            return bad("the subnode states");
        }
        if !s.history.is_empty()
            && (s.history.len() != depths[i] || s.history.iter().any(|h| h.len() != n))
        {
            return bad("the delay history rows");
        }
        if !s.asleep.is_empty() && s.asleep.len() != n {
            return bad("the asleep flags");
        }
        if s.rho.len() != s.moved.len() || (!s.rho.is_empty() && s.rho.len() != n) {
            return bad("the watch references");
        }
    }
    Ok(())
}

/// An engine's state as the [`State`] the engines agree on: the rings'
/// first `D_a` rows as the history.
pub(crate) fn with_history(mut areas: Vec<AreaState>, rings: &[Vec<Vec<f32>>]) -> Vec<AreaState> {
    for (s, ring) in areas.iter_mut().zip(rings) {
        if !ring.is_empty() {
            s.history = ring[..ring.len() - 1].to_vec();
        }
    }
    areas
}
