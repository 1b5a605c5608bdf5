//! GPU evaluation of the time-step element kernel with wgpu (docs/design.md, "Data flow of one step").
//!
//! - [`GpuContext`]: instance, adapter choice (`--adapter` substring of the adapter name,
//!   all backends), device with `SHADER_F64` when asked for and offered.
//! - [`GpuAssembler`]: pipelines, bind groups and buffers built once per run; every step
//!   uploads X^n, u^n, v^n and the parameters, runs the geometry and element kernels and
//!   reads the element matrices and loads back into host arrays laid out exactly like the
//!   CPU twin's (`fds_gpu::assembly::step::step_element`), so the existing scatter map
//!   applies unchanged.
//! - [`shaders`]: how one WGSL source becomes an f64 or an f32 kernel, naga validation.
//! - [`layout`]: host mirrors of the structs and layouts the kernels share.
//!
//! `GpuAssembler` is the GPU implementation of `assembly::element_loop::ElementLoop`; the
//! CPU implementation (`CpuElementLoop`) is its reference in the tests and its fallback.
//! `Stepper::assemble` forms v^n once (`relative_velocity`), calls the loop, and sends the
//! element arrays through the one scatter map, whichever implementation wrote them.
//!
//! Precision: one WGSL source per kernel, compiled with a generated prelude
//! `alias REAL = f64;` (or `f32`) plus the element sizes; see [`shaders`]. On lavapipe the
//! f64 kernels reproduce `step_element` bit for bit (same operation order); f32 element
//! matrices differ by ~1e−6 relative.
//!
//! Work split: the geometry kernel runs one invocation per (element, quadrature point) and
//! writes a geometry record; the element kernel runs one workgroup per element, one
//! invocation per node pair / (velocity, pressure) pair / load row, each summing over the
//! quadrature points itself (no cross-invocation reduction, deterministic). Elements are
//! processed in chunks sized to the adapter's storage-binding limit.
//!
//! Software adapter for tests and CI: Mesa's lavapipe (`apt install mesa-vulkan-drivers
//! libvulkan1`), which offers `SHADER_F64`. It is correct but slower than the CPU twin
//! (`benches/kernels.rs`; llvmpipe scalarizes every storage-buffer access per lane), so
//! [`AdapterSummary::software`] tells a backend choice to prefer the CPU there.

pub mod assembler;
pub mod context;
pub mod layout;
mod setup;
pub mod shaders;

pub use assembler::GpuAssembler;
pub use context::{AdapterSummary, GpuContext};

use crate::assembly::scalar::DegenerateElement;

/// Floating-point precision of the GPU kernels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Precision {
    /// f64 (needs `Features::SHADER_F64`); agrees with the CPU twin to ~1e−13.
    F64,
    /// f32 (fast mode): element matrices carry ~1e−6 relative error, which is above what a
    /// k = 3 convergence study reaches.
    F32,
}

impl Precision {
    /// Bytes per REAL.
    pub fn size(self) -> usize {
        match self {
            Precision::F64 => 8,
            Precision::F32 => 4,
        }
    }

    /// "f64" or "f32".
    pub fn name(self) -> &'static str {
        match self {
            Precision::F64 => "f64",
            Precision::F32 => "f32",
        }
    }
}

impl std::str::FromStr for Precision {
    type Err = String;

    /// "f64" or "f32" (case-insensitive; "double"/"single" too).
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "f64" | "double" => Ok(Precision::F64),
            "f32" | "single" => Ok(Precision::F32),
            _ => Err(format!("unknown precision {s:?} (expected f64 or f32)")),
        }
    }
}

impl std::fmt::Display for Precision {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Errors of the GPU path. None of them is a bug of the caller's data except
/// [`GpuError::InputLength`] and [`GpuError::Degenerate`].
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No adapter matched.
    #[error("no GPU adapter{}; available: [{}]", .requested.as_ref().map(|r| format!(" matching {r:?}")).unwrap_or_default(), .available.join(", "))]
    NoAdapter {
        /// The `--adapter` substring, if one was given.
        requested: Option<String>,
        /// Names of the adapters that exist.
        available: Vec<String>,
    },
    /// f64 kernels were asked for but the device has no `SHADER_F64`.
    #[error("adapter {adapter:?} does not offer SHADER_F64; use f32 precision or another adapter")]
    NoF64 {
        /// Adapter name.
        adapter: String,
    },
    /// The device could not be created.
    #[error("requesting the GPU device failed: {0}")]
    RequestDevice(#[from] wgpu::RequestDeviceError),
    /// The device was lost.
    #[error("GPU device lost: {0}")]
    DeviceLost(String),
    /// wgpu reported an error (validation, out of memory, internal).
    #[error("GPU error: {0}")]
    Wgpu(String),
    /// A kernel source failed naga parsing or validation.
    #[error("shader {kernel}: {message}")]
    Shader {
        /// Kernel file name.
        kernel: &'static str,
        /// naga's message with file and line.
        message: String,
    },
    /// Mapping the readback buffer failed.
    #[error("mapping the GPU readback buffer failed: {0}")]
    Map(String),
    /// Waiting for the device failed.
    #[error("waiting for the GPU failed: {0}")]
    Poll(#[from] wgpu::PollError),
    /// A buffer would exceed the adapter's limits.
    #[error("{what} needs {bytes} bytes, above the adapter's limit of {limit}")]
    TooLarge {
        /// Which buffer.
        what: &'static str,
        /// Bytes needed.
        bytes: u64,
        /// The limit.
        limit: u64,
    },
    /// An input array has the wrong length.
    #[error("{what} has {got} entries, expected {expected}")]
    InputLength {
        /// Which input.
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// The element order is not supported.
    #[error("GPU kernels exist for k = 2 and 3, not k = {0}")]
    Order(usize),
    /// An element inverted or collapsed (√g not positive and finite).
    #[error(transparent)]
    Degenerate(#[from] DegenerateElement),
}
