//! A simulation run: set-up, the time loop with its stability guard, diagnostics.csv,
//! VTU frames, checkpoints, summary.json.

mod backend;
pub mod checkpoint;
pub mod config;
pub mod controller;
mod error;
pub mod estimate;
mod guard;
pub mod output;
mod summary;

use backend::choose_backend;
pub use backend::solver_config;
pub use error::RunError;
pub use guard::ENERGY_ROUND_OFF as ENERGY_FLOOR;
pub use summary::{Extrema, Seconds, Summary};

use crate::fe::geometry::{norm, ReferenceElement, Vec3};
use crate::mesh::load::load_surface_lifted;
use crate::mesh::Surface;
use crate::scheme::curvature::bgn_mean_curvature;
use crate::scheme::step::{divergence_error, StepError};
use crate::scheme::{diagnostics, Diagnostics, State, StepReport, Stepper};
pub use config::{BackendChoice, ConfigError, PrecisionChoice, RunConfig, RunOptions};
use output::{CsvWriter, Frames};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// What the progress reporter is told after every step.
pub struct Progress<'a> {
    /// Steps done.
    pub step: usize,
    /// Steps planned.
    pub steps: usize,
    /// t.
    pub t: f64,
    /// T.
    pub t_end: f64,
    /// Latest diagnostics.
    pub diag: &'a Diagnostics,
    /// ΔA.
    pub d_area: f64,
    /// ΔV.
    pub d_volume: f64,
    /// τ of the step.
    pub tau: f64,
}

/// What the remeshing after a step did: its operations and its relative jumps of area,
/// volume and E_total.
#[derive(Clone, Copy, Debug, Default)]
pub struct RemeshEvent {
    /// Splits, collapses, flips.
    pub stats: crate::mesh::remesh::RemeshStats,
    /// (ΔA/A, ΔV/V, ΔE_total/E_total) of the event, with the recentering's before it.
    pub jumps: [f64; 3],
    /// Edge nodes moved back by `--bdf2-recenter` after the same step.
    pub recentered: usize,
}

/// A set-up run.
pub struct Run {
    /// Resolved configuration.
    pub config: RunConfig,
    /// Current surface (X^n in its nodes).
    pub surface: Surface,
    /// Initial node positions.
    pub nodes0: Vec<Vec3>,
    /// Current state.
    pub state: State,
    /// Stepper.
    pub stepper: Stepper,
    re_el: ReferenceElement,
    /// Diagnostics at t = 0.
    pub diag0: Diagnostics,
    /// Latest diagnostics.
    pub diag: Diagnostics,
    /// Extrema so far.
    pub extrema: Extrema,
    /// The step-size controller's memory (adaptive runs; carried through checkpoints).
    pub control: controller::ControllerState,
    /// Remeshing thresholds (from the initial mesh), when remeshing is on.
    pub remesh: Option<crate::mesh::remesh::RemeshParams>,
    csv: CsvWriter,
    frames: Frames,
    started: Instant,
    wall_before: f64,
    interrupt: Arc<AtomicBool>,
    /// One-line notices for the user (backend choice, precision).
    pub notices: Vec<String>,
    backend: String,
    /// The surface's own mean curvature, its pattern and ordering kept per triangulation.
    curvature: crate::scheme::curvature::MeanCurvature,
    /// The solver counters of the steppers that remeshing replaced (summed in the summary).
    pub(crate) retired_solver_stats: crate::solve::ReuseStats,
}

/// What a new and a resumed run both build for a surface: the stepper with its solver and
/// the element loop of the backend choice, with that choice's name and notices.
fn machinery(
    config: &RunConfig,
    surface: &Surface,
    params: crate::scheme::step::StepParams,
) -> Result<(Stepper, String, Vec<String>), RunError> {
    let mut stepper =
        Stepper::with_solver(surface, params, solver_config(config)?).map_err(StepError::from)?;
    let mut notices = Vec::new();
    let backend = choose_backend(config, surface, &mut stepper, &mut notices)?;
    Ok((stepper, backend, notices))
}

/// E_H of the surface itself where the energy law checks it (method §10: the step's H was
/// solved on the previous surface; the curvature of S^{n+1} is one more mass solve).
fn surface_energy(
    config: &RunConfig,
    surface: &Surface,
    re_el: &ReferenceElement,
    curvature: &mut crate::scheme::curvature::MeanCurvature,
) -> Result<Option<f64>, crate::scheme::curvature::CurvatureError> {
    if config.energy_law != config::EnergyLaw::Surface {
        return Ok(None);
    }
    let h = curvature.compute(surface, re_el)?;
    Ok(Some(crate::scheme::diagnostics::helfrich_energy(
        surface, re_el, &h, config.be,
    )?))
}

/// The drift correction's targets: the initial area, and the initial volume where the
/// constraint holds it.
fn targets(config: &RunConfig, d0: &Diagnostics) -> Option<crate::scheme::step::InvariantTargets> {
    held_targets(config, d0.area, d0.volume)
}

/// The drift correction's targets (area, volume) with the run's horizon floor, where the
/// run holds the invariants.
fn held_targets(
    config: &RunConfig,
    area: f64,
    volume: f64,
) -> Option<crate::scheme::step::InvariantTargets> {
    config
        .hold_invariants
        .then_some(crate::scheme::step::InvariantTargets {
            area,
            volume,
            horizon_min: config.drift_horizon_min,
        })
}

/// The momenta that `--hold-momentum` holds: those at t = 0.
fn momentum_target(
    config: &RunConfig,
    d0: &Diagnostics,
) -> Option<crate::scheme::momentum::Momenta> {
    config
        .hold_momentum
        .then_some(crate::scheme::momentum::Momenta {
            linear: d0.momentum,
            angular: d0.angular_momentum,
        })
}

