//! Geometry of a curved P_k triangle at its quadrature points (method §3).
//!
//! X(ξ) = Σ_j X_j φ_j(ξ); tangents t_a = ∂X/∂ξ_a; metric g_ab = t_a·t_b; √g = |t₁ × t₂|;
//! outward normal ν = (t₁ × t₂)/√g; P = I − ν⊗ν; h_ab = ∂²X/∂ξ_a∂ξ_b · ν;
//! shape operator B = Σ g^{ac} h_cd g^{db} t_a ⊗ t_b (on the unit sphere B = −P, tr B = −2);
//! β = |B|²_F − ½(tr B)².

use super::basis::{BasisEval, LagrangeBasis};
use super::quadrature::QuadratureRule;

/// 3-vector.
pub type Vec3 = [f64; 3];
/// 3×3 matrix, row major.
pub type Mat3 = [[f64; 3]; 3];

/// Dot product.
#[inline]
pub fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Cross product.
#[inline]
pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Euclidean norm.
#[inline]
pub fn norm(a: Vec3) -> f64 {
    dot(a, a).sqrt()
}

/// The reference element of order k: basis, quadrature, tabulated basis values, and the
/// P_{k−1} pressure basis tabulated at the same points.
#[derive(Clone, Debug)]
pub struct ReferenceElement {
    /// Order k of the geometry and velocity space.
    pub order: usize,
    /// P_k basis.
    pub basis: LagrangeBasis,
    /// P_{k−1} basis (Taylor–Hood pressure); for k = 1 the constant.
    pub pressure_basis: LagrangeBasis,
    /// Quadrature rule.
    pub quad: QuadratureRule,
    /// P_k evaluations at each quadrature point.
    pub evals: Vec<BasisEval>,
    /// P_{k−1} values at each quadrature point.
    pub pressure_values: Vec<Vec<f64>>,
}

impl ReferenceElement {
    /// Builds the reference element of order `k` with the default rule for that order.
    pub fn new(k: usize) -> Self {
        Self::with_quadrature(k, QuadratureRule::for_order(k))
    }

    /// Builds the reference element with a given quadrature rule.
    pub fn with_quadrature(k: usize, quad: QuadratureRule) -> Self {
        let basis = LagrangeBasis::new(k);
        let pressure_basis = LagrangeBasis::new(k.saturating_sub(1));
        let evals = quad.points.iter().map(|&p| basis.eval(p)).collect();
        let pressure_values = quad
            .points
            .iter()
            .map(|&p| pressure_basis.eval(p).values)
            .collect();
        Self {
            order: k,
            basis,
            pressure_basis,
            quad,
            evals,
            pressure_values,
        }
    }

    /// Number of P_k nodes per element.
    pub fn n_nodes(&self) -> usize {
        self.basis.len()
    }

    /// Number of P_{k−1} nodes per element.
    pub fn n_pressure_nodes(&self) -> usize {
        self.pressure_basis.len()
    }
}

/// Geometry at one quadrature point of a curved element.
#[derive(Clone, Debug, Default)]
pub struct QuadPointGeometry {
    /// Position X(ξ).
    pub x: Vec3,
    /// Quadrature weight times √g: the area element of this point.
    pub da: f64,
    /// √g.
    pub sqrt_g: f64,
    /// Outward unit normal ν.
    pub normal: Vec3,
    /// Tangential projection P = I − ν⊗ν.
    pub projection: Mat3,
    /// Shape operator B.
    pub shape_operator: Mat3,
    /// β = |B|² − ½ (tr B)².
    pub beta: f64,
    /// Surface gradients ∇_S φ_j of the P_k basis functions.
    pub grads: Vec<Vec3>,
}

impl QuadPointGeometry {
    /// tr B (the geometric mean curvature in method §3's convention, −2 on the unit sphere).
    pub fn trace_b(&self) -> f64 {
        self.shape_operator[0][0] + self.shape_operator[1][1] + self.shape_operator[2][2]
    }
}

