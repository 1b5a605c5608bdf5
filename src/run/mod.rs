//! A simulation run: set-up, the time loop with its stability guard, diagnostics.csv,
//! VTU frames, checkpoints, summary.json.

pub mod checkpoint;
pub mod config;
pub mod output;

use crate::fe::geometry::{norm, ReferenceElement, Vec3};
use crate::mesh::load::load_surface_lifted;
use crate::mesh::{LoadError, Surface};
use crate::scheme::curvature::{bgn_mean_curvature, CurvatureError};
use crate::scheme::step::{divergence_error, StepError};
use crate::scheme::{diagnostics, Diagnostics, State, StepReport, Stepper};
pub use config::{BackendChoice, ConfigError, PrecisionChoice, RunConfig, RunOptions};
use output::{CsvWriter, Frames};
use serde::Serialize;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

/// Errors that end a run before it starts or when output cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Bad configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Bad mesh.
    #[error(transparent)]
    Load(#[from] LoadError),
    /// Initial curvature failed.
    #[error(transparent)]
    Curvature(#[from] CurvatureError),
    /// The first step could not even be set up.
    #[error(transparent)]
    Step(#[from] StepError),
    /// Output.
    #[error(transparent)]
    Io(#[from] crate::io::atomic::IoError),
    /// Output directory.
    #[error("output directory {path}: {msg}")]
    OutDir {
        /// Path.
        path: String,
        /// Message.
        msg: String,
    },
    /// Checkpoint.
    #[error(transparent)]
    Checkpoint(#[from] checkpoint::CheckpointError),
    /// The GPU backend could not be set up.
    #[error("GPU backend: {0}")]
    Gpu(String),
    /// A run inside a study did not complete.
    #[error("study run in {dir} did not complete: {status}")]
    StudyRun {
        /// Its directory.
        dir: String,
        /// Its status.
        status: String,
    },
}

/// Picks the assembly backend (`--backend auto|gpu|cpu`) and installs the GPU kernels in
/// the stepper when chosen. `auto` takes a real GPU if one exists and otherwise keeps the
/// CPU twin (a software adapter such as lavapipe is slower than the twin), with a notice.
fn choose_backend(
    config: &RunConfig,
    surface: &Surface,
    stepper: &mut Stepper,
    notices: &mut Vec<String>,
) -> Result<String, RunError> {
    use crate::gpu::{GpuAssembler, GpuContext, Precision};
    let gpu_err = |e: crate::gpu::GpuError| RunError::Gpu(e.to_string());
    use config::{BackendChoice, PrecisionChoice};
    let want_f64 = config.precision != PrecisionChoice::F32;
    let open = |want: bool| GpuContext::new(config.adapter.as_deref(), want);
    match config.backend {
        BackendChoice::Cpu => Ok("cpu".into()),
        mode => {
            let ctx = match open(want_f64) {
                Ok(c) => c,
                Err(e) if mode == BackendChoice::Auto => {
                    notices.push(format!(
                        "no usable GPU adapter ({e}); assembling on the CPU twin"
                    ));
                    return Ok("cpu".into());
                }
                Err(crate::gpu::GpuError::NoF64 { adapter })
                    if config.precision == PrecisionChoice::Auto =>
                {
                    notices.push(format!(
                        "adapter {adapter} has no f64: using f32 element kernels (element matrices to ~1e-6 relative, above a k = 3 study's errors)"
                    ));
                    open(false).map_err(gpu_err)?
                }
                Err(e) => return Err(gpu_err(e)),
            };
            if mode == BackendChoice::Auto && ctx.adapter().device_type == "Cpu" {
                notices.push(format!(
                    "only a software adapter ({}) found: assembling on the CPU twin, which is faster here (use --backend gpu to force it)",
                    ctx.adapter_name()
                ));
                return Ok("cpu".into());
            }
            let precision = if ctx.has_f64() && want_f64 {
                Precision::F64
            } else {
                Precision::F32
            };
            if precision == Precision::F32 {
                notices.push(
                    "f32 element kernels: element matrices accurate to ~1e-6 relative".into(),
                );
            }
            let asm = GpuAssembler::for_surface(&ctx, surface, precision).map_err(gpu_err)?;
            notices.push(format!(
                "GPU assembly on {} ({})",
                ctx.adapter(),
                precision.name()
            ));
            stepper.use_element_loop(Box::new(asm));
            Ok("gpu".into())
        }
    }
}

/// The solver configuration of a resolved run configuration.
pub fn solver_config(config: &RunConfig) -> Result<crate::solve::SolverConfig, RunError> {
    Ok(crate::solve::SolverConfig {
        kind: config.solver,
        reuse: config.reuse_lu.then(crate::solve::ReuseOptions::default),
        pivot_threshold: None,
    })
}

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
    /// Steps rejected by adaptive stepping.
    #[serde(default)]
    pub rejected_steps: usize,
    /// Smallest τ of an accepted step.
    #[serde(default)]
    pub tau_min_used: f64,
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
    /// Steps rejected and retried with τ/2 (adaptive runs).
    pub rejected_steps: usize,
    /// Smallest τ used.
    pub tau_min_used: f64,
    /// Final |∫ u| (linear momentum).
    pub momentum_final: f64,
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
    /// Killing residuals r₀…r₃ at the final state (killing scene only).
    pub killing_residuals: Option<crate::scheme::killing::KillingResiduals>,
    /// Spread (max − min) of ω over the last quarter of the run.
    pub omega_spread_last_quarter: f64,
    /// "completed", "interrupted", or "stopped: …".
    pub status: String,
}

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
    csv: CsvWriter,
    frames: Frames,
    started: Instant,
    wall_before: f64,
    interrupt: Arc<AtomicBool>,
    /// One-line notices for the user (backend choice, precision).
    pub notices: Vec<String>,
    backend: String,
}

impl Run {
    /// Sets up a new run in `config.out` (created; must be empty of a previous run).
    pub fn new(config: RunConfig, interrupt: Arc<AtomicBool>) -> Result<Self, RunError> {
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
        let mut stepper = Stepper::with_solver(&surface, params, solver_config(&config)?)
            .map_err(StepError::from)?;
        let mut notices = Vec::new();
        let backend = choose_backend(&config, &surface, &mut stepper, &mut notices)?;
        // Shape relaxation (--relax): the interpolated nodes carry discrete-curvature noise of
        // size h^{k−1}, which the bending force turns into a mesh-scale flow in step 1 (method
        // §9; measured: without bending the step-1 kick is gone). Pseudo-steps with u reset to
        // u⁰ let the discrete surface relax that noise (a normal change of O(h^{k+1}), within
        // the interpolation error) and reach BGN equilibrium, before t = 0. They use the
        // paper's (K) even with the rate form: reaching BGN equilibrium is their purpose.
        if config.relax > 0 {
            stepper.params.mesh_diffusivity = None;
            for _ in 0..config.relax {
                stepper.step(&mut surface, &mut state)?;
                // u⁰ at the moved nodes (for the Killing field this keeps div_P u⁰ = 0).
                state.u = initial_u(&surface);
                state.y = vec![[0.0; 3]; n];
            }
            stepper.params.mesh_diffusivity = config.mesh_diffusivity;
            state.h = bgn_mean_curvature(&surface, &re_el, config.mesh_drag())?;
            state.step = 0;
            state.t = 0.0;
            state.prev_tau = 0.0;
            state.lambda = 0.0;
            state.p.iter_mut().for_each(|p| *p = 0.0);
            notices.push(format!(
                "relaxed the initial surface with {} pseudo-steps",
                config.relax
            ));
        }
        let diag0 =
            diagnostics(&surface, &re_el, &state, config.re, config.be).map_err(StepError::from)?;
        let text = toml::to_string(&config).map_err(|e| RunError::OutDir {
            path: config.out.display().to_string(),
            msg: e.to_string(),
        })?;
        crate::io::atomic::write_atomic(&config.out.join("config.toml"), text.as_bytes())?;
        let csv = CsvWriter::create(&config.out.join("diagnostics.csv"))?;
        let frames = Frames::new(&config.out, config.vtu);
        let mut run = Self {
            nodes0: surface.nodes.clone(),
            surface,
            state,
            stepper,
            re_el,
            diag: diag0,
            diag0,
            extrema: Extrema {
                last_e_total: diag0.e_total,
                q_s_max: diag0.q_s,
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
        };
        let (div0, _) =
            divergence_error(&run.surface, &run.re_el, &run.state.u).map_err(StepError::from)?;
        run.write_row(&StepReport {
            div_error: div0,
            ..Default::default()
        })?;
        run.write_frame()?;
        Ok(run)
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
            config.t_end = t;
            config.steps = (t / config.tau).round() as usize;
        }
        let (mut surface, _) = load_surface_lifted(&config.mesh, config.order, config.lift)?;
        surface.nodes = ck.nodes.clone();
        let params = config.step_params();
        let re_el = ReferenceElement::new(config.order);
        let mut stepper = Stepper::with_solver(&surface, params, solver_config(&config)?)
            .map_err(StepError::from)?;
        stepper.params.tau = ck.tau;
        let mut notices = Vec::new();
        let backend = choose_backend(&config, &surface, &mut stepper, &mut notices)?;
        let diag = diagnostics(&surface, &re_el, &ck.state, config.re, config.be)
            .map_err(StepError::from)?;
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
            csv,
            frames,
            config,
            started: Instant::now(),
            wall_before: ck.wall_seconds,
            interrupt,
            notices,
            backend,
        })
    }

    fn write_row(&mut self, r: &StepReport) -> Result<(), RunError> {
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
            },
        )?;
        Ok(())
    }

    /// Runs the time loop to the end, or until the guard stops it or an interrupt arrives.
    pub fn execute(&mut self, progress: &mut dyn FnMut(&Progress)) -> Result<Summary, RunError> {
        let mut status = String::from("completed");
        let tau_max = self.config.tau;
        let tau_min = self.config.tau * 1e-4;
        let mut accepted_since_change = 0usize;
        loop {
            let done = if self.config.adaptive {
                self.state.t >= self.config.t_end * (1.0 - 1e-12)
            } else {
                self.state.step >= self.config.steps
            };
            if done {
                break;
            }
            if self.config.adaptive {
                let left = self.config.t_end - self.state.t;
                self.stepper.params.tau = self.stepper.params.tau.min(left);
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
            let outcome = self.stepper.step(&mut self.surface, &mut self.state);
            let t_other = Instant::now();
            let verdict = match outcome {
                Err(StepError::Degenerate(e)) => Err(format!(
                    "inverted element {} (√g ≤ 0 at a quadrature point)",
                    e.element
                )),
                Err(StepError::Solve(e)) => Err(format!("linear solve failed: {e}")),
                Err(StepError::Gpu(e)) => Err(format!("GPU assembly failed: {e}")),
                Ok(r) => match self.guard(&r) {
                    Ok(()) => Ok(r),
                    Err(why) => Err(why),
                },
            };
            match verdict {
                Ok(r) => {
                    self.account(&r);
                    self.write_row(&r)?;
                    let n = self.state.step;
                    if self.config.adaptive {
                        accepted_since_change += 1;
                        if accepted_since_change >= 10 && self.stepper.params.tau < tau_max {
                            self.stepper.params.tau = (self.stepper.params.tau * 1.5).min(tau_max);
                            accepted_since_change = 0;
                        }
                    }
                    if n == self.config.steps || n.is_multiple_of(self.config.output_every) {
                        self.write_frame()?;
                    }
                    if n == self.config.steps || n.is_multiple_of(self.config.checkpoint_every) {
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
                    });
                    self.extrema.seconds.other += t_other.elapsed().as_secs_f64();
                }
                Err(why) if self.config.adaptive && self.stepper.params.tau / 2.0 >= tau_min => {
                    // Reject: back to the last good state, halve τ, try again.
                    self.surface.nodes = good_nodes;
                    self.state = good_state;
                    self.diag = good_diag;
                    self.stepper.params.tau /= 2.0;
                    self.extrema.rejected_steps += 1;
                    accepted_since_change = 0;
                    let _ = why;
                }
                Err(why) => {
                    status = format!(
                        "stopped: {why}, in step {} (t = {}); the last good state (step {}) is in checkpoint.bin and the last frame",
                        good_state.step + 1,
                        good_state.t + self.stepper.params.tau,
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

    fn account(&mut self, r: &StepReport) {
        let e = &mut self.extrema;
        let d = &self.diag;
        let d0 = &self.diag0;
        e.e_div = e.e_div.max(r.div_error);
        if self.state.step >= 2 {
            e.e_div_after_first = e.e_div_after_first.max(r.div_error);
        }
        e.e_area = e.e_area.max(((d.area - d0.area) / d0.area).abs());
        e.e_volume = e.e_volume.max(((d.volume - d0.volume) / d0.volume).abs());
        e.q_s_max = e.q_s_max.max(d.q_s);
        if r.u_l1 > 0.0 {
            e.phi_max = e.phi_max.max(r.phi / r.u_l1);
        }
        if r.lambda_guarded {
            e.lambda_guarded_steps += 1;
        }
        e.last_e_total = d.e_total;
        let disp = self
            .surface
            .nodes
            .iter()
            .zip(&self.nodes0)
            .map(|(a, b)| norm([a[0] - b[0], a[1] - b[1], a[2] - b[2]]))
            .fold(0.0, f64::max);
        e.max_displacement = e.max_displacement.max(disp);
        let tau = self.stepper.params.tau;
        e.tau_min_used = if e.tau_min_used > 0.0 {
            e.tau_min_used.min(tau)
        } else {
            tau
        };
        e.seconds.assembly += r.seconds[0];
        e.seconds.factorization += r.seconds[1];
        e.seconds.solve += r.seconds[2];
        e.seconds.other += r.seconds[3];
    }

    /// The stability guard (checked every step). Updates `self.diag` on success.
    fn guard(&mut self, r: &StepReport) -> Result<(), String> {
        let finite = |v: &[Vec3]| v.iter().flatten().all(|x| x.is_finite());
        if !finite(&self.state.u) || !finite(&self.state.y) || !finite(&self.surface.nodes) {
            return Err("non-finite velocity or mesh update".into());
        }
        if !self
            .state
            .h
            .iter()
            .chain(&self.state.p)
            .all(|x| x.is_finite())
            || !r.lambda.is_finite()
        {
            return Err("non-finite mean curvature, pressure or λ".into());
        }
        let d = match diagnostics(
            &self.surface,
            &self.re_el,
            &self.state,
            self.config.re,
            self.config.be,
        ) {
            Ok(d) => d,
            Err(e) => {
                return Err(format!(
                    "inverted element {} after the mesh update (√g ≤ 0)",
                    e.element
                ))
            }
        };
        let c = &self.config;
        let d0 = &self.diag0;
        if d.min_sqrt_g < 1e-6 * d0.min_sqrt_g {
            let (e, x) = d.min_sqrt_g_at;
            return Err(format!(
                "collapsed element {e} near ({:.4}, {:.4}, {:.4}): min √g = {:e} (initial {:e})",
                x[0], x[1], x[2], d.min_sqrt_g, d0.min_sqrt_g
            ));
        }
        let da = ((d.area - d0.area) / d0.area).abs();
        if da.is_nan() || da > c.max_d_area {
            return Err(format!("ΔA = {da:e} beyond the bound {}", c.max_d_area));
        }
        let dv = ((d.volume - d0.volume) / d0.volume).abs();
        if dv.is_nan() || dv > c.max_d_volume {
            return Err(format!("ΔV = {dv:e} beyond the bound {}", c.max_d_volume));
        }
        if d.q_s.is_nan() || d.q_s > c.max_q_s {
            return Err(format!("q_S = {} beyond the bound {}", d.q_s, c.max_q_s));
        }
        let prev = self.extrema.last_e_total;
        if d.e_total.is_nan() || d.e_total > prev * (1.0 + c.max_energy_growth) + 1e-12 {
            return Err(format!(
                "E_total grew from {prev:e} to {:e} in one step (bound {} relative)",
                d.e_total, c.max_energy_growth
            ));
        }
        self.diag = d;
        Ok(())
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
            momentum_final: norm(d.momentum),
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
            factorizations: self.stepper.solver_stats().factorizations,
            killing_residuals: None,
            omega_spread_last_quarter: 0.0,
            status,
        }
    }

    /// Output directory.
    pub fn out_dir(&self) -> PathBuf {
        self.config.out.clone()
    }
}
