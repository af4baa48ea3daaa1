//! The x86-64 kernels (AVX2, AVX-512F). Each does what the scalar loops
//! of `scalar.rs` do, lane for lane: the same products and sums in the
//! same order per row (input), the same expression per link (learning);
//! a lane with nothing to do is masked off, so it adds `+0.0` or stores
//! nothing. (The `LOADS` kernels read a padding lane's `t[0]` and then
//! zero the lane, as the masked gather leaves it.)

use super::*;
use crate::equations::{
    self, LearnParams, EXPF_ABSTOP_SPECIAL, EXPF_INVLN2_SCALED, EXPF_POLY, EXPF_SHIFT, EXPF_TABLE,
};
use std::arch::x86_64::*;
use std::ops::Range;

/// How far ahead of the group being summed the input kernels prefetch
/// columns and weights, in links. Measured on this project's 2-core
/// machine: 256 took 14-15% off edelman and sheet1024 (memory-bound)
/// and left darwin3 (cache-resident) unchanged.
pub(super) const PREFETCH_LINKS: usize = 256;

/// Prefetches columns and weights from link `*next` up to `to`, one
/// cache line (16 links) at a time, and moves `*next` on.
#[inline(always)]
pub(super) unsafe fn prefetch<C: Col>(cols: *const C, w: *const f32, next: &mut usize, to: usize) {
    while *next < to {
        _mm_prefetch::<_MM_HINT_T0>(w.add(*next) as *const i8);
        _mm_prefetch::<_MM_HINT_T0>(cols.add(*next) as *const i8);
        *next += 16;
    }
}

/// How far ahead the sliced kernels prefetch, in entries of the copy (32
/// link steps of 16 rows). Measured on the Zen 4 guest, edelman on one
/// thread, alternating binaries: none 5.1-5.6 ms a cycle, 256 entries
/// 4.8-5.2, 512 4.4-4.7, 1024 no better than 512.
const SLICED_PREFETCH: usize = 512;

/// Prefetches the columns and (unless `UNIFORM`) weights of a sliced
/// copy [`SLICED_PREFETCH`] entries after entry `at`: the hardware
/// prefetcher alone leaves the streams late. Past the copy's end the
/// address is not dereferenced (a prefetch never faults), hence
/// `wrapping_add`.
#[inline(always)]
unsafe fn prefetch_slices<C: Col, const UNIFORM: bool>(cp: *const C, wp: *const f32, at: usize) {
    if !UNIFORM {
        _mm_prefetch::<_MM_HINT_T0>(wp.wrapping_add(at + SLICED_PREFETCH) as *const i8);
    }
    _mm_prefetch::<_MM_HINT_T0>(cp.wrapping_add(at + SLICED_PREFETCH) as *const i8);
}

/// Input sums of rows `r0..` in groups of 16, `acc[i - r0] += scale *
/// S_i`; returns the first row not done (fewer than 16 left). Must equal
/// its scalar twin [`super::scalar::row_sums`] bit for bit (each row
/// summed from `+0.0` in CSR order, one row per lane).
///
/// # Safety
/// AVX-512F must be present; the class must be consistent and
/// gatherable (links and columns below 2^31); `acc` must hold
/// `r1 - r0` floats; `u16` columns must have [`COL_PAD`] entries after
/// the last link.
#[target_feature(enable = "avx512f")]
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn sums_avx512<C: Col>(
    rp: *const u32,
    cols: *const C,
    w: *const f32,
    t: *const f32,
    r0: usize,
    r1: usize,
    acc: *mut f32,
    scale: f32,
) -> usize {
    let one = _mm512_set1_epi32(1);
    let low16 = _mm512_set1_epi32(0xffff);
    let sc = _mm512_set1_ps(scale);
    let mut i = r0;
    let last = *rp.add(r1) as usize;
    let mut next = *rp.add(r0) as usize;
    while i + 16 <= r1 {
        let base = *rp.add(i) as usize;
        let ahead = (*rp.add(i + 16) as usize + PREFETCH_LINKS).min(last);
        prefetch(cols, w, &mut next, ahead);
        let b = _mm512_set1_epi32(base as i32);
        // Offsets relative to the group's first link: below 2^31.
        let st = _mm512_sub_epi32(_mm512_loadu_si512(rp.add(i) as *const _), b);
        let en = _mm512_sub_epi32(_mm512_loadu_si512(rp.add(i + 1) as *const _), b);
        let len = _mm512_sub_epi32(en, st);
        let longest = _mm512_reduce_max_epi32(len);
        let cp = cols.add(base) as *const i32;
        let wp = w.add(base);
        let mut s = _mm512_setzero_ps();
        let mut j = _mm512_setzero_si512();
        let mut l = st;
        for _ in 0..longest {
            let ok = _mm512_cmpgt_epi32_mask(len, j);
            let c = if C::BYTES == 4 {
                _mm512_mask_i32gather_epi32::<4>(_mm512_setzero_si512(), ok, l, cp)
            } else {
                // 2 bytes apart: a lane reads its index and the next one
                // (the padding holds the last's) and keeps the low half.
                let c2 = _mm512_mask_i32gather_epi32::<2>(_mm512_setzero_si512(), ok, l, cp);
                _mm512_and_si512(c2, low16)
            };
            let wv = _mm512_mask_i32gather_ps::<4>(_mm512_setzero_ps(), ok, l, wp);
            let tv = _mm512_mask_i32gather_ps::<4>(_mm512_setzero_ps(), ok, c, t);
            s = _mm512_add_ps(s, _mm512_mul_ps(wv, tv));
            j = _mm512_add_epi32(j, one);
            l = _mm512_add_epi32(l, one);
        }
        let ap = acc.add(i - r0);
        _mm512_storeu_ps(ap, _mm512_add_ps(_mm512_loadu_ps(ap), _mm512_mul_ps(sc, s)));
        i += 16;
    }
    i
}

