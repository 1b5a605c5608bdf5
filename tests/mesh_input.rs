//! Mesh input: readers (OFF, OBJ, PLY, STL) and validation, on the files in `tests/data`
//! (made by `tests/data/good/make_test_data.py`).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::time::Instant;

use fds_gpu::mesh::io::{read_mesh_bytes, read_mesh_file, write_off, MeshFormat};
use fds_gpu::mesh::validate::{validate, MeshReport};
use fds_gpu::mesh::{MeshError, TriMesh};

fn data(dir: &str, name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data")
        .join(dir)
        .join(name)
}

/// Reads and validates a file.
fn load(path: &Path) -> Result<(TriMesh, MeshReport), MeshError> {
    let mut mesh = read_mesh_file(path)?;
    let report = validate(&mut mesh, &path.display().to_string())?;
    Ok((mesh, report))
}

fn load_good(name: &str) -> (TriMesh, MeshReport) {
    let path = data("good", name);
    match load(&path) {
        Ok(r) => r,
        Err(e) => panic!("{name} should be valid, got: {e}"),
    }
}

const OCTAHEDRA: &[&str] = &[
    "octahedron.off",
    "octahedron.obj",
    "octahedron_attributes.obj",
    "octahedron_ascii.ply",
    "octahedron_binary.ply",
    "octahedron_binary_be_double.ply",
    "octahedron_ascii.stl",
    "octahedron_binary.stl",
    "octahedron_binary_solid_header.stl",
];

fn sorted_vertices(mesh: &TriMesh) -> Vec<[f64; 3]> {
    let mut v = mesh.vertices.clone();
    v.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    v
}

#[test]
fn good_octahedra_in_every_format() {
    let (reference, _) = load_good("octahedron.off");
    for name in OCTAHEDRA {
        let (mesh, report) = load_good(name);
        assert_eq!(
            (
                report.vertices,
                report.triangles,
                report.edges,
                report.genus
            ),
            (6, 8, 12, 0),
            "{name}"
        );
        assert!(!report.flipped, "{name}");
        assert!(
            report.notices.is_empty(),
            "{name}: unexpected notices {:?}",
            report.notices
        );
        assert_eq!(mesh.vertices.len(), 6, "{name}");
        assert_eq!(
            sorted_vertices(&mesh),
            sorted_vertices(&reference),
            "{name}: vertex positions differ from octahedron.off"
        );
    }
}

#[test]
fn good_tetrahedron_and_torus() {
    let (_, r) = load_good("tetrahedron.off");
    assert_eq!((r.vertices, r.triangles, r.edges, r.genus), (4, 4, 6, 0));
    let (_, r) = load_good("torus.off");
    assert_eq!(
        (r.vertices, r.triangles, r.edges, r.genus),
        (128, 256, 384, 1)
    );
    assert!(!r.flipped);
}

#[test]
fn inward_octahedron_is_flipped_with_notice() {
    let (outward, _) = load_good("octahedron.off");
    let (mesh, r) = load_good("octahedron_inward.off");
    assert!(r.flipped);
    assert_eq!(r.genus, 0);
    assert!(
        r.notices
            .iter()
            .any(|n| n.contains("orientation was inward; all 8 triangles flipped")),
        "{:?}",
        r.notices
    );
    assert_eq!(
        mesh, outward,
        "flipping must restore the outward octahedron"
    );
    // A second validation changes nothing.
    let mut again = mesh.clone();
    let r2 = validate(&mut again, "again").expect("valid");
    assert!(!r2.flipped && r2.notices.is_empty());
    assert_eq!(again, mesh);
}

#[test]
fn unused_vertex_is_dropped_with_notice() {
    // Also: comments, blank lines and CRLF line ends.
    let (outward, _) = load_good("octahedron.off");
    let (mesh, r) = load_good("octahedron_unused_vertex_crlf.off");
    assert_eq!((r.vertices, r.triangles, r.genus), (6, 8, 0));
    assert!(
        r.notices
            .iter()
            .any(|n| n.contains("1 unused vertices") && n.contains("dropped")),
        "{:?}",
        r.notices
    );
    assert_eq!(mesh, outward);
}

