//! Structural plasticity (equations.md section 13; thesis 6.1, "links go
//! through growth or attrition"): per plastic class, a counter per link of
//! the consecutive cycles its weight stayed below `prune_below`; on the
//! rule's schedule, between cycles, links whose counter reached
//! `for_cycles` die, rows over the fan-in budget keep their strongest
//! links, and new links grow by the class' own connectivity function
//! (`growth::row_candidates`, the code initial growth runs) from a random
//! stream keyed by the seed, the gross-link and the event, one stream per
//! row, so the result depends on neither the thread count nor the engine.
//!
//! The CSR is rebuilt here, on the host, and handed to the engine with
//! [`Engine::set_class_links`]; [`Plasticity::after_cycle`] is the phase
//! [`crate::Simulation`] runs after each cycle.

use super::{event_key, row_candidates, row_rng, with_link_pattern, GrowthError, PatternUse, Plan};
use crate::csr::Csr;
use crate::engine::{Engine, EngineError};
use crate::growth::connectivity::Pattern;
use crate::model::{Model, Plasticity as Rule};
use crate::network::Network;
use rand_chacha::rand_core::RngCore;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Whether rule `rule` watches weights after cycle `t` (its development
/// period: from the schedule's start to its end, every cycle).
pub fn watches(rule: &Rule, t: u64) -> bool {
    t >= rule.schedule.start && rule.schedule.end.is_none_or(|e| t <= e)
}

/// One cycle's count: `below[l] + 1` where `c_l < theta_P`, else 0.
pub fn count_below(rule: &Rule, weights: &[f32], below: &mut [u32]) {
    for (z, &w) in below.iter_mut().zip(weights) {
        *z = if w < rule.prune_below {
            z.saturating_add(1)
        } else {
            0
        };
    }
}

/// One row's links: `(column, weight, below)`, in CSR order.
type Row = Vec<(u32, f32, u32)>;

/// The rows of `csr` with their counters.
fn rows_of(csr: &Csr, below: &[u32]) -> Vec<Row> {
    (0..csr.rows)
        .map(|i| {
            csr.row(i)
                .map(|l| (csr.col_idx[l], csr.weights[l], below[l]))
                .collect()
        })
        .collect()
}

/// Attrition of one row: links below for `for_cycles` cycles die; a row
/// still over the budget keeps its `B` strongest links (ties: the earlier
/// link), in their order.
pub fn prune_row(rule: &Rule, row: &mut Row) {
    row.retain(|&(_, _, z)| z < rule.for_cycles);
    if let Some(b) = rule.fan_in.map(|b| b as usize) {
        if row.len() > b {
            let mut order: Vec<usize> = (0..row.len()).collect();
            order.sort_by(|&i, &j| row[j].1.total_cmp(&row[i].1).then(i.cmp(&j)));
            let mut keep = vec![false; row.len()];
            for &i in &order[..b] {
                keep[i] = true;
            }
            let mut i = 0;
            row.retain(|_| {
                i += 1;
                keep[i - 1]
            });
        }
    }
}

/// How many links row `row` may grow at this event.
fn room(rule: &Rule, row: &Row) -> usize {
    let budget = rule.fan_in.map_or(usize::MAX, |b| b as usize);
    (rule.grow_per_event as usize).min(budget.saturating_sub(row.len()))
}

/// Chooses `room` of the grown candidates `grown` (column order) with a
/// partial Fisher-Yates shuffle drawn from the row's stream after its
/// candidates, so no part of the source is favoured; returned in column
/// order.
fn choose(grown: Vec<(u32, f32)>, room: usize, rng: &mut ChaCha8Rng) -> Vec<(u32, f32)> {
    if grown.len() <= room {
        return grown;
    }
    let mut idx: Vec<usize> = (0..grown.len()).collect();
    for i in 0..room {
        let j = i + (rng.next_u32() as usize) % (idx.len() - i);
        idx.swap(i, j);
    }
    let mut chosen = idx[..room].to_vec();
    chosen.sort_unstable();
    chosen.into_iter().map(|i| grown[i]).collect()
}

/// Regrowth of some rows at one event: the candidates class `class` of the
/// gross-link grows in each, without the columns the row links already.
struct Regrow<'a> {
    class: usize,
    rule: &'a Rule,
    rows: Vec<Row>,
}