/// Whether `run` solves the problem whose state the checkpoint `path` (configuration `ck`)
/// holds: the fields that define the equations and the initial condition must agree; the
/// time stepping, the guard's bounds and the output may differ.
fn same_problem(ck: &RunConfig, run: &RunConfig, path: &std::path::Path) -> Result<(), RunError> {
    let unset_or = |v: Option<f64>| v.map_or_else(|| "unset".to_string(), |v| v.to_string());
    let fields: [(&'static str, String, String); 16] = [
        (
            "scenario",
            format!("{:?}", ck.scenario),
            format!("{:?}", run.scenario),
        ),
        ("mesh", ck.mesh.clone(), run.mesh.clone()),
        ("order", ck.order.to_string(), run.order.to_string()),
        ("re", ck.re.to_string(), run.re.to_string()),
        ("be", ck.be.to_string(), run.be.to_string()),
        (
            "volume-constraint",
            ck.volume_constraint.to_string(),
            run.volume_constraint.to_string(),
        ),
        ("lift", format!("{:?}", ck.lift), format!("{:?}", run.lift)),
        (
            "redistribute",
            ck.redistribute.to_string(),
            run.redistribute.to_string(),
        ),
        ("relax", ck.relax.to_string(), run.relax.to_string()),
        ("relax-tau", unset_or(ck.relax_tau), unset_or(run.relax_tau)),
        (
            "mesh-diffusivity",
            unset_or(ck.mesh_diffusivity),
            unset_or(run.mesh_diffusivity),
        ),
        ("remesh", ck.remesh.to_string(), run.remesh.to_string()),
        (
            "hold-invariants",
            ck.hold_invariants.to_string(),
            run.hold_invariants.to_string(),
        ),
        (
            "hold-momentum",
            ck.hold_momentum.to_string(),
            run.hold_momentum.to_string(),
        ),
        (
            "exact-volume",
            ck.exact_volume.to_string(),
            run.exact_volume.to_string(),
        ),
        (
            "collapse-needles",
            unset_or(ck.collapse_needles),
            unset_or(run.collapse_needles),
        ),
    ];
    match fields.into_iter().find(|(_, a, b)| a != b) {
        None => Ok(()),
        Some((name, a, b)) => Err(ConfigError::Invalid {
            name: "start",
            value: path.display().to_string(),
            why: format!(
                "the checkpoint's run has {name} = {a}, this run {b}: a continuation must solve \
                 the same problem (give --{name} as that run had it)"
            ),
        }
        .into()),
    }
}

/// The surface a checkpoint's state lives on: the mesh file lifted as `config` says, with
/// the checkpoint's own triangulation when it remeshed (numbered as when it was written),
/// and its nodes.
fn checkpoint_surface(
    config: &RunConfig,
    ck: &checkpoint::Checkpoint,
    path: &std::path::Path,
) -> Result<Surface, RunError> {
    let (mut surface, _) = load_surface_lifted(&config.mesh, config.order, config.lift)?;
    if let Some(tris) = &ck.triangles {
        surface = surface.with_triangles(tris.clone(), &ck.nodes);
    }
    if surface.velocity.n_nodes != ck.nodes.len() {
        return Err(checkpoint::CheckpointError::Invalid {
            path: path.display().to_string(),
            msg: format!(
                "its triangulation has {} P_k nodes, its state {}",
                surface.velocity.n_nodes,
                ck.nodes.len()
            ),
        }
        .into());
    }
    surface.nodes.clone_from(&ck.nodes);
    Ok(surface)
}

/// The drift correction's targets of a run from checkpoint `ck`: those it stored, else the
/// initial area and volume.
fn checkpoint_targets(
    config: &RunConfig,
    ck: &checkpoint::Checkpoint,
) -> Option<crate::scheme::step::InvariantTargets> {
    match ck.targets {
        Some((area, volume)) => held_targets(config, area, volume),
        None => targets(config, &ck.diag0),
    }
}

/// The diagnostics of `state` on `surface`, with the surface's own E_H where the energy law
/// checks it.
fn state_diagnostics(
    config: &RunConfig,
    surface: &Surface,
    re_el: &ReferenceElement,
    state: &State,
    curvature: &mut crate::scheme::curvature::MeanCurvature,
) -> Result<Diagnostics, RunError> {
    let mut d =
        diagnostics(surface, re_el, state, config.re, config.be).map_err(StepError::from)?;
    d.e_helfrich_surface = surface_energy(config, surface, re_el, curvature)?;
    Ok(d)
}

/// The outputs a run that starts in `config.out` opens: config.toml, a new diagnostics.csv
/// and the frame series.
fn open_outputs(config: &RunConfig) -> Result<(CsvWriter, Frames), RunError> {
    let text = toml::to_string(config).map_err(|e| RunError::OutDir {
        path: config.out.display().to_string(),
        msg: e.to_string(),
    })?;
    crate::io::atomic::write_atomic(&config.out.join("config.toml"), text.as_bytes())?;
    let csv = CsvWriter::create(&config.out.join("diagnostics.csv"))?;
    Ok((csv, Frames::new(&config.out, config.vtu)))
}

/// The scene's factors on the measured cap that apply to `config`, with what each is for:
/// one for runs that hold the momenta, one for the implicit mesh velocity (factors of 1 left
/// out).
fn cap_factors(config: &RunConfig) -> Vec<(f64, &'static str)> {
    let d = config.scenario.defaults();
    [
        (
            config.hold_momentum,
            d.held_momentum_cap_scale,
            "with the momenta held",
        ),
        (
            config.mesh_velocity == crate::scheme::step::MeshVelocity::Implicit,
            d.implicit_mesh_velocity_cap_scale,
            "with the implicit mesh velocity",
        ),
        (
            config.time_scheme == crate::scheme::step::TimeScheme::Bdf2
                && config.bdf2_surface == crate::scheme::step::Bdf2Surface::Predicted,
            controller::BDF2_PREDICTED_CAP_SCALE,
            "with the predicted S*",
        ),
    ]
    .into_iter()
    .filter(|&(on, f, _)| on && f != 1.0)
    .map(|(_, f, why)| (f, why))
    .collect()
}

/// What the scene's factors on the cap are, for the notice: empty without any.
fn cap_scale_note(config: &RunConfig) -> String {
    let parts: Vec<String> = cap_factors(config)
        .iter()
        .map(|(f, why)| format!("×{f} {why}"))
        .collect();
    if parts.is_empty() {
        String::new()
    } else {
        format!(", {}", parts.join(", "))
    }
}

/// The measured stability cap on τ for `config` on `surface` (method §10).
fn stability_cap(config: &RunConfig, surface: &Surface) -> f64 {
    cap_factors(config).iter().map(|(f, _)| f).product::<f64>()
        * controller::stability_tau_max_for(
            config.time_scheme,
            config.re,
            config.be,
            surface.mesh_size(),
        )
}

impl Run {
    /// Sets up a new run in `config.out` (created; must be empty of a previous run).
    pub fn new(config: RunConfig, interrupt: Arc<AtomicBool>) -> Result<Self, RunError> {
        if let Some(start) = config.start.clone() {
            return Self::continued(config, &start, interrupt);
        }
        let (mut surface, _report) = load_surface_lifted(&config.mesh, config.order, config.lift)?;
        crate::scheme::curvature::redistribute(
            &mut surface,
            &ReferenceElement::new(config.order),
            config.redistribute,
            !config.redistribute_free,
        )?;
        output::prepare_dir(&config.out)?;
        let params = config.step_params();
        let re_el = ReferenceElement::new(config.order);
        let n = surface.velocity.n_nodes;
        let scene = config.scenario;
        let initial_u = |s: &Surface| -> Vec<Vec3> {
            s.nodes.iter().map(|&x| scene.initial_velocity(x)).collect()
        };
        let mut state = State {
            u: initial_u(&surface),
            y: vec![[0.0; 3]; n],
            h: bgn_mean_curvature(&surface, &re_el, config.mesh_drag())?,
            p: vec![0.0; surface.pressure.n_nodes],
            ..Default::default()
        };
        state.lambda = 0.0;
        let (mut stepper, backend, mut notices) = machinery(&config, &surface, params)?;
        // Shape relaxation (--relax): the interpolated nodes carry discrete-curvature noise of
        // size h^{k−1}, which the bending force turns into a mesh-scale flow in step 1 (method
        // §9; measured: without bending the step-1 kick is gone). Pseudo-steps with u reset to
        // u⁰ let the discrete surface relax that noise (a normal change of O(h^{k+1}), within
        // the interpolation error) and reach BGN equilibrium, before t = 0. They use the
        // paper's (K) even with the rate form: reaching BGN equilibrium is their purpose.
        if config.relax > 0 {
            stepper.params.mesh_diffusivity = None;
            // Pseudo-steps are Euler steps: u is reset after each, so there is no history.
            stepper.params.time_scheme = crate::scheme::step::TimeScheme::Bdf1;
            stepper.params.tau = config.relax_tau.unwrap_or(config.tau);
            for _ in 0..config.relax {
                stepper.step(&mut surface, &mut state)?;
                // u⁰ at the moved nodes (for the Killing field this keeps div_P u⁰ = 0).
                state.u = initial_u(&surface);
                state.y = vec![[0.0; 3]; n];
            }
            stepper.params.mesh_diffusivity = config.mesh_diffusivity;
            stepper.params.time_scheme = config.time_scheme;
            stepper.params.tau = config.tau;
            state.h = bgn_mean_curvature(&surface, &re_el, config.mesh_drag())?;
            state.step = 0;
            state.t = 0.0;
            state.clear_history();
            state.lambda = 0.0;
            state.p.iter_mut().for_each(|p| *p = 0.0);
            notices.push(format!(
                "relaxed the initial surface with {} pseudo-steps",
                config.relax
            ));
        }
        let mut curvature = crate::scheme::curvature::MeanCurvature::default();
        let diag0 = state_diagnostics(&config, &surface, &re_el, &state, &mut curvature)?;
        let remesh = config.remesh.then(|| crate::mesh::remesh::RemeshParams {
            q_needle: config.collapse_needles.unwrap_or(f64::MAX),
            ..crate::mesh::remesh::RemeshParams::from_initial(
                &surface,
                config.scenario.defaults().remesh_lo_fraction,
            )
        });
        stepper.targets = targets(&config, &diag0);
        stepper.momentum = momentum_target(&config, &diag0);
        stepper.exact_volume = config.exact_volume;
        let (csv, frames) = open_outputs(&config)?;
        let tau_cap = stability_cap(&config, &surface);
        if config.adaptive && config.tau_max <= 0.0 {
            notices.push(format!(
                "adaptive τ capped at {tau_cap:.3e} = {:.3} h³ (h = {:.4}, the measured stability \
                 limit at Re = {}, Be = {}{}; --tau-max overrides)",
                tau_cap / surface.mesh_size().powi(3),
                surface.mesh_size(),
                config.re,
                config.be,
                cap_scale_note(&config)
            ));
        } else if !config.adaptive && config.tau > tau_cap {
            notices.push(format!(
                "τ = {} is above the measured stability limit {tau_cap:.3e} = {:.3} h³ at Re = {}, \
                 Be = {} (h = {:.4}): expect slow growth of E_kin (docs/method.md §10)",
                config.tau,
                tau_cap / surface.mesh_size().powi(3),
                config.re,
                config.be,
                surface.mesh_size()
            ));
        }
        let run = Self {
            remesh,
            nodes0: surface.nodes.clone(),
            surface,
            state,
            stepper,
            re_el,
            diag: diag0,
            diag0,
            extrema: Extrema {
                last_e_total: diag0.e_total_law(),
                q_s_max: diag0.q_s,
                ..Default::default()
            },
            control: controller::ControllerState {
                tau_cap,
                ..Default::default()
            },
            csv,
            frames,
            config,
            started: Instant::now(),
            wall_before: 0.0,
            interrupt,
            notices,
            backend,
            curvature,
            retired_solver_stats: Default::default(),
        };
        run.started_output()
    }

    /// Sets up a run in `config.out` that continues the state of another run's checkpoint
    /// (`--start`): its surface, triangulation, u, H, p, λ, the step history (Y^n/τ_{n−1}
    /// is the advecting mesh velocity), X⁰ and the t = 0 diagnostics (ΔA, ΔV and the drift
    /// correction's targets stay those of the whole trajectory), with this run's time
    /// stepping: τ, adaptivity, tolerance, time scheme, T. Steps count from 0 at the
    /// checkpoint's t; the extrema are this run's. The problem must be the checkpoint's:
    /// a field of the model that differs is an error naming it.
    fn continued(
        config: RunConfig,
        start: &std::path::Path,
        interrupt: Arc<AtomicBool>,
    ) -> Result<Self, RunError> {
        let path = checkpoint::locate(start);
        let ck = checkpoint::read(&path)?;
        same_problem(&ck.config, &config, &path)?;
        let surface = checkpoint_surface(&config, &ck, &path)?;
        output::prepare_dir(&config.out)?;
        let params = config.step_params();
        let re_el = ReferenceElement::new(config.order);
        let (mut stepper, backend, mut notices) = machinery(&config, &surface, params)?;
        stepper.targets = checkpoint_targets(&config, &ck);
        stepper.momentum = momentum_target(&config, &ck.diag0);
        stepper.exact_volume = config.exact_volume;
        let ck_step = ck.state.step;
        let mut state = ck.state;
        state.step = 0;
        if config.time_scheme == crate::scheme::step::TimeScheme::Bdf1 {
            // BDF1 reads no history beyond Y^n, τ_{n−1} and u^{n−1}.
            state.prev_tau2 = 0.0;
            state.y_prev.clear();
            state.u_prev2.clear();
        }
        let mut curvature = crate::scheme::curvature::MeanCurvature::default();
        let diag = state_diagnostics(&config, &surface, &re_el, &state, &mut curvature)?;
        let d0 = ck.diag0;
        let (csv, frames) = open_outputs(&config)?;
        // The cap is the scene's at S⁰ (h of the initial triangulation, as the run that
        // wrote the checkpoint had it).
        let tau_cap = if ck.control.tau_cap > 0.0 {
            ck.control.tau_cap
        } else {
            stability_cap(&config, &surface)
        };
        notices.push(format!(
            "continuing the state of {} at t = {} (step {} of that run)",
            path.display(),
            state.t,
            ck_step
        ));
        let run = Self {
            remesh: ck.remesh.filter(|_| config.remesh),
            nodes0: ck.nodes0,
            surface,
            state,
            stepper,
            re_el,
            diag,
            diag0: d0,
            extrema: Extrema {
                e_area: ((diag.area - d0.area) / d0.area).abs(),
                e_volume: ((diag.volume - d0.volume) / d0.volume).abs(),
                q_s_max: diag.q_s,
                last_e_total: diag.e_total_law(),
                e_total_before_last: ck.extrema.e_total_before_last,
                ..Default::default()
            },
            // The energy bound's memory of the last step (ε, ΔE) and the velocity scale carry
            // over; the step-size memory starts afresh at this run's τ.
            control: controller::ControllerState {
                tau_cap,
                u_peak: ck.control.u_peak,
                eps_prev: ck.control.eps_prev,
                de_prev: ck.control.de_prev,
                ..Default::default()
            },
            csv,
            frames,
            config,
            started: Instant::now(),
            wall_before: 0.0,
            interrupt,
            notices,
            backend,
            curvature,
            retired_solver_stats: Default::default(),
        };
        run.started_output()
    }

    /// Resumes from the checkpoint in `dir`, optionally with a new end time.
    pub fn resume(
        dir: &std::path::Path,
        t_end: Option<f64>,
        interrupt: Arc<AtomicBool>,
    ) -> Result<Self, RunError> {
        let ck = checkpoint::read(&dir.join(checkpoint::FILE))?;
        let mut config = ck.config.clone();
        config.out = dir.to_path_buf();
        if let Some(t) = t_end {
            let steps = (t / config.tau).round();
            if !(t.is_finite() && t > 0.0) || steps > config::MAX_STEPS as f64 {
                return Err(ConfigError::Invalid {
                    name: "t-end",
                    value: t.to_string(),
                    why: format!(
                        "must be finite and > 0, at most {} steps of τ = {}",
                        config::MAX_STEPS,
                        config.tau
                    ),
                }
                .into());
            }
            config.t_end = t;
            config.steps = steps as usize;
        }
        let surface = checkpoint_surface(&config, &ck, &dir.join(checkpoint::FILE))?;
        let params = config.step_params();
        let re_el = ReferenceElement::new(config.order);
        let (mut stepper, backend, notices) = machinery(&config, &surface, params)?;
        stepper.params.tau = ck.tau;
        stepper.targets = checkpoint_targets(&config, &ck);
        stepper.momentum = momentum_target(&config, &ck.diag0);
        stepper.exact_volume = config.exact_volume;
        let mut curvature = crate::scheme::curvature::MeanCurvature::default();
        let diag = state_diagnostics(&config, &surface, &re_el, &ck.state, &mut curvature)?;
        let csv = CsvWriter::resume(&dir.join("diagnostics.csv"), ck.state.step)?;
        let frames = Frames::resume(dir, config.vtu, ck.state.t)?;
        Ok(Self {
            nodes0: ck.nodes0,
            surface,
            state: ck.state,
            stepper,
            re_el,
            diag,
            diag0: ck.diag0,
            extrema: ck.extrema,
            control: ck.control,
            remesh: ck.remesh,
            csv,
            frames,
            config,
            started: Instant::now(),
            wall_before: ck.wall_seconds,
            interrupt,
            notices,
            backend,
            curvature,
            retired_solver_stats: Default::default(),
        })
    }

    /// The first row of diagnostics.csv and the first frame of a run that starts (at t = 0
    /// or from `--start`'s state).
    fn started_output(mut self) -> Result<Self, RunError> {
        let (div0, _) =
            divergence_error(&self.surface, &self.re_el, &self.state.u).map_err(StepError::from)?;
        self.write_row(
            &StepReport {
                div_error: div0,
                ..Default::default()
            },
            &guard::Checked {
                est: Default::default(),
                bound: 0.0,
                est_seconds: 0.0,
            },
            &RemeshEvent::default(),
        )?;
        self.write_frame()?;
        Ok(self)
    }

    fn write_row(
        &mut self,
        r: &StepReport,
        c: &guard::Checked,
        event: &RemeshEvent,
    ) -> Result<(), RunError> {
        let d = &self.diag;
        let d0 = &self.diag0;
        let max_u = self.state.u.iter().map(|&u| norm(u)).fold(0.0, f64::max);
        let wall = self.wall_before + self.started.elapsed().as_secs_f64();
        let row = output::Row {
            step: self.state.step,
            t: self.state.t,
            area: d.area,
            volume: d.volume,
            d_area: ((d.area - d0.area) / d0.area).abs(),
            d_volume: ((d.volume - d0.volume) / d0.volume).abs(),
            e_helfrich: d.e_helfrich,
            e_kinetic: d.e_kinetic,
            e_total: d.e_total,
            div_error: r.div_error,
            q_s: d.q_s,
            q_t_max: d.q_t_max,
            lambda: r.lambda,
            phi: r.phi,
            omega: d.omega,
            l_z: d.l_z,
            aspect_ratio: d.aspect_ratio,
            d_sphere: d.d_sphere,
            wall_s: wall,
            phi_delta: r.phi_delta,
            lambda_guarded: r.lambda_guarded as u8,
            tau: self.stepper.params.tau,
            momentum: d.momentum,
            max_u,
            min_sqrt_g: d.min_sqrt_g,
            seconds: r.seconds,
            est: c.est,
            e_bound: c.bound,
            rejected: self.extrema.rejected_steps,
            remesh: event.stats,
            remesh_jumps: event.jumps,
            triangles: self.surface.n_cells(),
            e_helfrich_surface: d.e_helfrich_surface,
            recentered: event.recentered,
        };
        self.csv.write(&row)?;
        Ok(())
    }

    fn write_frame(&mut self) -> Result<(), RunError> {
        self.frames
            .write(&self.surface, &self.re_el, &self.state)
            .map_err(RunError::from)
    }

    /// Writes the checkpoint for the current state.
    pub fn checkpoint(&self) -> Result<(), RunError> {
        checkpoint::write(
            &self.config.out.join(checkpoint::FILE),
            &checkpoint::Checkpoint {
                config: self.config.clone(),
                state: self.state.clone(),
                nodes: self.surface.nodes.clone(),
                nodes0: self.nodes0.clone(),
                diag0: self.diag0,
                extrema: self.extrema,
                wall_seconds: self.wall_before + self.started.elapsed().as_secs_f64(),
                tau: self.stepper.params.tau,
                control: self.control,
                remesh: self.remesh,
                targets: self.stepper.targets.map(|t| (t.area, t.volume)),
                triangles: self.remesh.map(|_| self.surface.flat.triangles.clone()),
            },
        )?;
        Ok(())
    }

    /// Appends one rejected attempt to `rejections.log` in the run directory (step, t,
    /// τ, cause), so that a run's rejections can be read after the fact. A resumed run
    /// appends; attempts after the last checkpoint of an interrupted run appear again.
    fn log_rejection(&self, step: usize, t: f64, tau: f64, why: &str) -> Result<(), RunError> {
        use std::io::Write;
        let path = self.config.out.join("rejections.log");
        let line = format!("step {step} t = {t} tau = {tau:e}: {why}\n");
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .and_then(|mut f| f.write_all(line.as_bytes()))
            .map_err(|e| RunError::OutDir {
                path: path.display().to_string(),
                msg: e.to_string(),
            })
    }

    /// The fields that travel with the surface when it is remeshed or its nodes move (u, Y,
    /// u^{n−1}, X⁰, Y^{n−1}, u^{n−2}; H; p), taken out of the run for the move.
    fn take_fields(&mut self) -> crate::mesh::remesh::Fields {
        crate::mesh::remesh::Fields {
            vectors: vec![
                std::mem::take(&mut self.state.u),
                std::mem::take(&mut self.state.y),
                std::mem::take(&mut self.state.u_prev),
                std::mem::take(&mut self.nodes0),
                std::mem::take(&mut self.state.y_prev),
                std::mem::take(&mut self.state.u_prev2),
            ],
            scalars: vec![std::mem::take(&mut self.state.h)],
            pressure: vec![std::mem::take(&mut self.state.p)],
        }
    }

    /// Puts the fields of [`Run::take_fields`] back, in its order.
    fn restore_fields(&mut self, mut f: crate::mesh::remesh::Fields) {
        self.state.p = f.pressure.pop().unwrap_or_default();
        self.state.h = f.scalars.pop().unwrap_or_default();
        self.state.u_prev2 = f.vectors.pop().unwrap_or_default();
        self.state.y_prev = f.vectors.pop().unwrap_or_default();
        self.nodes0 = f.vectors.pop().unwrap_or_default();
        self.state.u_prev = f.vectors.pop().unwrap_or_default();
        self.state.y = f.vectors.pop().unwrap_or_default();
        self.state.u = f.vectors.pop().unwrap_or_default();
    }

    /// The diagnostics of the current surface and state, the surface law's E_H with them.
    fn retake_diagnostics(&mut self) -> Result<(), RunError> {
        self.diag = diagnostics(
            &self.surface,
            &self.re_el,
            &self.state,
            self.config.re,
            self.config.be,
        )
        .map_err(StepError::from)?;
        self.diag.e_helfrich_surface = surface_energy(
            &self.config,
            &self.surface,
            &self.re_el,
            &mut self.curvature,
        )?;
        Ok(())
    }

    /// Remeshes the current surface if an element left the size or shape bounds: the
    /// fields (u, Y, u^{n−1}, X⁰, H, p) go with it, the stepper is rebuilt on the new
    /// triangulation (pattern, analysis, element loop), and the diagnostics are re-taken.
    fn remesh_if_needed(&mut self) -> Result<RemeshEvent, RunError> {
        let Some(params) = self.remesh else {
            return Ok(RemeshEvent::default());
        };
        let t = Instant::now();
        let fields = self.take_fields();
        let done = crate::mesh::remesh::remesh(&self.surface, &params, &fields);
        // The fields go back: carried over to the new surface, or untouched.
        let (new_surface, f) = match done {
            Some((surface, moved, stats)) => (Some((surface, stats)), moved),
            None => (None, fields),
        };
        self.restore_fields(f);
        let Some((surface, stats)) = new_surface else {
            return Ok(RemeshEvent::default());
        };
        self.surface = surface;
        let before = self.diag;
        let tau = self.stepper.params.tau;
        let (mut stepper, _backend, _notices) =
            machinery(&self.config, &self.surface, self.config.step_params())?;
        stepper.params.tau = tau;
        self.retired_solver_stats += self.stepper.solver_stats();
        self.stepper = stepper;
        self.retake_diagnostics()?;
        let rel = |a: f64, b: f64| (a - b) / b.abs().max(f64::MIN_POSITIVE);
        let event = RemeshEvent {
            stats,
            jumps: [
                rel(self.diag.area, before.area),
                rel(self.diag.volume, before.volume),
                rel(self.diag.e_total_law(), before.e_total_law()),
            ],
            recentered: 0,
        };
        // The drift correction keeps its targets |S⁰|, |Ω⁰|, and the jump is steered back
        // over the next steps (at the rate jump/t_c, the drift horizon).
        self.stepper.targets = targets(&self.config, &self.diag0);
        self.stepper.momentum = momentum_target(&self.config, &self.diag0);
        self.stepper.exact_volume = self.config.exact_volume;
        let e = &mut self.extrema;
        e.remesh_events += 1;
        e.remesh_splits += stats.splits;
        e.remesh_collapses += stats.collapses;
        e.remesh_flips += stats.flips;
        for (m, j) in e.remesh_max_jump.iter_mut().zip(event.jumps) {
            *m = m.max(j.abs());
        }
        // The energy law continues from the remeshed surface's energy.
        e.last_e_total = self.diag.e_total_law();
        e.e_total_before_last = 0.0;
        e.q_s_max = e.q_s_max.max(self.diag.q_s);
        e.seconds.remesh += t.elapsed().as_secs_f64();
        Ok(event)
    }

    /// `--bdf2-recenter`: moves the drifted P2 edge nodes back to their edges' middles on
    /// the curved surface (`mesh::remesh::recenter_nodes`), with u, H and the step history
    /// (Y^n, Y^{n−1}, u^{n−1}, u^{n−2}, X⁰), and re-takes the diagnostics. Returns the
    /// nodes moved and the relative jumps of area, volume and E_total.
    fn recenter_if_needed(&mut self) -> Result<(usize, [f64; 3]), RunError> {
        let Some(thr) = self
            .config
            .bdf2_recenter
            .filter(|_| self.config.time_scheme == crate::scheme::step::TimeScheme::Bdf2)
        else {
            return Ok((0, [0.0; 3]));
        };
        let t = Instant::now();
        let mut fields = self.take_fields();
        let old_nodes = crate::mesh::remesh::recenter_nodes(&mut self.surface, &mut fields, thr);
        self.restore_fields(fields);
        let moved = old_nodes.len();
        if moved == 0 {
            self.extrema.seconds.remesh += t.elapsed().as_secs_f64();
            return Ok((0, [0.0; 3]));
        }
        // The move changes the discrete area and volume by the P2 interpolation error, a
        // jump that the drift correction steers back. Within the drift horizon (τ, at
        // constant τ) that would be an impulse on the flow, which no small τ undoes
        // (measured: perturbed-sphere:1 at THETA = 0.05 stopped in step 2 with E_total ×2e3
        // at any τ); over about the rate form's mesh time scale (min h_T)²/D it is not
        // (method §10, *A floor on the horizon*). So the horizon is raised to that scale,
        // and then shrinks as after a fall of τ (`drift_horizon`). A bdf2 run always has D
        // (the rate form); the horizon is read only with the drift correction on.
        if let Some(d) = self.config.mesh_diffusivity {
            let (h, q_s, _) = self.surface.edge_stats();
            let t_mesh = (h / q_s).powi(2) / d;
            self.state.drift_horizon = self.state.drift_horizon.max(t_mesh);
        }
        let before = self.diag;
        self.retake_diagnostics()?;
        // What the next step's energy law compares with. H moves with the nodes, but the
        // step solves H^{n+1} from the moved surface, whose discrete curvature is not the
        // moved H. So E_H's part of the jump is the change of the surface's own E_H
        // (`--energy-law surface` has it in the diagnostics already), and u's is that of its
        // transfer. (A THETA below the rate form's own offsets still stops runs on the law:
        // method §11, *Edge nodes*.)
        let mut law_after = self.diag.e_total_law();
        if self.config.energy_law == config::EnergyLaw::Scheme {
            let be = self.config.be;
            let own_energy = |run: &mut Self| -> Result<f64, RunError> {
                let h = run.curvature.compute(&run.surface, &run.re_el)?;
                Ok(
                    crate::scheme::diagnostics::helfrich_energy(&run.surface, &run.re_el, &h, be)
                        .map_err(StepError::from)?,
                )
            };
            let e_new = own_energy(self)?;
            // The old surface for a moment: the moved nodes back where they were.
            let swap = |nodes: &mut [Vec3]| {
                old_nodes
                    .iter()
                    .map(|&(g, x)| std::mem::replace(&mut nodes[g], x))
                    .collect::<Vec<_>>()
            };
            let new = swap(&mut self.surface.nodes);
            let e_old = own_energy(self);
            for (&(g, _), x) in old_nodes.iter().zip(new) {
                self.surface.nodes[g] = x;
            }
            let e_old = e_old?;
            law_after =
                self.diag.e_total - self.diag.e_helfrich + before.e_helfrich + e_new - e_old;
        }
        let rel = |a: f64, b: f64| (a - b) / b.abs().max(f64::MIN_POSITIVE);
        let jumps = [
            rel(self.diag.area, before.area),
            rel(self.diag.volume, before.volume),
            rel(law_after, before.e_total_law()),
        ];
        let e = &mut self.extrema;
        e.recenter_events += 1;
        e.recentered_nodes += moved;
        for (m, j) in e.recenter_max_jump.iter_mut().zip(jumps) {
            *m = m.max(j.abs());
        }
        // The energy law continues from the moved surface's energy, and BDF2's memory of
        // the step before moves with it.
        let shift = law_after - before.e_total_law();
        e.last_e_total = law_after;
        if e.e_total_before_last > 0.0 {
            e.e_total_before_last += shift;
        }
        e.seconds.remesh += t.elapsed().as_secs_f64();
        Ok((moved, jumps))
    }

    /// Whether the run has reached its end (T for adaptive runs, the step count otherwise).
    fn finished(&self) -> bool {
        if self.config.adaptive {
            self.state.t >= self.config.t_end * (1.0 - 1e-12)
        } else {
            self.state.step >= self.config.steps
        }
    }

    /// The next time at which an adaptive step must end: the next extra output time, the
    /// next regular frame time (T/20 apart, when VTU frames are on), or T.
    fn next_landing(&self) -> f64 {
        let t = self.state.t;
        let eps = 1e-12 * self.config.t_end;
        let t_end = self.config.t_end;
        let grid = |dt: f64| ((t + eps) / dt).floor() * dt + dt;
        // Regular frames are landed on only when they are written.
        let mut next = if self.config.vtu {
            t_end.min(grid(t_end / 20.0))
        } else {
            t_end
        };
        if let Some(&o) = self.config.output_times.iter().find(|&&o| o > t + eps) {
            next = next.min(o);
        }
        next
    }

    /// Whether the step just taken (from `t0` to the current t) crossed or reached `mark`.
    fn crossed(&self, t0: f64, mark: f64) -> bool {
        let eps = 1e-12 * self.config.t_end;
        t0 < mark - eps && self.state.t >= mark - eps
    }

    /// Whether the step from t0 ends on a frame: a regular frame (adaptive: T/20 apart in
    /// time; fixed τ: every `output_every` steps), an extra output time, or the end.
    fn frame_due(&self, t0: f64) -> bool {
        let n = self.state.step;
        let extra = self
            .config
            .output_times
            .iter()
            .any(|&o| self.crossed(t0, o));
        let regular = if self.config.adaptive {
            let dt = self.config.t_end / 20.0;
            let eps = 1e-12 * self.config.t_end;
            ((self.state.t + eps) / dt).floor() > ((t0 + eps) / dt).floor()
        } else {
            n == self.config.steps || n.is_multiple_of(self.config.output_every)
        };
        extra || regular || self.finished()
    }

    /// Whether the step from t0 ends on a checkpoint (every `checkpoint_every` steps; adaptive
    /// runs also every T/10 in time).
    fn checkpoint_due(&self, t0: f64) -> bool {
        let n = self.state.step;
        let by_time = self.config.adaptive && {
            let dt = self.config.t_end / 10.0;
            let eps = 1e-12 * self.config.t_end;
            ((self.state.t + eps) / dt).floor() > ((t0 + eps) / dt).floor()
        };
        by_time || n == self.config.steps || n.is_multiple_of(self.config.checkpoint_every)
    }

    /// Runs the time loop to the end, or until the guard stops it or an interrupt arrives.
    pub fn execute(&mut self, progress: &mut dyn FnMut(&Progress)) -> Result<Summary, RunError> {
        let mut status = String::from("completed");
        let mut ctl = self.config.controller();
        // Adaptive runs without an explicit --tau-max stay below the stability cap.
        if self.config.tau_max <= 0.0 && self.control.tau_cap > 0.0 {
            ctl.tau_max = ctl.tau_max.min(self.control.tau_cap);
        }
        if self.control.tau_next <= 0.0 {
            self.control.tau_next = self.stepper.params.tau;
        }
        loop {
            if self.finished() {
                break;
            }
            if self.config.adaptive {
                // The controller's τ, shortened to land on the next frame time or T.
                let left = self.next_landing() - self.state.t;
                let tau = self.control.tau_next.min(ctl.tau_max);
                self.stepper.params.tau = if left <= tau * (1.0 + 1e-9) {
                    left
                } else if left < 2.0 * tau {
                    // Two equal steps to the landing rather than a full one and a sliver.
                    0.5 * left
                } else {
                    tau
                };
            }
            if self.interrupt.load(Ordering::SeqCst) {
                status = format!(
                    "interrupted at step {} (t = {}); resume with `fds-gpu resume {}`",
                    self.state.step,
                    self.state.t,
                    self.config.out.display()
                );
                break;
            }
            let good_nodes = self.surface.nodes.clone();
            let good_state = self.state.clone();
            let good_diag = self.diag;
            let tau = self.stepper.params.tau;
            let t_step = Instant::now();
            let outcome = self.stepper.step(&mut self.surface, &mut self.state);
            let t_other = Instant::now();
            let verdict = match outcome {
                Err(StepError::Degenerate(e)) => Err(guard::Trip {
                    why: format!(
                        "inverted element {} (√g ≤ 0 at a quadrature point)",
                        e.element
                    ),
                    energy: None,
                }),
                Err(StepError::Solve(e)) => Err(guard::Trip {
                    why: format!("linear solve failed: {e}"),
                    energy: None,
                }),
                Err(StepError::Gpu(e)) => Err(guard::Trip {
                    why: format!("GPU assembly failed: {e}"),
                    energy: None,
                }),
                Ok(r) => self
                    .guard(&r, &good_state, &good_diag)
                    .map(|checked| (r, checked)),
            };
            // The controller's decision: error-controlled τ for adaptive runs; fixed-τ runs
            // accept whatever the guard passed.
            let decision = match (&verdict, self.config.adaptive) {
                (Ok((_, c)), true) => {
                    let err = c.est.max() / self.config.tol;
                    controller::decide(&ctl, &mut self.control, tau, err).map_err(|e| e.to_string())
                }
                (Ok(_), false) => Ok(controller::Decision::Accept { next_tau: tau }),
                (Err(trip), true) => {
                    // A guard trip is a rejection: an energy-law trip by its ratio to the
                    // bound (τ^2 scaling), anything else by the smallest factor.
                    let err = trip.energy.map_or(1e6, |g| g.max(1.0 + 1e-9));
                    controller::decide(&ctl, &mut self.control, tau, err)
                        .map_err(|e| format!("{}; {e}", trip.why))
                }
                (Err(trip), false) => Err(trip.why.clone()),
            };
            // Why an attempt is rejected, for the user (rejections.log): the guard's cause,
            // or the local error estimate.
            let reject_why = match (&verdict, &decision) {
                (Err(trip), _) => Some(trip.why.clone()),
                (Ok((_, c)), Ok(controller::Decision::Reject { .. })) => Some(format!(
                    "local error estimate ε = {:.3e} above tol = {:e}",
                    c.est.max(),
                    self.config.tol
                )),
                _ => None,
            };
            match (verdict, decision) {
                (Ok((r, checked)), Ok(controller::Decision::Accept { next_tau })) => {
                    self.control.tau_next = next_tau;
                    self.control.trip_growth = 0.0;
                    self.control.trip_tau = 0.0;
                    self.control.eps_prev = checked.est.energy();
                    // E_H and E_kin each carry the lag (H and the projection of u), and
                    // their changes can cancel in E_total: the sum of both.
                    self.control.de_prev = ((self.diag.e_helfrich - good_diag.e_helfrich).abs()
                        + (self.diag.e_kinetic - good_diag.e_kinetic).abs())
                        / good_diag.e_total.abs().max(f64::MIN_POSITIVE);
                    self.control.u_peak =
                        self.control.u_peak.max(estimate::rms_norm(&self.state.u));
                    self.account(&r);
                    self.extrema.seconds.estimate += checked.est_seconds;
                    // Remeshing first: it resets the energy law's baseline to its own
                    // surface's energy, which the recentering then shifts by its jump.
                    let mut event = self.remesh_if_needed()?;
                    let (recentered, moved_jumps) = self.recenter_if_needed()?;
                    event.recentered = recentered;
                    // One row's jumps: the remeshing's, then the recentering's.
                    for (j, m) in event.jumps.iter_mut().zip(moved_jumps) {
                        *j = (1.0 + *j) * (1.0 + m) - 1.0;
                    }
                    self.write_row(&r, &checked, &event)?;
                    let n = self.state.step;
                    if self.frame_due(good_state.t) {
                        self.write_frame()?;
                    }
                    if self.checkpoint_due(good_state.t) {
                        self.checkpoint()?;
                    }
                    let d = self.diag;
                    progress(&Progress {
                        step: n,
                        steps: self.config.steps,
                        t: self.state.t,
                        t_end: self.config.t_end,
                        diag: &d,
                        d_area: ((d.area - self.diag0.area) / self.diag0.area).abs(),
                        d_volume: ((d.volume - self.diag0.volume) / self.diag0.volume).abs(),
                        tau,
                    });
                    self.extrema.seconds.other += t_other.elapsed().as_secs_f64();
                }
                (_, Ok(controller::Decision::Reject { retry_tau }))
                | (
                    Err(_),
                    Ok(controller::Decision::Accept {
                        next_tau: retry_tau,
                    }),
                ) => {
                    let why = reject_why.unwrap_or_default();
                    self.log_rejection(good_state.step + 1, good_state.t, tau, &why)?;
                    // Back to the last good state, and again with the smaller τ.
                    self.surface.nodes = good_nodes;
                    self.state = good_state;
                    self.diag = good_diag;
                    self.control.tau_next = retry_tau;
                    self.extrema.rejected_steps += 1;
                    self.extrema.seconds.rejected += t_step.elapsed().as_secs_f64();
                }
                (_, Err(why)) => {
                    status = format!(
                        "stopped: {why}, in step {} (t = {}, τ = {tau:e}); the last good state (step {}) is in checkpoint.bin and the last frame",
                        good_state.step + 1,
                        good_state.t + tau,
                        good_state.step
                    );
                    self.surface.nodes = good_nodes;
                    self.state = good_state;
                    self.diag = good_diag;
                    self.write_frame()?;
                    break;
                }
            }
        }
        self.checkpoint()?;
        let mut s = self.summary(status);
        if self.config.scenario == crate::scene::Scene::Killing {
            s.killing_residuals = crate::scheme::killing::killing_residuals(
                &self.surface,
                &self.re_el,
                &self.state,
                self.diag.omega,
                self.diag.centroid,
                self.config.be,
            )
            .ok();
        }
        s.omega_spread_last_quarter = self.csv.omega_spread_last_quarter();
        let text = serde_json::to_string_pretty(&s).unwrap_or_default();
        crate::io::atomic::write_atomic(&self.config.out.join("summary.json"), text.as_bytes())?;
        Ok(s)
    }

    /// Output directory.
    pub fn out_dir(&self) -> PathBuf {
        self.config.out.clone()
    }
}
