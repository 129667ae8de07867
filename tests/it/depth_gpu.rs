//! The GPU depth path (`shaders/depth_lookup.wgsl`: lookup and marker fill, then
//! `shaders/poisson.wgsl`) equals its CPU twins (`src/cpu/depth_lookup.rs`, rustdct) on
//! rendered and real frames: the normals compare the two lookups and fills pixel by pixel, the
//! heights the whole path; steady-state frames create no GPU resource. Runs on any wgpu adapter
//! (lavapipe in CI); without one every test fails, unless TACFLOW_ALLOW_NO_GPU=1 (loud skip).

use std::sync::Arc;

use tacflow::{
    BackendChoice, DepthBackendKind, DepthCalibration, DepthCalibrationConfig, DepthEstimator,
    DepthMap, Indenter, ShadedGel,
};
use tacflow_test_support::{gelslim_ref, gelslim_samples, gpu_available, load};

/// Largest |GPU - CPU| height allowed, mm: f32 sums of a few hundred terms per coefficient,
/// about 1e-6 of the height's range per step, over four transform passes; heights here are
/// under 1 mm, so 1e-4 mm (0.1 um) is a hundred times the expected rounding and still a
/// thousandth of the height noise.
const HEIGHT_TOL_MM: f32 = 1e-4;

/// Largest |GPU - CPU| normal component allowed (unit vectors): the gradients differ by the
/// rounding of a product and add fused or not (about 1e-7 of a gradient of a few units) and of
/// the marker fill's window sums (the GPU sums each window, the CPU runs box sums over a row,
/// about 1e-6), so 1e-4 is a hundred times that and still a thousandth of a degree's change.
const NORMAL_TOL: f32 = 1e-4;

fn compare(test: &str, cpu: &DepthMap, gpu: &DepthMap) -> f32 {
    let normal = cpu
        .normals
        .iter()
        .zip(&gpu.normals)
        .flat_map(|(a, b)| (0..3).map(move |c| (a[c] - b[c]).abs()))
        .fold(0.0f32, f32::max);
    eprintln!("{test}: max |gpu - cpu| normal component {normal:.2e}");
    assert!(normal <= NORMAL_TOL, "{test}: normals {normal} apart");
    assert_eq!(cpu.backend, DepthBackendKind::Cpu);
    assert_eq!(gpu.backend, DepthBackendKind::Gpu);
    let worst = cpu
        .height_mm
        .iter()
        .zip(&gpu.height_mm)
        .fold(0.0f32, |m, (a, b)| m.max((a - b).abs()));
    eprintln!(
        "{test}: max |gpu - cpu| height {worst:.2e} mm (max height {:.3} mm)",
        cpu.max_height_mm
    );
    assert!(worst <= HEIGHT_TOL_MM, "{test}: {worst} mm apart");
    worst
}

fn pair(cal: DepthCalibration) -> (DepthEstimator, DepthEstimator) {
    let cal = Arc::new(cal);
    let cpu = DepthEstimator::new(cal.clone(), BackendChoice::Cpu).expect("cpu");
    let gpu = DepthEstimator::new(cal, BackendChoice::Gpu).expect("gpu");
    (cpu, gpu)
}

fn rendered_calibration(g: &ShadedGel, ball_radius_mm: f64) -> DepthCalibration {
    let reference = g.render(&Indenter::None, 0);
    let (w, h) = (g.width as f64, g.height as f64);
    let presses: Vec<_> = [[0.3, 0.3], [0.7, 0.3], [0.3, 0.7], [0.7, 0.7]]
        .iter()
        .enumerate()
        .map(|(k, f)| {
            g.render(
                &Indenter::Sphere {
                    center_px: [f[0] * w, f[1] * h],
                    radius_mm: ball_radius_mm,
                    depth_mm: 0.25 * ball_radius_mm,
                },
                1 + k as u64,
            )
        })
        .collect();
    DepthCalibration::from_presses(
        &reference,
        &presses,
        &DepthCalibrationConfig::new(2.0 * ball_radius_mm, g.mm_per_px),
    )
    .expect("calibrates")
    .0
}

#[test]
fn gpu_depth_equals_cpu_on_rendered_frames_and_makes_no_resource_per_frame() {
    let test = "depth_gpu_rendered";
    if !gpu_available(test) {
        return;
    }
    let g = ShadedGel::default();
    let (mut cpu, mut gpu) = pair(rendered_calibration(&g, 2.0));
    eprintln!("{test}: adapter {}", gpu.adapter_name().unwrap_or("?"));
    let shapes = [
        Indenter::Sphere {
            center_px: [150.0, 110.0],
            radius_mm: 3.0,
            depth_mm: 0.5,
        },
        Indenter::Cylinder {
            center_px: [160.0, 120.0],
            axis_angle_rad: 0.5,
            radius_mm: 2.0,
            depth_mm: 0.4,
        },
        Indenter::None,
    ];
    let mut out = gpu
        .process(&g.render(&shapes[0], 50))
        .expect("first gpu frame");
    let before = gpu.gpu_counters().expect("gpu counters");
    for (k, s) in shapes.iter().enumerate() {
        let frame = g.render(s, 60 + k as u64);
        let c = cpu.process(&frame).expect("cpu");
        gpu.process_into(&frame, &mut out).expect("gpu");
        compare(&format!("{test} shape {k}"), &c, &out);
        assert_eq!(
            c.contact, out.contact,
            "{test} shape {k}: contact masks differ"
        );
    }
    assert_eq!(
        gpu.gpu_counters().expect("gpu counters"),
        before,
        "steady-state frames made GPU resources"
    );
}

#[test]
fn gpu_depth_equals_cpu_on_an_odd_frame_size() {
    let test = "depth_gpu_odd_size";
    if !gpu_available(test) {
        return;
    }
    // Not a multiple of the 16 x 16 workgroup on either side.
    let g = ShadedGel {
        width: 101,
        height: 77,
        ..ShadedGel::default()
    };
    let (mut cpu, mut gpu) = pair(rendered_calibration(&g, 0.8));
    let frame = g.render(
        &Indenter::Sphere {
            center_px: [50.0, 40.0],
            radius_mm: 1.0,
            depth_mm: 0.2,
        },
        9,
    );
    compare(
        test,
        &cpu.process(&frame).expect("cpu"),
        &gpu.process(&frame).expect("gpu"),
    );
}

#[test]
fn gpu_depth_equals_cpu_on_real_gelslim_presses() {
    let test = "depth_gpu_gelslim";
    if !gpu_available(test) {
        return;
    }
    let reference = load(&gelslim_ref());
    let presses: Vec<_> = gelslim_samples().iter().map(|p| load(p)).collect();
    let cfg = DepthCalibrationConfig::new(
        crate::depth_real::GELSLIM_BALL_DIAMETER_MM,
        crate::depth_real::GELSLIM_MM_PER_PX,
    );
    let (cal, _) =
        DepthCalibration::from_presses(&reference, &presses[1..], &cfg).expect("calibrates");
    let (mut cpu, mut gpu) = pair(cal);
    for (k, f) in presses.iter().take(3).enumerate() {
        compare(
            &format!("{test} sample {k}"),
            &cpu.process(f).expect("cpu"),
            &gpu.process(f).expect("gpu"),
        );
    }
}