impl PatternUse for Regrow<'_> {
    type Out = Vec<Row>;
    fn using<P: Pattern>(self, plan: &Plan, pat: &P) -> Result<Vec<Row>, GrowthError> {
        let Regrow { class, rule, rows } = self;
        Ok(rows
            .into_par_iter()
            .enumerate()
            .map(|(i, mut row)| {
                let room = room(rule, &row);
                if room == 0 {
                    return row;
                }
                let mut rng = row_rng(plan.key, i);
                let mut grown = Vec::new();
                row_candidates(plan, pat, i, &mut rng, |k, col, w| {
                    if k == class && !row.iter().any(|l| l.0 == col) {
                        grown.push((col, rule.initial_weight.unwrap_or(w)));
                    }
                });
                // Mirroring may offer a column twice: it grows once.
                grown.dedup_by_key(|g| g.0);
                for (col, w) in choose(grown, room, &mut rng) {
                    let at = row.partition_point(|l| l.0 <= col);
                    row.insert(at, (col, w, 0));
                }
                row
            })
            .collect())
    }
}

/// The links of class `class` (gross-link `link`, class `k` in it) after
/// the event following cycle `t`: `csr` (with weights) and its counters
/// `below` go in, the new CSR and counters come out.
pub fn rewire(
    model: &Model,
    (link, k): (usize, usize),
    t: u64,
    csr: &Csr,
    below: &[u32],
) -> Result<(Csr, Vec<u32>), GrowthError> {
    let rule = model.links[link].classes[k]
        .plasticity
        .as_ref()
        .ok_or_else(|| GrowthError::Invalid {
            path: format!("links[{link}].classes[{k}].plasticity"),
            message: "the class has no plasticity".into(),
        })?;
    let mut rows = rows_of(csr, below);
    for row in &mut rows {
        prune_row(rule, row);
    }
    if rule.grow_per_event > 0 {
        let key = event_key(model.seed, link, t);
        let regrow = Regrow {
            class: k,
            rule,
            rows,
        };
        rows = with_link_pattern(model, link, key, regrow)?;
    }
    let below = rows.iter().flatten().map(|l| l.2).collect();
    let lists: Vec<Vec<(u32, f32)>> = rows
        .iter()
        .map(|r| r.iter().map(|l| (l.0, l.1)).collect())
        .collect();
    Ok((Csr::from_rows(csr.cols, &lists), below))
}

/// A plastic class' state between cycles.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClassState {
    /// The class' index in the network.
    pub class: usize,
    /// Its current topology (row pointers and columns; weights empty):
    /// `None` until the first event needs it (grown again from the model).
    #[serde(skip)]
    pub topology: Option<Csr>,
    /// z_l per link in CSR order (empty until the first watched cycle).
    #[serde(skip)]
    pub below: Vec<u32>,
    /// `[cycle, links]` after each event.
    pub link_counts: Vec<[u64; 2]>,
}

/// Every plastic class of a run.
#[derive(Clone, Debug)]
pub struct Plasticity {
    model: Model,
    pub classes: Vec<ClassState>,
}

impl Plasticity {
    /// The plasticity of a validated model; `None` when no class has a
    /// rule (the cycle is then exactly as before).
    pub fn of(model: &Model) -> Option<Plasticity> {
        let mut classes = Vec::new();
        let mut index = 0;
        for link in &model.links {
            for c in &link.classes {
                if c.plasticity.is_some() {
                    classes.push(ClassState {
                        class: index,
                        topology: None,
                        below: Vec::new(),
                        link_counts: Vec::new(),
                    });
                }
                index += 1;
            }
        }
        (!classes.is_empty()).then(|| Plasticity {
            model: model.clone(),
            classes,
        })
    }

