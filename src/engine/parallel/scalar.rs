//! The portable loops: input sums, node updates and learning, each the
//! arithmetic of [`crate::equations`] operation for operation.

use super::*;

/// A column index as the engine holds it: the network's `u32`, or `u16`
/// for a class whose source area has at most 65536 nodes
/// ([`narrow_columns`]), 6 bytes a link instead of 8.
pub(super) trait Col: Copy + Send + Sync + 'static {
    /// Bytes of one index.
    const BYTES: usize;
    fn at(self) -> usize;
}

impl Col for u32 {
    const BYTES: usize = 4;
    #[inline(always)]
    fn at(self) -> usize {
        self as usize
    }
}

impl Col for u16 {
    const BYTES: usize = 2;
    #[inline(always)]
    fn at(self) -> usize {
        self as usize
    }
}

/// Zero entries after the last link of a `u16` column copy: the vector
/// kernels load 8 or 16 indices at a time (and gather 4 bytes per 2-byte
/// index), reading up to 15 entries past a row, so the last row's reads
/// stay inside the array.
pub(super) const COL_PAD: usize = 16;

/// Rows interleaved per group in [`row_sums`].
pub(super) const LANES: usize = 8;

/// One link's term: `c * t` (see the module notes) or, with `EXACT`, the
/// reference's branch, for classes holding non-finite weights.
#[inline(always)]
pub(super) fn term<const EXACT: bool>(c: f32, t: f32) -> f32 {
    if EXACT {
        // t > 0 exactly when o > theta (t is o - theta then, else 0).
        if t > 0.0 {
            c * t
        } else {
            0.0
        }
    } else {
        c * t
    }
}

/// `S_i = sum over the links of row i, in order, of c_ij t_j` for rows
/// `r0..r1`, calling `emit(i, S_i)` for each. Groups of [`LANES`] rows are
/// summed side by side, each row in its own order; a lane whose row is
/// shorter than the group's longest adds `+0.0` (reading its own last
/// link again), which leaves its sum unchanged, so no lane waits on a
/// branch.
///
/// # Safety
/// `row_ptr`, `cols`, `w` and `t` must be a consistent class (see
/// [`check_network`]) and its presynaptic buffer; the links of these rows
/// must not be written meanwhile.
#[inline(always)]
pub(super) unsafe fn row_sums<const EXACT: bool, C: Col>(
    row_ptr: &[u32],
    cols: *const C,
    w: *const f32,
    t: *const f32,
    r0: usize,
    r1: usize,
    mut emit: impl FnMut(usize, f32),
) {
    let link = |l: usize| -> f32 { term::<EXACT>(*w.add(l), *t.add((*cols.add(l)).at())) };
    let mut i = r0;
    while i + LANES <= r1 {
        let mut st = [0usize; LANES];
        let mut len = [0usize; LANES];
        for r in 0..LANES {
            st[r] = *row_ptr.get_unchecked(i + r) as usize;
            len[r] = *row_ptr.get_unchecked(i + r + 1) as usize - st[r];
        }
        let mx = len.iter().copied().max().unwrap_or(0);
        let mut s = [0.0f32; LANES];
        if mx > 0 {
            // Some row has links, so index 0 exists: empty rows read it.
            let mut last = [0usize; LANES];
            for r in 0..LANES {
                last[r] = if len[r] > 0 { st[r] + len[r] - 1 } else { 0 };
            }
            for j in 0..mx {
                for r in 0..LANES {
                    let v = link((st[r] + j).min(last[r]));
                    s[r] += if j < len[r] { v } else { 0.0 };
                }
            }
        }
        for (r, &sr) in s.iter().enumerate() {
            emit(i + r, sr);
        }
        i += LANES;
    }
    while i < r1 {
        let (a, b) = (
            *row_ptr.get_unchecked(i) as usize,
            *row_ptr.get_unchecked(i + 1) as usize,
        );
        let mut s = 0.0f32;
        for l in a..b {
            s += link(l);
        }
        emit(i, s);
        i += 1;
    }
}

