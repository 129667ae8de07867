//! Stable-placing controller: closed-loop tests against a quasi-static contact model, eq. 2,
//! the state machine, the tactile watchdog, the safety stops, and a seeded property test.
//!
//! # The contact model (used by the closed-loop tests)
//! A box is held rigidly at the force application point P. Its bottom face has corners
//! `(±a, ±b, -h)` in the EE frame. The desk (z = 0, base frame) is a bed of vertical springs
//! under the four corners (a Winkler foundation, `desk_stiffness_n_per_m` each): a corner below
//! the desk pushes up with `k * depth`. No friction, no dynamics (quasi-static: the object never
//! slips in the grasp). The robot tracks the commanded twist exactly. So the external wrench at P
//! is `F = sum f_k z`, `tau = sum (R c_k) x f_k z` (base frame), the truth both sources estimate.
//!
//! - F/T reading: that wrench moved to the sensor by the inverse of eq. 2, plus a constant
//!   "gravity" offset in the sensor frame (the offset the hold removes) and seeded noise.
//! - Tactile response, at 20 Hz with 20 ms latency, from the paper's observations (IV-A, IV-B):
//!   the markers turn with the object in the gel plane, so sensor 1's curl is
//!   `-curl_per_nm * tau_y` (a contact left of P, tau_y > 0, turns them clockwise as displayed:
//!   negative curl); sensor 2 sees the mirror image (opposite curl). The side in contact shows
//!   the larger upward displacement: `A_z1 = common * F_z - diff_per_nm / 2 * tau_x`,
//!   `A_z2 = common * F_z + diff_per_nm / 2 * tau_x` (tau_x about the tactile x axis; a contact
//!   on finger 1's side, EE -y, gives tau_x < 0). Plus a constant grasp field (which the hold
//!   reference removes) and seeded noise. `model_matches_the_papers_observations` checks those
//!   statements on the model itself.

use nalgebra::Vector3;
use tacflow::SplitMix64;
use tacflow::TactileFrame;
use tacflow_control::{
    tactile_to_ee, tilt_from_vertical, Base, Command, Ee, FtConfig, FtMount, FtSensor,
    FtWrenchSource, PlacingConfig, PlacingController, PlacingState, Rot, StepInputs, StopReason,
    Tactile, TactileConfig, TactileSample, TactileWrenchSource, TransitionCause, Wrench,
    WrenchSource, V3,
};

const DT: f64 = 1.0 / 200.0;

/// The quasi-static box-on-desk model described in the file docs.
#[derive(Clone, Debug)]
struct Sim {
    /// Half-extents of the bottom face along EE x and y, and its depth below P, m.
    a: f64,
    b: f64,
    h: f64,
    /// Per-corner vertical desk stiffness, N/m.
    desk_stiffness_n_per_m: f64,
    /// P in the base frame, m.
    p: Vector3<f64>,
    ee: Rot<Base, Ee>,
    mount: FtMount,
    ft_offset: Wrench<FtSensor>,
    ft_noise: f64,
    /// Tactile model: px of curl per N m, px of Diff per N m, px of common z per N.
    curl_per_nm: f64,
    diff_per_nm: f64,
    common_px_per_n: f64,
    grasp_curl: f64,
    grasp_dz_px: [f64; 2],
    tactile_noise: f64,
    tactile_period_steps: u64,
    tactile_latency_s: f64,
    rng: SplitMix64,
    steps: u64,
}

impl Sim {
    /// Object tilted by `roll`, `pitch` (rad, about base x and y), the lowest corner `gap_m`
    /// above the desk.
    fn new(roll: f64, pitch: f64, gap_m: f64, seed: u64) -> Self {
        let mut s = Self {
            a: 0.04,
            b: 0.025,
            h: 0.05,
            desk_stiffness_n_per_m: 2000.0,
            p: Vector3::zeros(),
            ee: Rot::from_euler_angles(roll, pitch, 0.0),
            mount: FtMount::from_ee_origin_in_sensor(
                Rot::from_axis_angle(Vector3::z(), 0.3),
                V3::new(0.002, -0.001, -0.11),
            ),
            ft_offset: Wrench::new(V3::new(0.4, -0.3, -7.5), V3::new(0.02, -0.01, 0.004)),
            ft_noise: 0.02,
            // Calibrated to the controller's default gains (2 N m per unit curl, 0.02 N m/px).
            curl_per_nm: 0.5,
            diff_per_nm: 50.0,
            common_px_per_n: 0.4,
            grasp_curl: 0.004,
            grasp_dz_px: [0.6, 0.3],
            tactile_noise: 0.0005,
            tactile_period_steps: 10,
            tactile_latency_s: 0.02,
            rng: SplitMix64(seed),
            steps: 0,
        };
        let lowest = s
            .corners()
            .iter()
            .map(|c| c.z)
            .fold(f64::INFINITY, f64::min);
        s.p.z = gap_m - lowest;
        s
    }

    fn corners(&self) -> Vec<Vector3<f64>> {
        let mut v = Vec::new();
        for sx in [-1.0, 1.0] {
            for sy in [-1.0, 1.0] {
                let c = V3::<Ee>::new(sx * self.a, sy * self.b, -self.h);
                v.push(self.p + (self.ee * c).v);
            }
        }
        v
    }

