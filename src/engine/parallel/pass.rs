//! One chunk's pass of a cycle: input, subnodes, node update and learning
//! of its rows, and the one-by-one rows of a sleeping area.

use super::*;
use std::ops::Range;

impl ParallelEngine {
    /// One chunk of cycle `t`: input, node update and learning of its rows.
    ///
    /// # Safety
    /// Must run inside [`Engine::step`] after [`ParallelEngine::prepare`]
    /// of this cycle, and no other thread may work on the same rows of the
    /// same area at the same time.
    pub(super) unsafe fn run_chunk(&self, chunk: &Chunk, t: u64) {
        let a = chunk.area;
        let (r0, r1) = (chunk.rows.start, chunk.rows.end);
        let n = r1 - r0;
        let p = self.area_ptrs[a];
        let counters = self.counters.as_deref();
        let start = counters.map(|_| Instant::now());
        let mut lap = Lap::start(counters);
        let sleeping = self.net.areas[a].stable_difference.is_some();
        if self.area_fires[a] && sleeping {
            let awake = self.sleeping_rows(chunk, t);
            self.awake[a].fetch_add(awake, Ordering::Relaxed);
            lap.lap(|c| &c.area_update[a]);
        } else if self.area_fires[a] {
            // This chunk's rows of A and I: nobody else touches them.
            let exc = std::slice::from_raw_parts_mut(p.net_input.add(r0), n);
            let inh = std::slice::from_raw_parts_mut(p.inhibition.add(r0), n);
            exc.fill(0.0);
            inh.fill(0.0);
            let subs = &self.sub_ptrs[a];
            for (x, _) in subs {
                std::slice::from_raw_parts_mut(x.0.add(r0), n).fill(0.0);
            }
            // 1. Input, class by class in class order, into A_i, I_i or the
            // class' subnode.
            for &k in &self.classes_into[a] {
                let class = &self.net.classes[k];
                let acc = match (class.subnode, class.sign) {
                    (Some(m), _) => std::slice::from_raw_parts_mut(subs[m].0 .0.add(r0), n),
                    (None, Sign::Excitatory) => &mut *exc,
                    (None, Sign::Inhibitory) => &mut *inh,
                };
                match &self.narrow_cols[k] {
                    Some(c16) => self.class_sums(k, c16.as_ptr(), acc, r0, r1),
                    None => self.class_sums(k, class.csr.col_idx.as_ptr(), acc, r0, r1),
                }
                lap.lap(|c| &c.class_input[k]);
            }
            // Subnodes into the main node (section 10), then 2-6.
            if !subs.is_empty() {
                self.subnodes_into_main(a, &p, r0, r1);
            }
            update_nodes(&self.net, a, &p, r0, r1, t, self.kernel);
            lap.lap(|c| &c.area_update[a]);
        }
        // Learning of this chunk's rows: post = s*_i as it stands now.
        for &k in &self.learn_into[a] {
            if !self.learn_fires[k] {
                continue;
            }
            let Some(l) = self.learn_params[k].as_ref() else {
                continue;
            };
            let class = &self.net.classes[k];
            let pre: *const f32 = if class.delay > 0 {
                // Rows of the ring are not written during the pass.
                self.rings[class.from][class.delay as usize].as_ptr()
            } else if self.area_fires[class.from] {
                self.snapshot[class.from].as_ptr()
            } else {
                // Not updated this cycle: nobody writes these outputs now.
                self.area_ptrs[class.from].output
            };
            let post = std::slice::from_raw_parts(p.average.add(r0) as *const f32, n);
            let csr = &class.csr;
            let w = self.weight_ptrs[k].0;
            let nan = if sleeping {
                // A sleeping area wakes the nodes whose weights change.
                let cols = csr.col_idx.as_ptr();
                learn_rows_waking(l, &csr.row_ptr, cols, w, pre, post, r0, p.asleep)
            } else {
                match &self.narrow_cols[k] {
                    Some(c16) => self.class_learn(k, l, c16.as_ptr(), w, pre, post, r0),
                    None => self.class_learn(k, l, csr.col_idx.as_ptr(), w, pre, post, r0),
                }
            };
            if nan {
                self.nan_seen[k].store(true, Ordering::Relaxed);
            }
            lap.lap(|c| &c.class_learn[k]);
        }
        if let Some(c) = counters {
            c.busy.fetch_add(nanos(start, lap.last), Ordering::Relaxed);
        }
    }
}

