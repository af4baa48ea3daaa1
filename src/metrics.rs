//! Measurements shared by the experiments: connected regions of a sheet
//! ("activity bubbles"), their centroids and spacing, the mean lateral
//! kernel of a grown network and the peak of its Fourier transform, and
//! simple time-series measures (half-life, the covered fraction of a
//! range). Experiments and sweep measures both use them.
//!
//! Sheets are row-major `[height, width]`, node `i = y * width + x`;
//! positions are `[x, y]` in node units.

use crate::model::Sign;
use crate::network::Network;

/// A 4-connected region of nodes above a threshold.
#[derive(Clone, Debug, PartialEq)]
pub struct Region {
    /// Node indices, ascending.
    pub nodes: Vec<usize>,
    /// Value-weighted centroid `[x, y]` (node units).
    pub centroid: [f64; 2],
    /// Largest value in the region.
    pub peak: f32,
    /// Sum of the values in the region.
    pub mass: f64,
}

impl Region {
    pub fn size(&self) -> usize {
        self.nodes.len()
    }
}

/// The 4-connected regions of nodes whose value is strictly above
/// `threshold` (NaN never is), in order of their first node.
pub fn regions_above(values: &[f32], width: usize, height: usize, threshold: f32) -> Vec<Region> {
    let n = width * height;
    assert!(
        values.len() >= n,
        "sheet of {width}x{height} needs {n} values"
    );
    let above = |i: usize| values[i] > threshold;
    let mut seen = vec![false; n];
    let mut regions = Vec::new();
    let mut stack = Vec::new();
    for start in 0..n {
        if seen[start] || !above(start) {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let mut nodes = Vec::new();
        while let Some(i) = stack.pop() {
            nodes.push(i);
            let (x, y) = (i % width, i / width);
            let mut visit = |j: usize| {
                if !seen[j] && above(j) {
                    seen[j] = true;
                    stack.push(j);
                }
            };
            if x > 0 {
                visit(i - 1);
            }
            if x + 1 < width {
                visit(i + 1);
            }
            if y > 0 {
                visit(i - width);
            }
            if y + 1 < height {
                visit(i + width);
            }
        }
        nodes.sort_unstable();
        let (mut m, mut sx, mut sy, mut peak) = (0.0f64, 0.0f64, 0.0f64, f32::NEG_INFINITY);
        for &i in &nodes {
            let v = values[i] as f64;
            m += v;
            sx += v * (i % width) as f64;
            sy += v * (i / width) as f64;
            peak = peak.max(values[i]);
        }
        let centroid = if m > 0.0 {
            [sx / m, sy / m]
        } else {
            let k = nodes.len() as f64;
            [
                nodes.iter().map(|&i| (i % width) as f64).sum::<f64>() / k,
                nodes.iter().map(|&i| (i / width) as f64).sum::<f64>() / k,
            ]
        };
        regions.push(Region {
            nodes,
            centroid,
            peak,
            mass: m,
        });
    }
    regions
}

/// The largest finite value of a sheet, if any.
pub fn finite_max(values: &[f32]) -> Option<f32> {
    values
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(None, |m, v| Some(m.map_or(v, |m: f32| m.max(v))))
}

/// Activity bubbles: the 4-connected regions above half the sheet's
/// maximum. A sheet whose maximum is not positive has none.
pub fn half_max_regions(values: &[f32], width: usize, height: usize) -> Vec<Region> {
    match finite_max(&values[..width * height]) {
        Some(m) if m > 0.0 => regions_above(values, width, height, 0.5 * m),
        _ => Vec::new(),
    }
}

/// The number of activity bubbles (see [`half_max_regions`]).
pub fn count_bubbles(values: &[f32], width: usize, height: usize) -> usize {
    half_max_regions(values, width, height).len()
}

/// The covered fraction of `[lo, hi]` by the values seen.
pub fn coverage(values: &[f32], lo: f32, hi: f32) -> f64 {
    let (min, max) = values
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    if values.is_empty() || lo.is_nan() || hi.is_nan() || hi <= lo {
        return 0.0;
    }
    (((max - min) / (hi - lo)) as f64).clamp(0.0, 1.0)
}

/// Each point's distance to its nearest other point (empty for fewer than
/// two points).
pub fn nearest_neighbour_distances(points: &[[f64; 2]]) -> Vec<f64> {
    if points.len() < 2 {
        return Vec::new();
    }
    points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            points
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(_, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
                .fold(f64::INFINITY, f64::min)
        })
        .collect()
}

