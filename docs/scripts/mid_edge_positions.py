#!/usr/bin/env python3
"""Where the mid-edge nodes of P2 triangles sit along their edges, per VTU frame.

A P2 edge with vertices v0, v1 and mid-edge node m has s = (m − v0)·(v1 − v0)/|v1 − v0|²;
s = 1/2 on a freshly lifted mesh, and the edge's Jacobian at a vertex vanishes at s = 1/4
(or 3/4): the curved element folds there (method §11, *What fails at 0.086 h³*).
Prints, per frame, the range of s over the unique edges, the 99th percentile of |s − 1/2|
and how many edges have |s − 1/2| > 0.15.

Used for the bunny in docs/results/adaptive.md, *Session 26*:
  python3 docs/scripts/mid_edge_positions.py RUN/surface_*.vtu
Needs meshio and numpy (`.ci/setup` installs meshio).
"""
import sys

import meshio
import numpy as np


def positions(path):
    m = meshio.read(path)
    cells = next((c.data for c in m.cells if c.data.shape[1] == 6), None)
    if cells is None:
        sys.exit(f"{path}: no 6-node (P2) triangles")
    x = m.points
    seen, s = set(), []
    # VTK Lagrange triangle order: vertices 0, 1, 2, then the nodes of edges 01, 12, 20.
    for a, b, k in ((0, 1, 3), (1, 2, 4), (2, 0, 5)):
        for v0, v1, mid in zip(cells[:, a], cells[:, b], cells[:, k]):
            if mid in seen:
                continue
            seen.add(mid)
            d = x[v1] - x[v0]
            s.append(np.dot(x[mid] - x[v0], d) / np.dot(d, d))
    return np.array(s)


def main(paths):
    for p in paths:
        s = positions(p)
        dev = np.abs(s - 0.5)
        print(
            f"{p}: {s.size} edges, s in [{s.min():.3f}, {s.max():.3f}], "
            f"p99 |s - 1/2| = {np.percentile(dev, 99):.3f}, "
            f"{int((dev > 0.15).sum())} edges with |s - 1/2| > 0.15"
        )


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit("usage: mid_edge_positions.py FRAME.vtu [FRAME.vtu ...]")
    main(sys.argv[1:])
