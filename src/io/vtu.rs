//! ParaView output: VTK XML unstructured grids (`.vtu`) of curved Lagrange triangles and
//! the `.pvd` collection that indexes them by time.
//!
//! # Why a hand-written writer
//! The only Rust crate for VTK files is `vtkio`. Its newest release is `0.7.0-rc2`, a
//! release candidate that has not become a stable release; the last stable one is the
//! 0.6 line. By default it also brings in lz4/xz2 compression back ends. We need one
//! narrow thing: inline base64 `binary` arrays with a `UInt64` header, `Int64`
//! connectivity and `VTK_LAGRANGE_TRIANGLE` cells, streamed straight into an atomic
//! write. That takes about a hundred lines, so we write it here and avoid depending on
//! an unmaintained crate (and we could not add a dependency anyway).
//!
//! # Format details (checked against VTK's sources)
//! * Binary inline arrays (`format="binary"`): base64 of ONE byte stream, consisting of
//!   the header (one `UInt64` = number of data bytes) followed by the raw little-endian
//!   data. This is what `vtkXMLWriter` writes for uncompressed data, and what both
//!   `vtkXMLDataParser` and meshio read.
//! * `header_type="UInt64"` requires file `version="1.0"` or later.
//! * Cell types: `VTK_TRIANGLE` (5) for order 1, `VTK_LAGRANGE_TRIANGLE` (69) for
//!   orders 2 and up. VTK takes the order of a Lagrange triangle from its point count,
//!   `n = (k+1)(k+2)/2` (`vtkHigherOrderTriangle::ComputeOrder`). A 7-point triangle is
//!   a special case (P2 plus a bubble) and is not produced here.
//! * Node order within a Lagrange triangle (`vtkHigherOrderTriangle::SetParametricCoords`
//!   and `vtkHigherOrderTriangle::Index`): the three corners v0, v1, v2 at parametric
//!   (0,0), (1,0), (0,1); then the `k-1` nodes of each edge in the order v0→v1, v1→v2,
//!   v2→v0, each edge walked from its first to its second vertex; then the interior
//!   nodes, which form a Lagrange triangle of order `k-3` laid out by the same rule
//!   (recursively). For k = 3 that is a single node at the centroid.
//!   [`lagrange_triangle_nodes`] returns these parametric positions.

use std::fmt::Write as _;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use base64::engine::general_purpose::STANDARD;
use base64::write::EncoderWriter;

use super::atomic::{write_atomic, write_atomic_with, IoError};

/// VTK cell type id of a linear triangle.
pub const VTK_TRIANGLE: u8 = 5;
/// VTK cell type id of an arbitrary-order Lagrange triangle.
pub const VTK_LAGRANGE_TRIANGLE: u8 = 69;

/// A named data array on the points or cells of a [`LagrangeSurface`].
#[derive(Debug, Clone, Copy)]
pub struct VtuField<'a> {
    /// Array name shown in ParaView.
    pub name: &'a str,
    /// Components per tuple: 1 for a scalar, 3 for a vector, 9 for a 3×3 tensor.
    pub components: usize,
    /// Interleaved values, `n * components` of them (n = number of points or cells).
    pub values: &'a [f64],
}

/// A surface mesh of curved P_k triangles in VTK Lagrange node order.
#[derive(Debug, Clone, Copy)]
pub struct LagrangeSurface<'a> {
    /// Polynomial order k >= 1 of every cell.
    pub order: usize,
    /// All nodes (vertices, edge nodes, interior nodes).
    pub points: &'a [[f64; 3]],
    /// Flattened connectivity, `(k+1)(k+2)/2` node indices per cell, each cell in VTK
    /// Lagrange triangle node order (see the module documentation).
    pub cells: &'a [usize],
}

/// Number of nodes of a P_k triangle, `(k+1)(k+2)/2`.
pub fn nodes_per_triangle(order: usize) -> usize {
    (order + 1) * (order + 2) / 2
}

