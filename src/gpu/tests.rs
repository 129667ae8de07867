//! Stage-level equality of [`GpuPipeline`] and its CPU twins ([`CpuPipeline`]) on the same
//! frames and predictions: the intermediate buffers of each stage read back from the device
//! (preprocess images, the detect candidate list, counts and dots, the match assignment and
//! pass-2 predictions), then the raw FrameSums and MarkerOut arrays, the overflow path and frames
//! in flight. Runs on any wgpu adapter (lavapipe in CI); without one every test fails, unless
//! TACFLOW_ALLOW_NO_GPU=1 (loud skip, see `tacflow_test_support::gpu_available`).

use bytemuck::{cast_slice, pod_read_unaligned, Pod};
use tacflow_test_support::{
    gpu_available, load, odd_size_gel, press_twist_slide_frames, samples_dir, FIELD_TOL, MEAN_TOL,
    POSITION_TOL_PX,
};

use super::context::{GpuContext, Readback};
use super::layout::DetectCounts;
use super::{GpuPipeline, FRAMES_IN_FLIGHT};
use crate::calibrate::{Calibration, CalibrationConfig};
use crate::cpu::CpuPipeline;
use crate::error::TacflowError;
use crate::params::{Affine, ContactOut, Dot, FrameSums, MarkerOut};
use crate::stage::Stage;
use crate::timing::StageTimings;

/// Float images of the preprocess stage: a few f32 roundings apart at most (the shader's scales
/// and taps are the twin's f32 values; a GPU may fuse a multiply and an add), intensity levels.
const IMAGE_TOL: f32 = 1e-3;
/// Dot centroids of the detect stage, working px.
const DOT_TOL_PX: f32 = 1e-3;

/// Calibration on a reference frame.
fn calibrate(reference: &image::RgbImage) -> Calibration {
    Calibration::from_reference(
        reference.width(),
        reference.height(),
        reference.as_raw(),
        &CalibrationConfig::default(),
    )
    .expect("calibration")
}

/// The gsmini sample folder and the calibration on its first frame.
fn gsmini_calibration() -> (std::path::PathBuf, Calibration) {
    let dir = samples_dir().join("gsmini-press-slide");
    let cal = calibrate(&load(&dir.join("frame_0000.png")));
    (dir, cal)
}

/// The cases of the per-stage comparisons: real frames of both sensors (the GelSlim one is
/// downscaled), and a synthetic gel whose working size is no multiple of the 16 x 16 workgroup
/// and whose RGB bytes are no multiple of 4 (the padded upload word).
fn stage_cases() -> Vec<(String, Calibration, Vec<image::RgbImage>)> {
    let (dir, cal) = gsmini_calibration();
    let gsmini = ["frame_0000.png", "frame_0120.png", "frame_0190.png"]
        .iter()
        .map(|n| load(&dir.join(n)))
        .collect();
    let gelslim_dir = samples_dir().join("gelslim-ball-press");
    let gelslim_ref = load(&gelslim_dir.join("ref.jpg"));
    let gelslim_cal = calibrate(&gelslim_ref);
    let gelslim = vec![gelslim_ref, load(&gelslim_dir.join("sample_10.jpg"))];
    let (reference, odd) = odd_size_gel_frames();
    let odd_cal = calibrate(&reference);
    vec![
        ("gsmini".into(), cal, gsmini),
        ("gelslim".into(), gelslim_cal, gelslim),
        ("synthetic 333x251".into(), odd_cal, odd),
    ]
}

/// The odd-sized gel of `tacflow_test_support` at rest and two frames of a press, twist and
/// slide over four steps (its `SyntheticGel` is the dependency's type, so only the pixels cross).
fn odd_size_gel_frames() -> (image::RgbImage, Vec<image::RgbImage>) {
    press_twist_slide_frames(&odd_size_gel(), 2, 4)
}

/// Copies `buffers` (buffer, bytes) of a finished frame into one readback buffer and reads them.
fn read_back(ctx: &GpuContext, buffers: &[(&wgpu::Buffer, u64)]) -> Vec<Vec<u8>> {
    let sizes: Vec<u64> = buffers.iter().map(|&(_, n)| n.max(4)).collect();
    let readback = Readback::new(ctx, "test readback", &sizes);
    let mut encoder = ctx
        .device
        .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
    for (k, &(b, _)) in buffers.iter().enumerate() {
        readback.copy_into(&mut encoder, k, b);
    }
    let submission = ctx.queue.submit([encoder.finish()]);
    readback
        .read(ctx, submission, |seg| {
            buffers
                .iter()
                .enumerate()
                .map(|(k, &(_, n))| seg.get(k)[..n as usize].to_vec())
                .collect()
        })
        .expect("readback")
}

