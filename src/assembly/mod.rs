//! Global assembly: the fixed sparsity pattern with its element→nonzero map, scalar FE
//! matrices, the stationary Stokes system, and the CPU twin of the time-step element kernel.
//!
//! Local element kernels know nothing about global numbering; the global assembler knows
//! nothing about physics (the fenris convention of DESIGN.md).

pub mod element_loop;
pub mod layout;
pub mod pattern;
pub mod scalar;
pub mod step;
pub mod stokes;

pub use pattern::Pattern;
