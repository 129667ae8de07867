//! Host side of `shaders/detect.wgsl` (twin: `src/cpu/detect.rs`): smoothed darkness to the
//! dot list.

use super::context::GpuContext;
use super::kernels::{Bound, Kernels, STORAGE};
use super::layout::{groups, Constants, DetectCounts, WG_1D, WG_2D};
use super::preprocess::PreprocessStage;
use super::shaders::{self, entry::detect as ep};
use crate::calibrate::Calibration;
use crate::error::Result;
use crate::params::Dot;

/// The detect stage of one tracker.
pub(crate) struct DetectStage {
    kernels: Kernels,
    pub(crate) bound: Bound,
    pub(crate) counts: wgpu::Buffer,
    pub(crate) dots: wgpu::Buffer,
    pixel_groups: (u32, u32),
    row_groups: (u32, u32),
    /// Workgroups of the per-dot passes (here and in match_dots): enough for the dot list's
    /// capacity. Their invocations past `counts.kept` return at once. Dispatching from
    /// `counts` instead (indirect) needs a copy of its first words into an INDIRECT buffer
    /// between two compute passes on every frame; a fixed size keeps a whole batch in one
    /// compute pass, and idle invocations cost less than a pass boundary and a copy per frame.
    pub(crate) dot_groups: (u32, u32),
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
            dots,
            pixel_groups: (groups(p.width, WG_2D), groups(p.height, WG_2D)),
            row_groups: (groups(p.height, WG_1D), 1),
            dot_groups: (groups(p.dot_capacity, WG_1D), 1),
        })
    }

    /// Every entry point in the registry's order: the candidate passes, then one
    /// `measure_dots` invocation per slot of the dot list (those past the kept candidates
    /// return at once).
    pub(crate) fn encode(&self, pass: &mut wgpu::ComputePass<'_>) {
        let k = &self.kernels;
        pass.set_bind_group(0, &self.bound.group, &[]);
        k.dispatch(pass, ep::MARK_CANDIDATES, self.pixel_groups);
        k.dispatch(pass, ep::COUNT_ROW_CANDIDATES, self.row_groups);
        k.dispatch(pass, ep::SCAN_ROWS, (1, 1));
        k.dispatch(pass, ep::SCATTER_CANDIDATES, self.row_groups);
        k.dispatch(pass, ep::MEASURE_DOTS, self.dot_groups);
    }
}