fn as_vec<T: Pod>(bytes: &[u8]) -> Vec<T> {
    let n = std::mem::size_of::<T>();
    bytes.chunks_exact(n).map(pod_read_unaligned).collect()
}

fn assert_close(label: &str, what: &str, cpu: &[f32], gpu: &[f32], tol: f32) {
    assert_eq!(cpu.len(), gpu.len(), "{label}: {what} length");
    let (worst, at) = cpu
        .iter()
        .zip(gpu)
        .enumerate()
        .map(|(i, (c, g))| ((c - g).abs(), i))
        .fold((0.0f32, 0), |a, b| if b.0 > a.0 { b } else { a });
    assert!(
        worst <= tol,
        "{label}: {what}[{at}]: cpu {} gpu {} (tolerance {tol})",
        cpu[at],
        gpu[at]
    );
}

#[test]
fn preprocess_images_equal_the_cpu() {
    if !gpu_available("stage_preprocess") {
        return;
    }
    for (case, cal, frames) in stage_cases() {
        let mut gpu = GpuPipeline::new(&cal).expect("GPU pipeline");
        let mut cpu = CpuPipeline::new(&cal);
        let p = &cal.params;
        let n = p.width as u64 * p.height as u64 * 4;
        for (k, f) in frames.iter().enumerate() {
            let label = format!("{case} frame {k}");
            gpu.run_stage_prefix(f.as_raw(), &cal.reference, Stage::Preprocess)
                .expect("GPU preprocess");
            crate::cpu::preprocess::preprocess(p, &cal.weights, f.as_raw(), &mut cpu.pre);
            let b = &gpu.pre.bound[0];
            let got = read_back(
                gpu.context(),
                &[
                    (b.buffer("intensity_sum"), n),
                    (b.buffer("row_sum"), n),
                    (b.buffer("darkness"), n),
                    (b.buffer("row_smooth"), n),
                    (b.buffer("smoothed"), n),
                ],
            );
            // Integer sums are exact on both sides.
            assert!(
                as_vec::<u32>(&got[0]) == cpu.pre.intensity_sum,
                "{label}: intensity sums"
            );
            assert!(
                as_vec::<u32>(&got[1]) == cpu.pre.row_sum,
                "{label}: row sums"
            );
            let darkness = as_vec::<f32>(&got[2]);
            assert_close(&label, "darkness", &cpu.pre.darkness, &darkness, IMAGE_TOL);
            let row_smooth = as_vec::<f32>(&got[3]);
            assert_close(
                &label,
                "row_smooth",
                &cpu.pre.row_smooth,
                &row_smooth,
                IMAGE_TOL,
            );
            let smoothed = as_vec::<f32>(&got[4]);
            assert_close(&label, "smoothed", &cpu.pre.smooth, &smoothed, IMAGE_TOL);
            assert!(
                cpu.pre.smooth.iter().any(|&v| v > p.peak_threshold),
                "{label}: the frame has dots"
            );
        }
    }
}

/// The detect stage's counts, candidate list and dots of the last GPU frame.
fn gpu_detect(gpu: &GpuPipeline, cal: &Calibration) -> (DetectCounts, Vec<u32>, Vec<Dot>) {
    let cap = cal.params.dot_capacity as u64;
    let b = &gpu.det.bound;
    let got = read_back(
        gpu.context(),
        &[
            (
                b.buffer("counts"),
                std::mem::size_of::<DetectCounts>() as u64,
            ),
            (b.buffer("candidates"), cap * 4),
            (b.buffer("dots"), cap * std::mem::size_of::<Dot>() as u64),
        ],
    );
    let counts: DetectCounts = pod_read_unaligned(&got[0]);
    let kept = counts.kept as usize;
    let candidates = as_vec::<u32>(&got[1])[..kept].to_vec();
    let dots = as_vec::<Dot>(&got[2])[..kept].to_vec();
    (counts, candidates, dots)
}