/// Parametric positions `(r, s)` of the nodes of an order-`order` VTK Lagrange triangle,
/// in VTK's node order (corners (0,0), (1,0), (0,1); edge nodes v0→v1, v1→v2, v2→v0;
/// then the interior recursively). Point `i` of a cell sits at
/// `x = (1-r-s)·v0 + r·v1 + s·v2` of the straight reference triangle. For `order == 0`
/// the single centroid is returned.
pub fn lagrange_triangle_nodes(order: usize) -> Vec<[f64; 2]> {
    let n = order as f64;
    let mut out = Vec::with_capacity(nodes_per_triangle(order));
    // Barycentric offset of the current (inner) triangle and its order.
    let mut min = 0usize;
    let mut ord = order as isize;
    while ord > 0 {
        let lo = min as f64 / n;
        let hi = (order - 2 * min) as f64 / n;
        out.push([lo, lo]);
        out.push([hi, lo]);
        out.push([lo, hi]);
        let inner = ord as usize;
        for e in 0..3 {
            let (a, b) = match e {
                0 => ([lo, lo], [hi, lo]),
                1 => ([hi, lo], [lo, hi]),
                _ => ([lo, hi], [lo, lo]),
            };
            for i in 1..inner {
                let t = i as f64 / inner as f64;
                out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
            }
        }
        min += 1;
        ord -= 3;
    }
    if ord == 0 {
        let c = if order == 0 {
            1.0 / 3.0
        } else {
            min as f64 / n
        };
        out.push([c, c]);
    }
    out
}

/// Checks a field's length against the number of tuples it must have.
fn check_field(path: &Path, kind: &str, f: &VtuField, n: usize) -> Result<(), IoError> {
    if f.name.is_empty() {
        return Err(IoError::invalid(
            path,
            format!("{kind} field with empty name"),
        ));
    }
    if f.components == 0 {
        return Err(IoError::invalid(
            path,
            format!("{kind} field '{}' has 0 components", f.name),
        ));
    }
    if f.values.len() != n * f.components {
        return Err(IoError::invalid(
            path,
            format!(
                "{kind} field '{}' has {} values, expected {n} × {} = {}",
                f.name,
                f.values.len(),
                f.components,
                n * f.components
            ),
        ));
    }
    Ok(())
}

/// Escapes text for an XML attribute value in double quotes.
fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// Reverses [`xml_escape`] (plus numeric character references).
fn xml_unescape(s: &str) -> Option<String> {
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    while let Some(i) = rest.find('&') {
        out.push_str(&rest[..i]);
        let after = &rest[i + 1..];
        let end = after.find(';')?;
        let ent = &after[..end];
        let c = match ent {
            "amp" => '&',
            "lt" => '<',
            "gt" => '>',
            "quot" => '"',
            "apos" => '\'',
            _ => {
                let code = if let Some(h) = ent.strip_prefix("#x") {
                    u32::from_str_radix(h, 16).ok()?
                } else {
                    ent.strip_prefix('#')?.parse().ok()?
                };
                char::from_u32(code)?
            }
        };
        out.push(c);
        rest = &after[end + 1..];
    }
    out.push_str(rest);
    Some(out)
}

/// Writes one `<DataArray format="binary">` whose payload is `bytes_len` bytes produced
/// by `fill` (which writes raw little-endian data into the base64 stream).
fn write_data_array(
    w: &mut dyn Write,
    indent: &str,
    vtk_type: &str,
    name: &str,
    components: usize,
    bytes_len: usize,
    fill: impl FnOnce(&mut dyn Write) -> io::Result<()>,
) -> io::Result<()> {
    write!(
        w,
        "{indent}<DataArray type=\"{vtk_type}\" Name=\"{}\" NumberOfComponents=\"{components}\" format=\"binary\">\n{indent}  ",
        xml_escape(name)
    )?;
    {
        let mut enc = EncoderWriter::new(&mut *w, &STANDARD);
        enc.write_all(&(bytes_len as u64).to_le_bytes())?;
        fill(&mut enc)?;
        enc.finish()?;
    }
    writeln!(w, "\n{indent}</DataArray>")
}

