//! Linear stability of the uniform state of a wrap-bordered sheet under a
//! uniform input (docs/experiments.md, `## bubbles`, "prediction").
//!
//! In the uniform state every node has the same activation `s`, output
//! `o = sigma(s; theta_O, eps_O)`, excitatory net input
//! `A = A_ff + K_e (o - theta_e)+` and inhibition `I = K_i (o - theta_i)+`
//! (`K_e`, `K_i` the sums of the mean lateral kernels, scale factors
//! included), and `s = max(A g(I) + omega s, 0)`, `g = sigma(I; theta_I,
//! eps_I)`. A small perturbation `delta s_j = e exp(i k . x_j)` of it grows
//! by the factor per cycle
//!
//! `lambda(k) = omega + o' [g K_e(k) + A g'(I) K_i(k)]`,
//!
//! with `o' = o (1 - o) / eps_O`, `g' = g (1 - g) / eps_I` (negative: the
//! gate closes with inhibition) and `K(k) = sum_d K(d) cos(k . d)` the real
//! Fourier transforms of the mean kernels. The sheet patterns where
//! `lambda(k) > 1` for some `k != 0` of the sheet's modes
//! `2 pi (m / W, n / H)`. The fan-in calibration makes every excitatory
//! scale factor, feed-forward and lateral, proportional to the area's
//! excitatory calibration `a_E` (equations.md, scale factors), so the
//! uniform state and `lambda` at any `a_E` follow from one grown network.

use super::super::metrics::{spectrum_peak, MeanKernel};
use crate::equations::sigmoid;
use crate::model::Sign;
use crate::network::Network;

/// The mean kernels and drives of one grown network, at the calibration it
/// was grown with.
#[derive(Clone, Debug)]
pub struct Stability {
    /// `a_E` the network was grown with.
    pub a_ref: f64,
    /// Uniform feed-forward drive `A_ff` at `a_ref`.
    pub feed: f64,
    /// Mean excitatory and inhibitory lateral kernels at `a_ref` (both
    /// positive).
    pub exc: MeanKernel,
    pub inh: MeanKernel,
    pub theta_exc: f64,
    pub theta_inh: f64,
    pub omega: f64,
    pub theta_o: f64,
    pub eps_o: f64,
    pub theta_i: f64,
    pub eps_i: f64,
    /// The sheet.
    pub width: usize,
    pub height: usize,
    /// `K_e(k)`, `K_i(k)` at the sheet's modes, row-major `[n][m]`.
    ke_modes: Vec<f64>,
    ki_modes: Vec<f64>,
}

/// The uniform state at one calibration and its most unstable mode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Uniform {
    pub a: f64,
    pub activation: f64,
    pub output: f64,
    pub net_input: f64,
    pub inhibition: f64,
    /// Whether the uniform map settled (to 1e-7 within 20000 cycles).
    pub settled: bool,
    /// The largest `lambda(k)` over the sheet's modes `k != 0`, and `|k|`.
    pub lambda_max: f64,
    pub k_max: f64,
    /// `lambda(0)` and the smallest `lambda(k)` (below -1: flip instability).
    pub lambda_0: f64,
    pub lambda_min: f64,
}

/// The prediction: the critical calibration and the wave number there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Onset {
    /// `a_E` at which `lambda_max` reaches 1.
    pub a: f64,
    /// The peak of the direction-averaged transform of the effective kernel
    /// `g K_e(d) + A g' K_i(d)` at the onset (continuous `k`).
    pub k_star: f64,
    /// `|k|` of the sheet's most unstable mode at the onset.
    pub k_sheet: f64,
    pub uniform: Uniform,
}

