//! import common.wgsl links.wgsl area_state.wgsl {weights}
// Subnodes, transmission delays and sleeping nodes (equations.md sections
// 10-12) on the GPU: the bindings and helpers the extras kernels share
// (area_extras.wgsl, learn_extras.wgsl, watch.wgsl). The GPU twin of
// src/engine/extras.rs; the host side is src/engine/gpu/extras.rs, which
// writes the table laid out below.
//
// Groups 0-2 are the area kernel's (area_state.wgsl, links.wgsl and the
// {weights} slot: read-only or writable weights); group 3 is the extras'.

// The table (u32 words, floats as bits): a header of 8 words
// [N, areas, class base, subnode base, rho base, flag base, 0, 0], then
// per area 10 words (AreaX), per class-table entry 4 (ClassX), per
// subnode 4 (SubX).
@group(3) @binding(0) var<storage, read> xtable: array<u32>;
// This cycle's record (dynamic offset per cycle): per area the physical
// ring row of o^(t) (its head), then per class-table entry 1 if the class
// learns in this cycle.
@group(3) @binding(1) var<storage, read> xcycle: array<u32>;
// Floats: the rings (per delayed area ring_rows x nodes), the subnode
// states (per area sub_count x nodes), rho (N, by global node).
@group(3) @binding(2) var<storage, read_write> xfloat: array<f32>;
// Per global node: asleep (0 awake, else 1 + the cycle it was computed
// in) at [0, N), moved (0 never, else 1 + m_j) at [N, 2N).
@group(3) @binding(3) var<storage, read_write> xsleep: array<u32>;
// Per area the nodes computed in this cycle.
@group(3) @binding(4) var<storage, read_write> xawake: array<atomic<u32>>;

const NO_SUBNODE: u32 = 0xffffffffu;

struct AreaX {
    nodes: u32,
    node_offset: u32,
    sub_base: u32,
    sub_count: u32,
    sub_first: u32,
    sleeping: u32,
    eps: f32,
    watch_eps: f32,
    ring_base: u32,
    ring_rows: u32,
}

struct ClassX {
    subnode: u32,
    delay: u32,
    from_area: u32,
}

struct SubX {
    gain: f32,
    decay: f32,
    to_inhibition: u32,
}

fn area_x(a: u32) -> AreaX {
    let w = 8u + 10u * a;
    return AreaX(xtable[w], xtable[w + 1u], xtable[w + 2u], xtable[w + 3u], xtable[w + 4u],
        xtable[w + 5u], bitcast<f32>(xtable[w + 6u]), bitcast<f32>(xtable[w + 7u]),
        xtable[w + 8u], xtable[w + 9u]);
}

fn class_x(entry: u32) -> ClassX {
    let w = xtable[2] + 4u * entry;
    return ClassX(xtable[w], xtable[w + 1u], xtable[w + 2u]);
}

fn sub_x(s: u32) -> SubX {
    let w = xtable[3] + 4u * s;
    return SubX(bitcast<f32>(xtable[w]), bitcast<f32>(xtable[w + 1u]), xtable[w + 2u]);
}

fn total_nodes_x() -> u32 {
    return xtable[0];
}

// Where class kx's presynaptic value of source node `col` lies for a
// delayed class: its source's ring row d, o^(t-d) (section 11); the ring
// rotates by its head, not by copying rows.
fn ring_row_base(kx: ClassX) -> u32 {
    let src = area_x(kx.from_area);
    let row = (xcycle[kx.from_area] + kx.delay) % src.ring_rows;
    return src.ring_base + row * src.nodes;
}

// The presynaptic value class j (class-table entry `entry`) reads of
// source node `col` in this cycle: the snapshot for delay 0.
fn pre_value(k: ClassEntry, kx: ClassX, ring_base: u32, col: u32) -> f32 {
    if (kx.delay == 0u) {
        return snapshot[k.source_node + col];
    }
    return xfloat[ring_base + col];
}

// S_k,i of row r of one class, as area.wgsl sums it (CSR order), reading
// the delayed values of a delayed class.
fn row_sum(k: ClassEntry, kx: ClassX, r: RowLinks) -> f32 {
    let n = link_count(r);
    var s = 0.0;
    if (kx.delay == 0u) {
        for (var m = 0u; m < n; m += 1u) {
            let l = link_at(r, m);
            s += thresholded(weights[weight_at(l)], snapshot[k.source_node + col_idx[l]], k.threshold);
        }
        return s;
    }
    let base = ring_row_base(kx);
    for (var m = 0u; m < n; m += 1u) {
        let l = link_at(r, m);
        s += thresholded(weights[weight_at(l)], xfloat[base + col_idx[l]], k.threshold);
    }
    return s;
}

// extras::input_moved: m_j + d > s, with moved = 1 + m_j, asleep = 1 + s.
fn input_moved(moved: u32, d: u32, asleep: u32) -> bool {
    return moved != 0u && moved + d > asleep;
}