/// Mean and coefficient of variation (population standard deviation over
/// the mean) of a sample; `None` for an empty sample or a zero mean.
pub fn mean_cv(xs: &[f64]) -> Option<(f64, f64)> {
    if xs.is_empty() {
        return None;
    }
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    if mean == 0.0 || !mean.is_finite() {
        return None;
    }
    let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / n;
    Some((mean, var.sqrt() / mean))
}

/// Spacing of a set of points: mean nearest-neighbour distance and its
/// coefficient of variation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spacing {
    pub mean: f64,
    pub cv: f64,
}

/// [`Spacing`] of the points; `None` for fewer than two.
pub fn spacing(points: &[[f64; 2]]) -> Option<Spacing> {
    mean_cv(&nearest_neighbour_distances(points)).map(|(mean, cv)| Spacing { mean, cv })
}

/// Cycles until a trace falls to half its value at `start` above
/// `baseline`: the smallest `d >= 1` with
/// `trace[start + d] - baseline <= (trace[start] - baseline) / 2`.
/// `None` when the start is not above the baseline or the trace never
/// gets there.
pub fn half_life(trace: &[f64], start: usize, baseline: f64) -> Option<usize> {
    let a0 = *trace.get(start)? - baseline;
    if a0.is_nan() || a0 <= 0.0 {
        return None;
    }
    trace[start + 1..]
        .iter()
        .position(|&a| a - baseline <= 0.5 * a0)
        .map(|p| p + 1)
}

/// The mean lateral kernel of a grown network, `K(dx, dy)` for
/// `|dx|, |dy| <= radius`: over the sink nodes at least `margin` nodes from
/// every edge of the sheet, the mean of `sum_k +-w_k c_ij` of the links at
/// source offset `(dx, dy)` (excitatory classes plus, inhibitory minus).
#[derive(Clone, Debug, PartialEq)]
pub struct MeanKernel {
    pub radius: usize,
    /// `(2 radius + 1)^2` values, row-major, `dy` from `-radius` down.
    pub values: Vec<f64>,
    /// How many sink nodes were averaged.
    pub sinks: usize,
}

impl MeanKernel {
    pub fn side(&self) -> usize {
        2 * self.radius + 1
    }

    /// `K(dx, dy)`; 0 outside the radius.
    pub fn at(&self, dx: i64, dy: i64) -> f64 {
        let r = self.radius as i64;
        if dx.abs() > r || dy.abs() > r {
            return 0.0;
        }
        self.values[((dy + r) * (2 * r + 1) + dx + r) as usize]
    }

    /// Measures the kernel of the given classes (all must be self links of
    /// one area). Offsets beyond `radius` are ignored.
    pub fn measure(net: &Network, classes: &[usize], radius: usize, margin: usize) -> MeanKernel {
        let side = 2 * radius + 1;
        let mut values = vec![0.0f64; side * side];
        let Some(&first) = classes.first() else {
            return MeanKernel {
                radius,
                values,
                sinks: 0,
            };
        };
        let area = &net.areas[net.classes[first].to];
        let (w, h) = (area.width, area.height);
        let mut sinks = 0;
        for y in margin..h.saturating_sub(margin) {
            for x in margin..w.saturating_sub(margin) {
                let i = y * w + x;
                sinks += 1;
                for &k in classes {
                    let c = &net.classes[k];
                    let sign = match c.sign {
                        Sign::Excitatory => 1.0,
                        Sign::Inhibitory => -1.0,
                    };
                    for l in c.csr.row(i) {
                        let j = c.csr.col_idx[l] as usize;
                        let dx = (j % w) as i64 - x as i64;
                        let dy = (j / w) as i64 - y as i64;
                        let r = radius as i64;
                        if dx.abs() <= r && dy.abs() <= r {
                            values[((dy + r) * side as i64 + dx + r) as usize] +=
                                sign * c.scale as f64 * c.csr.weights[l] as f64;
                        }
                    }
                }
            }
        }
        if sinks > 0 {
            values.iter_mut().for_each(|v| *v /= sinks as f64);
        }
        MeanKernel {
            radius,
            values,
            sinks,
        }
    }

    /// The real Fourier transform `sum K(d) cos(k . d)` at wave vector
    /// `(kx, ky)` (the kernel's odd part, zero for a symmetric kernel, is
    /// left out).
    pub fn ft(&self, kx: f64, ky: f64) -> f64 {
        let r = self.radius as i64;
        let mut s = 0.0;
        for dy in -r..=r {
            for dx in -r..=r {
                let v = self.at(dx, dy);
                if v != 0.0 {
                    s += v * (kx * dx as f64 + ky * dy as f64).cos();
                }
            }
        }
        s
    }

