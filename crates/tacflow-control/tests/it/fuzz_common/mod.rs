//! Seeded controller fuzzing shared by the CI property suite (`tests/it/fuzz.rs`) and the long
//! run (`examples/fuzz_controller.rs`).
//!
//! One episode: a random valid configuration (or, one time in twenty, one with a NaN or
//! out-of-range field, which must be refused), the F/T or the tactile source, and a crude
//! closed loop: a box held by the EE over a springy desk (the F/T reading and the tactile
//! features follow its contact force and torque) whose pose integrates the commanded twist.
//! Each step, with small probabilities, the inputs are mutated the way the field breaks them:
//! NaN and huge numbers, non-unit quaternions, clocks that stall, jump or run backwards,
//! stamps from the future, stale, out-of-order or repeated samples, frozen sensors, a 3,000 N
//! spike, implausible Curl and Diff, flagged frames.
//!
//! Invariants checked on every command (any breach is recorded, never ignored): no panic; a
//! finite twist within the configured linear and angular speed limits, in both frames; zero
//! twist whenever a stop reason is given; Fault latched with a fault reason and zero twist; the
//! gripper open only in Release and Done.

use std::collections::BTreeMap;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use tacflow::SplitMix64;
use tacflow_control::{
    integrate_rotation, Base, Command, Ee, FtConfig, FtSensor, FtWrenchSource, PlacingConfig,
    PlacingController, PlacingState, Rot, StepInputs, StopReason, TactileConfig, TactileSample,
    TactileWrenchSource, Wrench, WrenchSource, V3,
};

/// Nominal control step, s.
const DT: f64 = 1.0 / 200.0;

/// Counts by class over a fuzzing run.
#[derive(Debug, Default)]
pub struct Report {
    /// Episodes run (configurations refused included).
    pub episodes: u64,
    /// Controller steps taken.
    pub steps: u64,
    /// How each episode ended: `done: settled`, `fault: <reason kind>`, `config refused`, ...
    pub outcomes: BTreeMap<String, u64>,
    /// Refused tactile samples by kind.
    pub refusals: BTreeMap<String, u64>,
    /// Mutations applied by kind.
    pub mutations: BTreeMap<String, u64>,
    /// Invariant breaches (must stay empty), at most 20 kept, with their count.
    pub violations: Vec<String>,
    /// How many breaches there were in all.
    pub violation_count: u64,
    /// Episodes whose controller panicked (must stay 0).
    pub panics: u64,
}

impl Report {
    fn violation(&mut self, what: String) {
        self.violation_count += 1;
        if self.violations.len() < 20 {
            self.violations.push(what);
        }
    }

    /// One line per class, sorted, for printing.
    pub fn lines(&self) -> Vec<String> {
        let mut out = vec![
            format!("episodes {}", self.episodes),
            format!("steps {}", self.steps),
            format!("panics {}", self.panics),
            format!("invariant violations {}", self.violation_count),
        ];
        for (title, map) in [
            ("outcome", &self.outcomes),
            ("refused tactile", &self.refusals),
            ("mutation", &self.mutations),
        ] {
            for (k, v) in map {
                out.push(format!("{title}: {k} {v}"));
            }
        }
        out.extend(self.violations.iter().map(|v| format!("violation: {v}")));
        out
    }
}

/// The variant name of a stop reason (`ForceLimit`, ...).
fn kind<T: std::fmt::Debug>(x: &T) -> String {
    let s = format!("{x:?}");
    s.split([' ', '{', '(']).next().unwrap_or("").to_string()
}

/// A random configuration near the defaults; `broken` puts one NaN or out-of-range value in.
fn random_config(rng: &mut SplitMix64, broken: bool) -> PlacingConfig {
    let mut c = PlacingConfig::default();
    let mut scale = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
    c.admittance.target_force_n = scale(2.0, 8.0);
    c.admittance.gains.force_m_s_per_n = Vector3::repeat(scale(0.0002, 0.005));
    c.admittance.gains.torque_rad_s_per_nm = Vector3::new(scale(0.2, 5.0), scale(0.2, 5.0), 0.0);
    c.admittance.max_linear_m_s = scale(0.005, 0.03);
    c.admittance.max_angular_rad_s = scale(0.05, 0.5);
    c.descend_speed_m_s = scale(0.001, c.admittance.max_linear_m_s);
    c.place_timeout_s = scale(1.0, 4.0);
    c.settle_time_s = scale(0.2, 1.0);
    c.max_rotation_from_hold_rad = scale(0.1, 0.6);
    if broken {
        match (rng.uniform() * 6.0) as u32 {
            0 => c.max_force_n = f64::NAN,
            1 => c.admittance.gains.torque_rad_s_per_nm.x = f64::NAN,
            2 => c.admittance.max_angular_rad_s = -1.0,
            3 => c.descend_speed_m_s = 10.0,
            4 => c.max_dt_s = f64::INFINITY,
            _ => c.contact_force_n = 1e9,
        }
    }
    c
}