#[test]
fn extension_is_case_insensitive() {
    let dir = tempfile::tempdir().expect("tempdir");
    let upper = dir.path().join("OCTA.OFF");
    std::fs::copy(data("good", "octahedron.off"), &upper).expect("copy");
    let (_, r) = load(&upper).expect("upper-case extension");
    assert_eq!(r.triangles, 8);
    let stl = dir.path().join("octa.Stl");
    std::fs::copy(data("good", "octahedron_binary.stl"), &stl).expect("copy");
    assert_eq!(load(&stl).expect("mixed-case extension").1.triangles, 8);
}

#[test]
fn write_off_round_trips_exactly() {
    let (mut torus, _) = load_good("torus.off");
    // Values that need all 17 digits.
    torus.vertices[0][0] += 1e-13;
    torus.vertices[1][2] = std::f64::consts::PI;
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("out.off");
    write_off(&path, &torus).expect("write");
    let back = read_mesh_file(&path).expect("read back");
    assert_eq!(back, torus);
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .expect("list")
        .filter_map(Result::ok)
        .map(|e| e.file_name())
        .collect();
    assert_eq!(
        leftovers.len(),
        1,
        "temporary file left behind: {leftovers:?}"
    );
    // Writing into a missing directory is an I/O error naming the file.
    let bad = dir.path().join("missing_dir").join("x.off");
    let e = write_off(&bad, &torus).expect_err("must fail");
    assert!(matches!(e, MeshError::Io { .. }));
    assert!(e.to_string().contains("x.off"));
}

