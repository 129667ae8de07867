//! Batches (`MarkerTracker::process_batch`, `GpuPipeline::run_batch`) give the results of
//! frame-by-frame processing: bit for bit on the GPU (the same dispatches on the same data),
//! within the usual CPU/GPU tolerances against the CPU twins. Real GelSight Mini and GelSlim
//! frames from the shared samples, and a synthetic gel whose frames are no multiple of the
//! workgroup or of 4 bytes. Without a GPU adapter these tests fail, unless
//! TACFLOW_ALLOW_NO_GPU=1 (loud skip, see `tacflow_test_support::gpu_available`).

use std::sync::Arc;

use tacflow::{
    BackendChoice, GpuContext, MarkerTracker, RgbImage, StageTimings, TactileFrame, TrackerConfig,
};
use tacflow::{FrameSums, MarkerOut};
use tacflow::{GpuPipeline, FRAMES_IN_FLIGHT};
use tacflow_test_support::{self as common, assert_equal, config, gpu_available, load};

/// A result without its wall times: what must be equal between a batch and single frames.
fn untimed(f: &TactileFrame) -> TactileFrame {
    TactileFrame {
        timings: StageTimings::default(),
        ..f.clone()
    }
}

/// GelSight Mini frames of the press-and-slide sequence: the reference and 11 frames across it.
fn gsmini_frames() -> (RgbImage, Vec<RgbImage>) {
    let frames = [1usize, 30, 60, 80, 100, 120, 140, 160, 180, 200, 215]
        .iter()
        .map(|&i| load(&common::gsmini(i)))
        .collect();
    (load(&common::gsmini(0)), frames)
}

/// The odd-sized synthetic gel (`tacflow_test_support::odd_size_gel`) pressed, twisted and slid
/// over 9 frames.
fn synthetic_frames() -> (RgbImage, Vec<RgbImage>) {
    common::press_twist_slide_frames(&common::odd_size_gel(), 9, 9)
}

/// GelSlim ball-press frames (a second sensor, 4 frames and the reference itself).
fn gelslim_frames() -> (RgbImage, Vec<RgbImage>) {
    let reference = load(&common::gelslim_ref());
    let mut frames: Vec<RgbImage> = common::gelslim_samples()
        .iter()
        .take(4)
        .map(|p| load(p))
        .collect();
    frames.push(reference.clone());
    (reference, frames)
}

fn cases() -> Vec<(&'static str, RgbImage, Vec<RgbImage>)> {
    let (r1, f1) = gsmini_frames();
    let (r2, f2) = synthetic_frames();
    let (r3, f3) = gelslim_frames();
    vec![
        ("gsmini", r1, f1),
        ("synthetic", r2, f2),
        ("gelslim", r3, f3),
    ]
}

/// `frames` through `process_batch` in batches of `batch` and through `process_into` one by
/// one, on two trackers of `config`: the results must be equal (timings aside).
fn assert_batch_equals_single(
    label: &str,
    reference: &RgbImage,
    frames: &[RgbImage],
    config: &TrackerConfig,
    batch: usize,
) -> Vec<TactileFrame> {
    let (w, h) = reference.dimensions();
    let mut single = MarkerTracker::from_image(reference, config).expect("tracker");
    let mut batched = MarkerTracker::from_image(reference, config).expect("tracker");
    let mut one = TactileFrame::default();
    let mut got = Vec::new();
    let mut all = Vec::new();
    for chunk in frames.chunks(batch) {
        batched
            .process_batch(w, h, chunk, &mut got)
            .unwrap_or_else(|e| panic!("{label}: batch: {e}"));
        assert_eq!(got.len(), chunk.len(), "{label}: one result per frame");
        for (f, g) in chunk.iter().zip(&got) {
            single
                .process_into(w, h, f.as_raw(), &mut one)
                .unwrap_or_else(|e| panic!("{label}: single: {e}"));
            assert_eq!(
                untimed(g),
                untimed(&one),
                "{label}: frame {} of a batch of {batch} differs from frame-by-frame",
                one.index
            );
            assert!(g.timings.total_ms > 0.0, "{label}: the batch was timed");
            all.push(g.clone());
        }
    }
    all
}

