//! [`MarkerTracker`]: the public entry point of the tactile pipeline, and how it is built
//! ([`TrackerConfig`], [`BackendChoice`]). Units and sign conventions are in the crate's docs.

use std::time::Instant;

use crate::backend::Backend;
use crate::calibrate::{check_buffer, Calibration, CalibrationConfig};
use crate::contact::{self, ContactState, SlipScratch};
use crate::cpu::CpuPipeline;
use crate::error::{Result, TacflowError};
use crate::integrity::{IntegrityCheck, IntegrityReport};
use crate::params::{state, ContactOut, ContactSums, FrameSums, MarkerOut, NONE};
use crate::tactile::{BackendKind, FrameFlags, Marker, MarkerState, TactileFrame};
use crate::timing::StageTimings;

/// Which backend runs the per-frame stages.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize),
    serde(rename_all = "lowercase")
)]
pub enum BackendChoice {
    /// The CPU twins.
    #[default]
    Cpu,
    /// WGSL compute shaders through wgpu.
    Gpu,
    /// The GPU when a hardware adapter opens, else the CPU; [`MarkerTracker::backend_notice`]
    /// says why the CPU was used. A software adapter (wgpu `DeviceType::Cpu`, e.g. llvmpipe)
    /// runs the pipeline tens of times slower than the CPU backend, so `Auto` takes it only
    /// when `WGPU_ADAPTER_NAME` names it; [`BackendChoice::Gpu`] takes any adapter.
    Auto,
}

/// How a tracker is built.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackerConfig {
    /// Which backend runs the frames.
    pub backend: BackendChoice,
    /// Track each frame from the previous one (a sequence) instead of from the reference alone.
    pub track_sequence: bool,
    /// How the reference frame is calibrated.
    pub calibration: CalibrationConfig,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        Self {
            backend: BackendChoice::Cpu,
            track_sequence: true,
            calibration: CalibrationConfig::default(),
        }
    }
}

/// Tracks the markers of one tactile sensor against its reference (no-contact) frame.
///
/// Build it once from the reference frame; call [`MarkerTracker::process`] for every frame.
/// All buffers are made once, so the CPU backend allocates nothing in
/// [`MarkerTracker::process_into`] once the output has been filled once.
///
/// # Sequences and lone frames
/// With [`TrackerConfig::track_sequence`] (the default) each frame is matched around the
/// markers' positions in the *previous* frame; without it (`--no-tracking`), around their
/// reference positions, every frame on its own. Both find the same result while a marker's
/// displacement from its prediction stays well inside the match radius (0.4 lattice spacings,
/// [`crate::CalibrationConfig::match_radius_spacings`]):
/// - **Track a sequence** when you feed *every* frame of a camera stream in order: markers are
///   followed through slides of several spacings, which a lone frame cannot match. On the
///   GelSight Mini sample (219 frames, 30.6 px spacing) both modes agree on frames 0-192; on
///   frames 193-203, a slide at its largest, lone frames match one marker fewer and their Curl
///   differs by up to 0.014 (frame 196: -0.0219 lone, -0.0076 tracked).
/// - **Use lone frames** for frames that are not consecutive: a sampled subset, a camera that
///   drops frames under load, images from different presses. Skipping frames in sequence mode
///   makes the prediction stale: frame 100 tracked after frames 0, 60 and 80 only has 68 matched
///   markers and 2 inferred, Curl -0.0155, where the full sequence (and frame 100 alone) has 70
///   matched, Curl -0.0141: between frames 80 and 100 the mean displacement changed by 8.6 px
///   (0.28 spacings), single markers' by more, so frame 80's positions are a worse prediction
///   for frame 100 than the reference.
///   [`MarkerTracker::reset_tracking`] starts a sequence afresh after a gap.
pub struct MarkerTracker {
    cal: Calibration,
    engine: Box<dyn Backend>,
    /// Why `Auto` fell back to the CPU, if it did.
    notice: Option<String>,
    track_sequence: bool,
    /// Per-marker prediction for the next frame, working px: the positions of the last trusted
    /// (clear) frame, or the reference.
    pred: Vec<[f32; 2]>,
    out: Vec<MarkerOut>,
    /// The result of the second, reference-anchored match of a frame that failed the checks.
    anchored: Vec<MarkerOut>,
    /// Working space of the checks.
    scratch: CheckScratch,
    /// The backend's results of the last batch ([`MarkerTracker::process_batch`]): markers
    /// frame after frame, one sums and timings per frame. Grown to the largest batch, kept.
    batch_out: Vec<MarkerOut>,
    batch_sums: Vec<FrameSums>,
    batch_timings: Vec<StageTimings>,
    /// The backend's contact results of the last frame, and of the last batch (one per frame).
    contact_out: ContactOut,
    batch_contact: Vec<ContactOut>,
    /// The contact state of the sequence (hysteresis, where the contact began).
    contact_state: ContactState,
    slip_scratch: SlipScratch,
    next_index: u64,
    /// The image check against the reference (mirror, flat blocks, block seams).
    integrity: IntegrityCheck,
    /// What it found in the last frame processed.
    integrity_report: IntegrityReport,
}

