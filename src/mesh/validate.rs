//! Validation of a triangle mesh as a closed, oriented, connected 2-manifold surface.
//!
//! [`validate`] runs the checks in this order and returns the first failure:
//!
//! 1. no triangles at all ([`MeshError::Empty`]);
//! 2. non-finite coordinates ([`MeshError::NonFinite`]);
//! 3. vertex indices out of range ([`MeshError::IndexOutOfRange`]);
//! 4. degenerate triangles: a repeated vertex index, or area below
//!    `1e-14 * (bounding-box diagonal)^2` ([`MeshError::Degenerate`]);
//! 5. two distinct used vertices with identical coordinates ([`MeshError::DuplicateVertex`]);
//! 6. open (boundary) edges ([`MeshError::OpenEdge`]);
//! 7. edges shared by more than two triangles ([`MeshError::NonManifoldEdge`]);
//! 8. orientation, by breadth-first propagation over the triangles:
//!    [`MeshError::NonOrientable`] if no consistent orientation exists, otherwise
//!    [`MeshError::InconsistentOrientation`] if two neighbours disagree;
//! 9. vertices whose triangles form more than one fan ([`MeshError::NonManifoldVertex`]);
//! 10. more than one edge-connected component ([`MeshError::MultipleComponents`]).
//!
//! On success the mesh is modified in two documented ways, each reported as a notice:
//! vertices not used by any triangle are dropped (the others renumbered in order), and if
//! the signed volume is negative (normals pointing inward) every triangle is flipped.
//! Indices in error messages always refer to the mesh as passed in.
//!
//! Everything is O(n log n) (one sort of the half-edges) or linear.

use super::{MeshError, TriMesh};

/// Summary of a mesh that passed [`validate`].
#[derive(Clone, Debug, PartialEq)]
pub struct MeshReport {
    /// Number of vertices (after dropping unused ones).
    pub vertices: usize,
    /// Number of triangles.
    pub triangles: usize,
    /// Number of (undirected) edges.
    pub edges: usize,
    /// Genus from the Euler characteristic `V - E + F = 2 - 2 g`.
    pub genus: i64,
    /// Whether all triangles were flipped because the surface was oriented inward.
    pub flipped: bool,
    /// Human-readable notes about changes made to the mesh or things worth knowing.
    pub notices: Vec<String>,
}

/// Sentinel for "no twin half-edge".
const NONE: usize = usize::MAX;

