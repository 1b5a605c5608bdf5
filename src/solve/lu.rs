//! faer sparse LU with one symbolic analysis per pattern, a choice of fill-reducing column
//! ordering, and reused numeric storage.
//!
//! faer's supernodal LU bounds the structure of L and U by the Cholesky factor of
//! Qᵀ AᵀA Q (Q the column ordering), so that any row pivoting fits in the symbolic
//! structure. Its own driver (`factorize_symbolic_lu`) always picks Q with COLAMD on AᵀA;
//! this module calls faer's lower-level supernodal routines instead, so that Q can also be
//! AMD or METIS nested dissection computed on the pattern of A + Aᵀ (the step matrix is
//! structurally symmetric, where these orderings are the natural ones).

use super::SolveError;
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::perm::PermRef;
use faer::sparse::linalg::lu::supernodal::{
    factorize_supernodal_numeric_lu, factorize_supernodal_numeric_lu_scratch,
    factorize_supernodal_symbolic_lu, factorize_supernodal_symbolic_lu_scratch,
    solve_in_place_scratch, SupernodalLu, SymbolicSupernodalLu,
};
use faer::sparse::linalg::{amd, colamd, qr, SymbolicSupernodalParams};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par};
use std::fmt;
use std::str::FromStr;

/// Fill-reducing column ordering for the faer LU.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum FaerOrdering {
    /// COLAMD on AᵀA (what faer's own driver does).
    #[default]
    Colamd,
    /// Approximate minimum degree on A + Aᵀ (faer's `amd`).
    Amd,
    /// METIS nested dissection (`METIS_NodeND`) on the graph of A + Aᵀ.
    Metis,
}

impl FaerOrdering {
    /// All orderings, in the order they are listed in messages.
    pub const ALL: [FaerOrdering; 3] = [Self::Colamd, Self::Amd, Self::Metis];

    /// The name used by `FromStr`/`Display`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Colamd => "colamd",
            Self::Amd => "amd",
            Self::Metis => "metis",
        }
    }
}

impl fmt::Display for FaerOrdering {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for FaerOrdering {
    type Err = SolveError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|o| o.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| SolveError::UnknownOrdering {
                name: s.to_string(),
                known: Self::ALL.map(Self::name).join(", "),
            })
    }
}

/// A sparse LU solver bound to one sparsity pattern.
pub struct LuSolver {
    ordering: FaerOrdering,
    structure: SymbolicSparseColMat<usize>,
    /// Pattern of Aᵀ and, for each of its entries, the position of the same entry in A's
    /// value array (faer's numeric LU reads A and Aᵀ).
    at_structure: SymbolicSparseColMat<usize>,
    at_map: Vec<usize>,
    at_values: Vec<f64>,
    col_perm_fwd: Vec<usize>,
    col_perm_inv: Vec<usize>,
    row_perm_fwd: Vec<usize>,
    row_perm_inv: Vec<usize>,
    symbolic: SymbolicSupernodalLu<usize>,
    numeric: SupernodalLu<usize, f64>,
    /// Σ column counts of chol(Qᵀ AᵀA Q): the symbolic bound on nnz(L) (and on nnz(U)).
    chol_ata_nnz: usize,
    factor_mem: MemBuffer,
    solve_mem: MemBuffer,
    solve_mem_cols: usize,
    factored: bool,
}

fn mem(req: StackReq) -> Result<MemBuffer, SolveError> {
    MemBuffer::try_new(req).map_err(|e| SolveError::Symbolic(format!("{e:?}")))
}

/// Transposed pattern of `a` and, for each entry of Aᵀ (in its CSC order), the index of the
/// same entry in `a`'s value array.
fn transpose_map(
    a: SymbolicSparseColMatRef<'_, usize>,
) -> (SymbolicSparseColMat<usize>, Vec<usize>) {
    let (m, n) = (a.nrows(), a.ncols());
    let cp = a.col_ptr();
    let ri = a.row_idx();
    let nnz = cp[n];
    let mut count = vec![0usize; m + 1];
    for &r in &ri[..nnz] {
        count[r + 1] += 1;
    }
    for i in 0..m {
        count[i + 1] += count[i];
    }
    let at_ptr = count.clone();
    let mut next = count;
    let mut at_idx = vec![0usize; nnz];
    let mut map = vec![0usize; nnz];
    for j in 0..n {
        for (k, &r) in ri.iter().enumerate().take(cp[j + 1]).skip(cp[j]) {
            let dst = next[r];
            next[r] += 1;
            at_idx[dst] = j;
            map[dst] = k;
        }
    }
    // Columns of A are visited in increasing j, so rows of Aᵀ come out sorted.
    let at = SymbolicSparseColMat::new_checked(n, m, at_ptr, None, at_idx);
    (at, map)
}

