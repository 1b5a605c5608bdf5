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
smallest √g = |∂_ξx × ∂_ηx| of its P2 map over 19 points of the reference triangle (a 6×6
lattice, i.e. spacing 1/5, on and inside it), with the largest `along` and `sideways` of its
three edges and its longest/shortest chord ratio. The frame times are in the run's
surface.pvd.

Used for the bunny in docs/results/adaptive.md, *Session 26*:
  python3 docs/scripts/mid_edge_positions.py RUN/surface_*.vtu
Needs meshio and numpy (`.ci/setup` installs meshio).
"""
import sys

import meshio
import numpy as np


def offsets(path):
    m = meshio.read(path)
    cells = next((c.data for c in m.cells if c.data.shape[1] == 6), None)
    if cells is None:
        sys.exit(f"{path}: no 6-node (P2) triangles")
    x = m.points
    nrm = np.cross(x[cells[:, 1]] - x[cells[:, 0]], x[cells[:, 2]] - x[cells[:, 0]])
    nrm /= np.linalg.norm(nrm, axis=1)[:, None]
    along, side = {}, {}
    # VTK Lagrange triangle order: vertices 0, 1, 2, then the nodes of edges 01, 12, 20.
    for a, b, k in ((0, 1, 3), (1, 2, 4), (2, 0, 5)):
        v0, v1, mid = x[cells[:, a]], x[cells[:, b]], x[cells[:, k]]
        d = v1 - v0
        dd = (d * d).sum(1)
        w = mid - 0.5 * (v0 + v1)
        wa = (w * d).sum(1) / dd
        rest = w - wa[:, None] * d
        rest -= (rest * nrm).sum(1)[:, None] * nrm
        ws = np.linalg.norm(rest, axis=1) / np.sqrt(dd)
        for node, s_a, s_s in zip(cells[:, k], np.abs(wa), ws):
            along[node] = s_a
            side[node] = max(side.get(node, 0.0), s_s)
    keys = sorted(along)
    return np.array([along[i] for i in keys]), np.array([side[i] for i in keys])


def worst_element(path):
    """(element, min √g, largest along, largest sideways, chord ratio) of the element
    whose P2 map has the smallest √g over a lattice of the reference triangle."""
    m = meshio.read(path)
    cells = next(c.data for c in m.cells if c.data.shape[1] == 6)
    x = m.points[cells]  # (elements, 6, 3)
    pts = [(i / 5, j / 5) for i in range(6) for j in range(6 - i)]
    best = None
    for xi, eta in pts:
        l0, l1, l2 = 1 - xi - eta, xi, eta
        # d/dxi and d/deta of the VTK-ordered P2 basis (vertices, then edges 01, 12, 20).
        dxi = [-(4 * l0 - 1), 4 * l1 - 1, 0.0, 4 * (l0 - l1), 4 * l2, -4 * l2]
        deta = [-(4 * l0 - 1), 0.0, 4 * l2 - 1, -4 * l1, 4 * l1, 4 * (l0 - l2)]
        gx = np.einsum("k,ekc->ec", dxi, x)
        ge = np.einsum("k,ekc->ec", deta, x)
        sg = np.linalg.norm(np.cross(gx, ge), axis=1)
        best = sg if best is None else np.minimum(best, sg)
    e = int(np.argmin(best))
    xe = x[e]
    along, side, chords = [], [], []
    n = np.cross(xe[1] - xe[0], xe[2] - xe[0])
    n /= np.linalg.norm(n)
    for a, b, k in ((0, 1, 3), (1, 2, 4), (2, 0, 5)):
        d = xe[b] - xe[a]
        w = xe[k] - 0.5 * (xe[a] + xe[b])
        wa = w.dot(d) / d.dot(d)
        rest = w - wa * d
        rest -= rest.dot(n) * n
        along.append(abs(wa))
        side.append(np.linalg.norm(rest) / np.linalg.norm(d))
        chords.append(np.linalg.norm(d))
    return e, best[e], max(along), max(side), max(chords) / min(chords)


def main(paths):
    for p in paths:
        a, s = offsets(p)
        e, sg, wa, ws, q = worst_element(p)
        print(
            f"{p}: {a.size} edges, along max {a.max():.3f} (p99 {np.percentile(a, 99):.3f}, "
            f"{int((a > 0.15).sum())} > 0.15), sideways max {s.max():.3f} "
            f"(p99 {np.percentile(s, 99):.3f}); smallest sqrt(g) {sg:.2e} in element {e}: "
            f"along {wa:.3f}, sideways {ws:.3f}, chord ratio {q:.2f}"
        )


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit("usage: mid_edge_positions.py FRAME.vtu [FRAME.vtu ...]")
    main(sys.argv[1:])
