//! Ground truth on real gels: warp real reference frames by known fields and recover them.

use tacflow_test_support as common;

use tacflow::AffineMap;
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
    let margin = tracker.calibration().dot_diameter_px() as f64;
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

/// Curl under a rotation is within this fraction of 2 sin(theta) (docs/accuracy.md: "within 1 %").
const CURL_TOLERANCE: f64 = 0.01;

/// A rotation by theta has divergence 2 (cos theta - 1): -3.0e-4 at 1 degree, -7.6e-3 at 5.
/// The bound is half the expected magnitude, so a zero or sign-flipped divergence fails.
const DIVERGENCE_TOLERANCE: f64 = 0.5;

/// Bilinear resampling of a real frame leaves a divergence error of up to 6e-4 (GelSight Mini
/// at 1 degree, where the rotation's own divergence is -3.0e-4). On warped real frames the
/// divergence is checked against the relative bound where the expected value is at least twice
/// this floor (3 and 5 degrees), and against the floor below that; the synthetic gels, drawn
/// with exact dot motion, check the relative bound at every angle.
const REAL_WARP_DIVERGENCE_FLOOR: f64 = 1e-3;

fn assert_divergence(name: &str, deg: f64, div: f64, want: f64) {
    assert!(
        (div - want).abs() <= DIVERGENCE_TOLERANCE * want.abs(),
        "{name}: {deg} deg: divergence {div} vs {want} (tolerance {})",
        DIVERGENCE_TOLERANCE * want.abs()
    );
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
                (curl - want_curl).abs() <= CURL_TOLERANCE * want_curl.abs(),
                "{name}: {deg} deg: curl {curl} vs {want_curl}"
            );
            if want_div.abs() >= 2.0 * REAL_WARP_DIVERGENCE_FLOOR {
                assert_divergence(name, deg, div, want_div);
            } else {
                assert!(
                    (div - want_div).abs() <= REAL_WARP_DIVERGENCE_FLOOR,
                    "{name}: {deg} deg: divergence {div} vs {want_div}"
                );
            }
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

// ---- Synthetic gels: uneven dots, hex and random layouts, worn gels ----
//
// The gel is drawn from scratch with each dot moved exactly by the map, so the truth is exact
// for every dot (no resampling of a real frame).

use tacflow::{GelDot, Layout, SyntheticGel};

/// The gels of issue 16: layouts, uneven dots (with some of 2 to 4 times the median area) and
/// worn gels with 5 % and 20 % of the dots gone.
fn synthetic_gels() -> Vec<(&'static str, SyntheticGel)> {
    let uneven = SyntheticGel {
        dot_area_spread: 0.4,
        large_dot_fraction: 0.15,
        ..SyntheticGel::default()
    };
    vec![
        (
            "hex",
            SyntheticGel {
                layout: Layout::Hex,
                ..SyntheticGel::default()
            },
        ),
        (
            "random",
            SyntheticGel {
                layout: Layout::Random,
                ..SyntheticGel::default()
            },
        ),
        ("square uneven", uneven.clone()),
        (
            "hex uneven",
            SyntheticGel {
                layout: Layout::Hex,
                seed: 11,
                ..uneven.clone()
            },
        ),
        (
            "random uneven",
            SyntheticGel {
                layout: Layout::Random,
                seed: 12,
                ..uneven.clone()
            },
        ),
        (
            "worn 5 %",
            SyntheticGel {
                missing_fraction: 0.05,
                seed: 13,
                ..uneven.clone()
            },
        ),
        (
            "worn 20 %",
            SyntheticGel {
                missing_fraction: 0.2,
                seed: 14,
                ..uneven.clone()
            },
        ),
    ]
}

