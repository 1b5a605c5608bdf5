//! The wgpu instance, the chosen adapter and its device.

use super::GpuError;
use std::sync::{Arc, Mutex, MutexGuard};

/// Name, backend and capabilities of one adapter (for listings and reports).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AdapterSummary {
    /// Adapter name as the driver reports it (what `--adapter` matches).
    pub name: String,
    /// Backend ("Vulkan", "Gl", ...).
    pub backend: String,
    /// Device type ("DiscreteGpu", "Cpu", ...).
    pub device_type: String,
    /// Driver and its version.
    pub driver: String,
    /// Whether the adapter offers `SHADER_F64`.
    pub f64: bool,
    /// A software rasterizer on the CPU (lavapipe/llvmpipe, WARP, SwiftShader): correct,
    /// but slower than the CPU twin (see benches/kernels.rs), so `--backend auto` should
    /// not prefer it.
    pub software: bool,
}

impl AdapterSummary {
    fn of(adapter: &wgpu::Adapter) -> Self {
        let i = adapter.get_info();
        Self {
            name: i.name.clone(),
            backend: format!("{:?}", i.backend),
            device_type: format!("{:?}", i.device_type),
            driver: format!("{} {}", i.driver, i.driver_info).trim().to_string(),
            f64: adapter.features().contains(wgpu::Features::SHADER_F64),
            software: i.device_type == wgpu::DeviceType::Cpu,
        }
    }
}

impl std::fmt::Display for AdapterSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} ({}, {}{})",
            self.name,
            self.backend,
            self.device_type,
            if self.f64 { ", f64" } else { "" }
        )
    }
}

/// Errors reported by wgpu outside any call's return value (uncaptured errors, device
/// loss), kept until the next call of the assembler looks at them.
#[derive(Debug, Default)]
pub(crate) struct ErrorSink {
    pub(crate) error: Option<String>,
    pub(crate) lost: Option<String>,
}

/// A wgpu device on a chosen adapter.
pub struct GpuContext {
    adapter: wgpu::Adapter,
    device: wgpu::Device,
    queue: wgpu::Queue,
    summary: AdapterSummary,
    f64: bool,
    sink: Arc<Mutex<ErrorSink>>,
    // Kept so the instance outlives the device on every backend.
    _instance: wgpu::Instance,
}

/// The backends searched: the native ones (Vulkan, Metal, DX12) unless `WGPU_BACKEND`
/// names others (e.g. `WGPU_BACKEND=gl`). GL is left out by default: its EGL probing prints
/// warnings on headless machines and it offers no f64.
fn backends() -> wgpu::Backends {
    wgpu::Backends::from_env().unwrap_or(wgpu::Backends::PRIMARY)
}

fn new_instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor {
        backends: backends(),
        ..wgpu::InstanceDescriptor::new_without_display_handle()
    })
}

/// Preference order of adapters: f64 when asked for, then real GPUs before software, then
/// native backends before GL.
fn rank(adapter: &wgpu::Adapter, want_f64: bool) -> (u8, u8, u8) {
    let info = adapter.get_info();
    let f64_rank = u8::from(want_f64 && !adapter.features().contains(wgpu::Features::SHADER_F64));
    let type_rank = match info.device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Cpu => 3,
        wgpu::DeviceType::Other => 4,
    };
    let backend_rank = match info.backend {
        wgpu::Backend::Vulkan | wgpu::Backend::Metal | wgpu::Backend::Dx12 => 0,
        wgpu::Backend::Gl => 1,
        _ => 2,
    };
    (f64_rank, type_rank, backend_rank)
}

pub(crate) fn lock(sink: &Mutex<ErrorSink>) -> MutexGuard<'_, ErrorSink> {
    sink.lock().unwrap_or_else(|p| p.into_inner())
}

impl GpuContext {
    /// Lists the adapters of all backends.
    pub fn available_adapters() -> Vec<AdapterSummary> {
        let instance = new_instance();
        pollster::block_on(instance.enumerate_adapters(backends()))
            .iter()
            .map(AdapterSummary::of)
            .collect()
    }

    /// Opens a device.
    ///
    /// `adapter`: case-insensitive substring of the adapter name (`--adapter`); `None` takes
    /// the best adapter (f64-capable first when `want_f64`, then discrete, integrated,
    /// virtual, software; native backends before GL). With `want_f64` the device gets
    /// `SHADER_F64` if the adapter offers it; whether it did is [`GpuContext::has_f64`].
    /// The device gets the adapter's full limits (the element buffers are large).
    pub fn new(adapter: Option<&str>, want_f64: bool) -> Result<Self, GpuError> {
        let instance = new_instance();
        let all = pollster::block_on(instance.enumerate_adapters(backends()));
        let needle = adapter.map(str::to_lowercase);
        let chosen = all
            .iter()
            .filter(|a| {
                needle
                    .as_ref()
                    .is_none_or(|n| a.get_info().name.to_lowercase().contains(n.as_str()))
            })
            .min_by_key(|a| rank(a, want_f64))
            .cloned();
        let Some(adapter_handle) = chosen else {
            return Err(GpuError::NoAdapter {
                requested: adapter.map(str::to_string),
                available: all
                    .iter()
                    .map(|a| AdapterSummary::of(a).to_string())
                    .collect(),
            });
        };
        let summary = AdapterSummary::of(&adapter_handle);
        let f64 = want_f64 && summary.f64;
        let required_features = if f64 {
            wgpu::Features::SHADER_F64
        } else {
            wgpu::Features::empty()
        };
        let (device, queue) =
            pollster::block_on(adapter_handle.request_device(&wgpu::DeviceDescriptor {
                label: Some("fds-gpu"),
                required_features,
                required_limits: adapter_handle.limits(),
                ..Default::default()
            }))?;
        let sink = Arc::new(Mutex::new(ErrorSink::default()));
        let s = Arc::clone(&sink);
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            let mut g = lock(&s);
            if g.error.is_none() {
                g.error = Some(e.to_string());
            }
        }));
        let s = Arc::clone(&sink);
        device.set_device_lost_callback(move |reason, message| {
            lock(&s).lost = Some(format!("{reason:?}: {message}"));
        });
        Ok(Self {
            adapter: adapter_handle,
            device,
            queue,
            summary,
            f64,
            sink,
            _instance: instance,
        })
    }

    /// The chosen adapter.
    pub fn adapter(&self) -> &AdapterSummary {
        &self.summary
    }

    /// The adapter name (shortcut for reports).
    pub fn adapter_name(&self) -> &str {
        &self.summary.name
    }

    /// Whether the device has `SHADER_F64` (f64 kernels can run).
    pub fn has_f64(&self) -> bool {
        self.f64
    }

    /// The device's limits.
    pub fn limits(&self) -> wgpu::Limits {
        self.device.limits()
    }

    /// The wgpu adapter.
    pub fn wgpu_adapter(&self) -> &wgpu::Adapter {
        &self.adapter
    }

    /// The wgpu device.
    pub fn device(&self) -> &wgpu::Device {
        &self.device
    }

    /// The wgpu queue.
    pub fn queue(&self) -> &wgpu::Queue {
        &self.queue
    }

    pub(crate) fn sink(&self) -> Arc<Mutex<ErrorSink>> {
        Arc::clone(&self.sink)
    }
}
