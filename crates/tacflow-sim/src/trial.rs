//! One placing trial: the paper's protocol (section V-B) with the real controller and, for the
//! tactile method, the real image pipeline in the loop.
//!
//! 1. Settle: the object rests on the desk; its pose is the **stable pose**.
//! 2. Grasp (gels close, relaxed), lift 2 cm, tilt about the force application point by the
//!    trial's roll and pitch (tactile frame) while rising so the lowest point ends
//!    [`CLEARANCE_M`] above the desk, settle.
//! 3. The controller's Hold: trackers calibrated on the render in this tilted pose, F/T offset
//!    and tactile references averaged; Descend at 0.005 m/s; Place when F_z > 1 N. Placing
//!    runs for the paper's fixed time (the controller's `place_timeout_s`, 20 s) for every
//!    method; [`StopRule::Settled`] is an optional early stop whose tolerances sit above each
//!    method's own noise floor.
//! 4. The object's roll and pitch error against the stable pose is measured **at the end of
//!    placing, still grasped** (as the paper does, before release).
//! 5. Release and let the object come to rest for [`AFTER_RELEASE_S`]. The topple rule, the
//!    only one: the trial **toppled** if the object then leans more than [`TOPPLE_DEG`] from
//!    its stable pose. A toppled trial is a failure whatever its errors, and its `end` says
//!    "toppled".
//!
//! The gels' friction limits are part of the physics ([`crate::world`]): the first time a gel
//! slides or turns on the object is reported (`slip_time_s`, and per step in the trace).

use rapier3d_f64::math::{Pose, Rotation, Vector};
use serde::Serialize;

use tacflow::{FrameFlags, SplitMix64};
use tacflow_control::{
    Base, Ee, FtConfig, FtWrenchSource, PlacingConfig, PlacingController, PlacingState,
    SampleRefusal, StepInputs, TactileConfig, TactileSample, TactileWrenchSource, Wrench, V3,
};

use super::ft::{EePose, FtNoise, FtSensorModel};
use super::objects::ObjectSpec;
use super::tactile::{Patch, ReferenceFrame, TactileSensor};
use super::world::{from_na, to_na, to_rot, GelParams, World, PHYSICS_DT_S};

/// Lowest point of the tilted object above the desk before the descent, m.
pub const CLEARANCE_M: f64 = 0.004;
/// Settling of the object on the desk before the grasp (its stable pose), at least, s.
pub const SETTLE_MIN_S: f64 = 0.3;
/// Settling before the grasp, at most, s.
pub const SETTLE_MAX_S: f64 = 3.0;
/// Time after release before the topple check, s.
pub const AFTER_RELEASE_S: f64 = 1.0;
/// Lean from the stable pose that counts as toppled, degrees.
pub const TOPPLE_DEG: f64 = 20.0;

/// Which controller runs a trial: the paper's two methods and three ablations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Curl and Diff from the tactile images (the paper's method).
    Tactile,
    /// The wrist F/T sensor (the paper's baseline).
    Ft,
    /// Ablation: only the force is controlled (the F/T sensor's F_z), no rotation at all (both
    /// torque gains of the admittance law zero). Whatever levels the object then is the
    /// physics of the press and the grasp, not a controller.
    None,
    /// Ablation: the tactile method with the Curl gain zero (Diff alone turns the EE in roll).
    TactileNoCurl,
    /// Ablation: the tactile method with the Diff gain zero (Curl alone turns the EE in pitch).
    TactileNoDiff,
}

impl Method {
    /// Every method, in the order tables print them.
    pub const ALL: [Method; 5] = [
        Method::Tactile,
        Method::Ft,
        Method::None,
        Method::TactileNoCurl,
        Method::TactileNoDiff,
    ];

