//! [`GpuPipeline`]: one struct per stage (pipelines, layouts, buffers, bind groups made once per
//! tracker) and the per-frame encoding: two uploads, two compute passes with a 12-byte copy between
//! them, one submission, one readback.
//!
//! ```text
//!  host: rgb (u32 words) ──write_buffer──► rgb_words     pred ──write_buffer──► pred
//!  preprocess: rgb_words ► intensity_sum ► row_sum ► darkness ► row_smooth ► smoothed
//!  detect:     smoothed ► flags ► row_count ► row_offset ► candidates, counts
//!  ── end of compute pass 1; copy counts[0..3] ► dot_dispatch (indirect args) ──
//!  detect:     candidates ► dots   (indirect: one invocation per kept candidate)
//!  match_dots: pred, dots ► marker_best / dot_best ► assign, dot_claimed ► affine ► pred2 ► pass 2
//!  field:      reference, neighbors, dots, assign, pred2 ► markers (MarkerOut)
//!  reduce:     markers, counts, dots ► sums (FrameSums)
//!  readback:   sums (48 B) + markers (48 B each), one mapped buffer
//! ```

use std::sync::Arc;

use bytemuck::{bytes_of, cast_slice};

use super::context::{GpuContext, Readback};
use super::layout::{groups, DetectCounts, WG_1D, WG_2D};
use super::shaders::{self, ShaderStage};
use crate::calibrate::Calibration;
use crate::error::{Result, TacflowError};
use crate::params::{Dot, FrameSums, MarkerOut};
use crate::timing::StageTimings;

use wgpu::BufferUsages as U;

/// How a binding of a stage's bind group is declared in its shader.
#[derive(Clone, Copy, Debug)]
enum Slot {
    Uniform,
    Read,
    ReadWrite,
}

/// The layouts and one compute pipeline per entry point of one shader stage.
struct Kernels {
    layout: wgpu::BindGroupLayout,
    _pipeline_layout: wgpu::PipelineLayout,
    pipelines: Vec<(&'static str, wgpu::ComputePipeline)>,
}

impl Kernels {
    fn new(ctx: &GpuContext, stage: &ShaderStage, slots: &[Slot]) -> Result<Self> {
        ctx.scoped(&format!("building the {} shaders", stage.name), || {
            let entries: Vec<wgpu::BindGroupLayoutEntry> = slots
                .iter()
                .enumerate()
                .map(|(i, s)| wgpu::BindGroupLayoutEntry {
                    binding: i as u32,
                    visibility: wgpu::ShaderStages::COMPUTE,
                    ty: match s {
                        Slot::Uniform => wgpu::BindingType::Buffer {
                            ty: wgpu::BufferBindingType::Uniform,
                            has_dynamic_offset: false,
                            min_binding_size: None,
                        },
                        Slot::Read | Slot::ReadWrite => wgpu::BindingType::Buffer {
                            ty: wgpu::BufferBindingType::Storage {
                                read_only: matches!(s, Slot::Read),
                            },
                            has_dynamic_offset: false,
                            min_binding_size: None,
                        },
                    },
                    count: None,
                })
                .collect();
            let layout = ctx.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some(stage.name),
                entries: &entries,
            });
            let pipeline_layout = ctx.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(stage.name),
                bind_group_layouts: &[Some(&layout)],
                immediate_size: 0,
            });
            let module = ctx.create_shader_module(stage.name, &stage.compose());
            let pipelines = stage
                .entry_points
                .iter()
                .map(|&ep| {
                    let p = ctx.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                        label: Some(ep),
                        layout: Some(&pipeline_layout),
                        module: &module,
                        entry_point: Some(ep),
                        compilation_options: Default::default(),
                        cache: None,
                    });
                    (ep, p)
                })
                .collect();
            Self {
                layout,
                _pipeline_layout: pipeline_layout,
                pipelines,
            }
        })
    }

    fn get(&self, name: &str) -> &wgpu::ComputePipeline {
        // Entry point names are the registry's constants; a miss is a programming error caught
        // by every GPU test.
        &self
            .pipelines
            .iter()
            .find(|(n, _)| *n == name)
            .unwrap_or_else(|| panic!("no entry point {name}"))
            .1
    }

    fn bind_group(
        &self,
        ctx: &GpuContext,
        label: &str,
        buffers: &[&wgpu::Buffer],
    ) -> wgpu::BindGroup {
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        ctx.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(label),
            layout: &self.layout,
            entries: &entries,
        })
    }
}