/// [`ParallelEngine::learn_slices`] for one instruction set `K` and way of
/// fetching the presynaptic outputs, monomorphised for the copy's column
/// type; `(w, kept)` are the copy's weights and read-back scratch.
///
/// # Safety
/// As for [`ParallelEngine::learn_slices`].
#[cfg(target_arch = "x86_64")]
unsafe fn learn_by_layout<K: x86::SlicedKernels, const LOADS: bool>(
    l: &LearnParams,
    sl: &Sliced,
    (w, kept): (*mut f32, *mut f32),
    pre: *const f32,
    post: &[f32],
    r0: usize,
    slices: Range<usize>,
) -> bool {
    match &sl.cols {
        SlicedCols::Wide(_) => K::learn::<u32, LOADS>(l, sl.view(w, kept), pre, post, r0, slices),
        SlicedCols::Narrow(_) => K::learn::<u16, LOADS>(l, sl.view(w, kept), pre, post, r0, slices),
    }
}

/// [`ParallelEngine::sums_sliced`] for one instruction set `K` and way of
/// fetching `t_j`: the kernel monomorphised for the copy's column type
/// and for own or one shared weight.
///
/// # Safety
/// As for [`ParallelEngine::sums_sliced`]; `(w, kept)` are the copy's
/// weights and read-back scratch.
#[cfg(target_arch = "x86_64")]
unsafe fn sums_by_layout<K: x86::SlicedKernels, const LOADS: bool>(
    sl: &Sliced,
    (w, kept): (*mut f32, *mut f32),
    tj: *const f32,
    (slices, r0): (Range<usize>, usize),
    acc: *mut f32,
    scale: f32,
) {
    match (&sl.cols, sl.uniform.is_some()) {
        (SlicedCols::Wide(_), false) => {
            K::sums::<u32, false, LOADS>(sl.view(w, kept), tj, slices, r0, acc, scale)
        }
        (SlicedCols::Wide(_), true) => {
            K::sums::<u32, true, LOADS>(sl.view(w, kept), tj, slices, r0, acc, scale)
        }
        (SlicedCols::Narrow(_), false) => {
            K::sums::<u16, false, LOADS>(sl.view(w, kept), tj, slices, r0, acc, scale)
        }
        (SlicedCols::Narrow(_), true) => {
            K::sums::<u16, true, LOADS>(sl.view(w, kept), tj, slices, r0, acc, scale)
        }
    }
}

