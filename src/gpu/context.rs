//! [`GpuContext`]: the long-lived instance, adapter, device and queue; counted resource creation;
//! error capture; and the one readback helper (crate-private).

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crate::error::{Result, TacflowError};

/// Storage buffers one shader stage binds at most: the device limit tacflow asks for (the
/// largest binding table of the shader registry, the match stage's).
pub const REQUIRED_STORAGE_BUFFERS_PER_STAGE: u32 = super::shaders::MAX_STORAGE_BUFFERS_PER_STAGE;

/// How long a frame may take on the device before the readback gives up.
const FRAME_TIMEOUT: Duration = Duration::from_secs(30);

/// Numbers of GPU resources created through a [`GpuContext`] since it was made.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct GpuCounters {
    /// Buffers created.
    pub buffers: u64,
    /// Bind groups created.
    pub bind_groups: u64,
    /// Bind group layouts created.
    pub bind_group_layouts: u64,
    /// Pipeline layouts created.
    pub pipeline_layouts: u64,
    /// Compute pipelines created.
    pub pipelines: u64,
    /// Shader modules created.
    pub shader_modules: u64,
}

impl GpuCounters {
    /// All creations together.
    pub fn total(&self) -> u64 {
        self.buffers
            + self.bind_groups
            + self.bind_group_layouts
            + self.pipeline_layouts
            + self.pipelines
            + self.shader_modules
    }
}

#[derive(Debug, Default)]
struct AtomicCounters {
    buffers: AtomicU64,
    bind_groups: AtomicU64,
    bind_group_layouts: AtomicU64,
    pipeline_layouts: AtomicU64,
    pipelines: AtomicU64,
    shader_modules: AtomicU64,
}

fn bump(c: &AtomicU64) {
    c.fetch_add(1, Ordering::Relaxed);
}

/// Which adapters [`GpuContext::open`] accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AdapterPolicy {
    /// Whatever adapter wgpu offers, software rasterisers (llvmpipe / lavapipe) included.
    Any,
    /// A hardware adapter; a software one (wgpu `DeviceType::Cpu`) only when `WGPU_ADAPTER_NAME`
    /// names it. `BackendChoice::Auto` uses this: a software adapter runs the pipeline tens of
    /// times slower than the CPU backend, so picking it silently would only cost time.
    HardwareUnlessNamed,
}

/// The wgpu device and everything made once per tracker. Every resource the backend creates
/// goes through the crate's counting resource factory here ([`GpuContext::counters`] reports
/// it); the device and the factory are the crate's own. A context can be shared by the trackers
/// of one process.
pub struct GpuContext {
    /// The device; create resources through the counting `create_*` methods.
    pub(crate) device: wgpu::Device,
    /// The device's queue.
    pub(crate) queue: wgpu::Queue,
    adapter_info: wgpu::AdapterInfo,
    counters: AtomicCounters,
    /// Errors no error scope caught (reported by `on_uncaptured_error`).
    uncaptured: Arc<Mutex<Option<String>>>,
    /// Set by the device-lost callback.
    lost: Arc<Mutex<Option<String>>>,
    // Keeps the adapter and instance alive as long as the device.
    _adapter: wgpu::Adapter,
    _instance: wgpu::Instance,
}

impl std::fmt::Debug for GpuContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuContext")
            .field("adapter", &self.adapter_info.name)
            .field("backend", &self.adapter_info.backend)
            .finish_non_exhaustive()
    }
}

impl GpuContext {
    /// Opens an adapter and a device. Honours `WGPU_BACKEND` (e.g. `vulkan`, `gl`),
    /// `WGPU_ADAPTER_NAME` (a case-insensitive substring of the adapter name) and
    /// `WGPU_POWER_PREF` through wgpu's `from_env` helpers.
    pub fn new() -> Result<Self> {
        pollster::block_on(Self::new_async(AdapterPolicy::Any))
    }

    /// Like [`GpuContext::new`], but with `policy` deciding whether a software adapter will do.
    pub fn open(policy: AdapterPolicy) -> Result<Self> {
        pollster::block_on(Self::new_async(policy))
    }

