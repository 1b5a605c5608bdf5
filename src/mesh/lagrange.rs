//! Global numbering of P_m Lagrange nodes on a triangulation (method §2).
//!
//! Vertices keep their indices; each edge owns m−1 nodes, numbered once and stored from its
//! lower to its higher vertex index, so the two triangles sharing an edge (which traverse it
//! in opposite directions) find the same nodes; interior nodes follow.

use std::collections::HashMap;

use crate::fe::basis::{nodes_per_triangle, reference_nodes};

/// Global P_m node numbering.
#[derive(Clone, Debug)]
pub struct Numbering {
    /// Order m.
    pub order: usize,
    /// Total number of nodes.
    pub n_nodes: usize,
    /// Nodes per cell.
    pub per_cell: usize,
    /// Flattened cell → global node table, VTK order inside each cell.
    pub cells: Vec<usize>,
    /// For each global node, a (triangle, barycentric coordinates) where it sits.
    pub sources: Vec<(usize, [f64; 3])>,
    /// Number of edges of the triangulation.
    pub n_edges: usize,
}

impl Numbering {
    /// Global nodes of cell `t`.
    pub fn cell(&self, t: usize) -> &[usize] {
        &self.cells[t * self.per_cell..(t + 1) * self.per_cell]
    }
}

/// Numbers the P_m nodes (m ≥ 1) of a triangulation with `n_vertices` vertices.
pub fn number_nodes(triangles: &[[usize; 3]], n_vertices: usize, m: usize) -> Numbering {
    let per_cell = nodes_per_triangle(m);
    let ref_nodes = reference_nodes(m);
    let mut edge_ids: HashMap<(usize, usize), usize> = HashMap::with_capacity(triangles.len() * 2);
    for t in triangles {
        for (a, b) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
            let key = (a.min(b), a.max(b));
            let next = edge_ids.len();
            edge_ids.entry(key).or_insert(next);
        }
    }
    let n_edges = edge_ids.len();
    let per_edge = m.saturating_sub(1);
    let per_interior = per_cell - 3 - 3 * per_edge;
    let n_nodes = n_vertices + n_edges * per_edge + triangles.len() * per_interior;
    let mut cells = Vec::with_capacity(triangles.len() * per_cell);
    let mut sources = vec![(usize::MAX, [0.0; 3]); n_nodes];
    let bary = |xi: [f64; 2]| [1.0 - xi[0] - xi[1], xi[0], xi[1]];
    for (ti, t) in triangles.iter().enumerate() {
        let start = cells.len();
        cells.extend_from_slice(t);
        for (e, (a, b)) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])]
            .into_iter()
            .enumerate()
        {
            let id = edge_ids[&(a.min(b), a.max(b))];
            for s in 0..per_edge {
                let along = if a < b { s } else { per_edge - 1 - s };
                let _ = e;
                cells.push(n_vertices + id * per_edge + along);
            }
        }
        for i in 0..per_interior {
            cells.push(n_vertices + n_edges * per_edge + ti * per_interior + i);
        }
        for (l, &g) in cells[start..].iter().enumerate() {
            if sources[g].0 == usize::MAX {
                sources[g] = (ti, bary(ref_nodes[l]));
            }
        }
    }
    Numbering {
        order: m,
        n_nodes,
        per_cell,
        cells,
        sources,
        n_edges,
    }
}
