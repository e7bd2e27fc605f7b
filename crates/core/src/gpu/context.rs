//! [`GpuContext`]: adapter, device, queue, the pipelines (built once) and the buffer pool.
//!
//! `new_headless` picks a real GPU when there is one and otherwise a software adapter
//! (Mesa lavapipe); `PCRESAMPLE_ADAPTER=<substring>` picks by name. The device is requested
//! with the adapter's own limits, so a big GPU's large bindings are used; the kernels still
//! fit WebGPU's defaults (8 storage buffers per stage, 256 invocations per workgroup).
//! `from_device` wraps a device the caller already has (the viewer's).

use super::buffers::BufferPool;
use super::pipelines::Pipelines;
use crate::error::{Error, Result};
use std::sync::Arc;

/// Environment variable that selects an adapter by a substring of its name.
pub const ADAPTER_ENV: &str = "PCRESAMPLE_ADAPTER";

/// A device with everything pcresample needs on it.
pub struct GpuContext {
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// What the adapter says of itself.
    pub info: wgpu::AdapterInfo,
    /// The limits the device was created with.
    pub limits: wgpu::Limits,
    pub(crate) pipelines: Pipelines,
    pub(crate) pool: BufferPool,
    timestamps: bool,
    /// While a GPU timer runs: the resolved timestamp pair of every batch since its start.
    pub(crate) timer: std::sync::Mutex<Option<Vec<Arc<wgpu::Buffer>>>>,
}

impl std::fmt::Debug for GpuContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuContext")
            .field("adapter", &self.info.name)
            .finish_non_exhaustive()
    }
}

/// The loop budget per invocation and pass for an adapter: software adapters (lavapipe,
/// llvmpipe, which silently end an invocation after 65,535 loop iterations) get
/// [`SOFTWARE_BUDGET`]; hardware has no such limit, so its budget is large
/// enough that a pass almost never runs out ([`HARDWARE_BUDGET`]) and no row pays for extra
/// passes. The kernels resume a row that runs out on any adapter, so results do not depend
/// on the budget.
pub fn loop_budget_for(device_type: wgpu::DeviceType, name: &str) -> u32 {
    if device_type == wgpu::DeviceType::Cpu || name.to_lowercase().contains("llvmpipe") {
        SOFTWARE_BUDGET
    } else {
        HARDWARE_BUDGET
    }
}

/// Loop iterations one invocation may spend per pass on a software adapter. Lavapipe stops a
/// SIMD group of 8 invocations after 65,535 loop iterations in total; 8 x (4,096 + the few
/// hundred uncharged iterations of setup and write-out) stays below that.
pub const SOFTWARE_BUDGET: u32 = 4096;

/// The loop budget of hardware adapters: 2^20 iterations per invocation and pass.
pub const HARDWARE_BUDGET: u32 = 1 << 20;

/// Whether `dev` holds a node through which Linux reaches a hardware GPU: a DRM node
/// (`dri/renderD*`, `dri/card*`: Mesa's and nouveau's drivers), NVIDIA's (`nvidia*`) or
/// WSL's (`dxg`). Without one no hardware adapter can open, so `--device auto` skips loading
/// the Vulkan drivers only to refuse the software adapter they find (some 50 MB resident and
/// 0.05 s). Other systems always probe.
pub fn gpu_device_nodes(dev: &std::path::Path) -> bool {
    if !cfg!(target_os = "linux") {
        return true;
    }
    let any = |dir: &std::path::Path, prefixes: &[&str]| {
        std::fs::read_dir(dir).is_ok_and(|d| {
            d.flatten().any(|e| {
                let name = e.file_name();
                let name = name.to_string_lossy();
                prefixes.iter().any(|p| name.starts_with(p))
            })
        })
    };
    any(&dev.join("dri"), &["renderD", "card"]) || any(dev, &["nvidia", "dxg"])
}

fn rank(info: &wgpu::AdapterInfo) -> (u32, u32) {
    let kind = match info.device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Cpu => 3,
        wgpu::DeviceType::Other => 4,
    };
    let backend = match info.backend {
        wgpu::Backend::Vulkan | wgpu::Backend::Metal | wgpu::Backend::Dx12 => 0,
        _ => 1,
    };
    (kind, backend)
}

impl GpuContext {
    /// Opens the best adapter (or the one `PCRESAMPLE_ADAPTER` names) for headless compute.
    pub fn new_headless() -> Result<Arc<Self>> {
        pollster::block_on(Self::new_headless_async(true))
    }

