//! A real run's VTU frame, read back by an independent reader (meshio, installed by
//! .ci/setup): the area of the curved P_k surface recomputed from the file's points and
//! connectivity with its own quadrature agrees with the run's diagnostics.

mod common;

use std::process::Command;

const AREA_PY: &str = r#"
import sys, meshio, numpy as np
m = meshio.read(sys.argv[1])
k = int(sys.argv[2])
pts = m.points
cells = np.concatenate([c.data for c in m.cells])
# VTK Lagrange triangle nodes of order k (corners, edges v0->v1, v1->v2, v2->v0, interior)
def ref_nodes(k):
    v = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)]
    out = list(v)
    for a, b in [(0, 1), (1, 2), (2, 0)]:
        for s in range(1, k):
            t = s / k
            out.append(((1 - t) * v[a][0] + t * v[b][0], (1 - t) * v[a][1] + t * v[b][1]))
    for j in range(1, k):
        for i in range(1, k):
            if i + j < k:
                out.append((i / k, j / k))
    return np.array(out)
nodes = ref_nodes(k)
exps = [(t - b, b) for t in range(k + 1) for b in range(t + 1)]
V = np.array([[x**a * y**b for (a, b) in exps] for (x, y) in nodes])
C = np.linalg.inv(V)
# collapsed Gauss-Legendre rule, 12x12 points (exact to degree 22 for polynomials)
g, w = np.polynomial.legendre.leggauss(12)
g = 0.5 * (g + 1); w = 0.5 * w
area = 0.0
for ia, a in enumerate(g):
    for ib, b in enumerate(g):
        x, y, wt = a, b * (1 - a), w[ia] * w[ib] * (1 - a)
        dx = np.array([a_ * x**(a_ - 1) * y**b_ if a_ > 0 else 0.0 for (a_, b_) in exps])
        dy = np.array([b_ * x**a_ * y**(b_ - 1) if b_ > 0 else 0.0 for (a_, b_) in exps])
        gx = dx @ C; gy = dy @ C   # basis derivatives at (x, y)
        X = pts[cells]            # (ncells, nloc, 3)
        t1 = np.einsum('j,cjd->cd', gx, X); t2 = np.einsum('j,cjd->cd', gy, X)
        area += wt * np.linalg.norm(np.cross(t1, t2), axis=1).sum()
print(repr(float(area)))
"#;

#[test]
fn vtu_area_read_back_by_meshio() {
    let Some(python) = common::python_with(&["meshio", "numpy"]) else {
        common::skip_or_fail(
            "VTU area read-back",
            "no python3 imports meshio and numpy (apt install python3-meshio)",
        );
        return;
    };
    for k in [2usize, 3] {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("r");
        let st = Command::new(env!("CARGO_BIN_EXE_fds-gpu"))
            .args([
                "--scenario",
                "perturbed-sphere",
                "--mesh",
                "perturbed-sphere:2",
                "--order",
                &k.to_string(),
            ])
            .args(["--steps", "2", "--output-every", "1", "--quiet", "--out"])
            .arg(&dir)
            .status()
            .unwrap();
        assert!(st.success());
        let out = Command::new(&python)
            .args(["-c", AREA_PY])
            .arg(dir.join("surface_000002.vtu"))
            .arg(k.to_string())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let area_file: f64 = String::from_utf8_lossy(&out.stdout).trim().parse().unwrap();
        let csv = std::fs::read_to_string(dir.join("diagnostics.csv")).unwrap();
        let last = csv.lines().last().unwrap();
        let area_run: f64 = last.split(',').nth(2).unwrap().parse().unwrap();
        let rel = (area_file / area_run - 1.0).abs();
        println!("k={k}: area from file {area_file}, from run {area_run}, rel {rel:e}");
        // The run integrates √g with a degree-(2k+2) rule, the reader with a degree-22 rule;
        // √g of a curved element is not polynomial, so they agree to the quadrature error
        // of the coarser rule on these 320 curved elements (about 1e-8 here).
        assert!(rel < 1e-6, "k={k}: {rel}");
    }
}
