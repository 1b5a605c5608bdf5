//! Distance from a point to a curved P_k surface: the closest point on the union of the
//! curved triangles X_T(ξ) = Σ_a φ_a(ξ) x_a.
//!
//! It measures how far apart two discrete surfaces are independently of where their nodes
//! sit on them. BGN's equation (K) moves nodes tangentially by amounts that depend on the
//! step count, so comparing two runs node by node mixes that reparametrization into the
//! shape error; the distance of one run's nodes to the other's surface does not.
//! Hand-written: geometry crates offer closest points on flat triangles, not on curved
//! Lagrange ones.

use std::collections::HashMap;

use crate::fe::basis::LagrangeBasis;
use crate::fe::geometry::{dot, Vec3};
use crate::mesh::Surface;

/// A curved P_k surface prepared for closest-point queries: a uniform grid of its nodes and,
/// for every node, the triangles that hold it.
pub struct SurfaceDistance<'a> {
    surface: &'a Surface,
    basis: LagrangeBasis,
    cell: f64,
    grid: HashMap<[i64; 3], Vec<usize>>,
    node_cells: Vec<Vec<usize>>,
    /// Largest distance between two nodes of one triangle.
    diameter: f64,
}

impl<'a> SurfaceDistance<'a> {
    /// Builds the search structures for `surface` (O(nodes)).
    pub fn new(surface: &'a Surface) -> Self {
        let mut node_cells = vec![Vec::new(); surface.nodes.len()];
        let mut diameter: f64 = 0.0;
        for t in 0..surface.n_cells() {
            let cell = surface.velocity.cell(t);
            for &a in cell {
                node_cells[a].push(t);
                for &b in cell {
                    diameter = diameter.max(dist(surface.nodes[a], surface.nodes[b]));
                }
            }
        }
        let cell = diameter.max(f64::MIN_POSITIVE);
        let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
        for (i, &x) in surface.nodes.iter().enumerate() {
            grid.entry(key(x, cell)).or_default().push(i);
        }
        Self {
            surface,
            basis: LagrangeBasis::new(surface.order()),
            cell,
            grid,
            node_cells,
            diameter,
        }
    }

    /// Nodes within `r` of `p`.
    fn nodes_within(&self, p: Vec3, r: f64) -> Vec<usize> {
        let k = key(p, self.cell);
        let n = (r / self.cell).ceil() as i64;
        let mut out = Vec::new();
        for i in -n..=n {
            for j in -n..=n {
                for l in -n..=n {
                    if let Some(v) = self.grid.get(&[k[0] + i, k[1] + j, k[2] + l]) {
                        out.extend(
                            v.iter()
                                .copied()
                                .filter(|&a| dist(self.surface.nodes[a], p) <= r),
                        );
                    }
                }
            }
        }
        out
    }

    /// Distance from `p` to the surface.
    pub fn distance(&self, p: Vec3) -> f64 {
        // The nearest node bounds the distance by d; the closest point lies in a triangle
        // with a node within d + diameter of p.
        let mut r = self.cell;
        let d = loop {
            let near = self.nodes_within(p, r);
            if let Some(d) = near
                .iter()
                .map(|&a| dist(self.surface.nodes[a], p))
                .min_by(f64::total_cmp)
            {
                break d;
            }
            if self.surface.nodes.is_empty() {
                return f64::INFINITY;
            }
            r *= 2.0;
        };
        let mut cells: Vec<usize> = self
            .nodes_within(p, d + self.diameter)
            .iter()
            .flat_map(|&a| self.node_cells[a].iter().copied())
            .collect();
        cells.sort_unstable();
        cells.dedup();
        let mut nodes = Vec::new();
        cells
            .iter()
            .map(|&t| {
                self.surface.cell_nodes(t, &mut nodes);
                self.triangle_distance(&nodes, p)
            })
            .fold(d, f64::min)
    }

    /// Distance from `p` to one curved triangle.
    fn triangle_distance(&self, nodes: &[Vec3], p: Vec3) -> f64 {
        closest_on_curved_triangle(&self.basis, nodes, p).0
    }
}

