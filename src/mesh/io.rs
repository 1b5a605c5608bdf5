//! Reading triangle meshes from OFF, OBJ, PLY (ascii and binary) and STL (ascii and binary)
//! files, and writing OFF.
//!
//! The readers only check the *syntax* of a file and that every face is a triangle whose
//! indices exist; everything about the geometry and topology of the surface is checked by
//! [`crate::mesh::validate::validate`]. The readers never panic, whatever the bytes: all
//! numbers are parsed with checked conversions and no buffer is reserved from a header count
//! beyond what the remaining bytes of the file could hold.
//!
//! Polygons with more than three corners are rejected ([`MeshError::NonTriangleFace`])
//! rather than fan-triangulated: a fan of a non-planar or non-convex polygon can produce
//! inverted or sliver triangles without anyone noticing.
//!
//! Which parser reads what:
//! * OFF: hand-written below. There is no maintained OFF crate, and the format is a dozen
//!   lines of parsing; writing it ourselves gives line numbers in every message.
//! * OBJ: hand-written below, although `tobj` is a dependency. `tobj` (without its `use_f64`
//!   feature, which this crate does not enable) stores positions as `f32`, loses the global
//!   vertex numbering across `o`/`g` groups (every group is re-indexed, so a duplicate
//!   vertex could no longer be told from a shared one), reports no line numbers, and can
//!   overflow (panic in debug builds) on a texture index `0` when texture coordinates exist.
//!   Only `v` and `f` statements matter for a surface, so a small parser is the safer choice.
//! * PLY: the `ply-rs-bw` header parser and its per-element payload readers, driven element
//!   by element here so that truncation is reported with exact counts.
//! * STL: the `stl_io` triangle iterator; the binary/ascii decision, the size checks and
//!   the vertex merging are done here (see [`read_mesh_bytes`]).

use std::collections::HashMap;
use std::io::{Cursor, Write};
use std::path::Path;

use super::{MeshError, TriMesh};

/// The mesh file formats understood by [`read_mesh_file`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    /// Object File Format (`.off`), ascii.
    Off,
    /// Wavefront OBJ (`.obj`), only `v` and `f` statements are used.
    Obj,
    /// Stanford PLY (`.ply`), ascii or binary (either byte order).
    Ply,
    /// STL (`.stl`), ascii or binary.
    Stl,
}

impl MeshFormat {
    /// The format belonging to a file extension (without the dot, case-insensitive).
    pub fn from_extension(ext: &str) -> Option<MeshFormat> {
        match ext.to_ascii_lowercase().as_str() {
            "off" => Some(MeshFormat::Off),
            "obj" => Some(MeshFormat::Obj),
            "ply" => Some(MeshFormat::Ply),
            "stl" => Some(MeshFormat::Stl),
            _ => None,
        }
    }

    /// The format of a file, from its extension.
    ///
    /// # Errors
    /// [`MeshError::UnknownExtension`] when the extension is missing or unsupported.
    pub fn from_path(path: &Path) -> Result<MeshFormat, MeshError> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().into_owned())
            .unwrap_or_default();
        MeshFormat::from_extension(&ext).ok_or_else(|| MeshError::UnknownExtension {
            path: path.display().to_string(),
            extension: ext,
        })
    }
}

/// Reads a triangle mesh, choosing the parser by the file extension (`.off`, `.obj`, `.ply`,
/// `.stl`, case-insensitive).
///
/// STL stores every triangle with its own three corners; vertices with exactly equal
/// coordinates are merged (that is how an STL surface is connected, not a repair). No other
/// format is merged. The result is not validated: call
/// [`crate::mesh::validate::validate`] on it.
///
/// # Errors
/// [`MeshError::Io`] if the file cannot be read, [`MeshError::UnknownExtension`], and the
/// syntax errors [`MeshError::Parse`], [`MeshError::Empty`], [`MeshError::Truncated`],
/// [`MeshError::IndexOutOfRange`], [`MeshError::NonTriangleFace`].
pub fn read_mesh_file(path: &Path) -> Result<TriMesh, MeshError> {
    let name = path.display().to_string();
    let format = MeshFormat::from_path(path)?;
    let bytes = std::fs::read(path).map_err(|source| MeshError::Io {
        path: name.clone(),
        source,
    })?;
    read_mesh_bytes(&bytes, format, &name)
}

