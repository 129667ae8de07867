//! Host side of `shaders/depth_lookup.wgsl` (twin: `src/cpu/depth_lookup.rs`) and of the GPU
//! depth path as a whole: the colour change to gradient lookup, the marker fill and the
//! Poisson solve (`shaders/poisson.wgsl`, [`GpuPoisson`]) of one calibration. Buffers, tables
//! and bind groups are made once; a frame is one upload (its RGB8 bytes), one submission (the
//! lookup, the fill, the five solve dispatches) and one readback (height, change, gradients and
//! the foreign-pixel count).

use std::sync::Arc;

use bytemuck::{Pod, Zeroable};

use super::context::{GpuContext, Readback};
use super::kernels::{Bound, Kernels, STORAGE};
use super::poisson::GpuPoisson;
use super::shaders::{self, entry::depth_lookup as ep};
use crate::cpu::depth_lookup::{KeyToTable, PixelKeys, FOREIGN_CHANGE};
use crate::depth::lut::CornerTable;
use crate::error::Result;

/// The shader's uniform. Keep in sync with `struct DepthLookupParams` in
/// `shaders/depth_lookup.wgsl`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub(crate) struct DepthLookupParams {
    /// `1 / step` per channel (the fourth is unused).
    pub(crate) inv_step: [f32; 4],
    /// Table coordinate of key 0 per channel (the fourth is unused).
    pub(crate) t_of_zero: [f32; 4],
    pub(crate) width: u32,
    pub(crate) height: u32,
    /// Corner cells per channel.
    pub(crate) span: u32,
    /// Half-width of the marker fill's window, px.
    pub(crate) fill_radius: u32,
    /// Largest table coordinate.
    pub(crate) top: f32,
    /// Largest corner cell index.
    pub(crate) last: f32,
    pub(crate) foreign_change: f32,
    pub(crate) _pad: u32,
}
const _: () = assert!(std::mem::size_of::<DepthLookupParams>() == 64);

/// Workgroup side of the shader's 2-D dispatches (`WG_2D` of `shaders/common.wgsl`).
const WG: u32 = 16;

/// What the calibration gives the GPU lookup, made once per estimator.
pub(crate) struct DepthLookupTables<'a> {
    pub(crate) pixels: &'a PixelKeys,
    pub(crate) corners: &'a CornerTable,
    pub(crate) key_to_table: KeyToTable,
    /// Marker fill window half-width, px; `None`: the calibration has no markers to fill.
    pub(crate) fill_radius: Option<u32>,
}

/// The planes of one frame, read back.
pub(crate) struct DepthPlanes<'a> {
    /// Height, px (zero mean).
    pub(crate) height_px: &'a mut [f32],
    /// Colour change per pixel, markers filled.
    pub(crate) change: &'a mut [f32],
    /// Gradient x, markers filled.
    pub(crate) gx: &'a mut [f32],
    /// Gradient y, markers filled.
    pub(crate) gy: &'a mut [f32],
}

/// The whole GPU depth path of one calibration.
pub(crate) struct GpuDepth {
    ctx: Arc<GpuContext>,
    kernels: Kernels,
    bound: Bound,
    poisson: GpuPoisson,
    frame_words: wgpu::Buffer,
    change: wgpu::Buffer,
    counts: wgpu::Buffer,
    readback: Readback,
    /// The frame's bytes padded to whole words (the upload).
    upload: Vec<u8>,
    fill: bool,
    w: u32,
    h: u32,
}