    /// True external wrench at P, base frame.
    fn wrench_base(&self) -> Wrench<Base> {
        let mut f = Vector3::zeros();
        let mut t = Vector3::zeros();
        for c in self.corners() {
            if c.z < 0.0 {
                let fk = Vector3::new(0.0, 0.0, -c.z * self.desk_stiffness_n_per_m);
                f += fk;
                t += (c - self.p).cross(&fk);
            }
        }
        Wrench::new(V3::from_vector(f), V3::from_vector(t))
    }

    fn wrench_ee(&self) -> Wrench<Ee> {
        self.wrench_base().rotate(&self.ee.inverse())
    }

    fn tilt(&self) -> f64 {
        tilt_from_vertical(&self.ee)
    }

    fn noise(&mut self, sigma: f64) -> f64 {
        sigma * self.rng.normal()
    }

    fn ft_reading(&mut self) -> Wrench<FtSensor> {
        let at_sensor = self.mount.wrench_at_sensor(&self.wrench_ee());
        let mut n = [0.0; 6];
        for v in n.iter_mut() {
            *v = self.noise(self.ft_noise);
        }
        at_sensor
            + self.ft_offset
            + Wrench::new(
                V3::new(n[0], n[1], n[2]),
                V3::new(n[3] * 0.01, n[4] * 0.01, n[5] * 0.01),
            )
    }

    /// The two sensors' frames for the current contact (model in the file docs).
    fn tactile_frames(&mut self) -> (TactileFrame, TactileFrame) {
        let w = self.wrench_ee();
        let ee_from_tactile: Rot<Ee, Tactile> = tactile_to_ee(&self.ee).unwrap();
        let tau_x_tactile = (ee_from_tactile.inverse() * w.torque).x();
        let tau_y_ee = w.torque.y();
        let fz = (self.ee * w.force).z();
        let curl1 = self.grasp_curl - self.curl_per_nm * tau_y_ee + self.noise(self.tactile_noise);
        let curl2 =
            -(self.grasp_curl - self.curl_per_nm * tau_y_ee) + self.noise(self.tactile_noise);
        let common = self.common_px_per_n * fz;
        let dz1 = self.grasp_dz_px[0] + common - 0.5 * self.diff_per_nm * tau_x_tactile
            + self.noise(self.tactile_noise * 100.0);
        let dz2 = self.grasp_dz_px[1]
            + common
            + 0.5 * self.diff_per_nm * tau_x_tactile
            + self.noise(self.tactile_noise * 100.0);
        let frame = |dz: f64, curl: f64| TactileFrame {
            mean_displacement_px: Some([0.1, dz as f32]),
            curl: Some(curl as f32),
            ..TactileFrame::default()
        };
        (frame(dz1, curl1), frame(dz2, curl2))
    }

    /// The clock of the step about to be taken, s (the first step is at `DT`).
    fn time_s(&self) -> f64 {
        (self.steps + 1) as f64 * DT
    }

    fn inputs(&mut self) -> StepInputs {
        let now = self.time_s();
        let tactile = if self.steps.is_multiple_of(self.tactile_period_steps) {
            let (f1, f2) = self.tactile_frames();
            Some(TactileSample::from_frames(
                &f1,
                &f2,
                now - self.tactile_latency_s,
            ))
        } else {
            None
        };
        self.steps += 1;
        StepInputs {
            time_s: now,
            ee_in_base: self.ee,
            ft_raw: self.ft_reading(),
            ft_stamp_s: now,
            tactile,
        }
    }

    /// The robot executes the twist for one step.
    fn apply(&mut self, c: &Command) {
        self.p += c.twist_base.linear.v * DT;
        self.ee = tacflow_control::integrate_rotation(&self.ee, &c.twist_ee.angular, DT);
    }
}

struct Run {
    commands: Vec<Command>,
    sim: Sim,
}

impl Run {
    fn transitions(&self) -> Vec<(PlacingState, PlacingState, TransitionCause)> {
        self.commands
            .iter()
            .flat_map(|c| c.transitions.iter().map(|t| (t.from, t.to, t.cause)))
            .collect()
    }
    fn first_in(&self, state: PlacingState) -> Option<&Command> {
        self.commands.iter().find(|c| c.state == state)
    }
}

fn run<S: WrenchSource>(
    mut sim: Sim,
    source: impl FnOnce(&Sim) -> S,
    config: PlacingConfig,
    max_s: f64,
) -> Run {
    let mut ctl = PlacingController::new(config, source(&sim)).unwrap();
    let mut commands = Vec::new();
    for _ in 0..(max_s / DT) as usize {
        let inputs = sim.inputs();
        let c = ctl.step(&inputs);
        sim.apply(&c);
        let done = matches!(c.state, PlacingState::Done | PlacingState::Fault);
        commands.push(c);
        if done {
            break;
        }
    }
    Run { commands, sim }
}

/// The sources, configured with the sim's F/T mount.
fn tactile_source(sim: &Sim) -> TactileWrenchSource {
    let mut c = TactileConfig::default();
    c.ft.mount = sim.mount;
    TactileWrenchSource::new(c)
}

fn ft_source(sim: &Sim) -> FtWrenchSource {
    FtWrenchSource::new(FtConfig {
        mount: sim.mount,
        ..FtConfig::default()
    })
}

