//! Error against run time: a ladder of fixed τ and a ladder of tolerances of the adaptive
//! controller, each run measured at T against one fine fixed-τ reference
//! (`work_precision.csv`, `work_precision.png`).

use super::{finished_run, run_state, run_with_state};
use crate::io::plot::{loglog_plot, Series};
use crate::run::{RunError, RunOptions};
use crate::scheme::step::TimeScheme;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// The setting of a work–precision study.
#[derive(Clone, Debug)]
pub struct WorkPrecision<'a> {
    /// Scene.
    pub scenario: &'a str,
    /// Mesh (None: the scene's).
    pub mesh: Option<&'a str>,
    /// End time T.
    pub t_end: f64,
    /// Fixed τ values.
    pub taus: &'a [f64],
    /// Tolerances of the adaptive runs.
    pub tols: &'a [f64],
    /// τ of the reference run.
    pub reference_tau: f64,
    /// Options every run shares (Re, Be, `--mesh-diffusivity`, the adaptive runs' initial
    /// τ as `tau`, …).
    pub base: RunOptions,
    /// Reuse finished runs in the output directory.
    pub reuse: bool,
    /// The time schemes whose ladders run (method names `fixed`, `adaptive` for bdf1 and
    /// `fixed-bdf2`, `adaptive-bdf2` for bdf2); the reference takes the last one.
    pub schemes: &'a [TimeScheme],
}

/// The `method` column of a ladder run.
fn method_name(adaptive: bool, scheme: TimeScheme) -> &'static str {
    match (adaptive, scheme) {
        (false, TimeScheme::Bdf1) => "fixed",
        (true, TimeScheme::Bdf1) => "adaptive",
        (false, TimeScheme::Bdf2) => "fixed-bdf2",
        (true, TimeScheme::Bdf2) => "adaptive-bdf2",
    }
}

/// One row of `work_precision.csv`.
#[derive(Clone, Debug)]
pub struct WorkRow {
    /// `fixed` or `adaptive`, or `reference`.
    pub method: &'static str,
    /// τ (fixed) or tol (adaptive).
    pub param: f64,
    /// Accepted steps.
    pub steps: usize,
    /// Rejected attempts.
    pub rejected: usize,
    /// Wall seconds of the run.
    pub wall_s: f64,
    /// RMS over the nodes of X(T) of their distance to the reference surface S_ref(T).
    pub err_dist: f64,
    /// |E_H(T) − E_H,ref(T)| / |E_H,ref(T)|.
    pub err_e_helfrich: f64,
    /// |E_kin(T) − E_kin,ref(T)| / |E_kin,ref(T)|.
    pub err_e_kinetic: f64,
    /// max ΔA over the run.
    pub max_d_area: f64,
}

/// The CSV header of `work_precision.csv`.
pub const WORK_PRECISION_HEADER: &str =
    "method,param,steps,rejected,wall_s,err_dist,err_e_helfrich,err_e_kinetic,max_d_area";

