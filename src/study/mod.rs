//! Studies: refinement sequences (error against h and against run time), time-step
//! convergence, the paper's Table 1 layout for the Killing scene.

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

/// Runs one configuration quietly (no VTU) in `dir` and returns its summary, whatever
/// its status.
fn run_any(
    dir: &Path,
    mut opts: RunOptions,
    interrupt: Arc<AtomicBool>,
) -> Result<Summary, RunError> {
    opts.out = Some(dir.to_path_buf());
    opts.quiet = Some(true);
    opts.vtu = Some(false);
    let cfg = opts.resolve()?;
    let mut r = Run::new(cfg, interrupt)?;
    r.execute(&mut |_| {})
}

/// As [`run_any`], but a run that did not complete is an error of the study.
fn run_one(dir: &Path, opts: RunOptions, interrupt: Arc<AtomicBool>) -> Result<Summary, RunError> {
    let s = run_any(dir, opts, interrupt)?;
    if s.status != "completed" {
        return Err(RunError::StudyRun {
            dir: dir.display().to_string(),
            status: s.status,
        });
    }
    Ok(s)
}

/// The built-in mesh of `scenario` at icosphere level `l`.
fn level_mesh(scenario: &str, l: usize) -> String {
    match scenario {
        "perturbed-sphere" => format!("perturbed-sphere:{l}"),
        _ => format!("sphere:{l}"),
    }
}

/// Refinement study over icosphere levels; writes convergence.csv and two plots into `out`.
pub fn convergence(
    scenario: &str,
    levels: (usize, usize),
    order: usize,
    scaling: TauScaling,
    tau_c: f64,
    t_end: f64,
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
                ..Default::default()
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

/// Time-step study at a fixed mesh against the finest τ. Node positions are not compared:
/// the BGN equation (K) moves nodes tangentially towards its equilibrium in one step
/// whatever τ is, so X(T) carries a τ-dependent reparametrization. Compared instead are
/// parametrization-free quantities at T: E_H(T) and E_kin(T).
/// Returns rows (τ, |ΔE_H(T)|, EOC, |ΔE_kin(T)|, EOC).
pub fn time_convergence(
    scenario: &str,
    mesh: &str,
    order: usize,
    taus: &[f64],
    t_end: f64,
    out: &Path,
    interrupt: Arc<AtomicBool>,
) -> Result<Vec<[f64; 5]>, RunError> {
    let mut finals = Vec::new();
    for (i, &tau) in taus.iter().enumerate() {
        let steps = (t_end / tau).round() as usize;
        let s = run_one(
            &out.join(format!("tau{i}")),
            RunOptions {
                scenario: Some(scenario.into()),
                mesh: Some(mesh.into()),
                order: Some(order),
                tau: Some(t_end / steps as f64),
                steps: Some(steps),
                ..Default::default()
            },
            interrupt.clone(),
        )?;
        finals.push((s.tau, s.e_helfrich_final, s.e_kinetic_final));
    }
    let Some(&(_, h_ref, k_ref)) = finals.last() else {
        return Ok(Vec::new());
    };
    let mut rows: Vec<[f64; 5]> = finals[..finals.len() - 1]
        .iter()
        .map(|&(tau, h, k)| {
            [
                tau,
                (h - h_ref).abs(),
                f64::NAN,
                (k - k_ref).abs(),
                f64::NAN,
            ]
        })
        .collect();
    for i in 1..rows.len() {
        let r = (rows[i - 1][0] / rows[i][0]).ln();
        rows[i][2] = (rows[i - 1][1] / rows[i][1]).ln() / r;
        rows[i][4] = (rows[i - 1][3] / rows[i][3]).ln() / r;
    }
    let mut text = format!(
        "# reference tau = {}\ntau,err_e_helfrich,eoc,err_e_kinetic,eoc\n",
        finals[finals.len() - 1].0
    );
    for r in &rows {
        text.push_str(&format!("{},{},{},{},{}\n", r[0], r[1], r[2], r[3], r[4]));
    }
    crate::io::atomic::write_atomic(&out.join("time_convergence.csv"), text.as_bytes())?;
    Ok(rows)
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