const STORAGE: U = U::STORAGE.union(U::COPY_DST).union(U::COPY_SRC);

/// Per-tracker constants on the GPU: the stage parameters, the reference markers and their
/// neighbour table.
struct Constants {
    params: wgpu::Buffer,
    reference: wgpu::Buffer,
    neighbors: wgpu::Buffer,
}

/// `shaders/preprocess.wgsl`: RGB words to smoothed darkness.
struct PreprocessStage {
    kernels: Kernels,
    rgb_words: wgpu::Buffer,
    darkness: wgpu::Buffer,
    smoothed: wgpu::Buffer,
    // Intermediate images, held for the bind group.
    _buffers: Vec<wgpu::Buffer>,
    bind_group: wgpu::BindGroup,
    groups: (u32, u32),
    /// Bytes of the frame that fill whole u32 words; the rest goes up as one padded word.
    whole_bytes: usize,
}

impl PreprocessStage {
    fn new(ctx: &GpuContext, cal: &Calibration, k: &Constants) -> Result<Self> {
        use Slot::*;
        let kernels = Kernels::new(
            ctx,
            &shaders::PREPROCESS,
            &[
                Uniform, Uniform, Read, Read, ReadWrite, ReadWrite, ReadWrite, ReadWrite, ReadWrite,
            ],
        )?;
        let p = &cal.params;
        let n = p.width as u64 * p.height as u64 * 4;
        let frame_bytes = p.input_width as u64 * p.input_height as u64 * 3;
        // The twin's scales, computed in f32 exactly as background_cols_darkness does.
        let nb = (2 * p.background_radius + 1) as f32;
        let f2 = (p.downscale * p.downscale) as f32;
        let scales = [1.0 / (3.0 * f2 * nb * nb), 1.0 / (3.0 * f2), 0.0, 0.0f32];
        let scales = ctx.create_buffer_with("scales", cast_slice(&scales), U::UNIFORM);
        let weights = ctx.create_buffer_with("weights", cast_slice(&cal.weights), U::STORAGE);
        let rgb_words = ctx.create_buffer("rgb_words", frame_bytes.next_multiple_of(4), STORAGE);
        let intensity_sum = ctx.create_buffer("intensity_sum", n, STORAGE);
        let row_sum = ctx.create_buffer("row_sum", n, STORAGE);
        let darkness = ctx.create_buffer("darkness", n, STORAGE);
        let row_smooth = ctx.create_buffer("row_smooth", n, STORAGE);
        let smoothed = ctx.create_buffer("smoothed", n, STORAGE);
        let bind_group = kernels.bind_group(
            ctx,
            "preprocess",
            &[
                &k.params,
                &scales,
                &rgb_words,
                &weights,
                &intensity_sum,
                &row_sum,
                &darkness,
                &row_smooth,
                &smoothed,
            ],
        );
        Ok(Self {
            kernels,
            rgb_words,
            darkness,
            smoothed,
            _buffers: vec![scales, weights, intensity_sum, row_sum, row_smooth],
            bind_group,
            groups: (groups(p.width, WG_2D), groups(p.height, WG_2D)),
            whole_bytes: (frame_bytes as usize) / 4 * 4,
        })
    }

    /// Uploads the frame as little-endian u32 words into the buffer made once.
    fn upload(&self, ctx: &GpuContext, rgb: &[u8]) {
        let whole = self.whole_bytes;
        if whole > 0 {
            ctx.queue.write_buffer(&self.rgb_words, 0, &rgb[..whole]);
        }
        if whole < rgb.len() {
            let mut tail = [0u8; 4];
            tail[..rgb.len() - whole].copy_from_slice(&rgb[whole..]);
            ctx.queue.write_buffer(&self.rgb_words, whole as u64, &tail);
        }
    }

    fn encode(&self, pass: &mut wgpu::ComputePass<'_>) {
        pass.set_bind_group(0, &self.bind_group, &[]);
        for ep in shaders::PREPROCESS.entry_points {
            pass.set_pipeline(self.kernels.get(ep));
            pass.dispatch_workgroups(self.groups.0, self.groups.1, 1);
        }
    }
}

/// `shaders/detect.wgsl`: smoothed darkness to the dot list.
struct DetectStage {
    kernels: Kernels,
    counts: wgpu::Buffer,
    /// A copy of the first three words of `counts`: the indirect dispatch of the per-dot passes.
    /// It is never bound as storage, because a buffer bound writable in the active bind group
    /// cannot also be the indirect argument of the same dispatch.
    dot_dispatch: wgpu::Buffer,
    dots: wgpu::Buffer,
    _buffers: Vec<wgpu::Buffer>,
    bind_group: wgpu::BindGroup,
    pixel_groups: (u32, u32),
    row_groups: u32,
}

