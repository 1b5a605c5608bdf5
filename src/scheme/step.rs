//! One semi-implicit Euler step n → n+1 of method §5, with the volume multiplier λ from one
//! factorization and two right-hand sides.

use crate::assembly::element_loop::{
    relative_velocity, CpuElementLoop, ElementLoop, ElementLoopError,
};
use crate::assembly::pattern::Pattern;
use crate::assembly::scalar::DegenerateElement;
use crate::assembly::step::{
    field, Bdf2Coefficients, KernelParams, NodalHistory, StepLayout, FIELDS,
};
use crate::fe::geometry::{norm, ReferenceElement, Vec3};
use crate::mesh::Surface;
use crate::solve::{ReuseStats, ReusingSolver, SolveError, SolverConfig};
use rayon::prelude::*;
use std::time::Instant;

/// Relative threshold ε of the λ guard of method §9: λ = 0 when |Φ_δ| < ε τ |S|.
pub const LAMBDA_GUARD_EPS: f64 = 1e-3;

/// The time discretization (`--time-scheme`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TimeScheme {
    /// The paper's semi-implicit Euler step (method §5), first order.
    #[default]
    Bdf1,
    /// The linearly implicit variable-step BDF2 variant (method §11), second order; its
    /// first step is an Euler step.
    Bdf2,
}

impl TimeScheme {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            TimeScheme::Bdf1 => "bdf1",
            TimeScheme::Bdf2 => "bdf2",
        }
    }

    /// Its order in τ.
    pub fn order(self) -> u32 {
        match self {
            TimeScheme::Bdf1 => 1,
            TimeScheme::Bdf2 => 2,
        }
    }
}

impl std::str::FromStr for TimeScheme {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "bdf1" | "euler" => Ok(TimeScheme::Bdf1),
            "bdf2" => Ok(TimeScheme::Bdf2),
            _ => Err(format!("expected bdf1 or bdf2, got {s:?}")),
        }
    }
}

/// Which mesh velocity the convection of (M) carries (`--mesh-velocity`, method §10).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MeshVelocity {
    /// The paper's: v^n = u^n − Y^n/τ_{n−1}, the last step's node motion.
    #[default]
    Lagged,
    /// The step's own: (u^n·∇_S) u^{n+1} − ((Y^{n+1}/τ)·∇_S) u^n, linear in the unknowns (a
    /// (u, Y) block in the matrix). The kinetic energy on S^{n+1} then follows the node
    /// motion that actually happens, however fast the rate form relaxes the mesh.
    Implicit,
}

impl MeshVelocity {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            MeshVelocity::Lagged => "lagged",
            MeshVelocity::Implicit => "implicit",
        }
    }
}

impl std::str::FromStr for MeshVelocity {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "lagged" => Ok(MeshVelocity::Lagged),
            "implicit" => Ok(MeshVelocity::Implicit),
            _ => Err(format!("expected lagged or implicit, got {s:?}")),
        }
    }
}

/// The surface S* a BDF2 step integrates over (`--bdf2-surface`, method §11).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Bdf2Surface {
    /// X* = X^n + ω Y^n, extrapolated from the last two steps: one solve a step.
    #[default]
    Extrapolated,
    /// X* = X^n + Ỹ from a predictor: the same BDF2 step on S^n moved along its nodal
    /// normals only, X^n + ω (Y^n·n) n. Two solves a step; the tangential node motion is
    /// then solved for, not extrapolated, which is what keeps the curved elements from
    /// folding at larger τ (method §11, *Stability*).
    Predicted,
}

impl Bdf2Surface {
    /// The name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Bdf2Surface::Extrapolated => "extrapolated",
            Bdf2Surface::Predicted => "predicted",
        }
    }
}

impl std::str::FromStr for Bdf2Surface {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "extrapolated" => Ok(Bdf2Surface::Extrapolated),
            "predicted" => Ok(Bdf2Surface::Predicted),
            _ => Err(format!("expected extrapolated or predicted, got {s:?}")),
        }
    }
}