/// Half a lattice step, in lattice spacings: where a marker's assignment is as close to a
/// neighbour's dot as to its own. A slip of the assignment moves a marker by a whole lattice
/// step, so relative displacements (or jumps) past this are the lattice's ambiguity, not motion
/// the matcher can tell apart from a slip.
pub const HALF_LATTICE_STEP: f32 = 0.5;

/// A sequence frame whose matched markers moved this many lattice spacings (median) from the
/// last trusted frame is not trusted: half of [`HALF_LATTICE_STEP`]. A gel moves far less
/// between camera frames (see `tests/it/foreign_frames.rs` for the GelSight Mini press and
/// slide's largest frame-to-frame median motion); a bad frame
/// that the matcher snaps onto nearby dots moves up to the match radius (0.4 spacings), and
/// trusting a few of those in a row walks the assignment a whole step away.
pub const JUMP_SPACINGS: f32 = 0.5 * HALF_LATTICE_STEP;

/// A frame whose median matched neighbour pair moved apart by this many lattice spacings is a
/// foreign pattern: a quarter of [`HALF_LATTICE_STEP`]. A gel's field is smooth, neighbours
/// move together and the typical pair disagrees by the strain times the spacing (at most 0.07
/// spacings in the GelSight Mini press and slide, 0.01 in the GelSlim ball presses); another
/// pattern's dots lie at independent offsets within the match radius, 0.17-0.33 spacings apart
/// for GelSlim frames resized into a GelSight Mini tracker.
pub const FOREIGN_PAIR_SPACINGS: f32 = 0.25 * HALF_LATTICE_STEP;

/// How well one frame's marker assignment agrees with the reference lattice and with the
/// prediction it was matched from.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Agreement {
    /// Lattice-neighbour pairs with both markers matched.
    pairs: u32,
    /// Of those, pairs whose relative displacement, less what the local displacement gradient
    /// explains, is half a lattice step or more.
    broken: u32,
    /// Median of the pairs' relative displacement, working px.
    median_pair_error: f32,
    /// Median of the pairs' relative displacement less what the local displacement gradient
    /// explains, working px: near zero for any smooth field, a rotation of the whole gel
    /// included.
    median_pair_residual: f32,
    /// Median distance of the matched markers from their prediction, working px.
    median_jump: f32,
}

impl Agreement {
    /// Some neighbours disagree by half a lattice step: part of the assignment slipped.
    fn slipped(&self) -> bool {
        self.broken > 0
    }

    /// The typical matched neighbour pair disagrees by [`FOREIGN_PAIR_SPACINGS`], and by that
    /// much beyond what the local displacement gradient explains: a gel turned by 7 degrees
    /// moves every neighbour pair 0.12 spacings apart, all of it explained by its gradient.
    fn foreign(&self, spacing: f32) -> bool {
        let limit = FOREIGN_PAIR_SPACINGS * spacing;
        self.pairs > 0 && self.median_pair_error >= limit && self.median_pair_residual >= limit
    }

    /// The matched markers moved [`JUMP_SPACINGS`] from their prediction (median).
    fn jumped(&self, spacing: f32) -> bool {
        self.median_jump >= JUMP_SPACINGS * spacing
    }
}

