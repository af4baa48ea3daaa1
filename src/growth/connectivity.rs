//! Connectivity functions (thesis Table 2, equations.md section 7) as
//! candidate patterns: for each sink node, the source nodes it may link to,
//! each with its p(d). Distances are in source node units.

use super::border;
use crate::model::{Area, Axis, Border, Connectivity};

/// A deterministic `exp`: only IEEE-exact basic operations (no platform
/// libm), so p(d), and with it every grown link, is bit-identical on every
/// machine. Relative error below 1e-15.
pub fn exp_det(x: f64) -> f64 {
    if x.is_nan() {
        return x;
    }
    if x > 709.0 {
        return f64::INFINITY;
    }
    if x < -745.2 {
        return 0.0;
    }
    // fdlibm's split of ln 2: k * LN2_HI is exact for |k| < 2^11.
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    let k = (x * std::f64::consts::LOG2_E).round();
    let r = (x - k * LN2_HI) - k * LN2_LO;
    // |r| <= ln2 / 2: Taylor to degree 13 leaves an error below 1e-17.
    let mut e = INV_FACT[13];
    let mut n = 13;
    while n > 0 {
        n -= 1;
        e = e * r + INV_FACT[n];
    }
    let k = k as i32;
    let a = k / 2;
    e * pow2(a) * pow2(k - a)
}

const INV_FACT: [f64; 14] = {
    let mut c = [1.0f64; 14];
    let mut n = 1;
    while n < 14 {
        c[n] = c[n - 1] / n as f64;
        n += 1;
    }
    c
};

/// 2^i for i in the normal range [-1022, 1023].
fn pow2(i: i32) -> f64 {
    f64::from_bits(((i + 1023) as u64) << 52)
}

/// A grid of candidates: for every sink row, the source columns it may link
/// to, each with its signed p(d).
pub trait Pattern: Sync {
    /// Sink nodes.
    fn rows(&self) -> usize;
    /// Source nodes.
    fn cols(&self) -> usize;
    /// Candidates examined for all rows together (an upper bound), for
    /// sizing work and refusing hopeless growth.
    fn candidates(&self) -> f64;
    /// Calls `emit(column, p)` for every candidate of `row`, in an order
    /// fixed by the model, with non-decreasing columns.
    fn for_each<F: FnMut(u32, f64)>(&self, row: usize, emit: F);
}

/// One candidate coordinate along one axis for one sink coordinate.
#[derive(Clone, Copy, Debug)]
pub struct AxisEntry {
    /// The source coordinate after border mapping.
    pub src: u32,
    /// Squared distance along this axis, before border mapping.
    pub d2: f64,
    /// `exp(-d2 / (2 sigma^2))` for the function's first and second sigma.
    pub f1: f64,
    pub f2: f64,
}

/// Per sink coordinate along one axis, the candidate source coordinates
/// within `range`, sorted by their mapped coordinate.
pub struct AxisTable {
    off: Vec<usize>,
    ent: Vec<AxisEntry>,
}

impl AxisTable {
    /// Entries an axis of `sink` coordinates would hold (an upper bound).
    pub fn size_bound(sink: usize, range: f64) -> f64 {
        sink as f64 * (2.0 * range.floor() + 2.0)
    }

