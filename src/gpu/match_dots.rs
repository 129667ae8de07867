//! Host side of `shaders/match_dots.wgsl` (twin: `src/cpu/match_dots.rs`): markers to dots, the
//! same mutual pass before and after the affine fit.

use super::context::GpuContext;
use super::detect::DetectStage;
use super::kernels::{Bound, Kernels, STORAGE};
use super::layout::{groups, Constants, WG_1D};
use super::shaders::{self, entry::match_dots as ep};
use crate::calibrate::Calibration;
use crate::cpu::match_dots::MATCH_ROUNDS;
use crate::error::Result;
use crate::params::Affine;

/// The match stage of one tracker: one prediction buffer and one bind group per batch slot,
/// the rest shared by the slots.
pub(crate) struct MatchStage {
    kernels: Kernels,
    /// One bind group per batch slot; they differ only in `pred`.
    pub(crate) bound: Vec<Bound>,
    /// One prediction buffer per batch slot.
    pub(crate) pred: Vec<wgpu::Buffer>,
    pub(crate) pred2: wgpu::Buffer,
    pub(crate) assign: wgpu::Buffer,
    marker_groups: (u32, u32),
}

impl MatchStage {
    pub(crate) fn new(
        ctx: &GpuContext,
        cal: &Calibration,
        k: &Constants,
        det: &DetectStage,
        slots: usize,
    ) -> Result<Self> {
        let kernels = Kernels::new(ctx, &shaders::MATCH_DOTS)?;
        let m = cal.reference.len() as u64;
        let cap = cal.params.dot_capacity as u64;
        let pred: Vec<wgpu::Buffer> = (0..slots)
            .map(|_| ctx.create_buffer("pred", m * 8, STORAGE))
            .collect();
        let pred2 = ctx.create_buffer("pred2", m * 8, STORAGE);
        let marker_best = ctx.create_buffer("marker_best", m * 4, STORAGE);
        let dot_best = ctx.create_buffer("dot_best", cap * 4, STORAGE);
        let assign = ctx.create_buffer("assign", m * 4, STORAGE);
        let dot_claimed = ctx.create_buffer("dot_claimed", cap * 4, STORAGE);
        let affine = ctx.create_buffer("affine", std::mem::size_of::<Affine>() as u64, STORAGE);
        let bound = pred
            .iter()
            .map(|pred| {
                kernels.bind(
                    ctx,
                    &[
                        ("params", &k.params),
                        ("counts", &det.counts),
                        ("dots", &det.dots),
                        ("pred", pred),
                        ("pred2", &pred2),
                        ("marker_best", &marker_best),
                        ("dot_best", &dot_best),
                        ("assign", &assign),
                        ("dot_claimed", &dot_claimed),
                        ("affine", &affine),
                        ("neighbors", &k.neighbors),
                    ],
                )
            })
            .collect();
        Ok(Self {
            kernels,
            bound,
            pred,
            pred2,
            assign,
            marker_groups: (groups(m as u32, WG_1D), 1),
        })
    }

    /// Reset, pass 1, then `MATCH_ROUNDS` rounds of the neighbour check, the affine fit and
    /// prediction, the release of pairs off the model, pass 2 and pass 3, on batch slot
    /// `slot`'s predictions. Per-dot passes cover the dot list's capacity (see `DetectStage::dot_groups`).
    pub(crate) fn encode(&self, pass: &mut wgpu::ComputePass<'_>, det: &DetectStage, slot: usize) {
        let k = &self.kernels;
        let markers = self.marker_groups;
        let dots = det.dot_groups;
        // The mutual pass of all three passes: it reads pred2 (pred in passes 1 and 3, the
        // affine prediction in pass 2).
        let mutual_pass = |pass: &mut wgpu::ComputePass<'_>| {
            k.dispatch(pass, ep::NEAREST_DOT_PER_MARKER, markers);
            k.dispatch(pass, ep::NEAREST_MARKER_PER_DOT, dots);
            k.dispatch(pass, ep::RESOLVE_MUTUAL, markers);
        };
        pass.set_bind_group(0, &self.bound[slot].group, &[]);
        k.dispatch(pass, ep::RESET_MARKERS, markers);
        k.dispatch(pass, ep::RESET_DOTS, dots);
        mutual_pass(pass);
        for _ in 0..MATCH_ROUNDS {
            k.dispatch(pass, ep::NEIGHBOUR_SUPPORT, markers);
            k.dispatch(pass, ep::RELEASE_UNSUPPORTED, markers);
            k.dispatch(pass, ep::FIT_AFFINE, (1, 1));
            k.dispatch(pass, ep::PREDICT_AFFINE, markers);
            k.dispatch(pass, ep::RELEASE_OFF_MODEL, markers);
            mutual_pass(pass);
            k.dispatch(pass, ep::RESTORE_PREDICTIONS, markers);
            mutual_pass(pass);
            k.dispatch(pass, ep::PREDICT_AFFINE, markers);
        }
    }
}
