//! What every GPU stage shares, below the stages and their orchestration
//! (`src/gpu/pipeline.rs`): the per-tracker constant buffers, the GPU-only POD structs and the
//! workgroup sizes the host dispatches by. Keep in sync with `shaders/common.wgsl` (the
//! single-workgroup passes' `WG_REDUCE` never reaches the host).

use bytemuck::{Pod, Zeroable};

/// Workgroup edge of the per-pixel passes (16 x 16). Keep in sync with `WG_2D`.
pub const WG_2D: u32 = 16;
/// Workgroup size of the per-row, per-marker and per-dot passes. Keep in sync with `WG_1D`.
pub const WG_1D: u32 = 64;

/// Detection counts written by `scan_rows`. Keep in sync with `struct DetectCounts` in
/// `common.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct DetectCounts {
    /// Candidates found in the whole frame.
    pub found: u32,
    /// Candidates kept: min(found, dot_capacity).
    pub kept: u32,
    /// Candidates lost to the capacity.
    pub overflow: u32,
    /// Padding to 16 bytes (WGSL struct alignment).
    pub _pad: u32,
}

const _: () = assert!(std::mem::size_of::<DetectCounts>() == 16);

/// Per-tracker constants on the GPU: the stage parameters, the reference markers and their
/// neighbour table. Made once by the pipeline, bound by every stage.
pub(crate) struct Constants {
    pub(crate) params: wgpu::Buffer,
    pub(crate) reference: wgpu::Buffer,
    pub(crate) neighbors: wgpu::Buffer,
}

/// Number of workgroups that cover `n` items in groups of `size`.
pub fn groups(n: u32, size: u32) -> u32 {
    n.div_ceil(size)
}
