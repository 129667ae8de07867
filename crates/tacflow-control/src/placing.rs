//! The placing sequence (paper section V-B) as an explicit state machine around one
//! deterministic [`PlacingController::step`].
//!
//! ```text
//!  Hold ──references taken──▶ Descend ──F_z > 1 N──▶ Place ──settled / timeout──▶ Release ──▶ Done
//!    └───────────────┴──── any safety stop ────────────┴──────────────────────────▶ Fault
//! ```
//!
//! - **Hold**: zero velocity in the tilted pose before contact; the source averages its
//!   references (F/T offset, tactile reference) for `hold_duration_s`.
//! - **Descend**: `descend_speed_m_s` along base -z until the base-frame F_z (offset removed,
//!   filtered) exceeds `contact_force_n`.
//! - **Place**: the admittance law on the source's wrench, until the source's residuals (Curl
//!   and Diff, or tau_x and tau_y) stay inside tolerance, with F_z within
//!   `settle_force_band_n` of F_tz, for `settle_time_s`, or `place_timeout_s` passes.
//! - **Release**: zero velocity and `open_gripper` for `release_duration_s`, then **Done**.
//! - **Fault**: latched zero velocity with the reason, until [`PlacingController::reset`].
//!
//! Each transition is reported in [`Command::transitions`]. A stale tactile sample in Place is
//! not a fault: it gives zero velocity and [`StopReason::StaleTactile`] until a fresh sample
//! arrives (the watchdog). A place timeout while the data is stale is a fault
//! ([`StopReason::PlaceTimeoutWithoutData`]): the gripper opens only on a placing it saw.
//!
//! Time: [`StepInputs::time_s`] is the caller's monotonic clock, s; the step length `dt` is
//! the difference from the previous step's time (the first step has none), and every state
//! duration is measured on that clock.

use super::admittance::AdmittanceConfig;
use super::frames::{integrate_rotation, tilt_from_vertical, Base, Ee, Rot, Twist, V3};
use super::stop::StopReason;
use super::validate::{non_negative, positive, ConfigError, SampleRefusal};
use super::wrench::{StepInputs, WrenchEstimate, WrenchSource};

pub use super::validate::UNIT_QUATERNION_TOLERANCE;

/// Relative slack of the command guard over the configured speed limits (rounding of the clamp
/// and of the frame rotation, about 1e-16, never a real excess).
const GUARD_SLACK: f64 = 1e-9;

/// Where the placing sequence is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlacingState {
    /// Zero velocity, taking the references.
    Hold,
    /// Moving down along base -z until contact.
    Descend,
    /// The admittance law on the source's wrench.
    Place,
    /// Zero velocity, gripper opening.
    Release,
    /// Finished, gripper open.
    Done,
    /// Latched safety stop.
    Fault,
}

impl PlacingState {
    /// Lower-case name ("hold", "descend", ...).
    pub fn as_str(self) -> &'static str {
        match self {
            PlacingState::Hold => "hold",
            PlacingState::Descend => "descend",
            PlacingState::Place => "place",
            PlacingState::Release => "release",
            PlacingState::Done => "done",
            PlacingState::Fault => "fault",
        }
    }
}

/// Why a transition happened.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TransitionCause {
    /// The hold ended with the references fixed.
    ReferencesTaken,
    /// The base-frame F_z passed the contact threshold, N.
    Contact {
        /// The base-frame F_z at contact, N.
        force_z_n: f64,
    },
    /// The residuals stayed inside tolerance for the settle time.
    Settled,
    /// Place lasted `place_timeout_s` without settling (the paper stops after "sufficient time").
    PlaceTimeout,
    /// The release time passed.
    Released,
    /// A safety stop.
    Fault(StopReason),
}

/// One state change.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    /// The state left.
    pub from: PlacingState,
    /// The state entered.
    pub to: PlacingState,
    /// The step's time, s on the caller's monotonic clock ([`StepInputs::time_s`]).
    pub time_s: f64,
    /// Why.
    pub cause: TransitionCause,
}

