//! Compressed sparse row matrices: one per link class, rows = sink nodes,
//! columns = source nodes, values = weights c_ij. 8 bytes per link
//! (u32 column + f32 weight) plus one u32 row pointer per sink node.
//!
//! The topology (row pointers and columns) is shared (`Arc`): a clone of a
//! network for an engine copies only the weights, and a run holds one copy
//! of its links' structure however many engines and observers read it.

use std::sync::Arc;

/// A CSR matrix of link weights.
#[derive(Clone, Debug, PartialEq)]
pub struct Csr {
    pub rows: usize,
    pub cols: usize,
    /// `rows + 1` offsets into `col_idx` / `weights` (shared).
    pub row_ptr: Arc<[u32]>,
    /// Source node of each link (shared).
    pub col_idx: Arc<[u32]>,
    pub weights: Vec<f32>,
}

impl Csr {
    /// An empty matrix of the given shape.
    pub fn empty(rows: usize, cols: usize) -> Self {
        Csr {
            rows,
            cols,
            row_ptr: vec![0; rows + 1].into(),
            col_idx: Arc::from([]),
            weights: Vec::new(),
        }
    }

    /// Number of links, as the row pointers count them (so also for the
    /// row pointers an engine keeps after moving columns and weights onto a
    /// device).
    pub fn nnz(&self) -> usize {
        self.row_ptr.last().map_or(0, |&n| n as usize)
    }

    /// The index range of row `i` in `col_idx` / `weights`.
    pub fn row(&self, i: usize) -> std::ops::Range<usize> {
        self.row_ptr[i] as usize..self.row_ptr[i + 1] as usize
    }

    /// Bytes its vectors have allocated (by capacity, so growth's slack
    /// counts).
    pub fn allocated_bytes(&self) -> usize {
        4 * (self.row_ptr.len() + self.col_idx.len() + self.weights.capacity())
    }

    /// Bytes this matrix occupies (row pointers, columns, weights).
    pub fn bytes(&self) -> usize {
        4 * self.row_ptr.len() + 4 * self.col_idx.len() + 4 * self.weights.len()
    }

    /// Builds a matrix from per-row lists of `(column, weight)`.
    pub fn from_rows(cols: usize, rows: &[Vec<(u32, f32)>]) -> Self {
        let total: usize = rows.iter().map(|r| r.len()).sum();
        let mut row_ptr = Vec::with_capacity(rows.len() + 1);
        let mut col_idx = Vec::with_capacity(total);
        let mut weights = Vec::with_capacity(total);
        row_ptr.push(0);
        for r in rows {
            for &(c, w) in r {
                col_idx.push(c);
                weights.push(w);
            }
            row_ptr.push(col_idx.len() as u32);
        }
        Csr {
            rows: rows.len(),
            cols,
            row_ptr: row_ptr.into(),
            col_idx: col_idx.into(),
            weights,
        }
    }

    /// Whether `other` has the same links (shared or equal topology).
    pub fn same_topology(&self, other: &Csr) -> bool {
        (Arc::ptr_eq(&self.row_ptr, &other.row_ptr) || self.row_ptr == other.row_ptr)
            && (Arc::ptr_eq(&self.col_idx, &other.col_idx) || self.col_idx == other.col_idx)
    }

    /// Row ranges `[start, end)` of chunks whose links each take at most
    /// `max_bytes` (column indices or weights, whichever buffer is bound), so
    /// a class larger than an adapter's binding limit can be split. A single
    /// row larger than the limit gets a chunk of its own.
    pub fn chunks(&self, max_bytes: usize) -> Vec<(usize, usize)> {
        let max_links = (max_bytes / 4).max(1);
        let mut out = Vec::new();
        let mut start = 0;
        while start < self.rows {
            let base = self.row_ptr[start] as usize;
            let mut end = start + 1;
            while end < self.rows && (self.row_ptr[end + 1] as usize - base) <= max_links {
                end += 1;
            }
            out.push((start, end));
            start = end;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_and_chunks_cover_every_link_once() {
        let rows: Vec<Vec<(u32, f32)>> = (0..10)
            .map(|i| (0..(i % 4)).map(|c| (c as u32, c as f32)).collect())
            .collect();
        let m = Csr::from_rows(4, &rows);
        assert_eq!(m.nnz(), rows.iter().map(|r| r.len()).sum::<usize>());
        assert_eq!(m.row(3).len(), 3);
        let chunks = m.chunks(12); // 3 links per chunk at most
        let mut covered = 0;
        let mut next = 0;
        for &(s, e) in &chunks {
            assert_eq!(s, next);
            let links = m.row_ptr[e] - m.row_ptr[s];
            assert!(links <= 3, "chunk {s}..{e} has {links} links");
            covered += links;
            next = e;
        }
        assert_eq!(next, 10);
        assert_eq!(covered as usize, m.nnz());
    }
}