    /// `sink` and `source`: node counts along this axis.
    pub fn new(
        sink: usize,
        source: usize,
        range: f64,
        border: Border,
        sigmas: [Option<f64>; 2],
    ) -> Self {
        let r2 = range * range;
        let inv = sigmas.map(|s| s.map(|s| -1.0 / (2.0 * s * s)));
        let mut off = Vec::with_capacity(sink + 1);
        let mut ent = Vec::new();
        off.push(0);
        for x in 0..sink {
            // xs = (x + 0.5) * Ws / Wk - 0.5, rounded once.
            let xs = ((2 * x + 1) as f64 * source as f64 - sink as f64) / (2.0 * sink as f64);
            let lo = (xs - range).ceil() as i64;
            let hi = (xs + range).floor() as i64;
            let start = ent.len();
            for raw in lo..=hi {
                let d = raw as f64 - xs;
                let d2 = d * d;
                if d2 > r2 {
                    continue;
                }
                let Some(src) = border::map(raw, source, border) else {
                    continue;
                };
                let f = |i: Option<f64>| i.map_or(0.0, |i| exp_det(d2 * i));
                ent.push(AxisEntry {
                    src,
                    d2,
                    f1: f(inv[0]),
                    f2: f(inv[1]),
                });
            }
            // Stable: equal sources keep their raw order.
            ent[start..].sort_by_key(|e| e.src);
            off.push(ent.len());
        }
        AxisTable { off, ent }
    }

    pub fn entries(&self) -> usize {
        self.ent.len()
    }

    fn of(&self, x: usize) -> &[AxisEntry] {
        &self.ent[self.off[x]..self.off[x + 1]]
    }
}

/// p from the two axis entries of a candidate and its squared distance.
pub trait Kernel: Sync {
    fn p(&self, ex: &AxisEntry, ey: &AxisEntry, d2: f64) -> f64;
}

/// `amp * exp(-d^2 / (2 sigma^2))`; amp < 0 for inhibitory_gaussian.
pub struct Gauss {
    pub amp: f64,
}

impl Kernel for Gauss {
    #[inline]
    fn p(&self, ex: &AxisEntry, ey: &AxisEntry, _d2: f64) -> f64 {
        self.amp * (ex.f1 * ey.f1)
    }
}

/// `peak (e(d, s_e) - q e(d, s_i)) / (1 - q)`, `q = (s_e / s_i)^2`.
pub struct DiffOfGauss {
    pub peak: f64,
    pub q: f64,
}

impl Kernel for DiffOfGauss {
    #[inline]
    fn p(&self, ex: &AxisEntry, ey: &AxisEntry, _d2: f64) -> f64 {
        self.peak * (ex.f1 * ey.f1 - self.q * (ex.f2 * ey.f2)) / (1.0 - self.q)
    }
}

/// Ring m covers `r_{m-1} range < d <= r_m range` (d = 0 in ring 0).
pub struct Rings {
    /// Squared outer radius of each ring, in node units.
    pub outer2: Vec<f64>,
    pub probabilities: Vec<f64>,
}

impl Kernel for Rings {
    #[inline]
    fn p(&self, _ex: &AxisEntry, _ey: &AxisEntry, d2: f64) -> f64 {
        for (m, &o) in self.outer2.iter().enumerate() {
            if d2 <= o {
                return self.probabilities[m];
            }
        }
        0.0
    }
}

/// The distance-based functions: candidates within `range` of the mapped
/// sink position, through the border.
pub struct Spatial<K> {
    pub kernel: K,
    x: AxisTable,
    y: AxisTable,
    sink_w: usize,
    sink_h: usize,
    source_w: u32,
    source_nodes: usize,
    r2: f64,
}

impl<K: Kernel> Spatial<K> {
    pub fn new(
        kernel: K,
        x: AxisTable,
        y: AxisTable,
        sink: &Area,
        source: &Area,
        range: f64,
    ) -> Self {
        Spatial {
            kernel,
            x,
            y,
            sink_w: sink.width(),
            sink_h: sink.height(),
            source_w: source.width() as u32,
            source_nodes: source.nodes(),
            r2: range * range,
        }
    }
}

impl<K: Kernel> Pattern for Spatial<K> {
    fn rows(&self) -> usize {
        self.sink_w * self.sink_h
    }

    fn cols(&self) -> usize {
        self.source_nodes
    }

    fn candidates(&self) -> f64 {
        self.x.entries() as f64 * self.y.entries() as f64
    }

