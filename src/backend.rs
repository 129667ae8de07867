//! The seam between [`crate::MarkerTracker`] and its backends: one trait that the CPU backend
//! ([`CpuPipeline`], the CPU twins of `src/cpu/`) and the GPU backend
//! ([`crate::gpu::GpuPipeline`], the WGSL stages) implement. The tracker holds a
//! `Box<dyn Backend>` and never asks which one it has beyond [`Backend::kind`].

use std::time::Instant;

use crate::calibrate::Calibration;
use crate::cpu;
use crate::error::Result;
use crate::params::{Dot, FrameSums, MarkerOut};
use crate::timing::{ms, StageTimings};
use crate::tracker::BackendKind;

/// What a backend does for the tracker: run every stage on one frame.
pub trait Backend: Send {
    /// Which backend this is.
    fn kind(&self) -> BackendKind;

    /// Runs all stages on one RGB8 frame (already checked for size). `pred` holds one
    /// prediction per marker (working px), `out` receives one [`MarkerOut`] per marker; on
    /// error `out` is left unchanged.
    fn run(
        &mut self,
        cal: &Calibration,
        rgb: &[u8],
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        timings: &mut StageTimings,
    ) -> Result<FrameSums>;

    /// Matches the frame of the last [`Backend::run`] (`rgb`, the same frame) again from other
    /// predictions `pred`, as [`Backend::run`] on it would: the tracker's second try, anchored on
    /// the reference, after a frame matched from the last one fails its checks. Both backends
    /// keep the frame's dots and run only the match, field and reduce stages again; the
    /// default runs every stage.
    fn rematch(
        &mut self,
        cal: &Calibration,
        rgb: &[u8],
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        timings: &mut StageTimings,
    ) -> Result<FrameSums> {
        self.run(cal, rgb, pred, out, timings)
    }

    /// Runs all stages on every frame of `frames` (each already checked for size), all with the
    /// same predictions `pred` (one per marker, working px): frame k's [`MarkerOut`]s go to
    /// `out[k * markers..(k + 1) * markers]`, its sums to `sums[k]`, its stage times to
    /// `timings[k]`. The results equal [`Backend::run`] on each frame. The CPU backend runs
    /// the frames one by one; the GPU backend submits them in batches. On error `out`, `sums`
    /// and `timings` may hold some of the frames.
    fn run_batch(
        &mut self,
        cal: &Calibration,
        frames: &dyn BatchFrames,
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        sums: &mut [FrameSums],
        timings: &mut [StageTimings],
    ) -> Result<()> {
        let m = pred.len();
        for (k, ((o, s), t)) in out
            .chunks_exact_mut(m)
            .zip(sums.iter_mut())
            .zip(timings.iter_mut())
            .enumerate()
            .take(frames.count())
        {
            *s = self.run(cal, frames.frame(k), pred, o, t)?;
        }
        Ok(())
    }

    /// Name of the adapter that runs the frames (GPU backends only).
    fn adapter_name(&self) -> Option<&str> {
        None
    }

    /// GPU resources created so far (GPU backends only).
    #[cfg(feature = "gpu")]
    fn gpu_counters(&self) -> Option<crate::gpu::GpuCounters> {
        None
    }
}

/// The frames of a batch, by index: RGB8 bytes, row-major, 3 bytes a pixel. Object-safe, so
/// that [`Backend`] stays a trait object; implemented for slices of anything that is bytes
/// (`Vec<u8>`, `&[u8]`, [`image::RgbImage`]).
pub trait BatchFrames {
    /// Number of frames.
    fn count(&self) -> usize;
    /// Frame `k` (0 to `count() - 1`).
    fn frame(&self, k: usize) -> &[u8];
}

impl<F: std::ops::Deref<Target = [u8]>> BatchFrames for &[F] {
    fn count(&self) -> usize {
        self.len()
    }
    fn frame(&self, k: usize) -> &[u8] {
        &self[k]
    }
}

/// The CPU backend: every buffer is allocated once, so a steady-state frame allocates nothing.
#[derive(Debug, Clone)]
pub struct CpuPipeline {
    /// Preprocess images of the last frame (darkness, smoothed darkness, ...).
    pub(crate) pre: cpu::preprocess::PreprocessBuffers,
    /// Candidate pixels of the last frame, raster indices in raster order.
    pub(crate) candidates: Vec<u32>,
    /// Dots of the last frame, accepted and rejected (contrast 0), working px.
    pub(crate) dots: Vec<Dot>,
    /// Match state of the last frame (assignment, pass-2 predictions, affine model).
    pub(crate) matching: cpu::match_dots::MatchBuffers,
    /// Candidate and dot counts of the last frame.
    detected: DetectedCounts,
}

impl CpuPipeline {
    /// Sizes every buffer for the calibration's frame size and marker count.
    pub fn new(cal: &Calibration) -> Self {
        let p = &cal.params;
        let cap = p.dot_capacity as usize;
        Self {
            pre: cpu::preprocess::PreprocessBuffers::new(p),
            candidates: Vec::with_capacity(cap),
            dots: Vec::with_capacity(cap),
            matching: cpu::match_dots::MatchBuffers::new(cal.reference.len(), cap),
            detected: DetectedCounts::default(),
        }
    }

