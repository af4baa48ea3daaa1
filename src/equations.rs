//! The scalar functions of equations.md, once, on the CPU. The reference
//! engine calls these and nothing else; `shaders/*.wgsl` mirrors them line
//! for line (same operation order, so results agree to float rounding).

use crate::model::NeuronParams;

/// `sigma(x; theta, eps) = 1 / (1 + exp((theta - x) / eps))`.
#[inline]
pub fn sigmoid(x: f32, theta: f32, eps: f32) -> f32 {
    1.0 / (1.0 + ((theta - x) / eps).exp())
}

/// One class' input to a node: `c * (o - theta)` if `o > theta`, else 0.
#[inline]
pub fn thresholded(c: f32, o: f32, theta: f32) -> f32 {
    if o > theta {
        c * (o - theta)
    } else {
        0.0
    }
}

/// The previous state of a node that one neural update reads.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NodePrev {
    pub activation: f32,
    pub depression: f32,
    pub average: f32,
    pub refractory: u32,
}

/// What one neural update writes.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NodeNext {
    pub activation: f32,
    pub output: f32,
    pub depression: f32,
    pub average: f32,
    pub refractory: u32,
}

/// Steps 2-6 of equations.md section 3 for one node, given its summed
/// excitatory input `a` (A_i), inhibitory input `inh` (I_i) and `noise`.
#[inline]
pub fn update_node(p: &NeuronParams, prev: NodePrev, a: f32, inh: f32, noise: f32) -> NodeNext {
    // 2. Shunting gate: eps_I < 0, so more inhibition closes it.
    let gate = sigmoid(inh, p.theta_inhibition, p.eps_inhibition);
    // 3. Depression and the refractory counter (the thesis' counter form).
    let mut d = p.depression_growth * prev.activation + p.depression_decay * prev.depression;
    let mut r = prev.refractory;
    if r == 0 && d > p.depression_threshold {
        r = p.refractory_cycles;
    }
    let phi_d = if r > 0 {
        r -= 1;
        if r == 0 {
            d = 0.0;
        }
        p.refractory_gain()
    } else {
        1.0
    };
    // 4. Activation with decay and noise, rectified.
    let s = (a * gate * phi_d + p.decay * prev.activation + noise).max(0.0);
    // 5. Output sigmoid. 6. Running average.
    let o = sigmoid(s, p.theta_output, p.eps_output);
    let lambda = p.average_damping;
    let avg = lambda * s + (1.0 - lambda) * prev.average;
    NodeNext {
        activation: s,
        output: o,
        depression: d,
        average: avg,
        refractory: r,
    }
}

/// A block of `L` nodes' inputs and previous stages, lane by lane what
/// [`update_node`] takes.
#[derive(Clone, Copy, Debug)]
pub struct NodeBlock<const L: usize> {
    pub net_input: [f32; L],
    pub inhibition: [f32; L],
    pub noise: [f32; L],
    pub activation: [f32; L],
    pub depression: [f32; L],
    pub average: [f32; L],
    pub refractory: [u32; L],
}

/// What [`update_node_block`] writes, lane by lane [`NodeNext`].
#[derive(Clone, Copy, Debug)]
pub struct NodeBlockNext<const L: usize> {
    pub activation: [f32; L],
    pub output: [f32; L],
    pub depression: [f32; L],
    pub average: [f32; L],
    pub refractory: [u32; L],
}

/// [`update_node`] for `L` nodes at once: per lane the same operations in
/// the same order, written as loops over the lanes so that the compiler can
/// vectorise all but the `exp` calls (which stay the platform's `f32::exp`,
/// as in [`update_node`]). The one operation whose result [`update_node`]
/// leaves to the compiler, `max(x, 0.0)` for `x = -0.0`, is avoided: a
/// block holding such an `x` gives `None`, and the caller updates its
/// nodes one by one with [`update_node`]. The multi-core engine's node
/// pass is this function (tests/parallel.rs holds it to the reference bit
/// for bit).
// Lane loops index several arrays alike: the form the vectoriser takes.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
pub fn update_node_block<const L: usize>(
    p: &NeuronParams,
    b: &NodeBlock<L>,
) -> Option<NodeBlockNext<L>> {
    // 2. Gate: sigmoid(I; theta_I, eps_I) = 1 / (1 + exp((theta_I - I) / eps_I)).
    let mut e = [0.0f32; L];
    for k in 0..L {
        e[k] = (p.theta_inhibition - b.inhibition[k]) / p.eps_inhibition;
    }
    for x in e.iter_mut() {
        *x = x.exp();
    }
    let mut gate = [0.0f32; L];
    for k in 0..L {
        gate[k] = 1.0 / (1.0 + e[k]);
    }
    // 3. Depression and the refractory counter.
    let g_ref = p.refractory_gain();
    let mut d = [0.0f32; L];
    let mut r = [0u32; L];
    let mut phi = [0.0f32; L];
    for k in 0..L {
        let mut dk = p.depression_growth * b.activation[k] + p.depression_decay * b.depression[k];
        let mut rk = b.refractory[k];
        if rk == 0 && dk > p.depression_threshold {
            rk = p.refractory_cycles;
        }
        let refr = rk > 0;
        if refr {
            rk -= 1;
        }
        if refr && rk == 0 {
            dk = 0.0;
        }
        phi[k] = if refr { g_ref } else { 1.0 };
        d[k] = dk;
        r[k] = rk;
    }
    // 4. Activation, rectified: for x != -0.0, max(x, 0.0) is x if x > 0
    // and 0.0 otherwise (NaN included).
    let mut x = [0.0f32; L];
    let mut neg_zero = false;
    for k in 0..L {
        x[k] = b.net_input[k] * gate[k] * phi[k] + p.decay * b.activation[k] + b.noise[k];
        neg_zero |= x[k].to_bits() == 0x8000_0000;
    }
    if neg_zero {
        return None;
    }
    let mut s = [0.0f32; L];
    for k in 0..L {
        s[k] = if x[k] > 0.0 { x[k] } else { 0.0 };
    }
    // 5. Output sigmoid. 6. Running average.
    for k in 0..L {
        e[k] = (p.theta_output - s[k]) / p.eps_output;
    }
    for x in e.iter_mut() {
        *x = x.exp();
    }
    let mut o = [0.0f32; L];
    let mut avg = [0.0f32; L];
    let lambda = p.average_damping;
    for k in 0..L {
        o[k] = 1.0 / (1.0 + e[k]);
        avg[k] = lambda * s[k] + (1.0 - lambda) * b.average[k];
    }
    Some(NodeBlockNext {
        activation: s,
        output: o,
        depression: d,
        average: avg,
        refractory: r,
    })
}

