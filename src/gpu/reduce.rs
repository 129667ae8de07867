//! Host side of `shaders/reduce.wgsl` (twin: `src/cpu/reduce.rs`): the frame's counts and
//! means.

use super::context::GpuContext;
use super::detect::DetectStage;
use super::field::FieldStage;
use super::kernels::{Bound, Kernels, STORAGE};
use super::layout::Constants;
use super::shaders::{self, entry::reduce as ep};
use crate::error::Result;
use crate::params::FrameSums;

/// The reduce stage of one tracker: one [`FrameSums`] buffer and one bind group per batch
/// slot.
pub(crate) struct ReduceStage {
    kernels: Kernels,
    /// One bind group per batch slot; they differ in `markers` and `sums`.
    pub(crate) bound: Vec<Bound>,
    /// One [`FrameSums`] per batch slot.
    pub(crate) sums: Vec<wgpu::Buffer>,
}

impl ReduceStage {
    pub(crate) fn new(
        ctx: &GpuContext,
        k: &Constants,
        det: &DetectStage,
        fld: &FieldStage,
    ) -> Result<Self> {
        let kernels = Kernels::new(ctx, &shaders::REDUCE)?;
        let sums: Vec<wgpu::Buffer> = fld
            .markers
            .iter()
            .map(|_| {
                ctx.create_buffer(
                    "frame_sums",
                    std::mem::size_of::<FrameSums>() as u64,
                    STORAGE,
                )
            })
            .collect();
        let bound = fld
            .markers
            .iter()
            .zip(&sums)
            .map(|(markers, sums)| {
                kernels.bind(
                    ctx,
                    &[
                        ("params", &k.params),
                        ("reference", &k.reference),
                        ("markers", markers),
                        ("counts", &det.counts),
                        ("dots", &det.dots),
                        ("sums", sums),
                    ],
                )
            })
            .collect();
        Ok(Self {
            kernels,
            bound,
            sums,
        })
    }

    /// One workgroup, on batch slot `slot`'s markers.
    pub(crate) fn encode(&self, pass: &mut wgpu::ComputePass<'_>, slot: usize) {
        pass.set_bind_group(0, &self.bound[slot].group, &[]);
        self.kernels.dispatch(pass, ep::REDUCE, (1, 1));
    }
}
