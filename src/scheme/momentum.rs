//! Holding the linear and angular momentum of a closed surface (method §5, *Momentum*):
//! after each step, u loses the rigid motion a + ω × (x − c) that takes ∫u and ∫x × u back
//! to their initial values.
//!
//! The continuous model conserves both: the pressure, viscous, bending and λ forces have no
//! net force and no net torque on a closed surface, and a rigid motion has σ(u) = 0, so
//! viscosity never damps one. The discrete step conserves neither exactly (the bending
//! force of H ∈ V_k, which is not the curvature of S^n, and the mass integrals taken on
//! S^n for a u that then lives on S^{n+1}), and what it makes accumulates: on bunny:5k at
//! the stability cap, 58 % of the kinetic energy ½∫|u|² at t = 0.19 is a rigid translation
//! and rotation, 94 % at t = 0.33 at twice the cap (docs/results/adaptive.md, session 17).
//!
//! The rigid fields are in V_k³ exactly (x is the P_k map, so a + ω × (x − c) is its nodal
//! interpolant), div_P of one vanishes (tr(P W) = 0 for W skew) and ∫ (a + ω × x)·ν = 0 on a
//! closed surface, so the correction keeps (D) and the volume constraint as the step left
//! them. It is the L² projection onto {∫u = P⁰, ∫x × u = L⁰}: from rest it removes exactly
//! the rigid part of u, and ½∫|u|² (E_total's kinetic part; E_kin is it over Re) falls by
//! ½‖a + ω × (x − c)‖².

use crate::assembly::scalar::DegenerateElement;
use crate::fe::geometry::{cross, ElementGeometry, ReferenceElement, Vec3};
use crate::mesh::Surface;
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

/// Linear and angular momentum: ∫ u and ∫ x × u (about the origin); the values of a state
/// are in its [`Diagnostics`](super::Diagnostics) (`momentum`, `angular_momentum`).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Momenta {
    /// ∫ u.
    pub linear: Vec3,
    /// ∫ x × u.
    pub angular: Vec3,
}

/// The integrals the projection needs, summed in element order.
#[derive(Clone, Copy, Default)]
struct Moments {
    area: f64,
    x: Vec3,
    xx: [[f64; 3]; 3],
    p: Vec3,
    l: Vec3,
}

fn moments(
    surface: &Surface,
    re: &ReferenceElement,
    u: &[Vec3],
) -> Result<Moments, DegenerateElement> {
    let nl = re.n_nodes();
    let parts: Result<Vec<Moments>, DegenerateElement> = (0..surface.n_cells())
        .into_par_iter()
        .map_init(Vec::new, |nodes, e| {
            surface.cell_nodes(e, nodes);
            let geo =
                ElementGeometry::compute(re, nodes).ok_or(DegenerateElement { element: e })?;
            let cell = surface.velocity.cell(e);
            let mut m = Moments::default();
            for (q, g) in geo.points.iter().enumerate() {
                let phi = &re.evals[q].values;
                let mut uq = [0.0; 3];
                for a in 0..nl {
                    for c in 0..3 {
                        uq[c] += phi[a] * u[cell[a]][c];
                    }
                }
                let xu = cross(g.x, uq);
                m.area += g.da;
                for i in 0..3 {
                    m.x[i] += g.da * g.x[i];
                    m.p[i] += g.da * uq[i];
                    m.l[i] += g.da * xu[i];
                    for j in 0..3 {
                        m.xx[i][j] += g.da * g.x[i] * g.x[j];
                    }
                }
            }
            Ok(m)
        })
        .collect();
    // Added in element order: the same sum whatever the thread count.
    Ok(parts?.iter().fold(Moments::default(), |mut s, m| {
        s.area += m.area;
        for i in 0..3 {
            s.x[i] += m.x[i];
            s.p[i] += m.p[i];
            s.l[i] += m.l[i];
            for j in 0..3 {
                s.xx[i][j] += m.xx[i][j];
            }
        }
        s
    }))
}

