//! Issue 14, item 8: every input checked and time-stamped, stale and out-of-order samples
//! refused, frozen sensors detected, the configuration validated, every command guarded.
//!
//! The rig: EE upright (or as given), the default F/T mount, a constant "gravity" offset plus
//! small seeded noise (a live sensor), and the contact force chosen by the test; everything
//! stamped on one clock that advances 5 ms a step.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use tacflow::SplitMix64;
use tacflow_control::{
    Command, ConfigError, FtConfig, FtSensor, FtWrenchSource, PlacingConfig, PlacingController,
    PlacingState, Rot, SampleRefusal, StepInputs, StopReason, TactileConfig, TactileSample,
    TactileWrenchSource, TransitionCause, Wrench, WrenchSource, V3,
};

const DT: f64 = 1.0 / 200.0;

struct Rig {
    k: u64,
    rng: SplitMix64,
    offset: Wrench<FtSensor>,
    ee: Rot<tacflow_control::Base, tacflow_control::Ee>,
}

impl Rig {
    fn new(seed: u64) -> Self {
        Self {
            k: 0,
            rng: SplitMix64(seed),
            offset: Wrench::new(V3::new(0.3, -0.2, -7.5), V3::new(0.01, -0.02, 0.0)),
            ee: Rot::identity(),
        }
    }
    fn now(&self) -> f64 {
        10.0 + self.k as f64 * DT
    }
    /// The next step's inputs: base F_z of `fz_n` N at the force application point, a tactile
    /// sample (Curl, Diff px) captured now when given.
    fn inputs(&mut self, fz_n: f64, tactile: Option<(f32, f32)>) -> StepInputs {
        self.k += 1;
        let now = self.now();
        let at_ee = Wrench::new(V3::new(0.0, 0.0, fz_n), V3::zeros());
        let noise = Wrench::new(
            V3::new(self.rng.normal(), self.rng.normal(), self.rng.normal()) * 0.02,
            V3::new(self.rng.normal(), self.rng.normal(), self.rng.normal()) * 0.0002,
        );
        StepInputs {
            time_s: now,
            ee_in_base: self.ee,
            ft_raw: FtConfig::default().mount.wrench_at_sensor(&at_ee) + self.offset + noise,
            ft_stamp_s: now,
            tactile: tactile.map(|(c, d)| TactileSample::from_features(c, d, now)),
        }
    }
    /// Tactile every 10th step (20 Hz), small noise around (curl, diff).
    fn tactile(&mut self, curl: f32, diff: f32) -> Option<(f32, f32)> {
        if self.k.is_multiple_of(10) {
            let n = self.rng.normal() as f32;
            Some((curl + 1e-4 * n, diff + 0.01 * n))
        } else {
            None
        }
    }
}

fn tactile_ctl() -> PlacingController<TactileWrenchSource> {
    PlacingController::new(PlacingConfig::default(), TactileWrenchSource::default()).unwrap()
}

fn ft_ctl() -> PlacingController<FtWrenchSource> {
    PlacingController::new(PlacingConfig::default(), FtWrenchSource::default()).unwrap()
}

/// Hold (no contact), descend one step, then contact at 5 N: returns once in Place.
fn into_place<S: WrenchSource>(ctl: &mut PlacingController<S>, rig: &mut Rig) {
    for _ in 0..400 {
        let fz = if ctl.state() == PlacingState::Descend {
            5.0
        } else {
            0.0
        };
        let t = rig.tactile(0.0, 0.0);
        let c = ctl.step(&rig.inputs(fz, t));
        assert!(c.stop.is_none(), "{c:?}");
        if c.state == PlacingState::Place {
            return;
        }
    }
    panic!("never reached Place");
}

fn assert_fault(c: &Command, pred: impl Fn(&StopReason) -> bool, what: &str) {
    assert_eq!(c.state, PlacingState::Fault, "{what}: {c:?}");
    assert!(c.twist_ee.is_zero() && c.twist_base.is_zero(), "{what}");
    let r = c.stop.expect("a reason");
    assert!(pred(&r), "{what}: {r:?}");
    assert!(r.is_fault() && !r.to_string().is_empty());
}

