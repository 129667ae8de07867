//! Host side of `shaders/field.wgsl` (twin: `src/cpu/field.rs`): per-marker gradient, curl and
//! divergence.

use super::context::GpuContext;
use super::detect::DetectStage;
use super::kernels::{Bound, Kernels, STORAGE};
use super::layout::{groups, WG_1D};
use super::match_dots::MatchStage;
use super::pipeline::Constants;
use super::shaders::{self, entry::field as ep};
use crate::calibrate::Calibration;
use crate::error::Result;
use crate::params::MarkerOut;

/// The field stage of one tracker.
pub(crate) struct FieldStage {
    kernels: Kernels,
    pub(crate) bound: Bound,
    pub(crate) markers: wgpu::Buffer,
    marker_groups: (u32, u32),
}

impl FieldStage {
    pub(crate) fn new(
        ctx: &GpuContext,
        cal: &Calibration,
        k: &Constants,
        det: &DetectStage,
        mat: &MatchStage,
    ) -> Result<Self> {
        let kernels = Kernels::new(ctx, &shaders::FIELD)?;
        let m = cal.reference.len() as u64;
        let markers = ctx.create_buffer(
            "markers",
            m * std::mem::size_of::<MarkerOut>() as u64,
            STORAGE,
        );
        let bound = kernels.bind(
            ctx,
            &[
                ("params", &k.params),
                ("reference", &k.reference),
                ("neighbors", &k.neighbors),
                ("dots", &det.dots),
                ("assign", &mat.assign),
                ("pred2", &mat.pred2),
                ("markers", &markers),
            ],
        );
        Ok(Self {
            kernels,
            bound,
            markers,
            marker_groups: (groups(m as u32, WG_1D), 1),
        })
    }

    /// One invocation per marker.
    pub(crate) fn encode(&self, pass: &mut wgpu::ComputePass<'_>) {
        pass.set_bind_group(0, &self.bound.group, &[]);
        self.kernels.dispatch(pass, ep::FIELD, self.marker_groups);
    }
}
