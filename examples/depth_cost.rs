//! The CPU cost of shape from shading on a 320 x 240 frame: calibrates on four rendered ball
//! presses, then times `DepthEstimator::process_into` on a held-out press.
//!
//! `cargo run --release --features depth --example depth_cost -- [FRAMES] [cpu|gpu]` prints the
//! median and minimum per frame (wall clock) on that backend (default `cpu`; `gpu` needs the
//! `gpu` feature and an adapter: the whole frame's lookup, fill and solve, its upload and its
//! readback are timed). For instruction counts on a shared machine, run it under
//! `valgrind --tool=callgrind` with two frame counts and take the difference per frame.

use std::sync::Arc;

use tacflow::{
    BackendChoice, DepthCalibration, DepthCalibrationConfig, DepthEstimator, Indenter, ShadedGel,
};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let frames: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(101);
    let backend = match std::env::args().nth(2).as_deref() {
        None | Some("cpu") => BackendChoice::Cpu,
        Some("gpu") => BackendChoice::Gpu,
        Some(other) => return Err(format!("backend {other:?}: give cpu or gpu").into()),
    };
    let g = ShadedGel::default();
    let ball = |c: [f64; 2], seed| {
        g.render(
            &Indenter::Sphere {
                center_px: c,
                radius_mm: 2.0,
                depth_mm: 0.6,
            },
            seed,
        )
    };
    let reference = g.render(&Indenter::None, 0);
    let presses = vec![
        ball([80.0, 70.0], 1),
        ball([240.0, 70.0], 2),
        ball([80.0, 170.0], 3),
        ball([240.0, 170.0], 4),
    ];
    let (cal, _) = DepthCalibration::from_presses(
        &reference,
        &presses,
        &DepthCalibrationConfig::new(4.0, g.mm_per_px),
    )?;
    let mut est = DepthEstimator::new(Arc::new(cal), backend)?;
    let frame = ball([160.0, 120.0], 5);
    let mut out = est.process(&frame)?;
    let mut ms = Vec::with_capacity(frames);
    for _ in 0..frames {
        let t = std::time::Instant::now();
        est.process_into(&frame, &mut out)?;
        ms.push(t.elapsed().as_secs_f64() * 1e3);
    }
    ms.sort_by(f64::total_cmp);
    if let (Some(min), Some(median)) = (ms.first(), ms.get(ms.len() / 2)) {
        println!(
            "depth, {:?}, 320x240: {frames} frames, median {median:.3} ms, min {min:.3} ms, max height {:.3} mm",
            out.backend,
            out.max_height_mm
        );
    }
    Ok(())
}
