//! Building Clarabel's sparse matrices from triplets.

use clarabel::algebra::CscMatrix;

/// Triplets (row, column, value) in insertion order; duplicates are summed.
#[derive(Debug, Clone, Default)]
pub(crate) struct Triplets {
    pub rows: usize,
    pub cols: usize,
    entries: Vec<(usize, usize, f64)>,
}

impl Triplets {
    pub(crate) fn new(rows: usize, cols: usize) -> Self {
        Self {
            rows,
            cols,
            entries: Vec::new(),
        }
    }

    /// Adds an entry; structural zeros are kept, so the pattern does not depend on the numbers.
    #[inline]
    pub(crate) fn push(&mut self, r: usize, c: usize, v: f64) {
        self.entries.push((r, c, v));
    }

    /// The CSC matrix and, for each triplet in order, the index of its nonzero.
    pub(crate) fn to_csc(&self) -> (CscMatrix<f64>, Vec<usize>) {
        let mut order: Vec<usize> = (0..self.entries.len()).collect();
        order.sort_by_key(|&k| (self.entries[k].1, self.entries[k].0));
        let mut colptr = vec![0usize; self.cols + 1];
        let mut rowval = Vec::with_capacity(self.entries.len());
        let mut nzval = Vec::with_capacity(self.entries.len());
        let mut map = vec![0usize; self.entries.len()];
        let mut last: Option<(usize, usize)> = None;
        for &k in &order {
            let (r, c, v) = self.entries[k];
            if last == Some((r, c)) {
                let i = nzval.len() - 1;
                nzval[i] += v;
                map[k] = i;
            } else {
                rowval.push(r);
                nzval.push(v);
                colptr[c + 1] += 1;
                map[k] = nzval.len() - 1;
                last = Some((r, c));
            }
        }
        for c in 0..self.cols {
            colptr[c + 1] += colptr[c];
        }
        (
            CscMatrix::new(self.rows, self.cols, colptr, rowval, nzval),
            map,
        )
    }

    /// Removes the entries but keeps the capacity (refilling allocates nothing).
    pub(crate) fn clear(&mut self) {
        self.entries.clear();
    }

    /// Writes this set's values into `nz`, the nonzeros of a matrix built by [`Self::to_csc`]
    /// from triplets pushed in the same order.
    pub(crate) fn refill(&self, map: &[usize], nz: &mut [f64]) {
        nz.iter_mut().for_each(|v| *v = 0.0);
        for (k, &(_, _, v)) in self.entries.iter().enumerate() {
            nz[map[k]] += v;
        }
    }
}
