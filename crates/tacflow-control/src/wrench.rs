//! Wrench sources: the F/T baseline (paper eq. 2) and the tactile Curl/Diff estimate
//! (paper eqs. 3-4), both behind [`WrenchSource`].
//!
//! A source turns one control step's raw inputs into the wrench at the force application point,
//! EE frame ([`WrenchEstimate::wrench_ee`]), the quantity `w_current` of the admittance law.
//!
//! # Sign conventions
//! The wrench is the *external* wrench acting on the gripper (the desk's reaction transmitted
//! through the object): pressing the object down on the desk gives a positive base-frame F_z,
//! and a desk contact at point C gives the torque `(C - P) x F` about the force application
//! point P. The tactile estimate is built to have the same signs (see [`TactileGains`]).

use nalgebra::Vector3;

use super::frames::{tactile_to_ee, Base, Ee, FtSensor, Rot, Tactile, Wrench, V3};
use super::stop::StopReason;
use super::validate::{
    finite, non_negative, positive, robust_mean, ConfigError, SampleRefusal, MAX_REFERENCE_SAMPLES,
};
use tacflow::{pair_features, PairFeatures};
use tacflow::{SensorScale, TactileFrame};

/// How the wrist F/T sensor sits relative to the EE frame: the constants `R` and `d` of paper
/// eq. 2, fixed by the gripper's mechanics.
///
/// Eq. 2 is implemented as written, `F = R F'`, `tau = R tau' + d x (R F')`, with `d` expressed
/// in the EE frame and pointing from the force application point P to the sensor origin S.
/// That is the reading under which eq. 2 is exact: a wrench measured about S is, about P,
/// `tau_P = tau_S + (S - P) x F`. The paper words `d` as "from the F/T sensor coordinate to the
/// EE coordinate, in the F/T sensor coordinate", i.e. `P - S` in sensor axes, which is the same
/// vector up to its sign and a rotation; [`FtMount::from_ee_origin_in_sensor`] takes it in that
/// form and converts it. The test `eq2_force_at_the_application_point_has_no_torque_there`
/// pins the physics down (a force applied at P has no torque about P).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FtMount {
    /// R of eq. 2: maps F/T-sensor-frame vectors to the EE frame.
    pub ee_from_ft: Rot<Ee, FtSensor>,
    /// d of eq. 2: the sensor origin S relative to the force application point P, EE frame, m.
    pub sensor_origin_in_ee_m: V3<Ee>,
}

impl Default for FtMount {
    /// Sensor axes aligned with the EE axes, sensor origin 0.1 m above the force application
    /// point (along EE +z, towards the wrist).
    fn default() -> Self {
        Self {
            ee_from_ft: Rot::identity(),
            sensor_origin_in_ee_m: V3::new(0.0, 0.0, 0.1),
        }
    }
}

impl FtMount {
    /// From the position of the force application point measured in the F/T sensor frame (m),
    /// the way a CAD model or a calibration usually gives it.
    pub fn from_ee_origin_in_sensor(
        ee_from_ft: Rot<Ee, FtSensor>,
        ee_origin_in_sensor_m: V3<FtSensor>,
    ) -> Self {
        Self {
            ee_from_ft,
            sensor_origin_in_ee_m: -(ee_from_ft * ee_origin_in_sensor_m),
        }
    }

    /// `Ok` when the rotation is a finite unit quaternion and `d` is finite.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let q = self.ee_from_ft.q.coords;
        let norm = q.norm();
        crate::validate::check(
            "ft.mount.ee_from_ft",
            norm,
            (norm - 1.0).abs() <= crate::validate::UNIT_QUATERNION_TOLERANCE,
            "a finite unit quaternion",
        )?;
        for c in self.sensor_origin_in_ee_m.v.iter() {
            finite("ft.mount.sensor_origin_in_ee_m", *c)?;
        }
        Ok(())
    }

    /// Paper eq. 2: the wrench at the force application point, EE frame, from a reading in the
    /// sensor frame (N, N m).
    pub fn wrench_at_ee(&self, reading: &Wrench<FtSensor>) -> Wrench<Ee> {
        let force = self.ee_from_ft * reading.force;
        let torque = self.ee_from_ft * reading.torque + self.sensor_origin_in_ee_m.cross(&force);
        Wrench::new(force, torque)
    }

    /// The inverse of eq. 2: what the sensor reads for a wrench at the force application point
    /// (for simulators and tests).
    pub fn wrench_at_sensor(&self, at_ee: &Wrench<Ee>) -> Wrench<FtSensor> {
        let torque_ee = at_ee.torque - self.sensor_origin_in_ee_m.cross(&at_ee.force);
        let ft_from_ee = self.ee_from_ft.inverse();
        Wrench::new(ft_from_ee * at_ee.force, ft_from_ee * torque_ee)
    }
}

/// First-order low-pass filter, `y += alpha (x - y)` with `alpha = 1 - exp(-2 pi f_c dt)`, the
/// exact discretisation of `tau dy/dt = x - y` with `tau = 1 / (2 pi f_c)` for a sample held
/// over `dt`. The first sample initialises the output. Unitless: filters whatever it is given.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LowPass {
    /// Cut-off frequency, Hz (-3 dB point of the continuous filter). Non-positive: no filtering.
    pub cutoff_hz: f64,
    state: Option<[f64; 6]>,
}

impl LowPass {
    /// A filter with cut-off `cutoff_hz` (Hz), no sample seen yet.
    pub fn new(cutoff_hz: f64) -> Self {
        Self {
            cutoff_hz,
            state: None,
        }
    }
    /// The smoothing factor for a step of `dt` s.
    pub fn alpha(&self, dt: f64) -> f64 {
        if self.cutoff_hz > 0.0 && self.cutoff_hz.is_finite() {
            1.0 - (-2.0 * std::f64::consts::PI * self.cutoff_hz * dt).exp()
        } else {
            1.0
        }
    }
    /// Forgets the state: the next sample initialises the output again.
    pub fn reset(&mut self) {
        self.state = None;
    }
    /// Filters one 6-vector sample taken `dt` s after the previous one.
    pub fn update(&mut self, x: [f64; 6], dt: f64) -> [f64; 6] {
        let a = self.alpha(dt);
        let y = match self.state {
            None => x,
            Some(mut y) => {
                for (yi, xi) in y.iter_mut().zip(x) {
                    *yi += a * (xi - *yi);
                }
                y
            }
        };
        self.state = Some(y);
        y
    }
}