#[test]
fn non_unit_quaternion_is_refused_before_it_scales_the_speed() {
    // |q| = 1.7 scales every rotated vector by 1.7^2 = 2.9: 0.005 m/s descent would leave as
    // 0.0145 m/s, past the 0.01 m/s limit.
    for state_steps in [0usize, 150] {
        let mut rig = Rig::new(1);
        let mut ctl = ft_ctl();
        for _ in 0..state_steps {
            ctl.step(&rig.inputs(0.0, None));
        }
        let mut i = rig.inputs(0.0, None);
        let q = i.ee_in_base.q.into_inner() * 1.7;
        i.ee_in_base.q = UnitQuaternion::new_unchecked(q);
        let c = ctl.step(&i);
        assert_fault(
            &c,
            |r| matches!(r, StopReason::NonUnitRotation { norm } if (norm - 1.7).abs() < 1e-12),
            "non-unit",
        );
    }
    // A quaternion renormalised in f32 (|q| - 1 about 1e-7) is a rotation.
    let mut rig = Rig::new(1);
    let mut ctl = ft_ctl();
    let mut i = rig.inputs(0.0, None);
    let q = Quaternion::new(1.0 + 1e-7, 0.0, 0.0, 0.0);
    i.ee_in_base.q = UnitQuaternion::new_unchecked(q);
    assert_eq!(ctl.step(&i).state, PlacingState::Hold);
}

#[test]
fn a_matrix_that_is_no_rotation_is_refused_like_a_non_unit_quaternion() {
    // Issue 32: forward kinematics handing over a wrong matrix. `Rot::from_matrix` repairs
    // nothing, so the step's unit-norm check refuses it with the quaternion's own fault.
    let rot =
        Rot::<tacflow_control::Base, tacflow_control::Ee>::from_euler_angles(0.05, -0.03, 0.4);
    let r = *rot.q.to_rotation_matrix().matrix();
    let mirror = Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0));
    let mut shear = Matrix3::identity();
    shear[(0, 1)] = 1e-3;
    for (m, want, what) in [
        (r * 2.0, 2f64.sqrt(), "scaled by 2"),
        (r * mirror, 0.0, "reflection"),
        (r * shear, 1.0 + 0.25e-3, "shear"),
        (Matrix3::zeros(), 0.0, "zero"),
    ] {
        for state_steps in [0usize, 150] {
            let mut rig = Rig::new(10);
            rig.ee = rot;
            let mut ctl = ft_ctl();
            for _ in 0..state_steps {
                ctl.step(&rig.inputs(0.0, None));
            }
            let mut i = rig.inputs(0.0, None);
            i.ee_in_base = Rot::from_matrix(&m);
            let c = ctl.step(&i);
            assert_fault(
                &c,
                |r| matches!(r, StopReason::NonUnitRotation { norm } if (norm - want).abs() < 1e-6),
                what,
            );
        }
    }
    // Rounding from forward kinematics (f32 here, 1e-7) is a rotation: the descent goes on.
    let mut rig = Rig::new(10);
    rig.ee = Rot::from_matrix(&r.map(|v| v as f32 as f64));
    let mut ctl = ft_ctl();
    for _ in 0..150 {
        let c = ctl.step(&rig.inputs(0.0, None));
        assert!(c.stop.is_none(), "{c:?}");
    }
    assert_eq!(ctl.state(), PlacingState::Descend);
}

#[test]
fn one_3000_n_reading_in_the_hold_does_not_shift_the_ft_offset() {
    let mut rig = Rig::new(2);
    let mut ctl = ft_ctl();
    let mut spiked = false;
    while ctl.state() == PlacingState::Hold {
        let mut i = rig.inputs(0.0, None);
        if rig.k == 40 {
            i.ft_raw.force.v.z += 3000.0;
            spiked = true;
        }
        ctl.step(&i);
    }
    assert!(spiked);
    let offset = ctl.source().ft.offset().unwrap();
    let err = (offset.force.v - rig.offset.force.v).norm();
    // The mean of ~100 readings would be 30 N off; the robust one is within the noise.
    assert!(err < 0.02, "offset off by {err} N: {offset:?}");
    assert!(ctl.source().ft.offset_outliers() >= 1);
    // So Descend ends at contact (just over 1 N), not pressing 31 N: with no contact the
    // offset-removed F_z stays near 0 and the descend continues.
    let c = ctl.step(&rig.inputs(0.0, None));
    assert_eq!(c.state, PlacingState::Descend);
    assert!(c.estimate.unwrap().force_base.z().abs() < 0.1, "{c:?}");
}