    async fn new_async(policy: AdapterPolicy) -> Result<Self> {
        // Primary backends (Vulkan, Metal, DX12) unless WGPU_BACKEND says otherwise: probing
        // GL on a headless machine only prints EGL/Wayland noise, and GL compute is a fallback.
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle_from_env();
        desc.backends = wgpu::Backends::from_env().unwrap_or(wgpu::Backends::PRIMARY);
        let desc_backends = desc.backends;
        let instance = wgpu::Instance::new(desc);
        let named = std::env::var("WGPU_ADAPTER_NAME")
            .ok()
            .filter(|want| !want.trim().is_empty());
        let adapter = match named.clone() {
            Some(want) => {
                // wgpu's initialize_adapter_from_env panics when nothing matches; we report it.
                let want_l = want.to_lowercase();
                let adapters = instance.enumerate_adapters(desc_backends).await;
                let names: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
                adapters
                    .into_iter()
                    .find(|a| a.get_info().name.to_lowercase().contains(&want_l))
                    .ok_or_else(|| {
                        TacflowError::NoAdapter(format!(
                            "no adapter name contains WGPU_ADAPTER_NAME={want:?} (found: {})",
                            if names.is_empty() {
                                "none".to_string()
                            } else {
                                names.join(", ")
                            }
                        ))
                    })?
            }
            _ => instance
                .request_adapter(&wgpu::RequestAdapterOptions {
                    power_preference: wgpu::PowerPreference::from_env().unwrap_or_default(),
                    force_fallback_adapter: false,
                    compatible_surface: None,
                    ..Default::default()
                })
                .await
                .map_err(TacflowError::RequestAdapter)?,
        };
        let adapter_info = adapter.get_info();
        if policy == AdapterPolicy::HardwareUnlessNamed
            && named.is_none()
            && adapter_info.device_type == wgpu::DeviceType::Cpu
        {
            return Err(TacflowError::NoAdapter(format!(
                "the only adapter is {} ({:?}), a software rasteriser (device type Cpu) that is \
                 slower than the CPU backend; ask for it with --backend gpu or \
                 WGPU_ADAPTER_NAME",
                adapter_info.name, adapter_info.backend
            )));
        }
        let have = adapter.limits().max_storage_buffers_per_shader_stage;
        if have < REQUIRED_STORAGE_BUFFERS_PER_STAGE {
            return Err(TacflowError::NoAdapter(format!(
                "adapter {} binds only {have} storage buffers per shader stage, tacflow needs {}",
                adapter_info.name, REQUIRED_STORAGE_BUFFERS_PER_STAGE
            )));
        }
        let required_limits = wgpu::Limits {
            max_storage_buffers_per_shader_stage: REQUIRED_STORAGE_BUFFERS_PER_STAGE,
            ..wgpu::Limits::default()
        };
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("tacflow"),
                required_features: wgpu::Features::empty(),
                required_limits,
                ..Default::default()
            })
            .await
            .map_err(|source| TacflowError::RequestDevice {
                adapter: adapter_info.name.clone(),
                source,
            })?;
        let uncaptured = Arc::new(Mutex::new(None));
        let sink = uncaptured.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut slot) = sink.lock() {
                slot.get_or_insert_with(|| describe(&e));
            }
        }));
        let lost = Arc::new(Mutex::new(None));
        let sink = lost.clone();
        device.set_device_lost_callback(move |reason, msg| {
            if let Ok(mut slot) = sink.lock() {
                slot.get_or_insert_with(|| format!("device lost ({reason:?}): {msg}"));
            }
        });
        Ok(Self {
            device,
            queue,
            adapter_info,
            counters: AtomicCounters::default(),
            uncaptured,
            lost,
            _adapter: adapter,
            _instance: instance,
        })
    }

    /// The adapter's name, e.g. `llvmpipe (LLVM 19.1.7, 256 bits)`.
    pub fn adapter_name(&self) -> &str {
        &self.adapter_info.name
    }

    /// The adapter's description (name, backend, device type, driver).
    pub fn adapter_info(&self) -> &wgpu::AdapterInfo {
        &self.adapter_info
    }

    /// Resource creations so far.
    pub fn counters(&self) -> GpuCounters {
        let c = &self.counters;
        let g = |a: &AtomicU64| a.load(Ordering::Relaxed);
        GpuCounters {
            buffers: g(&c.buffers),
            bind_groups: g(&c.bind_groups),
            bind_group_layouts: g(&c.bind_group_layouts),
            pipeline_layouts: g(&c.pipeline_layouts),
            pipelines: g(&c.pipelines),
            shader_modules: g(&c.shader_modules),
        }
    }

    /// Creates a zeroed buffer (counted).
    pub(crate) fn create_buffer(
        &self,
        label: &str,
        size: u64,
        usage: wgpu::BufferUsages,
    ) -> wgpu::Buffer {
        bump(&self.counters.buffers);
        // Sizes are rounded up to 4 bytes (wgpu's copy alignment); never zero.
        let size = size.max(4).next_multiple_of(wgpu::COPY_BUFFER_ALIGNMENT);
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage,
            mapped_at_creation: false,
        })
    }

    /// A buffer holding `data` (uploaded through the queue, before the first submission).
    pub(crate) fn create_buffer_with(
        &self,
        label: &str,
        data: &[u8],
        usage: wgpu::BufferUsages,
    ) -> wgpu::Buffer {
        let buf = self.create_buffer(
            label,
            data.len() as u64,
            usage | wgpu::BufferUsages::COPY_DST,
        );
        if data.len().is_multiple_of(4) {
            self.queue.write_buffer(&buf, 0, data);
        } else {
            let mut padded = data.to_vec();
            padded.resize(data.len().next_multiple_of(4), 0);
            self.queue.write_buffer(&buf, 0, &padded);
        }
        buf
    }

    /// Creates a bind group (counted).
    pub(crate) fn create_bind_group(
        &self,
        desc: &wgpu::BindGroupDescriptor<'_>,
    ) -> wgpu::BindGroup {
        bump(&self.counters.bind_groups);
        self.device.create_bind_group(desc)
    }

    /// Creates a bind group layout (counted).
    pub(crate) fn create_bind_group_layout(
        &self,
        desc: &wgpu::BindGroupLayoutDescriptor<'_>,
    ) -> wgpu::BindGroupLayout {
        bump(&self.counters.bind_group_layouts);
        self.device.create_bind_group_layout(desc)
    }

    /// Creates a pipeline layout (counted).
    pub(crate) fn create_pipeline_layout(
        &self,
        desc: &wgpu::PipelineLayoutDescriptor<'_>,
    ) -> wgpu::PipelineLayout {
        bump(&self.counters.pipeline_layouts);
        self.device.create_pipeline_layout(desc)
    }

    /// Creates a compute pipeline (counted).
    pub(crate) fn create_compute_pipeline(
        &self,
        desc: &wgpu::ComputePipelineDescriptor<'_>,
    ) -> wgpu::ComputePipeline {
        bump(&self.counters.pipelines);
        self.device.create_compute_pipeline(desc)
    }

    /// Creates a shader module from WGSL source (counted).
    pub(crate) fn create_shader_module(&self, label: &str, wgsl: &str) -> wgpu::ShaderModule {
        bump(&self.counters.shader_modules);
        self.device
            .create_shader_module(wgpu::ShaderModuleDescriptor {
                label: Some(label),
                source: wgpu::ShaderSource::Wgsl(wgsl.into()),
            })
    }

    /// Runs `f` inside validation and out-of-memory error scopes and turns a captured error, a
    /// lost device or an uncaptured error into [`TacflowError::Gpu`].
    pub(crate) fn scoped<T>(&self, what: &str, f: impl FnOnce() -> T) -> Result<T> {
        self.check()?;
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let value = f();
        let v_err = pollster::block_on(validation.pop());
        let o_err = pollster::block_on(oom.pop());
        if let Some(e) = v_err.or(o_err) {
            return Err(TacflowError::Gpu(format!("{what}: {}", describe(&e))));
        }
        self.check()?;
        Ok(value)
    }

    /// Fails when the device was lost or reported an error outside every scope.
    pub(crate) fn check(&self) -> Result<()> {
        if let Some(msg) = self.lost.lock().ok().and_then(|s| s.clone()) {
            return Err(TacflowError::Gpu(msg));
        }
        if let Some(msg) = self.uncaptured.lock().ok().and_then(|mut s| s.take()) {
            return Err(TacflowError::Gpu(msg));
        }
        Ok(())
    }
}

