//! VTU/PVD output: structure, binary payloads and node order of curved Lagrange
//! triangles, checked with an XML parser, a base64 decoder and (where installed) meshio.

mod common;

use std::collections::HashMap;
use std::io::Write as _;
use std::path::Path;
use std::process::{Command, Stdio};

use base64::engine::general_purpose::STANDARD;
use base64::Engine as _;
use fds_gpu::io::atomic::IoError;
use fds_gpu::io::vtu::{
    lagrange_triangle_nodes, nodes_per_triangle, write_vtu, LagrangeSurface, PvdWriter, VtuField,
};

/// Octahedron corners and outward-oriented faces.
const CORNERS: [[f64; 3]; 6] = [
    [1.0, 0.0, 0.0],
    [-1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, 0.0, 1.0],
    [0.0, 0.0, -1.0],
];
const FACES: [[usize; 3]; 8] = [
    [0, 2, 4],
    [2, 1, 4],
    [1, 3, 4],
    [3, 0, 4],
    [2, 0, 5],
    [1, 2, 5],
    [3, 1, 5],
    [0, 3, 5],
];

fn lerp(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    [
        a[0] + t * (b[0] - a[0]),
        a[1] + t * (b[1] - a[1]),
        a[2] + t * (b[2] - a[2]),
    ]
}

fn project(p: [f64; 3]) -> [f64; 3] {
    let r = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    [p[0] / r, p[1] / r, p[2] / r]
}

/// A P_k octahedron (k = 1, 2, 3) with all nodes projected to the unit sphere, built by
/// hand: shared edge nodes, VTK order (corners; edges v0→v1, v1→v2, v2→v0; interior).
fn sphere_octahedron(order: usize) -> (Vec<[f64; 3]>, Vec<usize>) {
    assert!((1..=3).contains(&order));
    let mut points: Vec<[f64; 3]> = CORNERS.to_vec();
    // Edge (a, b) with a < b -> its k-1 node ids, ordered from a to b.
    let mut edge_nodes: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    let mut cells = Vec::new();
    for f in FACES {
        cells.extend_from_slice(&f);
        for e in 0..3 {
            let (a, b) = (f[e], f[(e + 1) % 3]);
            let key = (a.min(b), a.max(b));
            let ids = edge_nodes
                .entry(key)
                .or_insert_with(|| {
                    (1..order)
                        .map(|i| {
                            let t = i as f64 / order as f64;
                            points.push(project(lerp(CORNERS[key.0], CORNERS[key.1], t)));
                            points.len() - 1
                        })
                        .collect()
                })
                .clone();
            if a < b {
                cells.extend(ids.iter());
            } else {
                cells.extend(ids.iter().rev());
            }
        }
        if order == 3 {
            let c =
                [0, 1, 2].map(|i| (CORNERS[f[0]][i] + CORNERS[f[1]][i] + CORNERS[f[2]][i]) / 3.0);
            points.push(project(c));
            cells.push(points.len() - 1);
        }
    }
    (points, cells)
}

/// Decodes a `format="binary"` DataArray: checks the UInt64 byte-count header against
/// the payload and returns the payload.
fn decode(node: roxmltree::Node) -> Vec<u8> {
    assert_eq!(node.attribute("format"), Some("binary"));
    let text: String = node
        .text()
        .unwrap_or("")
        .chars()
        .filter(|c| !c.is_whitespace())
        .collect();
    let bytes = STANDARD.decode(text.as_bytes()).expect("valid base64");
    assert!(bytes.len() >= 8, "no UInt64 header");
    let n = u64::from_le_bytes(bytes[..8].try_into().expect("8 bytes")) as usize;
    assert_eq!(
        n,
        bytes.len() - 8,
        "UInt64 header byte count of '{}' does not match its payload",
        node.attribute("Name").unwrap_or("?")
    );
    bytes[8..].to_vec()
}

fn f64s(b: &[u8]) -> Vec<f64> {
    b.chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect()
}

