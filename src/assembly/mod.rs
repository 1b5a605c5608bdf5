//! Global assembly: the element-entry layout of the time step ([`layout`]), the element
//! loop that evaluates it on every element with a CPU and a GPU implementation
//! ([`element_loop`]), the step's element kernel ([`step`]), scalar FE matrices
//! ([`scalar`]) and the fixed sparsity pattern with its element→nonzero map ([`pattern`]).
//!
//! Local element kernels know nothing about global numbering; the global assembler knows
//! nothing about physics (the fenris convention of docs/design.md).

pub mod element_loop;
pub mod layout;
pub mod pattern;
pub mod scalar;
pub mod step;

pub use pattern::Pattern;
