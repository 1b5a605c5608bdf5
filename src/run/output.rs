//! Per-run output: diagnostics.csv (one flushed row per step), VTU frames + surface.pvd.

use crate::fe::geometry::{ReferenceElement, Vec3};
use crate::io::atomic::{write_atomic, IoError};
use crate::io::vtu::{write_vtu, LagrangeSurface, PvdWriter, VtuField};
use crate::mesh::Surface;
use crate::scheme::State;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The diagnostics.csv header (method §6 quantities, then solver and timing columns).
pub const CSV_HEADER: &str = "step,t,area,volume,d_area,d_volume,e_helfrich,e_kinetic,e_total,div_error,q_s,q_t_max,lambda,phi,omega,l_z,aspect_ratio,d_sphere,wall_s,phi_delta,lambda_guarded,tau,momentum_x,momentum_y,momentum_z,max_u,min_sqrt_g,t_assembly,t_factor,t_solve,t_other,est_shape,est_velocity,est_velocity_rel,est_area,est_volume,e_bound,rejected,remesh_splits,remesh_collapses,remesh_flips,remesh_d_area,remesh_d_volume,remesh_d_energy,triangles,e_helfrich_surface,recentered";

/// One row.
pub struct Row {
    /// Step.
    pub step: usize,
    /// t.
    pub t: f64,
    /// |S|.
    pub area: f64,
    /// |Ω|.
    pub volume: f64,
    /// ΔA.
    pub d_area: f64,
    /// ΔV.
    pub d_volume: f64,
    /// E_H.
    pub e_helfrich: f64,
    /// E_kin.
    pub e_kinetic: f64,
    /// E_total.
    pub e_total: f64,
    /// ‖div_P u‖.
    pub div_error: f64,
    /// q_S.
    pub q_s: f64,
    /// max q_T.
    pub q_t_max: f64,
    /// λ.
    pub lambda: f64,
    /// |Φ(λ)|.
    pub phi: f64,
    /// ω.
    pub omega: f64,
    /// L_z.
    pub l_z: f64,
    /// r_S.
    pub aspect_ratio: f64,
    /// d_S.
    pub d_sphere: f64,
    /// Wall seconds since the start.
    pub wall_s: f64,
    /// Φ_δ.
    pub phi_delta: f64,
    /// 1 if the λ guard held λ = 0.
    pub lambda_guarded: u8,
    /// τ.
    pub tau: f64,
    /// ∫ u.
    pub momentum: Vec3,
    /// max |u| at nodes.
    pub max_u: f64,
    /// min √g.
    pub min_sqrt_g: f64,
    /// Phase seconds of this step.
    pub seconds: [f64; 4],
    /// The step's local error estimate (method §10).
    pub est: crate::run::estimate::Estimate,
    /// The energy law's bound the step met (relative growth of E_total allowed).
    pub e_bound: f64,
    /// Attempts rejected so far.
    pub rejected: usize,
    /// What the remeshing after this step did.
    pub remesh: crate::mesh::remesh::RemeshStats,
    /// Its relative jumps of area, volume and E_total (0 without an event).
    pub remesh_jumps: [f64; 3],
    /// Triangles after the step.
    pub triangles: usize,
    /// E_H of the surface itself (empty where the energy law does not evaluate it).
    pub e_helfrich_surface: Option<f64>,
    /// Edge nodes moved back by `--bdf2-recenter` after this step (their jumps are in
    /// `remesh_jumps`).
    pub recentered: usize,
}

/// Appends rows to diagnostics.csv, flushing each (a crash loses at most the row in flight).
pub struct CsvWriter {
    path: PathBuf,
    file: std::fs::File,
}

impl CsvWriter {
    /// max − min of ω over the last quarter of the rows written so far (read back from the
    /// file, so a resumed run sees its whole history).
    pub fn omega_spread_last_quarter(&self) -> f64 {
        let Ok(text) = std::fs::read_to_string(&self.path) else {
            return f64::NAN;
        };
        let col = CSV_HEADER
            .split(',')
            .position(|c| c == "omega")
            .unwrap_or(14);
        let om: Vec<f64> = text
            .lines()
            .skip(1)
            .filter_map(|l| l.split(',').nth(col).and_then(|v| v.parse().ok()))
            .collect();
        let tail = &om[om.len() - om.len() / 4..];
        let max = tail.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let min = tail.iter().cloned().fold(f64::INFINITY, f64::min);
        if tail.is_empty() {
            0.0
        } else {
            max - min
        }
    }
}

