//! The simulated camera against the controller's input checks: a still simulated scene has
//! sensor noise (of the real GelSight Mini's order, measured on its still frames) and is never
//! taken for a frozen camera, a really frozen camera (the same frame again) still is, and a gel
//! twisted up to its torsional slip limit tracks clear (the `tactile-no-curl` ablation winds
//! the gel that far).

use rapier3d_f64::math::{Rotation, Vector};
use tacflow::{MarkerTracker, SplitMix64, TrackerConfig};
use tacflow_control::{
    Rot, SampleRefusal, StepInputs, TactileSample, TactileWrenchSource, WrenchSource,
};
use tacflow_sim::tactile::{Patch, ReferenceFrame, TactileSensor};
use tacflow_sim::world::Gel;

/// Still frames of the real GelSight Mini recording (no contact before frame 58, see the
/// samples' README): frame 0 is the reference, 1..=STILL_FRAMES are tracked.
const STILL_FRAMES: usize = 24;
/// Frames of the simulated still scene: 1.2 s at 10 Hz, past the 0.5 s frozen-camera limit.
const SIM_FRAMES: usize = 12;
/// Tactile frame period, s (10 Hz, the paper's GelSight Minis).
const FRAME_S: f64 = 0.1;

fn relaxed() -> Gel {
    Gel {
        pad_in_ee: Vector::ZERO,
        anchor_body: Vector::ZERO,
        rest_rel: Rotation::IDENTITY,
        offset_m: Vector::ZERO,
        rotation_rad: Vector::ZERO,
        force_on_object: Vector::ZERO,
        torque_on_object: Vector::ZERO,
        point_world: Vector::ZERO,
        slipping: false,
        friction_use: 0.0,
    }
}

/// The large block's patch at a 1.0 cm grasp: the whole pad.
const WHOLE: Patch = Patch {
    half_x: 0.0093,
    z: [-0.00715, 0.00715],
};

/// Frame-to-frame standard deviation of a series, divided by sqrt 2 (one frame's noise).
fn frame_to_frame_sigma(v: &[f64]) -> f64 {
    let d: Vec<f64> = v.windows(2).map(|w| w[1] - w[0]).collect();
    let m = d.iter().sum::<f64>() / d.len() as f64;
    (d.iter().map(|x| (x - m).powi(2)).sum::<f64>() / d.len() as f64).sqrt() / 2f64.sqrt()
}

fn inputs(t: f64, sample: TactileSample) -> StepInputs {
    StepInputs {
        time_s: t,
        ee_in_base: Rot::identity(),
        ft_stamp_s: t,
        tactile: Some(sample),
        ..StepInputs::default()
    }
}