impl ParallelEngine {
    /// Adds class `k`'s `w_k S_k,i` for rows `r0..r1` into `acc` (row `r0`
    /// first), its columns `cols` (the network's or the engine's 16-bit
    /// copy): the vector kernel for whole groups of rows, the scalar
    /// loop for the rest.
    ///
    /// # Safety
    /// As for [`ParallelEngine::run_chunk`], for these rows; `cols` is the
    /// class' columns ([`COL_PAD`] entries longer for `u16`).
    unsafe fn class_sums<C: Col>(
        &self,
        k: usize,
        cols: *const C,
        acc: &mut [f32],
        r0: usize,
        r1: usize,
    ) {
        let class = &self.net.classes[k];
        let csr = &class.csr;
        // Only this chunk's links are read (and, for a learning class,
        // written after this read).
        let w = self.weight_ptrs[k].0 as *const f32;
        let tj = self.pre_t[self.class_pre[k]].as_ptr();
        let scale = class.scale;
        let rp = csr.row_ptr.as_ptr();
        // Rows the vector kernel leaves (fewer than a group) go on in the
        // scalar loop.
        let mut done = r0;
        #[cfg_attr(not(target_arch = "x86_64"), allow(unused_mut))]
        let mut sliced = false;
        #[cfg(target_arch = "x86_64")]
        if let (Some(sl), Kernel::Avx512 | Kernel::Avx2) = (&self.sliced[k], self.kernel.isa()) {
            // The copy's whole windows in these rows; the rows before and
            // after them in the scalar loop (none before for a learning
            // class, whose chunks begin on a window: the CSR weights of
            // the copy's rows may lag).
            sliced = true;
            let (head, end) = sl.whole_windows(r0, r1);
            let emit = |i: usize, s: f32| *acc.get_unchecked_mut(i - r0) += scale * s;
            row_sums::<false, C>(&csr.row_ptr, cols, w, tj, r0, head, emit);
            let slices = head / SLICE..end / SLICE;
            self.sums_sliced(k, sl, tj, (slices, r0), acc.as_mut_ptr(), scale);
            done = end;
        }
        if !sliced && self.finite[k] && self.gatherable[k] {
            let accp = acc.as_mut_ptr();
            done = match self.kernel.isa() {
                #[cfg(target_arch = "x86_64")]
                Kernel::Avx512 | Kernel::Avx2 if self.transpose[k] => {
                    x86::sums_transposed(rp, cols, w, tj, r0, r1, accp, scale)
                }
                #[cfg(target_arch = "x86_64")]
                Kernel::Avx512 => x86::sums_avx512(rp, cols, w, tj, r0, r1, accp, scale),
                #[cfg(target_arch = "x86_64")]
                Kernel::Avx2 => x86::sums_avx2(rp, cols, w, tj, r0, r1, accp, scale),
                _ => r0,
            };
        }
        let emit = |i: usize, s: f32| {
            let x = acc.get_unchecked_mut(i - r0);
            *x += scale * s;
        };
        if self.finite[k] {
            row_sums::<false, C>(&csr.row_ptr, cols, w, tj, done, r1, emit);
        } else {
            row_sums::<true, C>(&csr.row_ptr, cols, w, tj, done, r1, emit);
        }
    }

    /// The sliced input kernel for class `k`'s copy `sl` (its column type,
    /// uniform or own weights, AVX-512 or AVX2) over its `slices`, into
    /// `acc` from row `r0`.
    ///
    /// # Safety
    /// As for [`ParallelEngine::class_sums`]; `acc` from row `r0` holds
    /// every row of `slices`.
    #[cfg(target_arch = "x86_64")]
    unsafe fn sums_sliced(
        &self,
        k: usize,
        sl: &Sliced,
        tj: *const f32,
        at: (Range<usize>, usize),
        acc: *mut f32,
        scale: f32,
    ) {
        use x86::{Avx2, Avx512};
        let v = (self.sliced_w[k].0, self.sliced_kept[k].0);
        match (self.kernel.isa() == Kernel::Avx512, self.kernel.loads()) {
            (true, false) => sums_by_layout::<Avx512, false>(sl, v, tj, at, acc, scale),
            (true, true) => sums_by_layout::<Avx512, true>(sl, v, tj, at, acc, scale),
            (false, false) => sums_by_layout::<Avx2, false>(sl, v, tj, at, acc, scale),
            (false, true) => sums_by_layout::<Avx2, true>(sl, v, tj, at, acc, scale),
        }
    }

    /// Learning of class `k`'s rows `r0..r0 + post.len()` with columns
    /// `cols`: the whole windows in its sliced copy where it has one, the
    /// other rows in CSR; returns whether a weight became NaN.
    ///
    /// # Safety
    /// As for [`ParallelEngine::class_sums`]; `w` is the class' weights,
    /// `pre` its source's start-of-phase outputs.
    #[allow(clippy::too_many_arguments)]
    unsafe fn class_learn<C: Col>(
        &self,
        k: usize,
        l: &LearnParams,
        cols: *const C,
        w: *mut f32,
        pre: *const f32,
        post: &[f32],
        r0: usize,
    ) -> bool {
        let (done, nan) = self.learn_slices(k, l, pre, post, r0);
        let rest = &post[done - r0..];
        if rest.is_empty() {
            return nan;
        }
        let csr = &self.net.classes[k].csr;
        let rp = csr.row_ptr.as_ptr();
        nan | match self.kernel.isa() {
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx512 if self.gatherable[k] => {
                x86::learn_avx512(l, rp, cols, w, pre, rest, done)
            }
            #[cfg(target_arch = "x86_64")]
            Kernel::Avx2 if self.gatherable[k] => x86::learn_avx2(l, rp, cols, w, pre, rest, done),
            _ => learn_rows(l, &csr.row_ptr, cols, w, pre, rest, done),
        }
    }