/// The flags of one result: `check` is its agreement with the lattice and its prediction,
/// `judge_jump` whether a jump from the prediction counts (a prediction from a trusted frame).
fn frame_flags(
    sums: &FrameSums,
    check: &Agreement,
    markers: usize,
    spacing: f32,
    judge_jump: bool,
) -> FrameFlags {
    FrameFlags {
        no_markers: sums.matched == 0,
        low_match: (sums.matched as usize) * 2 < markers,
        no_field: sums.field_valid == 0,
        dot_overflow: sums.dot_overflow > 0,
        tracking_lost: check.slipped() || (judge_jump && check.jumped(spacing)),
        foreign_pattern: check.foreign(spacing) || foreign_dots(sums, markers),
        // Set by the caller from the contact stage's result.
        shading_changed: false,
        faint_dots: false,
        // Set by the caller from the integrity check.
        mirrored: false,
        image_damaged: false,
    }
}

/// A frame whose accepted dots have under this fraction of the reference's mean contrast is
/// blurred (out of focus, fogged, moving fast): flagged `faint_dots`, never a contact. Blur
/// spreads each dot's darkness over a wider disc, lowering its peak, and darkens the bare gel
/// around it, which the contact stage would read as a shading change. A press leaves the dots
/// printed on the gel as sharp as they were: their mean contrast stays within a few per cent of
/// the reference's (at least 0.96 of it over the GelSight Mini press and slide, 0.99 over the
/// GelSlim ball presses), while a Gaussian blur of a quarter dot diameter (sigma) already
/// takes about a fifth off it. So a fifth lost is blur.
pub const BLUR_CONTRAST_FRACTION: f32 = 0.8;

/// The frame's dots are faint (see [`BLUR_CONTRAST_FRACTION`]).
fn faint_dots(sums: &FrameSums, cal: &Calibration) -> bool {
    sums.dots_valid > 0 && sums.mean_dot_contrast < BLUR_CONTRAST_FRACTION * cal.dot_contrast
}

/// Most accepted dots of the frame match no marker while most markers found no dot: the
/// frame's dots are not where the reference's lattice puts them.
fn foreign_dots(sums: &FrameSums, markers: usize) -> bool {
    let unclaimed = sums.dots_valid.saturating_sub(sums.matched) as usize;
    2 * (sums.matched as usize) < markers && 2 * unclaimed > sums.dots_valid as usize
}

/// Checks a frame's assignment `out` against the reference lattice and the prediction `pred`.
/// `scratch` holds one value per marker (no allocation).
fn agreement(
    cal: &Calibration,
    out: &[MarkerOut],
    pred: &[[f32; 2]],
    scratch: &mut CheckScratch,
) -> Agreement {
    let stride = cal.params.neighbor_stride as usize;
    let limit2 = (HALF_LATTICE_STEP * cal.params.spacing).powi(2);
    let mut a = Agreement::default();
    scratch.jumps.clear();
    scratch.pair_err.clear();
    scratch.pair_residual.clear();
    for (i, m) in out.iter().enumerate() {
        if m.state != state::MATCHED {
            continue;
        }
        let r = cal.reference[i];
        scratch
            .jumps
            .push(((m.x - pred[i][0]).powi(2) + (m.y - pred[i][1]).powi(2)).sqrt());
        for &j in &cal.neighbors[i * stride..(i + 1) * stride] {
            // Each pair once; the table is symmetric up to its stride, so count from either end.
            if j == NONE || (j as usize) < i {
                continue;
            }
            let n = &out[j as usize];
            if n.state != state::MATCHED {
                continue;
            }
            let q = cal.reference[j as usize];
            let dx = [q[0] - r[0], q[1] - r[1]];
            let du = [(n.x - m.x) - dx[0], (n.y - m.y) - dx[1]];
            // What the local displacement gradient explains of the pair's relative
            // displacement (a smooth shear or press), from the markers that have one.
            let g = match (m.field_valid != 0, n.field_valid != 0) {
                (true, true) => std::array::from_fn(|k| 0.5 * (m.grad[k] + n.grad[k])),
                (true, false) => m.grad,
                (false, true) => n.grad,
                (false, false) => [0.0; 4],
            };
            let e = [
                du[0] - (g[0] * dx[0] + g[1] * dx[1]),
                du[1] - (g[2] * dx[0] + g[3] * dx[1]),
            ];
            a.pairs += 1;
            let e2 = e[0] * e[0] + e[1] * e[1];
            scratch
                .pair_err
                .push((du[0] * du[0] + du[1] * du[1]).sqrt());
            scratch.pair_residual.push(e2.sqrt());
            if e2 >= limit2 {
                a.broken += 1;
            }
        }
    }
    a.median_jump = median(&mut scratch.jumps);
    a.median_pair_error = median(&mut scratch.pair_err);
    a.median_pair_residual = median(&mut scratch.pair_residual);
    a
}

