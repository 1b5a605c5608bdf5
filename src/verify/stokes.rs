//! Stationary surface Stokes convergence on the unit sphere with the manufactured solution
//! of docs/manufactured-solution.md (variant A, c = d = 1).
//!
//! The matrix is the time step's own: the element loop of the stepper with τ = 1, no
//! convection and Be = ∞ gives (M) = (u, φ) + (2/Re)(σ(u), ∇_P φ) − (p, div_P φ) and (D),
//! exactly the stationary problem, while the (N) and (K) rows of the step stay in the
//! system (block triangular: with Be = ∞ the u rows have no H column, so (u, p) does not
//! see them). Only the loads are the manufactured (f, φ) and (g, q).

use super::manufactured::Manufactured;
use crate::assembly::element_loop::{CpuElementLoop, ElementLoop};
use crate::assembly::step::{field, KernelParams, StepLayout, FIELDS};
use crate::fe::geometry::{ElementGeometry, ReferenceElement};
use crate::mesh::builtin::{icosphere, ExactSurface};
use crate::mesh::Surface;
use crate::solve::{SolverBackend, SolverKind};
use serde::Serialize;

/// Errors of one level.
#[derive(Clone, Debug, Serialize)]
pub struct StokesLevel {
    /// Icosphere level.
    pub level: usize,
    /// Order k.
    pub order: usize,
    /// h.
    pub h: f64,
    /// Unknowns of the Stokes problem (3 per P_k node + pressure nodes).
    pub dofs: usize,
    /// ‖u − u_h‖_{L²}.
    pub velocity_error: f64,
    /// ‖P(u − u_h)‖_{L²}, tangential part (exact ν = x/|x|).
    pub tangential_error: f64,
    /// ‖(u − u_h)·ν‖_{L²}, normal part.
    pub normal_error: f64,
    /// ‖div_P u_h − g‖_{L²} (g = div_P u exact).
    pub divergence_error: f64,
    /// ‖p − p_h‖_{L²}.
    pub pressure_error: f64,
    /// Wall seconds of assembly + solve.
    pub seconds: f64,
}

/// Solves at one level and measures the errors against the exact solution at x/|x|.
pub fn stokes_level(level: usize, k: usize, re_num: f64) -> anyhow::Result<StokesLevel> {
    stokes_level_with(level, k, re_num, 1.0, 1.0)
}

/// As [`stokes_level`] with the pressure shift `c` and normal-velocity shift `d`.
pub fn stokes_level_with(
    level: usize,
    k: usize,
    re_num: f64,
    c: f64,
    d: f64,
) -> anyhow::Result<StokesLevel> {
    let t0 = std::time::Instant::now();
    let ms = Manufactured { re: re_num, c, d };
    let s = Surface::new(
        "sphere",
        icosphere(level),
        k,
        Some(ExactSurface::UnitSphere),
    );
    let re = ReferenceElement::new(k);
    let layout = StepLayout::new(&re);
    let pattern = layout.pattern(&s);
    let nv = s.velocity.n_nodes;
    let mut elements = CpuElementLoop::new(&re, &s.velocity.cells);
    let rest = vec![[0.0; 3]; nv];
    let stationary = KernelParams {
        bdf2: None,
        tau: 1.0,
        re: re_num,
        be: f64::INFINITY,
        convection: false,
        mesh_drag: 0.0,
    };
    elements.evaluate(&s.nodes, &rest, &rest, stationary)?;
    let mut values = vec![0.0; pattern.nnz()];
    pattern.scatter(elements.element_matrix(), &mut values);
    // Loads: the step's own for the (K) rows; (f, φ) and (g, q) for the (M) and (D) rows.
    let mut x = vec![0.0; pattern.n];
    let ld = layout.local_dofs();
    let mut nodes = Vec::new();
    for e in 0..s.n_cells() {
        for d in 0..FIELDS * layout.nl {
            if d % FIELDS >= field::Y {
                x[layout.global_dof(&s, e, d)] += elements.element_rhs()[e * ld + d];
            }
        }
        s.cell_nodes(e, &mut nodes);
        let geo = ElementGeometry::compute(&re, &nodes)
            .ok_or_else(|| anyhow::anyhow!("element {e} degenerate"))?;
        let (vc, pc) = (s.velocity.cell(e), s.pressure.cell(e));
        for (q, g) in geo.points.iter().enumerate() {
            let (f, gd) = (ms.force(g.x), ms.divergence(g.x));
            for (a, &gn) in vc.iter().enumerate() {
                for i in 0..3 {
                    x[FIELDS * gn + field::U + i] += g.da * f[i] * re.evals[q].values[a];
                }
            }
            for (c, &gn) in pc.iter().enumerate() {
                x[FIELDS * nv + gn] += g.da * gd * re.pressure_values[q][c];
            }
        }
    }
    let mut lu = SolverBackend::new(SolverKind::preferred(), pattern.symbolic())?;
    lu.factor(&values)?;
    lu.solve_in_place(&mut x, 1)?;
    let u_at = |gn: usize, c: usize| x[FIELDS * gn + field::U + c];
    let (mut eu, mut ed, mut ep, mut et, mut en) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut nodes = Vec::new();
    for e in 0..s.n_cells() {
        s.cell_nodes(e, &mut nodes);
        let geo = ElementGeometry::compute(&re, &nodes)
            .ok_or_else(|| anyhow::anyhow!("element {e} degenerate"))?;
        let vc = s.velocity.cell(e);
        let pc = s.pressure.cell(e);
        for (q, g) in geo.points.iter().enumerate() {
            let phi = &re.evals[q].values;
            let mut uh = [0.0; 3];
            let mut div = 0.0;
            for (a, &gn) in vc.iter().enumerate() {
                for c in 0..3 {
                    uh[c] += phi[a] * u_at(gn, c);
                    div += g.grads[a][c] * u_at(gn, c);
                }
            }
            let ph: f64 = pc
                .iter()
                .enumerate()
                .map(|(a, &gn)| re.pressure_values[q][a] * x[FIELDS * nv + gn])
                .sum();
            let u = ms.velocity(g.x);
            let d = [uh[0] - u[0], uh[1] - u[1], uh[2] - u[2]];
            let r = (g.x[0] * g.x[0] + g.x[1] * g.x[1] + g.x[2] * g.x[2]).sqrt();
            let dn = (d[0] * g.x[0] + d[1] * g.x[1] + d[2] * g.x[2]) / r;
            let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            eu += g.da * d2;
            en += g.da * dn * dn;
            et += g.da * (d2 - dn * dn).max(0.0);
            ed += g.da * (div - ms.divergence(g.x)).powi(2);
            ep += g.da * (ph - ms.pressure(g.x)).powi(2);
        }
    }
    Ok(StokesLevel {
        level,
        order: k,
        h: s.mesh_size(),
        // The Stokes unknowns (u, p); the system also carries the step's H and Y.
        dofs: 3 * nv + s.pressure.n_nodes,
        velocity_error: eu.sqrt(),
        tangential_error: et.sqrt(),
        normal_error: en.sqrt(),
        divergence_error: ed.sqrt(),
        pressure_error: ep.sqrt(),
        seconds: t0.elapsed().as_secs_f64(),
    })
}