const TILT: f64 = 0.12;
const DIRECTIONS: [(&str, f64, f64); 4] = [
    ("roll +", TILT, 0.0),
    ("roll -", -TILT, 0.0),
    ("pitch +", 0.0, TILT),
    ("pitch -", 0.0, -TILT),
];

/// Checks one closed-loop placing run: the first placing commands turn against the tilt, the
/// run settles (not times out) and ends nearly flat, pressing about F_tz.
fn check_corrects(name: &str, roll: f64, pitch: f64, r: &Run) {
    let trans = r.transitions();
    let states: Vec<_> = trans.iter().map(|t| t.1).collect();
    assert_eq!(
        states,
        vec![
            PlacingState::Descend,
            PlacingState::Place,
            PlacingState::Release,
            PlacingState::Done
        ],
        "{name}: {trans:?}"
    );
    assert_eq!(trans[2].2, TransitionCause::Settled, "{name}");
    // Early in Place (after 0.2 s) the angular command opposes the tilt.
    let place_start = r
        .commands
        .iter()
        .position(|c| c.state == PlacingState::Place)
        .unwrap();
    let early = &r.commands[place_start + 40];
    assert_eq!(early.state, PlacingState::Place, "{name}");
    let w = early.twist_ee.angular;
    if roll != 0.0 {
        assert!(w.x() * roll < 0.0, "{name}: omega {w:?}");
        assert!(w.x().abs() > 5.0 * w.y().abs(), "{name}: omega {w:?}");
    }
    if pitch != 0.0 {
        assert!(w.y() * pitch < 0.0, "{name}: omega {w:?}");
        assert!(w.y().abs() > 5.0 * w.x().abs(), "{name}: omega {w:?}");
    }
    let final_tilt = r.sim.tilt();
    assert!(
        final_tilt < 0.1 * TILT,
        "{name}: tilt {final_tilt} rad from {TILT} rad"
    );
    let settled_s = r.commands.last().unwrap().time_s;
    eprintln!("{name}: final tilt {final_tilt:.5} rad, done at {settled_s:.2} s");
    let fz = r.sim.wrench_base().force.z();
    assert!((fz - 5.0).abs() < 0.5, "{name}: F_z = {fz} N at the end");
}

#[test]
fn each_tilt_direction_is_corrected_with_the_ft_source() {
    for (i, (name, roll, pitch)) in DIRECTIONS.iter().enumerate() {
        let sim = Sim::new(*roll, *pitch, 0.002, 11 + i as u64);
        let r = run(sim, ft_source, PlacingConfig::default(), 40.0);
        check_corrects(&format!("ft {name}"), *roll, *pitch, &r);
    }
}

#[test]
fn each_tilt_direction_is_corrected_with_the_tactile_source() {
    for (i, (name, roll, pitch)) in DIRECTIONS.iter().enumerate() {
        let sim = Sim::new(*roll, *pitch, 0.002, 21 + i as u64);
        let r = run(sim, tactile_source, PlacingConfig::default(), 40.0);
        check_corrects(&format!("tactile {name}"), *roll, *pitch, &r);
    }
}

#[test]
fn model_matches_the_papers_observations() {
    // Pitch +: the +x side is low, the contact is right of P (EE +x).
    let mut s = Sim::new(0.0, TILT, -0.001, 1);
    s.tactile_noise = 0.0;
    let contact_right = s.wrench_ee().torque.y() < 0.0;
    assert!(contact_right);
    let (f1, _) = s.tactile_frames();
    // Right contact: counter-clockwise markers (the paper's left contact gives clockwise).
    assert!(f1.curl.unwrap() - s.grasp_curl as f32 > 0.0);
    // Pitch -: contact on the left, clockwise, negative curl.
    let mut s = Sim::new(0.0, -TILT, -0.001, 1);
    s.tactile_noise = 0.0;
    let (f1, f2) = s.tactile_frames();
    assert!(f1.curl.unwrap() - (s.grasp_curl as f32) < 0.0);
    // Sensor 2 sees the mirror image.
    assert!(f2.curl.unwrap() + (s.grasp_curl as f32) > 0.0);
    // Roll +: the +y side rises, finger 1's side (EE -y) touches: larger upward displacement
    // on sensor 1.
    let mut s = Sim::new(TILT, 0.0, -0.001, 1);
    s.tactile_noise = 0.0;
    let (f1, f2) = s.tactile_frames();
    let dz = |f: &TactileFrame| f.mean_displacement_px.unwrap()[1];
    let g = &s.grasp_dz_px;
    assert!(dz(&f1) - g[0] as f32 > dz(&f2) - g[1] as f32);
    assert!(s.wrench_ee().torque.x() < 0.0);
}

