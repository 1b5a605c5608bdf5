//! summary.json: the wall-time split, the running extrema carried through checkpoints, and
//! the summary of a run (method §6 quantities at the end and their extrema over the run).

use super::Run;
use crate::fe::geometry::norm;
use serde::Serialize;

/// Wall-time split of a run.
#[derive(Clone, Copy, Debug, Default, Serialize, serde::Deserialize)]
pub struct Seconds {
    /// Element kernels and scatter.
    pub assembly: f64,
    /// Numeric LU.
    pub factorization: f64,
    /// Triangular solves.
    pub solve: f64,
    /// Everything else (diagnostics, output, mesh update).
    pub other: f64,
    /// The local error estimate (nodal normals and the estimate itself; part of `other`).
    #[serde(default)]
    pub estimate: f64,
    /// Attempts the controller or the guard rejected (their whole step).
    #[serde(default)]
    pub rejected: f64,
    /// Remeshing, the rebuilt stepper included.
    #[serde(default)]
    pub remesh: f64,
}

/// Running extrema kept for the summary (and carried through checkpoints).
#[derive(Clone, Copy, Debug, Default, Serialize, serde::Deserialize)]
pub struct Extrema {
    /// max_t ‖div_P u‖.
    pub e_div: f64,
    /// max over steps ≥ 2 of ‖div_P u‖ (first step left out, method §9).
    pub e_div_after_first: f64,
    /// max ΔA.
    pub e_area: f64,
    /// max ΔV.
    pub e_volume: f64,
    /// max q_S.
    pub q_s_max: f64,
    /// max |Φ(λ)| / ∫|u|.
    pub phi_max: f64,
    /// max |X − X⁰| at nodes.
    pub max_displacement: f64,
    /// Steps where the λ guard held λ = 0.
    pub lambda_guarded_steps: usize,
    /// Wall seconds.
    pub seconds: Seconds,
    /// Last E_total (energy guard).
    pub last_e_total: f64,
    /// E_total one accepted step before the last (BDF2's two-step energy law; 0: none).
    #[serde(default)]
    pub e_total_before_last: f64,
    /// Steps rejected by adaptive stepping.
    #[serde(default)]
    pub rejected_steps: usize,
    /// Smallest τ of an accepted step.
    #[serde(default)]
    pub tau_min_used: f64,
    /// Remeshing events (steps after which the mesh changed).
    #[serde(default)]
    pub remesh_events: usize,
    /// Edges split over the run.
    #[serde(default)]
    pub remesh_splits: usize,
    /// Edges collapsed over the run.
    #[serde(default)]
    pub remesh_collapses: usize,
    /// Edges flipped over the run.
    #[serde(default)]
    pub remesh_flips: usize,
    /// Largest |relative jump| of area, volume and E_total in one remeshing event.
    #[serde(default)]
    pub remesh_max_jump: [f64; 3],
    /// Steps after which `--bdf2-recenter` moved edge nodes.
    #[serde(default)]
    pub recenter_events: usize,
    /// Edge nodes moved by `--bdf2-recenter` over the run.
    #[serde(default)]
    pub recentered_nodes: usize,
    /// Largest |relative jump| of area, volume and E_total in one recentering.
    #[serde(default)]
    pub recenter_max_jump: [f64; 3],
}

