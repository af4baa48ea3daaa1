//! The device layout of one class' links in one row chunk: **sliced**, so
//! that the threads of a workgroup read neighbouring words.
//!
//! One thread sums one row. Stored as plain CSR, the 32 threads of a warp
//! would each read a different cache line at every step of their loops
//! (rows are tens of links long), and a GPU moves a whole line for every
//! 4 bytes used. Here the rows are cut into slices of [`SLICE`] consecutive
//! rows (one workgroup). In slice `s`, whose shortest row has `m_s` links,
//! the first `m_s` links of every row are stored interleaved: link `k` of
//! the slice's row `lane` sits at `dense_s + k * rows_s + lane`, so at step
//! `k` the workgroup reads `rows_s` consecutive words. What rows have
//! beyond `m_s` (the "tail": none where the fan-in is constant, as for a
//! Gaussian field with mirrored or wrapped borders) follows all dense
//! blocks in plain CSR order. There is no padding: a class keeps exactly
//! its links' 8 bytes each, and each row's links keep their CSR order
//! (the kernels sum them in that order, as the CPU does).
//!
//! The pointer words of a class in a chunk of `rows` rows are `rows + 1`
//! tail pointers (row `i`'s tail is `[tail[i], tail[i + 1])`) followed by
//! `slices + 1` slice starts (`m_s = (start[s + 1] - start[s]) / rows_s`),
//! all relative to the class' first link in the chunk. `links.wgsl` reads
//! them ([`pointer_words`] words per class).

/// Rows per slice: the workgroup size, so a slice is what one workgroup
/// reads (two warps of 32 on NVIDIA, one wave of 64 on AMD).
pub const SLICE: usize = super::WORKGROUP as usize;

/// Pointer words of one class in a chunk of `rows` rows.
pub fn pointer_words(rows: usize) -> usize {
    rows + 1 + rows.div_ceil(SLICE) + 1
}

/// The sliced layout of one class' rows, from their CSR row pointers
/// (`rows + 1` entries; the first may be non-zero: it is subtracted).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Sliced {
    /// [`pointer_words`] words: tail pointers, then slice starts.
    pub pointers: Vec<u32>,
    /// Per slice, its rows' shortest length `m_s`.
    min_len: Vec<u32>,
    row_ptr: Vec<u32>,
}

impl Sliced {
    /// Lays out the rows described by `row_ptr`.
    pub fn new(row_ptr: &[u32]) -> Sliced {
        let rows = row_ptr.len().saturating_sub(1);
        let lo = row_ptr.first().copied().unwrap_or(0);
        let row_ptr: Vec<u32> = row_ptr.iter().map(|&r| r - lo).collect();
        let len = |i: usize| row_ptr[i + 1] - row_ptr[i];
        let slices = rows.div_ceil(SLICE);
        let mut min_len = Vec::with_capacity(slices);
        let mut starts = Vec::with_capacity(slices + 1);
        let mut dense = 0u32;
        for s in 0..slices {
            let r = s * SLICE..rows.min((s + 1) * SLICE);
            let m = r.clone().map(len).min().unwrap_or(0);
            starts.push(dense);
            dense += m * r.len() as u32;
            min_len.push(m);
        }
        starts.push(dense);
        let mut pointers = Vec::with_capacity(pointer_words(rows));
        let mut tail = dense;
        pointers.push(tail);
        for i in 0..rows {
            tail += len(i) - min_len[i / SLICE];
            pointers.push(tail);
        }
        pointers.extend(starts);
        Sliced {
            pointers,
            min_len,
            row_ptr,
        }
    }

    /// Rows laid out.
    pub fn rows(&self) -> usize {
        self.row_ptr.len().saturating_sub(1)
    }

    /// Links laid out.
    pub fn links(&self) -> usize {
        self.row_ptr.last().copied().unwrap_or(0) as usize
    }