/// Settings of the sequence and the safety limits. Defaults follow the paper where it gives a
/// value (200 Hz, 0.005 m/s, 1 N, 5 N).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlacingConfig {
    /// The admittance law of Place (eq. 1).
    pub admittance: AdmittanceConfig,
    /// Nominal control rate, Hz (the paper's 200 Hz). `step` takes the real `dt`; this only sets
    /// [`PlacingConfig::nominal_dt_s`].
    pub control_rate_hz: f64,
    /// A `dt` above this (or not positive, or not finite) is a fault, s.
    pub max_dt_s: f64,
    /// Reference taking time in Hold, s.
    pub hold_duration_s: f64,
    /// Hold longer than this without the references ready is a fault, s.
    pub hold_timeout_s: f64,
    /// Descend speed along base -z, m/s (paper: 0.005).
    pub descend_speed_m_s: f64,
    /// Base-frame F_z that starts placing, N (paper: 1).
    pub contact_force_n: f64,
    /// Descend longer than this without contact is a fault, s.
    pub descend_timeout_s: f64,
    /// Descending further than this without contact is a fault, m. 0.05 m (10 s at 5 mm/s):
    /// the hold pose is millimetres above the desk; a blind F/T sensor must not push the
    /// object 0.3 m down until the timeout.
    pub max_descend_distance_m: f64,
    /// Residuals inside tolerance this long end placing, s.
    pub settle_time_s: f64,
    /// Settling also needs the base F_z within this band of F_tz, N (placed means pressed with
    /// about the target force, not just touching).
    pub settle_force_band_n: f64,
    /// Placing ends (Release) after this long even if not settled, s.
    pub place_timeout_s: f64,
    /// Time the gripper is given to open, s.
    pub release_duration_s: f64,
    /// Offset-removed force norm above this is a fault, N.
    pub max_force_n: f64,
    /// Offset-removed sensor torque norm above this is a fault, N m.
    pub max_torque_nm: f64,
    /// The EE may turn at most this far from its hold orientation, rad.
    pub max_rotation_from_hold_rad: f64,
    /// The EE z axis may tilt at most this far from vertical, rad.
    pub max_tilt_from_vertical_rad: f64,
    /// Stop (latched Fault, [`StopReason::GrossSlip`]) when a tactile sample arriving in
    /// Descend or Place reports gross slip on either sensor ([`TactileSample::gross_slip`]):
    /// the object slides in the grasp. Off by default: the paper's sequence has no such stop,
    /// and a sequence without contact tracking (lone frames) never reports gross slip.
    ///
    /// [`TactileSample::gross_slip`]: crate::TactileSample::gross_slip
    pub stop_on_gross_slip: bool,
}

impl Default for PlacingConfig {
    fn default() -> Self {
        Self {
            admittance: AdmittanceConfig::default(),
            control_rate_hz: 200.0,
            max_dt_s: 0.05,
            hold_duration_s: 0.5,
            hold_timeout_s: 3.0,
            descend_speed_m_s: 0.005,
            contact_force_n: 1.0,
            descend_timeout_s: 60.0,
            max_descend_distance_m: 0.05,
            settle_time_s: 1.0,
            settle_force_band_n: 1.0,
            place_timeout_s: 20.0,
            release_duration_s: 0.5,
            max_force_n: 40.0,
            max_torque_nm: 3.0,
            max_rotation_from_hold_rad: 0.6,
            max_tilt_from_vertical_rad: 1.0,
            stop_on_gross_slip: false,
        }
    }
}

impl PlacingConfig {
    /// `1 / control_rate_hz`, s.
    pub fn nominal_dt_s(&self) -> f64 {
        1.0 / self.control_rate_hz
    }