impl CsvWriter {
    /// Creates the file with its header.
    pub fn create(path: &Path) -> Result<Self, IoError> {
        write_atomic(path, format!("{CSV_HEADER}\n").as_bytes())?;
        Self::open_append(path)
    }

    fn open_append(path: &Path) -> Result<Self, IoError> {
        let file = std::fs::OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| IoError::io(path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
            file,
        })
    }

    /// Keeps the rows up to `step` (the checkpoint) and appends after them.
    pub fn resume(path: &Path, step: usize) -> Result<Self, IoError> {
        let text = std::fs::read_to_string(path).map_err(|e| IoError::io(path, e))?;
        let mut kept = String::new();
        for (i, line) in text.lines().enumerate() {
            if i == 0 {
                kept.push_str(line);
                kept.push('\n');
                continue;
            }
            let s: Option<usize> = line.split(',').next().and_then(|f| f.parse().ok());
            match s {
                Some(s)
                    if s <= step && line.split(',').count() == CSV_HEADER.split(',').count() =>
                {
                    kept.push_str(line);
                    kept.push('\n');
                }
                _ => {}
            }
        }
        write_atomic(path, kept.as_bytes())?;
        Self::open_append(path)
    }

    /// Writes one row (f64 in shortest round-trip form).
    pub fn write(&mut self, r: &Row) -> Result<(), IoError> {
        let line = format!(
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            r.step, r.t, r.area, r.volume, r.d_area, r.d_volume, r.e_helfrich, r.e_kinetic,
            r.e_total, r.div_error, r.q_s, r.q_t_max, r.lambda, r.phi, r.omega, r.l_z,
            r.aspect_ratio, r.d_sphere, r.wall_s, r.phi_delta, r.lambda_guarded, r.tau,
            r.momentum[0], r.momentum[1], r.momentum[2], r.max_u, r.min_sqrt_g, r.seconds[0],
            r.seconds[1], r.seconds[2], r.seconds[3], r.est.shape, r.est.velocity, r.est.velocity_rel, r.est.area,
            r.est.volume, r.e_bound, r.rejected, r.remesh.splits, r.remesh.collapses,
            r.remesh.flips, r.remesh_jumps[0], r.remesh_jumps[1], r.remesh_jumps[2], r.triangles,
            r.e_helfrich_surface.map_or(String::new(), |e| e.to_string()),
            r.recentered
        );
        self.file
            .write_all(line.as_bytes())
            .and_then(|_| self.file.flush())
            .map_err(|e| IoError::io(&self.path, e))
    }
}

/// Creates the output directory; refuses one that already holds a run.
pub fn prepare_dir(dir: &Path) -> Result<(), super::RunError> {
    if dir.join("diagnostics.csv").exists() {
        return Err(super::RunError::OutDir {
            path: dir.display().to_string(),
            msg: "already holds a run (diagnostics.csv); choose another --out or use `fds-gpu resume`".into(),
        });
    }
    std::fs::create_dir_all(dir).map_err(|e| super::RunError::OutDir {
        path: dir.display().to_string(),
        msg: format!("cannot create: {e}"),
    })?;
    let probe = dir.join(".write-test");
    std::fs::write(&probe, b"").map_err(|e| super::RunError::OutDir {
        path: dir.display().to_string(),
        msg: format!("not writable: {e}"),
    })?;
    let _ = std::fs::remove_file(probe);
    Ok(())
}

/// VTU frames and the .pvd time series.
pub struct Frames {
    dir: PathBuf,
    pvd: PvdWriter,
    enabled: bool,
    count: usize,
}