    /// The name used on the command line and in the CSV.
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Tactile => "tactile",
            Method::Ft => "ft",
            Method::None => "none",
            Method::TactileNoCurl => "tactile-no-curl",
            Method::TactileNoDiff => "tactile-no-diff",
        }
    }

    /// The method named `name` (as [`Method::as_str`] writes it).
    pub fn from_name(name: &str) -> Option<Method> {
        Method::ALL.into_iter().find(|m| m.as_str() == name)
    }

    /// Whether the tactile sensors are rendered and tracked (the tactile method and its
    /// ablations).
    pub fn uses_tactile(self) -> bool {
        matches!(
            self,
            Method::Tactile | Method::TactileNoCurl | Method::TactileNoDiff
        )
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// When placing ends, the same rule for every method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopRule {
    /// The paper's: placing runs for a fixed time (the controller's `place_timeout_s`, 20 s),
    /// then the pose is measured, grasped. The controller's own "settled" rule is switched off.
    FixedTime,
    /// An early stop: placing ends once the method's two residuals have stayed inside their
    /// tolerance for the controller's `settle_time_s` with F_z within its band of F_tz, or at
    /// the fixed time. Each tolerance is the larger of the controller's default and
    /// [`NOISE_FLOOR_SIGMAS`] times the residual's noise floor measured in the air (the first
    /// [`NOISE_FLOOR_S`] of the descent), so noise alone can neither stop nor prevent a stop.
    Settled,
}

/// Noise floor multiple an early-stop tolerance must reach (see [`StopRule::Settled`]): 3
/// standard deviations, so a still residual reads as inside 99.7 % of the time.
pub const NOISE_FLOOR_SIGMAS: f64 = 3.0;
/// Time at the start of the descent over which the noise floor is measured, s: the object is
/// still 4 mm above the desk at 0.005 m/s, so it cannot touch.
pub const NOISE_FLOOR_S: f64 = 0.5;

/// Everything one trial needs.
#[derive(Clone, Debug)]
pub struct TrialConfig {
    /// The object.
    pub object: ObjectSpec,
    /// Which controller.
    pub method: Method,
    /// Pre-placing roll, tactile frame, degrees.
    pub roll_deg: f64,
    /// Pre-placing pitch, tactile frame, degrees.
    pub pitch_deg: f64,
    /// Seed of every random draw of the trial (sensor noise).
    pub seed: u64,
    /// The F/T sensor's noise and cable model.
    pub ft_noise: FtNoise,
    /// The gel and grasp.
    pub gel: GelParams,
    /// When placing ends.
    pub stop: StopRule,
    /// Tactile frame rate, Hz (the paper's GelSight Minis: 10 Hz).
    pub tactile_rate_hz: f64,
    /// The placing controller's settings (the same for every method; the ablations change
    /// only their gains).
    pub controller: PlacingConfig,
    /// Keep a time series (for plots).
    pub record: bool,
    /// The no-contact frame the tactile sensors warp (shared by the trials of a table).
    pub reference: std::sync::Arc<ReferenceFrame>,
}

impl TrialConfig {
    /// Paper settings: 10 Hz tactile, stated F/T noise, default gel and controller (its place
    /// timeout of 20 s is the paper's fixed "sufficient time": a placing that has not settled
    /// by then is measured where it is).
    pub fn new(
        object: ObjectSpec,
        method: Method,
        roll_deg: f64,
        pitch_deg: f64,
        seed: u64,
        reference: std::sync::Arc<ReferenceFrame>,
    ) -> Self {
        let controller = PlacingConfig::default();
        Self {
            object,
            method,
            roll_deg,
            pitch_deg,
            seed,
            ft_noise: FtNoise::STATED,
            gel: GelParams::default(),
            stop: StopRule::FixedTime,
            tactile_rate_hz: 10.0,
            controller,
            record: false,
            reference,
        }
    }
}

