//! MUMPS (multifrontal LU, Amestoy et al.) through a small C shim (`csrc/mumps_shim.c`),
//! linked from the system's sequential MUMPS (Debian `libmumps-seq-dev`), or with the
//! `mpi` feature from its MPI build (`libmumps-dev`), where every rank takes part in each
//! call (see `solve::mpi`, built with the `mpi` feature).
//!
//! Why MUMPS: the step matrix of method §5 is structurally symmetric but has zero diagonal
//! entries (the (K) rows for H and the pressure rows). faer's LU bounds its fill by the
//! Cholesky factor of AᵀA, far above what a symmetric ordering of A + Aᵀ predicts; MUMPS
//! orders A + Aᵀ (SCOTCH/METIS/AMD, chosen automatically) and pivots by threshold inside the
//! fronts, delaying the few pivots that fail, so its factors stay near the prediction.
//! The shim keeps `DMUMPS_STRUC_C` (hundreds of version-dependent fields) on the C side.
//! `russell_sparse`, the maintained Rust binding, links only a MUMPS it builds itself.

use super::SolveError;
use faer::sparse::{SymbolicSparseColMat, SymbolicSparseColMatRef};
use std::ffi::{c_int, c_void};
use std::sync::Mutex;

extern "C" {
    fn fds_mumps_analyse(
        n: c_int,
        nnz: i64,
        irn: *mut c_int,
        jcn: *mut c_int,
        ordering: c_int,
        perm_in: *mut c_int,
        info: *mut c_int,
        info2: *mut c_int,
    ) -> *mut c_void;
    fn fds_mumps_factor(
        h: *mut c_void,
        a: *mut f64,
        extra_workspace: c_int,
        info2: *mut c_int,
    ) -> c_int;
    fn fds_mumps_solve(h: *mut c_void, rhs: *mut f64, nrhs: c_int, info2: *mut c_int) -> c_int;
    fn fds_mumps_stats(
        h: *mut c_void,
        entries: *mut i64,
        mem_mb: *mut c_int,
        delayed: *mut c_int,
        ordering: *mut c_int,
        mem_mb_max_rank: *mut c_int,
        flops: *mut f64,
    );
    fn fds_mumps_free(h: *mut c_void);
}

/// MUMPS's sequential library keeps Fortran module state; one call at a time across
/// instances (tests run several in parallel threads) keeps that safe. Under MPI the lock
/// also keeps each command broadcast and its collective call together (the shim's
/// MPI_THREAD_SERIALIZED contract).
static MUMPS_LOCK: Mutex<()> = Mutex::new(());

/// ICNTL(7) = 4: PORD, MUMPS's own nested-dissection/minimum-degree hybrid: `--solver
/// mumps-pord`, and the fallback when the METIS ordering below cannot be computed (METIS
/// out of memory; the fallback is visible only as `ordering` = 4 in [`MumpsStats`]).
///
/// Not the automatic choice (ICNTL(7) = 7), which picks SCOTCH on Debian's build: SCOTCH's
/// orderings draw on a time-seeded random generator, so two runs of one command got
/// different orderings and differed in round-off (perturbed-sphere:2, k = 3: E_kin to 1e−15,
/// ΔA to 1e−10 relative; `scripts/acceptance-runs.sh` twice, then
/// `scripts/compare-diagnostics.py --exact`).
const ORDERING_PORD: c_int = 4;

fn mumps_err(what: &str, info1: c_int, info2: c_int) -> SolveError {
    let message = match info1 {
        -5 | -7 | -13 => format!("out of memory (INFOG = {info1}, {info2})"),
        -6 | -10 => "the matrix is singular (zero pivot)".to_string(),
        -8 | -9 | -14 | -15 => format!("work space too small (INFOG = {info1}, {info2})"),
        i => format!("INFOG(1) = {i}, INFOG(2) = {info2} (see the MUMPS manual)"),
    };
    SolveError::Backend {
        backend: "MUMPS",
        message: format!("{what}: {message}"),
    }
}