    /// The part of [`ParallelEngine::class_learn`] in class `k`'s sliced
    /// copy: its whole windows from `r0` (the area's last rows, in no whole
    /// slice, are left to the CSR kernels). Returns the first row not done
    /// (`r0` without a copy) and whether a weight became NaN.
    ///
    /// # Safety
    /// As for [`ParallelEngine::class_learn`].
    unsafe fn learn_slices(
        &self,
        k: usize,
        l: &LearnParams,
        pre: *const f32,
        post: &[f32],
        r0: usize,
    ) -> (usize, bool) {
        #[cfg(target_arch = "x86_64")]
        if let (Some(sl), Kernel::Avx512 | Kernel::Avx2) = (&self.sliced[k], self.kernel.isa()) {
            // A learning class' chunks begin on windows, so none learns
            // in CSR a row whose weights are in the copy.
            let (head, end) = sl.whole_windows(r0, r0 + post.len());
            debug_assert!(head == r0 && sl.uniform.is_none());
            let slices = head / SLICE..end / SLICE;
            // The copy's weights and read-back scratch.
            let v = (self.sliced_w[k].0, self.sliced_kept[k].0);
            use x86::{Avx2, Avx512};
            let nan = match (self.kernel.isa() == Kernel::Avx512, self.kernel.loads()) {
                (true, false) => learn_by_layout::<Avx512, false>(l, sl, v, pre, post, r0, slices),
                (true, true) => learn_by_layout::<Avx512, true>(l, sl, v, pre, post, r0, slices),
                (false, false) => learn_by_layout::<Avx2, false>(l, sl, v, pre, post, r0, slices),
                (false, true) => learn_by_layout::<Avx2, true>(l, sl, v, pre, post, r0, slices),
            };
            return (end, nan);
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = (k, l, pre, post);
        (r0, false)
    }

    /// Section 10 for rows `r0..r1` of area `a`: `u_m,i = x_m,i + omega_m
    /// u_m,i`, added in subnode order to A_i or I_i, as
    /// [`equations::subnode_inputs`] does.
    ///
    /// # Safety
    /// As for [`ParallelEngine::run_chunk`], for these rows.
    pub(super) unsafe fn subnodes_into_main(&self, a: usize, p: &AreaPtrs, r0: usize, r1: usize) {
        for (sub, (x, u)) in self.net.areas[a].subnodes.iter().zip(&self.sub_ptrs[a]) {
            let target = match sub.target {
                crate::model::SubnodeTarget::NetInput => p.net_input,
                crate::model::SubnodeTarget::Inhibition => p.inhibition,
            };
            for i in r0..r1 {
                let um = *x.0.add(i) + sub.decay * *u.0.add(i);
                *u.0.add(i) = um;
                *target.add(i) += sub.gain * um;
            }
        }
    }

    /// The rows of a sleeping area (section 12), one by one in the
    /// reference's order: an asleep row whose inputs have not moved holds;
    /// the others get their input (scalar sums in CSR order), subnodes and
    /// node update, and the rule decides whether they sleep. Returns the
    /// rows computed.
    ///
    /// # Safety
    /// As for [`ParallelEngine::run_chunk`].
    pub(super) unsafe fn sleeping_rows(&self, chunk: &Chunk, t: u64) -> usize {
        let a = chunk.area;
        let p = self.area_ptrs[a];
        let area = &self.net.areas[a];
        let eps = area.stable_difference.unwrap_or(0.0);
        let subs = &self.sub_ptrs[a];
        let mut awake = 0;
        for i in chunk.rows.clone() {
            let s = *p.asleep.add(i);
            let wakes = s == 0
                || self.classes_into[a].iter().any(|&k| {
                    let c = &self.net.classes[k];
                    // No source node moved late enough: the same answer
                    // as looking at every link, without looking.
                    if !crate::engine::extras::input_moved(self.last_move[c.from], c.delay, s) {
                        return false;
                    }
                    let moved = &self.areas[c.from].moved;
                    c.csr.row(i).any(|l| {
                        crate::engine::extras::input_moved(
                            *moved.get_unchecked(*c.csr.col_idx.get_unchecked(l) as usize),
                            c.delay,
                            s,
                        )
                    })
                });
            if !wakes {
                continue;
            }
            awake += 1;
            let before = self.node_stages(a, &p, i);
            let r_before = *p.refractory.add(i);
            *p.net_input.add(i) = 0.0;
            *p.inhibition.add(i) = 0.0;
            for (x, _) in subs {
                *x.0.add(i) = 0.0;
            }
            for &k in &self.classes_into[a] {
                let class = &self.net.classes[k];
                let acc = match (class.subnode, class.sign) {
                    (Some(m), _) => subs[m].0 .0.add(i),
                    (None, Sign::Excitatory) => p.net_input.add(i),
                    (None, Sign::Inhibitory) => p.inhibition.add(i),
                };
                let w = self.weight_ptrs[k].0 as *const f32;
                let tj = self.pre_t[self.class_pre[k]].as_ptr();
                let cols = class.csr.col_idx.as_ptr();
                let scale = class.scale;
                let emit = |_: usize, s: f32| *acc += scale * s;
                if self.finite[k] {
                    row_sums::<false, u32>(&class.csr.row_ptr, cols, w, tj, i, i + 1, emit);
                } else {
                    row_sums::<true, u32>(&class.csr.row_ptr, cols, w, tj, i, i + 1, emit);
                }
            }
            if !subs.is_empty() {
                self.subnodes_into_main(a, &p, i, i + 1);
            }
            update_one_by_one(&self.net, a, &p, i, i + 1, t);
            let stable = area.neuron.noise.sd <= 0.0
                && r_before == *p.refractory.add(i)
                && crate::engine::extras::changed_less_than(
                    eps,
                    &before,
                    &self.node_stages(a, &p, i),
                );
            *p.asleep.add(i) = if stable { t + 1 } else { 0 };
        }
        awake
    }

    /// Node i's float stages and subnode states, in
    /// [`crate::engine::cpu::node_stages`]' order.
    ///
    /// # Safety
    /// As for [`ParallelEngine::run_chunk`], for row i.
    pub(super) unsafe fn node_stages(&self, a: usize, p: &AreaPtrs, i: usize) -> Vec<f32> {
        let mut v = vec![
            *p.net_input.add(i),
            *p.inhibition.add(i),
            *p.activation.add(i),
            *p.output.add(i),
            *p.depression.add(i),
            *p.average.add(i),
        ];
        v.extend(self.sub_ptrs[a].iter().map(|(_, u)| *u.0.add(i)));
        v
    }
}

/// [`learn_rows`] for a sleeping area: the same arithmetic, and a row whose
/// weights change wakes its node (section 12).
///
/// # Safety
/// As for [`learn_rows`]; `asleep` is the area's flags.
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn learn_rows_waking(
    l: &LearnParams,
    row_ptr: &[u32],
    cols: *const u32,
    w: *mut f32,
    pre: *const f32,
    post: &[f32],
    r0: usize,
    asleep: *mut u64,
) -> bool {
    let mut nan = false;
    for (i, &post_i) in (r0..).zip(post) {
        let (a, b) = (
            *row_ptr.get_unchecked(i) as usize,
            *row_ptr.get_unchecked(i + 1) as usize,
        );
        let mut changed = false;
        for idx in a..b {
            let o = *pre.add(*cols.add(idx) as usize);
            let c = *w.add(idx);
            let c2 = equations::learn_weight(l, c, post_i, o);
            nan |= c2.is_nan();
            changed |= c2.to_bits() != c.to_bits();
            *w.add(idx) = c2;
        }
        if changed {
            *asleep.add(i) = 0;
        }
    }
    nan
}
