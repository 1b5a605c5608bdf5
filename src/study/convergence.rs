//! Refinement in space: runs over icosphere levels with τ = c h³ (or τ fixed), the errors
//! e = max_t ‖div_P u‖ (with and without the first step), e_A and e_V with their EOCs,
//! against h and against run time (convergence.csv, error_vs_h.png, error_vs_time.png).

use super::run_one;
use crate::io::plot::{loglog_plot, Series};
use crate::measure::eoc;
use crate::run::{RunError, RunOptions};
use std::path::Path;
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
