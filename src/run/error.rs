//! Why a run ends before it starts, or when its output cannot be written.

use super::checkpoint;
use super::config::ConfigError;
use crate::mesh::LoadError;
use crate::scheme::curvature::CurvatureError;
use crate::scheme::step::StepError;

/// Errors that end a run before it starts or when output cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Bad configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Bad mesh.
    #[error(transparent)]
    Load(#[from] LoadError),
    /// Initial curvature failed.
    #[error(transparent)]
    Curvature(#[from] CurvatureError),
    /// The first step could not even be set up.
    #[error(transparent)]
    Step(#[from] StepError),
    /// Output.
    #[error(transparent)]
    Io(#[from] crate::io::atomic::IoError),
    /// Output directory.
    #[error("output directory {path}: {msg}")]
    OutDir {
        /// Path.
        path: String,
        /// Message.
        msg: String,
    },
    /// Checkpoint.
    #[error(transparent)]
    Checkpoint(#[from] checkpoint::CheckpointError),
    /// The GPU backend could not be set up.
    #[error("GPU backend: {0}")]
    Gpu(String),
    /// A run inside a study did not complete.
    #[error("study run in {dir} did not complete: {status}")]
    StudyRun {
        /// Its directory.
        dir: String,
        /// Its status.
        status: String,
    },
    /// A study's reference cannot be formed from its runs.
    #[error("study reference: {0}")]
    StudyReference(String),
}
