//! UMFPACK (SuiteSparse) through its C API (cargo feature `umfpack`; needs Debian's
//! `libsuitesparse-dev`, and `libopenblas0` for fast dense kernels).
//!
//! The binding is the handful of `umfpack_dl_*` functions used here, declared by hand:
//! `russell_sparse` (the maintained Rust binding) was tried first, but it hides the three
//! controls this matrix needs (iterative refinement, which doubles the cost of every solve
//! inside GMRES; the pivot tolerances; and the factor sizes in `Info`).
//!
//! UMFPACK is run with its symmetric strategy (ordering of A + Aᵀ, diagonal pivots
//! preferred while |a_jj| ≥ tol · max|a_ij| in the column, `tol` = 0.001 by default), which
//! keeps the fill near the ordering's prediction; the ordering is METIS nested dissection
//! or AMD.

use super::SolveError;
use faer::sparse::{SymbolicSparseColMat, SymbolicSparseColMatRef};
use std::ffi::c_void;
use std::ptr;

type Long = i64;

const UMFPACK_CONTROL: usize = 20;
const UMFPACK_INFO: usize = 90;
const UMFPACK_PRL: usize = 0;
const UMFPACK_PIVOT_TOLERANCE: usize = 3;
const UMFPACK_STRATEGY: usize = 5;
const UMFPACK_IRSTEP: usize = 7;
const UMFPACK_ORDERING: usize = 10;
const UMFPACK_SYM_PIVOT_TOLERANCE: usize = 15;
const UMFPACK_STRATEGY_SYMMETRIC: f64 = 3.0;
const UMFPACK_ORDERING_AMD: f64 = 1.0;
const UMFPACK_ORDERING_METIS: f64 = 3.0;
const UMFPACK_A: Long = 0;
const UMFPACK_OK: Long = 0;
const UMFPACK_WARNING_SINGULAR_MATRIX: Long = 1;

#[link(name = "umfpack")]
extern "C" {
    fn umfpack_dl_defaults(control: *mut f64);
    fn umfpack_dl_symbolic(
        n_row: Long,
        n_col: Long,
        ap: *const Long,
        ai: *const Long,
        ax: *const f64,
        symbolic: *mut *mut c_void,
        control: *const f64,
        info: *mut f64,
    ) -> Long;
    fn umfpack_dl_numeric(
        ap: *const Long,
        ai: *const Long,
        ax: *const f64,
        symbolic: *mut c_void,
        numeric: *mut *mut c_void,
        control: *const f64,
        info: *mut f64,
    ) -> Long;
    fn umfpack_dl_wsolve(
        sys: Long,
        ap: *const Long,
        ai: *const Long,
        ax: *const f64,
        x: *mut f64,
        b: *const f64,
        numeric: *mut c_void,
        control: *const f64,
        info: *mut f64,
        wi: *mut Long,
        w: *mut f64,
    ) -> Long;
    fn umfpack_dl_get_lunz(
        lnz: *mut Long,
        unz: *mut Long,
        n_row: *mut Long,
        n_col: *mut Long,
        nz_udiag: *mut Long,
        numeric: *mut c_void,
    ) -> Long;
    fn umfpack_dl_free_symbolic(symbolic: *mut *mut c_void);
    fn umfpack_dl_free_numeric(numeric: *mut *mut c_void);
}

fn status_err(what: &str, status: Long) -> SolveError {
    let message = match status {
        -1 => "out of memory".to_string(),
        UMFPACK_WARNING_SINGULAR_MATRIX => "singular matrix (zero pivot)".to_string(),
        s => format!("status {s}"),
    };
    SolveError::Backend {
        backend: "UMFPACK",
        message: format!("{what}: {message}"),
    }
}

/// UMFPACK bound to one pattern: symbolic analysis at construction, numeric factorization
/// per step.
pub struct UmfpackSolver {
    structure: SymbolicSparseColMat<usize>,
    ap: Vec<Long>,
    ai: Vec<Long>,
    ax: Vec<f64>,
    control: [f64; UMFPACK_CONTROL],
    info: [f64; UMFPACK_INFO],
    symbolic: *mut c_void,
    numeric: *mut c_void,
    wi: Vec<Long>,
    w: Vec<f64>,
    x: Vec<f64>,
    lu_nnz: Option<usize>,
}

// SAFETY: the Symbolic and Numeric objects are heap data owned by this value alone; UMFPACK
// keeps no thread-local state, so moving them to another thread is sound.
unsafe impl Send for UmfpackSolver {}

impl Drop for UmfpackSolver {
    fn drop(&mut self) {
        // SAFETY: both pointers are null or objects UMFPACK allocated for this value.
        unsafe {
            if !self.numeric.is_null() {
                umfpack_dl_free_numeric(&mut self.numeric);
            }
            if !self.symbolic.is_null() {
                umfpack_dl_free_symbolic(&mut self.symbolic);
            }
        }
    }
}