/// Index of the drawn dot nearest to `p` and its distance, px.
fn nearest_dot(dots: &[GelDot], p: [f32; 2]) -> (usize, f64) {
    dots.iter()
        .enumerate()
        .map(|(k, d)| {
            (
                k,
                (d.position[0] - p[0] as f64).hypot(d.position[1] - p[1] as f64),
            )
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap()
}

/// Calibrates on the gel's reference and checks that the reference markers are the drawn dots:
/// each marker within 0.5 px of a distinct drawn dot, and at least 98 % of the drawn dots found.
/// Returns the tracker and, per marker, the drawn dot it is.
fn calibrate_gel(name: &str, gel: &SyntheticGel) -> (MarkerTracker, Vec<GelDot>, Vec<usize>) {
    let dots: Vec<GelDot> = gel.dots().into_iter().filter(|d| d.drawn).collect();
    let reference = gel.render(0, |_, _| (0.0, 0.0));
    let t = MarkerTracker::from_image(&reference, &lone_frame_config())
        .unwrap_or_else(|e| panic!("{name}: calibration: {e}"));
    let mut owner = vec![usize::MAX; dots.len()];
    let mut which = Vec::new();
    for (i, p) in t.calibration().reference().iter().enumerate() {
        let p = [
            t.calibration().to_input(p[0]),
            t.calibration().to_input(p[1]),
        ];
        let (k, dist) = nearest_dot(&dots, p);
        assert!(
            dist < 0.5,
            "{name}: marker {i} at {p:?} is {dist:.2} px from the nearest drawn dot"
        );
        assert_eq!(owner[k], usize::MAX, "{name}: two markers on dot {k}");
        owner[k] = i;
        which.push(k);
    }
    let found = which.len();
    println!(
        "{name}: {found} of {} drawn dots found, {} large",
        dots.len(),
        dots.iter()
            .filter(|d| d.radius > gel.dot_radius * 2f64.sqrt() - 1e-9)
            .count()
    );
    assert!(
        found as f64 >= 0.98 * dots.len() as f64,
        "{name}: only {found} of {} drawn dots found",
        dots.len()
    );
    (t, dots, which)
}

/// Mean error of the recovered per-marker displacement against the truth, px, over matched
/// markers; the same over the large dots (2 to 4 times the median area) alone; matched count.
fn gel_displacement_error(
    t: &mut MarkerTracker,
    gel: &SyntheticGel,
    dots: &[GelDot],
    which: &[usize],
    map: &AffineMap,
    frame: u64,
) -> (f64, f64, usize, tacflow::TactileFrame) {
    let img = gel.render(frame, |x, y| {
        let (qx, qy) = map.apply(x, y);
        (qx - x, qy - y)
    });
    let f = t.process(&img).expect("process");
    let (mut err, mut n, mut err_large, mut n_large) = (0.0, 0, 0.0, 0);
    for (m, &k) in f.markers.iter().zip(which) {
        if m.state != MarkerState::Matched {
            continue;
        }
        let p = dots[k].position;
        let (qx, qy) = map.apply(p[0], p[1]);
        let (ex, ez) = (qx - p[0], -(qy - p[1]));
        let e = (m.displacement_px[0] as f64 - ex).hypot(m.displacement_px[1] as f64 - ez);
        err += e;
        n += 1;
        if dots[k].radius > gel.dot_radius * 2f64.sqrt() - 1e-9 {
            err_large += e;
            n_large += 1;
        }
    }
    (
        err / n.max(1) as f64,
        if n_large > 0 {
            err_large / n_large as f64
        } else {
            0.0
        },
        n,
        f,
    )
}

#[test]
fn synthetic_gels_any_layout_uneven_and_worn_translations_within_0_05_px() {
    for (name, gel) in synthetic_gels() {
        let (mut t, dots, which) = calibrate_gel(name, &gel);
        for (k, (dx, dy)) in [(1.4, -0.7), (3.0, -2.0), (-2.3, 4.6)]
            .into_iter()
            .enumerate()
        {
            let map = AffineMap::translation(dx, dy);
            let (err, err_large, n, _) =
                gel_displacement_error(&mut t, &gel, &dots, &which, &map, k as u64 + 1);
            println!(
                "{name}: translation ({dx}, {dy}): mean error {err:.4} px over {n} matched, large dots {err_large:.4} px"
            );
            assert!(
                n as f64 >= 0.98 * dots.len() as f64,
                "{name}: ({dx}, {dy}): only {n} of {} drawn dots matched",
                dots.len()
            );
            assert!(err < 0.05, "{name}: ({dx}, {dy}): mean error {err} px");
            assert!(
                err_large < 0.05,
                "{name}: ({dx}, {dy}): large dots' mean error {err_large} px"
            );
        }
    }
}

#[test]
fn synthetic_gels_any_layout_uneven_and_worn_rotations_curl_within_1_percent() {
    for (name, gel) in synthetic_gels() {
        let (mut t, dots, which) = calibrate_gel(name, &gel);
        let (cx, cy) = ((gel.width - 1) as f64 / 2.0, (gel.height - 1) as f64 / 2.0);
        for (k, deg) in [1.0f64, -1.0, 3.0, -3.0, 5.0, -5.0].into_iter().enumerate() {
            let theta = deg.to_radians();
            let map = AffineMap::rotation(theta, cx, cy);
            let (err, _, n, f) =
                gel_displacement_error(&mut t, &gel, &dots, &which, &map, k as u64 + 1);
            let curl = f.curl.unwrap() as f64;
            let div = f.divergence.unwrap() as f64;
            let want_curl = 2.0 * theta.sin();
            let want_div = 2.0 * (theta.cos() - 1.0);
            println!(
                "{name}: {deg:+} deg: curl {curl:.5} (want {want_curl:.5}), div {div:.6} (want {want_div:.6}), displacement error {err:.4} px, matched {n}/{}",
                dots.len()
            );
            assert!(
                n as f64 >= 0.98 * dots.len() as f64,
                "{name}: {deg} deg: only {n} of {} drawn dots matched",
                dots.len()
            );
            assert!(err < 0.05, "{name}: {deg} deg: displacement error {err} px");
            assert!(
                (curl - want_curl).abs() <= CURL_TOLERANCE * want_curl.abs(),
                "{name}: {deg} deg: curl {curl} vs {want_curl}"
            );
            assert_divergence(name, deg, div, want_div);
        }
    }
}
