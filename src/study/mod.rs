//! Studies: refinement sequences (error against h and against run time), time-step
//! convergence, the paper's Table 1 layout for the Killing scene.

use crate::fe::geometry::Vec3;
use crate::io::plot::{loglog_plot, Series};
use crate::run::{Run, RunError, RunOptions, Summary};
use crate::verify::geometry::eoc;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// How τ follows h in a refinement study.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TauScaling {
    /// τ = c h³ (the paper's choice for k = 3).
    Cubic,
    /// τ fixed.
    Fixed,
}

/// One row of convergence.csv.
#[derive(Clone, Debug, serde::Serialize)]
pub struct StudyRow {
    /// Mesh argument.
    pub mesh: String,
    /// h.
    pub h: f64,
    /// τ.
    pub tau: f64,
    /// Unknowns.
    pub dofs: usize,
    /// e = max_t ‖div_P u‖.
    pub e: f64,
    /// e without the first step.
    pub e_no_first: f64,
    /// e_A.
    pub e_area: f64,
    /// e_V.
    pub e_volume: f64,
    /// E_H at T.
    pub e_helfrich: f64,
    /// Wall seconds.
    pub wall: f64,
    /// Status of the run.
    pub status: String,
}

/// Runs one configuration quietly (no VTU) in `dir`; returns its summary, whatever its
/// status, and the run (its final surface and state).
fn run_with_state(
    dir: &Path,
    opts: RunOptions,
    interrupt: Arc<AtomicBool>,
) -> Result<(Summary, Run), RunError> {
    let cfg = quiet_in(dir, opts).resolve()?;
    let mut r = Run::new(cfg, interrupt)?;
    let s = r.execute(&mut |_| {})?;
    Ok((s, r))
}

/// `opts` as a study runs them: in `dir`, quiet, without VTU frames.
fn quiet_in(dir: &Path, mut opts: RunOptions) -> RunOptions {
    opts.out = Some(dir.to_path_buf());
    opts.quiet = Some(true);
    opts.vtu = Some(false);
    opts
}

/// As [`run_with_state`], the summary only.
fn run_any(dir: &Path, opts: RunOptions, interrupt: Arc<AtomicBool>) -> Result<Summary, RunError> {
    run_with_state(dir, opts, interrupt).map(|(s, _)| s)
}

/// As [`run_with_state`], but a run that did not complete is an error of the study.
fn run_state(
    dir: &Path,
    opts: RunOptions,
    interrupt: Arc<AtomicBool>,
) -> Result<(Summary, Run), RunError> {
    let (s, r) = run_with_state(dir, opts, interrupt)?;
    if s.status != "completed" {
        return Err(RunError::StudyRun {
            dir: dir.display().to_string(),
            status: s.status,
        });
    }
    Ok((s, r))
}

/// As [`run_state`], the summary only.
fn run_one(dir: &Path, opts: RunOptions, interrupt: Arc<AtomicBool>) -> Result<Summary, RunError> {
    run_state(dir, opts, interrupt).map(|(s, _)| s)
}

/// A completed run in `dir` with exactly the configuration `opts` resolves to (as
/// [`run_with_state`] sets it), resumed from its final checkpoint without a step; `None`
/// when there is none, it is of another configuration, or it did not finish.
fn finished_run(
    dir: &Path,
    opts: &RunOptions,
    interrupt: Arc<AtomicBool>,
) -> Result<Option<(Summary, Run)>, RunError> {
    let path = dir.join(crate::run::checkpoint::FILE);
    if !path.exists() {
        return Ok(None);
    }
    let mut cfg = quiet_in(dir, opts.clone()).resolve()?;
    let ck = crate::run::checkpoint::read(&path)?;
    // Where and how often the run wrote its output does not change its result (a study
    // directory may be moved, a plain `fds-gpu run` may be adopted).
    let c = &ck.config;
    cfg.out.clone_from(&c.out);
    (cfg.output_every, cfg.checkpoint_every) = (c.output_every, c.checkpoint_every);
    (cfg.quiet, cfg.vtu) = (c.quiet, c.vtu);
    if ck.config != cfg || ck.state.step != cfg.steps {
        return Ok(None);
    }
    let mut r = Run::resume(dir, None, interrupt)?;
    let mut s = r.execute(&mut |_| {})?;
    // The run's own time, not the few seconds of reopening it.
    s.wall_seconds = ck.wall_seconds;
    Ok((s.status == "completed").then_some((s, r)))
}

