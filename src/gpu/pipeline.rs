//! [`GpuPipeline`]: the orchestration of the stages (each in its own file beside this one,
//! `src/gpu/<stage>.rs`, made once per tracker) and the encoding of a batch of frames: per frame
//! two uploads, and for the whole batch one compute pass, one submission and one readback.
//!
//! ```text
//!  host: rgb (u32 words) ──write_buffer──► rgb_words[k]  pred ──write_buffer──► pred[k]
//!  preprocess: rgb_words[k] ► intensity_sum ► row_sum ► darkness ► row_smooth ► smoothed
//!  detect:     smoothed ► flags ► row_count ► row_offset ► candidates, counts
//!              ► dots (one invocation per slot of the dot list; past counts.kept they return)
//!  match_dots: pred[k] ► pred2, dots ► marker_best / dot_best ► assign, dot_claimed ► affine
//!              ► pred2 = affine(pred[k]) ► the same mutual pass again
//!  field:      reference, neighbors, dots, assign, pred2 ► markers[k] (MarkerOut)
//!  reduce:     markers[k], counts, dots ► sums[k] (FrameSums)
//!  contact:    rgb_words[k], reference, smoothed ► cell_state, cell_shading ► cell_in
//!              ► contact_mask[k], contact_sums[k] (ContactSums)
//!  ── the same for frame k + 1, ..., in the same compute pass (wgpu orders the dispatches:
//!     frame k + 1 overwrites the shared working buffers only after frame k read them) ──
//!  ── end of the compute pass ──
//!  readback:   sums[k] (48 B) + markers[k] (48 B each) + contact_sums[k] (48 B)
//!              + contact_mask[k] (a bit per cell) for every k, one mapped buffer
//! ```
//!
//! A batch slot `k` owns what differs between the frames of one submission: the RGB upload,
//! the predictions and the two outputs (and the bind groups naming them). The working images,
//! the candidate and dot lists and the match state are shared: the frames of a batch run one
//! after the other, so sharing costs nothing and keeps the memory of a batch at one upload and
//! a few kB of results per extra frame.

use std::sync::Arc;

use bytemuck::{bytes_of, cast_slice};

use super::contact::ContactStage;
use super::context::{GpuContext, Readback};
use super::detect::DetectStage;
use super::field::FieldStage;
use super::layout::Constants;
use super::match_dots::MatchStage;
use super::preprocess::PreprocessStage;
use super::reduce::ReduceStage;
use crate::backend::{Backend, BatchFrames};
use crate::calibrate::Calibration;
use crate::error::{Result, TacflowError};
use crate::params::{ContactOut, ContactSums, FrameSums, MarkerOut};
use crate::stage::Stage;
use crate::tactile::BackendKind;
use crate::timing::StageTimings;

use wgpu::BufferUsages as U;

/// The GPU backend of one tracker. Everything is made in [`GpuPipeline::new`]; a frame or a
/// batch creates no GPU resource (see [`GpuContext::counters`]).
pub struct GpuPipeline {
    ctx: Arc<GpuContext>,
    _constants: Constants,
    pub(super) pre: PreprocessStage,
    pub(super) det: DetectStage,
    pub(super) mat: MatchStage,
    pub(super) fld: FieldStage,
    pub(super) red: ReduceStage,
    pub(super) con: ContactStage,
    /// One readback buffer per submission in flight (see [`GpuPipeline::submit_batch`]), each
    /// with room for a whole batch: segment 4 k holds frame k's sums, 4 k + 1 its markers,
    /// 4 k + 2 its contact sums and 4 k + 3 its contact mask.
    readbacks: Vec<Readback>,
    /// The contact results of the last batch read back, one per batch slot (masks sized once).
    contact_out: Vec<ContactOut>,
    /// Frames one submission holds (batch slots).
    capacity: usize,
    markers: usize,
    /// Bytes of one RGB8 frame of the calibration's size.
    frame_bytes: usize,
}

/// Submissions a pipeline can have in flight at once: one readback buffer each.
pub const FRAMES_IN_FLIGHT: usize = 3;