#[test]
fn gpu_lone_frame_batches_equal_frame_by_frame_and_the_cpu() {
    if !gpu_available("gpu_lone_frame_batches") {
        return;
    }
    for (case, reference, frames) in cases() {
        let lone = config(BackendChoice::Gpu, false);
        let mut matched = 0;
        for batch in [1, 4, frames.len()] {
            let label = format!("{case}, batches of {batch}");
            let got = assert_batch_equals_single(&label, &reference, &frames, &lone, batch);
            // And the CPU twins agree with the batch, within the CPU/GPU tolerances.
            let mut cpu = MarkerTracker::from_image(&reference, &config(BackendChoice::Cpu, false))
                .expect("CPU tracker");
            for (f, g) in frames.iter().zip(&got) {
                let c = cpu.process(f).expect("CPU frame");
                assert_equal("gpu_batch", &label, f, &c, g);
                matched += g.matched;
            }
        }
        assert!(matched > 0, "{case}: the frames were really tracked");
    }
}

#[test]
fn gpu_sequence_batches_equal_frame_by_frame() {
    if !gpu_available("gpu_sequence_batches") {
        return;
    }
    for (case, reference, frames) in cases() {
        let seq = config(BackendChoice::Gpu, true);
        let got = assert_batch_equals_single(case, &reference, &frames, &seq, 4);
        assert!(got.iter().any(|g| g.matched > 0), "{case}: tracked");
    }
}

#[test]
fn cpu_batches_equal_frame_by_frame() {
    let (reference, frames) = gsmini_frames();
    for track_sequence in [false, true] {
        let cfg = config(BackendChoice::Cpu, track_sequence);
        let label = format!("cpu, track_sequence {track_sequence}");
        assert_batch_equals_single(&label, &reference, &frames, &cfg, 5);
    }
}

/// More frames than the pipeline's batch slots: the batch is split into several submissions,
/// with per-frame predictions, and equals one frame at a time bit for bit.
#[test]
fn pipeline_batches_beyond_the_capacity_equal_single_frames() {
    if !gpu_available("pipeline_batches_beyond_capacity") {
        return;
    }
    let (reference, frames) = gsmini_frames();
    let tracker = MarkerTracker::from_image(&reference, &TrackerConfig::default()).unwrap();
    let cal = tracker.calibration().clone();
    let m = cal.reference().len();
    let ctx = Arc::new(GpuContext::new().expect("GPU"));
    let mut gpu = GpuPipeline::with_batch_capacity(ctx, &cal, 3).expect("pipeline");
    assert_eq!(gpu.batch_capacity(), 3);
    // Per-frame predictions: the reference shifted by a different sub-pixel amount per frame.
    let pred: Vec<[f32; 2]> = (0..frames.len())
        .flat_map(|k| {
            let d = 0.3 * k as f32;
            cal.reference().iter().map(move |r| [r[0] + d, r[1] - d])
        })
        .collect();
    let mut out = vec![MarkerOut::default(); frames.len() * m];
    let mut sums = vec![FrameSums::default(); frames.len()];
    gpu.run_batch(&frames, &pred, &mut out, &mut sums)
        .expect("batch");
    let mut one = vec![MarkerOut::default(); m];
    for (k, f) in frames.iter().enumerate() {
        let s = gpu
            .run(f.as_raw(), &pred[k * m..(k + 1) * m], &mut one)
            .expect("frame");
        assert_eq!(s, sums[k], "frame {k}: sums");
        assert!(one == out[k * m..(k + 1) * m], "frame {k}: markers");
        assert!(s.matched > 0, "frame {k}: matched");
    }
    // Two batches in flight at once, read in order, equal the same frames run one by one.
    let shared = cal.reference();
    let a = gpu.submit_batch(&frames[..3], shared, 0).unwrap();
    let b = gpu
        .submit_batch(&frames[3..5], shared, 1 % FRAMES_IN_FLIGHT)
        .unwrap();
    assert_eq!((a.frames(), b.frames()), (3, 2));
    let mut out_a = vec![MarkerOut::default(); 3 * m];
    let mut sums_a = vec![FrameSums::default(); 3];
    let mut out_b = vec![MarkerOut::default(); 2 * m];
    let mut sums_b = vec![FrameSums::default(); 2];
    gpu.read_batch(a, &mut out_a, &mut sums_a).unwrap();
    gpu.read_batch(b, &mut out_b, &mut sums_b).unwrap();
    for (k, f) in frames[..5].iter().enumerate() {
        let s = gpu.run(f.as_raw(), shared, &mut one).unwrap();
        let (o, ss) = if k < 3 {
            (&out_a[k * m..(k + 1) * m], sums_a[k])
        } else {
            (&out_b[(k - 3) * m..(k - 2) * m], sums_b[k - 3])
        };
        assert_eq!(s, ss, "in-flight frame {k}: sums");
        assert!(one == o, "in-flight frame {k}: markers");
    }
}