    /// The direction-averaged transform `F(k)` (over `angles` directions in
    /// `[0, pi)`) at each `k` of `ks`.
    pub fn radial_spectrum(&self, ks: &[f64], angles: usize) -> Vec<f64> {
        let angles = angles.max(1);
        ks.iter()
            .map(|&k| {
                (0..angles)
                    .map(|a| {
                        let t = std::f64::consts::PI * a as f64 / angles as f64;
                        self.ft(k * t.cos(), k * t.sin())
                    })
                    .sum::<f64>()
                    / angles as f64
            })
            .collect()
    }
}

/// The peak of a radial spectrum: the `k > 0` where `F(k)` is largest over
/// `steps` equal steps of `(0, pi]` (refined by a parabola through the
/// best sample and its neighbours). Returns `(k*, F(k*), spectrum)` with the
/// spectrum as `(k, F)` pairs. `F(0)`, the uniform mode, is not a candidate.
pub fn spectrum_peak(
    kernel: &MeanKernel,
    steps: usize,
    angles: usize,
) -> (f64, f64, Vec<(f64, f64)>) {
    let steps = steps.max(3);
    let ks: Vec<f64> = (1..=steps)
        .map(|i| std::f64::consts::PI * i as f64 / steps as f64)
        .collect();
    let f = kernel.radial_spectrum(&ks, angles);
    let best = (0..f.len())
        .max_by(|&a, &b| f[a].total_cmp(&f[b]))
        .unwrap_or(0);
    let mut k = ks[best];
    if best > 0 && best + 1 < f.len() {
        let (a, b, c) = (f[best - 1], f[best], f[best + 1]);
        let den = a - 2.0 * b + c;
        if den < 0.0 {
            let shift = 0.5 * (a - c) / den;
            k += shift * (ks[1] - ks[0]);
        }
    }
    let fk = {
        let angles = angles.max(1);
        (0..angles)
            .map(|a| {
                let t = std::f64::consts::PI * a as f64 / angles as f64;
                kernel.ft(k * t.cos(), k * t.sin())
            })
            .sum::<f64>()
            / angles as f64
    };
    (k, fk, ks.into_iter().zip(f).collect())
}

/// Shortest offset from `a` to `b` on a ring of length `n` (in `(-n/2, n/2]`).
pub fn ring_offset(a: f64, b: f64, n: f64) -> f64 {
    let d = (b - a).rem_euclid(n);
    if d > 0.5 * n {
        d - n
    } else {
        d
    }
}

/// Shortest offset `[dx, dy]` from `p` to `q` on a `width x height` torus.
pub fn torus_offset(p: [f64; 2], q: [f64; 2], width: usize, height: usize) -> [f64; 2] {
    [
        ring_offset(p[0], q[0], width as f64),
        ring_offset(p[1], q[1], height as f64),
    ]
}