/// Section 10 for node i: each subnode's `u_m,i = x_m,i + omega_m u_m,i(prev)`
/// (stored in `u`), added in subnode order to the main node's `A_i`
/// (`exc`, the classes naming no subnode) or `I_i` (`inh`). Returns the
/// totals. Without subnodes it returns `(exc, inh)` untouched.
#[inline]
pub fn subnode_inputs(
    subs: &[crate::network::SubnodeNet],
    u: &mut [Vec<f32>],
    x: &[Vec<f32>],
    i: usize,
    mut exc: f32,
    mut inh: f32,
) -> (f32, f32) {
    for (m, sub) in subs.iter().enumerate() {
        let um = x[m][i] + sub.decay * u[m][i];
        u[m][i] = um;
        match sub.target {
            crate::model::SubnodeTarget::NetInput => exc += sub.gain * um,
            crate::model::SubnodeTarget::Inhibition => inh += sub.gain * um,
        }
    }
    (exc, inh)
}

/// `phi2(c) = (1 - x^2)^2` with `x = 2c - 1`: keeps weights inside [0, 1].
#[inline]
pub fn phi2(c: f32) -> f32 {
    let x = 2.0 * c - 1.0;
    let y = 1.0 - x * x;
    y * y
}

/// The rule selector R from the table
/// `[both_above, pre_above_post_below, pre_below_post_above, both_below]`.
#[inline]
pub fn rule_select(rule: &[f32; 4], pre_above: bool, post_above: bool) -> f32 {
    match (pre_above, post_above) {
        (true, true) => rule[0],
        (true, false) => rule[1],
        (false, true) => rule[2],
        (false, false) => rule[3],
    }
}

/// Parameters of one learning class, flattened for the hot loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LearnParams {
    pub rate: f32,
    pub theta_post: f32,
    pub theta_pre: f32,
    pub rule: [f32; 4],
}

impl From<&crate::model::Learn> for LearnParams {
    fn from(l: &crate::model::Learn) -> Self {
        LearnParams {
            rate: l.rate,
            theta_post: l.theta_post,
            theta_pre: l.theta_pre,
            rule: l.rule,
        }
    }
}

/// The new weight of one link after a learn-cycle (equations.md section 4):
/// [`learn_link`] with the row part [`learn_row`] of its postsynaptic node.
#[inline]
pub fn learn_weight(l: &LearnParams, c: f32, post: f32, pre: f32) -> f32 {
    learn_link(l, &learn_row(l, post), c, pre)
}

/// What learning needs of a link's postsynaptic node: the same for every
/// link of a CSR row, so the fast engines compute it once per row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LearnRow {
    /// `|post - theta_post|`.
    pub post_distance: f32,
    /// The rule's value for a presynaptic value above `theta_pre`.
    pub rule_pre_above: f32,
    /// ... and at or below it.
    pub rule_pre_below: f32,
}

/// The row part of [`learn_weight`] for postsynaptic value `post`.
#[inline(always)]
pub fn learn_row(l: &LearnParams, post: f32) -> LearnRow {
    let post_above = post > l.theta_post;
    LearnRow {
        post_distance: (post - l.theta_post).abs(),
        rule_pre_above: rule_select(&l.rule, true, post_above),
        rule_pre_below: rule_select(&l.rule, false, post_above),
    }
}