impl Frames {
    /// A new series in `dir`.
    pub fn new(dir: &Path, enabled: bool) -> Self {
        Self {
            dir: dir.to_path_buf(),
            pvd: PvdWriter::new(&dir.join("surface.pvd")),
            enabled,
            count: 0,
        }
    }

    /// Continues the series in `dir`, dropping frames after time `t`.
    pub fn resume(dir: &Path, enabled: bool, t: f64) -> Result<Self, IoError> {
        let path = dir.join("surface.pvd");
        let mut pvd = if path.exists() {
            PvdWriter::from_existing(&path)?
        } else {
            PvdWriter::new(&path)
        };
        pvd.truncate_after(t);
        let count = pvd.entries().len();
        Ok(Self {
            dir: dir.to_path_buf(),
            pvd,
            enabled,
            count,
        })
    }

    /// Writes the frame of the current state (u, P u, u·ν, p, H at the P_k nodes; q_T).
    pub fn write(
        &mut self,
        surface: &Surface,
        re: &ReferenceElement,
        state: &State,
    ) -> Result<(), IoError> {
        if !self.enabled {
            return Ok(());
        }
        let f = frame_fields(surface, re, state);
        let name = format!("surface_{:06}.vtu", state.step);
        let path = self.dir.join(&name);
        let q_t = surface.triangle_quality();
        write_vtu(
            &path,
            &LagrangeSurface {
                order: surface.order(),
                points: &surface.nodes,
                cells: &surface.velocity.cells,
            },
            &[
                VtuField {
                    name: "u",
                    components: 3,
                    values: &f.u,
                },
                VtuField {
                    name: "u_tangential",
                    components: 3,
                    values: &f.ut,
                },
                VtuField {
                    name: "u_normal",
                    components: 1,
                    values: &f.un,
                },
                VtuField {
                    name: "pressure",
                    components: 1,
                    values: &f.p,
                },
                VtuField {
                    name: "H",
                    components: 1,
                    values: &state.h,
                },
                VtuField {
                    name: "normal",
                    components: 3,
                    values: &f.nu,
                },
            ],
            &[VtuField {
                name: "q_T",
                components: 1,
                values: &q_t,
            }],
        )?;
        self.pvd.add(state.t, &name)?;
        self.count += 1;
        Ok(())
    }
}

struct FrameFields {
    u: Vec<f64>,
    ut: Vec<f64>,
    un: Vec<f64>,
    p: Vec<f64>,
    nu: Vec<f64>,
}

/// Nodal normals and the pressure interpolated to the P_k nodes.
fn frame_fields(surface: &Surface, re: &ReferenceElement, state: &State) -> FrameFields {
    let n = surface.velocity.n_nodes;
    let normals = crate::measure::nodal_normals(surface, re);
    let mut psum = vec![0.0; n];
    let mut count = vec![0.0f64; n];
    let ref_nodes = re.basis.nodes().to_vec();
    let pvals: Vec<_> = ref_nodes
        .iter()
        .map(|&x| re.pressure_basis.eval(x).values)
        .collect();
    for e in 0..surface.n_cells() {
        let cell = surface.velocity.cell(e);
        let pcell = surface.pressure.cell(e);
        for (l, &g) in cell.iter().enumerate() {
            psum[g] += pcell
                .iter()
                .enumerate()
                .map(|(a, &pg)| pvals[l][a] * state.p[pg])
                .sum::<f64>();
            count[g] += 1.0;
        }
    }
    let mut out = FrameFields {
        u: Vec::with_capacity(3 * n),
        ut: Vec::with_capacity(3 * n),
        un: Vec::with_capacity(n),
        p: Vec::with_capacity(n),
        nu: Vec::with_capacity(3 * n),
    };
    for g in 0..n {
        let nu = normals[g];
        let u = state.u[g];
        let un = crate::fe::geometry::dot(u, nu);
        out.u.extend_from_slice(&u);
        out.ut
            .extend_from_slice(&[u[0] - un * nu[0], u[1] - un * nu[1], u[2] - un * nu[2]]);
        out.un.push(un);
        out.nu.extend_from_slice(&nu);
        out.p.push(psum[g] / count[g].max(1.0));
    }
    out
}
