// Shared by every kernel: the parameter structs (Rust twins in
// src/engine/gpu/params.rs), the dispatch index and the scalar functions of
// src/equations.rs, mirrored operation for operation.

struct AreaParams {
    node_offset: u32,
    rows: u32,
    first_node: u32,
    area_index: u32,
    total_nodes: u32,
    class_first: u32,
    class_count: u32,
    seed_lo: u32,
    seed_hi: u32,
    theta_inhibition: f32,
    eps_inhibition: f32,
    theta_output: f32,
    eps_output: f32,
    decay: f32,
    depression_growth: f32,
    depression_decay: f32,
    depression_threshold: f32,
    refractory_cycles: u32,
    refractory_gain: f32,
    average_damping: f32,
    noise_mean: f32,
    noise_sd: f32,
    _pad0: u32,
    _pad1: u32,
}

// One learning class' rule; `fused` (class table only): 1 if the class
// learns inside the area kernel (same schedule as its sink area).
struct LearnRule {
    rule: vec4<f32>,
    rate: f32,
    theta_post: f32,
    theta_pre: f32,
    fused: u32,
}

struct ClassEntry {
    source_node: u32,
    sign: u32,
    threshold: f32,
    scale: f32,
    learn: LearnRule,
}

struct LearnDispatch {
    sink_node: u32,
    source_node: u32,
    rows: u32,
    row_ptr_base: u32,
    learn: LearnRule,
}

struct CycleParams {
    cycle_lo: u32,
    cycle_hi: u32,
    _pad0: u32,
    _pad1: u32,
}

struct ScanParams {
    n: u32,
    slot: u32,
    start: u32,
    _pad0: u32,
}

// Threads per workgroup of every kernel (the Rust side dispatches
// ceil(n / WG) groups, folded into x and y when x would pass the limit).
const WG: u32 = 64u;

fn flat_index(wg: vec3<u32>, nwg: vec3<u32>, lid: u32) -> u32 {
    return (wg.y * nwg.x + wg.x) * WG + lid;
}

// Batched instances (src/engine/gpu/batch.rs): workgroup z is the
// instance, whose parameter record a kernel picks from its record array;
// the records carry the instance's node and class-table offsets, so the
// kernels' own index arithmetic is that of one instance. A batch of one is
// dispatched with z = 1: the single engine.
fn instance_of(wg: vec3<u32>) -> u32 {
    return wg.z;
}

// A chunk's weight buffer holds one copy of its `links` weights, shared by
// the instances, or one copy per instance (a batch that learns them):
// instance `inst`'s copy starts at inst * links.
fn instance_weight_base(inst: u32, weight_len: u32, links: u32) -> u32 {
    if (weight_len > links) {
        return inst * links;
    }
    return 0u;
}

// Where link l's weight lies for the running instance (`weight_base` is
// set by the kernel from instance_weight_base).
var<private> weight_base: u32;

fn weight_at(l: u32) -> u32 {
    return weight_base + l;
}

// sigma(x; theta, eps) = 1 / (1 + exp((theta - x) / eps)). The exponent is
// clamped to +-80 so no kernel ever forms an infinity (WGSL leaves inf/NaN
// results indeterminate); the CPU's value differs by less than 2e-35 there.
fn sigmoid(x: f32, theta: f32, eps: f32) -> f32 {
    return 1.0 / (1.0 + exp(clamp((theta - x) / eps, -80.0, 80.0)));
}

// One class' input to a node: c * (o - theta) if o > theta, else 0.
fn thresholded(c: f32, o: f32, theta: f32) -> f32 {
    if (o > theta) {
        return c * (o - theta);
    }
    return 0.0;
}

// The previous state of a node that one neural update reads, and what the
// update writes (equations::NodePrev / NodeNext).
struct NodePrev {
    activation: f32,
    depression: f32,
    average: f32,
    refractory: u32,
}

struct NodeNext {
    activation: f32,
    output: f32,
    depression: f32,
    average: f32,
    refractory: u32,
}