fn assert_detect_equal(label: &str, cal: &Calibration, gpu: &GpuPipeline, cpu: &CpuPipeline) {
    let (counts, candidates, dots) = gpu_detect(gpu, cal);
    let found = cpu.candidates.len() as u32;
    let cap = cal.params.dot_capacity;
    assert_eq!(counts.kept, found.min(cap), "{label}: kept");
    assert!(
        candidates == cpu.candidates,
        "{label}: candidate list (raster order) differs"
    );
    assert_eq!(dots.len(), cpu.dots.len(), "{label}: dots");
    for (i, (c, g)) in cpu.dots.iter().zip(&dots).enumerate() {
        assert_eq!(
            c.contrast > 0.0,
            g.contrast > 0.0,
            "{label}: dot {i} accepted"
        );
        assert_eq!(c.area, g.area, "{label}: dot {i} area");
        assert!(
            (c.x - g.x).abs() <= DOT_TOL_PX && (c.y - g.y).abs() <= DOT_TOL_PX,
            "{label}: dot {i}: cpu ({}, {}) gpu ({}, {})",
            c.x,
            c.y,
            g.x,
            g.y
        );
        assert!(
            (c.contrast - g.contrast).abs() <= IMAGE_TOL,
            "{label}: dot {i} contrast"
        );
    }
}

#[test]
fn detect_candidates_counts_and_dots_equal_the_cpu() {
    if !gpu_available("stage_detect") {
        return;
    }
    for (case, cal, frames) in stage_cases() {
        let mut gpu = GpuPipeline::new(&cal).expect("GPU pipeline");
        let mut cpu = CpuPipeline::new(&cal);
        let mut out = vec![MarkerOut::default(); cal.reference.len()];
        let mut t = StageTimings::default();
        for (k, f) in frames.iter().enumerate() {
            let label = format!("{case} frame {k}");
            gpu.run_stage_prefix(f.as_raw(), &cal.reference, Stage::Detect)
                .expect("GPU detect");
            let sums = cpu.run_frame(
                &cal,
                f.as_raw(),
                &cal.reference,
                &mut out,
                &mut ContactOut::default(),
                &mut t,
            );
            let (counts, _, _) = gpu_detect(&gpu, &cal);
            assert_eq!(
                (counts.found, counts.overflow),
                (sums.candidates, sums.dot_overflow),
                "{label}: found, overflow"
            );
            assert!(sums.dots_valid > 0, "{label}: no dots");
            assert_detect_equal(&label, &cal, &gpu, &cpu);
        }
    }
}

#[test]
fn detect_overflow_keeps_the_first_candidates_in_raster_order() {
    if !gpu_available("stage_detect_overflow") {
        return;
    }
    let (dir, mut cal) = gsmini_calibration();
    let f = load(&dir.join("frame_0120.png"));
    for cap in [1u32, 17, 40] {
        cal.params.dot_capacity = cap;
        let mut gpu = GpuPipeline::new(&cal).expect("GPU pipeline");
        let mut cpu = CpuPipeline::new(&cal);
        let mut out = vec![MarkerOut::default(); cal.reference.len()];
        let sums = cpu.run_frame(
            &cal,
            f.as_raw(),
            &cal.reference,
            &mut out,
            &mut ContactOut::default(),
            &mut StageTimings::default(),
        );
        gpu.run_stage_prefix(f.as_raw(), &cal.reference, Stage::Detect)
            .expect("GPU detect");
        let (counts, _, _) = gpu_detect(&gpu, &cal);
        assert!(counts.found > cap, "cap {cap}: only {} found", counts.found);
        assert_eq!(
            (counts.found, counts.kept, counts.overflow),
            (sums.candidates, cap, sums.candidates - cap),
            "cap {cap}"
        );
        assert_detect_equal(&format!("capacity {cap}"), &cal, &gpu, &cpu);
    }
}