#[test]
fn missing_file_is_io_error() {
    let path = data("bad", "does_not_exist.off");
    let e = read_mesh_file(&path).expect_err("missing");
    assert!(matches!(e, MeshError::Io { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(msg.contains("does_not_exist.off"), "{msg}");
}

#[test]
fn validate_rejects_index_out_of_range_in_memory() {
    let (mut mesh, _) = load_good("octahedron.off");
    mesh.triangles[3][1] = 42;
    let e = validate(&mut mesh, "built-in").expect_err("out of range");
    assert!(
        matches!(
            e,
            MeshError::IndexOutOfRange {
                face: 3,
                index: 42,
                vertex_count: 6,
                line: None,
                ..
            }
        ),
        "{e:?}"
    );
    assert!(e
        .to_string()
        .starts_with("built-in: face 3 refers to vertex 42"));
    let mut empty = TriMesh::default();
    assert!(matches!(
        validate(&mut empty, "nothing"),
        Err(MeshError::Empty { .. })
    ));
}

type Check = fn(&MeshError) -> bool;

/// Every file in tests/data/bad with the error it must give and words its message must
/// contain (besides the file name).
fn bad_cases() -> Vec<(&'static str, Check, &'static [&'static str])> {
    use MeshError as E;
    vec![
        // OFF
        (
            "open.off",
            |e| {
                matches!(
                    e,
                    E::OpenEdge {
                        triangle: 3,
                        count: 3,
                        ..
                    }
                )
            },
            &[
                "edge (3, 0) of triangle 3",
                "open (boundary) edge",
                "3 open edges",
            ],
        ),
        (
            "nonmanifold_edge.off",
            |e| matches!(e, E::NonManifoldEdge { edge: [0, 1], .. }),
            &["edge (0, 1) is non-manifold", "shared by 4 triangles"],
        ),
        (
            "nonmanifold_vertex.off",
            |e| {
                matches!(
                    e,
                    E::NonManifoldVertex {
                        vertex: 0,
                        fans: 2,
                        triangles: 6,
                        ..
                    }
                )
            },
            &["vertex 0 is non-manifold", "2 separate fans"],
        ),
        (
            "inconsistent_orientation.off",
            |e| {
                matches!(
                    e,
                    E::InconsistentOrientation {
                        first: 0,
                        second: 3,
                        flips: 1,
                        ..
                    }
                )
            },
            &[
                "triangles 0 and 3",
                "same direction",
                "inconsistent orientation",
            ],
        ),
        (
            "nonorientable.off",
            |e| matches!(e, E::NonOrientable { .. }),
            &["not orientable"],
        ),
        (
            "degenerate.off",
            |e| {
                matches!(
                    e,
                    E::Degenerate {
                        triangle: 0,
                        repeated_index: false,
                        ..
                    }
                )
            },
            &["triangle 0 (vertices 0, 2, 4) is degenerate (area 0)"],
        ),
        (
            "degenerate_repeated_index.off",
            |e| {
                matches!(
                    e,
                    E::Degenerate {
                        triangle: 2,
                        repeated_index: true,
                        ..
                    }
                )
            },
            &[
                "triangle 2 (vertices 1, 3, 3) is degenerate",
                "repeated vertex index",
            ],
        ),
        (
            "nan.off",
            |e| matches!(e, E::NonFinite { vertex: 3, .. }),
            &["vertex 3 has a non-finite coordinate (NaN, -1, 0)"],
        ),
        (
            "inf.off",
            |e| matches!(e, E::NonFinite { vertex: 2, .. }),
            &["vertex 2 has a non-finite coordinate (0, inf, 0)"],
        ),
        (
            "index_out_of_range.off",
            |e| {
                matches!(
                    e,
                    E::IndexOutOfRange {
                        line: Some(14),
                        face: 5,
                        index: 6,
                        vertex_count: 6,
                        ..
                    }
                )
            },
            &["line 14: face 5 refers to vertex 6", "6 vertices"],
        ),
        (
            "negative_index.off",
            |e| {
                matches!(
                    e,
                    E::IndexOutOfRange {
                        line: Some(10),
                        face: 1,
                        index: -1,
                        ..
                    }
                )
            },
            &["line 10: face 1 refers to vertex -1"],
        ),
        (
            "truncated.off",
            |e| {
                matches!(
                    e,
                    E::Truncated {
                        expected: 8,
                        found: 5,
                        ..
                    }
                )
            },
            &["truncated", "expected 8 faces, but only 5"],
        ),
        (
            "truncated_vertices.off",
            |e| {
                matches!(
                    e,
                    E::Truncated {
                        expected: 6,
                        found: 4,
                        ..
                    }
                )
            },
            &["truncated", "expected 6 vertices, but only 4"],
        ),
        (
            "huge_counts.off",
            |e| {
                matches!(
                    e,
                    E::Truncated {
                        expected: 4_000_000_000,
                        found: 1,
                        ..
                    }
                )
            },
            &["truncated", "4000000000 vertices"],
        ),
        ("empty.off", |e| matches!(e, E::Empty { .. }), &["empty"]),
        (
            "zero_faces.off",
            |e| matches!(e, E::Empty { .. }),
            &["empty", "0 faces"],
        ),
        (
            "two_components.off",
            |e| matches!(e, E::MultipleComponents { sizes, .. } if sizes == &[8, 8]),
            &["2 connected components", "8, 8"],
        ),
        (
            "duplicate_vertex.off",
            |e| {
                matches!(
                    e,
                    E::DuplicateVertex {
                        first: 5,
                        second: 6,
                        duplicates: 1,
                        ..
                    }
                )
            },
            &[
                "vertices 5 and 6 have identical coordinates (0, 0, -1)",
                "splits the surface",
            ],
        ),
        (
            "quad.off",
            |e| {
                matches!(
                    e,
                    E::NonTriangleFace {
                        line: Some(11),
                        face: 0,
                        corners: 4,
                        ..
                    }
                )
            },
            &["line 11: face 0 has 4 vertices", "only triangles"],
        ),
        (
            "bad_header.off",
            |e| matches!(e, E::Parse { line: Some(1), .. }),
            &["line 1", "expected the header 'OFF', found 'OFX'"],
        ),
        (
            "short_vertex_line.off",
            |e| matches!(e, E::Parse { line: Some(5), .. }),
            &["line 5: vertex 2: expected 3 coordinates, found 2"],
        ),
        (
            "trailing_content.off",
            |e| matches!(e, E::Parse { line: Some(17), .. }),
            &["line 17", "unexpected content after the 8 faces"],
        ),
        (
            "binary_garbage.off",
            |e| matches!(e, E::Parse { .. }),
            &["line 1"],
        ),
        // OBJ
        (
            "index_out_of_range.obj",
            |e| {
                matches!(
                    e,
                    E::IndexOutOfRange {
                        line: Some(11),
                        face: 2,
                        index: 7,
                        vertex_count: 6,
                        ..
                    }
                )
            },
            &["line 11: face 2 refers to vertex 7"],
        ),
        (
            "nan.obj",
            |e| matches!(e, E::NonFinite { vertex: 1, .. }),
            &["vertex 1 has a non-finite coordinate"],
        ),
        (
            "quad.obj",
            |e| {
                matches!(
                    e,
                    E::NonTriangleFace {
                        face: 0,
                        corners: 4,
                        ..
                    }
                )
            },
            &["face 0 has 4 vertices"],
        ),
        (
            "zero_index.obj",
            |e| matches!(e, E::Parse { line: Some(9), .. }),
            &["line 9", "index 0 is invalid"],
        ),
        (
            "unknown_statement.obj",
            |e| matches!(e, E::Parse { line: Some(2), .. }),
            &["line 2", "unknown OBJ statement 'foo'"],
        ),
        (
            "no_faces.obj",
            |e| matches!(e, E::Empty { .. }),
            &["empty", "no faces"],
        ),
        (
            "open.obj",
            |e| matches!(e, E::OpenEdge { count: 3, .. }),
            &["open (boundary) edge"],
        ),
        // PLY
        (
            "bad_header.ply",
            |e| matches!(e, E::Parse { line: Some(10), .. }),
            &["line 10", "invalid PLY header"],
        ),
        (
            "bad_format.ply",
            |e| matches!(e, E::Parse { line: Some(2), .. }),
            &["line 2", "invalid PLY header"],
        ),
        (
            "truncated_binary.ply",
            |e| {
                matches!(
                    e,
                    E::Truncated {
                        expected: 8,
                        found: 6,
                        ..
                    }
                )
            },
            &["truncated", "expected 8 'face' elements, but only 6"],
        ),
        (
            "truncated_ascii.ply",
            |e| {
                matches!(
                    e,
                    E::Truncated {
                        expected: 8,
                        found: 6,
                        ..
                    }
                )
            },
            &["truncated", "'face' elements"],
        ),
        (
            "huge_count_binary.ply",
            |e| {
                matches!(
                    e,
                    E::Truncated {
                        expected: 4_000_000_000,
                        ..
                    }
                )
            },
            &["truncated", "'vertex' elements"],
        ),
        (
            "quad.ply",
            |e| {
                matches!(
                    e,
                    E::NonTriangleFace {
                        line: Some(19),
                        face: 0,
                        corners: 4,
                        ..
                    }
                )
            },
            &["line 19: face 0 has 4 vertices"],
        ),
        (
            "index_out_of_range.ply",
            |e| {
                matches!(
                    e,
                    E::IndexOutOfRange {
                        face: 7,
                        index: 9,
                        vertex_count: 6,
                        ..
                    }
                )
            },
            &["face 7 refers to vertex 9"],
        ),
        (
            "no_faces.ply",
            |e| matches!(e, E::Empty { .. }),
            &["empty", "no faces"],
        ),
        (
            "not_a_number.ply",
            |e| matches!(e, E::Parse { line: Some(13), .. }),
            &["line 13", "'vertex' element 2"],
        ),
        // STL
        (
            "truncated_binary.stl",
            |e| {
                matches!(
                    e,
                    E::Truncated {
                        expected: 8,
                        found: 7,
                        ..
                    }
                )
            },
            &["truncated", "expected 8 triangles"],
        ),
        (
            "short_header.stl",
            |e| {
                matches!(
                    e,
                    E::Truncated {
                        expected: 84,
                        found: 50,
                        ..
                    }
                )
            },
            &["truncated", "header"],
        ),
        (
            "trailing_bytes.stl",
            |e| matches!(e, E::Parse { .. }),
            &["3 unexpected trailing bytes"],
        ),
        (
            "huge_count_binary.stl",
            |e| {
                matches!(
                    e,
                    E::Truncated {
                        expected: 4_294_967_295,
                        found: 1,
                        ..
                    }
                )
            },
            &["truncated", "4294967295 triangles"],
        ),
        (
            "garbage_ascii.stl",
            |e| matches!(e, E::Parse { .. }),
            &["facet 0 (starting at line 2)"],
        ),
        (
            "missing_endsolid.stl",
            |e| matches!(e, E::Parse { .. }),
            &["unexpected end of file", "endsolid"],
        ),
        (
            "not_stl_text.stl",
            |e| matches!(e, E::Parse { .. }),
            &["not an STL file"],
        ),
        (
            "open.stl",
            |e| matches!(e, E::OpenEdge { count: 3, .. }),
            &["open (boundary) edge"],
        ),
        (
            "nan_binary.stl",
            |e| matches!(e, E::NonFinite { .. }),
            &["non-finite coordinate (NaN, 0, 0)"],
        ),
        ("empty.stl", |e| matches!(e, E::Empty { .. }), &["empty"]),
        (
            "empty_solid.stl",
            |e| matches!(e, E::Empty { .. }),
            &["empty", "no triangles"],
        ),
        // Other
        (
            "unknown_extension.xyz",
            |e| matches!(e, E::UnknownExtension { extension, .. } if extension == "xyz"),
            &["unknown mesh file extension '.xyz'"],
        ),
        (
            "no_extension",
            |e| matches!(e, E::UnknownExtension { extension, .. } if extension.is_empty()),
            &["unknown mesh file extension (none)"],
        ),
    ]
}

#[test]
fn every_bad_file_gives_its_error() {
    let mut failures = Vec::new();
    for (name, check, words) in bad_cases() {
        let path = data("bad", name);
        let msg = match load(&path) {
            Ok((_, r)) => {
                failures.push(format!("{name}: accepted ({r:?})"));
                continue;
            }
            Err(e) => {
                if !check(&e) {
                    failures.push(format!("{name}: wrong error {e:?} ({e})"));
                    continue;
                }
                assert_eq!(e.path(), path.display().to_string());
                e.to_string()
            }
        };
        if !msg.contains(name) {
            failures.push(format!("{name}: message does not name the file: {msg}"));
        }
        for w in words {
            if !msg.contains(w) {
                failures.push(format!("{name}: message lacks '{w}': {msg}"));
            }
        }
        if msg.contains('\n') {
            failures.push(format!("{name}: message spans several lines: {msg}"));
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn all_files_in_bad_dir_are_rejected_without_panic() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bad");
    let mut names: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("tests/data/bad")
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.is_file())
        .collect();
    names.sort();
    assert!(names.len() >= 20, "only {} bad files", names.len());
    let listed: Vec<&str> = bad_cases().iter().map(|c| c.0).collect();
    for path in &names {
        let result = catch_unwind(|| load(path));
        match result {
            Err(_) => panic!("{} panicked", path.display()),
            Ok(Ok(_)) => panic!("{} was accepted", path.display()),
            Ok(Err(e)) => {
                let file = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
                assert!(e.to_string().contains(file), "{e}");
                assert!(
                    listed.contains(&file),
                    "{file} has no expected error in bad_cases()"
                );
            }
        }
    }
}

/// Deterministic pseudo-random numbers (xorshift64*).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

fn mutate(rng: &mut Rng, base: &[u8]) -> Vec<u8> {
    let mut b = base.to_vec();
    match rng.below(6) {
        0 => {
            for _ in 0..1 + rng.below(8) {
                if !b.is_empty() {
                    let i = rng.below(b.len());
                    b[i] ^= 1 << rng.below(8);
                }
            }
        }
        1 => b.truncate(rng.below(b.len() + 1)),
        2 => {
            // Replace a byte by a digit or a character that matters to the formats.
            const SPECIAL: &[u8] = b"0123456789-+.e \n#/\r\tnaif";
            for _ in 0..1 + rng.below(4) {
                if !b.is_empty() {
                    let i = rng.below(b.len());
                    b[i] = SPECIAL[rng.below(SPECIAL.len())];
                }
            }
        }
        3 => {
            // Duplicate or delete a slice.
            if !b.is_empty() {
                let i = rng.below(b.len());
                let j = (i + rng.below(64)).min(b.len());
                if rng.below(2) == 0 {
                    let s = b[i..j].to_vec();
                    b.splice(i..i, s);
                } else {
                    b.drain(i..j);
                }
            }
        }
        4 => {
            // Insert huge numbers.
            let i = rng.below(b.len() + 1);
            let big = [
                "4294967295",
                "18446744073709551616",
                "-9223372036854775808",
                "1e308",
            ];
            let s = big[rng.below(big.len())].as_bytes();
            b.splice(i..i, s.iter().copied());
        }
        _ => {
            for _ in 0..1 + rng.below(16) {
                if !b.is_empty() {
                    let i = rng.below(b.len());
                    b[i] = rng.next() as u8;
                }
            }
        }
    }
    b
}

#[test]
fn random_and_mutated_bytes_never_panic() {
    let good_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/good");
    let formats = [
        (MeshFormat::Off, "off"),
        (MeshFormat::Obj, "obj"),
        (MeshFormat::Ply, "ply"),
        (MeshFormat::Stl, "stl"),
    ];
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut panics = Vec::new();
    let mut accepted = 0usize;
    let mut total = 0usize;
    // Silence the default hook's messages while we probe; failures are collected instead.
    let hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    for (format, ext) in formats {
        let mut seeds: Vec<Vec<u8>> = std::fs::read_dir(&good_dir)
            .expect("good dir")
            .filter_map(Result::ok)
            .map(|e| e.path())
            .filter(|p| {
                p.extension()
                    .and_then(|e| e.to_str())
                    .is_some_and(|e| e.eq_ignore_ascii_case(ext))
            })
            .filter_map(|p| std::fs::read(p).ok())
            .collect();
        seeds.sort();
        assert!(!seeds.is_empty(), "no good .{ext} files");
        for k in 0..2000 {
            let input: Vec<u8> = if k < 600 {
                // Pure random bytes, sometimes after a plausible header.
                let len = rng.below(400);
                let mut b: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
                if k % 3 == 0 {
                    let head: &[u8] = match format {
                        MeshFormat::Off => b"OFF\n",
                        MeshFormat::Obj => b"v 0 0 0\nf ",
                        MeshFormat::Ply => b"ply\nformat binary_little_endian 1.0\n",
                        MeshFormat::Stl => b"solid x\n",
                    };
                    b.splice(0..0, head.iter().copied());
                }
                b
            } else {
                let seed = &seeds[rng.below(seeds.len())];
                let mut b = mutate(&mut rng, seed);
                if rng.below(4) == 0 {
                    b = mutate(&mut rng, &b);
                }
                b
            };
            total += 1;
            let outcome = catch_unwind(AssertUnwindSafe(|| {
                match read_mesh_bytes(&input, format, "fuzz") {
                    Ok(mut mesh) => validate(&mut mesh, "fuzz").is_ok(),
                    Err(e) => {
                        // Messages must be printable and name the source.
                        assert!(e.to_string().starts_with("fuzz"));
                        false
                    }
                }
            }));
            match outcome {
                Ok(ok) => accepted += usize::from(ok),
                Err(_) => panics.push(format!("{ext} case {k}: {:02x?}", &input)),
            }
        }
    }
    std::panic::set_hook(hook);
    assert!(
        panics.is_empty(),
        "{} panics, first: {}",
        panics.len(),
        panics[0]
    );
    assert_eq!(total, 8000);
    // Sanity: mutations that leave the file valid exist (e.g. changed comment bytes).
    assert!(accepted > 0, "no mutated input was accepted");
}

#[test]
fn bunny_meshes_validate_quickly() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/meshes");
    let path = dir.join("bunny-70k.off");
    if !path.exists() {
        eprintln!("skipping: {} not present", path.display());
        return;
    }
    let t0 = Instant::now();
    let mut mesh = read_mesh_file(&path).expect("read bunny");
    let t1 = Instant::now();
    let r = validate(&mut mesh, "bunny-70k.off").expect("bunny is valid");
    let t2 = Instant::now();
    eprintln!(
        "bunny-70k: read {:.3} s, validate {:.3} s ({} triangles)",
        (t1 - t0).as_secs_f64(),
        (t2 - t1).as_secs_f64(),
        r.triangles
    );
    assert!(r.triangles > 69_000);
    assert_eq!(r.genus, 0);
    assert!(!r.flipped);
    assert!(r.notices.is_empty(), "{:?}", r.notices);
    // Generous bound (debug builds, loaded machines); typically a few tens of ms.
    assert!((t2 - t1).as_secs_f64() < 2.0, "validation too slow");
    for name in [
        "bunny-500.off",
        "bunny-1500.off",
        "bunny-5k.off",
        "bunny-20k.off",
    ] {
        let p = dir.join(name);
        if p.exists() {
            let (_, r) = load(&p).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(r.genus, 0, "{name}");
        }
    }
}
