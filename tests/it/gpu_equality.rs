//! The GPU backend equals its CPU twin: every real sample frame, the synthetic gel, the
//! ground-truth warps, odd and large frame sizes. Runs on any wgpu adapter (lavapipe in CI).
//! Without an adapter every test fails, unless TACFLOW_ALLOW_NO_GPU=1 (loud skip).

use tacflow_test_support as gpu_common;

use gpu_common::*;
use tacflow::{press_twist_slide, AffineMap, SyntheticGel};
use tacflow::{BackendChoice, MarkerTracker, TacflowError};

#[test]
fn gsmini_press_slide_every_frame_equals_cpu() {
    let test = "gsmini_press_slide";
    if !gpu_available(test) {
        return;
    }
    let dir = samples_dir().join("gsmini-press-slide");
    let paths = frames(&dir, "frame_");
    assert_eq!(paths.len(), 219, "gsmini-press-slide frames");
    let reference = load(&paths[0]);
    let (mut cpu, mut gpu) = tracker_pair(&reference, true);
    let t0 = std::time::Instant::now();
    let (mut matched, mut cpu_ms, mut gpu_ms) = (0, 0.0, 0.0);
    for p in &paths {
        let frame = load(p);
        let label = p.file_name().unwrap().to_string_lossy().to_string();
        let (c, g) = check_frame_both(test, &label, &mut cpu, &mut gpu, &frame);
        matched += g.matched;
        cpu_ms += c.timings.total_ms;
        gpu_ms += g.timings.total_ms;
    }
    let n = paths.len() as f64;
    eprintln!(
        "{test}: {} frames equal in {:.1} s; per frame: gpu {:.2} ms ({}), cpu {:.2} ms; mean matched {:.1}",
        paths.len(),
        t0.elapsed().as_secs_f64(),
        gpu_ms / n,
        gpu.adapter_name().unwrap_or("?"),
        cpu_ms / n,
        matched as f64 / n
    );
    assert!(matched > 0);
}

#[test]
fn gelslim_ball_press_every_sample_equals_cpu() {
    let test = "gelslim_ball_press";
    if !gpu_available(test) {
        return;
    }
    let dir = samples_dir().join("gelslim-ball-press");
    let reference = load(&dir.join("ref.jpg"));
    let paths = frames(&dir, "sample_");
    assert_eq!(paths.len(), 39, "gelslim-ball-press samples");
    // Each sample is an independent press: match it against the reference alone.
    let (mut cpu, mut gpu) = tracker_pair(&reference, false);
    check_frame(test, "ref.jpg", &mut cpu, &mut gpu, &reference);
    let (mut cpu_ms, mut gpu_ms) = (0.0, 0.0);
    for p in &paths {
        let frame = load(p);
        let label = p.file_name().unwrap().to_string_lossy().to_string();
        let (c, g) = check_frame_both(test, &label, &mut cpu, &mut gpu, &frame);
        assert!(g.matched > 0, "{label}: nothing matched");
        cpu_ms += c.timings.total_ms;
        gpu_ms += g.timings.total_ms;
    }
    let n = paths.len() as f64;
    eprintln!(
        "{test}: {} samples equal; per frame: gpu {:.2} ms, cpu {:.2} ms; {} markers",
        paths.len(),
        gpu_ms / n,
        cpu_ms / n,
        gpu.marker_count()
    );
}

#[test]
fn synthetic_press_twist_slide_equals_cpu() {
    let test = "synthetic_press_twist_slide";
    if !gpu_available(test) {
        return;
    }
    let gel = SyntheticGel::default();
    let reference = gel.render(0, |_, _| (0.0, 0.0));
    let (mut cpu, mut gpu) = tracker_pair(&reference, true);
    let frames = 12;
    for k in 0..frames {
        let field = press_twist_slide(k, frames, gel.width as f64, gel.height as f64);
        let frame = gel.render(k as u64 + 1, &field);
        let g = check_frame(test, &format!("frame_{k:04}"), &mut cpu, &mut gpu, &frame);
        assert!(g.matched >= 50, "frame {k}: matched {}", g.matched);
    }
}