    /// `Ok` when every value is usable: finite, positive where it is a rate, a limit or a
    /// speed, non-negative where it is a duration or a band, the descend speed within the
    /// linear speed limit, the contact and target forces below the force limit, the rotation
    /// limits at most pi. The first offending field is named.
    pub fn validate(&self) -> Result<(), ConfigError> {
        use crate::validate::check;
        let a = &self.admittance;
        non_negative("admittance.target_force_n", a.target_force_n)?;
        for v in a.gains.force_m_s_per_n.iter() {
            non_negative("admittance.gains.force_m_s_per_n", *v)?;
        }
        for v in a.gains.torque_rad_s_per_nm.iter() {
            non_negative("admittance.gains.torque_rad_s_per_nm", *v)?;
        }
        non_negative("admittance.force_dead_band_n", a.force_dead_band_n)?;
        non_negative("admittance.torque_dead_band_nm", a.torque_dead_band_nm)?;
        positive("admittance.max_linear_m_s", a.max_linear_m_s)?;
        positive("admittance.max_angular_rad_s", a.max_angular_rad_s)?;
        positive("control_rate_hz", self.control_rate_hz)?;
        positive("max_dt_s", self.max_dt_s)?;
        non_negative("hold_duration_s", self.hold_duration_s)?;
        check(
            "hold_timeout_s",
            self.hold_timeout_s,
            self.hold_timeout_s >= self.hold_duration_s,
            "finite and >= hold_duration_s",
        )?;
        check(
            "descend_speed_m_s",
            self.descend_speed_m_s,
            self.descend_speed_m_s > 0.0 && self.descend_speed_m_s <= a.max_linear_m_s,
            "finite, > 0 and <= admittance.max_linear_m_s",
        )?;
        positive("max_force_n", self.max_force_n)?;
        check(
            "contact_force_n",
            self.contact_force_n,
            self.contact_force_n > 0.0 && self.contact_force_n < self.max_force_n,
            "finite, > 0 and < max_force_n",
        )?;
        check(
            "admittance.target_force_n",
            a.target_force_n,
            a.target_force_n < self.max_force_n,
            "< max_force_n",
        )?;
        positive("descend_timeout_s", self.descend_timeout_s)?;
        positive("max_descend_distance_m", self.max_descend_distance_m)?;
        non_negative("settle_time_s", self.settle_time_s)?;
        non_negative("settle_force_band_n", self.settle_force_band_n)?;
        positive("place_timeout_s", self.place_timeout_s)?;
        non_negative("release_duration_s", self.release_duration_s)?;
        positive("max_torque_nm", self.max_torque_nm)?;
        let pi = std::f64::consts::PI;
        for (field, v) in [
            (
                "max_rotation_from_hold_rad",
                self.max_rotation_from_hold_rad,
            ),
            (
                "max_tilt_from_vertical_rad",
                self.max_tilt_from_vertical_rad,
            ),
        ] {
            check(field, v, v > 0.0 && v <= pi, "finite, > 0 and <= pi")?;
        }
        Ok(())
    }
}

/// What one step commands, and why.
#[derive(Clone, Debug, PartialEq)]
pub struct Command {
    /// The velocity to command, EE frame (m/s of the force application point, rad/s).
    pub twist_ee: Twist<Ee>,
    /// The same twist in the base frame.
    pub twist_base: Twist<Base>,
    /// Open the gripper (Release and Done).
    pub open_gripper: bool,
    /// The state after this step.
    pub state: PlacingState,
    /// Transitions made in this step, in order (usually none).
    pub transitions: Vec<Transition>,
    /// Why motion is stopped, when it is (fault, watchdog).
    pub stop: Option<StopReason>,
    /// The source's estimate, when one was made this step.
    pub estimate: Option<WrenchEstimate>,
    /// The step's time, s on the caller's monotonic clock.
    pub time_s: f64,
    /// Why this step's tactile sample was not used, when it was refused.
    pub refused: Option<SampleRefusal>,
}

/// The stable-placing controller: the state machine, a [`WrenchSource`] and the admittance law.
///
/// Deterministic: the same inputs and `dt`s give the same commands. It needs no robot: feed it
/// the EE orientation, the raw F/T reading and any new tactile sample each control step.
#[derive(Clone, Debug)]
pub struct PlacingController<S: WrenchSource> {
    config: PlacingConfig,
    source: S,
    state: PlacingState,
    /// The last step's time, s (None before the first step).
    last_time_s: Option<f64>,
    time_s: f64,
    entered_s: f64,
    settled_since_s: Option<f64>,
    hold_orientation: Option<Rot<Base, Ee>>,
    fault: Option<StopReason>,
}

impl<S: WrenchSource> PlacingController<S> {
    /// Starts in Hold; the hold begins at the first step's time. Refuses a configuration
    /// (its own or the source's) with a non-finite or out-of-range value.
    pub fn new(config: PlacingConfig, source: S) -> Result<Self, ConfigError> {
        config.validate()?;
        source.validate()?;
        Ok(Self {
            config,
            source,
            state: PlacingState::Hold,
            last_time_s: None,
            time_s: 0.0,
            entered_s: 0.0,
            settled_since_s: None,
            hold_orientation: None,
            fault: None,
        })
    }