fn to6<F: super::frames::Frame>(w: &Wrench<F>) -> [f64; 6] {
    let (f, t) = (w.force.v, w.torque.v);
    [f.x, f.y, f.z, t.x, t.y, t.z]
}

fn from6<F: super::frames::Frame>(a: [f64; 6]) -> Wrench<F> {
    Wrench::new(V3::new(a[0], a[1], a[2]), V3::new(a[3], a[4], a[5]))
}

/// Settings of the F/T processing shared by both sources.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FtConfig {
    /// Where the sensor sits (eq. 2's `R` and `d`).
    pub mount: FtMount,
    /// Cut-off of the first-order low-pass on the offset-removed reading, Hz. 5 Hz: well above
    /// the placing motion (about 0.1-1 Hz), well below the 200 Hz sample rate and its noise.
    /// 0: no filtering.
    pub cutoff_hz: f64,
    /// A reading whose stamp is older than this at the step is a fault, s. 0.05 s: ten control
    /// periods at 200 Hz; F/T sensors deliver at 0.5-7 kHz, so a reading that old means the
    /// sensor or its driver stopped.
    pub max_age_s: f64,
    /// Bit-identical readings (all six components) with advancing stamps for longer than this
    /// are a frozen sensor, a fault, s. 2 s is 400 readings at 200 Hz: a live sensor's noise
    /// (about one resolution step) never repeats that long. `None` turns the check off, for a
    /// noiseless simulated sensor only.
    pub frozen_after_s: Option<f64>,
}

impl Default for FtConfig {
    fn default() -> Self {
        Self {
            mount: FtMount::default(),
            cutoff_hz: 5.0,
            max_age_s: 0.05,
            frozen_after_s: Some(2.0),
        }
    }
}

impl FtConfig {
    /// `Ok` when every value is usable (see each field).
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.mount.validate()?;
        non_negative("ft.cutoff_hz", self.cutoff_hz)?;
        positive("ft.max_age_s", self.max_age_s)?;
        if let Some(f) = self.frozen_after_s {
            positive("ft.frozen_after_s", f)?;
        }
        Ok(())
    }
}

/// Force floor of the offset's outlier band, N: eight resolution steps of a typical 500 N
/// sensor, so a quantised or slowly settling hold keeps every sample; only readings that are
/// wrong by far more (a spike, a dropped packet) are left out.
const OFFSET_FORCE_FLOOR_N: f64 = 2.0;
/// Torque floor of the offset's outlier band, N m (as the force floor, for a 4 N m sensor).
const OFFSET_TORQUE_FLOOR_NM: f64 = 0.05;

/// F/T processing: offset taken in the tilted pose before contact, subtracted, low-passed, then
/// moved to the force application point by eq. 2.
///
/// The offset holds the weight of the gripper and the object in the hold pose (and any cable
/// preload); like the paper we keep it fixed while the controller turns the EE by a few degrees.
#[derive(Clone, Debug)]
pub struct FtProcessor {
    /// The settings it was built with.
    pub config: FtConfig,
    filter: LowPass,
    offset_readings: Vec<[f64; 6]>,
    offset_dropped: usize,
    offset: Option<Wrench<FtSensor>>,
    newest_stamp_s: Option<f64>,
    unchanged: Option<(Wrench<FtSensor>, f64)>,
}

/// One processed F/T step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FtOutput {
    /// Offset removed, filtered, at the force application point, EE frame (N, N m).
    pub at_ee: Wrench<Ee>,
    /// Offset removed, unfiltered, in the sensor frame (N, N m): for the safety limits.
    pub unfiltered_sensor: Wrench<FtSensor>,
}

impl FtProcessor {
    /// A processor with no offset yet.
    pub fn new(config: FtConfig) -> Self {
        Self {
            config,
            filter: LowPass::new(config.cutoff_hz),
            offset_readings: Vec::new(),
            offset_dropped: 0,
            offset: None,
            newest_stamp_s: None,
            unchanged: None,
        }
    }

    /// Checks one reading's stamp (s, the step's monotonic clock) against the step time
    /// `now_s`: not from the future, not older than a reading already used, not older than
    /// [`FtConfig::max_age_s`], not frozen ([`FtConfig::frozen_after_s`]). Numbers must be
    /// finite already (the controller checks that first).
    pub fn check_reading(
        &mut self,
        raw: &Wrench<FtSensor>,
        stamp_s: f64,
        now_s: f64,
    ) -> Result<(), StopReason> {
        if stamp_s > now_s {
            return Err(StopReason::StampInFuture {
                what: "ft_stamp_s",
                stamp_s,
                now_s,
            });
        }
        if let Some(newest) = self.newest_stamp_s {
            if stamp_s < newest {
                return Err(StopReason::OutOfOrderFt {
                    stamp_s,
                    newest_s: newest,
                });
            }
        }
        let age = now_s - stamp_s;
        if age > self.config.max_age_s {
            return Err(StopReason::StaleFt {
                age_s: age,
                max_age_s: self.config.max_age_s,
            });
        }
        let is_new = self.newest_stamp_s.is_none_or(|n| stamp_s > n);
        self.newest_stamp_s = Some(stamp_s);
        if is_new {
            match self.unchanged {
                Some((w, since)) if w == *raw => {
                    let unchanged_s = stamp_s - since;
                    if self.config.frozen_after_s.is_some_and(|f| unchanged_s > f) {
                        return Err(StopReason::FrozenFt { unchanged_s });
                    }
                }
                _ => self.unchanged = Some((*raw, stamp_s)),
            }
        }
        Ok(())
    }

