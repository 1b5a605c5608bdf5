//! The interchangeable direct backends behind one factor/solve API.

use super::lu::{FaerOrdering, LuSolver};
use super::SolveError;
use faer::sparse::{SymbolicSparseColMat, SymbolicSparseColMatRef};
use std::fmt;
use std::str::FromStr;

/// Which direct solver factors the step matrix.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum SolverKind {
    /// faer's supernodal LU with its own ordering, COLAMD on AᵀA (`faer`).
    Faer,
    /// faer's supernodal LU, columns ordered by AMD on A + Aᵀ (`faer-amd`).
    FaerAmd,
    /// faer's supernodal LU, columns ordered by METIS nested dissection on A + Aᵀ
    /// (`faer-metis`; METIS is built from source by the `metis-sys` crate).
    FaerMetis,
    /// UMFPACK (SuiteSparse), symmetric strategy, METIS ordering (`umfpack`; cargo feature
    /// `umfpack`).
    Umfpack,
    /// UMFPACK with its default ordering, AMD on the symmetric strategy (`umfpack-amd`;
    /// cargo feature `umfpack`).
    UmfpackAmd,
    /// MUMPS, multifrontal LU with threshold pivoting, in a METIS nested-dissection order
    /// of A + Aᵀ (`mumps`; cargo feature `mumps`, on by default, and the system's
    /// libmumps-seq-dev).
    Mumps,
    /// MUMPS in its own PORD order of A + Aᵀ (`mumps-pord`; the default until METIS, kept
    /// to compare orderings).
    MumpsPord,
}

impl SolverKind {
    /// Every known kind, in the order messages list them.
    pub const ALL: [SolverKind; 7] = [
        Self::Mumps,
        Self::MumpsPord,
        Self::Faer,
        Self::FaerAmd,
        Self::FaerMetis,
        Self::Umfpack,
        Self::UmfpackAmd,
    ];

    /// The name `FromStr` and `Display` use.
    pub fn name(self) -> &'static str {
        match self {
            Self::Faer => "faer",
            Self::FaerAmd => "faer-amd",
            Self::FaerMetis => "faer-metis",
            Self::Umfpack => "umfpack",
            Self::UmfpackAmd => "umfpack-amd",
            Self::Mumps => "mumps",
            Self::MumpsPord => "mumps-pord",
        }
    }

    /// The cargo feature a kind needs, if any.
    pub fn feature(self) -> Option<&'static str> {
        match self {
            Self::Faer | Self::FaerAmd | Self::FaerMetis => None,
            Self::Umfpack | Self::UmfpackAmd => Some("umfpack"),
            Self::Mumps | Self::MumpsPord => Some("mumps"),
        }
    }

    /// Whether this build includes the kind (MUMPS: the feature is on and build.rs found
    /// the library).
    pub fn is_available(self) -> bool {
        match self {
            Self::Umfpack | Self::UmfpackAmd => cfg!(feature = "umfpack"),
            Self::Mumps | Self::MumpsPord => cfg!(fds_mumps),
            _ => true,
        }
    }

    /// What `auto` means: the fastest backend this build has, as measured by
    /// `cargo bench --bench solve` (docs/results/solver.md): MUMPS where it is linked, else faer's LU.
    pub fn preferred() -> SolverKind {
        if Self::Mumps.is_available() {
            Self::Mumps
        } else {
            Self::Faer
        }
    }

    /// The kinds this build includes.
    pub fn available() -> Vec<SolverKind> {
        Self::ALL.into_iter().filter(|k| k.is_available()).collect()
    }

    fn faer_ordering(self) -> Option<FaerOrdering> {
        match self {
            Self::Faer => Some(FaerOrdering::Colamd),
            Self::FaerAmd => Some(FaerOrdering::Amd),
            Self::FaerMetis => Some(FaerOrdering::Metis),
            Self::Umfpack | Self::UmfpackAmd | Self::Mumps | Self::MumpsPord => None,
        }
    }
}

/// The default is [`SolverKind::preferred`], the fastest backend of this build.
impl Default for SolverKind {
    fn default() -> Self {
        Self::preferred()
    }
}

impl fmt::Display for SolverKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for SolverKind {
    type Err = SolveError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s.trim().eq_ignore_ascii_case("auto") {
            return Ok(Self::preferred());
        }
        Self::ALL
            .into_iter()
            .find(|k| k.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| SolveError::UnknownSolver {
                name: s.to_string(),
                known: std::iter::once("auto".to_string())
                    .chain(Self::ALL.iter().map(|k| match k.feature() {
                        Some(f) if !k.is_available() => format!("{k} (needs feature {f})"),
                        _ => k.to_string(),
                    }))
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }
}

/// Written as its name (`mumps`, `faer`, …) in config files and summaries.
impl serde::Serialize for SolverKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

/// Read from a name as [`FromStr`] takes it (`auto` resolves to [`SolverKind::preferred`]).
impl<'de> serde::Deserialize<'de> for SolverKind {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

/// What a backend tells about its factorization.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FactorStats {
    /// Dimension.
    pub n: usize,
    /// Stored entries of A.
    pub nnz: usize,
    /// nnz(L + U) (counting the diagonal once), where the backend exposes it.
    pub fill: Option<usize>,
    /// True when `fill` is the symbolic upper bound rather than the count of the last
    /// factorization (faer allocates inside the bound of chol(AᵀA)).
    pub fill_is_bound: bool,
    /// What MUMPS reports of its last factorization (flops, memory in all and per rank).
    #[cfg(fds_mumps)]
    pub mumps: Option<super::mumps::MumpsStats>,
}

enum Inner {
    Faer(Box<LuSolver>),
    #[cfg(feature = "umfpack")]
    Umfpack(Box<super::umfpack::UmfpackSolver>),
    #[cfg(fds_mumps)]
    Mumps(Box<super::mumps::MumpsSolver>),
}

/// A direct solver of one of the [`SolverKind`]s, bound to one sparsity pattern: symbolic
/// analysis in [`SolverBackend::new`], numeric factorization per step in
/// [`SolverBackend::factor`], solves in [`SolverBackend::solve_in_place`].
pub struct SolverBackend {
    kind: SolverKind,
    inner: Inner,
}

impl SolverBackend {
    /// Symbolic analysis of `structure` for `kind`.
    pub fn new(
        kind: SolverKind,
        structure: SymbolicSparseColMat<usize>,
    ) -> Result<Self, SolveError> {
        Self::with_pivot_threshold(kind, structure, None)
    }