/// Which S* [`Stepper::extrapolate`] builds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum StarSurface {
    /// X^n + ω Y^n.
    Extrapolated,
    /// X^n + ω (Y^n·n) n, n the nodal normals of S^n: the predictor's surface.
    Normal,
    /// X^n + Ỹ, the predictor's displacement (`Stepper::predicted`).
    Predicted,
}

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
    /// The time discretization.
    pub time_scheme: TimeScheme,
    /// The mesh velocity of the convection.
    pub mesh_velocity: MeshVelocity,
    /// The surface a BDF2 step integrates over (read by bdf2 runs only).
    pub bdf2_surface: Bdf2Surface,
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
    /// τ_{n−2} (BDF2 runs only; 0 before the second step).
    #[serde(default)]
    pub prev_tau2: f64,
    /// Y^{n−1} (BDF2 runs only; empty before the first step): with Y^n it extrapolates the
    /// mesh velocity to t_{n+1}.
    #[serde(default)]
    pub y_prev: Vec<Vec3>,
    /// u^{n−2} (BDF2 runs only), for the local error estimate's quadratic predictor.
    #[serde(default)]
    pub u_prev2: Vec<Vec3>,
    /// The drift correction's horizon t_c in the step that produced this state (0 before
    /// the first step, or without drift correction); see [`drift_horizon`].
    #[serde(default)]
    pub drift_horizon: f64,
}

/// The time t_c over which the drift correction removes the area and volume deficits
/// (method §10): τ_n + e' with e = t_c^{n−1} − τ_n and e' = e − min(τ_{n−1}/2, e/4), at
/// least max(τ_n, τ_{n−1}).
///
/// The deficit at a step is mostly the last steps' drift. Removing it within
/// t_c = max(τ_n, τ_{n−1}) keeps it at about (drift rate)·τ: fine while τ changes slowly.
/// After a sudden fall of τ (a retry after a rejection, a continuation with a smaller τ, a
/// landing on a frame time) that rule took the deficit left by the long steps out within
/// the short ones: a correction rate ∝ 1/τ, whose impulse on u does not vanish as τ → 0
/// (measured: bunny:5k at t = 0.045 continued with τ = 1e−5 after 3.7e−4, E_total +2.2e−3
/// in the second step at any τ down to 1.5e−11; perturbed-sphere:1 with τ = 1e−4 after
/// 1e−2, +4.3e−4). Here the horizon's excess over τ shrinks at half the speed of time, and
/// geometrically once it is below τ. With a drift of rate d the deficit then follows
/// d·t_c/(1 − ½): the correction's rate stays below 2d while t_c falls and steps by at most
/// 0.2d per step (a model of the loop, drift d constant, τ 100× smaller). A horizon that
/// fell with the speed of time would keep the old rate for the old deficit but pile up the
/// new drift and release it in one step at its end (5d); one that fell at half the speed
/// to a kink at τ, 1d. At constant τ, or a growing one, t_c is max(τ_n, τ_{n−1}) as before.
pub fn drift_horizon(tau: f64, state: &State) -> f64 {
    let e = (state.drift_horizon - tau).max(0.0);
    tau.max(state.prev_tau)
        .max(tau + e - (0.5 * state.prev_tau).min(0.25 * e))
}