impl DetectStage {
    fn new(
        ctx: &GpuContext,
        cal: &Calibration,
        k: &Constants,
        pre: &PreprocessStage,
    ) -> Result<Self> {
        use Slot::*;
        let kernels = Kernels::new(
            ctx,
            &shaders::DETECT,
            &[
                Uniform, Read, Read, ReadWrite, ReadWrite, ReadWrite, ReadWrite, ReadWrite,
                ReadWrite,
            ],
        )?;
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
        let dot_dispatch = ctx.create_buffer("dot_dispatch", 12, U::INDIRECT | U::COPY_DST);
        let dots = ctx.create_buffer("dots", cap * std::mem::size_of::<Dot>() as u64, STORAGE);
        let bind_group = kernels.bind_group(
            ctx,
            "detect",
            &[
                &k.params,
                &pre.smoothed,
                &pre.darkness,
                &flags,
                &row_count,
                &row_offset,
                &candidates,
                &counts,
                &dots,
            ],
        );
        Ok(Self {
            kernels,
            counts,
            dot_dispatch,
            dots,
            _buffers: vec![flags, row_count, row_offset, candidates],
            bind_group,
            pixel_groups: (groups(p.width, WG_2D), groups(p.height, WG_2D)),
            row_groups: groups(p.height, WG_1D),
        })
    }

    /// The candidate passes, up to the scan and scatter; then [`Self::copy_dispatch`] between
    /// compute passes, then [`Self::encode_measure`].
    fn encode_candidates(&self, pass: &mut wgpu::ComputePass<'_>) {
        let k = &self.kernels;
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.set_pipeline(k.get("mark_candidates"));
        pass.dispatch_workgroups(self.pixel_groups.0, self.pixel_groups.1, 1);
        pass.set_pipeline(k.get("count_row_candidates"));
        pass.dispatch_workgroups(self.row_groups, 1, 1);
        pass.set_pipeline(k.get("scan_rows"));
        pass.dispatch_workgroups(1, 1, 1);
        pass.set_pipeline(k.get("scatter_candidates"));
        pass.dispatch_workgroups(self.row_groups, 1, 1);
    }

    fn copy_dispatch(&self, encoder: &mut wgpu::CommandEncoder) {
        encoder.copy_buffer_to_buffer(&self.counts, 0, &self.dot_dispatch, 0, 12);
    }

    fn encode_measure(&self, pass: &mut wgpu::ComputePass<'_>) {
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.set_pipeline(self.kernels.get("measure_dots"));
        pass.dispatch_workgroups_indirect(&self.dot_dispatch, 0);
    }
}

/// `shaders/match_dots.wgsl`: markers to dots, two passes around the affine fit.
struct MatchStage {
    kernels: Kernels,
    pred: wgpu::Buffer,
    pred2: wgpu::Buffer,
    assign: wgpu::Buffer,
    _buffers: Vec<wgpu::Buffer>,
    bind_group: wgpu::BindGroup,
    marker_groups: u32,
}

impl MatchStage {
    fn new(ctx: &GpuContext, cal: &Calibration, k: &Constants, det: &DetectStage) -> Result<Self> {
        use Slot::*;
        let kernels = Kernels::new(
            ctx,
            &shaders::MATCH_DOTS,
            &[
                Uniform, Read, Read, Read, ReadWrite, ReadWrite, ReadWrite, ReadWrite, ReadWrite,
                ReadWrite,
            ],
        )?;
        let m = cal.reference.len() as u64;
        let cap = cal.params.dot_capacity as u64;
        let pred = ctx.create_buffer("pred", m * 8, STORAGE);
        let pred2 = ctx.create_buffer("pred2", m * 8, STORAGE);
        let marker_best = ctx.create_buffer("marker_best", m * 4, STORAGE);
        let dot_best = ctx.create_buffer("dot_best", cap * 4, STORAGE);
        let assign = ctx.create_buffer("assign", m * 4, STORAGE);
        let dot_claimed = ctx.create_buffer("dot_claimed", cap * 4, STORAGE);
        let affine = ctx.create_buffer(
            "affine",
            std::mem::size_of::<crate::params::Affine>() as u64,
            STORAGE,
        );
        let bind_group = kernels.bind_group(
            ctx,
            "match_dots",
            &[
                &k.params,
                &det.counts,
                &det.dots,
                &pred,
                &pred2,
                &marker_best,
                &dot_best,
                &assign,
                &dot_claimed,
                &affine,
            ],
        );
        Ok(Self {
            kernels,
            pred,
            pred2,
            assign,
            _buffers: vec![marker_best, dot_best, dot_claimed, affine],
            bind_group,
            marker_groups: groups(m as u32, WG_1D),
        })
    }

