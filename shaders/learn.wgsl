// Learning over the non-zeros of one row chunk of one learning class
// (equations.md 4), mirroring equations::learn_weight. One thread a sink
// row (post = s*_i is the row's), looping over the row's links.

@group(0) @binding(0) var<storage, read> snapshot: array<f32>;
@group(0) @binding(1) var<storage, read> average: array<f32>;
@group(1) @binding(0) var<storage, read> row_ptr: array<u32>;
@group(1) @binding(1) var<storage, read> col_idx: array<u32>;
@group(1) @binding(2) var<storage, read_write> weights: array<f32>;
@group(2) @binding(0) var<uniform> cp: ChunkParams;

@compute @workgroup_size(64)
fn main(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = flat_index(wg, nwg, lid);
    if (i >= cp.rows) {
        return;
    }
    let post = average[cp.sink_node + i];
    let post_above = post > cp.theta_post;
    let post_mag = abs(post - cp.theta_post);
    let end = row_ptr[i + 1u];
    for (var l = row_ptr[i]; l < end; l += 1u) {
        let pre = snapshot[cp.source_node + col_idx[l]];
        let c = weights[l];
        let r = rule_select(cp.rule, pre > cp.theta_pre, post_above);
        let dc = cp.rate * phi2(c) * post_mag * abs(pre - cp.theta_pre) * r;
        weights[l] = clamp(c + dc, 0.0, 1.0);
    }
}
