//! The placing simulator: the paper's experiments (sections V-B and VI, Tables I and II) run
//! with the real controller ([`tacflow_control`]) and, for the tactile method, the real image
//! pipeline ([`tacflow::MarkerTracker`]) in the loop.
//!
//! - [`world`]: rapier3d physics: desk, object, two kinematic fingertips driven by the
//!   controller's EE twist at 200 Hz (10 physics sub-steps each), compliant gels (6-DoF
//!   spring-dampers with Coulomb slip), gravity, friction, toppling.
//! - [`objects`]: the blocks of Table I and a documented stand-in for each object of Table II.
//! - [`tactile`]: gel deformation -> marker displacement field -> warped real GelSight frame +
//!   noise -> `MarkerTracker`, at 10 Hz. Curl and Diff come out of the images only.
//! - [`ft`]: the wrist F/T sensor: physics wrench, quantised, white noise from the stated
//!   resolution, and a cable whose pull changes with the wrist's pose.
//! - [`trial`]: one trial of the protocol; [`table`]: the paper's tables and the noise sweep.
//!
//! # Methods
//! [`Method`]: the paper's tactile method and F/T baseline, and three ablations that change
//! one gain each: `none` (force control only, no rotation), `tactile-no-curl`,
//! `tactile-no-diff`.
//!
//! Everything is seeded: the same configuration and seed give the same result.
//!
//! ```no_run
//! use std::sync::Arc;
//! use tacflow_sim::{objects::small_rectangular, run_trial, Method, ReferenceFrame, TrialConfig};
//!
//! // One tactile placing of the small block from a 10 degree roll and pitch, on the real
//! // GelSight Mini reference frame (the samples folder is an argument, never looked up).
//! let reference = Arc::new(ReferenceFrame::from_samples("../shared/samples".as_ref())?);
//! let config = TrialConfig::new(small_rectangular(0.01), Method::Tactile, 10.0, 10.0, 0, reference);
//! let result = run_trial(&config)?;
//! println!("roll error {:.2} deg, pitch error {:.2} deg", result.final_roll_error_deg, result.final_pitch_error_deg);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod ft;
pub mod objects;
pub mod plot;
pub mod table;
pub mod tactile;
pub mod trial;
pub mod world;

pub use ft::{CableModel, EePose, FtNoise, FtSensorModel};
pub use objects::{object_by_slug, table2_objects, ObjectSpec};
pub use tactile::ReferenceFrame;
pub use trial::{run_trial, trace_csv, Method, StopRule, TracePoint, TrialConfig, TrialResult};
pub use world::{GelParams, GelStiffness};