    /// Adds one reading to the offset (hold phase); at most [`MAX_REFERENCE_SAMPLES`] are kept.
    pub fn observe_offset(&mut self, raw: &Wrench<FtSensor>) {
        if self.offset_readings.len() < MAX_REFERENCE_SAMPLES {
            self.offset_readings.push(to6(raw));
        }
    }

    /// Fixes the offset as the outlier-robust mean of the readings observed (per component,
    /// readings beyond six robust sigmas of the median dropped: one wild reading cannot shift
    /// it); false when there were none.
    pub fn take_offset(&mut self) -> bool {
        if self.offset_readings.is_empty() {
            return false;
        }
        let mut offset = [0.0; 6];
        let mut dropped = 0;
        for (i, o) in offset.iter_mut().enumerate() {
            let column: Vec<f64> = self.offset_readings.iter().map(|r| r[i]).collect();
            let floor = if i < 3 {
                OFFSET_FORCE_FLOOR_N
            } else {
                OFFSET_TORQUE_FLOOR_NM
            };
            if let Some((m, d)) = robust_mean(&column, floor) {
                *o = m;
                dropped = dropped.max(d);
            }
        }
        self.offset = Some(from6(offset));
        self.offset_dropped = dropped;
        self.filter.reset();
        true
    }

    /// The offset fixed by [`FtProcessor::take_offset`], sensor frame, N and N m.
    pub fn offset(&self) -> Option<Wrench<FtSensor>> {
        self.offset
    }

    /// Readings observed for the offset so far.
    pub fn offset_samples(&self) -> u32 {
        self.offset_readings.len() as u32
    }

    /// The most readings dropped as outliers from one component of the offset.
    pub fn offset_outliers(&self) -> usize {
        self.offset_dropped
    }

    /// Processes one raw reading (N, N m, sensor frame) taken `dt` s after the previous one.
    pub fn update(&mut self, raw: &Wrench<FtSensor>, dt: f64) -> FtOutput {
        let unfiltered = *raw - self.offset.unwrap_or_default();
        let filtered: Wrench<FtSensor> = from6(self.filter.update(to6(&unfiltered), dt));
        FtOutput {
            at_ee: self.config.mount.wrench_at_ee(&filtered),
            unfiltered_sensor: unfiltered,
        }
    }
}

/// The tactile features of one pair of frames (sensor 1 and sensor 2 taken together), as the
/// controller receives them.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct TactileSample {
    /// Diff (px) and combined Curl (dimensionless), sensor 1's tactile frame, sensor 2 mirrored.
    pub pair: PairFeatures,
    /// Both frames had clear flags (a flagged frame is not acted on).
    pub frames_clear: bool,
    /// When the frames were captured, s on the controller's monotonic clock (the clock of
    /// [`StepInputs::time_s`]); for two cameras, the older of the two captures.
    pub captured_s: f64,
    /// Either frame reported gross slip (`ContactFrame::gross_slip`: the contact slid half a
    /// lattice spacing against the gel); acted on with
    /// [`PlacingConfig::stop_on_gross_slip`](crate::PlacingConfig::stop_on_gross_slip).
    pub gross_slip: bool,
}

impl TactileSample {
    /// From the two trackers' frames of the same instant; sensor 2 faces sensor 1, so its curl
    /// is mirrored (`pair_features(.., true)`).
    /// `captured_s`: capture time, s on the controller's clock.
    pub fn from_frames(first: &TactileFrame, second: &TactileFrame, captured_s: f64) -> Self {
        Self {
            pair: pair_features(first, second, true),
            frames_clear: first.flags.is_clear() && second.flags.is_clear(),
            captured_s,
            gross_slip: first.contact.gross_slip || second.contact.gross_slip,
        }
    }

    /// From already computed Curl (dimensionless) and Diff (px), captured at `captured_s` (s on
    /// the controller's clock).
    pub fn from_features(curl: f32, diff_px: f32, captured_s: f64) -> Self {
        Self {
            pair: PairFeatures {
                diff_px: Some(diff_px),
                curl: Some(curl),
                curl_first: Some(curl),
                curl_second: None,
            },
            frames_clear: true,
            captured_s,
            gross_slip: false,
        }
    }

    /// Curl and Diff when both exist and the frames were clear.
    pub fn usable(&self) -> Option<(f64, f64)> {
        if !self.frames_clear {
            return None;
        }
        Some((self.pair.curl? as f64, self.pair.diff_px? as f64))
    }

    /// True when every number present is finite, the capture stamp included.
    pub fn is_finite(&self) -> bool {
        let p = &self.pair;
        [p.curl, p.diff_px, p.curl_first, p.curl_second]
            .iter()
            .flatten()
            .all(|v| v.is_finite())
            && self.captured_s.is_finite()
    }
}

/// One control step's raw inputs, each time-stamped on one monotonic clock (s, any origin:
/// `std::time::Instant` since start, ROS steady time, a simulator's clock).
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct StepInputs {
    /// The step's time, s on the monotonic clock. Must increase from step to step, by at most
    /// [`PlacingConfig::max_dt_s`](crate::PlacingConfig::max_dt_s).
    pub time_s: f64,
    /// EE orientation from the robot's forward kinematics (a unit quaternion; a rotation
    /// matrix through [`Rot::from_matrix`], which repairs nothing).
    pub ee_in_base: Rot<Base, Ee>,
    /// Raw F/T reading, sensor frame, N and N m (offset not removed).
    pub ft_raw: Wrench<FtSensor>,
    /// When `ft_raw` was measured, s on the same clock.
    pub ft_stamp_s: f64,
    /// A tactile sample that arrived since the last step, if any (10-25 Hz against 200 Hz
    /// steps: most steps carry none, the source holds the newest one).
    pub tactile: Option<TactileSample>,
}