    /// Runs all stages on one RGB8 frame (already checked for size). `pred` is one prediction per
    /// marker in working px; `out` receives one [`MarkerOut`] per marker. Infallible: every
    /// buffer was sized at construction.
    pub fn run_frame(
        &mut self,
        cal: &Calibration,
        rgb: &[u8],
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        timings: &mut StageTimings,
    ) -> FrameSums {
        let p = &cal.params;
        let t0 = Instant::now();
        cpu::preprocess::preprocess(p, &cal.weights, rgb, &mut self.pre);
        let t1 = Instant::now();
        let counts = cpu::detect::find_candidates(p, &self.pre.smooth, &mut self.candidates);
        let valid = cpu::detect::measure_dots(
            p,
            &self.pre.darkness,
            &self.pre.smooth,
            &self.candidates,
            &mut self.dots,
        );
        let t2 = Instant::now();
        self.detected = DetectedCounts {
            candidates: counts.found,
            dot_overflow: counts.overflow,
            dots_valid: valid,
        };
        timings.preprocess_ms = ms(t1 - t0);
        timings.detect_ms = ms(t2 - t1);
        self.match_frame(cal, pred, out, timings)
    }

    /// The match, field and reduce stages on the dots of the last [`CpuPipeline::run_frame`].
    fn match_frame(
        &mut self,
        cal: &Calibration,
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        timings: &mut StageTimings,
    ) -> FrameSums {
        let p = &cal.params;
        let t2 = Instant::now();
        cpu::match_dots::match_dots(p.match_radius, pred, &self.dots, &mut self.matching);
        let t3 = Instant::now();
        cpu::field::field(
            p.neighbor_stride as usize,
            &cal.reference,
            &cal.neighbors,
            &self.dots,
            &self.matching.assign,
            &self.matching.pred2,
            out,
        );
        let mut sums = cpu::reduce::reduce(&cal.reference, out);
        let t4 = Instant::now();
        sums.candidates = self.detected.candidates;
        sums.dot_overflow = self.detected.dot_overflow;
        sums.dots_valid = self.detected.dots_valid;
        timings.match_ms = ms(t3 - t2);
        timings.field_ms = ms(t4 - t3);
        sums
    }
}

/// The detect stage's counts of the last frame, which a second match of it reports again.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct DetectedCounts {
    candidates: u32,
    dot_overflow: u32,
    dots_valid: u32,
}

impl Backend for CpuPipeline {
    fn kind(&self) -> BackendKind {
        BackendKind::Cpu
    }

    fn run(
        &mut self,
        cal: &Calibration,
        rgb: &[u8],
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        timings: &mut StageTimings,
    ) -> Result<FrameSums> {
        Ok(self.run_frame(cal, rgb, pred, out, timings))
    }

    fn rematch(
        &mut self,
        cal: &Calibration,
        _rgb: &[u8],
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        timings: &mut StageTimings,
    ) -> Result<FrameSums> {
        Ok(self.match_frame(cal, pred, out, timings))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibrate::CalibrationConfig;
    use crate::synth::{press_twist_slide, SyntheticGel};

    /// The tracker's second try matches the same frame from other predictions: the CPU keeps
    /// the frame's dots, and its result must equal a full run of that frame from them.
    #[test]
    fn a_rematch_equals_a_full_run_from_the_same_predictions() {
        let gel = SyntheticGel::default();
        let reference = gel.render(0, |_, _| (0.0, 0.0));
        let cal = Calibration::from_reference(
            gel.width,
            gel.height,
            reference.as_raw(),
            &CalibrationConfig::default(),
        )
        .expect("calibration");
        let frame = gel.render(
            3,
            press_twist_slide(2, 4, gel.width as f64, gel.height as f64),
        );
        let n = cal.reference.len();
        // Predictions a quarter spacing off: the first match, as after a bad frame.
        let shift = 0.25 * cal.params.spacing;
        let off: Vec<[f32; 2]> = cal.reference.iter().map(|r| [r[0] + shift, r[1]]).collect();
        let mut cpu = CpuPipeline::new(&cal);
        let mut t = StageTimings::default();
        let mut first = vec![MarkerOut::default(); n];
        cpu.run_frame(&cal, frame.as_raw(), &off, &mut first, &mut t);
        let mut again = vec![MarkerOut::default(); n];
        let mut t = StageTimings::default();
        let rematched = cpu
            .rematch(&cal, frame.as_raw(), &cal.reference, &mut again, &mut t)
            .expect("rematch");
        assert_eq!(
            (t.preprocess_ms, t.detect_ms),
            (0.0, 0.0),
            "stages run again"
        );
        let mut fresh = CpuPipeline::new(&cal);
        let mut full = vec![MarkerOut::default(); n];
        let sums = fresh.run_frame(&cal, frame.as_raw(), &cal.reference, &mut full, &mut t);
        // Bytes, so that NaN fields (a missing marker's) compare too.
        assert!(bytemuck::bytes_of(&rematched) == bytemuck::bytes_of(&sums));
        let bytes = |m: &[MarkerOut]| bytemuck::cast_slice::<MarkerOut, u8>(m).to_vec();
        assert!(bytes(&again) == bytes(&full));
        assert!(sums.matched > 0 && sums.dots_valid > 0, "{sums:?}");
    }
}
