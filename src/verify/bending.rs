//! The bending force of (M) against the first variation of the discrete Helfrich energy, on
//! the perturbed sphere, where (unlike on the sphere) ∇_S H and β do not vanish.
//!
//! The energy law of method §6 rests on d/dε ½∫H² = −F(W) for a surface velocity W, with the
//! bending functional F(W) = (∇_S H, ∇_S(ν·W)) − (βHν, W) of (M). Here the left side is a
//! central difference of ½∫H_ε² (H_ε from (N)+(K) with u = 0 on the surface X + εW) and the
//! right side is read off the assembled element kernel (its u–H block is −(τ/Be) F), so
//! a wrong sign, a missing β term or a wrong ∇_S(ν·φ) shows as a gap that does not shrink.

use crate::assembly::element_loop::{CpuElementLoop, ElementLoop};
use crate::assembly::step::{KernelParams, StepLayout, FIELDS};
use crate::fe::geometry::{ReferenceElement, Vec3};
use crate::mesh::builtin::{icosphere, ExactSurface};
use crate::mesh::Surface;
use crate::scheme::curvature::{discrete_mean_curvature, CurvatureError};
use crate::verify::geometry::integrate_discrete_h;

/// One level of the comparison.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct BendingVariation {
    /// Icosphere level.
    pub level: usize,
    /// Mesh size h.
    pub h: f64,
    /// d/dε ½∫H_ε² at ε = 0 (central difference, ε = 1e−5).
    pub energy_derivative: f64,
    /// F(W) from the assembled step kernel.
    pub bending_functional: f64,
}

impl BendingVariation {
    /// |dE/dε + F(W)| / |F(W)|.
    pub fn relative_gap(&self) -> f64 {
        ((self.energy_derivative + self.bending_functional) / self.bending_functional).abs()
    }
}

/// A smooth field without the perturbed sphere's mirror symmetries (y → −y, z → −z), so
/// that its variation does not vanish by symmetry.
pub fn test_field(x: Vec3) -> Vec3 {
    [
        x[0] * x[0] + 0.3 * x[1],
        0.2 * x[1] * x[2],
        0.5 * x[2] + 0.4 * x[0] * x[1],
    ]
}

/// ½∫H² with the scheme's discrete H.
fn half_willmore(s: &Surface, re: &ReferenceElement) -> Result<f64, CurvatureError> {
    integrate_discrete_h(s, re, |hq, _| 0.5 * hq * hq)
}

/// Both sides on perturbed-sphere:`level` with order `k`, for the field `test_field`.
pub fn bending_variation(level: usize, k: usize) -> Result<BendingVariation, CurvatureError> {
    let re = ReferenceElement::new(k);
    let layout = StepLayout::new(&re);
    let (tau, be) = (1.0, 1.0);
    let params = KernelParams {
        bdf2: None,
        tau,
        re: 1.0,
        be,
        convection: false,
        mesh_drag: 0.0,
    };
    let s = Surface::new(
        "perturbed-sphere",
        icosphere(level),
        k,
        Some(ExactSurface::PerturbedSphere),
    );
    let w: Vec<Vec3> = s.nodes.iter().map(|&x| test_field(x)).collect();
    let h = discrete_mean_curvature(&s, &re)?;
    // The step's own entries, from the element loop the stepper uses.
    let mut elements = CpuElementLoop::new(&re, &s.velocity.cells);
    let rest = vec![[0.0; 3]; s.velocity.n_nodes];
    elements.evaluate(&s.nodes, &rest, &rest, params)?;
    let n_u = FIELDS * s.velocity.n_nodes;
    let lm = layout.len();
    let mut wah = 0.0;
    for e in 0..s.n_cells() {
        let mat = &elements.element_matrix()[e * lm..(e + 1) * lm];
        // Σ W_(i,c) A[(i,c),(j,H)] H_j over the u-rows (fields 0..3) and H-columns (field 3).
        for (l, &val) in mat.iter().enumerate() {
            let (r, c) = layout.entry(l);
            let (gr, gc) = (layout.global_dof(&s, e, r), layout.global_dof(&s, e, c));
            if gr < n_u && gc < n_u && gr % FIELDS < 3 && gc % FIELDS == 3 {
                wah += w[gr / FIELDS][gr % FIELDS] * val * h[gc / FIELDS];
            }
        }
    }
    let eps = 1e-5;
    let shifted = |sign: f64| {
        let mut t = s.clone();
        for (x, d) in t.nodes.iter_mut().zip(&w) {
            for c in 0..3 {
                x[c] += sign * eps * d[c];
            }
        }
        half_willmore(&t, &re)
    };
    Ok(BendingVariation {
        level,
        h: s.mesh_size(),
        energy_derivative: (shifted(1.0)? - shifted(-1.0)?) / (2.0 * eps),
        bending_functional: -wah * be / tau,
    })
}