/// What a source makes of one step.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct WrenchEstimate {
    /// `w_current`: the wrench at the force application point, EE frame, N and N m.
    pub wrench_ee: Wrench<Ee>,
    /// The force in the base frame, N (its z is the pushing force compared with 1 N and F_tz).
    pub force_base: V3<Base>,
    /// The source's roll and pitch residuals: `[tau_x, tau_y]` N m for the F/T source,
    /// `[Diff px, Curl]` (reference-subtracted) for the tactile source.
    pub residual: [f64; 2],
    /// Both residuals inside the source's tolerances.
    pub inside_tolerance: bool,
    /// Age of the newest usable tactile sample, s (tactile source only).
    pub tactile_age_s: Option<f64>,
    /// Offset-removed, unfiltered F/T reading in the sensor frame (for the safety limits).
    pub ft_unfiltered: Wrench<FtSensor>,
    /// Why the torque part cannot be used this step (stale tactile data); the controller then
    /// commands zero velocity while it stays in its state.
    pub unavailable: Option<StopReason>,
}

/// A source of `w_current`.
pub trait WrenchSource {
    /// Short name for reports ("ft", "tactile").
    fn name(&self) -> &'static str;
    /// `Ok` when the source's settings are usable (called by the controller's constructor).
    fn validate(&self) -> Result<(), ConfigError>;
    /// The F/T processing (both sources take the force from the F/T sensor).
    fn ft_processor_mut(&mut self) -> &mut FtProcessor;
    /// Why the sample of the last `observe_reference` or `update` was refused, if it was
    /// (cleared by the call).
    fn take_refusal(&mut self) -> Option<SampleRefusal> {
        None
    }
    /// Hold phase: one step of reference taking (offsets, tactile reference).
    fn observe_reference(&mut self, inputs: &StepInputs, time_s: f64);
    /// True once enough reference samples were seen to fix the references.
    fn reference_ready(&self) -> bool;
    /// End of the hold: fix the references. `Err` says what is missing.
    fn take_reference(&mut self) -> Result<(), StopReason>;
    /// Every step after the hold; `time_s` is the controller's clock, `dt` the step, s.
    fn update(&mut self, inputs: &StepInputs, time_s: f64, dt: f64) -> WrenchEstimate;
}

fn force_in_base(ee_in_base: &Rot<Base, Ee>, w: &Wrench<Ee>) -> V3<Base> {
    *ee_in_base * w.force
}

/// The baseline: the whole wrench from the wrist F/T sensor (paper section III-B, eq. 2).
#[derive(Clone, Debug)]
pub struct FtWrenchSource {
    /// The F/T processing.
    pub ft: FtProcessor,
    /// Roll and pitch torque tolerance for "placed", N m. 0.004 N m: twice the admittance
    /// torque dead band (0.002 N m), so "placed" means the command has all but stopped, not
    /// that the EE is still turning slowly.
    pub torque_tolerance_nm: f64,
}

impl FtWrenchSource {
    /// The F/T source with the default tolerance.
    pub fn new(config: FtConfig) -> Self {
        Self {
            ft: FtProcessor::new(config),
            torque_tolerance_nm: 0.004,
        }
    }
}

impl Default for FtWrenchSource {
    fn default() -> Self {
        Self::new(FtConfig::default())
    }
}

impl WrenchSource for FtWrenchSource {
    fn name(&self) -> &'static str {
        "ft"
    }
    fn validate(&self) -> Result<(), ConfigError> {
        self.ft.config.validate()?;
        finite("ft_source.torque_tolerance_nm", self.torque_tolerance_nm)
    }
    fn ft_processor_mut(&mut self) -> &mut FtProcessor {
        &mut self.ft
    }
    fn observe_reference(&mut self, inputs: &StepInputs, _time_s: f64) {
        self.ft.observe_offset(&inputs.ft_raw);
    }
    fn reference_ready(&self) -> bool {
        self.ft.offset_samples() > 0
    }
    fn take_reference(&mut self) -> Result<(), StopReason> {
        if self.ft.take_offset() {
            Ok(())
        } else {
            Err(StopReason::ReferenceMissing { what: "ft offset" })
        }
    }
    fn update(&mut self, inputs: &StepInputs, _time_s: f64, dt: f64) -> WrenchEstimate {
        let out = self.ft.update(&inputs.ft_raw, dt);
        let t = out.at_ee.torque;
        let tol = self.torque_tolerance_nm;
        WrenchEstimate {
            wrench_ee: out.at_ee,
            force_base: force_in_base(&inputs.ee_in_base, &out.at_ee),
            residual: [t.x(), t.y()],
            inside_tolerance: t.x().abs() <= tol && t.y().abs() <= tol,
            tactile_age_s: None,
            ft_unfiltered: out.unfiltered_sensor,
            unavailable: None,
        }
    }
}

/// Gains turning tactile features into equivalent torques at the force application point.
///
/// Signs (derived in the module docs of [`crate`] from the paper's observations):
/// - pitch, EE frame: `tau_y = -curl_to_torque_nm * (Curl - Curl_ref)`. A desk contact left of
///   the force application point (EE -x) gives `tau_y > 0` and, per paper IV-A, a clockwise
///   marker rotation as sensor 1 displays it (x right, z up), i.e. a negative Curl.
/// - roll, tactile frame: `tau_x = -diff_to_torque_nm_per_px * (Diff - Diff_ref)`. A contact on
///   finger 1's side (EE -y) gives `tau_x < 0` and, per paper IV-B, the larger upward marker
///   displacement on sensor 1, i.e. a positive Diff.
///
/// The magnitudes set how hard the same admittance gain turns the EE per unit feature; the
/// defaults make a Curl of 0.05 or a Diff of 5 px worth 0.1 N m, about the torque of 5 N at
/// 2 cm, and are starting values, not a calibration of a particular gel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TactileGains {
    /// N m per unit Curl (Curl is dimensionless).
    pub curl_to_torque_nm: f64,
    /// N m per px of Diff.
    pub diff_to_torque_nm_per_px: f64,
}

impl Default for TactileGains {
    fn default() -> Self {
        Self {
            curl_to_torque_nm: 2.0,
            diff_to_torque_nm_per_px: 0.02,
        }
    }
}