/// An 8x8 transpose: afterwards `r[k]` lane `j` is what was `r[j]` lane
/// `k`.
#[inline(always)]
pub(super) unsafe fn transpose8(r: &mut [__m256; 8]) {
    let mut t = [_mm256_setzero_ps(); 8];
    for k in 0..4 {
        t[2 * k] = _mm256_unpacklo_ps(r[2 * k], r[2 * k + 1]);
        t[2 * k + 1] = _mm256_unpackhi_ps(r[2 * k], r[2 * k + 1]);
    }
    let mut u = [_mm256_setzero_ps(); 8];
    for g in 0..2 {
        let b = 4 * g;
        u[b] = _mm256_shuffle_ps::<0x44>(t[b], t[b + 2]);
        u[b + 1] = _mm256_shuffle_ps::<0xEE>(t[b], t[b + 2]);
        u[b + 2] = _mm256_shuffle_ps::<0x44>(t[b + 1], t[b + 3]);
        u[b + 3] = _mm256_shuffle_ps::<0xEE>(t[b + 1], t[b + 3]);
    }
    for k in 0..4 {
        r[k] = _mm256_permute2f128_ps::<0x20>(u[k], u[4 + k]);
        r[4 + k] = _mm256_permute2f128_ps::<0x31>(u[k], u[4 + k]);
    }
}

/// Input sums of rows `r0..` in groups of 8 (as [`sums_avx512`]), from
/// blocks of 8 links per row: each row's columns and weights are loaded
/// contiguously, `t_j` gathered, the products multiplied, and the 8x8
/// block transposed so that step `k` adds every row's `k`-th product of
/// the block: each row still adds its products in link order. Lanes
/// past a row's end load nothing and add `+0.0`.
///
/// # Safety
/// As for [`sums_avx512`], with AVX2.
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn sums_transposed<C: Col>(
    rp: *const u32,
    cols: *const C,
    w: *const f32,
    t: *const f32,
    r0: usize,
    r1: usize,
    acc: *mut f32,
    scale: f32,
) -> usize {
    let lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let sc = _mm256_set1_ps(scale);
    let zero = _mm256_setzero_ps();
    let last = *rp.add(r1) as usize;
    let mut next = *rp.add(r0) as usize;
    let mut i = r0;
    while i + 8 <= r1 {
        let ahead = (*rp.add(i + 8) as usize + PREFETCH_LINKS).min(last);
        prefetch(cols, w, &mut next, ahead);
        let mut st = [0usize; 8];
        let mut len = [0usize; 8];
        let mut longest = 0;
        for r in 0..8 {
            st[r] = *rp.add(i + r) as usize;
            len[r] = *rp.add(i + r + 1) as usize - st[r];
            longest = longest.max(len[r]);
        }
        let mut s = zero;
        let mut j0 = 0;
        while j0 < longest {
            let mut p = [zero; 8];
            for r in 0..8 {
                let rem = len[r].saturating_sub(j0).min(8) as i32;
                let m = _mm256_cmpgt_epi32(_mm256_set1_epi32(rem), lane);
                // A fully masked load touches no memory; the address
                // may lie past the row, so it is formed without `add`.
                let at = st[r] + j0;
                let ci = if C::BYTES == 4 {
                    _mm256_maskload_epi32(cols.wrapping_add(at) as *const i32, m)
                } else if rem > 0 {
                    // 8 indices widened (vpmovzxwd); those past the row
                    // (inside the padding at the end) are masked below.
                    _mm256_cvtepu16_epi32(_mm_loadu_si128(cols.add(at) as *const __m128i))
                } else {
                    _mm256_setzero_si256()
                };
                let wv = _mm256_maskload_ps(w.wrapping_add(at), m);
                let tv = _mm256_mask_i32gather_ps::<4>(zero, t, ci, _mm256_castsi256_ps(m));
                p[r] = _mm256_mul_ps(wv, tv);
            }
            transpose8(&mut p);
            for pk in p.iter().take((longest - j0).min(8)) {
                s = _mm256_add_ps(s, *pk);
            }
            j0 += 8;
        }
        let ap = acc.add(i - r0);
        _mm256_storeu_ps(ap, _mm256_add_ps(_mm256_loadu_ps(ap), _mm256_mul_ps(sc, s)));
        i += 8;
    }
    i
}

/// [`sums_avx512`] in groups of 8 with AVX2.
///
/// # Safety
/// As for [`sums_avx512`], with AVX2.
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
pub(super) unsafe fn sums_avx2<C: Col>(
    rp: *const u32,
    cols: *const C,
    w: *const f32,
    t: *const f32,
    r0: usize,
    r1: usize,
    acc: *mut f32,
    scale: f32,
) -> usize {
    let one = _mm256_set1_epi32(1);
    let sc = _mm256_set1_ps(scale);
    let mut i = r0;
    let last = *rp.add(r1) as usize;
    let mut next = *rp.add(r0) as usize;
    while i + 8 <= r1 {
        let base = *rp.add(i) as usize;
        let ahead = (*rp.add(i + 8) as usize + PREFETCH_LINKS).min(last);
        prefetch(cols, w, &mut next, ahead);
        let b = _mm256_set1_epi32(base as i32);
        let st = _mm256_sub_epi32(_mm256_loadu_si256(rp.add(i) as *const __m256i), b);
        let en = _mm256_sub_epi32(_mm256_loadu_si256(rp.add(i + 1) as *const __m256i), b);
        let len = _mm256_sub_epi32(en, st);
        let mut longest = 0;
        for r in 0..8 {
            longest = longest.max(*rp.add(i + r + 1) - *rp.add(i + r));
        }
        let cp = cols.add(base) as *const i32;
        let wp = w.add(base);
        let mut s = _mm256_setzero_ps();
        let mut j = _mm256_setzero_si256();
        let mut l = st;
        for _ in 0..longest {
            let ok = _mm256_cmpgt_epi32(len, j);
            let okf = _mm256_castsi256_ps(ok);
            let c = if C::BYTES == 4 {
                _mm256_mask_i32gather_epi32::<4>(_mm256_setzero_si256(), cp, l, ok)
            } else {
                let c2 = _mm256_mask_i32gather_epi32::<2>(_mm256_setzero_si256(), cp, l, ok);
                _mm256_and_si256(c2, _mm256_set1_epi32(0xffff))
            };
            let wv = _mm256_mask_i32gather_ps::<4>(_mm256_setzero_ps(), wp, l, okf);
            let tv = _mm256_mask_i32gather_ps::<4>(_mm256_setzero_ps(), t, c, okf);
            s = _mm256_add_ps(s, _mm256_mul_ps(wv, tv));
            j = _mm256_add_epi32(j, one);
            l = _mm256_add_epi32(l, one);
        }
        let ap = acc.add(i - r0);
        _mm256_storeu_ps(ap, _mm256_add_ps(_mm256_loadu_ps(ap), _mm256_mul_ps(sc, s)));
        i += 8;
    }
    i
}

