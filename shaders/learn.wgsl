//! import common.wgsl links.wgsl snapshot.wgsl weights_learn.wgsl
// Learning (equations.md section 4) of one learning class in one row
// chunk of its sink area, for classes whose learning is not fused into the
// area kernel (its schedule differs from the area's, or the sink is an
// input area): one thread a sink row, learn_row_links (weights_learn.wgsl) over
// its links.

@group(0) @binding(1) var<storage, read> average: array<f32>;
@group(2) @binding(0) var<storage, read> learn_records: array<LearnDispatch>;
// The running instance's record (batches: one per instance).
var<private> lp: LearnDispatch;

@compute @workgroup_size(64)
fn learn_class(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    lp = learn_records[instance_of(wg)];
    weight_base = instance_weight_base(instance_of(wg), arrayLength(&weights), arrayLength(&col_idx));
    let i = flat_index(wg, nwg, lid);
    if (i >= lp.rows) {
        return;
    }
    let post = average[lp.sink_node + i];
    learn_row_links(row_links(lp.row_ptr_base, lp.rows, i), lp.source_node, post, lp.learn);
}