    /// As [`SolverBackend::new`], with a diagonal pivot threshold for the backends that do
    /// threshold pivoting (UMFPACK: its symmetric pivot tolerance, default 0.001). faer
    /// ignores it: its supernodal LU pivots by largest magnitude inside a structure fixed
    /// by the symbolic analysis, so the threshold could not change its fill anyway.
    pub fn with_pivot_threshold(
        kind: SolverKind,
        structure: SymbolicSparseColMat<usize>,
        pivot_threshold: Option<f64>,
    ) -> Result<Self, SolveError> {
        if let Some(t) = pivot_threshold {
            if !(0.0..=1.0).contains(&t) {
                return Err(SolveError::Symbolic(format!(
                    "pivot threshold {t} is not in [0, 1]"
                )));
            }
        }
        if let Some(o) = kind.faer_ordering() {
            return Ok(Self {
                kind,
                inner: Inner::Faer(Box::new(LuSolver::with_ordering(structure, o)?)),
            });
        }
        if matches!(kind, SolverKind::Mumps | SolverKind::MumpsPord) {
            #[cfg(fds_mumps)]
            return Ok(Self {
                kind,
                inner: Inner::Mumps(Box::new(super::mumps::MumpsSolver::with_ordering(
                    structure,
                    kind == SolverKind::Mumps,
                )?)),
            });
            #[cfg(not(fds_mumps))]
            return Err(SolveError::Unavailable {
                kind,
                feature: "mumps",
            });
        }
        #[cfg(feature = "umfpack")]
        {
            let metis = kind == SolverKind::Umfpack;
            Ok(Self {
                kind,
                inner: Inner::Umfpack(Box::new(super::umfpack::UmfpackSolver::new(
                    structure,
                    metis,
                    pivot_threshold,
                )?)),
            })
        }
        #[cfg(not(feature = "umfpack"))]
        {
            drop((structure, pivot_threshold));
            Err(SolveError::Unavailable {
                kind,
                feature: kind.feature().unwrap_or("umfpack"),
            })
        }
    }

    /// The kind of this backend.
    pub fn kind(&self) -> SolverKind {
        self.kind
    }

    /// Numeric factorization of the matrix with these values (in the order of the bound
    /// pattern's entries).
    pub fn factor(&mut self, values: &[f64]) -> Result<(), SolveError> {
        match &mut self.inner {
            Inner::Faer(s) => s.factor(values),
            #[cfg(feature = "umfpack")]
            Inner::Umfpack(s) => s.factor(values),
            #[cfg(fds_mumps)]
            Inner::Mumps(s) => s.factor(values),
        }
    }

    /// Solves in place for the `ncols` columns of `rhs` (n × ncols, column major).
    pub fn solve_in_place(&mut self, rhs: &mut [f64], ncols: usize) -> Result<(), SolveError> {
        match &mut self.inner {
            Inner::Faer(s) => s.solve_in_place(rhs, ncols),
            #[cfg(feature = "umfpack")]
            Inner::Umfpack(s) => s.solve_in_place(rhs, ncols),
            #[cfg(fds_mumps)]
            Inner::Mumps(s) => s.solve_in_place(rhs, ncols),
        }
    }

    /// The pattern this backend is bound to.
    pub fn structure(&self) -> SymbolicSparseColMatRef<'_, usize> {
        match &self.inner {
            Inner::Faer(s) => s.structure(),
            #[cfg(feature = "umfpack")]
            Inner::Umfpack(s) => s.structure(),
            #[cfg(fds_mumps)]
            Inner::Mumps(s) => s.structure(),
        }
    }

    /// Dimension of the matrix.
    pub fn dimension(&self) -> usize {
        self.structure().nrows()
    }

    /// Sizes of the matrix and (where exposed) of its factors.
    pub fn stats(&self) -> FactorStats {
        let s = self.structure();
        let (n, nnz) = (s.nrows(), s.compute_nnz());
        match &self.inner {
            Inner::Faer(lu) => FactorStats {
                n,
                nnz,
                fill: Some(lu.fill_bound()),
                fill_is_bound: true,
                #[cfg(fds_mumps)]
                mumps: None,
            },
            #[cfg(feature = "umfpack")]
            Inner::Umfpack(u) => FactorStats {
                n,
                nnz,
                fill: u.fill(),
                fill_is_bound: false,
                #[cfg(fds_mumps)]
                mumps: None,
            },
            #[cfg(fds_mumps)]
            Inner::Mumps(m) => FactorStats {
                n,
                nnz,
                fill: m.fill(),
                fill_is_bound: !m.is_factored(),
                mumps: Some(m.mumps_stats()),
            },
        }
    }
}
