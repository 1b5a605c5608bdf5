//! The discrete mean curvature with Y = 0 (method §6, issue item 5):
//! the vector curvature κ ∈ V_k³ from (κ, Z) = −(∇_S X, ∇_S Z) (so κ ≈ Δ_S X = H ν),
//! then H ∈ V_k as the L² projection of κ·ν (ν is discontinuous, so it is taken
//! element-wise inside the integral).

use crate::assembly::layout::FIELDS;
use crate::assembly::pattern::Pattern;
use crate::assembly::scalar::{
    assemble_scalar_on, scalar_pattern, DegenerateElement, ScalarMatrices,
};
use crate::fe::geometry::{ElementGeometry, ReferenceElement};
use crate::mesh::Surface;
use crate::solve::{SolveError, SolverBackend, SolverKind};
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{MatMut, Side};
use rayon::prelude::*;

/// Errors of the curvature computation.
#[derive(Debug, thiserror::Error)]
pub enum CurvatureError {
    /// An element is inverted.
    #[error(transparent)]
    Degenerate(#[from] DegenerateElement),
    /// The mass solve failed.
    #[error(transparent)]
    Solve(#[from] SolveError),
    /// A GPU element loop failed.
    #[error("GPU assembly: {0}")]
    Gpu(String),
}

impl From<crate::assembly::element_loop::ElementLoopError> for CurvatureError {
    fn from(e: crate::assembly::element_loop::ElementLoopError) -> Self {
        use crate::assembly::element_loop::ElementLoopError;
        match e {
            ElementLoopError::Degenerate(d) => CurvatureError::Degenerate(d),
            ElementLoopError::Gpu(m) => CurvatureError::Gpu(m),
        }
    }
}

/// Nodal values of the discrete mean curvature H (≈ −2 on the unit sphere).
pub fn discrete_mean_curvature(
    surface: &Surface,
    re: &ReferenceElement,
) -> Result<Vec<f64>, CurvatureError> {
    MeanCurvature::default().compute(surface, re)
}

/// [`discrete_mean_curvature`] of the successive surfaces of a run. The pattern of M and S
/// and the symbolic Cholesky analysis of M belong to the triangulation, so they are made
/// once per triangulation (between two remeshing events), not once per step: the adaptive
/// runs' energy law evaluates the surface's own E_H after every step. M is symmetric
/// positive definite, so it is factored by sparse Cholesky (faer's LLᵀ, AMD order), not by
/// the step's pivoting LU: with a fresh LU per step this took 0.10 s of a 0.97 s bunny:5k
/// step, the LU's numeric factorization 0.05–0.08 s of it (measured, docs/results/solver.md).
#[derive(Default)]
pub struct MeanCurvature {
    /// The analysis of the last triangulation seen.
    cached: Option<Analysis>,
}

/// What belongs to one triangulation: the pattern of M and S on it (and its faer structure),
/// and the symbolic Cholesky analysis of M.
struct Analysis {
    triangles: Vec<[usize; 3]>,
    order: usize,
    pattern: Pattern,
    structure: SymbolicSparseColMat<usize>,
    llt: SymbolicLlt<usize>,
}

impl MeanCurvature {
    /// Nodal values of the discrete mean curvature H of `surface`.
    pub fn compute(
        &mut self,
        surface: &Surface,
        re: &ReferenceElement,
    ) -> Result<Vec<f64>, CurvatureError> {
        let same = self.cached.as_ref().is_some_and(|a| {
            a.order == surface.order()
                && a.triangles.as_slice() == surface.flat.triangles.as_slice()
        });
        let mut a = match self.cached.take() {
            Some(a) if same => a,
            _ => {
                let pattern = scalar_pattern(surface, re);
                let structure = pattern.symbolic();
                let llt = SymbolicLlt::try_new(structure.as_ref(), Side::Lower)
                    .map_err(|e| SolveError::Symbolic(format!("{e:?}")))?;
                Analysis {
                    triangles: surface.flat.triangles.clone(),
                    order: surface.order(),
                    pattern,
                    structure,
                    llt,
                }
            }
        };
        let m = assemble_scalar_on(surface, re, a.pattern)?;
        let factor = Llt::try_new_with_symbolic(
            a.llt.clone(),
            SparseColMatRef::new(a.structure.as_ref(), &m.mass),
            Side::Lower,
        )
        .map_err(|e| SolveError::Numeric(format!("mass matrix: {e:?}")))?;
        let h = mean_curvature_from(surface, re, &m, |b: &mut [f64], ncols: usize| {
            let n = b.len() / ncols;
            factor.solve_in_place(MatMut::from_column_major_slice_mut(b, n, ncols));
        });
        a.pattern = m.pattern;
        self.cached = Some(a);
        h
    }
}

/// H from assembled M and S, `solve` applying M⁻¹ to column-major right-hand sides.
fn mean_curvature_from(
    surface: &Surface,
    re: &ReferenceElement,
    m: &ScalarMatrices,
    mut solve: impl FnMut(&mut [f64], usize),
) -> Result<Vec<f64>, CurvatureError> {
    let n = m.pattern.n;
    // κ_i = −M⁻¹ S X_i.
    let mut kappa = vec![0.0; 3 * n];
    let mut xi = vec![0.0; n];
    let mut sx = vec![0.0; n];
    for c in 0..3 {
        for (j, x) in xi.iter_mut().enumerate() {
            *x = surface.nodes[j][c];
        }
        m.pattern.mul_vec(&m.stiffness, &xi, &mut sx);
        for j in 0..n {
            kappa[c * n + j] = -sx[j];
        }
    }
    solve(&mut kappa, 3);
    // (H, h) = (κ·ν, h).
    let nl = re.n_nodes();
    // Element by element in parallel, summed into rhs in element order (deterministic).
    let local: Result<Vec<Vec<f64>>, DegenerateElement> = (0..surface.n_cells())
        .into_par_iter()
        .map_init(Vec::new, |nodes, e| {
            surface.cell_nodes(e, nodes);
            let geo =
                ElementGeometry::compute(re, nodes).ok_or(DegenerateElement { element: e })?;
            let cell = surface.velocity.cell(e);
            let mut out = vec![0.0; nl];
            for (q, g) in geo.points.iter().enumerate() {
                let phi = &re.evals[q].values;
                let mut k = [0.0; 3];
                for a in 0..nl {
                    for (c, kc) in k.iter_mut().enumerate() {
                        *kc += phi[a] * kappa[c * n + cell[a]];
                    }
                }
                let kn = k[0] * g.normal[0] + k[1] * g.normal[1] + k[2] * g.normal[2];
                for (a, o) in out.iter_mut().enumerate() {
                    *o += g.da * kn * phi[a];
                }
            }
            Ok(out)
        })
        .collect();
    let mut rhs = vec![0.0; n];
    for (e, out) in local?.iter().enumerate() {
        for (&i, v) in surface.velocity.cell(e).iter().zip(out) {
            rhs[i] += v;
        }
    }
    solve(&mut rhs, 1);
    Ok(rhs)
}

/// The mean curvature of the scheme itself at t = 0: (N) and (K) of method §5 with u = 0, i.e.
/// find H ∈ V_k and a tangential Y ∈ V_k³ with (Y·ν, h) = 0 and
/// Σ_i (H ν_i, Z_i) + (∇_S Y_i, ∇_S Z_i) = −Σ_i (∇_S X_i, ∇_S Z_i).
/// This is the H that the first step would return for τ → 0, so E_H(0) computed from it is
/// the same discrete quantity as E_H(t) later (the projected curvature of
/// [`discrete_mean_curvature`] is not: on a flat-faceted mesh the two differ by a factor).
/// `drag` is the rate form's 1/(Dτ) (`--mesh-diffusivity D`), 0 for the paper's (K): with
/// it the first step keeps the nodes in place, and H(0) must not include BGN's jump either.
pub fn bgn_mean_curvature(
    surface: &Surface,
    re: &ReferenceElement,
    drag: f64,
) -> Result<Vec<f64>, CurvatureError> {
    Ok(bgn_system_with(surface, re, NormalForm::Consistent, drag)?.0)
}

/// How the products (H ν, Z) of (K) and (Y·ν, h) of (N) are integrated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NormalForm {
    /// As method §5: consistent mass, the element normal ν at each quadrature point.
    Consistent,
    /// BGN's P1 structure carried to P_k, as an experiment: HRZ-lumped mass (the element
    /// mass diagonal scaled to the element area; positive for k = 2, 3, unlike row sums)
    /// and the nodal normal, so (K) asks at each node that Δ_h X be parallel to it.
    LumpedNodal,
}

/// The (N)+(K) system with u = 0: returns H and the tangential redistribution Y.
pub fn bgn_system(
    surface: &Surface,
    re: &ReferenceElement,
) -> Result<(Vec<f64>, Vec<crate::fe::geometry::Vec3>), CurvatureError> {
    bgn_system_with(surface, re, NormalForm::Consistent, 0.0)
}

/// As [`bgn_system`], with the normal products integrated as `form` says and `drag` (Y, Z)
/// added to (K) (the rate form of BGN with u = 0; 0 for the paper's (K)).
///
/// The entries are the time step's own: the element loop evaluates the step kernel with
/// u^n = v^n = 0, τ = 1 (so its rate-form coefficient is `drag`) and Re = Be = ∞ (no
/// viscous or bending part in the velocity rows), and the (N) and (K) blocks of H and Y are
/// taken from it into a system of 4 unknowns per node (H, Y₀, Y₁, Y₂).
pub fn bgn_system_with(
    surface: &Surface,
    re: &ReferenceElement,
    form: NormalForm,
    drag: f64,
) -> Result<(Vec<f64>, Vec<crate::fe::geometry::Vec3>), CurvatureError> {
    use crate::assembly::element_loop::{CpuElementLoop, ElementLoop};
    use crate::assembly::layout::{field, pair, PAIR_ENTRIES, PAIR_TABLE};
    use crate::assembly::pattern::Pattern;
    use crate::assembly::step::{KernelParams, StepLayout};
    let nl = re.n_nodes();
    let nd = 4 * nl;
    let n = 4 * surface.velocity.n_nodes;
    let dof = |e: usize, d: usize| 4 * surface.velocity.cell(e)[d / 4] + d % 4;
    let pattern = Pattern::build(n, surface.n_cells(), nd * nd, |e, l| {
        (dof(e, l / nd), dof(e, l % nd))
    });
    let normals = match form {
        NormalForm::Consistent => Vec::new(),
        NormalForm::LumpedNodal => crate::measure::nodal_normals(surface, re),
    };
    let mut elements = CpuElementLoop::new(re, &surface.velocity.cells);
    let rest = vec![[0.0; 3]; surface.velocity.n_nodes];
    let params = KernelParams {
        bdf2: None,
        tau: 1.0,
        re: f64::INFINITY,
        be: f64::INFINITY,
        convection: false,
        mesh_drag: drag,
    };
    elements.evaluate(&surface.nodes, &rest, &rest, params)?;
    let layout = StepLayout::new(re);
    let (lm, ld) = (layout.len(), layout.local_dofs());
    // H and Y_i of the step's node unknowns → 0 and 1 + i here; u has no place (u = 0).
    let local = |f: usize| match f {
        field::H => Some(0),
        f if f >= field::Y => Some(1 + f - field::Y),
        _ => None,
    };
    let mut ev = vec![0.0; surface.n_cells() * nd * nd];
    let mut rhs = vec![0.0; n];
    for e in 0..surface.n_cells() {
        let step = &elements.element_matrix()[e * lm..(e + 1) * lm];
        let load = &elements.element_rhs()[e * ld..(e + 1) * ld];
        let a = &mut ev[e * nd * nd..(e + 1) * nd * nd];
        for ta in 0..nl {
            for tb in 0..nl {
                let entries =
                    &step[(ta * nl + tb) * PAIR_ENTRIES..(ta * nl + tb + 1) * PAIR_ENTRIES];
                for (entry, &v) in PAIR_TABLE.iter().zip(entries) {
                    let (fr, fc) = entry.fields();
                    let (Some(r), Some(c)) = (local(fr), local(fc)) else {
                        continue;
                    };
                    // The lumped form replaces the ν products (N), (K) by nodal ones below.
                    if form == NormalForm::LumpedNodal && (r == 0 || c == 0) {
                        continue;
                    }
                    a[(4 * ta + r) * nd + 4 * tb + c] += v;
                }
            }
            for i in 0..3 {
                rhs[dof(e, 4 * ta + 1 + i)] += load[FIELDS * ta + field::Y + i];
            }
        }
        if form == NormalForm::LumpedNodal {
            // HRZ lumping: the mass diagonal (the u₀–u₀ entries, pure mass with Re = ∞),
            // scaled to the element area (the sum of all mass entries).
            let mass = |ta: usize, tb: usize| step[(ta * nl + tb) * PAIR_ENTRIES + pair::UU[0][0]];
            let area: f64 = (0..nl)
                .flat_map(|ta| (0..nl).map(move |tb| (ta, tb)))
                .map(|(ta, tb)| mass(ta, tb))
                .sum();
            let diag: f64 = (0..nl).map(|ta| mass(ta, ta)).sum();
            let scale = area / diag;
            for (ta, &g) in surface.velocity.cell(e).iter().enumerate() {
                let m = mass(ta, ta) * scale;
                for i in 0..3 {
                    a[(4 * ta) * nd + 4 * ta + 1 + i] += m * normals[g][i];
                    a[(4 * ta + 1 + i) * nd + 4 * ta] += m * normals[g][i];
                }
            }
        }
    }
    let mut values = vec![0.0; pattern.nnz()];
    pattern.scatter(&ev, &mut values);
    // Zero (N) diagonal: the preferred backend (MUMPS pivots within the A + Aᵀ ordering).
    let mut lu = SolverBackend::new(SolverKind::preferred(), pattern.symbolic())?;
    lu.factor(&values)?;
    lu.solve_in_place(&mut rhs, 1)?;
    let nv = surface.velocity.n_nodes;
    Ok((
        (0..nv).map(|g| rhs[4 * g]).collect(),
        (0..nv)
            .map(|g| [rhs[4 * g + 1], rhs[4 * g + 2], rhs[4 * g + 3]])
            .collect(),
    ))
}

/// Moves the nodes `sweeps` times by the BGN redistribution Y of [`bgn_system`] (a
/// tangential reparametrization), projecting back onto the exact surface when it is known
/// and `project` is set, so a run can start from a mesh in BGN equilibrium instead of
/// paying the first-step kick of method §9. Without projection the nodes stay on the
/// discrete surface, where the sweeps converge (slowly) to the scheme's own equilibrium.
pub fn redistribute(
    surface: &mut Surface,
    re: &ReferenceElement,
    sweeps: usize,
    project: bool,
) -> Result<(), CurvatureError> {
    for _ in 0..sweeps {
        let (_, y) = bgn_system(surface, re)?;
        for (x, d) in surface.nodes.iter_mut().zip(&y) {
            let p = [x[0] + d[0], x[1] + d[1], x[2] + d[2]];
            *x = match surface.exact {
                Some(ex) if project => ex.lift(p),
                _ => p,
            };
        }
    }
    Ok(())
}
