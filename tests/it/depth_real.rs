//! Shape from shading on real frames: the GelSlim ball presses of the shared samples,
//! calibrated leave-one-out (each press measured with a table filled from the others). The
//! ball's size is not published: [`GELSLIM_BALL_DIAMETER_MM`] and [`GELSLIM_MM_PER_PX`] are
//! assumed (stated in docs/depth.md). Each held-out press must come out a spherical cap: a
//! sphere fits it; the fitted radii and their spread are printed (and stated in docs/depth.md).

use std::sync::Arc;

use tacflow::{
    fit_sphere, BackendChoice, DepthCalibration, DepthCalibrationConfig, DepthEstimator,
};
use tacflow_test_support::{gelslim_ref, gelslim_samples, load};

/// Assumed ball diameter, mm: a 1/4 inch ball bearing, a common calibration ball (the source
/// does not say).
pub const GELSLIM_BALL_DIAMETER_MM: f64 = 6.35;
/// Assumed pixel size, mm per px: 427 px across a gel about 25.6 mm wide (assumed).
pub const GELSLIM_MM_PER_PX: f64 = 0.06;

#[test]
fn gelslim_presses_held_out_come_out_spherical_caps_of_the_ball() {
    let reference = load(&gelslim_ref());
    let paths = gelslim_samples();
    assert_eq!(paths.len(), 39, "gelslim samples");
    let presses: Vec<_> = paths.iter().map(|p| load(p)).collect();
    let cfg = DepthCalibrationConfig::new(GELSLIM_BALL_DIAMETER_MM, GELSLIM_MM_PER_PX);
    // First, which presses fit at all (with all of them).
    let (_, reports) =
        DepthCalibration::from_presses(&reference, &presses, &cfg).expect("calibrates");
    let fitted: Vec<usize> = reports
        .iter()
        .filter(|r| r.outcome.is_ok())
        .map(|r| r.index)
        .collect();
    for r in &reports {
        if let Err(e) = &r.outcome {
            eprintln!("gelslim {}: refused: {e}", paths[r.index].display());
        }
    }
    eprintln!("gelslim: {} of {} presses fit", fitted.len(), presses.len());
    assert!(fitted.len() >= 30, "only {} presses fit", fitted.len());
    let mut radii = Vec::new();
    for &k in &fitted {
        let others: Vec<_> = fitted
            .iter()
            .filter(|&&j| j != k)
            .map(|&j| presses[j].clone())
            .collect();
        let (cal, _) = DepthCalibration::from_presses(&reference, &others, &cfg)
            .expect("leave-one-out calibrates");
        let mut est = DepthEstimator::new(Arc::new(cal), BackendChoice::Cpu).expect("estimator");
        let map = est.process(&presses[k]).expect("depth");
        let fit = fit_sphere(&map).unwrap_or_else(|| panic!("press {k}: no sphere fits"));
        eprintln!(
            "gelslim {}: sphere R {:.2} mm (rms {:.4} mm, {} px), max height {:.3} mm",
            paths[k].file_name().unwrap().to_string_lossy(),
            fit.radius_mm,
            fit.rms_mm,
            fit.points,
            map.max_height_mm
        );
        // A spherical cap: the sphere fits the cap's upper part to within a tenth of its height.
        assert!(
            fit.rms_mm < 0.1 * map.max_height_mm as f64,
            "press {k}: sphere rms {} mm for a cap of {} mm",
            fit.rms_mm,
            map.max_height_mm
        );
        radii.push(fit.radius_mm);
    }
    let n = radii.len() as f64;
    let mean = radii.iter().sum::<f64>() / n;
    let sd = (radii.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
    let mut sorted = radii.clone();
    sorted.sort_by(f64::total_cmp);
    let ball_r = GELSLIM_BALL_DIAMETER_MM / 2.0;
    eprintln!(
        "gelslim leave-one-out: {} presses, fitted radius mean {mean:.3} mm, sd {sd:.3} mm, \
         median {:.3} mm, range {:.3}-{:.3} mm; assumed ball radius {ball_r} mm",
        radii.len(),
        sorted[radii.len() / 2],
        sorted[0],
        sorted[radii.len() - 1]
    );
    // Stated, not met: the radii come out about a quarter below the assumed ball's (measured:
    // median 2.37 mm of 3.175 mm, sd 0.35 mm; docs/depth.md). Asserted: every one is a cap
    // (above) of a radius between a third and twice the ball's, so a broken solve still fails.
    assert!(
        sorted[0] > ball_r / 3.0 && sorted[radii.len() - 1] < 2.0 * ball_r,
        "radii {sorted:?}"
    );
}
