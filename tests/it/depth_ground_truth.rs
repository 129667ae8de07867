//! Shape from shading against rendered ground truth (`tacflow::ShadedGel`: three coloured
//! lights, Lambertian reflectance with ambient, marker dots on top, camera noise): calibrate on
//! one set of ball presses, then measure other shapes. Goals (issue 29): spheres of other radii
//! within 5 % of their radius, height RMS within 2 % of the press depth, a cylinder's axis within
//! 3 degrees, a flat plate flat. The scene is fixed below; nothing here is tuned to the results.

use std::sync::{Arc, OnceLock};

use tacflow::{
    fit_sphere, BackendChoice, DepthCalibration, DepthCalibrationConfig, DepthEstimator, DepthMap,
    Indenter, PressRefusal, ShadedGel,
};

/// The calibration ball: 4 mm across, pressed 0.6 mm deep (contact radius 1.43 mm, 24.6 px).
const BALL_DIAMETER_MM: f64 = 4.0;
const BALL_DEPTH_MM: f64 = 0.6;
/// Where the calibration ball presses, px: two rows of four across the frame.
const BALL_CENTRES: [[f64; 2]; 8] = [
    [60.0, 70.0],
    [130.0, 70.0],
    [200.0, 70.0],
    [265.0, 70.0],
    [60.0, 170.0],
    [130.0, 170.0],
    [200.0, 170.0],
    [265.0, 170.0],
];

fn gel() -> ShadedGel {
    ShadedGel::default()
}

fn ball(center_px: [f64; 2]) -> Indenter {
    Indenter::Sphere {
        center_px,
        radius_mm: BALL_DIAMETER_MM / 2.0,
        depth_mm: BALL_DEPTH_MM,
    }
}

/// The calibration of the eight presses (made once for the module).
fn calibration() -> Arc<DepthCalibration> {
    static CAL: OnceLock<Arc<DepthCalibration>> = OnceLock::new();
    CAL.get_or_init(|| {
        let g = gel();
        let reference = g.render(&Indenter::None, 0);
        let presses: Vec<_> = BALL_CENTRES
            .iter()
            .enumerate()
            .map(|(k, &c)| g.render(&ball(c), 1 + k as u64))
            .collect();
        let cfg = DepthCalibrationConfig::new(BALL_DIAMETER_MM, g.mm_per_px);
        let (cal, reports) =
            DepthCalibration::from_presses(&reference, &presses, &cfg).expect("calibrates");
        for r in &reports {
            let p = r.outcome.as_ref().expect("every rendered press fits");
            let want = BALL_CENTRES[r.index];
            assert!(
                (p.center_px[0] as f64 - want[0]).abs() < 1.0
                    && (p.center_px[1] as f64 - want[1]).abs() < 1.0,
                "press {}: centre {:?} vs {want:?}",
                r.index,
                p.center_px
            );
            assert!(
                (p.depth_mm as f64 - BALL_DEPTH_MM).abs() < 0.1 * BALL_DEPTH_MM,
                "press {}: depth {} mm",
                r.index,
                p.depth_mm
            );
        }
        Arc::new(cal)
    })
    .clone()
}

fn estimate(ind: &Indenter, seed: u64) -> DepthMap {
    let mut est = DepthEstimator::new(calibration(), BackendChoice::Cpu).expect("estimator");
    est.process(&gel().render(ind, seed)).expect("depth")
}

/// RMS of estimated minus true height over the whole frame, mm.
fn height_rms(map: &DepthMap, ind: &Indenter) -> f64 {
    let truth = gel().height_mm(ind);
    let n = truth.len() as f64;
    (map.height_mm
        .iter()
        .zip(&truth)
        .map(|(a, b)| ((a - b) as f64).powi(2))
        .sum::<f64>()
        / n)
        .sqrt()
}

fn check_sphere(radius_mm: f64, depth_mm: f64, center_px: [f64; 2], seed: u64) {
    let ind = Indenter::Sphere {
        center_px,
        radius_mm,
        depth_mm,
    };
    let map = estimate(&ind, seed);
    let fit = fit_sphere(&map).expect("a sphere fits");
    let rms = height_rms(&map, &ind);
    eprintln!(
        "sphere R {radius_mm} mm, depth {depth_mm} mm: fitted R {:.3} mm ({:+.1} %), centre \
         {:.1?}, height RMS {:.4} mm ({:.2} % of the depth), max height {:.3} mm",
        fit.radius_mm,
        100.0 * (fit.radius_mm / radius_mm - 1.0),
        fit.center_px,
        rms,
        100.0 * rms / depth_mm,
        map.max_height_mm
    );
    assert!(
        (fit.radius_mm / radius_mm - 1.0).abs() < 0.05,
        "radius {} vs {radius_mm} mm",
        fit.radius_mm
    );
    assert!(
        rms < 0.02 * depth_mm,
        "height RMS {rms} mm vs depth {depth_mm}"
    );
    assert!((fit.center_px[0] - center_px[0]).abs() < 1.5);
    assert!((fit.center_px[1] - center_px[1]).abs() < 1.5);
}