/// The closest point to `p` on one curved triangle X(ξ) = Σ_a φ_a(ξ) x_a (`nodes` in the
/// basis' order): projected Gauss–Newton on min_ξ |X(ξ) − p|² over the reference triangle,
/// started at its centroid. Returns the distance and the ξ where it was reached.
pub(crate) fn closest_on_curved_triangle(
    basis: &LagrangeBasis,
    nodes: &[Vec3],
    p: Vec3,
) -> (f64, [f64; 2]) {
    let mut xi = [1.0 / 3.0, 1.0 / 3.0];
    let mut best = (f64::INFINITY, xi);
    for _ in 0..30 {
        let ev = basis.eval(xi);
        let (mut x, mut a1, mut a2) = ([0.0; 3], [0.0; 3], [0.0; 3]);
        for (a, n) in nodes.iter().enumerate() {
            for c in 0..3 {
                x[c] += ev.values[a] * n[c];
                a1[c] += ev.grads[a][0] * n[c];
                a2[c] += ev.grads[a][1] * n[c];
            }
        }
        let r = [x[0] - p[0], x[1] - p[1], x[2] - p[2]];
        let d = dot(r, r).sqrt();
        if d < best.0 {
            best = (d, xi);
        }
        let (g11, g12, g22) = (dot(a1, a1), dot(a1, a2), dot(a2, a2));
        let det = g11 * g22 - g12 * g12;
        if det <= 0.0 {
            break;
        }
        let (b1, b2) = (-dot(a1, r), -dot(a2, r));
        let step = [(g22 * b1 - g12 * b2) / det, (g11 * b2 - g12 * b1) / det];
        let next = clamp_to_triangle([xi[0] + step[0], xi[1] + step[1]]);
        let moved = (next[0] - xi[0]).abs() + (next[1] - xi[1]).abs();
        xi = next;
        if moved < 1e-15 {
            break;
        }
    }
    best
}

/// Euclidean projection onto the reference triangle ξ₁, ξ₂ ≥ 0, ξ₁ + ξ₂ ≤ 1.
fn clamp_to_triangle(xi: [f64; 2]) -> [f64; 2] {
    let [x, y] = xi;
    if x >= 0.0 && y >= 0.0 && x + y <= 1.0 {
        return xi;
    }
    // Closest point on each edge; the projection is the nearest of the three.
    let seg = |a: [f64; 2], b: [f64; 2]| {
        let d = [b[0] - a[0], b[1] - a[1]];
        let s =
            (((x - a[0]) * d[0] + (y - a[1]) * d[1]) / (d[0] * d[0] + d[1] * d[1])).clamp(0.0, 1.0);
        [a[0] + s * d[0], a[1] + s * d[1]]
    };
    let (o, e1, e2) = ([0.0, 0.0], [1.0, 0.0], [0.0, 1.0]);
    [seg(o, e1), seg(e1, e2), seg(e2, o)]
        .into_iter()
        .min_by(|a, b| {
            let da = (a[0] - x).powi(2) + (a[1] - y).powi(2);
            let db = (b[0] - x).powi(2) + (b[1] - y).powi(2);
            da.total_cmp(&db)
        })
        .unwrap_or(xi)
}

fn dist(a: Vec3, b: Vec3) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn key(x: Vec3, cell: f64) -> [i64; 3] {
    [
        (x[0] / cell).floor() as i64,
        (x[1] / cell).floor() as i64,
        (x[2] / cell).floor() as i64,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::load_surface;

    /// Nodes lie on their own surface (distance 0 to round-off). A point at radius 1 + δ
    /// lies |δ| from the exact unit sphere, and the P2 surface is within O(h³) of it, so the
    /// computed distance must be |δ| to within h³; a search that missed the right triangle
    /// would return a node distance of order h instead.
    #[test]
    fn distance_to_sphere_mesh() {
        let (s, _) = load_surface("sphere:3", 2).expect("sphere");
        let sd = SurfaceDistance::new(&s);
        for &x in s.nodes.iter().step_by(37) {
            assert!(sd.distance(x) < 1e-12, "node on its own surface");
        }
        let h = s.mesh_size();
        for &(th, ph) in &[(0.3, 0.1), (1.2, 2.0), (2.5, -1.0), (1.57, 3.1)] {
            let u: Vec3 = [
                f64::sin(th) * f64::cos(ph),
                f64::sin(th) * f64::sin(ph),
                f64::cos(th),
            ];
            for &delta in &[0.0, 0.01, -0.02] {
                let p = [
                    u[0] * (1.0 + delta),
                    u[1] * (1.0 + delta),
                    u[2] * (1.0 + delta),
                ];
                let d = sd.distance(p);
                assert!(
                    (d - f64::abs(delta)).abs() < h.powi(3),
                    "distance {d} for offset {delta}"
                );
            }
        }
    }
}