/// The 4-connected regions of nodes strictly above `threshold` on a
/// wrap-bordered (torus) sheet: a region may cross the edges, and its
/// centroid is the value-weighted circular mean along each axis, so a
/// bubble split by the edge is one bubble with its centre where it is.
pub fn torus_regions(values: &[f32], width: usize, height: usize, threshold: f32) -> Vec<Region> {
    let n = width * height;
    assert!(
        values.len() >= n,
        "sheet of {width}x{height} needs {n} values"
    );
    let above = |i: usize| values[i] > threshold;
    let mut seen = vec![false; n];
    let mut regions = Vec::new();
    let mut stack = Vec::new();
    let tau = std::f64::consts::TAU;
    for start in 0..n {
        if seen[start] || !above(start) {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let mut nodes = Vec::new();
        while let Some(i) = stack.pop() {
            nodes.push(i);
            let (x, y) = (i % width, i / width);
            let left = y * width + (x + width - 1) % width;
            let right = y * width + (x + 1) % width;
            let up = ((y + height - 1) % height) * width + x;
            let down = ((y + 1) % height) * width + x;
            for j in [left, right, up, down] {
                if !seen[j] && above(j) {
                    seen[j] = true;
                    stack.push(j);
                }
            }
        }
        nodes.sort_unstable();
        let (mut m, mut cx, mut sx, mut cy, mut sy) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
        let mut peak = f32::NEG_INFINITY;
        for &i in &nodes {
            // Weights above the threshold, so every node counts.
            let v = (values[i] - threshold) as f64;
            let ax = tau * (i % width) as f64 / width as f64;
            let ay = tau * (i / width) as f64 / height as f64;
            m += v;
            cx += v * ax.cos();
            sx += v * ax.sin();
            cy += v * ay.cos();
            sy += v * ay.sin();
            peak = peak.max(values[i]);
        }
        let at =
            |s: f64, c: f64, len: usize| (s.atan2(c) / tau * len as f64).rem_euclid(len as f64);
        regions.push(Region {
            centroid: [at(sx, cx, width), at(sy, cy, height)],
            nodes,
            peak,
            mass: m,
        });
    }
    regions
}

/// Activity bubbles of a torus sheet: [`torus_regions`] above half the
/// sheet's maximum; none when the maximum is not positive.
pub fn torus_bubbles(values: &[f32], width: usize, height: usize) -> Vec<Region> {
    match finite_max(&values[..width * height]) {
        Some(m) if m > 0.0 => torus_regions(values, width, height, 0.5 * m),
        _ => Vec::new(),
    }
}

/// For each point, the other points sorted by torus distance, as
/// `(distance, offset)`.
fn torus_neighbours(points: &[[f64; 2]], width: usize, height: usize) -> Vec<Vec<(f64, [f64; 2])>> {
    points
        .iter()
        .enumerate()
        .map(|(i, &p)| {
            let mut v: Vec<(f64, [f64; 2])> = points
                .iter()
                .enumerate()
                .filter(|&(j, _)| j != i)
                .map(|(_, &q)| {
                    let d = torus_offset(p, q, width, height);
                    (d[0].hypot(d[1]), d)
                })
                .collect();
            v.sort_by(|a, b| a.0.total_cmp(&b.0));
            v
        })
        .collect()
}

/// [`Spacing`] of points on a torus: mean and cv of each point's distance
/// to its nearest other point; `None` for fewer than two points.
pub fn torus_spacing(points: &[[f64; 2]], width: usize, height: usize) -> Option<Spacing> {
    if points.len() < 2 {
        return None;
    }
    let d: Vec<f64> = torus_neighbours(points, width, height)
        .iter()
        .map(|v| v[0].0)
        .collect();
    mean_cv(&d).map(|(mean, cv)| Spacing { mean, cv })
}

/// Hexagonal bond-orientational order of points on a torus: the mean over
/// points `j` of `|psi6_j|`, `psi6_j = (1/6) sum exp(6 i theta_jk)` over
/// the six nearest neighbours `k` of `j`. 1 for a perfect triangular
/// lattice; a square lattice gives about 0.3 (four bonds at 90 degrees
/// plus two diagonals); `None` for fewer than seven points.
pub fn psi6(points: &[[f64; 2]], width: usize, height: usize) -> Option<f64> {
    if points.len() < 7 {
        return None;
    }
    let nb = torus_neighbours(points, width, height);
    let sum: f64 = nb
        .iter()
        .map(|v| {
            let (mut re, mut im) = (0.0, 0.0);
            for &(_, d) in &v[..6] {
                let t = 6.0 * d[1].atan2(d[0]);
                re += t.cos();
                im += t.sin();
            }
            (re / 6.0).hypot(im / 6.0)
        })
        .sum();
    Some(sum / points.len() as f64)
}

/// Mean displacement of a point set between two times on a torus: each
/// point of `before` is matched to its nearest point of `after`; matches
/// farther than `max_step` are left out. Returns `(mean distance, matched
/// fraction)`; `None` when nothing matched.
pub fn torus_displacement(
    before: &[[f64; 2]],
    after: &[[f64; 2]],
    width: usize,
    height: usize,
    max_step: f64,
) -> Option<(f64, f64)> {
    let d: Vec<f64> = before
        .iter()
        .filter_map(|&p| {
            after
                .iter()
                .map(|&q| {
                    let o = torus_offset(p, q, width, height);
                    o[0].hypot(o[1])
                })
                .min_by(f64::total_cmp)
                .filter(|&d| d <= max_step)
        })
        .collect();
    if d.is_empty() {
        return None;
    }
    Some((
        d.iter().sum::<f64>() / d.len() as f64,
        d.len() as f64 / before.len().max(1) as f64,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regions_are_four_connected() {
        // Two diagonal nodes are two regions; a bar is one.
        #[rustfmt::skip]
        let v = [
            1.0, 0.0, 0.0, 0.0,
            0.0, 1.0, 0.0, 0.0,
            0.0, 0.0, 1.0, 1.0,
        ];
        let r = regions_above(&v, 4, 3, 0.5);
        assert_eq!(r.len(), 3);
        assert_eq!(r[2].nodes, vec![10, 11]);
        assert_eq!(r[2].centroid, [2.5, 2.0]);
    }

    #[test]
    fn half_life_of_a_geometric_decay() {
        let t: Vec<f64> = (0..20).map(|i| 0.8f64.powi(i)).collect();
        // 0.8^3 = 0.512 > 0.5, 0.8^4 = 0.41.
        assert_eq!(half_life(&t, 0, 0.0), Some(4));
        assert_eq!(half_life(&t, 0, 1.0), None);
    }
}
