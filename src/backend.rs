//! The seam between [`crate::MarkerTracker`] and its backends: one trait that the CPU backend
//! (`CpuPipeline` of `src/cpu/pipeline.rs`, the CPU twins of `src/cpu/`) and the GPU backend
//! (`GpuPipeline` of `src/gpu/pipeline.rs`, the WGSL stages) implement. The tracker holds a
//! `Box<dyn Backend>` and never asks which one it has beyond [`Backend::kind`]. Below both
//! backends and the tracker: it knows neither.

use crate::calibrate::Calibration;
use crate::error::Result;
use crate::params::{ContactOut, FrameSums, MarkerOut};
use crate::tactile::BackendKind;
use crate::timing::StageTimings;

/// What a backend does for the tracker: run every stage on one frame.
pub trait Backend: Send {
    /// Which backend this is.
    fn kind(&self) -> BackendKind;

    /// Runs all stages on one RGB8 frame (already checked for size). `pred` holds one
    /// prediction per marker (working px), `out` receives one [`MarkerOut`] per marker and
    /// `contact` the contact stage's result (its mask already sized by the caller); on error
    /// `out` and `contact` are left unchanged.
    fn run(
        &mut self,
        cal: &Calibration,
        rgb: &[u8],
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        contact: &mut ContactOut,
        timings: &mut StageTimings,
    ) -> Result<FrameSums>;

    /// Matches the frame of the last [`Backend::run`] (`rgb`, the same frame) again from other
    /// predictions `pred`, as [`Backend::run`] on it would: the tracker's second try, anchored on
    /// the reference, after a frame matched from the last one fails its checks. Both backends
    /// keep the frame's dots and run only the match, field and reduce stages again (the
    /// contact stage does not depend on the match).
    fn rematch(
        &mut self,
        cal: &Calibration,
        rgb: &[u8],
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        timings: &mut StageTimings,
    ) -> Result<FrameSums>;

    /// Runs all stages on every frame of `frames` (each already checked for size), all with the
    /// same predictions `pred` (one per marker, working px): frame k's [`MarkerOut`]s go to
    /// `out[k * markers..(k + 1) * markers]`, its sums to `sums[k]`, its contact result to
    /// `contact[k]`, its stage times to `timings[k]`. The results equal [`Backend::run`] on each frame. The CPU backend runs
    /// the frames one by one; the GPU backend submits them in batches. On error `out`, `sums`
    /// and `timings` may hold some of the frames.
    #[allow(clippy::too_many_arguments)]
    fn run_batch(
        &mut self,
        cal: &Calibration,
        frames: &dyn BatchFrames,
        pred: &[[f32; 2]],
        out: &mut [MarkerOut],
        sums: &mut [FrameSums],
        contact: &mut [ContactOut],
        timings: &mut [StageTimings],
    ) -> Result<()> {
        let m = pred.len();
        for (k, (((o, s), c), t)) in out
            .chunks_exact_mut(m)
            .zip(sums.iter_mut())
            .zip(contact.iter_mut())
            .zip(timings.iter_mut())
            .enumerate()
            .take(frames.count())
        {
            *s = self.run(cal, frames.frame(k), pred, o, c, t)?;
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