#[test]
fn tactile_samples_10_s_old_never_become_the_hold_reference() {
    // Only stale samples during the hold: no reference, a fault, never a reference from them.
    let mut rig = Rig::new(3);
    let mut ctl = tactile_ctl();
    let mut refused = 0;
    let last = loop {
        let mut i = rig.inputs(0.0, None);
        i.tactile = Some(TactileSample::from_features(0.3, 20.0, i.time_s - 10.0));
        let c = ctl.step(&i);
        if matches!(c.refused, Some(SampleRefusal::Stale { age_s, .. }) if age_s >= 10.0) {
            refused += 1;
        }
        if c.state != PlacingState::Hold {
            break c;
        }
    };
    assert!(refused > 100);
    assert_fault(
        &last,
        |r| matches!(r, StopReason::ReferenceMissing { .. }),
        "stale reference",
    );
    // Stale samples among fresh ones: the reference is the fresh ones' value.
    let mut rig = Rig::new(3);
    let mut ctl = tactile_ctl();
    while ctl.state() == PlacingState::Hold {
        let t = rig.tactile(0.01, 1.0);
        let mut i = rig.inputs(0.0, t);
        if i.tactile.is_none() {
            i.tactile = Some(TactileSample::from_features(0.3, 20.0, i.time_s - 10.0));
        }
        ctl.step(&i);
    }
    let (c, d) = ctl.source().reference();
    assert!((c - 0.01).abs() < 1e-3 && (d - 1.0).abs() < 0.05, "{c} {d}");
}

#[test]
fn an_older_sample_never_replaces_a_newer_one() {
    let mut rig = Rig::new(4);
    let mut ctl = tactile_ctl();
    into_place(&mut ctl, &mut rig);
    // A fresh sample with a pitch feature, captured now.
    let i = rig.inputs(5.0, Some((-0.02, 0.0)));
    let newest = i.tactile.unwrap().captured_s;
    let c = ctl.step(&i);
    let residual = c.estimate.unwrap().residual;
    assert!(c.refused.is_none() && !c.twist_ee.is_zero());
    // Then one captured 30 ms earlier with the opposite feature: refused, not acted on.
    for back in [0.03, 0.0] {
        let mut i = rig.inputs(5.0, None);
        i.tactile = Some(TactileSample::from_features(0.05, -3.0, newest - back));
        let c = ctl.step(&i);
        assert!(
            matches!(c.refused, Some(SampleRefusal::OutOfOrder { newest_s, .. }) if newest_s == newest),
            "{:?}",
            c.refused
        );
        assert_eq!(
            c.estimate.unwrap().residual,
            residual,
            "acted on an older sample"
        );
        assert!(
            c.twist_ee.angular.y() > 0.0,
            "still turning for the newest sample"
        );
    }
}

#[test]
fn implausible_curl_or_diff_is_refused_and_never_drives_the_ee() {
    for (curl, diff, what) in [(10.0, 0.0, "curl"), (0.0, 1e30, "diff_px")] {
        let mut rig = Rig::new(5);
        let mut ctl = tactile_ctl();
        into_place(&mut ctl, &mut rig);
        let mut moved = 0.0f64;
        let mut refusals = 0;
        for _ in 0..600 {
            // Every 10th step a sample, always the impossible one.
            let t = rig.tactile(0.0, 0.0).map(|_| (curl as f32, diff as f32));
            let c = ctl.step(&rig.inputs(5.0, t));
            if let Some(SampleRefusal::Implausible {
                what: w,
                value,
                limit,
            }) = c.refused
            {
                assert_eq!(w, what);
                assert!(value.abs() > limit);
                refusals += 1;
            }
            moved = moved.max(c.twist_ee.angular.norm());
        }
        assert!(refusals >= 50, "{what}: {refusals}");
        // The last good sample (zero feature) gave no rotation; the impossible ones none at all
        // (the failure: 0.2 rad/s for 3 s).
        assert!(moved < 1e-9, "{what}: turned at {moved} rad/s");
    }
}

