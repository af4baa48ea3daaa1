// Learning over the non-zeros of one row chunk of one learning class
// (equations.md 4), mirroring equations::learn_weight. One thread a link;
// its row (for post = s*_i) is found by binary search in the row pointers.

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
    let l = flat_index(wg, nwg, lid);
    if (l >= cp.nnz) {
        return;
    }
    // The row i with row_ptr[i] <= l < row_ptr[i + 1].
    var lo = 0u;
    var hi = cp.rows;
    while (hi - lo > 1u) {
        let mid = (lo + hi) / 2u;
        if (row_ptr[mid] <= l) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let post = average[cp.sink_node + lo];
    let pre = snapshot[cp.source_node + col_idx[l]];
    let c = weights[l];
    let r = rule_select(cp.rule, pre > cp.theta_pre, post > cp.theta_post);
    let dc = cp.rate * phi2(c) * abs(post - cp.theta_post) * abs(pre - cp.theta_pre) * r;
    weights[l] = clamp(c + dc, 0.0, 1.0);
}
