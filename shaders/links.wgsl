//! import common.wgsl
// A chunk's links in the sliced layout (src/engine/gpu/sliced.rs): for
// class slot j of a chunk of `rows` rows, row_ptr[j * slot_words(rows) ..]
// holds rows + 1 tail pointers then slices + 1 slice starts, absolute in
// col_idx / weights. The first m_s links of every row of slice s are
// interleaved (link k of lane r at start_s + k * rows_s + r, so a
// workgroup's threads read neighbouring words); longer rows go on in
// their tail. Links are visited in CSR order.

@group(1) @binding(0) var<storage, read> row_ptr: array<u32>;
@group(1) @binding(1) var<storage, read> col_idx: array<u32>;

// Rows per slice (sliced::SLICE): one workgroup.
const SLICE: u32 = WG;

struct RowLinks {
    // Position of link 0, links in the dense block and their stride.
    dense: u32,
    dense_count: u32,
    stride: u32,
    // The tail, [tail, tail_end).
    tail: u32,
    tail_end: u32,
}

fn slot_words(rows: u32) -> u32 {
    return rows + 1u + (rows + SLICE - 1u) / SLICE + 1u;
}

// Row i of the class slot whose pointers start at `base`.
fn row_links(base: u32, rows: u32, i: u32) -> RowLinks {
    let s = i / SLICE;
    let slice_rows = min(SLICE, rows - s * SLICE);
    let at = base + rows + 1u + s;
    let start = row_ptr[at];
    let count = (row_ptr[at + 1u] - start) / slice_rows;
    return RowLinks(start + i % SLICE, count, slice_rows, row_ptr[base + i], row_ptr[base + i + 1u]);
}

fn link_count(r: RowLinks) -> u32 {
    return r.dense_count + (r.tail_end - r.tail);
}

// Where link k (CSR order) of the row lies.
fn link_at(r: RowLinks, k: u32) -> u32 {
    if (k < r.dense_count) {
        return r.dense + k * r.stride;
    }
    return r.tail + (k - r.dense_count);
}