fn i64s(b: &[u8]) -> Vec<i64> {
    b.chunks_exact(8)
        .map(|c| i64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect()
}

fn array<'a, 'i>(parent: roxmltree::Node<'a, 'i>, name: &str) -> roxmltree::Node<'a, 'i> {
    parent
        .children()
        .find(|n| n.has_tag_name("DataArray") && n.attribute("Name") == Some(name))
        .unwrap_or_else(|| panic!("no DataArray '{name}' in <{}>", parent.tag_name().name()))
}

fn child<'a, 'i>(parent: roxmltree::Node<'a, 'i>, tag: &str) -> roxmltree::Node<'a, 'i> {
    parent
        .children()
        .find(|n| n.has_tag_name(tag))
        .unwrap_or_else(|| panic!("no <{tag}> in <{}>", parent.tag_name().name()))
}

/// Writes a P_k sphere with point and cell data and checks everything in the file.
fn check_order(order: usize) -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join(format!("sphere_p{order}.vtu"));
    let (points, cells) = sphere_octahedron(order);
    let npc = nodes_per_triangle(order);
    let n_cells = cells.len() / npc;
    assert_eq!(n_cells, 8);

    // The hand-built node order agrees with the library's description of VTK's layout:
    // node i of a cell is the projection of the flat point at parametric (r, s).
    let rs = lagrange_triangle_nodes(order);
    for (c, f) in cells.chunks(npc).zip(FACES) {
        for (i, &[r, s]) in rs.iter().enumerate() {
            let flat = [0, 1, 2].map(|d| {
                (1.0 - r - s) * CORNERS[f[0]][d] + r * CORNERS[f[1]][d] + s * CORNERS[f[2]][d]
            });
            let want = project(flat);
            let got = points[c[i]];
            let err = (0..3).map(|d| (want[d] - got[d]).abs()).fold(0.0, f64::max);
            assert!(
                err < 1e-14,
                "order {order}: node {i} of a cell is misplaced"
            );
        }
    }

    let phi: Vec<f64> = points.iter().map(|p| p[2]).collect();
    let normal: Vec<f64> = points.iter().flatten().copied().collect();
    let cell_id: Vec<f64> = (0..n_cells).map(|c| c as f64).collect();
    let surf = LagrangeSurface {
        order,
        points: &points,
        cells: &cells,
    };
    write_vtu(
        &path,
        &surf,
        &[
            VtuField {
                name: "phi",
                components: 1,
                values: &phi,
            },
            VtuField {
                name: "normal",
                components: 3,
                values: &normal,
            },
        ],
        &[VtuField {
            name: "cell_id",
            components: 1,
            values: &cell_id,
        }],
    )
    .expect("write_vtu");

    let xml = std::fs::read_to_string(&path).expect("read vtu");
    let doc = roxmltree::Document::parse(&xml).expect("well-formed XML");
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "VTKFile");
    assert_eq!(root.attribute("type"), Some("UnstructuredGrid"));
    assert_eq!(root.attribute("header_type"), Some("UInt64"));
    assert_eq!(root.attribute("byte_order"), Some("LittleEndian"));
    let piece = child(child(root, "UnstructuredGrid"), "Piece");
    assert_eq!(
        piece.attribute("NumberOfPoints"),
        Some(points.len().to_string().as_str())
    );
    assert_eq!(
        piece.attribute("NumberOfCells"),
        Some(n_cells.to_string().as_str())
    );

    let pts = array(child(piece, "Points"), "Points");
    assert_eq!(pts.attribute("type"), Some("Float64"));
    assert_eq!(pts.attribute("NumberOfComponents"), Some("3"));
    let decoded = f64s(&decode(pts));
    let flat: Vec<f64> = points.iter().flatten().copied().collect();
    assert_eq!(decoded, flat, "points differ from the input");

    let cells_el = child(piece, "Cells");
    let conn = array(cells_el, "connectivity");
    assert_eq!(conn.attribute("type"), Some("Int64"));
    let conn: Vec<usize> = i64s(&decode(conn)).iter().map(|&c| c as usize).collect();
    assert_eq!(conn, cells);
    let offsets = array(cells_el, "offsets");
    assert_eq!(offsets.attribute("type"), Some("Int64"));
    let offsets = i64s(&decode(offsets));
    let want: Vec<i64> = (1..=n_cells).map(|c| (c * npc) as i64).collect();
    assert_eq!(offsets, want, "offsets must step by (k+1)(k+2)/2 = {npc}");
    let types = array(cells_el, "types");
    assert_eq!(types.attribute("type"), Some("UInt8"));
    let types = decode(types);
    let want_type = if order == 1 { 5 } else { 69 };
    assert_eq!(types, vec![want_type; n_cells]);

    let pd = child(piece, "PointData");
    let a = array(pd, "phi");
    assert_eq!(a.attribute("NumberOfComponents"), Some("1"));
    assert_eq!(f64s(&decode(a)), phi);
    let a = array(pd, "normal");
    assert_eq!(a.attribute("NumberOfComponents"), Some("3"));
    let v = f64s(&decode(a));
    assert_eq!(v.len(), 3 * points.len());
    assert_eq!(v, normal);
    let cd = child(piece, "CellData");
    let a = array(cd, "cell_id");
    assert_eq!(f64s(&decode(a)), cell_id);

    // Nothing but the output file is left in the directory (no temporary files).
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .expect("read dir")
        .filter_map(|e| e.ok().map(|e| e.file_name()))
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");

    meshio_read_back(&path, &points, &cells, npc);
    vtk_read_back(&path, order);
    dir
}