impl State {
    /// Forgets the step history (before t = 0, after the relaxation pseudo-steps).
    pub fn clear_history(&mut self) {
        self.prev_tau = 0.0;
        self.u_prev.clear();
        self.prev_tau2 = 0.0;
        self.y_prev.clear();
        self.u_prev2.clear();
        self.drift_horizon = 0.0;
    }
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
    /// τ (g ∫p − λ Φ*): the work of the drift correction's constraint forces on the flow
    /// in this step, in units of ½∫|u|² (method §10); 0 without drift correction. Testing
    /// (M) with u^{n+1} puts it beside the dissipation in the step's energy identity, and it
    /// does not vanish as τ → 0 (τp and τλ are impulses there).
    pub correction_work: f64,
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
/// λ makes ∫ u·ν = (|Ω⁰| − |Ω^n|)/τ_c instead of 0, τ_c from [`drift_horizon`]. Both right-hand sides vanish on the exact
/// flow (it keeps both), so the scheme stays consistent; the O(τ²) drift of a step is
/// removed by the next instead of accumulating.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InvariantTargets {
    /// |S⁰|.
    pub area: f64,
    /// |Ω⁰|.
    pub volume: f64,
    /// The shortest horizon t_min (`--drift-horizon-min`, 0 by default): the correction's
    /// rates are those of [`drift_horizon`]'s t_c, times t_c / max(t_c, t_min). At τ far
    /// below the rate form's mesh time scale h²/D the discrete area drifts fastest (the
    /// interpolated mesh relaxing after t = 0), and a horizon of about τ turns that drift
    /// of the mesh into an impulse on the flow: (D) asks div_P u = g with g of the drift's
    /// rate, λ answers the normal expansion with λ ∝ g/τ, and at round-off deficits λ grows
    /// like 1/τ² (measured: perturbed sphere at τ = 2e−6, λ = 5e4 and E_kin 3e−7 → 1.8e−2
    /// in the first BDF2 step; results/adaptive.md, session 24).
    pub horizon_min: f64,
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
    /// v^n = u^n − Y^n/τ at the nodes (reused); v* for BDF2.
    v: Vec<Vec3>,
    /// BDF2 (reused): X*, the load velocity α₁u^n − α₂u^{n−1}, u*, S*'s offset
    /// (X* − X^n)/ω.
    x_star: Vec<Vec3>,
    u_load: Vec<Vec3>,
    u_star: Vec<Vec3>,
    offset: Vec<Vec3>,
    /// `--bdf2-surface predicted`: the predictor's displacement Ỹ, set by `step` for the
    /// one assembly that follows.
    predicted: Option<Vec<Vec3>>,
    /// Matrix values on the pattern (the last assembled A^n).
    pub values: Vec<f64>,
    /// Right-hand sides, column major (r, b_λ).
    pub rhs: Vec<f64>,
    /// Step parameters.
    pub params: StepParams,
    /// Drift correction of area and volume (None: the paper's (D) and ∫u·ν = 0).
    pub targets: Option<InvariantTargets>,
    /// The momenta ∫u, ∫x × u that every step's u is brought back to on S^{n+1} (None: u
    /// as solved; method §5, *Momentum*).
    pub momentum: Option<super::momentum::Momenta>,
    /// λ makes the enclosed volume of X^{n+1} itself hit its target, not the linearized
    /// ∫u·ν on S^n (method §10, *Exact volume*; BDF1 only; `--exact-volume`).
    pub exact_volume: bool,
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
        let layout =
            StepLayout::with_mesh_velocity(&re, params.mesh_velocity == MeshVelocity::Implicit);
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
            elements: Box::new(CpuElementLoop::with_layout(
                &re,
                layout.clone(),
                &surface.velocity.cells,
            )),
            v: Vec::new(),
            x_star: Vec::new(),
            u_load: Vec::new(),
            u_star: Vec::new(),
            offset: Vec::new(),
            predicted: None,
            values: vec![0.0; pattern.nnz()],
            rhs: vec![0.0; 2 * pattern.n],
            re,
            layout,
            pattern,
            dofs,
            solver,
            params,
            targets: None,
            momentum: None,
            exact_volume: false,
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

    /// Assembles A^n, r^n and b_λ on the current surface through the element loop. A BDF2
    /// step integrates over the extrapolated S*, or over the predicted one where
    /// [`Stepper::step`] has just solved the predictor (`--bdf2-surface predicted`).
    pub fn assemble(&mut self, surface: &Surface, state: &State) -> Result<(), StepError> {
        let star = if self.predicted.is_some() {
            StarSurface::Predicted
        } else {
            StarSurface::Extrapolated
        };
        self.assemble_on(surface, state, star)
    }

