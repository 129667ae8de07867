//! Host side of `shaders/detect.wgsl` (twin: `src/cpu/detect.rs`): smoothed darkness to the
//! dot list.

use super::context::GpuContext;
use super::kernels::{Bound, Kernels, STORAGE};
use super::layout::{groups, DetectCounts, WG_1D, WG_2D};
use super::pipeline::Constants;
use super::preprocess::PreprocessStage;
use super::shaders::{self, entry::detect as ep};
use crate::calibrate::Calibration;
use crate::error::Result;
use crate::params::Dot;

use wgpu::BufferUsages as U;

/// Bytes of the indirect dispatch arguments (x, y, z workgroups) at the start of
/// [`DetectCounts`].
const DISPATCH_ARGS_BYTES: u64 = 12;

/// The detect stage of one tracker.
pub(crate) struct DetectStage {
    kernels: Kernels,
    pub(crate) bound: Bound,
    pub(crate) counts: wgpu::Buffer,
    /// A copy of the first three words of `counts`: the indirect dispatch of the per-dot passes.
    /// It is never bound as storage, because a buffer bound writable in the active bind group
    /// cannot also be the indirect argument of the same dispatch.
    pub(crate) dot_dispatch: wgpu::Buffer,
    pub(crate) dots: wgpu::Buffer,
    pixel_groups: (u32, u32),
    row_groups: (u32, u32),
}

impl DetectStage {
    pub(crate) fn new(
        ctx: &GpuContext,
        cal: &Calibration,
        k: &Constants,
        pre: &PreprocessStage,
    ) -> Result<Self> {
        let kernels = Kernels::new(ctx, &shaders::DETECT)?;
        let p = &cal.params;
        let n = p.width as u64 * p.height as u64 * 4;
        let cap = p.dot_capacity as u64;
        let flags = ctx.create_buffer("flags", n, STORAGE);
        let row_count = ctx.create_buffer("row_count", p.height as u64 * 4, STORAGE);
        let row_offset = ctx.create_buffer("row_offset", p.height as u64 * 4, STORAGE);
        let candidates = ctx.create_buffer("candidates", cap * 4, STORAGE);
        let counts = ctx.create_buffer(
            "detect_counts",
            std::mem::size_of::<DetectCounts>() as u64,
            STORAGE,
        );
        let dot_dispatch = ctx.create_buffer(
            "dot_dispatch",
            DISPATCH_ARGS_BYTES,
            U::INDIRECT | U::COPY_DST,
        );
        let dots = ctx.create_buffer("dots", cap * std::mem::size_of::<Dot>() as u64, STORAGE);
        let bound = kernels.bind(
            ctx,
            &[
                ("params", &k.params),
                ("smoothed", &pre.smoothed),
                ("darkness", &pre.darkness),
                ("flags", &flags),
                ("row_count", &row_count),
                ("row_offset", &row_offset),
                ("candidates", &candidates),
                ("counts", &counts),
                ("dots", &dots),
            ],
        );
        Ok(Self {
            kernels,
            bound,
            counts,
            dot_dispatch,
            dots,
            pixel_groups: (groups(p.width, WG_2D), groups(p.height, WG_2D)),
            row_groups: (groups(p.height, WG_1D), 1),
        })
    }

    /// The candidate passes, up to the scan and scatter; then [`Self::copy_dispatch`] between
    /// compute passes, then [`Self::encode_measure`].
    pub(crate) fn encode_candidates(&self, pass: &mut wgpu::ComputePass<'_>) {
        let k = &self.kernels;
        pass.set_bind_group(0, &self.bound.group, &[]);
        k.dispatch(pass, ep::MARK_CANDIDATES, self.pixel_groups);
        k.dispatch(pass, ep::COUNT_ROW_CANDIDATES, self.row_groups);
        k.dispatch(pass, ep::SCAN_ROWS, (1, 1));
        k.dispatch(pass, ep::SCATTER_CANDIDATES, self.row_groups);
    }

    /// Copies the dispatch arguments `scan_rows` wrote into the INDIRECT buffer.
    pub(crate) fn copy_dispatch(&self, encoder: &mut wgpu::CommandEncoder) {
        encoder.copy_buffer_to_buffer(&self.counts, 0, &self.dot_dispatch, 0, DISPATCH_ARGS_BYTES);
    }

    /// One invocation per kept candidate.
    pub(crate) fn encode_measure(&self, pass: &mut wgpu::ComputePass<'_>) {
        pass.set_bind_group(0, &self.bound.group, &[]);
        self.kernels
            .dispatch_indirect(pass, ep::MEASURE_DOTS, &self.dot_dispatch);
    }
}