#[test]
fn match_assignment_and_pass_2_predictions_equal_the_cpu() {
    if !gpu_available("stage_match") {
        return;
    }
    for (case, cal, frames) in stage_cases() {
        let mut gpu = GpuPipeline::new(&cal).expect("GPU pipeline");
        let mut cpu = CpuPipeline::new(&cal);
        let m = cal.reference.len() as u64;
        let mut out = vec![MarkerOut::default(); cal.reference.len()];
        let mut t = StageTimings::default();
        for (k, f) in frames.iter().enumerate() {
            let label = format!("{case} frame {k}");
            gpu.run_stage_prefix(f.as_raw(), &cal.reference, Stage::Match)
                .expect("GPU match");
            cpu.run_frame(
                &cal,
                f.as_raw(),
                &cal.reference,
                &mut out,
                &mut ContactOut::default(),
                &mut t,
            );
            let b = &gpu.mat.bound[0];
            let got = read_back(
                gpu.context(),
                &[
                    (b.buffer("assign"), m * 4),
                    (b.buffer("pred2"), m * 8),
                    (b.buffer("affine"), std::mem::size_of::<Affine>() as u64),
                ],
            );
            let assign = as_vec::<u32>(&got[0]);
            assert!(assign == cpu.matching.assign, "{label}: assignment differs");
            assert!(
                assign.iter().any(|&j| j != crate::params::NONE),
                "{label}: nothing matched"
            );
            let affine: Affine = pod_read_unaligned(&got[2]);
            let want = cpu.matching.affine;
            assert_eq!(affine.pairs, want.pairs, "{label}: affine pairs");
            assert_close(&label, "affine A", &want.a, &affine.a, 1e-4);
            assert_close(&label, "affine b", &want.b, &affine.b, 1e-2);
            let pred2: &[f32] = cast_slice(&cpu.matching.pred2);
            assert_close(&label, "pred2", pred2, &as_vec::<f32>(&got[1]), 1e-2);
        }
    }
}

fn run_both(
    cal: &Calibration,
    rgb: &[u8],
) -> ((FrameSums, Vec<MarkerOut>), (FrameSums, Vec<MarkerOut>)) {
    let m = cal.reference.len();
    let mut cpu = CpuPipeline::new(cal);
    let mut gpu = GpuPipeline::new(cal).expect("GPU pipeline");
    let mut t = StageTimings::default();
    let (mut co, mut go) = (vec![MarkerOut::default(); m], vec![MarkerOut::default(); m]);
    let cs = cpu.run_frame(
        cal,
        rgb,
        &cal.reference,
        &mut co,
        &mut ContactOut::default(),
        &mut t,
    );
    let gs = gpu.run(rgb, &cal.reference, &mut go).expect("GPU frame");
    ((cs, co), (gs, go))
}

fn assert_outputs_equal(
    label: &str,
    c: &(FrameSums, Vec<MarkerOut>),
    g: &(FrameSums, Vec<MarkerOut>),
) {
    let (cs, gs) = (&c.0, &g.0);
    assert_eq!(
        (
            cs.candidates,
            cs.dots_valid,
            cs.dot_overflow,
            cs.matched,
            cs.inferred,
            cs.field_valid
        ),
        (
            gs.candidates,
            gs.dots_valid,
            gs.dot_overflow,
            gs.matched,
            gs.inferred,
            gs.field_valid
        ),
        "{label}: counts"
    );
    for (a, b, what) in [
        (cs.mean_ux, gs.mean_ux, "mean_ux"),
        (cs.mean_uy, gs.mean_uy, "mean_uy"),
        (cs.mean_curl, gs.mean_curl, "mean_curl"),
        (cs.mean_divergence, gs.mean_divergence, "mean_divergence"),
    ] {
        assert!((a - b).abs() <= MEAN_TOL, "{label}: {what} cpu {a} gpu {b}");
    }
    for (i, (a, b)) in c.1.iter().zip(&g.1).enumerate() {
        assert_eq!(
            (a.dot, a.state, a.field_valid),
            (b.dot, b.state, b.field_valid),
            "{label}: marker {i}"
        );
        // Working px here; the input-px tolerance over the largest downscale used (2) is safe.
        assert!(
            (a.x - b.x).abs() <= POSITION_TOL_PX / 2.0
                && (a.y - b.y).abs() <= POSITION_TOL_PX / 2.0,
            "{label}: marker {i}: cpu ({}, {}) gpu ({}, {})",
            a.x,
            a.y,
            b.x,
            b.y
        );
        for k in 0..4 {
            assert!(
                (a.grad[k] - b.grad[k]).abs() <= FIELD_TOL,
                "{label}: marker {i} grad {k}"
            );
        }
        assert!(
            (a.curl - b.curl).abs() <= FIELD_TOL,
            "{label}: marker {i} curl"
        );
        assert!(
            (a.divergence - b.divergence).abs() <= FIELD_TOL,
            "{label}: marker {i} div"
        );
    }
}