/// The most frames one submission of the GPU backend holds by default (the bench API's
/// `GpuPipeline::with_batch_capacity` asks for more): past 32 frames at 320 x 240 the fixed
/// cost of a submission is already under a tenth of a frame's work on lavapipe
/// (docs/benchmarks.md, batch rows), so more slots would only
/// hold memory.
pub const DEFAULT_BATCH_CAPACITY: usize = 32;

/// Bytes of RGB upload buffers a default pipeline holds for its batch slots (64 MiB): 32 slots
/// at 640 x 480, 2 at the native 3280 x 2464. One slot is always made.
pub const DEFAULT_BATCH_UPLOAD_BYTES: usize = 64 << 20;

/// The default batch capacity for frames of `frame_bytes` bytes: as many slots as
/// [`DEFAULT_BATCH_UPLOAD_BYTES`] holds, 1 to [`DEFAULT_BATCH_CAPACITY`].
pub fn default_batch_capacity(frame_bytes: usize) -> usize {
    (DEFAULT_BATCH_UPLOAD_BYTES / frame_bytes.max(1)).clamp(1, DEFAULT_BATCH_CAPACITY)
}

/// A batch submitted with [`GpuPipeline::submit_batch`] (or one frame with
/// [`GpuPipeline::submit_frame`]), to be read with [`GpuPipeline::read_batch`]
/// ([`GpuPipeline::read_frame`]).
#[derive(Debug)]
pub struct InFlight {
    slot: usize,
    frames: usize,
    submission: wgpu::SubmissionIndex,
    /// The submission ran the contact stage (not a rematch).
    contact: bool,
}

impl InFlight {
    #[cfg(any(test, feature = "bench-internals"))]
    /// Frames in the submission.
    pub fn frames(&self) -> usize {
        self.frames
    }
}

impl std::fmt::Debug for GpuPipeline {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuPipeline")
            .field("ctx", &self.ctx)
            .field("markers", &self.markers)
            .field("batch_capacity", &self.capacity)
            .finish_non_exhaustive()
    }
}

impl GpuPipeline {
    #[cfg(any(test, feature = "bench-internals"))]
    /// Opens a device (see [`GpuContext::new`]) and builds the pipeline for `cal`, with the
    /// default batch capacity ([`default_batch_capacity`]).
    pub fn new(cal: &Calibration) -> Result<Self> {
        Self::with_context(Arc::new(GpuContext::new()?), cal)
    }

    /// Builds the pipeline on an existing context, with the default batch capacity.
    pub fn with_context(ctx: Arc<GpuContext>, cal: &Calibration) -> Result<Self> {
        let p = &cal.params;
        let frame_bytes = p.input_width as usize * p.input_height as usize * 3;
        Self::with_batch_capacity(ctx, cal, default_batch_capacity(frame_bytes))
    }

