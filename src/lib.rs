//! # fds-gpu
//!
//! Surface finite elements for *fluid deformable surfaces* (Krause & Voigt, "A numerical
//! approach for fluid deformable surfaces with conserved enclosed volume"): incompressible
//! surface Navier–Stokes with full 3D velocity, Helfrich bending, a volume Lagrange
//! multiplier, BGN tangential redistribution, curved P_k triangles (k = 2, 3) with
//! Taylor–Hood P_k/P_{k−1} elements and a semi-implicit Euler step.
//!
//! The method computed is `docs/method.md` (the paper with its sign error in (K) fixed).

// Index loops mirror the index notation of the paper's formulas (g_ab, B_ij, φ_a); the
// element kernels take the element's arrays one by one, as the WGSL kernels do.
#![allow(clippy::needless_range_loop, clippy::too_many_arguments)]

pub mod assembly;
pub mod fe;
pub mod gpu;
pub mod io;
pub mod measure;
pub mod mesh;
pub mod run;
pub mod scene;
pub mod scheme;
pub mod solve;
pub mod study;
pub mod verify;
