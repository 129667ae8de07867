//! Bad input to depth: frames of another size or sensor, calibration files of another version
//! or damaged, a reference that shows a contact. Each gives its own clear error.

use std::sync::Arc;

use tacflow::{
    BackendChoice, DepthCalibration, DepthCalibrationConfig, DepthError, DepthEstimator, Indenter,
    ShadedGel, DEPTH_FORMAT_VERSION,
};
use tacflow_test_support::{fresh_dir, gsmini, load};

fn ball(c: [f64; 2]) -> Indenter {
    Indenter::Sphere {
        center_px: c,
        radius_mm: 2.0,
        depth_mm: 0.5,
    }
}

fn calibration(g: &ShadedGel) -> DepthCalibration {
    let reference = g.render(&Indenter::None, 0);
    let presses = vec![
        g.render(&ball([100.0, 90.0]), 1),
        g.render(&ball([220.0, 150.0]), 2),
    ];
    DepthCalibration::from_presses(
        &reference,
        &presses,
        &DepthCalibrationConfig::new(4.0, g.mm_per_px),
    )
    .expect("calibrates")
    .0
}

#[test]
fn a_frame_of_another_size_is_refused() {
    let g = ShadedGel::default();
    let mut est = DepthEstimator::new(Arc::new(calibration(&g)), BackendChoice::Cpu).unwrap();
    let small = ShadedGel {
        width: 160,
        height: 120,
        ..ShadedGel::default()
    }
    .render(&Indenter::None, 3);
    let e = est.process(&small).unwrap_err();
    assert!(
        matches!(
            e,
            DepthError::FrameSize {
                got_width: 160,
                want_width: 320,
                ..
            }
        ),
        "{e}"
    );
    assert!(
        e.to_string().contains("160x120") && e.to_string().contains("320x240"),
        "{e}"
    );
}

#[test]
fn a_frame_of_another_sensor_is_refused() {
    // A real GelSight Mini frame (320 x 240, the same size) against the rendered gel's
    // calibration: other lights, other gel.
    let g = ShadedGel::default();
    let mut est = DepthEstimator::new(Arc::new(calibration(&g)), BackendChoice::Cpu).unwrap();
    let foreign = load(&gsmini(0));
    assert_eq!(foreign.dimensions(), (320, 240));
    let e = est.process(&foreign).unwrap_err();
    assert!(matches!(e, DepthError::ForeignFrame { .. }), "{e}");
    assert!(e.to_string().contains("another sensor"), "{e}");
}

#[test]
fn a_calibration_file_round_trips_and_other_versions_and_damage_are_refused() {
    let cal = calibration(&ShadedGel::default());
    let dir = fresh_dir("depth", "calfile");
    let path = dir.path().join("gel.tfdepth");
    cal.save(&path).expect("save");
    let back = DepthCalibration::load(&path).expect("load");
    assert_eq!(back, cal);

    let mut bytes = cal.to_bytes();
    bytes[8..12].copy_from_slice(&(DEPTH_FORMAT_VERSION + 1).to_le_bytes());
    let e = DepthCalibration::from_bytes(&bytes).unwrap_err();
    assert!(
        matches!(e, DepthError::Version { found, supported } if found == DEPTH_FORMAT_VERSION + 1 && supported == DEPTH_FORMAT_VERSION),
        "{e}"
    );

    let bytes = cal.to_bytes();
    let e = DepthCalibration::from_bytes(&bytes[..bytes.len() - 5]).unwrap_err();
    assert!(matches!(e, DepthError::Corrupt(_)), "{e}");

    let e = DepthCalibration::from_bytes(b"P6\n320 240\n255\n").unwrap_err();
    assert!(matches!(e, DepthError::NotCalibration { .. }), "{e}");

    std::fs::write(&path, &bytes[..100]).unwrap();
    let e = DepthCalibration::load(&path).unwrap_err();
    assert!(matches!(e, DepthError::File { .. }), "{e}");
    assert!(e.to_string().contains("gel.tfdepth"), "{e}");
}

#[test]
fn a_reference_that_shows_a_contact_is_refused() {
    let g = ShadedGel::default();
    let touched = ball([160.0, 120.0]);
    let reference = g.render(&touched, 0);
    let presses: Vec<_> = [[70.0, 70.0], [250.0, 70.0], [70.0, 170.0], [250.0, 170.0]]
        .iter()
        .enumerate()
        .map(|(k, &c)| g.render(&ball(c), 1 + k as u64))
        .collect();
    let e = DepthCalibration::from_presses(
        &reference,
        &presses,
        &DepthCalibrationConfig::new(4.0, g.mm_per_px),
    )
    .unwrap_err();
    match e {
        DepthError::ReferenceContact { x, y, presses: 4 } => {
            assert!(
                (x - 160.0).abs() < 5.0 && (y - 120.0).abs() < 5.0,
                "at ({x}, {y})"
            );
        }
        other => panic!("expected ReferenceContact, got {other}"),
    }
}

#[test]
fn a_press_of_another_size_and_bad_settings_are_refused() {
    let g = ShadedGel::default();
    let reference = g.render(&Indenter::None, 0);
    let small = ShadedGel {
        width: 200,
        ..ShadedGel::default()
    }
    .render(&ball([100.0, 100.0]), 1);
    let e = DepthCalibration::from_presses(
        &reference,
        &[small],
        &DepthCalibrationConfig::new(4.0, g.mm_per_px),
    )
    .unwrap_err();
    assert!(
        matches!(
            e,
            DepthError::PressSize {
                index: 0,
                got_width: 200,
                ..
            }
        ),
        "{e}"
    );
    for (d, s) in [(0.0, 0.05), (4.0, f64::NAN), (-1.0, 0.05)] {
        let e = DepthCalibration::from_presses(
            &reference,
            std::slice::from_ref(&reference),
            &DepthCalibrationConfig::new(d, s),
        )
        .unwrap_err();
        assert!(matches!(e, DepthError::Config(_)), "{e}");
    }
    let e =
        DepthCalibration::from_presses(&reference, &[], &DepthCalibrationConfig::new(4.0, 0.05))
            .unwrap_err();
    assert!(matches!(e, DepthError::Config(_)), "{e}");
}