/// The median of `v` (0 when empty); reorders `v`.
fn median(v: &mut [f32]) -> f32 {
    if v.is_empty() {
        return 0.0;
    }
    let k = v.len() / 2;
    *v.select_nth_unstable_by(k, |x, y| x.total_cmp(y)).1
}

/// Working space of the checks, sized once per tracker.
struct CheckScratch {
    /// One distance per matched marker.
    jumps: Vec<f32>,
    /// One relative displacement per matched neighbour pair.
    pair_err: Vec<f32>,
    /// One residual (less the local gradient's share) per matched neighbour pair.
    pair_residual: Vec<f32>,
}

impl MarkerTracker {
    /// Calibrates from an RGB8 reference frame: `width * height * 3` bytes, row-major, 3 bytes a
    /// pixel (R, G, B), rows packed without padding, as most camera APIs deliver a frame (copy
    /// the rows out first when a buffer has a stride). A buffer of another length is a
    /// [`TacflowError::BufferLength`] error; frames go through [`MarkerTracker::process_into`]
    /// the same way.
    ///
    /// ```
    /// use tacflow::{SyntheticGel, MarkerTracker, TactileFrame, TrackerConfig};
    ///
    /// // Stand-ins for a camera's buffers: a synthetic gel, then the same gel moved 1.5 px right.
    /// let gel = SyntheticGel::default();
    /// let (width, height) = gel.render(0, |_, _| (0.0, 0.0)).dimensions();
    /// let reference: Vec<u8> = gel.render(0, |_, _| (0.0, 0.0)).into_raw();
    /// let frame: Vec<u8> = gel.render(1, |_, _| (1.5, 0.0)).into_raw();
    ///
    /// let mut tracker = MarkerTracker::new(width, height, &reference, &TrackerConfig::default())?;
    /// // One output reused for every frame: no allocation per frame on the CPU backend.
    /// let mut features = TactileFrame::default();
    /// tracker.process_into(width, height, &frame, &mut features)?;
    /// let [dx, _dz] = features.mean_displacement_px.expect("markers matched");
    /// assert!((dx - 1.5).abs() < 0.1, "dx {dx} px");
    /// // A truncated buffer is an error, not a panic.
    /// assert!(tracker.process_into(width, height, &frame[..100], &mut features).is_err());
    /// # Ok::<(), tacflow::TacflowError>(())
    /// ```
    pub fn new(
        width: u32,
        height: u32,
        reference_rgb: &[u8],
        config: &TrackerConfig,
    ) -> Result<Self> {
        let cal = Calibration::from_reference(width, height, reference_rgb, &config.calibration)?;
        Self::from_calibration(cal, config)
    }

    /// [`MarkerTracker::new`] with more frames without contact, `noise_frames` (each of the
    /// reference's size and layout), whose variation against the reference sets the contact
    /// threshold ([`Calibration::from_references`]): the camera's flicker and compression noise,
    /// which one reference frame cannot show. The frames are not processed.
    pub fn with_noise_frames(
        width: u32,
        height: u32,
        reference_rgb: &[u8],
        noise_frames: &[&[u8]],
        config: &TrackerConfig,
    ) -> Result<Self> {
        let cal = Calibration::from_references(
            width,
            height,
            reference_rgb,
            noise_frames,
            &config.calibration,
        )?;
        Self::from_calibration(cal, config)
    }

