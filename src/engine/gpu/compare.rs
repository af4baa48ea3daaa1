//! Comparing two engines' states stage by stage and weight by weight, with
//! the tolerance `abs + rel * |expected|` of the equivalence tests.

use crate::network::Network;
use crate::state::{Stage, State};
use std::fmt;

/// `|actual - expected| <= abs + rel * |expected|`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    pub abs: f32,
    pub rel: f32,
}

impl Tolerance {
    /// The one-step tolerance of the issue: `1e-5 + 1e-4 |x|`.
    pub const ONE_STEP: Tolerance = Tolerance {
        abs: 1e-5,
        rel: 1e-4,
    };
    /// The free-run tolerance: `1e-3`.
    pub const FREE_RUN: Tolerance = Tolerance {
        abs: 1e-3,
        rel: 0.0,
    };

    pub fn accepts(&self, expected: f32, actual: f32) -> bool {
        // NaN fails every comparison, so it is always a mismatch.
        (actual - expected).abs() <= self.abs + self.rel * expected.abs()
    }
}

/// The worst disagreement found, and how many values disagreed.
#[derive(Clone, Debug, PartialEq)]
pub struct Mismatch {
    /// `area.stage[node]` or `class.weight[link]`.
    pub location: String,
    pub expected: f32,
    pub actual: f32,
    /// Values outside the tolerance in all.
    pub count: usize,
    /// Values compared in all.
    pub compared: usize,
}

impl fmt::Display for Mismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} of {} values differ; worst at {}: expected {}, got {} (diff {:e})",
            self.count,
            self.compared,
            self.location,
            self.expected,
            self.actual,
            (self.actual - self.expected).abs()
        )
    }
}

/// One added float part of an area: its name, expected and actual rows.
type Part<'a> = (&'a str, &'a [Vec<f32>], &'a [Vec<f32>]);

/// Compares every stage of every area (with its subnode states, delay
/// history and watch references) and every weight of every class.
/// `Ok(n)` gives the number of values compared. Shapes must match.
pub fn compare_states(
    net: &Network,
    expected: &State,
    actual: &State,
    tol: Tolerance,
) -> Result<usize, Mismatch> {
    let mut worst: Option<(f32, String, f32, f32)> = None;
    let mut count = 0;
    let mut compared = 0;
    let mut check = |loc: &dyn Fn() -> String, e: f32, a: f32| {
        compared += 1;
        if !tol.accepts(e, a) {
            count += 1;
            // Excess over the allowed difference; NaN ranks worst.
            let excess = (a - e).abs() - (tol.abs + tol.rel * e.abs());
            let excess = if excess.is_nan() {
                f32::INFINITY
            } else {
                excess
            };
            if worst.as_ref().is_none_or(|w| excess > w.0) {
                worst = Some((excess, loc(), e, a));
            }
        }
    };
    let shape = |what: String| Mismatch {
        location: what,
        expected: f32::NAN,
        actual: f32::NAN,
        count: 1,
        compared: 0,
    };
    if expected.areas.len() != actual.areas.len() || expected.weights.len() != actual.weights.len()
    {
        return Err(shape("state shape".into()));
    }
    for (a, (se, sa)) in expected.areas.iter().zip(&actual.areas).enumerate() {
        let name = net
            .areas
            .get(a)
            .map_or_else(|| a.to_string(), |x| x.name.clone());
        for stage in Stage::ALL {
            let (ve, va) = (se.stage(stage), sa.stage(stage));
            if ve.len() != va.len() {
                return Err(shape(format!("{name}.{stage} length")));
            }
            for (i, (&e, &v)) in ve.iter().zip(&va).enumerate() {
                check(&|| format!("{name}.{stage}[{i}]"), e, v);
            }
        }
        // The float parts of subnodes, delays and sleeping nodes
        // (equations.md sections 10-12); empty without them.
        let parts: [Part<'_>; 3] = [
            ("subnode", &se.subnodes, &sa.subnodes),
            ("history", &se.history, &sa.history),
            (
                "rho",
                std::slice::from_ref(&se.rho),
                std::slice::from_ref(&sa.rho),
            ),
        ];
        for (what, pe, pa) in parts {
            if pe.len() != pa.len() || pe.iter().zip(pa).any(|(x, y)| x.len() != y.len()) {
                return Err(shape(format!("{name}.{what} shape")));
            }
            for (m, (xe, xa)) in pe.iter().zip(pa).enumerate() {
                for (i, (&e, &v)) in xe.iter().zip(xa).enumerate() {
                    check(&|| format!("{name}.{what}[{m}][{i}]"), e, v);
                }
            }
        }
    }
    for (k, (we, wa)) in expected.weights.iter().zip(&actual.weights).enumerate() {
        let name = net
            .classes
            .get(k)
            .map_or_else(|| k.to_string(), |c| c.name.clone());
        if we.len() != wa.len() {
            return Err(shape(format!("{name} weights length")));
        }
        for (l, (&e, &v)) in we.iter().zip(wa).enumerate() {
            check(&|| format!("{name}.weight[{l}]"), e, v);
        }
    }
    match worst {
        None => Ok(compared),
        Some((_, location, expected, actual)) => Err(Mismatch {
            location,
            expected,
            actual,
            count,
            compared,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::AreaState;

    fn net() -> Network {
        Network {
            seed: 1,
            areas: Vec::new(),
            classes: Vec::new(),
        }
    }

    #[test]
    fn reports_the_worst_value_and_counts() {
        let a = State {
            areas: vec![AreaState::new(3, 0.5)],
            weights: vec![vec![0.1, 0.2]],
        };
        assert_eq!(compare_states(&net(), &a, &a, Tolerance::ONE_STEP), Ok(23));
        let mut b = a.clone();
        b.areas[0].output[1] = 0.50005; // inside 1e-5 + 1e-4 * 0.5
        assert!(compare_states(&net(), &a, &b, Tolerance::ONE_STEP).is_ok());
        b.areas[0].output[2] = 0.6;
        b.weights[0][1] = f32::NAN;
        let m = compare_states(&net(), &a, &b, Tolerance::ONE_STEP).unwrap_err();
        assert_eq!(m.count, 2);
        assert_eq!(m.location, "0.weight[1]");
        assert!(m.to_string().contains("2 of 23"));
    }
}
