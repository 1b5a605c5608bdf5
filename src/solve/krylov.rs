//! Factorization reuse: restarted GMRES preconditioned by the last LU.
//!
//! Between steps the step matrix changes by O(τ), so an LU of an earlier step's matrix is an
//! excellent preconditioner for the current one: GMRES(m) with that LU as right
//! preconditioner reaches a relative residual of 1e−12 in a few iterations, each costing one
//! pair of triangular solves and one product with the current matrix, far less than a new
//! numeric factorization. The LU is renewed only when a solve needed more iterations than a
//! threshold (at the next [`ReusingSolver::factor`]), or at once when GMRES stagnates or
//! fails (the solve is then redone with the fresh LU).
//!
//! GMRES is written here by hand: no well-kept Rust crate offers a preconditioned,
//! restarted GMRES over faer's sparse matrices with a user-supplied preconditioner.

use super::backend::{SolverBackend, SolverKind};
use super::SolveError;
use faer::sparse::SymbolicSparseColMat;
use std::time::{Duration, Instant};

/// Parameters of the reuse strategy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReuseOptions {
    /// Target relative residual ‖b − A x‖₂ ≤ `tol` ‖b‖₂.
    pub tol: f64,
    /// Krylov dimension before a restart (the m of GMRES(m)).
    pub restart: usize,
    /// Iterations after which GMRES gives up on the old LU (the matrix is then refactored
    /// and the solve redone).
    pub max_iterations: usize,
    /// Refactor before the next step once one solve needed more iterations than this.
    pub refactor_after: usize,
    /// Also refactor before the next step when the GMRES solves since the last `factor`
    /// took longer than the last numeric factorization did (reuse no longer pays).
    pub cost_based: bool,
    /// A restart cycle that does not cut the true residual at least by this factor counts
    /// as stagnation (refactor and redo).
    pub stagnation_ratio: f64,
}

impl Default for ReuseOptions {
    fn default() -> Self {
        Self {
            tol: 1e-12,
            restart: 40,
            max_iterations: 120,
            refactor_after: 25,
            cost_based: true,
            stagnation_ratio: 0.5,
        }
    }
}

/// How the step's linear systems are solved.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct SolverConfig {
    /// The direct backend.
    pub kind: SolverKind,
    /// `None`: a fresh factorization every step and plain direct solves (bit-for-bit what
    /// the backend gives). `Some`: reuse the LU as a GMRES preconditioner.
    pub reuse: Option<ReuseOptions>,
    /// Diagonal pivot threshold for backends with threshold pivoting (see
    /// [`SolverBackend::with_pivot_threshold`]); `None`: the backend's default.
    pub pivot_threshold: Option<f64>,
}

/// What one right-hand side's solve did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SolveInfo {
    /// GMRES iterations (0 for a direct solve).
    pub iterations: usize,
    /// ‖b − A x‖ / ‖b‖ at the end (NaN when not computed: direct mode).
    pub relative_residual: f64,
    /// True if this solve had to refactor (stagnation or failure of the old LU).
    pub refactored: bool,
    /// False if even with a fresh LU the target residual was not reached (the solution is
    /// then the direct one, refined as far as GMRES got).
    pub converged: bool,
}

/// Counters over the life of a [`ReusingSolver`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ReuseStats {
    /// Numeric factorizations.
    pub factorizations: usize,
    /// Calls of `factor` that reused the old LU.
    pub reused: usize,
    /// Right-hand sides solved.
    pub solves: usize,
    /// GMRES iterations over all solves.
    pub iterations: usize,
    /// Most iterations one solve needed.
    pub max_iterations: usize,
    /// Refactorizations triggered by the iteration threshold or the cost rule.
    pub refactors_threshold: usize,
    /// Refactorizations triggered by stagnation or failure.
    pub refactors_failure: usize,
}