    fn encode(&self, pass: &mut wgpu::ComputePass<'_>, det: &DetectStage) {
        let k = &self.kernels;
        let per_marker = |pass: &mut wgpu::ComputePass<'_>, ep: &str| {
            pass.set_pipeline(k.get(ep));
            pass.dispatch_workgroups(self.marker_groups, 1, 1);
        };
        let per_dot = |pass: &mut wgpu::ComputePass<'_>, ep: &str| {
            pass.set_pipeline(k.get(ep));
            pass.dispatch_workgroups_indirect(&det.dot_dispatch, 0);
        };
        pass.set_bind_group(0, &self.bind_group, &[]);
        per_marker(pass, "reset_markers");
        per_dot(pass, "reset_dots");
        per_marker(pass, "nearest_dot_per_marker");
        per_dot(pass, "nearest_marker_per_dot");
        per_marker(pass, "resolve_mutual");
        pass.set_pipeline(k.get("fit_affine"));
        pass.dispatch_workgroups(1, 1, 1);
        per_marker(pass, "predict_affine");
        per_marker(pass, "nearest_dot_per_marker_affine");
        per_dot(pass, "nearest_marker_per_dot_affine");
        per_marker(pass, "resolve_mutual");
    }
}

/// `shaders/field.wgsl`: per-marker gradient, curl, divergence.
struct FieldStage {
    kernels: Kernels,
    markers: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    marker_groups: u32,
}

impl FieldStage {
    fn new(
        ctx: &GpuContext,
        cal: &Calibration,
        k: &Constants,
        det: &DetectStage,
        mat: &MatchStage,
    ) -> Result<Self> {
        use Slot::*;
        let kernels = Kernels::new(
            ctx,
            &shaders::FIELD,
            &[Uniform, Read, Read, Read, Read, Read, ReadWrite],
        )?;
        let m = cal.reference.len() as u64;
        let markers = ctx.create_buffer(
            "markers",
            m * std::mem::size_of::<MarkerOut>() as u64,
            STORAGE,
        );
        let bind_group = kernels.bind_group(
            ctx,
            "field",
            &[
                &k.params,
                &k.reference,
                &k.neighbors,
                &det.dots,
                &mat.assign,
                &mat.pred2,
                &markers,
            ],
        );
        Ok(Self {
            kernels,
            markers,
            bind_group,
            marker_groups: groups(m as u32, WG_1D),
        })
    }

    fn encode(&self, pass: &mut wgpu::ComputePass<'_>) {
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.set_pipeline(self.kernels.get("field"));
        pass.dispatch_workgroups(self.marker_groups, 1, 1);
    }
}

/// `shaders/reduce.wgsl`: the frame's counts and means.
struct ReduceStage {
    kernels: Kernels,
    sums: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

impl ReduceStage {
    fn new(ctx: &GpuContext, k: &Constants, det: &DetectStage, fld: &FieldStage) -> Result<Self> {
        use Slot::*;
        let kernels = Kernels::new(
            ctx,
            &shaders::REDUCE,
            &[Uniform, Read, Read, Read, Read, ReadWrite],
        )?;
        let sums = ctx.create_buffer(
            "frame_sums",
            std::mem::size_of::<FrameSums>() as u64,
            STORAGE,
        );
        let bind_group = kernels.bind_group(
            ctx,
            "reduce",
            &[
                &k.params,
                &k.reference,
                &fld.markers,
                &det.counts,
                &det.dots,
                &sums,
            ],
        );
        Ok(Self {
            kernels,
            sums,
            bind_group,
        })
    }