impl TactileGains {
    /// These gains per mm of gel for a sensor seen at `scale` (mm per px): the Diff gain in
    /// N m per mm, `diff_to_torque_nm_per_px / mm_per_px`; Curl's needs no scale.
    pub fn to_mm(&self, scale: &SensorScale) -> TactileGainsMm {
        TactileGainsMm {
            curl_to_torque_nm: self.curl_to_torque_nm,
            diff_to_torque_nm_per_mm: self.diff_to_torque_nm_per_px / scale.mm_per_px(),
        }
    }
}

/// The tactile gains stated per mm of gel instead of per camera px: the same gains serve a
/// sensor decoded at any resolution, and [`TactileGainsMm::to_px`] derives the px gains the
/// controller runs on. Signs and axes as [`TactileGains`].
///
/// ```
/// use tacflow::SensorScale;
/// use tacflow_control::{TactileGains, TactileGainsMm};
///
/// let mm = TactileGainsMm::default();
/// // At a 320 px-wide GelSight Mini frame they are the px defaults.
/// let px = mm.to_px(&SensorScale::gelsight_mini(320)?);
/// assert!((px.diff_to_torque_nm_per_px - TactileGains::default().diff_to_torque_nm_per_px).abs() < 1e-12);
/// // At 640 px a px is half as long: half the torque per px of Diff.
/// let hi = mm.to_px(&SensorScale::gelsight_mini(640)?);
/// assert!((hi.diff_to_torque_nm_per_px - 0.5 * px.diff_to_torque_nm_per_px).abs() < 1e-12);
/// # Ok::<(), tacflow::TacflowError>(())
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TactileGainsMm {
    /// N m per unit Curl (Curl is dimensionless).
    pub curl_to_torque_nm: f64,
    /// N m per mm of Diff on the gel.
    pub diff_to_torque_nm_per_mm: f64,
}

impl TactileGainsMm {
    /// The px gains for a sensor seen at `scale` (mm per px):
    /// `diff_to_torque_nm_per_px = diff_to_torque_nm_per_mm * mm_per_px`.
    pub fn to_px(&self, scale: &SensorScale) -> TactileGains {
        TactileGains {
            curl_to_torque_nm: self.curl_to_torque_nm,
            diff_to_torque_nm_per_px: self.diff_to_torque_nm_per_mm * scale.mm_per_px(),
        }
    }
}

impl Default for TactileGainsMm {
    /// [`TactileGains::default`] at a 320 px-wide GelSight Mini frame (18.6 mm over 320 px):
    /// 2 N m per unit Curl and 0.344 N m per mm of Diff.
    fn default() -> Self {
        let px = TactileGains::default();
        TactileGainsMm {
            curl_to_torque_nm: px.curl_to_torque_nm,
            diff_to_torque_nm_per_mm: px.diff_to_torque_nm_per_px * 320.0
                / tacflow::GELSIGHT_MINI_WIDTH_MM,
        }
    }
}

/// Settings of [`TactileWrenchSource`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TactileConfig {
    /// The F/T processing (force and yaw torque).
    pub ft: FtConfig,
    /// Curl and Diff to torque.
    pub gains: TactileGains,
    /// A held sample older than this stops motion, s. 0.25 s: two and a half frame periods at
    /// 10 Hz.
    pub max_age_s: f64,
    /// |Curl - Curl_ref| tolerance for "placed", dimensionless. The default 0.002 is 0.004 N m
    /// through the default gains: twice the admittance torque dead band, the same tolerance as
    /// the F/T source's. A weak feature (a small lever at the desk) must not read as "placed"
    /// while the EE still turns.
    pub curl_tolerance: f64,
    /// |Diff - Diff_ref| tolerance for "placed", px. Default 0.2 px (0.004 N m, as Curl's).
    /// A negative tolerance never counts as placed (as for `curl_tolerance`).
    pub diff_tolerance_px: f64,
    /// |Curl| beyond this is refused as implausible, dimensionless. 0.5 is a pattern turned by
    /// 0.25 rad (curl ~ 2 theta): its edge markers would have moved by more than a lattice
    /// step, which the tracker cannot follow, and a grasped object turned that far in the grasp
    /// has slipped.
    pub max_plausible_curl: f64,
    /// |Diff| beyond this is refused as implausible, px. 60 px is a quarter of a 240 px-high
    /// GelSight Mini frame: mean z displacements that far apart mean gels sheared by
    /// millimetres, beyond where they slip, or a lost track.
    pub max_plausible_diff_px: f64,
    /// Bit-identical features (Curl, Diff, both sensors' curls) with advancing stamps for
    /// longer than this are a frozen camera: refused, s. 0.5 s (5 frames at 10 Hz): camera noise
    /// never reproduces a tracked field exactly; together with `max_age_s` it stops motion
    /// after 0.75 s, before the 1 s settle time can read frozen frames as placed.
    pub frozen_after_s: f64,
    /// Subtract the Curl and Diff averaged over the hold (the tilted pose before contact), the
    /// tactile counterpart of the F/T offset. Near zero when the trackers were calibrated in the
    /// hold pose, as in the paper; it removes the grasp's own field when they were not.
    pub subtract_hold_reference: bool,
}

impl Default for TactileConfig {
    fn default() -> Self {
        Self {
            ft: FtConfig::default(),
            gains: TactileGains::default(),
            max_age_s: 0.25,
            curl_tolerance: 0.002,
            diff_tolerance_px: 0.2,
            subtract_hold_reference: true,
            max_plausible_curl: 0.5,
            max_plausible_diff_px: 60.0,
            frozen_after_s: 0.5,
        }
    }
}