/// Reads the file with VTK itself (python3-vtk9, installed by .ci/setup) and checks the cell
/// type, that VTK's own parametric node layout of the cell equals
/// [`lagrange_triangle_nodes`], and that VTK's interpolation of every curved cell equals
/// the P_k Lagrange interpolant on our layout at interior points. The one independent check
/// of the node order: required under CI, a visible SKIPPED line elsewhere.
fn vtk_read_back(path: &Path, order: usize) {
    let Some(python) = common::python_with(&["vtk", "numpy"]) else {
        common::skip_or_fail(
            "VTK read-back",
            "no python3 imports vtk and numpy (apt install python3-vtk9)",
        );
        return;
    };
    let script = r#"
import sys
import numpy as np
import vtk
k = int(sys.argv[2])
ours = np.array([float(v) for v in sys.argv[3].split()]).reshape(-1, 2)
mono = [(a, b) for a in range(k + 1) for b in range(k + 1 - a)]
V = np.array([[r ** a * s ** b for (a, b) in mono] for (r, s) in ours])
def basis(r, s):
    return np.linalg.solve(V.T, np.array([r ** a * s ** b for (a, b) in mono]))
rd = vtk.vtkXMLUnstructuredGridReader()
rd.SetFileName(sys.argv[1])
rd.Update()
g = rd.GetOutput()
print("cells", g.GetNumberOfCells(), "points", g.GetNumberOfPoints())
worst = 0.0
for c in range(g.GetNumberOfCells()):
    cell = g.GetCell(c)
    n = cell.GetNumberOfPoints()
    pts = np.array([cell.GetPoints().GetPoint(i) for i in range(n)])
    if c == 0:
        print("type", cell.GetCellType())
        pc = cell.GetParametricCoords()
        print("pcoords", " ".join(repr(pc[3 * i + j]) for i in range(n) for j in range(2)))
    w = [0.0] * n
    for (u, v) in [(1 / 3, 1 / 3), (0.25, 0.5), (0.6, 0.2), (0.1, 0.1)]:
        x = [0.0, 0.0, 0.0]
        cell.EvaluateLocation(vtk.reference(0), [u, v, 0.0], x, w)
        mine = basis(u, v) @ pts
        worst = max(worst, float(np.abs(np.array(x) - mine).max()))
print("max_interpolation_diff", worst)
"#;
    let ours: Vec<String> = lagrange_triangle_nodes(order)
        .into_iter()
        .flatten()
        .map(|v| format!("{v:?}"))
        .collect();
    let out = Command::new(&python)
        .args(["-c", script])
        .arg(path)
        .arg(order.to_string())
        .arg(ours.join(" "))
        .output()
        .expect("run python3");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "VTK failed to read {}:\n{stdout}\n{}",
        path.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !stderr.contains("ERROR") && !stderr.contains("Warning"),
        "VTK complained reading {}:\n{stderr}",
        path.display()
    );
    println!("VTK read back {}:\n{stdout}", path.display());
    let field = |key: &str| -> Vec<f64> {
        stdout
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .unwrap_or_else(|| panic!("no '{key}' in VTK output:\n{stdout}"))
            .split_whitespace()
            .filter_map(|v| v.parse().ok())
            .collect()
    };
    let want_type = if order == 1 { 5.0 } else { 69.0 };
    assert_eq!(field("type "), vec![want_type]);
    let pc = field("pcoords ");
    let ours: Vec<f64> = lagrange_triangle_nodes(order)
        .into_iter()
        .flatten()
        .collect();
    assert_eq!(pc.len(), ours.len());
    for (a, b) in pc.iter().zip(&ours) {
        assert!(
            (a - b).abs() < 1e-12,
            "VTK node layout {pc:?} != ours {ours:?}"
        );
    }
    let diff = field("max_interpolation_diff ")[0];
    assert!(
        diff < 1e-12,
        "VTK interpolates the cells differently: {diff}"
    );
    common::report(&format!(
        "VTK read-back ran ({}, k = {order}): cell type {want_type}, node layout = VTK's, \
         max interpolation difference {diff:.1e}",
        python.display()
    ));
}

