//! Error against run time: a ladder of fixed τ and a ladder of tolerances of the adaptive
//! controller, each run measured at T against one fine reference (a fixed-τ run, an
//! adaptive run at a tight tolerance, or the Richardson extrapolation of the ladder)
//! (`work_precision.csv`, `work_precision.png`).

use super::{reused_or, run_state, run_with_state, time_span};
use crate::io::plot::{loglog_plot, Series};
use crate::run::{RunError, RunOptions};
use crate::scheme::step::{MeshVelocity, TimeScheme};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// Where the errors of a work–precision study are measured from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reference {
    /// One fixed-τ run of the last scheme at this τ (directory `reference`).
    Fixed(f64),
    /// One adaptive run of the last scheme at this tolerance (directory `reference`), with
    /// the ladder's adaptive options. For a start with a transient faster than any fixed τ
    /// that fits (the bunny's bending burst, shorter than 5e−6): the controller resolves it
    /// with small steps and then grows τ, where a fixed τ small enough for the burst would
    /// take that τ to T. It is checked as the fixed reference is, by the ladder's own
    /// tolerances of its scheme converging towards it (where `adaptive_schemes` includes
    /// that scheme).
    Adaptive(f64),
    /// The Richardson extrapolation of the last scheme's two finest fixed-τ runs of the
    /// ladder, τ_f < τ_c with r = τ_c/τ_f and the scheme's order p: every quantity Q (E_H,
    /// E_kin and each P_k node of X(T)) is Q_f + (Q_f − Q_c)/(r^p − 1). Its error is one
    /// order higher than the finer run's, at no run beyond the ladder. The two runs must
    /// share one triangulation (`--remesh off`) so that their nodes correspond.
    Richardson,
}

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
    /// The reference the errors are measured from.
    pub reference: Reference,
    /// Options every run shares (Re, Be, `--mesh-diffusivity`, the adaptive runs' initial
    /// τ as `tau` and their largest as `tau_max`, …).
    pub base: RunOptions,
    /// Reuse finished runs in the output directory.
    pub reuse: bool,
    /// The time schemes whose ladders run (method names `fixed`, `adaptive` for bdf1 and
    /// `fixed-bdf2`, `adaptive-bdf2` for bdf2); the reference takes the last one.
    pub schemes: &'a [TimeScheme],
    /// The schemes of the fixed-τ ladder, where not all of `schemes` (empty: `schemes`):
    /// for a study that sets one scheme's fixed τ against another's controller without
    /// paying for every ladder of both.
    pub fixed_schemes: &'a [TimeScheme],
    /// The schemes of the adaptive ladder, where not all of `schemes` (empty: `schemes`).
    pub adaptive_schemes: &'a [TimeScheme],
}

/// The τ a fixed run takes for a requested `tau`: a whole number of steps over the time
/// `span` from the start (t = 0 or `--start`'s t) to T.
fn fixed_tau(span: f64, tau: f64) -> f64 {
    span / fixed_steps(span, tau)
}