/// summary.json.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Scene.
    pub scenario: String,
    /// Mesh.
    pub mesh: String,
    /// k.
    pub order: usize,
    /// Triangles.
    pub triangles: usize,
    /// P_k nodes.
    pub nodes: usize,
    /// Unknowns.
    pub dofs: usize,
    /// Steps taken.
    pub steps: usize,
    /// End time reached.
    pub t_end: f64,
    /// τ.
    pub tau: f64,
    /// Re.
    pub re: f64,
    /// Be.
    pub be: f64,
    /// Constraint on.
    pub volume_constraint: bool,
    /// D of the rate form of BGN (`--mesh-diffusivity`); null: the paper's (K).
    pub mesh_diffusivity: Option<f64>,
    /// |S(0)|.
    pub area0: f64,
    /// |Ω(0)|.
    pub volume0: f64,
    /// max_t ‖div_P u‖.
    pub e_div: f64,
    /// The same without the first step.
    pub e_div_without_first_step: f64,
    /// max ΔA.
    pub e_area: f64,
    /// max ΔV.
    pub e_volume: f64,
    /// Final E_H.
    pub e_helfrich_final: f64,
    /// Final E_kin.
    pub e_kinetic_final: f64,
    /// Final E_total.
    pub e_total_final: f64,
    /// Final ω.
    pub omega_final: f64,
    /// Final r_S.
    pub aspect_ratio_final: f64,
    /// |L_z(T) − L_z(0)|.
    pub l_z_drift: f64,
    /// max q_S.
    pub q_s_max: f64,
    /// max |Φ(λ)|/∫|u|.
    pub phi_max: f64,
    /// Steps with λ held at 0 by the guard.
    pub lambda_guarded_steps: usize,
    /// Attempts rejected and retried with a smaller τ (adaptive runs).
    pub rejected_steps: usize,
    /// Smallest τ used.
    pub tau_min_used: f64,
    /// Remeshing events, and the splits, collapses and flips they made.
    pub remesh: [usize; 4],
    /// Largest |relative jump| of area, volume and E_total in one remeshing event.
    pub remesh_max_jump: [f64; 3],
    /// `--bdf2-recenter`: the steps after which edge nodes were moved back, and the nodes.
    pub recentered: [usize; 2],
    /// Largest |relative jump| of area, volume and E_total in one recentering.
    pub recenter_max_jump: [f64; 3],
    /// Final |∫ u| (linear momentum).
    pub momentum_final: f64,
    /// Final |∫ x × u| (angular momentum about the origin).
    #[serde(default)]
    pub angular_momentum_final: f64,
    /// The rigid part of the final ½∫|u|²: ½‖r‖², r the L² projection of u onto the rigid motions
    /// a + ω × (x − c) (what `--hold-momentum` removes; method §5).
    #[serde(default)]
    pub rigid_kinetic_final: f64,
    /// max |X − X⁰|.
    pub max_displacement: f64,
    /// Wall seconds.
    pub wall_seconds: f64,
    /// Split.
    pub seconds: Seconds,
    /// Assembly backend.
    pub backend: String,
    /// Adapter name (GPU backend) or "cpu".
    pub adapter: String,
    /// Precision.
    pub precision: String,
    /// Linear solver.
    pub solver: String,
    /// Numeric factorizations done (fewer than steps with LU reuse).
    pub factorizations: usize,
    /// MPI ranks taking part in the solves (1: the sequential build, or one rank).
    pub mpi_ranks: usize,
    /// MUMPS's report of the last factorization (null for the other solvers): entries of
    /// the factors, flops of the elimination, memory in MB in all and on the largest rank.
    pub mumps_factors: Option<MumpsFactors>,
    /// Killing residuals r₀…r₃ at the final state (killing scene only).
    pub killing_residuals: Option<crate::scheme::killing::KillingResiduals>,
    /// Spread (max − min) of ω over the last quarter of the run.
    pub omega_spread_last_quarter: f64,
    /// "completed", "interrupted", or "stopped: …".
    pub status: String,
}

/// What MUMPS reports of its last factorization (for the memory and time estimates of
/// larger runs, docs/results/mpi.md).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct MumpsFactors {
    /// Entries of L + U (INFOG(29)).
    pub entries: usize,
    /// Flops of the elimination (RINFOG(3)).
    pub flops: f64,
    /// Memory of the factorization summed over the ranks, MB (INFOG(22)).
    pub memory_mb: usize,
    /// Memory of the largest rank, MB (INFOG(21)).
    pub max_rank_memory_mb: usize,
    /// Pivots the threshold test delayed to a parent front (INFOG(13)): what makes the
    /// factors and flops of one pattern grow with the values (the step's τ and state).
    pub delayed_pivots: usize,
}

