//! Triangle quadrature: the conical (collapsed) Gauss–Legendre product rule.
//!
//! Source: A. H. Stroud, *Approximate Calculation of Multiple Integrals* (1971), §2.7 and
//! Karniadakis & Sherwin, *Spectral/hp Element Methods* (2005), §4.1.1: with the Duffy map
//! ξ₁ = a, ξ₂ = b (1 − a) and n-point Gauss–Legendre rules in a and b, every polynomial of
//! total degree ≤ 2n − 2 is integrated exactly. The nodes are computed here (Newton on P_n)
//! instead of copied from a table, so there is no transcription error; exactness is tested.

/// A quadrature rule on the reference triangle (weights sum to ½).
#[derive(Clone, Debug)]
pub struct QuadratureRule {
    /// Points (ξ₁, ξ₂).
    pub points: Vec<[f64; 2]>,
    /// Weights.
    pub weights: Vec<f64>,
    /// Total polynomial degree integrated exactly.
    pub degree: usize,
}

/// n-point Gauss–Legendre nodes and weights on [0, 1].
pub fn gauss_legendre_01(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = vec![0.0; n];
    let mut w = vec![0.0; n];
    for i in 0..n {
        // Chebyshev-like initial guess, then Newton on P_n.
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, z);
            for k in 2..=n {
                let kf = k as f64;
                let p2 = ((2.0 * kf - 1.0) * z * p1 - (kf - 1.0) * p0) / kf;
                p0 = p1;
                p1 = p2;
            }
            if n == 1 {
                p1 = z;
                p0 = 1.0;
            }
            dp = n as f64 * (z * p1 - p0) / (z * z - 1.0);
            let dz = p1 / dp;
            z -= dz;
            if dz.abs() < 1e-16 {
                break;
            }
        }
        x[i] = 0.5 * (1.0 - z);
        w[i] = 1.0 / ((1.0 - z * z) * dp * dp);
    }
    (x, w)
}

impl QuadratureRule {
    /// A rule exact for total degree ≥ `degree`.
    pub fn with_degree(degree: usize) -> Self {
        let n = degree.div_ceil(2) + 1;
        let (x, w) = gauss_legendre_01(n);
        let mut points = Vec::with_capacity(n * n);
        let mut weights = Vec::with_capacity(n * n);
        for i in 0..n {
            for j in 0..n {
                let a = x[i];
                let b = x[j];
                points.push([a, b * (1.0 - a)]);
                weights.push(w[i] * w[j] * (1.0 - a));
            }
        }
        Self {
            points,
            weights,
            degree: 2 * n - 2,
        }
    }

    /// The rule used for curved P_k elements: exact to degree 2k + 2 on flat elements
    /// (mass matrices have degree 2k; the extra 2 absorb the curved metric's variation).
    pub fn for_order(k: usize) -> Self {
        Self::with_degree(2 * k + 2)
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True if the rule has no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn factorial(n: usize) -> f64 {
        (1..=n).map(|i| i as f64).product()
    }

    #[test]
    fn exact_for_monomials_up_to_degree() {
        for deg in [2, 4, 6, 8, 10] {
            let q = QuadratureRule::with_degree(deg);
            assert!(q.degree >= deg);
            for total in 0..=q.degree {
                for b in 0..=total {
                    let a = total - b;
                    // ∫_T ξ₁^a ξ₂^b = a! b! / (a + b + 2)!
                    let exact = factorial(a) * factorial(b) / factorial(a + b + 2);
                    let num: f64 = q
                        .points
                        .iter()
                        .zip(&q.weights)
                        .map(|(p, w)| w * p[0].powi(a as i32) * p[1].powi(b as i32))
                        .sum();
                    assert!((num - exact).abs() < 1e-14, "deg {deg}: a={a} b={b}");
                }
            }
        }
    }
}