/// Input sums of the class' sliced copy's `slices` ([`super::sliced`]):
/// `acc[i - r0] += scale * S_i` for each row `i` they hold, one row per
/// lane, link `j` of 16 rows one contiguous load of columns (and weights,
/// unless `UNIFORM`: one weight for all) and one gather of `t_j`; lanes
/// past their row's end are masked (add `+0.0`). Equals
/// [`super::scalar::row_sums`] bit for bit.
///
/// Where `v.kept` is not null the gathered `t_j` are stored there too,
/// entry for entry, for learning to read back. With `LOADS` the `t_j` are
/// fetched by 16 scalar loads ([`fetch16`]) instead of the gather
/// instruction: the same values, sooner where the gather is microcoded.
///
/// # Safety
/// AVX-512F must be present; `v` must view the sliced copy (columns `C`;
/// `v.kept` null or the copy's scratch), `t` its presynaptic buffer;
/// `acc` from row `r0` must hold every row of `slices`.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn sums_sliced_avx512<C: Col, const UNIFORM: bool, const LOADS: bool>(
    v: SliceView<C>,
    t: *const f32,
    slices: Range<usize>,
    r0: usize,
    acc: *mut f32,
    scale: f32,
) {
    let sc = _mm512_set1_ps(scale);
    let uniform = _mm512_set1_ps(v.uniform);
    let keep = !v.kept.is_null();
    for sl in slices {
        let e0 = *v.start.add(sl);
        let steps = (*v.start.add(sl + 1) - e0) / SLICE;
        let len = _mm512_loadu_si512(v.lens.add(sl * SLICE) as *const _);
        let cp = v.cols.add(e0);
        let wp = v.weights.add(if UNIFORM { 0 } else { e0 });
        let mut s = _mm512_setzero_ps();
        for j in 0..steps {
            let ok = _mm512_cmpgt_epi32_mask(len, _mm512_set1_epi32(j as i32));
            prefetch_slices::<C, UNIFORM>(cp, wp, j * SLICE);
            let wv = if UNIFORM {
                uniform
            } else {
                _mm512_maskz_loadu_ps(ok, wp.add(j * SLICE))
            };
            let tv = if LOADS {
                fetch16(ok, cp.add(j * SLICE), t)
            } else {
                _mm512_mask_i32gather_ps::<4>(_mm512_setzero_ps(), ok, load16(cp.add(j * SLICE)), t)
            };
            if keep {
                _mm512_storeu_ps(v.kept.add(e0 + j * SLICE), tv);
            }
            s = _mm512_add_ps(s, _mm512_mul_ps(wv, tv));
        }
        let mut out = [0.0f32; SLICE];
        _mm512_storeu_ps(out.as_mut_ptr(), _mm512_mul_ps(sc, s));
        add_to_rows(v.rows.add(sl * SLICE), &out, acc, r0);
    }
}

/// Adds each lane's `w S` (`out`) into its row's `acc` (`acc[0]` is row
/// `r0`'s): `acc + (scale s)` lane for lane, as the vector add would.
/// The rows of one slice differ, so the order of the adds is free.
#[inline(always)]
unsafe fn add_to_rows<const N: usize>(rows: *const u32, out: &[f32; N], acc: *mut f32, r0: usize) {
    for (lane, &x) in out.iter().enumerate() {
        *acc.add(*rows.add(lane) as usize - r0) += x;
    }
}