#[test]
fn hand_computed_eq2_through_the_public_api() {
    // Sensor rotated 180 degrees about EE x (sensor z points down along EE -z), P 0.1 m along
    // sensor +z: d (P to S) = -(R (0, 0, 0.1)) = (0, 0, 0.1) m in the EE frame.
    let mount = FtMount::from_ee_origin_in_sensor(
        Rot::from_axis_angle(Vector3::x(), std::f64::consts::PI),
        V3::new(0.0, 0.0, 0.1),
    );
    assert!((mount.sensor_origin_in_ee_m.v - Vector3::new(0.0, 0.0, 0.1)).norm() < 1e-12);
    // F' = (0, 0, -5) N (sensor frame) is F = (0, 0, 5) N in the EE frame; tau' = (0.1, 0, 0)
    // is (0.1, 0, 0). d x F = (0, 0, 0.1) x (0, 0, 5) = 0.
    let w = mount.wrench_at_ee(&Wrench::new(
        V3::new(0.0, 0.0, -5.0),
        V3::new(0.1, 0.0, 0.0),
    ));
    assert!((w.force.v - Vector3::new(0.0, 0.0, 5.0)).norm() < 1e-12);
    assert!((w.torque.v - Vector3::new(0.1, 0.0, 0.0)).norm() < 1e-12);
    // F' = (2, 0, 0) N is F = (2, 0, 0); d x F = (0, 0, 0.1) x (2, 0, 0) = (0, 0.2, 0).
    let w = mount.wrench_at_ee(&Wrench::new(V3::new(2.0, 0.0, 0.0), V3::zeros()));
    assert!((w.torque.v - Vector3::new(0.0, 0.2, 0.0)).norm() < 1e-12);
}

#[test]
fn state_machine_reports_each_transition_with_its_time() {
    let sim = Sim::new(0.0, TILT, 0.002, 5);
    let config = PlacingConfig::default();
    let r = run(sim, ft_source, config, 40.0);
    let all: Vec<_> = r
        .commands
        .iter()
        .flat_map(|c| c.transitions.clone())
        .collect();
    assert_eq!(all.len(), 4, "{all:?}");
    // Hold for 0.5 s.
    assert_eq!(all[0].from, PlacingState::Hold);
    assert_eq!(all[0].cause, TransitionCause::ReferencesTaken);
    assert!((all[0].time_s - config.hold_duration_s).abs() < 1.5 * DT);
    // Descend 2 mm at 5 mm/s (0.4 s) plus the penetration needed for 1 N.
    let TransitionCause::Contact { force_z_n } = all[1].cause else {
        panic!("{all:?}")
    };
    assert!(force_z_n > config.contact_force_n);
    let descend_s = all[1].time_s - all[0].time_s;
    assert!(
        (0.4..0.7).contains(&descend_s),
        "descend took {descend_s} s"
    );
    // Descend commands -z of the base frame at 5 mm/s.
    let d = r.first_in(PlacingState::Descend).unwrap();
    assert!((d.twist_base.linear.v - Vector3::new(0.0, 0.0, -0.005)).norm() < 1e-12);
    assert!(d.twist_base.angular.norm() < 1e-15);
    // Release for 0.5 s, gripper open, zero velocity, then Done.
    assert_eq!(all[2].cause, TransitionCause::Settled);
    // Settled means: torques inside tolerance and pressing about F_tz, held for settle_time_s.
    let settled_step = r
        .commands
        .iter()
        .position(|c| {
            c.transitions
                .iter()
                .any(|t| t.cause == TransitionCause::Settled)
        })
        .unwrap();
    let hold_steps = (config.settle_time_s / DT) as usize;
    for c in &r.commands[settled_step - hold_steps..settled_step] {
        let e = c.estimate.unwrap();
        assert!(e.inside_tolerance);
        assert!((e.force_base.z() - 5.0).abs() <= config.settle_force_band_n);
    }
    assert!((all[3].time_s - all[2].time_s - config.release_duration_s).abs() < 1.5 * DT);
    let rel = r.first_in(PlacingState::Release).unwrap();
    assert!(rel.open_gripper && rel.twist_ee.is_zero());
    assert!(!r.first_in(PlacingState::Place).unwrap().open_gripper);
    // Each step reports the state it leaves the machine in.
    for c in &r.commands {
        if let Some(t) = c.transitions.last() {
            assert_eq!(t.to, c.state);
        }
    }
}

#[test]
fn place_times_out_into_release_when_it_never_settles() {
    let sim = Sim::new(0.0, TILT, 0.002, 6);
    let mut source = ft_source(&sim);
    source.torque_tolerance_nm = -1.0; // never inside tolerance
    let config = PlacingConfig {
        place_timeout_s: 2.0,
        ..PlacingConfig::default()
    };
    let r = run(sim, |_| source, config, 10.0);
    let trans = r.transitions();
    assert_eq!(trans[2].1, PlacingState::Release);
    assert_eq!(trans[2].2, TransitionCause::PlaceTimeout);
    assert_eq!(r.commands.last().unwrap().state, PlacingState::Done);
}

/// Drives a controller through Hold and Descend into Place with the sim; returns both.
fn into_place<S: WrenchSource>(
    sim: &mut Sim,
    source: impl FnOnce(&Sim) -> S,
) -> PlacingController<S> {
    into_place_with(sim, source, PlacingConfig::default())
}

/// [`into_place`] with `config`.
fn into_place_with<S: WrenchSource>(
    sim: &mut Sim,
    source: impl FnOnce(&Sim) -> S,
    config: PlacingConfig,
) -> PlacingController<S> {
    let mut ctl = PlacingController::new(config, source(sim)).unwrap();
    for _ in 0..2000 {
        let inputs = sim.inputs();
        let c = ctl.step(&inputs);
        sim.apply(&c);
        if c.state == PlacingState::Place {
            return ctl;
        }
    }
    panic!("never reached Place");
}

