//! The time step of SPEC §5 and the diagnostics of SPEC §6.

pub mod curvature;