/// [`sums_sliced_avx512`] with AVX2: each slice as two halves of 8 lanes,
/// summed side by side (with `LOADS`, [`fetch8`]).
///
/// # Safety
/// As for [`sums_sliced_avx512`], with AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn sums_sliced_avx2<C: Col, const UNIFORM: bool, const LOADS: bool>(
    v: SliceView<C>,
    t: *const f32,
    slices: Range<usize>,
    r0: usize,
    acc: *mut f32,
    scale: f32,
) {
    let sc = _mm256_set1_ps(scale);
    let zero = _mm256_setzero_ps();
    let uniform = _mm256_set1_ps(v.uniform);
    let keep = !v.kept.is_null();
    for sl in slices {
        let e0 = *v.start.add(sl);
        let steps = (*v.start.add(sl + 1) - e0) / SLICE;
        let lanes = v.lens.add(sl * SLICE);
        let len = [0, 8].map(|h| _mm256_loadu_si256(lanes.add(h) as *const __m256i));
        let cp = v.cols.add(e0);
        let wp = v.weights.add(if UNIFORM { 0 } else { e0 });
        // The two halves' sums side by side: two chains of dependent
        // adds, each row's still in its own order (one chain left the
        // core waiting on the add's latency).
        let mut s = [zero; 2];
        for j in 0..steps {
            prefetch_slices::<C, UNIFORM>(cp, wp, j * SLICE);
            for (h, sh) in s.iter_mut().enumerate() {
                let at = j * SLICE + 8 * h;
                let ok = _mm256_cmpgt_epi32(len[h], _mm256_set1_epi32(j as i32));
                let wv = if UNIFORM {
                    uniform
                } else {
                    _mm256_maskload_ps(wp.add(at), ok)
                };
                let tv = if LOADS {
                    fetch8(ok, cp.add(at), t)
                } else {
                    let c = load8(cp.add(at));
                    _mm256_mask_i32gather_ps::<4>(zero, t, c, _mm256_castsi256_ps(ok))
                };
                if keep {
                    _mm256_storeu_ps(v.kept.add(e0 + at), tv);
                }
                *sh = _mm256_add_ps(*sh, _mm256_mul_ps(wv, tv));
            }
        }
        let mut out = [0.0f32; SLICE];
        _mm256_storeu_ps(out.as_mut_ptr(), _mm256_mul_ps(sc, s[0]));
        _mm256_storeu_ps(out.as_mut_ptr().add(8), _mm256_mul_ps(sc, s[1]));
        add_to_rows(v.rows.add(sl * SLICE), &out, acc, r0);
    }
}

/// The sliced kernels of one instruction set, for [`super::pass`]'s
/// dispatch over column types, weights and fetches.
pub(super) trait SlicedKernels {
    /// [`sums_sliced_avx512`] or [`sums_sliced_avx2`].
    ///
    /// # Safety
    /// As for the kernel, whose instruction set must be present.
    unsafe fn sums<C: Col, const UNIFORM: bool, const LOADS: bool>(
        v: SliceView<C>,
        t: *const f32,
        slices: Range<usize>,
        r0: usize,
        acc: *mut f32,
        scale: f32,
    );

    /// [`learn_sliced_avx512`] or [`learn_sliced_avx2`].
    ///
    /// # Safety
    /// As for the kernel, whose instruction set must be present.
    unsafe fn learn<C: Col, const LOADS: bool>(
        lp: &LearnParams,
        v: SliceView<C>,
        pre: *const f32,
        post: &[f32],
        r0: usize,
        slices: Range<usize>,
    ) -> bool;
}

/// AVX-512F.
pub(super) struct Avx512;
/// AVX2.
pub(super) struct Avx2;

/// `impl SlicedKernels for $isa` by its input and learning kernels.
macro_rules! sliced_kernels {
    ($isa:ident, $sums:ident, $learn:ident) => {
        impl SlicedKernels for $isa {
            unsafe fn sums<C: Col, const UNIFORM: bool, const LOADS: bool>(
                v: SliceView<C>,
                t: *const f32,
                slices: Range<usize>,
                r0: usize,
                acc: *mut f32,
                scale: f32,
            ) {
                $sums::<C, UNIFORM, LOADS>(v, t, slices, r0, acc, scale)
            }

            unsafe fn learn<C: Col, const LOADS: bool>(
                lp: &LearnParams,
                v: SliceView<C>,
                pre: *const f32,
                post: &[f32],
                r0: usize,
                slices: Range<usize>,
            ) -> bool {
                $learn::<C, LOADS>(lp, v, pre, post, r0, slices)
            }
        }
    };
}

sliced_kernels!(Avx512, sums_sliced_avx512, learn_sliced_avx512);
sliced_kernels!(Avx2, sums_sliced_avx2, learn_sliced_avx2);

/// `t[cp[r]]` for `r` in `0..N`, one scalar load each, into `out`. A
/// `u16` column is taken four at a time from one 64-bit load (shifts
/// instead of a load per index: the load ports are what this loop waits
/// on). Every index must be in `t` (a copy's padding has column 0).
///
/// `out` is inlined away: the compiler builds the vector from the loads
/// with inserts (checked with objdump: `vinsertps` from memory). Were it
/// stored and loaded back, store forwarding would fail and a thread take
/// a third longer (docs/benchmarks.md, session 10).
#[inline(always)]
unsafe fn fetch<C: Col, const N: usize>(cp: *const C, t: *const f32, out: &mut [f32; N]) {
    const { assert!(N.is_multiple_of(4)) };
    if C::BYTES == 2 {
        let words = cp as *const u64;
        for q in 0..N / 4 {
            let word = std::ptr::read_unaligned(words.add(q));
            for r in 0..4 {
                out[q * 4 + r] = *t.add(((word >> (16 * r)) & 0xffff) as usize);
            }
        }
    } else {
        for (r, o) in out.iter_mut().enumerate() {
            *o = *t.add((*cp.add(r)).at());
        }
    }
}

/// The masked gather of `t_j` done by scalar loads: lanes not in `ok`
/// are `+0.0`, as the gather leaves them (a padding lane reads `t[0]`,
/// which may be infinite, and must not reach the sum).
#[inline(always)]
unsafe fn fetch16<C: Col>(ok: __mmask16, cp: *const C, t: *const f32) -> __m512 {
    let mut buf = [0f32; 16];
    fetch(cp, t, &mut buf);
    _mm512_maskz_loadu_ps(ok, buf.as_ptr())
}

/// [`fetch16`] for 8 lanes with an AVX2 mask (all ones or zero per lane).
#[inline(always)]
unsafe fn fetch8<C: Col>(ok: __m256i, cp: *const C, t: *const f32) -> __m256 {
    let mut buf = [0f32; 8];
    fetch(cp, t, &mut buf);
    _mm256_and_ps(_mm256_loadu_ps(buf.as_ptr()), _mm256_castsi256_ps(ok))
}

