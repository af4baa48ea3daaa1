// Learning (equations.md section 4) over the links of one learning class
// in one row chunk of its sink area, mirroring equations::learn_weight:
// post = s*_i (as the node update just left it), pre = o_j from the
// start-of-phase snapshot. One thread a sink row, looping over its links.

@group(0) @binding(0) var<storage, read> snapshot: array<f32>;
@group(0) @binding(1) var<storage, read> average: array<f32>;
@group(1) @binding(0) var<storage, read> row_ptr: array<u32>;
@group(1) @binding(1) var<storage, read> col_idx: array<u32>;
@group(1) @binding(2) var<storage, read_write> weights: array<f32>;
@group(2) @binding(0) var<storage, read> lp: LearnParams;

@compute @workgroup_size(64)
fn main(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = flat_index(wg, nwg, lid);
    if (i >= lp.rows) {
        return;
    }
    let post = average[lp.sink_node + i];
    let end = row_ptr[lp.row_ptr_base + i + 1u];
    for (var l = row_ptr[lp.row_ptr_base + i]; l < end; l += 1u) {
        let pre = snapshot[lp.source_node + col_idx[l]];
        let c = weights[l];
        let r = rule_select(lp.rule, pre > lp.theta_pre, post > lp.theta_post);
        let dc = lp.rate * phi2(c) * abs(post - lp.theta_post) * abs(pre - lp.theta_pre) * r;
        weights[l] = clamp(c + dc, 0.0, 1.0);
    }
}
