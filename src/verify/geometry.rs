//! Geometry convergence on the unit sphere and the perturbed sphere (issue: foundation).

use crate::fe::geometry::{dot, norm, ElementGeometry, QuadPointGeometry, ReferenceElement};
use crate::mesh::builtin::{icosphere, perturbed_radius, ExactSurface, PERTURBATION};
use crate::mesh::Surface;
use crate::scheme::curvature::{discrete_mean_curvature, CurvatureError};
use serde::Serialize;

/// Errors of one refinement level (area, volume, normal, shape operator, mean curvature).
#[derive(Clone, Debug, Serialize)]
pub struct GeometryLevel {
    /// Icosphere level.
    pub level: usize,
    /// Order k.
    pub order: usize,
    /// Mesh size h.
    pub h: f64,
    /// Triangles.
    pub triangles: usize,
    /// |area − exact|.
    pub area_error: f64,
    /// |volume − exact|.
    pub volume_error: f64,
    /// ‖ν − ν_exact‖_{L²} (unit sphere only, else NaN).
    pub normal_error: f64,
    /// ‖B + P‖_{L²} (unit sphere only, else NaN).
    pub shape_error: f64,
    /// ‖H_h − H‖_{L²} for the discrete H (H = −2 on the unit sphere).
    pub curvature_error: f64,
}

/// Exact area and volume of the perturbed sphere, by a tensor Gauss–Legendre (polar angle ψ)
/// × trapezoid (azimuth θ, spectrally accurate for periodic integrands) quadrature of the
/// parametrization X(θ, ψ) = r(θ, ψ) X_S(θ, ψ) itself, with analytic derivatives:
/// |S| = ∫∫ |X_θ × X_ψ| dθ dψ, |Ω| = (1/3) ∫∫ X · (X_ψ × X_θ) dθ dψ (outward).
pub fn perturbed_sphere_exact(n_psi: usize, n_theta: usize) -> (f64, f64) {
    let (gx, gw) = crate::fe::quadrature::gauss_legendre_01(n_psi);
    let pi = std::f64::consts::PI;
    let r0 = PERTURBATION;
    let mut area = 0.0;
    let mut vol = 0.0;
    for (s, w) in gx.iter().zip(&gw) {
        let psi = pi * s;
        let wpsi = pi * w;
        for j in 0..n_theta {
            let th = 2.0 * pi * j as f64 / n_theta as f64;
            let wth = 2.0 * pi / n_theta as f64;
            let r = 1.0 + r0 * th.cos() * (3.0 * psi).sin();
            let r_th = -r0 * th.sin() * (3.0 * psi).sin();
            let r_psi = 3.0 * r0 * th.cos() * (3.0 * psi).cos();
            let xs = [psi.sin() * th.cos(), psi.sin() * th.sin(), psi.cos()];
            let xs_th = [-psi.sin() * th.sin(), psi.sin() * th.cos(), 0.0];
            let xs_psi = [psi.cos() * th.cos(), psi.cos() * th.sin(), -psi.sin()];
            let x = [r * xs[0], r * xs[1], r * xs[2]];
            let x_th = [
                r_th * xs[0] + r * xs_th[0],
                r_th * xs[1] + r * xs_th[1],
                r_th * xs[2] + r * xs_th[2],
            ];
            let x_psi = [
                r_psi * xs[0] + r * xs_psi[0],
                r_psi * xs[1] + r * xs_psi[1],
                r_psi * xs[2] + r * xs_psi[2],
            ];
            let n = crate::fe::geometry::cross(x_psi, x_th);
            area += wpsi * wth * norm(n);
            vol += wpsi * wth * dot(x, n) / 3.0;
        }
    }
    debug_assert!(perturbed_radius([1.0, 0.0, 0.0]).is_finite());
    (area, vol)
}

/// Errors on the unit sphere at one level and order.
pub fn sphere_level(level: usize, k: usize) -> Result<GeometryLevel, CurvatureError> {
    let s = Surface::new(
        "sphere",
        icosphere(level),
        k,
        Some(ExactSurface::UnitSphere),
    );
    let re = ReferenceElement::new(k);
    let pi = std::f64::consts::PI;
    let (mut a, mut v, mut en, mut eb) = (0.0, 0.0, 0.0, 0.0);
    let mut nodes = Vec::new();
    for e in 0..s.n_cells() {
        s.cell_nodes(e, &mut nodes);
        let geo = ElementGeometry::compute(&re, &nodes)
            .ok_or(crate::assembly::scalar::DegenerateElement { element: e })?;
        for g in &geo.points {
            a += g.da;
            v += g.da * dot(g.x, g.normal) / 3.0;
            let r = norm(g.x);
            let ex = [g.x[0] / r, g.x[1] / r, g.x[2] / r];
            let d = [
                g.normal[0] - ex[0],
                g.normal[1] - ex[1],
                g.normal[2] - ex[2],
            ];
            en += g.da * dot(d, d);
            let mut bp = 0.0;
            for i in 0..3 {
                for j in 0..3 {
                    let t = g.shape_operator[i][j] + g.projection[i][j];
                    bp += t * t;
                }
            }
            eb += g.da * bp;
        }
    }
    let curvature_error = discrete_curvature_error(&s, &re, |_| -2.0)?;
    Ok(GeometryLevel {
        level,
        order: k,
        h: s.mesh_size(),
        triangles: s.n_cells(),
        area_error: (a - 4.0 * pi).abs(),
        volume_error: (v - 4.0 * pi / 3.0).abs(),
        normal_error: en.sqrt(),
        shape_error: eb.sqrt(),
        curvature_error,
    })
}