impl GpuDepth {
    pub(crate) fn new(
        ctx: Arc<GpuContext>,
        w: u32,
        h: u32,
        tables: DepthLookupTables<'_>,
    ) -> Result<Self> {
        let n = (w * h) as u64;
        let poisson = GpuPoisson::new(&ctx, w, h)?;
        let kernels = Kernels::new(&ctx, &shaders::DEPTH_LOOKUP)?;
        let map = tables.key_to_table;
        let params = DepthLookupParams {
            inv_step: [map.inv_step[0], map.inv_step[1], map.inv_step[2], 0.0],
            t_of_zero: [map.t_of_zero[0], map.t_of_zero[1], map.t_of_zero[2], 0.0],
            width: w,
            height: h,
            span: tables.corners.span as u32,
            fill_radius: tables.fill_radius.unwrap_or(0),
            top: tables.corners.top,
            last: tables.corners.last,
            foreign_change: FOREIGN_CHANGE,
            _pad: 0,
        };
        let params = ctx.create_buffer_with(
            "depth_lookup_params",
            bytemuck::bytes_of(&params),
            wgpu::BufferUsages::UNIFORM,
        );
        let planes = ctx.create_buffer_with(
            "depth_lookup_pixel_planes",
            bytemuck::cast_slice(&tables.pixels.gpu_planes()),
            STORAGE,
        );
        // Each cell's near corners, then its far ones: the shader's four vec4 per cell.
        let corner_floats: Vec<f32> = tables
            .corners
            .cells
            .iter()
            .flat_map(|c| c.near.iter().chain(&c.far).copied())
            .collect();
        let corners = ctx.create_buffer_with(
            "depth_lookup_corners",
            bytemuck::cast_slice(&corner_floats),
            STORAGE,
        );
        let words = (3 * n).div_ceil(4);
        let frame_words = ctx.create_buffer("depth_lookup_frame", 4 * words, STORAGE);
        let change = ctx.create_buffer("depth_lookup_change", 4 * n, STORAGE);
        let dark = ctx.create_buffer("depth_lookup_dark", 4 * n, STORAGE);
        let known = ctx.create_buffer("depth_lookup_known", 4 * n, STORAGE);
        let counts = ctx.create_buffer("depth_lookup_counts", 4, STORAGE);
        let bound = kernels.bind(
            &ctx,
            &[
                ("dl", &params),
                ("frame_words", &frame_words),
                ("pixel_planes", &planes),
                ("corners", &corners),
                ("grad", poisson.grad()),
                ("change", &change),
                ("dark", &dark),
                ("known", &known),
                ("counts", &counts),
            ],
        );
        let readback = Readback::new(&ctx, "depth_readback", &[4 * n, 4 * n, 8 * n, 4]);
        Ok(Self {
            ctx,
            kernels,
            bound,
            poisson,
            frame_words,
            change,
            counts,
            readback,
            upload: vec![0; 4 * words as usize],
            fill: tables.fill_radius.is_some(),
            w,
            h,
        })
    }

    /// The context's resource counts.
    pub(crate) fn counters(&self) -> super::GpuCounters {
        self.ctx.counters()
    }

    /// The adapter's name.
    pub(crate) fn adapter_name(&self) -> &str {
        self.ctx.adapter_name()
    }

    /// The planes of the RGB8 `frame` (`3 w h` bytes) into `out`; returns how many pixels
    /// change by more than [`FOREIGN_CHANGE`].
    pub(crate) fn process(&mut self, frame: &[u8], out: DepthPlanes<'_>) -> Result<usize> {
        self.upload[..frame.len()].copy_from_slice(frame);
        let ctx = &self.ctx;
        let submission = ctx.scoped("the depth lookup and solve", || {
            ctx.queue.write_buffer(&self.frame_words, 0, &self.upload);
            let mut encoder = ctx
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("depth"),
                });
            encoder.clear_buffer(&self.counts, 0, None);
            {
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("depth_lookup"),
                    timestamp_writes: None,
                });
                pass.set_bind_group(0, &self.bound.group, &[]);
                let groups = (self.w.div_ceil(WG), self.h.div_ceil(WG));
                self.kernels.dispatch(&mut pass, ep::KEY_GRADIENTS, groups);
                if self.fill {
                    self.kernels.dispatch(&mut pass, ep::DILATE_MARKERS, groups);
                    self.kernels.dispatch(&mut pass, ep::FILL_MARKERS, groups);
                }
                self.poisson.encode(&mut pass);
            }
            self.readback
                .copy_into(&mut encoder, 0, self.poisson.height());
            self.readback.copy_into(&mut encoder, 1, &self.change);
            self.readback
                .copy_into(&mut encoder, 2, self.poisson.grad());
            self.readback.copy_into(&mut encoder, 3, &self.counts);
            ctx.queue.submit([encoder.finish()])
        })?;
        self.readback.read(ctx, submission, |seg| {
            for (o, v) in out.height_px.iter_mut().zip(le_f32s(seg.get(0))) {
                *o = v;
            }
            for (o, v) in out.change.iter_mut().zip(le_f32s(seg.get(1))) {
                *o = v;
            }
            for ((x, y), b) in out
                .gx
                .iter_mut()
                .zip(out.gy.iter_mut())
                .zip(seg.get(2).chunks_exact(8))
            {
                *x = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
                *y = f32::from_le_bytes([b[4], b[5], b[6], b[7]]);
            }
            let c = seg.get(3);
            u32::from_le_bytes([c[0], c[1], c[2], c[3]]) as usize
        })
    }
}

/// The little-endian f32 values of `bytes`.
fn le_f32s(bytes: &[u8]) -> impl Iterator<Item = f32> + '_ {
    bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}
