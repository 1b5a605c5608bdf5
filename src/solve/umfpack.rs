//! UMFPACK (SuiteSparse) through the `russell_sparse` bindings (cargo feature `umfpack`;
//! needs Debian's `libsuitesparse-dev`, and `libopenblas0` for fast dense kernels).
//!
//! The matrix is handed over once as a COO list in the CSC order of the bound pattern, so a
//! numeric factorization only copies the step's values into it. UMFPACK picks its symmetric
//! strategy for this structurally symmetric matrix (diagonal preference with its default
//! symmetric pivot tolerance 0.001), which is what keeps the fill near the ordering's
//! prediction; `russell_sparse` exposes neither the pivot tolerances nor the factor sizes.

use super::SolveError;
use faer::sparse::{SymbolicSparseColMat, SymbolicSparseColMatRef};
use russell_lab::Vector;
use russell_sparse::{CooMatrix, LinSolParams, LinSolTrait, Ordering, SolverUMFPACK, Sym};

fn err(message: &str) -> SolveError {
    SolveError::Backend {
        backend: "UMFPACK",
        message: message.to_string(),
    }
}

/// UMFPACK bound to one pattern.
pub struct UmfpackSolver {
    structure: SymbolicSparseColMat<usize>,
    coo: CooMatrix,
    solver: SolverUMFPACK,
    params: Option<LinSolParams>,
    x: Vector,
    b: Vector,
    factored: bool,
}

impl UmfpackSolver {
    /// Prepares UMFPACK for this pattern; the symbolic analysis runs with the first
    /// factorization (UMFPACK's symbolic step reads the values).
    pub fn new(structure: SymbolicSparseColMat<usize>, metis: bool) -> Result<Self, SolveError> {
        let n = structure.nrows();
        let s = structure.as_ref();
        let nnz = s.compute_nnz();
        let mut coo = CooMatrix::new(n, n, nnz, Sym::No).map_err(err)?;
        for j in 0..n {
            for &i in s.row_idx_of_col_raw(j) {
                // A structural placeholder: `factor` overwrites every value.
                coo.put(i, j, 1.0).map_err(err)?;
            }
        }
        let mut params = LinSolParams::new();
        params.ordering = if metis {
            Ordering::Metis
        } else {
            Ordering::Auto
        };
        Ok(Self {
            structure,
            coo,
            solver: SolverUMFPACK::new().map_err(err)?,
            params: Some(params),
            x: Vector::new(n),
            b: Vector::new(n),
            factored: false,
        })
    }

    /// Numeric factorization (symbolic too, the first time).
    pub fn factor(&mut self, values: &[f64]) -> Result<(), SolveError> {
        let dst = self.coo.get_values_mut();
        if dst.len() != values.len() {
            return Err(err("value count differs from the pattern"));
        }
        dst.copy_from_slice(values);
        self.factored = false;
        // russell takes the parameters with the first call only.
        self.solver
            .preprocess(&self.coo, self.params.take())
            .map_err(err)?;
        self.factored = true;
        Ok(())
    }

    /// Solves in place, one column at a time.
    pub fn solve_in_place(&mut self, rhs: &mut [f64], ncols: usize) -> Result<(), SolveError> {
        if !self.factored {
            return Err(SolveError::Numeric("solve before factorization".into()));
        }
        let n = self.structure.nrows();
        if rhs.len() != n * ncols {
            return Err(err("right-hand side length differs from n × ncols"));
        }
        for col in rhs.chunks_exact_mut(n) {
            self.b.as_mut_data().copy_from_slice(col);
            self.solver
                .solve(&mut self.x, &self.b, false)
                .map_err(err)?;
            col.copy_from_slice(self.x.as_data());
        }
        Ok(())
    }

    /// The bound pattern.
    pub fn structure(&self) -> SymbolicSparseColMatRef<'_, usize> {
        self.structure.as_ref()
    }
}