    /// The validated configuration.
    pub fn config(&self) -> &PlacingConfig {
        &self.config
    }
    /// The current state.
    pub fn state(&self) -> PlacingState {
        self.state
    }
    /// The last step's time, s on the caller's clock (0 before the first step).
    pub fn time_s(&self) -> f64 {
        self.time_s
    }
    /// The latched fault, if any.
    pub fn fault(&self) -> Option<StopReason> {
        self.fault
    }
    /// The wrench source.
    pub fn source(&self) -> &S {
        &self.source
    }
    /// The EE orientation fixed at the end of the hold.
    pub fn hold_orientation(&self) -> Option<Rot<Base, Ee>> {
        self.hold_orientation
    }

    /// Back to Hold with a fresh source (references are taken again; the hold begins at the
    /// next step). Refuses a source with an invalid configuration and keeps the old state then.
    pub fn reset(&mut self, source: S) -> Result<(), ConfigError> {
        *self = Self::new(self.config, source)?;
        Ok(())
    }

    fn go(&mut self, to: PlacingState, cause: TransitionCause, log: &mut Vec<Transition>) {
        log.push(Transition {
            from: self.state,
            to,
            time_s: self.time_s,
            cause,
        });
        self.state = to;
        self.entered_s = self.time_s;
        self.settled_since_s = None;
    }

    fn elapsed(&self) -> f64 {
        self.time_s - self.entered_s
    }

    fn finish(
        &self,
        twist_ee: Twist<Ee>,
        ee: &Rot<Base, Ee>,
        transitions: Vec<Transition>,
        stop: Option<StopReason>,
        estimate: Option<WrenchEstimate>,
    ) -> Command {
        let twist_base = if ee.is_finite() {
            twist_ee.rotate(ee)
        } else {
            Twist::zeros()
        };
        Command {
            twist_ee,
            twist_base,
            open_gripper: matches!(self.state, PlacingState::Release | PlacingState::Done),
            state: self.state,
            transitions,
            stop,
            estimate,
            time_s: self.time_s,
            refused: None,
        }
    }

    fn faulted(
        &mut self,
        reason: StopReason,
        ee: &Rot<Base, Ee>,
        mut log: Vec<Transition>,
        estimate: Option<WrenchEstimate>,
    ) -> Command {
        self.fault = Some(reason);
        self.go(
            PlacingState::Fault,
            TransitionCause::Fault(reason),
            &mut log,
        );
        self.finish(Twist::zeros(), ee, log, Some(reason), estimate)
    }

    /// One control step with the `inputs` of this instant; `dt` is the time since the
    /// previous step's [`StepInputs::time_s`]. Never panics; bad input gives a zero twist and a
    /// reason, and the returned twist is always finite and within the configured speed limits.
    pub fn step(&mut self, inputs: &StepInputs) -> Command {
        let mut c = self.step_unguarded(inputs);
        c.refused = self.source.take_refusal();
        let lim = &self.config.admittance;
        let (lin, ang) = (c.twist_ee.linear.norm(), c.twist_ee.angular.norm());
        let (lin_b, ang_b) = (c.twist_base.linear.norm(), c.twist_base.angular.norm());
        let within = |v: f64, max: f64| v.is_finite() && v <= max * (1.0 + GUARD_SLACK);
        if !(within(lin, lim.max_linear_m_s)
            && within(lin_b, lim.max_linear_m_s)
            && within(ang, lim.max_angular_rad_s)
            && within(ang_b, lim.max_angular_rad_s))
        {
            let reason = StopReason::CommandGuard {
                linear_m_s: lin,
                angular_rad_s: ang,
            };
            let refused = c.refused;
            let mut f = self.faulted(reason, &inputs.ee_in_base, c.transitions, c.estimate);
            f.refused = refused;
            return f;
        }
        c
    }

