//! Stage-level equality of [`tacflow::GpuPipeline`] and [`tacflow::cpu::CpuPipeline`] on the
//! same predictions: the raw FrameSums and MarkerOut arrays, including each marker's dot index
//! (which checks that the GPU dot list has the CPU's raster order), and the overflow path.

use tacflow_test_support as gpu_common;

use gpu_common::*;
use tacflow::backend::CpuPipeline;
use tacflow::params::{FrameSums, MarkerOut};
use tacflow::{Calibration, CalibrationConfig, GpuPipeline, StageTimings};

/// The gsmini sample folder and the calibration on its first frame.
fn gsmini_calibration() -> (std::path::PathBuf, Calibration) {
    let dir = samples_dir().join("gsmini-press-slide");
    let reference = load(&dir.join("frame_0000.png"));
    let cal = Calibration::from_reference(
        reference.width(),
        reference.height(),
        reference.as_raw(),
        &CalibrationConfig::default(),
    )
    .unwrap();
    (dir, cal)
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
    let cs = cpu.run_frame(cal, rgb, &cal.reference, &mut co, &mut t);
    let gs = gpu
        .run(cal, rgb, &cal.reference, &mut go, &mut t)
        .expect("GPU frame");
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
    let test = "pipeline_outputs";
    if !gpu_available(test) {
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
    let test = "pipeline_overflow";
    if !gpu_available(test) {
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
    let test = "pipeline_in_flight";
    if !gpu_available(test) {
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
        if pending.len() == tacflow::gpu::FRAMES_IN_FLIGHT {
            let mut out = vec![MarkerOut::default(); m];
            let sums = gpu
                .read_frame(pending.pop_front().unwrap(), &mut out)
                .unwrap();
            results.push((sums, out));
        }
        let slot = k % tacflow::gpu::FRAMES_IN_FLIGHT;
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
        let cs = cpu.run_frame(&cal, f.as_raw(), &cal.reference, &mut co, &mut t);
        assert_outputs_equal(&format!("in-flight frame {k}"), &(cs, co), g);
    }
}
