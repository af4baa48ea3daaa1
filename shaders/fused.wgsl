//! import links.wgsl area_state.wgsl weights_learn.wgsl
// Learning fused into the area kernel: the classes into this area whose
// learning runs on the area's own schedule learn row i right after its
// node update, while the row's links are still in cache (one pass over
// their weights a cycle instead of two).

fn fused_learning(i: u32, post: f32) {
    let words = slot_words(ap.rows);
    for (var j = 0u; j < ap.class_count; j += 1u) {
        let k = class_table[ap.class_first + j];
        if (k.learn.fused != 0u) {
            learn_row_links(row_links(j * words, ap.rows, i), k.source_node, post, k.learn);
        }
    }
}