    /// Like [`Self::new_headless`], but only a hardware adapter will do (software ones such
    /// as lavapipe are refused with [`Error::NoAdapter`]), unless `PCRESAMPLE_ADAPTER`
    /// names one. On Linux, a machine without a GPU device node answers at once, without
    /// loading the Vulkan drivers ([`gpu_device_nodes`]).
    pub fn new_headless_hardware() -> Result<Arc<Self>> {
        let named = std::env::var(ADAPTER_ENV).is_ok_and(|s| !s.is_empty());
        if !named && !gpu_device_nodes(std::path::Path::new("/dev")) {
            return Err(Error::NoAdapter(
                " (no GPU device node: /dev/dri/renderD*, /dev/nvidia* or /dev/dxg)".to_owned(),
            ));
        }
        pollster::block_on(Self::new_headless_async(false))
    }

    async fn new_headless_async(allow_software: bool) -> Result<Arc<Self>> {
        quiet_device_select();
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        desc.backends = wgpu::Backends::from_env().unwrap_or(wgpu::Backends::PRIMARY);
        let instance = wgpu::Instance::new(desc);
        let mut adapters = instance.enumerate_adapters(wgpu::Backends::all()).await;
        let wanted = std::env::var(ADAPTER_ENV).ok().filter(|s| !s.is_empty());
        let names: Vec<String> = adapters
            .iter()
            .map(|a| {
                let i = a.get_info();
                format!("{} ({:?}, {:?})", i.name, i.backend, i.device_type)
            })
            .collect();
        if let Some(w) = &wanted {
            let w = w.to_lowercase();
            adapters.retain(|a| a.get_info().name.to_lowercase().contains(&w));
            if adapters.is_empty() {
                return Err(Error::NoAdapter(format!(
                    " whose name contains `{w}` ({ADAPTER_ENV}); adapters present: [{}]",
                    names.join(", ")
                )));
            }
        }
        adapters.sort_by_key(|a| rank(&a.get_info()));
        if !allow_software && wanted.is_none() {
            if let Some(a) = adapters
                .first()
                .filter(|a| a.get_info().device_type == wgpu::DeviceType::Cpu)
            {
                return Err(Error::NoAdapter(format!(
                    " other than the software adapter {} (use --device gpu to run on it)",
                    a.get_info().name
                )));
            }
        }
        let adapter = adapters
            .into_iter()
            .next()
            .ok_or_else(|| Error::NoAdapter(String::new()))?;
        // Subgroups are an optional fast path (the general scan); kernels never need them.
        let features = adapter.features() & (wgpu::Features::TIMESTAMP_QUERY | wgpu::Features::SUBGROUP);
        let limits = adapter.limits();
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("pcresample"),
                required_features: features,
                required_limits: limits.clone(),
                ..Default::default()
            })
            .await
            .map_err(|e| Error::Device(e.to_string()))?;
        Self::from_device(device, queue, adapter.get_info())
    }

    /// Wraps an existing device (for example the viewer's); builds every pipeline.
    pub fn from_device(device: wgpu::Device, queue: wgpu::Queue, info: wgpu::AdapterInfo) -> Result<Arc<Self>> {
        let limits = device.limits();
        log::info!(
            "GPU adapter: {} ({:?}, {:?}); max storage binding {} MiB, max buffer {} MiB, \
             max workgroups per dimension {}, storage buffers per stage {}",
            info.name,
            info.backend,
            info.device_type,
            limits.max_storage_buffer_binding_size >> 20,
            limits.max_buffer_size >> 20,
            limits.max_compute_workgroups_per_dimension,
            limits.max_storage_buffers_per_shader_stage,
        );
        if limits.max_storage_buffers_per_shader_stage < 8 {
            return Err(Error::Device(format!(
                "{} offers {} storage buffers per shader stage; pcresample needs 8",
                info.name, limits.max_storage_buffers_per_shader_stage
            )));
        }
        let pipelines = Pipelines::new(&device)?;
        let timestamps = device.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        Ok(Arc::new(Self {
            pool: BufferPool::default(),
            device,
            queue,
            info,
            limits,
            pipelines,
            timestamps,
            timer: std::sync::Mutex::new(None),
        }))
    }

    /// True for a CPU (software) adapter such as lavapipe.
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// Loop iterations one invocation may spend per pass on this adapter
    /// ([`loop_budget_for`]).
    pub fn loop_budget(&self) -> u32 {
        loop_budget_for(self.info.device_type, &self.info.name)
    }

    /// True when the subgroup fast paths were built (the device has `Features::SUBGROUP`).
    pub fn has_subgroups(&self) -> bool {
        self.pipelines.has_subgroups()
    }

    /// True when the device can time passes with timestamp queries.
    pub fn has_timestamps(&self) -> bool {
        self.timestamps
    }

    /// Starts timing the GPU with timestamp queries: from now on every batch on this
    /// context (from any thread) records when its first compute pass began and its last
    /// one ended. False (and nothing recorded)
    /// when the device has no timestamp queries; then time by wall clock after [`Self::wait`].
    pub fn start_gpu_timer(&self) -> bool {
        if self.timestamps {
            *self.timer.lock().expect("timer lock") = Some(Vec::new());
        }
        self.timestamps
    }

    /// Stops the timer and returns the GPU seconds of the batches submitted since
    /// [`Self::start_gpu_timer`] (the sum of each batch's first-begin to last-end span; work
    /// on the host between batches does not count). None when no timer was running.
    pub fn stop_gpu_timer(&self) -> Result<Option<f64>> {
        let Some(pairs) = self.timer.lock().expect("timer lock").take() else {
            return Ok(None);
        };
        self.wait()?;
        let slices: Vec<super::buffers::Slice> = pairs.iter().map(|b| super::buffers::Slice::head(b, 16)).collect();
        let bytes = super::readback::read_slices(self, &slices)?;
        let period = f64::from(self.queue.get_timestamp_period());
        let ticks: u64 = bytes
            .iter()
            .map(|b| {
                let t: Vec<u64> = bytemuck::pod_collect_to_vec(b);
                t[1].saturating_sub(t[0])
            })
            .sum();
        #[allow(clippy::cast_precision_loss, reason = "nanoseconds as f64")]
        Ok(Some(ticks as f64 * period * 1e-9))
    }

    /// Largest storage binding in bytes (at most 4 GiB - 4: indices are u32).
    pub fn max_binding(&self) -> u64 {
        self.limits
            .max_storage_buffer_binding_size
            .min(self.limits.max_buffer_size)
            .min(u64::from(u32::MAX) - 3)
    }

    /// Blocks until the queue is idle.
    pub fn wait(&self) -> Result<()> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map(|_| ())
            .map_err(|e| Error::Device(e.to_string()))
    }
}