/// Counters of two solvers in turn (a run's steppers across remeshing events).
impl std::ops::Add for ReuseStats {
    type Output = ReuseStats;
    fn add(self, o: ReuseStats) -> ReuseStats {
        ReuseStats {
            factorizations: self.factorizations + o.factorizations,
            reused: self.reused + o.reused,
            solves: self.solves + o.solves,
            iterations: self.iterations + o.iterations,
            max_iterations: self.max_iterations.max(o.max_iterations),
            refactors_threshold: self.refactors_threshold + o.refactors_threshold,
            refactors_failure: self.refactors_failure + o.refactors_failure,
        }
    }
}

impl std::ops::AddAssign for ReuseStats {
    fn add_assign(&mut self, o: ReuseStats) {
        *self = *self + o;
    }
}

/// A direct backend whose factorization is reused across value updates, with GMRES on the
/// current matrix (see the module documentation). In direct mode (`reuse: None`) it is the
/// plain backend: factor every time, solve directly.
pub struct ReusingSolver {
    backend: SolverBackend,
    reuse: Option<ReuseOptions>,
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    values: Vec<f64>,
    has_lu: bool,
    lu_current: bool,
    refactor_pending: bool,
    /// Time of the last numeric factorization, and of the GMRES solves since `factor`.
    factor_time: Duration,
    gmres_time: Duration,
    stats: ReuseStats,
    // GMRES workspace.
    basis: Vec<f64>,
    hess: Vec<f64>,
    givens: Vec<(f64, f64)>,
    g: Vec<f64>,
    r: Vec<f64>,
    w: Vec<f64>,
    b: Vec<f64>,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

impl ReusingSolver {
    /// Symbolic analysis of `structure` for `config.kind`.
    pub fn new(
        structure: SymbolicSparseColMat<usize>,
        config: SolverConfig,
    ) -> Result<Self, SolveError> {
        let n = structure.nrows();
        let s = structure.as_ref();
        let col_ptr = s.col_ptr()[..=n].to_vec();
        let nnz = col_ptr[n];
        let row_idx = s.row_idx()[..nnz].to_vec();
        let backend =
            SolverBackend::with_pivot_threshold(config.kind, structure, config.pivot_threshold)?;
        if let Some(o) = config.reuse {
            if o.restart == 0 || o.tol.is_nan() || o.tol <= 0.0 {
                return Err(SolveError::Numeric(
                    "GMRES needs restart ≥ 1 and a positive tolerance".into(),
                ));
            }
        }
        let m = config.reuse.map_or(0, |o| o.restart);
        Ok(Self {
            backend,
            reuse: config.reuse,
            n,
            col_ptr,
            row_idx,
            values: vec![0.0; if config.reuse.is_some() { nnz } else { 0 }],
            has_lu: false,
            lu_current: false,
            refactor_pending: false,
            factor_time: Duration::ZERO,
            gmres_time: Duration::ZERO,
            stats: ReuseStats::default(),
            basis: vec![0.0; if m > 0 { (m + 1) * n } else { 0 }],
            hess: vec![0.0; (m + 1) * m],
            givens: vec![(0.0, 0.0); m],
            g: vec![0.0; m + 1],
            r: vec![0.0; if m > 0 { n } else { 0 }],
            w: vec![0.0; if m > 0 { n } else { 0 }],
            b: vec![0.0; if m > 0 { n } else { 0 }],
        })
    }

    /// The direct backend.
    pub fn backend(&self) -> &SolverBackend {
        &self.backend
    }

    /// The reuse options (`None`: direct mode).
    pub fn reuse(&self) -> Option<ReuseOptions> {
        self.reuse
    }

    /// Counters so far.
    pub fn stats(&self) -> ReuseStats {
        self.stats
    }

    /// Dimension.
    pub fn dimension(&self) -> usize {
        self.n
    }

