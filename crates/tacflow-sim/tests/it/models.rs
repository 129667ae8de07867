//! The sensor models on their own: the tactile renderer through the real tracker (a known twist
//! gives the warp's Curl, a known shear its Diff, the second sensor mirrored) and the F/T model
//! (quantisation, the cable torque's sign).

use rapier3d_f64::math::{Rotation, Vector};
use tacflow::SplitMix64;
use tacflow_control::{Base, Ee, FtConfig, Rot, Wrench, V3};
use tacflow_sim::ft::{EePose, FtNoise, FtSensorModel, RATED_FORCE_N, RATED_TORQUE_NM, RESOLUTION};
use tacflow_sim::tactile::{Patch, ReferenceFrame, TactileSensor, PX_PER_M};
use tacflow_sim::world::Gel;

fn reference() -> ReferenceFrame {
    let dir = tacflow_test_support::samples_dir();
    ReferenceFrame::from_samples(&dir).unwrap_or_else(|e| {
        panic!("the simulator's tests need the real samples (set TACFLOW_SAMPLES): {e}")
    })
}

fn gel(offset_m: Vector, rotation_rad: Vector) -> Gel {
    Gel {
        pad_in_ee: Vector::ZERO,
        anchor_body: Vector::ZERO,
        rest_rel: Rotation::IDENTITY,
        offset_m,
        rotation_rad,
        force_on_object: Vector::ZERO,
        torque_on_object: Vector::ZERO,
        point_world: Vector::ZERO,
        slipping: false,
        friction_use: 0.0,
    }
}

/// A patch covering the whole view, so the field is the rigid motion everywhere.
const WHOLE: Patch = Patch {
    half_x: 0.02,
    z: [-0.02, 0.02],
};

/// Tracks one sensor's render of `g` against its render of the relaxed gel.
fn track(reference: &ReferenceFrame, g: &Gel, sensor: usize) -> tacflow::TactileFrame {
    let mut rng = SplitMix64(11 + sensor as u64);
    let relaxed = gel(Vector::ZERO, Vector::ZERO);
    let mut s = TactileSensor::new(&reference.image, &relaxed, &WHOLE, sensor, &mut rng)
        .expect("tracker calibrates on the reference");
    s.sample(&reference.image, g, &WHOLE, &mut rng)
        .expect("frame tracks")
        .clone()
}

/// A twist `theta` of the object about the pad normal (pad y) moves pad point `(x, z)` by
/// `(theta z, -theta x)`: a clockwise rotation as sensor 1 displays it, Curl `-2 theta`. Sensor
/// 2 looks the other way: the same twist reads `+2 theta` in its own frame, and the pair
/// features' mirror brings it back to `-2 theta`.
#[test]
fn a_known_twist_gives_the_curl_of_the_warp_on_both_sensors() {
    let reference = reference();
    let theta = 0.01;
    let g = gel(Vector::ZERO, Vector::new(0.0, theta, 0.0));
    let first = track(&reference, &g, 0);
    let second = track(&reference, &g, 1);
    let c1 = first.curl.expect("curl on sensor 1") as f64;
    let c2 = second.curl.expect("curl on sensor 2") as f64;
    eprintln!(
        "twist {theta} rad: curl {c1:.5} / {c2:.5}, expected {:.5}",
        -2.0 * theta
    );
    assert!(
        (c1 + 2.0 * theta).abs() < 0.2 * 2.0 * theta,
        "sensor 1 curl {c1}"
    );
    assert!(
        (c2 - 2.0 * theta).abs() < 0.2 * 2.0 * theta,
        "sensor 2 curl {c2}"
    );
    let pair = tacflow::pair_features(&first, &second, true);
    let c = pair.curl.expect("pair curl") as f64;
    assert!((c + 2.0 * theta).abs() < 0.2 * 2.0 * theta, "pair curl {c}");
}

