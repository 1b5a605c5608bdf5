#!/usr/bin/env python3
"""Where two runs on the same mesh differ: the velocity (and H) difference at matching VTU
frames, split into its normal and tangential parts and into a smooth part (three sweeps of
neighbour averaging over the P_k cells) and the mesh-scale rest.

Used for the perturbed-sphere tau study in the README:
  python3 docs/scripts/velocity_difference.py RUN_A/surface_001600.vtu RUN_B/surface_003200.vtu
Needs meshio and numpy (`.ci/setup` installs meshio).
"""
import sys

import meshio
import numpy as np


def main(path_a, path_b):
    a, b = meshio.read(path_a), meshio.read(path_b)
    ua, ub, nrm = a.point_data["u"], b.point_data["u"], a.point_data["normal"]
    if ua.shape != ub.shape:
        sys.exit("the two frames are not on the same mesh")
    nb = [set() for _ in range(len(a.points))]
    for c in a.cells[0].data:
        for i in c:
            nb[i].update(c)
    nbl = [list(s) for s in nb]

    def smooth(f, sweeps=3):
        g = f.copy()
        for _ in range(sweeps):
            g = np.array([g[s].mean(axis=0) for s in nbl])
        return g

    def rms(f):
        return float(np.sqrt((f.reshape(len(f), -1) ** 2).sum(1).mean()))

    for name, f in [("u_a", ua), ("u_a - u_b", ua - ub)]:
        s = smooth(f)
        fn = (f * nrm).sum(1)
        print(
            f"{name}: rms {rms(f):.4e}, smooth {rms(s):.4e}, mesh-scale {rms(f - s):.4e}, "
            f"normal {rms(fn):.4e}, tangential {rms(f - fn[:, None] * nrm):.4e}"
        )
    dh = (a.point_data["H"] - b.point_data["H"])[:, None]
    s = smooth(dh)
    print(f"H_a - H_b: rms {rms(dh):.4e}, smooth {rms(s):.4e}, mesh-scale {rms(dh - s):.4e}")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