/// Ground-truth warps of gsmini frame_0000 on the GPU: the GPU equals the CPU and recovers the map.
#[test]
fn warps_of_gsmini_frame_0000_recover_the_map_on_gpu() {
    let test = "warps_gsmini";
    if !gpu_available(test) {
        return;
    }
    let reference = load(&samples_dir().join("gsmini-press-slide/frame_0000.png"));
    let (mut cpu, mut gpu) = tracker_pair(&reference, false);
    let (cx, cy) = (
        (reference.width() - 1) as f64 / 2.0,
        (reference.height() - 1) as f64 / 2.0,
    );

    // A fractional shift resamples every pixel; the whole-pixel one moves the lattice by 3 px.
    for (dx, dy) in [(1.4, -0.7), (3.0, -2.0)] {
        let map = AffineMap::translation(dx, dy);
        let label = format!("translation_{dx}_{dy}");
        let g = check_frame(test, &label, &mut cpu, &mut gpu, &map.warp(&reference));
        let d = g.mean_displacement_px.expect("mean displacement");
        // Sensor frame has z up: an image shift of dy px in y is -dy px in z.
        assert!(
            (d[0] as f64 - dx).abs() < 0.1 && (d[1] as f64 + dy).abs() < 0.1,
            "{label}: mean {d:?}"
        );
    }

    for deg in [1.0f64, -1.0, 3.0, -3.0, 5.0, -5.0] {
        let theta = deg.to_radians();
        let map = AffineMap::rotation(theta, cx, cy);
        let g = check_frame(
            test,
            &format!("rotation_{deg}"),
            &mut cpu,
            &mut gpu,
            &map.warp(&reference),
        );
        let curl = g.curl.expect("curl") as f64;
        let want = 2.0 * theta.sin();
        assert!(
            (curl - want).abs() <= 0.05 * want.abs(),
            "{deg} deg: curl {curl} vs {want}"
        );
        let div = g.divergence.expect("divergence") as f64;
        assert!(
            (div - 2.0 * (theta.cos() - 1.0)).abs() <= 0.01,
            "{deg} deg: div {div}"
        );
    }

    let map = AffineMap::dilation(0.02, cx, cy);
    let g = check_frame(test, "dilation", &mut cpu, &mut gpu, &map.warp(&reference));
    let div = g.divergence.expect("divergence") as f64;
    let curl = g.curl.expect("curl") as f64;
    assert!(
        (div - 0.04).abs() <= 0.1 * 0.04,
        "dilation: divergence {div}"
    );
    assert!(curl.abs() < 0.003, "dilation: curl {curl}");
}

fn check_gel(test: &str, gel: &SyntheticGel) -> MarkerTracker {
    let (reference, frames) = press_twist_slide_frames(gel, 4, 6);
    let (mut cpu, mut gpu) = tracker_pair(&reference, true);
    for (k, frame) in frames.iter().enumerate() {
        let g = check_frame(test, &format!("frame_{k}"), &mut cpu, &mut gpu, frame);
        assert!(
            g.matched * 2 >= g.markers_reference,
            "{test}: frame {k}: matched {} of {}",
            g.matched,
            g.markers_reference
        );
    }
    gpu
}

#[test]
fn frame_sizes_that_are_not_multiples_of_the_workgroup_work() {
    let test = "odd_sizes";
    if !gpu_available(test) {
        return;
    }
    // 333 x 251 x 3 bytes is not a multiple of 4 either: the last upload word is padded.
    for gel in [odd_size_gel(), gel_of_size(250, 170, 34.0, 5.0)] {
        let (w, h) = (gel.width, gel.height);
        let gpu = check_gel(&format!("{test}_{w}x{h}"), &gel);
        let (width, height) = gpu.calibration().working_size();
        // The per-pixel passes run in 16 x 16 workgroups (`WG_2D` of common.wgsl): this case
        // must leave partial ones.
        assert!(
            !width.is_multiple_of(16) || !height.is_multiple_of(16),
            "{w}x{h}: working size {width}x{height} is a multiple of 16"
        );
    }
}

#[test]
fn a_1280x960_frame_works() {
    let test = "frame_1280x960";
    if !gpu_available(test) {
        return;
    }
    let gpu = check_gel(test, &gel_of_size(1280, 960, 80.0, 12.0));
    let cal = gpu.calibration();
    assert_eq!(cal.input_size(), (1280, 960));
    let (width, height) = cal.working_size();
    eprintln!(
        "{test}: working {width}x{height} px (downscale {}), {} markers",
        cal.downscale(),
        gpu.marker_count()
    );
}