/// Reads the file with meshio and compares counts, points and connectivity.
fn meshio_read_back(path: &Path, points: &[[f64; 3]], cells: &[usize], npc: usize) {
    let Some(python) = common::python_with(&["meshio", "numpy"]) else {
        common::skip_or_fail(
            "meshio read-back",
            "no python3 imports meshio and numpy (apt install python3-meshio)",
        );
        return;
    };
    let (n_points, n_cells) = (points.len(), cells.len() / npc);
    // Expected points and connectivity go in on stdin, one line each.
    let script = r#"
import sys
import numpy as np
import meshio
m = meshio.read(sys.argv[1])
want_pts = np.array([float(v) for v in sys.stdin.readline().split()]).reshape(-1, 3)
want_conn = np.array([int(v) for v in sys.stdin.readline().split()])
print("points", m.points.shape[0], m.points.shape[1])
for b in m.cells:
    print("block", b.type, b.data.shape[0], b.data.shape[1])
for k in sorted(m.point_data):
    print("point_data", k, m.point_data[k].size)
for k in sorted(m.cell_data):
    print("cell_data", k, sum(a.size for a in m.cell_data[k]))
print("points_equal", bool(np.array_equal(m.points, want_pts)))
conn = np.concatenate([b.data.ravel() for b in m.cells])
print("connectivity_equal", bool(np.array_equal(conn, want_conn)))
"#;
    let mut input = String::new();
    for v in points.iter().flatten() {
        input.push_str(&format!("{v:?} "));
    }
    input.push('\n');
    for c in cells {
        input.push_str(&format!("{c} "));
    }
    input.push('\n');
    let mut child = Command::new(&python)
        .args(["-c", script])
        .arg(path)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run python3");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(input.as_bytes())
        .expect("write stdin");
    let out = child.wait_with_output().expect("python3 output");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "meshio failed to read {}:\n{}\n{}",
        path.display(),
        stdout,
        String::from_utf8_lossy(&out.stderr)
    );
    println!("meshio read back {}:\n{stdout}", path.display());
    let lines: Vec<&str> = stdout.lines().collect();
    let has = |l: String| assert!(lines.contains(&l.as_str()), "missing '{l}' in:\n{stdout}");
    has(format!("points {n_points} 3"));
    let ty = if npc == 3 {
        "triangle"
    } else {
        "VTK_LAGRANGE_TRIANGLE"
    };
    has(format!("block {ty} {n_cells} {npc}"));
    has(format!("point_data phi {n_points}"));
    has(format!("point_data normal {}", 3 * n_points));
    has(format!("cell_data cell_id {n_cells}"));
    has("points_equal True".to_string());
    has("connectivity_equal True".to_string());
}

#[test]
fn order_2_sphere() {
    check_order(2);
}

#[test]
fn order_3_sphere() {
    check_order(3);
}

#[test]
fn order_1_is_a_linear_triangle() {
    check_order(1);
}

