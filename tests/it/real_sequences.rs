//! The CPU pipeline on real GelSight frames: detection counts, sequence tracking, hard gels.

use tacflow_test_support as common;

use tacflow::{MarkerState, MarkerTracker, TrackerConfig};

#[test]
fn gsmini_reference_has_the_70_full_markers_and_no_spurious_dot() {
    let reference = common::load(&common::gsmini(0));
    let t = MarkerTracker::from_image(&reference, &TrackerConfig::default()).unwrap();
    let cal = t.calibration();
    let full: Vec<_> = cal
        .reference()
        .iter()
        .zip(cal.edge())
        .filter(|(_, e)| !**e)
        .collect();
    println!(
        "gsmini: {} markers, {} not at the edge, dot {:.1} px, spacing {:.1} px",
        cal.reference().len(),
        full.len(),
        cal.dot_diameter_px(),
        cal.spacing_px()
    );
    // The lattice: 7 full rows of 10 below a top row cut in half by the image edge.
    let mut edge_top = 0;
    for (p, e) in cal.reference().iter().zip(cal.edge()) {
        if *e {
            assert!(
                p[1] < 0.5 * cal.spacing_px(),
                "edge marker away from the top edge at {p:?}"
            );
            edge_top += 1;
        }
    }
    assert_eq!(full.len(), 70, "fully visible markers");
    assert!(
        edge_top <= 10,
        "{edge_top} edge markers: more than the 10 cut dots"
    );
    // No spurious dot: every marker has lattice neighbours at the spacing.
    for (i, p) in cal.reference().iter().enumerate() {
        let nearest = cal
            .reference()
            .iter()
            .enumerate()
            .filter(|&(j, _)| j != i)
            .map(|(_, q)| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt())
            .fold(f32::MAX, f32::min);
        assert!(
            (nearest - cal.spacing_px()).abs() < 0.25 * cal.spacing_px(),
            "marker {i} at {p:?} has its nearest neighbour {nearest} px away"
        );
    }
    assert!(
        (cal.spacing_px() - 31.0).abs() < 2.0,
        "spacing {}",
        cal.spacing_px()
    );
    assert!(
        (cal.dot_diameter_px() - 11.0).abs() < 3.0,
        "dot {}",
        cal.dot_diameter_px()
    );
}

#[test]
fn gsmini_sequence_tracks_without_jumps_and_returns_to_rest() {
    let reference = common::load(&common::gsmini(0));
    let mut t = MarkerTracker::from_image(&reference, &TrackerConfig::default()).unwrap();
    let spacing = t.calibration().spacing_px();
    let mut prev: Option<Vec<[f32; 2]>> = None;
    let mut worst_jump = 0.0f32;
    let mut max_mean = 0.0f32;
    for i in 0..219 {
        let f = t.process(&common::load(&common::gsmini(i))).unwrap();
        assert!(f.flags.is_clear(), "frame {i}: flags {:?}", f.flags);
        let pos: Vec<[f32; 2]> = f.markers.iter().map(|m| m.position_px).collect();
        if let Some(p) = &prev {
            for (k, (a, b)) in p.iter().zip(&pos).enumerate() {
                let jump = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
                worst_jump = worst_jump.max(jump);
                assert!(
                    jump <= 0.5 * spacing,
                    "frame {i}: marker {k} jumped {jump} px"
                );
            }
        }
        let d = f.mean_displacement_px.unwrap();
        max_mean = max_mean.max((d[0] * d[0] + d[1] * d[1]).sqrt());
        if i >= 210 {
            for m in f.markers.iter().filter(|m| m.state == MarkerState::Matched) {
                let e = (m.displacement_px[0].powi(2) + m.displacement_px[1].powi(2)).sqrt();
                assert!(
                    e <= 1.5,
                    "frame {i}: marker at {:?} still {e} px away",
                    m.reference_px
                );
            }
        }
        prev = Some(pos);
    }
    println!("gsmini: worst frame-to-frame jump {worst_jump:.2} px, largest mean displacement {max_mean:.2} px");
    // The press and slide is really seen (the samples' README: mean motion 3-7 px).
    assert!(
        max_mean > 3.0,
        "largest mean displacement only {max_mean} px"
    );
}

#[test]
fn gelslim_reference_dots_and_all_samples() {
    let reference = common::load(&common::gelslim_ref());
    let mut t = MarkerTracker::from_image(
        &reference,
        &TrackerConfig {
            track_sequence: false,
            ..TrackerConfig::default()
        },
    )
    .unwrap();
    let cal = t.calibration().clone();
    println!(
        "gelslim: {} markers ({} at the edge), dot {:.1} px, spacing {:.1} px",
        cal.reference().len(),
        cal.edge().iter().filter(|e| **e).count(),
        cal.dot_diameter_px(),
        cal.spacing_px()
    );
    let n = cal.reference().len();
    assert!((200..=280).contains(&n), "{n} gelslim markers");
    let mut flagged_markers = 0;
    for p in common::gelslim_samples() {
        let f = t.process(&common::load(&p)).unwrap();
        flagged_markers += f.markers_reference - f.matched;
        assert!(f.matched + f.inferred + f.missing == n);
        assert!(
            f.matched * 2 > n,
            "{}: only {} of {n} matched",
            p.display(),
            f.matched
        );
        for m in &f.markers {
            if m.state == MarkerState::Matched {
                let e = (m.displacement_px[0].powi(2) + m.displacement_px[1].powi(2)).sqrt();
                // A ball press moves markers a few px; a larger jump would be a wrong dot.
                assert!(
                    e < 0.4 * cal.spacing_px() + 0.5,
                    "{}: marker moved {e} px",
                    p.display()
                );
            }
        }
    }
    println!("gelslim: {flagged_markers} marker-frames not matched over 39 samples");
}

#[test]
fn a_tracker_of_another_trackers_calibration_gives_the_same_features() {
    let reference = common::load(&common::gsmini(0));
    let config = TrackerConfig::default();
    let mut calibrated = MarkerTracker::from_image(&reference, &config).unwrap();
    let mut copied = calibrated.with_same_calibration(&config).unwrap();
    // Frames through the press and slide: tracked from frame to frame, with contact.
    for i in (0..219).step_by(7) {
        let frame = common::load(&common::gsmini(i));
        let mut a = calibrated.process(&frame).unwrap();
        let mut b = copied.process(&frame).unwrap();
        // Wall times differ between any two runs; everything else is equal.
        a.timings = Default::default();
        b.timings = Default::default();
        assert_eq!(a, b, "frame {i}");
        assert!(a.matched > 50, "frame {i}: {} matched", a.matched);
    }
}