    /// A fresh tracker (frame index 0, predictions at the reference) of this tracker's
    /// calibration, with `config`'s backend and tracking mode; `config.calibration` is not
    /// used. No calibration runs: several trackers of one reference (frames matched on several
    /// threads) cost their buffers and their backend only, and give the same features as a
    /// tracker made from the reference with [`MarkerTracker::new`]. A [`Calibration`] comes only
    /// from a reference ([`Calibration::from_reference`]; its fields are read-only).
    pub fn with_same_calibration(&self, config: &TrackerConfig) -> Result<Self> {
        Self::from_calibration(self.cal.clone(), config)
    }

    /// A tracker of `cal`, which [`Calibration::from_reference`] made.
    fn from_calibration(cal: Calibration, config: &TrackerConfig) -> Result<Self> {
        let (engine, notice) = open_backend(config.backend, &cal)?;
        let pred = cal.reference.clone();
        let out = vec![MarkerOut::default(); cal.reference.len()];
        let anchored = out.clone();
        let scratch = CheckScratch {
            jumps: Vec::with_capacity(cal.reference.len()),
            pair_err: Vec::with_capacity(cal.neighbors.len()),
            pair_residual: Vec::with_capacity(cal.neighbors.len()),
        };
        let contact_out = ContactOut {
            sums: ContactSums::default(),
            mask: vec![0; cal.contact.params.mask_words as usize],
        };
        let slip_scratch = SlipScratch::new(cal.reference.len());
        let integrity = IntegrityCheck::new(
            &cal.contact.reference_rgb,
            cal.params.input_width,
            cal.params.input_height,
            cal.spacing_px,
            cal.params.downscale,
        );
        let contact_state = ContactState::with_cells(
            (cal.contact.params.cells_x * cal.contact.params.cells_y) as usize,
        );
        Ok(Self {
            cal,
            engine,
            notice,
            track_sequence: config.track_sequence,
            pred,
            out,
            anchored,
            scratch,
            batch_out: Vec::new(),
            batch_sums: Vec::new(),
            batch_timings: Vec::new(),
            contact_out,
            batch_contact: Vec::new(),
            contact_state,
            slip_scratch,
            integrity,
            integrity_report: IntegrityReport::default(),
            next_index: 0,
        })
    }

    /// Calibrates from a reference image.
    pub fn from_image(reference: &image::RgbImage, config: &TrackerConfig) -> Result<Self> {
        Self::new(
            reference.width(),
            reference.height(),
            reference.as_raw(),
            config,
        )
    }

    /// What the image check ([`crate::integrity`]) found in the last frame processed (the
    /// last of a batch): the numbers behind the `mirrored` and `image_damaged` flags.
    pub fn last_integrity(&self) -> IntegrityReport {
        self.integrity_report
    }

    /// The calibration found in the reference frame.
    pub fn calibration(&self) -> &Calibration {
        &self.cal
    }

    /// The backend running the frames.
    pub fn backend(&self) -> BackendKind {
        self.engine.kind()
    }

    /// Why [`BackendChoice::Auto`] runs the CPU backend (the GPU error), if it does. The library
    /// never prints: a program shows this to its user.
    pub fn backend_notice(&self) -> Option<&str> {
        self.notice.as_deref()
    }

    /// Name of the GPU adapter, when the GPU backend runs the frames.
    pub fn adapter_name(&self) -> Option<&str> {
        self.engine.adapter_name()
    }

    /// GPU resources created so far by this tracker's context (GPU backend only).
    #[cfg(feature = "gpu")]
    pub fn gpu_counters(&self) -> Option<crate::gpu::GpuCounters> {
        self.engine.gpu_counters()
    }

    /// The width and height every frame must have (the reference's), px. Load frames with
    /// `tacflow_io::load_rgb_expecting` and this size, so a wrong-sized file is refused
    /// from its header.
    pub fn frame_size(&self) -> (u32, u32) {
        (self.cal.params.input_width, self.cal.params.input_height)
    }

    /// Number of reference markers.
    pub fn marker_count(&self) -> usize {
        self.cal.reference.len()
    }

    /// Forgets the sequence: the next frame is matched against the reference alone.
    pub fn reset_tracking(&mut self) {
        self.pred.copy_from_slice(&self.cal.reference);
        self.contact_state.reset();
        self.next_index = 0;
    }