#[test]
fn marker_outputs_and_dot_indices_equal_the_cpu() {
    if !gpu_available("pipeline_outputs") {
        return;
    }
    let (dir, cal) = gsmini_calibration();
    for name in [
        "frame_0000.png",
        "frame_0090.png",
        "frame_0140.png",
        "frame_0190.png",
    ] {
        let f = load(&dir.join(name));
        let (c, g) = run_both(&cal, f.as_raw());
        assert_eq!(c.0.dot_overflow, 0);
        assert!(c.0.matched > 0);
        assert_outputs_equal(name, &c, &g);
    }
}

#[test]
fn overflow_keeps_the_first_candidates_in_raster_order_and_counts_the_rest() {
    if !gpu_available("pipeline_overflow") {
        return;
    }
    let (dir, mut cal) = gsmini_calibration();
    let f = load(&dir.join("frame_0120.png"));
    for cap in [1u32, 17, 40] {
        cal.params.dot_capacity = cap;
        let (c, g) = run_both(&cal, f.as_raw());
        assert!(
            c.0.candidates > cap,
            "cap {cap}: only {} candidates",
            c.0.candidates
        );
        assert_eq!(c.0.dot_overflow, c.0.candidates - cap, "cap {cap}");
        assert_outputs_equal(&format!("capacity {cap}"), &c, &g);
    }
}

#[test]
fn frames_in_flight_give_the_same_results_as_one_at_a_time() {
    if !gpu_available("pipeline_in_flight") {
        return;
    }
    let (dir, cal) = gsmini_calibration();
    let frames: Vec<_> = [
        "frame_0090.png",
        "frame_0120.png",
        "frame_0160.png",
        "frame_0200.png",
    ]
    .iter()
    .map(|n| load(&dir.join(n)))
    .collect();
    let m = cal.reference.len();
    let mut cpu = CpuPipeline::new(&cal);
    let mut gpu = GpuPipeline::new(&cal).expect("GPU pipeline");
    let mut t = StageTimings::default();
    // Three frames in flight at once, read oldest first, then a fourth in a reused slot.
    let mut pending = std::collections::VecDeque::new();
    let mut results = Vec::new();
    for (k, f) in frames.iter().enumerate() {
        if pending.len() == FRAMES_IN_FLIGHT {
            let mut out = vec![MarkerOut::default(); m];
            let sums = gpu
                .read_frame(pending.pop_front().unwrap(), &mut out)
                .unwrap();
            results.push((sums, out));
        }
        let slot = k % FRAMES_IN_FLIGHT;
        pending.push_back(gpu.submit_frame(f.as_raw(), &cal.reference, slot).unwrap());
    }
    while let Some(p) = pending.pop_front() {
        let mut out = vec![MarkerOut::default(); m];
        let sums = gpu.read_frame(p, &mut out).unwrap();
        results.push((sums, out));
    }
    assert_eq!(results.len(), frames.len());
    for (k, (f, g)) in frames.iter().zip(&results).enumerate() {
        let mut co = vec![MarkerOut::default(); m];
        let cs = cpu.run_frame(
            &cal,
            f.as_raw(),
            &cal.reference,
            &mut co,
            &mut ContactOut::default(),
            &mut t,
        );
        assert_outputs_equal(&format!("in-flight frame {k}"), &(cs, co), g);
    }
}

#[test]
fn wrong_sizes_are_errors_not_panics() {
    if !gpu_available("pipeline_sizes") {
        return;
    }
    let (dir, cal) = gsmini_calibration();
    let f = load(&dir.join("frame_0000.png"));
    let m = cal.reference.len();
    let mut gpu = GpuPipeline::new(&cal).expect("GPU pipeline");
    let mut out = vec![MarkerOut::default(); m];
    let raw = f.as_raw();
    assert!(gpu
        .run(&raw[..raw.len() - 3], &cal.reference, &mut out)
        .is_err());
    assert!(gpu.run(raw, &cal.reference[1..], &mut out).is_err());
    assert!(gpu.run(raw, &cal.reference, &mut out[1..]).is_err());
    assert!(gpu
        .submit_frame(raw, &cal.reference, FRAMES_IN_FLIGHT)
        .is_err());
    assert!(gpu
        .run_stage_prefix(&raw[3..], &cal.reference, Stage::Detect)
        .is_err());
    // The pipeline still runs a good frame.
    assert!(gpu.run(raw, &cal.reference, &mut out).unwrap().matched > 0);
}

