//! The sliced copy of a class' links that the vector input kernels read
//! (sliced ELLPACK): rows in slices of [`SLICE`], and inside a slice the
//! links column-major, link `j` of the slice's 16 rows side by side.
//! Inside each window of up to [`WINDOW`] consecutive rows the rows are
//! put in slices longest first, so that a slice's rows have nearly the
//! same number of links: a slice is as long as its longest row, and with
//! the rows in their own order the padding made 36 % (edelman) to 57 %
//! (darwin3) more entries than links; by length in windows of 128 rows,
//! 6 % and 10 %. Each slice says which rows its lanes hold
//! ([`Sliced::rows`]), and the kernels add a lane's sum into that row.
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
//! Learning classes are sliced only where every chunk begins on a window
//! boundary, so no chunk shares a slice with another.

use super::scalar::Col;
use crate::csr::Csr;
use crate::network::Network;

/// Rows per slice: the lanes of one AVX-512 register (two AVX2 halves).
pub(super) const SLICE: usize = 16;

/// The most rows a copy orders by length together. Where the engine's
/// chunks are a whole number of slices they end on window boundaries
/// ([`window`]), so a window's rows are one thread's; other chunks cut
/// windows, whose rows the kernels then leave to the scalar loop (and
/// such an engine gives learning classes no copy). A window's rows'
/// outputs lie within 512 bytes.
pub(super) const WINDOW: usize = 128;