#[test]
fn bad_batches_are_errors_and_change_nothing() {
    if !gpu_available("bad_batches") {
        return;
    }
    let (reference, frames) = gsmini_frames();
    let (w, h) = reference.dimensions();
    let mut tracker =
        MarkerTracker::from_image(&reference, &config(BackendChoice::Gpu, false)).unwrap();
    let mut out = Vec::new();
    tracker.process_batch(w, h, &frames[..2], &mut out).unwrap();
    let before = out.clone();
    // One short frame in the batch: refused before anything runs.
    let mut bad: Vec<Vec<u8>> = frames[..3].iter().map(|f| f.as_raw().clone()).collect();
    let short = bad[1].len() - 3;
    bad[1].truncate(short);
    assert!(tracker.process_batch(w, h, &bad, &mut out).is_err());
    assert_eq!(out, before, "a refused batch leaves the output alone");
    assert!(tracker.process_batch(w + 1, h, &bad, &mut out).is_err());
    // The tracker goes on where it was: the next frame is index 2.
    tracker
        .process_batch(w, h, &frames[2..3], &mut out)
        .unwrap();
    assert_eq!((out.len(), out[0].index), (1, 2));
    // An empty batch is no error and gives no result.
    tracker
        .process_batch(w, h, &[] as &[Vec<u8>], &mut out)
        .unwrap();
    assert!(out.is_empty());
    // The pipeline refuses wrong shapes.
    let cal = tracker.calibration().clone();
    let m = cal.reference().len();
    let mut gpu = GpuPipeline::new(&cal).unwrap();
    let mut o = vec![MarkerOut::default(); 2 * m];
    let mut s = vec![FrameSums::default(); 2];
    assert!(gpu
        .run_batch(&frames[..2], &cal.reference()[1..], &mut o, &mut s)
        .is_err());
    assert!(gpu
        .run_batch(&frames[..2], cal.reference(), &mut o[1..], &mut s)
        .is_err());
    let too_many = vec![frames[0].clone(); gpu.batch_capacity() + 1];
    assert!(gpu.submit_batch(&too_many, cal.reference(), 0).is_err());
    assert!(gpu
        .submit_batch(&frames[..1], cal.reference(), FRAMES_IN_FLIGHT)
        .is_err());
    let a = gpu.submit_batch(&frames[..2], cal.reference(), 0).unwrap();
    let mut one = vec![MarkerOut::default(); m];
    assert!(gpu.read_frame(a, &mut one).is_err());
    // Still runs a good batch.
    gpu.run_batch(&frames[..2], cal.reference(), &mut o, &mut s)
        .unwrap();
    assert!(s.iter().all(|s| s.matched > 0));
}
