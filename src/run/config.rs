//! Run configuration: every CLI parameter is a key of the TOML config file; CLI flags
//! override the file; unknown keys are an error; the resolved configuration is written into
//! the run directory.

use crate::mesh::Lifting;
use crate::scene::{Scene, SCENE_NAMES};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Element assembly backend (`--backend`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum BackendChoice {
    /// A real GPU if one exists, else the CPU element loop (a software adapter such as
    /// lavapipe is slower than the CPU loop).
    #[default]
    Auto,
    /// The WGSL kernels on the chosen adapter (an error if there is none).
    Gpu,
    /// The CPU element loop.
    Cpu,
}

/// Precision of the GPU kernels (`--precision`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum PrecisionChoice {
    /// f64 where the adapter offers it, else f32 with a notice.
    #[default]
    Auto,
    /// f64 kernels.
    F64,
    /// f32 kernels (element matrices to ~1e−6 relative).
    F32,
}

/// `on`/`off` (also `true`/`false`) for a CLI switch with a value.
/// Parses on/off (also true/false, yes/no, 1/0) for the command-line flags.
pub fn on_off(s: &str) -> Result<bool, String> {
    match s.to_ascii_lowercase().as_str() {
        "on" | "true" | "yes" | "1" => Ok(true),
        "off" | "false" | "no" | "0" => Ok(false),
        _ => Err(format!("expected on or off, got {s:?}")),
    }
}

/// The energy whose growth the energy law bounds (method §10).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum EnergyLaw {
    /// E_total with the step's H (solved on S^n, so it lags the surface by one step).
    #[default]
    Scheme,
    /// E_total with E_H from the discrete curvature of S^{n+1} itself.
    Surface,
}

/// Parses `--energy-law surface|scheme`.
pub fn energy_law(s: &str) -> Result<EnergyLaw, String> {
    match s.to_ascii_lowercase().as_str() {
        "scheme" => Ok(EnergyLaw::Scheme),
        "surface" => Ok(EnergyLaw::Surface),
        _ => Err(format!("expected surface or scheme, got {s:?}")),
    }
}

/// `--no-X` flags: present means X = false.
fn negated(s: &str) -> Result<bool, String> {
    on_off(s).map(|v| !v)
}

fn solver_kind(s: &str) -> Result<crate::solve::SolverKind, String> {
    s.parse()
        .map_err(|e: crate::solve::SolveError| e.to_string())
}