/// The tracker's second try on the GPU: matching the last frame again from other predictions
/// (only the match, field and reduce passes, on the dots still on the GPU) equals running that
/// frame from them, bit for bit, and the CPU's rematch within the GPU tolerances.
#[test]
fn a_rematch_equals_a_full_run_from_the_same_predictions() {
    if !gpu_available("rematch") {
        return;
    }
    for (case, cal, frames) in stage_cases() {
        let mut gpu = GpuPipeline::new(&cal).expect("GPU pipeline");
        let mut cpu = CpuPipeline::new(&cal);
        let n = cal.reference.len();
        // Predictions a quarter spacing off: the first match, as after a bad frame.
        let shift = 0.25 * cal.params.spacing;
        let off: Vec<[f32; 2]> = cal.reference.iter().map(|r| [r[0] + shift, r[1]]).collect();
        let mut t = StageTimings::default();
        for (k, f) in frames.iter().enumerate() {
            let label = format!("{case} frame {k}");
            let mut first = vec![MarkerOut::default(); n];
            gpu.run(f.as_raw(), &off, &mut first).expect("GPU run");
            let mut again = vec![MarkerOut::default(); n];
            let sums = gpu
                .rematch(&cal.reference, &mut again)
                .expect("GPU rematch");
            let mut full = vec![MarkerOut::default(); n];
            let want = gpu
                .run(f.as_raw(), &cal.reference, &mut full)
                .expect("GPU run");
            // Bytes, so that NaN fields (a missing marker's) compare too.
            assert!(
                bytemuck::bytes_of(&sums) == bytemuck::bytes_of(&want),
                "{label}: sums {sums:?} != {want:?}"
            );
            assert!(
                cast_slice::<MarkerOut, u8>(&again) == cast_slice::<MarkerOut, u8>(&full),
                "{label}: markers"
            );
            cpu.run_frame(
                &cal,
                f.as_raw(),
                &off,
                &mut first,
                &mut ContactOut::default(),
                &mut t,
            );
            let mut on_cpu = vec![MarkerOut::default(); n];
            let cpu_sums = crate::backend::Backend::rematch(
                &mut cpu,
                &cal,
                f.as_raw(),
                &cal.reference,
                &mut on_cpu,
                &mut t,
            )
            .expect("CPU rematch");
            assert_eq!(
                cpu_sums.matched, sums.matched,
                "{label}: matched on CPU and GPU"
            );
            for (c, g) in on_cpu.iter().zip(&again) {
                assert!(
                    (c.x - g.x).abs() <= POSITION_TOL_PX && (c.y - g.y).abs() <= POSITION_TOL_PX,
                    "{label}: CPU ({}, {}) GPU ({}, {})",
                    c.x,
                    c.y,
                    g.x,
                    g.y
                );
            }
        }
    }
    // Wrong sizes are refused, not read past.
    let (_, cal, _) = stage_cases().remove(0);
    let mut gpu = GpuPipeline::new(&cal).expect("GPU pipeline");
    let mut out = vec![MarkerOut::default(); cal.reference.len()];
    assert!(gpu.rematch(&cal.reference[1..], &mut out).is_err());
}

/// The GPU factory turns shader and buffer errors into one-line `TacflowError::Gpu` errors
/// (moved from `tests/it/gpu_backend.rs`: the factory is the crate's own).
#[test]
fn shader_and_buffer_errors_become_plain_gpu_errors() {
    let test = "gpu_errors";
    if !gpu_available(test) {
        return;
    }
    let ctx = GpuContext::new().expect("context");
    let bad = ctx.scoped("compiling a broken shader", || {
        ctx.create_shader_module("broken", "fn broken( {")
    });
    match bad {
        Err(TacflowError::Gpu(msg)) => {
            assert!(msg.starts_with("compiling a broken shader: "), "{msg}");
            assert!(!msg.contains('\n'), "one-line message: {msg}");
        }
        Err(e) => panic!("wrong error {e}"),
        Ok(_) => panic!("a broken shader was accepted"),
    }
    let huge = ctx.scoped("a 1 TiB buffer", || {
        ctx.create_buffer("huge", 1 << 40, wgpu::BufferUsages::STORAGE)
    });
    assert!(matches!(huge, Err(TacflowError::Gpu(_))), "{huge:?}");
    // The context still works after captured errors.
    ctx.scoped("a small buffer", || {
        ctx.create_buffer("small", 16, wgpu::BufferUsages::STORAGE)
    })
    .expect("small buffer after errors");
}