/// The built-in mesh of `scenario` at icosphere level `l`.
fn level_mesh(scenario: &str, l: usize) -> String {
    match scenario {
        "perturbed-sphere" => format!("perturbed-sphere:{l}"),
        _ => format!("sphere:{l}"),
    }
}

/// Refinement study over icosphere levels; writes convergence.csv and two plots into `out`.
/// `base` holds the options every level shares beyond mesh, order and τ (e.g. `--relax`,
/// `--redistribute`, `--mesh-diffusivity`).
pub fn convergence(
    scenario: &str,
    levels: (usize, usize),
    order: usize,
    scaling: TauScaling,
    tau_c: f64,
    t_end: f64,
    base: RunOptions,
    out: &Path,
    interrupt: Arc<AtomicBool>,
) -> Result<Vec<StudyRow>, RunError> {
    std::fs::create_dir_all(out).map_err(|e| RunError::OutDir {
        path: out.display().to_string(),
        msg: e.to_string(),
    })?;
    let mut rows = Vec::new();
    for l in levels.0..=levels.1 {
        let mesh = level_mesh(scenario, l);
        let (surface, _) = crate::mesh::load_surface(&mesh, order)?;
        let h = surface.mesh_size();
        let tau = match scaling {
            TauScaling::Cubic => tau_c * h * h * h,
            TauScaling::Fixed => tau_c,
        };
        let steps = (t_end / tau).round().max(1.0) as usize;
        let s = run_one(
            &out.join(format!("level{l}")),
            RunOptions {
                scenario: Some(scenario.into()),
                mesh: Some(mesh.clone()),
                order: Some(order),
                tau: Some(t_end / steps as f64),
                steps: Some(steps),
                ..base.clone()
            },
            interrupt.clone(),
        )?;
        rows.push(StudyRow {
            mesh,
            h,
            tau: s.tau,
            dofs: s.dofs,
            e: s.e_div,
            e_no_first: s.e_div_without_first_step,
            e_area: s.e_area,
            e_volume: s.e_volume,
            e_helfrich: s.e_helfrich_final,
            wall: s.wall_seconds,
            status: s.status,
        });
    }
    write_convergence(out, &rows)?;
    Ok(rows)
}

/// Writes convergence.csv (with EOCs) and the plots error-vs-h and error-vs-run-time.
pub fn write_convergence(out: &Path, rows: &[StudyRow]) -> Result<(), RunError> {
    let h: Vec<f64> = rows.iter().map(|r| r.h).collect();
    let col = |f: fn(&StudyRow) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let (e, e1, ea, ev) = (
        col(|r| r.e),
        col(|r| r.e_no_first),
        col(|r| r.e_area),
        col(|r| r.e_volume),
    );
    let (oe, oe1, oa, ov) = (eoc(&h, &e), eoc(&h, &e1), eoc(&h, &ea), eoc(&h, &ev));
    let mut text = String::from("mesh,h,tau,dofs,e,eoc_e,e_no_first,eoc_e_no_first,e_area,eoc_e_area,e_volume,eoc_e_volume,e_helfrich,wall_s,status\n");
    for (i, r) in rows.iter().enumerate() {
        let o = |v: &Vec<f64>| {
            if i == 0 {
                String::new()
            } else {
                format!("{}", v[i - 1])
            }
        };
        text.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},\"{}\"\n",
            r.mesh,
            r.h,
            r.tau,
            r.dofs,
            r.e,
            o(&oe),
            r.e_no_first,
            o(&oe1),
            r.e_area,
            o(&oa),
            r.e_volume,
            o(&ov),
            r.e_helfrich,
            r.wall,
            r.status
        ));
    }
    crate::io::atomic::write_atomic(&out.join("convergence.csv"), text.as_bytes())?;
    let wall = col(|r| r.wall);
    let series = |x: &[f64]| -> Vec<(String, Vec<f64>, Vec<f64>)> {
        vec![
            ("e = max ‖div u‖".into(), x.to_vec(), e.clone()),
            ("e without step 1".into(), x.to_vec(), e1.clone()),
            ("e_A".into(), x.to_vec(), ea.clone()),
            ("e_V".into(), x.to_vec(), ev.clone()),
        ]
    };
    for (name, xs, xl, slopes) in [
        ("error_vs_h.png", &h, "h", vec![(2.0, "h²"), (3.0, "h³")]),
        ("error_vs_time.png", &wall, "wall seconds", vec![]),
    ] {
        let s = series(xs);
        let ser: Vec<Series> = s
            .iter()
            .map(|(l, x, y)| Series { label: l, x, y })
            .collect();
        loglog_plot(&out.join(name), "convergence", xl, "error", &ser, &slopes)?;
    }
    Ok(())
}