/// The options of a run as given: every one is a `run` flag (clap) and a key of the TOML
/// config file (serde, kebab-case), declared once here with its doc and default. Unset
/// options take the scene's or the documented default in [`RunOptions::resolve`]; CLI flags
/// override the file ([`RunOptions::merged`]).
#[derive(Clone, Debug, Default, Deserialize, Serialize, clap::Args)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RunOptions {
    /// Scene: killing, perturbed-sphere, bunny, custom.
    #[arg(long)]
    pub scenario: Option<String>,
    /// Mesh file (OFF, OBJ, PLY, STL) or built-in surface sphere:L, perturbed-sphere:L,
    /// bunny:RES (default: the scene's).
    #[arg(long)]
    pub mesh: Option<String>,
    /// Order k of the curved elements, 2 or 3 (default: the scene's).
    #[arg(long)]
    pub order: Option<usize>,
    /// Reynolds number Re (default: the scene's).
    #[arg(long)]
    pub re: Option<f64>,
    /// Bending capillary number Be (default: the scene's).
    #[arg(long)]
    pub be: Option<f64>,
    /// Time step τ (default: the scene's).
    #[arg(long)]
    pub tau: Option<f64>,
    /// End time T (default: the scene's).
    #[arg(long)]
    pub t_end: Option<f64>,
    /// Number of steps (instead of T = steps·τ; at most 10⁹).
    #[arg(long)]
    pub steps: Option<usize>,
    /// Output directory (default `runs/<scene>-<unix time>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Volume constraint: on or off (default: the scene's).
    #[arg(long, value_parser = on_off, value_name = "on|off")]
    pub volume_constraint: Option<bool>,
    /// VTU frame every N steps (0: first and last only; default steps/20).
    #[arg(long)]
    pub output_every: Option<usize>,
    /// Checkpoint every N steps (0: only at the end and on interruption; default steps/10).
    #[arg(long)]
    pub checkpoint_every: Option<usize>,
    /// No progress output.
    #[arg(long, num_args = 0..=1, require_equals = true, default_missing_value = "true", value_parser = on_off)]
    pub quiet: Option<bool>,
    /// Stability guard: stop if ΔA exceeds this (default 0.2).
    #[arg(long)]
    pub max_d_area: Option<f64>,
    /// Stability guard: stop if ΔV exceeds this (default 0.5).
    #[arg(long)]
    pub max_d_volume: Option<f64>,
    /// Stability guard: stop if q_S exceeds this (default 100).
    #[arg(long)]
    pub max_q_s: Option<f64>,
    /// Stability guard: stop if E_total grows by more than this fraction in one step, plus
    /// round-off (default 0.05).
    #[arg(long)]
    pub max_energy_growth: Option<f64>,
    /// VTU frames on or off (default on; the flag `--no-vtu` turns them off).
    #[arg(long = "no-vtu", num_args = 0..=1, require_equals = true, default_missing_value = "true", value_parser = negated)]
    pub vtu: Option<bool>,
    /// Higher-order nodes of file meshes: on the flat triangles or on smooth PN triangles
    /// (default: the scene's).
    #[arg(long, value_enum)]
    pub lift: Option<Lifting>,
    /// BGN redistribution sweeps of the initial mesh (re-projected onto built-in exact
    /// surfaces) before step 0 (default 0).
    #[arg(long)]
    pub redistribute: Option<usize>,
    /// Leave the redistributed nodes on the discrete surface (no projection onto the exact
    /// one), so the run starts nearer the scheme's own BGN equilibrium.
    #[arg(long, num_args = 0..=1, require_equals = true, default_missing_value = "true", value_parser = on_off)]
    pub redistribute_free: Option<bool>,
    /// Shape relaxation before step 0: N pseudo-steps of the scheme whose velocity is reset
    /// to u⁰ after each, so the discrete surface sheds the mesh-scale curvature noise of its
    /// interpolated nodes (the first-step kick of method §9) before the clock starts
    /// (default 0).
    #[arg(long)]
    pub relax: Option<usize>,
    /// τ of the relaxation pseudo-steps (default: the run's τ). A τ-study gives every run
    /// the same relaxed start this way, instead of one relaxed with its own τ.
    #[arg(long)]
    pub relax_tau: Option<f64>,
    /// Rate form of the BGN redistribution: the nodes move with the normal velocity and
    /// relax tangentially towards BGN equilibrium with mesh diffusivity D (length²/time), so
    /// the tangential mesh motion per step is O(τ). Unset: the paper's (K), which sends the
    /// nodes towards equilibrium by a τ-independent amount every step.
    #[arg(long, value_name = "D")]
    pub mesh_diffusivity: Option<f64>,
    /// Error-controlled adaptive time stepping (method §10): each step's local error is
    /// estimated (normal surface motion, velocity, area and volume drift) and a PI
    /// controller with rejection picks the next τ for `--tol`, starting from `--tau`; the
    /// run goes to `--t-end`. A step that trips the stability guard is retried smaller.
    /// Default: on for the bunny scene (its default run is the paper's, to T = 1.4) unless
    /// `--steps` is given, off for the others; `--adaptive=off` gives fixed τ.
    #[arg(long, num_args = 0..=1, require_equals = true, default_missing_value = "true", value_parser = on_off)]
    pub adaptive: Option<bool>,
    /// Adaptive runs: the relative local error per step that the controller aims below
    /// (default 1e-3).
    #[arg(long)]
    pub tol: Option<f64>,
    /// Adaptive runs: the smallest τ; a step rejected there stops the run with that cause
    /// (default 1e-10 T).
    #[arg(long)]
    pub tau_min: Option<f64>,
    /// Adaptive runs: the largest τ (default: the smaller of T/10 and the stability cap
    /// c(Re, Be)·h³ measured by `study stability`; an explicit value replaces both).
    #[arg(long)]
    pub tau_max: Option<f64>,
    /// Local remeshing (edge splits, collapses, flips on the curved P_k surface, method §10)
    /// whenever element sizes leave [l_lo, l_hi] of the initial mesh: on or off (default on
    /// for adaptive runs, off otherwise).
    #[arg(long, value_parser = on_off, value_name = "on|off")]
    pub remesh: Option<bool>,
    /// Drift correction of the invariants (method §10): each step steers area and enclosed
    /// volume back to their initial values ((D) with a constant right-hand side, λ with a
    /// volume rate), so the O(τ²) drift per step does not accumulate: on or off (default on
    /// for adaptive runs, off otherwise).
    #[arg(long, value_parser = on_off, value_name = "on|off")]
    pub hold_invariants: Option<bool>,
    /// The drift correction's shortest horizon T (method §10): area and volume deficits are
    /// steered back over at least T time units, never faster. Off (0) by default. Useful where
    /// τ falls far below the rate form's mesh time scale h²/D (tight tolerances, a small
    /// initial τ): there the correction otherwise turns the discrete area's fast drift while
    /// the mesh relaxes into an impulse on the flow. A T of about (min h_T)²/D (`mesh-info`
    /// prints min h_T) removes it (results/adaptive.md, session 24). Needs the drift
    /// correction.
    #[arg(long, value_name = "T")]
    pub drift_horizon_min: Option<f64>,
    /// Momentum conservation (method §5, *Momentum*): after each step u loses the rigid
    /// motion that takes ∫u and ∫x × u back to their values at t = 0, which the continuous
    /// model conserves and the discrete step does not (the rigid part is undamped and
    /// accumulates): on or off (default: the scene's; on for the bunny, off for the others).
    #[arg(long, value_parser = on_off, value_name = "on|off")]
    pub hold_momentum: Option<bool>,
    /// The volume constraint on the new surface itself (method §10, *Exact volume*): λ is
    /// chosen so that the enclosed volume of X^{n+1} is V^n + τΦ* to round-off (a few
    /// secant steps on the discrete volume, a cubic in λ), instead of the paper's
    /// linearized ∫_{S^n} u·ν = Φ*, which leaves an O(τ²) volume error per step; BDF1
    /// only: on or off (default off, the paper's).
    #[arg(long, value_parser = on_off, value_name = "on|off")]
    pub exact_volume: Option<bool>,
    /// Needle collapses in the remeshing (method §10, *Remeshing*): the shortest edge of
    /// every triangle whose q_T (longest over shortest edge) passed Q is collapsed onto one of
    /// its ends, the removed end's triangles keeping their old curved map (needs remeshing,
    /// on with --adaptive; Q ≥ 2). Default: off.
    #[arg(long, value_name = "Q")]
    pub collapse_needles: Option<f64>,
    /// Which energy the energy law checks (method §10): `surface` takes E_H from the
    /// curvature of the new surface itself (one extra mass solve per step; free of the
    /// semi-implicit lag of the step's H, but moved by remeshing), `scheme` from the step's
    /// H, solved on the previous surface (default: the scene's law for the rate form, i.e.
    /// surface for the bunny's adaptive, bdf2 and `--mesh-diffusivity` runs; scheme
    /// otherwise; method §10 has both measured).
    #[arg(long, value_parser = energy_law, value_name = "surface|scheme")]
    pub energy_law: Option<EnergyLaw>,
    /// The time discretization: `bdf1`, the paper's semi-implicit Euler step, or `bdf2`,
    /// its linearly implicit variable-step BDF2 variant (method §11: extrapolated geometry
    /// and advecting velocity, one linear system per step, second order; the first step is
    /// an Euler step). Default bdf1.
    #[arg(long, value_name = "bdf1|bdf2")]
    pub time_scheme: Option<crate::scheme::step::TimeScheme>,
    /// The surface S* a bdf2 step integrates over: `extrapolated`, X^n + ω Y^n (one solve a
    /// step), or `predicted`, X^n + Ỹ from a predictor step on S^n moved along its normals
    /// (two solves a step; stable at several times the τ, method §11). Default extrapolated.
    #[arg(long, value_name = "extrapolated|predicted")]
    pub bdf2_surface: Option<crate::scheme::step::Bdf2Surface>,
    /// bdf2 runs, k = 2: after each accepted step, a P2 edge node whose offset from its
    /// edge's middle, tangential to the surface, exceeds THETA edge lengths is moved back to
    /// the closest point of that middle on the curved surface, and u, H and the step history
    /// are evaluated there (method §11, *Edge nodes*). The predicted S\*'s edge nodes drift
    /// towards the fold of a P2 edge at ¼; bdf1 pulls them back itself. THETA in (0, ¼);
    /// off by default.
    #[arg(long, value_name = "THETA")]
    pub bdf2_recenter: Option<f64>,
    /// The mesh velocity of the convection: `lagged`, the paper's u^n − Y^n/τ_{n−1} (the last
    /// step's node motion), or `implicit`, the step's own Y^{n+1}/τ, linearized (method §10,
    /// *Mesh velocity*: a (u, Y) block in the matrix, in the CPU and the WGSL kernels; bdf1).
    /// Default lagged; the bunny scene's adaptive runs take implicit.
    #[arg(long, value_name = "lagged|implicit")]
    pub mesh_velocity: Option<crate::scheme::step::MeshVelocity>,
    /// Times at which a VTU frame is written, comma-separated (adaptive runs end a step on
    /// each); added to the regular frames.
    #[arg(long, value_delimiter = ',')]
    pub output_times: Option<Vec<f64>>,
    /// Start from the state of another run's checkpoint (its directory or its
    /// checkpoint.bin) instead of t = 0: the same problem (scene, mesh, Re, Be, lifting, BGN
    /// form, remeshing, drift correction must agree), continued to T with this run's time
    /// stepping. `--steps` counts from the checkpoint's t; ΔA, ΔV stay relative to t = 0.
    #[arg(long, value_name = "DIR")]
    pub start: Option<PathBuf>,
    /// Linear solver: auto (MUMPS where built with it, else faer), mumps, mumps-pord, faer,
    /// faer-amd, faer-metis, umfpack, umfpack-amd.
    #[arg(long, value_parser = solver_kind)]
    pub solver: Option<crate::solve::SolverKind>,
    /// Reuse the last LU as GMRES preconditioner across steps: on or off (default off).
    #[arg(long, value_parser = on_off, value_name = "on|off")]
    pub reuse_lu: Option<bool>,
    /// Element assembly: auto (a real GPU if present, else the CPU loop), gpu, cpu.
    #[arg(long, value_enum)]
    pub backend: Option<BackendChoice>,
    /// GPU adapter: a substring of its name (e.g. llvmpipe for the software adapter).
    #[arg(long)]
    pub adapter: Option<String>,
    /// GPU kernel precision: auto (f64 where available), f64, f32.
    #[arg(long, value_enum)]
    pub precision: Option<PrecisionChoice>,
}