    fn step_unguarded(&mut self, inputs: &StepInputs) -> Command {
        let ee = inputs.ee_in_base;
        let log = Vec::new();
        if self.state == PlacingState::Fault {
            return self.finish(Twist::zeros(), &ee, log, self.fault, None);
        }
        let now = inputs.time_s;
        if !now.is_finite() {
            return self.faulted(StopReason::InvalidInput { what: "time_s" }, &ee, log, None);
        }
        match self.last_time_s {
            None => self.entered_s = now,
            Some(previous) => {
                let dt = now - previous;
                if !(dt > 0.0 && dt <= self.config.max_dt_s) {
                    return self.faulted(StopReason::InvalidDt { dt_s: dt }, &ee, log, None);
                }
            }
        }
        let dt = self.last_time_s.map_or(0.0, |p| now - p);
        self.last_time_s = Some(now);
        self.time_s = now;
        if self.state == PlacingState::Done {
            return self.finish(Twist::zeros(), &ee, log, None, None);
        }
        if !ee.is_finite() {
            return self.faulted(
                StopReason::InvalidInput { what: "ee_in_base" },
                &ee,
                log,
                None,
            );
        }
        let norm = ee.q.coords.norm();
        if (norm - 1.0).abs() > UNIT_QUATERNION_TOLERANCE {
            return self.faulted(StopReason::NonUnitRotation { norm }, &ee, log, None);
        }
        if !inputs.ft_raw.is_finite() {
            return self.faulted(StopReason::InvalidInput { what: "ft_raw" }, &ee, log, None);
        }
        if !inputs.ft_stamp_s.is_finite() {
            return self.faulted(
                StopReason::InvalidInput { what: "ft_stamp_s" },
                &ee,
                log,
                None,
            );
        }
        if inputs.tactile.is_some_and(|t| !t.is_finite()) {
            return self.faulted(StopReason::InvalidInput { what: "tactile" }, &ee, log, None);
        }
        if let Err(reason) =
            self.source
                .ft_processor_mut()
                .check_reading(&inputs.ft_raw, inputs.ft_stamp_s, now)
        {
            return self.faulted(reason, &ee, log, None);
        }
        let tilt = tilt_from_vertical(&ee);
        if tilt > self.config.max_tilt_from_vertical_rad {
            let reason = StopReason::TiltLimit {
                tilt_rad: tilt,
                max_rad: self.config.max_tilt_from_vertical_rad,
            };
            return self.faulted(reason, &ee, log, None);
        }
        if self.state == PlacingState::Hold {
            return self.hold_step(inputs, log);
        }
        let est = self.source.update(inputs, self.time_s, dt);
        if let Some(reason) = self.limits(&est) {
            return self.faulted(reason, &ee, log, Some(est));
        }
        // Only a sample that arrives now counts (each is judged once); a flagged one says
        // nothing.
        if self.config.stop_on_gross_slip
            && matches!(self.state, PlacingState::Descend | PlacingState::Place)
            && inputs
                .tactile
                .is_some_and(|t| t.gross_slip && t.frames_clear)
        {
            let reason = StopReason::GrossSlip {
                state: self.state.as_str(),
            };
            return self.faulted(reason, &ee, log, Some(est));
        }
        self.active_step(inputs, dt, est, log)
    }

    fn hold_step(&mut self, inputs: &StepInputs, mut log: Vec<Transition>) -> Command {
        let ee = inputs.ee_in_base;
        self.source.observe_reference(inputs, self.time_s);
        if self.elapsed() >= self.config.hold_duration_s && self.source.reference_ready() {
            if let Err(reason) = self.source.take_reference() {
                return self.faulted(reason, &ee, log, None);
            }
            self.hold_orientation = Some(ee);
            self.go(
                PlacingState::Descend,
                TransitionCause::ReferencesTaken,
                &mut log,
            );
            return self.finish(self.descend_twist(&ee), &ee, log, None, None);
        } else if self.elapsed() >= self.config.hold_timeout_s {
            let reason = self
                .source
                .take_reference()
                .err()
                .unwrap_or(StopReason::ReferenceMissing { what: "references" });
            return self.faulted(reason, &ee, log, None);
        }
        self.finish(Twist::zeros(), &ee, log, None, None)
    }

    fn limits(&self, est: &WrenchEstimate) -> Option<StopReason> {
        let f = est.ft_unfiltered.force.norm();
        if f > self.config.max_force_n {
            return Some(StopReason::ForceLimit {
                force_n: f,
                max_n: self.config.max_force_n,
            });
        }
        let t = est.ft_unfiltered.torque.norm();
        if t > self.config.max_torque_nm {
            return Some(StopReason::TorqueLimit {
                torque_nm: t,
                max_nm: self.config.max_torque_nm,
            });
        }
        None
    }

