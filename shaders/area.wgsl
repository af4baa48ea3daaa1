//! import common.wgsl links.wgsl area_state.wgsl {weights}
// One neural update of one row chunk of one area (equations.md section 3):
// the net input of every class into the area, in class order, then the
// node update, then (area_learning) the learning of the classes fused
// into this kernel. One thread a node.
//
// 1. S_k,i = sum_j c_ij (o_j - theta_k) [o_j > theta_k] over row i of
//    class k, in CSR order, from the start-of-phase snapshot;
//    A_i = sum_{k exc} w_k S_k,i, I_i = sum_{k inh} w_k S_k,i, summed from
//    0 in class order, as the CPU does.
// 2-6. update_node (common.wgsl).
//
// The chunk's links are packed class by class in the sliced layout
// (links.wgsl); `weights` and `fused_learning` come from the {weights}
// slot: weights_read.wgsl (kernel `area`) or fused.wgsl (`area_learning`).

@compute @workgroup_size(64)
fn update_area(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    ap = area_records[instance_of(wg)];
    weight_base = instance_weight_base(instance_of(wg), arrayLength(&weights), arrayLength(&col_idx));
    let i = flat_index(wg, nwg, lid);
    if (i >= ap.rows) {
        return;
    }
    let g = ap.node_offset + i;
    // 1. Input.
    var a = 0.0;
    var inh = 0.0;
    let words = slot_words(ap.rows);
    for (var j = 0u; j < ap.class_count; j += 1u) {
        let k = class_table[ap.class_first + j];
        let r = row_links(j * words, ap.rows, i);
        let n = link_count(r);
        var s = 0.0;
        for (var m = 0u; m < n; m += 1u) {
            let l = link_at(r, m);
            let o = snapshot[k.source_node + col_idx[l]];
            s += thresholded(weights[weight_at(l)], o, k.threshold);
        }
        if (k.sign == 0u) {
            a += k.scale * s;
        } else {
            inh += k.scale * s;
        }
    }
    // Noise from the counter hash of (seed, cycle, area, node).
    var noise = 0.0;
    if (ap.noise_sd > 0.0) {
        noise = ap.noise_mean + ap.noise_sd * standard_normal(ap.seed_lo, ap.seed_hi, cyc.cycle_lo, cyc.cycle_hi, ap.area_index, ap.first_node + i);
    }
    // 2-6.
    let prev = NodePrev(activation[g], depression[g], average[g], refractory[g]);
    let next = update_node(ap, prev, a, inh, noise);
    sums[g] = a;
    sums[ap.total_nodes + g] = inh;
    activation[g] = next.activation;
    output[g] = next.output;
    depression[g] = next.depression;
    average[g] = next.average;
    refractory[g] = next.refractory;
    fused_learning(i, next.average);
}