/// The most steps a run may ask for (T/τ or `--steps`): a bound against a τ typed wrong
/// (0 would mean usize::MAX steps).
pub const MAX_STEPS: usize = 1_000_000_000;

/// Errors of the configuration.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// A value is out of range.
    #[error("invalid parameter {name} = {value}: {why}")]
    Invalid {
        /// Parameter.
        name: &'static str,
        /// Given value.
        value: String,
        /// What is wrong.
        why: String,
    },
    /// Unknown scene.
    #[error("unknown scenario '{0}'; known scenarios: {known}", known = SCENE_NAMES.join(", "))]
    UnknownScene(String),
    /// The config file could not be read or parsed.
    #[error("config file {path}: {msg}")]
    File {
        /// Path.
        path: String,
        /// Message (names unknown keys).
        msg: String,
    },
}

/// The resolved configuration of a run.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(rename_all = "kebab-case")]
pub struct RunConfig {
    /// Scene.
    pub scenario: Scene,
    /// Mesh.
    pub mesh: String,
    /// k.
    pub order: usize,
    /// Re.
    pub re: f64,
    /// Be.
    pub be: f64,
    /// τ.
    pub tau: f64,
    /// T.
    pub t_end: f64,
    /// Steps = round(T/τ).
    pub steps: usize,
    /// Output directory.
    pub out: PathBuf,
    /// Volume constraint.
    pub volume_constraint: bool,
    /// VTU every N steps.
    pub output_every: usize,
    /// Checkpoint every N steps.
    pub checkpoint_every: usize,
    /// Quiet.
    pub quiet: bool,
    /// Guard: ΔA bound.
    pub max_d_area: f64,
    /// Guard: ΔV bound.
    pub max_d_volume: f64,
    /// Guard: q_S bound.
    pub max_q_s: f64,
    /// Guard: relative energy growth per step.
    pub max_energy_growth: f64,
    /// Write VTU frames.
    pub vtu: bool,
    /// Node lifting of file meshes.
    #[serde(default)]
    pub lift: Lifting,
    /// Initial BGN redistribution sweeps.
    #[serde(default)]
    pub redistribute: usize,
    /// The sweeps do not project back onto the exact surface.
    #[serde(default)]
    pub redistribute_free: bool,
    /// Shape-relaxation pseudo-steps before step 0.
    #[serde(default)]
    pub relax: usize,
    /// τ of the pseudo-steps (None: the run's τ).
    #[serde(default)]
    pub relax_tau: Option<f64>,
    /// Mesh diffusivity D of the rate form of BGN (None: the paper's (K)).
    #[serde(default)]
    pub mesh_diffusivity: Option<f64>,
    /// Adaptive τ.
    #[serde(default)]
    pub adaptive: bool,
    /// Adaptive runs: relative local error tolerance per step.
    #[serde(default = "default_tol")]
    pub tol: f64,
    /// Adaptive runs: smallest τ (0: 1e-10 T).
    #[serde(default)]
    pub tau_min: f64,
    /// Adaptive runs: largest τ (0: the smaller of T/10 and the stability cap c(Re, Be)·h³).
    #[serde(default)]
    pub tau_max: f64,
    /// The checkpoint the run started from (None: t = 0 of the scene).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<PathBuf>,
    /// Extra frame times.
    #[serde(default)]
    pub output_times: Vec<f64>,
    /// Local remeshing.
    #[serde(default)]
    pub remesh: bool,
    /// Drift correction of area and volume.
    #[serde(default)]
    pub hold_invariants: bool,
    /// The drift correction's shortest horizon (0: none).
    #[serde(default)]
    pub drift_horizon_min: f64,
    /// ∫u and ∫x × u held at their initial values.
    #[serde(default)]
    pub hold_momentum: bool,
    /// λ holds the enclosed volume of the new surface itself.
    #[serde(default)]
    pub exact_volume: bool,
    /// Remeshing collapses the short edge of triangles whose q_T passed this.
    #[serde(default)]
    pub collapse_needles: Option<f64>,
    /// The energy the energy law checks.
    #[serde(default)]
    pub energy_law: EnergyLaw,
    /// The time discretization.
    #[serde(default)]
    pub time_scheme: crate::scheme::step::TimeScheme,
    /// The surface a bdf2 step integrates over.
    #[serde(default)]
    pub bdf2_surface: crate::scheme::step::Bdf2Surface,
    /// bdf2 edge nodes moved back past this offset (None: never).
    #[serde(default)]
    pub bdf2_recenter: Option<f64>,
    /// The mesh velocity of the convection.
    #[serde(default)]
    pub mesh_velocity: crate::scheme::step::MeshVelocity,
    /// Solver backend.
    #[serde(default)]
    pub solver: crate::solve::SolverKind,
    /// LU reuse with GMRES.
    #[serde(default)]
    pub reuse_lu: bool,
    /// Assembly backend.
    #[serde(default)]
    pub backend: BackendChoice,
    /// Adapter filter.
    #[serde(default)]
    pub adapter: Option<String>,
    /// Precision.
    #[serde(default)]
    pub precision: PrecisionChoice,
}

