//! Ground truth on real gels: warp real reference frames by known fields and recover them.

use tacflow_test_support as common;

use tacflow::synth::AffineMap;
use tacflow::{BackendChoice, MarkerState, MarkerTracker, TrackerConfig};

fn lone_frame_config() -> TrackerConfig {
    TrackerConfig {
        backend: BackendChoice::Cpu,
        track_sequence: false,
        ..TrackerConfig::default()
    }
}

/// Per-marker comparison of the recovered displacement with the map's, over matched markers
/// whose reference and warped positions both lie safely inside the frame.
fn displacement_error(
    tracker: &mut MarkerTracker,
    reference: &image::RgbImage,
    map: &AffineMap,
) -> (f64, usize, tacflow::TactileFrame) {
    let warped = map.warp(reference);
    let f = tracker.process(&warped).expect("process");
    let (w, h) = (reference.width() as f64, reference.height() as f64);
    let margin = tracker.calibration().dot_diameter_px as f64;
    let (mut err, mut n) = (0.0, 0);
    for m in &f.markers {
        if m.state != MarkerState::Matched || m.edge {
            continue;
        }
        let (x, y) = (m.reference_px[0] as f64, m.reference_px[1] as f64);
        let (qx, qy) = map.apply(x, y);
        if qx < margin || qy < margin || qx > w - margin || qy > h - margin {
            continue;
        }
        let (ex, ez) = (qx - x, -(qy - y));
        err += ((m.displacement_px[0] as f64 - ex).powi(2)
            + (m.displacement_px[1] as f64 - ez).powi(2))
        .sqrt();
        n += 1;
    }
    (err / n.max(1) as f64, n, f)
}

fn references() -> Vec<(&'static str, image::RgbImage)> {
    vec![
        ("gsmini frame_0000", common::load(&common::gsmini(0))),
        ("gelslim ref.jpg", common::load(&common::gelslim_ref())),
    ]
}

#[test]
fn translation_is_recovered_within_0_05_px() {
    for (name, reference) in references() {
        let mut t = MarkerTracker::from_image(&reference, &lone_frame_config()).unwrap();
        // A fractional shift resamples every pixel: a harder case than the whole-pixel one.
        let (err_frac, n_frac, _) =
            displacement_error(&mut t, &reference, &AffineMap::translation(1.4, -0.7));
        println!(
            "{name}: translation (1.4, -0.7) mean error {err_frac:.4} px over {n_frac} markers"
        );
        assert!(
            err_frac < 0.05,
            "{name}: fractional shift error {err_frac} px"
        );
        let map = AffineMap::translation(3.0, -2.0);
        let (err, n, f) = displacement_error(&mut t, &reference, &map);
        println!(
            "{name}: translation mean error {err:.4} px over {n} markers, mean {:?}",
            f.mean_displacement_px
        );
        assert!(
            n >= t.marker_count() / 2,
            "{name}: only {n} markers compared"
        );
        assert!(err < 0.05, "{name}: mean displacement error {err} px");
        // The sensor frame has z up: an image shift of -2 px in y is +2 px in z.
        let d = f.mean_displacement_px.unwrap();
        assert!(
            (d[0] - 3.0).abs() < 0.1 && (d[1] - 2.0).abs() < 0.1,
            "{name}: mean {d:?}"
        );
    }
}

#[test]
fn rotations_give_curl_2_sin_theta() {
    for (name, reference) in references() {
        let mut t = MarkerTracker::from_image(&reference, &lone_frame_config()).unwrap();
        let (cx, cy) = (
            (reference.width() - 1) as f64 / 2.0,
            (reference.height() - 1) as f64 / 2.0,
        );
        for deg in [1.0f64, -1.0, 3.0, -3.0, 5.0, -5.0] {
            let theta = deg.to_radians();
            let map = AffineMap::rotation(theta, cx, cy);
            let f = t.process(&map.warp(&reference)).unwrap();
            let curl = f.curl.unwrap() as f64;
            let div = f.divergence.unwrap() as f64;
            let want_curl = 2.0 * theta.sin();
            let want_div = 2.0 * (theta.cos() - 1.0);
            println!(
                "{name}: {deg:+} deg: curl {curl:.5} (want {want_curl:.5}), div {div:.5} (want {want_div:.5}), matched {}/{}, field {}",
                f.matched, f.markers_reference, f.field_markers
            );
            assert!(
                (curl - want_curl).abs() <= 0.03 * want_curl.abs(),
                "{name}: {deg} deg: curl {curl} vs {want_curl}"
            );
            assert!(
                (div - want_div).abs() <= 0.005,
                "{name}: {deg} deg: divergence {div} vs {want_div}"
            );
        }
    }
}

#[test]
fn dilation_gives_divergence_2_s() {
    for (name, reference) in references() {
        let mut t = MarkerTracker::from_image(&reference, &lone_frame_config()).unwrap();
        let (cx, cy) = (
            (reference.width() - 1) as f64 / 2.0,
            (reference.height() - 1) as f64 / 2.0,
        );
        let map = AffineMap::dilation(0.02, cx, cy);
        let f = t.process(&map.warp(&reference)).unwrap();
        let div = f.divergence.unwrap() as f64;
        let curl = f.curl.unwrap() as f64;
        println!("{name}: dilation 2 %: divergence {div:.5}, curl {curl:.5}");
        assert!(
            (div - 0.04).abs() <= 0.05 * 0.04,
            "{name}: divergence {div}"
        );
        assert!(curl.abs() < 0.002, "{name}: curl {curl}");
    }
}