/// A tiny 8 x 8 px gel with a 2 x 2 marker lattice: the smallest frame calibration accepts.
#[test]
fn a_tiny_8x8_frame_works_and_smaller_is_a_clean_error() {
    let test = "tiny_frame";
    if !gpu_available(test) {
        return;
    }
    let gel = SyntheticGel {
        width: 8,
        height: 8,
        spacing: 3.5,
        dot_radius: 0.9,
        origin: [2.25, 2.25],
        rows: 2,
        cols: 2,
        noise: 0.5,
        ..SyntheticGel::default()
    };
    let reference = gel.render(0, |_, _| (0.0, 0.0));
    let (mut cpu, mut gpu) = tracker_pair(&reference, true);
    // 4 lattice dots (calibration tuning may add a faint rim candidate).
    assert!(gpu.marker_count() >= 4, "{} markers", gpu.marker_count());
    assert_eq!(gpu.marker_count(), cpu.marker_count());
    assert_eq!(gpu.calibration().working_size(), (8, 8));
    for k in 0..3u64 {
        let frame = gel.render(k + 1, |_, _| (0.3 * k as f64, -0.2 * k as f64));
        let g = check_frame(test, &format!("frame_{k}"), &mut cpu, &mut gpu, &frame);
        assert!(g.matched >= 3, "tiny frame {k}: matched {}", g.matched);
    }

    // Below 8 x 8 working px: a FrameTooSmall error, no panic, on both backends.
    for backend in [BackendChoice::Gpu, BackendChoice::Cpu] {
        let small = image::RgbImage::from_pixel(7, 7, image::Rgb([120, 120, 120]));
        match MarkerTracker::from_image(&small, &config(backend, true)) {
            Err(TacflowError::FrameTooSmall { .. }) => {}
            Err(e) => panic!("{backend:?}: 7x7 frame: wrong error {e}"),
            Ok(_) => panic!("{backend:?}: 7x7 frame accepted"),
        }
    }
}

/// Uneven dots (some of 2 to 4 times the median area) on a worn hexagonal gel: the three-pass
/// dot measurement gives the same dots on both backends.
#[test]
fn uneven_dots_on_a_worn_hex_gel_equal_cpu() {
    let test = "uneven_worn_hex";
    if !gpu_available(test) {
        return;
    }
    let gel = SyntheticGel {
        layout: tacflow::Layout::Hex,
        dot_area_spread: 0.4,
        large_dot_fraction: 0.15,
        missing_fraction: 0.1,
        ..SyntheticGel::default()
    };
    let gpu = check_gel(test, &gel);
    assert!(
        gpu.marker_count() >= gel.lattice().len() * 98 / 100,
        "{} markers of {} dots",
        gpu.marker_count(),
        gel.lattice().len()
    );
}

/// Lone frames rotated by 4 and 5 degrees on a 960 x 720 hand-made gel of uneven dots: the
/// matcher's neighbour check, model release and three passes give the CPU's assignment.
#[test]
fn lone_rotations_of_a_960x720_hand_made_gel_equal_cpu() {
    let test = "lone_rotations_960x720";
    if !gpu_available(test) {
        return;
    }
    let gel = super::uneven_dots::large_uneven_gel(tacflow::Layout::Random, 7);
    let reference = gel.render(0, |_, _| (0.0, 0.0));
    let (mut cpu, mut gpu) = tracker_pair(&reference, false);
    let (cx, cy) = ((gel.width - 1) as f64 / 2.0, (gel.height - 1) as f64 / 2.0);
    for (k, deg) in [5.0f64, -4.0].into_iter().enumerate() {
        let theta = deg.to_radians();
        let map = AffineMap::rotation(theta, cx, cy);
        let frame = gel.render(k as u64 + 1, |x, y| {
            let (qx, qy) = map.apply(x, y);
            (qx - x, qy - y)
        });
        let g = check_frame(test, &format!("rotation_{deg}"), &mut cpu, &mut gpu, &frame);
        let (curl, want) = (g.curl.expect("curl") as f64, 2.0 * theta.sin());
        assert!(g.flags.is_clear(), "{deg} deg: flags {:?}", g.flags.names());
        assert!(
            (curl - want).abs() <= 0.01 * want.abs(),
            "{deg} deg: curl {curl} vs {want}"
        );
    }
}