/// 16 column indices from `p`, widened to 32 bits (`vpmovzxwd` for `u16`).
#[inline(always)]
unsafe fn load16<C: Col>(p: *const C) -> __m512i {
    if C::BYTES == 4 {
        _mm512_loadu_si512(p as *const _)
    } else {
        _mm512_cvtepu16_epi32(_mm256_loadu_si256(p as *const __m256i))
    }
}

/// The per-row factors of learning, [`crate::equations::learn_row`]:
/// `|post - theta_post|` and the rule values for a presynaptic value above
/// and below `theta_pre`.
#[inline(always)]
pub(super) fn row_factors(lp: &LearnParams, post: f32) -> (f32, f32, f32) {
    let row = crate::equations::learn_row(lp, post);
    (row.post_distance, row.rule_pre_above, row.rule_pre_below)
}

/// Learning of rows `r0..r0 + post.len()`, 16 links at a time straight
/// through the rows' links (a block may span several rows: its lanes
/// take their row's factors), so stores never hold up the next loads.
/// Per link [`learn_lanes_avx512`], lane for lane what
/// [`crate::equations::learn_link`] does (the scalar twin is
/// [`super::scalar::learn_rows`]). Returns whether a NaN was written.
///
/// # Safety
/// AVX-512F must be present; the class must be consistent and
/// gatherable; `pre` must hold the source's nodes; the links of these
/// rows must be this thread's.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn learn_avx512<C: Col>(
    lp: &LearnParams,
    rp: *const u32,
    cols: *const C,
    w: *mut f32,
    pre: *const f32,
    post: &[f32],
    r0: usize,
) -> bool {
    let r1 = r0 + post.len();
    let (mut l, end) = (*rp.add(r0) as usize, *rp.add(r1) as usize);
    let zero = _mm512_setzero_ps();
    let mut nan: __mmask16 = 0;
    let mut row = r0;
    while l < end {
        let n = (end - l).min(16);
        let m: __mmask16 = if n == 16 { 0xffff } else { (1u16 << n) - 1 };
        // The rows these lanes belong to: from the one holding link l.
        while *rp.add(row + 1) as usize <= l {
            row += 1;
        }
        let (mut pa, mut ra, mut rb) = (zero, zero, zero);
        let mut k = row;
        loop {
            let lo = (*rp.add(k) as usize).max(l) - l;
            let hi = (*rp.add(k + 1) as usize).min(l + n) - l;
            let mk = (((1u32 << hi) - 1) & !((1u32 << lo) - 1)) as __mmask16;
            let (p, a, b) = row_factors(lp, *post.get_unchecked(k - r0));
            pa = _mm512_mask_mov_ps(pa, mk, _mm512_set1_ps(p));
            ra = _mm512_mask_mov_ps(ra, mk, _mm512_set1_ps(a));
            rb = _mm512_mask_mov_ps(rb, mk, _mm512_set1_ps(b));
            if *rp.add(k + 1) as usize >= l + n {
                break;
            }
            k += 1;
        }
        row = k;
        let ci = if C::BYTES == 4 {
            _mm512_maskz_loadu_epi32(m, cols.add(l) as *const i32)
        } else {
            // 16 indices widened (vpmovzxwd); lanes past the class' end
            // read the padding and are masked off.
            _mm512_cvtepu16_epi32(_mm256_loadu_si256(cols.add(l) as *const __m256i))
        };
        let c = _mm512_maskz_loadu_ps(m, w.add(l));
        let o = _mm512_mask_i32gather_ps::<4>(zero, m, ci, pre);
        let c2 = learn_lanes_avx512(lp, c, o, pa, ra, rb);
        nan |= _mm512_mask_cmp_ps_mask::<_CMP_UNORD_Q>(m, c2, c2);
        if n == 16 {
            _mm512_storeu_ps(w.add(l), c2);
        } else {
            _mm512_mask_storeu_ps(w.add(l), m, c2);
        }
        l += 16;
    }
    nan != 0
}

/// [`learn_avx512`] 8 links at a time with AVX2.
///
/// # Safety
/// As for [`learn_avx512`], with AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn learn_avx2<C: Col>(
    lp: &LearnParams,
    rp: *const u32,
    cols: *const C,
    w: *mut f32,
    pre: *const f32,
    post: &[f32],
    r0: usize,
) -> bool {
    let r1 = r0 + post.len();
    let (mut l, end) = (*rp.add(r0) as usize, *rp.add(r1) as usize);
    let zero = _mm256_setzero_ps();
    let lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    let mut nan = 0;
    let mut row = r0;
    while l < end {
        let n = (end - l).min(8);
        let m = _mm256_cmpgt_epi32(_mm256_set1_epi32(n as i32), lane);
        let mf = _mm256_castsi256_ps(m);
        while *rp.add(row + 1) as usize <= l {
            row += 1;
        }
        let (mut pa, mut ra, mut rb) = (zero, zero, zero);
        let mut k = row;
        loop {
            let lo = (*rp.add(k) as usize).max(l) - l;
            let hi = (*rp.add(k + 1) as usize).min(l + n) - l;
            // lanes lo..hi: lane >= lo and lane < hi
            let mk = _mm256_castsi256_ps(_mm256_andnot_si256(
                _mm256_cmpgt_epi32(_mm256_set1_epi32(lo as i32), lane),
                _mm256_cmpgt_epi32(_mm256_set1_epi32(hi as i32), lane),
            ));
            let (p, a, b) = row_factors(lp, *post.get_unchecked(k - r0));
            pa = _mm256_blendv_ps(pa, _mm256_set1_ps(p), mk);
            ra = _mm256_blendv_ps(ra, _mm256_set1_ps(a), mk);
            rb = _mm256_blendv_ps(rb, _mm256_set1_ps(b), mk);
            if *rp.add(k + 1) as usize >= l + n {
                break;
            }
            k += 1;
        }
        row = k;
        let (ci, c) = if n == 8 {
            (load8(cols.add(l)), _mm256_loadu_ps(w.add(l)))
        } else if C::BYTES == 4 {
            (
                _mm256_maskload_epi32(cols.add(l) as *const i32, m),
                _mm256_maskload_ps(w.add(l), m),
            )
        } else {
            (load8(cols.add(l)), _mm256_maskload_ps(w.add(l), m))
        };
        let o = _mm256_mask_i32gather_ps::<4>(zero, pre, ci, mf);
        let c2 = learn_lanes_avx2(lp, c, o, pa, ra, rb);
        let bad = _mm256_and_ps(_mm256_cmp_ps::<_CMP_UNORD_Q>(c2, c2), mf);
        nan |= _mm256_movemask_ps(bad);
        if n == 8 {
            _mm256_storeu_ps(w.add(l), c2);
        } else {
            _mm256_maskstore_ps(w.add(l), m, c2);
        }
        l += 8;
    }
    nan != 0
}