/// One sample of the time series, at the control rate.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct TracePoint {
    /// Time since the hold began, s.
    pub t_s: f64,
    /// Object roll from its stable pose, degrees (signed).
    pub roll_deg: f64,
    /// Object pitch from its stable pose, degrees (signed).
    pub pitch_deg: f64,
    /// Latest Curl from the image pipeline, hold reference subtracted (dimensionless).
    pub curl: Option<f64>,
    /// Latest Diff from the image pipeline, hold reference subtracted, px.
    pub diff_px: Option<f64>,
    /// Base-frame F_z the controller sees, N.
    pub force_z_n: f64,
    /// Base-frame horizontal force (x, y) the controller sees, N: its force loop drives it to
    /// zero only beyond its dead band, so up to that much desk friction stays at the contact.
    pub force_xy_n: [f64; 2],
    /// Torque the controller acts on (its source's `w_current`, EE frame, roll x and pitch y),
    /// N m.
    pub torque_ee_nm: [f64; 2],
    /// Each gel's twist about its pad normal (pad y), rad, and its shear along pad z (EE z), m:
    /// the physics state the tactile images are rendered from.
    pub gel_twist_rad: [f64; 2],
    /// See `gel_twist_rad`.
    pub gel_shear_z_m: [f64; 2],
    /// Whether a gel slid or turned on the object (at its friction limit) in this step.
    pub slipping: bool,
    /// The larger of the two gels' friction use (shear or twist over its limit; 1 = slipping).
    pub friction_use: f64,
    /// The controller's state.
    pub state: &'static str,
    /// Why the controller refused this step's tactile sample, if it did (a refused sample is
    /// not acted on: the newest accepted one ages until the stale watchdog stops motion).
    #[serde(skip)]
    pub tactile_refused: Option<SampleRefusal>,
    /// The flags of the newest tactile frame pair (sensor 1, sensor 2); clear when none yet.
    #[serde(skip)]
    pub tactile_flags: [FrameFlags; 2],
}

/// The time series as CSV, one row per control step (units in the header).
pub fn trace_csv(trace: &[TracePoint]) -> String {
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6}"));
    let mut s = String::from(
        "t_s,roll_deg,pitch_deg,curl,diff_px,force_z_n,torque_x_nm,torque_y_nm,force_x_n,force_y_n,\
         gel1_twist_rad,gel2_twist_rad,gel1_shear_z_m,gel2_shear_z_m,slipping,friction_use,state,\
         tactile_refused,tactile_flags\n",
    );
    for p in trace {
        s.push_str(&format!(
            "{:.4},{:.4},{:.4},{},{},{:.4},{:.6},{:.6},{:.4},{:.4},{:.6},{:.6},{:.7},{:.7},{},{:.4},{},{},{}\n",
            p.t_s,
            p.roll_deg,
            p.pitch_deg,
            opt(p.curl),
            opt(p.diff_px),
            p.force_z_n,
            p.torque_ee_nm[0],
            p.torque_ee_nm[1],
            p.force_xy_n[0],
            p.force_xy_n[1],
            p.gel_twist_rad[0],
            p.gel_twist_rad[1],
            p.gel_shear_z_m[0],
            p.gel_shear_z_m[1],
            p.slipping as u8,
            p.friction_use,
            p.state,
            // The refusal's text has no comma or quote; the flag names are joined by '+'.
            p.tactile_refused.map_or(String::new(), |r| r.to_string()),
            flag_names(&p.tactile_flags),
        ));
    }
    s
}