/// The number of steps of that run (at least one).
fn fixed_steps(span: f64, tau: f64) -> f64 {
    (span / tau).round().max(1.0)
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

/// A ladder run that reached T.
struct Done {
    scheme: TimeScheme,
    adaptive: bool,
    param: f64,
    summary: crate::run::Summary,
    surface: crate::mesh::Surface,
}

/// What the errors are measured from: E_H(T), E_kin(T), S_ref(T), its own row and how it
/// was formed (the CSV's first line says it).
struct RefState {
    e_helfrich: f64,
    e_kinetic: f64,
    surface: crate::mesh::Surface,
    row: WorkRow,
    what: String,
}

/// Q_f + (Q_f − Q_c)/(r^p − 1): the Richardson extrapolation of a quantity computed with
/// steps τ_f and τ_c = r τ_f by a scheme of order p (its leading error term cancels).
pub fn richardson(fine: f64, coarse: f64, ratio: f64, order: u32) -> f64 {
    fine + (fine - coarse) / (ratio.powi(order as i32) - 1.0)
}

/// The observed order ln(|Q₃ − Q₂| / |Q₂ − Q₁|) / ln r of three runs at τ₁ < τ₂ < τ₃ with
/// one ratio r: the check that the two finer runs are in the range where the Richardson
/// extrapolation holds (it should be close to the scheme's order).
pub fn observed_order(q1: f64, q2: f64, q3: f64, ratio: f64) -> f64 {
    ((q3 - q2).abs() / (q2 - q1).abs()).ln() / ratio.ln()
}

/// Runs the reference (unless it is extrapolated), the fixed ladder and the adaptive
/// ladder of `study` in `out` (subdirectories `reference`, `fixed{i}`, `adaptive{i}`), and
/// writes `work_precision.csv` (the reference's own row first, errors 0; a ladder run the
/// guard stopped is named in a `#` line instead of a row) and `work_precision.png`
/// (relative E_H(T) error and surface distance against wall seconds, one line per method).
pub fn work_precision(
    study: &WorkPrecision,
    out: &Path,
    interrupt: Arc<AtomicBool>,
) -> Result<Vec<WorkRow>, RunError> {
    let t_end = study.t_end;
    let (t0, span) = time_span(&study.base, t_end)?;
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
    // Checked before any run, so that a bad setting costs no reference run.
    let fixed_schemes = subset_or_all(study.fixed_schemes, schemes, "fixed-schemes")?;
    let adaptive_schemes = subset_or_all(study.adaptive_schemes, schemes, "adaptive-schemes")?;
    // The extrapolation combines two fixed runs node by node; checked before any run.
    if study.reference == Reference::Richardson {
        if !fixed_schemes.contains(&reference_scheme) {
            return Err(RunError::StudyReference(format!(
                "a Richardson reference extrapolates the fixed runs of the reference scheme \
                 ({}, the last of --time-schemes), so --fixed-schemes must include it",
                reference_scheme.name()
            )));
        }
        if study.taus.len() < 2 {
            return Err(RunError::StudyReference(
                "a Richardson reference needs at least two fixed τ (--taus)".into(),
            ));
        }
        if study.base.remesh != Some(false) {
            return Err(RunError::StudyReference(
                "a Richardson reference combines the nodes of two fixed-τ runs, so every run \
                 must keep its triangulation: add --remesh off"
                    .into(),
            ));
        }
    }
    // A reference looser than a ladder run would measure that run against a less accurate
    // one.
    if let Reference::Adaptive(tol) = study.reference {
        if !(tol.is_finite() && tol > 0.0) || study.tols.iter().any(|&t| t < tol) {
            return Err(RunError::StudyReference(format!(
                "the adaptive reference's tolerance {tol:e} must be > 0 and at most every \
                 --tols value"
            )));
        }
    }
    let opts = |tau: Option<f64>, tol: Option<f64>, scheme: TimeScheme| {
        let mut o = RunOptions {
            scenario: Some(study.scenario.into()),
            mesh: study.mesh.map(str::to_string).or(study.base.mesh.clone()),
            t_end: Some(t_end),
            time_scheme: Some(scheme),
            ..study.base.clone()
        };
        // One model for every run of the study: a scene's defaults for adaptive runs (the
        // bunny's implicit mesh velocity and exact volume) would otherwise differ between
        // its adaptive and its fixed-τ runs. The paper's unless the study names them; a
        // continuation keeps its checkpoint's volume treatment.
        o.mesh_velocity = o.mesh_velocity.or(Some(MeshVelocity::Lagged));
        // `--bdf2-surface` and `--bdf2-recenter` are the bdf2 runs'; the bdf1 runs of
        // `--time-schemes bdf1,bdf2` have neither.
        if scheme == TimeScheme::Bdf1 {
            o.bdf2_surface = None;
            o.bdf2_recenter = None;
        }
        if o.start.is_none() {
            o.exact_volume = o.exact_volume.or(Some(false));
        }
        if let Some(tau) = tau {
            o.tau = Some(fixed_tau(span, tau));
            o.steps = Some(fixed_steps(span, tau) as usize);
            o.adaptive = Some(false);
            // The adaptive runs' bound; a fixed run has none, and keeps the configuration
            // (for --reuse) of a study without it.
            o.tau_max = None;
        }
        if let Some(tol) = tol {
            o.adaptive = Some(true);
            o.tol = Some(tol);
            o.steps = None;
        }
        o
    };
    // The adaptive runs share every option but their tolerance: resolving one here refuses
    // a bad setting of theirs (`--tau-max`, …) with the run's own check before any run.
    if let (Some(&tol), Some(&scheme)) = (study.tols.first(), adaptive_schemes.first()) {
        opts(None, Some(tol), scheme)
            .resolve()
            .map_err(RunError::Config)?;
    }
    let run_reference = |o: RunOptions| {
        let dir = out.join("reference");
        reused_or(&dir, o, study.reuse, interrupt.clone(), run_state)
            .map(|(rs, r)| Some((rs, r.surface)))
    };
    let fixed_reference = match study.reference {
        Reference::Fixed(tau) => run_reference(opts(Some(tau), None, reference_scheme))?,
        Reference::Adaptive(tol) => run_reference(opts(None, Some(tol), reference_scheme))?,
        Reference::Richardson => None,
    };
    // A ladder run that does not reach T (the guard stopped it) is a result too: it is
    // named in a comment line of the CSV, and the ladder goes on.
    let mut done = Vec::new();
    let mut failed = Vec::new();
    let mut ladder = |scheme: TimeScheme, adaptive: bool, name: String, param: f64, o| {
        let dir = out.join(&name);
        let (summary, r) = reused_or(&dir, o, study.reuse, interrupt.clone(), run_with_state)?;
        if summary.status == "completed" {
            done.push(Done {
                scheme,
                adaptive,
                param,
                summary,
                surface: r.surface,
            });
        } else {
            let method = method_name(adaptive, scheme);
            failed.push(format!("{method} {param:e} ({name}): {}", summary.status));
        }
        Ok::<(), RunError>(())
    };
    for &scheme in schemes {
        // bdf1 keeps the directory names of single-scheme studies (so --reuse finds them).
        let suffix = match scheme {
            TimeScheme::Bdf1 => "",
            TimeScheme::Bdf2 => "-bdf2",
        };
        if fixed_schemes.contains(&scheme) {
            for (i, &tau) in study.taus.iter().enumerate() {
                ladder(
                    scheme,
                    false,
                    format!("fixed{i}{suffix}"),
                    fixed_tau(span, tau),
                    opts(Some(tau), None, scheme),
                )?;
            }
        }
        if adaptive_schemes.contains(&scheme) {
            for (i, &tol) in study.tols.iter().enumerate() {
                ladder(
                    scheme,
                    true,
                    format!("adaptive{i}{suffix}"),
                    tol,
                    opts(None, Some(tol), scheme),
                )?;
            }
        }
    }
    let reference = match fixed_reference {
        Some((rs, surface)) => {
            // The reference row's param is its τ or its tolerance.
            let (param, what) = match study.reference {
                Reference::Adaptive(tol) => (
                    tol,
                    format!(
                        "adaptive tol = {tol} ({}, {} steps, {} rejected)",
                        reference_scheme.name(),
                        rs.steps,
                        rs.rejected_steps
                    ),
                ),
                _ => (
                    rs.tau,
                    format!("fixed tau = {} ({})", rs.tau, reference_scheme.name()),
                ),
            };
            RefState {
                e_helfrich: rs.e_helfrich_final,
                e_kinetic: rs.e_kinetic_final,
                row: WorkRow {
                    method: "reference",
                    param,
                    steps: rs.steps,
                    rejected: rs.rejected_steps,
                    wall_s: rs.wall_seconds,
                    err_dist: 0.0,
                    err_e_helfrich: 0.0,
                    err_e_kinetic: 0.0,
                    max_d_area: rs.e_area,
                },
                surface,
                what,
            }
        }
        None => extrapolated_reference(&done, study, span, reference_scheme)?,
    };
    let locator = crate::mesh::distance::SurfaceDistance::new(&reference.surface);
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(f64::MIN_POSITIVE);
    let mut rows = vec![reference.row.clone()];
    for d in &done {
        let n = d.surface.nodes.len().max(1) as f64;
        let s = &d.summary;
        rows.push(WorkRow {
            method: method_name(d.adaptive, d.scheme),
            param: d.param,
            steps: s.steps,
            rejected: s.rejected_steps,
            wall_s: s.wall_seconds,
            err_dist: (d
                .surface
                .nodes
                .iter()
                .map(|&x| locator.distance(x).powi(2))
                .sum::<f64>()
                / n)
                .sqrt(),
            err_e_helfrich: rel(s.e_helfrich_final, reference.e_helfrich),
            err_e_kinetic: rel(s.e_kinetic_final, reference.e_kinetic),
            max_d_area: s.e_area,
        });
    }
    write_work_precision(out, study, t0, &reference.what, &rows, &failed)?;
    Ok(rows)
}

/// `some` where it names schemes (each must be one of the study's `all`, or it would
/// silently not run), else `all`.
fn subset_or_all<'s>(
    some: &'s [TimeScheme],
    all: &'s [TimeScheme],
    name: &'static str,
) -> Result<&'s [TimeScheme], RunError> {
    if let Some(s) = some.iter().find(|s| !all.contains(s)) {
        return Err(RunError::Config(crate::run::config::ConfigError::Invalid {
            name,
            value: s.name().into(),
            why: "not one of the study's --time-schemes".into(),
        }));
    }
    Ok(if some.is_empty() { all } else { some })
}

