//! Stable-placing control (paper sections III-B and IV): turn the tactile Curl and Diff, or a
//! wrist F/T sensor's wrench for the baseline, into end-effector velocity commands that set a
//! grasped, tilted object down flat.
//!
//! Pure CPU, no robot needed: [`PlacingController::step`] takes one control step's inputs
//! ([`StepInputs`]: EE orientation, raw F/T reading, any new tactile sample) and `dt`, and returns
//! a [`Command`] (EE twist, gripper, state, transitions, stop reason).
//!
//! - [`frames`]: typed frames ([`Base`], [`Ee`], [`Tactile`], [`FtSensor`]), vectors, rotations,
//!   wrenches, twists.
//! - [`wrench`]: [`WrenchSource`] with the F/T baseline ([`FtWrenchSource`], eq. 2, offset,
//!   low-pass) and the tactile source ([`TactileWrenchSource`], eqs. 3-4).
//! - [`admittance`]: `v_ee = k (w_current - w_target)` (eq. 1) with dead band and clamps.
//! - [`placing`]: the Hold / Descend / Place / Release / Done / Fault state machine.
//! - [`validate`]: configuration errors ([`ConfigError`]) and refused input samples
//!   ([`SampleRefusal`]).
//!
//! # Inputs are checked, time-stamped and never trusted
//! Every [`StepInputs`] carries the step's time, and the F/T reading and each tactile sample
//! carry their own stamps, all in seconds from one monotonic clock. The controller refuses
//! non-finite numbers, non-unit rotations, stamps from the future, stale and out-of-order
//! samples, frozen sensors (bit-identical readings with advancing stamps) and implausible
//! Curl or Diff; every configuration is validated when the controller is built
//! ([`PlacingController::new`] returns `Result`), and every command passes a finiteness and
//! speed guard before it leaves [`PlacingController::step`].
//!
//! # Sign conventions
//! All torques are about the force application point P (EE origin), right-hand rule.
//!
//! **Which way is upright.** Pressing down at P, the desk pushes up (`F = (0, 0, N)`, base
//! frame) at the contact point C, giving the external torque `tau = (C - P) x F` on the gripper.
//! The paper (III-A): the object's corrective rotation is towards the side where P lies
//! relative to the vertical through C. With C left of P (`C - P = (-a, 0, -h)`, `a > 0`),
//! `tau_y = a N > 0`, and a positive rotation about y lowers the +x side, the side where P lies:
//! the corrective rotation has the sign of the torque, on every axis. So the admittance gain is
//! positive, `omega = k_tau tau`: the EE yields to the contact torque, which turns the low corner
//! up and the high side down until the torque (the lever arm of the contact) vanishes. This
//! assumes, as the paper does (III-B), that P lies over the region where the object can stand.
//!
//! **Pitch from Curl (EE y).** Sensor 1 displays its gel with x right (EE +x) and z up (EE +z),
//! looking along EE +y. A rotation about +y appears clockwise there, and Curl (`dAz/dx - dAx/dz`)
//! is negative for clockwise. The paper (IV-A): contact on the left (`tau_y > 0`) makes the
//! markers turn clockwise. Hence `tau_y = -k_curl Curl`, `k_curl > 0`. Sensor 2 faces sensor 1
//! and sees the mirror image; [`tacflow::pair_features`] with mirroring flips its curl into
//! sensor 1's sense before averaging.
//!
//! **Roll from Diff (tactile x).** Finger 1 (sensor 1) is on the EE -y side. The paper (IV-B):
//! the side in contact shows the larger upward marker displacement. Contact on finger 1's side
//! (`C - P = (0, -b, -h)`) gives `tau_x = -b N < 0` and Diff = `A_z1 - A_z2 > 0`. Hence
//! `tau_x = -k_diff Diff`, `k_diff > 0`, a torque about the tactile x axis, rotated into the EE
//! frame.
//!
//! **Force.** `w_target = (0, 0, F_tz)` in the base frame, F_tz = 5 N. `v = k_f (F - F_target)`:
//! pressing less than F_tz moves down, more moves up.
//!
//! # Example
//! ```
//! use tacflow_control::{
//!     FtWrenchSource, PlacingConfig, PlacingController, PlacingState, StepInputs,
//! };
//!
//! let config = PlacingConfig::default(); // 200 Hz nominal
//! // The configuration is validated here: a NaN gain or limit is an error, not a NaN command.
//! let mut controller = PlacingController::new(config, FtWrenchSource::default())?;
//! // Each control step: read the monotonic clock, the robot and the sensors, step, send the
//! // twist. time_s and every sample's stamp are seconds on that one clock.
//! let inputs = StepInputs::default(); // time 0 s, EE upright, F/T reading stamped 0 s
//! let command = controller.step(&inputs);
//! assert_eq!(command.state, PlacingState::Hold);
//! assert!(command.twist_ee.is_zero()); // Hold: taking the references
//! # Ok::<(), tacflow_control::ConfigError>(())
//! ```

pub mod admittance;
pub mod frames;
pub mod placing;
mod stop;
pub mod validate;
pub mod wrench;

pub use admittance::{dead_band, AdmittanceConfig, AdmittanceGains, WrenchError};
pub use frames::{
    integrate_rotation, tactile_in_base, tactile_to_ee, tilt_from_vertical, Base, Ee, Frame,
    FtSensor, Rot, Tactile, Twist, Wrench, V3,
};
pub use placing::{
    Command, PlacingConfig, PlacingController, PlacingState, Transition, TransitionCause,
};
pub use stop::StopReason;
pub use validate::{ConfigError, SampleRefusal};
pub use wrench::{
    FtConfig, FtMount, FtOutput, FtProcessor, FtWrenchSource, LowPass, StepInputs, TactileConfig,
    TactileGains, TactileGainsMm, TactileSample, TactileWrenchSource, WrenchEstimate, WrenchSource,
};

/// The Rust code blocks of README.md and of every page of docs/ are compiled and run as
/// doctests here, so the documented usage cannot rot: they use the core crate and this one, and
/// this crate sees both. (`crates/tacflow-cli/tests/it/docs_commands.rs` checks that every page of
/// docs/ is listed.)
#[cfg(doctest)]
mod docs_doctests {
    #[doc = include_str!("../../../README.md")]
    mod readme {}
    #[doc = include_str!("../../../docs/output-fields.md")]
    mod output_fields {}
    #[doc = include_str!("../../../docs/conventions.md")]
    mod conventions {}
    #[doc = include_str!("../../../docs/pipeline.md")]
    mod pipeline {}
    #[doc = include_str!("../../../docs/gpu.md")]
    mod gpu {}
    #[doc = include_str!("../../../docs/sources-and-cameras.md")]
    mod sources_and_cameras {}
    #[doc = include_str!("../../../docs/annotate.md")]
    mod annotate {}
    #[doc = include_str!("../../../docs/controller.md")]
    mod controller {}
    #[doc = include_str!("../../../docs/simulator.md")]
    mod simulator {}
    #[doc = include_str!("../../../docs/python.md")]
    mod python {}
    #[doc = include_str!("../../../docs/benchmarks.md")]
    mod benchmarks {}
    #[doc = include_str!("../../../docs/accuracy.md")]
    mod accuracy {}
    #[doc = include_str!("../../../docs/uneven-dots.md")]
    mod uneven_dots {}
    #[doc = include_str!("../../../docs/ros2.md")]
    mod ros2 {}
    #[doc = include_str!("../../../docs/depth.md")]
    mod depth {}
}
