//! Stationary surface Stokes convergence on the unit sphere with the manufactured solution
//! of docs/manufactured-solution.md (variant A, c = d = 1).

use super::manufactured::Manufactured;
use crate::assembly::stokes::assemble_stokes;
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
    /// Unknowns.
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
    let sys = assemble_stokes(&s, &re, re_num, &|x| ms.force(x), &|x| ms.divergence(x))?;
    let mut lu = SolverBackend::new(SolverKind::preferred(), sys.pattern.symbolic())?;
    lu.factor(&sys.values)?;
    let mut x = sys.rhs.clone();
    lu.solve_in_place(&mut x, 1)?;
    let nv = sys.n_velocity_nodes;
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
                    uh[c] += phi[a] * x[3 * gn + c];
                    div += g.grads[a][c] * x[3 * gn + c];
                }
            }
            let ph: f64 = pc
                .iter()
                .enumerate()
                .map(|(a, &gn)| re.pressure_values[q][a] * x[3 * nv + gn])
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
        dofs: sys.pattern.n,
        velocity_error: eu.sqrt(),
        tangential_error: et.sqrt(),
        normal_error: en.sqrt(),
        divergence_error: ed.sqrt(),
        pressure_error: ep.sqrt(),
        seconds: t0.elapsed().as_secs_f64(),
    })
}
