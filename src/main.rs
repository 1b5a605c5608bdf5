//! The `fds-gpu` command line: parse, build a run, report errors.

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use fds_gpu::fe::geometry::ReferenceElement;
use fds_gpu::mesh::load::load_flat;
use fds_gpu::mesh::Surface;
use fds_gpu::run::{Progress, Run, RunOptions};
use fds_gpu::verify;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

#[derive(Parser)]
#[command(
    name = "fds-gpu",
    version,
    about = "Fluid deformable surfaces: surface finite elements (Krause & Voigt) with curved P_k triangles",
    args_conflicts_with_subcommands = true
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// `fds-gpu --scenario S ...` means `fds-gpu run --scenario S ...`.
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Subcommand)]
enum Command {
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
        what: StudyKind,
    },
    /// Write the standard plots of a run directory.
    Plot {
        /// Run directory.
        dir: PathBuf,
    },
}

#[derive(Subcommand)]
enum StudyKind {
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
        /// Output directory.
        #[arg(long)]
        out: Option<PathBuf>,
    },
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

/// `study time` arguments.
#[derive(Args)]
struct TimeArgs {
    /// Scene.
    #[arg(long)]
    scenario: String,
    /// Mesh.
    #[arg(long)]
    mesh: String,
    /// Order k.
    #[arg(long, default_value_t = 2)]
    order: usize,
    /// Comma-separated τ values, finest last (the reference).
    #[arg(long, default_value = "0.02,0.01,0.005,0.0025,0.000625")]
    taus: String,
    /// End time.
    #[arg(long, default_value_t = 0.2)]
    t_end: f64,
    #[command(flatten)]
    scheme: StudyScheme,
    /// Re (default: the scene's).
    #[arg(long)]
    re: Option<f64>,
    /// Be (default: the scene's).
    #[arg(long)]
    be: Option<f64>,
    /// Reuse runs in the output directory that completed with the same configuration
    /// (their final checkpoints), e.g. to re-evaluate a finished study.
    #[arg(long)]
    reuse: bool,
    /// Output directory.
    #[arg(long)]
    out: Option<PathBuf>,
}

