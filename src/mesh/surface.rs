//! The curved P_k surface: a validated triangulation with its P_k geometry nodes and the
//! P_k / P_{k−1} numberings of the Taylor–Hood spaces.

use super::builtin::ExactSurface;
use super::lagrange::{number_nodes, Numbering};
use super::TriMesh;
use crate::fe::geometry::{norm, Vec3};

/// Where the higher-order nodes of a mesh without a known exact surface are placed.
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    serde::Serialize,
    serde::Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum Lifting {
    /// On the flat triangles (method §2 default): all curvature sits in the kinks.
    #[default]
    Flat,
    /// On the curved PN triangle of Vlachos et al. (2001, "Curved PN triangles"), a cubic
    /// Bézier patch fixed by the vertices and their area-weighted normals. Edge curves depend
    /// only on the edge's two vertices and normals, so the lifted surface stays watertight.
    Smooth,
}

/// Area-weighted vertex normals.
pub fn vertex_normals(mesh: &TriMesh) -> Vec<Vec3> {
    let mut n = vec![[0.0; 3]; mesh.vertices.len()];
    for t in &mesh.triangles {
        let p = [
            mesh.vertices[t[0]],
            mesh.vertices[t[1]],
            mesh.vertices[t[2]],
        ];
        let a = [p[1][0] - p[0][0], p[1][1] - p[0][1], p[1][2] - p[0][2]];
        let b = [p[2][0] - p[0][0], p[2][1] - p[0][1], p[2][2] - p[0][2]];
        let c = crate::fe::geometry::cross(a, b);
        for &v in t {
            for i in 0..3 {
                n[v][i] += c[i];
            }
        }
    }
    for v in n.iter_mut() {
        let m = norm(*v).max(f64::MIN_POSITIVE);
        for c in v.iter_mut() {
            *c /= m;
        }
    }
    n
}

/// A point of the PN triangle (Vlachos et al. 2001) at barycentric coordinates `w`.
pub fn pn_triangle_point(p: [Vec3; 3], n: [Vec3; 3], w: [f64; 3]) -> Vec3 {
    let d = |i: usize, j: usize| {
        (p[j][0] - p[i][0]) * n[i][0]
            + (p[j][1] - p[i][1]) * n[i][1]
            + (p[j][2] - p[i][2]) * n[i][2]
    };
    // Edge control point near vertex i on edge (i, j): (2 P_i + P_j − w_ij N_i) / 3.
    let ctrl = |i: usize, j: usize| {
        let wij = d(i, j);
        let mut c = [0.0; 3];
        for (k, ck) in c.iter_mut().enumerate() {
            *ck = (2.0 * p[i][k] + p[j][k] - wij * n[i][k]) / 3.0;
        }
        c
    };
    let (b210, b120, b021, b012, b102, b201) = (
        ctrl(0, 1),
        ctrl(1, 0),
        ctrl(1, 2),
        ctrl(2, 1),
        ctrl(2, 0),
        ctrl(0, 2),
    );
    let mut out = [0.0; 3];
    for k in 0..3 {
        let e = (b210[k] + b120[k] + b021[k] + b012[k] + b102[k] + b201[k]) / 6.0;
        let v = (p[0][k] + p[1][k] + p[2][k]) / 3.0;
        let b111 = e + (e - v) / 2.0;
        let (a, b, c) = (w[0], w[1], w[2]);
        out[k] = p[0][k] * a * a * a
            + p[1][k] * b * b * b
            + p[2][k] * c * c * c
            + 3.0 * (b210[k] * a * a * b + b120[k] * a * b * b + b201[k] * a * a * c)
            + 3.0 * (b021[k] * b * b * c + b102[k] * a * c * c + b012[k] * b * c * c)
            + 6.0 * b111 * a * b * c;
    }
    out
}

/// A curved P_k surface mesh.
#[derive(Clone, Debug)]
pub struct Surface {
    /// A short description of where it came from (file path or built-in name).
    pub name: String,
    /// The flat triangulation (vertices are also the first P_k nodes).
    pub flat: TriMesh,
    /// P_k numbering (geometry, velocity, H, Y).
    pub velocity: Numbering,
    /// P_{k−1} numbering (pressure).
    pub pressure: Numbering,
    /// P_k node positions X.
    pub nodes: Vec<Vec3>,
    /// The exact surface, if known (built-in surfaces).
    pub exact: Option<ExactSurface>,
}

impl Surface {
    /// Builds the P_k surface on `flat`: higher-order nodes are placed on `exact` when given,
    /// else on the flat triangles (method §2).
    pub fn new(name: &str, flat: TriMesh, k: usize, exact: Option<ExactSurface>) -> Self {
        Self::with_lifting(name, flat, k, exact, Lifting::Flat)
    }