/// The window of copies made for chunks of `chunk_rows` rows: the
/// largest power of two from [`SLICE`] to [`WINDOW`] that divides it
/// (`SLICE` where none does: such chunks cut slices, and the kernels
/// leave the rows of cut windows to the scalar loop).
pub(super) fn window(chunk_rows: usize) -> usize {
    let mut w = WINDOW;
    while w > SLICE && !chunk_rows.is_multiple_of(w) {
        w /= 2;
    }
    w
}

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
    /// Per lane of each slice (`SLICE * slices`) the row it holds: the
    /// rows of each window of [`Sliced::window`] rows, longest first.
    pub(super) rows: Vec<u32>,
    /// Per lane of each slice the number of links of its row.
    pub(super) lens: Vec<u32>,
    /// Rows per window (the last window may be shorter: it ends with the
    /// last whole slice).
    pub(super) window: usize,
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
    pub(super) rows: *const u32,
    pub(super) lens: *const u32,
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
    /// What [`Sliced::rows`] holds.
    rows: Vec<u32>,
    window: usize,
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
    /// source allows; rows ordered in windows of `window`), or `None`
    /// where padding would exceed [`MAX_PADDING`] or the class has no
    /// full slice.
    pub(super) fn of(csr: &Csr, narrow: bool, learns: bool, window: usize) -> Option<Layout> {
        let rows = slice_order(csr, window)?;
        Some(Layout {
            start: slice_starts(csr, &rows)?,
            rows,
            window,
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
        8 * self.start.len()
            + 8 * self.rows.len()
            + total * (self.column_bytes() + self.weight_bytes() + kept)
    }
}

impl Sliced {
    /// The copy of `csr`: see [`Layout::of`].
    pub(super) fn of(csr: &Csr, narrow: bool, learns: bool, window: usize) -> Option<Sliced> {
        let Layout {
            start,
            rows,
            window,
            narrow,
            uniform,
            learns,
        } = Layout::of(csr, narrow, learns, window)?;
        let total = *start.last()?;
        let mut cols = vec![0u32; total];
        let mut weights = vec![0.0f32; if uniform.is_some() { 0 } else { total }];
        let lens = rows
            .iter()
            .map(|&i| csr.row(i as usize).len() as u32)
            .collect();
        for (lane, a, b, first) in slice_rows(&start, &rows, &csr.row_ptr) {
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
            rows,
            lens,
            window,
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
            rows: self.rows.as_ptr(),
            lens: self.lens.as_ptr(),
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
        for (lane, a, b, first) in slice_rows(&self.start, &self.rows, &row_ptr) {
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
        let lanes = self.rows.capacity() + self.lens.capacity();
        let values = self.weights.capacity() + self.kept.capacity();
        self.start.capacity() * 8 + cols + (lanes + values) * 4
    }

    /// The rows of `r0..r1` in whole windows, as `head..end`: the
    /// sliced kernels take those, the scalar loop `r0..head` and
    /// `end..r1` (empty where the engine's chunks end on windows, but for
    /// the area's rows after its last whole slice). `head == end` where
    /// no window lies inside.
    pub(super) fn whole_windows(&self, r0: usize, r1: usize) -> (usize, usize) {
        let sliced = self.rows.len();
        let up = |r: usize| r.next_multiple_of(self.window).min(sliced);
        let down = |r: usize| {
            if r >= sliced {
                sliced
            } else {
                r / self.window * self.window
            }
        };
        let (head, end) = (up(r0), down(r1));
        if head < end {
            (head, end)
        } else {
            (r0, r0)
        }
    }
}

/// Per lane of each slice (`rows`, [`Sliced::rows`]): the lane in its
/// slice, its row's CSR link range and its slice's first entry.
fn slice_rows<'a>(
    start: &'a [usize],
    rows: &'a [u32],
    row_ptr: &'a [u32],
) -> impl Iterator<Item = (usize, usize, usize, usize)> + 'a {
    rows.iter().enumerate().map(move |(p, &i)| {
        let i = i as usize;
        let (a, b) = (row_ptr[i] as usize, row_ptr[i + 1] as usize);
        (p % SLICE, a, b, start[p / SLICE])
    })
}

/// The rows in whole slices of `csr` in the copy's order: window by
/// window of `window` rows (the last one ending with the last whole
/// slice), longest row first, rows of one length in their own order.
/// `None` where the class has no whole slice.
fn slice_order(csr: &Csr, window: usize) -> Option<Vec<u32>> {
    let sliced = csr.rows / SLICE * SLICE;
    if sliced == 0 {
        return None;
    }
    let mut rows: Vec<u32> = (0..u32::try_from(sliced).ok()?).collect();
    for w in rows.chunks_mut(window.max(SLICE)) {
        w.sort_by_key(|&i| std::cmp::Reverse(csr.row(i as usize).len()));
    }
    Some(rows)
}

/// The one weight every link of a class has (the same bits), if any.
fn uniform_weight(w: &[f32]) -> Option<f32> {
    let first = *w.first()?;
    w.iter()
        .all(|x| x.to_bits() == first.to_bits())
        .then_some(first)
}

/// Per slice of `csr` (its rows `rows`, [`slice_order`]) the index of its
/// first entry, and the total last (what [`Sliced::start`] holds); `None`
/// where the copy would hold more padding than [`MAX_PADDING`] allows.
fn slice_starts(csr: &Csr, rows: &[u32]) -> Option<Vec<usize>> {
    let mut start = Vec::with_capacity(rows.len() / SLICE + 1);
    let mut total = 0usize;
    for slice in rows.chunks(SLICE) {
        start.push(total);
        let longest = slice
            .iter()
            .map(|&i| csr.row(i as usize).len())
            .max()
            .unwrap_or(0);
        total += longest * SLICE;
    }
    start.push(total);
    (total as f64 <= MAX_PADDING * csr.nnz().max(1) as f64).then_some(start)
}

/// Whether class `k` may have a sliced copy: finite weights, rows summed
/// in groups, a target area that does not sleep (its rows wake one by one
/// from the CSR arrays) and, if it learns, chunks that begin on window
/// boundaries (`aligned`: chunks of a whole number of slices, which the
/// engine ends on windows, [`window`]), so that every slice is one
/// thread's.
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
            let l = Layout::of(&csr, true, false, WINDOW).unwrap();
            assert_eq!(l.column_bytes(), if narrow { 2 } else { 4 }, "{cols}");
            let sl = Sliced::of(&csr, true, false, WINDOW).unwrap();
            let last = match &sl.cols {
                SlicedCols::Narrow(c) => c[0] as usize,
                SlicedCols::Wide(c) => c[0] as usize,
            };
            assert_eq!(last, cols - 1, "{cols} sources keep their last column");
        }
        // Asked for 32 bits, 32 bits.
        let l = Layout::of(&to_last_source(100), false, false, WINDOW).unwrap();
        assert_eq!(l.column_bytes(), 4);
    }

    #[test]
    fn one_shared_weight_only_for_a_class_that_does_not_learn() {
        let mut csr = to_last_source(100);
        assert_eq!(
            Layout::of(&csr, true, false, WINDOW)
                .unwrap()
                .weight_bytes(),
            4
        );
        csr.weights.fill(0.3);
        assert_eq!(
            Layout::of(&csr, true, false, WINDOW)
                .unwrap()
                .weight_bytes(),
            0
        );
        assert_eq!(
            Layout::of(&csr, true, true, WINDOW).unwrap().weight_bytes(),
            4
        );
        // -0.0 and +0.0 are two values.
        csr.weights.fill(0.0);
        csr.weights[3] = -0.0;
        assert_eq!(
            Layout::of(&csr, true, false, WINDOW)
                .unwrap()
                .weight_bytes(),
            4
        );
    }

    /// 40 rows (two whole slices and 8 left over) of lengths that differ
    /// from row to row, each link with its own weight.
    fn uneven() -> Csr {
        let lens: Vec<u32> = (0..40).map(|i| (i * 7 % 11) as u32).collect();
        let mut row_ptr = vec![0u32];
        for l in &lens {
            row_ptr.push(row_ptr.last().unwrap() + l);
        }
        let nnz = *row_ptr.last().unwrap() as usize;
        Csr {
            rows: 40,
            cols: 50,
            row_ptr: Arc::from(row_ptr),
            col_idx: Arc::from((0..nnz as u32).map(|j| j % 50).collect::<Vec<_>>()),
            weights: (0..nnz).map(|j| j as f32 + 0.5).collect(),
        }
    }

    #[test]
    fn windows_take_their_rows_longest_first_and_pad_less() {
        let csr = uneven();
        let len = |i: u32| csr.row(i as usize).len();
        let own = Sliced::of(&csr, true, false, SLICE).unwrap();
        let sorted = Sliced::of(&csr, true, false, 32).unwrap();
        // Window 16 keeps each slice's rows; 32 orders the two slices'
        // rows together: every row of the whole slices once, by length.
        for sl in [&own, &sorted] {
            let mut rows = sl.rows.clone();
            rows.sort_unstable();
            assert_eq!(rows, (0..32).collect::<Vec<u32>>());
            for w in sl.rows.chunks(sl.window) {
                assert!(w.windows(2).all(|p| len(p[0]) >= len(p[1])), "{w:?}");
            }
            let lens: Vec<u32> = sl.rows.iter().map(|&i| len(i) as u32).collect();
            assert_eq!(sl.lens, lens);
        }
        assert!(own.rows[..16].iter().all(|&i| i < 16));
        let total = |sl: &Sliced| *sl.start.last().unwrap();
        assert!(
            total(&sorted) < total(&own),
            "{} vs {}",
            total(&sorted),
            total(&own)
        );
    }

    #[test]
    fn a_copy_writes_back_each_row_s_own_weights() {
        let csr = uneven();
        for window in [SLICE, 32, WINDOW] {
            let sl = Sliced::of(&csr, false, true, window).unwrap();
            let mut back = csr.clone();
            back.weights.fill(-1.0);
            sl.store_into(&mut back);
            // The 32 rows of whole slices come back; the last 8 have no copy.
            let sliced = csr.row_ptr[32] as usize;
            assert_eq!(
                back.weights[..sliced],
                csr.weights[..sliced],
                "window {window}"
            );
            assert!(back.weights[sliced..].iter().all(|&w| w == -1.0));
        }
    }

    #[test]
    fn whole_windows_are_those_inside_the_rows_asked() {
        let sl = Sliced::of(&uneven(), true, false, 32).unwrap();
        // One window, rows 0..32 (the last whole slice ends it).
        assert_eq!(sl.whole_windows(0, 40), (0, 32));
        assert_eq!(sl.whole_windows(0, 32), (0, 32));
        assert_eq!(sl.whole_windows(0, 31), (0, 0));
        assert_eq!(sl.whole_windows(1, 40), (1, 1));
        assert_eq!(sl.whole_windows(32, 40), (32, 32));
        assert_eq!(window(2048), WINDOW);
        assert_eq!(window(48), SLICE);
        assert_eq!(window(96), 32);
    }
}