    /// Processes one frame.
    pub fn process(&mut self, frame: &image::RgbImage) -> Result<TactileFrame> {
        let mut out = TactileFrame::default();
        self.process_into(frame.width(), frame.height(), frame.as_raw(), &mut out)?;
        Ok(out)
    }

    /// Processes one RGB8 frame into `out`, reusing its marker list (no allocation once it has
    /// held this tracker's markers). On error `out` and the tracking state are left unchanged.
    pub fn process_into(
        &mut self,
        width: u32,
        height: u32,
        rgb: &[u8],
        out: &mut TactileFrame,
    ) -> Result<()> {
        self.check_frame_size(width, height)?;
        check_buffer(width, height, rgb)?;
        let t0 = Instant::now();
        let mut timings = StageTimings::default();
        if !self.track_sequence {
            self.pred.copy_from_slice(&self.cal.reference);
        }
        // On error nothing was written: the markers, the prediction and `out` are untouched.
        let mut sums = self.engine.run(
            &self.cal,
            rgb,
            &self.pred,
            &mut self.out,
            &mut self.contact_out,
            &mut timings,
        )?;
        let spacing = self.cal.params.spacing;
        let n = self.out.len();
        let check = agreement(&self.cal, &self.out, &self.pred, &mut self.scratch);
        let mut flags = frame_flags(&sums, &check, n, spacing, self.track_sequence);
        if self.track_sequence && !flags.is_clear() {
            // Matched from the last trusted frame, the result is not good: match again anchored
            // on the reference, as a fresh tracker would, and keep that when it is clear (or
            // unslipped with more markers). The anchored match is not judged by its distance
            // from the reference: that is the gel's displacement.
            let reference = &self.cal.reference;
            let mut t2 = StageTimings::default();
            let sums2 =
                self.engine
                    .rematch(&self.cal, rgb, reference, &mut self.anchored, &mut t2)?;
            let check2 = agreement(&self.cal, &self.anchored, reference, &mut self.scratch);
            let flags2 = frame_flags(&sums2, &check2, n, spacing, false);
            timings.preprocess_ms += t2.preprocess_ms;
            timings.detect_ms += t2.detect_ms;
            timings.match_ms += t2.match_ms;
            timings.field_ms += t2.field_ms;
            if flags2.is_clear() || (!flags2.tracking_lost && sums2.matched > sums.matched) {
                std::mem::swap(&mut self.out, &mut self.anchored);
                sums = sums2;
                flags = flags2;
            }
        }
        flags.shading_changed = contact::shading_changed(&self.contact_out.sums);
        flags.faint_dots = faint_dots(&sums, &self.cal);
        self.integrity_report = self.integrity.check(rgb);
        flags.mirrored = self.integrity_report.mirrored;
        flags.image_damaged = self.integrity_report.damaged;

        // Next prediction: where each marker is now, when every check passed; otherwise the last
        // trusted frame stays the prediction, so a bad frame cannot drag the assignment away.
        if self.track_sequence && flags.is_clear() {
            for (p, m) in self.pred.iter_mut().zip(&self.out) {
                *p = [m.x, m.y];
            }
        }

        contact::analyse(
            &self.cal,
            &self.contact_out,
            &self.out,
            &flags,
            self.track_sequence.then_some(&mut self.contact_state),
            &mut self.slip_scratch,
            &mut out.contact,
        );
        timings.total_ms = crate::timing::ms(t0.elapsed());
        fill_frame(
            &self.cal,
            &*self.engine,
            &self.out,
            &sums,
            flags,
            timings,
            self.next_index,
            out,
        );
        self.next_index += 1;
        Ok(())
    }

    /// `FrameSize` unless a frame of `width` x `height` px has the reference's size.
    fn check_frame_size(&self, width: u32, height: u32) -> Result<()> {
        let p = &self.cal.params;
        if width != p.input_width || height != p.input_height {
            return Err(TacflowError::FrameSize {
                got_width: width,
                got_height: height,
                want_width: p.input_width,
                want_height: p.input_height,
            });
        }
        Ok(())
    }