/// The box-over-desk plant: EE orientation and height; contact from the lowest corner.
struct Plant {
    ee: Rot<Base, Ee>,
    /// Height of the force application point above the desk, m.
    z: f64,
    /// Half extents of the box bottom along EE x, y and its depth below P, m.
    half: [f64; 3],
    /// Desk stiffness, N/m.
    k: f64,
    offset: Wrench<FtSensor>,
}

impl Plant {
    fn new(rng: &mut SplitMix64) -> Self {
        let roll = (rng.uniform() - 0.5) * 0.3;
        let pitch = (rng.uniform() - 0.5) * 0.3;
        Self {
            ee: Rot::from_euler_angles(roll, pitch, (rng.uniform() - 0.5) * 6.0),
            z: 0.06 + 0.01 * rng.uniform(),
            half: [
                0.01 + 0.04 * rng.uniform(),
                0.01 + 0.03 * rng.uniform(),
                0.05,
            ],
            k: 500.0 + 5000.0 * rng.uniform(),
            offset: Wrench::new(
                V3::new(rng.normal(), rng.normal(), -5.0 - 5.0 * rng.uniform()),
                V3::new(rng.normal() * 0.02, rng.normal() * 0.02, 0.0),
            ),
        }
    }

    /// External wrench at P, EE frame (N, N m).
    fn wrench_ee(&self) -> Wrench<Ee> {
        let mut f = Vector3::zeros();
        let mut t = Vector3::zeros();
        for sx in [-1.0, 1.0] {
            for sy in [-1.0, 1.0] {
                let c = V3::<Ee>::new(sx * self.half[0], sy * self.half[1], -self.half[2]);
                let cb = (self.ee * c).v;
                let depth = -(self.z + cb.z);
                if depth > 0.0 {
                    let fk = Vector3::new(0.0, 0.0, self.k * depth);
                    f += fk;
                    t += cb.cross(&fk);
                }
            }
        }
        Wrench::new(V3::from_vector(f), V3::from_vector(t)).rotate(&self.ee.inverse())
    }

    fn apply(&mut self, c: &Command, dt: f64) {
        if c.twist_base.is_finite() && c.twist_ee.is_finite() {
            self.z += c.twist_base.linear.z() * dt;
            self.ee = integrate_rotation(&self.ee, &c.twist_ee.angular, dt);
            // Keep the plant a rotation whatever a mutation did to the controller's view.
            self.ee = Rot::from_quaternion(UnitQuaternion::new_normalize(self.ee.q.into_inner()));
        }
    }
}

/// Every command's invariants; returns a description of the first breach.
fn check(c: &Command, cfg: &PlacingConfig, was_fault: bool) -> Option<String> {
    let lim = &cfg.admittance;
    let ok = |v: f64, max: f64| v.is_finite() && v <= max * (1.0 + 1e-9);
    if !(c.twist_ee.is_finite() && c.twist_base.is_finite()) {
        return Some(format!("non-finite twist {:?}", c.twist_ee));
    }
    if !ok(c.twist_ee.linear.norm(), lim.max_linear_m_s)
        || !ok(c.twist_base.linear.norm(), lim.max_linear_m_s)
    {
        return Some(format!(
            "linear {} m/s over {} m/s",
            c.twist_base.linear.norm(),
            lim.max_linear_m_s
        ));
    }
    if !ok(c.twist_ee.angular.norm(), lim.max_angular_rad_s)
        || !ok(c.twist_base.angular.norm(), lim.max_angular_rad_s)
    {
        return Some(format!(
            "angular {} rad/s over {} rad/s",
            c.twist_ee.angular.norm(),
            lim.max_angular_rad_s
        ));
    }
    if c.stop.is_some() && !(c.twist_ee.is_zero() && c.twist_base.is_zero()) {
        return Some(format!("moving with stop reason {:?}", c.stop));
    }
    if c.state == PlacingState::Fault
        && !(c.stop.is_some_and(|r| r.is_fault()) && c.twist_ee.is_zero())
    {
        return Some(format!("fault without a fault reason: {:?}", c.stop));
    }
    if was_fault && c.state != PlacingState::Fault {
        return Some(format!("fault not latched: now {:?}", c.state));
    }
    if c.open_gripper != matches!(c.state, PlacingState::Release | PlacingState::Done) {
        return Some(format!("gripper open {} in {:?}", c.open_gripper, c.state));
    }
    None
}

