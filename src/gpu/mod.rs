//! The GPU backend: the per-frame stages as WGSL compute shaders on wgpu, equal to their CPU
//! twins in `src/cpu/` (the oracle of the GPU tests).
//!
//! Each stage has three files of one name: `shaders/<stage>.wgsl`, its host code
//! `src/gpu/<stage>.rs` (buffers, bind group, dispatches) and its CPU twin `src/cpu/<stage>.rs`.
//! The shader registry (`src/gpu/shaders.rs`) names every entry point and binding once;
//! [`GpuContext`] holds the device and counts every resource it creates;
//! [`GpuPipeline`] makes the stages once per tracker and runs a frame, or a batch of up to
//! [`GpuPipeline::batch_capacity`] frames, in one submission and one small readback (per frame
//! the frame sums and one `MarkerOut` per marker).

mod contact;
mod context;
#[cfg(feature = "depth")]
pub(crate) mod depth_lookup;
mod detect;
mod field;
mod kernels;
pub(crate) mod layout;
mod match_dots;
mod pipeline;
#[cfg(feature = "depth")]
pub(crate) mod poisson;
mod preprocess;
mod reduce;
pub(crate) mod shaders;
#[cfg(test)]
mod tests;

pub use context::{AdapterPolicy, GpuContext, GpuCounters, REQUIRED_STORAGE_BUFFERS_PER_STAGE};
pub use pipeline::{
    default_batch_capacity, GpuPipeline, DEFAULT_BATCH_CAPACITY, DEFAULT_BATCH_UPLOAD_BYTES,
};
#[cfg(any(test, feature = "bench-internals"))]
pub use pipeline::{InFlight, FRAMES_IN_FLIGHT};