/// Streams `values` as little-endian bytes in chunks (few small writes to the encoder).
fn write_le<T: Copy, const N: usize>(
    w: &mut dyn Write,
    values: impl IntoIterator<Item = T>,
    to_bytes: impl Fn(T) -> [u8; N],
) -> io::Result<()> {
    const CHUNK: usize = 3 * 4096;
    let mut buf = Vec::with_capacity(CHUNK + N);
    for v in values {
        buf.extend_from_slice(&to_bytes(v));
        if buf.len() >= CHUNK {
            w.write_all(&buf)?;
            buf.clear();
        }
    }
    w.write_all(&buf)
}

/// Writes a `Float64` field.
fn write_f64_field(w: &mut dyn Write, indent: &str, f: &VtuField) -> io::Result<()> {
    write_data_array(
        w,
        indent,
        "Float64",
        f.name,
        f.components,
        f.values.len() * 8,
        |w| write_le(w, f.values.iter().copied(), f64::to_le_bytes),
    )
}

/// Writes a `.vtu` file (VTK XML unstructured grid) of the curved surface `surf` with the
/// given point and cell data, atomically.
///
/// Order 1 cells are written as `VTK_TRIANGLE` (5), order >= 2 as
/// `VTK_LAGRANGE_TRIANGLE` (69); ParaView draws the latter curved (raise the
/// "Nonlinear Subdivision Level" of the representation to see the curvature).
/// Arrays are inline base64 `binary` with a `UInt64` header: points and fields
/// `Float64`, connectivity and offsets `Int64`, types `UInt8`.
///
/// Errors: [`IoError::Invalid`] if the order is 0, the connectivity length is not a
/// multiple of the nodes per cell, a node index is out of range, or a field has the wrong
/// length; [`IoError::Io`] on write failure.
pub fn write_vtu(
    path: &Path,
    surf: &LagrangeSurface,
    point_data: &[VtuField],
    cell_data: &[VtuField],
) -> Result<(), IoError> {
    if surf.order == 0 {
        return Err(IoError::invalid(path, "Lagrange order must be >= 1"));
    }
    let npc = nodes_per_triangle(surf.order);
    if !surf.cells.len().is_multiple_of(npc) {
        return Err(IoError::invalid(
            path,
            format!(
                "connectivity has {} entries, not a multiple of {npc} (order {})",
                surf.cells.len(),
                surf.order
            ),
        ));
    }
    let n_points = surf.points.len();
    let n_cells = surf.cells.len() / npc;
    if let Some((i, &bad)) = surf.cells.iter().enumerate().find(|(_, &c)| c >= n_points) {
        return Err(IoError::invalid(
            path,
            format!(
                "cell {} refers to node {bad}, but there are {n_points} points",
                i / npc
            ),
        ));
    }
    if n_points > i64::MAX as usize || surf.cells.len() > i64::MAX as usize {
        return Err(IoError::invalid(path, "mesh too large for Int64 indices"));
    }
    for f in point_data {
        check_field(path, "point", f, n_points)?;
    }
    for f in cell_data {
        check_field(path, "cell", f, n_cells)?;
    }
    let cell_type = if surf.order == 1 {
        VTK_TRIANGLE
    } else {
        VTK_LAGRANGE_TRIANGLE
    };

    write_atomic_with(path, |w| {
        w.write_all(
            b"<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" \
              byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  <UnstructuredGrid>\n",
        )?;
        writeln!(
            w,
            "    <Piece NumberOfPoints=\"{n_points}\" NumberOfCells=\"{n_cells}\">"
        )?;
        let ind = "        ";
        if !point_data.is_empty() {
            writeln!(w, "      <PointData>")?;
            for f in point_data {
                write_f64_field(w, ind, f)?;
            }
            writeln!(w, "      </PointData>")?;
        }
        if !cell_data.is_empty() {
            writeln!(w, "      <CellData>")?;
            for f in cell_data {
                write_f64_field(w, ind, f)?;
            }
            writeln!(w, "      </CellData>")?;
        }
        writeln!(w, "      <Points>")?;
        write_data_array(w, ind, "Float64", "Points", 3, n_points * 24, |w| {
            write_le(w, surf.points.iter().flatten().copied(), f64::to_le_bytes)
        })?;
        writeln!(w, "      </Points>")?;
        writeln!(w, "      <Cells>")?;
        write_data_array(
            w,
            ind,
            "Int64",
            "connectivity",
            1,
            surf.cells.len() * 8,
            |w| write_le(w, surf.cells.iter().map(|&c| c as i64), i64::to_le_bytes),
        )?;
        write_data_array(w, ind, "Int64", "offsets", 1, n_cells * 8, |w| {
            write_le(w, (1..=n_cells).map(|c| (c * npc) as i64), i64::to_le_bytes)
        })?;
        write_data_array(w, ind, "UInt8", "types", 1, n_cells, |w| {
            write_le(w, std::iter::repeat_n(cell_type, n_cells), |t| [t])
        })?;
        writeln!(w, "      </Cells>")?;
        w.write_all(b"    </Piece>\n  </UnstructuredGrid>\n</VTKFile>\n")
    })
}

