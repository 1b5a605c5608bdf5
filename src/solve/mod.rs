//! Sparse direct solves (faer LU), with the symbolic analysis reused across steps.

pub mod lu;

pub use lu::{LuSolver, SolveError};
