//! Exact manufactured solution of the stationary surface Stokes-type problem on the unit sphere.
//!
//! Variant A of `docs/manufactured-solution.md` (derivation and sympy check in
//! `docs/manufactured-solution.py`): on the unit sphere S with ν = x, P = I − ν⊗ν, H = −2,
//!
//! ```text
//! ψ = x0 x1 x2 + x2,  χ = x0² x1,
//! u = x × ∇ψ + ∇χ − (x·∇χ) x + (x0 x2 + d) ν,   p = x0 x1 + x2³ + c,
//! f = u − (2/Re) div_S σ(u) + ∇_S p + p H ν,    g = div_P u,
//! ```
//!
//! solves, for all test functions φ ∈ V³ and q,
//! `(u, φ) + (2/Re)(σ(u), ∇_P φ) − (p, div_P φ) = (f, φ)` and `(div_P u, q) = (g, q)`.
//!
//! All closed forms are valid only on |x| = 1, so every method evaluates at the lifted point
//! x/|x| (the normally constant extension). On a discrete surface, pass the quadrature point
//! and compare against the lifted exact solution.

/// Parameters of the manufactured solution (variant A of docs/manufactured-solution.md).
///
/// `c` shifts the pressure (f → f − 2cν) and `d` the normal velocity
/// (f → f + (1 + 4/Re) d ν, g → g + 2d). Use `c ≠ 0`, `d ≠ 0` (e.g. 1, 1) so that the
/// constant pressure mode and a normal velocity with nonzero mean are exercised.
#[derive(Clone, Copy, Debug)]
pub struct Manufactured {
    /// Reynolds number Re (the viscous term is (2/Re)(σ(u), ∇_P φ)).
    pub re: f64,
    /// Additive pressure constant c.
    pub c: f64,
    /// Additive constant d of the normal velocity u·ν = x0 x2 + d.
    pub d: f64,
}

impl Default for Manufactured {
    /// The recommended test case: Re = 1, c = d = 1.
    fn default() -> Self {
        Self {
            re: 1.0,
            c: 1.0,
            d: 1.0,
        }
    }
}

