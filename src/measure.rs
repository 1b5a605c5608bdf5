//! Geometry measures of a curved P_k surface and convergence rates, for every layer (the
//! scheme, the run's output, the studies, the command line): nodal normals, area and
//! volume (method §6), and experimental orders of convergence.
//!
//! Sums over elements are taken in element order (per-element parts computed in parallel,
//! then added sequentially), so the results do not depend on the thread count.

use crate::fe::geometry::{dot, point_geometry, ElementGeometry, ReferenceElement, Vec3};
use crate::mesh::Surface;
use rayon::prelude::*;

/// Unit nodal normals of the P_k nodes: the average of the normals of the elements that
/// share the node (the normal itself is discontinuous across element edges, method §3).
pub fn nodal_normals(surface: &Surface, re: &ReferenceElement) -> Vec<Vec3> {
    let n = surface.velocity.n_nodes;
    let mut nsum = vec![[0.0; 3]; n];
    let evals: Vec<_> = re.basis.nodes().iter().map(|&x| re.basis.eval(x)).collect();
    let mut nodes = Vec::new();
    for e in 0..surface.n_cells() {
        surface.cell_nodes(e, &mut nodes);
        for (l, &g) in surface.velocity.cell(e).iter().enumerate() {
            if let Some(geo) = point_geometry(&evals[l], &nodes, 1.0) {
                for c in 0..3 {
                    nsum[g][c] += geo.normal[c];
                }
            }
        }
    }
    nsum.iter()
        .map(|v| {
            let m = crate::fe::geometry::norm(*v).max(f64::MIN_POSITIVE);
            [v[0] / m, v[1] / m, v[2] / m]
        })
        .collect()
}

/// Area and volume of a curved surface, (1/3)∫ x·ν for the volume (method §6); `None` if
/// an element is inverted.
pub fn area_volume(surface: &Surface, re: &ReferenceElement) -> Option<(f64, f64)> {
    let parts: Option<Vec<(f64, f64)>> = (0..surface.n_cells())
        .into_par_iter()
        .map_init(Vec::new, |nodes, e| {
            surface.cell_nodes(e, nodes);
            let geo = ElementGeometry::compute(re, nodes)?;
            Some(geo.points.iter().fold((0.0, 0.0), |(a, v), g| {
                (a + g.da, v + g.da * dot(g.x, g.normal) / 3.0)
            }))
        })
        .collect();
    Some(
        parts?
            .iter()
            .fold((0.0, 0.0), |(a, v), p| (a + p.0, v + p.1)),
    )
}

/// |S| of the current surface (elements that fail to evaluate contribute nothing; the
/// assembly has already rejected inverted elements).
pub fn surface_area(surface: &Surface, re: &ReferenceElement) -> f64 {
    // Collected, then summed in element order: a parallel reduction would round
    // differently from run to run, and resumed runs must be bit-identical.
    let parts: Vec<f64> = (0..surface.n_cells())
        .into_par_iter()
        .map_init(Vec::new, |nodes, e| {
            surface.cell_nodes(e, nodes);
            crate::fe::geometry::ElementGeometry::compute(re, nodes).map_or(0.0, |g| g.area())
        })
        .collect();
    parts.iter().sum()
}

/// Experimental orders of convergence log(e_{i−1}/e_i)/log(h_{i−1}/h_i).
pub fn eoc(h: &[f64], e: &[f64]) -> Vec<f64> {
    (1..h.len())
        .map(|i| (e[i - 1] / e[i]).ln() / (h[i - 1] / h[i]).ln())
        .collect()
}
