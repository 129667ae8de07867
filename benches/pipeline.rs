//! Criterion benches: each stage and the whole pipeline at the GelSight Mini SDK size
//! (320 x 240) and at the sensor's native size (3280 x 2464), through the public API only: a CPU
//! stage's time is the tracker's own per-stage timing, a GPU stage's the step between pipeline
//! prefixes. Frames come from
//! `tacflow_test_support::bench_frames` (real samples scaled, or the synthetic gel). Everything that is
//! made once per tracker (calibration, buffers, and for the GPU the device) is made outside the
//! timed loop; GPU timings include upload, submission and readback. CPU and GPU run side by side.
//! `batches` measures lone frames in batches of 1 to 32 at 320 x 240 (GPU: N frames, one
//! submission and one readback; CPU: `process_batch`, frame after frame): criterion's
//! elements/s are frames/s, and time per batch = fixed cost per submission + cost per frame * N.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use tacflow_test_support as common;

use std::time::Duration;

use tacflow::{BackendChoice, MarkerTracker, StageTimings, TactileFrame, TrackerConfig};
use tacflow::{GpuPipeline, GpuStage};

/// A GPU pipeline, or `None` (with a loud notice) when no adapter opens and
/// `TACFLOW_ALLOW_NO_GPU=1` says that is expected; otherwise no adapter is a failure.
fn gpu_pipeline(cal: &tacflow::Calibration) -> Option<GpuPipeline> {
    match GpuPipeline::new(cal) {
        Ok(g) => Some(g),
        Err(e) if std::env::var("TACFLOW_ALLOW_NO_GPU").as_deref() == Ok("1") => {
            eprintln!("\n*** NOTICE: GPU benches SKIPPED: {e} (TACFLOW_ALLOW_NO_GPU=1) ***\n");
            None
        }
        Err(e) => panic!("no GPU for the GPU benches: {e} (set TACFLOW_ALLOW_NO_GPU=1 to skip)"),
    }
}

const SIZES: [(u32, u32); 2] = [(320, 240), (3280, 2464)];

fn stages(c: &mut Criterion) {
    for (w, h) in SIZES {
        let src = common::bench_frames(w, h, 4);
        let frame = &src.frames[1];
        // Lone frames against the reference, as the stages see them in `tacflow bench`.
        let lone = TrackerConfig {
            track_sequence: false,
            ..TrackerConfig::default()
        };
        let mut tracker = MarkerTracker::from_image(&src.reference, &lone).unwrap();
        let cal = tracker.calibration().clone();
        let mut g = c.benchmark_group(format!("cpu_stages_{w}x{h}"));
        g.sample_size(20);
        g.throughput(Throughput::Elements(1));
        let mut out = TactileFrame::default();
        // Each CPU stage's own wall time as the tracker measures it (`StageTimings`), summed over
        // the iterations of whole frames.
        for (name, stage_ms) in [
            (
                "preprocess",
                (|t| t.preprocess_ms) as fn(&StageTimings) -> f64,
            ),
            ("detect", |t| t.detect_ms),
            ("match_dots", |t| t.match_ms),
            ("field_reduce", |t| t.field_ms),
        ] {
            g.bench_function(name, |b| {
                b.iter_custom(|iters| {
                    let mut total_ms = 0.0;
                    for _ in 0..iters {
                        tracker
                            .process_into(w, h, frame.as_raw(), &mut out)
                            .unwrap();
                        total_ms += stage_ms(&out.timings);
                    }
                    Duration::from_secs_f64(total_ms * 1e-3)
                })
            });
        }
        g.finish();

        // The GPU stages, each as the prefix of the pipeline that ends with it (upload,
        // submission and readback included); a stage's cost is the step between prefixes.
        if let Some(mut gpu) = gpu_pipeline(&cal) {
            let mut g = c.benchmark_group(format!("gpu_stage_prefixes_{w}x{h}"));
            g.sample_size(10);
            for (name, last) in [
                ("preprocess", GpuStage::Preprocess),
                ("to_detect", GpuStage::Detect),
                ("to_match_dots", GpuStage::Match),
                ("to_reduce", GpuStage::Reduce),
            ] {
                g.bench_function(name, |b| {
                    b.iter(|| {
                        gpu.run_stage_prefix(frame.as_raw(), cal.reference(), last)
                            .unwrap()
                    })
                });
            }
            g.finish();
        }
    }
}