/// The Richardson reference ([`Reference::Richardson`]) from the completed fixed runs of
/// `scheme`: the two finest requested τ must both have reached T on one triangulation.
fn extrapolated_reference(
    done: &[Done],
    study: &WorkPrecision,
    span: f64,
    scheme: TimeScheme,
) -> Result<RefState, RunError> {
    let mut taus: Vec<f64> = study.taus.iter().map(|&tau| fixed_tau(span, tau)).collect();
    taus.sort_by(f64::total_cmp);
    let find = |tau: f64| {
        done.iter()
            .find(|d| d.scheme == scheme && !d.adaptive && d.param == tau)
            .ok_or_else(|| {
                RunError::StudyReference(format!(
                    "the Richardson reference needs the fixed {} run at τ = {tau:e}, which \
                     did not reach T",
                    scheme.name()
                ))
            })
    };
    let (f, c) = (find(taus[0])?, find(taus[1])?);
    if f.surface.flat.triangles != c.surface.flat.triangles
        || f.surface.nodes.len() != c.surface.nodes.len()
    {
        return Err(RunError::StudyReference(format!(
            "the fixed runs at τ = {:e} and {:e} ended on different triangulations; the \
             Richardson reference needs one (--remesh off)",
            f.param, c.param
        )));
    }
    let ratio = c.param / f.param;
    let p = scheme.order();
    let (sf, sc) = (&f.summary, &c.summary);
    let mut surface = f.surface.clone();
    for (x, (&xf, &xc)) in surface
        .nodes
        .iter_mut()
        .zip(f.surface.nodes.iter().zip(&c.surface.nodes))
    {
        for a in 0..3 {
            x[a] = richardson(xf[a], xc[a], ratio, p);
        }
    }
    let e_helfrich = richardson(sf.e_helfrich_final, sc.e_helfrich_final, ratio, p);
    let e_kinetic = richardson(sf.e_kinetic_final, sc.e_kinetic_final, ratio, p);
    let mut what = format!(
        "Richardson extrapolation (order {p}) of fixed tau = {:e} and {:e} ({}); its \
         steps and wall_s are the two runs' sums, max_d_area the larger of theirs",
        f.param,
        c.param,
        scheme.name()
    );
    // With a third run at the same ratio the extrapolation can be checked: the observed
    // order of E_H and E_kin should be close to p.
    if taus.len() >= 3 {
        if let Ok(t) = find(taus[2]) {
            if ((t.param / c.param) / ratio - 1.0).abs() < 1e-9 {
                let st = &t.summary;
                what.push_str(&format!(
                    "; observed order from tau = {:e}, {:e}, {:e}: E_H {:.3}, E_kin {:.3}",
                    f.param,
                    c.param,
                    t.param,
                    observed_order(
                        sf.e_helfrich_final,
                        sc.e_helfrich_final,
                        st.e_helfrich_final,
                        ratio
                    ),
                    observed_order(
                        sf.e_kinetic_final,
                        sc.e_kinetic_final,
                        st.e_kinetic_final,
                        ratio
                    ),
                ));
            }
        }
    }
    Ok(RefState {
        e_helfrich,
        e_kinetic,
        surface,
        row: WorkRow {
            method: "reference",
            param: f.param,
            steps: sf.steps + sc.steps,
            rejected: sf.rejected_steps + sc.rejected_steps,
            wall_s: sf.wall_seconds + sc.wall_seconds,
            err_dist: 0.0,
            err_e_helfrich: 0.0,
            err_e_kinetic: 0.0,
            max_d_area: sf.e_area.max(sc.e_area),
        },
        what,
    })
}

fn write_work_precision(
    out: &Path,
    study: &WorkPrecision,
    t0: f64,
    reference: &str,
    rows: &[WorkRow],
    failed: &[String],
) -> Result<(), RunError> {
    let start = match &study.base.start {
        Some(p) => format!(" from the state of {} at t = {t0}", p.display()),
        None => String::new(),
    };
    let mut text = format!(
        "# {} mesh {} T = {}{start}; reference: {reference}; errors at T against it (err_e_*: relative)\n{WORK_PRECISION_HEADER}\n",
        study.scenario,
        study.mesh.unwrap_or("(scene default)"),
        study.t_end,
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
