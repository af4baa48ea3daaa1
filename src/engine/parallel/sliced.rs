//! The sliced copy of a class' links that the vector input kernels read
//! (sliced ELLPACK): rows in slices of [`SLICE`], and inside a slice the
//! links column-major, link `j` of the slice's 16 rows side by side.
//!
//! Why: the CSR kernels put 16 rows in the lanes and gather each lane's
//! column and weight from its own row: three gathers per 16 links, which
//! on every machine measured cost more than the arithmetic (docs/
//! benchmarks.md, "Issue 18 on a Zen 4 guest: sliced links"). Laid out by slice, the columns and
//! weights of 16 rows' `j`-th links are one contiguous load each, and only
//! `t_j` is gathered. Each row is still summed from `+0.0` in CSR order,
//! one row per lane, so the sums are the reference's bit for bit.
//!
//! Only classes whose weights the cycle never writes get a copy (no
//! learning rule, finite weights, a target area that does not sleep): for
//! them the copy is exact until the weights or links are set from outside,
//! and the engine builds it again then ([`super::ParallelEngine`]'s
//! `set_state`, `set_class_links`, `set_parameters`).

use crate::network::{ClassNet, Network};

/// Rows per slice: the lanes of one AVX-512 register (two AVX2 halves).
pub(super) const SLICE: usize = 16;

/// A padded copy costs memory and stream bandwidth; a class whose rows
/// differ so much in length that the copy would be more than this many
/// times its links keeps the CSR kernels.
const MAX_PADDING: f64 = 4.0;

/// One class' links by slice. Padding entries have column 0 and weight
/// `0.0` and are masked off by the kernels (they read no `t_j`).
pub(super) struct Sliced {
    /// Per slice the index of its first entry; `slices + 1` long. Entries
    /// of slice `s` are `start[s]..start[s + 1]`, `SLICE` per link step.
    pub(super) start: Vec<usize>,
    pub(super) cols: Vec<u32>,
    pub(super) weights: Vec<f32>,
}

impl Sliced {
    /// The copy of `class`, or `None` where padding would exceed
    /// [`MAX_PADDING`] or the class has no full slice.
    pub(super) fn of(class: &ClassNet) -> Option<Sliced> {
        let csr = &class.csr;
        let start = slice_starts(class)?;
        let total = *start.last()?;
        let slices = start.len() - 1;
        let len = |i: usize| (csr.row_ptr[i + 1] - csr.row_ptr[i]) as usize;
        let mut cols = vec![0u32; total];
        let mut weights = vec![0.0f32; total];
        for (s, &first) in start.iter().take(slices).enumerate() {
            for lane in 0..SLICE {
                let i = s * SLICE + lane;
                let a = csr.row_ptr[i] as usize;
                for j in 0..len(i) {
                    let e = first + j * SLICE + lane;
                    cols[e] = csr.col_idx[a + j];
                    weights[e] = csr.weights[a + j];
                }
            }
        }
        Some(Sliced {
            start,
            cols,
            weights,
        })
    }

    /// Bytes held (by capacity).
    pub(super) fn allocated_bytes(&self) -> usize {
        self.start.capacity() * 8 + self.cols.capacity() * 4 + self.weights.capacity() * 4
    }
}

/// Per slice of `class` the index of its first entry, and the total last
/// (what [`Sliced::start`] holds); `None` where the class would not get a
/// copy (no full slice, or more padding than [`MAX_PADDING`] allows).
pub(super) fn slice_starts(class: &ClassNet) -> Option<Vec<usize>> {
    let csr = &class.csr;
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

/// Whether class `k` may read a sliced copy: its weights are never written
/// by a cycle and its rows are summed in groups.
pub(super) fn sliceable(net: &Network, k: usize, finite: bool, gatherable: bool) -> bool {
    let c = &net.classes[k];
    c.learn.is_none() && finite && gatherable && net.areas[c.to].stable_difference.is_none()
}
