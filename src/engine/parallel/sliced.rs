//! The sliced copy of a class' links that the vector input kernels read
//! (sliced ELLPACK): rows in slices of [`SLICE`], and inside a slice the
//! links column-major, link `j` of the slice's 16 rows side by side.
//!
//! Why: the CSR kernels put 16 rows in the lanes and gather each lane's
//! column and weight from its own row: three gathers per 16 links, which
//! on every machine measured cost more than the arithmetic
//! (docs/benchmarks.md, "Issue 18 on a Zen 4 guest: sliced links"). Laid
//! out by slice, the columns and weights of 16 rows' `j`-th links are one
//! contiguous load each, and only `t_j` is gathered. Each row is still summed from `+0.0` in CSR order,
//! one row per lane, so the sums are the reference's bit for bit.
//!
//! Classes with finite weights into an area that does not sleep get a
//! copy. Where the class does not learn, the copy is exact until the
//! weights or links are set from outside, and the engine builds it again
//! then ([`super::ParallelEngine`]'s `set_state` for classes whose weights
//! changed, `set_class_links`; `set_parameters` where a class starts
//! learning and its copy held one shared weight). Where it learns,
//! learning writes the copy (lane for lane the arithmetic of the CSR
//! kernels) and the copy holds the current weights of the rows in whole
//! slices; the network's CSR weights of those
//! rows lag until the engine writes them back ([`Sliced::store_into`])
//! before anything reads or replaces them. The rows after the last whole
//! slice have no copy: they are summed and learnt in CSR, as before.
//! Learning classes are sliced only where every chunk begins on a slice
//! boundary, so no chunk shares a slice with another.

use super::scalar::Col;
use crate::csr::Csr;
use crate::network::Network;

/// Rows per slice: the lanes of one AVX-512 register (two AVX2 halves).
pub(super) const SLICE: usize = 16;

/// A padded copy costs memory and stream bandwidth; a class whose rows
/// differ so much in length that the copy would be more than this many
/// times its links keeps the CSR kernels.
const MAX_PADDING: f64 = 4.0;

/// The copy's column indices: 16 bits where the source area has at most
/// 65536 nodes and the engine was asked for them (a link streams 2 bytes
/// of column instead of 4), else 32.
pub(super) enum SlicedCols {
    Wide(Vec<u32>),
    Narrow(Vec<u16>),
}

/// One class' links by slice. Padding entries have column 0 and weight
/// `0.0` and are masked off by the kernels. Column 0 must stay a valid
/// index: the `-loads` kernels read `t[0]` for a padding lane before
/// zeroing it.
pub(super) struct Sliced {
    /// Per slice the index of its first entry; `slices + 1` long. Entries
    /// of slice `s` are `start[s]..start[s + 1]`, `SLICE` per link step.
    pub(super) start: Vec<usize>,
    pub(super) cols: SlicedCols,
    /// Per entry its weight; empty where every weight of the class has the
    /// same bits (`uniform`): the kernels then multiply by that one value
    /// and stream no weights.
    pub(super) weights: Vec<f32>,
    pub(super) uniform: Option<f32>,
    /// A learning class' scratch, one value per entry: the `t_j` the input
    /// kernel gathered, which learning reads back where they equal its
    /// presynaptic outputs (threshold 0, no output below 0: see the
    /// engine's `prepare`) instead of gathering those again. Empty for a
    /// class that does not learn.
    pub(super) kept: Vec<f32>,
}

/// What a kernel reads of a [`Sliced`] copy: slice starts, columns and
/// either each entry's weight (`weights`) or one for all (`uniform`,
/// where `weights` is null). Made per cycle from the engine's own
/// pointers, so that learning kernels may write the weights.
#[derive(Clone, Copy)]
pub(super) struct SliceView<C> {
    pub(super) start: *const usize,
    pub(super) cols: *const C,
    pub(super) weights: *mut f32,
    pub(super) uniform: f32,
    /// [`Sliced::kept`] where this cycle's input kernel keeps its `t_j`
    /// for learning to read; null where it does not.
    pub(super) kept: *mut f32,
}

/// How a class' sliced copy is laid out: decided once here for building
/// it ([`Sliced::of`]), for counting its bytes without building it and for
/// the traffic model (`link_bytes_with`).
pub(super) struct Layout {
    /// What [`Sliced::start`] holds.
    start: Vec<usize>,
    /// 16-bit columns: asked for, and the source has at most 65536 nodes.
    narrow: bool,
    /// The one weight of a class that does not learn and whose weights all
    /// have the same bits (a cycle never writes them, so one value may
    /// stand for all).
    uniform: Option<f32>,
    /// The class learns: the copy gets its [`Sliced::kept`] scratch.
    learns: bool,
}

