//! The scalar functions of equations.md, once, on the CPU. The reference
//! engine calls these and nothing else; `shaders/*.wgsl` mirrors them line
//! for line (same operation order, so results agree to float rounding).

use crate::model::NeuronParams;

/// `sigma(x; theta, eps) = 1 / (1 + exp((theta - x) / eps))`, with
/// [`expf`] as the exponential.
#[inline]
pub fn sigmoid(x: f32, theta: f32, eps: f32) -> f32 {
    1.0 / (1.0 + expf((theta - x) / eps))
}

/// `2^(i/32)` as f64 bits, minus `i << 47` (the exponent bits that
/// [`expf`] adds back from `k`): glibc's `__exp2f_data.tab`
/// (sysdeps/ieee754/flt-32/e_exp2f_data.c).
pub const EXPF_TABLE: [u64; 32] = [
    0x3ff0000000000000,
    0x3fefd9b0d3158574,
    0x3fefb5586cf9890f,
    0x3fef9301d0125b51,
    0x3fef72b83c7d517b,
    0x3fef54873168b9aa,
    0x3fef387a6e756238,
    0x3fef1e9df51fdee1,
    0x3fef06fe0a31b715,
    0x3feef1a7373aa9cb,
    0x3feedea64c123422,
    0x3feece086061892d,
    0x3feebfdad5362a27,
    0x3feeb42b569d4f82,
    0x3feeab07dd485429,
    0x3feea47eb03a5585,
    0x3feea09e667f3bcd,
    0x3fee9f75e8ec5f74,
    0x3feea11473eb0187,
    0x3feea589994cce13,
    0x3feeace5422aa0db,
    0x3feeb737b0cdc5e5,
    0x3feec49182a3f090,
    0x3feed503b23e255d,
    0x3feee89f995ad3ad,
    0x3feeff76f2fb5e47,
    0x3fef199bdd85529c,
    0x3fef3720dcef9069,
    0x3fef5818dcfba487,
    0x3fef7c97337b9b5f,
    0x3fefa4afa2a490da,
    0x3fefd0765b6e4540,
];

/// `32 / ln 2` (glibc's `invln2_scaled`).
pub const EXPF_INVLN2_SCALED: f64 = f64::from_bits(0x3ff71547652b82fe) * 32.0;
/// `1.5 * 2^52`: adding it rounds to an integer in the low mantissa bits
/// (glibc's `shift`).
pub const EXPF_SHIFT: f64 = f64::from_bits(0x4338000000000000);
/// The cubic of `2^(r/32)`, highest power first (glibc's `poly_scaled`).
pub const EXPF_POLY: [f64; 3] = [
    f64::from_bits(0x3fac6af84b912394) / (32.0 * 32.0 * 32.0),
    f64::from_bits(0x3fcebfce50fac4f3) / (32.0 * 32.0),
    f64::from_bits(0x3fe62e42ff0c52d6) / 32.0,
];
/// Where [`expf`]'s fast path ends: inputs whose top 12 bits (sign off)
/// are at least those of 88.0 (|x| >= 88, infinities, NaN).
pub const EXPF_ABSTOP_SPECIAL: u32 = 0x42b;

/// `e^x` in single precision: glibc's `expf` (sysdeps/ieee754/flt-32/e_expf.c,
/// the x86-64 `__expf_fma` build, where the compiler fuses the four
/// multiply-adds written as [`f64::mul_add`] here), bit for bit on every
/// input (checked against the platform's `f32::exp` on all 2^32 inputs:
/// benches/expf_exhaustive.rs). Every engine takes its exponential from
/// here, so results do not depend on which libm a machine has; the
/// vector twins in `engine/parallel/x86.rs` must equal this function.
#[inline]
pub fn expf(x: f32) -> f32 {
    let abstop = (x.to_bits() >> 20) & 0x7ff;
    if abstop >= EXPF_ABSTOP_SPECIAL {
        return expf_special(x);
    }
    expf_core(x)
}