/// ½‖r‖² for the rigid part r of `u` (its L² projection onto the fields a + ω × (x − c)):
/// the kinetic energy that a rigid translation and rotation carry, ½(|S| |a|² + ωᵀ J ω).
pub fn rigid_kinetic_energy(
    surface: &Surface,
    re: &ReferenceElement,
    u: &[Vec3],
) -> Result<f64, DegenerateElement> {
    let m = moments(surface, re, u)?;
    let r = rigid_part(&m, &Momenta::default())?;
    Ok(0.5 * (m.area * r.a.norm_squared() + r.omega.dot(&(r.j * r.omega))))
}

/// A rigid motion a + ω × (x − c), with the inertia tensor J it was solved with.
struct Rigid {
    a: Vector3<f64>,
    omega: Vector3<f64>,
    j: Matrix3<f64>,
}

/// The rigid motion that takes the momenta `m` to `target`.
fn rigid_part(m: &Moments, target: &Momenta) -> Result<Rigid, DegenerateElement> {
    let c = Vector3::from(m.x) / m.area;
    let a = (Vector3::from(m.p) - Vector3::from(target.linear)) / m.area;
    // ∫ (x − c)(x − c)ᵀ = ∫ x xᵀ − |S| c cᵀ.
    let second = Matrix3::from_fn(|i, j| m.xx[i][j]) - m.area * c * c.transpose();
    let j = Matrix3::identity() * second.trace() - second;
    // ∫ x × (a + ω × (x − c)) = |S| c × a + J ω.
    let rhs = Vector3::from(m.l) - Vector3::from(target.angular) - m.area * c.cross(&a);
    let omega = j
        .cholesky()
        .ok_or(DegenerateElement { element: 0 })?
        .solve(&rhs);
    Ok(Rigid { a, omega, j })
}