    /// Builds the pipeline on an existing context with `capacity` batch slots (at least 1):
    /// one submission holds up to `capacity` frames, each slot holding one RGB upload buffer
    /// of the frame's size, its predictions and its results.
    pub fn with_batch_capacity(
        ctx: Arc<GpuContext>,
        cal: &Calibration,
        capacity: usize,
    ) -> Result<Self> {
        let p = &cal.params;
        if cal.reference.is_empty() || cal.reference.len() != p.marker_count as usize {
            return Err(TacflowError::Config(format!(
                "calibration holds {} markers but its parameters say {}",
                cal.reference.len(),
                p.marker_count
            )));
        }
        if capacity == 0 {
            return Err(TacflowError::Config(
                "a GPU pipeline needs at least one batch slot".into(),
            ));
        }
        let c = &*ctx;
        let constants = ctx.scoped("uploading the calibration", || Constants {
            params: c.create_buffer_with("params", bytes_of(p), U::UNIFORM),
            reference: c.create_buffer_with("reference", cast_slice(&cal.reference), U::STORAGE),
            neighbors: c.create_buffer_with("neighbors", cast_slice(&cal.neighbors), U::STORAGE),
        })?;
        let pre = ctx.scoped("making the preprocess stage", || {
            PreprocessStage::new(c, cal, &constants, capacity)
        })??;
        let det = DetectStage::new(c, cal, &constants, &pre)?;
        let mat = MatchStage::new(c, cal, &constants, &det, capacity)?;
        let fld = FieldStage::new(c, cal, &constants, &det, &mat, capacity)?;
        let red = ReduceStage::new(c, &constants, &det, &fld)?;
        let con = ContactStage::new(c, cal, &constants, &pre)?;
        let m = cal.reference.len();
        let words = cal.contact.params.mask_words as usize;
        let segments: Vec<u64> = (0..capacity)
            .flat_map(|_| {
                [
                    std::mem::size_of::<FrameSums>() as u64,
                    (m * std::mem::size_of::<MarkerOut>()) as u64,
                    std::mem::size_of::<ContactSums>() as u64,
                    (words * 4) as u64,
                ]
            })
            .collect();
        let readbacks = ctx.scoped("making the readback buffers", || {
            (0..FRAMES_IN_FLIGHT)
                .map(|_| Readback::new(c, "readback", &segments))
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
            con,
            readbacks,
            contact_out: vec![
                ContactOut {
                    sums: ContactSums::default(),
                    mask: vec![0; words],
                };
                capacity
            ],
            capacity,
            markers: m,
            frame_bytes: p.input_width as usize * p.input_height as usize * 3,
        })
    }

