"""Renders VTU frames of a run (vertices of the curved cells, coloured by H) to one PNG.

Usage: python3 docs/render_frames.py RUN_DIR OUT.png FRAME [FRAME ...]
(needs meshio and matplotlib; the picture in the README was made this way).
"""
import sys
import meshio
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

run, out, frames = sys.argv[1], sys.argv[2], sys.argv[3:]
fig = plt.figure(figsize=(5 * len(frames), 5))
for i, f in enumerate(frames):
    m = meshio.read(f"{run}/surface_{int(f):06d}.vtu")
    cells = np.concatenate([c.data for c in m.cells])
    k = {3: 1, 6: 2, 10: 3}[cells.shape[1]]
    # split each curved cell into k^2 flat sub-triangles through its Lagrange nodes
    if k == 1:
        tris = cells[:, :3]
    elif k == 2:
        c = cells
        tris = np.concatenate([c[:, [0, 3, 5]], c[:, [3, 1, 4]], c[:, [5, 4, 2]], c[:, [3, 4, 5]]])
    else:
        c = cells
        tris = np.concatenate([
            c[:, [0, 3, 8]], c[:, [3, 4, 9]], c[:, [4, 1, 5]], c[:, [8, 9, 7]], c[:, [9, 6, 7]],
            c[:, [7, 6, 2]], c[:, [3, 9, 8]], c[:, [4, 5, 9]], c[:, [9, 5, 6]]])
    p = m.points
    h = np.asarray(m.point_data["H"]).reshape(-1)
    ax = fig.add_subplot(1, len(frames), i + 1, projection="3d")
    col = h[tris].mean(axis=1)
    surf = ax.plot_trisurf(p[:, 0], p[:, 1], p[:, 2], triangles=tris, cmap="viridis",
                           linewidth=0.1, edgecolor="k", antialiased=True)
    surf.set_array(col)
    ax.set_box_aspect(np.ptp(p, axis=0))
    ax.set_axis_off()
    t = float(m.field_data["TimeValue"][0]) if "TimeValue" in m.field_data else None
    ax.set_title(f"frame {f}" + (f", t = {t:g}" if t is not None else ""))
fig.colorbar(surf, ax=fig.axes, shrink=0.6, label="H (unknown of the scheme)")
fig.savefig(out, dpi=110, bbox_inches="tight")