/// Sizes MUMPS reports of its factorization.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MumpsStats {
    /// Entries of the factors (after a factorization; the analysis estimate before).
    pub entries: usize,
    /// Total memory of the last factorization in MB (INFOG(22)).
    pub memory_mb: usize,
    /// Pivots delayed by the threshold test (INFOG(13)).
    pub delayed: usize,
    /// The ordering used, INFOG(7) (0 AMD, 2 AMF, 3 SCOTCH, 4 PORD, 5 METIS, 6 QAMD).
    pub ordering: i32,
    /// The largest memory of one rank in the last factorization, MB (INFOG(21); equal to
    /// `memory_mb` on one rank).
    pub max_rank_memory_mb: usize,
    /// Floating-point operations of the elimination (RINFOG(3)).
    pub flops: f64,
}

/// MUMPS bound to one pattern: analysis at construction, numeric factorization per step.
pub struct MumpsSolver {
    structure: SymbolicSparseColMat<usize>,
    // MUMPS keeps pointers to the coordinates and values between calls: owned here, never
    // reallocated after the analysis (read by MUMPS only, through those pointers).
    #[allow(dead_code)]
    irn: Vec<c_int>,
    #[allow(dead_code)]
    jcn: Vec<c_int>,
    values: Vec<f64>,
    handle: *mut c_void,
    extra_workspace: c_int,
    factored: bool,
}

// SAFETY: the MUMPS instance is heap data owned by this value alone, and every call into
// the library holds MUMPS_LOCK.
unsafe impl Send for MumpsSolver {}

impl Drop for MumpsSolver {
    fn drop(&mut self) {
        let _g = MUMPS_LOCK.lock().unwrap_or_else(|e| e.into_inner());
        // SAFETY: the handle is null or the instance the shim created for this value.
        unsafe { fds_mumps_free(self.handle) };
    }
}

impl MumpsSolver {
    /// Analysis (ordering and symbolic factorization) of the pattern, in a METIS order.
    pub fn new(structure: SymbolicSparseColMat<usize>) -> Result<Self, SolveError> {
        Self::with_ordering(structure, true)
    }

    /// Analysis of the pattern in a METIS order (`metis`), else in MUMPS's PORD order.
    pub fn with_ordering(
        structure: SymbolicSparseColMat<usize>,
        metis: bool,
    ) -> Result<Self, SolveError> {
        let n = structure.nrows();
        let s = structure.as_ref();
        let nnz = s.compute_nnz();
        let too_big = || SolveError::Symbolic(format!("{n} unknowns do not fit MUMPS's 32-bit"));
        let n32 = c_int::try_from(n).map_err(|_| too_big())?;
        let mut irn = Vec::with_capacity(nnz);
        let mut jcn = Vec::with_capacity(nnz);
        for j in 0..n {
            for p in s.col_ptr()[j]..s.col_ptr()[j + 1] {
                irn.push(s.row_idx()[p] as c_int + 1);
                jcn.push(j as c_int + 1);
            }
        }
        // PERM_IN(i) = the (1-based) position of variable i in the pivot order. Should METIS
        // fail (a graph beyond its 32-bit indices, out of memory), MUMPS orders with PORD.
        //
        // Why METIS, given to MUMPS as its ordering (ICNTL(7) = 1): Debian's MUMPS is built
        // without METIS, and PORD (deterministic) needs 19.45 GFlop per factorization of
        // bunny:5k's step matrix; METIS's nested dissection of A + Aᵀ (`metis-sys`, seeded)
        // 17.75 GFlop (−9 %), 33.4 M factor entries against 34.1 M, and 0.85–1.0 of PORD's
        // factorization time in four paired runs. Five separators per bisection (METIS's
        // default is one, used here) cut the flops to 16.56 GFlop but made each analysis
        // 2.0 s slower, paid at every remeshing event (docs/results/solver.md).
        let mut perm_in: Vec<c_int> = match metis.then(|| super::lu::metis_inverse_order(s)) {
            Some(Ok(inv)) => inv.into_iter().map(|v| v as c_int + 1).collect(),
            _ => Vec::new(),
        };
        let (mut info, mut info2) = (0, 0);
        let handle = {
            let _g = MUMPS_LOCK.lock().unwrap_or_else(|e| e.into_inner());
            // SAFETY: irn/jcn hold nnz 1-based coordinates of an n × n pattern and live in
            // the returned value as long as the instance.
            unsafe {
                fds_mumps_analyse(
                    n32,
                    nnz as i64,
                    irn.as_mut_ptr(),
                    jcn.as_mut_ptr(),
                    ORDERING_PORD,
                    if perm_in.is_empty() {
                        std::ptr::null_mut()
                    } else {
                        perm_in.as_mut_ptr()
                    },
                    &mut info,
                    &mut info2,
                )
            }
        };
        if handle.is_null() {
            return Err(SolveError::Symbolic("MUMPS: out of memory".into()));
        }
        let this = Self {
            structure,
            irn,
            jcn,
            values: vec![0.0; nnz],
            handle,
            extra_workspace: 30,
            factored: false,
        };
        if info < 0 {
            return Err(mumps_err("analysis", info, info2));
        }
        Ok(this)
    }