    /// The context (device, adapter name, resource counters).
    pub fn context(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    #[cfg(any(test, feature = "bench-internals"))]
    /// Frames one submission holds: [`GpuPipeline::run_batch`] splits longer batches into
    /// submissions of this many frames.
    pub fn batch_capacity(&self) -> usize {
        self.capacity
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
        let mut sums = [FrameSums::default()];
        self.run_batch(&[rgb], pred, out, &mut sums)?;
        Ok(sums[0])
    }

    /// Runs all stages on every frame of `frames` (RGB8, the calibration's size) and waits for
    /// the results: frame k's [`MarkerOut`]s go to `out[k * markers..(k + 1) * markers]` and
    /// its sums to `sums[k]`. `pred` is either one prediction per marker for every frame (lone
    /// frames, e.g. the reference) or one per marker and frame, frame after frame (working px).
    /// One submission and one readback per [`GpuPipeline::batch_capacity`] frames. The
    /// results equal [`GpuPipeline::run`] on each frame with its predictions, bit for bit: the
    /// same dispatches run in the same order on the same data. On error `out` and `sums` may
    /// hold the results of the submissions before the failing one.
    pub fn run_batch<F: std::ops::Deref<Target = [u8]>>(
        &mut self,
        frames: &[F],
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        sums: &mut [FrameSums],
    ) -> Result<()> {
        self.run_frames(&frames, pred, out, sums)
    }

    /// [`GpuPipeline::run_batch`] on any [`BatchFrames`].
    pub(crate) fn run_frames(
        &mut self,
        frames: &dyn BatchFrames,
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        sums: &mut [FrameSums],
    ) -> Result<()> {
        self.run_frames_with_contact(frames, pred, out, sums, &mut [])
    }

    /// [`GpuPipeline::run_frames`], with frame k's contact result copied into `contact[k]`
    /// (when `contact` holds that many).
    fn run_frames_with_contact(
        &mut self,
        frames: &dyn BatchFrames,
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        sums: &mut [FrameSums],
        contact: &mut [ContactOut],
    ) -> Result<()> {
        let (n, m) = (frames.count(), self.markers);
        if out.len() != n * m || sums.len() != n {
            return Err(TacflowError::Config(format!(
                "{} outputs and {} sums for {n} frames of {m} markers",
                out.len(),
                sums.len()
            )));
        }
        self.check_predictions(pred, n)?;
        let mut first = 0;
        while first < n {
            let len = self.capacity.min(n - first);
            let chunk_pred = if pred.len() == m {
                pred
            } else {
                &pred[first * m..(first + len) * m]
            };
            let batch = self.submit_range(frames, first, len, chunk_pred, 0)?;
            self.read_batch(
                batch,
                &mut out[first * m..(first + len) * m],
                &mut sums[first..first + len],
            )?;
            for (dst, src) in contact
                .iter_mut()
                .skip(first)
                .take(len)
                .zip(&self.contact_out)
            {
                dst.copy_from(src);
            }
            first += len;
        }
        Ok(())
    }

    #[cfg(any(test, feature = "bench-internals"))]
    /// Uploads a frame and submits all its stages without waiting: the GPU works on it while the
    /// host goes on. `slot` (0 to [`FRAMES_IN_FLIGHT`] - 1) picks the readback buffer; frames in
    /// flight at the same time need different slots. Queue order serialises the frames on the
    /// GPU, so they share every other buffer safely. Predictions must not depend on a frame still
    /// in flight (lone frames against the reference, as in the throughput benchmark).
    pub fn submit_frame(&mut self, rgb: &[u8], pred: &[[f32; 2]], slot: usize) -> Result<InFlight> {
        self.submit_batch(&[rgb], pred, slot)
    }

    #[cfg(any(test, feature = "bench-internals"))]
    /// Uploads up to [`GpuPipeline::batch_capacity`] frames and submits all their stages in one
    /// submission without waiting. `pred` as in [`GpuPipeline::run_batch`]; `slot` (0 to
    /// [`FRAMES_IN_FLIGHT`] - 1) picks the readback buffer, as in
    /// [`GpuPipeline::submit_frame`]: submissions in flight at the same time need different
    /// slots, and their predictions must not depend on a result still in flight.
    pub fn submit_batch<F: std::ops::Deref<Target = [u8]>>(
        &mut self,
        frames: &[F],
        pred: &[[f32; 2]],
        slot: usize,
    ) -> Result<InFlight> {
        self.submit_range(&frames, 0, frames.len(), pred, slot)
    }

    /// Submits frames `first..first + len` of `frames` (see [`GpuPipeline::submit_batch`]).
    fn submit_range(
        &mut self,
        frames: &dyn BatchFrames,
        first: usize,
        len: usize,
        pred: &[[f32; 2]],
        slot: usize,
    ) -> Result<InFlight> {
        if len == 0 || len > self.capacity || slot >= self.readbacks.len() {
            return Err(TacflowError::Config(format!(
                "a submission of {len} frames (1 to {}) into readback slot {slot} of {}",
                self.capacity,
                self.readbacks.len()
            )));
        }
        self.check_predictions(pred, len)?;
        for k in first..first + len {
            self.check_frame(frames.frame(k))?;
        }
        let submission = self.encode_and_submit(
            frames,
            first,
            len,
            pred,
            slot,
            Stage::Preprocess,
            Stage::LAST,
        )?;
        Ok(InFlight {
            slot,
            frames: len,
            submission,
            contact: true,
        })
    }

    /// `pred` holds one prediction per marker, or one per marker and frame of `frames` frames.
    fn check_predictions(&self, pred: &[[f32; 2]], frames: usize) -> Result<()> {
        let m = self.markers;
        if pred.len() != m && pred.len() != frames * m {
            return Err(TacflowError::Config(format!(
                "{} predictions for {frames} frames of {m} markers (want {m} or {})",
                pred.len(),
                frames * m
            )));
        }
        Ok(())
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

    /// Uploads the frames into batch slots 0, 1, ..., encodes the stages `from..=last` for each
    /// frame in turn, copies each frame's sums and markers into readback buffer `slot`, and
    /// submits: one submission. From [`Stage::Match`] on, no frame is uploaded: the match
    /// runs on the dots the detect stage's buffers hold (the last frame's).
    #[allow(clippy::too_many_arguments)]
    fn encode_and_submit(
        &mut self,
        frames: &dyn BatchFrames,
        first: usize,
        len: usize,
        pred: &[[f32; 2]],
        slot: usize,
        from: Stage,
        last: Stage,
    ) -> Result<wgpu::SubmissionIndex> {
        let ctx = &*self.ctx;
        let readback = &self.readbacks[slot];
        let m = self.markers;
        ctx.scoped("running a batch", || {
            for k in 0..len {
                if from == Stage::Preprocess {
                    self.pre.upload(ctx, k, frames.frame(first + k));
                }
                let p = if pred.len() == m {
                    pred
                } else {
                    &pred[k * m..(k + 1) * m]
                };
                ctx.queue.write_buffer(&self.mat.pred[k], 0, cast_slice(p));
            }
            let mut encoder = ctx
                .device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor {
                    label: Some("batch"),
                });
            {
                // One compute pass for the whole batch: frame after frame, every stage.
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("batch"),
                    timestamp_writes: None,
                });
                for k in 0..len {
                    for stage in Stage::range(from, last) {
                        match stage {
                            Stage::Preprocess => self.pre.encode(&mut pass, k),
                            Stage::Detect => self.det.encode(&mut pass),
                            Stage::Match => self.mat.encode(&mut pass, &self.det, k),
                            Stage::Field => self.fld.encode(&mut pass, k),
                            Stage::Reduce => self.red.encode(&mut pass, k),
                            Stage::Contact => self.con.encode(&mut pass, k),
                        }
                    }
                }
            }
            for k in 0..len {
                readback.copy_into(&mut encoder, 4 * k, &self.red.sums[k]);
                readback.copy_into(&mut encoder, 4 * k + 1, &self.fld.markers[k]);
                if last >= Stage::Contact {
                    readback.copy_into(&mut encoder, 4 * k + 2, &self.con.sums[k]);
                    readback.copy_into(&mut encoder, 4 * k + 3, &self.con.mask[k]);
                }
            }
            ctx.queue.submit([encoder.finish()])
        })
    }

    #[cfg(any(test, feature = "bench-internals"))]
    /// Runs only the stages up to and including `last` on a frame and waits for them, for
    /// per-stage benchmarks (the differences of successive prefixes are the stages' costs).
    /// Upload, submission and the readback are included, as in a real frame.
    pub fn run_stage_prefix(&mut self, rgb: &[u8], pred: &[[f32; 2]], last: Stage) -> Result<()> {
        if pred.len() != self.markers {
            return Err(TacflowError::Config(format!(
                "{} predictions for {} markers",
                pred.len(),
                self.markers
            )));
        }
        self.check_frame(rgb)?;
        let submission =
            self.encode_and_submit(&[rgb].as_slice(), 0, 1, pred, 0, Stage::Preprocess, last)?;
        self.readbacks[0].read(&self.ctx, submission, |_| ())
    }

    /// Matches the frame of the last [`GpuPipeline::run`] again from other predictions `pred`
    /// (one per marker, working px), as running that frame from them would: only the match,
    /// field and reduce passes, on the dots the frame left in the detect stage's buffers. One
    /// submission, one readback, no upload. (After a batch those buffers hold its last frame's
    /// dots.)
    pub fn rematch(&mut self, pred: &[[f32; 2]], out: &mut [MarkerOut]) -> Result<FrameSums> {
        if pred.len() != self.markers || out.len() != self.markers {
            return Err(TacflowError::Config(format!(
                "{} predictions and {} outputs for {} markers",
                pred.len(),
                out.len(),
                self.markers
            )));
        }
        // Nothing is uploaded from the match stage on, so no frame is read.
        let no_frame: [&[u8]; 1] = [&[]];
        let submission = self.encode_and_submit(
            &no_frame.as_slice(),
            0,
            1,
            pred,
            0,
            Stage::Match,
            Stage::Reduce,
        )?;
        let mut sums = [FrameSums::default()];
        self.read_batch(
            InFlight {
                slot: 0,
                frames: 1,
                submission,
                contact: false,
            },
            out,
            &mut sums,
        )?;
        Ok(sums[0])
    }

    #[cfg(any(test, feature = "bench-internals"))]
    /// Waits for a submitted frame and reads its results: one [`MarkerOut`] per marker into
    /// `out`, and the frame sums.
    pub fn read_frame(&mut self, frame: InFlight, out: &mut [MarkerOut]) -> Result<FrameSums> {
        let mut sums = [FrameSums::default()];
        if frame.frames != 1 {
            return Err(TacflowError::Config(format!(
                "read_frame on a submission of {} frames (use read_batch)",
                frame.frames
            )));
        }
        self.read_batch(frame, out, &mut sums)?;
        Ok(sums[0])
    }

    /// Waits for a submitted batch and reads its results, as [`GpuPipeline::run_batch`] lays
    /// them out: `out` holds `frames * markers` [`MarkerOut`]s, `sums` one [`FrameSums`] per
    /// frame.
    pub fn read_batch(
        &mut self,
        batch: InFlight,
        out: &mut [MarkerOut],
        sums: &mut [FrameSums],
    ) -> Result<()> {
        let (n, m) = (batch.frames, self.markers);
        if out.len() != n * m || sums.len() != n {
            return Err(TacflowError::Config(format!(
                "{} outputs and {} sums for a submission of {n} frames of {m} markers",
                out.len(),
                sums.len()
            )));
        }
        let ctx = &*self.ctx;
        let contact = &mut self.contact_out;
        self.readbacks[batch.slot].read(ctx, batch.submission, |seg| {
            for (k, (o, s)) in out.chunks_exact_mut(m).zip(sums.iter_mut()).enumerate() {
                bytemuck::cast_slice_mut::<MarkerOut, u8>(o).copy_from_slice(seg.get(4 * k + 1));
                *s = bytemuck::pod_read_unaligned::<FrameSums>(seg.get(4 * k));
                if batch.contact {
                    let c = &mut contact[k];
                    c.sums = bytemuck::pod_read_unaligned::<ContactSums>(seg.get(4 * k + 2));
                    bytemuck::cast_slice_mut::<u32, u8>(&mut c.mask)
                        .copy_from_slice(seg.get(4 * k + 3));
                }
            }
        })
    }
}