#[test]
fn invalid_configurations_are_refused_at_construction() {
    let field = |e: ConfigError| match e {
        ConfigError::Invalid { field, .. } => field,
    };
    let mut c = PlacingConfig {
        max_force_n: f64::NAN,
        ..PlacingConfig::default()
    };
    let e = PlacingController::new(c, FtWrenchSource::default()).unwrap_err();
    assert_eq!(field(e), "max_force_n");
    assert!(e.to_string().contains("max_force_n"), "{e}");
    c = PlacingConfig::default();
    c.admittance.gains.torque_rad_s_per_nm.y = f64::NAN;
    let e = PlacingController::new(c, FtWrenchSource::default()).unwrap_err();
    assert_eq!(field(e), "admittance.gains.torque_rad_s_per_nm");
    c = PlacingConfig::default();
    c.descend_speed_m_s = 0.5; // faster than the 0.01 m/s speed limit
    assert_eq!(
        field(PlacingController::new(c, FtWrenchSource::default()).unwrap_err()),
        "descend_speed_m_s"
    );
    c = PlacingConfig::default();
    c.max_tilt_from_vertical_rad = -1.0;
    assert!(PlacingController::new(c, FtWrenchSource::default()).is_err());
    // The source's settings too.
    let mut t = TactileConfig::default();
    t.gains.curl_to_torque_nm = f64::NAN;
    let e =
        PlacingController::new(PlacingConfig::default(), TactileWrenchSource::new(t)).unwrap_err();
    assert_eq!(field(e), "tactile.gains.curl_to_torque_nm");
    let mut t = TactileConfig::default();
    t.ft.mount.ee_from_ft.q = UnitQuaternion::new_unchecked(Quaternion::new(2.0, 0.0, 0.0, 0.0));
    assert!(PlacingController::new(PlacingConfig::default(), TactileWrenchSource::new(t)).is_err());
    let mut s = FtWrenchSource::default();
    s.ft.config.cutoff_hz = f64::NAN;
    assert!(PlacingController::new(PlacingConfig::default(), s).is_err());
    assert!(
        PlacingController::new(PlacingConfig::default(), TactileWrenchSource::default()).is_ok()
    );
}

#[test]
fn a_frozen_ft_sensor_is_detected_and_the_descent_is_bounded() {
    // Bit-identical readings with advancing stamps: FrozenFt after 2 s, still in Descend.
    let mut rig = Rig::new(6);
    let mut ctl = ft_ctl();
    let frozen = rig.inputs(0.0, None).ft_raw;
    let last = loop {
        let mut i = rig.inputs(0.0, None);
        i.ft_raw = frozen;
        let c = ctl.step(&i);
        if c.state == PlacingState::Fault {
            break c;
        }
    };
    assert_fault(
        &last,
        |r| matches!(r, StopReason::FrozenFt { unchanged_s } if *unchanged_s > 2.0),
        "frozen",
    );
    assert!(
        rig.k as f64 * DT < 2.1,
        "detected after {} s",
        rig.k as f64 * DT
    );
    // A driver that stops updating the stamp: StaleFt after 0.05 s.
    let mut rig = Rig::new(6);
    let mut ctl = ft_ctl();
    let stamp = rig.inputs(0.0, None).ft_stamp_s;
    let last = loop {
        let mut i = rig.inputs(0.0, None);
        i.ft_stamp_s = stamp;
        let c = ctl.step(&i);
        if c.state == PlacingState::Fault {
            break c;
        }
    };
    assert_fault(&last, |r| matches!(r, StopReason::StaleFt { .. }), "stale");
    assert!(rig.k <= 12, "{}", rig.k);
    // Out of order and from the future.
    for (back, want) in [(0.01, "order"), (-0.01, "future")] {
        let mut rig = Rig::new(6);
        let mut ctl = ft_ctl();
        ctl.step(&rig.inputs(0.0, None));
        let mut i = rig.inputs(0.0, None);
        i.ft_stamp_s = i.time_s - DT - back;
        if want == "future" {
            i.ft_stamp_s = i.time_s + 0.01;
        }
        let c = ctl.step(&i);
        assert_fault(
            &c,
            |r| match want {
                "order" => matches!(r, StopReason::OutOfOrderFt { .. }),
                _ => matches!(r, StopReason::StampInFuture { .. }),
            },
            want,
        );
    }
    // A live but blind sensor (noise, never a contact): the descent stops at 0.05 m (10 s),
    // long before the 60 s timeout (the 0.30 m).
    let mut rig = Rig::new(6);
    let mut ctl = ft_ctl();
    let mut descended = 0.0;
    let last = loop {
        let c = ctl.step(&rig.inputs(0.0, None));
        descended += -c.twist_base.linear.z() * DT;
        if c.state == PlacingState::Fault {
            break c;
        }
    };
    assert_fault(
        &last,
        |r| matches!(r, StopReason::DescendDistance { .. }),
        "distance",
    );
    assert!(descended <= 0.05 + 1e-9, "descended {descended} m");
}

