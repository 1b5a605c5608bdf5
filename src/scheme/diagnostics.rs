//! The quantities of method §6, evaluated on the current surface for the current state.

use super::step::State;
use crate::assembly::scalar::DegenerateElement;
use crate::fe::geometry::{cross, dot, norm, ElementGeometry, ReferenceElement, Vec3};
use crate::mesh::Surface;
use rayon::prelude::*;
use serde::Serialize;

/// Integrals over the surface at one time.
#[derive(Clone, Copy, Debug, Default, Serialize, serde::Deserialize)]
pub struct Diagnostics {
    /// |S|.
    pub area: f64,
    /// |Ω| = (1/3)∫ x·ν.
    pub volume: f64,
    /// E_H = 1/(2Be) ∫ H².
    pub e_helfrich: f64,
    /// E_kin = 1/(2Re) ∫ |u|² (the paper's definition).
    pub e_kinetic: f64,
    /// E_total = ½∫|u|² + E_H (the energy of the energy law).
    pub e_total: f64,
    /// Area centroid c = ∫x / |S|.
    pub centroid: Vec3,
    /// Linear momentum ∫ u.
    pub momentum: Vec3,
    /// Angular momentum about the origin, ∫ x × u (the target of `--hold-momentum`; 0 in
    /// checkpoints written before it existed).
    #[serde(default)]
    pub angular_momentum: Vec3,
    /// Rotation fit ω = ∫ u·w / ∫|w|², w = (x₁, −x₀, 0) about c.
    pub omega: f64,
    /// L_z = ∫ ((x − c) × u)·e_z.
    pub l_z: f64,
    /// d_S = ∫ (H − H_ref)², H_ref = −2/R_A.
    pub d_sphere: f64,
    /// r_S = max ‖x − c‖ / min ‖x − c‖ over the nodes.
    pub aspect_ratio: f64,
    /// q_S = max h_T / min h_T.
    pub q_s: f64,
    /// max_T q_T.
    pub q_t_max: f64,
    /// h.
    pub h: f64,
    /// Smallest √g over all quadrature points.
    pub min_sqrt_g: f64,
    /// The element where √g is smallest, and that quadrature point's position.
    #[serde(default)]
    pub min_sqrt_g_at: (usize, Vec3),
    /// E_H of the surface itself: 1/(2Be) ∫ H_S² with H_S the discrete mean curvature of
    /// S (method §6, [`super::curvature::discrete_mean_curvature`]) instead of the step's H,
    /// which was solved on the previous surface. Only where the energy law asks for it.
    #[serde(default)]
    pub e_helfrich_surface: Option<f64>,
}

impl Diagnostics {
    /// E_total with E_H of the surface itself where that was evaluated, else E_total.
    pub fn e_total_law(&self) -> f64 {
        match self.e_helfrich_surface {
            Some(e) => self.e_total - self.e_helfrich + e,
            None => self.e_total,
        }
    }
}

/// E_H = 1/(2Be) ∫ H² of nodal values `h` on `surface`.
pub fn helfrich_energy(
    surface: &Surface,
    re_el: &ReferenceElement,
    h: &[f64],
    be: f64,
) -> Result<f64, DegenerateElement> {
    let nl = re_el.n_nodes();
    let parts: Result<Vec<f64>, DegenerateElement> = (0..surface.n_cells())
        .into_par_iter()
        .map_init(Vec::new, |nodes, e| {
            surface.cell_nodes(e, nodes);
            let geo =
                ElementGeometry::compute(re_el, nodes).ok_or(DegenerateElement { element: e })?;
            let cell = surface.velocity.cell(e);
            let mut s = 0.0;
            for (q, g) in geo.points.iter().enumerate() {
                let phi = &re_el.evals[q].values;
                let hq: f64 = (0..nl).map(|a| phi[a] * h[cell[a]]).sum();
                s += g.da * hq * hq;
            }
            Ok(s)
        })
        .collect();
    // Summed in element order: the same bits whatever the thread count.
    Ok(parts?.iter().sum::<f64>() / (2.0 * be))
}