/// Geometry of one element at all its quadrature points.
#[derive(Clone, Debug, Default)]
pub struct ElementGeometry {
    /// One entry per quadrature point.
    pub points: Vec<QuadPointGeometry>,
}

impl ElementGeometry {
    /// Computes the geometry from the element's P_k node positions (VTK order).
    ///
    /// Returns `None` if √g is not positive and finite at some quadrature point (an inverted
    /// or collapsed element).
    pub fn compute(re: &ReferenceElement, nodes: &[Vec3]) -> Option<Self> {
        let mut points = Vec::with_capacity(re.quad.len());
        for (q, ev) in re.evals.iter().enumerate() {
            points.push(point_geometry(ev, nodes, re.quad.weights[q])?);
        }
        Some(Self { points })
    }

    /// Area of the element.
    pub fn area(&self) -> f64 {
        self.points.iter().map(|p| p.da).sum()
    }
}

/// Geometry at one point from tabulated basis values.
pub fn point_geometry(ev: &BasisEval, nodes: &[Vec3], weight: f64) -> Option<QuadPointGeometry> {
    let mut x = [0.0; 3];
    let mut t = [[0.0; 3]; 2];
    let mut d2 = [[0.0; 3]; 3]; // X_,11 X_,12 X_,22
    for (j, xj) in nodes.iter().enumerate() {
        for c in 0..3 {
            x[c] += ev.values[j] * xj[c];
            t[0][c] += ev.grads[j][0] * xj[c];
            t[1][c] += ev.grads[j][1] * xj[c];
            d2[0][c] += ev.hessians[j][0] * xj[c];
            d2[1][c] += ev.hessians[j][1] * xj[c];
            d2[2][c] += ev.hessians[j][2] * xj[c];
        }
    }
    let n = cross(t[0], t[1]);
    let sqrt_g = norm(n);
    if !(sqrt_g.is_finite() && sqrt_g > 0.0) {
        return None;
    }
    let nu = [n[0] / sqrt_g, n[1] / sqrt_g, n[2] / sqrt_g];
    let g11 = dot(t[0], t[0]);
    let g12 = dot(t[0], t[1]);
    let g22 = dot(t[1], t[1]);
    let det = g11 * g22 - g12 * g12;
    let gi = [[g22 / det, -g12 / det], [-g12 / det, g11 / det]];
    // Contravariant tangents t^a = g^{ab} t_b: ∇_S f = Σ_a (∂f/∂ξ_a) t^a.
    let mut tc = [[0.0; 3]; 2];
    for a in 0..2 {
        for c in 0..3 {
            tc[a][c] = gi[a][0] * t[0][c] + gi[a][1] * t[1][c];
        }
    }
    let h = [
        [dot(d2[0], nu), dot(d2[1], nu)],
        [dot(d2[1], nu), dot(d2[2], nu)],
    ];
    // B = Σ h_cd t^c ⊗ t^d.
    let mut b = [[0.0; 3]; 3];
    for cc in 0..2 {
        for dd in 0..2 {
            let hcd = h[cc][dd];
            for i in 0..3 {
                for j in 0..3 {
                    b[i][j] += hcd * tc[cc][i] * tc[dd][j];
                }
            }
        }
    }
    let mut p = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            p[i][j] = if i == j { 1.0 } else { 0.0 } - nu[i] * nu[j];
        }
    }
    let trb = b[0][0] + b[1][1] + b[2][2];
    let bf2: f64 = b.iter().flatten().map(|v| v * v).sum();
    let grads = ev
        .grads
        .iter()
        .map(|g| {
            [
                g[0] * tc[0][0] + g[1] * tc[1][0],
                g[0] * tc[0][1] + g[1] * tc[1][1],
                g[0] * tc[0][2] + g[1] * tc[1][2],
            ]
        })
        .collect();
    Some(QuadPointGeometry {
        x,
        da: weight * sqrt_g,
        sqrt_g,
        normal: nu,
        projection: p,
        shape_operator: b,
        beta: bf2 - 0.5 * trb * trb,
        grads,
    })
}
