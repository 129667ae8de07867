//! # tacflow
//!
//! Marker tracking for vision-based tactile sensors (GelSight-style gels with black marker
//! dots), and the Curl/Diff features of stable placing.
//!
//! [`MarkerTracker`] calibrates on a reference (no-contact) frame, then runs five stages on every
//! frame: `preprocess` (background-subtracted darkness), `detect` (dot centroids), `match_dots`
//! (reference markers to dots), `field` (per-marker displacement gradient, curl, divergence) and
//! `reduce` (frame means). Each stage is a WGSL compute shader (`shaders/<stage>.wgsl`, the
//! `gpu` feature, on by default) with a CPU twin of the same name; the CPU backend needs no GPU.
//! Units and sign conventions are stated in [`tracker`]; two sensors give Diff through
//! [`pair_features`]; [`SensorScale`] turns px into mm on the gel.
//!
//! ```
//! use tacflow::{synth::SyntheticGel, MarkerTracker, TrackerConfig};
//!
//! // A synthetic gel and the same gel shifted 2 px right (image x) and 1 px down (image y).
//! let gel = SyntheticGel::default();
//! let reference = gel.render(0, |_, _| (0.0, 0.0));
//! let frame = gel.render(1, |_, _| (2.0, 1.0));
//!
//! let mut tracker = MarkerTracker::from_image(&reference, &TrackerConfig::default())?;
//! let features = tracker.process(&frame)?;
//! let [dx, dz] = features.mean_displacement_px.expect("markers matched");
//! // The sensor frame is x right, z up: an image shift down is a negative dz.
//! assert!((dx - 2.0).abs() < 0.1 && (dz + 1.0).abs() < 0.1);
//! assert!(features.curl.expect("a field").abs() < 1e-3);
//! # Ok::<(), tacflow::TacflowError>(())
//! ```
//!
//! The rest of tacflow builds on this crate: `tacflow-control` (the placing controller),
//! `tacflow-annotate` (drawing), `tacflow-sim` (the placing simulator) and `tacflow-cli` (the
//! `tacflow` program).
#![warn(missing_docs)]

mod backend;
pub mod calibrate;
mod cpu;
pub mod error;
mod frame_info;
#[cfg(feature = "gpu")]
pub mod gpu;
pub mod pair;
pub mod params;
#[cfg(feature = "serde")]
pub mod record;
pub mod scale;
pub mod synth;
pub mod timing;
pub mod tracker;

pub use calibrate::{Calibration, CalibrationConfig};
pub use cpu::{simd_level, with_simd_level, SimdLevel};
pub use error::{Result, TacflowError};
pub use frame_info::FrameInfo;
#[cfg(feature = "gpu")]
pub use gpu::{AdapterPolicy, GpuContext, GpuCounters, GpuPipeline};
/// The image types that appear in tacflow's signatures.
pub use image::{self, RgbImage};
pub use pair::{pair_features, PairFeatures};
#[cfg(feature = "serde")]
pub use record::{FeatureRecord, SourceRecord};
pub use scale::SensorScale;
pub use timing::StageTimings;
pub use tracker::{
    BackendChoice, BackendKind, FrameFlags, Marker, MarkerState, MarkerTracker, TactileFrame,
    TrackerConfig, FOREIGN_PAIR_SPACINGS, HALF_LATTICE_STEP, JUMP_SPACINGS,
};