impl Stability {
    /// Reads the kernels of `lateral` (self-link classes of `visual`) and
    /// the feed-forward drive of `feed` classes under the uniform source
    /// output `input`, for the network grown at calibration `a_ref`.
    pub fn of(
        net: &Network,
        visual: usize,
        feed: &[usize],
        lateral: &[usize],
        input: f32,
        radius: usize,
        a_ref: f64,
    ) -> Stability {
        let area = &net.areas[visual];
        let (width, height) = (area.width, area.height);
        let of_sign = |s: Sign| -> Vec<usize> {
            lateral
                .iter()
                .copied()
                .filter(|&k| net.classes[k].sign == s)
                .collect()
        };
        let (exc_k, inh_k) = (of_sign(Sign::Excitatory), of_sign(Sign::Inhibitory));
        // Sinks at least `radius` from the edges: their offsets need no
        // unwrapping, and on a torus every sink has the same kernel.
        let exc = MeanKernel::measure(net, &exc_k, radius, radius);
        let mut inh = MeanKernel::measure(net, &inh_k, radius, radius);
        inh.values.iter_mut().for_each(|v| *v = -*v);
        let threshold = |ks: &[usize]| ks.first().map_or(0.0, |&k| net.classes[k].threshold as f64);
        let mut feed_sum = 0.0;
        for &k in feed {
            let c = &net.classes[k];
            let sign = if c.sign == Sign::Excitatory { 1.0 } else { 0.0 };
            let drive = (input - c.threshold).max(0.0) as f64;
            let rows = c.csr.rows.max(1) as f64;
            let sum: f64 = c.csr.weights.iter().map(|&w| w as f64).sum();
            feed_sum += sign * c.scale as f64 * drive * sum / rows;
        }
        let p = &area.neuron;
        let modes = |k: &MeanKernel| -> Vec<f64> {
            let mut v = Vec::with_capacity(width * height);
            for n in 0..height {
                for m in 0..width {
                    let (kx, ky) = mode_vector(m, n, width, height);
                    v.push(k.ft(kx, ky));
                }
            }
            v
        };
        Stability {
            a_ref,
            feed: feed_sum,
            ke_modes: modes(&exc),
            ki_modes: modes(&inh),
            theta_exc: threshold(&exc_k),
            theta_inh: threshold(&inh_k),
            exc,
            inh,
            omega: p.decay as f64,
            theta_o: p.theta_output as f64,
            eps_o: p.eps_output as f64,
            theta_i: p.theta_inhibition as f64,
            eps_i: p.eps_inhibition as f64,
            width,
            height,
        }
    }

    fn sum(k: &MeanKernel) -> f64 {
        k.values.iter().sum()
    }

    /// The uniform state at calibration `a` (iterating the uniform map from
    /// the rest state, as the sheet itself does) and its stability.
    pub fn uniform(&self, a: f64) -> Uniform {
        let f = a / self.a_ref;
        let (ke, ki) = (f * Self::sum(&self.exc), Self::sum(&self.inh));
        let out = |s: f64| sigmoid(s as f32, self.theta_o as f32, self.eps_o as f32) as f64;
        let drives = |o: f64| {
            let aa = f * self.feed + ke * (o - self.theta_exc).max(0.0);
            let ii = ki * (o - self.theta_inh).max(0.0);
            (aa, ii)
        };
        let gate = |i: f64| 1.0 / (1.0 + ((self.theta_i - i) / self.eps_i).exp());
        let mut s = 0.0f64;
        let mut settled = false;
        for _ in 0..20_000 {
            let (aa, ii) = drives(out(s));
            let next = (aa * gate(ii) + self.omega * s).max(0.0);
            let done = (next - s).abs() < 1e-7;
            s = next;
            if done {
                settled = true;
                break;
            }
        }
        let o = out(s);
        let (aa, ii) = drives(o);
        let growth = self.growth(a, o, aa, ii);
        let (mut best, mut k_max, mut lmin) = (f64::NEG_INFINITY, 0.0, f64::INFINITY);
        let mut l0 = 0.0;
        for n in 0..self.height {
            for m in 0..self.width {
                let i = n * self.width + m;
                let l = growth.at(self, i);
                lmin = lmin.min(l);
                if i == 0 {
                    l0 = l;
                } else if l > best {
                    best = l;
                    let (kx, ky) = mode_vector(m, n, self.width, self.height);
                    k_max = kx.hypot(ky);
                }
            }
        }
        Uniform {
            a,
            activation: s,
            output: o,
            net_input: aa,
            inhibition: ii,
            settled,
            lambda_max: best,
            k_max,
            lambda_0: l0,
            lambda_min: lmin,
        }
    }