/// Adjacency of the graph of A + Aᵀ without self loops, as METIS's (xadj, adjncy).
fn symmetric_graph(
    a: SymbolicSparseColMatRef<'_, usize>,
    at: SymbolicSparseColMatRef<'_, usize>,
) -> Result<(Vec<i32>, Vec<i32>), SolveError> {
    let n = a.ncols();
    let too_big = || SolveError::Symbolic("matrix too large for 32-bit METIS indices".into());
    let mut xadj = Vec::with_capacity(n + 1);
    let mut adj: Vec<i32> = Vec::with_capacity(a.col_ptr()[n] * 2);
    xadj.push(0i32);
    for j in 0..n {
        let (c1, c2) = (a.row_idx_of_col_raw(j), at.row_idx_of_col_raw(j));
        // Merge the two sorted lists (column j of A and of Aᵀ), skipping j itself.
        let (mut p, mut q) = (0, 0);
        while p < c1.len() || q < c2.len() {
            let v = match (c1.get(p), c2.get(q)) {
                (Some(&x), Some(&y)) if x == y => {
                    p += 1;
                    q += 1;
                    x
                }
                (Some(&x), Some(&y)) if x < y => {
                    p += 1;
                    x
                }
                (Some(&x), None) => {
                    p += 1;
                    x
                }
                (_, Some(&y)) => {
                    q += 1;
                    y
                }
                (None, None) => unreachable!("loop condition"),
            };
            if v != j {
                adj.push(i32::try_from(v).map_err(|_| too_big())?);
            }
        }
        xadj.push(i32::try_from(adj.len()).map_err(|_| too_big())?);
    }
    Ok((xadj, adj))
}

/// Serializes the calls into METIS (see `metis_order`).
static METIS_LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// METIS nested dissection of the graph of A + Aᵀ of a pattern: inv[old] = new.
pub(crate) fn metis_inverse_order(
    a: SymbolicSparseColMatRef<'_, usize>,
) -> Result<Vec<usize>, SolveError> {
    let (at, _) = transpose_map(a);
    Ok(metis_order(a, at.as_ref())?.1)
}

/// METIS nested dissection of the graph of A + Aᵀ: (fwd, inv) with fwd[new] = old.
fn metis_order(
    a: SymbolicSparseColMatRef<'_, usize>,
    at: SymbolicSparseColMatRef<'_, usize>,
) -> Result<(Vec<usize>, Vec<usize>), SolveError> {
    let n = a.ncols();
    let (mut xadj, mut adj) = symmetric_graph(a, at)?;
    let mut nv = n as i32;
    let mut perm = vec![0i32; n];
    let mut iperm = vec![0i32; n];
    // METIS seeds and draws from one process-wide random generator: two orderings computed
    // at once in two threads (tests, studies) interleave its draws and come out different,
    // and so do the factorizations' round-off (measured: a continued run's E_H differed in
    // the last bits from the uninterrupted one's while other tests ran). One at a time.
    let _one_at_a_time = METIS_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let mut options = [-1i32; metis_sys::METIS_NOPTIONS as usize];
    // SAFETY: METIS_SetDefaultOptions fills exactly METIS_NOPTIONS entries.
    unsafe { metis_sys::METIS_SetDefaultOptions(options.as_mut_ptr()) };
    options[metis_sys::moptions_et_METIS_OPTION_NUMBERING as usize] = 0;
    // SAFETY: xadj has n + 1 entries, adj xadj[n] entries all in 0..n, perm and iperm n
    // entries each; METIS reads the graph and writes only perm and iperm. A null vertex
    // weight array means unit weights.
    let status = unsafe {
        metis_sys::METIS_NodeND(
            &mut nv,
            xadj.as_mut_ptr(),
            adj.as_mut_ptr(),
            std::ptr::null_mut(),
            options.as_mut_ptr(),
            perm.as_mut_ptr(),
            iperm.as_mut_ptr(),
        )
    };
    if status != metis_sys::rstatus_et_METIS_OK {
        return Err(SolveError::Symbolic(format!(
            "METIS_NodeND failed (status {status})"
        )));
    }
    // METIS: row i of the permuted matrix is row perm[i] of A (perm[new] = old, faer's
    // forward array), and iperm[old] = new.
    let fwd: Vec<usize> = perm.iter().map(|&v| v as usize).collect();
    let inv: Vec<usize> = iperm.iter().map(|&v| v as usize).collect();
    Ok((fwd, inv))
}