/// Learning of the class' sliced copy's `slices` ([`super::sliced`]),
/// whose rows lie in `r0..r0 + post.len()`: one row per lane, link `j` of
/// 16 rows one contiguous load of columns and weights, one gather of the
/// presynaptic outputs (16 scalar loads with `LOADS`; or, where `v.kept`
/// is not null, one load of the values the input kernel kept) and one
/// masked store; per link
/// [`learn_lanes_avx512`], as [`learn_avx512`] (lanes past their row's
/// end are masked off). Returns whether a NaN was written.
///
/// # Safety
/// AVX-512F must be present; `v` must view the sliced copy (columns `C`,
/// weights of its own) of the class; `pre` must hold the source's nodes;
/// these slices must be this thread's.
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn learn_sliced_avx512<C: Col, const LOADS: bool>(
    lp: &LearnParams,
    v: SliceView<C>,
    pre: *const f32,
    post: &[f32],
    r0: usize,
    slices: Range<usize>,
) -> bool {
    let zero = _mm512_setzero_ps();
    let keep = !v.kept.is_null();
    let mut nan: __mmask16 = 0;
    for sl in slices {
        let e0 = *v.start.add(sl);
        let steps = (*v.start.add(sl + 1) - e0) / SLICE;
        let len = _mm512_loadu_si512(v.lens.add(sl * SLICE) as *const _);
        let [pa, ra, rb] = slice_factors(lp, v.rows.add(sl * SLICE), post, r0);
        let (pa, ra, rb) = (
            _mm512_loadu_ps(pa.as_ptr()),
            _mm512_loadu_ps(ra.as_ptr()),
            _mm512_loadu_ps(rb.as_ptr()),
        );
        let cp = v.cols.add(e0);
        let wp = v.weights.add(e0);
        for j in 0..steps {
            let ok = _mm512_cmpgt_epi32_mask(len, _mm512_set1_epi32(j as i32));
            let c = _mm512_maskz_loadu_ps(ok, wp.add(j * SLICE));
            let o = if keep {
                _mm512_maskz_loadu_ps(ok, v.kept.add(e0 + j * SLICE))
            } else if LOADS {
                fetch16(ok, cp.add(j * SLICE), pre)
            } else {
                _mm512_mask_i32gather_ps::<4>(zero, ok, load16(cp.add(j * SLICE)), pre)
            };
            let c2 = learn_lanes_avx512(lp, c, o, pa, ra, rb);
            nan |= _mm512_mask_cmp_ps_mask::<_CMP_UNORD_Q>(ok, c2, c2);
            _mm512_mask_storeu_ps(wp.add(j * SLICE), ok, c2);
        }
    }
    nan != 0
}

/// [`learn_sliced_avx512`] with AVX2: each slice as two halves of 8
/// lanes, per link what [`learn_avx2`] does; the new weights are stored
/// as whole vectors, padding lanes writing back their 0.0.
///
/// # Safety
/// As for [`learn_sliced_avx512`], with AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn learn_sliced_avx2<C: Col, const LOADS: bool>(
    lp: &LearnParams,
    v: SliceView<C>,
    pre: *const f32,
    post: &[f32],
    r0: usize,
    slices: Range<usize>,
) -> bool {
    let zero = _mm256_setzero_ps();
    let keep = !v.kept.is_null();
    let mut nan = 0;
    for sl in slices {
        let e0 = *v.start.add(sl);
        let steps = (*v.start.add(sl + 1) - e0) / SLICE;
        let factors = slice_factors(lp, v.rows.add(sl * SLICE), post, r0);
        for half in 0..2 {
            let len = _mm256_loadu_si256(v.lens.add(sl * SLICE + 8 * half) as *const __m256i);
            let [pa, ra, rb] = factors.map(|f| _mm256_loadu_ps(f.as_ptr().add(8 * half)));
            let cp = v.cols.add(e0 + 8 * half);
            let wp = v.weights.add(e0 + 8 * half);
            for j in 0..steps {
                let ok = _mm256_cmpgt_epi32(len, _mm256_set1_epi32(j as i32));
                let okf = _mm256_castsi256_ps(ok);
                let c = _mm256_maskload_ps(wp.add(j * SLICE), ok);
                let o = if keep {
                    _mm256_maskload_ps(v.kept.add(e0 + 8 * half + j * SLICE), ok)
                } else if LOADS {
                    fetch8(ok, cp.add(j * SLICE), pre)
                } else {
                    _mm256_mask_i32gather_ps::<4>(zero, pre, load8(cp.add(j * SLICE)), okf)
                };
                let c2 = learn_lanes_avx2(lp, c, o, pa, ra, rb);
                let bad = _mm256_and_ps(_mm256_cmp_ps::<_CMP_UNORD_Q>(c2, c2), okf);
                nan |= _mm256_movemask_ps(bad);
                // A padding entry (weight 0.0, loaded as 0.0 into `c`)
                // gets its 0.0 back: a whole store, where `vmaskmovps`
                // to memory is microcoded on AMD cores. The entries are
                // the copy's own and the slice this thread's.
                _mm256_storeu_ps(wp.add(j * SLICE), _mm256_blendv_ps(c, c2, okf));
            }
        }
    }
    nan != 0
}

