//! One placing trial: the paper's protocol (section V-B) with the real controller and, for the
//! tactile method, the real image pipeline in the loop.
//!
//! 1. Settle: the object rests on the desk; its pose is the **stable pose**.
//! 2. Grasp (gels close, relaxed), lift 2 cm, tilt about the force application point by the
//!    trial's roll and pitch (tactile frame) while rising so the lowest point ends
//!    [`CLEARANCE_M`] above the desk, settle.
//! 3. The controller's Hold: trackers calibrated on the render in this tilted pose, F/T offset
//!    and tactile references averaged; Descend at 0.005 m/s; Place when F_z > 1 N; the controller
//!    stops placing when settled or after its place timeout.
//! 4. The object's roll and pitch error against the stable pose is measured **at the end of
//!    placing, still grasped** (as the paper does, before release).
//! 5. Release and let the object come to rest for [`AFTER_RELEASE_S`]: if it then leans more than
//!    [`TOPPLE_DEG`] from the stable pose (or did so at any time while grasped), it **toppled**;
//!    a toppled trial is a failure whatever its errors.

use rapier3d_f64::math::{Pose, Rotation, Vector};
use serde::Serialize;

use tacflow::synth::SplitMix64;
use tacflow_control::{
    Base, Ee, FtConfig, FtWrenchSource, PlacingConfig, PlacingController, PlacingState, StepInputs,
    TactileConfig, TactileSample, TactileWrenchSource, Wrench, V3,
};

use super::ft::{FtNoise, FtSensorModel};
use super::objects::ObjectSpec;
use super::tactile::{Patch, ReferenceFrame, TactileSensor};
use super::world::{from_na, to_na, to_rot, GelParams, World, PHYSICS_DT_S};

/// Lowest point of the tilted object above the desk before the descent, m.
pub const CLEARANCE_M: f64 = 0.004;
/// Settling of the object on the desk before the grasp (its stable pose), s: at least the
/// first, at most the second.
pub const SETTLE_MIN_S: f64 = 0.3;
pub const SETTLE_MAX_S: f64 = 3.0;
/// Time after release before the topple check, s.
pub const AFTER_RELEASE_S: f64 = 1.0;
/// Lean from the stable pose that counts as toppled, degrees.
pub const TOPPLE_DEG: f64 = 20.0;

/// Which wrench source the controller uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Curl and Diff from the tactile images (the paper's method).
    Tactile,
    /// The wrist F/T sensor (the baseline).
    Ft,
}

impl Method {
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Tactile => "tactile",
            Method::Ft => "ft",
        }
    }
}

/// Everything one trial needs.
#[derive(Clone, Debug)]
pub struct TrialConfig {
    pub object: ObjectSpec,
    pub method: Method,
    /// Pre-placing tilt, tactile frame, degrees.
    pub roll_deg: f64,
    pub pitch_deg: f64,
    pub seed: u64,
    pub ft_noise: FtNoise,
    pub gel: GelParams,
    /// Tactile frame rate, Hz (the paper's GelSight Minis: 10 Hz).
    pub tactile_rate_hz: f64,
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
    pub t_s: f64,
    /// Object roll and pitch from its stable pose, degrees (signed).
    pub roll_deg: f64,
    pub pitch_deg: f64,
    /// Latest Curl and Diff (px) from the image pipeline (reference not subtracted).
    pub curl: Option<f64>,
    pub diff_px: Option<f64>,
    /// Base-frame F_z the controller sees, N.
    pub force_z_n: f64,
    /// Torque the controller acts on (its source's `w_current`, EE frame, roll x and pitch y),
    /// N m.
    pub torque_ee_nm: [f64; 2],
    /// Each gel's twist about its pad normal (pad y), rad, and its shear along pad z (EE z), m:
    /// the physics state the tactile images are rendered from.
    pub gel_twist_rad: [f64; 2],
    pub gel_shear_z_m: [f64; 2],
    pub state: &'static str,
}

/// The time series as CSV, one row per control step (units in the header).
pub fn trace_csv(trace: &[TracePoint]) -> String {
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6}"));
    let mut s = String::from(
        "t_s,roll_deg,pitch_deg,curl,diff_px,force_z_n,torque_x_nm,torque_y_nm,\
         gel1_twist_rad,gel2_twist_rad,gel1_shear_z_m,gel2_shear_z_m,state\n",
    );
    for p in trace {
        s.push_str(&format!(
            "{:.4},{:.4},{:.4},{},{},{:.4},{:.6},{:.6},{:.6},{:.6},{:.7},{:.7},{}\n",
            p.t_s,
            p.roll_deg,
            p.pitch_deg,
            opt(p.curl),
            opt(p.diff_px),
            p.force_z_n,
            p.torque_ee_nm[0],
            p.torque_ee_nm[1],
            p.gel_twist_rad[0],
            p.gel_twist_rad[1],
            p.gel_shear_z_m[0],
            p.gel_shear_z_m[1],
            p.state
        ));
    }
    s
}