    /// `lambda(k)` of the uniform state with calibration `a`, output `o`,
    /// excitatory net input `aa` and inhibition `ii`.
    fn growth(&self, a: f64, o: f64, aa: f64, ii: f64) -> Growth {
        let g = 1.0 / (1.0 + ((self.theta_i - ii) / self.eps_i).exp());
        Growth {
            omega: self.omega,
            d_o: o * (1.0 - o) / self.eps_o,
            g,
            on_e: if o > self.theta_exc {
                a / self.a_ref
            } else {
                0.0
            },
            aa,
            d_g: g * (1.0 - g) / self.eps_i,
            on_i: if o > self.theta_inh { 1.0 } else { 0.0 },
        }
    }

    /// The lattices of spots the torus allows near the uniform state `u`'s
    /// most unstable modes, the `keep` fastest growing first (see
    /// [`TorusLattice`]). A spot lattice on a `W x H` torus is made of three
    /// of the sheet's modes with `k1 + k2 + k3 = 0`; its growth is ranked by
    /// the mean of their `lambda`. The pairs searched are those of the
    /// [`TRIAD_CANDIDATES`] modes with the largest `lambda` (the third mode
    /// may be any). Triads that close only modulo the grid (`k1 + k2`
    /// outside the folded range) or hold a Nyquist mode (`m = W / 2` or
    /// `n = H / 2`, its own negative on the grid) are left out: their spots
    /// are not the lattice the integer modes describe. Empty when no mode
    /// grows faster than the uniform one (`lambda_max <= lambda_0`): the
    /// kernels then single out no wave number, and a ranking by the modes'
    /// order would mean nothing.
    pub fn torus_lattices(&self, u: &Uniform, keep: usize) -> Vec<TorusLattice> {
        if u.lambda_max.is_nan() || u.lambda_max <= u.lambda_0 {
            return Vec::new();
        }
        let growth = self.growth(u.a, u.output, u.net_input, u.inhibition);
        let (w, h) = (self.width as i64, self.height as i64);
        let index = |[m, n]: [i64; 2]| (n.rem_euclid(h) * w + m.rem_euclid(w)) as usize;
        let lambda = |k: [i64; 2]| growth.at(self, index(k));
        let nyquist = |k: [i64; 2]| (w % 2 == 0 && k[0] == w / 2) || (h % 2 == 0 && k[1] == h / 2);
        let mut modes: Vec<[i64; 2]> = (0..h)
            .flat_map(|n| (0..w).map(move |m| [fold(m, w), fold(n, h)]))
            .filter(|&k| k != [0, 0] && !nyquist(k))
            .collect();
        modes.sort_by(|&a, &b| lambda(b).total_cmp(&lambda(a)).then(a.cmp(&b)));
        modes.truncate(TRIAD_CANDIDATES);
        let mut seen = std::collections::BTreeSet::new();
        let mut found = Vec::new();
        for &k1 in &modes {
            for &k2 in &modes {
                let k3 = [-k1[0] - k2[0], -k1[1] - k2[1]];
                let det = k1[0] * k2[1] - k1[1] * k2[0];
                let folded = [fold(k3[0], w), fold(k3[1], h)];
                if det == 0 || folded != k3 || nyquist(k3) {
                    continue;
                }
                let mut key = [sign_canonical(k1), sign_canonical(k2), sign_canonical(k3)];
                key.sort();
                if !seen.insert(key) {
                    continue;
                }
                let growth = [lambda(k1), lambda(k2), lambda(k3)];
                found.push(TorusLattice {
                    modes: [k1, k2, k3],
                    growth,
                    mean_growth: growth.iter().sum::<f64>() / 3.0,
                    bubbles: det.unsigned_abs(),
                    spacing: triad_spacing(k1, k2, self.width, self.height),
                    orientations: 1,
                });
            }
        }
        fastest_distinct(found, keep, self.width == self.height)
    }

    /// The effective kernel `g f K_e(d) + A g' K_i(d)` of a uniform state:
    /// what a perturbation of the outputs adds to `A g`.
    pub fn effective_kernel(&self, u: &Uniform) -> MeanKernel {
        let f = u.a / self.a_ref;
        let g = 1.0 / (1.0 + ((self.theta_i - u.inhibition) / self.eps_i).exp());
        let d_g = g * (1.0 - g) / self.eps_i;
        let mut k = self.exc.clone();
        for (v, i) in k.values.iter_mut().zip(&self.inh.values) {
            *v = g * f * *v + u.net_input * d_g * i;
        }
        k
    }