impl TimeArgs {
    /// The library's study setting, with the parsed τ list.
    fn study<'a>(&'a self, taus: &'a [f64]) -> fds_gpu::study::TimeStudy<'a> {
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
struct StudyScheme {
    /// BGN redistribution sweeps of the initial mesh (re-projected onto the exact surface).
    #[arg(long, default_value_t = 0)]
    redistribute: usize,
    /// The sweeps leave the nodes on the discrete surface (no projection).
    #[arg(long)]
    redistribute_free: bool,
    /// Shape-relaxation pseudo-steps before t = 0 (removes the first-step kick; they use
    /// each run's τ).
    #[arg(long, default_value_t = 0)]
    relax: usize,
    /// Rate form of BGN with mesh diffusivity D (as `run --mesh-diffusivity`).
    #[arg(long, value_name = "D")]
    mesh_diffusivity: Option<f64>,
}

impl StudyScheme {
    /// As run options (the rest unset).
    fn options(&self) -> RunOptions {
        RunOptions {
            redistribute: Some(self.redistribute),
            redistribute_free: Some(self.redistribute_free),
            relax: Some(self.relax),
            mesh_diffusivity: self.mesh_diffusivity,
            ..Default::default()
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum Scaling {
    Cubic,
    Fixed,
}

#[derive(Clone, Copy, ValueEnum)]
enum VerifyKind {
    Geometry,
    Stokes,
}

#[derive(Clone, Copy, ValueEnum)]
enum LiftArg {
    Flat,
    Smooth,
}

#[derive(Clone, Copy, ValueEnum)]
enum OnOff {
    On,
    Off,
}

#[derive(Args, Default)]
struct RunArgs {
    /// Scene: killing, perturbed-sphere, bunny, custom.
    #[arg(long)]
    scenario: Option<String>,
    /// Mesh file or built-in surface (overrides the scene's).
    #[arg(long)]
    mesh: Option<String>,
    /// TOML config file (CLI flags override it).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Order k (2 or 3).
    #[arg(long)]
    order: Option<usize>,
    /// Reynolds number.
    #[arg(long)]
    re: Option<f64>,
    /// Bending capillary number.
    #[arg(long)]
    be: Option<f64>,
    /// Time step τ.
    #[arg(long)]
    tau: Option<f64>,
    /// End time T.
    #[arg(long)]
    t_end: Option<f64>,
    /// Number of steps (instead of T).
    #[arg(long)]
    steps: Option<usize>,
    /// Output directory (default runs/<scene>-<timestamp>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Volume constraint.
    #[arg(long)]
    volume_constraint: Option<OnOff>,
    /// VTU frame every N steps.
    #[arg(long)]
    output_every: Option<usize>,
    /// Checkpoint every N steps.
    #[arg(long)]
    checkpoint_every: Option<usize>,
    /// No progress output.
    #[arg(long)]
    quiet: bool,
    /// No VTU frames.
    #[arg(long)]
    no_vtu: bool,
    /// Higher-order nodes of file meshes: on the flat triangles or on smooth PN triangles.
    #[arg(long)]
    lift: Option<LiftArg>,
    /// BGN redistribution sweeps of the initial mesh (re-projected onto built-in exact
    /// surfaces) before step 0.
    #[arg(long)]
    redistribute: Option<usize>,
    /// Leave the redistributed nodes on the discrete surface (no projection onto the exact
    /// one), so the run starts nearer the scheme's own BGN equilibrium.
    #[arg(long)]
    redistribute_free: bool,
    /// Shape relaxation before step 0: N pseudo-steps of the scheme whose velocity is reset
    /// to u⁰ after each, so the discrete surface sheds the mesh-scale curvature noise of its
    /// interpolated nodes (the first-step kick of SPEC §9) before the clock starts.
    #[arg(long)]
    relax: Option<usize>,
    /// Rate form of the BGN redistribution: the nodes move with the normal velocity and
    /// relax tangentially towards BGN equilibrium with mesh diffusivity D (length²/time), so
    /// the tangential mesh motion per step is O(τ). Unset: the paper's (K), which sends the
    /// nodes towards equilibrium by a τ-independent amount every step.
    #[arg(long, value_name = "D")]
    mesh_diffusivity: Option<f64>,
    /// Adaptive time stepping: a step that trips the stability guard is rejected and
    /// retried with τ/2; τ grows again (×1.5, up to --tau) after 10 accepted steps.
    #[arg(long)]
    adaptive: bool,
    /// Linear solver: auto (default: MUMPS where built with it, else faer), mumps, faer,
    /// faer-amd, faer-metis, umfpack, umfpack-amd.
    #[arg(long)]
    solver: Option<String>,
    /// Reuse the last LU as GMRES preconditioner across steps: on or off (default).
    #[arg(long)]
    reuse_lu: Option<OnOff>,
    /// Element assembly: auto (a real GPU if present, else the CPU twin), gpu, cpu.
    #[arg(long)]
    backend: Option<String>,
    /// GPU adapter: a substring of its name (e.g. llvmpipe for the software adapter).
    #[arg(long)]
    adapter: Option<String>,
    /// GPU kernel precision: f64 (default where available) or f32.
    #[arg(long)]
    precision: Option<String>,
    /// Write the first step's system (A, r, b_λ) as Matrix Market files into DIR, then run.
    #[arg(long)]
    dump_matrix: Option<PathBuf>,
    /// Stability guard: stop if ΔA exceeds this (default 0.2).
    #[arg(long)]
    max_d_area: Option<f64>,
    /// Stability guard: stop if ΔV exceeds this (default 0.5).
    #[arg(long)]
    max_d_volume: Option<f64>,
    /// Stability guard: stop if q_S exceeds this (default 100).
    #[arg(long)]
    max_q_s: Option<f64>,
    /// Stability guard: stop if E_total grows by more than this fraction in a step (default 0.05).
    #[arg(long)]
    max_energy_growth: Option<f64>,
}

impl RunArgs {
    fn options(&self) -> Result<RunOptions> {
        let file = match &self.config {
            Some(p) => RunOptions::from_file(p)?,
            None => RunOptions::default(),
        };
        let cli = RunOptions {
            scenario: self.scenario.clone(),
            mesh: self.mesh.clone(),
            order: self.order,
            re: self.re,
            be: self.be,
            tau: self.tau,
            t_end: self.t_end,
            steps: self.steps,
            out: self.out.clone(),
            volume_constraint: self.volume_constraint.map(|v| matches!(v, OnOff::On)),
            output_every: self.output_every,
            checkpoint_every: self.checkpoint_every,
            quiet: self.quiet.then_some(true),
            vtu: self.no_vtu.then_some(false),
            lift: self.lift.map(|l| match l {
                LiftArg::Flat => fds_gpu::mesh::Lifting::Flat,
                LiftArg::Smooth => fds_gpu::mesh::Lifting::Smooth,
            }),
            redistribute: self.redistribute,
            redistribute_free: self.redistribute_free.then_some(true),
            relax: self.relax,
            mesh_diffusivity: self.mesh_diffusivity,
            adaptive: self.adaptive.then_some(true),
            solver: self.solver.clone(),
            backend: self.backend.clone(),
            adapter: self.adapter.clone(),
            precision: self.precision.clone(),
            reuse_lu: self.reuse_lu.map(|v| matches!(v, OnOff::On)),
            max_d_area: self.max_d_area,
            max_d_volume: self.max_d_volume,
            max_q_s: self.max_q_s,
            max_energy_growth: self.max_energy_growth,
        };
        Ok(file.merged(cli))
    }
}

fn main() {
    let runtime_dir = quiet_headless_vulkan();
    let result = real_main();
    if let Some(d) = runtime_dir {
        let _ = std::fs::remove_dir_all(d);
    }
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

/// Mesa's Vulkan drivers print "error: XDG_RUNTIME_DIR is invalid" on headless machines
/// where the variable is unset, which reads like an error of ours while the adapter is only
/// being probed. Give them a private runtime directory (0700) for this process.
fn quiet_headless_vulkan() -> Option<PathBuf> {
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
        return None;
    }
    let dir = std::env::temp_dir().join(format!("fds-gpu-runtime-{}", std::process::id()));
    if std::fs::create_dir_all(&dir).is_ok() {
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
        return Some(dir);
    }
    None
}

fn interrupt_flag() -> Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, flag.clone()).context("installing the signal handler")?;
    }
    Ok(flag)
}

fn real_main() -> Result<()> {
    let cli = Cli::parse();
    match cli.command {
        None => {
            if cli.run.scenario.is_none() && cli.run.config.is_none() && cli.run.mesh.is_none() {
                bail!("nothing to do: give --scenario killing|perturbed-sphere|bunny (or a subcommand; see --help)");
            }
            run_cmd(&cli.run)
        }
        Some(Command::Run(a)) => run_cmd(&a),
        Some(Command::Resume { dir, t_end, quiet }) => {
            let mut run = Run::resume(&dir, t_end, interrupt_flag()?)?;
            run.config.quiet = quiet;
            execute(run)
        }
        Some(Command::MeshInfo { mesh, order, json }) => mesh_info(&mesh, order, json),
        Some(Command::Verify {
            what,
            order,
            levels,
            json,
        }) => verify_cmd(what, order, &levels, json),
        Some(Command::Study { what }) => study_cmd(what),
        Some(Command::Plot { dir }) => {
            for p in fds_gpu::io::plot::plot_run_dir(&dir)? {
                println!("{}", p.display());
            }
            Ok(())
        }
    }
}

/// A time or step size for people: rounded to 10 significant digits, so that 3·1e−5 prints
/// as 0.00003, not 0.000030000000000000004.
fn num(x: f64) -> String {
    format!("{:.9e}", x)
        .parse::<f64>()
        .map_or_else(|_| x.to_string(), |r| r.to_string())
}

fn run_cmd(a: &RunArgs) -> Result<()> {
    let cfg = a.options()?.resolve()?;
    if !cfg.quiet {
        println!(
            "fds-gpu: scenario {} | mesh {} | k = {} | τ = {} | T = {} ({} steps) | Re = {} | Be = {} | volume constraint {} | solver {}{} | out {}",
            cfg.scenario.name(),
            cfg.mesh,
            cfg.order,
            num(cfg.tau),
            num(cfg.t_end),
            cfg.steps,
            cfg.re,
            cfg.be,
            if cfg.volume_constraint { "on" } else { "off" },
            cfg.solver,
            if cfg.reuse_lu { " + LU reuse" } else { "" },
            cfg.out.display()
        );
    }
    let mut run = Run::new(cfg, interrupt_flag()?)?;
    if let Some(dir) = &a.dump_matrix {
        run.stepper
            .dump_system(&run.surface, &run.state, dir)
            .with_context(|| format!("--dump-matrix {}", dir.display()))?;
        if !run.config.quiet {
            println!("  step matrix of step 1 written to {}", dir.display());
        }
    }
    execute(run)
}

fn execute(mut run: Run) -> Result<()> {
    let quiet = run.config.quiet;
    if !quiet {
        for n in &run.notices {
            println!("notice: {n}");
        }
        println!(
            "  {} triangles, {} P_k nodes, {} unknowns",
            run.surface.n_cells(),
            run.surface.velocity.n_nodes,
            run.stepper.n_unknowns()
        );
    }
    let tty = std::io::stdout().is_terminal();
    let bar = (!quiet && tty).then(|| {
        let b = indicatif::ProgressBar::new(run.config.steps as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30} {pos}/{len} steps  {msg}  [{elapsed_precise} < {eta_precise}, {per_sec}]",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b.set_position(run.state.step as u64);
        b
    });
    let mut last_log = std::time::Instant::now();
    let started = std::time::Instant::now();
    let mut report = |p: &Progress| {
        if quiet {
            return;
        }
        let msg = format!(
            "t = {}/{}  ΔA = {:.2e}  ΔV = {:.2e}  E = {:.5e}",
            num(p.t),
            num(p.t_end),
            p.d_area,
            p.d_volume,
            p.diag.e_total
        );
        if let Some(b) = &bar {
            b.set_position(p.step as u64);
            b.set_message(msg);
        } else if last_log.elapsed().as_secs_f64() > 5.0 || p.step == p.steps {
            last_log = std::time::Instant::now();
            let rate = p.step as f64 / started.elapsed().as_secs_f64().max(1e-9);
            println!("  step {}/{}  {msg}  ({rate:.2} steps/s)", p.step, p.steps);
        }
    };
    let s = run.execute(&mut report)?;
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    let out = run.out_dir();
    let plots = fds_gpu::io::plot::plot_run_dir(&out);
    if !quiet {
        println!(
            "summary: status {} | steps {} | t = {} | e_div {:.3e} | e_A {:.3e} | e_V {:.3e} | E_H {:.5} | ω {:.5} | r_S {:.4} | |Φ|max {:.1e} | wall {:.1} s (assembly {:.1}, factor {:.1}, solve {:.1}, other {:.1})",
            s.status, s.steps, num(s.t_end), s.e_div, s.e_area, s.e_volume, s.e_helfrich_final, s.omega_final,
            s.aspect_ratio_final, s.phi_max, s.wall_seconds, s.seconds.assembly, s.seconds.factorization,
            s.seconds.solve, s.seconds.other
        );
        println!("  output in {}", out.display());
        if let Err(e) = plots {
            println!("  (plots not written: {e})");
        }
    }
    if s.status == "completed" {
        Ok(())
    } else if s.status.starts_with("interrupted") {
        eprintln!("{}", s.status);
        std::process::exit(130);
    } else {
        bail!("{}", s.status)
    }
}

fn mesh_info(spec: &str, order: usize, json: bool) -> Result<()> {
    if !(1..=3).contains(&order) {
        bail!("--order {order}: k must be 1, 2 or 3");
    }
    let (mesh, report, exact) = load_flat(spec)?;
    let s = Surface::new(spec, mesh, order, exact);
    let re = ReferenceElement::new(order);
    let (area, volume) = verify::geometry::area_volume(&s, &re)
        .ok_or_else(|| anyhow::anyhow!("{spec}: a curved element is inverted"))?;
    let (h, q_s, q_t) = s.edge_stats();
    let v_red = 6.0 * std::f64::consts::PI.sqrt() * volume / area.powf(1.5);
    let info = serde_json::json!({
        "mesh": spec, "order": order, "vertices": report.vertices, "triangles": report.triangles,
        "edges": report.edges, "genus": report.genus, "closed": true, "manifold": true,
        "orientation": if report.flipped { "outward (flipped from inward)" } else { "outward" },
        "area": area, "volume": volume, "reduced_volume": v_red, "h": h, "q_s": q_s, "q_t_max": q_t,
        "pk_nodes": s.velocity.n_nodes, "notices": report.notices,
    });
    if json {
        println!("{}", serde_json::to_string_pretty(&info)?);
    } else {
        for n in &report.notices {
            println!("notice: {n}");
        }
        println!("mesh            {spec}");
        println!("vertices        {}", report.vertices);
        println!("triangles       {}", report.triangles);
        println!("edges           {}", report.edges);
        println!("genus           {}", report.genus);
        println!("closed          yes (no boundary edges)");
        println!("manifold        yes (edges and vertices)");
        println!(
            "orientation     {}",
            info["orientation"].as_str().unwrap_or("")
        );
        println!("order k         {order} ({} P_k nodes)", s.velocity.n_nodes);
        println!("area            {area:.10}");
        println!("volume          {volume:.10}");
        println!("reduced volume  {v_red:.6}");
        println!("h               {h:.6}");
        println!("q_S             {q_s:.4}");
        println!("max q_T         {q_t:.4}");
    }
    Ok(())
}

fn parse_levels(s: &str) -> Result<(usize, usize)> {
    let (a, b) = s
        .split_once("..")
        .ok_or_else(|| anyhow::anyhow!("--levels {s}: expected A..B, e.g. 1..4"))?;
    let (a, b): (usize, usize) = (a.trim().parse()?, b.trim().parse()?);
    if a > b || b > 6 {
        bail!("--levels {s}: need A ≤ B ≤ 6");
    }
    Ok((a, b))
}

fn verify_cmd(what: VerifyKind, k: usize, levels: &str, json: bool) -> Result<()> {
    let (a, b) = parse_levels(levels)?;
    let eoc = verify::geometry::eoc;
    match what {
        VerifyKind::Geometry => {
            if !(1..=3).contains(&k) {
                bail!("--order {k}: k must be 1, 2 or 3");
            }
            let lv: Vec<_> = (a..=b)
                .map(|l| verify::geometry::sphere_level(l, k))
                .collect::<Result<_, _>>()?;
            let exact = verify::geometry::perturbed_sphere_exact(400, 800);
            let pv: Vec<_> = (a..=b)
                .map(|l| verify::geometry::perturbed_level(l, k, exact))
                .collect::<Option<Vec<_>>>()
                .ok_or_else(|| anyhow::anyhow!("inverted element on the perturbed sphere"))?;
            if json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(
                        &serde_json::json!({"sphere": lv, "perturbed_sphere": pv, "perturbed_exact": {"area": exact.0, "volume": exact.1}})
                    )?
                );
                return Ok(());
            }
            let h: Vec<f64> = lv.iter().map(|l| l.h).collect();
            println!("unit sphere, k = {k}");
            println!("{:>5} {:>9} {:>7} {:>10} {:>5} {:>10} {:>5} {:>10} {:>5} {:>10} {:>5} {:>10} {:>5}", "level", "h", "tris", "|dA|", "eoc", "|dV|", "eoc", "nu", "eoc", "B+P", "eoc", "H-H_ex", "eoc");
            let cols: Vec<Vec<f64>> = vec![
                lv.iter().map(|l| l.area_error).collect(),
                lv.iter().map(|l| l.volume_error).collect(),
                lv.iter().map(|l| l.normal_error).collect(),
                lv.iter().map(|l| l.shape_error).collect(),
                lv.iter().map(|l| l.curvature_error).collect(),
            ];
            let eocs: Vec<Vec<f64>> = cols.iter().map(|c| eoc(&h, c)).collect();
            for (i, l) in lv.iter().enumerate() {
                print!("{:>5} {:>9.5} {:>7}", l.level, l.h, l.triangles);
                for (c, e) in cols.iter().zip(&eocs) {
                    let o = if i == 0 {
                        "-".to_string()
                    } else {
                        format!("{:.2}", e[i - 1])
                    };
                    print!(" {:>10.3e} {:>5}", c[i], o);
                }
                println!();
            }
            println!("perturbed sphere, k = {k} (exact area {:.12}, volume {:.12} from a 400×800 quadrature of the parametrization)", exact.0, exact.1);
            let hp: Vec<f64> = pv.iter().map(|l| l.h).collect();
            let ea: Vec<f64> = pv.iter().map(|l| l.area_error).collect();
            let ev: Vec<f64> = pv.iter().map(|l| l.volume_error).collect();
            let eh: Vec<f64> = pv.iter().map(|l| l.curvature_error).collect();
            let (oa, ov, oh) = (eoc(&hp, &ea), eoc(&hp, &ev), eoc(&hp, &eh));
            for (i, l) in pv.iter().enumerate() {
                let f = |e: &Vec<f64>| {
                    if i == 0 {
                        "-".to_string()
                    } else {
                        format!("{:.2}", e[i - 1])
                    }
                };
                println!(
                    "{:>5} {:>9.5} {:>7} {:>10.3e} {:>5} {:>10.3e} {:>5} {:>10} {:>5} {:>10} {:>5} {:>10.3e} {:>5}",
                    l.level,
                    l.h,
                    l.triangles,
                    ea[i],
                    f(&oa),
                    ev[i],
                    f(&ov),
                    "",
                    "",
                    "",
                    "",
                    eh[i],
                    f(&oh)
                );
            }
        }
        VerifyKind::Stokes => {
            if !(2..=3).contains(&k) {
                bail!("--order {k}: Taylor–Hood needs k = 2 or 3");
            }
            let lv: Vec<_> = (a..=b)
                .map(|l| verify::stokes::stokes_level(l, k, 1.0))
                .collect::<Result<_, _>>()?;
            if json {
                println!("{}", serde_json::to_string_pretty(&lv)?);
                return Ok(());
            }
            let h: Vec<f64> = lv.iter().map(|l| l.h).collect();
            let eu: Vec<f64> = lv.iter().map(|l| l.velocity_error).collect();
            let ed: Vec<f64> = lv.iter().map(|l| l.divergence_error).collect();
            let ep: Vec<f64> = lv.iter().map(|l| l.pressure_error).collect();
            let et: Vec<f64> = lv.iter().map(|l| l.tangential_error).collect();
            let en: Vec<f64> = lv.iter().map(|l| l.normal_error).collect();
            let (ou, od, op) = (eoc(&h, &eu), eoc(&h, &ed), eoc(&h, &ep));
            let (ot, on) = (eoc(&h, &et), eoc(&h, &en));
            println!("stationary surface Stokes on the unit sphere, Taylor–Hood P{k}/P{}, Re = 1, manufactured solution c = d = 1", k - 1);
            println!(
                "{:>5} {:>9} {:>8} {:>10} {:>5} {:>10} {:>5} {:>10} {:>5} {:>10} {:>5} {:>10} {:>5} {:>8}",
                "level", "h", "dofs", "|u-uh|", "eoc", "|P(u-uh)|", "eoc", "|(u-uh).n|", "eoc",
                "|divu-g|", "eoc", "|p-ph|", "eoc", "secs"
            );
            for (i, l) in lv.iter().enumerate() {
                let f = |e: &Vec<f64>| {
                    if i == 0 {
                        "-".to_string()
                    } else {
                        format!("{:.2}", e[i - 1])
                    }
                };
                println!(
                    "{:>5} {:>9.5} {:>8} {:>10.3e} {:>5} {:>10.3e} {:>5} {:>10.3e} {:>5} {:>10.3e} {:>5} {:>10.3e} {:>5} {:>8.2}",
                    l.level, l.h, l.dofs, eu[i], f(&ou), et[i], f(&ot), en[i], f(&on), ed[i], f(&od),
                    ep[i], f(&op), l.seconds
                );
            }
        }
    }
    Ok(())
}