impl Layout {
    /// The layout of `csr`'s copy (16-bit columns if `narrow` and the
    /// source allows), or `None` where padding would exceed
    /// [`MAX_PADDING`] or the class has no full slice.
    pub(super) fn of(csr: &Csr, narrow: bool, learns: bool) -> Option<Layout> {
        Some(Layout {
            start: slice_starts(csr)?,
            narrow: narrow && csr.cols <= 1 << 16,
            uniform: if learns {
                None
            } else {
                uniform_weight(&csr.weights)
            },
            learns,
        })
    }

    /// Bytes of one column index.
    pub(super) fn column_bytes(&self) -> usize {
        if self.narrow {
            2
        } else {
            4
        }
    }

    /// Bytes of one entry's weight (0: one shared weight).
    pub(super) fn weight_bytes(&self) -> usize {
        if self.uniform.is_some() {
            0
        } else {
            4
        }
    }

    /// Bytes the copy holds.
    pub(super) fn bytes(&self) -> usize {
        let total = self.start[self.start.len() - 1];
        let kept = if self.learns { 4 } else { 0 };
        8 * self.start.len() + total * (self.column_bytes() + self.weight_bytes() + kept)
    }
}

impl Sliced {
    /// The copy of `csr`: see [`Layout::of`].
    pub(super) fn of(csr: &Csr, narrow: bool, learns: bool) -> Option<Sliced> {
        let Layout {
            start,
            narrow,
            uniform,
            learns,
        } = Layout::of(csr, narrow, learns)?;
        let total = *start.last()?;
        let mut cols = vec![0u32; total];
        let mut weights = vec![0.0f32; if uniform.is_some() { 0 } else { total }];
        for (i, a, b, first) in slice_rows(&start, &csr.row_ptr) {
            let lane = i % SLICE;
            for j in 0..b - a {
                let e = first + j * SLICE + lane;
                cols[e] = csr.col_idx[a + j];
                if let Some(w) = weights.get_mut(e) {
                    *w = csr.weights[a + j];
                }
            }
        }
        let cols = if narrow {
            SlicedCols::Narrow(cols.iter().map(|&j| j as u16).collect())
        } else {
            SlicedCols::Wide(cols)
        };
        Some(Sliced {
            start,
            cols,
            weights,
            uniform,
            kept: vec![0.0; if learns { total } else { 0 }],
        })
    }

    /// The kernels' view of the copy with columns of type `C` (which must
    /// be the copy's) and `weights` its weights (null where uniform): the
    /// engine's pointer, made in `prepare` from `&mut self`, which the
    /// learning kernels write through.
    pub(super) fn view<C: Col>(&self, weights: *mut f32, kept: *mut f32) -> SliceView<C> {
        let cols = match &self.cols {
            SlicedCols::Wide(c) => c.as_ptr() as *const C,
            SlicedCols::Narrow(c) => c.as_ptr() as *const C,
        };
        debug_assert_eq!(C::BYTES, self.column_bytes());
        SliceView {
            start: self.start.as_ptr(),
            cols,
            weights,
            uniform: self.uniform.unwrap_or(0.0),
            kept,
        }
    }

    /// The weights pointer [`Sliced::view`] wants: null where uniform.
    pub(super) fn weights_ptr(&mut self) -> *mut f32 {
        if self.uniform.is_some() {
            std::ptr::null_mut()
        } else {
            self.weights.as_mut_ptr()
        }
    }

    /// Bytes of one column index of the copy.
    pub(super) fn column_bytes(&self) -> usize {
        match self.cols {
            SlicedCols::Wide(_) => 4,
            SlicedCols::Narrow(_) => 2,
        }
    }

    /// Writes the copy's weights back into `csr` (the class it was made
    /// of), whose rows in whole slices a learning class' cycles left
    /// behind.
    pub(super) fn store_into(&self, csr: &mut Csr) {
        if self.uniform.is_some() {
            return;
        }
        let row_ptr = csr.row_ptr.clone();
        for (i, a, b, first) in slice_rows(&self.start, &row_ptr) {
            let lane = i % SLICE;
            for j in 0..b - a {
                csr.weights[a + j] = self.weights[first + j * SLICE + lane];
            }
        }
    }

