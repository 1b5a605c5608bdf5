//! Local remeshing of the curved P_k surface (method §10): edge splits, collapses and flips
//! driven by element size and shape, with the P_k geometry rebuilt on the current curved
//! surface and the P_k / P_{k−1} fields carried over by evaluating them there.
//!
//! BGN redistribution keeps the nodes tangentially well spread, but it cannot add or remove
//! elements: where the flow stretches or compresses the surface (the bunny's ears and face)
//! element sizes drift apart and q_S = max h_T / min h_T grows without bound (measured:
//! docs/results/adaptive.md). As Mem3DG does on linear meshes, edges longer than `l_hi` are
//! split, edges shorter than `l_lo` collapsed, and an edge whose two triangles are badly
//! shaped is flipped when that improves them. With l_hi/l_lo fixed, every h_T stays in
//! [l_lo, l_hi] after a pass, so q_S ≤ l_hi/l_lo.
//!
//! Every new node sits at a point of the *old* curved surface, given as (old triangle,
//! barycentric coordinates), and takes the old P_k map and the old fields there:
//!
//! - a **split** of edge (a, b) puts the new vertex at the curved edge's midpoint; each half
//!   of a split triangle is an affine sub-triangle of the old one in reference coordinates,
//!   and a degree-k polynomial restricted to it is again of degree k, so the new P_k
//!   geometry and fields are the old ones exactly (area, volume, E_H, E_kin unchanged to
//!   round-off);
//! - a **collapse** of (a, b) moves a to the curved edge's midpoint and removes b, and a
//!   **flip** replaces the diagonal of two triangles; the triangles they touch cover the old
//!   surface differently, so their nodes are the closest points on the old curved triangles
//!   underneath (Gauss–Newton on the curved triangle, as `mesh::distance`) of their flat
//!   positions, and the fields are evaluated there: an O(h^{k+1}) change of the surface,
//!   which is why collapses and flips are driven by need, not by a Delaunay criterion.
//!
//! Hand-written: the remeshers of the field (Mem3DG's, CGAL's, libigl's, pmp's) work on
//! linear triangles; none rebuilds curved P_k elements with a field transfer.

use crate::fe::basis::LagrangeBasis;
use crate::fe::geometry::{cross, dot, norm, Vec3};
use crate::mesh::distance::closest_on_curved_triangle;
use crate::mesh::lagrange::number_nodes;
use crate::mesh::{Surface, TriMesh};
use std::collections::{BTreeMap, BTreeSet};

/// When to split, collapse and flip.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RemeshParams {
    /// Remesh when an edge is longer than this.
    pub l_hi: f64,
    /// Once an edge is longer than `l_hi`, split every edge longer than this (≤ `l_hi`;
    /// `None`: `l_hi`). The gap is hysteresis: an edge left at most this long must
    /// stretch by l_hi/l_split before the next event, so one event takes in a whole
    /// stretching region instead of one edge per step (bunny:5k: 1,441 events in 3,020
    /// steps without it, each rebuilding the stepper; docs/results/adaptive.md).
    #[serde(default)]
    pub l_split: Option<f64>,
    /// Collapse the edges of triangles whose h_T (longest edge) fell below this.
    pub l_lo: f64,
    /// Once a triangle's h_T is below `l_lo`, collapse every triangle whose h_T is below
    /// this (≥ `l_lo`; `None`: `l_lo`): the hysteresis of `l_split` mirrored, so that one
    /// event takes in a whole shrinking region.
    #[serde(default)]
    pub l_merge: Option<f64>,
    /// Flip an edge when a triangle beside it has q_T (longest/shortest edge) above this
    /// and the flip lowers the larger q_T of the pair.
    pub q_t_max: f64,
    /// Collapse the shortest edge of every triangle whose q_T is above this (a needle) onto
    /// one of its ends (f64::MAX: never). See `Work::collapse_pass`.
    #[serde(default = "no_needles")]
    pub q_needle: f64,
}

fn no_needles() -> f64 {
    f64::MAX
}

impl RemeshParams {
    /// Thresholds from the initial mesh: l_hi = 1.5 max h_T, l_split = l_hi /
    /// SPLIT_HYSTERESIS, l_lo = min(lo_fraction · min h_T, l_split / (2 SPLIT_HYSTERESIS²)),
    /// l_merge = l_lo · SPLIT_HYSTERESIS, so the remeshed surface keeps q_S ≤ l_hi/l_lo
    /// (3 q_S(0) at the default [`LO_FRACTION`] ½; 1.5 q_S(0) at the bunny's 1, whose
    /// q_S(0) ≥ 1.78). A split's children
    /// have h_T ≥ l_split/2 (the half edge or the longer other edge of the split triangle),
    /// above l_merge: a split is never merged back in the next event. No flips
    /// (q_t_max = ∞): a flip re-covers a curved region by projection, and the discrete curvature of the new triangles jumps
    /// (bunny:5k, 7 flips at t = 0.026: E_H of the surface +13 %); the flow answers with a
    /// local velocity that a smaller τ makes larger, and every adaptive bunny run with flips
    /// (any or only nearly flat pairs) blew up at τ → 0 by t = 0.044, the run without them
    /// reached t = 0.053 (measured, docs/results/adaptive.md). Flips stay available with a
    /// q_t_max below f64::MAX.
    pub fn from_initial(surface: &Surface, lo_fraction: f64) -> Self {
        let (h_max, q_s, _) = surface.edge_stats();
        let h_min = h_max / q_s;
        let l_split = 1.5 * h_max / SPLIT_HYSTERESIS;
        let l_lo = (lo_fraction * h_min).min(l_split / (2.0 * SPLIT_HYSTERESIS.powi(2)));
        Self {
            l_hi: 1.5 * h_max,
            l_split: Some(l_split),
            l_lo,
            l_merge: Some(l_lo * SPLIT_HYSTERESIS),
            // f64::MAX, not ∞: the checkpoint header is JSON, where ∞ has no spelling.
            q_t_max: f64::MAX,
            q_needle: f64::MAX,
        }
    }
}

/// l_hi / l_split: how far an edge must stretch after an event before it triggers the
/// next. Its halves (≥ l_split/2 ≈ 0.68 max h_T(0)) stay above l_merge. Measured
/// on bunny:5k from t = 0.91 (45 steps): 1.25 cut the events from 17 to 1 but split 707
/// edges at once (+18 % triangles, +32 % factorization time); 1.1 split 241 (+5 %), again
/// one event (docs/results/adaptive.md).
pub const SPLIT_HYSTERESIS: f64 = 1.1;

/// The default l_lo / min h_T(0) (see [`RemeshParams::from_initial`]); scenes may set their
/// own (`SceneDefaults::remesh_lo_fraction`). With ½ the splits alone let the triangle count
/// grow where the flow stretches the surface, while the triangles it compresses (the area
/// is conserved, so some must shrink) were merged only at ½ min h_T(0): bunny:5k to T = 1.4
/// went from 4,984 to 9,844 triangles with 2,450 splits and 20 collapses, and the
/// factorization grew with them. Merging at min h_T(0) (1 here) is not the default because
/// a merge re-covers the curved surface by projection, an O(h^{k+1}) change that is large
/// on coarse meshes: on perturbed-sphere:1 (80 triangles) a merge at min h_T(0) moved
/// E_total by −2.7 % and the next adaptive BDF2 step raised it by 9 % at any τ (measured;
/// `tests/restart.rs` runs that case). The bunny scene merged at min h_T(0) in session 14,
/// and its whole run then stalled at t = 0.378 after a merge beside a sliver; it is back at
/// ½ (docs/results/adaptive.md).
pub const LO_FRACTION: f64 = 0.5;

