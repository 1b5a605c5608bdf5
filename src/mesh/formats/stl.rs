//! The STL format (ascii and binary): `stl_io`'s triangle iterator, with the binary/ascii
//! decision, the size checks and the merging of bit-identical corners done here.

use std::collections::HashMap;
use std::io::Cursor;

use super::{capped, parse_err, truncate_message, Lines};
use crate::mesh::{MeshError, TriMesh};

/// Parses STL with `stl_io`.
///
/// Binary or ascii is decided here, not by `stl_io` (which calls every file starting with
/// `solid ` ascii, although many binary writers put `solid` into the 80-byte header):
/// a file is binary when its size is exactly `84 + 50 n` for the triangle count `n` in
/// bytes 80..84 (unless it is text starting with `solid`), or when it contains control bytes
/// that cannot occur in ascii STL. Vertices with
/// bit-identical coordinates (after mapping `-0.0` to `0.0`) are merged, since STL has no
/// shared vertices.
pub(crate) fn read_stl(bytes: &[u8], name: &str) -> Result<TriMesh, MeshError> {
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