/// The setting of a τ study: one scene on one mesh, the τ values (the last is the
/// reference), the end time, initial BGN sweeps, and whether finished runs in the output
/// directory are reused.
#[derive(Clone, Debug)]
pub struct TimeStudy<'a> {
    /// Scene.
    pub scenario: &'a str,
    /// Mesh.
    pub mesh: &'a str,
    /// k.
    pub order: usize,
    /// τ values, finest last.
    pub taus: &'a [f64],
    /// End time T.
    pub t_end: f64,
    /// The options every run shares beyond mesh, order and τ (as for [`convergence`]:
    /// `--redistribute`, `--relax`, `--mesh-diffusivity`, Re, Be, …).
    pub base: RunOptions,
    /// Reuse a run whose directory holds a completed checkpoint of the same configuration.
    pub reuse: bool,
}

impl<'a> TimeStudy<'a> {
    /// A study of `scenario` on `mesh` with order k, τ values `taus` (finest last) and end
    /// time `t_end`; everything else as the scene has it (no sweeps, no relaxation, the
    /// paper's (K), the scene's Re and Be, no reuse).
    pub fn new(
        scenario: &'a str,
        mesh: &'a str,
        order: usize,
        taus: &'a [f64],
        t_end: f64,
    ) -> Self {
        Self {
            scenario,
            mesh,
            order,
            taus,
            t_end,
            base: RunOptions::default(),
            reuse: false,
        }
    }
}