/// Parses a mesh held in memory. `name` is used as the file name in error messages.
///
/// Same behaviour and errors as [`read_mesh_file`] (apart from I/O and extension errors).
///
/// # Errors
/// See [`read_mesh_file`].
pub fn read_mesh_bytes(bytes: &[u8], format: MeshFormat, name: &str) -> Result<TriMesh, MeshError> {
    match format {
        MeshFormat::Off => read_off(bytes, name),
        MeshFormat::Obj => read_obj(bytes, name),
        MeshFormat::Ply => read_ply(bytes, name),
        MeshFormat::Stl => read_stl(bytes, name),
    }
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

// ---------------------------------------------------------------------------------------
// Shared text helpers
// ---------------------------------------------------------------------------------------

fn parse_err(name: &str, line: Option<usize>, message: impl Into<String>) -> MeshError {
    MeshError::Parse {
        path: name.to_string(),
        line,
        message: message.into(),
    }
}

/// Iterator over the lines of a byte buffer: `(1-based line number, line without the line
/// terminator)`. Accepts `\n` and `\r\n`.
struct Lines<'a> {
    rest: &'a [u8],
    line: usize,
}

impl<'a> Lines<'a> {
    fn new(data: &'a [u8], first_line: usize) -> Self {
        Lines {
            rest: data,
            line: first_line.saturating_sub(1),
        }
    }

    /// Number of bytes not yet consumed.
    fn remaining(&self) -> usize {
        self.rest.len()
    }
}

impl<'a> Iterator for Lines<'a> {
    type Item = (usize, &'a [u8]);
    fn next(&mut self) -> Option<Self::Item> {
        if self.rest.is_empty() {
            return None;
        }
        self.line += 1;
        let empty: &'a [u8] = &[];
        let (mut line, rest) = match self.rest.iter().position(|&b| b == b'\n') {
            Some(i) => {
                let (line, rest) = self.rest.split_at_checked(i).unwrap_or((self.rest, empty));
                (line, rest.get(1..).unwrap_or(empty))
            }
            None => (self.rest, empty),
        };
        self.rest = rest;
        if let [head @ .., b'\r'] = line {
            line = head;
        }
        Some((self.line, line))
    }
}

/// Decodes one line as UTF-8 and removes a `#` comment.
fn text_line<'a>(name: &str, line_no: usize, raw: &'a [u8]) -> Result<&'a str, MeshError> {
    let s = std::str::from_utf8(raw).map_err(|e| {
        parse_err(
            name,
            Some(line_no),
            format!(
                "not valid UTF-8 text (byte {} of the line); is this a binary file?",
                e.valid_up_to() + 1
            ),
        )
    })?;
    Ok(match s.find('#') {
        Some(i) => &s[..i],
        None => s,
    })
}

/// A line with at least one token: its number, first token and the other tokens.
struct TokenLine<'a> {
    line: usize,
    first: &'a str,
    rest: Vec<&'a str>,
}

/// The next line that has at least one token (after comment removal).
fn next_content_line<'a>(
    name: &str,
    lines: &mut Lines<'a>,
) -> Result<Option<TokenLine<'a>>, MeshError> {
    for (no, raw) in lines.by_ref() {
        let text = text_line(name, no, raw)?;
        let mut tokens = text.split_ascii_whitespace();
        if let Some(first) = tokens.next() {
            return Ok(Some(TokenLine {
                line: no,
                first,
                rest: tokens.collect(),
            }));
        }
    }
    Ok(None)
}

fn parse_coord(name: &str, line: usize, token: &str) -> Result<f64, MeshError> {
    token
        .parse::<f64>()
        .map_err(|_| parse_err(name, Some(line), format!("invalid coordinate '{token}'")))
}

fn parse_count(name: &str, line: usize, token: &str, what: &str) -> Result<usize, MeshError> {
    token.parse::<usize>().map_err(|_| {
        parse_err(
            name,
            Some(line),
            format!("invalid {what} '{token}' (expected a non-negative integer)"),
        )
    })
}

/// Converts a signed index to a vertex index, checking the range.
fn checked_index(
    name: &str,
    line: Option<usize>,
    face: usize,
    index: i64,
    vertex_count: usize,
) -> Result<usize, MeshError> {
    match usize::try_from(index) {
        Ok(i) if i < vertex_count => Ok(i),
        _ => Err(MeshError::IndexOutOfRange {
            path: name.to_string(),
            line,
            face,
            index,
            vertex_count,
        }),
    }
}