impl Backend for GpuPipeline {
    fn kind(&self) -> BackendKind {
        BackendKind::Gpu
    }

    /// The per-stage fields of `timings` are left at 0: the stages run in one submission and
    /// the tracker's `total_ms` holds the whole frame.
    fn run(
        &mut self,
        _cal: &Calibration,
        rgb: &[u8],
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        contact: &mut ContactOut,
        timings: &mut StageTimings,
    ) -> Result<FrameSums> {
        *timings = StageTimings::default();
        let sums = GpuPipeline::run(self, rgb, pred, out)?;
        contact.copy_from(&self.contact_out[0]);
        Ok(sums)
    }

    /// The match, field and reduce passes only, on the frame's dots still on the GPU
    /// ([`GpuPipeline::rematch`]); `timings` as in [`Backend::run`].
    fn rematch(
        &mut self,
        _cal: &Calibration,
        _rgb: &[u8],
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        timings: &mut StageTimings,
    ) -> Result<FrameSums> {
        *timings = StageTimings::default();
        GpuPipeline::rematch(self, pred, out)
    }

    /// One submission and one readback per [`GpuPipeline::batch_capacity`] frames; the
    /// per-stage fields of `timings` are left at 0, as in [`Backend::run`].
    #[allow(clippy::too_many_arguments)]
    fn run_batch(
        &mut self,
        _cal: &Calibration,
        frames: &dyn BatchFrames,
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        sums: &mut [FrameSums],
        contact: &mut [ContactOut],
        timings: &mut [StageTimings],
    ) -> Result<()> {
        timings.fill(StageTimings::default());
        self.run_frames_with_contact(frames, pred, out, sums, contact)
    }

    fn adapter_name(&self) -> Option<&str> {
        Some(self.context().adapter_name())
    }

    fn gpu_counters(&self) -> Option<super::GpuCounters> {
        Some(self.context().counters())
    }
}
