//! Resolving a mesh argument: a file path or a built-in surface (`sphere:L`,
//! `perturbed-sphere:L`, `bunny:RES`).

use super::builtin::{bunny_off, icosphere, ExactSurface, BUNNY_RESOLUTIONS};
use super::surface::Lifting;
use super::validate::{validate, MeshReport};
use super::{MeshError, Surface, TriMesh};
use std::path::Path;

/// Largest icosphere level accepted (level 7 has 327,680 triangles).
pub const MAX_SPHERE_LEVEL: usize = 7;

/// Errors resolving a mesh argument.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// The file could not be read or is not a valid closed surface.
    #[error(transparent)]
    Mesh(#[from] MeshError),
    /// A built-in surface name was malformed.
    #[error("{0}")]
    BadBuiltin(String),
}

/// Reads or generates the flat triangulation named by `spec`, validated, with the exact
/// surface for built-ins.
pub fn load_flat(spec: &str) -> Result<(TriMesh, MeshReport, Option<ExactSurface>), LoadError> {
    let level = |rest: &str, name: &str| -> Result<usize, LoadError> {
        let l: usize = rest.parse().map_err(|_| {
            LoadError::BadBuiltin(format!(
                "'{spec}': the level after '{name}:' must be an integer 0..={MAX_SPHERE_LEVEL}"
            ))
        })?;
        if l > MAX_SPHERE_LEVEL {
            return Err(LoadError::BadBuiltin(format!(
                "'{spec}': level {l} is above the maximum {MAX_SPHERE_LEVEL}"
            )));
        }
        Ok(l)
    };
    let (mut mesh, exact) = if let Some(rest) = spec.strip_prefix("sphere:") {
        (
            icosphere(level(rest, "sphere")?),
            Some(ExactSurface::UnitSphere),
        )
    } else if let Some(rest) = spec.strip_prefix("perturbed-sphere:") {
        (
            icosphere(level(rest, "perturbed-sphere")?),
            Some(ExactSurface::PerturbedSphere),
        )
    } else if let Some(rest) = spec.strip_prefix("bunny:") {
        let text = bunny_off(rest).ok_or_else(|| {
            LoadError::BadBuiltin(format!(
                "'{spec}': unknown bunny resolution '{rest}'; known: {}",
                BUNNY_RESOLUTIONS.join(", ")
            ))
        })?;
        (
            super::io::read_mesh_bytes(text.as_bytes(), super::io::MeshFormat::Off, spec)?,
            None,
        )
    } else {
        (super::io::read_mesh_file(Path::new(spec))?, None)
    };
    if let Some(ex) = exact {
        for v in mesh.vertices.iter_mut() {
            *v = ex.lift(*v);
        }
    }
    let report = validate(&mut mesh, spec)?;
    Ok((mesh, report, exact))
}

/// Loads `spec` and builds its curved P_k surface (higher-order nodes on the flat triangles
/// unless the surface is a built-in with a known exact shape).
pub fn load_surface(spec: &str, k: usize) -> Result<(Surface, MeshReport), LoadError> {
    load_surface_lifted(spec, k, Lifting::Flat)
}

/// As [`load_surface`] with a choice of node lifting for meshes without an exact surface.
pub fn load_surface_lifted(
    spec: &str,
    k: usize,
    lifting: Lifting,
) -> Result<(Surface, MeshReport), LoadError> {
    let (mesh, report, exact) = load_flat(spec)?;
    Ok((Surface::with_lifting(spec, mesh, k, exact, lifting), report))
}