/// Subtracts from `u` the rigid motion a + ω × (x − c) (c the area centroid) that brings
/// its momenta to `target`, and returns (a, ω). The 3 × 3 inertia tensor
/// J = ∫ (|x − c|² I − (x − c) ⊗ (x − c)) is positive definite on any surface that is not
/// a segment, so the solve cannot fail on a closed surface; a singular J is reported as
/// element 0 degenerate.
pub fn hold_momenta(
    surface: &Surface,
    re: &ReferenceElement,
    u: &mut [Vec3],
    target: &Momenta,
) -> Result<(Vec3, Vec3), DegenerateElement> {
    let m = moments(surface, re, u)?;
    let r = rigid_part(&m, target)?;
    let c = [m.x[0] / m.area, m.x[1] / m.area, m.x[2] / m.area];
    let (a, omega): (Vec3, Vec3) = (r.a.into(), r.omega.into());
    for (ug, x) in u.iter_mut().zip(&surface.nodes) {
        let r = cross(omega, [x[0] - c[0], x[1] - c[1], x[2] - c[2]]);
        for i in 0..3 {
            ug[i] -= a[i] + r[i];
        }
    }
    Ok((a, omega))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::geometry::{dot, norm};

    fn energy(surface: &Surface, re: &ReferenceElement, u: &[Vec3]) -> f64 {
        let state = crate::scheme::State {
            u: u.to_vec(),
            h: vec![0.0; u.len()],
            ..Default::default()
        };
        crate::scheme::diagnostics(surface, re, &state, 1.0, 1.0)
            .map(|d| d.e_kinetic)
            .unwrap_or(f64::NAN)
    }

    /// ∫u and ∫x × u as the diagnostics report them.
    fn momenta(surface: &Surface, re: &ReferenceElement, u: &[Vec3]) -> Momenta {
        let state = crate::scheme::State {
            u: u.to_vec(),
            h: vec![0.0; u.len()],
            ..Default::default()
        };
        let d = crate::scheme::diagnostics(surface, re, &state, 1.0, 1.0).expect("valid surface");
        Momenta {
            linear: d.momentum,
            angular: d.angular_momentum,
        }
    }

    fn normal_flux(surface: &Surface, re: &ReferenceElement, u: &[Vec3]) -> f64 {
        let mut s = 0.0;
        let mut nodes = Vec::new();
        for e in 0..surface.n_cells() {
            surface.cell_nodes(e, &mut nodes);
            let geo = ElementGeometry::compute(re, &nodes).expect("valid element");
            let cell = surface.velocity.cell(e);
            for (q, g) in geo.points.iter().enumerate() {
                let phi = &re.evals[q].values;
                for (a, &n) in cell.iter().enumerate() {
                    s += g.da * phi[a] * dot(u[n], g.normal);
                }
            }
        }
        s
    }

    /// On a non-symmetric curved surface with an arbitrary smooth u: the momenta land on
    /// the targets, ∫u·ν and ‖div_P u‖ are unchanged (the rigid fields are in the kernel of
    /// both), and from zero targets E_kin(u) = E_kin(u − r) + E_kin(r) (r is the L²
    /// projection onto the rigid fields) — all to round-off, since each is an identity of
    /// the discrete spaces.
    #[test]
    fn the_projection_removes_the_rigid_part_and_nothing_else() {
        let (surface, _) =
            crate::mesh::load::load_surface("perturbed-sphere:2", 2).expect("built-in mesh");
        let re = ReferenceElement::new(2);
        let u0: Vec<Vec3> = surface
            .nodes
            .iter()
            .map(|x| {
                [
                    0.3 + x[1] * x[2] + (2.0 * x[0]).sin(),
                    -0.2 + x[0] * x[0] - 0.5 * x[2],
                    0.1 + (x[0] * x[1]).cos() + 0.7 * x[1],
                ]
            })
            .collect();
        let div = |u: &[Vec3]| {
            crate::scheme::step::divergence_error(&surface, &re, u)
                .expect("valid surface")
                .0
        };
        let scale = u0.iter().map(|v| norm(*v)).fold(0.0, f64::max);
        let area = crate::measure::surface_area(&surface, &re);
        let eps = 1e-12 * scale * area;
        let before = momenta(&surface, &re, &u0);
        assert!(norm(before.linear) > 0.1 * scale * area, "{before:?}");
        assert!(norm(before.angular) > 0.01 * scale * area, "{before:?}");
        let mut u = u0.clone();
        hold_momenta(&surface, &re, &mut u, &Momenta::default()).expect("valid surface");
        let after = momenta(&surface, &re, &u);
        for i in 0..3 {
            assert!(after.linear[i].abs() < eps, "∫u = {:?}", after.linear);
            assert!(after.angular[i].abs() < eps, "∫x×u = {:?}", after.angular);
        }
        assert!(
            (div(&u) - div(&u0)).abs() < 1e-12 * div(&u0),
            "‖div_P u‖ changed"
        );
        let f0 = normal_flux(&surface, &re, &u0);
        assert!(
            (normal_flux(&surface, &re, &u) - f0).abs() < eps,
            "∫u·ν changed"
        );
        let r: Vec<Vec3> = u0
            .iter()
            .zip(&u)
            .map(|(a, b)| [a[0] - b[0], a[1] - b[1], a[2] - b[2]])
            .collect();
        let (e0, e1, er) = (
            energy(&surface, &re, &u0),
            energy(&surface, &re, &u),
            energy(&surface, &re, &r),
        );
        assert!(er > 1e-3 * e0, "a rigid part was removed: {er} of {e0}");
        assert!((e0 - e1 - er).abs() < 1e-12 * e0, "{e0} ≠ {e1} + {er}");
        let rigid = rigid_kinetic_energy(&surface, &re, &u0).expect("valid surface");
        assert!(
            (rigid - er).abs() < 1e-12 * e0,
            "rigid energy {rigid} ≠ {er}"
        );
        // Targets other than zero are met too (a rotating body keeps its L).
        let target = Momenta {
            linear: [0.1, -0.2, 0.3],
            angular: [0.05, 0.4, -0.1],
        };
        hold_momenta(&surface, &re, &mut u, &target).expect("valid surface");
        let hit = momenta(&surface, &re, &u);
        for i in 0..3 {
            assert!((hit.linear[i] - target.linear[i]).abs() < eps, "{hit:?}");
            assert!((hit.angular[i] - target.angular[i]).abs() < eps, "{hit:?}");
        }
    }
}
