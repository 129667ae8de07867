//! The CPU backend, [`CpuPipeline`]: the CPU twins of the WGSL stages (the modules beside
//! this one) run on one frame in [`Stage::ALL`]'s order, every buffer made once. The twin of
//! the GPU backend's orchestration, `src/gpu/pipeline.rs`.

use std::time::Instant;

use super::{contact, detect, field, match_dots, preprocess, reduce};
use crate::backend::Backend;
use crate::calibrate::Calibration;
use crate::error::Result;
use crate::params::{ContactOut, Dot, FrameSums, MarkerOut};
use crate::stage::Stage;
use crate::tactile::BackendKind;
use crate::timing::{ms, StageTimings};

/// The CPU backend: every buffer is allocated once, so a steady-state frame allocates nothing.
#[derive(Debug, Clone)]
pub struct CpuPipeline {
    /// Preprocess images of the last frame (darkness, smoothed darkness, ...).
    pub(crate) pre: preprocess::PreprocessBuffers,
    /// Candidate pixels of the last frame, raster indices in raster order.
    pub(crate) candidates: Vec<u32>,
    /// Dots of the last frame, accepted and rejected (contrast 0), working px.
    pub(crate) dots: Vec<Dot>,
    /// Match state of the last frame (assignment, pass-2 predictions, affine model).
    pub(crate) matching: match_dots::MatchBuffers,
    /// Candidate and dot counts of the last frame.
    detected: DetectedCounts,
    /// Contact cells of the last frame.
    pub(crate) contact: contact::ContactBuffers,
    /// The contact stage's sums of the last frame.
    contact_sums: crate::params::ContactSums,
}

impl CpuPipeline {
    /// Sizes every buffer for the calibration's frame size and marker count.
    pub fn new(cal: &Calibration) -> Self {
        let p = &cal.params;
        let cap = p.dot_capacity as usize;
        Self {
            pre: preprocess::PreprocessBuffers::new(p),
            candidates: Vec::with_capacity(cap),
            dots: Vec::with_capacity(cap),
            matching: match_dots::MatchBuffers::new(cal.reference.len(), cap),
            detected: DetectedCounts::default(),
            contact: contact::ContactBuffers::new(
                p,
                &cal.contact.params,
                &cal.contact.reference_dots,
                &cal.contact.reference_rgb,
            ),
            contact_sums: Default::default(),
        }
    }

    /// Runs all stages on one RGB8 frame (already checked for size). `pred` is one prediction per
    /// marker in working px; `out` receives one [`MarkerOut`] per marker, `contact` the
    /// contact stage's sums and mask. Infallible: every buffer was sized at construction.
    pub fn run_frame(
        &mut self,
        cal: &Calibration,
        rgb: &[u8],
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        contact: &mut ContactOut,
        timings: &mut StageTimings,
    ) -> FrameSums {
        let sums = self.run_stages(Stage::Preprocess, Stage::LAST, cal, rgb, pred, out, timings);
        contact.sums = self.contact_sums;
        contact.mask.clear();
        contact.mask.extend_from_slice(&self.contact.mask);
        sums
    }

    /// Runs the stages from `first` to `last`, in [`Stage::ALL`]'s order, each timed into
    /// `timings` (the fields of the other stages are left alone). From [`Stage::Match`] to
    /// [`Stage::Reduce`], `rgb` is not read: the match runs on the dots of the last frame that
    /// was detected.
    #[allow(clippy::too_many_arguments)]
    fn run_stages(
        &mut self,
        first: Stage,
        last: Stage,
        cal: &Calibration,
        rgb: &[u8],
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        timings: &mut StageTimings,
    ) -> FrameSums {
        let p = &cal.params;
        let mut sums = FrameSums::default();
        for stage in Stage::range(first, last) {
            timings.reset(stage);
        }
        for stage in Stage::range(first, last) {
            let t = Instant::now();
            match stage {
                Stage::Preprocess => {
                    preprocess::preprocess(p, &cal.weights, rgb, &mut self.pre);
                }
                Stage::Detect => {
                    let counts = detect::find_candidates(p, &self.pre.smooth, &mut self.candidates);
                    let valid = detect::measure_dots(
                        p,
                        &self.pre.darkness,
                        &self.pre.smooth,
                        &self.candidates,
                        &mut self.dots,
                    );
                    self.detected = DetectedCounts {
                        candidates: counts.found,
                        dot_overflow: counts.overflow,
                        dots_valid: valid,
                    };
                }
                Stage::Match => {
                    let lattice = match_dots::Lattice {
                        neighbors: &cal.neighbors,
                        stride: p.neighbor_stride as usize,
                        spacing: p.spacing,
                    };
                    match_dots::match_dots(
                        p.match_radius,
                        &lattice,
                        pred,
                        &self.dots,
                        &mut self.matching,
                    );
                }
                Stage::Field => field::field(
                    p.neighbor_stride as usize,
                    &cal.reference,
                    &cal.neighbors,
                    &self.dots,
                    &self.matching.assign,
                    &self.matching.pred2,
                    out,
                ),
                Stage::Reduce => {
                    sums = reduce::reduce(&cal.reference, out);
                    sums.candidates = self.detected.candidates;
                    sums.dot_overflow = self.detected.dot_overflow;
                    sums.dots_valid = self.detected.dots_valid;
                    sums.mean_dot_contrast = reduce::mean_dot_contrast(&self.dots);
                }
                Stage::Contact => {
                    let c = &cal.contact;
                    self.contact_sums =
                        contact::contact(&c.params, rgb, &self.pre.smooth, &mut self.contact);
                }
            }
            timings.add(stage, ms(t.elapsed()));
        }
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
        contact: &mut ContactOut,
        timings: &mut StageTimings,
    ) -> Result<FrameSums> {
        Ok(self.run_frame(cal, rgb, pred, out, contact, timings))
    }

    fn rematch(
        &mut self,
        cal: &Calibration,
        _rgb: &[u8],
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        timings: &mut StageTimings,
    ) -> Result<FrameSums> {
        Ok(self.run_stages(Stage::Match, Stage::Reduce, cal, &[], pred, out, timings))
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
        let mut contact = ContactOut::default();
        cpu.run_frame(&cal, frame.as_raw(), &off, &mut first, &mut contact, &mut t);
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
        let sums = fresh.run_frame(
            &cal,
            frame.as_raw(),
            &cal.reference,
            &mut full,
            &mut contact,
            &mut t,
        );
        // Bytes, so that NaN fields (a missing marker's) compare too.
        assert!(bytemuck::bytes_of(&rematched) == bytemuck::bytes_of(&sums));
        let bytes = |m: &[MarkerOut]| bytemuck::cast_slice::<MarkerOut, u8>(m).to_vec();
        assert!(bytes(&again) == bytes(&full));
        assert!(sums.matched > 0 && sums.dots_valid > 0, "{sums:?}");
    }
}
