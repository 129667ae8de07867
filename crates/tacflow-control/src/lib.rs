#![warn(missing_docs)]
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
pub use validate::{ConfigError, SampleRefusal};
pub use wrench::{
    FtConfig, FtMount, FtOutput, FtProcessor, FtWrenchSource, LowPass, StepInputs, TactileConfig,
    TactileGains, TactileGainsMm, TactileSample, TactileWrenchSource, WrenchEstimate, WrenchSource,
};

/// Why the controller commands zero velocity.
///
/// [`StopReason::is_fault`] reasons latch the Fault state; the others (tactile watchdog,
/// degenerate pose) stop motion only while they last.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StopReason {
    /// A non-finite number in an input (`what` names it).
    InvalidInput {
        /// The input's name.
        what: &'static str,
    },
    /// `ee_in_base` is not a unit quaternion (a non-unit one scales every rotated vector, so
    /// the speed limits would not hold), or came from a matrix that is not a rotation
    /// ([`Rot::from_matrix`] carries the matrix's distance from a rotation in the norm).
    NonUnitRotation {
        /// The quaternion's norm (1 for a rotation).
        norm: f64,
    },
    /// The step from the previous [`StepInputs::time_s`] is not positive or above `max_dt_s`, s.
    InvalidDt {
        /// Seconds since the previous step (NaN when a clock reading is not finite).
        dt_s: f64,
    },
    /// An input is stamped later than the step's time (`what` names it), s.
    StampInFuture {
        /// The input's name.
        what: &'static str,
        /// Its stamp, s on the controller's monotonic clock.
        stamp_s: f64,
        /// The step's time, s.
        now_s: f64,
    },
    /// An F/T reading older than one already used (out of order), s.
    OutOfOrderFt {
        /// Its stamp, s.
        stamp_s: f64,
        /// The newest stamp already used, s.
        newest_s: f64,
    },
    /// The F/T reading is older than `max_ft_age_s` (the sensor stopped delivering), s.
    StaleFt {
        /// Age of the reading, s.
        age_s: f64,
        /// The limit, s.
        max_age_s: f64,
    },
    /// The F/T sensor delivered a bit-identical wrench for longer than `ft_frozen_after_s` with
    /// advancing stamps (a live sensor's noise never repeats that long), s.
    FrozenFt {
        /// How long the reading has not changed, s.
        unchanged_s: f64,
    },
    /// The offset-removed force norm passed the limit, N.
    ForceLimit {
        /// The force norm, N.
        force_n: f64,
        /// The limit, N.
        max_n: f64,
    },
    /// The offset-removed sensor torque norm passed the limit, N m.
    TorqueLimit {
        /// The torque norm, N m.
        torque_nm: f64,
        /// The limit, N m.
        max_nm: f64,
    },
    /// The EE z axis is (or would be after this command) tilted beyond the limit, rad.
    TiltLimit {
        /// The tilt, rad.
        tilt_rad: f64,
        /// The limit, rad.
        max_rad: f64,
    },
    /// The command would turn the EE beyond the limit from its hold orientation, rad.
    RotationLimit {
        /// The angle from the hold orientation, rad.
        rotation_rad: f64,
        /// The limit, rad.
        max_rad: f64,
    },
    /// The hold ended without a reference (`what` names it).
    ReferenceMissing {
        /// The missing reference.
        what: &'static str,
    },
    /// No contact within the descend timeout, s.
    DescendTimeout {
        /// Time spent descending, s.
        elapsed_s: f64,
    },
    /// No contact within the descend distance limit, m (a blind F/T sensor must not push the
    /// object through the desk until the timeout).
    DescendDistance {
        /// Distance commanded downwards, m.
        distance_m: f64,
        /// The limit, m.
        max_m: f64,
    },
    /// Place lasted `place_timeout_s` while the wrench source had no usable data (stale or
    /// frozen tactile samples): nothing says the object is placed, so the gripper stays closed.
    PlaceTimeoutWithoutData {
        /// Age of the newest usable tactile sample, s (None: none ever).
        tactile_age_s: Option<f64>,
    },
    /// A computed command broke the finiteness or speed guard (a bug or an unvalidated input
    /// upstream); replaced by zero velocity.
    CommandGuard {
        /// The linear speed of the refused command, m/s.
        linear_m_s: f64,
        /// The angular speed of the refused command, rad/s.
        angular_rad_s: f64,
    },
    /// The EE x axis is vertical, so the tactile frame is undefined.
    DegeneratePose,
    /// No usable tactile sample has arrived yet (watchdog, not latched).
    NoTactile,
    /// The newest usable tactile sample is older than the limit, s (watchdog, not latched).
    StaleTactile {
        /// Age of the newest usable sample, s.
        age_s: f64,
        /// The limit, s.
        max_age_s: f64,
    },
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
            StopReason::NonUnitRotation { norm } => {
                write!(f, "ee_in_base is not a unit quaternion (norm {norm})")
            }
            StopReason::InvalidDt { dt_s } => write!(f, "invalid step dt = {dt_s} s"),
            StopReason::StampInFuture {
                what,
                stamp_s,
                now_s,
            } => write!(
                f,
                "{what} stamped {stamp_s:.6} s, after the step time {now_s:.6} s"
            ),
            StopReason::OutOfOrderFt { stamp_s, newest_s } => write!(
                f,
                "F/T reading stamped {stamp_s:.6} s, older than one already used ({newest_s:.6} s)"
            ),
            StopReason::StaleFt { age_s, max_age_s } => write!(
                f,
                "F/T reading {age_s:.3} s old, older than {max_age_s:.3} s"
            ),
            StopReason::FrozenFt { unchanged_s } => write!(
                f,
                "F/T reading bit-identical for {unchanged_s:.3} s: sensor frozen"
            ),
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
            StopReason::DescendDistance { distance_m, max_m } => write!(
                f,
                "no contact after descending {distance_m:.3} m (limit {max_m:.3} m)"
            ),
            StopReason::PlaceTimeoutWithoutData { tactile_age_s } => match tactile_age_s {
                Some(age) => write!(
                    f,
                    "place timeout with no usable tactile data (newest {age:.3} s old)"
                ),
                None => write!(f, "place timeout with no usable tactile data"),
            },
            StopReason::CommandGuard {
                linear_m_s,
                angular_rad_s,
            } => write!(
                f,
                "command refused by the guard ({linear_m_s} m/s, {angular_rad_s} rad/s)"
            ),
            StopReason::DegeneratePose => write!(f, "EE x axis vertical: tactile frame undefined"),
            StopReason::NoTactile => write!(f, "no usable tactile sample yet"),
            StopReason::StaleTactile { age_s, max_age_s } => write!(
                f,
                "tactile sample {age_s:.3} s old, older than {max_age_s:.3} s"
            ),
        }
    }
}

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
}