/// The table path of [`expf`] for `|x| < 88`: `x 32/ln2 = k + r`, `e^x =
/// 2^(k/32) 2^(r/32)`, the table giving `2^((k mod 32)/32)` and the
/// exponent bits `k / 32`, the cubic `2^(r/32)`.
#[inline(always)]
pub fn expf_core(x: f32) -> f32 {
    expf_with(x, &EXPF_POLY)
}

/// [`expf_core`] with the cubic's coefficients given (the tests show that
/// the comparisons catch a wrong one).
#[inline(always)]
fn expf_with(x: f32, poly: &[f64; 3]) -> f32 {
    let xd = x as f64;
    let kd = EXPF_INVLN2_SCALED.mul_add(xd, EXPF_SHIFT);
    let ki = kd.to_bits();
    let kd = kd - EXPF_SHIFT;
    let r = EXPF_INVLN2_SCALED.mul_add(xd, -kd);
    let t = EXPF_TABLE[(ki % 32) as usize].wrapping_add(ki << 47);
    let s = f64::from_bits(t);
    let z = poly[0].mul_add(r, poly[1]);
    let r2 = r * r;
    let y = poly[2].mul_add(r, 1.0);
    let y = z.mul_add(r2, y);
    (y * s) as f32
}

/// [`expf`] for `|x| >= 88`, infinities and NaN: glibc's special cases
/// (its overflow and underflow results are `+inf`, `+0` and the smallest
/// subnormal, as its `__math_oflowf`, `__math_uflowf` and
/// `__math_may_uflowf` round them).
#[cold]
#[inline(never)]
pub fn expf_special(x: f32) -> f32 {
    let abstop = (x.to_bits() >> 20) & 0x7ff;
    if x.to_bits() == f32::NEG_INFINITY.to_bits() {
        return 0.0;
    }
    if abstop >= 0x7f8 {
        return x + x;
    }
    if x > f32::from_bits(0x42b17217) {
        return f32::INFINITY; // x > ln(2^128)
    }
    if x < f32::from_bits(0xc2cff1b4) {
        return 0.0; // x < ln(2^-150)
    }
    if x < f32::from_bits(0xc2ce8ecf) {
        return f32::from_bits(1); // x < ln(2^-149)
    }
    expf_core(x)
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
/// vectorise them, with [`expf`] lane by lane as the exponential (see
/// [`update_node_block_with`] for a vector one). The one operation whose
/// result [`update_node`] leaves to the compiler, `max(x, 0.0)` for
/// `x = -0.0`, is avoided: a block holding such an `x` gives `None`, and
/// the caller updates its nodes one by one with [`update_node`].
#[inline(always)]
pub fn update_node_block<const L: usize>(
    p: &NeuronParams,
    b: &NodeBlock<L>,
) -> Option<NodeBlockNext<L>> {
    update_node_block_with(p, b, |e: &mut [f32; L]| {
        for x in e.iter_mut() {
            *x = expf(*x);
        }
    })
}

/// [`update_node_block`] with `exp` as the exponential of a block: `exp`
/// must replace each lane `x` by [`expf`]`(x)`, bit for bit (the multi-core
/// engine's AVX-512 and AVX2 node kernels pass their vector twins of
/// [`expf`]; tests/parallel.rs holds them to the reference bit for bit).
// Lane loops index several arrays alike: the form the vectoriser takes.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
pub fn update_node_block_with<const L: usize>(
    p: &NeuronParams,
    b: &NodeBlock<L>,
    exp: impl Fn(&mut [f32; L]),
) -> Option<NodeBlockNext<L>> {
    // 2. Gate: sigmoid(I; theta_I, eps_I) = 1 / (1 + exp((theta_I - I) / eps_I)).
    let mut e = [0.0f32; L];
    for k in 0..L {
        e[k] = (p.theta_inhibition - b.inhibition[k]) / p.eps_inhibition;
    }
    exp(&mut e);
    let mut gate = [0.0f32; L];
    for k in 0..L {
        gate[k] = 1.0 / (1.0 + e[k]);
    }
    // 3. Depression and the refractory counter. The parameters are read
    // once: read under the condition, the vectoriser gathers them.
    let g_ref = p.refractory_gain();
    let (growth, decay_d) = (p.depression_growth, p.depression_decay);
    let (threshold_d, cycles) = (p.depression_threshold, p.refractory_cycles);
    let mut d = [0.0f32; L];
    let mut r = [0u32; L];
    let mut phi = [0.0f32; L];
    for k in 0..L {
        let mut dk = growth * b.activation[k] + decay_d * b.depression[k];
        let mut rk = b.refractory[k];
        if rk == 0 && dk > threshold_d {
            rk = cycles;
        }
        let refr = rk > 0;
        if refr {
            rk -= 1;
        }
        if refr && rk == 0 {
            dk = 0.0;
        }
        // The select by bits: as a plain `if` the vectoriser loads the
        // two constants by a gather.
        let pick = (refr as u32).wrapping_neg();
        phi[k] = f32::from_bits((g_ref.to_bits() & pick) | (1.0f32.to_bits() & !pick));
        d[k] = dk;
        r[k] = rk;
    }
    // 4. Activation, rectified: for x != -0.0, max(x, 0.0) is x if x > 0
    // and 0.0 otherwise (NaN included).
    let mut x = [0.0f32; L];
    for k in 0..L {
        x[k] = b.net_input[k] * gate[k] * phi[k] + p.decay * b.activation[k] + b.noise[k];
    }
    // A `-0.0` is a lane whose bits xor `0x8000_0000` are 0: a minimum
    // over the lanes, which stays in vectors (an `any` the compiler takes
    // apart into one test and branch per lane).
    let mut least = u32::MAX;
    for k in 0..L {
        least = least.min(x[k].to_bits() ^ 0x8000_0000);
    }
    if least == 0 {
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
    exp(&mut e);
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

    /// A block of 64 nodes with varied stages (refractory ones, some at
    /// the depression threshold).
    fn node_block() -> NodeBlock<64> {
        let f = |k: usize, m: f32| ((k * 37 % 64) as f32 / 64.0) * m;
        NodeBlock {
            net_input: std::array::from_fn(|k| f(k, 3.0)),
            inhibition: std::array::from_fn(|k| f(k + 5, 2.0)),
            noise: std::array::from_fn(|k| f(k + 9, 0.1) - 0.05),
            activation: std::array::from_fn(|k| f(k + 3, 1.5)),
            depression: std::array::from_fn(|k| f(k + 7, 1.0)),
            average: std::array::from_fn(|k| f(k + 1, 1.0)),
            refractory: std::array::from_fn(|k| (k % 4) as u32),
        }
    }

    #[test]
    fn the_node_block_is_update_node_lane_by_lane_and_declines_a_negative_zero() {
        let p = NeuronParams {
            decay: 0.5,
            depression_threshold: 0.4,
            refractory_cycles: 3,
            ..NeuronParams::default()
        };
        let b = node_block();
        let next = update_node_block(&p, &b).expect("no -0.0 in this block");
        let mut refractory = 0;
        for k in 0..64 {
            let prev = NodePrev {
                activation: b.activation[k],
                depression: b.depression[k],
                average: b.average[k],
                refractory: b.refractory[k],
            };
            let one = update_node(&p, prev, b.net_input[k], b.inhibition[k], b.noise[k]);
            let lane = [
                next.activation[k],
                next.output[k],
                next.depression[k],
                next.average[k],
            ];
            let want = [one.activation, one.output, one.depression, one.average];
            assert_eq!(lane.map(f32::to_bits), want.map(f32::to_bits), "lane {k}");
            assert_eq!(next.refractory[k], one.refractory, "lane {k}");
            refractory += (one.refractory > 0) as usize;
        }
        assert!(refractory > 0 && refractory < 64, "{refractory}");
        // A lane whose activation before rectifying is -0.0 (every term
        // -0.0) anywhere in the block: the caller must go node by node.
        for k in [0, 17, 63] {
            let mut z = b;
            z.net_input[k] = -0.0;
            z.activation[k] = -0.0;
            z.noise[k] = -0.0;
            z.refractory[k] = 0;
            assert!(update_node_block(&p, &z).is_none(), "lane {k}");
        }
    }

    /// Inputs `i * step` (as bits, wrapping) for `i` in `0..n` on which `f`
    /// and the platform's `f32::exp` differ by their bits, counted over
    /// `threads` threads.
    pub(crate) fn expf_mismatches(
        f: &(dyn Fn(f32) -> f32 + Sync),
        n: u64,
        step: u32,
        threads: u64,
    ) -> u64 {
        std::thread::scope(|s| {
            let parts: Vec<_> = (0..threads)
                .map(|p| {
                    s.spawn(move || {
                        let (a, b) = (n * p / threads, n * (p + 1) / threads);
                        (a..b)
                            .filter(|&i| {
                                let x = f32::from_bits((i as u32).wrapping_mul(step));
                                f(x).to_bits() != x.exp().to_bits()
                            })
                            .count() as u64
                    })
                })
                .collect();
            parts.into_iter().map(|h| h.join().unwrap()).sum()
        })
    }

    /// The specials and the edges of the fast path, exactly.
    const EXPF_SPECIALS: [u32; 16] = [
        0x7f80_0000, // +inf
        0xff80_0000, // -inf
        0x7fc0_0000, // NaN
        0xffc0_0001, // NaN, negative, payload
        0x7f80_0001, // signalling NaN
        0x0000_0000,
        0x8000_0000,
        0x0000_0001, // smallest subnormal
        0x42b0_0000, // 88.0: the first special
        0x42af_ffff, // just below
        0x42b1_7217, // ln(2^128): largest finite result
        0x42b1_7218, // overflows
        0xc2cf_f1b4, // ln(2^-150)
        0xc2cf_f1b5,
        0xc2ce_8ecf, // ln(2^-149)
        0xc2ce_8ed0,
    ];

    #[test]
    fn expf_is_glibcs_on_spread_inputs_and_specials() {
        // 4M inputs spread over every exponent and sign (an odd step visits
        // 4M distinct bit patterns), every special, and every float in
        // the range the sigmoids see most, [-16, 16] at 2^-12.
        assert_eq!(expf_mismatches(&expf, 1 << 22, 0x0000_0403, 2), 0);
        assert_eq!(expf_mismatches(&expf, 1 << 22, 0x9e37_79b9, 2), 0);
        for b in EXPF_SPECIALS {
            let x = f32::from_bits(b);
            assert_eq!(expf(x).to_bits(), x.exp().to_bits(), "{b:#x}");
        }
        for i in -65536..=65536 {
            let x = i as f32 / 4096.0;
            assert_eq!(expf(x).to_bits(), x.exp().to_bits(), "{x}");
        }
    }

    #[test]
    fn expf_comparison_catches_a_wrong_coefficient() {
        // The cubic's linear coefficient written as an f32 (relatively
        // 1e-8 off), a plausible slip: the spread comparison must see it.
        // (One f64 ulp off changes none of these 4M results: the final
        // rounding to f32 hides it.)
        let mut poly = EXPF_POLY;
        poly[2] = poly[2] as f32 as f64;
        let wrong = move |x: f32| {
            if (x.to_bits() >> 20) & 0x7ff >= EXPF_ABSTOP_SPECIAL {
                expf_special(x)
            } else {
                expf_with(x, &poly)
            }
        };
        assert!(expf_mismatches(&wrong, 1 << 22, 0x9e37_79b9, 2) > 0);
        // A wrong special case too: -inf must give +0.
        let wrong_inf = |x: f32| {
            if x == f32::NEG_INFINITY {
                -0.0
            } else {
                expf(x)
            }
        };
        assert!(EXPF_SPECIALS
            .iter()
            .any(|&b| wrong_inf(f32::from_bits(b)).to_bits() != f32::from_bits(b).exp().to_bits()));
    }

    /// Every one of the 2^32 inputs, on 2 threads (about a minute in
    /// release): `cargo test --release --lib expf_every_input -- --ignored`.
    #[test]
    #[ignore]
    fn expf_every_input() {
        let bad = expf_mismatches(&expf, 1 << 32, 1, 2);
        println!("expf: {bad} of 2^32 inputs differ from f32::exp");
        assert_eq!(bad, 0);
    }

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