    /// Takes the current matrix values. Direct mode factors them; reuse mode keeps the old
    /// LU unless there is none yet or the last solves asked for a refactorization.
    pub fn factor(&mut self, values: &[f64]) -> Result<(), SolveError> {
        if self.reuse.is_none() {
            self.has_lu = false;
            self.backend.factor(values)?;
            self.stats.factorizations += 1;
            self.has_lu = true;
            self.lu_current = true;
            return Ok(());
        }
        super::check_values(values.len(), self.values.len())?;
        self.values.copy_from_slice(values);
        let costly = self.reuse.is_some_and(|o| o.cost_based) && self.gmres_time > self.factor_time;
        self.gmres_time = Duration::ZERO;
        if !self.has_lu || self.refactor_pending || costly {
            if self.has_lu {
                self.stats.refactors_threshold += 1;
            }
            self.refactor()?;
        } else {
            self.lu_current = false;
            self.stats.reused += 1;
        }
        Ok(())
    }

    /// Forces a numeric factorization of the current values before the next solve.
    pub fn refactor(&mut self) -> Result<(), SolveError> {
        self.has_lu = false;
        self.refactor_pending = false;
        let t = Instant::now();
        self.backend.factor(&self.values)?;
        self.factor_time = t.elapsed();
        self.stats.factorizations += 1;
        self.has_lu = true;
        self.lu_current = true;
        Ok(())
    }

    /// Solves in place for the `ncols` columns of `rhs` (n × ncols, column major), one
    /// column at a time; returns what each column's solve did.
    pub fn solve_in_place(
        &mut self,
        rhs: &mut [f64],
        ncols: usize,
    ) -> Result<Vec<SolveInfo>, SolveError> {
        let n = self.n;
        super::check_rhs(rhs.len(), n, ncols)?;
        if !self.has_lu {
            return Err(SolveError::Numeric("solve before factorization".into()));
        }
        let mut infos = Vec::with_capacity(ncols);
        for col in rhs.chunks_exact_mut(n.max(1)).take(ncols) {
            infos.push(self.solve_one(col)?);
        }
        Ok(infos)
    }

    fn solve_one(&mut self, x: &mut [f64]) -> Result<SolveInfo, SolveError> {
        self.stats.solves += 1;
        let Some(opts) = self.reuse else {
            self.backend.solve_in_place(x, 1)?;
            return Ok(SolveInfo {
                iterations: 0,
                relative_residual: f64::NAN,
                refactored: false,
                converged: true,
            });
        };
        self.b.copy_from_slice(x);
        let t = Instant::now();
        let (mut it, mut res, mut ok) = self.gmres(x, &opts)?;
        if !self.lu_current {
            self.gmres_time += t.elapsed();
        }
        let mut refactored = false;
        if !ok && !self.lu_current {
            // The old LU does not do: factor the current matrix and solve again.
            self.stats.refactors_failure += 1;
            self.refactor()?;
            refactored = true;
            x.copy_from_slice(&self.b);
            let (it2, res2, ok2) = self.gmres(x, &opts)?;
            it += it2;
            res = res2;
            ok = ok2;
        } else if it > opts.refactor_after && !self.lu_current {
            self.refactor_pending = true;
        }
        self.stats.iterations += it;
        self.stats.max_iterations = self.stats.max_iterations.max(it);
        Ok(SolveInfo {
            iterations: it,
            relative_residual: res,
            refactored,
            converged: ok,
        })
    }

    /// y = A x with the current values.
    fn matvec(col_ptr: &[usize], row_idx: &[usize], values: &[f64], x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        for (j, &xj) in x.iter().enumerate() {
            if xj == 0.0 {
                continue;
            }
            for k in col_ptr[j]..col_ptr[j + 1] {
                y[row_idx[k]] += values[k] * xj;
            }
        }
    }

    /// r = b − A x; returns ‖r‖.
    fn residual(&mut self, x: &[f64]) -> f64 {
        Self::matvec(&self.col_ptr, &self.row_idx, &self.values, x, &mut self.r);
        for (r, b) in self.r.iter_mut().zip(&self.b) {
            *r = b - *r;
        }
        norm(&self.r)
    }