/// Time-step study at a fixed mesh against the finest τ: RMS nodal errors of X(T) and u(T)
/// (one mesh, so nodes correspond), the errors of E_H(T), E_kin(T), the shape error
/// (the normal part of X(T) − X_ref(T)) and the distance of the nodes X(T) to the
/// reference's surface S_ref(T), with EOCs and wall times; writes time_convergence.csv,
/// and the differences between neighbouring τ (E_H, E_kin, surface distance) to
/// time_successive.csv.
/// The BGN equation (K) moves unredistributed nodes tangentially to its equilibrium in the
/// first step whatever τ is (SPEC §9); `redistribute` > 0 starts from a BGN-redistributed
/// mesh instead.
pub fn time_convergence(
    study: &TimeStudy,
    out: &Path,
    interrupt: Arc<AtomicBool>,
) -> Result<Vec<TimeRow>, RunError> {
    struct Final {
        tau: f64,
        re: f64,
        be: f64,
        e_h: f64,
        e_kin: f64,
        surface: crate::mesh::Surface,
        u: Vec<Vec3>,
        wall: f64,
    }
    let (t_end, taus) = (study.t_end, study.taus);
    let element = crate::fe::geometry::ReferenceElement::new(study.order);
    let mut finals = Vec::new();
    // Nodal normals of the reference's final surface (the last run), for the shape error.
    let mut ref_normals = Vec::new();
    for (i, &tau) in taus.iter().enumerate() {
        let steps = (t_end / tau).round().max(1.0) as usize;
        let dir = out.join(format!("tau{i}"));
        let opts = RunOptions {
            scenario: Some(study.scenario.into()),
            mesh: Some(study.mesh.into()),
            order: Some(study.order),
            tau: Some(t_end / steps as f64),
            steps: Some(steps),
            ..study.base.clone()
        };
        let (s, run) = match study
            .reuse
            .then(|| finished_run(&dir, &opts, interrupt.clone()))
        {
            Some(Ok(Some(done))) => done,
            Some(Err(e)) => return Err(e),
            _ => run_state(&dir, opts, interrupt.clone())?,
        };
        if i + 1 == taus.len() {
            ref_normals = crate::run::output::nodal_normals(&run.surface, &element);
        }
        finals.push(Final {
            tau: s.tau,
            re: s.re,
            be: s.be,
            e_h: s.e_helfrich_final,
            e_kin: s.e_kinetic_final,
            surface: run.surface,
            u: run.state.u,
            wall: s.wall_seconds,
        });
    }
    let Some(r) = finals.last() else {
        return Ok(Vec::new());
    };
    // Same mesh, same connectivity: the nodal values of X and u at T are the states of one
    // differential-algebraic system, so their difference measures the time error alone.
    let root_mean = |sq: Vec<f64>| (sq.iter().sum::<f64>() / sq.len().max(1) as f64).sqrt();
    // Every final surface prepared once for closest-point queries (the reference's serves
    // every row, each other one its coarser neighbour).
    let locators: Vec<_> = finals
        .iter()
        .map(|f| crate::mesh::distance::SurfaceDistance::new(&f.surface))
        .collect();
    // RMS over the nodes of a of their distance to the surface of finals[b].
    let distance = |a: &crate::mesh::Surface, b: usize| {
        root_mean(
            a.nodes
                .iter()
                .map(|&x| locators[b].distance(x).powi(2))
                .collect(),
        )
    };
    let rms = |a: &[Vec3], b: &[Vec3]| {
        root_mean(
            a.iter()
                .zip(b)
                .map(|(x, y)| (0..3).map(|c| (x[c] - y[c]).powi(2)).sum())
                .collect(),
        )
    };
    // BGN moves the nodes tangentially by amounts that depend on the step count (README),
    // and tangential node positions carry no physics; the normal part of the nodal
    // difference, (X − X_ref)·ν_ref, measures the shape (a tangential offset δ enters it
    // only at O(|δ|² κ)).
    let shape = |a: &[Vec3]| {
        root_mean(
            a.iter()
                .zip(&r.surface.nodes)
                .zip(&ref_normals)
                .map(|((x, y), n)| (0..3).map(|c| (x[c] - y[c]) * n[c]).sum::<f64>().powi(2))
                .collect(),
        )
    };
    let last = finals.len() - 1;
    let mut rows: Vec<TimeRow> = finals
        .windows(2)
        .enumerate()
        .map(|(j, w)| {
            let f = &w[0];
            TimeRow {
                tau: f.tau,
                err_x: rms(&f.surface.nodes, &r.surface.nodes),
                err_u: rms(&f.u, &r.u),
                err_e_helfrich: (f.e_h - r.e_h).abs(),
                err_e_kinetic: (f.e_kin - r.e_kin).abs(),
                err_shape: shape(&f.surface.nodes),
                err_dist: distance(&f.surface, last),
                eoc: [f64::NAN; 6],
                next_tau: w[1].tau,
                diff: [
                    (f.e_h - w[1].e_h).abs(),
                    (f.e_kin - w[1].e_kin).abs(),
                    distance(&f.surface, j + 1),
                ],
                eoc_diff: [f64::NAN; 3],
                q_s: f.surface.edge_stats().1,
                wall_seconds: f.wall,
            }
        })
        .collect();
    for i in 1..rows.len() {
        let lr = (rows[i - 1].tau / rows[i].tau).ln();
        // q(τ) = q₀ + Cτ gives differences proportional to τ_j − τ_{j+1}; the EOC of the
        // differences is measured against that, so unequal τ ratios read 1 for first order.
        let ld = ((rows[i - 1].tau - rows[i - 1].next_tau) / (rows[i].tau - rows[i].next_tau)).ln();
        let (a, b) = (rows[i - 1].errors(), rows[i].errors());
        for c in 0..a.len() {
            rows[i].eoc[c] = (a[c] / b[c]).ln() / lr;
        }
        for c in 0..3 {
            rows[i].eoc_diff[c] = (rows[i - 1].diff[c] / rows[i].diff[c]).ln() / ld;
        }
    }
    // The study's setting heads both tables.
    let setting = format!(
        "{}, mesh {}, k = {}, T = {t_end}",
        study.scenario, study.mesh, study.order
    );
    let mut text = format!(
        "# {setting}, redistribute {} (free: {}), relax {}, BGN {}, Re {}, Be {}; reference tau = {}; err_x, err_u: RMS over the nodes of X(T), u(T) against the reference; err_shape: RMS of (X(T) - X_ref(T))·nu_ref; err_dist: RMS of the distance of X(T) to the reference surface S_ref(T)\n\
         tau,err_x,eoc_x,err_u,eoc_u,err_e_helfrich,eoc_e_helfrich,err_e_kinetic,eoc_e_kinetic,err_shape,eoc_shape,err_dist,eoc_dist,wall_s\n",
        study.base.redistribute.unwrap_or(0),
        study.base.redistribute_free.unwrap_or(false),
        study.base.relax.unwrap_or(0),
        study
            .base
            .mesh_diffusivity
            .map_or("as (K) (equilibrium each step)".to_string(), |d| format!("rate form, D = {d}")),
        r.re,
        r.be,
        r.tau
    );
    for w in &rows {
        text.push_str(&w.tau.to_string());
        for (e, o) in w.errors().iter().zip(&w.eoc) {
            text.push_str(&format!(",{e:e},{o:.3}"));
        }
        text.push_str(&format!(",{:.2}\n", w.wall_seconds));
    }
    crate::io::atomic::write_atomic(&out.join("time_convergence.csv"), text.as_bytes())?;
    let mut text = format!(
        "# {setting}: differences between neighbouring tau (no reference); dist: RMS of the distance of X_tau(T) to S_next(T)\n\
         tau,next_tau,diff_e_helfrich,eoc,diff_e_kinetic,eoc,diff_dist,eoc,q_s\n"
    );
    for w in &rows {
        text.push_str(&format!("{},{}", w.tau, w.next_tau));
        for (d, o) in w.diff.iter().zip(&w.eoc_diff) {
            text.push_str(&format!(",{d:e},{o:.3}"));
        }
        text.push_str(&format!(",{:.4}\n", w.q_s));
    }
    crate::io::atomic::write_atomic(&out.join("time_successive.csv"), text.as_bytes())?;
    Ok(rows)
}