    /// Calls `f(csr, position)` for every link, in CSR order: `csr` is its
    /// index among the rows' links, `position` where the layout puts it.
    pub fn for_each(&self, mut f: impl FnMut(usize, usize)) {
        let rows = self.rows();
        let slice_start = &self.pointers[rows + 1..];
        for i in 0..rows {
            let s = i / SLICE;
            let slice_rows = rows.min((s + 1) * SLICE) - s * SLICE;
            let m = self.min_len[s] as usize;
            let dense = slice_start[s] as usize + i % SLICE;
            let tail = self.pointers[i] as usize;
            let (a, b) = (self.row_ptr[i] as usize, self.row_ptr[i + 1] as usize);
            for (k, csr) in (a..b).enumerate() {
                let pos = if k < m {
                    dense + k * slice_rows
                } else {
                    tail + (k - m)
                };
                f(csr, pos);
            }
        }
    }

    /// `values` (one per link, CSR order) in layout order.
    pub fn to_device<T: Copy + Default>(&self, values: &[T]) -> Vec<T> {
        let mut out = vec![T::default(); values.len()];
        self.for_each(|c, p| out[p] = values[c]);
        out
    }

    /// `values` in layout order back in CSR order.
    pub fn from_device<T: Copy + Default>(&self, values: &[T]) -> Vec<T> {
        let mut out = vec![T::default(); values.len()];
        self.for_each(|c, p| out[c] = values[p]);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row_ptr(lens: &[u32], first: u32) -> Vec<u32> {
        let mut rp = vec![first];
        for l in lens {
            rp.push(rp.last().unwrap() + l);
        }
        rp
    }

    /// Rows of varied lengths over three slices (the last one partial).
    fn varied() -> Vec<u32> {
        (0..150u32)
            .map(|i| 3 + (i * 7) % 5 + (i == 70) as u32 * 9)
            .collect()
    }

    #[test]
    fn every_link_gets_one_position_and_no_padding() {
        for (lens, first) in [(varied(), 0), (vec![5; 130], 17), (vec![0, 2, 0], 4)] {
            let s = Sliced::new(&row_ptr(&lens, first));
            let n = s.links();
            assert_eq!(n as u32, lens.iter().sum::<u32>());
            assert_eq!(s.pointers.len(), pointer_words(lens.len()));
            let mut seen = vec![false; n];
            s.for_each(|_, p| {
                assert!(!seen[p], "position {p} twice");
                seen[p] = true;
            });
            assert!(seen.iter().all(|&x| x));
            let v: Vec<u32> = (0..n as u32).collect();
            assert_eq!(s.from_device(&s.to_device(&v)), v);
        }
    }

    #[test]
    fn constant_fan_in_is_all_dense_and_strided() {
        let s = Sliced::new(&row_ptr(&[4; 70], 0));
        // No tails: every tail pointer is the end of the dense blocks.
        assert!(s.pointers[..71].iter().all(|&t| t == 280));
        // Slice 0 (64 rows) starts at 0, slice 1 (6 rows) at 256.
        assert_eq!(&s.pointers[71..], &[0, 256, 280]);
        let mut pos = vec![0; 280];
        s.for_each(|c, p| pos[c] = p);
        // Row 1's links are 64 apart; row 65 (slice 1, lane 1) 6 apart.
        assert_eq!(&pos[4..8], &[1, 65, 129, 193]);
        assert_eq!(&pos[260..264], &[257, 263, 269, 275]);
    }

    #[test]
    fn longer_rows_keep_their_extra_links_in_order_in_the_tail() {
        let lens = [2, 5, 3];
        let s = Sliced::new(&row_ptr(&lens, 0));
        let mut pos = vec![0; 10];
        s.for_each(|c, p| pos[c] = p);
        // m = 2: dense block of 6, then tails of row 1 (3 links), row 2 (1).
        assert_eq!(pos, vec![0, 3, 1, 4, 6, 7, 8, 2, 5, 9]);
        assert_eq!(&s.pointers[..4], &[6, 6, 9, 10]);
    }
}