impl UmfpackSolver {
    /// Symbolic analysis (ordering: METIS if `metis`, else AMD). `sym_pivot_tolerance`
    /// overrides UMFPACK's diagonal pivot tolerance (default 0.001; 1 is full partial
    /// pivoting within the column).
    pub fn new(
        structure: SymbolicSparseColMat<usize>,
        metis: bool,
        sym_pivot_tolerance: Option<f64>,
    ) -> Result<Self, SolveError> {
        let n = structure.nrows();
        let s = structure.as_ref();
        let nnz = s.compute_nnz();
        let too_big = |_| SolveError::Symbolic("index does not fit UMFPACK's 64-bit".into());
        let ap = s.col_ptr()[..=n]
            .iter()
            .map(|&v| Long::try_from(v).map_err(too_big))
            .collect::<Result<Vec<_>, _>>()?;
        let ai = s.row_idx()[..nnz]
            .iter()
            .map(|&v| Long::try_from(v).map_err(too_big))
            .collect::<Result<Vec<_>, _>>()?;
        let nl = Long::try_from(n).map_err(too_big)?;
        let mut control = [0.0; UMFPACK_CONTROL];
        // SAFETY: `control` has UMFPACK_CONTROL entries.
        unsafe { umfpack_dl_defaults(control.as_mut_ptr()) };
        control[UMFPACK_PRL] = 0.0;
        control[UMFPACK_STRATEGY] = UMFPACK_STRATEGY_SYMMETRIC;
        control[UMFPACK_ORDERING] = if metis {
            UMFPACK_ORDERING_METIS
        } else {
            UMFPACK_ORDERING_AMD
        };
        // No iterative refinement: the reusing solver checks residuals itself, and the
        // direct residuals are ~1e−15 without it.
        control[UMFPACK_IRSTEP] = 0.0;
        if let Some(t) = sym_pivot_tolerance {
            control[UMFPACK_SYM_PIVOT_TOLERANCE] = t;
            control[UMFPACK_PIVOT_TOLERANCE] = control[UMFPACK_PIVOT_TOLERANCE].max(t);
        }
        let mut this = Self {
            structure,
            ap,
            ai,
            ax: vec![0.0; nnz],
            control,
            info: [0.0; UMFPACK_INFO],
            symbolic: ptr::null_mut(),
            numeric: ptr::null_mut(),
            wi: vec![0; n],
            w: vec![0.0; 5 * n],
            x: vec![0.0; n],
            lu_nnz: None,
        };
        // SAFETY: ap (n + 1), ai (nnz) describe a valid n × n CSC pattern with sorted
        // rows; a null Ax is allowed (pattern-only analysis); symbolic receives a new
        // object; control and info have their documented sizes.
        let status = unsafe {
            umfpack_dl_symbolic(
                nl,
                nl,
                this.ap.as_ptr(),
                this.ai.as_ptr(),
                ptr::null(),
                &mut this.symbolic,
                this.control.as_ptr(),
                this.info.as_mut_ptr(),
            )
        };
        if status != UMFPACK_OK {
            return Err(status_err("symbolic", status));
        }
        Ok(this)
    }

    /// Numeric factorization.
    pub fn factor(&mut self, values: &[f64]) -> Result<(), SolveError> {
        super::check_values(values.len(), self.ax.len())?;
        self.ax.copy_from_slice(values);
        self.lu_nnz = None;
        // SAFETY: the old Numeric (if any) is ours; the new one is built from the arrays
        // the Symbolic object was analysed with.
        let status = unsafe {
            if !self.numeric.is_null() {
                umfpack_dl_free_numeric(&mut self.numeric);
            }
            umfpack_dl_numeric(
                self.ap.as_ptr(),
                self.ai.as_ptr(),
                self.ax.as_ptr(),
                self.symbolic,
                &mut self.numeric,
                self.control.as_ptr(),
                self.info.as_mut_ptr(),
            )
        };
        if status != UMFPACK_OK {
            // SAFETY: as above; a failed factorization leaves no usable Numeric.
            unsafe {
                if !self.numeric.is_null() {
                    umfpack_dl_free_numeric(&mut self.numeric);
                }
            }
            self.numeric = ptr::null_mut();
            return Err(status_err("numeric", status));
        }
        let (mut lnz, mut unz, mut nr, mut nc, mut nzd) = (0, 0, 0, 0, 0);
        // SAFETY: `numeric` is a valid Numeric object.
        let st = unsafe {
            umfpack_dl_get_lunz(&mut lnz, &mut unz, &mut nr, &mut nc, &mut nzd, self.numeric)
        };
        if st == UMFPACK_OK {
            // L has a unit diagonal, U holds the pivots: L + U counts the diagonal once.
            self.lu_nnz = usize::try_from(lnz + unz - nr).ok();
        }
        Ok(())
    }

    /// Solves in place, one column at a time (no allocation: UMFPACK's wsolve with owned
    /// workspace).
    pub fn solve_in_place(&mut self, rhs: &mut [f64], ncols: usize) -> Result<(), SolveError> {
        if self.numeric.is_null() {
            return Err(SolveError::Numeric("solve before factorization".into()));
        }
        let n = self.structure.nrows();
        super::check_rhs(rhs.len(), n, ncols)?;
        for col in rhs.chunks_exact_mut(n.max(1)).take(ncols) {
            // SAFETY: x, col have n entries, wi n and w 5n (enough with or without
            // refinement); Numeric belongs to these arrays.
            let status = unsafe {
                umfpack_dl_wsolve(
                    UMFPACK_A,
                    self.ap.as_ptr(),
                    self.ai.as_ptr(),
                    self.ax.as_ptr(),
                    self.x.as_mut_ptr(),
                    col.as_ptr(),
                    self.numeric,
                    self.control.as_ptr(),
                    self.info.as_mut_ptr(),
                    self.wi.as_mut_ptr(),
                    self.w.as_mut_ptr(),
                )
            };
            if status != UMFPACK_OK {
                return Err(status_err("solve", status));
            }
            col.copy_from_slice(&self.x);
        }
        Ok(())
    }

    /// nnz(L + U) of the last factorization (diagonal counted once).
    pub fn fill(&self) -> Option<usize> {
        self.lu_nnz
    }

    /// The bound pattern.
    pub fn structure(&self) -> SymbolicSparseColMatRef<'_, usize> {
        self.structure.as_ref()
    }
}