/// D of the rate form that adaptive runs use unless `--mesh-diffusivity` is given. Where
/// D τ ≳ h² the implicit tangential relaxation saturates, the mesh velocity Y/τ grows like
/// 1/τ as with (K), and a change of τ kicks E_total (measured on the perturbed sphere at
/// tol 1e−2: D = 10, 650 steps with 310 rejections; D = 1, 94 steps with 33); where
/// D ≪ h²/(time scale of the flow) the mesh lags the flow (measured on the bunny's burst:
/// with D = 1 a retry after the sixth step raised E_total by 23 % at any τ, and the run
/// stopped; with D = 10 it runs). 10 is the safe side of the two; the bunny scene takes 100
/// (its `SceneDefaults::adaptive_mesh_diffusivity`, measured there).
pub const ADAPTIVE_MESH_DIFFUSIVITY: f64 = 10.0;

fn default_tol() -> f64 {
    1e-3
}

impl RunConfig {
    /// The controller's parameters of an adaptive run (τ_min, τ_max resolved against T).
    pub fn controller(&self) -> super::controller::ControllerParams {
        super::controller::ControllerParams {
            // The local error is O(τ^{p+1}) for a step of order p. BDF2's growth factor stays
            // at the default bound 2, below the zero-stability limit 1 + √2 of variable-step
            // BDF2 (method §11).
            error_order: f64::from(self.time_scheme.order() + 1),
            tau_min: if self.tau_min > 0.0 {
                self.tau_min
            } else {
                1e-10 * self.t_end
            },
            tau_max: if self.tau_max > 0.0 {
                self.tau_max
            } else {
                self.t_end / 10.0
            },
            ..Default::default()
        }
    }