fn whole_pipeline(c: &mut Criterion) {
    let mut g = c.benchmark_group("pipeline");
    g.sample_size(20);
    for (w, h) in SIZES {
        let src = common::bench_frames(w, h, 8);
        let mut tracker =
            MarkerTracker::from_image(&src.reference, &TrackerConfig::default()).unwrap();
        let mut out = TactileFrame::default();
        let mut k = 0;
        g.throughput(Throughput::Elements(1));
        g.bench_with_input(
            BenchmarkId::new("cpu", format!("{w}x{h}")),
            &src,
            |b, src| {
                b.iter(|| {
                    k = (k + 1) % src.frames.len();
                    tracker
                        .process_into(w, h, src.frames[k].as_raw(), &mut out)
                        .unwrap();
                })
            },
        );
        // The same frames on the GPU backend; the device is made here, outside the timed loop.
        let cal = tracker.calibration().clone();
        if gpu_pipeline(&cal).is_some() {
            let config = TrackerConfig {
                backend: BackendChoice::Gpu,
                ..TrackerConfig::default()
            };
            let mut gpu = MarkerTracker::from_image(&src.reference, &config).unwrap();
            g.bench_with_input(
                BenchmarkId::new("gpu", format!("{w}x{h}")),
                &src,
                |b, src| {
                    b.iter(|| {
                        k = (k + 1) % src.frames.len();
                        gpu.process_into(w, h, src.frames[k].as_raw(), &mut out)
                            .unwrap();
                    })
                },
            );
        }
    }
    g.finish();
}

/// Batch sizes of the `batches` group.
const BATCHES: [usize; 6] = [1, 2, 4, 8, 16, 32];

fn batches(c: &mut Criterion) {
    let (w, h) = (320, 240);
    let src = common::bench_frames(w, h, 8);
    let lone = TrackerConfig {
        track_sequence: false,
        ..TrackerConfig::default()
    };
    let mut cpu = MarkerTracker::from_image(&src.reference, &lone).unwrap();
    let cal = cpu.calibration().clone();
    let m = cal.reference().len();
    // The device is made here, once, outside the timed loops.
    let ctx = gpu_pipeline(&cal).map(|g| g.context().clone());
    let mut g = c.benchmark_group(format!("batches_{w}x{h}"));
    g.sample_size(10);
    let mut out = Vec::new();
    for n in BATCHES {
        let frames: Vec<&[u8]> = src
            .frames
            .iter()
            .cycle()
            .take(n)
            .map(|f| f.as_raw().as_slice())
            .collect();
        g.throughput(Throughput::Elements(n as u64));
        g.bench_with_input(BenchmarkId::new("cpu", n), &frames, |b, frames| {
            b.iter(|| cpu.process_batch(w, h, frames, &mut out).unwrap())
        });
        if let Some(ctx) = &ctx {
            let mut gpu = GpuPipeline::with_batch_capacity(ctx.clone(), &cal, n).unwrap();
            let mut markers = vec![tacflow::MarkerOut::default(); n * m];
            let mut sums = vec![tacflow::FrameSums::default(); n];
            g.bench_with_input(BenchmarkId::new("gpu", n), &frames, |b, frames| {
                b.iter(|| {
                    gpu.run_batch(frames, cal.reference(), &mut markers, &mut sums)
                        .unwrap()
                })
            });
        }
    }
    g.finish();
}

// criterion_group! makes an undocumented `pub fn benches`: the group of the three benchmarks.
#[allow(missing_docs)]
mod group {
    use super::*;
    criterion_group!(benches, stages, whole_pipeline, batches);
}
use group::benches;
criterion_main!(benches);