/// Steps 2-6 for nodes `r0..r1` of area `a`, reading the inputs just summed:
/// blocks of [`NODE_LANES`] nodes through [`update_block`] (vectorised
/// where the kernel allows), the rest one by one with
/// [`equations::update_node`].
///
/// # Safety
/// `p` must point at area `a`'s stages and the rows must be this thread's.
#[inline]
pub(super) unsafe fn update_nodes(
    net: &Network,
    a: usize,
    p: &AreaPtrs,
    r0: usize,
    r1: usize,
    t: u64,
    kernel: Kernel,
) {
    let mut i = r0;
    #[cfg(target_arch = "x86_64")]
    match kernel.isa() {
        Kernel::Avx512 => i = update_blocks_avx512(net, a, p, r0, r1, t),
        Kernel::Avx2 => i = update_blocks_avx2(net, a, p, r0, r1, t),
        _ => {}
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = kernel;
    update_one_by_one(net, a, p, i, r1, t);
}

/// Noise of node `i` at cycle `t` (0 without noise), as the reference.
#[inline(always)]
pub(super) fn noise_of(net: &Network, a: usize, i: usize, t: u64) -> f32 {
    let np = &net.areas[a].neuron;
    if np.noise.sd > 0.0 {
        np.noise.mean + np.noise.sd * equations::standard_normal(net.seed, t, a as u32, i as u32)
    } else {
        0.0
    }
}

/// The reference's node update, node by node. Never inlined, so it is
/// compiled for the baseline target like the reference, not inside a
/// function with wider vector features (where `f32::max` might lower
/// differently for signed zeros).
///
/// # Safety
/// As for [`update_nodes`].
#[inline(never)]
pub(super) unsafe fn update_one_by_one(
    net: &Network,
    a: usize,
    p: &AreaPtrs,
    r0: usize,
    r1: usize,
    t: u64,
) {
    let np = &net.areas[a].neuron;
    for i in r0..r1 {
        let prev = NodePrev {
            activation: *p.activation.add(i),
            depression: *p.depression.add(i),
            average: *p.average.add(i),
            refractory: *p.refractory.add(i),
        };
        let noise = noise_of(net, a, i, t);
        let next =
            equations::update_node(np, prev, *p.net_input.add(i), *p.inhibition.add(i), noise);
        *p.activation.add(i) = next.activation;
        *p.output.add(i) = next.output;
        *p.depression.add(i) = next.depression;
        *p.average.add(i) = next.average;
        *p.refractory.add(i) = next.refractory;
    }
}

/// Nodes per block of [`update_block`]. A block's update is one long
/// chain of dependent steps (a division, an exponential, two divisions,
/// an exponential, a division); 64 lanes give the core four vectors'
/// worth of independent work in each step. Measured on the Zen 4 guest
/// (darwin3, node update thread time): 16 lanes 313 µs a cycle, 32 lanes
/// 224, 64 lanes 180, 128 no better than 64.
pub(super) const NODE_LANES: usize = 64;

/// [`equations::update_node_block_with`] for the [`NODE_LANES`] nodes from
/// `i`, `exp` its exponential (a vector twin of [`equations::expf`]):
/// loads their stages, updates them, stores them; a block the block update
/// declines (a `-0.0` to rectify) is redone node by node.
///
/// # Safety
/// As for [`update_nodes`], for nodes `i..i + NODE_LANES`.
#[inline(always)]
pub(super) unsafe fn update_block(
    net: &Network,
    a: usize,
    p: &AreaPtrs,
    i: usize,
    t: u64,
    exp: impl Fn(&mut [f32; NODE_LANES]),
) {
    const L: usize = NODE_LANES;
    let np = &net.areas[a].neuron;
    let ld = |q: *mut f32| -> [f32; L] { std::ptr::read_unaligned(q.add(i) as *const [f32; L]) };
    let mut noise = [0.0f32; L];
    if np.noise.sd > 0.0 {
        for (k, n) in noise.iter_mut().enumerate() {
            *n = noise_of(net, a, i + k, t);
        }
    }
    let block = equations::NodeBlock {
        net_input: ld(p.net_input),
        inhibition: ld(p.inhibition),
        noise,
        activation: ld(p.activation),
        depression: ld(p.depression),
        average: ld(p.average),
        refractory: std::ptr::read_unaligned(p.refractory.add(i) as *const [u32; L]),
    };
    let Some(next) = equations::update_node_block_with(np, &block, exp) else {
        update_one_by_one(net, a, p, i, i + L, t);
        return;
    };
    let st = |q: *mut f32, v: [f32; L]| std::ptr::write_unaligned(q.add(i) as *mut [f32; L], v);
    st(p.activation, next.activation);
    st(p.output, next.output);
    st(p.depression, next.depression);
    st(p.average, next.average);
    std::ptr::write_unaligned(p.refractory.add(i) as *mut [u32; L], next.refractory);
}

/// Learning of rows `r0..r0 + post.len()` of one class (`post` holds those
/// rows' s*): [`equations::learn_row`] once per row, then
/// [`equations::learn_link`] per link, which together are
/// [`equations::learn_weight`]. Returns whether a weight became NaN.
///
/// # Safety
/// `row_ptr`, `cols` and `w` must be a consistent class (see
/// [`check_network`]) and `pre` its source's start-of-phase outputs; no
/// other thread may touch the links of these rows meanwhile.
#[inline]
pub(super) unsafe fn learn_rows<C: Col>(
    l: &LearnParams,
    row_ptr: &[u32],
    cols: *const C,
    w: *mut f32,
    pre: *const f32,
    post: &[f32],
    r0: usize,
) -> bool {
    let mut nan = false;
    for (i, &post_i) in (r0..).zip(post) {
        let row = equations::learn_row(l, post_i);
        let (a, b) = (
            *row_ptr.get_unchecked(i) as usize,
            *row_ptr.get_unchecked(i + 1) as usize,
        );
        for idx in a..b {
            let o = *pre.add((*cols.add(idx)).at());
            let c2 = equations::learn_link(l, &row, *w.add(idx), o);
            nan |= c2.is_nan();
            *w.add(idx) = c2;
        }
    }
    nan
}
