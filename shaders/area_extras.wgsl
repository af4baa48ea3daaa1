//! import common.wgsl links.wgsl area_state.wgsl extras.wgsl
// The area kernel of a network with subnodes, delays or sleeping nodes
// (equations.md sections 10-12; area.wgsl is the one without): one thread
// a node of one row chunk.
//
// An asleep node stays asleep (writes nothing, is not counted) unless a
// link into it has a source node that moved late enough to reach it.
// Otherwise: A_i and I_i from the classes naming no subnode (class order),
// then per subnode (area order) x_m from its classes (class order, from
// +0.0), u_m = x_m + omega_m u_m(prev), added as g_m u_m to A_i or I_i;
// then update_node, and the sleeping rule decides again. Learning is never
// fused here (learn_extras.wgsl).

// Whether asleep node i (asleep = 1 + s) must be computed: a link of a
// class into it whose source moved at m_j with m_j + d > s.
fn woken(i: u32, asleep: u32, words: u32) -> bool {
    let n_total = total_nodes_x();
    for (var j = 0u; j < ap.class_count; j += 1u) {
        let k = class_table[ap.class_first + j];
        let kx = class_x(ap.class_first + j);
        let r = row_links(j * words, ap.rows, i);
        let n = link_count(r);
        for (var m = 0u; m < n; m += 1u) {
            let l = link_at(r, m);
            if (input_moved(xsleep[n_total + k.source_node + col_idx[l]], kx.delay, asleep)) {
                return true;
            }
        }
    }
    return false;
}

@compute @workgroup_size(64)
fn update_area(
    @builtin(workgroup_id) wg: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    // A single instance: batches with extras are refused on the host.
    ap = area_records[0];
    weight_base = 0u;
    let i = flat_index(wg, nwg, lid);
    if (i >= ap.rows) {
        return;
    }
    let g = ap.node_offset + i;
    let ax = area_x(ap.area_index);
    let words = slot_words(ap.rows);
    if (ax.sleeping != 0u && xsleep[g] != 0u && !woken(i, xsleep[g], words)) {
        return;
    }
    atomicAdd(&xawake[ap.area_index], 1u);
    let eps = ax.eps;
    var stable = true;
    // 1. The main node's input.
    var a = 0.0;
    var inh = 0.0;
    for (var j = 0u; j < ap.class_count; j += 1u) {
        let kx = class_x(ap.class_first + j);
        if (kx.subnode != NO_SUBNODE) {
            continue;
        }
        let k = class_table[ap.class_first + j];
        let s = row_sum(k, kx, row_links(j * words, ap.rows, i));
        if (k.sign == 0u) {
            a += k.scale * s;
        } else {
            inh += k.scale * s;
        }
    }
    // Subnodes, in the area's order (equations::subnode_inputs).
    let node = ap.first_node + i;
    for (var m = 0u; m < ax.sub_count; m += 1u) {
        var x = 0.0;
        for (var j = 0u; j < ap.class_count; j += 1u) {
            let kx = class_x(ap.class_first + j);
            if (kx.subnode != m) {
                continue;
            }
            let k = class_table[ap.class_first + j];
            x += k.scale * row_sum(k, kx, row_links(j * words, ap.rows, i));
        }
        let sub = sub_x(ax.sub_first + m);
        let at = ax.sub_base + m * ax.nodes + node;
        let before = xfloat[at];
        let u = x + sub.decay * before;
        xfloat[at] = u;
        stable = stable && abs(u - before) < eps;
        if (sub.to_inhibition == 0u) {
            a += sub.gain * u;
        } else {
            inh += sub.gain * u;
        }
    }
    var noise = 0.0;
    if (ap.noise_sd > 0.0) {
        noise = ap.noise_mean + ap.noise_sd * standard_normal(ap.seed_lo, ap.seed_hi, cyc.cycle_lo, cyc.cycle_hi, ap.area_index, node);
    }
    // 2-6.
    let prev = NodePrev(activation[g], depression[g], average[g], refractory[g]);
    let old_a = sums[g];
    let old_i = sums[ap.total_nodes + g];
    let old_o = output[g];
    let next = update_node(ap, prev, a, inh, noise);
    sums[g] = a;
    sums[ap.total_nodes + g] = inh;
    activation[g] = next.activation;
    output[g] = next.output;
    depression[g] = next.depression;
    average[g] = next.average;
    refractory[g] = next.refractory;
    if (ax.sleeping != 0u) {
        // The sleeping rule (section 12), in the CPU's stage order.
        stable = stable && ap.noise_sd <= 0.0 && prev.refractory == next.refractory
            && abs(a - old_a) < eps && abs(inh - old_i) < eps
            && abs(next.activation - prev.activation) < eps && abs(next.output - old_o) < eps
            && abs(next.depression - prev.depression) < eps && abs(next.average - prev.average) < eps;
        if (stable) {
            xsleep[g] = cyc.cycle_lo + 1u;
        } else {
            xsleep[g] = 0u;
        }
    }
}
