//! # tacflow
//!
//! Marker tracking for vision-based tactile sensors (GelSight-style gels with black marker
//! dots), and the Curl/Diff features of stable placing.
//!
//! [`MarkerTracker`] calibrates on a reference (no-contact) frame, then runs six stages on every
//! frame: `preprocess` (background-subtracted darkness), `detect` (dot centroids), `match_dots`
//! (reference markers to dots), `field` (per-marker displacement gradient, curl, divergence),
//! `reduce` (frame means) and `contact` (where the frame's shading differs from the reference's:
//! the contact mask and its moments; [`ContactFrame`] adds the stick ratio and slip flags). Each stage is a WGSL compute shader (`shaders/<stage>.wgsl`, the
//! `gpu` feature, on by default) with a CPU twin of the same name; the CPU backend needs no GPU.
//! Units and sign conventions are stated below; two sensors give Diff through
//! [`pair_features`]; [`SensorScale`] turns px into mm on the gel.
//!
//! ```
//! use tacflow::{SyntheticGel, MarkerTracker, TrackerConfig};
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
//! # Public surface
//! The modules are private; everything public is re-exported here, at the crate root. The
//! non-default `bench-internals` feature adds the GPU pipeline's raw API that benchmarks use
//! (`GpuPipeline` with its submissions and readbacks, the per-stage prefix runs, the raw
//! per-marker and per-frame result structs) and the benchmark frames; it is no stable API.
//!
//! The non-default `depth` feature adds shape from shading: [`DepthCalibration`] (a lookup table
//! from colour change to surface gradient, calibrated with presses of a ball of known size) and
//! [`DepthEstimator`] (per frame a height map in mm, normals and a contact mask, the Poisson
//! solve on the CPU or as `shaders/poisson.wgsl`); see `docs/depth.md`.
//!
//! The rest of tacflow builds on this crate: `tacflow-control` (the placing controller),
//! `tacflow-annotate` (drawing), `tacflow-sim` (the placing simulator) and `tacflow-cli` (the
//! `tacflow` program).

mod backend;
mod calibrate;
mod contact;
mod contact_noise;
mod cpu;
#[cfg(feature = "depth")]
mod depth;
mod error;
mod frame_info;
#[cfg(feature = "gpu")]
mod gpu;
pub mod integrity;
mod pair;
mod params;
#[cfg(feature = "serde")]
mod record;
mod scale;
mod stage;
mod synth;
mod tactile;
mod timing;
mod tracker;

pub use calibrate::{Calibration, CalibrationConfig, MIN_MARKERS, MIN_WORKING_SIDE};
pub use contact::{
    AFFINE_MIN_SPREAD_SPACINGS, AFFINE_REFITS, CONTACT_OFF_LATTICE_CELLS, CONTACT_ON_LATTICE_CELLS,
    GLOBAL_CHANGE_FRACTION, GROSS_SLIP_SPACINGS, LOCAL_SEED_SPACINGS, MIN_CONTACT_MARKERS,
    PARTIAL_SLIP_STICK_RATIO, STICK_TOLERANCE_SPACINGS,
};
pub use contact_noise::{ContactNoise, CONTACT_THRESHOLD_NOISE};
pub use cpu::{simd_level, with_simd_level, SimdLevel};
#[cfg(feature = "depth")]
pub use depth::{
    fit_sphere, BallPress, DepthBackendKind, DepthCalibration, DepthCalibrationConfig, DepthError,
    DepthEstimator, DepthMap, Indenter, PressRefusal, PressReport, ShadedGel, SphereFit,
    DEFAULT_LUT_BINS, DEPTH_FILE_MAGIC, DEPTH_FORMAT_VERSION, DEPTH_MIN_SIDE_PX, LUT_BINS_RANGE,
    SPHERE_FIT_MIN_HEIGHT_FRACTION,
};
pub use error::{Result, TacflowError};
pub use frame_info::FrameInfo;
#[cfg(feature = "gpu")]
pub use gpu::{
    default_batch_capacity, AdapterPolicy, GpuContext, GpuCounters, DEFAULT_BATCH_CAPACITY,
    DEFAULT_BATCH_UPLOAD_BYTES, REQUIRED_STORAGE_BUFFERS_PER_STAGE,
};
/// The image types that appear in tacflow's signatures.
pub use image::{self, RgbImage};
pub use pair::{pair_features, PairFeatures};
#[cfg(feature = "serde")]
pub use record::{FeatureRecord, MarkerRecord, SourceRecord};
pub use scale::{SensorScale, GELSIGHT_MINI_WIDTH_MM, SENSOR_PRESETS};
pub use synth::{
    bilinear, press_twist_slide, pressed_gel, warp, AffineMap, GelDot, Layout, Press, PressKind,
    PressTruth, PressedShape, SplitMix64, SyntheticGel, PRESS_SHADING, PRESS_SHIFT,
    RANDOM_MIN_DISTANCE_SPACINGS,
};
pub use tactile::{
    BackendKind, ContactFrame, ContactMask, FrameFlags, Marker, MarkerState, TactileFrame,
};
pub use timing::StageTimings;
pub use tracker::{
    BackendChoice, MarkerTracker, TrackerConfig, BLUR_CONTRAST_FRACTION, FOREIGN_PAIR_SPACINGS,
    HALF_LATTICE_STEP, JUMP_SPACINGS,
};

// The benchmarks' API (feature `bench-internals`, not stable): the GPU pipeline run directly,
// frames in flight, per-stage prefixes, the raw results, and the benchmark frames.
#[cfg(all(feature = "bench-internals", feature = "gpu"))]
pub use gpu::{GpuPipeline, InFlight, FRAMES_IN_FLIGHT};
#[cfg(feature = "bench-internals")]
pub use params::{FrameSums, MarkerOut};
/// The per-frame stages in pipeline order, as [`GpuPipeline::run_stage_prefix`] takes them.
#[cfg(all(feature = "bench-internals", feature = "gpu"))]
pub use stage::Stage as GpuStage;
#[cfg(feature = "bench-internals")]
pub use synth::{bench_frames, BenchFrames, BenchSamples};
