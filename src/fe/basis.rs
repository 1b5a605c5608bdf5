//! P_k Lagrange basis on the reference triangle {(ξ₁, ξ₂): ξ₁, ξ₂ ≥ 0, ξ₁ + ξ₂ ≤ 1}.
//!
//! Nodes in VTK Lagrange-triangle order (method §2): the 3 vertices (0,0), (1,0), (0,1), then
//! k−1 nodes on each edge in the order (v0→v1), (v1→v2), (v2→v0), then the interior nodes.
//! The basis is obtained by inverting the monomial Vandermonde matrix once per order; for
//! k ≤ 3 it is well conditioned, and the values are checked against the Kronecker property.

use nalgebra::DMatrix;

/// The P_k Lagrange basis (k = 1, 2, 3) with values, first and second derivatives.
#[derive(Clone, Debug)]
pub struct LagrangeBasis {
    order: usize,
    nodes: Vec<[f64; 2]>,
    /// Monomial exponents (a, b) of ξ₁^a ξ₂^b.
    exponents: Vec<(usize, usize)>,
    /// coeffs[m * n + j]: coefficient of monomial m in basis function j.
    coeffs: Vec<f64>,
}

/// Values of all basis functions and their derivatives at one reference point.
#[derive(Clone, Debug, Default)]
pub struct BasisEval {
    /// φ_j.
    pub values: Vec<f64>,
    /// ∂φ_j/∂ξ_a, as [a=1, a=2].
    pub grads: Vec<[f64; 2]>,
    /// Second derivatives [∂₁₁, ∂₁₂, ∂₂₂].
    pub hessians: Vec<[f64; 3]>,
}

/// Number of nodes of the P_k triangle.
pub const fn nodes_per_triangle(k: usize) -> usize {
    (k + 1) * (k + 2) / 2
}

/// The P_k nodes of the reference triangle in VTK order.
pub fn reference_nodes(k: usize) -> Vec<[f64; 2]> {
    let verts = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
    let mut nodes: Vec<[f64; 2]> = verts.to_vec();
    if k == 0 {
        return vec![[1.0 / 3.0, 1.0 / 3.0]];
    }
    let kf = k as f64;
    for (a, b) in [(0usize, 1usize), (1, 2), (2, 0)] {
        for s in 1..k {
            let t = s as f64 / kf;
            nodes.push([
                (1.0 - t) * verts[a][0] + t * verts[b][0],
                (1.0 - t) * verts[a][1] + t * verts[b][1],
            ]);
        }
    }
    // Interior nodes: for k = 3 the single centroid. (k ≤ 3 is all the method needs.)
    for j in 1..k {
        for i in 1..k {
            if i + j < k {
                nodes.push([i as f64 / kf, j as f64 / kf]);
            }
        }
    }
    nodes
}

impl LagrangeBasis {
    /// The basis of order `k` (1 ≤ k ≤ 3; k = 0 gives the constant).
    pub fn new(k: usize) -> Self {
        let nodes = reference_nodes(k);
        let n = nodes.len();
        let mut exponents = Vec::with_capacity(n);
        for total in 0..=k {
            for b in 0..=total {
                exponents.push((total - b, b));
            }
        }
        let v = DMatrix::from_fn(n, n, |i, m| {
            let (a, b) = exponents[m];
            nodes[i][0].powi(a as i32) * nodes[i][1].powi(b as i32)
        });
        // V C = I, C[m][j] = coefficient of monomial m in φ_j.
        let c = v
            .try_inverse()
            .expect("the P_k Vandermonde matrix of the reference nodes is invertible");
        let mut coeffs = vec![0.0; n * n];
        for m in 0..n {
            for j in 0..n {
                coeffs[m * n + j] = c[(m, j)];
            }
        }
        Self {
            order: k,
            nodes,
            exponents,
            coeffs,
        }
    }

    /// Polynomial order k.
    pub fn order(&self) -> usize {
        self.order
    }

    /// Number of basis functions.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Always false: a basis has at least one function.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Reference nodes in VTK order.
    pub fn nodes(&self) -> &[[f64; 2]] {
        &self.nodes
    }

    /// Evaluates values, gradients and Hessians of every basis function at `xi`.
    pub fn eval(&self, xi: [f64; 2]) -> BasisEval {
        let n = self.len();
        let mut out = BasisEval {
            values: vec![0.0; n],
            grads: vec![[0.0; 2]; n],
            hessians: vec![[0.0; 3]; n],
        };
        let pw = |x: f64, e: i64| if e < 0 { 0.0 } else { x.powi(e as i32) };
        for (m, &(a, b)) in self.exponents.iter().enumerate() {
            let (a, b) = (a as i64, b as i64);
            let (af, bf) = (a as f64, b as f64);
            let (x, y) = (xi[0], xi[1]);
            let val = pw(x, a) * pw(y, b);
            let dx = af * pw(x, a - 1) * pw(y, b);
            let dy = bf * pw(x, a) * pw(y, b - 1);
            let dxx = af * (af - 1.0) * pw(x, a - 2) * pw(y, b);
            let dxy = af * bf * pw(x, a - 1) * pw(y, b - 1);
            let dyy = bf * (bf - 1.0) * pw(x, a) * pw(y, b - 2);
            for j in 0..n {
                let c = self.coeffs[m * n + j];
                if c == 0.0 {
                    continue;
                }
                out.values[j] += c * val;
                out.grads[j][0] += c * dx;
                out.grads[j][1] += c * dy;
                out.hessians[j][0] += c * dxx;
                out.hessians[j][1] += c * dxy;
                out.hessians[j][2] += c * dyy;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kronecker_and_partition_of_unity() {
        for k in 1..=3 {
            let b = LagrangeBasis::new(k);
            assert_eq!(b.len(), nodes_per_triangle(k));
            for (i, &x) in b.nodes().iter().enumerate() {
                let e = b.eval(x);
                for j in 0..b.len() {
                    let want = if i == j { 1.0 } else { 0.0 };
                    assert!((e.values[j] - want).abs() < 1e-12, "k={k} i={i} j={j}");
                }
            }
            let e = b.eval([0.21, 0.37]);
            let s: f64 = e.values.iter().sum();
            let gx: f64 = e.grads.iter().map(|g| g[0]).sum();
            let hxy: f64 = e.hessians.iter().map(|h| h[1]).sum();
            assert!((s - 1.0).abs() < 1e-12 && gx.abs() < 1e-11 && hxy.abs() < 1e-10);
            // Reproduces ξ₁ exactly: Σ_j x_j φ_j = ξ₁ with gradient (1, 0).
            let xs: f64 = (0..b.len()).map(|j| b.nodes()[j][0] * e.values[j]).sum();
            let dxs: f64 = (0..b.len()).map(|j| b.nodes()[j][0] * e.grads[j][0]).sum();
            assert!((xs - 0.21).abs() < 1e-12 && (dxs - 1.0).abs() < 1e-11);
        }
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let b = LagrangeBasis::new(3);
        let x = [0.3, 0.25];
        let h = 1e-6;
        let e = b.eval(x);
        let ep = b.eval([x[0] + h, x[1]]);
        let em = b.eval([x[0] - h, x[1]]);
        for j in 0..b.len() {
            let fd = (ep.values[j] - em.values[j]) / (2.0 * h);
            assert!((fd - e.grads[j][0]).abs() < 1e-7);
            let fd2 = (ep.grads[j][1] - em.grads[j][1]) / (2.0 * h);
            assert!((fd2 - e.hessians[j][1]).abs() < 1e-6);
        }
    }
}