/// A plain one-line message for a wgpu error.
fn describe(e: &wgpu::Error) -> String {
    match e {
        wgpu::Error::OutOfMemory { .. } => "out of GPU memory".to_string(),
        wgpu::Error::Validation { description, .. } => {
            format!("validation failed: {}", first_line(description))
        }
        wgpu::Error::Internal { description, .. } => {
            format!("internal error: {}", first_line(description))
        }
    }
}

/// wgpu's multi-line description as one line, without its generic "Validation Error" heading.
fn first_line(s: &str) -> String {
    let parts: Vec<&str> = s
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && *l != "Validation Error" && *l != "Caused by:")
        .collect();
    parts.join("; ")
}

/// Bytes of one segment padded to wgpu's 256-byte copy-row alignment: the readback buffer lays
/// its segments out at these offsets.
fn padded_row_bytes(unpadded: u64) -> u64 {
    unpadded.next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT as u64)
}

type MapResult = Arc<Mutex<Option<std::result::Result<(), wgpu::BufferAsyncError>>>>;

/// The one readback path: a MAP_READ buffer made once, holding several segments, each starting
/// at a 256-byte-aligned offset. [`Readback::read`] maps it, waits for the submission, hands
/// the bytes to a closure and unmaps it, turning every failure into [`TacflowError::Readback`].
pub(crate) struct Readback {
    buffer: wgpu::Buffer,
    offsets: Vec<u64>,
    sizes: Vec<u64>,
    state: MapResult,
}