/// Formats a time so that it reads back exactly and stays short (`0.25`, `1e-7`).
fn fmt_time(t: f64) -> String {
    let a = t.abs();
    if a == 0.0 || (1e-4..1e15).contains(&a) {
        format!("{t}")
    } else {
        format!("{t:e}")
    }
}

/// A ParaView collection file (`.pvd`): a list of `(time, .vtu file)` frames, rewritten
/// atomically whenever a frame is added so it is always valid while a run goes on.
#[derive(Debug, Clone)]
pub struct PvdWriter {
    path: PathBuf,
    entries: Vec<(f64, String)>,
}

impl PvdWriter {
    /// A writer for the collection at `path` with no frames. Nothing is written until
    /// [`PvdWriter::add`] or [`PvdWriter::write`].
    pub fn new(path: &Path) -> Self {
        PvdWriter {
            path: path.to_path_buf(),
            entries: Vec::new(),
        }
    }

    /// The collection file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The frames, `(time, file name relative to the .pvd's directory)`, in order.
    pub fn entries(&self) -> &[(f64, String)] {
        &self.entries
    }

    /// Appends a frame and rewrites the `.pvd` atomically. `vtu_file_name` should be
    /// relative to the `.pvd`'s directory (ParaView resolves it from there).
    ///
    /// Errors: [`IoError::Invalid`] if `time` is not finite or is earlier than the last
    /// frame's time (call [`PvdWriter::truncate_after`] first when restarting from an
    /// earlier time); [`IoError::Io`] if the write fails (the frame stays recorded).
    pub fn add(&mut self, time: f64, vtu_file_name: &str) -> Result<(), IoError> {
        if !time.is_finite() {
            return Err(IoError::invalid(
                &self.path,
                format!("frame time {time} is not finite"),
            ));
        }
        if let Some(&(last, _)) = self.entries.last() {
            if time < last {
                return Err(IoError::invalid(
                    &self.path,
                    format!("frame time {time} is before the last frame's time {last}"),
                ));
            }
        }
        self.entries.push((time, vtu_file_name.to_string()));
        self.write()
    }

    /// Drops every frame with a time later than `time` (for resuming from a checkpoint
    /// at `time`). Only changes the list; the file is rewritten on the next
    /// [`PvdWriter::add`] or [`PvdWriter::write`].
    pub fn truncate_after(&mut self, time: f64) {
        self.entries.retain(|&(t, _)| t <= time);
    }

    /// Writes the collection file atomically with the current frames.
    pub fn write(&self) -> Result<(), IoError> {
        let mut s = String::from(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" \
             byte_order=\"LittleEndian\">\n  <Collection>\n",
        );
        for (t, file) in &self.entries {
            // Writing to a String cannot fail.
            let _ = writeln!(
                s,
                "    <DataSet timestep=\"{}\" group=\"\" part=\"0\" file=\"{}\"/>",
                fmt_time(*t),
                xml_escape(file)
            );
        }
        s.push_str("  </Collection>\n</VTKFile>\n");
        write_atomic(&self.path, s.as_bytes())
    }