/// Capacity to reserve for `count` announced elements of at least `min_bytes` bytes each
/// when only `remaining` bytes are left.
fn capped(count: usize, remaining: usize, min_bytes: usize) -> usize {
    count.min(remaining / min_bytes.max(1) + 1)
}

// ---------------------------------------------------------------------------------------
// OFF
// ---------------------------------------------------------------------------------------

/// Parses an ascii OFF file (hand-written: no OFF crate worth depending on exists, and this
/// way every message carries a line number).
///
/// Accepted: an `OFF` header optionally prefixed by `ST`, `C`, `N` (extra per-vertex values
/// such as colours or normals after x y z are ignored), the counts on the header line or the
/// next line (`nV nF [nE]`), `#` comments and blank lines anywhere, one vertex per line, one
/// face per line (`3 i j k`, trailing colour values ignored). Rejected: binary OFF, `4OFF`
/// and `nOFF`, non-triangle faces, and any content after the announced faces.
fn read_off(bytes: &[u8], name: &str) -> Result<TriMesh, MeshError> {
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

/// A token for a message: at most 40 characters, control characters escaped.
fn truncate_token(token: &str) -> String {
    const MAX: usize = 40;
    let mut out: String = token
        .chars()
        .take(MAX)
        .flat_map(|c| {
            let escaped: Vec<char> = if c.is_control() {
                c.escape_default().collect()
            } else {
                vec![c]
            };
            escaped
        })
        .collect();
    if token.chars().count() > MAX {
        out.push_str("...");
    }
    out
}

// ---------------------------------------------------------------------------------------
// OBJ
// ---------------------------------------------------------------------------------------

/// Parses a Wavefront OBJ file (hand-written; see the module documentation for why `tobj`
/// is not used).
///
/// `v x y z [w | r g b]` (extra values ignored) and `f a b c` with `a`, `a/t`, `a//n` or
/// `a/t/n` corners (1-based, negative = relative to the vertices defined so far) are used.
/// Statements that do not affect the surface (`vt`, `vn`, `vp`, `l`, `p`, `o`, `g`, `s`,
/// `mg`, materials and display attributes) are ignored. Free-form geometry and unknown
/// statements are errors, so that a wrong or damaged file is not read as something else.
fn read_obj(bytes: &[u8], name: &str) -> Result<TriMesh, MeshError> {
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

// ---------------------------------------------------------------------------------------
// PLY
// ---------------------------------------------------------------------------------------

use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{
    ElementDef, Encoding, PropertyAccess, PropertyAccessResult, PropertyType, ScalarType,
};

/// One PLY element as we need it: x/y/z of a vertex or the index list of a face.
/// Everything else is ignored.
#[derive(Default)]
struct PlyElem {
    xyz: [f64; 3],
    indices: Vec<i64>,
}

impl PlyElem {
    fn set_scalar(&mut self, name: &str, v: f64) -> PropertyAccessResult {
        let k = match name {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => return PropertyAccessResult::Ignored,
        };
        self.xyz[k] = v;
        PropertyAccessResult::Set
    }

    fn set_list(&mut self, name: &str, v: impl IntoIterator<Item = i64>) -> PropertyAccessResult {
        if is_index_list(name) {
            self.indices = v.into_iter().collect();
            PropertyAccessResult::Set
        } else {
            PropertyAccessResult::Ignored
        }
    }
}

fn is_index_list(name: &str) -> bool {
    name == "vertex_indices" || name == "vertex_index"
}

impl PropertyAccess for PlyElem {
    fn new() -> Self {
        PlyElem::default()
    }
    fn set_char(&mut self, n: &str, v: i8) -> PropertyAccessResult {
        self.set_scalar(n, f64::from(v))
    }
    fn set_uchar(&mut self, n: &str, v: u8) -> PropertyAccessResult {
        self.set_scalar(n, f64::from(v))
    }
    fn set_short(&mut self, n: &str, v: i16) -> PropertyAccessResult {
        self.set_scalar(n, f64::from(v))
    }
    fn set_ushort(&mut self, n: &str, v: u16) -> PropertyAccessResult {
        self.set_scalar(n, f64::from(v))
    }
    fn set_int(&mut self, n: &str, v: i32) -> PropertyAccessResult {
        self.set_scalar(n, f64::from(v))
    }
    fn set_uint(&mut self, n: &str, v: u32) -> PropertyAccessResult {
        self.set_scalar(n, f64::from(v))
    }
    fn set_float(&mut self, n: &str, v: f32) -> PropertyAccessResult {
        self.set_scalar(n, f64::from(v))
    }
    fn set_double(&mut self, n: &str, v: f64) -> PropertyAccessResult {
        self.set_scalar(n, v)
    }
    fn set_list_char(&mut self, n: &str, v: Vec<i8>) -> PropertyAccessResult {
        self.set_list(n, v.into_iter().map(i64::from))
    }
    fn set_list_uchar(&mut self, n: &str, v: Vec<u8>) -> PropertyAccessResult {
        self.set_list(n, v.into_iter().map(i64::from))
    }
    fn set_list_short(&mut self, n: &str, v: Vec<i16>) -> PropertyAccessResult {
        self.set_list(n, v.into_iter().map(i64::from))
    }
    fn set_list_ushort(&mut self, n: &str, v: Vec<u16>) -> PropertyAccessResult {
        self.set_list(n, v.into_iter().map(i64::from))
    }
    fn set_list_int(&mut self, n: &str, v: Vec<i32>) -> PropertyAccessResult {
        self.set_list(n, v.into_iter().map(i64::from))
    }
    fn set_list_uint(&mut self, n: &str, v: Vec<u32>) -> PropertyAccessResult {
        self.set_list(n, v.into_iter().map(i64::from))
    }
}

fn scalar_size(t: &ScalarType) -> usize {
    match t {
        ScalarType::Char | ScalarType::UChar => 1,
        ScalarType::Short | ScalarType::UShort => 2,
        ScalarType::Int | ScalarType::UInt | ScalarType::Float => 4,
        ScalarType::Double => 8,
    }
}

/// Smallest number of bytes one element can take in a binary payload.
fn min_binary_size(def: &ElementDef) -> usize {
    def.properties
        .values()
        .map(|p| match &p.data_type {
            PropertyType::Scalar(s) => scalar_size(s),
            PropertyType::List(count, _) => scalar_size(count),
        })
        .sum()
}

/// Parses a PLY file with `ply-rs-bw`: the header with `Parser::read_header`, then every
/// element with `read_ascii_element` / `read_{little,big}_endian_element`, so that missing
/// elements are counted exactly and ascii errors carry their line.
fn read_ply(bytes: &[u8], name: &str) -> Result<TriMesh, MeshError> {
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err(MeshError::Empty {
            path: name.to_string(),
            detail: "no content".into(),
        });
    }
    let parser = Parser::<PlyElem>::new();
    let mut cursor = Cursor::new(bytes);
    let mut reader = Reader::new(&mut cursor);
    let header = parser.read_header(&mut reader).map_err(|e| {
        let text = match e.line() {
            Some(l) => format!(" (line: '{}')", line_text(bytes, l)),
            None => String::new(),
        };
        parse_err(
            name,
            e.line(),
            format!("invalid PLY header: {}{text}", ply_message(&e)),
        )
    })?;
    let first_payload_line = reader.line();
    let header_end = usize::try_from(reader.get_ref().position()).unwrap_or(bytes.len());

    let vdef = header.elements.get("vertex");
    let fdef = header.elements.get("face");
    let Some(fdef) = fdef.filter(|d| d.count > 0) else {
        return Err(MeshError::Empty {
            path: name.to_string(),
            detail: "the PLY header declares no faces (element 'face' missing or with count 0)"
                .into(),
        });
    };
    let Some(vdef) = vdef else {
        return Err(parse_err(
            name,
            None,
            "the PLY header declares faces but no 'vertex' element",
        ));
    };
    for axis in ["x", "y", "z"] {
        match vdef.properties.get(axis).map(|p| &p.data_type) {
            Some(PropertyType::Scalar(_)) => {}
            _ => {
                return Err(parse_err(
                    name,
                    None,
                    format!("the PLY 'vertex' element has no scalar property '{axis}'"),
                ));
            }
        }
    }
    let index_list = fdef
        .properties
        .values()
        .find(|p| is_index_list(&p.name))
        .map(|p| &p.data_type);
    match index_list {
        Some(PropertyType::List(_, t)) if !matches!(t, ScalarType::Float | ScalarType::Double) => {}
        Some(_) => {
            return Err(parse_err(
                name,
                None,
                "the PLY 'face' property 'vertex_indices' must be a list of integers",
            ));
        }
        None => {
            return Err(parse_err(
                name,
                None,
                "the PLY 'face' element has no list property 'vertex_indices'",
            ));
        }
    }

    let payload = bytes.get(header_end..).unwrap_or(&[]);
    let mut vertices: Vec<[f64; 3]> = Vec::new();
    let mut raw_faces: Vec<(Vec<i64>, Option<usize>)> = Vec::new();

    match header.encoding {
        Encoding::Ascii => {
            let mut lines = Lines::new(payload, first_payload_line);
            for (ename, def) in &header.elements {
                let is_v = ename == "vertex";
                let is_f = ename == "face";
                if is_v {
                    vertices.reserve(capped(def.count, lines.remaining(), 6));
                } else if is_f {
                    raw_faces.reserve(capped(def.count, lines.remaining(), 8));
                }
                for i in 0..def.count {
                    let Some((no, raw)) = lines.next() else {
                        return Err(truncated_ply(name, ename, def.count, i));
                    };
                    let text = std::str::from_utf8(raw).map_err(|_| {
                        parse_err(
                            name,
                            Some(no),
                            format!("'{ename}' element {i} is not valid ascii text"),
                        )
                    })?;
                    let elem = parser.read_ascii_element(text, def).map_err(|e| {
                        parse_err(
                            name,
                            Some(no),
                            format!(
                                "'{ename}' element {i} ('{}'): {}",
                                truncate_token(text),
                                ply_message(&e)
                            ),
                        )
                    })?;
                    if is_v {
                        vertices.push(elem.xyz);
                    } else if is_f {
                        raw_faces.push((elem.indices, Some(no)));
                    }
                }
            }
        }
        Encoding::BinaryLittleEndian | Encoding::BinaryBigEndian => {
            let little = matches!(header.encoding, Encoding::BinaryLittleEndian);
            let mut cur = Cursor::new(payload);
            for (ename, def) in &header.elements {
                let min = min_binary_size(def);
                if min == 0 {
                    // An element without properties occupies no bytes.
                    continue;
                }
                let remaining = payload.len().saturating_sub(cur.position() as usize);
                if ename == "vertex" {
                    vertices.reserve(capped(def.count, remaining, min));
                } else if ename == "face" {
                    raw_faces.reserve(capped(def.count, remaining, min));
                }
                for i in 0..def.count {
                    let res = if little {
                        parser.read_little_endian_element(&mut cur, def)
                    } else {
                        parser.read_big_endian_element(&mut cur, def)
                    };
                    let elem = match res {
                        Ok(e) => e,
                        Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => {
                            return Err(truncated_ply(name, ename, def.count, i));
                        }
                        Err(e) => {
                            return Err(parse_err(
                                name,
                                None,
                                format!("binary '{ename}' element {i}: {}", ply_message(&e)),
                            ));
                        }
                    };
                    if ename == "vertex" {
                        vertices.push(elem.xyz);
                    } else if ename == "face" {
                        raw_faces.push((elem.indices, None));
                    }
                }
            }
        }
    }

    let nv = vertices.len();
    let mut triangles = Vec::with_capacity(raw_faces.len());
    for (face, (idx, line)) in raw_faces.iter().enumerate() {
        match idx.len() {
            3 => {}
            n if n > 3 => {
                return Err(MeshError::NonTriangleFace {
                    path: name.to_string(),
                    line: *line,
                    face,
                    corners: n,
                });
            }
            n => {
                return Err(parse_err(
                    name,
                    *line,
                    format!("face {face} has {n} vertices; a face needs 3"),
                ));
            }
        }
        let mut t = [0usize; 3];
        for (slot, &index) in t.iter_mut().zip(idx) {
            *slot = checked_index(name, *line, face, index, nv)?;
        }
        triangles.push(t);
    }
    Ok(TriMesh {
        vertices,
        triangles,
    })
}

fn truncated_ply(name: &str, element: &str, expected: usize, found: usize) -> MeshError {
    MeshError::Truncated {
        path: name.to_string(),
        element: format!("'{element}' elements"),
        expected: expected as u64,
        found: found as u64,
    }
}

/// The PLY parser's message on one line, without its own "Line N:" prefix and quoted input
/// (we name the line ourselves), with the grammar's debug output shortened.
fn ply_message(e: &ply_rs_bw::parser::ParseError) -> String {
    let s = e.to_string();
    let s = match (e.line(), s.strip_prefix("Line ")) {
        (Some(_), Some(rest)) => rest
            .split_once(": ")
            .map(|(_, m)| m.to_string())
            .unwrap_or_else(|| s.clone()),
        _ => s.clone(),
    };
    let parts: Vec<String> = s
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && *l != "'" && !l.starts_with("String:"))
        .map(|l| {
            // "Error: ParseError { location: .., expected: ExpectedSet { expected: {a, b} } }"
            match l.find("expected: ExpectedSet { expected: {") {
                Some(i) => {
                    let set = &l[i + "expected: ExpectedSet { expected: {".len()..];
                    let set = set.split('}').next().unwrap_or("");
                    let set = set.replace("\"\\\"", "'").replace("\\\"\"", "'");
                    format!("expected one of {set}")
                }
                None => l.to_string(),
            }
        })
        .collect();
    truncate_message(&parts.join(" "))
}

