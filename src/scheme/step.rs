//! One semi-implicit Euler step n → n+1 of method §5, with the volume multiplier λ from one
//! factorization and two right-hand sides.

use crate::assembly::element_loop::{
    relative_velocity, CpuElementLoop, ElementLoop, ElementLoopError,
};
use crate::assembly::pattern::Pattern;
use crate::assembly::scalar::DegenerateElement;
use crate::assembly::step::{field, KernelParams, StepLayout, FIELDS};
use crate::fe::geometry::{ReferenceElement, Vec3};
use crate::mesh::Surface;
use crate::solve::{ReuseStats, ReusingSolver, SolveError, SolverConfig};
use rayon::prelude::*;
use std::time::Instant;

/// Relative threshold ε of the λ guard of method §9: λ = 0 when |Φ_δ| < ε τ |S|.
pub const LAMBDA_GUARD_EPS: f64 = 1e-3;

/// Physical and numerical parameters of a step.
#[derive(Clone, Copy, Debug)]
pub struct StepParams {
    /// τ.
    pub tau: f64,
    /// Re.
    pub re: f64,
    /// Be.
    pub be: f64,
    /// Whether the enclosed volume is held by λ.
    pub volume_constraint: bool,
    /// D of the rate form of BGN redistribution (`--mesh-diffusivity`); `None` is the
    /// paper's (K), the nodes sent to BGN equilibrium every step.
    pub mesh_diffusivity: Option<f64>,
}

/// The evolving unknowns (X lives in the surface's nodes).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct State {
    /// Steps taken.
    pub step: usize,
    /// Time.
    pub t: f64,
    /// Velocity at the P_k nodes.
    pub u: Vec<Vec3>,
    /// Last mesh update Y^n.
    pub y: Vec<Vec3>,
    /// Mean curvature H at the P_k nodes.
    pub h: Vec<f64>,
    /// Pressure at the P_{k−1} nodes.
    pub p: Vec<f64>,
    /// Last λ.
    pub lambda: f64,
    /// τ of the step that produced Y^n (the mesh velocity is Y^n/τ_prev; differs from the
    /// current τ only with adaptive stepping). 0 before the first step.
    #[serde(default)]
    pub prev_tau: f64,
    /// u^{n−1} (the velocity before the last step; empty before the first), for the local
    /// error estimate's predictor.
    #[serde(default)]
    pub u_prev: Vec<Vec3>,
}

/// What one step measured about its own solve.
#[derive(Clone, Copy, Debug, Default)]
pub struct StepReport {
    /// λ used.
    pub lambda: f64,
    /// |Φ(λ)| = |∫ u·ν| after the correction.
    pub phi: f64,
    /// Φ_δ = ∫ u_δ·ν.
    pub phi_delta: f64,
    /// True if the λ guard set λ = 0.
    pub lambda_guarded: bool,
    /// ∫ |u| on S^n (scale for |Φ|).
    pub u_l1: f64,
    /// ‖div_P u^{n+1}‖_{L²(S^n)}.
    pub div_error: f64,
    /// Seconds: assembly (kernel + scatter), factorization, solve, other.
    pub seconds: [f64; 4],
}