#[derive(Default, Clone, Copy)]
struct Sums {
    area: f64,
    vol: f64,
    h2: f64,
    u2: f64,
    x: Vec3,
    u: Vec3,
    xu: Vec3,
    // moments for ω and L_z about the origin, corrected by c afterwards
    h1: f64,
    min_g: f64,
    min_at: (usize, Vec3),
}

/// Evaluates the diagnostics. `be`, `re` are the physics parameters.
pub fn diagnostics(
    surface: &Surface,
    re_el: &ReferenceElement,
    state: &State,
    re: f64,
    be: f64,
) -> Result<Diagnostics, DegenerateElement> {
    let nl = re_el.n_nodes();
    let interp = |q: usize, cell: &[usize]| {
        let phi = &re_el.evals[q].values;
        let mut u = [0.0; 3];
        let mut h = 0.0;
        for a in 0..nl {
            let g = cell[a];
            for c in 0..3 {
                u[c] += phi[a] * state.u[g][c];
            }
            h += phi[a] * state.h[g];
        }
        (u, h)
    };
    let geos: Result<Vec<ElementGeometry>, DegenerateElement> = (0..surface.n_cells())
        .into_par_iter()
        .map_init(Vec::new, |nodes, e| {
            surface.cell_nodes(e, nodes);
            ElementGeometry::compute(re_el, nodes).ok_or(DegenerateElement { element: e })
        })
        .collect();
    let geos = geos?;
    let mut s = Sums {
        min_g: f64::INFINITY,
        ..Default::default()
    };
    for (e, geo) in geos.iter().enumerate() {
        let cell = surface.velocity.cell(e);
        for (q, g) in geo.points.iter().enumerate() {
            let (u, h) = interp(q, cell);
            s.area += g.da;
            s.vol += g.da * dot(g.x, g.normal) / 3.0;
            s.h2 += g.da * h * h;
            s.h1 += g.da * h;
            s.u2 += g.da * dot(u, u);
            let xu = cross(g.x, u);
            for c in 0..3 {
                s.x[c] += g.da * g.x[c];
                s.u[c] += g.da * u[c];
                s.xu[c] += g.da * xu[c];
            }
            if g.sqrt_g < s.min_g {
                s.min_g = g.sqrt_g;
                s.min_at = (e, g.x);
            }
        }
    }
    let c = [s.x[0] / s.area, s.x[1] / s.area, s.x[2] / s.area];
    let r_a = (s.area / (4.0 * std::f64::consts::PI)).sqrt();
    let h_ref = -2.0 / r_a;
    let (mut uw, mut ww, mut lz, mut ds) = (0.0, 0.0, 0.0, 0.0);
    for (e, geo) in geos.iter().enumerate() {
        let cell = surface.velocity.cell(e);
        for (q, g) in geo.points.iter().enumerate() {
            let (u, h) = interp(q, cell);
            let xr = [g.x[0] - c[0], g.x[1] - c[1], g.x[2] - c[2]];
            let w = [xr[1], -xr[0], 0.0];
            uw += g.da * dot(u, w);
            ww += g.da * dot(w, w);
            lz += g.da * cross(xr, u)[2];
            ds += g.da * (h - h_ref).powi(2);
        }
    }
    let (mut rmax, mut rmin) = (0.0f64, f64::INFINITY);
    for x in &surface.nodes {
        let r = norm([x[0] - c[0], x[1] - c[1], x[2] - c[2]]);
        rmax = rmax.max(r);
        rmin = rmin.min(r);
    }
    let (h, q_s, q_t_max) = surface.edge_stats();
    Ok(Diagnostics {
        area: s.area,
        volume: s.vol,
        e_helfrich: s.h2 / (2.0 * be),
        e_kinetic: s.u2 / (2.0 * re),
        e_total: 0.5 * s.u2 + s.h2 / (2.0 * be),
        centroid: c,
        momentum: s.u,
        angular_momentum: s.xu,
        omega: if ww > 0.0 { uw / ww } else { 0.0 },
        l_z: lz,
        d_sphere: ds,
        aspect_ratio: rmax / rmin,
        q_s,
        q_t_max,
        h,
        min_sqrt_g: s.min_g,
        min_sqrt_g_at: s.min_at,
        e_helfrich_surface: None,
    })
}