#[test]
fn stale_tactile_frame_stops_motion_until_a_fresh_one_arrives() {
    let mut sim = Sim::new(0.0, TILT, 0.002, 7);
    let mut ctl = into_place(&mut sim, tactile_source);
    // Run a little with tactile frames: moving.
    for _ in 0..20 {
        let i = sim.inputs();
        let c = ctl.step(&i);
        sim.apply(&c);
    }
    let moving = ctl.step(&sim.inputs());
    assert!(!moving.twist_ee.is_zero() && moving.stop.is_none());
    // The tactile stream stops: the held sample ages; past 0.25 s, zero velocity and a reason.
    let max_age = TactileConfig::default().max_age_s;
    let mut stopped_at = None;
    for k in 0..200 {
        let mut i = sim.inputs();
        i.tactile = None;
        let c = ctl.step(&i);
        sim.apply(&c);
        let age = c.estimate.unwrap().tactile_age_s.unwrap();
        if age > max_age {
            assert!(c.twist_ee.is_zero(), "step {k}: age {age}");
            assert!(
                matches!(c.stop, Some(StopReason::StaleTactile { .. })),
                "{:?}",
                c.stop
            );
            assert_eq!(c.state, PlacingState::Place, "the watchdog does not latch");
            stopped_at.get_or_insert(k);
        } else {
            assert!(c.stop.is_none());
        }
    }
    let stopped_at = stopped_at.expect("never stopped");
    assert!(stopped_at <= ((max_age + 0.05 + 0.02) / DT) as usize);
    // A frame flagged by the tracker does not refresh the hold.
    let mut i = sim.inputs();
    let (mut f1, f2) = sim.tactile_frames();
    f1.flags.low_match = true;
    i.tactile = Some(TactileSample::from_frames(&f1, &f2, i.time_s));
    assert!(matches!(
        ctl.step(&i).stop,
        Some(StopReason::StaleTactile { .. })
    ));
    // A fresh clear frame: motion resumes.
    let mut i = sim.inputs();
    let (f1, f2) = sim.tactile_frames();
    i.tactile = Some(TactileSample::from_frames(&f1, &f2, i.time_s));
    let c = ctl.step(&i);
    assert!(c.stop.is_none() && !c.twist_ee.is_zero(), "{c:?}");
    assert!(c.estimate.unwrap().tactile_age_s.unwrap() < 1e-12);
}

/// `stop_on_gross_slip`: off by default (a slipping sample changes nothing); on, a clear
/// sample whose frame reports gross slip stops Place with a latched fault, for either source;
/// a flagged frame's slip is not acted on.
#[test]
fn gross_slip_stops_a_placing_only_when_switched_on() {
    assert!(!PlacingConfig::default().stop_on_gross_slip);
    let slipping = |sim: &mut Sim, i: &mut StepInputs, flagged: bool| {
        let (mut f1, f2) = sim.tactile_frames();
        f1.contact.in_contact = true;
        f1.contact.gross_slip = true;
        f1.flags.low_match = flagged;
        let t = TactileSample::from_frames(&f1, &f2, i.time_s);
        assert!(t.gross_slip);
        i.tactile = Some(t);
    };
    // Off: the placing goes on.
    let mut sim = Sim::new(0.0, TILT, 0.002, 21);
    let mut ctl = into_place(&mut sim, tactile_source);
    let mut i = sim.inputs();
    slipping(&mut sim, &mut i, false);
    let c = ctl.step(&i);
    assert!(c.stop.is_none() && c.state == PlacingState::Place, "{c:?}");
    // On, both sources.
    let on = PlacingConfig {
        stop_on_gross_slip: true,
        ..PlacingConfig::default()
    };
    for seed in [22, 23] {
        let mut sim = Sim::new(0.0, TILT, 0.002, seed);
        let (c, after) = if seed == 22 {
            let mut ctl = into_place_with(&mut sim, tactile_source, on);
            let c = slip_steps(&mut sim, &mut ctl, &slipping);
            (c, ctl.step(&sim.inputs()))
        } else {
            let mut ctl = into_place_with(&mut sim, ft_source, on);
            let c = slip_steps(&mut sim, &mut ctl, &slipping);
            (c, ctl.step(&sim.inputs()))
        };
        assert_fault(
            &c,
            |r| matches!(r, StopReason::GrossSlip { state: "place" }),
            "gross slip",
        );
        assert!(c.twist_ee.is_zero());
        // Latched: the next step (no slip in it) is still the fault.
        assert_eq!(after.state, PlacingState::Fault);
        assert!(after.twist_ee.is_zero());
    }
}

/// A few steps without slip (still placing), one with a flagged slipping frame (still
/// placing), then the step with a clear slipping frame, whose command is returned.
fn slip_steps<S: WrenchSource>(
    sim: &mut Sim,
    ctl: &mut PlacingController<S>,
    slipping: &impl Fn(&mut Sim, &mut StepInputs, bool),
) -> Command {
    for _ in 0..10 {
        let i = sim.inputs();
        let c = ctl.step(&i);
        assert_eq!(c.state, PlacingState::Place);
        sim.apply(&c);
    }
    let mut i = sim.inputs();
    slipping(sim, &mut i, true);
    let c = ctl.step(&i);
    assert_eq!(
        c.state,
        PlacingState::Place,
        "a flagged frame's slip: {c:?}"
    );
    let mut i = sim.inputs();
    slipping(sim, &mut i, false);
    ctl.step(&i)
}

