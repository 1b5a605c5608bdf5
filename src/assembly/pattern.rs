//! A CSC sparsity pattern built once from element connectivity, with the element→nonzero
//! scatter map: entry l of element e's local list lands at `values[map[e * L + l]]`.

use faer::sparse::{SparseColMat, SymbolicSparseColMat};

/// Fixed CSC pattern plus scatter map.
#[derive(Clone, Debug)]
pub struct Pattern {
    /// Matrix dimension (square).
    pub n: usize,
    /// CSC column pointers.
    pub col_ptr: Vec<usize>,
    /// CSC row indices, sorted within each column.
    pub row_idx: Vec<usize>,
    /// Local entries per element.
    pub local_len: usize,
    /// Scatter map, `n_elements * local_len` positions into the value array.
    pub map: Vec<u32>,
}

impl Pattern {
    /// Builds the pattern for `n_elements` elements whose local entry l couples global
    /// dofs `entry(e, l) = (row, col)`.
    pub fn build(
        n: usize,
        n_elements: usize,
        local_len: usize,
        entry: impl Fn(usize, usize) -> (usize, usize) + Sync,
    ) -> Self {
        let mut cols: Vec<Vec<u32>> = vec![Vec::new(); n];
        for e in 0..n_elements {
            for l in 0..local_len {
                let (r, c) = entry(e, l);
                cols[c].push(r as u32);
            }
        }
        let mut col_ptr = Vec::with_capacity(n + 1);
        col_ptr.push(0);
        let mut row_idx = Vec::new();
        for c in cols.iter_mut() {
            c.sort_unstable();
            c.dedup();
            row_idx.extend(c.iter().map(|&r| r as usize));
            col_ptr.push(row_idx.len());
            c.shrink_to_fit();
        }
        let mut map = vec![0u32; n_elements * local_len];
        {
            use rayon::prelude::*;
            map.par_chunks_mut(local_len.max(1))
                .enumerate()
                .for_each(|(e, chunk)| {
                    for (l, m) in chunk.iter_mut().enumerate() {
                        let (r, c) = entry(e, l);
                        let col = &cols[c];
                        let pos = col
                            .binary_search(&(r as u32))
                            .expect("every element entry is in the pattern built from it");
                        *m = (col_ptr[c] + pos) as u32;
                    }
                });
        }
        Self {
            n,
            col_ptr,
            row_idx,
            local_len,
            map,
        }
    }

    /// Number of stored nonzeros.
    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// Adds element values (`n_elements * local_len`, in local-list order) into `values`.
    pub fn scatter(&self, element_values: &[f64], values: &mut [f64]) {
        values.iter_mut().for_each(|v| *v = 0.0);
        for (m, v) in self.map.iter().zip(element_values) {
            values[*m as usize] += v;
        }
    }

    /// The symbolic CSC structure.
    pub fn symbolic(&self) -> SymbolicSparseColMat<usize> {
        // The pattern is sorted and in range by construction.
        SymbolicSparseColMat::new_checked(
            self.n,
            self.n,
            self.col_ptr.clone(),
            None,
            self.row_idx.clone(),
        )
    }

    /// A faer matrix with these values.
    pub fn matrix(&self, values: &[f64]) -> SparseColMat<usize, f64> {
        SparseColMat::new(self.symbolic(), values.to_vec())
    }

    /// y = A x for values on this pattern.
    pub fn mul_vec(&self, values: &[f64], x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        for c in 0..self.n {
            let xc = x[c];
            if xc == 0.0 {
                continue;
            }
            for p in self.col_ptr[c]..self.col_ptr[c + 1] {
                y[self.row_idx[p]] += values[p] * xc;
            }
        }
    }
}