    fn assemble_on(
        &mut self,
        surface: &Surface,
        state: &State,
        star: StarSurface,
    ) -> Result<(), StepError> {
        let p = self.params;
        let convection = state
            .u
            .iter()
            .chain(state.y.iter())
            .any(|v| v[0] != 0.0 || v[1] != 0.0 || v[2] != 0.0);
        let coefficients = self.bdf2_coefficients(state);
        let kp = KernelParams {
            tau: p.tau,
            re: p.re,
            be: p.be,
            convection,
            mesh_drag: p.mesh_diffusivity.map_or(0.0, f64::recip),
            bdf2: coefficients,
        };
        if let Some(c) = coefficients {
            self.extrapolate(surface, state, c, star);
            self.elements.evaluate_with_history(
                &self.x_star,
                &self.u_load,
                &self.v,
                Some(NodalHistory {
                    u_star: &self.u_star,
                    y: &state.y,
                    offset: &self.offset,
                }),
                kp,
            )?;
        } else {
            // The mesh velocity is Y^n over the τ of the step that produced it.
            let tau = if state.prev_tau > 0.0 {
                state.prev_tau
            } else {
                p.tau
            };
            if p.mesh_velocity == MeshVelocity::Implicit {
                // The step's own mesh velocity is in the (u, Y) block; v^n is u^n.
                self.v.clone_from(&state.u);
            } else {
                relative_velocity(&state.u, &state.y, tau, &mut self.v);
            }
            self.elements
                .evaluate(&surface.nodes, &state.u, &self.v, kp)?;
        }
        if self.elements.element_matrix().len() != self.pattern.map.len() {
            // An element loop built for the other layout (with or without the implicit mesh
            // velocity's block) would scatter entries to the wrong places.
            return Err(StepError::Gpu(format!(
                "the element loop writes {} matrix entries, the step's layout has {} (build it \
                 with the step's mesh velocity: GpuAssembler::for_surface_with)",
                self.elements.element_matrix().len(),
                self.pattern.map.len()
            )));
        }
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

    /// The BDF2 coefficients of the step about to be taken from `state`; `None` for an
    /// Euler step (a bdf1 run, and a bdf2 run's first step, which has no history).
    pub fn bdf2_coefficients(&self, state: &State) -> Option<Bdf2Coefficients> {
        (self.params.time_scheme == TimeScheme::Bdf2
            && state.prev_tau > 0.0
            && state.u_prev.len() == state.u.len())
        .then(|| Bdf2Coefficients::for_ratio(self.params.tau / state.prev_tau))
    }

    /// The extrapolated inputs of the BDF2 step (method §11), ω = τ_n/τ_{n−1}:
    /// X* = X^n + ω Y^n (or the predictor's surfaces, `star`), u* = u^n + ω (u^n − u^{n−1}),
    /// the load α₁u^n − α₂u^{n−1}, and v* = u* − W* with W* the mesh velocity at t_{n+1} of
    /// the quadratic through X^{n−2}, X^{n−1}, X^n (of the line through X^{n−1}, X^n after
    /// the first step). All are second-order approximations at t_{n+1}, except the
    /// predictor's X^n + ω (Y^n·n) n, which is first order in its tangential positions.
    fn extrapolate(
        &mut self,
        surface: &Surface,
        state: &State,
        c: Bdf2Coefficients,
        star: StarSurface,
    ) {
        let (om, a1, a2) = (c.omega, c.alpha1(), c.alpha2);
        let normals = if star == StarSurface::Normal {
            crate::measure::nodal_normals(surface, &self.re)
        } else {
            Vec::new()
        };
        let predicted = if star == StarSurface::Predicted {
            self.predicted.take()
        } else {
            None
        };
        let tau = self.params.tau;
        let tp = state.prev_tau;
        let tpp = state.prev_tau2;
        let quadratic = tpp > 0.0 && state.y_prev.len() == state.y.len();
        let n = state.u.len();
        self.x_star.clear();
        self.u_load.clear();
        self.u_star.clear();
        self.v.clear();
        self.offset.clear();
        for g in 0..n {
            let (x, y, u, up) = (surface.nodes[g], state.y[g], state.u[g], state.u_prev[g]);
            // (X* − X^n)/ω.
            let offset = match (star, &predicted) {
                (StarSurface::Predicted, Some(py)) => [py[g][0] / om, py[g][1] / om, py[g][2] / om],
                (StarSurface::Normal, _) => {
                    let n = normals[g];
                    let yn = y[0] * n[0] + y[1] * n[1] + y[2] * n[2];
                    [yn * n[0], yn * n[1], yn * n[2]]
                }
                _ => y,
            };
            let mut xs = [0.0; 3];
            let mut ul = [0.0; 3];
            let mut us = [0.0; 3];
            let mut v = [0.0; 3];
            for k in 0..3 {
                xs[k] = x[k] + om * offset[k];
                ul[k] = a1 * u[k] - a2 * up[k];
                us[k] = u[k] + om * (u[k] - up[k]);
                let d1 = y[k] / tp;
                let w = if quadratic {
                    let d2 = (d1 - state.y_prev[g][k] / tpp) / (tp + tpp);
                    d1 + d2 * (2.0 * tau + tp)
                } else {
                    d1
                };
                v[k] = us[k] - w;
            }
            self.x_star.push(xs);
            self.offset.push(offset);
            self.u_load.push(ul);
            self.u_star.push(us);
            self.v.push(v);
        }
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
        let coefficients = self.bdf2_coefficients(state);
        // `--bdf2-surface predicted`: the predictor, the same BDF2 step on S^n moved along
        // its normals (method §11). Its displacement Ỹ gives the corrector's S* = X^n + Ỹ;
        // the rest of its solution is dropped. Its phases count with the step's.
        let mut predictor_seconds = [0.0; 4];
        self.predicted = None;
        if let (Some(c), Bdf2Surface::Predicted) = (coefficients, self.params.bdf2_surface) {
            let mut predicted = state.clone();
            self.assemble_on(surface, state, StarSurface::Normal)?;
            predictor_seconds[0] = t0.elapsed().as_secs_f64();
            let x_n = std::mem::replace(&mut surface.nodes, std::mem::take(&mut self.x_star));
            let result = self.solve_and_update(surface, &mut predicted, Some(c), Some(&x_n));
            self.x_star = std::mem::replace(&mut surface.nodes, x_n);
            let report = result?;
            for (a, b) in predictor_seconds.iter_mut().zip(report.seconds) {
                *a += b;
            }
            self.predicted = Some(predicted.y);
        }
        let t0 = Instant::now();
        self.assemble(surface, state)?;
        let t_assembly = t0.elapsed().as_secs_f64();
        // BDF2: the step's integrals are over S* (X*); X^n comes back before the update.
        // The X* buffer is moved in and back out (no copy), so `extrapolate` reuses it.
        let x_n = coefficients
            .map(|_| std::mem::replace(&mut surface.nodes, std::mem::take(&mut self.x_star)));
        let result = self.solve_and_update(surface, state, coefficients, x_n.as_deref());
        if let Some(x) = x_n {
            self.x_star = std::mem::replace(&mut surface.nodes, x);
        }
        let mut report = result?;
        for (xg, yg) in surface.nodes.iter_mut().zip(&state.y) {
            for c in 0..3 {
                xg[c] += yg[c];
            }
        }
        if let Some(target) = self.momentum {
            // On S^{n+1}, where u^{n+1} lives from here on and the next step's mass
            // integrals take it.
            let t = Instant::now();
            super::momentum::hold_momenta(surface, &self.re, &mut state.u, &target)?;
            report.seconds[3] += t.elapsed().as_secs_f64();
        }
        report.seconds[0] += t_assembly;
        for (a, b) in report.seconds.iter_mut().zip(predictor_seconds) {
            *a += b;
        }
        Ok(report)
    }

    /// Everything of [`Stepper::step`] after the assembly: drift targets, factorization,
    /// the two solves, λ, the new state (not yet the nodes). `surface` carries the nodes
    /// the step integrates over (X^n, or X* for BDF2, with X^n in `x_n`).
    fn solve_and_update(
        &mut self,
        surface: &mut Surface,
        state: &mut State,
        coefficients: Option<Bdf2Coefficients>,
        x_n: Option<&[Vec3]>,
    ) -> Result<StepReport, StepError> {
        let t0 = Instant::now();
        let mut volume_rate = 0.0;
        // (g, ∫q_j) of the drift correction, for its work after the solve.
        let mut area_rate = None;
        if let Some(tg) = self.targets {
            // Spread over the horizon t_c ≥ max(τ, τ_{n−1}): the deficit is the last steps'
            // drift, and a retry with a much smaller τ must not ask for deficit/τ (measured:
            // with 1/τ, a rejected step of the perturbed sphere at tol 1e−2 retried down to
            // τ = 5e−10 and E_total went to 1e12); see `drift_horizon` for the steps after.
            let t_c = drift_horizon(self.params.tau, state);
            state.drift_horizon = t_c;
            let (g, vr) = match (coefficients, x_n) {
                (Some(c), Some(xn)) => self.bdf2_drift_rates(surface, state, c, xn, tg, t_c)?,
                _ => {
                    let (area, volume) = crate::measure::area_volume(surface, &self.re)
                        .ok_or(DegenerateElement { element: 0 })?;
                    ((tg.area - area) / (t_c * area), (tg.volume - volume) / t_c)
                }
            };
            // The floor stretches both rates (BDF2's memory term with them) to land within
            // max(t_c, t_min) instead of t_c; without a floor the factor is exactly 1.
            let slow = if tg.horizon_min > t_c {
                t_c / tg.horizon_min
            } else {
                1.0
            };
            let (g, vr) = (g * slow, vr * slow);
            let nv = surface.velocity.n_nodes;
            let weights = pressure_integrals(surface, &self.re)?;
            for (j, w) in weights.iter().enumerate() {
                self.rhs[FIELDS * nv + j] += g * w;
            }
            volume_rate = vr;
            area_rate = Some((g, weights));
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
                if self.exact_volume && coefficients.is_none() {
                    lambda =
                        self.exact_volume_lambda(surface, lambda, p.tau * phid, volume_rate)?;
                }
            }
            let (x0, xd) = self.rhs.split_at_mut(n);
            for (a, b) in x0.iter_mut().zip(xd.iter()) {
                *a += lambda * b;
            }
        }
        let x = &self.rhs[..n];
        report.lambda = lambda;
        // The linearized volume rate ∫_{S^n} u·ν that λ met (or, with the exact volume, that
        // λ's correction moved off by O(τ)).
        let phi_lin = dotw(x);
        report.phi = (phi_lin - volume_rate).abs();
        let nv = surface.velocity.n_nodes;
        if self.params.time_scheme == TimeScheme::Bdf2 {
            // The history one step further back: Y^{n−1}, u^{n−2}, τ_{n−2}.
            state.y_prev.clone_from(&state.y);
            state.u_prev2 = std::mem::take(&mut state.u_prev);
            state.prev_tau2 = state.prev_tau;
        }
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
        if let Some((g, weights)) = &area_rate {
            // (M) tested with u^{n+1}: −τ(p, div_P u) = −τ g ∫p and −τλ(ν, u) = −τλ Φ*.
            let int_p: f64 = weights.iter().zip(&state.p).map(|(w, p)| w * p).sum();
            report.correction_work = p.tau * (g * int_p - lambda * phi_lin);
        }
        state.lambda = lambda;
        state.step += 1;
        state.t += p.tau;
        state.prev_tau = p.tau;
        let t4 = Instant::now();
        // The assembly's share is completed by `step` (it ran before t0).
        report.seconds = [
            (t1 - t0).as_secs_f64(),
            (t2 - t1).as_secs_f64(),
            (t3 - t2).as_secs_f64(),
            (t4 - t3).as_secs_f64(),
        ];
        Ok(report)
    }
}