impl TactileConfig {
    /// `Ok` when every value is usable (see each field).
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.ft.validate()?;
        finite(
            "tactile.gains.curl_to_torque_nm",
            self.gains.curl_to_torque_nm,
        )?;
        finite(
            "tactile.gains.diff_to_torque_nm_per_px",
            self.gains.diff_to_torque_nm_per_px,
        )?;
        positive("tactile.max_age_s", self.max_age_s)?;
        finite("tactile.curl_tolerance", self.curl_tolerance)?;
        finite("tactile.diff_tolerance_px", self.diff_tolerance_px)?;
        positive("tactile.max_plausible_curl", self.max_plausible_curl)?;
        positive("tactile.max_plausible_diff_px", self.max_plausible_diff_px)?;
        positive("tactile.frozen_after_s", self.frozen_after_s)
    }
}

/// Curl floor of the tactile reference's outlier band: ten "placed" tolerances, so tracker
/// noise never drops a sample; a wild one (a mis-tracked frame) is left out.
const REFERENCE_CURL_FLOOR: f64 = 0.02;
/// Diff floor of the tactile reference's outlier band, px (ten "placed" tolerances).
const REFERENCE_DIFF_FLOOR_PX: f64 = 2.0;

/// The paper's method: roll and pitch torques from Diff and Curl, the force (and yaw torque)
/// from the F/T sensor.
///
/// `wrench_ee.torque = R_ee<-tactile (tau_x, 0, 0) + (0, tau_y, tau_z_ft)`: Diff is a roll torque
/// about the tactile x axis and is rotated into the EE frame (paper IV-B); Curl is measured in
/// the gel plane, which is fixed to the fingers, so it is a torque about EE y already (eq. 3);
/// tactile features do not see yaw, which stays the F/T value.
#[derive(Clone, Debug)]
pub struct TactileWrenchSource {
    /// The settings it was built with.
    pub config: TactileConfig,
    /// The F/T processing (force and yaw torque).
    pub ft: FtProcessor,
    /// Newest usable (curl, diff px) and its capture time on the controller's clock, s.
    held: Option<((f64, f64), f64)>,
    /// Newest capture stamp seen (accepted or not), s.
    newest_stamp_s: Option<f64>,
    /// The features of the newest sample and since when (s) they have not changed.
    unchanged: Option<(PairFeatures, f64)>,
    refusal: Option<SampleRefusal>,
    reference_samples: Vec<(f64, f64)>,
    reference: (f64, f64),
}

impl TactileWrenchSource {
    /// A source with no sample and no reference yet.
    pub fn new(config: TactileConfig) -> Self {
        Self {
            config,
            ft: FtProcessor::new(config.ft),
            held: None,
            newest_stamp_s: None,
            unchanged: None,
            refusal: None,
            reference_samples: Vec::new(),
            reference: (0.0, 0.0),
        }
    }

    /// The (Curl, Diff px) reference subtracted from every sample.
    pub fn reference(&self) -> (f64, f64) {
        self.reference
    }

    /// Accepts a new sample into the hold, or records why not: from the future, stale,
    /// not newer than one already seen, flagged, implausible, frozen.
    fn hold(&mut self, sample: &Option<TactileSample>, time_s: f64) -> Option<(f64, f64)> {
        let s = sample.as_ref()?;
        match self.accept(s, time_s) {
            Ok(v) => {
                self.held = Some((v, s.captured_s));
                Some(v)
            }
            Err(r) => {
                self.refusal = Some(r);
                None
            }
        }
    }

    fn accept(&mut self, s: &TactileSample, now_s: f64) -> Result<(f64, f64), SampleRefusal> {
        let stamp = s.captured_s;
        if stamp > now_s {
            return Err(SampleRefusal::FromTheFuture {
                stamp_s: stamp,
                now_s,
            });
        }
        if let Some(newest) = self.newest_stamp_s {
            if stamp <= newest {
                return Err(SampleRefusal::OutOfOrder {
                    stamp_s: stamp,
                    newest_s: newest,
                });
            }
        }
        self.newest_stamp_s = Some(stamp);
        let age = now_s - stamp;
        if age > self.config.max_age_s {
            return Err(SampleRefusal::Stale {
                age_s: age,
                max_age_s: self.config.max_age_s,
            });
        }
        let unchanged_s = match self.unchanged {
            Some((p, since)) if p == s.pair => stamp - since,
            _ => {
                self.unchanged = Some((s.pair, stamp));
                0.0
            }
        };
        let (curl, diff) = s.usable().ok_or(SampleRefusal::NotUsable)?;
        let c = &self.config;
        for (what, value, limit) in [
            ("curl", curl, c.max_plausible_curl),
            ("diff_px", diff, c.max_plausible_diff_px),
        ] {
            if value.abs() > limit {
                return Err(SampleRefusal::Implausible { what, value, limit });
            }
        }
        if unchanged_s > c.frozen_after_s {
            return Err(SampleRefusal::Frozen { unchanged_s });
        }
        Ok((curl, diff))
    }

    /// Equivalent torques (tactile roll about tactile x, pitch about EE y), N m, for
    /// reference-subtracted Curl and Diff.
    pub fn torques(&self, curl: f64, diff_px: f64) -> (f64, f64) {
        let g = &self.config.gains;
        (
            -g.diff_to_torque_nm_per_px * diff_px,
            -g.curl_to_torque_nm * curl,
        )
    }
}

impl Default for TactileWrenchSource {
    fn default() -> Self {
        Self::new(TactileConfig::default())
    }
}