/// Level-set function of the perturbed sphere, F(x) = |x| − r(x/|x|) with
/// r(s) = 1 + r₀ s_x (4 s_z² − 1): cos θ sin 3ψ = s_x (4 s_z² − 1) is a polynomial in the
/// unit vector s, so F is smooth away from the origin (no pole singularity of (θ, ψ)).
fn perturbed_level_set(x: [f64; 3]) -> f64 {
    let r = norm(x);
    let (sx, sz) = (x[0] / r, x[2] / r);
    r - 1.0 - PERTURBATION * sx * (4.0 * sz * sz - 1.0)
}

/// Exact mean curvature H = tr B = −div(∇F/|∇F|) of the perturbed sphere (method §3's sign:
/// −2 on the unit sphere) at the level set of F through x, from central differences of F:
/// H = −(|∇F|² ΔF − ∇Fᵀ(∇²F)∇F)/|∇F|³. The step δ = 1e−4 gives a truncation error
/// O(δ²) ≈ 1e−8 and a round-off error O(ε/δ²) ≈ 1e−8, far below the errors measured.
pub fn perturbed_sphere_mean_curvature(x: [f64; 3]) -> f64 {
    let d = 1e-4;
    // F at x + s_i e_i + s_j e_j (i = j allowed: then a step 2δ for the diagonal).
    let off = |i: usize, si: f64, j: usize, sj: f64| {
        let mut y = x;
        y[i] += si;
        y[j] += sj;
        perturbed_level_set(y)
    };
    let mut g = [0.0; 3];
    let mut hess = [[0.0; 3]; 3];
    for i in 0..3 {
        g[i] = (off(i, d, i, 0.0) - off(i, -d, i, 0.0)) / (2.0 * d);
        for j in 0..=i {
            hess[i][j] = (off(i, d, j, d) - off(i, d, j, -d) - off(i, -d, j, d)
                + off(i, -d, j, -d))
                / (4.0 * d * d);
            hess[j][i] = hess[i][j];
        }
    }
    let gn2 = dot(g, g);
    let lap = hess[0][0] + hess[1][1] + hess[2][2];
    let mut ghg = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            ghg += g[i] * hess[i][j] * g[j];
        }
    }
    -(gn2 * lap - ghg) / gn2.powf(1.5)
}

/// ∫ f(H_h, point) over the surface, with H_h the scheme's discrete H (the (N)+(K) system
/// with u = 0) interpolated to each quadrature point.
pub fn integrate_discrete_h(
    s: &Surface,
    re: &ReferenceElement,
    f: impl Fn(f64, &QuadPointGeometry) -> f64,
) -> Result<f64, CurvatureError> {
    let h_nodal = discrete_mean_curvature(s, re)?;
    let mut sum = 0.0;
    let nl = re.n_nodes();
    let mut nodes = Vec::new();
    for e in 0..s.n_cells() {
        s.cell_nodes(e, &mut nodes);
        let geo = ElementGeometry::compute(re, &nodes)
            .ok_or(crate::assembly::scalar::DegenerateElement { element: e })?;
        let cell = s.velocity.cell(e);
        for (q, g) in geo.points.iter().enumerate() {
            let hq: f64 = (0..nl)
                .map(|j| re.evals[q].values[j] * h_nodal[cell[j]])
                .sum();
            sum += g.da * f(hq, g);
        }
    }
    Ok(sum)
}

/// ‖H_h − H‖_{L²(S_h)} of the scheme's discrete H against the exact mean curvature at each
/// quadrature point.
fn discrete_curvature_error(
    s: &Surface,
    re: &ReferenceElement,
    exact: impl Fn([f64; 3]) -> f64,
) -> Result<f64, CurvatureError> {
    Ok(integrate_discrete_h(s, re, |hq, g| (hq - exact(g.x)).powi(2))?.sqrt())
}

/// Area, volume and discrete-H errors on the perturbed sphere at one level and order
/// (`None` for an inverted element or a singular curvature system).
pub fn perturbed_level(level: usize, k: usize, exact: (f64, f64)) -> Option<GeometryLevel> {
    let s = Surface::new(
        "perturbed-sphere",
        icosphere(level),
        k,
        Some(ExactSurface::PerturbedSphere),
    );
    let re = ReferenceElement::new(k);
    let (a, v) = crate::measure::area_volume(&s, &re)?;
    let curvature_error =
        discrete_curvature_error(&s, &re, perturbed_sphere_mean_curvature).ok()?;
    Some(GeometryLevel {
        level,
        order: k,
        h: s.mesh_size(),
        triangles: s.n_cells(),
        area_error: (a - exact.0).abs(),
        volume_error: (v - exact.1).abs(),
        normal_error: f64::NAN,
        shape_error: f64::NAN,
        curvature_error,
    })
}
