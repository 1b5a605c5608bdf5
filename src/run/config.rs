//! Run configuration: every CLI parameter is a key of the TOML config file; CLI flags
//! override the file; unknown keys are an error; the resolved configuration is written into
//! the run directory.

use crate::mesh::Lifting;
use crate::scene::{Scene, SCENE_NAMES};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Configuration as given (file and/or CLI): everything optional.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct RunOptions {
    /// Scene name.
    pub scenario: Option<String>,
    /// Mesh file or built-in surface.
    pub mesh: Option<String>,
    /// Order k ∈ {2, 3}.
    pub order: Option<usize>,
    /// Re.
    pub re: Option<f64>,
    /// Be.
    pub be: Option<f64>,
    /// τ.
    pub tau: Option<f64>,
    /// T.
    pub t_end: Option<f64>,
    /// Number of steps (overrides T = steps·τ).
    pub steps: Option<usize>,
    /// Output directory.
    pub out: Option<PathBuf>,
    /// Volume constraint on/off.
    pub volume_constraint: Option<bool>,
    /// VTU frame every N steps (0: first and last only).
    pub output_every: Option<usize>,
    /// Checkpoint every N steps (0: only at the end / on interruption).
    pub checkpoint_every: Option<usize>,
    /// No progress output.
    pub quiet: Option<bool>,
    /// Stop if ΔA exceeds this.
    pub max_d_area: Option<f64>,
    /// Stop if ΔV exceeds this.
    pub max_d_volume: Option<f64>,
    /// Stop if q_S exceeds this.
    pub max_q_s: Option<f64>,
    /// Stop if E_total grows by more than this fraction in one step (plus round-off).
    pub max_energy_growth: Option<f64>,
    /// Write VTU frames (default on).
    pub vtu: Option<bool>,
    /// Placement of the higher-order nodes of file meshes: flat or smooth (PN triangles).
    pub lift: Option<Lifting>,
    /// BGN redistribution sweeps of the initial mesh before step 0 (0: none).
    pub redistribute: Option<usize>,
    /// Keep the redistributed nodes where the sweeps put them (on the discrete surface, in
    /// nearer BGN equilibrium) instead of projecting them back onto the exact surface.
    pub redistribute_free: Option<bool>,
    /// Shape-relaxation pseudo-steps before step 0 (0: none).
    pub relax: Option<usize>,
    /// Rate form of the BGN redistribution with this mesh diffusivity D (unset: the paper's
    /// (K), BGN equilibrium every step).
    pub mesh_diffusivity: Option<f64>,
    /// Adaptive time stepping: reject steps that trip the guard, halve τ, grow it again.
    pub adaptive: Option<bool>,
    /// Linear solver backend (auto, mumps, faer, faer-amd, faer-metis, umfpack, umfpack-amd).
    pub solver: Option<String>,
    /// Reuse the last LU as a GMRES preconditioner (refactor when iterations grow).
    pub reuse_lu: Option<bool>,
    /// Element assembly backend: auto, gpu, cpu.
    pub backend: Option<String>,
    /// Substring of the adapter name (e.g. llvmpipe).
    pub adapter: Option<String>,
    /// GPU kernel precision: f64, f32 (auto: f64 where available).
    pub precision: Option<String>,
}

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
    /// Mesh diffusivity D of the rate form of BGN (None: the paper's (K)).
    #[serde(default)]
    pub mesh_diffusivity: Option<f64>,
    /// Adaptive τ.
    #[serde(default)]
    pub adaptive: bool,
    /// Solver backend name.
    #[serde(default = "default_solver")]
    pub solver: String,
    /// LU reuse with GMRES.
    #[serde(default)]
    pub reuse_lu: bool,
    /// Assembly backend.
    #[serde(default = "default_backend")]
    pub backend: String,
    /// Adapter filter.
    #[serde(default)]
    pub adapter: Option<String>,
    /// Precision.
    #[serde(default = "default_precision")]
    pub precision: String,
}

