//! [`StopReason`]: why the controller commands zero velocity. Below the controller
//! (`placing.rs`) and the wrench sources (`wrench.rs`), which both give one.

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
    /// ([`crate::Rot::from_matrix`] carries the matrix's distance from a rotation in the norm).
    NonUnitRotation {
        /// The quaternion's norm (1 for a rotation).
        norm: f64,
    },
    /// The step from the previous [`crate::StepInputs::time_s`] is not positive or above `max_dt_s`, s.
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
    /// A tactile sample reported gross slip (the object slides in the grasp) while
    /// [`crate::PlacingConfig::stop_on_gross_slip`] is on.
    GrossSlip {
        /// The state the slip stopped ("descend" or "place").
        state: &'static str,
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
            StopReason::GrossSlip { state } => {
                write!(f, "gross slip reported by the tactile sensors in {state}")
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
