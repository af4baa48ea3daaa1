//! The measures of the `development` experiment (docs/experiments.md,
//! "development") and its report.

use crate::csr::Csr;
use serde::Serialize;

/// Receptive-field measures of one class' links into a `size x size` map
/// from a `size x size` retina.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Measures {
    /// Mean over map nodes with links of the weight-weighted RMS distance
    /// of a node's sources from their weighted centroid (retina nodes).
    pub rf_size: f64,
    /// Mean over the same nodes of the distance from the centroid to the
    /// node's own place on the retina, `(x + 0.5) Ws / Wk - 0.5` (retina
    /// nodes).
    pub topographic_error: f64,
    /// Links of the class.
    pub links: usize,
    /// Map nodes with no link of positive weight left (left out of both
    /// means).
    pub nodes_without_links: usize,
}

/// The measures of `csr` (rows: map nodes, columns: retina nodes, both
/// `size` wide).
pub fn measure(csr: &Csr, size: usize) -> Measures {
    let (mut rf, mut te, mut n, mut empty) = (0.0, 0.0, 0usize, 0usize);
    let pos = |j: usize| ((j % size) as f64, (j / size) as f64);
    for i in 0..csr.rows {
        let (mut c, mut mx, mut my) = (0.0f64, 0.0f64, 0.0f64);
        for l in csr.row(i) {
            let w = csr.weights[l].max(0.0) as f64;
            let (x, y) = pos(csr.col_idx[l] as usize);
            c += w;
            mx += w * x;
            my += w * y;
        }
        if c <= 0.0 {
            empty += 1;
            continue;
        }
        let (mx, my) = (mx / c, my / c);
        let mut var = 0.0;
        for l in csr.row(i) {
            let w = csr.weights[l].max(0.0) as f64;
            let (x, y) = pos(csr.col_idx[l] as usize);
            var += w * ((x - mx).powi(2) + (y - my).powi(2));
        }
        // Same-size areas: a node's place on the retina is its own (x, y).
        let (px, py) = pos(i);
        rf += (var / c).sqrt();
        te += ((mx - px).powi(2) + (my - py).powi(2)).sqrt();
        n += 1;
    }
    let m = |s: f64| if n == 0 { f64::NAN } else { s / n as f64 };
    Measures {
        rf_size: m(rf),
        topographic_error: m(te),
        links: csr.nnz(),
        nodes_without_links: empty,
    }
}

/// The control: the same run without plasticity.
#[derive(Clone, Debug, Serialize)]
pub struct Control {
    pub what: &'static str,
    pub rf_size_final: f64,
    pub topographic_error_final: f64,
    pub links_final: usize,
}

/// `report.json` of one seed (the marks are averaged over seeds by
/// [`crate::experiments::run`]).
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub experiment: &'static str,
    pub claim: &'static str,
    pub seed: u64,
    pub size: usize,
    pub cycles: u64,
    pub rf_size_initial: f64,
    pub rf_size_final: f64,
    pub topographic_error_initial: f64,
    pub topographic_error_final: f64,
    pub links_initial: usize,
    pub links_final: usize,
    pub nodes_without_links: usize,
    /// `[cycle, links]` after each plasticity event.
    pub link_counts: Vec<[u64; 2]>,
    pub control: Control,
    /// Control mark copies at the top level (averaged over seeds).
    pub control_rf_size_final: f64,
    pub control_topographic_error_final: f64,
    /// The marks fixed before the runs (docs/experiments.md): the RF size
    /// falls by at least 10 %, the topographic error falls, and the
    /// plastic run's RF size falls by more than the control's.
    pub rf_shrinks: bool,
    pub topographic_error_falls: bool,
    pub control_refines_less: bool,
    /// All three marks hold for this seed.
    pub reproduced: bool,
    pub figures: Vec<String>,
}
