//! Convergence in time at a fixed mesh: a sequence of τ against the finest, with the RMS
//! nodal errors of X(T) and u(T), the errors of E_H(T) and E_kin(T), the shape and
//! surface-distance errors, their EOCs, and the differences between neighbouring τ.

use super::{reused_or, run_state};
use crate::fe::geometry::Vec3;
use crate::run::{RunError, RunOptions};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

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
    /// The options every run shares beyond mesh, order and τ (as for
    /// [`convergence`](fn@super::convergence): `--redistribute`, `--relax`,
    /// `--mesh-diffusivity`, Re, Be, …).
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
/// first step whatever τ is (method §9); `redistribute` > 0 starts from a BGN-redistributed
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
    let (_, span) = super::time_span(&study.base, t_end)?;
    let element = crate::fe::geometry::ReferenceElement::new(study.order);
    let mut finals = Vec::new();
    // Nodal normals of the reference's final surface (the last run), for the shape error.
    let mut ref_normals = Vec::new();
    for (i, &tau) in taus.iter().enumerate() {
        let steps = (span / tau).round().max(1.0) as usize;
        let dir = out.join(format!("tau{i}"));
        let opts = RunOptions {
            scenario: Some(study.scenario.into()),
            mesh: Some(study.mesh.into()),
            order: Some(study.order),
            tau: Some(span / steps as f64),
            steps: Some(steps),
            ..study.base.clone()
        };
        let (s, run) = reused_or(&dir, opts, study.reuse, interrupt.clone(), run_state)?;
        if i + 1 == taus.len() {
            ref_normals = crate::measure::nodal_normals(&run.surface, &element);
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
    // BGN moves the nodes tangentially by amounts that depend on the step count (docs/results/time-step.md),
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