/// One row of the τ study: errors at T against the finest τ, their EOCs against the row
/// before, and the run's wall time.
#[derive(Clone, Copy, Debug)]
pub struct TimeRow {
    /// τ.
    pub tau: f64,
    /// RMS nodal error of X(T).
    pub err_x: f64,
    /// RMS nodal error of u(T).
    pub err_u: f64,
    /// |E_H(T) − E_H,ref(T)|.
    pub err_e_helfrich: f64,
    /// |E_kin(T) − E_kin,ref(T)|.
    pub err_e_kinetic: f64,
    /// RMS over the nodes of (X(T) − X_ref(T))·ν_ref: the shape error without the
    /// tangential node positions.
    pub err_shape: f64,
    /// RMS over the nodes of the distance of X(T) to the reference's discrete surface: the
    /// shape error free of the node positions on either surface.
    pub err_dist: f64,
    /// EOCs of the six errors, in the order of `errors` (NaN in the first row).
    pub eoc: [f64; 6],
    /// τ of the next finer run.
    pub next_tau: f64,
    /// Differences to the next finer run, no reference needed: |ΔE_H(T)|, |ΔE_kin(T)|, and
    /// the RMS distance of this run's nodes X(T) to the next run's surface.
    pub diff: [f64; 3],
    /// EOCs of `diff` against τ − τ_next (NaN in the first row).
    pub eoc_diff: [f64; 3],
    /// Mesh quality q_S of this run's surface at T: where it depends on τ, the tangential
    /// node motion is a function of the step count.
    pub q_s: f64,
    /// Wall seconds of the run.
    pub wall_seconds: f64,
}

impl TimeRow {
    /// The errors in the order of `eoc`: X, u, E_H, E_kin, shape, distance.
    pub fn errors(&self) -> [f64; 6] {
        [
            self.err_x,
            self.err_u,
            self.err_e_helfrich,
            self.err_e_kinetic,
            self.err_shape,
            self.err_dist,
        ]
    }
}

/// One row of the Killing table.
#[derive(Clone, Debug, serde::Serialize)]
pub struct KillingRow {
    /// Re.
    pub re: f64,
    /// Be.
    pub be: f64,
    /// Run summary (ω, residuals).
    pub summary: Summary,
}

