//! Verification studies: geometry and stationary surface Stokes convergence.

pub mod bending;
pub mod geometry;
pub mod manufactured;
pub mod stokes;
