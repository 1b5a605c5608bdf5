//! Scalar P_k mass and stiffness matrices on the curved surface.

use super::pattern::Pattern;
use crate::fe::geometry::{dot, ElementGeometry, ReferenceElement};
use crate::mesh::Surface;
use rayon::prelude::*;

/// Mass M_ab = (φ_a, φ_b) and stiffness S_ab = (∇_S φ_a, ∇_S φ_b) on one pattern.
#[derive(Clone, Debug)]
pub struct ScalarMatrices {
    /// Pattern of the P_k node graph.
    pub pattern: Pattern,
    /// Mass values.
    pub mass: Vec<f64>,
    /// Stiffness values.
    pub stiffness: Vec<f64>,
}

/// Error for an element whose geometry is inverted or collapsed.
#[derive(Debug, thiserror::Error)]
#[error("element {element}: the curved triangle is inverted or collapsed (√g ≤ 0)")]
pub struct DegenerateElement {
    /// The element index.
    pub element: usize,
}

/// Assembles M and S.
pub fn assemble_scalar(
    surface: &Surface,
    re: &ReferenceElement,
) -> Result<ScalarMatrices, DegenerateElement> {
    assemble_scalar_on(surface, re, scalar_pattern(surface, re))
}

/// The pattern of M and S: the P_k node graph of `surface`'s triangulation.
pub fn scalar_pattern(surface: &Surface, re: &ReferenceElement) -> Pattern {
    let nl = re.n_nodes();
    let numbering = &surface.velocity;
    Pattern::build(numbering.n_nodes, surface.n_cells(), nl * nl, |e, l| {
        let cell = numbering.cell(e);
        (cell[l / nl], cell[l % nl])
    })
}

/// Assembles M and S into `pattern`, which must be [`scalar_pattern`] of this triangulation
/// (reused while the triangulation does not change).
pub fn assemble_scalar_on(
    surface: &Surface,
    re: &ReferenceElement,
    pattern: Pattern,
) -> Result<ScalarMatrices, DegenerateElement> {
    let nl = re.n_nodes();
    let local: Vec<Result<Vec<[f64; 2]>, DegenerateElement>> = (0..surface.n_cells())
        .into_par_iter()
        .map(|e| {
            let mut nodes = Vec::new();
            surface.cell_nodes(e, &mut nodes);
            let geo =
                ElementGeometry::compute(re, &nodes).ok_or(DegenerateElement { element: e })?;
            let mut out = vec![[0.0; 2]; nl * nl];
            for (q, g) in geo.points.iter().enumerate() {
                let phi = &re.evals[q].values;
                for a in 0..nl {
                    for b in 0..nl {
                        out[a * nl + b][0] += g.da * phi[a] * phi[b];
                        out[a * nl + b][1] += g.da * dot(g.grads[a], g.grads[b]);
                    }
                }
            }
            Ok(out)
        })
        .collect();
    let mut mv = Vec::with_capacity(surface.n_cells() * nl * nl);
    let mut sv = Vec::with_capacity(surface.n_cells() * nl * nl);
    for r in local {
        for v in r? {
            mv.push(v[0]);
            sv.push(v[1]);
        }
    }
    let mut mass = vec![0.0; pattern.nnz()];
    let mut stiffness = vec![0.0; pattern.nnz()];
    pattern.scatter(&mv, &mut mass);
    pattern.scatter(&sv, &mut stiffness);
    Ok(ScalarMatrices {
        pattern,
        mass,
        stiffness,
    })
}