    fn active_step(
        &mut self,
        inputs: &StepInputs,
        dt: f64,
        est: WrenchEstimate,
        mut log: Vec<Transition>,
    ) -> Command {
        let ee = inputs.ee_in_base;
        let cfg = self.config;
        if self.state == PlacingState::Descend {
            let fz = est.force_base.z();
            if fz > cfg.contact_force_n {
                self.go(
                    PlacingState::Place,
                    TransitionCause::Contact { force_z_n: fz },
                    &mut log,
                );
            } else if self.elapsed() > cfg.descend_timeout_s {
                let reason = StopReason::DescendTimeout {
                    elapsed_s: self.elapsed(),
                };
                return self.faulted(reason, &ee, log, Some(est));
            } else if cfg.descend_speed_m_s * (self.elapsed() + dt) > cfg.max_descend_distance_m {
                // The distance after this command (one more step of `dt`) would pass the limit.
                let reason = StopReason::DescendDistance {
                    distance_m: cfg.descend_speed_m_s * self.elapsed(),
                    max_m: cfg.max_descend_distance_m,
                };
                return self.faulted(reason, &ee, log, Some(est));
            } else {
                let twist = self.descend_twist(&ee);
                return self.finish(twist, &ee, log, None, Some(est));
            }
        }
        if self.state == PlacingState::Place {
            if self.elapsed() >= cfg.place_timeout_s {
                if est.unavailable.is_some() {
                    let reason = StopReason::PlaceTimeoutWithoutData {
                        tactile_age_s: est.tactile_age_s,
                    };
                    return self.faulted(reason, &ee, log, Some(est));
                }
                self.go(
                    PlacingState::Release,
                    TransitionCause::PlaceTimeout,
                    &mut log,
                );
                return self.finish(Twist::zeros(), &ee, log, None, Some(est));
            }
            if let Some(reason) = est.unavailable {
                self.settled_since_s = None;
                return self.finish(Twist::zeros(), &ee, log, Some(reason), Some(est));
            }
            let force_ok = (est.force_base.z() - cfg.admittance.target_force_n).abs()
                <= cfg.settle_force_band_n;
            if est.inside_tolerance && force_ok {
                let since = *self.settled_since_s.get_or_insert(self.time_s);
                if self.time_s - since >= cfg.settle_time_s {
                    self.go(PlacingState::Release, TransitionCause::Settled, &mut log);
                    return self.finish(Twist::zeros(), &ee, log, None, Some(est));
                }
            } else {
                self.settled_since_s = None;
            }
            let twist = cfg.admittance.twist(&est.wrench_ee, &ee);
            if let Some(reason) = self.tilt_check(&ee, &twist, dt) {
                return self.faulted(reason, &ee, log, Some(est));
            }
            return self.finish(twist, &ee, log, None, Some(est));
        }
        // Release.
        if self.elapsed() >= cfg.release_duration_s {
            self.go(PlacingState::Done, TransitionCause::Released, &mut log);
        }
        self.finish(Twist::zeros(), &ee, log, None, Some(est))
    }

    /// `descend_speed_m_s` along base -z, expressed in the EE frame.
    fn descend_twist(&self, ee: &Rot<Base, Ee>) -> Twist<Ee> {
        let down = V3::<Base>::new(0.0, 0.0, -self.config.descend_speed_m_s.abs());
        Twist::new(ee.inverse() * down, V3::zeros())
    }

    /// The orientation this command would reach after `dt` must stay inside the tilt ranges.
    fn tilt_check(&self, ee: &Rot<Base, Ee>, twist: &Twist<Ee>, dt: f64) -> Option<StopReason> {
        let next = integrate_rotation(ee, &twist.angular, dt);
        let tilt = tilt_from_vertical(&next);
        if tilt > self.config.max_tilt_from_vertical_rad {
            return Some(StopReason::TiltLimit {
                tilt_rad: tilt,
                max_rad: self.config.max_tilt_from_vertical_rad,
            });
        }
        if let Some(hold) = self.hold_orientation {
            let turned = (hold.inverse() * next).angle();
            if turned > self.config.max_rotation_from_hold_rad {
                return Some(StopReason::RotationLimit {
                    rotation_rad: turned,
                    max_rad: self.config.max_rotation_from_hold_rad,
                });
            }
        }
        None
    }
}