fn assert_fault(c: &Command, pred: impl Fn(&StopReason) -> bool, what: &str) {
    assert_eq!(c.state, PlacingState::Fault, "{what}: {c:?}");
    assert!(c.twist_ee.is_zero() && c.twist_base.is_zero(), "{what}");
    let reason = c.stop.expect("a reason");
    assert!(pred(&reason), "{what}: {reason:?}");
    assert!(reason.is_fault());
    assert!(!reason.to_string().is_empty());
}

#[test]
fn non_finite_inputs_stop_and_latch() {
    for (what, case) in [
        ("ft nan", 0),
        ("ft inf", 1),
        ("rotation nan", 2),
        ("tactile nan", 3),
    ] {
        let mut sim = Sim::new(0.0, TILT, 0.002, 8);
        let mut ctl = into_place(&mut sim, tactile_source);
        let mut i = sim.inputs();
        match case {
            0 => i.ft_raw.force.v.x = f64::NAN,
            1 => i.ft_raw.torque.v.z = f64::INFINITY,
            2 => {
                i.ee_in_base.q = nalgebra::UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(
                    f64::NAN,
                    0.0,
                    0.0,
                    0.0,
                ))
            }
            _ => i.tactile = Some(TactileSample::from_features(f32::NAN, 0.0, 0.0)),
        }
        let c = ctl.step(&i);
        assert_fault(&c, |r| matches!(r, StopReason::InvalidInput { .. }), what);
        assert_eq!(c.transitions.len(), 1);
        // Latched: good inputs afterwards still give zero velocity and the same reason.
        for _ in 0..10 {
            let c2 = ctl.step(&sim.inputs());
            assert_eq!(c2.state, PlacingState::Fault);
            assert!(c2.twist_ee.is_zero() && c2.transitions.is_empty());
            assert_eq!(c2.stop, c.stop);
        }
        // Reset starts over.
        ctl.reset(tactile_source(&sim)).unwrap();
        assert_eq!(ctl.state(), PlacingState::Hold);
        assert_eq!(ctl.fault(), None);
    }
}

#[test]
fn bad_dt_is_a_fault() {
    // The second step's clock: the same time, earlier, a 1 s gap (max_dt_s is 0.05 s).
    for dt in [0.0, -DT, 1.0] {
        let mut sim = Sim::new(0.0, TILT, 0.002, 9);
        let mut ctl = PlacingController::new(PlacingConfig::default(), ft_source(&sim)).unwrap();
        let first = sim.inputs();
        assert_eq!(ctl.step(&first).state, PlacingState::Hold);
        let mut second = sim.inputs();
        second.time_s = first.time_s + dt;
        second.ft_stamp_s = second.time_s.min(first.time_s);
        let c = ctl.step(&second);
        assert_fault(&c, |r| matches!(r, StopReason::InvalidDt { .. }), "dt");
    }
    // A non-finite clock, on the first step or later.
    for t in [f64::NAN, f64::INFINITY] {
        let mut sim = Sim::new(0.0, TILT, 0.002, 9);
        let mut ctl = PlacingController::new(PlacingConfig::default(), ft_source(&sim)).unwrap();
        let mut i = sim.inputs();
        i.time_s = t;
        let c = ctl.step(&i);
        assert_fault(
            &c,
            |r| matches!(r, StopReason::InvalidInput { what: "time_s" }),
            "time",
        );
    }
}

#[test]
fn force_beyond_the_limit_stops() {
    let mut sim = Sim::new(0.0, TILT, 0.002, 10);
    let mut ctl = into_place(&mut sim, ft_source);
    let mut i = sim.inputs();
    // 50 N more along sensor z than the offset.
    i.ft_raw.force.v.z += 50.0;
    let c = ctl.step(&i);
    assert_fault(&c, |r| matches!(r, StopReason::ForceLimit { .. }), "force");
    // The torque limit likewise.
    let mut sim = Sim::new(0.0, TILT, 0.002, 10);
    let mut ctl = into_place(&mut sim, ft_source);
    let mut i = sim.inputs();
    i.ft_raw.torque.v.x += 5.0;
    let c = ctl.step(&i);
    assert_fault(
        &c,
        |r| matches!(r, StopReason::TorqueLimit { .. }),
        "torque",
    );
}