    /// The critical calibration in `[lo, hi]`: the first `a` of a scan of
    /// `steps` equal steps where `lambda_max > 1`, refined by bisection to
    /// `1e-6` relative. `None` when the sheet is stable (or already
    /// unstable) over the whole range.
    pub fn onset(&self, lo: f64, hi: f64, steps: usize) -> Option<Onset> {
        let unstable = |a: f64| self.uniform(a).lambda_max > 1.0;
        if unstable(lo) {
            return None;
        }
        let steps = steps.max(1);
        let mut prev = lo;
        let mut found = None;
        for i in 1..=steps {
            let a = lo + (hi - lo) * i as f64 / steps as f64;
            if unstable(a) {
                found = Some((prev, a));
                break;
            }
            prev = a;
        }
        let (mut a0, mut a1) = found?;
        while (a1 - a0) > 1e-6 * a1.abs() {
            let mid = 0.5 * (a0 + a1);
            if unstable(mid) {
                a1 = mid;
            } else {
                a0 = mid;
            }
        }
        let u = self.uniform(a1);
        let (k_star, _, _) = spectrum_peak(&self.effective_kernel(&u), 720, 24);
        Some(Onset {
            a: a1,
            k_star,
            k_sheet: u.k_max,
            uniform: u,
        })
    }
}

/// `lambda(k) = omega + o' [g f K_e(k) + A g' K_i(k)]` of one uniform
/// state (`f` and the inhibitory term zero where a class' threshold keeps
/// it off).
struct Growth {
    omega: f64,
    d_o: f64,
    g: f64,
    on_e: f64,
    aa: f64,
    d_g: f64,
    on_i: f64,
}

impl Growth {
    /// `lambda` at the sheet's mode of row-major index `i`.
    fn at(&self, st: &Stability, i: usize) -> f64 {
        self.omega
            + self.d_o
                * (self.g * self.on_e * st.ke_modes[i]
                    + self.aa * self.d_g * self.on_i * st.ki_modes[i])
    }
}

/// How many of the sheet's fastest growing modes
/// [`Stability::torus_lattices`] pairs: a lattice whose modes all grow
/// near the fastest has its first two among them.
pub const TRIAD_CANDIDATES: usize = 400;

/// A spot lattice that fits the torus (oblique in general, triangular
/// when the three modes are equally long): three of the sheet's modes
/// `2 pi (m / W, n / H)` summing to zero (the integer `[m, n]` of each,
/// folded to `(-W/2, W/2]`), their growth factors `lambda`, the number of
/// spots it puts on the sheet (`|m1 n2 - m2 n1|`) and its nearest-neighbour
/// distance (the shortest vector of the real-space lattice; every spot of
/// the lattice has it).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct TorusLattice {
    pub modes: [[i64; 2]; 3],
    pub growth: [f64; 3],
    pub mean_growth: f64,
    pub bubbles: u64,
    pub spacing: f64,
    /// How many mirror images or rotations of it the torus holds (its
    /// images under the sheet's symmetries, with the same growth).
    pub orientations: u64,
}

/// A map of the sheet's modes onto its modes (a mirror image or rotation).
type ModeMap = fn([i64; 2]) -> [i64; 2];

impl TorusLattice {
    /// Its three modes as a set: each as `k` or `-k` (one real mode), in
    /// order.
    fn mode_set(&self) -> [[i64; 2]; 3] {
        let mut key = self.modes.map(sign_canonical);
        key.sort();
        key
    }

    /// Whether `o` is one of its mirror images or rotations on a `W x H`
    /// torus (`square`: `W == H`, so that the axes may swap), with the same
    /// growth (to 1e-9; the grown kernel need not share the grid's
    /// symmetry, and then a mirror image is another lattice).
    fn same_but_orientation(&self, o: &TorusLattice, square: bool) -> bool {
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * x.abs().max(1.0);
        // The square's eight symmetries, up to the sign a mode is named
        // with (-k is k): the identity, a mirror, the swap of the axes and
        // a quarter turn; an oblong sheet has the first two.
        let images: &[ModeMap] = &[
            |[m, n]| [m, n],
            |[m, n]| [-m, n],
            |[m, n]| [n, m],
            |[m, n]| [-n, m],
        ];
        let maps = if square { images.len() } else { 2 };
        let mirrored = images[..maps].iter().any(|s| {
            let mut key = self.modes.map(|k| sign_canonical(s(k)));
            key.sort();
            key == o.mode_set()
        });
        mirrored && close(self.mean_growth, o.mean_growth)
    }
}

