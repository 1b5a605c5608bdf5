//! Output and input files: VTU/PVD (ParaView), CSV, plots, atomic writes, checkpoints.

pub mod atomic;
pub mod plot;
pub mod vtu;
