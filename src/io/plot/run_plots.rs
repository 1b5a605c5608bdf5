//! The standard plots of a run directory, drawn from its diagnostics.csv over t: energies
//! (E_H, E_kin, total), area and volume conservation, mesh quality, and the rotation ω of
//! the Killing field with the distance to a sphere.

use std::path::{Path, PathBuf};

use super::{line_plot, read_csv, Series};
use crate::io::atomic::IoError;

/// One standard plot of a run directory.
struct RunPlot {
    file: &'static str,
    title: &'static str,
    y_label: &'static str,
    columns: &'static [&'static str],
    log_y: bool,
}

/// The standard plots written by [`plot_run_dir`].
const RUN_PLOTS: [RunPlot; 4] = [
    RunPlot {
        file: "energies.png",
        title: "Energies",
        y_label: "energy",
        columns: &["e_helfrich", "e_kinetic", "e_total"],
        log_y: false,
    },
    RunPlot {
        file: "conservation.png",
        title: "Area and volume conservation",
        y_label: "relative deviation",
        columns: &["d_area", "d_volume"],
        log_y: true,
    },
    RunPlot {
        file: "mesh_quality.png",
        title: "Mesh quality",
        y_label: "quality",
        columns: &["q_s", "q_t_max"],
        log_y: false,
    },
    RunPlot {
        file: "killing.png",
        title: "Rotation (Killing field) and distance to a sphere",
        y_label: "value",
        columns: &["omega", "d_sphere"],
        log_y: false,
    },
];

/// Reads `dir/diagnostics.csv` (header with column names such as
/// `step,t,area,volume,d_area,d_volume,e_helfrich,e_kinetic,e_total,div_error,q_s,
/// q_t_max,lambda,phi,omega,l_z,aspect_ratio,d_sphere,wall_s`, then numeric rows) and
/// writes the standard plots into `dir`, each 1024×768 over `t` (over `step` if there
/// is no `t` column):
///
/// * `energies.png`: `e_helfrich`, `e_kinetic`, `e_total`;
/// * `conservation.png`: `d_area`, `d_volume`, log y (non-positive values skipped);
/// * `mesh_quality.png`: `q_s`, `q_t_max`;
/// * `killing.png`: `omega`, `d_sphere`.
///
/// Columns missing from the file are left out; a plot none of whose columns exist is
/// not written. Non-finite values are skipped. Returns the paths written.
///
/// Errors: [`IoError::Io`] if the CSV cannot be read or a plot not written,
/// [`IoError::Parse`] if it has neither a `t` nor a `step` column.
pub fn plot_run_dir(dir: &Path) -> Result<Vec<PathBuf>, IoError> {
    let csv_path = dir.join("diagnostics.csv");
    let table = read_csv(&csv_path)?;
    let (x_name, x) = match (table.column("t"), table.column("step")) {
        (Some(t), _) => ("t", t),
        (None, Some(s)) => ("step", s),
        (None, None) => {
            return Err(IoError::parse(
                &csv_path,
                "neither a 't' nor a 'step' column in the header",
            ))
        }
    };
    let mut written = Vec::new();
    for p in &RUN_PLOTS {
        let series: Vec<Series> = p
            .columns
            .iter()
            .filter_map(|&c| table.column(c).map(|y| Series { label: c, x, y }))
            .collect();
        if series.is_empty() {
            continue;
        }
        let out = dir.join(p.file);
        line_plot(&out, p.title, x_name, p.y_label, &series, p.log_y)?;
        written.push(out);
    }
    Ok(written)
}
