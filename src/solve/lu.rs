//! faer sparse LU with one symbolic analysis per pattern and reused numeric storage.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::lu::{factorize_symbolic_lu, LuSymbolicParams, NumericLu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{Conj, MatMut, Par};

/// Errors of the linear solve.
#[derive(Debug, thiserror::Error)]
pub enum SolveError {
    /// The symbolic analysis failed (out of memory).
    #[error("symbolic LU analysis failed: {0}")]
    Symbolic(String),
    /// The numeric factorization failed (a zero pivot: the step matrix is singular).
    #[error("numeric LU factorization failed: {0}")]
    Numeric(String),
}

/// A sparse LU solver bound to one sparsity pattern.
pub struct LuSolver {
    symbolic: SymbolicLu<usize>,
    structure: SymbolicSparseColMat<usize>,
    numeric: NumericLu<usize, f64>,
    factor_mem: MemBuffer,
    solve_mem: MemBuffer,
    factored: bool,
}

impl LuSolver {
    /// Symbolic analysis of the pattern (once per run).
    pub fn new(structure: SymbolicSparseColMat<usize>) -> Result<Self, SolveError> {
        let symbolic = factorize_symbolic_lu(structure.as_ref(), LuSymbolicParams::default())
            .map_err(|e| SolveError::Symbolic(format!("{e:?}")))?;
        let par = Par::rayon(0);
        let factor_mem = MemBuffer::try_new(
            symbolic.factorize_numeric_lu_scratch::<f64>(par, Default::default()),
        )
        .map_err(|e| SolveError::Symbolic(format!("{e:?}")))?;
        let solve_mem = MemBuffer::try_new(symbolic.solve_in_place_scratch::<f64>(2, par))
            .map_err(|e| SolveError::Symbolic(format!("{e:?}")))?;
        Ok(Self {
            symbolic,
            structure,
            numeric: NumericLu::new(),
            factor_mem,
            solve_mem,
            factored: false,
        })
    }

    /// Numeric factorization of the matrix with these values on the bound pattern.
    pub fn factor(&mut self, values: &[f64]) -> Result<(), SolveError> {
        let a = SparseColMatRef::new(self.structure.as_ref(), values);
        let par = Par::rayon(0);
        self.symbolic
            .factorize_numeric_lu(
                &mut self.numeric,
                a,
                par,
                MemStack::new(&mut self.factor_mem),
                Default::default(),
            )
            .map_err(|e| SolveError::Numeric(format!("{e:?}")))?;
        self.factored = true;
        Ok(())
    }

    /// Solves in place for the columns of `rhs` (n × ncols, column major, ncols ≤ 2 without
    /// reallocation).
    pub fn solve_in_place(&mut self, rhs: &mut [f64], ncols: usize) -> Result<(), SolveError> {
        if !self.factored {
            return Err(SolveError::Numeric("solve before factorization".into()));
        }
        let n = self.structure.nrows();
        let par = Par::rayon(0);
        if ncols > 2 {
            self.solve_mem =
                MemBuffer::try_new(self.symbolic.solve_in_place_scratch::<f64>(ncols, par))
                    .map_err(|e| SolveError::Symbolic(format!("{e:?}")))?;
        }
        // `numeric` was produced by `factorize_numeric_lu` on this symbolic structure.
        let lu = faer::sparse::linalg::lu::LuRef::new_unchecked(&self.symbolic, &self.numeric);
        let mat = MatMut::from_column_major_slice_mut(rhs, n, ncols);
        lu.solve_in_place_with_conj(Conj::No, mat, par, MemStack::new(&mut self.solve_mem));
        Ok(())
    }

    /// Number of stored entries of L + U (fill), if the factorization is supernodal or
    /// simplicial and exposes it; `None` before the first factorization.
    pub fn dimension(&self) -> usize {
        self.structure.nrows()
    }
}