    #[inline]
    fn for_each<F: FnMut(u32, f64)>(&self, row: usize, mut emit: F) {
        let xs = self.x.of(row % self.sink_w);
        let ys = self.y.of(row / self.sink_w);
        // Both lists are sorted by source coordinate. A run of equal source
        // rows (mirror or wrap images of one row) is walked column by column
        // so the columns stay sorted.
        let mut g = 0;
        while g < ys.len() {
            let base = ys[g].src * self.source_w;
            let mut h = g + 1;
            while h < ys.len() && ys[h].src == ys[g].src {
                h += 1;
            }
            if h == g + 1 {
                let ey = &ys[g];
                for ex in xs {
                    let d2 = ey.d2 + ex.d2;
                    if d2 <= self.r2 {
                        emit(base + ex.src, self.kernel.p(ex, ey, d2));
                    }
                }
            } else {
                for ex in xs {
                    for ey in &ys[g..h] {
                        let d2 = ey.d2 + ex.d2;
                        if d2 <= self.r2 {
                            emit(base + ex.src, self.kernel.p(ex, ey, d2));
                        }
                    }
                }
            }
            g = h;
        }
    }
}

/// Node i to node i (areas of the same size; validated).
pub struct OneToOne {
    pub rows: usize,
    pub cols: usize,
    pub p: f64,
}

impl Pattern for OneToOne {
    fn rows(&self) -> usize {
        self.rows
    }
    fn cols(&self) -> usize {
        self.cols
    }
    fn candidates(&self) -> f64 {
        self.rows as f64
    }
    #[inline]
    fn for_each<F: FnMut(u32, f64)>(&self, row: usize, mut emit: F) {
        if row < self.cols {
            emit(row as u32, self.p);
        }
    }
}

/// Every source node to every sink node.
pub struct Full {
    pub rows: usize,
    pub cols: usize,
    pub p: f64,
}

impl Pattern for Full {
    fn rows(&self) -> usize {
        self.rows
    }
    fn cols(&self) -> usize {
        self.cols
    }
    fn candidates(&self) -> f64 {
        self.rows as f64 * self.cols as f64
    }
    #[inline]
    fn for_each<F: FnMut(u32, f64)>(&self, _row: usize, mut emit: F) {
        for c in 0..self.cols as u32 {
            emit(c, self.p);
        }
    }
}

/// Stripes of the larger area along an axis: a node with coordinate `c`
/// (extent `E`) is in stripe `floor(c * n_small / E)`.
#[derive(Clone, Copy, Debug)]
pub struct Stripes {
    /// Width and height of the larger area.
    pub big_w: usize,
    pub big_h: usize,
    pub axis: Axis,
    /// Nodes of the smaller area = number of stripes.
    pub n: usize,
}

impl Stripes {
    fn extent(&self) -> usize {
        match self.axis {
            Axis::X => self.big_w,
            Axis::Y => self.big_h,
        }
    }

    /// The stripe of node `i` of the larger area.
    pub fn stripe_of(&self, i: usize) -> usize {
        let c = match self.axis {
            Axis::X => i % self.big_w,
            Axis::Y => i / self.big_w,
        };
        ((c as u64 * self.n as u64) / self.extent() as u64) as usize
    }

    /// The coordinates `[lo, hi)` along the axis of stripe `m`.
    pub fn span(&self, m: usize) -> (usize, usize) {
        let (e, n) = (self.extent() as u64, self.n as u64);
        let lo = (m as u64 * e).div_ceil(n);
        let hi = ((m as u64 + 1) * e).div_ceil(n);
        (lo as usize, hi as usize)
    }
}

/// Segmented connectivity, by which side is the smaller area.
pub enum Segmented {
    /// Sink = the smaller area: sink node m receives from every source node
    /// of stripe m.
    ToSmall { stripes: Stripes, p: f64 },
    /// Sink = the larger area: every sink node of stripe m receives from
    /// source node m.
    ToBig { stripes: Stripes, p: f64 },
}