#[test]
fn a_frozen_camera_is_never_read_as_placed_and_its_timeout_is_a_fault() {
    let mut rig = Rig::new(7);
    let mut ctl = tactile_ctl();
    into_place(&mut ctl, &mut rig);
    // The camera freezes: the same clear frame, inside tolerance, with advancing stamps.
    let mut frozen_refusals = 0;
    let last = loop {
        let t = rig.tactile(0.0, 0.0).map(|_| (0.0005, 0.05));
        let c = ctl.step(&rig.inputs(5.0, t));
        if matches!(c.refused, Some(SampleRefusal::Frozen { .. })) {
            frozen_refusals += 1;
        }
        assert!(
            !c.transitions
                .iter()
                .any(|t| t.cause == TransitionCause::Settled),
            "frozen frames read as placed"
        );
        assert!(!c.open_gripper);
        if c.state != PlacingState::Place {
            break c;
        }
    };
    assert!(frozen_refusals > 100, "{frozen_refusals}");
    assert_fault(
        &last,
        |r| matches!(r, StopReason::PlaceTimeoutWithoutData { tactile_age_s: Some(a) } if *a > 0.25),
        "frozen camera timeout",
    );
}

#[test]
fn a_place_timeout_while_tactile_data_is_stale_is_a_fault_not_a_release() {
    let mut rig = Rig::new(8);
    let mut ctl = tactile_ctl();
    into_place(&mut ctl, &mut rig);
    let last = loop {
        let c = ctl.step(&rig.inputs(5.0, None));
        if c.state != PlacingState::Place {
            break c;
        }
        assert!(!c.open_gripper);
    };
    assert_fault(
        &last,
        |r| matches!(r, StopReason::PlaceTimeoutWithoutData { .. }),
        "stale timeout",
    );
    // With fresh data and never settling, the timeout still releases (the paper's
    // "sufficient time").
    let mut rig = Rig::new(8);
    let t = TactileConfig {
        curl_tolerance: -1.0,
        ..TactileConfig::default()
    };
    let mut ctl =
        PlacingController::new(PlacingConfig::default(), TactileWrenchSource::new(t)).unwrap();
    into_place(&mut ctl, &mut rig);
    let last = loop {
        let t = rig.tactile(0.0, 0.0);
        let c = ctl.step(&rig.inputs(5.0, t));
        if c.state != PlacingState::Place {
            break c;
        }
    };
    assert_eq!(last.state, PlacingState::Release);
    assert_eq!(last.transitions[0].cause, TransitionCause::PlaceTimeout);
}

#[test]
fn a_stale_or_future_tactile_sample_is_refused_in_place() {
    let mut rig = Rig::new(9);
    let mut ctl = tactile_ctl();
    into_place(&mut ctl, &mut rig);
    let mut i = rig.inputs(5.0, None);
    i.tactile = Some(TactileSample::from_features(-0.02, 0.0, i.time_s + 1.0));
    let c = ctl.step(&i);
    assert!(
        matches!(c.refused, Some(SampleRefusal::FromTheFuture { .. })),
        "{c:?}"
    );
    // No sample for 0.3 s, then one newer than the last but 0.28 s old on arrival.
    for _ in 0..60 {
        ctl.step(&rig.inputs(5.0, None));
    }
    let mut i = rig.inputs(5.0, None);
    i.tactile = Some(TactileSample::from_features(-0.02, 0.0, i.time_s - 0.28));
    let c = ctl.step(&i);
    assert!(
        matches!(c.refused, Some(SampleRefusal::Stale { .. })),
        "{c:?}"
    );
    assert!(c.twist_ee.angular.norm() < 1e-12);
    assert!(
        matches!(c.stop, Some(StopReason::StaleTactile { .. })),
        "{c:?}"
    );
}
