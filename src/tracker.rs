//! [`MarkerTracker`]: the public entry point of the tactile pipeline.
//!
//! # Units and sign conventions
//! - Image coordinates: x right, y down, pixels of the *input* frame, pixel centres at integers.
//!   Marker positions ([`Marker::reference_px`], [`Marker::position_px`]) use them.
//! - Tactile features use the sensor frame: x right, z up (the image y axis flipped).
//!   [`Marker::displacement_px`] and [`TactileFrame::mean_displacement_px`] are `[dx, dz]` in px.
//! - Curl = dAz/dx - dAx/dz and divergence = dAx/dx + dAz/dz of the displacement field A in the
//!   sensor frame, dimensionless (px per px). A counter-clockwise rotation of the marker pattern
//!   as displayed by a small angle theta (rad) gives curl about +2 theta and divergence about 0;
//!   a uniform dilation by s gives divergence about 2 s.
//!
//! # Sequences and lone frames
//! With [`TrackerConfig::track_sequence`] (the default) each frame is matched around the
//! markers' positions in the *previous* frame; without it (`--no-tracking`), around their
//! reference positions, every frame on its own. Both find the same result while a marker's
//! displacement from its prediction stays well inside the match radius (0.4 lattice spacings,
//! [`crate::CalibrationConfig::match_radius_spacings`]):
//! - **Track a sequence** when you feed *every* frame of a camera stream in order: markers are
//!   followed through slides of several spacings, which a lone frame cannot match. On the
//!   GelSight Mini sample (219 frames, 30.6 px spacing) both modes agree on frames 0-192; on
//!   frames 193-203, a slide at its largest, lone frames match one marker fewer and their Curl
//!   differs by up to 0.014 (frame 196: -0.0219 lone, -0.0076 tracked).
//! - **Use lone frames** for frames that are not consecutive: a sampled subset, a camera that
//!   drops frames under load, images from different presses. Skipping frames in sequence mode
//!   makes the prediction stale: frame 100 tracked after frames 0, 60 and 80 only has 68 matched
//!   markers and 2 inferred, Curl -0.0155, where the full sequence (and frame 100 alone) has 70
//!   matched, Curl -0.0141: between frames 80 and 100 the mean displacement changed by 8.6 px
//!   (0.28 spacings), single markers' by more, so frame 80's positions are a worse prediction
//!   for frame 100 than the reference.
//!   [`MarkerTracker::reset_tracking`] starts a sequence afresh after a gap.

use std::time::Instant;

use crate::backend::{Backend, CpuPipeline};
use crate::calibrate::{check_buffer, Calibration, CalibrationConfig};
use crate::error::{Result, TacflowError};
use crate::params::{state, MarkerOut};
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
    /// The GPU when an adapter opens, else the CPU; [`MarkerTracker::backend_notice`] says
    /// why the CPU was used.
    Auto,
}

/// The backend that actually ran a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize),
    serde(rename_all = "lowercase")
)]
pub enum BackendKind {
    /// The CPU twins.
    Cpu,
    /// The WGSL stages on a wgpu adapter.
    Gpu,
}

impl BackendKind {
    /// `"cpu"` or `"gpu"`, as in the JSON output.
    pub fn as_str(self) -> &'static str {
        match self {
            BackendKind::Cpu => "cpu",
            BackendKind::Gpu => "gpu",
        }
    }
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

/// Match state of one marker in one frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize),
    serde(rename_all = "lowercase")
)]
pub enum MarkerState {
    /// Matched to a dot detected in this frame.
    Matched,
    /// Not detected; position inferred from the motion of matched lattice neighbours.
    Inferred,
    /// Not detected and nothing to infer from (torn gel, off the edge, occluded).
    Missing,
}

