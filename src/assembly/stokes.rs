//! The stationary surface Stokes-type problem (M)+(D) without time derivative, used to verify
//! the Taylor–Hood discretization: (u, φ) + (2/Re)(σ(u), ∇_P φ) − (p, div_P φ) = (f, φ),
//! (div_P u, q) = (g, q), with full 3D velocity and no constraint on p (SPEC §9).
//!
//! Unknowns: u interleaved (3 per P_k node), then p (one per P_{k−1} node).

use super::pattern::Pattern;
use super::scalar::DegenerateElement;
use crate::fe::geometry::{dot, ElementGeometry, ReferenceElement, Vec3};
use crate::mesh::Surface;
use rayon::prelude::*;

/// Assembled stationary Stokes system.
pub struct StokesSystem {
    /// Pattern with dense local coupling.
    pub pattern: Pattern,
    /// Matrix values.
    pub values: Vec<f64>,
    /// Right-hand side.
    pub rhs: Vec<f64>,
    /// Number of velocity nodes.
    pub n_velocity_nodes: usize,
}

/// Local dof list of element e: 3 per velocity node (interleaved), then pressure nodes.
fn local_dofs(surface: &Surface, e: usize, out: &mut Vec<usize>) {
    out.clear();
    let nv = surface.velocity.n_nodes;
    for &g in surface.velocity.cell(e) {
        out.extend([3 * g, 3 * g + 1, 3 * g + 2]);
    }
    out.extend(surface.pressure.cell(e).iter().map(|&g| 3 * nv + g));
}

/// Assembles the system for Reynolds number `re_num`, force f and divergence data g.
pub fn assemble_stokes(
    surface: &Surface,
    re: &ReferenceElement,
    re_num: f64,
    force: &(dyn Fn(Vec3) -> Vec3 + Sync),
    div_data: &(dyn Fn(Vec3) -> f64 + Sync),
) -> Result<StokesSystem, DegenerateElement> {
    let nl = re.n_nodes();
    let np = re.n_pressure_nodes();
    let nd = 3 * nl + np;
    let nv = surface.velocity.n_nodes;
    let n = 3 * nv + surface.pressure.n_nodes;
    let pattern = Pattern::build(n, surface.n_cells(), nd * nd, |e, l| {
        let mut d = Vec::with_capacity(nd);
        local_dofs(surface, e, &mut d);
        (d[l / nd], d[l % nd])
    });
    type Local = (Vec<f64>, Vec<f64>);
    let locals: Vec<Result<Local, DegenerateElement>> = (0..surface.n_cells())
        .into_par_iter()
        .map(|e| {
            let mut nodes = Vec::new();
            surface.cell_nodes(e, &mut nodes);
            let geo =
                ElementGeometry::compute(re, &nodes).ok_or(DegenerateElement { element: e })?;
            let mut a = vec![0.0; nd * nd];
            let mut b = vec![0.0; nd];
            let visc = 2.0 / re_num;
            for (q, g) in geo.points.iter().enumerate() {
                let phi = &re.evals[q].values;
                let psi = &re.pressure_values[q];
                let f = force(g.x);
                let gd = div_data(g.x);
                for ta in 0..nl {
                    let ga = g.grads[ta];
                    for i in 0..3 {
                        let r = 3 * ta + i;
                        b[r] += g.da * f[i] * phi[ta];
                        for tb in 0..nl {
                            let gb = g.grads[tb];
                            let gab = dot(ga, gb);
                            for j in 0..3 {
                                let c = 3 * tb + j;
                                let mass = if i == j { phi[ta] * phi[tb] } else { 0.0 };
                                let sig = 0.5 * (g.projection[i][j] * gab + gb[i] * ga[j]);
                                a[r * nd + c] += g.da * (mass + visc * sig);
                            }
                        }
                        for (pc, &pv) in psi.iter().enumerate() {
                            let c = 3 * nl + pc;
                            // −(p, div_P φ) and (div_P u, q), div_P(e_i φ_a) = (∇_S φ_a)_i.
                            a[r * nd + c] -= g.da * pv * ga[i];
                            a[c * nd + r] += g.da * pv * ga[i];
                        }
                    }
                }
                for (pc, &pv) in psi.iter().enumerate() {
                    b[3 * nl + pc] += g.da * gd * pv;
                }
            }
            Ok((a, b))
        })
        .collect();
    let mut ev = Vec::with_capacity(surface.n_cells() * nd * nd);
    let mut rhs = vec![0.0; n];
    let mut d = Vec::new();
    for (e, r) in locals.into_iter().enumerate() {
        let (a, b) = r?;
        ev.extend_from_slice(&a);
        local_dofs(surface, e, &mut d);
        for (l, &g) in d.iter().enumerate() {
            rhs[g] += b[l];
        }
    }
    let mut values = vec![0.0; pattern.nnz()];
    pattern.scatter(&ev, &mut values);
    Ok(StokesSystem {
        pattern,
        values,
        rhs,
        n_velocity_nodes: nv,
    })
}
