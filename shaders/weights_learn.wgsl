//! import common.wgsl links.wgsl snapshot.wgsl
// Writable weights and the learning of one row (equations.md section 4):
// post = s*_i as the node update left it, pre = o_j from the
// start-of-phase snapshot (snapshot.wgsl).

@group(1) @binding(2) var<storage, read_write> weights: array<f32>;

fn learn_row_links(r: RowLinks, source_node: u32, post: f32, rule: LearnRule) {
    let n = link_count(r);
    for (var k = 0u; k < n; k += 1u) {
        let l = link_at(r, k);
        let pre = snapshot[source_node + col_idx[l]];
        weights[weight_at(l)] = learn_weight(rule, weights[weight_at(l)], post, pre);
    }
}
