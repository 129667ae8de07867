//! [`GpuPipeline`]: the orchestration of the stages (each in its own file beside this one,
//! `src/gpu/<stage>.rs`, made once per tracker) and the per-frame encoding: two uploads, two
//! compute passes with a 12-byte copy between them, one submission, one readback.
//!
//! ```text
//!  host: rgb (u32 words) ──write_buffer──► rgb_words     pred ──write_buffer──► pred
//!  preprocess: rgb_words ► intensity_sum ► row_sum ► darkness ► row_smooth ► smoothed
//!  detect:     smoothed ► flags ► row_count ► row_offset ► candidates, counts
//!  ── end of compute pass 1; copy counts[0..3] ► dot_dispatch (indirect args) ──
//!  detect:     candidates ► dots   (indirect: one invocation per kept candidate)
//!  match_dots: pred ► pred2, dots ► marker_best / dot_best ► assign, dot_claimed ► affine
//!              ► pred2 = affine(pred) ► the same mutual pass again
//!  field:      reference, neighbors, dots, assign, pred2 ► markers (MarkerOut)
//!  reduce:     markers, counts, dots ► sums (FrameSums)
//!  readback:   sums (48 B) + markers (48 B each), one mapped buffer
//! ```

use std::sync::Arc;

use bytemuck::{bytes_of, cast_slice};

use super::context::{GpuContext, Readback};
use super::detect::DetectStage;
use super::field::FieldStage;
use super::match_dots::MatchStage;
use super::preprocess::PreprocessStage;
use super::reduce::ReduceStage;
use crate::calibrate::Calibration;
use crate::error::{Result, TacflowError};
use crate::params::{FrameSums, MarkerOut};
use crate::timing::StageTimings;

use wgpu::BufferUsages as U;

/// Per-tracker constants on the GPU: the stage parameters, the reference markers and their
/// neighbour table.
pub(crate) struct Constants {
    pub(crate) params: wgpu::Buffer,
    pub(crate) reference: wgpu::Buffer,
    pub(crate) neighbors: wgpu::Buffer,
}

/// The GPU backend of one tracker. Everything is made in [`GpuPipeline::new`]; a frame creates no
/// GPU resource (see [`GpuContext::counters`]).
pub struct GpuPipeline {
    ctx: Arc<GpuContext>,
    _constants: Constants,
    pub(super) pre: PreprocessStage,
    pub(super) det: DetectStage,
    pub(super) mat: MatchStage,
    pub(super) fld: FieldStage,
    pub(super) red: ReduceStage,
    /// One readback buffer per frame in flight (see [`GpuPipeline::submit_frame`]).
    readbacks: Vec<Readback>,
    markers: usize,
    /// Bytes of one RGB8 frame of the calibration's size.
    frame_bytes: usize,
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
            frame_bytes: p.input_width as usize * p.input_height as usize * 3,
        })
    }

    /// The context (device, adapter name, resource counters).
    pub fn context(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    /// Runs all stages on one RGB8 frame of the calibration's size and waits for the result:
    /// `pred` is one prediction per marker in working px, `out` receives one [`MarkerOut`] per
    /// marker. One submission, one readback. The stages are not timed one by one (see
    /// [`StageTimings`]).
    pub fn run(
        &mut self,
        rgb: &[u8],
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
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
        self.read_frame(frame, out)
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
        self.check_frame(rgb)?;
        let submission = self.encode_and_submit(rgb, pred, slot, GpuStage::Reduce)?;
        Ok(InFlight { slot, submission })
    }

    /// An RGB8 frame of the calibration's size, or a [`TacflowError::Config`] error.
    fn check_frame(&self, rgb: &[u8]) -> Result<()> {
        if rgb.len() != self.frame_bytes {
            return Err(TacflowError::Config(format!(
                "a frame of {} bytes for a pipeline of {}-byte frames",
                rgb.len(),
                self.frame_bytes
            )));
        }
        Ok(())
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
        if pred.len() != self.markers {
            return Err(TacflowError::Config(format!(
                "{} predictions for {} markers",
                pred.len(),
                self.markers
            )));
        }
        self.check_frame(rgb)?;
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

    /// The per-stage fields of `timings` are left at 0: the stages run in one submission and
    /// the tracker's `total_ms` holds the whole frame.
    fn run(
        &mut self,
        _cal: &Calibration,
        rgb: &[u8],
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        timings: &mut StageTimings,
    ) -> Result<FrameSums> {
        *timings = StageTimings::default();
        GpuPipeline::run(self, rgb, pred, out)
    }

    fn adapter_name(&self) -> Option<&str> {
        Some(self.context().adapter_name())
    }

    fn gpu_counters(&self) -> Option<super::GpuCounters> {
        Some(self.context().counters())
    }
}