/// What one remeshing pass did.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RemeshStats {
    /// Edges split.
    pub splits: usize,
    /// Edges collapsed.
    pub collapses: usize,
    /// Edges flipped.
    pub flips: usize,
}

impl RemeshStats {
    /// Whether anything changed.
    pub fn any(&self) -> bool {
        self.splits + self.collapses + self.flips > 0
    }
}

/// The fields that travel with the surface: P_k vector fields (u, Y, u^{n−1}, X⁰ …), P_k
/// scalar fields (H) and P_{k−1} scalar fields (p). Empty vectors stay empty.
#[derive(Clone, Debug, Default)]
pub struct Fields {
    /// P_k vector fields.
    pub vectors: Vec<Vec<Vec3>>,
    /// P_k scalar fields.
    pub scalars: Vec<Vec<f64>>,
    /// P_{k−1} scalar fields.
    pub pressure: Vec<Vec<f64>>,
}

/// Where a current triangle lies on the old surface.
#[derive(Clone, Debug)]
enum Chart {
    /// Inside old triangle `old`, its vertices at these old barycentric coordinates.
    Exact { old: usize, bary: [[f64; 3]; 3] },
    /// Somewhere on these old triangles: nodes are projected.
    Project(Vec<usize>),
}

impl Chart {
    fn olds(&self) -> Vec<usize> {
        match self {
            Chart::Exact { old, .. } => vec![*old],
            Chart::Project(c) => c.clone(),
        }
    }
}

/// A point of the old surface.
#[derive(Clone, Copy, Debug)]
struct OldPoint {
    tri: usize,
    bary: [f64; 3],
}

struct Work<'a> {
    old: &'a Surface,
    basis: LagrangeBasis,
    tris: Vec<[usize; 3]>,
    charts: Vec<Chart>,
    /// Current vertex positions and where they sit on the old surface.
    pos: Vec<Vec3>,
    at: Vec<OldPoint>,
    alive: Vec<bool>,
}

fn sub(a: Vec3, b: Vec3) -> Vec3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn mix3(b: [f64; 3], p: [[f64; 3]; 3]) -> [f64; 3] {
    std::array::from_fn(|i| b[0] * p[0][i] + b[1] * p[1][i] + b[2] * p[2][i])
}

impl<'a> Work<'a> {
    fn eval_pos(&self, p: OldPoint) -> Vec3 {
        let ev = self.basis.eval([p.bary[1], p.bary[2]]);
        let cell = self.old.velocity.cell(p.tri);
        let mut x = [0.0; 3];
        for (a, &g) in cell.iter().enumerate() {
            for c in 0..3 {
                x[c] += ev.values[a] * self.old.nodes[g][c];
            }
        }
        x
    }

    /// The closest point to `p` on the old curved triangles `cands`.
    fn project(&self, cands: &[usize], p: Vec3) -> OldPoint {
        let mut best = (
            f64::INFINITY,
            OldPoint {
                tri: cands[0],
                bary: [1.0 / 3.0; 3],
            },
        );
        let mut nodes = Vec::new();
        for &t in cands {
            self.old.cell_nodes(t, &mut nodes);
            let (d, xi) = closest_on_curved_triangle(&self.basis, &nodes, p);
            if d < best.0 {
                best = (
                    d,
                    OldPoint {
                        tri: t,
                        bary: [1.0 - xi[0] - xi[1], xi[0], xi[1]],
                    },
                );
            }
        }
        best.1
    }

    /// The old point of barycentric `b` in current triangle `t`.
    fn locate(&self, t: usize, b: [f64; 3]) -> OldPoint {
        match &self.charts[t] {
            Chart::Exact { old, bary } => OldPoint {
                tri: *old,
                bary: mix3(b, *bary),
            },
            Chart::Project(c) => {
                let v = self.tris[t];
                let flat = mix3(b, [self.pos[v[0]], self.pos[v[1]], self.pos[v[2]]]);
                self.project(c, flat)
            }
        }
    }

    fn edge_len(&self, a: usize, b: usize) -> f64 {
        norm(sub(self.pos[a], self.pos[b]))
    }

    fn q_t(&self, t: [usize; 3]) -> f64 {
        let l = [
            self.edge_len(t[0], t[1]),
            self.edge_len(t[1], t[2]),
            self.edge_len(t[2], t[0]),
        ];
        l.iter().cloned().fold(0.0, f64::max) / l.iter().cloned().fold(f64::INFINITY, f64::min)
    }

    fn normal(&self, t: [usize; 3]) -> Vec3 {
        cross(
            sub(self.pos[t[1]], self.pos[t[0]]),
            sub(self.pos[t[2]], self.pos[t[0]]),
        )
    }