    /// As [`Surface::new`], with a choice of where the higher-order nodes of a mesh without a
    /// known exact surface go.
    pub fn with_lifting(
        name: &str,
        flat: TriMesh,
        k: usize,
        exact: Option<ExactSurface>,
        lifting: Lifting,
    ) -> Self {
        let normals = match (exact, lifting) {
            (None, Lifting::Smooth) => Some(vertex_normals(&flat)),
            _ => None,
        };
        let nv = flat.vertices.len();
        let velocity = number_nodes(&flat.triangles, nv, k);
        let pressure = number_nodes(&flat.triangles, nv, k.saturating_sub(1).max(1));
        let nodes = velocity
            .sources
            .iter()
            .map(|&(t, b)| {
                let tri = flat.triangles[t];
                if let Some(nrm) = &normals {
                    return pn_triangle_point(
                        [
                            flat.vertices[tri[0]],
                            flat.vertices[tri[1]],
                            flat.vertices[tri[2]],
                        ],
                        [nrm[tri[0]], nrm[tri[1]], nrm[tri[2]]],
                        b,
                    );
                }
                let mut p = [0.0; 3];
                for (c, pc) in p.iter_mut().enumerate() {
                    *pc = b[0] * flat.vertices[tri[0]][c]
                        + b[1] * flat.vertices[tri[1]][c]
                        + b[2] * flat.vertices[tri[2]][c];
                }
                match exact {
                    Some(s) => s.lift(p),
                    None => p,
                }
            })
            .collect();
        Self {
            name: name.to_string(),
            flat,
            velocity,
            pressure,
            nodes,
            exact,
        }
    }

    /// The same surface description on another triangulation of `nodes`' first vertices
    /// (a remeshed run's, from its checkpoint): P_k / P_{k−1} numbered afresh, in the same
    /// deterministic order as when the triangulation was made, so `nodes` fit it.
    pub fn with_triangles(&self, triangles: Vec<[usize; 3]>, nodes: &[Vec3]) -> Self {
        let nv = triangles
            .iter()
            .flatten()
            .copied()
            .max()
            .map_or(0, |m| m + 1);
        let k = self.order();
        let velocity = number_nodes(&triangles, nv, k);
        let pressure = number_nodes(&triangles, nv, k.saturating_sub(1).max(1));
        Self {
            name: self.name.clone(),
            flat: TriMesh {
                vertices: nodes[..nv.min(nodes.len())].to_vec(),
                triangles,
            },
            velocity,
            pressure,
            nodes: nodes.to_vec(),
            exact: self.exact,
        }
    }

    /// Polynomial order k.
    pub fn order(&self) -> usize {
        self.velocity.order
    }

    /// Number of triangles.
    pub fn n_cells(&self) -> usize {
        self.flat.triangles.len()
    }

    /// P_k node positions of cell `t`, in VTK order.
    pub fn cell_nodes(&self, t: usize, out: &mut Vec<Vec3>) {
        out.clear();
        out.extend(self.velocity.cell(t).iter().map(|&g| self.nodes[g]));
    }

    /// h: the longest straight edge between the vertices of any triangle (method §2), measured
    /// on the current vertex positions.
    pub fn mesh_size(&self) -> f64 {
        self.edge_stats().0
    }

    /// (h = longest edge, q_S = max h_T / min h_T, max_T q_T = longest/shortest edge of T),
    /// with h_T the longest edge of T (method §6).
    pub fn edge_stats(&self) -> (f64, f64, f64) {
        let mut hmax: f64 = 0.0;
        let mut hmin = f64::INFINITY;
        let mut qt: f64 = 0.0;
        for t in &self.flat.triangles {
            let p = [self.nodes[t[0]], self.nodes[t[1]], self.nodes[t[2]]];
            let mut l = [0.0; 3];
            for e in 0..3 {
                let a = p[e];
                let b = p[(e + 1) % 3];
                l[e] = norm([a[0] - b[0], a[1] - b[1], a[2] - b[2]]);
            }
            let lmax = l[0].max(l[1]).max(l[2]);
            let lmin = l[0].min(l[1]).min(l[2]);
            hmax = hmax.max(lmax);
            hmin = hmin.min(lmax);
            qt = qt.max(lmax / lmin);
        }
        (hmax, hmax / hmin, qt)
    }

    /// Per-triangle q_T = longest / shortest straight edge.
    pub fn triangle_quality(&self) -> Vec<f64> {
        self.flat
            .triangles
            .iter()
            .map(|t| {
                let p = [self.nodes[t[0]], self.nodes[t[1]], self.nodes[t[2]]];
                let l: Vec<f64> = (0..3)
                    .map(|e| {
                        let a = p[e];
                        let b = p[(e + 1) % 3];
                        norm([a[0] - b[0], a[1] - b[1], a[2] - b[2]])
                    })
                    .collect();
                l.iter().cloned().fold(0.0, f64::max)
                    / l.iter().cloned().fold(f64::INFINITY, f64::min)
            })
            .collect()
    }
}
