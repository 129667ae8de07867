//! Criterion benches: each CPU stage and the whole pipeline at the GelSight Mini SDK size
//! (320 x 240) and at the sensor's native size (3280 x 2464). Frames come from
//! `tacflow::synth::bench_frames` (real samples scaled, or the synthetic gel). Everything that is
//! made once per tracker (calibration, buffers, and for the GPU the device) is made outside the
//! timed loop; GPU timings include upload, submission and readback. CPU and GPU run side by side.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use tacflow_test_support as common;

use tacflow::cpu::{detect, match_dots, preprocess};
use tacflow::gpu::{GpuPipeline, GpuStage};
use tacflow::{BackendChoice, MarkerTracker, TactileFrame, TrackerConfig};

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
        let src = tacflow::synth::bench_frames(Some(&common::samples_dir()), w, h, 4)
            .expect("bench frames");
        let frame = &src.frames[1];
        let tracker = MarkerTracker::from_image(&src.reference, &TrackerConfig::default()).unwrap();
        let cal = tracker.calibration().clone();
        let p = cal.params;
        let mut g = c.benchmark_group(format!("cpu_stages_{w}x{h}"));
        g.sample_size(20);
        g.throughput(Throughput::Elements(1));
        let mut bufs = preprocess::PreprocessBuffers::new(&p);
        g.bench_function("preprocess", |b| {
            b.iter(|| preprocess::preprocess(&p, &cal.weights, frame.as_raw(), &mut bufs))
        });
        preprocess::preprocess(&p, &cal.weights, frame.as_raw(), &mut bufs);
        let mut cand = Vec::with_capacity(p.dot_capacity as usize);
        let mut dots = Vec::with_capacity(p.dot_capacity as usize);
        g.bench_function("detect", |b| {
            b.iter(|| {
                detect::find_candidates(&p, &bufs.smooth, &mut cand);
                detect::measure_dots(&p, &bufs.darkness, &bufs.smooth, &cand, &mut dots)
            })
        });
        let mut mb = match_dots::MatchBuffers::new(cal.reference.len(), p.dot_capacity as usize);
        g.bench_function("match_dots", |b| {
            b.iter(|| match_dots::match_dots(p.match_radius, &cal.reference, &dots, &mut mb))
        });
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
                        gpu.run_stage_prefix(frame.as_raw(), &cal.reference, last)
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
        let src = tacflow::synth::bench_frames(Some(&common::samples_dir()), w, h, 8)
            .expect("bench frames");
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

criterion_group!(benches, stages, whole_pipeline);
criterion_main!(benches);