    /// Edge → the (alive) triangles that hold it, in a deterministic order.
    fn edges(&self) -> BTreeMap<(usize, usize), Vec<usize>> {
        let mut m: BTreeMap<(usize, usize), Vec<usize>> = BTreeMap::new();
        for (i, t) in self.tris.iter().enumerate() {
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                m.entry((a.min(b), a.max(b))).or_default().push(i);
            }
        }
        m
    }

    /// Rotates triangle t so that it reads (a, b, c) with a, b the given edge in its own
    /// direction; returns the local indices (ia, ib, ic).
    fn local(&self, t: usize, a: usize, b: usize) -> Option<(usize, usize, usize)> {
        let v = self.tris[t];
        (0..3).find_map(|i| {
            let j = (i + 1) % 3;
            let k = (i + 2) % 3;
            ((v[i] == a && v[j] == b) || (v[i] == b && v[j] == a)).then_some((i, j, k))
        })
    }

    /// A sub-chart: the triangle's chart restricted to the triangle of its own barycentrics
    /// `b` (one per new vertex).
    fn sub_chart(&self, t: usize, b: [[f64; 3]; 3]) -> Chart {
        match &self.charts[t] {
            Chart::Exact { old, bary } => Chart::Exact {
                old: *old,
                bary: [mix3(b[0], *bary), mix3(b[1], *bary), mix3(b[2], *bary)],
            },
            Chart::Project(c) => Chart::Project(c.clone()),
        }
    }

    fn split_pass(&mut self, l_hi: f64) -> usize {
        let mut edges: Vec<((usize, usize), Vec<usize>)> = self
            .edges()
            .into_iter()
            .filter(|((a, b), ts)| ts.len() == 2 && self.edge_len(*a, *b) > l_hi)
            .collect();
        // Longest first; ties by the edge's vertices.
        edges.sort_by(|x, y| {
            self.edge_len(y.0 .0, y.0 .1)
                .total_cmp(&self.edge_len(x.0 .0, x.0 .1))
                .then(x.0.cmp(&y.0))
        });
        let mut touched = vec![false; self.tris.len()];
        let mut count = 0;
        for ((a, b), ts) in edges {
            if ts.iter().any(|&t| touched[t]) {
                continue;
            }
            // The new vertex: the curved edge's midpoint, seen from the first triangle.
            let t0 = ts[0];
            let Some((ia, ib, _)) = self.local(t0, a, b) else {
                continue;
            };
            let mut bm = [0.0; 3];
            bm[ia] = 0.5;
            bm[ib] = 0.5;
            let at = self.locate(t0, bm);
            let m = self.pos.len();
            self.pos.push(self.eval_pos(at));
            self.at.push(at);
            self.alive.push(true);
            for &t in &ts {
                let Some((i, j, k)) = self.local(t, a, b) else {
                    continue;
                };
                let v = self.tris[t];
                let e = |l: usize| {
                    let mut x = [0.0; 3];
                    x[l] = 1.0;
                    x
                };
                let mut mid = [0.0; 3];
                mid[i] = 0.5;
                mid[j] = 0.5;
                // (v_i, m, v_k) and (m, v_j, v_k): orientation of (v_i, v_j, v_k) kept.
                let c1 = self.sub_chart(t, [e(i), mid, e(k)]);
                let c2 = self.sub_chart(t, [mid, e(j), e(k)]);
                self.tris[t] = [v[i], m, v[k]];
                self.charts[t] = c1;
                self.tris.push([m, v[j], v[k]]);
                self.charts.push(c2);
                touched[t] = true;
                touched.push(true);
            }
            count += 1;
        }
        count
    }

    fn vertex_tris(&self) -> Vec<Vec<usize>> {
        let mut vt = vec![Vec::new(); self.pos.len()];
        for (i, t) in self.tris.iter().enumerate() {
            for &v in t {
                vt[v].push(i);
            }
        }
        vt
    }

    /// Triangle t's chart with its vertex i moved from `from` to `to` (a short distance,
    /// outside t): the old P_k map of t continued polynomially, the new vertex at the
    /// barycentric coordinates of `to` in t's flat plane (least squares; some negative).
    /// `None` for a projected chart (there is no single polynomial to continue).
    fn moved_chart(&self, t: usize, i: usize, from: Vec3, to: Vec3) -> Option<Chart> {
        let Chart::Exact { old, bary } = &self.charts[t] else {
            return None;
        };
        let v = self.tris[t];
        let p = |l: usize| if l == i { from } else { self.pos[v[l]] };
        let (e0, e1, e2) = (sub(p(1), p(0)), sub(p(2), p(0)), sub(to, p(0)));
        let (d00, d01, d11) = (dot(e0, e0), dot(e0, e1), dot(e1, e1));
        let (d20, d21) = (dot(e2, e0), dot(e2, e1));
        let den = d00 * d11 - d01 * d01;
        if den.abs() <= f64::EPSILON * d00 * d11 {
            return None;
        }
        let b1 = (d11 * d20 - d01 * d21) / den;
        let b2 = (d00 * d21 - d01 * d20) / den;
        let mut new = *bary;
        new[i] = mix3([1.0 - b1 - b2, b1, b2], *bary);
        Some(Chart::Exact {
            old: *old,
            bary: new,
        })
    }

    fn collapse_pass(&mut self, l_lo: f64, l_hi: f64, q_needle: f64) -> usize {
        // The edges of every triangle whose h_T (longest edge) fell below l_lo, shortest
        // first (q_S is a ratio of h_T, so that is what must stay above l_lo), and every edge
        // of a vertex of valence 3 (a vertex with three triangles is a pyramid tip: on the
        // bunny the flow sharpened one into a spike, H = 52, |u| = 70, and τ fell to 1e−7;
        // measured). When one cannot be collapsed (link condition, valence, fold-over, a new
        // edge above l_hi) the next is tried.
        //
        // And the shortest edge of every needle (q_T > q_needle): BGN's tangential motion
        // squeezes the two vertices of an edge together where the flow compresses the mesh
        // across split edges (bunny:5k, 15 h³: q_T max 5 → 54 over t = 0.01 … 0.08, pairs of
        // needles on one short edge between split vertices), and the rate form's stiff mode
        // there raises the surface's E_H at any τ (dE_H/dt → +2.4e6 as τ → 0, measured),
        // which stalls the energy law. A needle's edge is collapsed onto one of its ends (a
        // half-edge collapse): the kept end's triangles are untouched, and those of the
        // removed end keep their old P_k map, continued polynomially by the edge's length to
        // the kept end (`moved_chart`). Re-covering them by projection, as the other
        // collapses do, bent a curved element on the bunny (min √g 1.1e−4 → 1.4e−6) and moved
        // E_total by 4.3 % in one event (docs/probes/needle-collapse.patch, measured).
        let vt0 = self.vertex_tris();
        let tip = |v: usize| vt0[v].len() == 3;
        let needles: BTreeSet<(usize, usize)> = if q_needle < f64::MAX {
            self.tris
                .iter()
                .filter(|t| self.q_t(**t) > q_needle)
                .map(|t| {
                    let e = (0..3)
                        .min_by(|&x, &y| {
                            self.edge_len(t[x], t[(x + 1) % 3])
                                .total_cmp(&self.edge_len(t[y], t[(y + 1) % 3]))
                        })
                        .unwrap_or(0);
                    let (a, b) = (t[e], t[(e + 1) % 3]);
                    (a.min(b), a.max(b))
                })
                .collect()
        } else {
            BTreeSet::new()
        };
        let mut edges: Vec<(usize, usize)> = self
            .tris
            .iter()
            .flat_map(|t| {
                let small = (0..3).all(|e| self.edge_len(t[e], t[(e + 1) % 3]) < l_lo);
                (0..3)
                    .map(move |e| (t[e].min(t[(e + 1) % 3]), t[e].max(t[(e + 1) % 3])))
                    .filter(move |&(a, b)| small || tip(a) || tip(b))
            })
            .chain(needles.iter().copied())
            .collect::<BTreeSet<_>>()
            .into_iter()
            .collect();
        // Tip edges first, then shortest first.
        edges.sort_by(|x, y| {
            let tx = !(tip(x.0) || tip(x.1));
            let ty = !(tip(y.0) || tip(y.1));
            tx.cmp(&ty)
                .then(self.edge_len(x.0, x.1).total_cmp(&self.edge_len(y.0, y.1)))
                .then(x.cmp(y))
        });
        let mut touched = vec![false; self.tris.len()];
        let mut dead_tri = vec![false; self.tris.len()];
        let mut count = 0;
        for (a, b) in edges {
            let vt = self.vertex_tris();
            let ring: Vec<usize> = vt[a]
                .iter()
                .chain(&vt[b])
                .copied()
                .filter(|&t| !dead_tri[t])
                .collect::<BTreeSet<_>>()
                .into_iter()
                .collect();
            if ring.iter().any(|&t| touched[t]) || !self.alive[a] || !self.alive[b] {
                continue;
            }
            let shared: Vec<usize> = ring
                .iter()
                .copied()
                .filter(|&t| self.tris[t].contains(&a) && self.tris[t].contains(&b))
                .collect();
            if shared.len() != 2 {
                continue;
            }
            // Link condition: a and b share exactly the two opposite vertices.
            let nbrs = |v: usize| -> BTreeSet<usize> {
                ring.iter()
                    .filter(|&&t| self.tris[t].contains(&v))
                    .flat_map(|&t| self.tris[t])
                    .filter(|&w| w != v)
                    .collect()
            };
            let (na, nb) = (nbrs(a), nbrs(b));
            let common: Vec<usize> = na.intersection(&nb).copied().collect();
            if common.len() != 2 {
                continue;
            }
            // Valences after the collapse: the merged vertex has |na| + |nb| − 4
            // neighbours, each opposite vertex one fewer. None may fall below 3, and only
            // the removal of a tip may leave a 3 (the next pass removes it).
            let removing_tip = na.len() == 3 || nb.len() == 3;
            let min_val = if removing_tip { 3 } else { 4 };
            let val = |v: usize| vt[v].iter().filter(|&&t| !dead_tri[t]).count();
            if na.len() + nb.len() < 4 + min_val || common.iter().any(|&c| val(c) < min_val + 1) {
                continue;
            }
            let Some((ia, ib, _)) = self.local(shared[0], a, b) else {
                continue;
            };
            // Where the merged vertex goes: the curved edge's midpoint, else either end
            // (a tip goes to its neighbour's place, so the tip itself disappears).
            let mut bm = [0.0; 3];
            bm[ia] = 0.5;
            bm[ib] = 0.5;
            let needle = needles.contains(&(a, b));
            let places: Vec<OldPoint> = if nb.len() == 3 {
                vec![self.at[a]]
            } else if na.len() == 3 {
                vec![self.at[b]]
            } else if needle {
                vec![self.at[a], self.at[b]]
            } else {
                vec![self.locate(shared[0], bm), self.at[a], self.at[b]]
            };
            // The triangles that stay, with b renamed a, must keep their orientation and
            // their edges short enough.
            let old_pos = self.pos[a];
            let mut chosen = None;
            for at in places {
                self.pos[a] = self.eval_pos(at);
                let mut ok = true;
                for &t in ring.iter().filter(|t| !shared.contains(t)) {
                    let before = {
                        let v = self.tris[t];
                        let p = |w: usize| if w == a { old_pos } else { self.pos[w] };
                        cross(sub(p(v[1]), p(v[0])), sub(p(v[2]), p(v[0])))
                    };
                    let v = self.tris[t].map(|w| if w == b { a } else { w });
                    let after = self.normal(v);
                    let long = (0..3).any(|e| self.edge_len(v[e], v[(e + 1) % 3]) > l_hi);
                    if dot(before, after) <= 0.25 * norm(before) * norm(after) || long {
                        ok = false;
                        break;
                    }
                }
                if ok {
                    chosen = Some(at);
                    break;
                }
            }
            let Some(at) = chosen else {
                self.pos[a] = old_pos;
                continue;
            };
            self.at[a] = at;
            let olds: Vec<usize> = ring
                .iter()
                .flat_map(|&t| self.charts[t].olds())
                .collect::<BTreeSet<_>>()
                .into_iter()
                .collect();
            let b_pos = self.pos[b];
            for &t in &ring {
                touched[t] = true;
                if shared.contains(&t) {
                    dead_tri[t] = true;
                    continue;
                }
                let chart = if needle {
                    // The end of this triangle that moves (a from old_pos, or b renamed a).
                    let v = self.tris[t];
                    let i = (0..3).find(|&i| v[i] == a || v[i] == b).unwrap_or(0);
                    let from = if v[i] == a { old_pos } else { b_pos };
                    self.moved_chart(t, i, from, self.pos[a])
                        .unwrap_or_else(|| Chart::Project(olds.clone()))
                } else {
                    Chart::Project(olds.clone())
                };
                self.tris[t] = self.tris[t].map(|w| if w == b { a } else { w });
                self.charts[t] = chart;
            }
            self.alive[b] = false;
            count += 1;
        }
        // Drop the removed triangles.
        let mut i = 0;
        self.tris.retain(|_| {
            i += 1;
            !dead_tri[i - 1]
        });
        let mut i = 0;
        self.charts.retain(|_| {
            i += 1;
            !dead_tri[i - 1]
        });
        count
    }

    fn flip_pass(&mut self, q_t_max: f64) -> usize {
        let edges: Vec<((usize, usize), Vec<usize>)> = self
            .edges()
            .into_iter()
            .filter(|(_, ts)| ts.len() == 2)
            .collect();
        let existing: BTreeSet<(usize, usize)> = edges.iter().map(|(e, _)| *e).collect();
        let mut added: BTreeSet<(usize, usize)> = BTreeSet::new();
        let mut touched = vec![false; self.tris.len()];
        let mut valence: Vec<usize> = self.vertex_tris().iter().map(Vec::len).collect();
        let mut count = 0;
        for ((a, b), ts) in edges {
            let (t1, t2) = (ts[0], ts[1]);
            if touched[t1] || touched[t2] {
                continue;
            }
            let q_old = self.q_t(self.tris[t1]).max(self.q_t(self.tris[t2]));
            if q_old <= q_t_max {
                continue;
            }
            let Some((i1, j1, k1)) = self.local(t1, a, b) else {
                continue;
            };
            let Some((_, _, k2)) = self.local(t2, a, b) else {
                continue;
            };
            let (v1, v2) = (self.tris[t1], self.tris[t2]);
            let (p, q, c, d) = (v1[i1], v1[j1], v1[k1], v2[k2]);
            let key = (c.min(d), c.max(d));
            // A flip takes one neighbour from p and q: neither may be left with three (a
            // pyramid tip, which the flow sharpens into a spike; the remeshing that flipped
            // freely made 3 such vertices on the bunny by t = 0.036, none were there at t = 0).
            if c == d
                || existing.contains(&key)
                || added.contains(&key)
                || valence[p] < 5
                || valence[q] < 5
            {
                continue;
            }
            // t1 = (p, q, c) and t2 = (q, p, d), counter-clockwise; the flipped pair
            // (p, d, c), (d, q, c) keeps that orientation.
            let n1 = [p, d, c];
            let n2 = [d, q, c];
            let q_new = self.q_t(n1).max(self.q_t(n2));
            let (o1, o2) = (self.normal(v1), self.normal(v2));
            let (m1, m2) = (self.normal(n1), self.normal(n2));
            let nearly_flat = dot(o1, o2) > 0.985 * norm(o1) * norm(o2);
            let oriented = dot(m1, o1) > 0.0 && dot(m2, o1) > 0.0 && dot(m1, m2) > 0.0;
            if q_new >= q_old || !nearly_flat || !oriented {
                continue;
            }
            let olds: Vec<usize> = self.charts[t1]
                .olds()
                .into_iter()
                .chain(self.charts[t2].olds())
                .collect::<BTreeSet<_>>()
                .into_iter()
                .collect();
            self.tris[t1] = n1;
            self.tris[t2] = n2;
            self.charts[t1] = Chart::Project(olds.clone());
            self.charts[t2] = Chart::Project(olds);
            touched[t1] = true;
            touched[t2] = true;
            added.insert(key);
            valence[p] -= 1;
            valence[q] -= 1;
            valence[c] += 1;
            valence[d] += 1;
            count += 1;
        }
        count
    }
}