/// Opposite shears along z on the two pads (a roll of the object between them): each sensor's
/// mean z-displacement is its pad's shear in px, Diff their difference; both sensors share z,
/// so the mirror does not touch it.
#[test]
fn a_known_shear_gives_the_diff_and_the_mirror_leaves_it() {
    let reference = reference();
    let shear = 0.05e-3; // m
    let first = track(
        &reference,
        &gel(Vector::new(0.0, 0.0, shear), Vector::ZERO),
        0,
    );
    let second = track(
        &reference,
        &gel(Vector::new(0.0, 0.0, -shear), Vector::ZERO),
        1,
    );
    let expected_px = shear * PX_PER_M;
    let z1 = first.mean_displacement_px.expect("sensor 1 displacement")[1] as f64;
    let z2 = second.mean_displacement_px.expect("sensor 2 displacement")[1] as f64;
    eprintln!("shear {shear} m: z {z1:.3} / {z2:.3} px, expected +-{expected_px:.3}");
    assert!(
        (z1 - expected_px).abs() < 0.15 * expected_px,
        "sensor 1 z {z1}"
    );
    assert!(
        (z2 + expected_px).abs() < 0.15 * expected_px,
        "sensor 2 z {z2}"
    );
    for mirror in [true, false] {
        let d = tacflow::pair_features(&first, &second, mirror)
            .diff_px
            .expect("diff") as f64;
        assert!(
            (d - 2.0 * expected_px).abs() < 0.15 * 2.0 * expected_px,
            "diff {d} (mirror {mirror})"
        );
    }
    // A shear along pad x moves sensor 1's markers right and sensor 2's left (its mirror).
    let along_x = gel(Vector::new(shear, 0.0, 0.0), Vector::ZERO);
    let x1 = track(&reference, &along_x, 0).mean_displacement_px.unwrap()[0] as f64;
    let x2 = track(&reference, &along_x, 1).mean_displacement_px.unwrap()[0] as f64;
    assert!(
        x1 > 0.8 * expected_px && x2 < -0.8 * expected_px,
        "{x1} {x2}"
    );
}

/// The EE at the base origin, axes aligned: the offset pose of the tests.
fn hold() -> EePose {
    EePose {
        rotation: Rot::identity(),
        position_m: V3::zeros(),
    }
}

fn ft(noise: FtNoise) -> FtSensorModel {
    FtSensorModel::new(FtConfig::default().mount, noise, hold(), 3)
}

/// Every reading is a whole number of resolution steps (rated range / 2000) and saturates at
/// the rated range.
#[test]
fn ft_readings_are_quantised_to_the_resolution_and_clipped_at_the_rated_range() {
    let mut s = ft(FtNoise::STATED);
    let step_f = RATED_FORCE_N * RESOLUTION;
    let step_t = RATED_TORQUE_NM * RESOLUTION;
    let w = Wrench::<Ee>::new(
        V3::new(0.1234, -3.21, 4.567),
        V3::new(0.0123, -0.0456, 0.0007),
    );
    for _ in 0..50 {
        let r = s.read(&w, &hold());
        for v in [r.force.x(), r.force.y(), r.force.z()] {
            assert!(
                ((v / step_f) - (v / step_f).round()).abs() < 1e-9,
                "force {v}"
            );
        }
        for v in [r.torque.x(), r.torque.y(), r.torque.z()] {
            assert!(
                ((v / step_t) - (v / step_t).round()).abs() < 1e-9,
                "torque {v}"
            );
        }
    }
    // An ideal sensor reads the true wrench to within half a step.
    let mut ideal = ft(FtNoise::NONE);
    let r = ideal.read(&w, &hold());
    let at_sensor = FtConfig::default().mount.wrench_at_sensor(&w);
    assert!((r.force.z() - at_sensor.force.z()).abs() <= step_f / 2.0 + 1e-12);
    assert!((r.torque.y() - at_sensor.torque.y()).abs() <= step_t / 2.0 + 1e-12);
    // A change below half a step does not show at all.
    let nudged = Wrench::<Ee>::new(w.force, w.torque + V3::new(0.0, 0.0, 0.4 * step_t));
    let before = ideal.read(&Wrench::new(w.force, V3::zeros()), &hold());
    let after = ideal.read(&Wrench::new(w.force, nudged.torque - w.torque), &hold());
    assert_eq!(before.torque.z(), after.torque.z());
    // Saturation.
    let huge = Wrench::<Ee>::new(V3::new(0.0, 0.0, 900.0), V3::zeros());
    assert_eq!(ideal.read(&huge, &hold()).force.z().abs(), RATED_FORCE_N);
}

/// The stated noise is the one derived from the paper's resolution: one step (0.25 N,
/// 0.002 N m) standard deviation per component, so the force noise moved to the fingertips
/// (0.1 m below the sensor) is about 0.025 N m, twelve times the torque noise.
#[test]
fn ft_noise_is_one_resolution_step() {
    assert_eq!(FtNoise::STATED.force_sigma_n, RATED_FORCE_N * RESOLUTION);
    assert_eq!(
        FtNoise::STATED.torque_sigma_nm,
        RATED_TORQUE_NM * RESOLUTION
    );
    let mut s = ft(FtNoise::STATED.cable_scaled(0.0));
    let mount = FtConfig::default().mount;
    let n = 4000;
    let (mut f2, mut t2, mut tee2) = (0.0, 0.0, 0.0);
    for _ in 0..n {
        let r = s.read(&Wrench::zeros(), &hold());
        f2 += r.force.x().powi(2);
        t2 += r.torque.z().powi(2);
        tee2 += mount.wrench_at_ee(&r).torque.y().powi(2);
    }
    let (f, t, tee) = (
        (f2 / n as f64).sqrt(),
        (t2 / n as f64).sqrt(),
        (tee2 / n as f64).sqrt(),
    );
    eprintln!("noise: force {f:.4} N, torque {t:.5} N m, torque at the EE {tee:.4} N m");
    // Quantising adds step^2 / 12 to the variance.
    let q = |sigma: f64, step: f64| (sigma * sigma + step * step / 12.0).sqrt();
    let step_f = RATED_FORCE_N * RESOLUTION;
    let step_t = RATED_TORQUE_NM * RESOLUTION;
    assert!((f / q(step_f, step_f) - 1.0).abs() < 0.08, "{f}");
    assert!((t / q(step_t, step_t) - 1.0).abs() < 0.08, "{t}");
    assert!(tee > 10.0 * t, "{tee} vs {t}");
}