impl RunConfig {
    /// The time step's physical and scheme parameters.
    pub fn step_params(&self) -> crate::scheme::step::StepParams {
        crate::scheme::step::StepParams {
            tau: self.tau,
            re: self.re,
            be: self.be,
            volume_constraint: self.volume_constraint,
            mesh_diffusivity: self.mesh_diffusivity,
        }
    }

    /// The rate form's coefficient 1/(Dτ) of (Y, Z) in (K); 0 for the paper's (K).
    pub fn mesh_drag(&self) -> f64 {
        self.mesh_diffusivity.map_or(0.0, |d| 1.0 / (d * self.tau))
    }
}

fn default_backend() -> String {
    "auto".into()
}

fn default_precision() -> String {
    "auto".into()
}

/// The default backend: `auto`, the fastest measured here that the build has (MUMPS, else
/// faer; README, `cargo bench --bench solve`).
pub const DEFAULT_SOLVER: &str = "auto";

fn default_solver() -> String {
    DEFAULT_SOLVER.to_string()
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

    /// `self` with every field set in `over` replaced (CLI over file).
    pub fn merged(self, over: RunOptions) -> RunOptions {
        macro_rules! pick {
            ($($f:ident),*) => { RunOptions { $($f: over.$f.or(self.$f)),* } };
        }
        pick!(
            scenario,
            mesh,
            order,
            re,
            be,
            tau,
            t_end,
            steps,
            out,
            volume_constraint,
            output_every,
            checkpoint_every,
            quiet,
            max_d_area,
            max_d_volume,
            max_q_s,
            max_energy_growth,
            vtu,
            lift,
            redistribute,
            redistribute_free,
            relax,
            mesh_diffusivity,
            adaptive,
            solver,
            reuse_lu,
            backend,
            adapter,
            precision
        )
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
        let re = positive("re", self.re.unwrap_or(d.re))?;
        let be = positive("be", self.be.unwrap_or(d.be))?;
        let tau = positive("tau", self.tau.unwrap_or(d.tau))?;
        let (steps, t_end) = match self.steps {
            Some(0) => {
                return Err(ConfigError::Invalid {
                    name: "steps",
                    value: "0".into(),
                    why: "must be at least 1".into(),
                })
            }
            Some(n) => (n, n as f64 * tau),
            None => {
                let t = positive("t-end", self.t_end.unwrap_or(d.t_end))?;
                let n = (t / tau).round().max(1.0);
                if n > 1e9 {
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
            mesh_diffusivity: self
                .mesh_diffusivity
                .map(|d| positive("mesh-diffusivity", d))
                .transpose()?,
            adaptive: self.adaptive.unwrap_or(false),
            solver: {
                // `auto` is resolved here, so config.toml and summary.json name the backend.
                let name = self.solver.clone().unwrap_or_else(default_solver);
                let kind =
                    name.parse::<crate::solve::SolverKind>()
                        .map_err(|e| ConfigError::Invalid {
                            name: "solver",
                            value: name.clone(),
                            why: e.to_string(),
                        })?;
                if !kind.is_available() {
                    return Err(ConfigError::Invalid {
                        name: "solver",
                        value: name.clone(),
                        why: format!(
                            "this build does not include it (cargo feature '{}'{})",
                            kind.feature().unwrap_or("?"),
                            if kind == crate::solve::SolverKind::Mumps {
                                " and the system's libmumps-seq-dev"
                            } else {
                                ""
                            }
                        ),
                    });
                }
                kind.to_string()
            },
            reuse_lu: self.reuse_lu.unwrap_or(false),
            backend: {
                let b = self.backend.clone().unwrap_or_else(default_backend);
                if !["auto", "gpu", "cpu"].contains(&b.as_str()) {
                    return Err(ConfigError::Invalid {
                        name: "backend",
                        value: b,
                        why: "must be auto, gpu or cpu".into(),
                    });
                }
                b
            },
            adapter: self.adapter.clone(),
            precision: {
                let p = self.precision.clone().unwrap_or_else(default_precision);
                if !["auto", "f64", "f32"].contains(&p.as_str()) {
                    return Err(ConfigError::Invalid {
                        name: "precision",
                        value: p,
                        why: "must be f64 or f32".into(),
                    });
                }
                p
            },
        })
    }
}
