//! The run's machinery choices: which element loop assembles (`--backend`, `--adapter`,
//! `--precision`) and which linear solver factors (`--solver`, `--reuse-lu`).

use super::config::{BackendChoice, PrecisionChoice, RunConfig};
use super::RunError;
use crate::mesh::Surface;
use crate::scheme::Stepper;

/// Picks the assembly backend (`--backend auto|gpu|cpu`) and installs the GPU kernels in
/// the stepper when chosen. `auto` takes a real GPU if one exists and otherwise keeps the
/// CPU twin (a software adapter such as lavapipe is slower than the twin), with a notice.
pub(super) fn choose_backend(
    config: &RunConfig,
    surface: &Surface,
    stepper: &mut Stepper,
    notices: &mut Vec<String>,
) -> Result<String, RunError> {
    use crate::gpu::{GpuAssembler, GpuContext, Precision};
    let gpu_err = |e: crate::gpu::GpuError| RunError::Gpu(e.to_string());
    let want_f64 = config.precision != PrecisionChoice::F32;
    let open = |want: bool| GpuContext::new(config.adapter.as_deref(), want);
    match config.backend {
        BackendChoice::Cpu => Ok("cpu".into()),
        mode => {
            let ctx = match open(want_f64) {
                Ok(c) => c,
                Err(e) if mode == BackendChoice::Auto => {
                    notices.push(format!(
                        "no usable GPU adapter ({e}); assembling on the CPU twin"
                    ));
                    return Ok("cpu".into());
                }
                Err(crate::gpu::GpuError::NoF64 { adapter })
                    if config.precision == PrecisionChoice::Auto =>
                {
                    notices.push(format!(
                        "adapter {adapter} has no f64: using f32 element kernels (element matrices to ~1e-6 relative, above a k = 3 study's errors)"
                    ));
                    open(false).map_err(gpu_err)?
                }
                Err(e) => return Err(gpu_err(e)),
            };
            if mode == BackendChoice::Auto && ctx.adapter().device_type == "Cpu" {
                notices.push(format!(
                    "only a software adapter ({}) found: assembling on the CPU twin, which is faster here (use --backend gpu to force it)",
                    ctx.adapter_name()
                ));
                return Ok("cpu".into());
            }
            let precision = if ctx.has_f64() && want_f64 {
                Precision::F64
            } else {
                Precision::F32
            };
            if precision == Precision::F32 {
                notices.push(
                    "f32 element kernels: element matrices accurate to ~1e-6 relative".into(),
                );
            }
            let implicit = config.mesh_velocity == crate::scheme::step::MeshVelocity::Implicit;
            let asm = GpuAssembler::for_surface_with(&ctx, surface, precision, implicit)
                .map_err(gpu_err)?;
            notices.push(format!(
                "GPU assembly on {} ({})",
                ctx.adapter(),
                precision.name()
            ));
            stepper.use_element_loop(Box::new(asm));
            Ok("gpu".into())
        }
    }
}

/// The solver configuration of a resolved run configuration.
pub fn solver_config(config: &RunConfig) -> Result<crate::solve::SolverConfig, RunError> {
    Ok(crate::solve::SolverConfig {
        kind: config.solver,
        reuse: config.reuse_lu.then(crate::solve::ReuseOptions::default),
        pivot_threshold: None,
    })
}
