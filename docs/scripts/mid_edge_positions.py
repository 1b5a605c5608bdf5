#!/usr/bin/env python3
"""Where the mid-edge nodes of P2 triangles sit relative to their edges, per VTU frame.

For an edge v0–v1 with mid-edge node m, d = v1 − v0 and w = m − (v0 + v1)/2:
- along = |w·d| / |d|²: the node's offset along its chord, 0 when lifted. The edge's
  tangent at a vertex, along the chord, is proportional to 1 − 4·along, so a P2 edge folds at
  along = ¼ (the node at ¼ or ¾ of its edge; method §11, *What fails at 0.086 h³*).
- sideways = |w − (w·d̂)d̂ − (w·n̂)n̂| / |d|, with n̂ the flat triangle's normal: the offset
  across the chord within the triangle's plane, 0 when lifted (a curved lift moves the node
  along n̂ only). It is taken for each of the edge's two triangles, the larger kept.
Prints, per frame, the largest `along` and `sideways` over the unique edges, the 99th
percentile of each, and how many edges have along > 0.15; then the element with the
smallest √g = |∂_ξx × ∂_ηx| of its P2 map over the 21 points of spacing 1/5 on and inside
the reference triangle, with the largest `along` and `sideways` of its
three edges and its longest/shortest chord ratio. The frame times are in the run's
surface.pvd.

Used for the bunny in docs/results/adaptive.md, *Session 26*:
  python3 docs/scripts/mid_edge_positions.py RUN/surface_*.vtu
Needs meshio and numpy (`.ci/setup` installs meshio).
"""
import sys

import meshio
import numpy as np


# VTK Lagrange triangle order: vertices 0, 1, 2, then the nodes of edges 01, 12, 20.
EDGES = ((0, 1, 3), (1, 2, 4), (2, 0, 5))


def read_p2(path):
    """The (elements, 6, 3) node coordinates and the (elements, 6) node numbers."""
    m = meshio.read(path)
    cells = next((c.data for c in m.cells if c.data.shape[1] == 6), None)
    if cells is None:
        sys.exit(f"{path}: no 6-node (P2) triangles")
    return m.points[cells], cells


def edge_offsets(x):
    """`along`, `sideways` and the chord length per (element, edge), each (elements, 3)."""
    nrm = np.cross(x[:, 1] - x[:, 0], x[:, 2] - x[:, 0])
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    along, side, chord = [], [], []
    for a, b, k in EDGES:
        d = x[:, b] - x[:, a]
        dd = (d * d).sum(1)
        w = x[:, k] - 0.5 * (x[:, a] + x[:, b])
        wa = (w * d).sum(1) / dd
        rest = w - wa[:, None] * d
        rest -= (rest * nrm).sum(1)[:, None] * nrm
        along.append(np.abs(wa))
        side.append(np.linalg.norm(rest, axis=1) / np.sqrt(dd))
        chord.append(np.sqrt(dd))
    return np.stack(along, 1), np.stack(side, 1), np.stack(chord, 1)


def per_edge(cells, along, side):
    """`along` and `sideways` over the unique edges (keyed by their mid-edge node);
    `sideways` is the larger of the edge's two triangles'."""
    mids = cells[:, 3:].ravel()
    keys, inverse = np.unique(mids, return_inverse=True)
    a = np.zeros(keys.size)
    s = np.zeros(keys.size)
    a[inverse] = along.ravel()
    np.maximum.at(s, inverse, side.ravel())
    return a, s


def min_sqrt_g(x):
    """Per element, the smallest √g of its P2 map over a lattice of the reference
    triangle."""
    best = None
    for i in range(6):
        for j in range(6 - i):
            xi, eta = i / 5, j / 5
            l0, l1, l2 = 1 - xi - eta, xi, eta
            # d/dxi and d/deta of the VTK-ordered P2 basis.
            dxi = [-(4 * l0 - 1), 4 * l1 - 1, 0.0, 4 * (l0 - l1), 4 * l2, -4 * l2]
            deta = [-(4 * l0 - 1), 0.0, 4 * l2 - 1, -4 * l1, 4 * l1, 4 * (l0 - l2)]
            gx = np.einsum("k,ekc->ec", dxi, x)
            ge = np.einsum("k,ekc->ec", deta, x)
            sg = np.linalg.norm(np.cross(gx, ge), axis=1)
            best = sg if best is None else np.minimum(best, sg)
    return best


def main(paths):
    for p in paths:
        x, cells = read_p2(p)
        along, side, chord = edge_offsets(x)
        a, s = per_edge(cells, along, side)
        sg = min_sqrt_g(x)
        e = int(np.argmin(sg))
        print(
            f"{p}: {a.size} edges, along max {a.max():.3f} (p99 {np.percentile(a, 99):.3f}, "
            f"{int((a > 0.15).sum())} > 0.15), sideways max {s.max():.3f} "
            f"(p99 {np.percentile(s, 99):.3f}); smallest sqrt(g) {sg[e]:.2e} in element {e}: "
            f"along {along[e].max():.3f}, sideways {side[e].max():.3f}, "
            f"chord ratio {chord[e].max() / chord[e].min():.2f}"
        )


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit("usage: mid_edge_positions.py FRAME.vtu [FRAME.vtu ...]")
    main(sys.argv[1:])