/// [`row_factors`] of one slice's rows (`rows`, its 16 lanes; `post`
/// the chunk's s* from row `r0`), by factor: `|post - theta_post|`, the
/// rule above and below `theta_pre`.
#[inline(always)]
unsafe fn slice_factors(
    lp: &LearnParams,
    rows: *const u32,
    post: &[f32],
    r0: usize,
) -> [[f32; 16]; 3] {
    let mut f = [[0.0f32; 16]; 3];
    for lane in 0..SLICE {
        let p = post[*rows.add(lane) as usize - r0];
        let (a, b, c) = row_factors(lp, p);
        (f[0][lane], f[1][lane], f[2][lane]) = (a, b, c);
    }
    f
}

/// One vector of links' new weights, lane for lane what
/// [`crate::equations::learn_link`] does: `R = o > theta_pre ? rule(above)
/// : rule(below)`, `x = 2c - 1`, `phi2 = (1 - x x)^2`, `dc = rate phi2
/// |post - theta_post| |o - theta_pre| R` (left to right), `c' = min(1,
/// max(0, c + dc))` (NaN stays NaN, as with `clamp`); `pa`, `ra`, `rb`
/// each lane's row factors ([`row_factors`]). The one copy of this
/// arithmetic for AVX-512 (the CSR and sliced learning kernels).
///
/// # Safety
/// AVX-512F must be present.
#[inline]
#[target_feature(enable = "avx512f")]
unsafe fn learn_lanes_avx512(
    lp: &LearnParams,
    c: __m512,
    o: __m512,
    pa: __m512,
    ra: __m512,
    rb: __m512,
) -> __m512 {
    let (one, two) = (_mm512_set1_ps(1.0), _mm512_set1_ps(2.0));
    let tpre = _mm512_set1_ps(lp.theta_pre);
    let above = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(o, tpre);
    let r = _mm512_mask_blend_ps(above, rb, ra);
    let x = _mm512_sub_ps(_mm512_mul_ps(two, c), one);
    let y = _mm512_sub_ps(one, _mm512_mul_ps(x, x));
    let phi = _mm512_mul_ps(y, y);
    let d = _mm512_abs_ps(_mm512_sub_ps(o, tpre));
    let rate = _mm512_set1_ps(lp.rate);
    let dc = _mm512_mul_ps(
        _mm512_mul_ps(_mm512_mul_ps(_mm512_mul_ps(rate, phi), pa), d),
        r,
    );
    _mm512_min_ps(
        one,
        _mm512_max_ps(_mm512_setzero_ps(), _mm512_add_ps(c, dc)),
    )
}

/// [`learn_lanes_avx512`] for 8 lanes with AVX2: the one copy of the
/// learning arithmetic for AVX2.
///
/// # Safety
/// AVX2 must be present.
#[inline]
#[target_feature(enable = "avx2")]
unsafe fn learn_lanes_avx2(
    lp: &LearnParams,
    c: __m256,
    o: __m256,
    pa: __m256,
    ra: __m256,
    rb: __m256,
) -> __m256 {
    let (one, two) = (_mm256_set1_ps(1.0), _mm256_set1_ps(2.0));
    let tpre = _mm256_set1_ps(lp.theta_pre);
    let abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fff_ffff));
    let above = _mm256_cmp_ps::<_CMP_GT_OQ>(o, tpre);
    let r = _mm256_blendv_ps(rb, ra, above);
    let x = _mm256_sub_ps(_mm256_mul_ps(two, c), one);
    let y = _mm256_sub_ps(one, _mm256_mul_ps(x, x));
    let phi = _mm256_mul_ps(y, y);
    let d = _mm256_and_ps(_mm256_sub_ps(o, tpre), abs_mask);
    let rate = _mm256_set1_ps(lp.rate);
    let dc = _mm256_mul_ps(
        _mm256_mul_ps(_mm256_mul_ps(_mm256_mul_ps(rate, phi), pa), d),
        r,
    );
    _mm256_min_ps(
        one,
        _mm256_max_ps(_mm256_setzero_ps(), _mm256_add_ps(c, dc)),
    )
}

/// 8 column indices from `p`, widened to 32 bits (`vpmovzxwd` for `u16`).
///
/// # Safety
/// AVX2 must be present; 8 indices must be readable from `p` (for `u16`
/// the padding after the last link counts).
#[inline(always)]
unsafe fn load8<C: Col>(p: *const C) -> __m256i {
    if C::BYTES == 4 {
        _mm256_loadu_si256(p as *const __m256i)
    } else {
        _mm256_cvtepu16_epi32(_mm_loadu_si128(p as *const __m128i))
    }
}

/// [`update_block`] over whole blocks of `r0..r1` with AVX-512 (the
/// exponentials by [`expf_avx512`]); returns the first node not done.
///
/// # Safety
/// As for [`update_nodes`]; AVX-512F must be present.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
pub(super) unsafe fn update_blocks_avx512(
    net: &Network,
    a: usize,
    p: &AreaPtrs,
    r0: usize,
    r1: usize,
    t: u64,
) -> usize {
    let mut i = r0;
    while i + NODE_LANES <= r1 {
        update_block(net, a, p, i, t, |e| expf_avx512(e));
        i += NODE_LANES;
    }
    i
}

