//! The discrete mean curvature with Y = 0 (SPEC §6, issue item 5):
//! the vector curvature κ ∈ V_k³ from (κ, Z) = −(∇_S X, ∇_S Z) (so κ ≈ Δ_S X = H ν),
//! then H ∈ V_k as the L² projection of κ·ν (ν is discontinuous, so it is taken
//! element-wise inside the integral).

use crate::assembly::scalar::{assemble_scalar, DegenerateElement, ScalarMatrices};
use crate::fe::geometry::{ElementGeometry, ReferenceElement};
use crate::mesh::Surface;
use crate::solve::{LuSolver, SolveError};

/// Errors of the curvature computation.
#[derive(Debug, thiserror::Error)]
pub enum CurvatureError {
    /// An element is inverted.
    #[error(transparent)]
    Degenerate(#[from] DegenerateElement),
    /// The mass solve failed.
    #[error(transparent)]
    Solve(#[from] SolveError),
}

/// Nodal values of the discrete mean curvature H (≈ −2 on the unit sphere).
pub fn discrete_mean_curvature(
    surface: &Surface,
    re: &ReferenceElement,
) -> Result<Vec<f64>, CurvatureError> {
    let m = assemble_scalar(surface, re)?;
    mean_curvature_with(surface, re, &m)
}

/// As [`discrete_mean_curvature`], reusing assembled scalar matrices.
pub fn mean_curvature_with(
    surface: &Surface,
    re: &ReferenceElement,
    m: &ScalarMatrices,
) -> Result<Vec<f64>, CurvatureError> {
    let n = m.pattern.n;
    let mut lu = LuSolver::new(m.pattern.symbolic())?;
    lu.factor(&m.mass)?;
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
    lu.solve_in_place(&mut kappa, 3)?;
    // (H, h) = (κ·ν, h).
    let nl = re.n_nodes();
    let mut rhs = vec![0.0; n];
    let mut nodes = Vec::new();
    for e in 0..surface.n_cells() {
        surface.cell_nodes(e, &mut nodes);
        let geo = ElementGeometry::compute(re, &nodes).ok_or(DegenerateElement { element: e })?;
        let cell = surface.velocity.cell(e);
        for (q, g) in geo.points.iter().enumerate() {
            let phi = &re.evals[q].values;
            let mut k = [0.0; 3];
            for a in 0..nl {
                for (c, kc) in k.iter_mut().enumerate() {
                    *kc += phi[a] * kappa[c * n + cell[a]];
                }
            }
            let kn = k[0] * g.normal[0] + k[1] * g.normal[1] + k[2] * g.normal[2];
            for a in 0..nl {
                rhs[cell[a]] += g.da * kn * phi[a];
            }
        }
    }
    lu.solve_in_place(&mut rhs, 1)?;
    Ok(rhs)
}