/// The outcome of one trial.
#[derive(Clone, Debug, Serialize)]
pub struct TrialResult {
    pub object: String,
    pub method: Method,
    pub seed: u64,
    pub initial_roll_deg: f64,
    pub initial_pitch_deg: f64,
    /// |roll| and |pitch| error against the stable pose at the end of placing, degrees.
    pub final_roll_error_deg: f64,
    pub final_pitch_error_deg: f64,
    /// Lean from the stable pose after release and settling, degrees.
    pub released_lean_deg: f64,
    pub toppled: bool,
    /// Not toppled and both errors below 1 (2) degrees.
    pub success_1deg: bool,
    pub success_2deg: bool,
    /// How placing ended: "settled", "timeout", or the controller's fault.
    pub end: String,
    pub contact_time_s: Option<f64>,
    pub place_duration_s: f64,
    /// Simulated time, s, and the wall time it took, s.
    pub simulated_s: f64,
    pub wall_s: f64,
    pub tactile_frames: u64,
    pub tactile_source: String,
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

    // 3. Sensors and controller.
    let ee_rot = |w: &World| to_rot::<Base, Ee>(&w.ee.rotation);
    let mut ft = FtSensorModel::new(
        cfg.controller_ft_mount(),
        cfg.ft_noise,
        ee_rot(&world),
        cfg.seed ^ 0xF7F7_0001,
    );
    let reference = &cfg.reference;
    let patch = Patch {
        half_x: spec.patch_half_x_m,
        z: spec.patch_z_m,
    };
    let mut img_rng = SplitMix64(cfg.seed ^ 0x7AC7_11E5);
    let mut sensors = if cfg.method == Method::Tactile {
        Some([
            TactileSensor::new(&reference.image, &world.gels[0], &patch, 0, &mut img_rng)?,
            TactileSensor::new(&reference.image, &world.gels[1], &patch, 1, &mut img_rng)?,
        ])
    } else {
        None
    };
    // A noiseless simulated sensor repeats its quantised reading exactly, which a live one
    // never does: the frozen-sensor check is for real sensors.
    let mut ft_config = FtConfig::default();
    if cfg.ft_noise.force_sigma_n == 0.0 && cfg.ft_noise.torque_sigma_nm == 0.0 {
        ft_config.frozen_after_s = None;
    }
    let refused =
        |e: tacflow_control::ConfigError| tacflow::TacflowError::Config(format!("controller: {e}"));
    let mut ctl = match cfg.method {
        Method::Ft => Ctl::Ft(Box::new(
            PlacingController::new(cfg.controller, FtWrenchSource::new(ft_config))
                .map_err(refused)?,
        )),
        Method::Tactile => Ctl::Tactile(Box::new(
            PlacingController::new(
                cfg.controller,
                TactileWrenchSource::new(TactileConfig {
                    ft: ft_config,
                    ..TactileConfig::default()
                }),
            )
            .map_err(refused)?,
        )),
    };
    let tactile_every = ((1.0 / cfg.tactile_rate_hz) / dt_ctl).round().max(1.0) as u64;
    let mut frames = 0u64;
    let mut last_pair: Option<(f64, f64)> = None;
    let mut trace = Vec::new();
    let mut contact_time = None;
    let mut place_start = None;
    let mut end = String::from("timeout");
    let mut max_lean: f64 = 0.0;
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
        let ft_raw = ft.read(&at_ee, &r);
        let mut tactile = None;
        if let Some(s) = sensors.as_mut() {
            if k.is_multiple_of(tactile_every) {
                let g0 = world.gels[0];
                let g1 = world.gels[1];
                let f0 = s[0]
                    .sample(&reference.image, &g0, &patch, &mut img_rng)?
                    .clone();
                let f1 = s[1].sample(&reference.image, &g1, &patch, &mut img_rng)?;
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
                        C::PlaceTimeout => "timeout".into(),
                        C::Fault(reason) => format!("fault: {reason}"),
                        _ => end.clone(),
                    };
                }
                _ => {}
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
                torque_ee_nm: cmd.estimate.map_or([0.0; 2], |e| {
                    [e.wrench_ee.torque.x(), e.wrench_ee.torque.y()]
                }),
                gel_twist_rad: [world.gels[0].rotation_rad.y, world.gels[1].rotation_rad.y],
                gel_shear_z_m: [world.gels[0].offset_m.z, world.gels[1].offset_m.z],
                state: cmd.state.as_str(),
            });
        }
        if matches!(
            cmd.state,
            PlacingState::Release | PlacingState::Done | PlacingState::Fault
        ) {
            break;
        }
        world.ee_lin = from_na(cmd.twist_base.linear.v);
        world.ee_ang = from_na(cmd.twist_base.angular.v);
        for _ in 0..substeps {
            world.step();
        }
        max_lean = max_lean.max(lean_deg(&world.object_pose().rotation, &stable));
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
    let toppled = released > TOPPLE_DEG || max_lean > 60.0 || !released.is_finite();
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
        toppled,
        success_1deg: !toppled && er < 1.0 && ep < 1.0,
        success_2deg: !toppled && er < 2.0 && ep < 2.0,
        end,
        contact_time_s: contact_time,
        place_duration_s: place_start.map_or(0.0, |s| place_end - s),
        simulated_s: world.time_s,
        wall_s: wall.elapsed().as_secs_f64(),
        tactile_frames: frames,
        tactile_source: if cfg.method == Method::Tactile {
            reference.source.clone()
        } else {
            String::new()
        },
        trace,
    })
}

impl TrialConfig {
    fn controller_ft_mount(&self) -> tacflow_control::FtMount {
        tacflow_control::FtConfig::default().mount
    }
}
