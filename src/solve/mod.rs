//! Sparse linear solves of the step matrix: interchangeable direct backends behind one
//! factor/solve API ([`SolverBackend`], chosen by [`SolverKind`]), the factorization-reusing
//! Krylov solve ([`ReusingSolver`]), and Matrix Market export.
//!
//! The symbolic analysis is done once per pattern; `factor` is the numeric factorization of
//! one step's values; `solve_in_place` solves for one or more right-hand sides.

pub mod backend;
pub mod krylov;
pub mod lu;
pub mod mm;
#[cfg(fds_mpi)]
pub mod mpi;
#[cfg(fds_mumps)]
pub mod mumps;
#[cfg(feature = "umfpack")]
pub mod umfpack;

pub use backend::{FactorStats, SolverBackend, SolverKind};
pub use krylov::{ReuseOptions, ReuseStats, ReusingSolver, SolveInfo, SolverConfig};
pub use lu::{FaerOrdering, LuSolver};
pub use mm::{write_matrix_market, write_vector_mm};

/// Ranks taking part in each MUMPS call: the MPI world's size with the `mpi` feature (once
/// initialized), else 1.
pub fn mpi_ranks() -> usize {
    #[cfg(fds_mpi)]
    {
        mpi::world().map_or(1, |w| w.size)
    }
    #[cfg(not(fds_mpi))]
    {
        1
    }
}

/// Makes the C allocator keep freed memory for reuse instead of returning it to the kernel
/// (glibc: no `mmap` for large blocks, no trimming of the heap's top). Each numeric
/// factorization allocates its frontal workspace afresh (MUMPS: ~340 MB at bunny:5k, k = 2);
/// glibc serves such a block by `mmap` and unmaps it on `free`, so every factorization
/// faulted in and zeroed hundreds of MB of new pages. Kept in the heap, the pages are
/// reused: the factorization takes 0.67 s instead of 0.92 s on bunny:5k, the diagnostics
/// bit-identical (docs/results/solver.md, *Allocator*). The cost is that the process keeps
/// its peak footprint until it exits. Called once at start by the binaries and benches; a
/// no-op where the C library is not glibc, or when the environment sets
/// `FDS_GPU_RETAIN_FREED=0` (the allocator's defaults, for comparison or a tight memory).
pub fn retain_freed_memory() {
    if std::env::var_os("FDS_GPU_RETAIN_FREED").is_some_and(|v| v == "0") {
        return;
    }
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters; any value is valid for these two
    // (−1 is glibc's documented "never trim").
    unsafe {
        libc::mallopt(libc::M_MMAP_MAX, 0);
        libc::mallopt(libc::M_TRIM_THRESHOLD, -1);
    }
}

/// Errors of the linear solve.
#[derive(Debug, thiserror::Error)]
pub enum SolveError {
    /// The symbolic analysis failed (out of memory, ordering failure).
    #[error("symbolic LU analysis failed: {0}")]
    Symbolic(String),
    /// The numeric factorization failed (a zero pivot: the step matrix is singular).
    #[error("numeric LU factorization failed: {0}")]
    Numeric(String),
    /// A solver name that is not one of the known backends.
    #[error("unknown linear solver '{name}'; known: {known}")]
    UnknownSolver {
        /// What was asked for.
        name: String,
        /// The known names.
        known: String,
    },
    /// An ordering name that is not one of the known orderings.
    #[error("unknown ordering '{name}'; known: {known}")]
    UnknownOrdering {
        /// What was asked for.
        name: String,
        /// The known names.
        known: String,
    },
    /// A known backend that this build does not include.
    #[error("linear solver '{kind}' is not in this build (enable the cargo feature '{feature}')")]
    Unavailable {
        /// The backend.
        kind: SolverKind,
        /// The cargo feature that adds it.
        feature: &'static str,
    },
    /// An external backend reported an error.
    #[error("{backend}: {message}")]
    Backend {
        /// The backend.
        backend: &'static str,
        /// Its message.
        message: String,
    },
    /// Writing a matrix or vector file failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
}

/// Checks that a factorization gets one value per pattern entry.
pub(crate) fn check_values(got: usize, nnz: usize) -> Result<(), SolveError> {
    if got == nnz {
        Ok(())
    } else {
        Err(SolveError::Numeric(format!(
            "{got} values for a pattern of {nnz} entries"
        )))
    }
}

/// Checks that a right-hand side block is n × ncols.
pub(crate) fn check_rhs(len: usize, n: usize, ncols: usize) -> Result<(), SolveError> {
    if len == n * ncols {
        Ok(())
    } else {
        Err(SolveError::Numeric(format!(
            "right-hand side of length {len} for {n} × {ncols}"
        )))
    }
}