/// The `keep` fastest growing of `found`, a lattice's copies merged into
/// its first (counted in `orientations`); ties in growth by mode order.
fn fastest_distinct(mut found: Vec<TorusLattice>, keep: usize, square: bool) -> Vec<TorusLattice> {
    found.sort_by(|a, b| {
        b.mean_growth
            .total_cmp(&a.mean_growth)
            .then(a.modes.cmp(&b.modes))
    });
    let mut kept: Vec<TorusLattice> = Vec::new();
    for l in found {
        match kept.iter().position(|k| k.same_but_orientation(&l, square)) {
            Some(i) => kept[i].orientations += 1,
            None if kept.len() < keep => kept.push(l),
            None => {}
        }
    }
    kept
}

/// `i` folded to `(-len/2, len/2]`.
fn fold(i: i64, len: i64) -> i64 {
    let r = i.rem_euclid(len);
    if 2 * r > len {
        r - len
    } else {
        r
    }
}

/// `k` or `-k`, whichever is first in (m, n) order from the positive side:
/// a real mode and its negative are one.
fn sign_canonical(k: [i64; 2]) -> [i64; 2] {
    if k[0] > 0 || (k[0] == 0 && k[1] > 0) {
        k
    } else {
        [-k[0], -k[1]]
    }
}

/// The nearest-neighbour distance of the spot lattice of modes `k1`, `k2`
/// (integer mode coordinates) on a `width x height` torus: the real-space
/// basis `a_i . k_j = 2 pi delta_ij`, Lagrange-reduced, its shorter vector.
pub fn triad_spacing(k1: [i64; 2], k2: [i64; 2], width: usize, height: usize) -> f64 {
    let (w, h) = (width as f64, height as f64);
    // k = 2 pi (m / W, n / H); a_i . k_j = 2 pi delta_ij gives
    // a = (K^T)^-1 with K's rows (m / W, n / H).
    let (p, q) = (
        [k1[0] as f64 / w, k1[1] as f64 / h],
        [k2[0] as f64 / w, k2[1] as f64 / h],
    );
    let det = p[0] * q[1] - p[1] * q[0];
    shortest_vector([q[1] / det, -q[0] / det], [-p[1] / det, p[0] / det])
}

/// The length of the shortest nonzero vector of the 2-D lattice with basis
/// `a`, `b` (Lagrange's reduction).
fn shortest_vector(mut a: [f64; 2], mut b: [f64; 2]) -> f64 {
    let dot = |u: [f64; 2], v: [f64; 2]| u[0] * v[0] + u[1] * v[1];
    if dot(b, b) < dot(a, a) {
        std::mem::swap(&mut a, &mut b);
    }
    // Each turn shortens `a` strictly, so the loop ends (ties included).
    loop {
        let mu = (dot(a, b) / dot(a, a)).round();
        b = [b[0] - mu * a[0], b[1] - mu * a[1]];
        if dot(b, b) >= dot(a, a) {
            break;
        }
        std::mem::swap(&mut a, &mut b);
    }
    dot(a, a).sqrt()
}

/// The wave vector of the sheet's mode `(m, n)`, each component folded to
/// `(-pi, pi]`.
fn mode_vector(m: usize, n: usize, width: usize, height: usize) -> (f64, f64) {
    let fold = |i: usize, len: usize| {
        let k = std::f64::consts::TAU * i as f64 / len as f64;
        if k > std::f64::consts::PI {
            k - std::f64::consts::TAU
        } else {
            k
        }
    };
    (fold(m, width), fold(n, height))
}

/// The nearest-neighbour distance of a triangular (hexagonal) lattice of
/// spots made of three plane waves of wave number `k`: `4 pi / (sqrt 3 k)`.
pub fn hexagonal_spacing(k: f64) -> f64 {
    4.0 * std::f64::consts::PI / (3f64.sqrt() * k)
}

