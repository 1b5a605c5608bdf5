//! The OFF format (Object File Format, ascii): the hand-written reader, with line numbers
//! in every message, and the ascii OFF writer.

use std::io::Write;
use std::path::Path;

use super::{
    capped, checked_index, next_content_line, parse_coord, parse_count, parse_err, truncate_token,
    Lines, TokenLine,
};
use crate::mesh::{MeshError, TriMesh};

/// Parses an ascii OFF file (hand-written: no OFF crate worth depending on exists, and this
/// way every message carries a line number).
///
/// Accepted: an `OFF` header optionally prefixed by `ST`, `C`, `N` (extra per-vertex values
/// such as colours or normals after x y z are ignored), the counts on the header line or the
/// next line (`nV nF [nE]`), `#` comments and blank lines anywhere, one vertex per line, one
/// face per line (`3 i j k`, trailing colour values ignored). Rejected: binary OFF, `4OFF`
/// and `nOFF`, non-triangle faces, and any content after the announced faces.
pub(crate) fn read_off(bytes: &[u8], name: &str) -> Result<TriMesh, MeshError> {
    let mut lines = Lines::new(bytes, 1);
    let Some(TokenLine {
        line: hline,
        first: keyword,
        rest: hrest,
    }) = next_content_line(name, &mut lines)?
    else {
        return Err(MeshError::Empty {
            path: name.to_string(),
            detail: "no content (only whitespace or comments)".into(),
        });
    };
    let core = keyword.strip_prefix("ST").unwrap_or(keyword);
    let core = core.strip_prefix('C').unwrap_or(core);
    let core = core.strip_prefix('N').unwrap_or(core);
    let (count_line, counts): (usize, Vec<&str>) = if core == "OFF" {
        if hrest
            .first()
            .is_some_and(|t| t.eq_ignore_ascii_case("BINARY"))
        {
            return Err(parse_err(
                name,
                Some(hline),
                "binary OFF is not supported; convert to ascii OFF",
            ));
        }
        if !hrest.is_empty() {
            (hline, hrest)
        } else {
            match next_content_line(name, &mut lines)? {
                Some(t) => {
                    let mut all = vec![t.first];
                    all.extend(t.rest);
                    (t.line, all)
                }
                None => {
                    return Err(parse_err(
                        name,
                        Some(hline),
                        "file ends after the OFF header; expected the line 'nVertices nFaces nEdges'",
                    ));
                }
            }
        }
    } else if core.ends_with("OFF") {
        return Err(parse_err(
            name,
            Some(hline),
            format!("OFF variant '{keyword}' (other than 3-dimensional) is not supported"),
        ));
    } else {
        return Err(parse_err(
            name,
            Some(hline),
            format!(
                "expected the header 'OFF', found '{}'",
                truncate_token(keyword)
            ),
        ));
    };
    let (nv, nf, ne) = match counts.as_slice() {
        [nv, nf] => (*nv, *nf, None),
        [nv, nf, ne] => (*nv, *nf, Some(*ne)),
        _ => {
            return Err(parse_err(
                name,
                Some(count_line),
                format!(
                    "expected 'nVertices nFaces nEdges' (3 counts), found {} values",
                    counts.len()
                ),
            ));
        }
    };
    let nv = parse_count(name, count_line, nv, "vertex count")?;
    let nf = parse_count(name, count_line, nf, "face count")?;
    if let Some(ne) = ne {
        parse_count(name, count_line, ne, "edge count")?;
    }
    if nf == 0 {
        return Err(MeshError::Empty {
            path: name.to_string(),
            detail: format!("the header (line {count_line}) announces 0 faces"),
        });
    }

    // Shortest possible lines: "0 0 0\n" and "3 0 0 0\n".
    let mut vertices = Vec::with_capacity(capped(nv, lines.remaining(), 6));
    for i in 0..nv {
        let Some(t) = next_content_line(name, &mut lines)? else {
            return Err(MeshError::Truncated {
                path: name.to_string(),
                element: "vertices".into(),
                expected: nv as u64,
                found: i as u64,
            });
        };
        let no = t.line;
        let [y, z, ..] = t.rest.as_slice() else {
            return Err(parse_err(
                name,
                Some(no),
                format!(
                    "vertex {i}: expected 3 coordinates, found {}",
                    1 + t.rest.len()
                ),
            ));
        };
        vertices.push([
            parse_coord(name, no, t.first)?,
            parse_coord(name, no, y)?,
            parse_coord(name, no, z)?,
        ]);
    }

    let mut triangles = Vec::with_capacity(capped(nf, lines.remaining(), 8));
    for f in 0..nf {
        let Some(t) = next_content_line(name, &mut lines)? else {
            return Err(MeshError::Truncated {
                path: name.to_string(),
                element: "faces".into(),
                expected: nf as u64,
                found: f as u64,
            });
        };
        let no = t.line;
        let corners = parse_count(name, no, t.first, "face vertex count")?;
        if corners > 3 {
            return Err(MeshError::NonTriangleFace {
                path: name.to_string(),
                line: Some(no),
                face: f,
                corners,
            });
        }
        if corners < 3 {
            return Err(parse_err(
                name,
                Some(no),
                format!("face {f} has {corners} vertices; a face needs 3"),
            ));
        }
        let [a, b, c, ..] = t.rest.as_slice() else {
            return Err(parse_err(
                name,
                Some(no),
                format!(
                    "face {f}: expected 3 vertex indices, found {}",
                    t.rest.len()
                ),
            ));
        };
        let mut tri = [0usize; 3];
        for (slot, token) in tri.iter_mut().zip([a, b, c]) {
            let index = token.parse::<i64>().map_err(|_| {
                parse_err(
                    name,
                    Some(no),
                    format!("face {f}: invalid vertex index '{}'", truncate_token(token)),
                )
            })?;
            *slot = checked_index(name, Some(no), f, index, nv)?;
        }
        triangles.push(tri);
    }

    if let Some(t) = next_content_line(name, &mut lines)? {
        return Err(parse_err(
            name,
            Some(t.line),
            format!(
                "unexpected content after the {nf} faces announced in the header \
                 (wrong face count?)"
            ),
        ));
    }
    Ok(TriMesh {
        vertices,
        triangles,
    })
}

