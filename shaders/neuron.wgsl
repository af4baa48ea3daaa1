// The node update of one neural area (equations.md 3.2-3.6), mirroring
// equations::update_node: gate, depression and refractory counter, decay,
// noise from the counter hash, rectification, output sigmoid, average.

@group(0) @binding(0) var<storage, read_write> sums: array<f32>;
@group(0) @binding(1) var<storage, read_write> activation: array<f32>;
@group(0) @binding(2) var<storage, read_write> output: array<f32>;
@group(0) @binding(3) var<storage, read_write> depression: array<f32>;
@group(0) @binding(4) var<storage, read_write> average: array<f32>;
@group(0) @binding(5) var<storage, read_write> refractory: array<u32>;
@group(1) @binding(0) var<uniform> ap: AreaParams;
@group(1) @binding(1) var<uniform> cyc: CycleParams;

@compute @workgroup_size(64)
fn main(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = flat_index(wg, nwg, lid);
    if (i >= ap.nodes) {
        return;
    }
    let g = ap.node_offset + i;
    // 1. The summed inputs (0 without a class of that sign).
    var a = 0.0;
    var inh = 0.0;
    if (ap.has_exc != 0u) {
        a = sums[g];
    } else {
        sums[g] = 0.0;
    }
    if (ap.has_inh != 0u) {
        inh = sums[ap.total_nodes + g];
    } else {
        sums[ap.total_nodes + g] = 0.0;
    }
    var noise = 0.0;
    if (ap.noise_sd > 0.0) {
        noise = ap.noise_mean + ap.noise_sd * standard_normal(ap.seed_lo, ap.seed_hi, cyc.cycle_lo, cyc.cycle_hi, ap.area_index, i);
    }
    let prev_s = activation[g];
    // 2. Shunting gate.
    let gate = sigmoid(inh, ap.theta_inhibition, ap.eps_inhibition);
    // 3. Depression and the refractory counter.
    var d = ap.depression_growth * prev_s + ap.depression_decay * depression[g];
    var r = refractory[g];
    if (r == 0u && d > ap.depression_threshold) {
        r = ap.refractory_cycles;
    }
    var phi_d = 1.0;
    if (r > 0u) {
        r -= 1u;
        if (r == 0u) {
            d = 0.0;
        }
        phi_d = ap.refractory_gain;
    }
    // 4. Activation with decay and noise, rectified.
    let s = max(a * gate * phi_d + ap.decay * prev_s + noise, 0.0);
    // 5. Output sigmoid. 6. Running average.
    let o = sigmoid(s, ap.theta_output, ap.eps_output);
    let lambda = ap.average_damping;
    activation[g] = s;
    output[g] = o;
    depression[g] = d;
    average[g] = lambda * s + (1.0 - lambda) * average[g];
    refractory[g] = r;
}