    /// Numeric factorization; when the delayed pivots overflow the estimated work space,
    /// it is doubled and the factorization repeated (up to four times).
    pub fn factor(&mut self, values: &[f64]) -> Result<(), SolveError> {
        super::check_values(values.len(), self.values.len())?;
        self.values.copy_from_slice(values);
        self.factored = false;
        let _g = MUMPS_LOCK.lock().unwrap_or_else(|e| e.into_inner());
        for _ in 0..5 {
            let mut info2 = 0;
            // SAFETY: the handle was analysed with irn/jcn, which are alive; values has
            // nnz entries in their order.
            let info = unsafe {
                fds_mumps_factor(
                    self.handle,
                    self.values.as_mut_ptr(),
                    self.extra_workspace,
                    &mut info2,
                )
            };
            match info {
                i if i >= 0 => {
                    self.factored = true;
                    return Ok(());
                }
                -8 | -9 | -14 | -15 | -17 | -20 => self.extra_workspace *= 2,
                i => return Err(mumps_err("factorization", i, info2)),
            }
        }
        Err(SolveError::Backend {
            backend: "MUMPS",
            message: format!(
                "factorization: work space still too small at {} % extra",
                self.extra_workspace
            ),
        })
    }

    /// Solves in place for `ncols` columns (n × ncols, column major).
    pub fn solve_in_place(&mut self, rhs: &mut [f64], ncols: usize) -> Result<(), SolveError> {
        if !self.factored {
            return Err(SolveError::Numeric("solve before factorization".into()));
        }
        let n = self.structure.nrows();
        super::check_rhs(rhs.len(), n, ncols)?;
        if ncols == 0 {
            return Ok(());
        }
        let _g = MUMPS_LOCK.lock().unwrap_or_else(|e| e.into_inner());
        let mut info2 = 0;
        // SAFETY: rhs holds n × ncols values; the instance is factored.
        let info =
            unsafe { fds_mumps_solve(self.handle, rhs.as_mut_ptr(), ncols as c_int, &mut info2) };
        if info < 0 {
            return Err(mumps_err("solve", info, info2));
        }
        Ok(())
    }

    /// What MUMPS reports of the factors.
    pub fn mumps_stats(&self) -> MumpsStats {
        let (mut e, mut m, mut d, mut o, mut mr, mut f) = (0i64, 0, 0, 0, 0, 0.0);
        let _g = MUMPS_LOCK.lock().unwrap_or_else(|e| e.into_inner());
        // SAFETY: a live instance; the outputs are plain numbers.
        unsafe { fds_mumps_stats(self.handle, &mut e, &mut m, &mut d, &mut o, &mut mr, &mut f) };
        MumpsStats {
            entries: e.max(0) as usize,
            memory_mb: m.max(0) as usize,
            delayed: d.max(0) as usize,
            ordering: o,
            max_rank_memory_mb: mr.max(0) as usize,
            flops: f,
        }
    }

    /// Entries of the factors (L + U) of the last factorization, or the analysis estimate.
    pub fn fill(&self) -> Option<usize> {
        Some(self.mumps_stats().entries)
    }

    /// Whether the last factorization succeeded.
    pub fn is_factored(&self) -> bool {
        self.factored
    }

    /// The bound pattern.
    pub fn structure(&self) -> SymbolicSparseColMatRef<'_, usize> {
        self.structure.as_ref()
    }
}
