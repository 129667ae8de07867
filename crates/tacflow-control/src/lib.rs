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
//! let config = PlacingConfig::default();
//! let dt = config.nominal_dt_s(); // 200 Hz
//! let mut controller = PlacingController::new(config, FtWrenchSource::default());
//! // Each control step: read the robot and sensors, step, send the twist.
//! let inputs = StepInputs::default(); // EE orientation, raw F/T reading, new tactile sample
//! let command = controller.step(&inputs, dt);
//! assert_eq!(command.state, PlacingState::Hold);
//! assert!(command.twist_ee.is_zero()); // Hold: taking the references
//! ```

pub mod admittance;
pub mod frames;
pub mod placing;
pub mod wrench;

pub use admittance::{dead_band, AdmittanceConfig, AdmittanceGains, WrenchError};
pub use frames::{
    integrate_rotation, tactile_in_base, tactile_to_ee, tilt_from_vertical, Base, Ee, Frame,
    FtSensor, Rot, Tactile, Twist, Wrench, V3,
};
pub use placing::{
    Command, PlacingConfig, PlacingController, PlacingState, Transition, TransitionCause,
};
pub use wrench::{
    FtConfig, FtMount, FtOutput, FtProcessor, FtWrenchSource, LowPass, StepInputs, TactileConfig,
    TactileGains, TactileGainsMm, TactileSample, TactileWrenchSource, WrenchEstimate, WrenchSource,
};

/// Why the controller commands zero velocity.
///
/// [`StopReason::is_fault`] reasons latch the Fault state; the others (tactile watchdog) stop
/// motion only while they last.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StopReason {
    /// A non-finite number in an input (`what` names it).
    InvalidInput { what: &'static str },
    /// The step `dt` (s) is not finite, not positive, or above `max_dt_s`.
    InvalidDt { dt_s: f64 },
    /// The offset-removed force norm passed the limit, N.
    ForceLimit { force_n: f64, max_n: f64 },
    /// The offset-removed sensor torque norm passed the limit, N m.
    TorqueLimit { torque_nm: f64, max_nm: f64 },
    /// The EE z axis is (or would be after this command) tilted beyond the limit, rad.
    TiltLimit { tilt_rad: f64, max_rad: f64 },
    /// The command would turn the EE beyond the limit from its hold orientation, rad.
    RotationLimit { rotation_rad: f64, max_rad: f64 },
    /// The hold ended without a reference (`what` names it).
    ReferenceMissing { what: &'static str },
    /// No contact within the descend timeout, s.
    DescendTimeout { elapsed_s: f64 },
    /// The EE x axis is vertical, so the tactile frame is undefined.
    DegeneratePose,
    /// No usable tactile sample has arrived yet (watchdog, not latched).
    NoTactile,
    /// The newest usable tactile sample is older than the limit, s (watchdog, not latched).
    StaleTactile { age_s: f64, max_age_s: f64 },
}

impl StopReason {
    /// True for reasons that latch the Fault state.
    pub fn is_fault(&self) -> bool {
        !matches!(
            self,
            StopReason::NoTactile | StopReason::StaleTactile { .. } | StopReason::DegeneratePose
        )
    }
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            StopReason::InvalidInput { what } => write!(f, "non-finite input: {what}"),
            StopReason::InvalidDt { dt_s } => write!(f, "invalid step dt = {dt_s} s"),
            StopReason::ForceLimit { force_n, max_n } => {
                write!(f, "force {force_n:.2} N beyond the limit {max_n:.2} N")
            }
            StopReason::TorqueLimit { torque_nm, max_nm } => {
                write!(f, "torque {torque_nm:.3} N m beyond the limit {max_nm:.3} N m")
            }
            StopReason::TiltLimit { tilt_rad, max_rad } => {
                write!(f, "tilt {tilt_rad:.3} rad beyond the limit {max_rad:.3} rad")
            }
            StopReason::RotationLimit {
                rotation_rad,
                max_rad,
            } => write!(
                f,
                "rotation from the hold pose {rotation_rad:.3} rad beyond the limit {max_rad:.3} rad"
            ),
            StopReason::ReferenceMissing { what } => write!(f, "no reference taken: {what}"),
            StopReason::DescendTimeout { elapsed_s } => {
                write!(f, "no contact after descending {elapsed_s:.1} s")
            }
            StopReason::DegeneratePose => write!(f, "EE x axis vertical: tactile frame undefined"),
            StopReason::NoTactile => write!(f, "no usable tactile sample yet"),
            StopReason::StaleTactile { age_s, max_age_s } => write!(
                f,
                "tactile sample {age_s:.3} s old, older than {max_age_s:.3} s"
            ),
        }
    }
}

/// README's code blocks are compiled and run as doctests here, so the documented usage cannot
/// rot: they use the core crate and this one, and this crate sees both.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
mod readme_doctests {}