    fn encode(&self, pass: &mut wgpu::ComputePass<'_>) {
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.set_pipeline(self.kernels.get("reduce"));
        pass.dispatch_workgroups(1, 1, 1);
    }
}

/// The GPU backend of one tracker. Everything is made in [`GpuPipeline::new`]; a frame creates no
/// GPU resource (see [`GpuContext::counters`]).
pub struct GpuPipeline {
    ctx: Arc<GpuContext>,
    _constants: Constants,
    pre: PreprocessStage,
    det: DetectStage,
    mat: MatchStage,
    fld: FieldStage,
    red: ReduceStage,
    /// One readback buffer per frame in flight (see [`GpuPipeline::submit_frame`]).
    readbacks: Vec<Readback>,
    markers: usize,
}

/// The GPU stages in pipeline order, for [`GpuPipeline::run_stage_prefix`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum GpuStage {
    /// Background subtraction and smoothing.
    Preprocess,
    /// Dot candidates and centroids.
    Detect,
    /// Marker-to-dot matching.
    Match,
    /// Field and reduce, the last stages.
    Reduce,
}

/// Frames a pipeline can have in flight at once: one readback buffer each.
pub const FRAMES_IN_FLIGHT: usize = 3;

/// A frame submitted with [`GpuPipeline::submit_frame`], to be read with
/// [`GpuPipeline::read_frame`].
#[derive(Debug)]
pub struct InFlight {
    slot: usize,
    submission: wgpu::SubmissionIndex,
}

impl std::fmt::Debug for GpuPipeline {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuPipeline")
            .field("ctx", &self.ctx)
            .field("markers", &self.markers)
            .finish_non_exhaustive()
    }
}

impl GpuPipeline {
    /// Opens a device (see [`GpuContext::new`]) and builds the pipeline for `cal`.
    pub fn new(cal: &Calibration) -> Result<Self> {
        Self::with_context(Arc::new(GpuContext::new()?), cal)
    }

    /// Builds the pipeline on an existing context.
    pub fn with_context(ctx: Arc<GpuContext>, cal: &Calibration) -> Result<Self> {
        let p = &cal.params;
        if cal.reference.is_empty() || cal.reference.len() != p.marker_count as usize {
            return Err(TacflowError::Config(format!(
                "calibration holds {} markers but its parameters say {}",
                cal.reference.len(),
                p.marker_count
            )));
        }
        let c = &*ctx;
        let constants = ctx.scoped("uploading the calibration", || Constants {
            params: c.create_buffer_with("params", bytes_of(p), U::UNIFORM),
            reference: c.create_buffer_with("reference", cast_slice(&cal.reference), U::STORAGE),
            neighbors: c.create_buffer_with("neighbors", cast_slice(&cal.neighbors), U::STORAGE),
        })?;
        let pre = PreprocessStage::new(c, cal, &constants)?;
        let det = DetectStage::new(c, cal, &constants, &pre)?;
        let mat = MatchStage::new(c, cal, &constants, &det)?;
        let fld = FieldStage::new(c, cal, &constants, &det, &mat)?;
        let red = ReduceStage::new(c, &constants, &det, &fld)?;
        let m = cal.reference.len();
        let readbacks = ctx.scoped("making the readback buffers", || {
            (0..FRAMES_IN_FLIGHT)
                .map(|_| {
                    Readback::new(
                        c,
                        "readback",
                        &[
                            std::mem::size_of::<FrameSums>() as u64,
                            (m * std::mem::size_of::<MarkerOut>()) as u64,
                        ],
                    )
                })
                .collect::<Vec<_>>()
        })?;
        Ok(Self {
            ctx,
            _constants: constants,
            pre,
            det,
            mat,
            fld,
            red,
            readbacks,
            markers: m,
        })
    }

