//! Errors from reading and validating surface meshes.
//!
//! Every variant carries the file (or other source) name as given by the caller and the
//! element involved: a line for text formats, a face/triangle, an edge, or a vertex. All
//! indices in messages are **0-based** positions in the file's vertex and face lists (for
//! OBJ, whose file indices are 1-based, the 0-based index is shown and the line is named).
//! The `Display` text of each variant names the file, the element and what is wrong, for
//! example `bunny.off: triangle 17 (vertices 3, 9, 12) is degenerate (area 0)` or
//! `x.off line 5: expected 3 coordinates, found 2`.

/// Errors from reading or validating a surface mesh.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The file could not be opened, read or written (missing, permissions, I/O failure).
    #[error("{path}: cannot access file: {source}")]
    Io {
        /// File path.
        path: String,
        /// Underlying operating-system error.
        source: std::io::Error,
    },

    /// The file name has no extension or one that is not a supported mesh format.
    #[error(
        "{path}: unknown mesh file extension {} (supported: .off, .obj, .ply, .stl)",
        ext_text(.extension)
    )]
    UnknownExtension {
        /// File path.
        path: String,
        /// The extension found (without the dot); empty when there is none.
        extension: String,
    },

    /// The file content does not follow the format's syntax.
    #[error("{path}{}: {message}", at_line(.line))]
    Parse {
        /// File path.
        path: String,
        /// 1-based line for text formats where known.
        line: Option<usize>,
        /// What was expected and what was found.
        message: String,
    },

    /// The file contains no triangles (zero bytes, only whitespace/comments, or a header
    /// announcing zero faces).
    #[error("{path}: file is empty: {detail}")]
    Empty {
        /// File path.
        path: String,
        /// What was found instead of a mesh.
        detail: String,
    },

    /// The file ends before all the elements its header announces (fewer vertex or face
    /// lines than the OFF/PLY header says, or a binary STL/PLY shorter than its counts need).
    #[error(
        "{path}: file is truncated: expected {expected} {element}, but only {found} are present"
    )]
    Truncated {
        /// File path.
        path: String,
        /// Which elements are missing (`"vertices"`, `"faces"`, `"triangles"`, ...).
        element: String,
        /// Number announced by the header.
        expected: u64,
        /// Number actually present (complete elements).
        found: u64,
    },

    /// A vertex has a NaN or infinite coordinate.
    #[error(
        "{path}: vertex {vertex} has a non-finite coordinate ({}, {}, {})",
        .coords[0], .coords[1], .coords[2]
    )]
    NonFinite {
        /// File or source name.
        path: String,
        /// 0-based vertex index.
        vertex: usize,
        /// The coordinates as read.
        coords: [f64; 3],
    },

    /// A face refers to a vertex that does not exist.
    #[error(
        "{path}{}: face {face} refers to vertex {index}, but the file has {vertex_count} \
         vertices (valid 0-based indices are below {vertex_count})",
        at_line(.line)
    )]
    IndexOutOfRange {
        /// File or source name.
        path: String,
        /// 1-based line for text formats where known.
        line: Option<usize>,
        /// 0-based face (= triangle) index.
        face: usize,
        /// The offending 0-based vertex index (may be negative when the file says so).
        index: i64,
        /// Number of vertices in the file.
        vertex_count: usize,
    },

    /// A face is not a triangle. Polygons are rejected rather than fan-triangulated:
    /// a fan of a non-planar or non-convex polygon can produce inverted or sliver triangles,
    /// so the mesh must be triangulated by the user's own tool.
    #[error(
        "{path}{}: face {face} has {corners} vertices; only triangles are supported \
         (triangulate the mesh first)",
        at_line(.line)
    )]
    NonTriangleFace {
        /// File path.
        path: String,
        /// 1-based line for text formats where known.
        line: Option<usize>,
        /// 0-based face index.
        face: usize,
        /// Number of vertices of the face.
        corners: usize,
    },

    /// A triangle has (numerically) zero area or repeats a vertex index.
    #[error(
        "{path}: triangle {triangle} (vertices {}, {}, {}) is degenerate ({})",
        .vertices[0], .vertices[1], .vertices[2], degenerate_reason(*.repeated_index, *.area)
    )]
    Degenerate {
        /// File or source name.
        path: String,
        /// 0-based triangle index.
        triangle: usize,
        /// Its vertex indices.
        vertices: [usize; 3],
        /// Its area (0 for a repeated index).
        area: f64,
        /// Whether the triangle uses the same vertex index twice.
        repeated_index: bool,
    },

    /// Two distinct vertices that are both used by triangles have identical coordinates.
    /// Such a duplicate splits the surface (it then shows up as open edges); vertices are
    /// never merged silently, the file has to be fixed.
    #[error(
        "{path}: vertices {first} and {second} have identical coordinates ({}, {}, {}); \
         a duplicated vertex splits the surface (merge them in the file){}",
        .position[0], .position[1], .position[2], more_duplicates(*.duplicates)
    )]
    DuplicateVertex {
        /// File or source name.
        path: String,
        /// Lower vertex index.
        first: usize,
        /// Higher vertex index.
        second: usize,
        /// The shared position.
        position: [f64; 3],
        /// Total number of used vertices whose position repeats that of a lower-numbered
        /// used vertex.
        duplicates: usize,
    },

    /// An edge belongs to only one triangle: the surface has a hole or boundary.
    #[error(
        "{path}: edge ({}, {}) of triangle {triangle} is an open (boundary) edge used by only \
         one triangle; the surface must be closed ({count} open edges in total)",
        .edge[0], .edge[1]
    )]
    OpenEdge {
        /// File or source name.
        path: String,
        /// The edge's vertex indices.
        edge: [usize; 2],
        /// The single triangle that uses it.
        triangle: usize,
        /// Total number of open edges.
        count: usize,
    },

    /// An edge is shared by more than two triangles.
    #[error(
        "{path}: edge ({}, {}) is non-manifold: shared by {} triangles ({}){}",
        .edge[0], .edge[1], .triangles.len(), list(.triangles), more_edges(*.count)
    )]
    NonManifoldEdge {
        /// File or source name.
        path: String,
        /// The edge's vertex indices.
        edge: [usize; 2],
        /// All triangles sharing it.
        triangles: Vec<usize>,
        /// Total number of non-manifold edges.
        count: usize,
    },

    /// The triangles around a vertex form more than one fan (e.g. two cones touching at their
    /// tips): the surface is pinched at that vertex.
    #[error(
        "{path}: vertex {vertex} is non-manifold: its {triangles} triangles form {fans} separate \
         fans instead of one disc (surfaces touch at this vertex)"
    )]
    NonManifoldVertex {
        /// File or source name.
        path: String,
        /// 0-based vertex index.
        vertex: usize,
        /// Number of triangles using the vertex.
        triangles: usize,
        /// Number of separate fans.
        fans: usize,
    },

    /// The surface is orientable, but two neighbouring triangles traverse their shared edge in
    /// the same direction, i.e. the triangles are not consistently oriented.
    #[error(
        "{path}: triangles {first} and {second} traverse their shared edge ({}, {}) in the same \
         direction: inconsistent orientation ({flips} of {triangles} triangles would have to be \
         flipped)",
        .edge[0], .edge[1]
    )]
    InconsistentOrientation {
        /// File or source name.
        path: String,
        /// Lower-numbered triangle.
        first: usize,
        /// Its neighbour with the same edge direction.
        second: usize,
        /// The shared edge as traversed by both.
        edge: [usize; 2],
        /// Number of triangles whose orientation disagrees with their component's first
        /// triangle.
        flips: usize,
        /// Total number of triangles.
        triangles: usize,
    },

    /// No consistent orientation exists (Möbius strip, Klein bottle, projective plane...).
    #[error(
        "{path}: the surface is not orientable: propagating an orientation from triangle \
         {start} reaches triangle {triangle} across edge ({}, {}) with both orientations",
        .edge[0], .edge[1]
    )]
    NonOrientable {
        /// File or source name.
        path: String,
        /// Triangle the propagation started from.
        start: usize,
        /// Triangle where the contradiction was found.
        triangle: usize,
        /// The edge across which it was found.
        edge: [usize; 2],
    },

    /// The mesh consists of more than one edge-connected surface.
    #[error(
        "{path}: the mesh has {} connected components (triangle counts: {}); exactly one \
         closed surface is required",
        .sizes.len(), list(.sizes)
    )]
    MultipleComponents {
        /// File or source name.
        path: String,
        /// Number of triangles in each component, in order of their lowest triangle index.
        sizes: Vec<usize>,
    },
}