    /// `(gross-link, class in it)` of network class `class`.
    fn place(&self, class: usize) -> (usize, usize) {
        let mut index = 0;
        for (li, link) in self.model.links.iter().enumerate() {
            if class < index + link.classes.len() {
                return (li, class - index);
            }
            index += link.classes.len();
        }
        (usize::MAX, usize::MAX)
    }

    fn rule(&self, class: usize) -> &Rule {
        let (li, k) = self.place(class);
        self.model.links[li].classes[k]
            .plasticity
            .as_ref()
            .expect("a plastic class")
    }

    /// Whether any class watches its weights after cycle `t` (the
    /// simulation then ends a stretch of cycles there).
    pub fn watches(&self, t: u64) -> bool {
        self.classes.iter().any(|c| watches(self.rule(c.class), t))
    }

    /// The phase after cycle `t`: counts each watched class' links below
    /// and, on an event, rewires the class and hands the engine its links.
    pub fn after_cycle(&mut self, t: u64, engine: &mut dyn Engine) -> Result<(), EngineError> {
        let failed = |e: GrowthError| EngineError::BadState(format!("plasticity: {e}"));
        for i in 0..self.classes.len() {
            let class = self.classes[i].class;
            let rule = self.rule(class).clone();
            if !watches(&rule, t) {
                continue;
            }
            let place = self.place(class);
            if self.classes[i].topology.is_none() {
                let mut csr = super::grow_gross_link(&self.model, place.0)
                    .map_err(failed)?
                    .swap_remove(place.1);
                csr.weights = Vec::new();
                self.classes[i].topology = Some(csr);
            }
            let weights = engine.read_weights(class)?;
            let c = &mut self.classes[i];
            if c.below.len() != weights.len() {
                c.below = vec![0; weights.len()];
            }
            count_below(&rule, &weights, &mut c.below);
            if !rule.schedule.fires(t) {
                continue;
            }
            let mut csr = c.topology.clone().expect("loaded above");
            csr.weights = weights;
            let (new, below) = rewire(&self.model, place, t, &csr, &c.below).map_err(failed)?;
            engine.set_class_links(class, &new)?;
            c.link_counts.push([t, new.nnz() as u64]);
            c.below = below;
            c.topology = Some(Csr {
                weights: Vec::new(),
                ..new
            });
        }
        Ok(())
    }

    /// Continues from a checkpoint: its plastic classes' state (topology,
    /// counters, link counts), each topology's column count from `net`.
    /// Refuses classes that are not this model's plastic ones.
    pub fn restore(&mut self, saved: &[ClassState], net: &Network) -> Result<(), EngineError> {
        let mine: Vec<usize> = self.classes.iter().map(|c| c.class).collect();
        let theirs: Vec<usize> = saved.iter().map(|c| c.class).collect();
        if mine != theirs {
            return Err(EngineError::BadState(format!(
                "the checkpoint's plastic classes {theirs:?} are not the model's {mine:?}"
            )));
        }
        for (c, s) in self.classes.iter_mut().zip(saved) {
            let mut s = s.clone();
            if let (Some(t), Some(n)) = (s.topology.as_mut(), net.classes.get(s.class)) {
                t.cols = n.csr.cols;
            }
            *c = s;
        }
        Ok(())
    }

    /// `net` with each plastic class' current topology (weights empty):
    /// what the weights an engine holds now are laid out by.
    pub fn network(&self, net: &Network) -> Network {
        let mut net = net.clone();
        for c in &self.classes {
            if let (Some(t), Some(n)) = (&c.topology, net.classes.get_mut(c.class)) {
                n.csr = Csr {
                    weights: Vec::new(),
                    ..t.clone()
                };
            }
        }
        net
    }
}
