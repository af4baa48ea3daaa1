// Net input of one row chunk of one link class (equations.md 3.1):
// S_i = sum_j c_ij (o_j - theta) [o_j > theta] over the row, in CSR order,
// then A_i (or I_i) = w_k S_i for the first class of its sign into the
// area, A_i += w_k S_i for the later ones (class order). One thread a row.

@group(0) @binding(0) var<storage, read> snapshot: array<f32>;
@group(0) @binding(1) var<storage, read_write> sums: array<f32>;
@group(1) @binding(0) var<storage, read> row_ptr: array<u32>;
@group(1) @binding(1) var<storage, read> col_idx: array<u32>;
@group(1) @binding(2) var<storage, read> weights: array<f32>;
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
    let end = row_ptr[i + 1u];
    var s = 0.0;
    for (var l = row_ptr[i]; l < end; l += 1u) {
        let o = snapshot[cp.source_node + col_idx[l]];
        s += thresholded(weights[l], o, cp.threshold);
    }
    let t = cp.sum_index + i;
    if (cp.accumulate != 0u) {
        sums[t] = sums[t] + cp.scale * s;
    } else {
        sums[t] = cp.scale * s;
    }
}