/// The set flags of a frame pair as `s1:NAME+NAME s2:NAME`, empty when both are clear.
fn flag_names(flags: &[FrameFlags; 2]) -> String {
    flags
        .iter()
        .enumerate()
        .filter(|(_, f)| !f.is_clear())
        .map(|(i, f)| format!("s{}:{}", i + 1, f.names().join("+")))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The outcome of one trial.
#[derive(Clone, Debug, Serialize)]
pub struct TrialResult {
    /// The object's slug.
    pub object: String,
    /// Which controller ran.
    pub method: Method,
    /// The trial's seed.
    pub seed: u64,
    /// Pre-placing roll, tactile frame, degrees.
    pub initial_roll_deg: f64,
    /// Pre-placing pitch, tactile frame, degrees.
    pub initial_pitch_deg: f64,
    /// |roll| error against the stable pose at the end of placing (grasped), degrees.
    pub final_roll_error_deg: f64,
    /// |pitch| error against the stable pose at the end of placing (grasped), degrees.
    pub final_pitch_error_deg: f64,
    /// Lean from the stable pose after release and [`AFTER_RELEASE_S`] of settling, degrees.
    pub released_lean_deg: f64,
    /// Largest lean from the stable pose while grasped (after the hold), degrees.
    pub max_grasped_lean_deg: f64,
    /// Leaned more than [`TOPPLE_DEG`] after release (see the module docs).
    pub toppled: bool,
    /// Not toppled and both errors below 1 degree.
    pub success_1deg: bool,
    /// Not toppled and both errors below 2 degrees.
    pub success_2deg: bool,
    /// How the trial ended: "settled" (early stop, [`StopRule::Settled`]), "time" (the fixed
    /// placing time ran out), "toppled" (whatever ended placing, the object fell after
    /// release), or "fault: <reason>" (the controller stopped on a fault).
    pub end: String,
    /// The stop rule in force.
    pub stop: StopRule,
    /// Time from the hold's start to contact (F_z > 1 N), s.
    pub contact_time_s: Option<f64>,
    /// Time spent placing (from contact to the end of placing), s.
    pub place_duration_s: f64,
    /// First time, from the hold's start, that a gel slid or turned on the object (reached its
    /// friction limit), s; `None` if it never did after the hold.
    pub slip_time_s: Option<f64>,
    /// Whether a gel reached its friction limit while lifting and tilting (before the hold).
    pub slipped_before_hold: bool,
    /// Largest friction use of the gels after the hold (1 = at the limit).
    pub max_friction_use: f64,
    /// Standard deviation of the two residuals the stop rule looks at, measured in the air
    /// (first [`NOISE_FLOOR_S`] of the descent): N m for the F/T source and `none`, `[Diff px,
    /// Curl]` for the tactile ones.
    pub noise_floor: [f64; 2],
    /// The tolerances the early stop used (only meaningful under [`StopRule::Settled`]), in
    /// the residuals' units.
    pub stop_tolerance: [f64; 2],
    /// Simulated time, s.
    pub simulated_s: f64,
    /// Wall time the trial took, s.
    pub wall_s: f64,
    /// Tactile frame pairs rendered and tracked.
    pub tactile_frames: u64,
    /// The reference frame the tactile images were warped from (empty for F/T and `none`).
    pub tactile_source: String,
    /// The time series (when [`TrialConfig::record`]).
    #[serde(skip)]
    pub trace: Vec<TracePoint>,
}

/// Signed roll and pitch (degrees) of `obj` relative to `stable`, about the world x and y axes
/// (the tactile frame with the EE heading along world x): the tilt of the object's up axis.
pub fn roll_pitch_deg(obj: &Rotation, stable: &Rotation) -> (f64, f64) {
    let up = (*obj * stable.inverse()) * Vector::Z;
    let roll = (-up.y).atan2(up.z).to_degrees();
    let pitch = up.x.atan2(up.z).to_degrees();
    (roll, pitch)
}

fn lean_deg(obj: &Rotation, stable: &Rotation) -> f64 {
    let up = (*obj * stable.inverse()) * Vector::Z;
    up.z.clamp(-1.0, 1.0).acos().to_degrees()
}

/// The controller of a method: the paper's methods with their default settings; the ablations
/// with one gain set to zero (and nothing else changed).
fn controller_for(cfg: &TrialConfig, mut placing: PlacingConfig) -> tacflow::Result<Ctl> {
    // A noiseless simulated sensor repeats its quantised reading exactly, which a live one
    // never does: the frozen-sensor check is for real sensors.
    let mut ft_config = FtConfig::default();
    if cfg.ft_noise.force_sigma_n == 0.0 && cfg.ft_noise.torque_sigma_nm == 0.0 {
        ft_config.frozen_after_s = None;
    }
    let refused =
        |e: tacflow_control::ConfigError| tacflow::TacflowError::Config(format!("controller: {e}"));
    let tactile = |curl_on: bool, diff_on: bool| {
        let mut tc = TactileConfig {
            ft: ft_config,
            ..TactileConfig::default()
        };
        if !curl_on {
            tc.gains.curl_to_torque_nm = 0.0;
        }
        if !diff_on {
            tc.gains.diff_to_torque_nm_per_px = 0.0;
        }
        TactileWrenchSource::new(tc)
    };
    let with_tactile = |placing: PlacingConfig, curl_on: bool, diff_on: bool| {
        PlacingController::new(placing, tactile(curl_on, diff_on))
            .map(|c| Ctl::Tactile(Box::new(c)))
            .map_err(refused)
    };
    match cfg.method {
        Method::Ft => PlacingController::new(placing, FtWrenchSource::new(ft_config))
            .map(|c| Ctl::Ft(Box::new(c)))
            .map_err(refused),
        Method::None => {
            placing.admittance.gains.torque_rad_s_per_nm = nalgebra::Vector3::zeros();
            PlacingController::new(placing, FtWrenchSource::new(ft_config))
                .map(|c| Ctl::Ft(Box::new(c)))
                .map_err(refused)
        }
        Method::Tactile => with_tactile(placing, true, true),
        Method::TactileNoCurl => with_tactile(placing, false, true),
        Method::TactileNoDiff => with_tactile(placing, true, false),
    }
}

enum Ctl {
    // Boxed: the controllers, with their input checks, are several hundred bytes each.
    Ft(Box<PlacingController<FtWrenchSource>>),
    Tactile(Box<PlacingController<TactileWrenchSource>>),
}

impl Ctl {
    fn step(&mut self, inputs: &StepInputs) -> tacflow_control::Command {
        match self {
            Ctl::Ft(c) => c.step(inputs),
            Ctl::Tactile(c) => c.step(inputs),
        }
    }
    fn reference(&self) -> Option<(f64, f64)> {
        match self {
            Ctl::Ft(_) => None,
            Ctl::Tactile(c) => Some(c.source().reference()),
        }
    }
}

/// Runs one trial. Errors only for a broken setup (a reference frame the tracker cannot
/// calibrate on); a toppled object or a controller fault is a result, not an error.
pub fn run_trial(cfg: &TrialConfig) -> tacflow::Result<TrialResult> {
    let wall = std::time::Instant::now();
    let spec = &cfg.object;
    let mut world = World::new(spec, cfg.gel);
    let substeps = (cfg.controller.nominal_dt_s() / PHYSICS_DT_S)
        .round()
        .max(1.0) as usize;
    let dt_ctl = substeps as f64 * PHYSICS_DT_S;

    // 1. Settle on the desk: at least SETTLE_MIN_S, then until the object is still (an object
    // whose stable pose is not its nominal one tips into it first), at most SETTLE_MAX_S.
    let mut settled_s = 0.0;
    while settled_s < SETTLE_MAX_S {
        for _ in 0..(0.05 / PHYSICS_DT_S) as usize {
            world.step();
        }
        settled_s += 0.05;
        let b = &world.phys.bodies[world.object];
        if settled_s >= SETTLE_MIN_S && b.angvel().length() < 1e-3 && b.linvel().length() < 1e-4 {
            break;
        }
    }
    let stable = world.object_pose().rotation;

    // 2. Grasp, lift, tilt.
    world.grasp();
    let drive = |world: &mut World, target: Pose, duration: f64| {
        let steps = (duration / PHYSICS_DT_S).round().max(1.0) as usize;
        let start = world.ee;
        let lin = (target.translation - start.translation) / duration;
        let ang = (target.rotation * start.rotation.inverse()).to_scaled_axis() / duration;
        world.ee_lin = lin;
        world.ee_ang = ang;
        for _ in 0..steps {
            world.step();
        }
        world.ee_lin = Vector::ZERO;
        world.ee_ang = Vector::ZERO;
    };
    let lifted = Pose::from_parts(
        world.ee.translation + Vector::new(0.0, 0.0, 0.02),
        world.ee.rotation,
    );
    drive(&mut world, lifted, 0.5);
    let tilt = Rotation::from_axis_angle(Vector::X, cfg.roll_deg.to_radians())
        * Rotation::from_axis_angle(Vector::Y, cfg.pitch_deg.to_radians());
    let tilted = Pose::from_parts(lifted.translation, tilt * world.ee.rotation);
    let low = world.lowest_z_if_ee(&tilted);
    let tilted = Pose::from_parts(
        tilted.translation + Vector::new(0.0, 0.0, CLEARANCE_M - low),
        tilted.rotation,
    );
    drive(&mut world, tilted, 1.0);
    for _ in 0..(0.3 / PHYSICS_DT_S) as usize {
        world.step();
    }

    let slipped_before_hold = std::mem::take(&mut world.slip_latch);

    // 3. Sensors and controller.
    let ee_rot = |w: &World| to_rot::<Base, Ee>(&w.ee.rotation);
    let ee_pose = |w: &World| EePose {
        rotation: ee_rot(w),
        position_m: V3::<Base>::from_vector(to_na(w.ee.translation)),
    };
    let mut ft = FtSensorModel::new(
        cfg.controller_ft_mount(),
        cfg.ft_noise,
        ee_pose(&world),
        cfg.seed ^ 0xF7F7_0001,
    );
    let reference = &cfg.reference;
    let patch = Patch {
        half_x: spec.patch_half_x_m,
        z: spec.patch_z_m,
    };
    let mut img_rng = SplitMix64(cfg.seed ^ 0x7AC7_11E5);
    let mut sensors = if cfg.method.uses_tactile() {
        Some([
            TactileSensor::new(&reference.image, &world.gels[0], &patch, 0, &mut img_rng)?,
            TactileSensor::new(&reference.image, &world.gels[1], &patch, 1, &mut img_rng)?,
        ])
    } else {
        None
    };
    let mut controller = cfg.controller;
    // One stop rule for every method: the controller's own "settled" never ends placing (its
    // settle time is longer than the placing time); the early stop, when asked for, is decided
    // here with tolerances above each method's noise floor.
    controller.settle_time_s = controller.place_timeout_s + 1.0;
    let mut ctl = controller_for(cfg, controller)?;
    let tactile_every = ((1.0 / cfg.tactile_rate_hz) / dt_ctl).round().max(1.0) as u64;
    let mut frames = 0u64;
    let mut last_pair: Option<(f64, f64)> = None;
    let mut last_flags = [FrameFlags::default(); 2];
    let mut trace = Vec::new();
    let mut contact_time = None;
    let mut place_start = None;
    let mut end = String::from("time");
    let mut max_lean: f64 = 0.0;
    let mut slip_time_s = None;
    let mut max_friction_use: f64 = 0.0;
    // Early stop: residual samples in the air (noise floor), then time inside tolerance.
    let mut floor_samples: Vec<[f64; 2]> = Vec::new();
    let mut descend_start = None;
    let mut noise_floor = [0.0; 2];
    let mut stop_tolerance = default_tolerance(cfg.method);
    let mut floor_done = false;
    let mut inside_since: Option<f64> = None;
    let t_start = world.time_s;
    let max_steps = ((cfg.controller.hold_timeout_s
        + cfg.controller.descend_timeout_s.min(20.0)
        + cfg.controller.place_timeout_s
        + cfg.controller.release_duration_s
        + 2.0)
        / dt_ctl) as u64;
    let mut final_rp = None;
    for k in 0..max_steps {
        // The controller's clock, s: every input below is stamped with it (the simulated
        // sensors have no latency).
        let now_s = (k + 1) as f64 * dt_ctl;
        // Sensors.
        let (f_w, t_w) = world.wrench_on_gripper();
        let r = ee_rot(&world);
        let at_ee = Wrench::<Ee>::new(
            r.inverse() * V3::<Base>::from_vector(to_na(f_w)),
            r.inverse() * V3::<Base>::from_vector(to_na(t_w)),
        );
        let ft_raw = ft.read(&at_ee, &ee_pose(&world));
        let mut tactile = None;
        if let Some(s) = sensors.as_mut() {
            if k.is_multiple_of(tactile_every) {
                let g0 = world.gels[0];
                let g1 = world.gels[1];
                let f0 = s[0]
                    .sample(&reference.image, &g0, &patch, &mut img_rng)?
                    .clone();
                let f1 = s[1].sample(&reference.image, &g1, &patch, &mut img_rng)?;
                last_flags = [f0.flags, f1.flags];
                let sample = TactileSample::from_frames(&f0, f1, now_s);
                frames += 1;
                if let (Some(c), Some(d)) = (sample.pair.curl, sample.pair.diff_px) {
                    last_pair = Some((c as f64, d as f64));
                }
                tactile = Some(sample);
            }
        }
        let inputs = StepInputs {
            time_s: now_s,
            ee_in_base: r,
            ft_raw,
            ft_stamp_s: now_s,
            tactile,
        };
        let cmd = ctl.step(&inputs);
        for tr in &cmd.transitions {
            use tacflow_control::TransitionCause as C;
            match tr.to {
                PlacingState::Place => {
                    contact_time = Some(world.time_s - t_start);
                    place_start = Some(world.time_s);
                }
                PlacingState::Release | PlacingState::Fault => {
                    if final_rp.is_none() {
                        final_rp = Some(roll_pitch_deg(&world.object_pose().rotation, &stable));
                    }
                    end = match tr.cause {
                        C::Settled => "settled".into(),
                        C::PlaceTimeout => "time".into(),
                        C::Fault(reason) => format!("fault: {reason}"),
                        _ => end.clone(),
                    };
                }
                _ => {}
            }
        }
        if let Some(e) = &cmd.estimate {
            let t = world.time_s;
            if cmd.state == PlacingState::Descend {
                let t0 = *descend_start.get_or_insert(t);
                if t - t0 <= NOISE_FLOOR_S {
                    floor_samples.push(e.residual);
                }
            }
            if !floor_done && cmd.state != PlacingState::Descend && !floor_samples.is_empty() {
                floor_done = true;
                noise_floor = std_dev(&floor_samples);
                for a in 0..2 {
                    stop_tolerance[a] = stop_tolerance[a].max(NOISE_FLOOR_SIGMAS * noise_floor[a]);
                }
            }
            if cfg.stop == StopRule::Settled && cmd.state == PlacingState::Place && floor_done {
                let inside = e.residual[0].abs() <= stop_tolerance[0]
                    && e.residual[1].abs() <= stop_tolerance[1]
                    && (e.force_base.z() - controller.admittance.target_force_n).abs()
                        <= controller.settle_force_band_n;
                inside_since = if inside {
                    inside_since.or(Some(t))
                } else {
                    None
                };
                if inside_since.is_some_and(|t0| t - t0 >= cfg.controller.settle_time_s) {
                    final_rp = Some(roll_pitch_deg(&world.object_pose().rotation, &stable));
                    end = "settled".into();
                }
            }
        }
        if cfg.record {
            let (roll, pitch) = roll_pitch_deg(&world.object_pose().rotation, &stable);
            let rf = ctl.reference();
            trace.push(TracePoint {
                t_s: world.time_s - t_start,
                roll_deg: roll,
                pitch_deg: pitch,
                curl: last_pair.map(|p| p.0 - rf.map_or(0.0, |r| r.0)),
                diff_px: last_pair.map(|p| p.1 - rf.map_or(0.0, |r| r.1)),
                force_z_n: cmd.estimate.map_or(0.0, |e| e.force_base.z()),
                force_xy_n: cmd
                    .estimate
                    .map_or([0.0; 2], |e| [e.force_base.x(), e.force_base.y()]),
                torque_ee_nm: cmd.estimate.map_or([0.0; 2], |e| {
                    [e.wrench_ee.torque.x(), e.wrench_ee.torque.y()]
                }),
                gel_twist_rad: [world.gels[0].rotation_rad.y, world.gels[1].rotation_rad.y],
                gel_shear_z_m: [world.gels[0].offset_m.z, world.gels[1].offset_m.z],
                slipping: world.slipping(),
                friction_use: world.friction_use(),
                state: cmd.state.as_str(),
                tactile_refused: cmd.refused,
                tactile_flags: last_flags,
            });
        }
        if end == "settled"
            || matches!(
                cmd.state,
                PlacingState::Release | PlacingState::Done | PlacingState::Fault
            )
        {
            break;
        }
        world.ee_lin = from_na(cmd.twist_base.linear.v);
        world.ee_ang = from_na(cmd.twist_base.angular.v);
        for _ in 0..substeps {
            world.step();
        }
        max_lean = max_lean.max(lean_deg(&world.object_pose().rotation, &stable));
        max_friction_use = max_friction_use.max(world.friction_use());
        if std::mem::take(&mut world.slip_latch) && slip_time_s.is_none() {
            slip_time_s = Some(world.time_s - t_start);
        }
    }
    let place_end = world.time_s;
    let (roll, pitch) =
        final_rp.unwrap_or_else(|| roll_pitch_deg(&world.object_pose().rotation, &stable));

    // 5. Release, settle, topple check.
    world.ee_lin = Vector::ZERO;
    world.ee_ang = Vector::ZERO;
    world.release();
    for _ in 0..(AFTER_RELEASE_S / PHYSICS_DT_S) as usize {
        world.step();
    }
    let released = lean_deg(&world.object_pose().rotation, &stable);
    // The topple rule (module docs): leaning more than TOPPLE_DEG from the stable pose once
    // released and at rest. A lean while grasped is not a topple by itself (the grasp holds it).
    let toppled = !(released.is_finite() && released <= TOPPLE_DEG);
    if toppled {
        end = "toppled".into();
    }
    let (er, ep) = (roll.abs(), pitch.abs());
    Ok(TrialResult {
        object: spec.slug.to_string(),
        method: cfg.method,
        seed: cfg.seed,
        initial_roll_deg: cfg.roll_deg,
        initial_pitch_deg: cfg.pitch_deg,
        final_roll_error_deg: er,
        final_pitch_error_deg: ep,
        released_lean_deg: released,
        max_grasped_lean_deg: max_lean,
        toppled,
        success_1deg: !toppled && er < 1.0 && ep < 1.0,
        success_2deg: !toppled && er < 2.0 && ep < 2.0,
        end,
        stop: cfg.stop,
        contact_time_s: contact_time,
        place_duration_s: place_start.map_or(0.0, |s| place_end - s),
        slip_time_s,
        slipped_before_hold,
        max_friction_use,
        noise_floor,
        stop_tolerance,
        simulated_s: world.time_s,
        wall_s: wall.elapsed().as_secs_f64(),
        tactile_frames: frames,
        tactile_source: if cfg.method.uses_tactile() {
            reference.source.clone()
        } else {
            String::new()
        },
        trace,
    })
}

/// The controller's own "placed" tolerances for a method's two residuals: N m for the F/T
/// source, `[Diff px, Curl]` for the tactile ones.
fn default_tolerance(method: Method) -> [f64; 2] {
    if method.uses_tactile() {
        let t = TactileConfig::default();
        [t.diff_tolerance_px, t.curl_tolerance]
    } else {
        let t = FtWrenchSource::default().torque_tolerance_nm;
        [t, t]
    }
}

fn std_dev(v: &[[f64; 2]]) -> [f64; 2] {
    let n = v.len().max(1) as f64;
    let mut out = [0.0; 2];
    for (a, o) in out.iter_mut().enumerate() {
        let m = v.iter().map(|x| x[a]).sum::<f64>() / n;
        *o = (v.iter().map(|x| (x[a] - m).powi(2)).sum::<f64>() / n).sqrt();
    }
    out
}

impl TrialConfig {
    fn controller_ft_mount(&self) -> tacflow_control::FtMount {
        tacflow_control::FtConfig::default().mount
    }
}