#[test]
fn a_still_simulated_scene_is_noisy_like_a_real_camera_and_a_frozen_one_is_refused() {
    let dir = tacflow_test_support::samples_dir();
    let reference = ReferenceFrame::from_samples(&dir).expect("the real reference frame");

    // The real camera's still frames: its feature noise frame to frame.
    let still = |i: usize| {
        tacflow_io::load_rgb(&dir.join(format!("gsmini-press-slide/frame_{i:04}.png")))
            .expect("a still frame of the samples")
    };
    let mut real = MarkerTracker::from_image(&still(0), &TrackerConfig::default()).unwrap();
    let (mut real_curl, mut real_dz) = (Vec::new(), Vec::new());
    for i in 1..=STILL_FRAMES {
        let f = real.process(&still(i)).unwrap();
        real_curl.push(f.curl.expect("curl") as f64);
        real_dz.push(f.mean_displacement_px.expect("displacement")[1] as f64);
    }

    // The simulated camera on a still scene, both sensors, fed to the controller's source.
    let g = relaxed();
    let mut rng = SplitMix64(27);
    let mut s1 = TactileSensor::new(&reference.image, &g, &WHOLE, 0, &mut rng).unwrap();
    let mut s2 = TactileSensor::new(&reference.image, &g, &WHOLE, 1, &mut rng).unwrap();
    let mut source = TactileWrenchSource::default();
    let (mut sim_curl, mut sim_dz) = (Vec::new(), Vec::new());
    let mut last = None;
    for k in 1..=SIM_FRAMES {
        let t = k as f64 * FRAME_S;
        let f1 = s1
            .sample(&reference.image, &g, &WHOLE, &mut rng)
            .unwrap()
            .clone();
        let f2 = s2.sample(&reference.image, &g, &WHOLE, &mut rng).unwrap();
        assert!(
            f1.flags.is_clear() && f2.flags.is_clear(),
            "frame {k} flagged"
        );
        sim_curl.push(f1.curl.expect("curl") as f64);
        sim_dz.push(f1.mean_displacement_px.expect("displacement")[1] as f64);
        let sample = TactileSample::from_frames(&f1, f2, t);
        let est = source.update(&inputs(t, sample), t, FRAME_S);
        assert_eq!(source.take_refusal(), None, "still frame {k} refused");
        assert!(
            est.unavailable.is_none(),
            "frame {k}: {:?}",
            est.unavailable
        );
        last = Some(sample);
    }
    let (rc, rz) = (
        frame_to_frame_sigma(&real_curl),
        frame_to_frame_sigma(&real_dz),
    );
    let (sc, sz) = (
        frame_to_frame_sigma(&sim_curl),
        frame_to_frame_sigma(&sim_dz),
    );
    eprintln!(
        "frame-to-frame noise of one sensor on a still scene: curl real {rc:.2e} sim {sc:.2e}, \
         mean dz real {rz:.2e} px sim {sz:.2e} px"
    );
    // Noise, and of the real camera's order (the pixel noise model is white, the real frames'
    // is blocky compression noise: the same order, not the same value).
    for (what, sim, real) in [("curl", sc, rc), ("dz", sz, rz)] {
        assert!(
            sim > real / 10.0 && sim < real * 10.0,
            "{what}: simulated noise {sim:e}, real {real:e}"
        );
    }

    // A stalled camera: the last frame again, with advancing stamps. Refused as frozen once
    // its features have not changed for 0.5 s.
    let stalled = last.unwrap();
    let mut frozen_at = None;
    for k in 1..=10 {
        let t = (SIM_FRAMES + k) as f64 * FRAME_S;
        let sample = TactileSample {
            captured_s: t,
            ..stalled
        };
        source.update(&inputs(t, sample), t, FRAME_S);
        if matches!(source.take_refusal(), Some(SampleRefusal::Frozen { .. })) {
            frozen_at.get_or_insert(k);
        }
    }
    // About 0.5 s after its last new frame (5 or 6 periods, as the stamps' rounding falls).
    let k = frozen_at.expect("a stalled camera is refused as frozen");
    assert!((5..=6).contains(&k), "frozen after {k} frames");
}

/// The `tactile-no-curl` ablation on the large block winds each gel up to 0.113 rad of twist
/// (its torsional slip limit, mu N r_mean over G J / t, is 0.117 rad) on top of the press's
/// spread: the pattern turns by 6.5 degrees, every neighbour pair 0.11 lattice spacings apart
/// and more, all of it a smooth field. The tracker must follow it clear, or the controller goes
/// blind exactly when the torque is largest. Ramped here to 0.14 rad (8 degrees), past the
/// 0.125 spacings at which the pairs' motion alone read as a foreign pattern.
#[test]
fn a_gel_twisted_past_its_slip_limit_tracks_clear() {
    let dir = tacflow_test_support::samples_dir();
    let reference = ReferenceFrame::from_samples(&dir).expect("the real reference frame");
    let mut rng = SplitMix64(5);
    let mut s = TactileSensor::new(&reference.image, &relaxed(), &WHOLE, 0, &mut rng).unwrap();
    let steps = 14;
    let full = 0.14;
    for k in 1..=steps {
        let theta = full * k as f64 / steps as f64;
        let g = Gel {
            rotation_rad: Vector::new(0.0, theta, 0.0),
            ..relaxed()
        };
        let f = s.sample(&reference.image, &g, &WHOLE, &mut rng).unwrap();
        assert!(
            f.flags.is_clear(),
            "twist {theta:.3} rad: flags {:?}",
            f.flags.names()
        );
        let c = f.curl.expect("curl") as f64;
        assert!(
            (c + 2.0 * theta).abs() < 0.15 * 2.0 * theta,
            "twist {theta:.3} rad: curl {c}, expected {}",
            -2.0 * theta
        );
    }
}
