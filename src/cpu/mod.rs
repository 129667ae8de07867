//! The CPU twins of the WGSL stages, and the CPU backend built from them.
//!
//! Each module here has the name of a shader in `shaders/` and reads like it: the same passes,
//! the same arithmetic in f32, the same tie-breaking. The twins are the oracle of the GPU tests
//! and the `cpu` backend for machines without a GPU.

pub mod detect;
pub mod field;
pub mod match_dots;
pub mod preprocess;
pub mod reduce;

use std::time::Instant;

use crate::calibrate::Calibration;
use crate::params::{Dot, FrameSums, MarkerOut};
use crate::tracker::StageTimings;

/// The CPU backend: every buffer is allocated once, so a steady-state frame allocates nothing.
#[derive(Debug, Clone)]
pub struct CpuPipeline {
    pre: preprocess::PreprocessBuffers,
    candidates: Vec<u32>,
    dots: Vec<Dot>,
    matching: match_dots::MatchBuffers,
}

impl CpuPipeline {
    pub fn new(cal: &Calibration) -> Self {
        let p = &cal.params;
        let cap = p.dot_capacity as usize;
        Self {
            pre: preprocess::PreprocessBuffers::new(p),
            candidates: Vec::with_capacity(cap),
            dots: Vec::with_capacity(cap),
            matching: match_dots::MatchBuffers::new(cal.reference.len(), cap),
        }
    }

    /// Runs all stages on one RGB8 frame (already checked for size). `pred` is one prediction per
    /// marker in working px; `out` receives one [`MarkerOut`] per marker.
    pub fn run(
        &mut self,
        cal: &Calibration,
        rgb: &[u8],
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        timings: &mut StageTimings,
    ) -> FrameSums {
        let p = &cal.params;
        let t0 = Instant::now();
        preprocess::preprocess(p, &cal.weights, rgb, &mut self.pre);
        let t1 = Instant::now();
        let counts = detect::find_candidates(p, &self.pre.smooth, &mut self.candidates);
        let valid = detect::measure_dots(
            p,
            &self.pre.darkness,
            &self.pre.smooth,
            &self.candidates,
            &mut self.dots,
        );
        let t2 = Instant::now();
        match_dots::match_dots(p.match_radius, pred, &self.dots, &mut self.matching);
        let t3 = Instant::now();
        field::field(
            p.neighbor_stride as usize,
            &cal.reference,
            &cal.neighbors,
            &self.dots,
            &self.matching.assign,
            &self.matching.pred2,
            out,
        );
        let mut sums = reduce::reduce(&cal.reference, out);
        let t4 = Instant::now();
        sums.candidates = counts.found;
        sums.dot_overflow = counts.overflow;
        sums.dots_valid = valid;
        timings.preprocess_ms = ms(t1 - t0);
        timings.detect_ms = ms(t2 - t1);
        timings.match_ms = ms(t3 - t2);
        timings.field_ms = ms(t4 - t3);
        sums
    }

    /// The darkness image of the last frame (working px, intensity levels), for diagnostics.
    pub fn darkness(&self) -> &[f32] {
        &self.pre.darkness
    }

    /// The dots of the last frame, accepted and rejected (contrast 0), working px.
    pub fn dots(&self) -> &[Dot] {
        &self.dots
    }
}

pub(crate) fn ms(d: std::time::Duration) -> f64 {
    d.as_secs_f64() * 1e3
}