    /// The context (device, adapter name, resource counters).
    pub fn context(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    /// Runs all stages on one RGB8 frame (already checked for size), like
    /// [`crate::backend::CpuPipeline::run_frame`]: `pred` is one prediction per marker in working px, `out`
    /// receives one [`MarkerOut`] per marker. One submission, one readback. The stages run in one
    /// submission and are not timed one by one: the per-stage fields of `timings` are left at 0
    /// and the caller's `total_ms` holds the whole frame.
    pub fn run(
        &mut self,
        _cal: &Calibration,
        rgb: &[u8],
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        timings: &mut StageTimings,
    ) -> Result<FrameSums> {
        if pred.len() != self.markers || out.len() != self.markers {
            return Err(TacflowError::Config(format!(
                "{} predictions and {} outputs for {} markers",
                pred.len(),
                out.len(),
                self.markers
            )));
        }
        let frame = self.submit_frame(rgb, pred, 0)?;
        let sums = self.read_frame(frame, out)?;
        *timings = StageTimings::default();
        Ok(sums)
    }

    /// Uploads a frame and submits all its stages without waiting: the GPU works on it while the
    /// host goes on. `slot` (0 to [`FRAMES_IN_FLIGHT`] - 1) picks the readback buffer; frames in
    /// flight at the same time need different slots. Queue order serialises the frames on the
    /// GPU, so they share every other buffer safely. Predictions must not depend on a frame still
    /// in flight (lone frames against the reference, as in the throughput benchmark).
    pub fn submit_frame(&mut self, rgb: &[u8], pred: &[[f32; 2]], slot: usize) -> Result<InFlight> {
        if pred.len() != self.markers || slot >= self.readbacks.len() {
            return Err(TacflowError::Config(format!(
                "{} predictions for {} markers, readback slot {slot} of {}",
                pred.len(),
                self.markers,
                self.readbacks.len()
            )));
        }
        let submission = self.encode_and_submit(rgb, pred, slot, GpuStage::Reduce)?;
        Ok(InFlight { slot, submission })
    }

    /// Uploads a frame, encodes the stages up to and including `last`, copies the frame sums
    /// and markers into readback slot `slot`, and submits: one submission.
    fn encode_and_submit(
        &mut self,
        rgb: &[u8],
        pred: &[[f32; 2]],
        slot: usize,
        last: GpuStage,
    ) -> Result<wgpu::SubmissionIndex> {
        let ctx = &*self.ctx;
        let readback = &self.readbacks[slot];
        ctx.scoped("running a frame", || {
            self.pre.upload(ctx, rgb);
            ctx.queue.write_buffer(&self.mat.pred, 0, cast_slice(pred));
            let mut encoder = ctx
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("frame"),
                });
            {
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("preprocess+candidates"),
                    timestamp_writes: None,
                });
                self.pre.encode(&mut pass);
                if last >= GpuStage::Detect {
                    self.det.encode_candidates(&mut pass);
                }
            }
            if last >= GpuStage::Detect {
                self.det.copy_dispatch(&mut encoder);
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("measure+match+field+reduce"),
                    timestamp_writes: None,
                });
                self.det.encode_measure(&mut pass);
                if last >= GpuStage::Match {
                    self.mat.encode(&mut pass, &self.det);
                }
                if last >= GpuStage::Reduce {
                    self.fld.encode(&mut pass);
                    self.red.encode(&mut pass);
                }
            }
            readback.copy_into(&mut encoder, 0, &self.red.sums);
            readback.copy_into(&mut encoder, 1, &self.fld.markers);
            ctx.queue.submit([encoder.finish()])
        })
    }

    /// Runs only the stages up to and including `last` on a frame and waits for them, for
    /// per-stage benchmarks (the differences of successive prefixes are the stages' costs).
    /// Upload, submission and the readback are included, as in a real frame.
    pub fn run_stage_prefix(
        &mut self,
        rgb: &[u8],
        pred: &[[f32; 2]],
        last: GpuStage,
    ) -> Result<()> {
        let submission = self.encode_and_submit(rgb, pred, 0, last)?;
        self.readbacks[0].read(&self.ctx, submission, |_| ())
    }

    /// Waits for a submitted frame and reads its results: one [`MarkerOut`] per marker into
    /// `out`, and the frame sums.
    pub fn read_frame(&mut self, frame: InFlight, out: &mut [MarkerOut]) -> Result<FrameSums> {
        if out.len() != self.markers {
            return Err(TacflowError::Config(format!(
                "{} outputs for {} markers",
                out.len(),
                self.markers
            )));
        }
        let ctx = &*self.ctx;
        self.readbacks[frame.slot].read(ctx, frame.submission, |seg| {
            bytemuck::cast_slice_mut::<MarkerOut, u8>(out).copy_from_slice(seg.get(1));
            bytemuck::pod_read_unaligned::<FrameSums>(seg.get(0))
        })
    }
}

impl crate::backend::Backend for GpuPipeline {
    fn kind(&self) -> crate::tracker::BackendKind {
        crate::tracker::BackendKind::Gpu
    }

    fn run(
        &mut self,
        cal: &Calibration,
        rgb: &[u8],
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        timings: &mut StageTimings,
    ) -> Result<FrameSums> {
        GpuPipeline::run(self, cal, rgb, pred, out, timings)
    }

    fn adapter_name(&self) -> Option<&str> {
        Some(self.context().adapter_name())
    }

    fn gpu_counters(&self) -> Option<super::GpuCounters> {
        Some(self.context().counters())
    }
}