impl Readback {
    /// A readback buffer for segments of the given sizes (bytes).
    pub(crate) fn new(ctx: &GpuContext, label: &str, sizes: &[u64]) -> Self {
        let mut offsets = Vec::with_capacity(sizes.len());
        let mut end = 0u64;
        for &s in sizes {
            offsets.push(end);
            end += padded_row_bytes(s);
        }
        let buffer = ctx.create_buffer(
            label,
            end,
            wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        );
        Self {
            buffer,
            offsets,
            sizes: sizes.to_vec(),
            state: Arc::new(Mutex::new(None)),
        }
    }

    /// Records the copy of `src` (from offset 0) into segment `k`.
    pub(crate) fn copy_into(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        k: usize,
        src: &wgpu::Buffer,
    ) {
        encoder.copy_buffer_to_buffer(src, 0, &self.buffer, self.offsets[k], self.sizes[k]);
    }

    /// Waits for `submission`, maps the buffer and calls `f` with its segments.
    pub(crate) fn read<R>(
        &self,
        ctx: &GpuContext,
        submission: wgpu::SubmissionIndex,
        f: impl FnOnce(&Segments<'_>) -> R,
    ) -> Result<R> {
        if let Ok(mut s) = self.state.lock() {
            *s = None;
        }
        let state = self.state.clone();
        self.buffer
            .slice(..)
            .map_async(wgpu::MapMode::Read, move |r| {
                if let Ok(mut s) = state.lock() {
                    *s = Some(r);
                }
            });
        let polled = ctx.device.poll(wgpu::PollType::Wait {
            submission_index: Some(submission),
            timeout: Some(FRAME_TIMEOUT),
        });
        let mapped = self.state.lock().ok().and_then(|mut s| s.take());
        let result = match (&polled, mapped) {
            (Err(e), m) => {
                if !matches!(m, Some(Err(_))) {
                    self.buffer.unmap();
                }
                Err(TacflowError::Readback(format!("waiting for the GPU: {e}")))
            }
            (Ok(_), None) => {
                self.buffer.unmap();
                Err(TacflowError::Readback(
                    "the buffer was not mapped after the wait".into(),
                ))
            }
            (Ok(_), Some(Err(e))) => Err(TacflowError::Readback(format!("mapping failed: {e}"))),
            (Ok(_), Some(Ok(()))) => {
                let value = match self.buffer.slice(..).get_mapped_range() {
                    Ok(view) => Ok(f(&Segments {
                        bytes: &view,
                        offsets: &self.offsets,
                        sizes: &self.sizes,
                    })),
                    Err(e) => Err(TacflowError::Readback(format!("mapped range: {e}"))),
                };
                self.buffer.unmap();
                value
            }
        };
        ctx.check()
            .map_err(|e| TacflowError::Readback(e.to_string()))?;
        result
    }
}

/// The mapped bytes of a [`Readback`], by segment.
pub(crate) struct Segments<'a> {
    bytes: &'a [u8],
    offsets: &'a [u64],
    sizes: &'a [u64],
}

impl<'a> Segments<'a> {
    /// The bytes of segment `k` (its unpadded size).
    pub(crate) fn get(&self, k: usize) -> &'a [u8] {
        let o = self.offsets[k] as usize;
        &self.bytes[o..o + self.sizes[k] as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::padded_row_bytes;

    #[test]
    fn rows_pad_to_256_bytes() {
        assert_eq!(padded_row_bytes(0), 0);
        assert_eq!(padded_row_bytes(1), 256);
        assert_eq!(padded_row_bytes(48), 256);
        assert_eq!(padded_row_bytes(256), 256);
        assert_eq!(padded_row_bytes(257), 512);
        assert_eq!(padded_row_bytes(70 * 48), 3584);
    }
}