#[test]
fn tilt_beyond_the_range_stops() {
    // Starting tilted beyond max_tilt_from_vertical_rad (1 rad).
    let mut sim = Sim::new(1.1, 0.0, 0.002, 12);
    let mut ctl = PlacingController::new(PlacingConfig::default(), ft_source(&sim)).unwrap();
    let c = ctl.step(&sim.inputs());
    assert_fault(&c, |r| matches!(r, StopReason::TiltLimit { .. }), "tilt");
    // A command that would turn the EE beyond max_rotation_from_hold_rad from the hold pose.
    let mut sim = Sim::new(0.0, TILT, 0.002, 12);
    let config = PlacingConfig {
        max_rotation_from_hold_rad: 0.02,
        ..PlacingConfig::default()
    };
    let mut ctl = PlacingController::new(config, ft_source(&sim)).unwrap();
    let mut last = None;
    for _ in 0..4000 {
        let c = ctl.step(&sim.inputs());
        sim.apply(&c);
        if c.state == PlacingState::Fault {
            last = Some(c);
            break;
        }
    }
    let c = last.expect("rotation limit never hit");
    assert_fault(
        &c,
        |r| matches!(r, StopReason::RotationLimit { .. }),
        "rotation",
    );
    let turned = (ctl.hold_orientation().unwrap().inverse() * sim.ee).angle();
    assert!(turned <= 0.02 + 1e-9, "turned {turned} rad");
}

#[test]
fn missing_tactile_reference_and_no_contact_are_faults() {
    // No tactile frame during the hold: ReferenceMissing after the hold timeout.
    let mut sim = Sim::new(0.0, TILT, 0.002, 13);
    let mut ctl = PlacingController::new(PlacingConfig::default(), tactile_source(&sim)).unwrap();
    let mut last = None;
    for _ in 0..1000 {
        let mut i = sim.inputs();
        i.tactile = None;
        let c = ctl.step(&i);
        if c.state != PlacingState::Hold {
            last = Some(c);
            break;
        }
        assert!(c.twist_ee.is_zero());
    }
    let c = last.unwrap();
    assert_fault(
        &c,
        |r| matches!(r, StopReason::ReferenceMissing { .. }),
        "ref",
    );
    assert!((c.time_s - PlacingConfig::default().hold_timeout_s).abs() < 1.5 * DT);
    // The desk is far below: DescendTimeout.
    let sim = Sim::new(0.0, TILT, 0.5, 13);
    let config = PlacingConfig {
        descend_timeout_s: 1.0,
        ..PlacingConfig::default()
    };
    let r = run(sim, ft_source, config, 5.0);
    let c = r.commands.last().unwrap();
    assert_fault(
        c,
        |r| matches!(r, StopReason::DescendTimeout { .. }),
        "descend",
    );
}

/// Random rotation with tilt up to `max_tilt` rad and any yaw.
fn random_pose(rng: &mut SplitMix64, max_tilt: f64) -> Rot<Base, Ee> {
    let yaw = (rng.uniform() * 2.0 - 1.0) * std::f64::consts::PI;
    let axis = Vector3::new(rng.normal(), rng.normal(), 0.0);
    Rot::<Base, Base>::from_axis_angle(axis, rng.uniform() * max_tilt)
        * Rot::from_euler_angles(0.0, 0.0, yaw)
}

#[test]
fn property_zero_wrench_error_gives_zero_command() {
    let mut rng = SplitMix64(0xC0FFEE);
    for case in 0..300 {
        let ee = random_pose(&mut rng, 0.5);
        let mount = FtMount::from_ee_origin_in_sensor(
            Rot::from_quaternion(random_pose(&mut rng, std::f64::consts::PI).q),
            V3::new(
                rng.normal() * 0.01,
                rng.normal() * 0.01,
                -0.05 - 0.1 * rng.uniform(),
            ),
        );
        let offset = Wrench::<FtSensor>::new(
            V3::new(rng.normal(), rng.normal(), -10.0 * rng.uniform()),
            V3::new(
                rng.normal() * 0.05,
                rng.normal() * 0.05,
                rng.normal() * 0.05,
            ),
        );
        let mut config = PlacingConfig::default();
        let adm = &mut config.admittance;
        adm.target_force_n = 2.0 + 6.0 * rng.uniform();
        adm.gains.force_m_s_per_n =
            Vector3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 0.01;
        adm.gains.torque_rad_s_per_nm =
            Vector3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 3.0;
        // w_current = w_target: (0, 0, F_tz) in the base frame, zero torque at P.
        let target_ee = Wrench::<Ee>::new(
            ee.inverse() * V3::<Base>::new(0.0, 0.0, adm.target_force_n),
            V3::zeros(),
        );
        let at_target = mount.wrench_at_sensor(&target_ee) + offset;
        let source = |mount: FtMount| {
            let mut s = FtWrenchSource::new(FtConfig {
                mount,
                ..Default::default()
            });
            s.torque_tolerance_nm = -1.0;
            s
        };
        let use_tactile = case % 2 == 1;
        let (curl_ref, diff_ref) = (rng.normal() as f32 * 0.01, rng.normal() as f32);
        let sample = TactileSample::from_features(curl_ref, diff_ref, 0.0);
        let inputs_hold = StepInputs {
            ee_in_base: ee,
            ft_raw: offset,
            tactile: Some(sample),
            ..StepInputs::default()
        };
        let inputs_place = StepInputs {
            ee_in_base: ee,
            ft_raw: at_target,
            tactile: Some(sample),
            ..StepInputs::default()
        };
        let commands: Vec<Command> = if use_tactile {
            let mut tc = TactileConfig::default();
            tc.ft.mount = mount;
            tc.curl_tolerance = -1.0;
            // The same sample every step is what a frozen camera sends: this test is about
            // the admittance law, so the frozen-camera check is pushed past its 0.75 s.
            tc.frozen_after_s = 100.0;
            let mut ctl = PlacingController::new(config, TactileWrenchSource::new(tc)).unwrap();
            drive(&mut ctl, &inputs_hold, &inputs_place)
        } else {
            let mut ctl = PlacingController::new(config, source(mount)).unwrap();
            drive(&mut ctl, &inputs_hold, &inputs_place)
        };
        assert!(!commands.is_empty(), "case {case}: never reached Place");
        for c in &commands {
            assert!(
                c.twist_ee.is_zero() && c.twist_base.is_zero() && c.stop.is_none(),
                "case {case}: {:?} {:?}",
                c.twist_ee,
                c.estimate
            );
        }
    }
}