/// One remeshing pass over `surface` (splits, then collapses, then flips); `None` when no
/// edge needs it. Returns the new surface and `fields` carried over to it.
pub fn remesh(
    surface: &Surface,
    params: &RemeshParams,
    fields: &Fields,
) -> Option<(Surface, Fields, RemeshStats)> {
    let nv = surface.flat.vertices.len();
    let unit = |l: usize| {
        let mut b = [0.0; 3];
        b[l] = 1.0;
        b
    };
    let mut w = Work {
        old: surface,
        basis: LagrangeBasis::new(surface.order()),
        tris: surface.flat.triangles.clone(),
        charts: (0..surface.n_cells())
            .map(|t| Chart::Exact {
                old: t,
                bary: [unit(0), unit(1), unit(2)],
            })
            .collect(),
        pos: surface.nodes[..nv].to_vec(),
        at: vec![
            OldPoint {
                tri: 0,
                bary: [1.0, 0.0, 0.0]
            };
            nv
        ],
        alive: vec![true; nv],
    };
    for (t, tri) in surface.flat.triangles.iter().enumerate() {
        for (l, &v) in tri.iter().enumerate() {
            w.at[v] = OldPoint {
                tri: t,
                bary: unit(l),
            };
        }
    }
    let mut stats = RemeshStats::default();
    // Split only once some edge passed l_hi, then down to l_split (hysteresis); collapse
    // only once some h_T fell below l_lo, then up to l_merge. The tests walk the triangles'
    // edges: no edge map is built on the steps without an event.
    // One walk for both tests: the largest and the smallest h_T.
    let (h_lo, h_hi) = w.tris.iter().fold((f64::INFINITY, 0.0_f64), |(lo, hi), t| {
        let h = (0..3)
            .map(|e| w.edge_len(t[e], t[(e + 1) % 3]))
            .fold(0.0, f64::max);
        (lo.min(h), hi.max(h))
    });
    let l_split = match params.l_split {
        Some(l) if h_hi > params.l_hi => l.min(params.l_hi),
        _ => params.l_hi,
    };
    let l_merge = match params.l_merge {
        Some(l) if h_lo < params.l_lo => l.max(params.l_lo),
        _ => params.l_lo,
    };
    for _ in 0..4 {
        let s = w.split_pass(l_split);
        stats.splits += s;
        if s == 0 {
            break;
        }
    }
    // A merged triangle may not get an edge above l_split either: the next event would
    // split it again.
    stats.collapses += w.collapse_pass(
        l_merge,
        params.l_split.unwrap_or(params.l_hi).min(params.l_hi),
        params.q_needle,
    );
    stats.flips += w.flip_pass(params.q_t_max);
    if !stats.any() {
        return None;
    }
    // Compact the vertices.
    let mut map = vec![usize::MAX; w.pos.len()];
    let mut vertices = Vec::new();
    let mut at = Vec::new();
    for v in 0..w.pos.len() {
        if w.alive[v] {
            map[v] = vertices.len();
            vertices.push(w.pos[v]);
            at.push(w.at[v]);
        }
    }
    let old_tris = std::mem::take(&mut w.tris);
    let tris: Vec<[usize; 3]> = old_tris.iter().map(|t| t.map(|v| map[v])).collect();
    let k = surface.order();
    let velocity = number_nodes(&tris, vertices.len(), k);
    let pressure = number_nodes(&tris, vertices.len(), k.saturating_sub(1).max(1));
    w.tris = old_tris;
    let points = |num: &crate::mesh::lagrange::Numbering| -> Vec<OldPoint> {
        num.sources
            .iter()
            .enumerate()
            .map(|(g, &(t, b))| {
                if g < vertices.len() {
                    at[g]
                } else {
                    w.locate(t, b)
                }
            })
            .collect()
    };
    let vpts = points(&velocity);
    let ppts = points(&pressure);
    let nodes: Vec<Vec3> = vpts.iter().map(|&p| w.eval_pos(p)).collect();
    let kb = LagrangeBasis::new(k);
    let pb = LagrangeBasis::new(k.saturating_sub(1).max(1));
    let eval_on = |basis: &LagrangeBasis,
                   num: &crate::mesh::lagrange::Numbering,
                   p: OldPoint,
                   f: &dyn Fn(usize) -> f64| {
        let ev = basis.eval([p.bary[1], p.bary[2]]);
        num.cell(p.tri)
            .iter()
            .enumerate()
            .map(|(a, &g)| ev.values[a] * f(g))
            .sum::<f64>()
    };
    let vectors = fields
        .vectors
        .iter()
        .map(|f| {
            if f.is_empty() {
                return Vec::new();
            }
            vpts.iter()
                .map(|&p| {
                    std::array::from_fn(|c| eval_on(&kb, &surface.velocity, p, &|g: usize| f[g][c]))
                })
                .collect()
        })
        .collect();
    let scalars = fields
        .scalars
        .iter()
        .map(|f| {
            if f.is_empty() {
                return Vec::new();
            }
            vpts.iter()
                .map(|&p| eval_on(&kb, &surface.velocity, p, &|g: usize| f[g]))
                .collect()
        })
        .collect();
    let pressure_fields = fields
        .pressure
        .iter()
        .map(|f| {
            if f.is_empty() {
                return Vec::new();
            }
            ppts.iter()
                .map(|&p| eval_on(&pb, &surface.pressure, p, &|g: usize| f[g]))
                .collect()
        })
        .collect();
    let new = Surface {
        name: surface.name.clone(),
        flat: TriMesh {
            vertices,
            triangles: tris,
        },
        velocity,
        pressure,
        nodes,
        exact: surface.exact,
    };
    Some((
        new,
        Fields {
            vectors,
            scalars,
            pressure: pressure_fields,
        },
        stats,
    ))
}