    /// Processes a batch of RGB8 frames (each `width` x `height`, row-major, 3 bytes a pixel;
    /// `Vec<u8>`, `&[u8]` or [`image::RgbImage`]) into `out`, one [`TactileFrame`] per frame
    /// in order (`out` is resized to the batch, reusing its frames). Each result equals
    /// [`MarkerTracker::process_into`] on the same frames in the same order, except for
    /// `timings`: every frame of a batch gets the batch's wall time divided by its length as
    /// `total_ms` (the GPU does not time frames of one submission one by one).
    ///
    /// What is batched:
    /// - Lone frames (`track_sequence: false`): every frame is matched against the reference,
    ///   so no frame needs another's result. The GPU backend runs the whole batch in one
    ///   submission and one readback per batch capacity (32 frames at 320 x 240, see
    ///   `tacflow::default_batch_capacity`); this is where batching pays (see the batch
    ///   rows of docs/benchmarks.md). The CPU backend runs them one by one.
    /// - Sequences (`track_sequence: true`): frame k is matched from the positions of the last
    ///   frame that passed every check, and whether frame k - 1 passed is decided on the host
    ///   after its readback (the slip, jump and foreign-pattern checks, and a second match
    ///   anchored on the reference when it failed). Frame k's submission cannot be encoded
    ///   before frame k - 1 is read back, so a sequence batch runs its frames one after the
    ///   other, one submission each: the same results and the same cost as calling
    ///   [`MarkerTracker::process_into`] in a loop. Predicting a whole batch from the frame
    ///   before it would be faster but would track differently (and slip more under fast
    ///   motion); tacflow does not do it silently.
    ///
    /// Errors: a frame of the wrong size fails the batch before anything runs, leaving `out`
    /// and the tracking state unchanged. A backend error in a lone-frame batch leaves them
    /// unchanged too; in a sequence batch, the frames before the failing one are processed
    /// (and `out` holds them, truncated to their number).
    pub fn process_batch<F: std::ops::Deref<Target = [u8]>>(
        &mut self,
        width: u32,
        height: u32,
        frames: &[F],
        out: &mut Vec<TactileFrame>,
    ) -> Result<()> {
        self.check_frame_size(width, height)?;
        for f in frames {
            check_buffer(width, height, f)?;
        }
        let n = frames.len();
        if n > out.len() {
            out.resize_with(n, TactileFrame::default);
        }
        if self.track_sequence {
            for (k, f) in frames.iter().enumerate() {
                if let Err(e) = self.process_into(width, height, f, &mut out[k]) {
                    out.truncate(k);
                    return Err(e);
                }
            }
            out.truncate(n);
            return Ok(());
        }
        let t0 = Instant::now();
        let m = self.cal.reference.len();
        self.batch_out.resize(n * m, MarkerOut::default());
        self.batch_sums.resize(n, FrameSums::default());
        self.batch_timings.resize(n, StageTimings::default());
        self.batch_contact.resize(n, self.contact_out.clone());
        // Lone frames: the prediction is the reference, for every frame.
        self.engine.run_batch(
            &self.cal,
            &frames,
            &self.cal.reference,
            &mut self.batch_out[..n * m],
            &mut self.batch_sums[..n],
            &mut self.batch_contact[..n],
            &mut self.batch_timings[..n],
        )?;
        let share_ms = crate::timing::ms(t0.elapsed()) / n.max(1) as f64;
        let spacing = self.cal.params.spacing;
        for (k, frame) in out.iter_mut().enumerate().take(n) {
            let markers = &self.batch_out[k * m..(k + 1) * m];
            let check = agreement(&self.cal, markers, &self.cal.reference, &mut self.scratch);
            let sums = self.batch_sums[k];
            let mut flags = frame_flags(&sums, &check, m, spacing, false);
            let raw = &self.batch_contact[k];
            flags.shading_changed = contact::shading_changed(&raw.sums);
            flags.faint_dots = faint_dots(&sums, &self.cal);
            self.integrity_report = self.integrity.check(&frames[k]);
            flags.mirrored = self.integrity_report.mirrored;
            flags.image_damaged = self.integrity_report.damaged;
            // Lone frames: no hysteresis, no slide against the gel.
            contact::analyse(
                &self.cal,
                raw,
                markers,
                &flags,
                None,
                &mut self.slip_scratch,
                &mut frame.contact,
            );
            let mut timings = self.batch_timings[k];
            timings.total_ms = share_ms;
            fill_frame(
                &self.cal,
                &*self.engine,
                markers,
                &sums,
                flags,
                timings,
                self.next_index,
                frame,
            );
            self.next_index += 1;
        }
        out.truncate(n);
        Ok(())
    }
}