/// One reference marker in one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Marker {
    /// Position in the reference frame, input px, image axes (x right, y down).
    pub reference_px: [f32; 2],
    /// Position in this frame, input px, image axes. For `Missing` markers it is a prediction.
    pub position_px: [f32; 2],
    /// Displacement `[dx, dz]`, input px, sensor frame (x right, z up).
    pub displacement_px: [f32; 2],
    /// Whether the marker was matched, inferred or missing.
    pub state: MarkerState,
    /// The dot touches the image border in the reference (cut dot; its centroid is biased).
    pub edge: bool,
    /// Local curl (dimensionless, sensor frame). `None` when the marker or too few of its
    /// lattice neighbours were matched for a least-squares gradient (a torn or occluded gel, the
    /// frame edge): a number there would be a guess.
    pub curl: Option<f32>,
    /// Local divergence (dimensionless, sensor frame); `None` as for `curl`.
    pub divergence: Option<f32>,
}

/// What is wrong with a frame's result, if anything. A flagged frame still carries every number
/// that could be computed; a controller should not act on it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct FrameFlags {
    /// No marker was matched (black, white, blank or marker-free frame).
    pub no_markers: bool,
    /// Fewer than half of the reference markers were matched (occlusion, tearing, a wrong frame).
    pub low_match: bool,
    /// No marker had enough matched neighbours for curl and divergence.
    pub no_field: bool,
    /// More dot candidates than the dot list holds; some were not considered.
    pub dot_overflow: bool,
}

impl FrameFlags {
    /// True when no flag is set.
    pub fn is_clear(&self) -> bool {
        !(self.no_markers || self.low_match || self.no_field || self.dot_overflow)
    }

    /// The names of the set flags.
    pub fn names(&self) -> Vec<&'static str> {
        let mut v = Vec::new();
        for (on, name) in [
            (self.no_markers, "no_markers"),
            (self.low_match, "low_match"),
            (self.no_field, "no_field"),
            (self.dot_overflow, "dot_overflow"),
        ] {
            if on {
                v.push(name);
            }
        }
        v
    }
}

/// The tactile features of one frame.
#[derive(Clone, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct TactileFrame {
    /// 0-based index of the frame since the tracker was made (or reset).
    pub index: u64,
    /// One entry per reference marker, in the reference's order.
    pub markers: Vec<Marker>,
    /// Markers found in the reference frame.
    pub markers_reference: usize,
    /// Dots accepted by detection in this frame.
    pub markers_detected: usize,
    /// Dot candidates before filtering.
    pub candidates: usize,
    /// Candidates lost to the dot list's capacity.
    pub dot_overflow: usize,
    /// Markers matched to a dot of this frame.
    pub matched: usize,
    /// Markers not detected, placed by their matched neighbours' motion.
    pub inferred: usize,
    /// Markers neither matched nor inferred.
    pub missing: usize,
    /// Markers with a valid local curl and divergence.
    pub field_markers: usize,
    /// Mean displacement of matched markers, `[dx, dz]`, input px, sensor frame.
    pub mean_displacement_px: Option<[f32; 2]>,
    /// Mean curl over markers with a valid field (the paper's Curl), dimensionless. `None` when
    /// no marker had a valid field (see [`FrameFlags::no_field`]): there is no Curl to act on.
    pub curl: Option<f32>,
    /// Mean divergence over markers with a valid field, dimensionless.
    pub divergence: Option<f32>,
    /// What is wrong with this frame, if anything; act only on clear frames.
    pub flags: FrameFlags,
    /// Wall time per stage, ms.
    pub timings: StageTimings,
    /// The backend that ran the frame.
    pub backend: Option<BackendKind>,
    /// Name of the GPU adapter that ran the frame (GPU backend only).
    pub adapter: Option<String>,
}

/// Tracks the markers of one tactile sensor against its reference (no-contact) frame.
///
/// Build it once from the reference frame; call [`MarkerTracker::process`] for every frame.
/// All buffers are made once, so the CPU backend allocates nothing in
/// [`MarkerTracker::process_into`] once the output has been filled once.
pub struct MarkerTracker {
    cal: Calibration,
    engine: Box<dyn Backend>,
    /// Why `Auto` fell back to the CPU, if it did.
    notice: Option<String>,
    track_sequence: bool,
    /// Per-marker prediction for the next frame, working px.
    pred: Vec<[f32; 2]>,
    out: Vec<MarkerOut>,
    next_index: u64,
}