/// A destroyed device gives an error, not a panic (moved from `tests/it/gpu_backend.rs`: the
/// device is the crate's own).
#[test]
fn a_lost_device_is_a_clean_error_not_a_panic() {
    let test = "device_lost";
    if !gpu_available(test) {
        return;
    }
    let reference = load(&samples_dir().join("gsmini-press-slide/frame_0000.png"));
    let cal = calibrate(&reference);
    let mut gpu = GpuPipeline::new(&cal).expect("GPU pipeline");
    let mut out = vec![MarkerOut::default(); cal.reference.len()];
    gpu.run(reference.as_raw(), &cal.reference, &mut out)
        .expect("frame before the loss");
    gpu.context().device.destroy();
    let r = gpu.run(reference.as_raw(), &cal.reference, &mut out);
    match r {
        Err(TacflowError::Gpu(msg)) | Err(TacflowError::Readback(msg)) => {
            eprintln!("{test}: {msg}");
            assert!(!msg.is_empty() && !msg.contains('\n'), "{msg:?}");
        }
        other => panic!("a frame on a destroyed device gave {other:?}"),
    }
}

/// The contact stage on both backends: the same cell states' outcome (the packed mask), the
/// same integer moment sums and counts, the shading sum within rounding (a tree sum on the GPU,
/// a sequential one here). Real frames with and without contact and the odd-sized gel.
#[test]
fn contact_masks_and_moments_equal_the_cpu() {
    if !gpu_available("contact_stage") {
        return;
    }
    use crate::backend::Backend;
    let mut in_contact = 0;
    for (label, cal, frames) in stage_cases() {
        let m = cal.reference.len();
        let mut cpu = CpuPipeline::new(&cal);
        let mut gpu = GpuPipeline::new(&cal).expect("GPU pipeline");
        for (k, f) in frames.iter().enumerate() {
            let label = format!("{label} frame {k}");
            let mut t = StageTimings::default();
            let (mut co, mut go) = (vec![MarkerOut::default(); m], vec![MarkerOut::default(); m]);
            let (mut cc, mut gc) = (ContactOut::default(), ContactOut::default());
            Backend::run(
                &mut cpu,
                &cal,
                f.as_raw(),
                &cal.reference,
                &mut co,
                &mut cc,
                &mut t,
            )
            .expect("CPU frame");
            Backend::run(
                &mut gpu,
                &cal,
                f.as_raw(),
                &cal.reference,
                &mut go,
                &mut gc,
                &mut t,
            )
            .expect("GPU frame");
            assert_eq!(
                cc.mask.len(),
                cal.contact.params.mask_words as usize,
                "{label}: mask words"
            );
            assert!(cc.mask == gc.mask, "{label}: masks differ");
            let (a, b) = (cc.sums, gc.sums);
            let ints = |s: &crate::params::ContactSums| {
                [
                    s.cells, s.sum_x, s.sum_y, s.sum_xx, s.sum_xy, s.sum_yy, s.measured, s.passed,
                    s.shaded,
                ]
            };
            assert_eq!(ints(&a), ints(&b), "{label}: contact sums");
            assert!(
                (a.shading_sum - b.shading_sum).abs() <= 1e-4 * a.shading_sum.abs().max(1.0),
                "{label}: shading sum cpu {} gpu {}",
                a.shading_sum,
                b.shading_sum
            );
            assert!(a.measured > 0, "{label}: no cell measured");
            in_contact += (a.cells > 0) as usize;
        }
    }
    // Frames 120 and 190 of the press and slide and the GelSlim press have a contact.
    assert!(in_contact >= 3, "{in_contact} frames with a contact mask");
}