impl Run {
    #[cfg(fds_mumps)]
    fn mumps_factors(&self) -> Option<MumpsFactors> {
        self.stepper
            .solver()
            .backend()
            .stats()
            .mumps
            .map(|m| MumpsFactors {
                entries: m.entries,
                flops: m.flops,
                memory_mb: m.memory_mb,
                max_rank_memory_mb: m.max_rank_memory_mb,
                delayed_pivots: m.delayed,
            })
    }

    #[cfg(not(fds_mumps))]
    fn mumps_factors(&self) -> Option<MumpsFactors> {
        None
    }

    /// The summary of the run so far.
    pub fn summary(&self, status: String) -> Summary {
        let d = &self.diag;
        let e = &self.extrema;
        Summary {
            scenario: self.config.scenario.name().into(),
            mesh: self.config.mesh.clone(),
            order: self.config.order,
            triangles: self.surface.n_cells(),
            nodes: self.surface.velocity.n_nodes,
            dofs: self.stepper.n_unknowns(),
            steps: self.state.step,
            t_end: self.state.t,
            tau: self.config.tau,
            re: self.config.re,
            be: self.config.be,
            volume_constraint: self.config.volume_constraint,
            mesh_diffusivity: self.config.mesh_diffusivity,
            area0: self.diag0.area,
            volume0: self.diag0.volume,
            e_div: e.e_div,
            e_div_without_first_step: e.e_div_after_first,
            e_area: e.e_area,
            e_volume: e.e_volume,
            e_helfrich_final: d.e_helfrich,
            e_kinetic_final: d.e_kinetic,
            e_total_final: d.e_total,
            omega_final: d.omega,
            aspect_ratio_final: d.aspect_ratio,
            l_z_drift: (d.l_z - self.diag0.l_z).abs(),
            q_s_max: e.q_s_max,
            phi_max: e.phi_max,
            lambda_guarded_steps: e.lambda_guarded_steps,
            rejected_steps: e.rejected_steps,
            tau_min_used: if e.tau_min_used > 0.0 {
                e.tau_min_used
            } else {
                self.config.tau
            },
            remesh: [
                e.remesh_events,
                e.remesh_splits,
                e.remesh_collapses,
                e.remesh_flips,
            ],
            remesh_max_jump: e.remesh_max_jump,
            recentered: [e.recenter_events, e.recentered_nodes],
            recenter_max_jump: e.recenter_max_jump,
            momentum_final: norm(d.momentum),
            angular_momentum_final: norm(d.angular_momentum),
            rigid_kinetic_final: crate::scheme::momentum::rigid_kinetic_energy(
                &self.surface,
                &self.re_el,
                &self.state.u,
            )
            .unwrap_or(f64::NAN),
            max_displacement: e.max_displacement,
            wall_seconds: self.wall_before + self.started.elapsed().as_secs_f64(),
            seconds: e.seconds,
            backend: self.backend.clone(),
            adapter: self
                .stepper
                .gpu_info()
                .map_or_else(|| "cpu".to_string(), |g| g.0),
            precision: self.stepper.gpu_info().map_or("f64", |g| g.1).to_string(),
            solver: format!(
                "{}{}",
                self.config.solver,
                if self.config.reuse_lu {
                    " + GMRES reuse of the last LU"
                } else {
                    ""
                }
            ),
            factorizations: (self.retired_solver_stats + self.stepper.solver_stats())
                .factorizations,
            mpi_ranks: crate::solve::mpi_ranks(),
            mumps_factors: self.mumps_factors(),
            killing_residuals: None,
            omega_spread_last_quarter: 0.0,
            status,
        }
    }
}
