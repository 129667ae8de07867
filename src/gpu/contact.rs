//! Host side of `shaders/contact.wgsl` (twin: `src/cpu/contact.rs`): the contact mask and its
//! moments.

use bytemuck::{bytes_of, cast_slice};

use super::context::GpuContext;
use super::kernels::{Bound, Kernels, STORAGE};
use super::layout::{groups, Constants, WG_2D};
use super::preprocess::PreprocessStage;
use super::shaders::{self, entry::contact as ep};
use crate::calibrate::Calibration;
use crate::error::Result;
use crate::params::ContactSums;

use wgpu::BufferUsages as U;

/// The contact stage of one tracker: the cell buffers (shared by the batch slots, whose frames
/// run one after the other) and one packed mask, one [`ContactSums`] and one bind group per
/// batch slot.
pub(crate) struct ContactStage {
    kernels: Kernels,
    /// One bind group per batch slot; they differ in `rgb_words`, `mask` and `sums`.
    pub(crate) bound: Vec<Bound>,
    /// One packed mask per batch slot.
    pub(crate) mask: Vec<wgpu::Buffer>,
    /// One [`ContactSums`] per batch slot.
    pub(crate) sums: Vec<wgpu::Buffer>,
    cell_groups: (u32, u32),
}

impl ContactStage {
    pub(crate) fn new(
        ctx: &GpuContext,
        cal: &Calibration,
        k: &Constants,
        pre: &PreprocessStage,
    ) -> Result<Self> {
        let kernels = Kernels::new(ctx, &shaders::CONTACT)?;
        let c = &cal.contact;
        let cp = &c.params;
        let contact = ctx.create_buffer_with("contact", bytes_of(cp), U::UNIFORM);
        // The reference as little-endian u32 words, the last one zero-padded (as the frames).
        let mut words = vec![0u8; c.reference_rgb.len().next_multiple_of(4)];
        words[..c.reference_rgb.len()].copy_from_slice(&c.reference_rgb);
        let reference_words = ctx.create_buffer_with("reference_words", &words, U::STORAGE);
        let reference_dots =
            ctx.create_buffer_with("reference_dots", cast_slice(&c.reference_dots), U::STORAGE);
        let cells = (cp.cells_x * cp.cells_y) as u64 * 4;
        let cell_state = ctx.create_buffer("cell_state", cells, STORAGE);
        let cell_shading = ctx.create_buffer("cell_shading", cells, STORAGE);
        let cell_in = ctx.create_buffer("cell_in", cells, STORAGE);
        let slots = pre.slots();
        let mask: Vec<wgpu::Buffer> = (0..slots)
            .map(|_| ctx.create_buffer("contact_mask", cp.mask_words as u64 * 4, STORAGE))
            .collect();
        let sums: Vec<wgpu::Buffer> = (0..slots)
            .map(|_| {
                ctx.create_buffer(
                    "contact_sums",
                    std::mem::size_of::<ContactSums>() as u64,
                    STORAGE,
                )
            })
            .collect();
        let bound = (0..slots)
            .map(|s| {
                kernels.bind(
                    ctx,
                    &[
                        ("params", &k.params),
                        ("contact", &contact),
                        ("rgb_words", pre.rgb(s)),
                        ("reference_words", &reference_words),
                        ("reference_dots", &reference_dots),
                        ("smoothed", &pre.smoothed),
                        ("cell_state", &cell_state),
                        ("cell_shading", &cell_shading),
                        ("cell_in", &cell_in),
                        ("mask", &mask[s]),
                        ("sums", &sums[s]),
                    ],
                )
            })
            .collect();
        Ok(Self {
            kernels,
            bound,
            mask,
            sums,
            cell_groups: (groups(cp.cells_x, WG_2D), groups(cp.cells_y, WG_2D)),
        })
    }

    /// Every entry point on batch slot `slot`'s frame: per cell, per cell, one workgroup.
    pub(crate) fn encode(&self, pass: &mut wgpu::ComputePass<'_>, slot: usize) {
        pass.set_bind_group(0, &self.bound[slot].group, &[]);
        self.kernels
            .dispatch(pass, ep::MEASURE_CELLS, self.cell_groups);
        self.kernels
            .dispatch(pass, ep::VOTE_CELLS, self.cell_groups);
        self.kernels.dispatch(pass, ep::REDUCE_CONTACT, (1, 1));
    }
}