/// Radial projection x/|x| onto the unit sphere.
fn lift(x: [f64; 3]) -> [f64; 3] {
    let r = (x[0] * x[0] + x[1] * x[1] + x[2] * x[2]).sqrt();
    [x[0] / r, x[1] / r, x[2] / r]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// Ambient gradient of ψ = x0 x1 x2 + x2.
fn grad_psi(y: [f64; 3]) -> [f64; 3] {
    [y[1] * y[2], y[0] * y[2], y[0] * y[1] + 1.0]
}

/// Ambient Hessian of ψ.
fn hess_psi(y: [f64; 3]) -> [[f64; 3]; 3] {
    [[0.0, y[2], y[1]], [y[2], 0.0, y[0]], [y[1], y[0], 0.0]]
}

/// Ambient gradient of χ = x0² x1.
fn grad_chi(y: [f64; 3]) -> [f64; 3] {
    [2.0 * y[0] * y[1], y[0] * y[0], 0.0]
}

/// Ambient Hessian of χ.
fn hess_chi(y: [f64; 3]) -> [[f64; 3]; 3] {
    [
        [2.0 * y[1], 2.0 * y[0], 0.0],
        [2.0 * y[0], 0.0, 0.0],
        [0.0, 0.0, 0.0],
    ]
}

impl Manufactured {
    /// Normal velocity u_n = x0 x2 + d at a point of S.
    fn normal_velocity(&self, y: [f64; 3]) -> f64 {
        y[0] * y[2] + self.d
    }

    /// Exact velocity u = x × ∇ψ + ∇χ − (x·∇χ) x + (x0 x2 + d) ν, evaluated at x/|x|.
    pub fn velocity(&self, x: [f64; 3]) -> [f64; 3] {
        let y = lift(x);
        let rot = cross(y, grad_psi(y));
        let gc = grad_chi(y);
        let yc = dot(y, gc);
        let un = self.normal_velocity(y);
        std::array::from_fn(|i| rot[i] + gc[i] - yc * y[i] + un * y[i])
    }

    /// Exact pressure p = x0 x1 + x2³ + c, evaluated at x/|x|.
    pub fn pressure(&self, x: [f64; 3]) -> f64 {
        let y = lift(x);
        y[0] * y[1] + y[2] * y[2] * y[2] + self.c
    }

    /// Right-hand side f = u − (2/Re) div_S σ(u) + ∇_S p + p H ν (H = −2), evaluated at x/|x|.
    pub fn force(&self, x: [f64; 3]) -> [f64; 3] {
        let [x0, x1, x2] = lift(x);
        let (c, d, re) = (self.c, self.d, self.re);
        let (x0s, x1s, x2s) = (x0 * x0, x1 * x1, x2 * x2);
        // (Re-independent part) + (part D_i)/Re with D_i = −2 (div_S σ(u))_i; closed forms
        // reduced with |x| = 1 (docs/manufactured-solution.md §5).
        let f0 = (-2.0 * c * x0 + d * x0 - 3.0 * x0s * x0 * x1 - 4.0 * x0s * x1
            + x0s * x2
            + x0 * x1s
            + 2.0 * x0 * x1
            - 5.0 * x0 * x2s * x2
            - x0 * x2s
            + 2.0 * x1)
            + (4.0 * d * x0 - 90.0 * x0s * x0 * x1
                + 10.0 * x0s * x0
                + 8.0 * x0s * x2
                + 20.0 * x0 * x1s
                + 52.0 * x0 * x1
                - 10.0 * x0
                - 2.0 * x2)
                / re;
        let f1 = (-2.0 * c * x1 + d * x1 - 3.0 * x0s * x1s - x0s * x1 + x0s - 4.0 * x0 * x1s
            + x0 * x1 * x2
            - 5.0 * x1 * x2s * x2
            + x1 * x2s)
            + (4.0 * d * x1 - 90.0 * x0s * x1s - 20.0 * x0s * x1 + 22.0 * x0s + 8.0 * x0 * x1 * x2
                - 10.0 * x1s * x1
                + 8.0 * x1s
                + 10.0 * x1
                - 4.0)
                / re;
        let f2 = (-2.0 * c * x2 + d * x2 - 3.0 * x0s * x1 * x2 + x0s * x2 - 4.0 * x0 * x1 * x2
            + x0 * x2s
            - x1s * x2
            - 5.0 * x2s * x2s
            + 3.0 * x2s)
            + (4.0 * d * x2 - 90.0 * x0s * x1 * x2 + 20.0 * x0s * x2 + 8.0 * x0 * x2s - 2.0 * x0
                + 8.0 * x1 * x2
                + 10.0 * x2s * x2
                - 10.0 * x2)
                / re;
        [f0, f1, f2]
    }

    /// Exact surface divergence g = div_P u = Δ_S χ + 2 u_n = 2d − 12 x0² x1 + 2 x0 x2 + 2 x1,
    /// evaluated at x/|x|.
    pub fn divergence(&self, x: [f64; 3]) -> f64 {
        let [x0, x1, x2] = lift(x);
        2.0 * self.d - 12.0 * x0 * x0 * x1 + 2.0 * x0 * x2 + 2.0 * x1
    }

    /// Exact surface gradient G(u) = ∇_S u at x/|x| (row i = ∇_S u_i, so G ν = 0).
    ///
    /// Computed as J(y) P(y), where J is the ambient Jacobian of the polynomial
    /// x × ∇ψ + ∇χ − (x·∇χ) x + (x0 x2 + d) x at y = x/|x|; the surface gradient does not
    /// depend on the extension used.
    pub fn velocity_gradient(&self, x: [f64; 3]) -> [[f64; 3]; 3] {
        let y = lift(x);
        let gp = grad_psi(y);
        let hp = hess_psi(y);
        let gc = grad_chi(y);
        let hc = hess_chi(y);
        let yc = dot(y, gc);
        let un = self.normal_velocity(y);
        let grad_un = [y[2], 0.0, y[0]];
        // ∂_k (x·∇χ) = (∇χ)_k + (Hχ x)_k
        let grad_yc: [f64; 3] = std::array::from_fn(|k| gc[k] + dot(hc[k], y));
        let mut jac = [[0.0; 3]; 3];
        for (k, ek) in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
            .into_iter()
            .enumerate()
        {
            // ∂_k (x × ∇ψ) = e_k × ∇ψ + x × (Hψ e_k)
            let dpsi_k = [hp[0][k], hp[1][k], hp[2][k]];
            let a = cross(ek, gp);
            let b = cross(y, dpsi_k);
            for i in 0..3 {
                let delta = ek[i];
                jac[i][k] = a[i] + b[i] + hc[i][k] - grad_yc[k] * y[i] - yc * delta
                    + grad_un[k] * y[i]
                    + un * delta;
            }
        }
        // G = J P
        let mut g = [[0.0; 3]; 3];
        for i in 0..3 {
            let jn = dot(jac[i], y);
            for j in 0..3 {
                g[i][j] = jac[i][j] - jn * y[j];
            }
        }
        g
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Gauss–Legendre nodes and weights on [−1, 1] by Newton iteration on P_n.
    fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
        let mut out = Vec::with_capacity(n);
        for i in 0..n {
            let mut t = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 0.0;
            for _ in 0..100 {
                // three-term recurrence: P_0 .. P_n and derivative
                let (mut p0, mut p1) = (1.0, t);
                for k in 2..=n {
                    let kf = k as f64;
                    let p2 = ((2.0 * kf - 1.0) * t * p1 - (kf - 1.0) * p0) / kf;
                    p0 = p1;
                    p1 = p2;
                }
                dp = n as f64 * (t * p1 - p0) / (t * t - 1.0);
                let dt = p1 / dp;
                t -= dt;
                if dt.abs() < 1e-16 {
                    break;
                }
            }
            out.push((t, 2.0 / ((1.0 - t * t) * dp * dp)));
        }
        out
    }

    /// Quadrature on the unit sphere: Gauss–Legendre in cos θ × trapezoid in azimuth.
    fn sphere_quadrature(n_theta: usize, n_phi: usize) -> Vec<([f64; 3], f64)> {
        let gl = gauss_legendre(n_theta);
        let mut q = Vec::with_capacity(n_theta * n_phi);
        for &(t, w) in &gl {
            let s = (1.0 - t * t).sqrt();
            for j in 0..n_phi {
                let phi = 2.0 * PI * j as f64 / n_phi as f64;
                q.push((
                    [s * phi.cos(), s * phi.sin(), t],
                    w * 2.0 * PI / n_phi as f64,
                ));
            }
        }
        q
    }

    fn integrate(f: impl Fn([f64; 3]) -> f64) -> f64 {
        sphere_quadrature(24, 48)
            .into_iter()
            .map(|(x, w)| w * f(x))
            .sum()
    }

    /// Deterministic pseudo-random points on S (and slightly off S, to exercise the lift).
    fn sample_points(n: usize) -> Vec<[f64; 3]> {
        let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| {
                let t = 2.0 * next() - 1.0;
                let phi = 2.0 * PI * next();
                let r = 1.0 + 0.2 * (next() - 0.5);
                let s = (1.0 - t * t).sqrt();
                [r * s * phi.cos(), r * s * phi.sin(), r * t]
            })
            .collect()
    }

    fn cases() -> [Manufactured; 3] {
        [
            Manufactured::default(),
            Manufactured {
                re: 0.25,
                c: 1.3,
                d: -0.7,
            },
            Manufactured {
                re: 7.0,
                c: 0.0,
                d: 0.0,
            },
        ]
    }

    fn projector(x: [f64; 3]) -> [[f64; 3]; 3] {
        let y = lift(x);
        std::array::from_fn(|i| std::array::from_fn(|j| f64::from(i == j) - y[i] * y[j]))
    }

    /// Central-difference Jacobian ∂_k F_i of an R^m-valued function of R³.
    fn fd_jacobian<const M: usize>(
        f: impl Fn([f64; 3]) -> [f64; M],
        x: [f64; 3],
        h: f64,
    ) -> [[f64; 3]; M] {
        let mut jac = [[0.0; 3]; M];
        for k in 0..3 {
            let mut xp = x;
            let mut xm = x;
            xp[k] += h;
            xm[k] -= h;
            let (fp, fm) = (f(xp), f(xm));
            for i in 0..M {
                jac[i][k] = (fp[i] - fm[i]) / (2.0 * h);
            }
        }
        jac
    }

    #[test]
    fn gauss_legendre_is_exact_for_polynomials() {
        let gl = gauss_legendre(10);
        let sum_w: f64 = gl.iter().map(|&(_, w)| w).sum();
        assert!((sum_w - 2.0).abs() < 1e-14);
        for k in 0..20 {
            let exact = if k % 2 == 0 {
                2.0 / (k as f64 + 1.0)
            } else {
                0.0
            };
            let q: f64 = gl.iter().map(|&(t, w)| w * t.powi(k)).sum();
            assert!((q - exact).abs() < 1e-14, "k = {k}: {q} vs {exact}");
        }
        let area = integrate(|_| 1.0);
        assert!((area - 4.0 * PI).abs() < 1e-12);
    }

    #[test]
    fn norms_match_reference() {
        let m = Manufactured::default();
        let nu = integrate(|x| dot(m.velocity(x), m.velocity(x))).sqrt();
        let np = integrate(|x| m.pressure(x).powi(2)).sqrt();
        let ig = integrate(|x| m.divergence(x));
        assert!((nu - 5.084370123185257).abs() < 1e-10, "||u|| = {nu}");
        assert!((np - 3.898631100446381).abs() < 1e-10, "||p|| = {np}");
        assert!((ig - 8.0 * PI).abs() < 1e-10, "int g = {ig}");
        // c = d = 0 values of the reference file
        let m0 = Manufactured {
            re: 1.0,
            c: 0.0,
            d: 0.0,
        };
        let nu0 = integrate(|x| dot(m0.velocity(x), m0.velocity(x))).sqrt();
        let np0 = integrate(|x| m0.pressure(x).powi(2)).sqrt();
        assert!((nu0 - 3.644783798139431).abs() < 1e-10, "||u|| = {nu0}");
        assert!((np0 - 1.622637927267999).abs() < 1e-10, "||p|| = {np0}");
        assert!(integrate(|x| m0.divergence(x)).abs() < 1e-12);
        // general c, d: ||u||² = 4π(37 + 35 d²)/35, ||p||² = 4π(22 + 105 c²)/105
        let m1 = cases()[1];
        let uu = integrate(|x| dot(m1.velocity(x), m1.velocity(x)));
        let pp = integrate(|x| m1.pressure(x).powi(2));
        let d2 = m1.d * m1.d;
        let c2 = m1.c * m1.c;
        assert!((uu - 4.0 * PI * (37.0 + 35.0 * d2) / 35.0).abs() < 1e-10);
        assert!((pp - 4.0 * PI * (22.0 + 105.0 * c2) / 105.0).abs() < 1e-10);
    }

    #[test]
    fn divergence_is_trace_of_gradient() {
        for m in cases() {
            for x in sample_points(50) {
                let g = m.velocity_gradient(x);
                let tr = g[0][0] + g[1][1] + g[2][2];
                assert!(
                    (tr - m.divergence(x)).abs() < 1e-12,
                    "{tr} vs {}",
                    m.divergence(x)
                );
            }
        }
    }

    #[test]
    fn gradient_rows_are_tangential() {
        for m in cases() {
            for x in sample_points(50) {
                let y = lift(x);
                for row in m.velocity_gradient(x) {
                    assert!(dot(row, y).abs() < 1e-13);
                }
            }
        }
    }

    #[test]
    fn normal_velocity_and_tangential_part() {
        // u·ν = x0 x2 + d, and u_T has the stated form (spot values at poles/equator)
        for m in cases() {
            for x in sample_points(20) {
                let y = lift(x);
                let un = dot(m.velocity(x), y);
                assert!((un - (y[0] * y[2] + m.d)).abs() < 1e-13);
            }
            // north pole: ∇ψ = (0, 0, 1), x × ∇ψ = 0, ∇χ = 0 → u = d ν
            let u = m.velocity([0.0, 0.0, 2.0]);
            assert!(u[0].abs() < 1e-15 && u[1].abs() < 1e-15 && (u[2] - m.d).abs() < 1e-15);
        }
    }

    #[test]
    fn velocity_gradient_matches_finite_differences() {
        let h = 1e-4;
        for m in cases() {
            for x in sample_points(30) {
                let y = lift(x);
                // normally constant extension evaluated around the lifted point
                let jac = fd_jacobian(|z| m.velocity(z), y, h);
                let p = projector(y);
                let g = m.velocity_gradient(x);
                for i in 0..3 {
                    for j in 0..3 {
                        let fd: f64 = (0..3).map(|k| jac[i][k] * p[k][j]).sum();
                        assert!(
                            (fd - g[i][j]).abs() < 1e-6,
                            "G[{i}][{j}]: {fd} vs {}",
                            g[i][j]
                        );
                    }
                }
            }
        }
    }

    /// f rebuilt from the strong form u − (2/Re) div_S σ(u) + ∇_S p + p H ν, with div_S σ, ∇_S p and
    /// H = −div_S ν by central differences of the normally constant extensions.
    #[test]
    fn force_matches_strong_form_by_finite_differences() {
        let h = 1e-4;
        for m in cases() {
            for x in sample_points(30) {
                let y = lift(x);
                let p = projector(y);
                let sigma_flat = |z: [f64; 3]| -> [f64; 9] {
                    let g = m.velocity_gradient(z);
                    let pz = projector(z);
                    // ∇_P u = P G
                    let gp: [[f64; 3]; 3] = std::array::from_fn(|i| {
                        std::array::from_fn(|j| (0..3).map(|k| pz[i][k] * g[k][j]).sum())
                    });
                    std::array::from_fn(|a| 0.5 * (gp[a / 3][a % 3] + gp[a % 3][a / 3]))
                };
                let dsig = fd_jacobian(sigma_flat, y, h);
                // (div_S σ)_i = Σ_j (∇σ_ij P)_j
                let div_sigma: [f64; 3] = std::array::from_fn(|i| {
                    (0..3)
                        .map(|j| (0..3).map(|k| dsig[3 * i + j][k] * p[k][j]).sum::<f64>())
                        .sum()
                });
                let dp = fd_jacobian(|z| [m.pressure(z)], y, h);
                let grad_p: [f64; 3] =
                    std::array::from_fn(|j| (0..3).map(|k| dp[0][k] * p[k][j]).sum());
                let dnu = fd_jacobian(lift, y, h);
                let mean_curv = -(0..3)
                    .map(|i| (0..3).map(|k| dnu[i][k] * p[k][i]).sum::<f64>())
                    .sum::<f64>();
                assert!((mean_curv + 2.0).abs() < 1e-7, "H = {mean_curv}");
                let u = m.velocity(x);
                let pr = m.pressure(x);
                let f = m.force(x);
                // O(h²) ≈ 2e-7 error of the FD div_S σ, amplified by 2/Re
                let tol = 1e-6 * (1.0 + 2.0 / m.re);
                for i in 0..3 {
                    let fd = u[i] - 2.0 / m.re * div_sigma[i] + grad_p[i] + pr * mean_curv * y[i];
                    assert!((fd - f[i]).abs() < tol, "f[{i}]: {fd} vs {}", f[i]);
                }
                // g by finite differences of u as well
                let du = fd_jacobian(|z| m.velocity(z), y, h);
                let div_fd: f64 = (0..3)
                    .map(|i| (0..3).map(|k| du[i][k] * p[k][i]).sum::<f64>())
                    .sum();
                assert!((div_fd - m.divergence(x)).abs() < 1e-6);
            }
        }
    }

    /// Weak form with test functions whose surface derivatives are exact:
    /// φ = e_k (G(φ) = 0) gives ∫ u_k = ∫ f_k; φ = ν (∇_P ν = P, div_P ν = 2) gives
    /// ∫ u·ν + (2/Re) ∫ div_P u − 2 ∫ p = ∫ f·ν. Both hold only with the pHν term and the
    /// normal part of div_S σ in f.
    #[test]
    fn weak_form_with_simple_test_functions() {
        for m in cases() {
            for k in 0..3 {
                let lhs = integrate(|x| m.velocity(x)[k]);
                let rhs = integrate(|x| m.force(x)[k]);
                assert!((lhs - rhs).abs() < 1e-11, "phi = e_{k}: {lhs} vs {rhs}");
            }
            let lhs = integrate(|x| {
                let y = lift(x);
                dot(m.velocity(x), y) + 2.0 / m.re * m.divergence(x) - 2.0 * m.pressure(x)
            });
            let rhs = integrate(|x| dot(m.force(x), lift(x)));
            assert!((lhs - rhs).abs() < 1e-10, "phi = nu: {lhs} vs {rhs}");
        }
    }

    #[test]
    fn evaluation_is_radially_constant() {
        let m = cases()[1];
        for x in sample_points(10) {
            let y = lift(x);
            let a = m.force(x);
            let b = m.force(y);
            for i in 0..3 {
                assert!((a[i] - b[i]).abs() < 1e-13);
            }
            assert!((m.pressure(x) - m.pressure(y)).abs() < 1e-15);
        }
    }
}