/// Runs the reference, the fixed ladder and the adaptive ladder of `study` in `out`
/// (subdirectories `reference`, `fixed{i}`, `adaptive{i}`), and writes
/// `work_precision.csv` (the reference's own row first, errors 0; a ladder run the guard
/// stopped is named in a `#` line instead of a row) and `work_precision.png` (relative
/// E_H(T) error and surface distance against wall seconds, one line per method).
pub fn work_precision(
    study: &WorkPrecision,
    out: &Path,
    interrupt: Arc<AtomicBool>,
) -> Result<Vec<WorkRow>, RunError> {
    let t_end = study.t_end;
    let schemes: &[TimeScheme] = if study.schemes.is_empty() {
        &[TimeScheme::Bdf1]
    } else {
        study.schemes
    };
    // Every run of one study must share the BGN form, or they converge to different
    // limits: BDF2 needs the rate form (method §11), so a study with it names D.
    if schemes.contains(&TimeScheme::Bdf2) && study.base.mesh_diffusivity.is_none() {
        return Err(RunError::Config(crate::run::config::ConfigError::Invalid {
            name: "mesh-diffusivity",
            value: String::new(),
            why: "a work-precision study with bdf2 needs --mesh-diffusivity D, so that its \
                  fixed-τ bdf1 runs, which would otherwise use the paper's (K), share the \
                  BGN rate form that bdf2 uses"
                .into(),
        }));
    }
    let reference_scheme = *schemes.last().unwrap_or(&TimeScheme::Bdf1);
    let opts = |tau: Option<f64>, tol: Option<f64>, scheme: TimeScheme| {
        let mut o = RunOptions {
            scenario: Some(study.scenario.into()),
            mesh: study.mesh.map(str::to_string).or(study.base.mesh.clone()),
            t_end: Some(t_end),
            time_scheme: Some(scheme),
            ..study.base.clone()
        };
        if let Some(tau) = tau {
            // Fixed τ: a whole number of steps to T.
            let steps = (t_end / tau).round().max(1.0);
            o.tau = Some(t_end / steps);
            o.steps = Some(steps as usize);
            o.adaptive = Some(false);
        }
        if let Some(tol) = tol {
            o.adaptive = Some(true);
            o.tol = Some(tol);
            o.steps = None;
        }
        o
    };
    let run = |name: String, o: RunOptions| {
        let dir = out.join(name);
        match study
            .reuse
            .then(|| finished_run(&dir, &o, interrupt.clone()))
        {
            Some(Ok(Some(done))) => Ok(done),
            Some(Err(e)) => Err(e),
            _ => run_state(&dir, o, interrupt.clone()),
        }
    };
    let (rs, reference) = run(
        "reference".into(),
        opts(Some(study.reference_tau), None, reference_scheme),
    )?;
    let locator = crate::mesh::distance::SurfaceDistance::new(&reference.surface);
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(f64::MIN_POSITIVE);
    let row = |method: &'static str,
               param: f64,
               s: &crate::run::Summary,
               surface: &crate::mesh::Surface| {
        let n = surface.nodes.len().max(1) as f64;
        WorkRow {
            method,
            param,
            steps: s.steps,
            rejected: s.rejected_steps,
            wall_s: s.wall_seconds,
            err_dist: (surface
                .nodes
                .iter()
                .map(|&x| locator.distance(x).powi(2))
                .sum::<f64>()
                / n)
                .sqrt(),
            err_e_helfrich: rel(s.e_helfrich_final, rs.e_helfrich_final),
            err_e_kinetic: rel(s.e_kinetic_final, rs.e_kinetic_final),
            max_d_area: s.e_area,
        }
    };
    let mut rows = vec![row("reference", rs.tau, &rs, &reference.surface)];
    // A ladder run that does not reach T (the guard stopped it) is a result too: it is
    // named in a comment line of the CSV, and the ladder goes on.
    let mut failed = Vec::new();
    let mut ladder = |method: &'static str, name: String, param: f64, o: RunOptions| {
        let dir = out.join(&name);
        let done = match study
            .reuse
            .then(|| finished_run(&dir, &o, interrupt.clone()))
        {
            Some(Ok(Some(done))) => done,
            Some(Err(e)) => return Err(e),
            _ => run_with_state(&dir, o, interrupt.clone())?,
        };
        let (s, r) = done;
        if s.status == "completed" {
            rows.push(row(method, param, &s, &r.surface));
        } else {
            failed.push(format!("{method} {param:e} ({name}): {}", s.status));
        }
        Ok(())
    };
    for &scheme in schemes {
        // bdf1 keeps the directory names of single-scheme studies (so --reuse finds them).
        let suffix = match scheme {
            TimeScheme::Bdf1 => "",
            TimeScheme::Bdf2 => "-bdf2",
        };
        for (i, &tau) in study.taus.iter().enumerate() {
            let steps = (t_end / tau).round().max(1.0);
            ladder(
                method_name(false, scheme),
                format!("fixed{i}{suffix}"),
                t_end / steps,
                opts(Some(tau), None, scheme),
            )?;
        }
        for (i, &tol) in study.tols.iter().enumerate() {
            ladder(
                method_name(true, scheme),
                format!("adaptive{i}{suffix}"),
                tol,
                opts(None, Some(tol), scheme),
            )?;
        }
    }
    write_work_precision(out, study, &rows, &failed)?;
    Ok(rows)
}

fn write_work_precision(
    out: &Path,
    study: &WorkPrecision,
    rows: &[WorkRow],
    failed: &[String],
) -> Result<(), RunError> {
    let reference_scheme = study.schemes.last().copied().unwrap_or_default().name();
    let mut text = format!(
        "# {} mesh {} T = {}; reference: fixed tau = {} ({reference_scheme}); errors at T against it (err_e_*: relative)\n{WORK_PRECISION_HEADER}\n",
        study.scenario,
        study.mesh.unwrap_or("(scene default)"),
        study.t_end,
        study.reference_tau
    );
    for f in failed {
        text.insert_str(0, &format!("# did not reach T: {}\n", f.replace('\n', " ")));
    }
    for r in rows {
        text.push_str(&format!(
            "{},{:e},{},{},{:.3},{:e},{:e},{:e},{:e}\n",
            r.method,
            r.param,
            r.steps,
            r.rejected,
            r.wall_s,
            r.err_dist,
            r.err_e_helfrich,
            r.err_e_kinetic,
            r.max_d_area
        ));
    }
    crate::io::atomic::write_atomic(&out.join("work_precision.csv"), text.as_bytes())?;
    let pick = |m: &str, f: fn(&WorkRow) -> f64| -> (Vec<f64>, Vec<f64>) {
        rows.iter()
            .filter(|r| r.method == m)
            .map(|r| (r.wall_s, f(r)))
            .unzip()
    };
    // One line per method present and per error: E_H(T) and the surface distance.
    let methods = ["fixed", "adaptive", "fixed-bdf2", "adaptive-bdf2"];
    let mut data = Vec::new();
    for m in methods {
        if rows.iter().any(|r| r.method == m) {
            let (ex, ey) = pick(m, |r| r.err_e_helfrich);
            let (dx, dy) = pick(m, |r| r.err_dist);
            data.push((format!("{m}: rel. error of E_H"), ex, ey));
            data.push((format!("{m}: surface distance"), dx, dy));
        }
    }
    let series: Vec<Series> = data
        .iter()
        .map(|(label, x, y)| Series { label, x, y })
        .collect();
    loglog_plot(
        &out.join("work_precision.png"),
        &format!("work-precision: {}, T = {}", study.scenario, study.t_end),
        "wall seconds",
        "error at T",
        &series,
        &[],
    )?;
    Ok(())
}
