//! The command line's arguments (clap): subcommands and their flags. The options of a run
//! are `fds_gpu::run::RunOptions`, declared once there and flattened here.

use clap::{Args, Parser, Subcommand, ValueEnum};
use fds_gpu::run::RunOptions;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "fds-gpu",
    version,
    about = "Fluid deformable surfaces: surface finite elements (Krause & Voigt) with curved P_k triangles",
    args_conflicts_with_subcommands = true
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    /// `fds-gpu --scenario S ...` means `fds-gpu run --scenario S ...`.
    #[command(flatten)]
    pub run: RunArgs,
}

#[derive(Subcommand)]
pub enum Command {
    /// Run a simulation.
    Run(Box<RunArgs>),
    /// Continue a run from its checkpoint.
    Resume {
        /// Run directory.
        dir: PathBuf,
        /// New end time.
        #[arg(long)]
        t_end: Option<f64>,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
    },
    /// Print facts about a mesh file or built-in surface.
    MeshInfo {
        /// File (OFF, OBJ, PLY, STL) or sphere:L, perturbed-sphere:L, bunny:RES.
        mesh: String,
        /// Order k of the curved elements.
        #[arg(long, default_value_t = 2)]
        order: usize,
        /// JSON output.
        #[arg(long)]
        json: bool,
    },
    /// Convergence studies of the foundation.
    Verify {
        /// Which study.
        what: VerifyKind,
        /// Order k.
        #[arg(long, default_value_t = 2)]
        order: usize,
        /// Icosphere levels A..B.
        #[arg(long, default_value = "1..4")]
        levels: String,
        /// JSON output.
        #[arg(long)]
        json: bool,
    },
    /// Parameter and refinement studies.
    Study {
        #[command(subcommand)]
        what: Box<StudyKind>,
    },
    /// Write the standard plots of a run directory.
    Plot {
        /// Run directory.
        dir: PathBuf,
    },
}