    /// Bytes held (by capacity).
    pub(super) fn allocated_bytes(&self) -> usize {
        let cols = match &self.cols {
            SlicedCols::Wide(c) => c.capacity() * 4,
            SlicedCols::Narrow(c) => c.capacity() * 2,
        };
        self.start.capacity() * 8 + cols + (self.weights.capacity() + self.kept.capacity()) * 4
    }
}

/// Per row in a whole slice: the row, its CSR link range and its slice's
/// first entry.
fn slice_rows<'a>(
    start: &'a [usize],
    row_ptr: &'a [u32],
) -> impl Iterator<Item = (usize, usize, usize, usize)> + 'a {
    (0..(start.len() - 1) * SLICE).map(move |i| {
        let (a, b) = (row_ptr[i] as usize, row_ptr[i + 1] as usize);
        (i, a, b, start[i / SLICE])
    })
}

/// The one weight every link of a class has (the same bits), if any.
fn uniform_weight(w: &[f32]) -> Option<f32> {
    let first = *w.first()?;
    w.iter()
        .all(|x| x.to_bits() == first.to_bits())
        .then_some(first)
}

/// Per slice of `csr` the index of its first entry, and the total last
/// (what [`Sliced::start`] holds); `None` where the class would not get a
/// copy (no full slice, or more padding than [`MAX_PADDING`] allows).
fn slice_starts(csr: &Csr) -> Option<Vec<usize>> {
    let slices = csr.rows / SLICE;
    if slices == 0 {
        return None;
    }
    let len = |i: usize| (csr.row_ptr[i + 1] - csr.row_ptr[i]) as usize;
    let mut start = Vec::with_capacity(slices + 1);
    let mut total = 0usize;
    for s in 0..slices {
        start.push(total);
        let longest = (s * SLICE..(s + 1) * SLICE).map(len).max().unwrap_or(0);
        total += longest * SLICE;
    }
    start.push(total);
    (total as f64 <= MAX_PADDING * csr.nnz().max(1) as f64).then_some(start)
}

/// Whether class `k` may have a sliced copy: finite weights, rows summed
/// in groups, a target area that does not sleep (its rows wake one by one
/// from the CSR arrays) and, if it learns, chunks that begin on slice
/// boundaries (`aligned`), so that every slice is one thread's.
pub(super) fn sliceable(
    net: &Network,
    k: usize,
    finite: bool,
    gatherable: bool,
    aligned: bool,
) -> bool {
    let c = &net.classes[k];
    (c.learn.is_none() || aligned)
        && finite
        && gatherable
        && net.areas[c.to].stable_difference.is_none()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    /// 16 rows of one link each, to the last of `cols` sources.
    fn to_last_source(cols: usize) -> Csr {
        Csr {
            rows: SLICE,
            cols,
            row_ptr: Arc::from((0..=SLICE as u32).collect::<Vec<_>>()),
            col_idx: Arc::from(vec![cols as u32 - 1; SLICE]),
            weights: (0..SLICE).map(|i| i as f32).collect(),
        }
    }

    #[test]
    fn columns_are_16_bit_only_where_every_source_fits() {
        for (cols, narrow) in [(1 << 16, true), ((1 << 16) + 1, false)] {
            let csr = to_last_source(cols);
            let l = Layout::of(&csr, true, false).unwrap();
            assert_eq!(l.column_bytes(), if narrow { 2 } else { 4 }, "{cols}");
            let sl = Sliced::of(&csr, true, false).unwrap();
            let last = match &sl.cols {
                SlicedCols::Narrow(c) => c[0] as usize,
                SlicedCols::Wide(c) => c[0] as usize,
            };
            assert_eq!(last, cols - 1, "{cols} sources keep their last column");
        }
        // Asked for 32 bits, 32 bits.
        let l = Layout::of(&to_last_source(100), false, false).unwrap();
        assert_eq!(l.column_bytes(), 4);
    }

    #[test]
    fn one_shared_weight_only_for_a_class_that_does_not_learn() {
        let mut csr = to_last_source(100);
        assert_eq!(Layout::of(&csr, true, false).unwrap().weight_bytes(), 4);
        csr.weights.fill(0.3);
        assert_eq!(Layout::of(&csr, true, false).unwrap().weight_bytes(), 0);
        assert_eq!(Layout::of(&csr, true, true).unwrap().weight_bytes(), 4);
        // -0.0 and +0.0 are two values.
        csr.weights.fill(0.0);
        csr.weights[3] = -0.0;
        assert_eq!(Layout::of(&csr, true, false).unwrap().weight_bytes(), 4);
    }
}
