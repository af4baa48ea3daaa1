//! import common.wgsl links.wgsl area_state.wgsl weights_learn.wgsl extras.wgsl
// Learning of a network with subnodes, delays or sleeping nodes
// (equations.md sections 4, 11, 12): one thread a sink row of one row
// chunk, over every class into the area that learns in this cycle (its
// flag in the cycle record), in class order. A delayed class learns from
// the delayed presynaptic value it carries; a changed weight wakes the
// sink node of a sleeping area.

@compute @workgroup_size(64)
fn learn_class(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    ap = area_records[0];
    weight_base = 0u;
    let i = flat_index(wg, nwg, lid);
    if (i >= ap.rows) {
        return;
    }
    let g = ap.node_offset + i;
    let post = average[g];
    let words = slot_words(ap.rows);
    let flags = xtable[5];
    var changed = false;
    for (var j = 0u; j < ap.class_count; j += 1u) {
        if (xcycle[flags + ap.class_first + j] == 0u) {
            continue;
        }
        let k = class_table[ap.class_first + j];
        let kx = class_x(ap.class_first + j);
        var base = 0u;
        if (kx.delay != 0u) {
            base = ring_row_base(kx);
        }
        let r = row_links(j * words, ap.rows, i);
        let n = link_count(r);
        for (var m = 0u; m < n; m += 1u) {
            let l = link_at(r, m);
            let pre = pre_value(k, kx, base, col_idx[l]);
            let c = weights[weight_at(l)];
            let w = learn_weight(k.learn, c, post, pre);
            changed = changed || bitcast<u32>(w) != bitcast<u32>(c);
            weights[weight_at(l)] = w;
        }
    }
    if (changed && area_x(ap.area_index).sleeping != 0u) {
        xsleep[g] = 0u;
    }
}
