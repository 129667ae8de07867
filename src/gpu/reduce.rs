//! Host side of `shaders/reduce.wgsl` (twin: `src/cpu/reduce.rs`): the frame's counts and
//! means.

use super::context::GpuContext;
use super::detect::DetectStage;
use super::field::FieldStage;
use super::kernels::{Bound, Kernels, STORAGE};
use super::pipeline::Constants;
use super::shaders::{self, entry::reduce as ep};
use crate::error::Result;
use crate::params::FrameSums;

/// The reduce stage of one tracker.
pub(crate) struct ReduceStage {
    kernels: Kernels,
    pub(crate) bound: Bound,
    pub(crate) sums: wgpu::Buffer,
}

impl ReduceStage {
    pub(crate) fn new(
        ctx: &GpuContext,
        k: &Constants,
        det: &DetectStage,
        fld: &FieldStage,
    ) -> Result<Self> {
        let kernels = Kernels::new(ctx, &shaders::REDUCE)?;
        let sums = ctx.create_buffer(
            "frame_sums",
            std::mem::size_of::<FrameSums>() as u64,
            STORAGE,
        );
        let bound = kernels.bind(
            ctx,
            &[
                ("params", &k.params),
                ("reference", &k.reference),
                ("markers", &fld.markers),
                ("counts", &det.counts),
                ("dots", &det.dots),
                ("sums", &sums),
            ],
        );
        Ok(Self {
            kernels,
            bound,
            sums,
        })
    }

    /// One workgroup.
    pub(crate) fn encode(&self, pass: &mut wgpu::ComputePass<'_>) {
        pass.set_bind_group(0, &self.bound.group, &[]);
        self.kernels.dispatch(pass, ep::REDUCE, (1, 1));
    }
}
