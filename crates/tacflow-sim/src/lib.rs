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
//! - [`ft`]: the wrist F/T sensor: physics wrench, quantised, white noise, cable bias.
//! - [`trial`]: one trial of the protocol; [`table`]: the paper's tables and the noise sweep.
//!
//! # Methods
//! [`Method`]: the paper's tactile method and F/T baseline, and three ablations that change
//! one gain each: `none` (force control only, no rotation), `tactile-no-curl`,
//! `tactile-no-diff`.
//!
//! Everything is seeded: the same configuration and seed give the same result.

#![warn(missing_docs)]

pub mod ft;
pub mod objects;
pub mod plot;
pub mod table;
pub mod tactile;
pub mod trial;
pub mod world;

pub use ft::{FtNoise, FtSensorModel};
pub use objects::{object_by_slug, table2_objects, ObjectSpec};
pub use tactile::ReferenceFrame;
pub use trial::{run_trial, trace_csv, Method, StopRule, TracePoint, TrialConfig, TrialResult};
pub use world::{GelParams, GelStiffness};