fn parse_list(s: &str) -> Result<Vec<f64>> {
    s.split(',')
        .map(|v| {
            v.trim()
                .parse::<f64>()
                .with_context(|| format!("'{v}' in '{s}' is not a number"))
        })
        .collect()
}

fn study_cmd(what: StudyKind) -> Result<()> {
    let interrupt = interrupt_flag()?;
    match what {
        StudyKind::Convergence {
            scenario,
            levels,
            order,
            tau_scaling,
            tau_c,
            t_end,
            scheme,
            out,
        } => {
            let lv = parse_levels(&levels)?;
            let out = out.unwrap_or_else(|| fds_gpu::study::default_out("convergence"));
            let scaling = match tau_scaling {
                Scaling::Cubic => fds_gpu::study::TauScaling::Cubic,
                Scaling::Fixed => fds_gpu::study::TauScaling::Fixed,
            };
            let rows = fds_gpu::study::convergence(
                &scenario,
                lv,
                order,
                scaling,
                tau_c,
                t_end,
                scheme.options(),
                &out,
                interrupt,
            )?;
            print!("{}", std::fs::read_to_string(out.join("convergence.csv"))?);
            println!("({} levels; files in {})", rows.len(), out.display());
        }
        StudyKind::Time(args) => {
            let taus = parse_list(&args.taus)?;
            if taus.len() < 3 {
                bail!("--taus: need at least three values (the last is the reference)");
            }
            let out = args
                .out
                .clone()
                .unwrap_or_else(|| fds_gpu::study::default_out("time"));
            fds_gpu::study::time_convergence(&args.study(&taus), &out, interrupt)?;
            print!(
                "{}{}",
                std::fs::read_to_string(out.join("time_convergence.csv"))?,
                std::fs::read_to_string(out.join("time_successive.csv"))?
            );
        }
        StudyKind::Stability {
            scenario,
            mesh,
            order,
            be,
            re,
            tau_over_h3,
            t_end,
            out,
        } => {
            let out = out.unwrap_or_else(|| fds_gpu::study::default_out("stability"));
            let (bes, res, taus) = (
                parse_list(&be)?,
                parse_list(&re)?,
                parse_list(&tau_over_h3)?,
            );
            fds_gpu::study::stability(
                &scenario, &mesh, order, &bes, &res, &taus, t_end, &out, interrupt,
            )?;
            print!("{}", std::fs::read_to_string(out.join("stability.csv"))?);
            println!("heat map: {}", out.join("stability.png").display());
        }
        StudyKind::KillingTable {
            mesh,
            order,
            tau,
            t_end,
            pairs,
            out,
        } => {
            let pairs: Vec<(f64, f64)> = pairs
                .split(',')
                .map(|p| {
                    let (a, b) = p
                        .split_once(':')
                        .ok_or_else(|| anyhow::anyhow!("pair '{p}': expected Re:Be"))?;
                    Ok((a.trim().parse()?, b.trim().parse()?))
                })
                .collect::<Result<_>>()?;
            let out = out.unwrap_or_else(|| fds_gpu::study::default_out("killing-table"));
            fds_gpu::study::killing_table(&mesh, order, tau, t_end, &pairs, &out, interrupt)?;
            print!(
                "{}",
                std::fs::read_to_string(out.join("killing_table.csv"))?
            );
        }
    }
    Ok(())
}