#[test]
fn inconsistent_input_is_rejected_and_nothing_written() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("bad.vtu");
    let (points, cells) = sphere_octahedron(2);
    let surf = LagrangeSurface {
        order: 2,
        points: &points,
        cells: &cells,
    };
    let short = vec![0.0; points.len() - 1];
    let r = write_vtu(
        &path,
        &surf,
        &[VtuField {
            name: "phi",
            components: 1,
            values: &short,
        }],
        &[],
    );
    assert!(matches!(r, Err(IoError::Invalid { .. })), "{r:?}");
    let bad_cells = &cells[..cells.len() - 1];
    let surf = LagrangeSurface {
        order: 2,
        points: &points,
        cells: bad_cells,
    };
    assert!(matches!(
        write_vtu(&path, &surf, &[], &[]),
        Err(IoError::Invalid { .. })
    ));
    let mut oob = cells.clone();
    oob[5] = points.len();
    let surf = LagrangeSurface {
        order: 2,
        points: &points,
        cells: &oob,
    };
    assert!(matches!(
        write_vtu(&path, &surf, &[], &[]),
        Err(IoError::Invalid { .. })
    ));
    assert!(!path.exists());
}

fn pvd_entries(path: &Path) -> Vec<(f64, String)> {
    let xml = std::fs::read_to_string(path).expect("read pvd");
    let doc = roxmltree::Document::parse(&xml).expect("well-formed pvd");
    let root = doc.root_element();
    assert_eq!(root.attribute("type"), Some("Collection"));
    child(root, "Collection")
        .children()
        .filter(|n| n.has_tag_name("DataSet"))
        .map(|n| {
            let t = n
                .attribute("timestep")
                .and_then(|t| t.parse().ok())
                .expect("numeric timestep");
            (t, n.attribute("file").expect("file").to_string())
        })
        .collect()
}

#[test]
fn pvd_add_parse_resume() {
    let dir = tempfile::tempdir().expect("temp dir");
    let path = dir.path().join("run.pvd");
    let mut pvd = PvdWriter::new(&path);
    let frames = [
        (0.0, "frames/f_0000.vtu"),
        (0.1, "frames/f_0001.vtu"),
        (1e-7 + 0.2, "frames/f&<0002>.vtu"),
    ];
    for (i, (t, f)) in frames.iter().enumerate() {
        pvd.add(*t, f).expect("add");
        // The file is complete after every add.
        assert_eq!(pvd_entries(&path).len(), i + 1);
    }
    let want: Vec<(f64, String)> = frames.iter().map(|(t, f)| (*t, f.to_string())).collect();
    assert_eq!(pvd_entries(&path), want, "times must round-trip exactly");
    assert_eq!(pvd.entries(), want.as_slice());

    let mut resumed = PvdWriter::from_existing(&path).expect("from_existing");
    assert_eq!(resumed.entries(), want.as_slice());
    assert_eq!(resumed.path(), path.as_path());
    resumed.truncate_after(0.1);
    assert_eq!(resumed.entries().len(), 2);
    resumed
        .add(0.15, "frames/f_0002.vtu")
        .expect("add after resume");
    let got = pvd_entries(&path);
    assert_eq!(got.len(), 3);
    assert_eq!(got[2], (0.15, "frames/f_0002.vtu".to_string()));

    // Going back in time without truncating, or a non-finite time, is refused.
    assert!(matches!(
        resumed.add(0.05, "x.vtu"),
        Err(IoError::Invalid { .. })
    ));
    assert!(matches!(
        resumed.add(f64::NAN, "x.vtu"),
        Err(IoError::Invalid { .. })
    ));
    assert_eq!(pvd_entries(&path).len(), 3);

    // A missing file is an I/O error naming the path; a non-pvd is a parse error.
    let missing = dir.path().join("missing.pvd");
    let err = PvdWriter::from_existing(&missing).expect_err("missing file");
    assert!(err.to_string().contains("missing.pvd"), "{err}");
    let junk = dir.path().join("junk.pvd");
    std::fs::write(&junk, "hello").expect("write junk");
    assert!(matches!(
        PvdWriter::from_existing(&junk),
        Err(IoError::Parse { .. })
    ));
}
