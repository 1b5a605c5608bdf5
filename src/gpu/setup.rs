//! The GPU element loop's set-up pieces: chunk sizing against the adapter's limits, the
//! pipelines of one instantiation, buffers and bindings, and the REAL ↔ f64 conversion of
//! uploads and readbacks.

use super::layout::{geo, GEOMETRY_WORKGROUP_SIZE};
use super::shaders::{self, ElementSizes, Kernel};
use super::{GpuError, Precision};

/// Chunk capacities are multiples of this, so every chunk's byte offset into an output
/// buffer is a multiple of 1024 (≥ any `min_storage_buffer_offset_alignment` in practice;
/// checked against the device limit).
pub(super) const CHUNK_QUANTUM: usize = 256;

pub(super) fn storage(
    device: &wgpu::Device,
    label: &str,
    size: u64,
    extra: wgpu::BufferUsages,
) -> wgpu::Buffer {
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: size.max(4),
        usage: wgpu::BufferUsages::STORAGE | extra,
        mapped_at_creation: false,
    })
}

pub(super) fn f64_to_bytes(values: &[f64], precision: Precision) -> Vec<u8> {
    match precision {
        Precision::F64 => bytemuck::cast_slice(values).to_vec(),
        Precision::F32 => {
            let v: Vec<f32> = values.iter().map(|&x| x as f32).collect();
            bytemuck::cast_slice(&v).to_vec()
        }
    }
}

/// Copies REALs from mapped bytes into f64 host values.
pub(super) fn read_reals(bytes: &[u8], precision: Precision, out: &mut [f64]) {
    match precision {
        Precision::F64 => match bytemuck::try_cast_slice::<u8, f64>(bytes) {
            Ok(v) => out.copy_from_slice(v),
            Err(_) => {
                for (o, c) in out.iter_mut().zip(bytes.chunks_exact(8)) {
                    *o = f64::from_ne_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]);
                }
            }
        },
        Precision::F32 => match bytemuck::try_cast_slice::<u8, f32>(bytes) {
            Ok(v) => {
                for (o, &x) in out.iter_mut().zip(v) {
                    *o = f64::from(x);
                }
            }
            Err(_) => {
                for (o, c) in out.iter_mut().zip(bytes.chunks_exact(4)) {
                    *o = f64::from(f32::from_ne_bytes([c[0], c[1], c[2], c[3]]));
                }
            }
        },
    }
}

/// Elements per chunk: as many as the storage-binding limit, the dispatch limit and
/// `max_chunk` allow, a multiple of [`CHUNK_QUANTUM`], no more than the mesh needs.
pub(super) fn chunk_capacity(
    limits: &wgpu::Limits,
    sizes: ElementSizes,
    lm: usize,
    ld: usize,
    s: usize,
    n_elements: usize,
    max_chunk: usize,
) -> Result<usize, GpuError> {
    let stride = geo::stride(sizes.nl);
    // Chunk capacity from the binding limit and the dispatch limit.
    let max_bind = limits
        .max_storage_buffer_binding_size
        .min(limits.max_buffer_size);
    let per_element = (lm * s).max(sizes.nq * stride * s).max(ld * s) as u64;
    let max_groups = limits.max_compute_workgroups_per_dimension as usize;
    let by_bind = (max_bind / per_element) as usize;
    // Element kernel: one workgroup per element; geometry: one invocation per point.
    let by_dispatch = max_groups.min(max_groups * GEOMETRY_WORKGROUP_SIZE as usize / sizes.nq);
    let mut capacity = by_bind.min(by_dispatch) / CHUNK_QUANTUM * CHUNK_QUANTUM;
    capacity = capacity.min((max_chunk / CHUNK_QUANTUM).max(1) * CHUNK_QUANTUM);
    if capacity == 0 {
        return Err(GpuError::TooLarge {
            what: "one chunk of element output",
            bytes: per_element * CHUNK_QUANTUM as u64,
            limit: max_bind,
        });
    }
    capacity = capacity.min(n_elements.div_ceil(CHUNK_QUANTUM).max(1) * CHUNK_QUANTUM);
    let align = u64::from(limits.min_storage_buffer_offset_alignment);
    if !(capacity as u64 * 4).is_multiple_of(align) {
        return Err(GpuError::Wgpu(format!(
            "chunk offsets are not multiples of min_storage_buffer_offset_alignment = {align}"
        )));
    }
    Ok(capacity)
}

/// The geometry and element pipelines of one instantiation (precision, element order),
/// each from its composed source after naga validation.
pub(super) fn pipelines(
    device: &wgpu::Device,
    precision: Precision,
    sizes: ElementSizes,
) -> Result<(wgpu::ComputePipeline, wgpu::ComputePipeline), GpuError> {
    let mut pipelines = Vec::with_capacity(2);
    for kernel in Kernel::ALL {
        let source = shaders::compose(kernel, precision, sizes);
        shaders::validate(&source).map_err(|message| GpuError::Shader {
            kernel: kernel.file_name(),
            message,
        })?;
        let desc = wgpu::ShaderModuleDescriptor {
            label: Some(kernel.file_name()),
            source: wgpu::ShaderSource::Wgsl(source.text.into()),
        };
        let module = device.create_shader_module(desc);
        pipelines.push(
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(kernel.entry_point()),
                layout: None,
                module: &module,
                entry_point: Some(kernel.entry_point()),
                compilation_options: Default::default(),
                cache: None,
            }),
        );
    }
    let element_pipeline = pipelines
        .pop()
        .ok_or(GpuError::Wgpu("no pipeline".into()))?;
    let geometry_pipeline = pipelines
        .pop()
        .ok_or(GpuError::Wgpu("no pipeline".into()))?;
    Ok((geometry_pipeline, element_pipeline))
}

pub(super) fn binding(binding: u32, buffer: &wgpu::Buffer) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry {
        binding,
        resource: buffer.as_entire_binding(),
    }
}

pub(super) fn range_binding(
    binding: u32,
    buffer: &wgpu::Buffer,
    offset: u64,
    size: u64,
) -> wgpu::BindGroupEntry<'_> {
    wgpu::BindGroupEntry {
        binding,
        resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
            buffer,
            offset,
            size: wgpu::BufferSize::new(size.max(4)),
        }),
    }
}
