//! Residuals r₀…r₃ of the paper's §4.1 for a surface rotating rigidly about e_z: they test
//! whether the final state is the stationary rotating shape (method §6, with its fixes:
//! w = (x₁, −x₀, 0) about the centroid, and F_z = −ω² x_⊥ used once).
//!
//! r₀ = ‖u·ν‖, r₁ = ‖u − ω w‖, r₂ = ‖P F_z + ∇_S p‖,
//! r₃ = ‖F_z·ν + p H − (1/Be)(−Δ_S H − H β)‖, with Δ_S H by an L² projection.

use crate::assembly::scalar::{assemble_scalar, DegenerateElement};
use crate::fe::geometry::{dot, ElementGeometry, ReferenceElement};
use crate::mesh::Surface;
use crate::scheme::State;
use crate::solve::{LuSolver, SolveError};
use serde::Serialize;

/// The four residuals and the ω they were evaluated with.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct KillingResiduals {
    /// ω.
    pub omega: f64,
    /// ‖u·ν‖.
    pub r0: f64,
    /// ‖u − ω w‖.
    pub r1: f64,
    /// ‖P F_z + ∇_S p‖.
    pub r2: f64,
    /// ‖F_z·ν + pH − (1/Be)(−Δ_S H − Hβ)‖.
    pub r3: f64,
}

/// Errors of the residual evaluation.
#[derive(Debug, thiserror::Error)]
pub enum KillingError {
    /// Inverted element.
    #[error(transparent)]
    Degenerate(#[from] DegenerateElement),
    /// Mass solve.
    #[error(transparent)]
    Solve(#[from] SolveError),
}

/// Evaluates r₀…r₃ for rotation rate `omega` about the area centroid `c`.
pub fn killing_residuals(
    surface: &Surface,
    re: &ReferenceElement,
    state: &State,
    omega: f64,
    c: [f64; 3],
    be: f64,
) -> Result<KillingResiduals, KillingError> {
    let m = assemble_scalar(surface, re)?;
    let n = m.pattern.n;
    let mut lap = vec![0.0; n];
    m.pattern.mul_vec(&m.stiffness, &state.h, &mut lap);
    lap.iter_mut().for_each(|v| *v = -*v);
    let mut lu = LuSolver::new(m.pattern.symbolic())?;
    lu.factor(&m.mass)?;
    lu.solve_in_place(&mut lap, 1)?;
    let nl = re.n_nodes();
    let pvals: Vec<Vec<f64>> = re
        .basis
        .nodes()
        .iter()
        .map(|&x| re.pressure_basis.eval(x).values)
        .collect();
    let mut r = [0.0; 4];
    let mut nodes = Vec::new();
    for e in 0..surface.n_cells() {
        surface.cell_nodes(e, &mut nodes);
        let geo = ElementGeometry::compute(re, &nodes).ok_or(DegenerateElement { element: e })?;
        let cell = surface.velocity.cell(e);
        let pcell = surface.pressure.cell(e);
        // p at the element's P_k nodes (P_{k−1} ⊂ P_k, so this is exact).
        let p_at: Vec<f64> = (0..nl)
            .map(|a| {
                pcell
                    .iter()
                    .enumerate()
                    .map(|(b, &g)| pvals[a][b] * state.p[g])
                    .sum()
            })
            .collect();
        for (q, g) in geo.points.iter().enumerate() {
            let phi = &re.evals[q].values;
            let (mut u, mut h, mut lh, mut p, mut gp) = ([0.0; 3], 0.0, 0.0, 0.0, [0.0; 3]);
            for a in 0..nl {
                for i in 0..3 {
                    u[i] += phi[a] * state.u[cell[a]][i];
                    gp[i] += p_at[a] * g.grads[a][i];
                }
                h += phi[a] * state.h[cell[a]];
                lh += phi[a] * lap[cell[a]];
                p += phi[a] * p_at[a];
            }
            let xr = [g.x[0] - c[0], g.x[1] - c[1], g.x[2] - c[2]];
            let w = [xr[1], -xr[0], 0.0];
            let fz = [-omega * omega * xr[0], -omega * omega * xr[1], 0.0];
            let un = dot(u, g.normal);
            r[0] += g.da * un * un;
            let d1 = [
                u[0] - omega * w[0],
                u[1] - omega * w[1],
                u[2] - omega * w[2],
            ];
            r[1] += g.da * dot(d1, d1);
            let fn_ = dot(fz, g.normal);
            let pf = [
                fz[0] - fn_ * g.normal[0],
                fz[1] - fn_ * g.normal[1],
                fz[2] - fn_ * g.normal[2],
            ];
            let d2 = [pf[0] + gp[0], pf[1] + gp[1], pf[2] + gp[2]];
            r[2] += g.da * dot(d2, d2);
            let d3 = fn_ + p * h - (-lh - h * g.beta) / be;
            r[3] += g.da * d3 * d3;
        }
    }
    Ok(KillingResiduals {
        omega,
        r0: r[0].sqrt(),
        r1: r[1].sqrt(),
        r2: r[2].sqrt(),
        r3: r[3].sqrt(),
    })
}