impl MarkerTracker {
    /// Calibrates from an RGB8 reference frame: `width * height * 3` bytes, row-major, 3 bytes a
    /// pixel (R, G, B), rows packed without padding, as most camera APIs deliver a frame (copy
    /// the rows out first when a buffer has a stride). A buffer of another length is a
    /// [`TacflowError::BufferLength`] error; frames go through [`MarkerTracker::process_into`]
    /// the same way.
    ///
    /// ```
    /// use tacflow::{synth::SyntheticGel, MarkerTracker, TactileFrame, TrackerConfig};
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
        let (engine, notice) = open_backend(config.backend, &cal)?;
        let pred = cal.reference.clone();
        let out = vec![MarkerOut::default(); cal.reference.len()];
        Ok(Self {
            cal,
            engine,
            notice,
            track_sequence: config.track_sequence,
            pred,
            out,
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

    /// Number of reference markers.
    pub fn marker_count(&self) -> usize {
        self.cal.reference.len()
    }

    /// Forgets the sequence: the next frame is matched against the reference alone.
    pub fn reset_tracking(&mut self) {
        self.pred.copy_from_slice(&self.cal.reference);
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
        let p = &self.cal.params;
        if width != p.input_width || height != p.input_height {
            return Err(TacflowError::FrameSize {
                got_width: width,
                got_height: height,
                want_width: p.input_width,
                want_height: p.input_height,
            });
        }
        check_buffer(width, height, rgb)?;
        let t0 = Instant::now();
        let mut timings = StageTimings::default();
        if !self.track_sequence {
            self.pred.copy_from_slice(&self.cal.reference);
        }
        // On error nothing was written: the markers, the prediction and `out` are untouched.
        let sums = self
            .engine
            .run(&self.cal, rgb, &self.pred, &mut self.out, &mut timings)?;
        timings.total_ms = crate::timing::ms(t0.elapsed());

        // Next prediction: where each marker is now (a prediction itself when missing).
        if self.track_sequence {
            for (p, m) in self.pred.iter_mut().zip(&self.out) {
                *p = [m.x, m.y];
            }
        }

        let cal = &self.cal;
        let f = cal.params.downscale as f32;
        out.markers.clear();
        out.markers
            .extend(self.out.iter().enumerate().map(|(i, m)| {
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
        let n = self.out.len();
        out.index = self.next_index;
        out.markers_reference = n;
        out.markers_detected = sums.dots_valid as usize;
        out.candidates = sums.candidates as usize;
        out.dot_overflow = sums.dot_overflow as usize;
        out.matched = sums.matched as usize;
        out.inferred = sums.inferred as usize;
        out.missing = n - out.matched - out.inferred;
        out.field_markers = sums.field_valid as usize;
        out.mean_displacement_px =
            (sums.matched > 0).then_some([sums.mean_ux * f, -sums.mean_uy * f]);
        out.curl = (sums.field_valid > 0).then_some(sums.mean_curl);
        out.divergence = (sums.field_valid > 0).then_some(sums.mean_divergence);
        out.flags = FrameFlags {
            no_markers: sums.matched == 0,
            low_match: (sums.matched as usize) * 2 < n,
            no_field: sums.field_valid == 0,
            dot_overflow: sums.dot_overflow > 0,
        };
        out.timings = timings;
        out.backend = Some(self.backend());
        match self.engine.adapter_name() {
            None => out.adapter = None,
            // Allocates only when the name changes (the first frame of an output).
            Some(name) if out.adapter.as_deref() != Some(name) => {
                out.adapter = Some(name.to_owned())
            }
            Some(_) => {}
        }
        self.next_index += 1;
        Ok(())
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
        BackendChoice::Gpu => Ok((open_gpu(cal)?, None)),
        BackendChoice::Auto => match open_gpu(cal) {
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

#[cfg(feature = "gpu")]
fn open_gpu(cal: &Calibration) -> Result<Box<dyn Backend>> {
    Ok(Box::new(crate::gpu::GpuPipeline::new(cal)?))
}

#[cfg(not(feature = "gpu"))]
fn open_gpu(_cal: &Calibration) -> Result<Box<dyn Backend>> {
    Err(TacflowError::NoAdapter(
        "tacflow was built without its `gpu` feature".into(),
    ))
}
