//! Host side of `shaders/field.wgsl` (twin: `src/cpu/field.rs`): per-marker gradient, curl and
//! divergence.

use super::context::GpuContext;
use super::detect::DetectStage;
use super::kernels::{Bound, Kernels, STORAGE};
use super::layout::{groups, Constants, WG_1D};
use super::match_dots::MatchStage;
use super::shaders::{self, entry::field as ep};
use crate::calibrate::Calibration;
use crate::error::Result;
use crate::params::MarkerOut;

/// The field stage of one tracker: one output buffer and one bind group per batch slot (a
/// batch's results stay on the device until its one readback).
pub(crate) struct FieldStage {
    kernels: Kernels,
    /// One bind group per batch slot; they differ only in `markers`.
    pub(crate) bound: Vec<Bound>,
    /// One [`MarkerOut`] array per batch slot.
    pub(crate) markers: Vec<wgpu::Buffer>,
    marker_groups: (u32, u32),
}

impl FieldStage {
    pub(crate) fn new(
        ctx: &GpuContext,
        cal: &Calibration,
        k: &Constants,
        det: &DetectStage,
        mat: &MatchStage,
        slots: usize,
    ) -> Result<Self> {
        let kernels = Kernels::new(ctx, &shaders::FIELD)?;
        let m = cal.reference.len() as u64;
        let markers: Vec<wgpu::Buffer> = (0..slots)
            .map(|_| {
                ctx.create_buffer(
                    "markers",
                    m * std::mem::size_of::<MarkerOut>() as u64,
                    STORAGE,
                )
            })
            .collect();
        let bound = markers
            .iter()
            .map(|markers| {
                kernels.bind(
                    ctx,
                    &[
                        ("params", &k.params),
                        ("reference", &k.reference),
                        ("neighbors", &k.neighbors),
                        ("dots", &det.dots),
                        ("assign", &mat.assign),
                        ("pred2", &mat.pred2),
                        ("markers", markers),
                    ],
                )
            })
            .collect();
        Ok(Self {
            kernels,
            bound,
            markers,
            marker_groups: (groups(m as u32, WG_1D), 1),
        })
    }

    /// One invocation per marker, into batch slot `slot`'s outputs.
    pub(crate) fn encode(&self, pass: &mut wgpu::ComputePass<'_>, slot: usize) {
        pass.set_bind_group(0, &self.bound[slot].group, &[]);
        self.kernels.dispatch(pass, ep::FIELD, self.marker_groups);
    }
}
