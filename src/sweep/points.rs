//! The runs of a sweep: every point of the parameter grid (or every random
//! draw) for every seed, numbered in one fixed order so that shards,
//! merges and reruns agree on which run is which.

use super::spec::{Checked, Mode, Values};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;

/// One run: its index, its parameter values (in the spec's order) and seed.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub index: usize,
    pub values: Vec<Value>,
    pub seed: u64,
}

/// The key of random draws: fixed, so a spec always draws the same points.
const DRAW_KEY: u64 = 0x6e73_705f_7377_6565;

/// Value `i` of a range of `steps` values from `from` to `to`.
fn range_value(from: f64, to: f64, steps: usize, i: usize) -> Value {
    let x = if steps == 1 {
        from
    } else {
        from + (to - from) * i as f64 / (steps - 1) as f64
    };
    Value::from(x)
}

/// The values of a list or range.
fn listed(v: &Values) -> Vec<Value> {
    match v {
        Values::List(items) => items.clone(),
        Values::Range { from, to, steps } => (0..*steps)
            .map(|i| range_value(*from, *to, *steps, i))
            .collect(),
        Values::Uniform { .. } => unreachable!("uniform is checked to be random mode only"),
    }
}

/// All runs, seeds innermost: point p, seed s is run `p * seeds + s`.
pub fn points(c: &Checked) -> Vec<Point> {
    let combos: Vec<Vec<Value>> = match c.spec.mode {
        Mode::Grid => {
            let mut combos = vec![Vec::new()];
            for (_, v) in &c.params {
                let vals = listed(v);
                combos = combos
                    .into_iter()
                    .flat_map(|head| {
                        vals.iter().map(move |x| {
                            let mut h = head.clone();
                            h.push(x.clone());
                            h
                        })
                    })
                    .collect();
            }
            combos
        }
        Mode::Random => {
            let mut rng = ChaCha8Rng::seed_from_u64(DRAW_KEY);
            (0..c.spec.samples.unwrap_or(0))
                .map(|_| {
                    c.params
                        .iter()
                        .map(|(_, v)| match v {
                            Values::Uniform { uniform: [lo, hi] } => {
                                Value::from(rng.random_range(*lo..*hi))
                            }
                            // The same draw as an index into the values
                            // listed, without building them per sample.
                            Values::Range { from, to, steps } => {
                                range_value(*from, *to, *steps, rng.random_range(0..*steps))
                            }
                            Values::List(items) => items[rng.random_range(0..items.len())].clone(),
                        })
                        .collect()
                })
                .collect()
        }
    };
    let mut out = Vec::with_capacity(combos.len() * c.seeds.len());
    for values in combos {
        for &seed in &c.seeds {
            out.push(Point {
                index: out.len(),
                values: values.clone(),
                seed,
            });
        }
    }
    out
}

/// The runs of shard `i` of `n`: every n-th run from the i-th, so each
/// shard gets a share of every part of the grid.
pub fn shard(all: Vec<Point>, i: usize, n: usize) -> Vec<Point> {
    all.into_iter().filter(|p| p.index % n == i).collect()
}