impl LuSolver {
    /// Symbolic analysis of the pattern with faer's default ordering (COLAMD on AᵀA).
    pub fn new(structure: SymbolicSparseColMat<usize>) -> Result<Self, SolveError> {
        Self::with_ordering(structure, FaerOrdering::default())
    }

    /// Symbolic analysis of the pattern (once per run) with the given column ordering.
    pub fn with_ordering(
        structure: SymbolicSparseColMat<usize>,
        ordering: FaerOrdering,
    ) -> Result<Self, SolveError> {
        let (m, n) = (structure.nrows(), structure.ncols());
        if m != n {
            return Err(SolveError::Symbolic(format!(
                "matrix is {m} × {n}, not square"
            )));
        }
        let a = structure.as_ref();
        let nnz = a.compute_nnz();
        let (at_structure, at_map) = transpose_map(a);
        let at = at_structure.as_ref();

        let (col_perm_fwd, col_perm_inv) = match ordering {
            FaerOrdering::Colamd => {
                let (mut f, mut i) = (vec![0usize; n], vec![0usize; n]);
                let mut buf = mem(colamd::order_scratch::<usize>(m, n, nnz))?;
                colamd::order(
                    &mut f,
                    &mut i,
                    a,
                    Default::default(),
                    MemStack::new(&mut buf),
                )
                .map_err(|e| SolveError::Symbolic(format!("COLAMD: {e:?}")))?;
                (f, i)
            }
            FaerOrdering::Amd => {
                let (mut f, mut i) = (vec![0usize; n], vec![0usize; n]);
                let mut buf = mem(amd::order_scratch::<usize>(n, nnz))?;
                amd::order(
                    &mut f,
                    &mut i,
                    a,
                    Default::default(),
                    MemStack::new(&mut buf),
                )
                .map_err(|e| SolveError::Symbolic(format!("AMD: {e:?}")))?;
                (f, i)
            }
            FaerOrdering::Metis => metis_order(a, at)?,
        };
        let col_perm = PermRef::new_checked(&col_perm_fwd, &col_perm_inv, n);

        // Column elimination tree of A Q (= etree of Qᵀ AᵀA Q), its postorder, and the
        // column counts of chol(Qᵀ AᵀA Q): the bound faer's supernodal LU allocates.
        let mut etree = vec![0usize; n];
        let mut post = vec![0usize; n];
        let mut col_counts = vec![0usize; n];
        let mut min_col = vec![0usize; m];
        let scratch = StackReq::any_of(&[
            qr::col_etree_scratch::<usize>(m, n),
            qr::postorder_scratch::<usize>(n),
            qr::column_counts_aat_scratch::<usize>(m, n),
            factorize_supernodal_symbolic_lu_scratch::<usize>(m, n),
        ]);
        let mut buf = mem(scratch)?;
        let etree_ref = qr::col_etree(a, Some(col_perm), &mut etree, MemStack::new(&mut buf));
        qr::postorder(&mut post, etree_ref, MemStack::new(&mut buf));
        qr::column_counts_ata(
            &mut col_counts,
            &mut min_col,
            at,
            Some(col_perm),
            etree_ref,
            &post,
            MemStack::new(&mut buf),
        );
        let chol_ata_nnz = col_counts.iter().sum();
        let symbolic = factorize_supernodal_symbolic_lu::<usize>(
            a,
            Some(col_perm),
            &min_col,
            etree_ref,
            &col_counts,
            MemStack::new(&mut buf),
            SymbolicSupernodalParams::default(),
        )
        .map_err(|e| SolveError::Symbolic(format!("{e:?}")))?;
        drop(buf);

        let factor_mem = mem(factorize_supernodal_numeric_lu_scratch::<usize, f64>(
            &symbolic,
            Default::default(),
        ))?;
        let par = Par::rayon(0);
        let solve_mem = mem(solve_in_place_scratch::<usize, f64>(n, 2, par))?;
        Ok(Self {
            ordering,
            structure,
            at_structure,
            at_map,
            at_values: vec![0.0; nnz],
            col_perm_fwd,
            col_perm_inv,
            row_perm_fwd: vec![0; n],
            row_perm_inv: vec![0; n],
            symbolic,
            numeric: SupernodalLu::new(),
            chol_ata_nnz,
            factor_mem,
            solve_mem,
            solve_mem_cols: 2,
            factored: false,
        })
    }

