//! Per-stage wall times. Below the tracker and the backends, which both fill them.

use crate::stage::Stage;

/// Wall time of each stage, ms. The GPU backend runs all stages in one submission and does not
/// time them one by one: its per-stage fields are 0 and `total_ms` holds the whole frame
/// (uploads, submission, wait and readback), measured on the host.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct StageTimings {
    /// Background subtraction and smoothing, ms.
    pub preprocess_ms: f64,
    /// Dot candidates and centroids, ms.
    pub detect_ms: f64,
    /// Marker-to-dot matching, ms.
    pub match_ms: f64,
    /// Displacement gradient, curl, divergence and the frame means, ms.
    pub field_ms: f64,
    /// The contact mask and its moments (the shear and slip analysis is in `total_ms` only), ms.
    pub contact_ms: f64,
    /// The whole frame as the caller sees it (checks, stages, conversion of the result), ms.
    pub total_ms: f64,
}

impl StageTimings {
    /// Sets the field of `stage` to 0.
    pub(crate) fn reset(&mut self, stage: Stage) {
        *self.field(stage) = 0.0;
    }

    /// Adds `ms` to the field of `stage` (the field and reduce stages share `field_ms`).
    pub(crate) fn add(&mut self, stage: Stage, ms: f64) {
        *self.field(stage) += ms;
    }

    /// The field that holds `stage`'s time.
    fn field(&mut self, stage: Stage) -> &mut f64 {
        match stage {
            Stage::Preprocess => &mut self.preprocess_ms,
            Stage::Detect => &mut self.detect_ms,
            Stage::Match => &mut self.match_ms,
            Stage::Field | Stage::Reduce => &mut self.field_ms,
            Stage::Contact => &mut self.contact_ms,
        }
    }
}

/// A duration in milliseconds.
pub(crate) fn ms(d: std::time::Duration) -> f64 {
    d.as_secs_f64() * 1e3
}