/// [`update_blocks_avx512`] with AVX2 and FMA (the exponentials by
/// [`expf_avx2`]).
///
/// # Safety
/// As for [`update_nodes`]; AVX2 and FMA must be present.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
pub(super) unsafe fn update_blocks_avx2(
    net: &Network,
    a: usize,
    p: &AreaPtrs,
    r0: usize,
    r1: usize,
    t: u64,
) -> usize {
    let mut i = r0;
    while i + NODE_LANES <= r1 {
        update_block(net, a, p, i, t, |e| expf_avx2(e));
        i += NODE_LANES;
    }
    i
}

/// The lanes of a block whose input takes [`equations::expf`]'s special
/// path (|x| >= 88, infinities, NaN) get it from there: the vector table
/// paths below are only the fast path.
#[inline(always)]
fn expf_specials(x: &[f32; NODE_LANES], e: &mut [f32; NODE_LANES]) {
    let special = x.iter().fold(false, |s, v| {
        s | ((v.to_bits() >> 20) & 0x7ff >= EXPF_ABSTOP_SPECIAL)
    });
    if special {
        for (v, y) in x.iter().zip(e.iter_mut()) {
            if (v.to_bits() >> 20) & 0x7ff >= EXPF_ABSTOP_SPECIAL {
                *y = equations::expf_special(*v);
            }
        }
    }
}

/// Each lane `x` replaced by [`equations::expf`]`(x)`, bit for bit: its
/// table path, operation for operation, 8 lanes of f64 at a time (the same
/// fused multiply-adds, the table lookup as two two-register permutes and
/// a blend), then its special cases lane by lane.
///
/// # Safety
/// AVX-512F must be present.
#[target_feature(enable = "avx512f")]
#[inline]
pub(super) unsafe fn expf_avx512(e: &mut [f32; NODE_LANES]) {
    let x = *e;
    let tab = EXPF_TABLE.as_ptr() as *const __m512i;
    let (t0, t1) = (_mm512_loadu_si512(tab), _mm512_loadu_si512(tab.add(1)));
    let (t2, t3) = (
        _mm512_loadu_si512(tab.add(2)),
        _mm512_loadu_si512(tab.add(3)),
    );
    let inv = _mm512_set1_pd(EXPF_INVLN2_SCALED);
    let shift = _mm512_set1_pd(EXPF_SHIFT);
    let c = EXPF_POLY.map(|v| _mm512_set1_pd(v));
    let one = _mm512_set1_pd(1.0);
    let half = |x8: __m256| -> __m256 {
        let xd = _mm512_cvtps_pd(x8);
        let kd = _mm512_fmadd_pd(inv, xd, shift);
        let ki = _mm512_castpd_si512(kd);
        let kd = _mm512_sub_pd(kd, shift);
        // inv xd - kd in one rounding: expf's fma(inv, xd, -kd).
        let r = _mm512_fmsub_pd(inv, xd, kd);
        // T[ki % 32]: entries 0-15 and 16-31 by the low 4 bits, bit 4
        // choosing between them.
        let lo = _mm512_permutex2var_epi64(t0, ki, t1);
        let hi = _mm512_permutex2var_epi64(t2, ki, t3);
        let upper = _mm512_test_epi64_mask(ki, _mm512_set1_epi64(16));
        let t = _mm512_mask_blend_epi64(upper, lo, hi);
        let s = _mm512_castsi512_pd(_mm512_add_epi64(t, _mm512_slli_epi64::<47>(ki)));
        let z = _mm512_fmadd_pd(c[0], r, c[1]);
        let r2 = _mm512_mul_pd(r, r);
        let y = _mm512_fmadd_pd(c[2], r, one);
        let y = _mm512_fmadd_pd(z, r2, y);
        _mm512_cvtpd_ps(_mm512_mul_pd(y, s))
    };
    for q in 0..NODE_LANES / 8 {
        let y = half(_mm256_loadu_ps(x.as_ptr().add(8 * q)));
        _mm256_storeu_ps(e.as_mut_ptr().add(8 * q), y);
    }
    expf_specials(&x, e);
}

/// [`expf_avx512`] with AVX2 and FMA: 4 lanes of f64 at a time, the table
/// lookup as a gather.
///
/// # Safety
/// AVX2 and FMA must be present.
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) unsafe fn expf_avx2(e: &mut [f32; NODE_LANES]) {
    let x = *e;
    let tab = EXPF_TABLE.as_ptr() as *const i64;
    let inv = _mm256_set1_pd(EXPF_INVLN2_SCALED);
    let shift = _mm256_set1_pd(EXPF_SHIFT);
    let c = EXPF_POLY.map(|v| _mm256_set1_pd(v));
    let one = _mm256_set1_pd(1.0);
    let low5 = _mm256_set1_epi64x(31);
    for q in 0..NODE_LANES / 4 {
        let xd = _mm256_cvtps_pd(_mm_loadu_ps(x.as_ptr().add(4 * q)));
        let kd = _mm256_fmadd_pd(inv, xd, shift);
        let ki = _mm256_castpd_si256(kd);
        let kd = _mm256_sub_pd(kd, shift);
        let r = _mm256_fmsub_pd(inv, xd, kd);
        let t = _mm256_i64gather_epi64::<8>(tab, _mm256_and_si256(ki, low5));
        let s = _mm256_castsi256_pd(_mm256_add_epi64(t, _mm256_slli_epi64::<47>(ki)));
        let z = _mm256_fmadd_pd(c[0], r, c[1]);
        let r2 = _mm256_mul_pd(r, r);
        let y = _mm256_fmadd_pd(c[2], r, one);
        let y = _mm256_fmadd_pd(z, r2, y);
        _mm_storeu_ps(
            e.as_mut_ptr().add(4 * q),
            _mm256_cvtpd_ps(_mm256_mul_pd(y, s)),
        );
    }
    expf_specials(&x, e);
}