impl MeshError {
    /// The file or source name the error refers to.
    pub fn path(&self) -> &str {
        match self {
            MeshError::Io { path, .. }
            | MeshError::UnknownExtension { path, .. }
            | MeshError::Parse { path, .. }
            | MeshError::Empty { path, .. }
            | MeshError::Truncated { path, .. }
            | MeshError::NonFinite { path, .. }
            | MeshError::IndexOutOfRange { path, .. }
            | MeshError::NonTriangleFace { path, .. }
            | MeshError::Degenerate { path, .. }
            | MeshError::DuplicateVertex { path, .. }
            | MeshError::OpenEdge { path, .. }
            | MeshError::NonManifoldEdge { path, .. }
            | MeshError::NonManifoldVertex { path, .. }
            | MeshError::InconsistentOrientation { path, .. }
            | MeshError::NonOrientable { path, .. }
            | MeshError::MultipleComponents { path, .. } => path,
        }
    }
}

fn at_line(line: &Option<usize>) -> String {
    match line {
        Some(l) => format!(" line {l}"),
        None => String::new(),
    }
}

fn ext_text(ext: &str) -> String {
    if ext.is_empty() {
        "(none)".to_string()
    } else {
        format!("'.{ext}'")
    }
}

fn degenerate_reason(repeated: bool, area: f64) -> String {
    if repeated {
        "repeated vertex index, area 0".to_string()
    } else if area == 0.0 {
        "area 0".to_string()
    } else {
        format!("area {area:.3e}, below 1e-14 times the squared bounding-box diagonal")
    }
}

fn more_duplicates(duplicates: usize) -> String {
    if duplicates > 1 {
        format!(" ({duplicates} duplicated vertices in total)")
    } else {
        String::new()
    }
}

fn more_edges(count: usize) -> String {
    if count > 1 {
        format!(" ({count} non-manifold edges in total)")
    } else {
        String::new()
    }
}

fn list(items: &[usize]) -> String {
    const MAX: usize = 20;
    let mut s = items
        .iter()
        .take(MAX)
        .map(|i| i.to_string())
        .collect::<Vec<_>>()
        .join(", ");
    if items.len() > MAX {
        s.push_str(&format!(", ... ({} more)", items.len() - MAX));
    }
    s
}
