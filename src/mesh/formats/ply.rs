//! The Stanford PLY format (ascii and binary, either byte order): `ply-rs-bw`'s header
//! parser and element readers, driven element by element so that truncation is counted
//! exactly.

use std::io::Cursor;

use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{
    ElementDef, Encoding, PropertyAccess, PropertyAccessResult, PropertyType, ScalarType,
};

use super::{capped, checked_index, parse_err, truncate_message, truncate_token, Lines};
use crate::mesh::{MeshError, TriMesh};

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
pub(crate) fn read_ply(bytes: &[u8], name: &str) -> Result<TriMesh, MeshError> {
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