/// The cable resists every move from the offset pose: turning the wrist by +theta about EE x
/// or y reads a torque of sign -theta about that axis at the fingertips, growing with theta
/// (about 0.2 N m/rad for the stated cable); none in the offset pose.
#[test]
fn cable_torque_opposes_the_wrist_turn_from_the_offset_pose() {
    let noise = FtNoise::STATED.noise_scaled(0.0);
    let mount = FtConfig::default().mount;
    let mut s = ft(noise);
    let zero = Wrench::<Ee>::zeros();
    let at_rest = mount.wrench_at_ee(&s.read(&zero, &hold()));
    assert!(at_rest.torque.norm() < 1e-9, "{at_rest:?}");
    for axis in [nalgebra::Vector3::x(), nalgebra::Vector3::y()] {
        let mut last = 0.0;
        for theta in [0.05, 0.1, 0.2] {
            let turned = EePose {
                rotation: Rot::<Base, Ee>::from_axis_angle(axis, theta),
                position_m: V3::zeros(),
            };
            let exact = s.cable_wrench(&turned).torque.v.dot(&axis);
            let read = mount
                .wrench_at_ee(&s.read(&zero, &turned))
                .torque
                .v
                .dot(&axis);
            eprintln!(
                "turn {theta} rad about {axis:?}: cable torque {exact:.4} N m (read {read:.4})"
            );
            assert!(exact < 0.0, "cable torque sign: {exact}");
            assert!(
                exact < last,
                "not growing with the turn: {exact} after {last}"
            );
            assert!(
                (0.1..0.4).contains(&(-exact / theta)),
                "{} N m/rad",
                -exact / theta
            );
            // The reading is the quantised cable torque (the force's steps are 0.25 N, moved
            // 0.1 m: 0.025 N m).
            assert!((read - exact).abs() < 0.03, "{read} vs {exact}");
            last = exact;
        }
    }
    // Turning the other way flips the sign.
    let back = EePose {
        rotation: Rot::<Base, Ee>::from_axis_angle(nalgebra::Vector3::x(), -0.1),
        position_m: V3::zeros(),
    };
    assert!(s.cable_wrench(&back).torque.x() > 0.0);
}

/// The cable's pull depends on the wrist's height too: lowering the wrist by dz (the descent)
/// pushes the cable's end down, and it pushes back up (F_z > 0, proportional to dz); the cable
/// leaves the gripper behind the grasp axis (EE -x), so that upward push reads as a pitch
/// torque of +x_lever F_z at the fingertips. Without a cable (scale 0) none of it.
#[test]
fn cable_pull_changes_with_the_wrist_height() {
    let s = ft(FtNoise::STATED);
    let lowered = |dz: f64| EePose {
        rotation: Rot::identity(),
        position_m: V3::new(0.0, 0.0, -dz),
    };
    let w1 = s.cable_wrench(&lowered(0.004));
    let w2 = s.cable_wrench(&lowered(0.008));
    let weight = s.cable_wrench(&hold());
    let fz1 = w1.force.z() - weight.force.z();
    let fz2 = w2.force.z() - weight.force.z();
    let ty1 = w1.torque.y() - weight.torque.y();
    let ty2 = w2.torque.y() - weight.torque.y();
    eprintln!("lowered 4 mm: F_z {fz1:.4} N, tau_y {ty1:.5} N m; 8 mm: {fz2:.4} N, {ty2:.5} N m");
    assert!(fz1 > 0.0 && (fz2 / fz1 - 2.0).abs() < 1e-6, "{fz1} {fz2}");
    assert!(ty1 > 0.0 && (ty2 / ty1 - 2.0).abs() < 1e-6, "{ty1} {ty2}");
    let lever = -tacflow_sim::CableModel::STATED.attach_in_ee_m[0];
    assert!((ty1 - lever * fz1).abs() < 1e-9, "{ty1} vs {}", lever * fz1);
    // The cable's weight is carried at the gripper (a constant base-frame force).
    assert!(weight.force.z() < 0.0);
    let none = ft(FtNoise::STATED.cable_scaled(0.0));
    assert_eq!(none.cable_wrench(&lowered(0.004)), Wrench::zeros());
}
