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
//! Which parser reads what (one file per format under `src/mesh/formats/`):
//! * OFF: hand-written (`formats/off.rs`). There is no maintained OFF crate, and the format
//!   is a dozen lines of parsing; writing it ourselves gives line numbers in every message.
//! * OBJ: hand-written (`formats/obj.rs`) rather than with the `tobj` crate. `tobj` (without
//!   its `use_f64` feature, which this crate does not enable) stores positions as `f32`,
//!   loses the global vertex numbering across `o`/`g` groups (every group is re-indexed, so
//!   a duplicate vertex could no longer be told from a shared one), reports no line numbers,
//!   and can overflow (panic in debug builds) on a texture index `0` when texture
//!   coordinates exist. Only `v` and `f` statements matter for a surface, so a small parser
//!   is the safer choice.
//! * PLY: the `ply-rs-bw` header parser and its per-element payload readers, driven element
//!   by element here so that truncation is reported with exact counts.
//! * STL: the `stl_io` triangle iterator; the binary/ascii decision, the size checks and
//!   the vertex merging are done here (see [`read_mesh_bytes`]).

use std::path::Path;

use super::formats::{obj::read_obj, off::read_off, ply::read_ply, stl::read_stl};
use super::{MeshError, TriMesh};

pub use super::formats::off::write_off;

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