#[derive(Subcommand)]
pub enum StudyKind {
    /// Refinement over icosphere levels (τ ∼ h³ by default): convergence.csv + plots.
    Convergence {
        /// killing or perturbed-sphere.
        #[arg(long)]
        scenario: String,
        /// Levels A..B.
        #[arg(long, default_value = "1..3")]
        levels: String,
        /// Order k.
        #[arg(long, default_value_t = 2)]
        order: usize,
        /// τ = c h³ (cubic) or τ = c (fixed).
        #[arg(long, value_enum, default_value = "cubic")]
        tau_scaling: Scaling,
        /// The constant c.
        #[arg(long, default_value_t = 0.1)]
        tau_c: f64,
        /// End time.
        #[arg(long, default_value_t = 0.2)]
        t_end: f64,
        #[command(flatten)]
        scheme: StudyScheme,
        /// Output directory.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Time-step convergence at a fixed mesh against the finest τ.
    Time(TimeArgs),
    /// Largest stable τ per (Be, Re) over a τ/h³ grid: stability.csv + heat map.
    Stability {
        /// Scene.
        #[arg(long, default_value = "perturbed-sphere")]
        scenario: String,
        /// Mesh.
        #[arg(long, default_value = "perturbed-sphere:1")]
        mesh: String,
        /// Order k.
        #[arg(long, default_value_t = 2)]
        order: usize,
        /// Be values.
        #[arg(long, default_value = "0.01,0.1,1,10")]
        be: String,
        /// Re values.
        #[arg(long, default_value = "0.01,1,100")]
        re: String,
        /// τ/h³ grid.
        #[arg(long, default_value = "0.01,0.03,0.1,0.3,1,3")]
        tau_over_h3: String,
        /// Horizon.
        #[arg(long, default_value_t = 0.5)]
        t_end: f64,
        /// At least this many steps per run: the horizon of a run is max(T, N τ), so that
        /// large τ/h³ are judged over more than one or two steps (default 1: T alone).
        #[arg(long, default_value_t = 1)]
        steps_min: usize,
        #[command(flatten)]
        scheme: StudyScheme,
        /// Output directory.
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Error against run time: fixed τ and adaptive tolerances against one fine reference
    /// (work_precision.csv, work_precision.png).
    WorkPrecision(Box<WorkPrecisionArgs>),
    /// The paper's Table 1: ω and r₀…r₃ for (Re, Be) pairs.
    KillingTable {
        /// Mesh.
        #[arg(long, default_value = "sphere:2")]
        mesh: String,
        /// Order k.
        #[arg(long, default_value_t = 2)]
        order: usize,
        /// τ.
        #[arg(long, default_value_t = 0.02)]
        tau: f64,
        /// End time.
        #[arg(long, default_value_t = 10.0)]
        t_end: f64,
        /// Re:Be pairs.
        #[arg(long, default_value = "1:2,10:2,1:0.5,1:8")]
        pairs: String,
        /// Output directory.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

/// `study work-precision` arguments.
#[derive(Args)]
pub struct WorkPrecisionArgs {
    /// Scene.
    #[arg(long)]
    pub scenario: String,
    /// Mesh (default: the scene's).
    #[arg(long)]
    pub mesh: Option<String>,
    /// Order k (default: the scene's).
    #[arg(long)]
    pub order: Option<usize>,
    /// End time.
    #[arg(long)]
    pub t_end: f64,
    /// Comma-separated fixed τ values.
    #[arg(long)]
    pub taus: String,
    /// Comma-separated tolerances of the adaptive runs.
    #[arg(long)]
    pub tols: String,
    /// The time schemes whose fixed and adaptive ladders run in this one study,
    /// comma-separated (bdf1, bdf2); the reference takes the last. Default: bdf1 (or
    /// `--time-scheme`'s).
    #[arg(long, value_delimiter = ',', value_name = "bdf1,bdf2")]
    pub time_schemes: Vec<fds_gpu::scheme::step::TimeScheme>,
    /// The schemes of the fixed-τ ladder, where not all of `--time-schemes` (for example
    /// bdf1's fixed τ against bdf2's controller). Default: all of them.
    #[arg(long, value_delimiter = ',', value_name = "bdf1,bdf2")]
    pub fixed_schemes: Vec<fds_gpu::scheme::step::TimeScheme>,
    /// The schemes of the adaptive ladder, where not all of `--time-schemes`. Default: all.
    #[arg(long, value_delimiter = ',', value_name = "bdf1,bdf2")]
    pub adaptive_schemes: Vec<fds_gpu::scheme::step::TimeScheme>,
    /// τ of the reference run (fixed).
    #[arg(long, required_unless_present_any = ["reference_richardson", "reference_tol"])]
    pub reference_tau: Option<f64>,
    /// Instead of a fixed-τ reference: an adaptive run at this tolerance (the ladder's
    /// adaptive options), for a start whose transient is faster than any fixed τ that fits
    /// (the bunny's bending burst). At most every `--tols` value (a ladder run at the same
    /// tolerance reproduces it).
    #[arg(long, conflicts_with_all = ["reference_tau", "reference_richardson"])]
    pub reference_tol: Option<f64>,
    /// Instead of a reference run: the Richardson extrapolation of the two finest fixed
    /// runs of the ladder (order of the last scheme; needs `--remesh off`). A third fixed
    /// τ at the same ratio gives the observed order that checks it.
    #[arg(long, conflicts_with = "reference_tau")]
    pub reference_richardson: bool,
    /// Initial τ of the adaptive runs (default: the scene's).
    #[arg(long)]
    pub tau: Option<f64>,
    /// Largest τ of the adaptive runs (as `run --tau-max`; default: the smaller of T/10 and
    /// the stability cap).
    #[arg(long)]
    pub tau_max: Option<f64>,
    #[command(flatten)]
    pub scheme: StudyScheme,
    /// Re (default: the scene's).
    #[arg(long)]
    pub re: Option<f64>,
    /// Be (default: the scene's).
    #[arg(long)]
    pub be: Option<f64>,
    /// Reuse runs in the output directory that completed with the same configuration.
    #[arg(long)]
    pub reuse: bool,
    /// Output directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `study time` arguments.
#[derive(Args)]
pub struct TimeArgs {
    /// Scene.
    #[arg(long)]
    pub scenario: String,
    /// Mesh.
    #[arg(long)]
    pub mesh: String,
    /// Order k.
    #[arg(long, default_value_t = 2)]
    pub order: usize,
    /// Comma-separated τ values, finest last (the reference).
    #[arg(long, default_value = "0.02,0.01,0.005,0.0025,0.000625")]
    pub taus: String,
    /// End time.
    #[arg(long, default_value_t = 0.2)]
    pub t_end: f64,
    #[command(flatten)]
    pub scheme: StudyScheme,
    /// Re (default: the scene's).
    #[arg(long)]
    pub re: Option<f64>,
    /// Be (default: the scene's).
    #[arg(long)]
    pub be: Option<f64>,
    /// Reuse runs in the output directory that completed with the same configuration
    /// (their final checkpoints), e.g. to re-evaluate a finished study.
    #[arg(long)]
    pub reuse: bool,
    /// Output directory.
    #[arg(long)]
    pub out: Option<PathBuf>,
}

impl TimeArgs {
    /// The library's study setting, with the parsed τ list.
    pub fn study<'a>(&'a self, taus: &'a [f64]) -> fds_gpu::study::TimeStudy<'a> {
        fds_gpu::study::TimeStudy {
            base: RunOptions {
                re: self.re,
                be: self.be,
                ..self.scheme.options()
            },
            reuse: self.reuse,
            ..fds_gpu::study::TimeStudy::new(
                &self.scenario,
                &self.mesh,
                self.order,
                taus,
                self.t_end,
            )
        }
    }
}

/// The scheme options every run of a study shares (as the `run` flags of the same names).
#[derive(Args)]
pub struct StudyScheme {
    /// BGN redistribution sweeps of the initial mesh (re-projected onto the exact surface).
    #[arg(long, default_value_t = 0)]
    pub redistribute: usize,
    /// The sweeps leave the nodes on the discrete surface (no projection).
    #[arg(long)]
    pub redistribute_free: bool,
    /// Shape-relaxation pseudo-steps before t = 0 (removes the first-step kick; they use
    /// each run's τ).
    #[arg(long, default_value_t = 0)]
    pub relax: usize,
    /// τ of the pseudo-steps, the same for every run (default: each run's τ).
    #[arg(long)]
    pub relax_tau: Option<f64>,
    /// Rate form of BGN with mesh diffusivity D (as `run --mesh-diffusivity`).
    #[arg(long, value_name = "D")]
    pub mesh_diffusivity: Option<f64>,
    /// The time discretization, bdf1 or bdf2 (as `run --time-scheme`; default bdf1).
    #[arg(long, value_name = "bdf1|bdf2")]
    pub time_scheme: Option<fds_gpu::scheme::step::TimeScheme>,
    /// The surface of the bdf2 step, extrapolated or predicted (as `run --bdf2-surface`;
    /// default extrapolated).
    #[arg(long, value_name = "extrapolated|predicted")]
    pub bdf2_surface: Option<fds_gpu::scheme::step::Bdf2Surface>,
    /// Edge-node recentering of the bdf2 runs (as `run --bdf2-recenter`; default off). The
    /// bdf1 runs of a study keep their nodes, as they keep no `--bdf2-surface`.
    #[arg(long, value_name = "THETA")]
    pub bdf2_recenter: Option<f64>,
    /// The mesh velocity of the convection, lagged or implicit (as `run --mesh-velocity`;
    /// default lagged).
    #[arg(long, value_name = "lagged|implicit")]
    pub mesh_velocity: Option<fds_gpu::scheme::step::MeshVelocity>,
    /// Local remeshing in every run, on or off (as `run --remesh`; default: on for
    /// adaptive runs only). Off keeps one triangulation, so that the study measures the
    /// time error alone.
    #[arg(long, value_name = "on|off", value_parser = fds_gpu::run::config::on_off)]
    pub remesh: Option<bool>,
    /// Drift correction of area and volume in every run, on or off (as
    /// `run --hold-invariants`; default: on for adaptive runs only). On for all runs gives
    /// the fixed-τ ladder and the reference the adaptive runs' model.
    #[arg(long, value_name = "on|off", value_parser = fds_gpu::run::config::on_off)]
    pub hold_invariants: Option<bool>,
    /// The drift correction's shortest horizon in every run (as `run --drift-horizon-min`;
    /// default: none).
    #[arg(long, value_name = "T")]
    pub drift_horizon_min: Option<f64>,
    /// Momentum conservation in every run, on or off (as `run --hold-momentum`; default:
    /// the scene's).
    #[arg(long, value_name = "on|off", value_parser = fds_gpu::run::config::on_off)]
    pub hold_momentum: Option<bool>,
    /// The energy the guard checks in every run, surface or scheme (as `run --energy-law`;
    /// default: the scene's). It decides which steps are accepted, not what a step computes.
    #[arg(long, value_name = "surface|scheme", value_parser = fds_gpu::run::config::energy_law)]
    pub energy_law: Option<fds_gpu::run::config::EnergyLaw>,
    /// Where the higher-order nodes of a mesh file go in every run, flat or smooth (as
    /// `run --lift`; default: the scene's).
    #[arg(long, value_enum, value_name = "flat|smooth")]
    pub lift: Option<fds_gpu::mesh::Lifting>,
    /// Every run continues the state of this checkpoint (a run directory or its
    /// checkpoint.bin) instead of starting at t = 0, to the same absolute T (as `run
    /// --start`): a study of the time error after a transient, on one common state.
    #[arg(long, value_name = "DIR")]
    pub start: Option<PathBuf>,
}

impl StudyScheme {
    /// As run options (the rest unset).
    pub fn options(&self) -> RunOptions {
        RunOptions {
            redistribute: Some(self.redistribute),
            redistribute_free: Some(self.redistribute_free),
            relax: Some(self.relax),
            relax_tau: self.relax_tau,
            mesh_diffusivity: self.mesh_diffusivity,
            time_scheme: self.time_scheme,
            bdf2_surface: self.bdf2_surface,
            bdf2_recenter: self.bdf2_recenter,
            mesh_velocity: self.mesh_velocity,
            remesh: self.remesh,
            hold_invariants: self.hold_invariants,
            drift_horizon_min: self.drift_horizon_min,
            hold_momentum: self.hold_momentum,
            energy_law: self.energy_law,
            lift: self.lift,
            start: self.start.clone(),
            ..Default::default()
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
pub enum Scaling {
    Cubic,
    Fixed,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum VerifyKind {
    Geometry,
    Stokes,
}

/// `run` and the scene shorthand: the run options plus the flags that are not options.
#[derive(Args, Default)]
pub struct RunArgs {
    #[command(flatten)]
    pub options: RunOptions,
    /// TOML config file with run options as keys (CLI flags override it).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Write the first step's system (A, r, b_λ) as Matrix Market files into DIR, then run.
    #[arg(long)]
    pub dump_matrix: Option<PathBuf>,
}

impl RunArgs {
    /// The config file's options with the CLI's on top.
    pub fn options(&self) -> anyhow::Result<RunOptions> {
        let file = match &self.config {
            Some(p) => RunOptions::from_file(p)?,
            None => RunOptions::default(),
        };
        Ok(file.merged(self.options.clone())?)
    }
}
