//! The time step of method §5 and the diagnostics of method §6.

pub mod curvature;
pub mod diagnostics;
pub mod killing;
pub mod momentum;
pub mod step;

pub use diagnostics::{diagnostics, Diagnostics};
pub use step::{State, StepParams, StepReport, Stepper};