impl Stepper {
    /// λ such that the enclosed volume of X^n + Y₀ + λ Y_δ is V^n + τ Φ*, with Y₀ and Y_δ
    /// the node motions of the two solves (in `rhs`) and Φ* the volume rate asked for (0, or
    /// the drift correction's). The linearized λ meets ∫_{S^n} u·ν = Φ*, which leaves an
    /// O(τ²) volume error per step (the surface's curvature of the motion); the discrete
    /// volume is a cubic polynomial in λ, so a few secant steps from the linearized λ
    /// (slope τ Φ_δ, the linearized one) make it exact to round-off. Hand-written: a scalar
    /// root of a cubic on a bracket-free well-conditioned start needs no crate.
    fn exact_volume_lambda(
        &self,
        surface: &mut Surface,
        lambda_lin: f64,
        slope_lin: f64,
        volume_rate: f64,
    ) -> Result<f64, StepError> {
        let n = self.pattern.n;
        let nv = surface.velocity.n_nodes;
        let (area, v_n) = crate::measure::area_volume(surface, &self.re)
            .ok_or(DegenerateElement { element: 0 })?;
        let target = v_n + self.params.tau * volume_rate;
        // The round-off of a computed volume, (1/3)Σ da x·ν: ε times the sum of the terms'
        // sizes, at most max|x| |S| / 3, with a margin for the sum's length and the nodes'
        // own rounding. The linearized λ's volume error is O(τ²): at small τ it falls below
        // this, and a secant step on round-off alone divides noise by the slope τΦ_δ = O(τ²)
        // (measured, bunny:5k at t = 0.081: λ = −1.2e13 at τ = 1e−14, λτ = −0.12, an impulse
        // that raised ½∫|u|² by 1.4e−3; at τ = 1.5e−11 λ alternated ±1e7 from step to step).
        let x_max = surface.nodes.iter().map(|x| norm(*x)).fold(0.0, f64::max);
        let roundoff = 16.0 * f64::EPSILON * x_max * area / 3.0;
        let x_n = surface.nodes.clone();
        let (x0, xd) = self.rhs.split_at(n);
        let mut volume_at = |lambda: f64| -> Option<f64> {
            for (g, x) in surface.nodes.iter_mut().enumerate().take(nv) {
                let b = FIELDS * g + field::Y;
                for c in 0..3 {
                    x[c] = x_n[g][c] + x0[b + c] + lambda * xd[b + c];
                }
            }
            crate::measure::area_volume(surface, &self.re).map(|(_, v)| v - target)
        };
        // Secant steps to round-off; a degenerate trial surface keeps the best λ so far (at
        // worst the linearized one).
        let mut best = (lambda_lin, f64::INFINITY);
        if let Some(f0) = volume_at(lambda_lin) {
            best = (lambda_lin, f0);
            let (mut l0, mut f0) = (lambda_lin, f0);
            let mut l1 = l0 - f0 / slope_lin;
            // Nothing above round-off to correct: the linearized λ stays.
            let iterations = if f0.abs() <= roundoff { 0 } else { 8 };
            for _ in 0..iterations {
                let Some(f1) = volume_at(l1) else { break };
                if f1.abs() < best.1.abs() {
                    best = (l1, f1);
                }
                if f1.abs() <= roundoff || f1 == f0 {
                    break;
                }
                let l2 = l1 - f1 * (l1 - l0) / (f1 - f0);
                (l0, f0) = (l1, f1);
                l1 = l2;
            }
        }
        let lambda = best.0;
        surface.nodes = x_n;
        Ok(lambda)
    }

