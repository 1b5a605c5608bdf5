//! The Wavefront OBJ format: a hand-written reader of its `v` and `f` statements (why not
//! `tobj`: see [`crate::mesh::io`]).

use super::{checked_index, next_content_line, parse_coord, parse_err, truncate_token, Lines};
use crate::mesh::{MeshError, TriMesh};

/// Parses a Wavefront OBJ file (hand-written; see the [`crate::mesh::io`] documentation
/// for why `tobj` is not used).
///
/// `v x y z [w | r g b]` (extra values ignored) and `f a b c` with `a`, `a/t`, `a//n` or
/// `a/t/n` corners (1-based, negative = relative to the vertices defined so far) are used.
/// Statements that do not affect the surface (`vt`, `vn`, `vp`, `l`, `p`, `o`, `g`, `s`,
/// `mg`, materials and display attributes) are ignored. Free-form geometry and unknown
/// statements are errors, so that a wrong or damaged file is not read as something else.
pub(crate) fn read_obj(bytes: &[u8], name: &str) -> Result<TriMesh, MeshError> {
    let mut vertices: Vec<[f64; 3]> = Vec::new();
    // Faces as 0-based signed indices, with their line, checked once all vertices are known
    // (OBJ allows a face to refer to a vertex defined further down).
    let mut faces: Vec<([i64; 3], usize)> = Vec::new();
    let mut lines = Lines::new(bytes, 1);
    while let Some(t) = next_content_line(name, &mut lines)? {
        let no = t.line;
        match t.first {
            "v" => {
                let [x, y, z, ..] = t.rest.as_slice() else {
                    return Err(parse_err(
                        name,
                        Some(no),
                        format!(
                            "vertex {}: expected 3 coordinates, found {}",
                            vertices.len(),
                            t.rest.len()
                        ),
                    ));
                };
                vertices.push([
                    parse_coord(name, no, x)?,
                    parse_coord(name, no, y)?,
                    parse_coord(name, no, z)?,
                ]);
            }
            "f" | "fo" => {
                let face = faces.len();
                let corners = t.rest.len();
                if corners > 3 {
                    return Err(MeshError::NonTriangleFace {
                        path: name.to_string(),
                        line: Some(no),
                        face,
                        corners,
                    });
                }
                if corners < 3 {
                    return Err(parse_err(
                        name,
                        Some(no),
                        format!("face {face} has {corners} vertices; a face needs 3"),
                    ));
                }
                let mut tri = [0i64; 3];
                for (slot, token) in tri.iter_mut().zip(&t.rest) {
                    let first = token.split('/').next().unwrap_or("");
                    let raw = first.parse::<i64>().map_err(|_| {
                        parse_err(
                            name,
                            Some(no),
                            format!(
                                "face {face}: invalid vertex reference '{}'",
                                truncate_token(token)
                            ),
                        )
                    })?;
                    *slot = match raw {
                        0 => {
                            return Err(parse_err(
                                name,
                                Some(no),
                                format!(
                                    "face {face}: vertex index 0 is invalid (OBJ indices start at 1)"
                                ),
                            ));
                        }
                        r if r > 0 => r - 1,
                        // Relative index: -1 is the last vertex defined so far.
                        r => (vertices.len() as i64).saturating_add(r),
                    };
                }
                faces.push((tri, no));
            }
            "vt" | "vn" | "vp" | "l" | "p" | "o" | "g" | "s" | "mg" | "usemtl" | "mtllib"
            | "lod" | "bevel" | "c_interp" | "d_interp" | "shadow_obj" | "trace_obj" | "ctech"
            | "stech" | "maplib" | "usemap" | "call" | "csh" => {}
            "cstype" | "deg" | "bmat" | "step" | "curv" | "curv2" | "surf" | "parm" | "trim"
            | "hole" | "scrv" | "sp" | "end" | "con" => {
                return Err(parse_err(
                    name,
                    Some(no),
                    format!(
                        "free-form geometry ('{}') is not supported; export a triangle mesh",
                        t.first
                    ),
                ));
            }
            other => {
                return Err(parse_err(
                    name,
                    Some(no),
                    format!("unknown OBJ statement '{}'", truncate_token(other)),
                ));
            }
        }
    }
    if faces.is_empty() {
        return Err(MeshError::Empty {
            path: name.to_string(),
            detail: format!("no faces ('f' lines) found ({} vertices)", vertices.len()),
        });
    }
    let nv = vertices.len();
    let mut triangles = Vec::with_capacity(faces.len());
    for (face, (tri, line)) in faces.iter().enumerate() {
        let mut t = [0usize; 3];
        for (slot, &index) in t.iter_mut().zip(tri) {
            *slot = checked_index(name, Some(*line), face, index, nv)?;
        }
        triangles.push(t);
    }
    Ok(TriMesh {
        vertices,
        triangles,
    })
}
