//! Bad input gets a clear error or a flagged result, never a panic.

use tacflow_test_support as common;

use image::{Rgb, RgbImage};
use tacflow::SplitMix64;
use tacflow::{MarkerTracker, TacflowError, TrackerConfig};

fn tracker() -> (MarkerTracker, RgbImage) {
    let reference = common::load(&common::gsmini(0));
    (
        MarkerTracker::from_image(&reference, &TrackerConfig::default()).unwrap(),
        reference,
    )
}

fn noise(w: u32, h: u32, seed: u64) -> RgbImage {
    let mut rng = SplitMix64(seed);
    RgbImage::from_fn(w, h, |_, _| {
        let v = rng.next_u64();
        Rgb([v as u8, (v >> 8) as u8, (v >> 16) as u8])
    })
}

/// A gel without markers: the reference's smooth illumination, dots removed by a wide blur.
fn marker_free(reference: &RgbImage) -> RgbImage {
    image::imageops::blur(reference, 12.0)
}

fn bad_frames(reference: &RgbImage) -> Vec<(&'static str, RgbImage)> {
    let (w, h) = reference.dimensions();
    vec![
        ("black", RgbImage::from_pixel(w, h, Rgb([0, 0, 0]))),
        ("white", RgbImage::from_pixel(w, h, Rgb([255, 255, 255]))),
        ("uniform noise", noise(w, h, 1)),
        ("marker-free gel", marker_free(reference)),
    ]
}

#[test]
fn black_white_noise_and_marker_free_frames_give_zero_markers_and_a_flag() {
    let (mut t, reference) = tracker();
    for (name, frame) in bad_frames(&reference) {
        let f = t.process(&frame).unwrap();
        println!(
            "{name}: detected {}, matched {}, flags {:?}",
            f.markers_detected,
            f.matched,
            f.flags.names()
        );
        assert_eq!(f.matched, 0, "{name}: {} markers matched", f.matched);
        assert!(
            f.flags.no_markers && !f.flags.is_clear(),
            "{name}: not flagged"
        );
        assert_eq!(f.curl, None, "{name}");
        assert_eq!(f.mean_displacement_px, None, "{name}");
    }
    // A bad frame in the middle of a sequence does not derail tracking: the next good frame is
    // matched again.
    let f = t.process(&common::load(&common::gsmini(1))).unwrap();
    assert!(f.flags.is_clear(), "after bad frames: {:?}", f.flags);
    assert_eq!(f.matched, f.markers_reference);
}

#[test]
fn bad_references_are_refused_with_an_error() {
    let reference = common::load(&common::gsmini(0));
    for (name, frame) in bad_frames(&reference) {
        match MarkerTracker::from_image(&frame, &TrackerConfig::default()) {
            Err(TacflowError::NoMarkers(why)) => println!("{name}: refused: {why}"),
            Err(e) => panic!("{name}: unexpected error {e}"),
            Ok(t) => panic!(
                "{name}: calibrated {} markers from a frame without any",
                t.marker_count()
            ),
        }
    }
    // Too small to hold a marker lattice.
    let tiny = RgbImage::from_pixel(4, 4, Rgb([100, 100, 100]));
    assert!(matches!(
        MarkerTracker::from_image(&tiny, &TrackerConfig::default()),
        Err(TacflowError::FrameTooSmall { .. })
    ));
}

#[test]
fn wrong_sizes_and_short_buffers_are_errors_and_leave_the_output_alone() {
    let (mut t, reference) = tracker();
    let mut out = t.process(&reference).unwrap();
    let before = out.clone();
    let small = RgbImage::new(160, 120);
    let e = t
        .process_into(160, 120, small.as_raw(), &mut out)
        .unwrap_err();
    assert!(
        matches!(e, TacflowError::FrameSize { got_width: 160, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("160x120"), "{e}");
    let e = t
        .process_into(320, 240, &reference.as_raw()[..1000], &mut out)
        .unwrap_err();
    assert!(matches!(e, TacflowError::BufferLength { .. }), "{e}");
    assert_eq!(out, before, "a failed call changed the caller's result");
}