    /// The drift correction's rates of the BDF2 step (method §11): the BDF2 derivative at
    /// t_{n+1} of area and volume that lands on the targets, (α₀ (A⁰ − A^n)/τ_c −
    /// α₂ (A^n − A^{n−1})/τ) over |S*| for (D), and the same for the volume as λ's target of
    /// ∫ u·ν. A^{n−1}, V^{n−1} are those of X^n − Y^n. Both vanish on the exact flow.
    fn bdf2_drift_rates(
        &self,
        surface: &mut Surface,
        state: &State,
        c: Bdf2Coefficients,
        x_n: &[Vec3],
        tg: InvariantTargets,
        t_c: f64,
    ) -> Result<(f64, f64), StepError> {
        let (area_star, _) = crate::measure::area_volume(surface, &self.re)
            .ok_or(DegenerateElement { element: 0 })?;
        let x_star = std::mem::replace(&mut surface.nodes, x_n.to_vec());
        let av_n = crate::measure::area_volume(surface, &self.re);
        for (x, y) in surface.nodes.iter_mut().zip(&state.y) {
            for k in 0..3 {
                x[k] -= y[k];
            }
        }
        let av_prev = crate::measure::area_volume(surface, &self.re);
        surface.nodes = x_star;
        let ((a_n, v_n), (a_p, v_p)) = av_n.zip(av_prev).ok_or(DegenerateElement { element: 0 })?;
        let tau = self.params.tau;
        let rate = |target: f64, now: f64, before: f64| {
            c.alpha0 * (target - now) / t_c - c.alpha2 * (now - before) / tau
        };
        Ok((
            rate(tg.area, a_n, a_p) / area_star,
            rate(tg.volume, v_n, v_p),
        ))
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

#[cfg(test)]
mod tests {
    use super::{drift_horizon, State};

    fn after(tau: f64, prev_tau: f64, horizon: f64) -> f64 {
        let state = State {
            prev_tau,
            drift_horizon: horizon,
            ..Default::default()
        };
        drift_horizon(tau, &state)
    }

    /// At constant τ the horizon is τ exactly (fixed-τ runs unchanged bit for bit); after a
    /// fall from 1e−2 to 1e−4 it starts at the long step, falls by τ/2 per step while its
    /// excess over τ is above 2τ, then geometrically, and is within 1e−12 of τ after 200
    /// more steps; a growing τ gives max(τ_n, τ_{n−1}).
    #[test]
    fn the_horizon_falls_at_half_the_speed_of_time() {
        let tau = 1e-4;
        let mut h = after(tau, 0.0, 0.0);
        assert_eq!(h, tau);
        for _ in 0..10 {
            h = after(tau, tau, h);
            assert_eq!(h, tau);
        }
        let mut h = after(tau, 1e-2, 1e-2);
        assert_eq!(h, 1e-2);
        let mut n = 0;
        while h - tau > 4.25 * tau {
            let next = after(tau, tau, h);
            assert!(((h - next) - 0.5 * tau).abs() < 1e-15, "{h} -> {next}");
            h = next;
            n += 1;
        }
        // ⌈(1e−2 − 1e−4 − 4.25e−4)/(τ/2)⌉ = ⌈189.5⌉ = 190 steps of τ/2.
        assert_eq!(n, 190);
        for _ in 0..200 {
            let next = after(tau, tau, h);
            assert!(next <= h && next >= tau);
            h = next;
        }
        assert!(h - tau < 1e-12 * tau, "{h}");
        assert_eq!(after(2e-4, 1e-4, 1e-4), 2e-4);
    }
}
