//! Shape from shading (feature `depth`): the height map of what presses into the gel, from a
//! lookup table of colour change to surface gradient calibrated with presses of a ball of
//! known size (Yuan et al., "GelSight: High-Resolution Robot Tactile Sensors for Estimating
//! Geometry and Force", Sensors 2017), with no learned weights and no manual step.
//!
//! - [`DepthCalibration::from_presses`]: a reference frame and ball presses in, a calibration
//!   out (each press fitted or refused by name, [`PressReport`]); stored in a versioned file
//!   ([`DepthCalibration::save`], format in `docs/depth.md` and [`DEPTH_FORMAT_VERSION`]).
//! - [`DepthEstimator`]: per frame, gradients from the table, marker pixels filled from their
//!   surroundings, a Poisson solve (DCT on the CPU, `shaders/poisson.wgsl` on the GPU) and the
//!   [`DepthMap`]: height in mm, normals, contact mask.
//! - [`ShadedGel`] and [`Indenter`]: rendered presses of known shapes, the ground truth of the
//!   tests; [`fit_sphere`] measures a pressed ball.
//!
//! Units and signs: positions in image px (x right, y down); height in mm, positive into the
//! gel; gradients `dh/dx`, `dh/dy` in mm per mm; normals in the camera frame (x right, y down,
//! z into the gel), pointing toward the camera.

pub(crate) mod calibration;
mod error;
mod estimate;
mod format;
pub(crate) mod lut;
pub(crate) mod raster;
mod render;

pub use calibration::{
    BallPress, DepthCalibration, DepthCalibrationConfig, PressReport, DEFAULT_LUT_BINS,
    DEPTH_MIN_SIDE_PX, LUT_BINS_RANGE,
};
pub use error::{DepthError, PressRefusal};
pub use estimate::{
    fit_sphere, DepthBackendKind, DepthEstimator, DepthMap, SphereFit,
    SPHERE_FIT_MIN_HEIGHT_FRACTION,
};
pub use format::{DEPTH_FILE_MAGIC, DEPTH_FORMAT_VERSION};
pub use render::{Indenter, ShadedGel};
