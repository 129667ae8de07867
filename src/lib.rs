//! # tacflow
//!
//! Marker tracking for vision-based tactile sensors (GelSight-style gels with black marker
//! dots), and the Curl/Diff features of stable placing.
//!
//! The pipeline runs per frame: `preprocess` (background-subtracted darkness), `detect`
//! (dot centroids), `match_dots` (reference markers to dots), `field` (per-marker displacement
//! gradient, curl, divergence) and `reduce` (frame means). Each stage exists as a CPU twin in
//! [`cpu`]. See [`tracker`] for units and sign conventions.

pub mod annotate;
pub mod bench;
pub mod calibrate;
pub mod control;
pub mod cpu;
pub mod error;
pub mod frame;
pub mod gpu;
pub mod pair;
pub mod params;
pub mod sim;
pub mod synth;
pub mod tracker;

pub use calibrate::{Calibration, CalibrationConfig};
pub use error::{Result, TacflowError};
pub use gpu::{GpuContext, GpuCounters, GpuPipeline};
pub use pair::{pair_features, PairFeatures};
pub use tracker::{
    BackendChoice, BackendKind, FrameFlags, Marker, MarkerState, MarkerTracker, StageTimings,
    TactileFrame, TrackerConfig,
};

/// README's code blocks are compiled as doctests, so the documented usage cannot rot.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
mod readme_doctests {}