    /// Numeric factorization of the matrix with these values on the bound pattern.
    pub fn factor(&mut self, values: &[f64]) -> Result<(), SolveError> {
        super::check_values(values.len(), self.at_map.len())?;
        for (v, &k) in self.at_values.iter_mut().zip(&self.at_map) {
            *v = values[k];
        }
        let a = SparseColMatRef::new(self.structure.as_ref(), values);
        let at = SparseColMatRef::new(self.at_structure.as_ref(), &self.at_values);
        let n = self.structure.ncols();
        let col_perm = PermRef::new_checked(&self.col_perm_fwd, &self.col_perm_inv, n);
        self.factored = false;
        factorize_supernodal_numeric_lu(
            &mut self.row_perm_fwd,
            &mut self.row_perm_inv,
            &mut self.numeric,
            a,
            at,
            col_perm,
            &self.symbolic,
            Par::rayon(0),
            MemStack::new(&mut self.factor_mem),
            Default::default(),
        )
        .map_err(|e| SolveError::Numeric(format!("{e:?}")))?;
        self.factored = true;
        Ok(())
    }

    /// Solves in place for the columns of `rhs` (n × ncols, column major; ncols ≤ 2 without
    /// reallocation).
    pub fn solve_in_place(&mut self, rhs: &mut [f64], ncols: usize) -> Result<(), SolveError> {
        if !self.factored {
            return Err(SolveError::Numeric("solve before factorization".into()));
        }
        let n = self.structure.nrows();
        super::check_rhs(rhs.len(), n, ncols)?;
        let par = Par::rayon(0);
        if ncols > self.solve_mem_cols {
            self.solve_mem = mem(solve_in_place_scratch::<usize, f64>(n, ncols, par))?;
            self.solve_mem_cols = ncols;
        }
        let row_perm = PermRef::new_checked(&self.row_perm_fwd, &self.row_perm_inv, n);
        let col_perm = PermRef::new_checked(&self.col_perm_fwd, &self.col_perm_inv, n);
        let mat = MatMut::from_column_major_slice_mut(rhs, n, ncols);
        self.numeric.solve_in_place_with_conj(
            row_perm,
            col_perm,
            Conj::No,
            mat,
            par,
            MemStack::new(&mut self.solve_mem),
        );
        Ok(())
    }

    /// Matrix dimension.
    pub fn dimension(&self) -> usize {
        self.structure.nrows()
    }

    /// The column ordering in use.
    pub fn ordering(&self) -> FaerOrdering {
        self.ordering
    }

    /// Symbolic bound on nnz(L + U) − n: faer allocates L and U inside the structure of
    /// chol(Qᵀ AᵀA Q), whatever row pivoting the numeric phase picks (its exact counts are
    /// not exposed).
    pub fn fill_bound(&self) -> usize {
        2 * self.chol_ata_nnz - self.dimension()
    }

    /// The sparsity pattern this solver is bound to.
    pub fn structure(&self) -> SymbolicSparseColMatRef<'_, usize> {
        self.structure.as_ref()
    }
}