    /// Right-preconditioned GMRES(m) for A x = b (b in `self.b`, x overwritten), starting
    /// from x₀ = M⁻¹ b. Returns (iterations, relative true residual, converged).
    fn gmres(&mut self, x: &mut [f64], o: &ReuseOptions) -> Result<(usize, f64, bool), SolveError> {
        let n = self.n;
        let m = o.restart;
        let bnorm = norm(&self.b);
        if bnorm == 0.0 {
            x.iter_mut().for_each(|v| *v = 0.0);
            return Ok((0, 0.0, true));
        }
        x.copy_from_slice(&self.b);
        self.backend.solve_in_place(x, 1)?;
        let target = o.tol * bnorm;
        let mut iters = 0usize;
        let mut prev_beta = f64::INFINITY;
        loop {
            let beta = self.residual(x);
            let rel = beta / bnorm;
            if !beta.is_finite() {
                return Ok((iters, rel, false));
            }
            if beta <= target {
                return Ok((iters, rel, true));
            }
            if iters >= o.max_iterations || beta > o.stagnation_ratio * prev_beta {
                return Ok((iters, rel, false));
            }
            prev_beta = beta;
            // Arnoldi with modified Gram–Schmidt (twice, for a basis orthogonal to round-off
            // at the 1e−12 target), Givens rotations on the Hessenberg matrix.
            let (basis, hess, givens, g) = (
                &mut self.basis,
                &mut self.hess,
                &mut self.givens,
                &mut self.g,
            );
            for (v, r) in basis[..n].iter_mut().zip(&self.r) {
                *v = r / beta;
            }
            g.iter_mut().for_each(|v| *v = 0.0);
            g[0] = beta;
            let mut k = 0;
            while k < m && iters < o.max_iterations {
                let (done, rest) = basis.split_at_mut((k + 1) * n);
                let w = &mut rest[..n];
                // w = A M⁻¹ v_k
                self.w.copy_from_slice(&done[k * n..]);
                self.backend.solve_in_place(&mut self.w, 1)?;
                Self::matvec(&self.col_ptr, &self.row_idx, &self.values, &self.w, w);
                let h = &mut hess[k * (m + 1)..(k + 1) * (m + 1)];
                h.iter_mut().for_each(|v| *v = 0.0);
                for _pass in 0..2 {
                    for i in 0..=k {
                        let vi = &done[i * n..(i + 1) * n];
                        let c = dot(w, vi);
                        h[i] += c;
                        for (a, b) in w.iter_mut().zip(vi) {
                            *a -= c * b;
                        }
                    }
                }
                let hn = norm(w);
                h[k + 1] = hn;
                if hn > 0.0 {
                    w.iter_mut().for_each(|v| *v /= hn);
                }
                for (i, &(c, s)) in givens.iter().enumerate().take(k) {
                    let (a, b) = (h[i], h[i + 1]);
                    h[i] = c * a + s * b;
                    h[i + 1] = -s * a + c * b;
                }
                let (a, b) = (h[k], h[k + 1]);
                let d = a.hypot(b);
                let (c, s) = if d == 0.0 { (1.0, 0.0) } else { (a / d, b / d) };
                givens[k] = (c, s);
                h[k] = d;
                h[k + 1] = 0.0;
                g[k + 1] = -s * g[k];
                g[k] *= c;
                k += 1;
                iters += 1;
                if g[k].abs() <= 0.5 * target || hn == 0.0 || !g[k].is_finite() {
                    break;
                }
            }
            // y = H⁻¹ g (upper triangular, k × k), then x += M⁻¹ (V y).
            let mut y = g[..k].to_vec();
            for i in (0..k).rev() {
                let mut s = y[i];
                for j in i + 1..k {
                    s -= hess[j * (m + 1) + i] * y[j];
                }
                let d = hess[i * (m + 1) + i];
                y[i] = if d != 0.0 { s / d } else { 0.0 };
            }
            self.w.iter_mut().for_each(|v| *v = 0.0);
            for (i, yi) in y.iter().enumerate() {
                for (a, b) in self.w.iter_mut().zip(&basis[i * n..(i + 1) * n]) {
                    *a += yi * b;
                }
            }
            self.backend.solve_in_place(&mut self.w, 1)?;
            for (a, b) in x.iter_mut().zip(&self.w) {
                *a += b;
            }
        }
    }
}
