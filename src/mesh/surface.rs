//! The curved P_k surface: a validated triangulation with its P_k geometry nodes and the
//! P_k / P_{k−1} numberings of the Taylor–Hood spaces.

use super::builtin::ExactSurface;
use super::lagrange::{number_nodes, Numbering};
use super::TriMesh;
use crate::fe::geometry::{norm, Vec3};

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
    /// else on the flat triangles (SPEC §2).
    pub fn new(name: &str, flat: TriMesh, k: usize, exact: Option<ExactSurface>) -> Self {
        let nv = flat.vertices.len();
        let velocity = number_nodes(&flat.triangles, nv, k);
        let pressure = number_nodes(&flat.triangles, nv, k.saturating_sub(1).max(1));
        let nodes = velocity
            .sources
            .iter()
            .map(|&(t, b)| {
                let tri = flat.triangles[t];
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

    /// h: the longest straight edge between the vertices of any triangle (SPEC §2), measured
    /// on the current vertex positions.
    pub fn mesh_size(&self) -> f64 {
        self.edge_stats().0
    }

    /// (h = longest edge, q_S = max h_T / min h_T, max_T q_T = longest/shortest edge of T),
    /// with h_T the longest edge of T (SPEC §6).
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