#[test]
fn a_larger_sphere_is_measured_within_5_percent_and_2_percent_rms() {
    check_sphere(3.0, 0.5, [110.0, 120.0], 101);
}

#[test]
fn a_smaller_sphere_is_measured_within_5_percent_and_2_percent_rms() {
    check_sphere(1.5, 0.4, [220.0, 100.0], 102);
}

#[test]
fn a_cylinders_axis_is_found_within_3_degrees() {
    let axis = 30f64.to_radians();
    let ind = Indenter::Cylinder {
        center_px: [160.0, 120.0],
        axis_angle_rad: axis,
        radius_mm: 2.0,
        depth_mm: 0.4,
    };
    let map = estimate(&ind, 103);
    // Principal axis of the contact, weighted by height.
    let w = map.width as usize;
    let (mut s, mut sx, mut sy) = (0.0f64, 0.0, 0.0);
    for (i, &h) in map.height_mm.iter().enumerate() {
        if map.contact[i] {
            s += h as f64;
            sx += h as f64 * (i % w) as f64;
            sy += h as f64 * (i / w) as f64;
        }
    }
    let (mx, my) = (sx / s, sy / s);
    let (mut cxx, mut cyy, mut cxy) = (0.0f64, 0.0, 0.0);
    for (i, &h) in map.height_mm.iter().enumerate() {
        if map.contact[i] {
            let (dx, dy) = ((i % w) as f64 - mx, (i / w) as f64 - my);
            cxx += h as f64 * dx * dx;
            cyy += h as f64 * dy * dy;
            cxy += h as f64 * dx * dy;
        }
    }
    let found = 0.5 * (2.0 * cxy).atan2(cxx - cyy);
    let err = (found - axis).to_degrees();
    let rms = height_rms(&map, &ind);
    eprintln!(
        "cylinder R 2 mm, depth 0.4 mm, axis 30 deg: axis {:.2} deg (error {err:+.2} deg), \
         height RMS {rms:.4} mm ({:.2} % of the depth)",
        found.to_degrees(),
        100.0 * rms / 0.4
    );
    assert!(err.abs() < 3.0, "axis error {err} deg");
}

/// The least-squares plane `h = a + b X + c Y` (X, Y mm from the frame's centre) of a map:
/// `(b, c)` and the RMS off the plane, mm.
fn plane_fit(map: &DepthMap) -> ([f64; 2], f64) {
    let (w, h) = (map.width as usize, map.height as usize);
    let s = map.mm_per_px;
    let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
    let xy = |i: usize| (((i % w) as f64 - cx) * s, ((i / w) as f64 - cy) * s);
    let (mut sxx, mut syy, mut sxh, mut syh, mut sh) = (0.0f64, 0.0, 0.0, 0.0, 0.0);
    for (i, &v) in map.height_mm.iter().enumerate() {
        let (x, y) = xy(i);
        sxx += x * x;
        syy += y * y;
        sxh += x * v as f64;
        syh += y * v as f64;
        sh += v as f64;
    }
    let n = (w * h) as f64;
    // The grid is symmetric about the centre: X and Y are uncorrelated and zero-mean.
    let (a, b, c) = (sh / n, sxh / sxx, syh / syy);
    let resid = (map
        .height_mm
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            let (x, y) = xy(i);
            (v as f64 - a - b * x - c * y).powi(2)
        })
        .sum::<f64>()
        / n)
        .sqrt();
    ([b, c], resid)
}

