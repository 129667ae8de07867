//! The GPU backend: the per-frame stages as WGSL compute shaders on wgpu, equal to the CPU twins
//! in [`crate::cpu`] (the oracle of the GPU tests).
//!
//! - [`shaders`]: the registry of `shaders/*.wgsl`.
//! - [`context::GpuContext`]: instance, adapter, device, queue, counted resource creation, error
//!   capture, and the one readback helper [`context::Readback`].
//! - [`pipeline::GpuPipeline`]: one struct per stage, made once per tracker; one submission and
//!   one small readback (FrameSums and the MarkerOut array) per frame.

pub mod context;
pub mod layout;
pub mod pipeline;
pub mod shaders;

pub use context::{GpuContext, GpuCounters};
pub use pipeline::{GpuPipeline, GpuStage, InFlight, FRAMES_IN_FLIGHT};