impl WrenchSource for TactileWrenchSource {
    fn name(&self) -> &'static str {
        "tactile"
    }
    fn validate(&self) -> Result<(), ConfigError> {
        self.config.validate()
    }
    fn ft_processor_mut(&mut self) -> &mut FtProcessor {
        &mut self.ft
    }
    fn take_refusal(&mut self) -> Option<SampleRefusal> {
        self.refusal.take()
    }
    fn observe_reference(&mut self, inputs: &StepInputs, time_s: f64) {
        self.ft.observe_offset(&inputs.ft_raw);
        if let Some(v) = self.hold(&inputs.tactile, time_s) {
            if self.reference_samples.len() < MAX_REFERENCE_SAMPLES {
                self.reference_samples.push(v);
            }
        }
    }
    fn reference_ready(&self) -> bool {
        self.ft.offset_samples() > 0 && !self.reference_samples.is_empty()
    }
    fn take_reference(&mut self) -> Result<(), StopReason> {
        if self.reference_samples.is_empty() {
            return Err(StopReason::ReferenceMissing {
                what: "tactile reference",
            });
        }
        if !self.ft.take_offset() {
            return Err(StopReason::ReferenceMissing { what: "ft offset" });
        }
        if self.config.subtract_hold_reference {
            let curls: Vec<f64> = self.reference_samples.iter().map(|r| r.0).collect();
            let diffs: Vec<f64> = self.reference_samples.iter().map(|r| r.1).collect();
            if let (Some((c, _)), Some((d, _))) = (
                robust_mean(&curls, REFERENCE_CURL_FLOOR),
                robust_mean(&diffs, REFERENCE_DIFF_FLOOR_PX),
            ) {
                self.reference = (c, d);
            }
        }
        Ok(())
    }
    fn update(&mut self, inputs: &StepInputs, time_s: f64, dt: f64) -> WrenchEstimate {
        let out = self.ft.update(&inputs.ft_raw, dt);
        self.hold(&inputs.tactile, time_s);
        let force_base = force_in_base(&inputs.ee_in_base, &out.at_ee);
        let mut est = WrenchEstimate {
            wrench_ee: Wrench::new(out.at_ee.force, V3::zeros()),
            force_base,
            residual: [0.0; 2],
            inside_tolerance: false,
            tactile_age_s: None,
            ft_unfiltered: out.unfiltered_sensor,
            unavailable: None,
        };
        let Some(((curl, diff), stamp)) = self.held else {
            est.unavailable = Some(StopReason::NoTactile);
            return est;
        };
        let age = (time_s - stamp).max(0.0);
        est.tactile_age_s = Some(age);
        if age > self.config.max_age_s {
            est.unavailable = Some(StopReason::StaleTactile {
                age_s: age,
                max_age_s: self.config.max_age_s,
            });
            return est;
        }
        let Some(ee_from_tactile) = tactile_to_ee(&inputs.ee_in_base) else {
            est.unavailable = Some(StopReason::DegeneratePose);
            return est;
        };
        let curl = curl - self.reference.0;
        let diff = diff - self.reference.1;
        let (tau_roll_tactile, tau_pitch_ee) = self.torques(curl, diff);
        let roll_ee = ee_from_tactile * V3::<Tactile>::new(tau_roll_tactile, 0.0, 0.0);
        let torque =
            roll_ee + V3::from_vector(Vector3::new(0.0, tau_pitch_ee, out.at_ee.torque.z()));
        est.wrench_ee = Wrench::new(out.at_ee.force, torque);
        est.residual = [diff, curl];
        est.inside_tolerance =
            diff.abs() <= self.config.diff_tolerance_px && curl.abs() <= self.config.curl_tolerance;
        est
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mm_gains_round_trip_through_a_scale() {
        let scale = SensorScale::new(0.05).unwrap();
        let mm = TactileGainsMm {
            curl_to_torque_nm: 1.5,
            diff_to_torque_nm_per_mm: 0.4,
        };
        let px = mm.to_px(&scale);
        assert!((px.diff_to_torque_nm_per_px - 0.02).abs() < 1e-12);
        assert_eq!(px.curl_to_torque_nm, 1.5);
        let back = px.to_mm(&scale);
        assert!((back.diff_to_torque_nm_per_mm - 0.4).abs() < 1e-12);
        // The same Diff in mm gives the same torque at any resolution.
        let source = |g: TactileGains| {
            TactileWrenchSource::new(TactileConfig {
                gains: g,
                ..TactileConfig::default()
            })
        };
        let fine = SensorScale::new(0.025).unwrap();
        let (tx_coarse, _) = source(mm.to_px(&scale)).torques(0.0, 1.0 / 0.05);
        let (tx_fine, _) = source(mm.to_px(&fine)).torques(0.0, 1.0 / 0.025);
        assert!((tx_coarse - tx_fine).abs() < 1e-12 && (tx_coarse + 0.4).abs() < 1e-12);
        let d = TactileGainsMm::default();
        assert!((d.diff_to_torque_nm_per_mm - 0.344).abs() < 1e-3, "{d:?}");
    }

    fn close(a: &V3<Ee>, b: [f64; 3]) -> bool {
        (a.v - Vector3::from(b)).norm() < 1e-12
    }

    #[test]
    fn eq2_identity_mount_hand_computed() {
        // R = I, d = (0, 0, 0.1) m. F' = (1, 2, 3) N, tau' = (0.1, 0.2, 0.3) N m.
        // d x F = (0*3 - 0.1*2, 0.1*1 - 0*3, 0*2 - 0*1) = (-0.2, 0.1, 0).
        let m = FtMount::default();
        let w = m.wrench_at_ee(&Wrench::new(V3::new(1.0, 2.0, 3.0), V3::new(0.1, 0.2, 0.3)));
        assert!(close(&w.force, [1.0, 2.0, 3.0]));
        assert!(close(&w.torque, [0.1 - 0.2, 0.2 + 0.1, 0.3]));
    }

    #[test]
    fn eq2_rotated_mount_hand_computed() {
        // Sensor turned +90 degrees about EE z: sensor x = EE y, sensor y = EE -x.
        // F' = (1, 0, 0) -> F = (0, 1, 0); tau' = (0, 0.5, 0) -> R tau' = (-0.5, 0, 0).
        // d = (0.02, 0, 0.1): d x F = (0*0 - 0.1*1, 0.1*0 - 0.02*0, 0.02*1 - 0*0) = (-0.1, 0, 0.02).
        let m = FtMount {
            ee_from_ft: Rot::from_axis_angle(Vector3::z(), std::f64::consts::FRAC_PI_2),
            sensor_origin_in_ee_m: V3::new(0.02, 0.0, 0.1),
        };
        let w = m.wrench_at_ee(&Wrench::new(V3::new(1.0, 0.0, 0.0), V3::new(0.0, 0.5, 0.0)));
        assert!(close(&w.force, [0.0, 1.0, 0.0]));
        assert!(close(&w.torque, [-0.6, 0.0, 0.02]));
    }

    #[test]
    fn eq2_force_at_the_application_point_has_no_torque_there() {
        // A 4 N force along EE x applied at P, sensor 0.1 m above P: the sensor reads the
        // torque (P - S) x F = (0, 0, -0.1) x (4, 0, 0) = (0, -0.4, 0) N m.
        let m = FtMount::default();
        let w = m.wrench_at_ee(&Wrench::new(
            V3::new(4.0, 0.0, 0.0),
            V3::new(0.0, -0.4, 0.0),
        ));
        assert!(close(&w.torque, [0.0, 0.0, 0.0]));
        // And the round trip through the inverse.
        let mount = FtMount::from_ee_origin_in_sensor(
            Rot::from_euler_angles(0.1, -0.2, 0.3),
            V3::new(0.01, -0.02, -0.12),
        );
        let at_ee = Wrench::new(V3::new(0.3, -1.0, 5.0), V3::new(0.02, -0.05, 0.01));
        let back = mount.wrench_at_ee(&mount.wrench_at_sensor(&at_ee));
        assert!((back.force.v - at_ee.force.v).norm() < 1e-12);
        assert!((back.torque.v - at_ee.torque.v).norm() < 1e-12);
    }

    #[test]
    fn from_ee_origin_in_sensor_flips_and_rotates_d() {
        // P lies 0.1 m along sensor -z; sensor axes = EE axes: S is 0.1 m along EE +z from P.
        let m = FtMount::from_ee_origin_in_sensor(Rot::identity(), V3::new(0.0, 0.0, -0.1));
        assert!(close(&m.sensor_origin_in_ee_m, [0.0, 0.0, 0.1]));
    }

    #[test]
    fn low_pass_step_response_matches_its_cutoff() {
        // After one time constant tau = 1 / (2 pi f_c) a step reaches 1 - 1/e.
        let fc = 5.0;
        let dt = 1.0 / 200.0;
        let mut lp = LowPass::new(fc);
        lp.update([0.0; 6], dt);
        let tau = 1.0 / (2.0 * std::f64::consts::PI * fc);
        let steps = (tau / dt).round() as usize;
        let mut y = [0.0; 6];
        for _ in 0..steps {
            y = lp.update([1.0; 6], dt);
        }
        let t = steps as f64 * dt;
        let want = 1.0 - (-t / tau).exp();
        assert!((y[0] - want).abs() < 1e-9, "{} vs {want}", y[0]);
        assert!((want - (1.0 - (-1f64).exp())).abs() < 0.05);
    }

    #[test]
    fn offset_is_removed() {
        let mut p = FtProcessor::new(FtConfig {
            cutoff_hz: 0.0,
            ..FtConfig::default()
        });
        let g = Wrench::new(V3::new(0.5, -0.2, -9.0), V3::new(0.01, 0.02, 0.0));
        for _ in 0..10 {
            p.observe_offset(&g);
        }
        assert!(p.take_offset());
        let out = p.update(&g, 0.005);
        assert!(out.at_ee.force.norm() < 1e-12 && out.at_ee.torque.norm() < 1e-12);
    }

    #[test]
    fn tactile_estimate_converts_diff_from_the_tactile_frame() {
        let mut src = TactileWrenchSource::new(TactileConfig {
            subtract_hold_reference: false,
            ..TactileConfig::default()
        });
        let hold = StepInputs {
            tactile: Some(TactileSample::from_features(0.0, 0.0, 0.0)),
            ..StepInputs::default()
        };
        src.observe_reference(&hold, 0.0);
        src.take_reference().unwrap();
        // Diff = 5 px, no curl: tau_x (tactile) = -0.02 * 5 = -0.1 N m.
        let sample = Some(TactileSample::from_features(0.0, 5.0, 0.01));
        // EE pitched by 0.3 rad about base y: tactile x = base x; in the EE frame base x is
        // (cos 0.3, 0, sin 0.3).
        let pitched = StepInputs {
            ee_in_base: Rot::from_euler_angles(0.0, 0.3, 0.0),
            tactile: sample,
            ..StepInputs::default()
        };
        let e = src.update(&pitched, 0.01, 0.005);
        let (c, s) = (0.3f64.cos(), 0.3f64.sin());
        assert!(close(&e.wrench_ee.torque, [-0.1 * c, 0.0, -0.1 * s]));
        assert_eq!(e.residual, [5.0, 0.0]);
        assert!(!e.inside_tolerance);
        // Rolled only: tactile x = EE x, the roll torque maps unchanged; curl adds tau_y.
        let rolled = StepInputs {
            ee_in_base: Rot::from_euler_angles(0.2, 0.0, 0.4),
            tactile: Some(TactileSample::from_features(-0.125, 5.0, 0.02)),
            ..StepInputs::default()
        };
        let e = src.update(&rolled, 0.02, 0.005);
        assert!(close(&e.wrench_ee.torque, [-0.1, 0.25, 0.0]));
        assert_eq!(e.tactile_age_s, Some(0.0));
        // Held and aging without new samples.
        let none = StepInputs {
            tactile: None,
            ..rolled
        };
        let e = src.update(&none, 0.1, 0.005);
        assert!((e.tactile_age_s.unwrap() - 0.08).abs() < 1e-12);
        assert!(e.unavailable.is_none());
        let e = src.update(&none, 0.3, 0.005);
        assert!(matches!(
            e.unavailable,
            Some(StopReason::StaleTactile { .. })
        ));
    }

    #[test]
    fn tactile_torque_signs_follow_the_paper() {
        let s = TactileWrenchSource::default();
        // Clockwise marker rotation (negative Curl) = contact on the left = positive tau_y.
        assert!(s.torques(-0.02, 0.0).1 > 0.0);
        // Larger upward displacement on sensor 1 (positive Diff) = contact on finger 1's side
        // (EE -y) = negative tau_x.
        assert!(s.torques(0.0, 2.0).0 < 0.0);
    }
}