// Steps 2-6 of equations.md section 3 (equations::update_node).
fn update_node(p: AreaParams, prev: NodePrev, a: f32, inh: f32, noise: f32) -> NodeNext {
    // 2. Shunting gate: eps_I < 0, so more inhibition closes it.
    let gate = sigmoid(inh, p.theta_inhibition, p.eps_inhibition);
    // 3. Depression and the refractory counter (the thesis' counter form).
    var d = p.depression_growth * prev.activation + p.depression_decay * prev.depression;
    var r = prev.refractory;
    if (r == 0u && d > p.depression_threshold) {
        r = p.refractory_cycles;
    }
    var phi_d = 1.0;
    if (r > 0u) {
        r -= 1u;
        if (r == 0u) {
            d = 0.0;
        }
        phi_d = p.refractory_gain;
    }
    // 4. Activation with decay and noise, rectified.
    let s = max(a * gate * phi_d + p.decay * prev.activation + noise, 0.0);
    // 5. Output sigmoid. 6. Running average.
    let o = sigmoid(s, p.theta_output, p.eps_output);
    let lambda = p.average_damping;
    let avg = lambda * s + (1.0 - lambda) * prev.average;
    return NodeNext(s, o, d, avg, r);
}

// phi2(c) = (1 - x^2)^2 with x = 2c - 1.
fn phi2(c: f32) -> f32 {
    let x = 2.0 * c - 1.0;
    let y = 1.0 - x * x;
    return y * y;
}

// The rule selector R from [both_above, pre_above_post_below,
// pre_below_post_above, both_below].
fn rule_select(rule: vec4<f32>, pre_above: bool, post_above: bool) -> f32 {
    if (pre_above) {
        if (post_above) {
            return rule.x;
        }
        return rule.y;
    }
    if (post_above) {
        return rule.z;
    }
    return rule.w;
}

// One weight after learning: equations::learn_weight, same name, same
// argument order.
fn learn_weight(l: LearnRule, c: f32, post: f32, pre: f32) -> f32 {
    let r = rule_select(l.rule, pre > l.theta_pre, post > l.theta_post);
    let dc = l.rate * phi2(c) * abs(post - l.theta_post) * abs(pre - l.theta_pre) * r;
    return clamp(c + dc, 0.0, 1.0);
}

// The "lowbias32" finaliser, u32 arithmetic wraps as in Rust's wrapping_mul.
fn mix32(x0: u32) -> u32 {
    var x = x0;
    x ^= x >> 16u;
    x *= 0x7feb352du;
    x ^= x >> 15u;
    x *= 0x846ca68bu;
    x ^= x >> 16u;
    return x;
}

// noise_hash(seed, cycle, area, node, k) with the 64-bit seed and cycle
// split into low and high words.
fn noise_hash(seed_lo: u32, seed_hi: u32, cycle_lo: u32, cycle_hi: u32, area: u32, node: u32, k: u32) -> u32 {
    var h = mix32(seed_lo ^ 0x9e3779b9u);
    h = mix32(h ^ seed_hi);
    h = mix32(h ^ cycle_lo);
    h = mix32(h ^ cycle_hi);
    h = mix32(h ^ area);
    return mix32(h ^ (node * 2u + k));
}

// A uniform in (0, 1): 24 bits, offset by half a step.
fn hash_uniform(h: u32) -> f32 {
    return (f32(h >> 8u) + 0.5) * (1.0 / 16777216.0);
}

// Box-Muller on two hashed uniforms; 6.2831855 is f32 TAU.
fn standard_normal(seed_lo: u32, seed_hi: u32, cycle_lo: u32, cycle_hi: u32, area: u32, node: u32) -> f32 {
    let u1 = hash_uniform(noise_hash(seed_lo, seed_hi, cycle_lo, cycle_hi, area, node, 0u));
    let u2 = hash_uniform(noise_hash(seed_lo, seed_hi, cycle_lo, cycle_hi, area, node, 1u));
    return sqrt(-2.0 * log(u1)) * cos(6.2831855 * u2);
}