/// The text of 1-based line `line` of `bytes`, for messages.
fn line_text(bytes: &[u8], line: usize) -> String {
    Lines::new(bytes, 1)
        .find(|(no, _)| *no == line)
        .map(|(_, raw)| truncate_token(&String::from_utf8_lossy(raw)))
        .unwrap_or_default()
}

fn truncate_message(s: &str) -> String {
    const MAX: usize = 300;
    if s.chars().count() > MAX {
        let head: String = s.chars().take(MAX).collect();
        format!("{head}...")
    } else {
        s.to_string()
    }
}

// ---------------------------------------------------------------------------------------
// STL
// ---------------------------------------------------------------------------------------

/// Parses STL with `stl_io`.
///
/// Binary or ascii is decided here, not by `stl_io` (which calls every file starting with
/// `solid ` ascii, although many binary writers put `solid` into the 80-byte header):
/// a file is binary when its size is exactly `84 + 50 n` for the triangle count `n` in
/// bytes 80..84 (unless it is text starting with `solid`), or when it contains control bytes
/// that cannot occur in ascii STL. Vertices with
/// bit-identical coordinates (after mapping `-0.0` to `0.0`) are merged, since STL has no
/// shared vertices.
fn read_stl(bytes: &[u8], name: &str) -> Result<TriMesh, MeshError> {
    if bytes.iter().all(u8::is_ascii_whitespace) {
        return Err(MeshError::Empty {
            path: name.to_string(),
            detail: "no content".into(),
        });
    }
    // Text: no control bytes other than whitespace (bytes >= 0x80 allowed for UTF-8 names).
    // Binary STL practically always has some (the attribute bytes are usually 0).
    let is_text = bytes
        .iter()
        .all(|&b| !matches!(b, 0x00..=0x08 | 0x0E..=0x1F | 0x7F));
    let announced: Option<u64> = bytes
        .get(80..84)
        .and_then(|b| <[u8; 4]>::try_from(b).ok())
        .map(|b| u64::from(u32::from_le_bytes(b)));
    let binary_size = announced.map(|n| 84 + 50 * n);
    let exact_binary = binary_size == Some(bytes.len() as u64);
    let starts_solid = bytes.starts_with(b"solid");

    let mut merged = Merger::default();

    if is_text && starts_solid && !exact_binary {
        // Ascii STL. stl_io insists on "solid " with a space on the first line.
        let first_end = bytes
            .iter()
            .position(|&b| b == b'\n')
            .unwrap_or(bytes.len());
        let first = bytes.get(..first_end).unwrap_or(&[]);
        let first = first.strip_suffix(b"\r").unwrap_or(first);
        let patched: Vec<u8>;
        let data: &[u8] = if first.starts_with(b"solid ") {
            bytes
        } else if first == b"solid" || first.starts_with(b"solid\t") {
            let mut p = b"solid ".to_vec();
            p.extend_from_slice(bytes.get(first_end..).unwrap_or(&[]));
            patched = p;
            &patched
        } else {
            return Err(parse_err(
                name,
                Some(1),
                "expected 'solid <name>' as the first line of an ascii STL",
            ));
        };
        // Line numbers of the lines that have content, to name the start of a bad facet
        // (stl_io skips blank lines; each facet is exactly 7 non-blank lines).
        let content_lines: Vec<usize> = Lines::new(data, 1)
            .filter(|(_, l)| !l.iter().all(u8::is_ascii_whitespace))
            .map(|(no, _)| no)
            .collect();
        let mut cursor = Cursor::new(data);
        let iter = stl_io::create_stl_reader(&mut cursor)
            .map_err(|e| parse_err(name, Some(1), format!("invalid ascii STL: {e}")))?;
        for (k, tri) in iter.enumerate() {
            let tri = tri.map_err(|e| {
                let start = content_lines.get(1 + 7 * k).copied();
                let at = match start {
                    Some(l) => format!("facet {k} (starting at line {l})"),
                    None => format!("after facet {k}"),
                };
                let what = if e.kind() == std::io::ErrorKind::UnexpectedEof {
                    "unexpected end of file (missing 'endsolid'?)".to_string()
                } else {
                    truncate_message(&e.to_string())
                };
                parse_err(name, None, format!("ascii STL, {at}: {what}"))
            })?;
            merged.push_triangle(&tri);
        }
    } else if is_text && !exact_binary {
        return Err(parse_err(
            name,
            Some(1),
            "not an STL file: ascii STL must start with 'solid', and the size does not match \
             a binary STL",
        ));
    } else {
        // Binary STL.
        let (Some(n), Some(need)) = (announced, binary_size) else {
            return Err(MeshError::Truncated {
                path: name.to_string(),
                element: "bytes of the binary STL header".into(),
                expected: 84,
                found: bytes.len() as u64,
            });
        };
        let have = bytes.len() as u64;
        if have < need {
            return Err(MeshError::Truncated {
                path: name.to_string(),
                element: "triangles (binary STL)".into(),
                expected: n,
                found: (have - 84) / 50,
            });
        }
        if have > need {
            return Err(parse_err(
                name,
                None,
                format!(
                    "binary STL header announces {n} triangles ({need} bytes), but the file has \
                     {have} bytes ({} unexpected trailing bytes)",
                    have - need
                ),
            ));
        }
        // stl_io would take a header starting with "solid " for ascii: blank the header
        // (its content is free text and ignored anyway).
        let patched: Vec<u8>;
        let data: &[u8] = if bytes.starts_with(b"solid") {
            let mut p = bytes.to_vec();
            p.iter_mut().take(80).for_each(|b| *b = 0);
            patched = p;
            &patched
        } else {
            bytes
        };
        let mut cursor = Cursor::new(data);
        let mut iter = stl_io::create_stl_reader(&mut cursor)
            .map_err(|e| parse_err(name, None, format!("invalid binary STL: {e}")))?;
        merged.vertices.reserve(capped(n as usize, bytes.len(), 50));
        merged
            .triangles
            .reserve(capped(n as usize, bytes.len(), 50));
        for k in 0..n {
            match iter.next() {
                Some(Ok(tri)) => merged.push_triangle(&tri),
                Some(Err(e)) => {
                    return Err(parse_err(
                        name,
                        None,
                        format!("binary STL triangle {k}: {e}"),
                    ));
                }
                None => {
                    return Err(MeshError::Truncated {
                        path: name.to_string(),
                        element: "triangles (binary STL)".into(),
                        expected: n,
                        found: k,
                    });
                }
            }
        }
    }

    if merged.triangles.is_empty() {
        return Err(MeshError::Empty {
            path: name.to_string(),
            detail: "the STL file contains no triangles".into(),
        });
    }
    Ok(TriMesh {
        vertices: merged.vertices,
        triangles: merged.triangles,
    })
}

/// Builds an indexed mesh from STL triangles, merging bit-identical corners.
#[derive(Default)]
struct Merger {
    vertices: Vec<[f64; 3]>,
    triangles: Vec<[usize; 3]>,
    index: HashMap<[u64; 3], usize>,
}

impl Merger {
    fn push_triangle(&mut self, tri: &stl_io::Triangle) {
        let mut t = [0usize; 3];
        for (slot, v) in t.iter_mut().zip(tri.vertices.iter()) {
            // `+ 0.0` maps -0.0 to 0.0 so that the two zeros merge.
            let p = v.0.map(|c| f64::from(c) + 0.0);
            let key = p.map(f64::to_bits);
            let next = self.vertices.len();
            let i = *self.index.entry(key).or_insert(next);
            if i == next {
                self.vertices.push(p);
            }
            *slot = i;
        }
        self.triangles.push(t);
    }
}