/// Hold with `hold`, then `place` inputs (stamped now, every step); returns the Place-state
/// commands (50 steps).
fn drive<S: WrenchSource>(
    ctl: &mut PlacingController<S>,
    hold: &StepInputs,
    place: &StepInputs,
) -> Vec<Command> {
    let mut out = Vec::new();
    for k in 1..2000 {
        let mut inputs = if ctl.state() == PlacingState::Hold {
            *hold
        } else {
            *place
        };
        let now = k as f64 * DT;
        inputs.time_s = now;
        inputs.ft_stamp_s = now;
        if let Some(t) = inputs.tactile.as_mut() {
            t.captured_s = now;
        }
        let c = ctl.step(&inputs);
        if c.state == PlacingState::Place {
            out.push(c);
            if out.len() == 50 {
                break;
            }
        } else if c.state != PlacingState::Hold && c.state != PlacingState::Descend {
            break;
        }
    }
    out
}

#[test]
fn property_nonzero_error_outside_the_dead_band_yields_to_it() {
    let mut rng = SplitMix64(42);
    let adm = PlacingConfig::default().admittance;
    for case in 0..500 {
        let ee = random_pose(&mut rng, 0.5);
        let e = tacflow_control::WrenchError {
            force_base: V3::new(rng.normal(), rng.normal(), rng.normal()) * 3.0,
            torque_ee: V3::new(rng.normal(), rng.normal(), 0.0) * 0.05,
        };
        let t = adm.twist_for_error(&e, &ee);
        assert!(t.is_finite());
        assert!(t.linear.norm() <= adm.max_linear_m_s + 1e-12);
        assert!(t.angular.norm() <= adm.max_angular_rad_s + 1e-12);
        // Yielding: the base-frame velocity points along the force error, the angular velocity
        // along the torque error (positive dot products), or is zero inside the dead band.
        let v_base = ee * t.linear;
        assert!(v_base.dot(&e.force_base) >= 0.0, "case {case}");
        assert!(t.angular.dot(&e.torque_ee) >= 0.0, "case {case}");
        if e.force_base.v.amax() > 2.0 * adm.force_dead_band_n {
            assert!(v_base.norm() > 0.0, "case {case}");
        }
    }
    // And exactly zero for a zero error, whatever the gains and pose.
    for _ in 0..200 {
        let mut a = adm;
        a.gains.force_m_s_per_n = Vector3::new(rng.uniform(), rng.uniform(), rng.uniform());
        a.gains.torque_rad_s_per_nm = Vector3::new(rng.uniform(), rng.uniform(), rng.uniform());
        a.force_dead_band_n = rng.uniform() * 0.5;
        a.torque_dead_band_nm = 0.0;
        let t = a.twist_for_error(&Default::default(), &random_pose(&mut rng, 1.0));
        assert!(t.is_zero());
    }
}

/// The example of docs/controller.md, compiled and run; keep the two in sync.
#[test]
fn controller_page_example() {
    use tacflow_control::{
        FtSensor, PlacingConfig, PlacingController, PlacingState, Rot, StepInputs, TactileSample,
        TactileWrenchSource, Wrench, V3,
    };

    // Validated here: a NaN gain or limit is an error, never a NaN command.
    let config = PlacingConfig::default();
    let mut controller = PlacingController::new(config, TactileWrenchSource::default())
        .expect("the default configuration is valid");

    // One control step: the monotonic clock, the robot's EE orientation, the raw F/T reading
    // and, when the trackers produced one since the last step, the newest pair of tactile
    // frames, each stamped (s) on that clock.
    let clock = std::time::Instant::now();
    let now_s = clock.elapsed().as_secs_f64();
    let first = tacflow::TactileFrame::default(); // from MarkerTracker::process (sensor 1)
    let second = tacflow::TactileFrame::default(); // sensor 2, facing sensor 1
    let inputs = StepInputs {
        time_s: now_s,
        ee_in_base: Rot::identity(),
        ft_raw: Wrench::<FtSensor>::new(V3::new(0.0, 0.0, -7.5), V3::zeros()),
        ft_stamp_s: now_s,
        tactile: Some(TactileSample::from_frames(&first, &second, now_s)),
    };
    let command = controller.step(&inputs);
    // Send command.twist_ee (or command.twist_base) to the robot's velocity interface, open
    // the gripper when command.open_gripper, log command.transitions and command.stop.
    assert_eq!(command.state, PlacingState::Hold);
    assert!(command.twist_ee.is_zero());
}
