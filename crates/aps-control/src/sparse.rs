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
        // Counting sort by column (O(nnz): a comparison sort of the entries was 3% of building
        // the N = 400 reference hop), then by row within each column (a few entries each).
        let mut start = vec![0usize; self.cols + 1];
        for &(_, c, _) in &self.entries {
            start[c + 1] += 1;
        }
        for c in 0..self.cols {
            start[c + 1] += start[c];
        }
        let mut next = start.clone();
        let mut order = vec![0usize; start[self.cols]];
        for (k, &(_, c, _)) in self.entries.iter().enumerate() {
            order[next[c]] = k;
            next[c] += 1;
        }
        for c in 0..self.cols {
            order[start[c]..start[c + 1]].sort_unstable_by_key(|&k| (self.entries[k].0, k));
        }
        let mut colptr = vec![0usize; self.cols + 1];
        let mut rowval = Vec::with_capacity(self.entries.len());
        let mut nzval = Vec::with_capacity(self.entries.len());
        let mut map = vec![usize::MAX; self.entries.len()];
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

    /// The entries (row, column, value) in insertion order.
    pub(crate) fn entries(&self) -> &[(usize, usize, f64)] {
        &self.entries
    }

    /// Removes the entries but keeps the capacity (refilling allocates nothing).
    pub(crate) fn clear(&mut self) {
        self.entries.clear();
    }

    /// Writes this set's values into `nz`, the nonzeros of a matrix built by [`Self::to_csc`]
    /// from triplets pushed in the same order.
    pub(crate) fn refill(&self, map: &[usize], nz: &mut [f64]) {
        nz.iter_mut().for_each(|v| *v = 0.0);
        for (&i, &(_, _, v)) in map.iter().zip(&self.entries) {
            if let Some(z) = nz.get_mut(i) {
                *z += v;
            }
        }
    }

    /// `out[r] −= (A·x)[r]` for the rows r ≥ `from` (`out` has one entry per row).
    pub(crate) fn subtract_product(&self, x: &[f64], from: usize, out: &mut [f64]) {
        for &(r, c, v) in &self.entries {
            if r >= from {
                out[r] -= v * x[c];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Triplets;

    #[test]
    #[allow(clippy::needless_range_loop)] // columns index the CSC arrays and the dense copy
    fn to_csc_sums_duplicates_sorts_rows_and_maps_every_triplet() {
        // Entries out of order, with duplicates and an explicit structural zero.
        let (rows, cols) = (5, 4);
        let mut t = Triplets::new(rows, cols);
        let mut dense = vec![vec![0.0; cols]; rows];
        let mut seed = 7u64;
        let mut distinct = std::collections::BTreeSet::from([(4, 3)]);
        for _ in 0..40 {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let (r, c) = ((seed >> 33) as usize % rows, (seed >> 45) as usize % cols);
            let v = ((seed >> 20) % 1000) as f64 / 100.0 - 5.0;
            t.push(r, c, v);
            dense[r][c] += v;
            distinct.insert((r, c));
        }
        t.push(4, 3, 0.0);
        let (m, map) = t.to_csc();
        assert_eq!(map.len(), 41);
        assert_eq!(
            m.nzval.len(),
            distinct.len(),
            "one nonzero per distinct (row, column)"
        );
        for c in 0..cols {
            let (a, b) = (m.colptr[c], m.colptr[c + 1]);
            assert!(
                m.rowval[a..b].windows(2).all(|w| w[0] < w[1]),
                "rows sorted"
            );
            for k in a..b {
                let r = m.rowval[k];
                assert!((m.nzval[k] - dense[r][c]).abs() < 1e-12);
            }
        }
        // Refilling with the same triplets reproduces the values.
        let mut nz = vec![f64::NAN; m.nzval.len()];
        t.refill(&map, &mut nz);
        for (a, b) in nz.iter().zip(&m.nzval) {
            assert!((a - b).abs() < 1e-12);
        }
    }
}