/// The paper's Table 1 layout: ω and r₀…r₃ for (Re, Be) pairs on one mesh and k.
pub fn killing_table(
    mesh: &str,
    order: usize,
    tau: f64,
    t_end: f64,
    pairs: &[(f64, f64)],
    out: &Path,
    interrupt: Arc<AtomicBool>,
) -> Result<Vec<KillingRow>, RunError> {
    let mut rows = Vec::new();
    let mut text = String::from("re,be,omega,r0,r1,r2,r3,status\n");
    for (i, &(re, be)) in pairs.iter().enumerate() {
        let s = run_one(
            &out.join(format!("run{i}")),
            RunOptions {
                scenario: Some("killing".into()),
                mesh: Some(mesh.into()),
                order: Some(order),
                tau: Some(tau),
                t_end: Some(t_end),
                re: Some(re),
                be: Some(be),
                ..Default::default()
            },
            interrupt.clone(),
        )?;
        let k = s.killing_residuals.unwrap_or_default();
        text.push_str(&format!(
            "{re},{be},{},{},{},{},{},\"{}\"\n",
            s.omega_final, k.r0, k.r1, k.r2, k.r3, s.status
        ));
        rows.push(KillingRow { re, be, summary: s });
    }
    crate::io::atomic::write_atomic(&out.join("killing_table.csv"), text.as_bytes())?;
    Ok(rows)
}

/// Default output directory of a study.
pub fn default_out(name: &str) -> PathBuf {
    let ts = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    PathBuf::from(format!("runs/study-{name}-{ts}"))
}

/// One cell of the stability map.
#[derive(Clone, Debug, serde::Serialize)]
pub struct StabilityCell {
    /// Be.
    pub be: f64,
    /// Re.
    pub re: f64,
    /// Largest τ/h³ of the grid that completed the horizon without tripping the guard.
    pub max_tau_over_h3: Option<f64>,
    /// The matching τ.
    pub max_tau: Option<f64>,
    /// Status of each τ tried, in order.
    pub statuses: Vec<String>,
}

/// Maps, per (Be, Re), the largest τ (from a grid in units of h³) that completes the
/// horizon `t_end` without tripping the stability guard; writes stability.csv and
/// stability.png into `out`.
pub fn stability(
    scenario: &str,
    mesh: &str,
    order: usize,
    bes: &[f64],
    res: &[f64],
    tau_over_h3: &[f64],
    t_end: f64,
    out: &Path,
    interrupt: Arc<AtomicBool>,
) -> Result<Vec<StabilityCell>, RunError> {
    let (surface, _) = crate::mesh::load_surface(mesh, order)?;
    let h = surface.mesh_size();
    let mut cells = Vec::new();
    for &re in res {
        for &be in bes {
            let mut best = None;
            let mut statuses = Vec::new();
            for (i, &c) in tau_over_h3.iter().enumerate() {
                let tau = c * h * h * h;
                let steps = (t_end / tau).ceil().max(1.0) as usize;
                let dir = out.join(format!("re{re}-be{be}-{i}"));
                let opts = RunOptions {
                    scenario: Some(scenario.into()),
                    mesh: Some(mesh.into()),
                    order: Some(order),
                    tau: Some(tau),
                    steps: Some(steps),
                    re: Some(re),
                    be: Some(be),
                    checkpoint_every: Some(steps),
                    ..Default::default()
                };
                let s = run_any(&dir, opts, interrupt.clone())?;
                if s.status == "completed" {
                    best = Some(c);
                }
                statuses.push(s.status);
            }
            cells.push(StabilityCell {
                be,
                re,
                max_tau_over_h3: best,
                max_tau: best.map(|c| c * h * h * h),
                statuses,
            });
        }
    }
    let mut text = format!(
        "# mesh {mesh}, k = {order}, h = {h}, horizon T = {t_end}\nre,be,max_tau_over_h3,max_tau\n"
    );
    for c in &cells {
        let f = |v: Option<f64>| v.map_or("none".to_string(), |x| x.to_string());
        text.push_str(&format!(
            "{},{},{},{}\n",
            c.re,
            c.be,
            f(c.max_tau_over_h3),
            f(c.max_tau)
        ));
    }
    crate::io::atomic::write_atomic(&out.join("stability.csv"), text.as_bytes())?;
    let values: Vec<Option<f64>> = cells.iter().map(|c| c.max_tau_over_h3).collect();
    crate::io::plot::heatmap(
        &out.join("stability.png"),
        &format!("largest stable τ/h³ ({scenario}, {mesh}, k = {order}, T = {t_end})"),
        "Be",
        "Re",
        bes,
        res,
        &values,
        true,
    )?;
    Ok(cells)
}