/// The link part of [`learn_weight`]: `dc = rate phi2(c) |post - theta_post|
/// |pre - theta_pre| R`, multiplied left to right (the SIMD kernels of the
/// multi-core engine multiply in this order too), `c' = clamp(c + dc, 0, 1)`.
#[inline(always)]
pub fn learn_link(l: &LearnParams, row: &LearnRow, c: f32, pre: f32) -> f32 {
    let r = if pre > l.theta_pre {
        row.rule_pre_above
    } else {
        row.rule_pre_below
    };
    let dc = l.rate * phi2(c) * row.post_distance * (pre - l.theta_pre).abs() * r;
    (c + dc).clamp(0.0, 1.0)
}

/// A 32-bit integer mixer (the "lowbias32" finaliser): cheap on a GPU,
/// u32-only so WGSL computes the very same bits.
#[inline]
pub fn mix32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

/// The counter hash of `(seed, cycle, area, node, k)`: stateless, so every
/// engine draws the same number for the same node and cycle.
#[inline]
pub fn noise_hash(seed: u64, cycle: u64, area: u32, node: u32, k: u32) -> u32 {
    let mut h = mix32(seed as u32 ^ 0x9e37_79b9);
    h = mix32(h ^ (seed >> 32) as u32);
    h = mix32(h ^ cycle as u32);
    h = mix32(h ^ (cycle >> 32) as u32);
    h = mix32(h ^ area);
    mix32(h ^ node.wrapping_mul(2).wrapping_add(k))
}

/// A uniform in (0, 1) from a hash: 24 bits, offset by half a step so it is
/// never 0 (the logarithm of Box-Muller needs that).
#[inline]
pub fn hash_uniform(h: u32) -> f32 {
    ((h >> 8) as f32 + 0.5) * (1.0 / 16_777_216.0)
}

/// A standard normal draw for one node and cycle (Box-Muller on two hashed
/// uniforms).
#[inline]
pub fn standard_normal(seed: u64, cycle: u64, area: u32, node: u32) -> f32 {
    let u1 = hash_uniform(noise_hash(seed, cycle, area, node, 0));
    let u2 = hash_uniform(noise_hash(seed, cycle, area, node, 1));
    (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_sigmoid_matches_the_thesis_trace() {
        // Appendix C: Act 0.413 -> Out 0.755, 0.134 -> 0.160, 0.185 -> 0.241.
        for (s, o) in [(0.413, 0.755), (0.134, 0.160), (0.185, 0.241)] {
            assert!((sigmoid(s, 0.3, 0.1) - o).abs() < 0.002, "{s} -> {o}");
        }
        // The inhibition gate closes with more inhibition.
        assert!(sigmoid(1.0, 0.0, -2.0) < sigmoid(0.0, 0.0, -2.0));
    }

    #[test]
    fn phi2_vanishes_at_the_bounds() {
        assert_eq!(phi2(0.0), 0.0);
        assert_eq!(phi2(1.0), 0.0);
        assert_eq!(phi2(0.5), 1.0);
    }

    #[test]
    fn learning_follows_the_rule_table() {
        let l = LearnParams {
            rate: 0.1,
            theta_post: 0.04,
            theta_pre: 0.1,
            rule: [1.0, -1.0, 0.0, 0.0],
        };
        assert!(learn_weight(&l, 0.5, 0.5, 0.8) > 0.5); // both above: up
        assert!(learn_weight(&l, 0.5, 0.0, 0.8) < 0.5); // post below: down
        assert_eq!(learn_weight(&l, 0.5, 0.5, 0.05), 0.5); // pre below: none
    }

    #[test]
    fn refractory_counter_runs_its_course() {
        let p = NeuronParams {
            depression_growth: 1.0,
            depression_threshold: 0.5,
            refractory_cycles: 3,
            ..NeuronParams::default()
        };
        let mut prev = NodePrev {
            activation: 1.0,
            ..NodePrev::default()
        };
        let n = update_node(&p, prev, 1.0, 0.0, 0.0);
        assert_eq!(n.refractory, 2);
        prev = NodePrev {
            activation: n.activation,
            depression: n.depression,
            average: n.average,
            refractory: n.refractory,
        };
        let n2 = update_node(&p, prev, 1.0, 0.0, 0.0);
        assert_eq!(n2.refractory, 1);
        prev.refractory = 1;
        let n3 = update_node(&p, prev, 1.0, 0.0, 0.0);
        assert_eq!((n3.refractory, n3.depression), (0, 0.0));
    }

    #[test]
    fn noise_is_standard_normal_and_reproducible() {
        let n = 20000;
        let xs: Vec<f32> = (0..n).map(|i| standard_normal(7, 3, 1, i)).collect();
        let mean = xs.iter().sum::<f32>() / n as f32;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / n as f32;
        assert!(mean.abs() < 0.03, "mean {mean}");
        assert!((var - 1.0).abs() < 0.05, "var {var}");
        assert_eq!(standard_normal(7, 3, 1, 5), standard_normal(7, 3, 1, 5));
        assert_ne!(standard_normal(7, 3, 1, 5), standard_normal(7, 4, 1, 5));
    }
}