/// Without a display, Mesa's implicit Vulkan layer `VK_LAYER_MESA_device_select` tries to
/// reach a Wayland compositor to order the adapters and prints `error: XDG_RUNTIME_DIR is
/// invalid or not set` (twice) on every run, which reads as a failure. The headless context
/// enumerates and ranks adapters itself, so it turns that layer off (`NODEVICE_SELECT=1`)
/// when no display is set and the user has not chosen otherwise. The headless constructors
/// call it; a program calls it first thing in `main` (setting the environment is only
/// sound while no other thread reads it), as the CLI does.
pub fn quiet_device_select() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let has_display = ["WAYLAND_DISPLAY", "DISPLAY"]
            .iter()
            .any(|v| std::env::var_os(v).is_some_and(|s| !s.is_empty()));
        if !has_display && std::env::var_os("NODEVICE_SELECT").is_none() {
            std::env::set_var("NODEVICE_SELECT", "1");
        }
    });
}

#[cfg(test)]
mod tests {
    #[test]
    #[cfg(target_os = "linux")]
    fn a_gpu_is_possible_only_with_a_device_node() {
        let dev = std::env::temp_dir().join(format!("pcresample-dev-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dev);
        std::fs::create_dir_all(dev.join("dri")).expect("dir");
        std::fs::write(dev.join("null"), b"").expect("file");
        assert!(!super::gpu_device_nodes(&dev), "no node");
        assert!(!super::gpu_device_nodes(&dev.join("absent")), "no /dev at all");
        for node in ["dri/renderD128", "dri/card0", "nvidia0", "nvidiactl", "dxg"] {
            std::fs::write(dev.join(node), b"").expect("node");
            assert!(super::gpu_device_nodes(&dev), "{node}");
            std::fs::remove_file(dev.join(node)).expect("remove");
        }
        let _ = std::fs::remove_dir_all(&dev);
    }
}
