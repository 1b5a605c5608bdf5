//! Surface meshes: reading, validation, built-in surfaces, P_k node numbering, quality.

pub mod error;
mod formats;
pub mod io;
pub mod validate;

pub use error::MeshError;

/// A flat triangulation as read from a file or generated: vertex coordinates and
/// 0-based vertex triples, counter-clockwise seen from outside once validated.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TriMesh {
    /// Vertex coordinates.
    pub vertices: Vec<[f64; 3]>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[usize; 3]>,
}

pub mod builtin;
pub mod distance;
pub mod lagrange;
pub mod remesh;
pub mod surface;

pub use surface::{Lifting, Surface};
pub mod load;

pub use load::{load_surface, LoadError};