/// The nearest-neighbour distance of a perfect triangular lattice with
/// `spots` spots on an area of `area` nodes (each spot owns a rhombus of
/// `sqrt 3 / 2 d^2`): what the bubbles' density alone says the spacing is,
/// whatever the lattice's distortions do to the nearest-neighbour mean.
/// `None` without spots.
pub fn density_spacing(spots: usize, area: f64) -> Option<f64> {
    (spots > 0).then(|| (2.0 * area / (3f64.sqrt() * spots as f64)).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_triad_spaces_its_spots_by_a_quarter_sheet() {
        // Modes (4, 0) and (0, 4) on 64x64: a square lattice of 16 spots
        // 16 nodes apart.
        assert!((triad_spacing([4, 0], [0, 4], 64, 64) - 16.0).abs() < 1e-12);
        // The basis need not be reduced: (4, 4) and (0, 4) span it too.
        assert!((triad_spacing([4, 4], [0, 4], 64, 64) - 16.0).abs() < 1e-12);
        // A wrong pairing is caught: (4, 0) and (0, 8) are 8 apart in y.
        assert!((triad_spacing([4, 0], [0, 8], 64, 64) - 8.0).abs() < 1e-12);
    }

    #[test]
    fn the_reduction_finds_the_shortest_vector_and_ends_on_ties() {
        let r3 = 3f64.sqrt() / 2.0;
        // A perfect hexagonal basis: a . b = |a|^2 / 2, a tie in every
        // rounding (a reduction that swaps on ties never ends).
        assert!((shortest_vector([1.0, 0.0], [0.5, r3]) - 1.0).abs() < 1e-12);
        assert!((shortest_vector([0.5, r3], [1.0, 0.0]) - 1.0).abs() < 1e-12);
        // Long, skewed bases of the same lattice.
        assert!((shortest_vector([1.0, 0.0], [7.5, r3]) - 1.0).abs() < 1e-12);
        assert!((shortest_vector([5.5, 5.0 * r3], [6.0, 6.0 * r3]) - 1.0).abs() < 1e-12);
        // Not the first vector: (3, 1) and (4, 1) hold (1, 0).
        assert!((shortest_vector([3.0, 1.0], [4.0, 1.0]) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn the_tilted_triads_of_a_64_sheet_have_their_spacings() {
        // Worked by hand (docs/experiments.md, the torus' lattices): the
        // triads nearest k* = 2 pi 5.25 / 64 on 64x64.
        for (k1, k2, spots, spacing) in [
            ([-5, -1], [3, -4], 23, 13.91),
            ([-5, 1], [1, -5], 24, 13.60),
            ([-5, 0], [2, -5], 25, 12.80),
        ] {
            let det: i64 = k1[0] * k2[1] - k1[1] * k2[0];
            assert_eq!(det.unsigned_abs(), spots);
            let s = triad_spacing(k1, k2, 64, 64);
            assert!((s - spacing).abs() < 0.01, "{k1:?} {k2:?}: {s}");
        }
        // On a rectangle the axes scale apart: (4, 0) on 64 wide, (0, 2)
        // on 32 high: 16 across and 16 down (with the sides swapped, 8).
        assert!((triad_spacing([4, 0], [0, 2], 64, 32) - 16.0).abs() < 1e-12);
        // The 64x80 sheet's fastest lattice (docs/data): 14.2857 (swapped
        // sides would give 11.78).
        let s = triad_spacing([-5, -1], [2, 6], 64, 80);
        assert!((s - 14.2857).abs() < 1e-4, "{s}");
    }

    /// A small sheet's lattices: every triad closes without folding and
    /// holds no Nyquist mode, and its count and spacing are its modes'.
    #[test]
    fn small_sheets_list_only_triads_that_close_on_the_integers() {
        let (w, h) = (8usize, 6usize);
        let n = w * h;
        // A made-up kernel whose transform peaks at |k| ~ 2 pi 2 / 8.
        let ring: Vec<f64> = (0..n)
            .map(|i| {
                let (kx, ky) = mode_vector(i % w, i / w, w, h);
                (-(kx.hypot(ky) - 1.5).powi(2)).exp()
            })
            .collect();
        let st = Stability {
            a_ref: 1.0,
            feed: 0.0,
            exc: MeanKernel {
                radius: 0,
                sinks: 1,
                values: vec![0.0],
            },
            inh: MeanKernel {
                radius: 0,
                sinks: 1,
                values: vec![0.0],
            },
            theta_exc: 0.0,
            theta_inh: 0.0,
            omega: 0.5,
            theta_o: 0.0,
            eps_o: 1.0,
            theta_i: 0.0,
            eps_i: -1.0,
            width: w,
            height: h,
            ke_modes: ring,
            ki_modes: vec![0.0; n],
        };
        let u = Uniform {
            a: 1.0,
            activation: 0.0,
            output: 0.5,
            net_input: 0.0,
            inhibition: 0.0,
            settled: true,
            lambda_max: 1.0,
            k_max: 0.0,
            lambda_0: 0.5,
            lambda_min: 0.0,
        };
        // A flat spectrum (no mode above the uniform one) predicts nothing.
        let flat = Uniform {
            lambda_max: 0.5,
            ..u
        };
        assert!(st.torus_lattices(&flat, 5).is_empty());
        let all = st.torus_lattices(&u, usize::MAX);
        assert!(!all.is_empty());
        for l in &all {
            let [k1, k2, k3] = l.modes;
            assert_eq!([k1[0] + k2[0] + k3[0], k1[1] + k2[1] + k3[1]], [0, 0]);
            for k in l.modes {
                assert!(k[0] != 4 && k[1] != 3, "a Nyquist mode: {l:?}");
                assert!((-3..=3).contains(&k[0]) && (-2..=2).contains(&k[1]));
            }
            let det: i64 = k1[0] * k2[1] - k1[1] * k2[0];
            assert_eq!(l.bubbles, det.unsigned_abs());
            assert!(l.spacing > 0.0 && l.spacing <= (w.max(h)) as f64);
        }
        for (i, a) in all.iter().enumerate() {
            assert!(all[i + 1..]
                .iter()
                .all(|b| !a.same_but_orientation(b, w == h)));
        }
    }

    /// Copies of a lattice are merged by its symmetry images, not by equal
    /// numbers: a lattice with the same bubbles, spacing and growth but
    /// other modes is another lattice, and the axes swap only on a square.
    #[test]
    fn only_mirror_images_and_rotations_are_merged() {
        let lattice = |modes: [[i64; 2]; 3]| TorusLattice {
            modes,
            growth: [1.0; 3],
            mean_growth: 1.0,
            bubbles: 1,
            spacing: 10.0,
            orientations: 1,
        };
        let a = lattice([[1, 0], [0, 1], [-1, -1]]);
        let mirrored = lattice([[1, 0], [0, -1], [-1, 1]]);
        let swapped = lattice([[2, 1], [0, 1], [-2, -2]]);
        let turned = lattice([[1, 2], [1, 0], [-2, -2]]);
        let other = lattice([[2, 0], [0, 1], [-2, -1]]);
        let all = || vec![a, mirrored, turned, other, swapped];
        let square = fastest_distinct(all(), 9, true);
        assert_eq!(square.len(), 3, "{square:?}");
        assert_eq!(square[0].orientations, 2);
        assert_eq!(square[1].modes, turned.modes);
        assert_eq!(
            square[1].orientations, 2,
            "the swapped copy of the turned one"
        );
        let oblong = fastest_distinct(all(), 9, false);
        assert_eq!(oblong.len(), 4, "{oblong:?}");
        let faster = TorusLattice {
            mean_growth: 1.5,
            ..mirrored
        };
        assert!(!a.same_but_orientation(&faster, true));
    }

    #[test]
    fn folding_and_signs_name_each_mode_once() {
        assert_eq!(fold(33, 64), -31);
        assert_eq!(fold(32, 64), 32);
        assert_eq!(fold(-1, 64), -1);
        assert_eq!(sign_canonical([-3, 2]), [3, -2]);
        assert_eq!(sign_canonical([0, -2]), [0, 2]);
        assert_eq!(sign_canonical([3, -2]), [3, -2]);
    }
}