/// Errors of a step.
#[derive(Debug, thiserror::Error)]
pub enum StepError {
    /// An element inverted.
    #[error(transparent)]
    Degenerate(#[from] DegenerateElement),
    /// The linear solve failed.
    #[error(transparent)]
    Solve(#[from] SolveError),
    /// The GPU assembly failed.
    #[error("GPU assembly: {0}")]
    Gpu(String),
}

impl From<ElementLoopError> for StepError {
    fn from(e: ElementLoopError) -> Self {
        match e {
            ElementLoopError::Degenerate(d) => StepError::Degenerate(d),
            ElementLoopError::Gpu(m) => StepError::Gpu(m),
        }
    }
}

/// Scatters element matrices and loads through the fixed map (shared by both backends).
fn scatter_all(
    pattern: &Pattern,
    dofs: &[u32],
    mat: &[f64],
    rhs_e: &[f64],
    rhs_l: &[f64],
    values: &mut [f64],
    rhs: &mut [f64],
) {
    pattern.scatter(mat, values);
    let n = pattern.n;
    rhs.iter_mut().for_each(|x| *x = 0.0);
    let (r0, r1) = rhs.split_at_mut(n);
    for ((d, a), b) in dofs.iter().zip(rhs_e).zip(rhs_l) {
        r0[*d as usize] += a;
        r1[*d as usize] += b;
    }
}

/// The initial area and volume that a step with drift correction steers back to
/// (method §10): (D) becomes (div_P u, q) = g (1, q) with g = (|S⁰| − |S^n|)/(τ_c |S^n|), and
/// λ makes ∫ u·ν = (|Ω⁰| − |Ω^n|)/τ_c instead of 0, τ_c = max(τ, τ_{n−1}). Both right-hand sides vanish on the exact
/// flow (it keeps both), so the scheme stays consistent; the O(τ²) drift of a step is
/// removed by the next instead of accumulating.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InvariantTargets {
    /// |S⁰|.
    pub area: f64,
    /// |Ω⁰|.
    pub volume: f64,
}

/// Everything that is built once per run and reused every step.
pub struct Stepper {
    /// Reference element.
    pub re: ReferenceElement,
    /// Local layout.
    pub layout: StepLayout,
    /// Fixed pattern and scatter map.
    pub pattern: Pattern,
    /// Local → global unknowns, `layout.local_dofs()` per element.
    pub dofs: Vec<u32>,
    solver: ReusingSolver,
    /// The element loop: the CPU implementation, or the GPU kernels (`use_element_loop`).
    elements: Box<dyn ElementLoop>,
    /// v^n = u^n − Y^n/τ at the nodes (reused).
    v: Vec<Vec3>,
    /// Matrix values on the pattern (the last assembled A^n).
    pub values: Vec<f64>,
    /// Right-hand sides, column major (r, b_λ).
    pub rhs: Vec<f64>,
    /// Step parameters.
    pub params: StepParams,
    /// Drift correction of area and volume (None: the paper's (D) and ∫u·ν = 0).
    pub targets: Option<InvariantTargets>,
    last_scatter_s: f64,
}

impl Stepper {
    /// Builds pattern, scatter map, symbolic factorization and buffers for this surface, with
    /// the default solver (faer LU, a fresh factorization every step).
    pub fn new(surface: &Surface, params: StepParams) -> Result<Self, SolveError> {
        Self::with_solver(surface, params, SolverConfig::default())
    }

    /// As [`Stepper::new`], with the linear solver of `solver` (backend, and whether the
    /// factorization is reused as a GMRES preconditioner across steps).
    pub fn with_solver(
        surface: &Surface,
        params: StepParams,
        solver: SolverConfig,
    ) -> Result<Self, SolveError> {
        let re = ReferenceElement::new(surface.order());
        let layout = StepLayout::new(&re);
        let pattern = layout.pattern(surface);
        let ld = layout.local_dofs();
        let mut dofs = Vec::with_capacity(surface.n_cells() * ld);
        for e in 0..surface.n_cells() {
            for d in 0..ld {
                dofs.push(layout.global_dof(surface, e, d) as u32);
            }
        }
        let solver = ReusingSolver::new(pattern.symbolic(), solver)?;
        Ok(Self {
            elements: Box::new(CpuElementLoop::new(&re, &surface.velocity.cells)),
            v: Vec::new(),
            values: vec![0.0; pattern.nnz()],
            rhs: vec![0.0; 2 * pattern.n],
            re,
            layout,
            pattern,
            dofs,
            solver,
            params,
            targets: None,
            last_scatter_s: 0.0,
        })
    }

    /// Number of unknowns.
    pub fn n_unknowns(&self) -> usize {
        self.pattern.n
    }

    /// Writes the system of the current state, A^n (`A.mtx`), r^n (`r.mtx`) and b_λ
    /// (`b_lambda.mtx`), in Matrix Market format, so any external solver can be compared on
    /// exactly this system.
    pub fn dump_system(
        &mut self,
        surface: &Surface,
        state: &State,
        dir: &std::path::Path,
    ) -> Result<(), StepError> {
        self.assemble(surface, state)?;
        std::fs::create_dir_all(dir)
            .map_err(|e| SolveError::Numeric(format!("{}: {e}", dir.display())))?;
        let n = self.pattern.n;
        let structure = self.pattern.symbolic();
        crate::solve::write_matrix_market(dir.join("A.mtx"), structure.as_ref(), &self.values)?;
        crate::solve::write_vector_mm(dir.join("r.mtx"), &self.rhs[..n])?;
        crate::solve::write_vector_mm(dir.join("b_lambda.mtx"), &self.rhs[n..2 * n])?;
        Ok(())
    }

    /// Switches element assembly to another implementation of the element loop (the GPU
    /// kernels): same layout, same scatter.
    pub fn use_element_loop(&mut self, elements: Box<dyn ElementLoop>) {
        self.elements = elements;
    }