/// Writes a mesh as ascii OFF (`OFF`, `nV nF 0`, vertex lines, `3 i j k` face lines).
///
/// Coordinates are written with Rust's shortest round-trip formatting, so reading the file
/// back gives bit-identical values. The file is written to a temporary name next to `path`
/// and renamed, so a crash never leaves a half-written file under `path`.
///
/// # Errors
/// [`MeshError::Io`] when the file cannot be created, written or renamed.
pub fn write_off(path: &Path, mesh: &TriMesh) -> Result<(), MeshError> {
    let name = path.display().to_string();
    let io_err = |source| MeshError::Io {
        path: name.clone(),
        source,
    };
    let mut text = String::with_capacity(32 + 40 * mesh.vertices.len() + 24 * mesh.triangles.len());
    text.push_str("OFF\n");
    text.push_str(&format!(
        "{} {} 0\n",
        mesh.vertices.len(),
        mesh.triangles.len()
    ));
    for v in &mesh.vertices {
        text.push_str(&format!("{} {} {}\n", v[0], v[1], v[2]));
    }
    for t in &mesh.triangles {
        text.push_str(&format!("3 {} {} {}\n", t[0], t[1], t[2]));
    }
    let mut tmp_name = path.as_os_str().to_owned();
    tmp_name.push(format!(".tmp{}", std::process::id()));
    let tmp = std::path::PathBuf::from(tmp_name);
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        // Best effort: do not leave the temporary behind.
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io_err)
}