#[test]
fn a_tilted_flat_plate_comes_out_flat_with_its_tilt() {
    // Tilted 4.6 and 2.3 degrees, pressed 1.1 mm at the centre: the whole gel touches it.
    let (sx, sy) = (0.08, -0.04);
    let ind = Indenter::Plate {
        depth_mm: 1.1,
        slope_x: sx,
        slope_y: sy,
    };
    let map = estimate(&ind, 104);
    let ([b, c], resid) = plane_fit(&map);
    eprintln!(
        "plate tilted ({sx}, {sy}): fitted slopes ({b:.4}, {c:.4}), RMS off the plane {resid:.4} mm"
    );
    assert!(resid < 0.02 * 1.1, "not flat: {resid} mm RMS off its plane");
    // The tilt is found, though shallow slopes come out low (measured: 0.071 of 0.08, -0.037
    // of -0.04; docs/depth.md states it): the right sign and at least half the slope.
    assert!(b > 0.5 * sx && c < 0.5 * sy, "slopes {b}, {c}");
}

#[test]
fn a_slightly_tilted_plate_comes_out_flat_but_its_tilt_is_below_the_tables_resolution() {
    // A slope of 0.02 (1.1 degrees) changes the colour by about as much as one table cell
    // spans, where the untouched gel's samples pin the gradient to 0: the plate comes out
    // flat, and its tilt is lost (a known limit, stated in docs/depth.md).
    let ind = Indenter::Plate {
        depth_mm: 0.3,
        slope_x: 0.02,
        slope_y: -0.01,
    };
    let map = estimate(&ind, 107);
    let ([b, c], resid) = plane_fit(&map);
    eprintln!("plate tilted (0.02, -0.01): fitted slopes ({b:.4}, {c:.4}), RMS off the plane {resid:.4} mm");
    assert!(resid < 0.006, "not flat: {resid} mm RMS off its plane");
    assert!(
        b.abs() < 0.02 && c.abs() < 0.01,
        "slopes {b}, {c}: no larger than the plate's"
    );
}

#[test]
fn an_untouched_gel_is_flat_and_has_no_contact() {
    let map = estimate(&Indenter::None, 105);
    let worst = map.height_mm.iter().fold(0.0f32, |m, v| m.max(v.abs()));
    let rms = height_rms(&map, &Indenter::None);
    eprintln!(
        "untouched: height RMS {rms:.4} mm, largest |height| {worst:.4} mm, contact px {}",
        map.contact_px
    );
    // Flat: within 2 % of the calibration press depth, RMS over the frame.
    assert!(rms < 0.02 * BALL_DEPTH_MM, "height RMS {rms} mm");
    assert!(map.contact_px < 50, "{} px in contact", map.contact_px);
}

#[test]
fn presses_that_cannot_be_fitted_are_refused_by_name_and_the_rest_calibrate() {
    let g = gel();
    let reference = g.render(&Indenter::None, 0);
    let good = g.render(&ball([130.0, 120.0]), 11);
    let nothing = g.render(&Indenter::None, 12);
    let cut = g.render(&ball([8.0, 120.0]), 13);
    let two = g.render_shapes(&[ball([80.0, 80.0]), ball([220.0, 160.0])], 14);
    let cfg = DepthCalibrationConfig::new(BALL_DIAMETER_MM, g.mm_per_px);
    let (cal, reports) =
        DepthCalibration::from_presses(&reference, &[nothing, good, cut, two], &cfg)
            .expect("the good press calibrates");
    assert_eq!(cal.presses().len(), 1);
    assert!(
        matches!(reports[0].outcome, Err(PressRefusal::NoBall { .. })),
        "{:?}",
        reports[0]
    );
    assert!(reports[1].outcome.is_ok(), "{:?}", reports[1]);
    assert!(
        matches!(reports[2].outcome, Err(PressRefusal::CutByEdge { .. })),
        "{:?}",
        reports[2]
    );
    assert!(
        matches!(reports[3].outcome, Err(PressRefusal::TwoContacts { .. })),
        "{:?}",
        reports[3]
    );
}

#[test]
fn cpu_cost_of_a_320x240_frame() {
    // Stated, not asserted against a goal (the machine is shared): the median of 31 frames.
    let mut est = DepthEstimator::new(calibration(), BackendChoice::Cpu).expect("estimator");
    let frame = gel().render(&ball([150.0, 110.0]), 106);
    let mut out = est.process(&frame).expect("depth");
    let mut ms: Vec<f64> = (0..31)
        .map(|_| {
            let t = std::time::Instant::now();
            est.process_into(&frame, &mut out).expect("depth");
            t.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    ms.sort_by(f64::total_cmp);
    eprintln!(
        "depth, CPU, 320x240: median {:.3} ms, min {:.3} ms",
        ms[15], ms[0]
    );
    assert!(out.max_height_mm > 0.3);
}