/// Writes one frame's result into `out` (reusing its marker list): the backend's markers and
/// sums (working px) in input px and the sensor frame, with the flags and timings.
#[allow(clippy::too_many_arguments)]
fn fill_frame(
    cal: &Calibration,
    engine: &dyn Backend,
    markers: &[MarkerOut],
    sums: &FrameSums,
    flags: FrameFlags,
    timings: StageTimings,
    index: u64,
    out: &mut TactileFrame,
) {
    let n = markers.len();
    let f = cal.params.downscale as f32;
    out.markers.clear();
    out.markers.extend(markers.iter().enumerate().map(|(i, m)| {
        let r = cal.reference[i];
        let field = m.field_valid != 0;
        Marker {
            reference_px: [cal.to_input(r[0]), cal.to_input(r[1])],
            position_px: [cal.to_input(m.x), cal.to_input(m.y)],
            displacement_px: [(m.x - r[0]) * f, -(m.y - r[1]) * f],
            state: match m.state {
                state::MATCHED => MarkerState::Matched,
                state::INFERRED => MarkerState::Inferred,
                _ => MarkerState::Missing,
            },
            edge: cal.edge[i],
            curl: field.then_some(m.curl),
            divergence: field.then_some(m.divergence),
        }
    }));
    out.index = index;
    out.markers_reference = n;
    out.markers_detected = sums.dots_valid as usize;
    out.candidates = sums.candidates as usize;
    out.dot_overflow = sums.dot_overflow as usize;
    out.matched = sums.matched as usize;
    out.inferred = sums.inferred as usize;
    out.missing = n - out.matched - out.inferred;
    out.field_markers = sums.field_valid as usize;
    out.mean_displacement_px = (sums.matched > 0).then_some([sums.mean_ux * f, -sums.mean_uy * f]);
    out.curl = (sums.field_valid > 0).then_some(sums.mean_curl);
    out.divergence = (sums.field_valid > 0).then_some(sums.mean_divergence);
    out.flags = flags;
    out.timings = timings;
    out.backend = Some(engine.kind());
    match engine.adapter_name() {
        None => out.adapter = None,
        // Allocates only when the name changes (the first frame of an output).
        Some(name) if out.adapter.as_deref() != Some(name) => out.adapter = Some(name.to_owned()),
        Some(_) => {}
    }
}

/// Opens the backend `choice` asks for: the backend, and for `Auto` on the CPU the reason.
fn open_backend(
    choice: BackendChoice,
    cal: &Calibration,
) -> Result<(Box<dyn Backend>, Option<String>)> {
    let cpu = || -> Box<dyn Backend> { Box::new(CpuPipeline::new(cal)) };
    match choice {
        BackendChoice::Cpu => Ok((cpu(), None)),
        BackendChoice::Gpu => Ok((open_gpu(cal, false)?, None)),
        BackendChoice::Auto => match open_gpu(cal, true) {
            Ok(gpu) => Ok((gpu, None)),
            Err(e) => Ok((
                cpu(),
                Some(format!(
                    "GPU backend unavailable ({e}); using the CPU backend"
                )),
            )),
        },
    }
}

/// Opens the GPU backend; `hardware_only` refuses a software adapter that was not named.
#[cfg(feature = "gpu")]
fn open_gpu(cal: &Calibration, hardware_only: bool) -> Result<Box<dyn Backend>> {
    use crate::gpu::{AdapterPolicy, GpuContext, GpuPipeline};
    let policy = if hardware_only {
        AdapterPolicy::HardwareUnlessNamed
    } else {
        AdapterPolicy::Any
    };
    let ctx = std::sync::Arc::new(GpuContext::open(policy)?);
    Ok(Box::new(GpuPipeline::with_context(ctx, cal)?))
}

#[cfg(not(feature = "gpu"))]
fn open_gpu(_cal: &Calibration, _hardware_only: bool) -> Result<Box<dyn Backend>> {
    Err(TacflowError::NoAdapter(
        "tacflow was built without its `gpu` feature".into(),
    ))
}