/// Share of episodes with clean inputs (they must place, settle or time out normally).
const CLEAN_SHARE: f64 = 0.3;
/// The largest probability of each kind of mutation per step (an episode draws its own rate
/// up to this, so some break early and some late).
const MAX_MUTATION_P: f64 = 0.004;

/// Runs one episode; adds to `report`.
fn episode(seed: u64, report: &mut Report) {
    let mut rng = SplitMix64(seed);
    report.episodes += 1;
    let broken = rng.uniform() < 0.05;
    let config = random_config(&mut rng, broken);
    let tactile = rng.uniform() < 0.5;
    let r = if tactile {
        let mut tc = TactileConfig::default();
        if rng.uniform() < 0.1 {
            tc.ft.frozen_after_s = None;
        }
        run(&mut rng, config, TactileWrenchSource::new(tc), true, report)
    } else {
        let mut s = FtWrenchSource::new(FtConfig::default());
        s.torque_tolerance_nm = 0.004 + 0.02 * rng.uniform();
        run(&mut rng, config, s, false, report)
    };
    *report.outcomes.entry(r).or_default() += 1;
}

fn run<S: WrenchSource + Clone>(
    rng: &mut SplitMix64,
    config: PlacingConfig,
    source: S,
    with_tactile: bool,
    report: &mut Report,
) -> String {
    let mut ctl = match PlacingController::new(config, source) {
        Ok(c) => c,
        Err(e) => {
            if e.to_string().is_empty() {
                report.violation("config error without a message".into());
            }
            return "config refused".into();
        }
    };
    let mut plant = Plant::new(rng);
    // Put the lowest corner 1-6 mm above the desk.
    let mut lowest = f64::INFINITY;
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            let c = V3::<Ee>::new(sx * plant.half[0], sy * plant.half[1], -plant.half[2]);
            lowest = lowest.min((plant.ee * c).z());
        }
    }
    plant.z = 0.001 + 0.005 * rng.uniform() - lowest;
    let mut t = 1.0 + rng.uniform() * 100.0;
    let mut last_ft: Option<(Wrench<FtSensor>, f64)> = None;
    let mut last_tactile: Option<TactileSample> = None;
    let mut frozen_ft = false;
    let mut frozen_cam = false;
    let steps = 400 + (rng.uniform() * 800.0) as usize;
    let mut was_fault = false;
    let mut end = String::from("running at the end");
    // Steps still taken after the episode ended, to check that Fault and Done stay.
    let mut after_end: Option<u32> = None;
    let rate = if rng.uniform() < CLEAN_SHARE {
        0.0
    } else {
        MAX_MUTATION_P * rng.uniform()
    };
    let mutate = |rng: &mut SplitMix64| rng.uniform() < rate;
    for k in 0..steps {
        let mut applied: Vec<&'static str> = Vec::new();
        let mut dt = DT * (1.0 + 0.2 * (rng.uniform() - 0.5));
        if mutate(rng) {
            applied.push("clock stall/back/jump");
            dt = match (rng.uniform() * 3.0) as u32 {
                0 => 0.0,
                1 => -DT,
                _ => 0.2,
            };
        }
        t += dt;
        let w = plant.wrench_ee();
        let mut ft = FtConfig::default().mount.wrench_at_sensor(&w)
            + plant.offset
            + Wrench::new(
                V3::new(rng.normal(), rng.normal(), rng.normal()) * 0.05,
                V3::new(rng.normal(), rng.normal(), rng.normal()) * 0.0005,
            );
        let mut ft_stamp = t - 0.001 * rng.uniform();
        if mutate(rng) {
            frozen_ft = true;
        }
        if frozen_ft {
            applied.push("frozen F/T");
            if let Some((w0, _)) = last_ft {
                ft = w0;
            }
        }
        if mutate(rng) {
            applied.push("F/T 3000 N spike");
            ft.force.v.z += 3000.0;
        }
        if mutate(rng) {
            applied.push("F/T NaN/inf/huge");
            match (rng.uniform() * 3.0) as u32 {
                0 => ft.force.v.x = f64::NAN,
                1 => ft.torque.v.y = f64::INFINITY,
                _ => ft.force.v.z = 1e30,
            }
        }
        if mutate(rng) {
            applied.push("F/T stamp stale/future/old");
            ft_stamp = match (rng.uniform() * 3.0) as u32 {
                0 => t - 10.0,
                1 => t + 1.0,
                _ => last_ft.map_or(t, |(_, s)| s - 0.01),
            };
        }
        last_ft = Some((ft, ft_stamp));
        let mut ee = plant.ee;
        if mutate(rng) {
            applied.push("non-unit/NaN quaternion");
            let q = ee.q.into_inner();
            let s = if rng.uniform() < 0.5 { 1.7 } else { f64::NAN };
            ee.q = UnitQuaternion::new_unchecked(Quaternion::new(q.w * s, q.i * s, q.j, q.k));
        }
        let mut tactile = None;
        if with_tactile && k % 10 == 0 {
            let tau_y = w.torque.y();
            let tau_x = w.torque.x();
            let mut s = TactileSample::from_features(
                (-0.5 * tau_y + 0.0005 * rng.normal()) as f32,
                (-50.0 * tau_x + 0.05 * rng.normal()) as f32,
                t - 0.02 - 0.01 * rng.uniform(),
            );
            if mutate(rng) {
                frozen_cam = true;
            }
            if frozen_cam {
                applied.push("frozen camera");
                if let Some(prev) = last_tactile {
                    s.pair = prev.pair;
                }
            }
            if mutate(rng) {
                applied.push("tactile stamp stale/future/older");
                s.captured_s = match (rng.uniform() * 3.0) as u32 {
                    0 => t - 10.0,
                    1 => t + 1.0,
                    _ => last_tactile.map_or(t, |p| p.captured_s - 0.05),
                };
            }
            if mutate(rng) {
                applied.push("tactile implausible/NaN");
                match (rng.uniform() * 3.0) as u32 {
                    0 => s.pair.curl = Some(10.0),
                    1 => s.pair.diff_px = Some(1e30),
                    _ => s.pair.curl = Some(f32::NAN),
                }
            }
            if mutate(rng) {
                applied.push("tactile flagged");
                s.frames_clear = false;
            }
            last_tactile = Some(s);
            tactile = Some(s);
        }
        for a in &applied {
            *report.mutations.entry((*a).to_string()).or_default() += 1;
        }
        let inputs = StepInputs {
            time_s: t,
            ee_in_base: ee,
            ft_raw: ft,
            ft_stamp_s: ft_stamp,
            tactile,
        };
        let cfg = *ctl.config();
        let step = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| ctl.step(&inputs)));
        report.steps += 1;
        let c = match step {
            Ok(c) => c,
            Err(_) => {
                report.panics += 1;
                return "panic".into();
            }
        };
        if let Some(v) = check(&c, &cfg, was_fault) {
            report.violation(format!("step {k}: {v} (mutations {applied:?})"));
        }
        if let Some(r) = &c.refused {
            *report.refusals.entry(kind(r)).or_default() += 1;
        }
        was_fault = c.state == PlacingState::Fault;
        if dt > 0.0 {
            plant.apply(&c, dt.min(0.05));
        }
        if let Some(n) = after_end.as_mut() {
            *n -= 1;
            if *n == 0 {
                break;
            }
            continue;
        }
        for tr in &c.transitions {
            if tr.to == PlacingState::Release {
                end = format!("release: {}", kind(&tr.cause));
            }
        }
        match c.state {
            PlacingState::Fault => {
                end = format!("fault: {}", kind(&c.stop.unwrap_or(StopReason::NoTactile)));
                after_end = Some(5);
            }
            PlacingState::Done => {
                end = format!("done after {end}");
                after_end = Some(5);
            }
            _ => {}
        }
    }
    end
}

/// Runs `episodes` episodes from `seed`.
#[allow(dead_code)] // used by the CI suite, not by the example
pub fn fuzz(seed: u64, episodes: u64) -> Report {
    let mut report = Report::default();
    for e in 0..episodes {
        episode(seed.wrapping_mul(0x9E37_79B9).wrapping_add(e), &mut report);
    }
    report
}

/// Runs episodes from `seed` until `seconds` of wall time have passed.
#[allow(dead_code)] // used by the example, not by the CI suite
pub fn fuzz_for(seed: u64, seconds: f64) -> Report {
    let start = std::time::Instant::now();
    let mut report = Report::default();
    let mut e = 0u64;
    while start.elapsed().as_secs_f64() < seconds {
        episode(seed.wrapping_mul(0x9E37_79B9).wrapping_add(e), &mut report);
        e += 1;
    }
    report
}