impl Pattern for Segmented {
    fn rows(&self) -> usize {
        match self {
            Segmented::ToSmall { stripes, .. } => stripes.n,
            Segmented::ToBig { stripes, .. } => stripes.big_w * stripes.big_h,
        }
    }
    fn cols(&self) -> usize {
        match self {
            Segmented::ToSmall { stripes, .. } => stripes.big_w * stripes.big_h,
            Segmented::ToBig { stripes, .. } => stripes.n,
        }
    }
    fn candidates(&self) -> f64 {
        match self {
            Segmented::ToSmall { stripes, .. } | Segmented::ToBig { stripes, .. } => {
                (stripes.big_w * stripes.big_h) as f64
            }
        }
    }
    #[inline]
    fn for_each<F: FnMut(u32, f64)>(&self, row: usize, mut emit: F) {
        match self {
            Segmented::ToSmall { stripes: s, p } => {
                let (lo, hi) = s.span(row);
                match s.axis {
                    Axis::X => {
                        for y in 0..s.big_h {
                            for x in lo..hi {
                                emit((y * s.big_w + x) as u32, *p);
                            }
                        }
                    }
                    Axis::Y => {
                        for i in lo * s.big_w..hi * s.big_w {
                            emit(i as u32, *p);
                        }
                    }
                }
            }
            Segmented::ToBig { stripes, p } => emit(stripes.stripe_of(row) as u32, *p),
        }
    }
}

/// The range of a distance-based function, `None` for the others.
pub fn spatial_range(c: &Connectivity) -> Option<f64> {
    match c {
        Connectivity::Gaussian { range, .. }
        | Connectivity::InhibitoryGaussian { range, .. }
        | Connectivity::LateralInhibition { range, .. }
        | Connectivity::LateralInhibitionRings { range, .. } => Some(*range as f64),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exp_det_matches_std_exp() {
        let mut worst = 0.0f64;
        for i in 0..200_000 {
            let x = -700.0 * (i as f64 / 200_000.0) + 3.0 * ((i * 7919 % 1000) as f64 / 1000.0);
            let (a, b) = (exp_det(x), x.exp());
            worst = worst.max(((a - b) / b).abs());
        }
        assert!(worst < 1e-15, "worst relative error {worst}");
        assert_eq!(exp_det(0.0), 1.0);
        assert_eq!(exp_det(-800.0), 0.0);
        assert!(exp_det(-740.0) > 0.0);
    }

    #[test]
    fn stripes_follow_the_floor_formula() {
        for (w, h, axis, n) in [
            (16, 16, Axis::X, 6),
            (7, 20, Axis::Y, 4),
            (5, 1, Axis::X, 5),
            (13, 3, Axis::X, 13),
        ] {
            let s = Stripes {
                big_w: w,
                big_h: h,
                axis,
                n,
            };
            let e = if axis == Axis::X { w } else { h };
            for m in 0..n {
                let (lo, hi) = s.span(m);
                for c in 0..e {
                    assert_eq!(
                        (lo..hi).contains(&c),
                        c * n / e == m,
                        "w={w} h={h} n={n} m={m} c={c}"
                    );
                }
            }
        }
    }

    #[test]
    fn axis_table_maps_centres_and_sorts() {
        // 8 sink nodes over 4 source nodes: xs = x / 2 - 0.25.
        let t = AxisTable::new(8, 4, 1.0, Border::Clip, [None, None]);
        let srcs: Vec<u32> = t.of(0).iter().map(|e| e.src).collect();
        assert_eq!(srcs, vec![0]); // -1 is dropped, 1 is 1.25 away
        let srcs: Vec<u32> = t.of(3).iter().map(|e| e.src).collect();
        assert_eq!(srcs, vec![1, 2]); // xs = 1.25
        let t = AxisTable::new(3, 3, 2.0, Border::Mirror, [None, None]);
        let srcs: Vec<u32> = t.of(0).iter().map(|e| e.src).collect();
        assert_eq!(srcs, vec![0, 1, 1, 2, 2]); // raw -2 -> 2, -1 -> 1, 0, 1, 2
    }
}