    /// The time step's physical and scheme parameters.
    pub fn step_params(&self) -> crate::scheme::step::StepParams {
        crate::scheme::step::StepParams {
            tau: self.tau,
            re: self.re,
            be: self.be,
            volume_constraint: self.volume_constraint,
            mesh_diffusivity: self.mesh_diffusivity,
            time_scheme: self.time_scheme,
            mesh_velocity: self.mesh_velocity,
            bdf2_surface: self.bdf2_surface,
        }
    }

    /// The rate form's coefficient 1/(Dτ) of (Y, Z) in (K); 0 for the paper's (K).
    pub fn mesh_drag(&self) -> f64 {
        self.mesh_diffusivity.map_or(0.0, |d| 1.0 / (d * self.tau))
    }
}

impl RunOptions {
    /// Reads a TOML config file (unknown keys are an error naming them).
    pub fn from_file(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::File {
            path: path.display().to_string(),
            msg: e.to_string(),
        })?;
        toml::from_str(&text).map_err(|e| ConfigError::File {
            path: path.display().to_string(),
            msg: e.to_string(),
        })
    }

    /// `self` with every option set in `over` replaced (CLI over file). Generic over the
    /// fields (through their TOML form, which keeps NaN and ∞ for `resolve` to reject and
    /// leaves unset options out), so a new option needs no line here.
    pub fn merged(self, over: RunOptions) -> Result<RunOptions, ConfigError> {
        // TOML cannot hold a path that is not UTF-8 or an integer above 2⁶³: name them.
        for o in [&self, &over] {
            if let Some(out) = o.out.as_ref().filter(|p| p.to_str().is_none()) {
                return Err(ConfigError::Invalid {
                    name: "out",
                    value: out.to_string_lossy().into_owned(),
                    why: "the path is not valid UTF-8".into(),
                });
            }
        }
        let unrepresentable = |e: String| ConfigError::Invalid {
            name: "options",
            value: String::new(),
            why: format!("a value is out of range (an integer above 2⁶³?): {e}"),
        };
        let table = |o: &RunOptions| -> Result<toml::Table, ConfigError> {
            let text = toml::to_string(o).map_err(|e| unrepresentable(e.to_string()))?;
            toml::from_str(&text).map_err(|e| unrepresentable(e.to_string()))
        };
        let mut base = table(&self)?;
        base.extend(table(&over)?);
        let text = toml::to_string(&base).map_err(|e| unrepresentable(e.to_string()))?;
        toml::from_str(&text).map_err(|e| unrepresentable(e.to_string()))
    }

    /// Resolves defaults from the scene and validates every value.
    pub fn resolve(&self) -> Result<RunConfig, ConfigError> {
        let name = self.scenario.clone().unwrap_or_else(|| "custom".into());
        let scene = Scene::parse(&name).ok_or_else(|| ConfigError::UnknownScene(name.clone()))?;
        let d = scene.defaults();
        let mesh =
            match (&self.mesh, scene) {
                (Some(m), _) => m.clone(),
                (None, Scene::Custom) => return Err(ConfigError::Invalid {
                    name: "mesh",
                    value: String::new(),
                    why: "a custom run needs --mesh FILE (or a built-in surface such as sphere:3)"
                        .into(),
                }),
                (None, _) => d.mesh.to_string(),
            };
        let order = self.order.unwrap_or(d.order);
        if !(order == 2 || order == 3) {
            return Err(ConfigError::Invalid {
                name: "order",
                value: order.to_string(),
                why: "k must be 2 or 3 (Taylor–Hood P_k/P_{k-1}; k = 1 has no stable pair)".into(),
            });
        }
        let positive = |name: &'static str, v: f64| -> Result<f64, ConfigError> {
            if v.is_finite() && v > 0.0 {
                Ok(v)
            } else {
                Err(ConfigError::Invalid {
                    name,
                    value: v.to_string(),
                    why: "must be finite and > 0".into(),
                })
            }
        };
        // Adaptive and BDF2 runs use the rate form (the scene's D unless given): with the
        // paper's (K) the tangential mesh motion per step does not shrink with τ (method
        // §10), so neither an error estimate in τ nor BDF2's extrapolation of the mesh
        // motion has a smooth trajectory to work on (measured, method §11).
        // A step count has no meaning in an adaptive run: with `--steps` the scene's default
        // run turns fixed-τ unless `--adaptive` is given.
        let adaptive = self.adaptive.unwrap_or(d.adaptive && self.steps.is_none());
        let rate_form_by_default =
            adaptive || self.time_scheme == Some(crate::scheme::step::TimeScheme::Bdf2);
        let mesh_diffusivity = self
            .mesh_diffusivity
            .map(|d| positive("mesh-diffusivity", d))
            .transpose()?
            .or(rate_form_by_default.then_some(d.adaptive_mesh_diffusivity));
        let re = positive("re", self.re.unwrap_or(d.re))?;
        let be = positive("be", self.be.unwrap_or(d.be))?;
        let tau = positive("tau", self.tau.unwrap_or(d.tau))?;
        // A continued run counts its steps from the checkpoint's t, and holds the volume as
        // its checkpoint's run did unless told otherwise.
        let (t0, start_exact_volume) = match &self.start {
            Some(p) => {
                let ck = super::checkpoint::read_start(p).map_err(|e| ConfigError::Invalid {
                    name: "start",
                    value: p.display().to_string(),
                    why: e.to_string(),
                })?;
                (ck.state.t, Some(ck.config.exact_volume))
            }
            None => (0.0, None),
        };
        let (steps, t_end) = match self.steps {
            Some(0) => {
                return Err(ConfigError::Invalid {
                    name: "steps",
                    value: "0".into(),
                    why: "must be at least 1".into(),
                })
            }
            Some(n) if n > MAX_STEPS => {
                return Err(ConfigError::Invalid {
                    name: "steps",
                    value: n.to_string(),
                    why: format!("more than {MAX_STEPS} steps"),
                })
            }
            Some(n) => (n, t0 + n as f64 * tau),
            None => {
                let t = positive(
                    "t-end",
                    self.t_end
                        .unwrap_or(if adaptive { d.t_end } else { d.fixed_t_end }),
                )?;
                if t <= t0 {
                    return Err(ConfigError::Invalid {
                        name: "t-end",
                        value: t.to_string(),
                        why: format!("must be after the start checkpoint's t = {t0}"),
                    });
                }
                let n = ((t - t0) / tau).round().max(1.0);
                if n > MAX_STEPS as f64 {
                    return Err(ConfigError::Invalid {
                        name: "t-end",
                        value: t.to_string(),
                        why: format!("T/τ = {n:e} steps is more than 10⁹"),
                    });
                }
                (n as usize, t)
            }
        };
        let out = self.out.clone().unwrap_or_else(|| {
            let ts = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0);
            PathBuf::from(format!("runs/{}-{ts}", scene.name()))
        });
        let vc = self.volume_constraint.unwrap_or(d.volume_constraint);
        let bdf2 = self.time_scheme == Some(crate::scheme::step::TimeScheme::Bdf2);
        let adaptive_bdf1 = adaptive && !bdf2;
        // The scene's choices for adaptive bdf1 runs (the bunny: the exact volume and the
        // implicit mesh velocity, method §10; measured in docs/results/adaptive.md, session 21).
        let exact_volume = self.exact_volume.unwrap_or_else(|| {
            start_exact_volume.unwrap_or(adaptive_bdf1 && vc && d.adaptive_exact_volume)
        });
        let mesh_velocity = self.mesh_velocity.unwrap_or(if adaptive_bdf1 {
            d.adaptive_mesh_velocity
        } else {
            crate::scheme::step::MeshVelocity::Lagged
        });
        if exact_volume && !vc {
            return Err(ConfigError::Invalid {
                name: "exact-volume",
                value: "on".into(),
                why: "it makes λ hold the volume, so it needs --volume-constraint on".into(),
            });
        }
        if exact_volume && mesh_diffusivity.is_none() {
            // Measured: perturbed-sphere:1 at τ = 1e−13, ½∫|u|² 0 → 2e16 in the first step.
            return Err(ConfigError::Invalid {
                name: "exact-volume",
                value: "on".into(),
                why: "it needs the rate form of BGN (--mesh-diffusivity D, or --adaptive): with \
                      the paper's (K) the nodes' tangential jump changes the volume by an amount \
                      that does not shrink with τ, and λ would undo it with a velocity ∝ 1/τ"
                    .into(),
            });
        }
        let remesh = self.remesh.unwrap_or(adaptive);
        if let Some(q) = self.collapse_needles {
            if !(q >= 2.0 && q.is_finite()) {
                return Err(ConfigError::Invalid {
                    name: "collapse-needles",
                    value: q.to_string(),
                    why: "a q_T bound must be a number ≥ 2 (q_T ≥ 1 for every triangle)".into(),
                });
            }
            if !remesh {
                return Err(ConfigError::Invalid {
                    name: "collapse-needles",
                    value: q.to_string(),
                    why: "it is a remeshing operation: it needs --remesh on (or --adaptive)".into(),
                });
            }
        }
        if mesh_velocity == crate::scheme::step::MeshVelocity::Implicit && bdf2 {
            return Err(ConfigError::Invalid {
                name: "mesh-velocity",
                value: "implicit".into(),
                why: "it is built for the bdf1 step only (--time-scheme bdf1)".into(),
            });
        }
        if self.bdf2_surface == Some(crate::scheme::step::Bdf2Surface::Predicted) && !bdf2 {
            return Err(ConfigError::Invalid {
                name: "bdf2-surface",
                value: "predicted".into(),
                why: "it is the surface of the bdf2 step: it needs --time-scheme bdf2".into(),
            });
        }
        if let Some(theta) = self.bdf2_recenter {
            let why = if !bdf2 {
                Some("it moves the edge nodes of the bdf2 step: it needs --time-scheme bdf2")
            } else if order != 2 {
                Some("it is built for P2 triangles (--order 2)")
            } else if !(theta > 0.0 && theta < 0.25) {
                Some(
                    "THETA is an offset in edge lengths in (0, 0.25): a node at 0.25 along \
                     its edge has folded it",
                )
            } else {
                None
            };
            if let Some(why) = why {
                return Err(ConfigError::Invalid {
                    name: "bdf2-recenter",
                    value: theta.to_string(),
                    why: why.into(),
                });
            }
        }
        let hold_invariants = self.hold_invariants.unwrap_or(adaptive);
        let drift_horizon_min = match self.drift_horizon_min {
            None => 0.0,
            Some(v) if !hold_invariants => {
                return Err(ConfigError::Invalid {
                    name: "drift-horizon-min",
                    value: v.to_string(),
                    why: "it is a setting of the drift correction: it needs --hold-invariants \
                          on (the default of adaptive runs)"
                        .into(),
                });
            }
            Some(0.0) => 0.0,
            Some(v) => positive("drift-horizon-min", v)?,
        };
        if exact_volume && self.time_scheme == Some(crate::scheme::step::TimeScheme::Bdf2) {
            return Err(ConfigError::Invalid {
                name: "exact-volume",
                value: "on".into(),
                why: "it is built for the bdf1 step only (--time-scheme bdf1)".into(),
            });
        }
        Ok(RunConfig {
            scenario: scene,
            mesh,
            order,
            re,
            be,
            tau,
            t_end,
            steps,
            out,
            volume_constraint: vc,
            output_every: self.output_every.unwrap_or((steps / 20).max(1)),
            checkpoint_every: self.checkpoint_every.unwrap_or((steps / 10).max(1)),
            quiet: self.quiet.unwrap_or(false),
            max_d_area: positive("max-d-area", self.max_d_area.unwrap_or(0.2))?,
            max_d_volume: positive("max-d-volume", self.max_d_volume.unwrap_or(0.5))?,
            max_q_s: positive("max-q-s", self.max_q_s.unwrap_or(100.0))?,
            max_energy_growth: positive(
                "max-energy-growth",
                self.max_energy_growth.unwrap_or(0.05),
            )?,
            vtu: self.vtu.unwrap_or(true),
            lift: self.lift.unwrap_or(d.lift),
            redistribute: self.redistribute.unwrap_or(0),
            redistribute_free: self.redistribute_free.unwrap_or(false),
            relax: self.relax.unwrap_or(0),
            relax_tau: self
                .relax_tau
                .map(|v| positive("relax-tau", v))
                .transpose()?,
            mesh_diffusivity,
            adaptive,
            remesh,
            collapse_needles: self.collapse_needles,
            hold_invariants,
            drift_horizon_min,
            hold_momentum: self.hold_momentum.unwrap_or(d.hold_momentum),
            exact_volume,
            // The scene's rate-form law where (K_D)'s drag is in the scheme's H (method §10).
            energy_law: self.energy_law.unwrap_or(if mesh_diffusivity.is_some() {
                d.rate_form_energy_law
            } else {
                EnergyLaw::Scheme
            }),
            time_scheme: self.time_scheme.unwrap_or_default(),
            bdf2_surface: self.bdf2_surface.unwrap_or_default(),
            bdf2_recenter: self.bdf2_recenter,
            mesh_velocity,
            tol: positive("tol", self.tol.unwrap_or(default_tol()))?,
            tau_min: self
                .tau_min
                .map(|v| positive("tau-min", v))
                .transpose()?
                .unwrap_or(0.0),
            tau_max: self
                .tau_max
                .map(|v| positive("tau-max", v))
                .transpose()?
                .unwrap_or(0.0),
            output_times: {
                let times = self.output_times.clone().unwrap_or_default();
                for &t in &times {
                    positive("output-times", t)?;
                }
                let mut times = times;
                times.sort_by(f64::total_cmp);
                times.dedup();
                times
            },
            solver: {
                // `auto` was resolved when parsed, so config.toml and summary.json name the
                // backend.
                let kind = self.solver.unwrap_or_default();
                if !kind.is_available() {
                    return Err(ConfigError::Invalid {
                        name: "solver",
                        value: kind.to_string(),
                        why: format!(
                            "this build does not include it (cargo feature '{}'{})",
                            kind.feature().unwrap_or("?"),
                            if kind.feature() == Some("mumps") {
                                " and the system's libmumps-seq-dev"
                            } else {
                                ""
                            }
                        ),
                    });
                }
                kind
            },
            reuse_lu: self.reuse_lu.unwrap_or(false),
            backend: self.backend.unwrap_or_default(),
            adapter: self.adapter.clone(),
            precision: self.precision.unwrap_or_default(),
            start: self.start.clone(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law(scenario: &str, adaptive: bool, d: Option<f64>, given: Option<EnergyLaw>) -> EnergyLaw {
        RunOptions {
            scenario: Some(scenario.into()),
            adaptive: Some(adaptive),
            mesh_diffusivity: d,
            energy_law: given,
            ..Default::default()
        }
        .resolve()
        .expect("valid options")
        .energy_law
    }

    /// The bunny scene's default run is the paper's, to T = 1.4 with error-controlled τ,
    /// the implicit mesh velocity and the exact volume (method §10); `--adaptive=off` gives
    /// the paper's model at fixed τ = 1e−5 for the burst's first 150 steps. The other scenes
    /// stay fixed-τ runs.
    #[test]
    fn the_bunny_scene_runs_adaptive_to_the_papers_end() {
        let resolve = |scenario: &str, adaptive: Option<bool>| {
            RunOptions {
                scenario: Some(scenario.into()),
                adaptive,
                ..Default::default()
            }
            .resolve()
            .expect("valid options")
        };
        let c = resolve("bunny", None);
        assert!(c.adaptive && c.t_end == 1.4 && c.exact_volume);
        assert_eq!(c.mesh_velocity, crate::scheme::step::MeshVelocity::Implicit);
        let f = resolve("bunny", Some(false));
        assert!(!f.adaptive && f.t_end == 1.5e-3 && f.steps == 150 && !f.exact_volume);
        assert_eq!(f.mesh_velocity, crate::scheme::step::MeshVelocity::Lagged);
        let n = RunOptions {
            scenario: Some("bunny".into()),
            steps: Some(20),
            ..Default::default()
        }
        .resolve()
        .expect("valid options");
        assert!(!n.adaptive && n.steps == 20, "a step count means fixed τ");
        for scene in ["killing", "perturbed-sphere"] {
            let c = resolve(scene, None);
            assert!(!c.adaptive && !c.exact_volume, "{scene}");
            assert_eq!(c.mesh_velocity, crate::scheme::step::MeshVelocity::Lagged);
        }
    }

    /// The bunny takes the surface's own energy law where the rate form's drag is in the
    /// scheme's H (adaptive runs, `--mesh-diffusivity`), and `scheme` with the paper's (K);
    /// the other scenes keep `scheme`; `--energy-law` always wins (method §10).
    #[test]
    fn the_energy_law_follows_the_scene_and_the_form_of_k() {
        assert_eq!(law("bunny", true, None, None), EnergyLaw::Surface);
        assert_eq!(law("bunny", false, Some(10.0), None), EnergyLaw::Surface);
        assert_eq!(law("bunny", false, None, None), EnergyLaw::Scheme);
        assert_eq!(law("perturbed-sphere", true, None, None), EnergyLaw::Scheme);
        assert_eq!(
            law("bunny", true, None, Some(EnergyLaw::Scheme)),
            EnergyLaw::Scheme
        );
        assert_eq!(
            law("killing", false, None, Some(EnergyLaw::Surface)),
            EnergyLaw::Surface
        );
    }

    /// `--drift-horizon-min` is a setting of the drift correction: without it (a fixed-τ run
    /// by default) it is refused naming both options, a negative or non-finite value names
    /// itself, 0 is none, and the default is none.
    #[test]
    fn the_drift_horizon_floor_needs_the_drift_correction() {
        let resolve = |hold: Option<bool>, floor: Option<f64>| {
            RunOptions {
                scenario: Some("perturbed-sphere".into()),
                hold_invariants: hold,
                drift_horizon_min: floor,
                ..Default::default()
            }
            .resolve()
        };
        let e = resolve(None, Some(1e-3))
            .expect_err("fixed τ has no drift correction")
            .to_string();
        assert!(
            e.contains("drift-horizon-min") && e.contains("--hold-invariants"),
            "{e}"
        );
        for bad in [-1e-3, f64::NAN, f64::INFINITY] {
            let e = resolve(Some(true), Some(bad))
                .expect_err("bad value")
                .to_string();
            assert!(e.contains("drift-horizon-min"), "{e}");
        }
        let c = resolve(Some(true), Some(1e-3)).expect("valid options");
        assert_eq!(c.drift_horizon_min, 1e-3);
        assert_eq!(
            resolve(Some(true), Some(0.0))
                .expect("valid")
                .drift_horizon_min,
            0.0
        );
        assert_eq!(
            resolve(Some(true), None).expect("valid").drift_horizon_min,
            0.0
        );
    }

    /// `--bdf2-recenter` moves the bdf2 step's P2 edge nodes: without bdf2, with k = 3 and
    /// with a THETA outside (0, ¼) it is refused with a named error.
    #[test]
    fn recentering_needs_bdf2_p2_and_a_threshold_below_the_fold() {
        use crate::scheme::step::TimeScheme;
        let resolve = |time_scheme, order, theta| {
            RunOptions {
                scenario: Some("perturbed-sphere".into()),
                time_scheme,
                order,
                bdf2_recenter: Some(theta),
                ..Default::default()
            }
            .resolve()
        };
        let bdf2 = Some(TimeScheme::Bdf2);
        for (ts, k, theta, why) in [
            (None, None, 0.2, "--time-scheme bdf2"),
            (bdf2, Some(3), 0.2, "--order 2"),
            (bdf2, None, 0.25, "(0, 0.25)"),
            (bdf2, None, 0.0, "(0, 0.25)"),
            (bdf2, None, f64::NAN, "(0, 0.25)"),
        ] {
            let e = resolve(ts, k, theta).expect_err("refused").to_string();
            assert!(e.contains("bdf2-recenter") && e.contains(why), "{e}");
        }
        let c = resolve(bdf2, None, 0.2).expect("valid options");
        assert_eq!(c.bdf2_recenter, Some(0.2));
    }

    /// `--bdf2-surface predicted` is the bdf2 step's surface: with bdf1 it is refused with a
    /// named error, with bdf2 it reaches the step; the default is the extrapolated S*.
    #[test]
    fn the_predicted_surface_needs_bdf2() {
        use crate::scheme::step::{Bdf2Surface, TimeScheme};
        let resolve = |time_scheme| {
            RunOptions {
                scenario: Some("perturbed-sphere".into()),
                time_scheme,
                bdf2_surface: Some(Bdf2Surface::Predicted),
                ..Default::default()
            }
            .resolve()
        };
        let e = resolve(None).expect_err("bdf1 has no S*").to_string();
        assert!(
            e.contains("bdf2-surface") && e.contains("--time-scheme bdf2"),
            "{e}"
        );
        let c = resolve(Some(TimeScheme::Bdf2)).expect("valid options");
        assert_eq!(c.step_params().bdf2_surface, Bdf2Surface::Predicted);
        let d = RunOptions {
            scenario: Some("perturbed-sphere".into()),
            time_scheme: Some(TimeScheme::Bdf2),
            ..Default::default()
        }
        .resolve()
        .expect("valid options");
        assert_eq!(d.bdf2_surface, Bdf2Surface::Extrapolated);
    }
}