    /// The GPU element loop's adapter and precision, if the GPU backend is on.
    pub fn gpu_info(&self) -> Option<(String, &'static str)> {
        self.elements.gpu_info()
    }

    /// The linear solver (its backend, counters and reuse options).
    pub fn solver(&self) -> &ReusingSolver {
        &self.solver
    }

    /// Factorizations, reuses and GMRES iterations so far.
    pub fn solver_stats(&self) -> ReuseStats {
        self.solver.stats()
    }

    /// Assembles A^n, r^n and b_λ on the current surface through the element loop.
    pub fn assemble(&mut self, surface: &Surface, state: &State) -> Result<(), StepError> {
        let p = self.params;
        let convection = state
            .u
            .iter()
            .chain(state.y.iter())
            .any(|v| v[0] != 0.0 || v[1] != 0.0 || v[2] != 0.0);
        let kp = KernelParams {
            tau: p.tau,
            re: p.re,
            be: p.be,
            convection,
            mesh_drag: p.mesh_diffusivity.map_or(0.0, f64::recip),
        };
        // The mesh velocity is Y^n over the τ of the step that produced it.
        let tau = if state.prev_tau > 0.0 {
            state.prev_tau
        } else {
            p.tau
        };
        relative_velocity(&state.u, &state.y, tau, &mut self.v);
        self.elements
            .evaluate(&surface.nodes, &state.u, &self.v, kp)?;
        let t = Instant::now();
        scatter_all(
            &self.pattern,
            &self.dofs,
            self.elements.element_matrix(),
            self.elements.element_rhs(),
            self.elements.element_rhs_lambda(),
            &mut self.values,
            &mut self.rhs,
        );
        self.last_scatter_s = t.elapsed().as_secs_f64();
        Ok(())
    }

    /// Seconds of the last scatter into the CSC values and right-hand sides.
    pub fn last_scatter_seconds(&self) -> f64 {
        self.last_scatter_s
    }

    /// The GPU phases of the last assembly (upload, kernels, readback), if on the GPU.
    pub fn gpu_phase_seconds(&self) -> Option<[f64; 3]> {
        self.elements.gpu_phase_seconds()
    }