    /// Reads an existing `.pvd` (as written by this type, or by ParaView/VTK: any
    /// `<DataSet timestep=".." file=".."/>` elements) to resume appending to it.
    ///
    /// Errors: [`IoError::Io`] if the file cannot be read (including when it does not
    /// exist), [`IoError::Parse`] if it is not a VTK collection or a `DataSet` lacks a
    /// numeric `timestep` or a `file`.
    pub fn from_existing(path: &Path) -> Result<Self, IoError> {
        let text = std::fs::read_to_string(path).map_err(|e| IoError::io(path, e))?;
        if !text.contains("<VTKFile") || !text.contains("Collection") {
            return Err(IoError::parse(path, "not a VTK collection (.pvd) file"));
        }
        let mut entries = Vec::new();
        let mut rest = text.as_str();
        while let Some(i) = rest.find("<DataSet") {
            let tag_start = &rest[i + "<DataSet".len()..];
            let end = tag_start
                .find('>')
                .ok_or_else(|| IoError::parse(path, "unterminated <DataSet> element"))?;
            let attrs = parse_attributes(&tag_start[..end])
                .ok_or_else(|| IoError::parse(path, "malformed <DataSet> attributes"))?;
            let get = |key: &str| attrs.iter().find(|(k, _)| k == key).map(|(_, v)| v);
            let t: f64 = get("timestep")
                .ok_or_else(|| IoError::parse(path, "<DataSet> without timestep"))?
                .trim()
                .parse()
                .map_err(|_| IoError::parse(path, "<DataSet> timestep is not a number"))?;
            let file = get("file")
                .ok_or_else(|| IoError::parse(path, "<DataSet> without file"))?
                .clone();
            entries.push((t, file));
            rest = &tag_start[end..];
        }
        Ok(PvdWriter {
            path: path.to_path_buf(),
            entries,
        })
    }
}

/// Parses `key="value"` / `key='value'` pairs of one tag (values unescaped).
fn parse_attributes(s: &str) -> Option<Vec<(String, String)>> {
    let mut out = Vec::new();
    let mut rest = s.trim_start();
    loop {
        rest = rest.trim_start();
        if rest.is_empty() || rest == "/" {
            return Some(out);
        }
        let eq = rest.find('=')?;
        let key = rest[..eq].trim().to_string();
        let after = rest[eq + 1..].trim_start();
        let quote = after.chars().next()?;
        if quote != '"' && quote != '\'' {
            return None;
        }
        let close = after[1..].find(quote)?;
        out.push((key, xml_unescape(&after[1..1 + close])?));
        rest = &after[close + 2..];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn node_layout_matches_vtk() {
        let p2 = lagrange_triangle_nodes(2);
        assert_eq!(
            p2,
            vec![
                [0.0, 0.0],
                [1.0, 0.0],
                [0.0, 1.0],
                [0.5, 0.0],
                [0.5, 0.5],
                [0.0, 0.5]
            ]
        );
        let p3 = lagrange_triangle_nodes(3);
        assert_eq!(p3.len(), 10);
        let third = 1.0 / 3.0;
        let expect = [
            [0.0, 0.0],
            [1.0, 0.0],
            [0.0, 1.0],
            [third, 0.0],
            [2.0 * third, 0.0],
            [2.0 * third, third],
            [third, 2.0 * third],
            [0.0, 2.0 * third],
            [0.0, third],
            [third, third],
        ];
        for (a, b) in p3.iter().zip(expect.iter()) {
            assert!((a[0] - b[0]).abs() < 1e-15 && (a[1] - b[1]).abs() < 1e-15);
        }
        for k in 1..8 {
            assert_eq!(lagrange_triangle_nodes(k).len(), nodes_per_triangle(k));
        }
        // Order 4: the interior is an order-1 triangle at barycentric offset 1/4.
        let p4 = lagrange_triangle_nodes(4);
        assert_eq!(&p4[12..], &[[0.25, 0.25], [0.5, 0.25], [0.25, 0.5]]);
    }

    #[test]
    fn escaping_round_trips() {
        let s = "a<b>&\"c'd";
        assert_eq!(xml_unescape(&xml_escape(s)).as_deref(), Some(s));
        assert_eq!(xml_unescape("&#65;&#x42;").as_deref(), Some("AB"));
    }

    #[test]
    fn time_format_round_trips() {
        for t in [0.0, 0.1, 1e-7, 2.5e20, -3.0, 1.0 / 3.0] {
            assert_eq!(fmt_time(t).parse::<f64>().ok(), Some(t));
        }
    }
}