/// Checks that `mesh` is a single closed, consistently oriented, edge- and vertex-manifold
/// triangulated surface without degenerate triangles or duplicated vertices, then drops
/// unused vertices and orients it outward (positive signed volume).
///
/// `source` names the mesh (usually the file name) in error messages and notices.
///
/// # Errors
/// The first failed check, in the order given in the [module documentation](self).
pub fn validate(mesh: &mut TriMesh, source: &str) -> Result<MeshReport, MeshError> {
    let path = || source.to_string();
    let nv = mesh.vertices.len();
    let nt = mesh.triangles.len();
    if nt == 0 {
        return Err(MeshError::Empty {
            path: path(),
            detail: format!("the mesh has no triangles ({nv} vertices)"),
        });
    }

    // 2. Non-finite coordinates.
    if let Some((vertex, v)) = mesh
        .vertices
        .iter()
        .enumerate()
        .find(|(_, v)| v.iter().any(|c| !c.is_finite()))
    {
        return Err(MeshError::NonFinite {
            path: path(),
            vertex,
            coords: *v,
        });
    }

    // 3. Indices in range.
    for (face, t) in mesh.triangles.iter().enumerate() {
        if let Some(&bad) = t.iter().find(|&&i| i >= nv) {
            return Err(MeshError::IndexOutOfRange {
                path: path(),
                line: None,
                face,
                index: i64::try_from(bad).unwrap_or(i64::MAX),
                vertex_count: nv,
            });
        }
    }
    let verts = &mesh.vertices;
    let tris = &mesh.triangles;

    let mut used = vec![false; nv];
    for t in tris {
        for &i in t {
            used[i] = true;
        }
    }

    // 4. Degenerate triangles. Scale from the bounding box of the used vertices.
    let (lo, hi) = bounding_box(verts, &used);
    let diag2 = norm2(sub(hi, lo));
    let threshold = 1e-14 * diag2;
    for (triangle, t) in tris.iter().enumerate() {
        let repeated = t[0] == t[1] || t[1] == t[2] || t[0] == t[2];
        let area = if repeated {
            0.0
        } else {
            let [a, b, c] = t.map(|i| verts[i]);
            0.5 * norm2(cross(sub(b, a), sub(c, a))).sqrt()
        };
        if repeated || area == 0.0 || area < threshold {
            return Err(MeshError::Degenerate {
                path: path(),
                triangle,
                vertices: *t,
                area,
                repeated_index: repeated,
            });
        }
    }

    // 5. Duplicate coordinates among used vertices.
    {
        let mut order: Vec<usize> = (0..nv).filter(|&i| used[i]).collect();
        let key = |i: usize| verts[i].map(|c| c + 0.0); // -0.0 -> 0.0
        order.sort_unstable_by(|&a, &b| {
            let (ka, kb) = (key(a), key(b));
            ka[0]
                .total_cmp(&kb[0])
                .then(ka[1].total_cmp(&kb[1]))
                .then(ka[2].total_cmp(&kb[2]))
                .then(a.cmp(&b))
        });
        let mut duplicates = 0usize;
        let mut best: Option<(usize, usize)> = None;
        for w in order.windows(2) {
            if key(w[0]) == key(w[1]) {
                duplicates += 1;
                // Within a run the indices ascend, so the run's first element is its minimum;
                // report the pair (min, next) of the run with the smallest minimum.
                let pair = (w[0], w[1]);
                match best {
                    Some((f, _)) if f <= pair.0 => {}
                    _ => best = Some(pair),
                }
            }
        }
        if let Some((first, second)) = best {
            return Err(MeshError::DuplicateVertex {
                path: path(),
                first,
                second,
                position: verts[first],
                duplicates,
            });
        }
    }

    // Half-edge h = 3 t + k goes from tris[t][k] to tris[t][(k + 1) % 3].
    let from = |h: usize| tris[h / 3][h % 3];
    let to = |h: usize| tris[h / 3][(h % 3 + 1) % 3];
    let mut keyed: Vec<(usize, usize, usize)> = (0..3 * nt)
        .map(|h| {
            let (a, b) = (from(h), to(h));
            (a.min(b), a.max(b), h)
        })
        .collect();
    keyed.sort_unstable();
    // Groups of half-edges on the same undirected edge.
    let mut groups: Vec<(usize, usize)> = Vec::with_capacity(3 * nt / 2 + 1); // (start, len)
    {
        let mut s = 0;
        while s < keyed.len() {
            let mut e = s + 1;
            while e < keyed.len() && keyed[e].0 == keyed[s].0 && keyed[e].1 == keyed[s].1 {
                e += 1;
            }
            groups.push((s, e - s));
            s = e;
        }
    }
    let edges = groups.len();

    // 6. Open edges.
    {
        let mut count = 0;
        let mut best: Option<usize> = None; // half-edge with the lowest triangle
        for &(s, len) in &groups {
            if len == 1 {
                count += 1;
                let h = keyed[s].2;
                if best.is_none_or(|b| h < b) {
                    best = Some(h);
                }
            }
        }
        if let Some(h) = best {
            return Err(MeshError::OpenEdge {
                path: path(),
                edge: [from(h), to(h)],
                triangle: h / 3,
                count,
            });
        }
    }

    // 7. Non-manifold edges.
    {
        let mut count = 0;
        let mut best: Option<(usize, usize, usize)> = None; // (lowest half-edge, start, len)
        for &(s, len) in &groups {
            if len > 2 {
                count += 1;
                let h = keyed[s].2; // keyed is sorted by h within a group
                if best.is_none_or(|(b, _, _)| h < b) {
                    best = Some((h, s, len));
                }
            }
        }
        if let Some((_, s, len)) = best {
            let mut triangles: Vec<usize> = keyed[s..s + len].iter().map(|k| k.2 / 3).collect();
            triangles.dedup();
            return Err(MeshError::NonManifoldEdge {
                path: path(),
                edge: [keyed[s].0, keyed[s].1],
                triangles,
                count,
            });
        }
    }

    // Every edge now has exactly two half-edges.
    let mut twin = vec![NONE; 3 * nt];
    for &(s, _) in &groups {
        let (h1, h2) = (keyed[s].2, keyed[s + 1].2);
        twin[h1] = h2;
        twin[h2] = h1;
    }
    drop(keyed);
    drop(groups);

    // 8. Orientation by BFS; also yields the components.
    let mut orient = vec![0i8; nt]; // 0 unset, +1 as given, -1 would need flipping
    let mut sizes: Vec<usize> = Vec::new();
    let mut flips = 0usize;
    let mut queue: Vec<usize> = Vec::with_capacity(nt);
    for start in 0..nt {
        if orient[start] != 0 {
            continue;
        }
        orient[start] = 1;
        queue.clear();
        queue.push(start);
        let mut head = 0;
        let (mut plus, mut minus) = (0usize, 0usize);
        while head < queue.len() {
            let t = queue[head];
            head += 1;
            if orient[t] > 0 {
                plus += 1;
            } else {
                minus += 1;
            }
            for k in 0..3 {
                let h = 3 * t + k;
                let g = twin[h];
                let u = g / 3;
                // Consistent neighbours traverse the edge in opposite directions.
                let same_dir = from(g) == from(h);
                let want = if same_dir { -orient[t] } else { orient[t] };
                if orient[u] == 0 {
                    orient[u] = want;
                    queue.push(u);
                } else if orient[u] != want {
                    return Err(MeshError::NonOrientable {
                        path: path(),
                        start,
                        triangle: u,
                        edge: [from(h), to(h)],
                    });
                }
            }
        }
        flips += plus.min(minus);
        sizes.push(queue.len());
    }
    if flips > 0 {
        // Report the disagreeing pair with the lowest triangle index.
        if let Some(h) = (0..3 * nt).find(|&h| from(twin[h]) == from(h)) {
            return Err(MeshError::InconsistentOrientation {
                path: path(),
                first: h / 3,
                second: twin[h] / 3,
                edge: [from(h), to(h)],
                flips,
                triangles: nt,
            });
        }
    }

    // 9. Non-manifold vertices: count the fans (orbits of h -> twin(prev(h))) at each vertex.
    {
        let mut fans = vec![0usize; nv];
        let mut corners = vec![0usize; nv];
        let mut seen = vec![false; 3 * nt];
        for h0 in 0..3 * nt {
            corners[from(h0)] += 1;
            if seen[h0] {
                continue;
            }
            fans[from(h0)] += 1;
            let mut h = h0;
            // Bounded walk: an orbit never has more than 3 nt elements.
            for _ in 0..3 * nt {
                seen[h] = true;
                let prev = 3 * (h / 3) + (h % 3 + 2) % 3;
                h = twin[prev];
                if h == h0 || h == NONE {
                    break;
                }
            }
        }
        if let Some(vertex) = (0..nv).find(|&v| fans[v] > 1) {
            return Err(MeshError::NonManifoldVertex {
                path: path(),
                vertex,
                triangles: corners[vertex],
                fans: fans[vertex],
            });
        }
    }
    drop(twin);

    // 10. Connected components.
    if sizes.len() > 1 {
        return Err(MeshError::MultipleComponents {
            path: path(),
            sizes,
        });
    }

    // All checks passed: now modify the mesh.
    let mut notices = Vec::new();
    let unused: Vec<usize> = (0..nv).filter(|&i| !used[i]).collect();
    if !unused.is_empty() {
        let mut new_index = vec![usize::MAX; nv];
        let mut kept = Vec::with_capacity(nv - unused.len());
        for (i, v) in mesh.vertices.iter().enumerate() {
            if used[i] {
                new_index[i] = kept.len();
                kept.push(*v);
            }
        }
        for t in &mut mesh.triangles {
            *t = t.map(|i| new_index[i]);
        }
        mesh.vertices = kept;
        let shown: Vec<String> = unused.iter().take(10).map(|i| i.to_string()).collect();
        notices.push(format!(
            "{source}: {} unused vertices (not in any triangle) were dropped and the remaining \
             vertices renumbered: {}{}",
            unused.len(),
            shown.join(", "),
            if unused.len() > 10 { ", ..." } else { "" }
        ));
    }

    let v_count = mesh.vertices.len();
    let chi = v_count as i64 - edges as i64 + nt as i64;
    let genus = (2 - chi) / 2;

    // Global orientation from the signed volume, about the centroid for accuracy.
    let mut centroid = [0.0; 3];
    for v in &mesh.vertices {
        centroid = add(centroid, *v);
    }
    centroid = centroid.map(|c| c / v_count as f64);
    let mut volume = 0.0;
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| sub(mesh.vertices[i], centroid));
        volume += dot(a, cross(b, c));
    }
    volume /= 6.0;
    let diag3 = diag2 * diag2.sqrt();
    if volume.abs() <= 1e-12 * diag3 {
        notices.push(format!(
            "{source}: the signed enclosed volume ({volume:.3e}) is nearly zero; the outward \
             orientation could not be determined reliably"
        ));
    }
    let flipped = volume < 0.0;
    if flipped {
        for t in &mut mesh.triangles {
            t.swap(1, 2);
        }
        notices.push(format!(
            "{source}: orientation was inward; all {nt} triangles flipped"
        ));
    }

    Ok(MeshReport {
        vertices: v_count,
        triangles: nt,
        edges,
        genus,
        flipped,
        notices,
    })
}

fn bounding_box(verts: &[[f64; 3]], used: &[bool]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for (v, _) in verts.iter().zip(used).filter(|(_, u)| **u) {
        for k in 0..3 {
            lo[k] = lo[k].min(v[k]);
            hi[k] = hi[k].max(v[k]);
        }
    }
    if lo[0] > hi[0] {
        ([0.0; 3], [0.0; 3])
    } else {
        (lo, hi)
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm2(a: [f64; 3]) -> f64 {
    dot(a, a)
}