    /// Takes one step: assemble, factor, solve with (r, b_λ), fix λ, move the mesh.
    pub fn step(
        &mut self,
        surface: &mut Surface,
        state: &mut State,
    ) -> Result<StepReport, StepError> {
        let t0 = Instant::now();
        self.assemble(surface, state)?;
        let mut volume_rate = 0.0;
        if let Some(tg) = self.targets {
            let (area, volume) = crate::measure::area_volume(surface, &self.re)
                .ok_or(DegenerateElement { element: 0 })?;
            // Spread over max(τ, τ_{n−1}): the deficit is the last step's drift, and a retry
            // with a much smaller τ must not ask for deficit/τ (measured: with 1/τ, a rejected
            // step of the perturbed sphere at tol 1e−2 retried down to τ = 5e−10 and E_total
            // went to 1e12).
            let t_c = self.params.tau.max(state.prev_tau);
            let g = (tg.area - area) / (t_c * area);
            let nv = surface.velocity.n_nodes;
            for (j, w) in pressure_integrals(surface, &self.re)?.iter().enumerate() {
                self.rhs[FIELDS * nv + j] += g * w;
            }
            volume_rate = (tg.volume - volume) / t_c;
        }
        let t1 = Instant::now();
        // With reuse on, this keeps the last LU unless a refactorization is due.
        self.solver.factor(&self.values)?;
        let t2 = Instant::now();
        let n = self.pattern.n;
        let p = self.params;
        // Φ(x) = ∫ u·ν = −(b_λ · x)/τ, since b_λ = −τ(ν, φ) on the velocity rows only.
        let w: Vec<f64> = self.rhs[n..].iter().map(|b| -b / p.tau).collect();
        // Two single-column solves rather than one with two columns: the λ = 0 solution is
        // then bit-identical whether or not the constraint is on (blocked solves round
        // differently), which makes runs with a guarded λ exactly the unconstrained ones.
        self.solver.solve_in_place(&mut self.rhs[..n], 1)?;
        if p.volume_constraint {
            self.solver.solve_in_place(&mut self.rhs[n..2 * n], 1)?;
        }
        let t3 = Instant::now();
        let dotw = |x: &[f64]| -> f64 { w.iter().zip(x).map(|(a, b)| a * b).sum() };
        let phi0 = dotw(&self.rhs[..n]);
        let mut report = StepReport::default();
        let mut lambda = 0.0;
        if p.volume_constraint {
            let phid = dotw(&self.rhs[n..2 * n]);
            report.phi_delta = phid;
            let area = crate::measure::surface_area(surface, &self.re);
            if phid.abs() < LAMBDA_GUARD_EPS * p.tau * area {
                report.lambda_guarded = true;
            } else {
                lambda = (volume_rate - phi0) / phid;
            }
            let (x0, xd) = self.rhs.split_at_mut(n);
            for (a, b) in x0.iter_mut().zip(xd.iter()) {
                *a += lambda * b;
            }
        }
        let x = &self.rhs[..n];
        report.lambda = lambda;
        report.phi = (dotw(x) - volume_rate).abs();
        let nv = surface.velocity.n_nodes;
        state.u_prev.clone_from(&state.u);
        for g in 0..nv {
            let b = FIELDS * g;
            state.u[g] = [x[b], x[b + 1], x[b + 2]];
            state.h[g] = x[b + field::H];
            state.y[g] = [x[b + field::Y], x[b + field::Y + 1], x[b + field::Y + 2]];
        }
        for (j, pj) in state.p.iter_mut().enumerate() {
            *pj = x[FIELDS * nv + j];
        }
        // ‖div_P u^{n+1}‖ and ∫|u| on S^n, where (D) was imposed.
        let (div, ul1) = divergence_error(surface, &self.re, &state.u)?;
        report.div_error = div;
        report.u_l1 = ul1;
        for (xg, yg) in surface.nodes.iter_mut().zip(&state.y) {
            for c in 0..3 {
                xg[c] += yg[c];
            }
        }
        state.lambda = lambda;
        state.step += 1;
        state.t += p.tau;
        state.prev_tau = p.tau;
        let t4 = Instant::now();
        report.seconds = [
            (t1 - t0).as_secs_f64(),
            (t2 - t1).as_secs_f64(),
            (t3 - t2).as_secs_f64(),
            (t4 - t3).as_secs_f64(),
        ];
        Ok(report)
    }
}

/// ∫ q_j over the current surface for every P_{k−1} basis function q_j (the load of a
/// constant right-hand side in (D)), summed in element order.
pub fn pressure_integrals(
    surface: &Surface,
    re: &ReferenceElement,
) -> Result<Vec<f64>, DegenerateElement> {
    let parts: Result<Vec<Vec<f64>>, DegenerateElement> = (0..surface.n_cells())
        .into_par_iter()
        .map_init(Vec::new, |nodes, e| {
            surface.cell_nodes(e, nodes);
            let geo = crate::fe::geometry::ElementGeometry::compute(re, nodes)
                .ok_or(DegenerateElement { element: e })?;
            let np = surface.pressure.per_cell;
            let mut w = vec![0.0; np];
            for (q, g) in geo.points.iter().enumerate() {
                for (c, wc) in w.iter_mut().enumerate() {
                    *wc += re.pressure_values[q][c] * g.da;
                }
            }
            Ok(w)
        })
        .collect();
    let mut out = vec![0.0; surface.pressure.n_nodes];
    for (e, w) in parts?.iter().enumerate() {
        for (&j, wj) in surface.pressure.cell(e).iter().zip(w) {
            out[j] += wj;
        }
    }
    Ok(out)
}

/// (‖div_P u‖_{L²}, ∫|u|) on the current surface.
pub fn divergence_error(
    surface: &Surface,
    re: &ReferenceElement,
    u: &[Vec3],
) -> Result<(f64, f64), DegenerateElement> {
    let parts: Result<Vec<(f64, f64)>, DegenerateElement> = (0..surface.n_cells())
        .into_par_iter()
        .map_init(Vec::new, |nodes, e| {
            surface.cell_nodes(e, nodes);
            let geo = crate::fe::geometry::ElementGeometry::compute(re, nodes)
                .ok_or(DegenerateElement { element: e })?;
            let cell = surface.velocity.cell(e);
            let (mut d2, mut l1) = (0.0, 0.0);
            for (q, g) in geo.points.iter().enumerate() {
                let phi = &re.evals[q].values;
                let mut div = 0.0;
                let mut uq = [0.0; 3];
                for (a, &gn) in cell.iter().enumerate() {
                    for c in 0..3 {
                        div += g.grads[a][c] * u[gn][c];
                        uq[c] += phi[a] * u[gn][c];
                    }
                }
                d2 += g.da * div * div;
                l1 += g.da * crate::fe::geometry::norm(uq);
            }
            Ok((d2, l1))
        })
        .collect();
    let (d2, l1) = parts?
        .iter()
        .fold((0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
    Ok((d2.sqrt(), l1))
}