/// Moves the non-vertex P_k nodes whose tangential offset from their flat position (the
/// node's place on the straight triangle, as it was numbered) exceeds `threshold` times
/// their edge length back to the closest point of that flat position on the curved surface,
/// and carries the fields with them: a reparametrization of the same curved surface,
/// with the triangulation and the vertices unchanged.
///
/// Why: a P2 edge folds when its mid-edge node reaches ¼ of the edge (the map's Jacobian at
/// the vertex ∝ 1 − 4·along), and a node that drifts across its chord thins the triangle on
/// that side. Tangential node motion carries no physics, so the node may be put back
/// anywhere on the surface. Every field at the new node is the old P_k field evaluated at
/// the same point of the old surface (old triangle, barycentrics), and the history fields
/// (Y^n, u^{n−1}, …) with it: each is then the old discrete history of that surface point,
/// so the BDF2 differences see no jump. The change of the surface is the P_k interpolation
/// error of the old surface at the moved nodes, O(h^{k+1}).
///
/// `fields.pressure` is left alone: for k = 2 the pressure lives on the vertices, which do
/// not move. For k ≥ 3 the pressure's edge nodes belong to a reparametrized triangle too,
/// and this is not done (no moves for k ≠ 2; the run's configuration refuses it).
///
/// Returns the moved nodes with their old positions.
pub fn recenter_nodes(
    surface: &mut Surface,
    fields: &mut Fields,
    threshold: f64,
) -> Vec<(usize, Vec3)> {
    if surface.order() != 2 {
        return Vec::new();
    }
    let num = &surface.velocity;
    let nv = surface.flat.vertices.len();
    // Node → the triangles that hold it, in triangle order (deterministic).
    let mut holders: Vec<Vec<usize>> = vec![Vec::new(); num.n_nodes];
    for t in 0..surface.n_cells() {
        for &g in &num.cell(t)[3..] {
            holders[g].push(t);
        }
    }
    let x = &surface.nodes;
    let basis = LagrangeBasis::new(2);
    let mut nodes = Vec::new();
    let mut moves: Vec<(usize, OldPoint)> = Vec::new();
    for g in nv..num.n_nodes {
        let (t, b) = num.sources[g];
        let v = num.cell(t);
        let (xa, xb, xc) = (x[v[0]], x[v[1]], x[v[2]]);
        let flat = mix3(b, [xa, xb, xc]);
        let w = sub(x[g], flat);
        let mut n = [0.0; 3];
        for &s in &holders[g] {
            let c = num.cell(s);
            let ns = cross(sub(x[c[1]], x[c[0]]), sub(x[c[2]], x[c[0]]));
            let l = norm(ns);
            if l > 0.0 {
                for i in 0..3 {
                    n[i] += ns[i] / l;
                }
            }
        }
        let ln = norm(n);
        if ln == 0.0 {
            continue;
        }
        let n = n.map(|c| c / ln);
        let wn = dot(w, n);
        let wt = [w[0] - wn * n[0], w[1] - wn * n[1], w[2] - wn * n[2]];
        // The edge's chord: the two vertices with a nonzero barycentric coordinate.
        let ends: Vec<Vec3> = (0..3).filter(|&i| b[i] > 0.0).map(|i| x[v[i]]).collect();
        let h = match ends.as_slice() {
            [p, q] => norm(sub(*p, *q)),
            _ => continue,
        };
        if norm(wt) <= threshold * h {
            continue;
        }
        let mut best = (f64::INFINITY, None);
        for &s in &holders[g] {
            surface.cell_nodes(s, &mut nodes);
            let (d, xi) = closest_on_curved_triangle(&basis, &nodes, flat);
            if d < best.0 {
                best = (
                    d,
                    Some(OldPoint {
                        tri: s,
                        bary: [1.0 - xi[0] - xi[1], xi[0], xi[1]],
                    }),
                );
            }
        }
        if let (_, Some(p)) = best {
            moves.push((g, p));
        }
    }
    // All values from the old fields first (Jacobi), then written.
    let eval = |p: OldPoint, f: &dyn Fn(usize) -> f64| -> f64 {
        let ev = basis.eval([p.bary[1], p.bary[2]]);
        num.cell(p.tri)
            .iter()
            .enumerate()
            .map(|(a, &g)| ev.values[a] * f(g))
            .sum()
    };
    let new_x: Vec<Vec3> = moves
        .iter()
        .map(|&(_, p)| std::array::from_fn(|c| eval(p, &|g| x[g][c])))
        .collect();
    let new_vectors: Vec<Vec<Vec3>> = fields
        .vectors
        .iter()
        .map(|f| {
            if f.is_empty() {
                return Vec::new();
            }
            moves
                .iter()
                .map(|&(_, p)| std::array::from_fn(|c| eval(p, &|g| f[g][c])))
                .collect()
        })
        .collect();
    let new_scalars: Vec<Vec<f64>> = fields
        .scalars
        .iter()
        .map(|f| {
            if f.is_empty() {
                return Vec::new();
            }
            moves.iter().map(|&(_, p)| eval(p, &|g| f[g])).collect()
        })
        .collect();
    let mut old = Vec::with_capacity(moves.len());
    for (i, &(g, _)) in moves.iter().enumerate() {
        old.push((g, std::mem::replace(&mut surface.nodes[g], new_x[i])));
        for (f, nf) in fields.vectors.iter_mut().zip(&new_vectors) {
            if !nf.is_empty() {
                f[g] = nf[i];
            }
        }
        for (f, nf) in fields.scalars.iter_mut().zip(&new_scalars) {
            if !nf.is_empty() {
                f[g] = nf[i];
            }
        }
    }
    old
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fe::geometry::ReferenceElement;

    fn closed_manifold(s: &Surface) {
        let mut count: BTreeMap<(usize, usize), usize> = BTreeMap::new();
        for t in &s.flat.triangles {
            for e in 0..3 {
                let (a, b) = (t[e], t[(e + 1) % 3]);
                *count.entry((a, b)).or_default() += 1;
                assert!(
                    !s.flat.triangles.iter().any(|u| u == &[t[0], t[0], t[0]]),
                    "degenerate triangle"
                );
            }
        }
        // Every directed edge once, and its reverse once: closed and consistently oriented.
        for (&(a, b), &n) in &count {
            assert_eq!(n, 1, "edge ({a}, {b}) used {n} times");
            assert_eq!(count.get(&(b, a)), Some(&1), "edge ({a}, {b}) has no twin");
        }
    }

    /// Area and volume with a degree-30 rule, so that the quadrature error of √g (which
    /// differs between a triangle and its two halves) is below round-off.
    fn av(s: &Surface) -> (f64, f64) {
        let re = ReferenceElement::with_quadrature(
            s.order(),
            crate::fe::quadrature::QuadratureRule::with_degree(30),
        );
        crate::measure::area_volume(s, &re).unwrap()
    }

    /// Splits keep the curved surface and every P_k field exactly: a field equal to X is
    /// still X on the new nodes, and area and volume agree to round-off.
    #[test]
    fn splits_are_exact() {
        for k in [2, 3] {
            let (s, _) = crate::mesh::load::load_surface("perturbed-sphere:1", k).unwrap();
            let (h, _, _) = s.edge_stats();
            let p = RemeshParams {
                l_hi: 0.8 * h,
                l_split: None,
                l_merge: None,
                l_lo: 0.0,
                q_t_max: f64::INFINITY,
                q_needle: f64::MAX,
            };
            let f = Fields {
                vectors: vec![s.nodes.clone()],
                scalars: vec![s.nodes.iter().map(|x| x[0] * x[1]).collect()],
                pressure: vec![],
            };
            let (r, g, st) = remesh(&s, &p, &f).expect("long edges split");
            assert!(
                st.splits > 0 && st.collapses == 0 && st.flips == 0,
                "{st:?}"
            );
            closed_manifold(&r);
            assert!(r.n_cells() > s.n_cells());
            let ((a0, v0), (a1, v1)) = (av(&s), av(&r));
            assert!((a1 - a0).abs() < 1e-11 * a0, "k = {k}: area {a0} → {a1}");
            assert!(
                (v1 - v0).abs() < 1e-11 * v0.abs(),
                "k = {k}: volume {v0} → {v1}"
            );
            for (x, y) in r.nodes.iter().zip(&g.vectors[0]) {
                assert!(norm(sub(*x, *y)) < 1e-13, "field X ≠ X: {x:?} {y:?}");
            }
        }
    }

    /// Hysteresis: no event while every edge is at most l_hi, however many exceed l_split;
    /// once one edge passes l_hi, the event splits as a plain pass at l_split would.
    #[test]
    fn splits_wait_for_l_hi_then_go_down_to_l_split() {
        let (s, _) = crate::mesh::load::load_surface("perturbed-sphere:1", 2).unwrap();
        let (h, _, _) = s.edge_stats();
        let with = |l_hi: f64, l_split: Option<f64>| RemeshParams {
            l_hi,
            l_split,
            l_lo: 0.0,
            l_merge: None,
            q_t_max: f64::INFINITY,
            q_needle: f64::MAX,
        };
        assert!(remesh(&s, &with(1.01 * h, Some(0.8 * h)), &Fields::default()).is_none());
        let (_, _, hyst) = remesh(&s, &with(0.99 * h, Some(0.8 * h)), &Fields::default())
            .expect("the longest edge triggers");
        let (_, _, plain) =
            remesh(&s, &with(0.8 * h, None), &Fields::default()).expect("edges above 0.8 h");
        let (_, _, one) =
            remesh(&s, &with(0.99 * h, None), &Fields::default()).expect("the longest edge");
        assert_eq!(hyst, plain);
        assert!(one.splits < hyst.splits, "{one:?} {hyst:?}");
    }

    /// The same hysteresis for collapses: no event while every h_T is at least l_lo,
    /// however many are below l_merge; once one falls below l_lo, the event collapses as a
    /// plain pass at l_merge would, and more than at l_lo alone. The merged triangles'
    /// edges stay at most l_split.
    #[test]
    fn collapses_wait_for_l_lo_then_go_up_to_l_merge() {
        let (s, _) = crate::mesh::load::load_surface("perturbed-sphere:2", 2).unwrap();
        let (h, q_s, _) = s.edge_stats();
        let h_min = h / q_s;
        let with = |l_lo: f64, l_merge: Option<f64>| RemeshParams {
            l_hi: 2.0 * h,
            l_split: Some(1.5 * h),
            l_lo,
            l_merge,
            q_t_max: f64::MAX,
            q_needle: f64::MAX,
        };
        let f = Fields::default();
        assert!(remesh(&s, &with(0.99 * h_min, Some(1.2 * h_min)), &f).is_none());
        let (r, _, hyst) = remesh(&s, &with(1.01 * h_min, Some(1.2 * h_min)), &f)
            .expect("the smallest triangle triggers");
        let (_, _, plain) = remesh(&s, &with(1.2 * h_min, None), &f).expect("below 1.2 h_min");
        let (_, _, one) = remesh(&s, &with(1.01 * h_min, None), &f).expect("the smallest");
        assert_eq!(hyst, plain);
        assert!(one.collapses < hyst.collapses, "{one:?} {hyst:?}");
        closed_manifold(&r);
        let (h_after, _, _) = r.edge_stats();
        assert!(
            h_after <= 1.5 * h,
            "an edge of {h_after} > l_split = {}",
            1.5 * h
        );
    }

    /// A needle pair (edge (a, b) of sphere:2 split at 4 % of its length from a, so that the
    /// two triangles on a–m have q_T ≈ 25) is collapsed onto one end and the triangulation is
    /// the original one again. The kept end's triangles keep their P_k nodes (up to those on
    /// an edge shared with a continued triangle), the others' come from their old maps
    /// continued over the short edge, so the surface moves
    /// by far less than the needles' area: |ΔA| below the needles' area, ΔV likewise, and a
    /// field equal to X stays X on the new nodes. Without `q_needle` nothing happens (the
    /// needles are larger than l_lo).
    #[test]
    fn a_needle_is_collapsed_onto_one_end() {
        let k = 2;
        let (s0, _) = crate::mesh::load::load_surface("sphere:2", k).unwrap();
        let mut flat = s0.flat.clone();
        let (a, b) = (flat.triangles[0][0], flat.triangles[0][1]);
        let m = flat.vertices.len();
        let (pa, pb) = (flat.vertices[a], flat.vertices[b]);
        let x = std::array::from_fn::<f64, 3, _>(|c| pa[c] + 0.04 * (pb[c] - pa[c]));
        flat.vertices.push(x.map(|v| v / norm(x)));
        let mut tris = Vec::new();
        for t in &flat.triangles {
            match (0..3).find(|&i| {
                let (p, q) = (t[i], t[(i + 1) % 3]);
                (p, q) == (a, b) || (p, q) == (b, a)
            }) {
                Some(i) => {
                    let (p, q, r) = (t[i], t[(i + 1) % 3], t[(i + 2) % 3]);
                    tris.push([p, m, r]);
                    tris.push([m, q, r]);
                }
                None => tris.push(*t),
            }
        }
        flat.triangles = tris;
        let s = Surface::new("needle", flat, k, s0.exact);
        let flat_m = |s: &Surface| s.flat.vertices[m];
        let q_max = |s: &Surface| s.triangle_quality().iter().cloned().fold(0.0, f64::max);
        assert!(q_max(&s) > 20.0, "the needles' q_T {}", q_max(&s));
        let (h, q_s, _) = s.edge_stats();
        let p = RemeshParams {
            l_hi: 2.0 * h,
            l_split: None,
            l_lo: 0.5 * h / q_s,
            l_merge: None,
            q_t_max: f64::MAX,
            q_needle: f64::MAX,
        };
        let f = Fields {
            vectors: vec![s.nodes.clone()],
            scalars: vec![],
            pressure: vec![],
        };
        assert!(remesh(&s, &p, &f).is_none(), "no needle collapse asked for");
        let (r, g, st) = remesh(
            &s,
            &RemeshParams {
                q_needle: 10.0,
                ..p
            },
            &f,
        )
        .expect("the needles are collapsed");
        assert_eq!(st.collapses, 1, "{st:?}");
        assert_eq!(r.flat.triangles.len(), s0.flat.triangles.len());
        closed_manifold(&r);
        assert!(
            q_max(&r) < 0.5 * q_max(&s),
            "q_T {} → {}",
            q_max(&s),
            q_max(&r)
        );
        // The needles' area: two triangles of base |a m| and height about |a b| sin 60°.
        let needles = 0.04 * norm(sub(pb, pa)).powi(2) * 0.9;
        let ((a0, v0), (a1, v1)) = (av(&s), av(&r));
        assert!(
            (a1 - a0).abs() < needles,
            "area {a0} → {a1}, needles {needles}"
        );
        assert!((v1 - v0).abs() < needles, "volume {v0} → {v1}");
        for (x, y) in r.nodes.iter().zip(&g.vectors[0]) {
            assert!(norm(sub(*x, *y)) < 1e-13, "field X ≠ X: {x:?} {y:?}");
        }
        // The kept end's other triangles keep their P_k nodes, up to the nodes on an edge they
        // share with a continued triangle (numbered from whichever comes first): those move
        // by the continued map's error, which must be far below the needle's size |a m|.
        let kept = r
            .flat
            .vertices
            .iter()
            .position(|v| *v == pa || *v == flat_m(&s));
        let kept_pos = r.flat.vertices[kept.expect("one end is kept")];
        let s_am = norm(sub(pa, flat_m(&s)));
        let mut old_cells: Vec<Vec<Vec3>> = Vec::new();
        let mut nodes = Vec::new();
        for t in 0..s.n_cells() {
            s.cell_nodes(t, &mut nodes);
            if nodes[..3].contains(&kept_pos) {
                old_cells.push(nodes.clone());
            }
        }
        let mut same = 0;
        for t in 0..r.n_cells() {
            r.cell_nodes(t, &mut nodes);
            let d = old_cells
                .iter()
                .filter(|c| c[..3] == nodes[..3])
                .map(|c| {
                    c.iter()
                        .zip(&nodes)
                        .map(|(x, y)| norm(sub(*x, *y)))
                        .fold(0.0, f64::max)
                })
                .fold(f64::INFINITY, f64::min);
            if d.is_finite() {
                assert!(
                    d < 0.01 * s_am,
                    "triangle {t} moved by {d:e}, |a m| = {s_am:e}"
                );
                same += 1;
            }
        }
        assert_eq!(same, 3, "the kept end's triangles beside the needles' ring");
    }

    /// The thresholds of a mesh: q_S ≤ 1.5 q_S(0)/lo_fraction where q_S(0) ≥ 1.78 (the
    /// bunny), and a split's children (h_T ≥ l_split/2) lie above l_merge on every mesh.
    #[test]
    fn initial_thresholds() {
        for mesh in ["bunny:1500", "sphere:2", "perturbed-sphere:1"] {
            let (s, _) = crate::mesh::load::load_surface(mesh, 2).unwrap();
            let (h, q_s, _) = s.edge_stats();
            for lo in [LO_FRACTION, 1.0] {
                let p = RemeshParams::from_initial(&s, lo);
                let (l_split, l_merge) = (p.l_split.unwrap(), p.l_merge.unwrap());
                assert!(l_split / 2.0 > l_merge, "{mesh}: {p:?}");
                assert!(p.l_lo <= lo * h / q_s * (1.0 + 1e-12), "{mesh}: {p:?}");
                if q_s >= 1.78 {
                    let bound = 1.5 * q_s / lo;
                    assert!(
                        (p.l_hi / p.l_lo - bound).abs() < 1e-9 * q_s,
                        "{mesh}: {p:?}"
                    );
                }
            }
        }
    }

    /// A checkpoint of a remeshed run stores its triangles and nodes; rebuilding the surface
    /// from them numbers the P_k and P_{k−1} nodes as the remesher did, so the stored state
    /// fits (resume of a remeshed run).
    #[test]
    fn a_remeshed_surface_is_rebuilt_from_its_triangles() {
        let (s, _) = crate::mesh::load::load_surface("perturbed-sphere:1", 3).unwrap();
        let (h, q_s, _) = s.edge_stats();
        let p = RemeshParams {
            l_hi: 0.8 * h,
            l_split: None,
            l_lo: 1.05 * h / q_s,
            l_merge: None,
            q_t_max: 1.5,
            q_needle: f64::MAX,
        };
        let (r, _, _) = remesh(&s, &p, &Fields::default()).unwrap();
        let back = s.with_triangles(r.flat.triangles.clone(), &r.nodes);
        assert_eq!(back.velocity.cells, r.velocity.cells);
        assert_eq!(back.pressure.cells, r.pressure.cells);
        assert_eq!(back.velocity.n_nodes, r.nodes.len());
        assert_eq!(back.flat.vertices, r.flat.vertices);
    }

    /// Edge nodes moved along their chords (and back onto the sphere) are put back near
    /// their edges' middles, and the fields go with them exactly: a field equal to A X + b
    /// (and one equal to x₀) is still A X + b (x₀) at the moved nodes, because both are
    /// the same P2 combination of the old nodes at the same old point. Nodes within the
    /// threshold stay where they are.
    #[test]
    fn drifted_edge_nodes_are_put_back_with_their_fields() {
        let (mut s, _) = crate::mesh::load::load_surface("sphere:2", 2).unwrap();
        let nv = s.flat.vertices.len();
        let mut shifted = 0;
        for g in nv..s.nodes.len() {
            if g % 3 != 0 {
                continue;
            }
            let (t, b) = s.velocity.sources[g];
            let v = s.velocity.cell(t);
            let ends: Vec<usize> = (0..3).filter(|&i| b[i] > 0.0).map(|i| v[i]).collect();
            let d = sub(s.nodes[ends[1]], s.nodes[ends[0]]);
            let x: Vec3 = std::array::from_fn(|c| s.nodes[g][c] + 0.2 * d[c]);
            let r = norm(x);
            s.nodes[g] = x.map(|c| c / r);
            shifted += 1;
        }
        let a = [[0.3, -1.2, 0.5], [0.7, 0.1, -0.4], [-0.2, 0.9, 1.1]];
        let lin = |x: Vec3| -> Vec3 {
            std::array::from_fn(|i| a[i][0] * x[0] + a[i][1] * x[1] + a[i][2] * x[2] + 0.1)
        };
        let mut f = Fields {
            vectors: vec![s.nodes.iter().map(|&x| lin(x)).collect()],
            scalars: vec![s.nodes.iter().map(|x| x[0]).collect()],
            pressure: vec![],
        };
        let moved = recenter_nodes(&mut s, &mut f, 0.1);
        assert_eq!(moved.len(), shifted);
        let mut worst: f64 = 0.0;
        for g in nv..s.nodes.len() {
            let (t, b) = s.velocity.sources[g];
            let v = s.velocity.cell(t);
            let flat = mix3(b, [s.nodes[v[0]], s.nodes[v[1]], s.nodes[v[2]]]);
            let ends: Vec<usize> = (0..3).filter(|&i| b[i] > 0.0).map(|i| v[i]).collect();
            let h = norm(sub(s.nodes[ends[1]], s.nodes[ends[0]]));
            // On the sphere the offset from the chord's middle is radial: its part along the
            // chord measures what is left of the shift.
            let d = sub(s.nodes[ends[1]], s.nodes[ends[0]]);
            worst = worst.max(dot(sub(s.nodes[g], flat), d).abs() / (h * h));
            let want = lin(s.nodes[g]);
            assert!(
                norm(sub(f.vectors[0][g], want)) < 1e-13,
                "node {g}: A X + b not carried"
            );
            assert!((f.scalars[0][g] - s.nodes[g][0]).abs() < 1e-13);
        }
        // The closest point of the chord's middle on the old P2 sphere: its offset along
        // the chord is the P2 surface's deviation from the sphere's symmetry, O(h²) of h.
        assert!(worst < 0.02, "along offset {worst} left");
    }

    /// Collapses and flips change the surface by O(h^{k+1}) only: area and volume move by far
    /// less than one element's share, and the mesh stays closed and oriented.
    #[test]
    fn collapses_and_flips_keep_a_closed_surface() {
        let (s, _) = crate::mesh::load::load_surface("perturbed-sphere:2", 2).unwrap();
        let (h, q_s, _) = s.edge_stats();
        let p = RemeshParams {
            l_hi: f64::INFINITY,
            l_split: None,
            l_lo: 1.05 * h / q_s,
            l_merge: None,
            q_t_max: 1.0,
            q_needle: f64::MAX,
        };
        let (r, _, st) = remesh(&s, &p, &Fields::default()).expect("something to do");
        assert!(st.collapses > 0 && st.flips > 0, "{st:?}");
        closed_manifold(&r);
        let ((a0, v0), (a1, v1)) = (av(&s), av(&r));
        // One element's share of the area is a0 / n; the change is well below that.
        let share = a0 / s.n_cells() as f64;
        assert!((a1 - a0).abs() < 0.1 * share, "area {a0} → {a1}");
        assert!((v1 - v0).abs() < 0.1 * share, "volume {v0} → {v1}");
        // Flips that take every chance (q_t_max = 1) still leave no vertex of valence 3.
        assert_eq!(valences(&r).iter().filter(|&&v| v < 4).count(), 0);
    }

    fn valences(s: &Surface) -> Vec<usize> {
        let mut v = vec![0; s.flat.vertices.len()];
        for t in &s.flat.triangles {
            for &a in t {
                v[a] += 1;
            }
        }
        v
    }

    /// A vertex with three triangles (a pyramid tip) is removed: its triangles become one,
    /// the surface stays closed and oriented, and no vertex of valence below 3 appears.
    #[test]
    fn a_vertex_of_valence_three_is_removed() {
        let (s, _) = crate::mesh::load::load_surface("perturbed-sphere:2", 2).unwrap();
        // Split one triangle at its centroid (on the flat triangle: a tip).
        let mut tris = s.flat.triangles.clone();
        let t = tris[0];
        let mut verts = s.flat.vertices.clone();
        let c: Vec3 =
            std::array::from_fn(|i| (verts[t[0]][i] + verts[t[1]][i] + verts[t[2]][i]) / 3.0);
        let m = verts.len();
        verts.push(c);
        tris[0] = [t[0], t[1], m];
        tris.push([t[1], t[2], m]);
        tris.push([t[2], t[0], m]);
        let flat = TriMesh {
            vertices: verts,
            triangles: tris,
        };
        let s = Surface::new("tip", flat, 2, None);
        assert_eq!(valences(&s).iter().filter(|&&v| v == 3).count(), 1);
        let p = RemeshParams {
            l_hi: f64::INFINITY,
            l_split: None,
            l_lo: 0.0,
            l_merge: None,
            q_t_max: f64::INFINITY,
            q_needle: f64::MAX,
        };
        let (r, _, st) = remesh(&s, &p, &Fields::default()).expect("the tip to remove");
        assert_eq!(st.collapses, 1, "{st:?}");
        closed_manifold(&r);
        assert_eq!(r.n_cells(), s.n_cells() - 2);
        assert!(valences(&r).iter().all(|&v| v >= 3));
        assert_eq!(valences(&r).iter().filter(|&&v| v == 3).count(), 0);
    }
}
