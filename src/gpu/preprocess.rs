//! Host side of `shaders/preprocess.wgsl` (twin: `src/cpu/preprocess.rs`): RGB words to
//! smoothed darkness.

use bytemuck::cast_slice;

use super::context::GpuContext;
use super::kernels::{Bound, Kernels, STORAGE};
use super::layout::{groups, Constants, WG_2D};
use super::shaders;
use crate::calibrate::Calibration;
use crate::error::Result;

use wgpu::BufferUsages as U;

/// The preprocess stage of one tracker: one RGB upload buffer and one bind group per batch
/// slot (see [`super::GpuPipeline::batch_capacity`]); the working images are shared by the
/// slots, because the frames of a batch run one after the other in queue order.
pub(crate) struct PreprocessStage {
    kernels: Kernels,
    /// One bind group per batch slot; they differ only in `rgb_words`.
    pub(crate) bound: Vec<Bound>,
    rgb_words: Vec<wgpu::Buffer>,
    pub(crate) darkness: wgpu::Buffer,
    pub(crate) smoothed: wgpu::Buffer,
    groups: (u32, u32),
    /// Bytes of the frame that fill whole u32 words; the rest goes up as one padded word.
    whole_bytes: usize,
}

impl PreprocessStage {
    pub(crate) fn new(
        ctx: &GpuContext,
        cal: &Calibration,
        k: &Constants,
        slots: usize,
    ) -> Result<Self> {
        let kernels = Kernels::new(ctx, &shaders::PREPROCESS)?;
        let p = &cal.params;
        let n = p.width as u64 * p.height as u64 * 4;
        let frame_bytes = p.input_width as u64 * p.input_height as u64 * 3;
        // The twin's scales, computed in f32 exactly as background_cols_darkness does.
        let nb = (2 * p.background_radius + 1) as f32;
        let f2 = (p.downscale * p.downscale) as f32;
        let scales = [1.0 / (3.0 * f2 * nb * nb), 1.0 / (3.0 * f2), 0.0, 0.0f32];
        let scales = ctx.create_buffer_with("scales", cast_slice(&scales), U::UNIFORM);
        let weights = ctx.create_buffer_with("weights", cast_slice(&cal.weights), U::STORAGE);
        let rgb_words: Vec<wgpu::Buffer> = (0..slots)
            .map(|_| ctx.create_buffer("rgb_words", frame_bytes.next_multiple_of(4), STORAGE))
            .collect();
        let intensity_sum = ctx.create_buffer("intensity_sum", n, STORAGE);
        let row_sum = ctx.create_buffer("row_sum", n, STORAGE);
        let darkness = ctx.create_buffer("darkness", n, STORAGE);
        let row_smooth = ctx.create_buffer("row_smooth", n, STORAGE);
        let smoothed = ctx.create_buffer("smoothed", n, STORAGE);
        let bound = rgb_words
            .iter()
            .map(|rgb| {
                kernels.bind(
                    ctx,
                    &[
                        ("params", &k.params),
                        ("scales", &scales),
                        ("rgb_words", rgb),
                        ("weights", &weights),
                        ("intensity_sum", &intensity_sum),
                        ("row_sum", &row_sum),
                        ("darkness", &darkness),
                        ("row_smooth", &row_smooth),
                        ("smoothed", &smoothed),
                    ],
                )
            })
            .collect();
        Ok(Self {
            kernels,
            bound,
            rgb_words,
            darkness,
            smoothed,
            groups: (groups(p.width, WG_2D), groups(p.height, WG_2D)),
            whole_bytes: (frame_bytes as usize) / 4 * 4,
        })
    }

    /// Batch slots (one RGB upload buffer each).
    pub(crate) fn slots(&self) -> usize {
        self.rgb_words.len()
    }

    /// Batch slot `slot`'s RGB upload buffer.
    pub(crate) fn rgb(&self, slot: usize) -> &wgpu::Buffer {
        &self.rgb_words[slot]
    }

    /// Uploads the frame as little-endian u32 words into batch slot `slot`'s buffer (made
    /// once).
    pub(crate) fn upload(&self, ctx: &GpuContext, slot: usize, rgb: &[u8]) {
        let whole = self.whole_bytes;
        let buffer = &self.rgb_words[slot];
        if whole > 0 {
            ctx.queue.write_buffer(buffer, 0, &rgb[..whole]);
        }
        if whole < rgb.len() {
            let mut tail = [0u8; 4];
            tail[..rgb.len() - whole].copy_from_slice(&rgb[whole..]);
            ctx.queue.write_buffer(buffer, whole as u64, &tail);
        }
    }

    /// Every entry point on batch slot `slot`'s frame, one invocation per working pixel, in the
    /// registry's order.
    pub(crate) fn encode(&self, pass: &mut wgpu::ComputePass<'_>, slot: usize) {
        pass.set_bind_group(0, &self.bound[slot].group, &[]);
        for ep in shaders::PREPROCESS.entry_points {
            self.kernels.dispatch(pass, ep, self.groups);
        }
    }
}
