//! `tacflow bench`: headless throughput and latency of the whole pipeline and of each stage.

use std::fmt::Write as _;
use std::process::ExitCode;
use std::time::Instant;

use crate::bench_frames::{cpu_name, LatencyStats};
use anyhow::{bail, Context, Result};
use clap::Args;
use serde_json::json;
use tacflow::{bench_frames, BenchSamples};
use tacflow::{BackendChoice, SimdLevel, TactileFrame, TrackerConfig};

#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Backends to measure.
    #[arg(long, value_enum, default_value = "cpu")]
    backend: BenchBackend,
    /// Frame size, WxH (320x240 GelSight Mini SDK, 3280x2464 native); at most
    /// 3280x2464 = 8.1 Mpx in all.
    #[arg(long, default_value = "320x240")]
    size: String,
    /// Timed frames per backend (after a warm-up of 10), 1 to 100000.
    #[arg(long, default_value_t = 300)]
    frames: usize,
    /// Print one JSON object instead of a table.
    #[arg(long, conflicts_with = "markdown")]
    json: bool,
    /// Print the rows of the benchmark table of docs/benchmarks.md (size, backend, device,
    /// median, p99, frames/s).
    #[arg(long)]
    markdown: bool,
    /// GPU batch sizes to measure besides single frames, e.g. 1,2,4,8,16,32: lone frames
    /// against the reference, N frames per submission and readback; reports frames/s per size
    /// and the fit batch time = fixed + per_frame * N (1 to 256 each).
    #[arg(long, value_delimiter = ',')]
    batch: Vec<usize>,
    /// The widest vector instructions the CPU backend may use (`tacflow::with_simd_level`):
    /// portable, avx2 or avx512; default the widest this CPU has. Every level gives the same
    /// results bit for bit, so one machine times them all side by side.
    #[arg(long, value_enum)]
    simd: Option<SimdArg>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum SimdArg {
    Portable,
    Avx2,
    Avx512,
}

impl SimdArg {
    fn level(self) -> SimdLevel {
        match self {
            SimdArg::Portable => SimdLevel::Portable,
            SimdArg::Avx2 => SimdLevel::Avx2,
            SimdArg::Avx512 => SimdLevel::Avx512,
        }
    }
}

/// The name of a SIMD level, as `--simd` takes it and the reports print it.
fn simd_name(level: SimdLevel) -> &'static str {
    match level {
        SimdLevel::Portable => "portable",
        SimdLevel::Avx2 => "avx2",
        SimdLevel::Avx512 => "avx512",
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum BenchBackend {
    Cpu,
    Gpu,
    Both,
}

/// A validated benchmark configuration.
struct BenchConfig {
    width: u32,
    height: u32,
    frames: usize,
    backends: Vec<BackendChoice>,
    json: bool,
    markdown: bool,
    batches: Vec<usize>,
    /// The CPU backend's SIMD limit.
    simd: SimdLevel,
}

/// The largest batch `--batch` measures: 256 frames at 320 x 240 are 59 MB of uploads; the
/// fixed cost per submission is long amortised by then.
const MAX_BATCH: usize = 256;

/// Frame side limits, px: 8 px is the smallest frame the tracker calibrates on; 8192 px covers
/// the native GelSight Mini (3280x2464) with room to spare.
const SIDE_PX: std::ops::RangeInclusive<u32> = 8..=8192;
/// The most pixels per frame: the native GelSight Mini frame (3280x2464, 8.1 Mpx). The bench
/// keeps 16 such frames in memory (390 MB); a 16384x16384 frame would need 13 GB.
const MAX_PIXELS: u64 = 3280 * 2464;
/// The most timed frames: 100000 is minutes at the native size and keeps the latency series
/// (8 bytes a frame and stage) small; larger counts only add time.
const MAX_FRAMES: usize = 100_000;

fn parse_size(s: &str) -> Result<(u32, u32)> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .with_context(|| format!("--size {s}: expected WxH, e.g. 320x240"))?;
    let side = |v: &str| {
        v.trim()
            .parse::<u32>()
            .with_context(|| format!("--size {s}: {v:?} is not a whole number of px"))
    };
    let (w, h) = (side(w)?, side(h)?);
    if !SIDE_PX.contains(&w) || !SIDE_PX.contains(&h) {
        bail!(
            "--size {s}: each side must be {} to {} px",
            SIDE_PX.start(),
            SIDE_PX.end()
        );
    }
    if w as u64 * h as u64 > MAX_PIXELS {
        bail!(
            "--size {s}: {} px per frame, more than the {MAX_PIXELS} px (3280x2464, the native GelSight Mini) the bench allows",
            w as u64 * h as u64
        );
    }
    Ok((w, h))
}

impl TryFrom<BenchArgs> for BenchConfig {
    type Error = anyhow::Error;
    fn try_from(a: BenchArgs) -> Result<Self> {
        let (width, height) = parse_size(&a.size)?;
        if a.frames == 0 || a.frames > MAX_FRAMES {
            bail!("--frames {}: must be 1 to {MAX_FRAMES}", a.frames);
        }
        let backends = match a.backend {
            BenchBackend::Cpu => vec![BackendChoice::Cpu],
            BenchBackend::Gpu => vec![BackendChoice::Gpu],
            BenchBackend::Both => vec![BackendChoice::Cpu, BackendChoice::Gpu],
        };
        if let Some(&b) = a.batch.iter().find(|&&b| b == 0 || b > MAX_BATCH) {
            bail!("--batch {b}: each batch size must be 1 to {MAX_BATCH}");
        }
        if !a.batch.is_empty() && !backends.contains(&BackendChoice::Gpu) {
            bail!("--batch measures the GPU backend: add --backend gpu or --backend both");
        }
        let widest = tacflow::simd_level();
        let simd = a.simd.map_or(widest, SimdArg::level);
        if simd > widest {
            bail!(
                "--simd {}: this CPU has at most {}",
                simd_name(simd),
                simd_name(widest)
            );
        }
        Ok(Self {
            width,
            height,
            frames: a.frames,
            backends,
            json: a.json,
            markdown: a.markdown,
            batches: a.batch,
            simd,
        })
    }
}

/// Frames of the press and slide that a benchmark cycles through: enough to vary the marker
/// motion, few enough to stay in cache as a camera's frames would.
const BENCH_FRAMES: usize = 16;

pub fn run(a: BenchArgs) -> Result<ExitCode> {
    let cfg = BenchConfig::try_from(a)?;
    // The CPU backend's stages run on this thread: the limit holds for all of them.
    tacflow::with_simd_level(cfg.simd, || measure(&cfg))
}

fn measure(cfg: &BenchConfig) -> Result<ExitCode> {
    let simd = simd_name(tacflow::simd_level());
    let samples = crate::samples::samples_dir(None)?;
    let src = match samples.as_deref() {
        Some(dir) => {
            let load = |i: usize| tacflow_io::load_rgb(&crate::samples::gsmini_frame(dir, i));
            let samples = BenchSamples {
                load: &load,
                origin: dir
                    .join(crate::samples::GSMINI_SEQUENCE)
                    .display()
                    .to_string(),
            };
            bench_frames(Some(samples), cfg.width, cfg.height, BENCH_FRAMES)?
        }
        None => bench_frames::<tacflow_io::IoError>(None, cfg.width, cfg.height, BENCH_FRAMES)?,
    };
    let mut results = Vec::new();
    for &backend in &cfg.backends {
        let config = TrackerConfig {
            backend,
            ..TrackerConfig::default()
        };
        let mut tracker = crate::backend::open_tracker(
            &src.reference,
            "the benchmark's reference frame",
            &config,
        )?;
        let mut out = TactileFrame::default();
        let (w, h) = (cfg.width, cfg.height);
        for f in src.frames.iter().cycle().take(10) {
            tracker.process_into(w, h, f.as_raw(), &mut out)?;
        }
        let mut total = Vec::with_capacity(cfg.frames);
        // The whole frame less the contact stage (issue 28's, since 04528a1): the tracker's
        // time as measured before it (the host's contact analysis stays in).
        let mut without_contact = Vec::with_capacity(cfg.frames);
        let mut stages: [Vec<f64>; 5] = Default::default();
        let t0 = Instant::now();
        for f in src.frames.iter().cycle().take(cfg.frames) {
            let t = Instant::now();
            tracker.process_into(w, h, f.as_raw(), &mut out)?;
            total.push(t.elapsed().as_secs_f64() * 1e3);
            let s = out.timings;
            without_contact.push(total[total.len() - 1] - s.contact_ms);
            for (v, x) in stages.iter_mut().zip([
                s.preprocess_ms,
                s.detect_ms,
                s.match_ms,
                s.field_ms,
                s.contact_ms,
            ]) {
                v.push(x);
            }
        }
        let wall = t0.elapsed().as_secs_f64();
        let cal = tracker.calibration();
        let gpu = tracker.backend() == tacflow::BackendKind::Gpu;
        // The CPU backend's device names its SIMD level, so that the tables say it.
        let device = tracker
            .adapter_name()
            .map(str::to_owned)
            .unwrap_or_else(|| format!("{}, {simd}", cpu_name()));
        // The GPU runs all stages in one submission: they are not timed one by one.
        let stage = |v: &[f64]| {
            if gpu {
                serde_json::Value::Null
            } else {
                json!(LatencyStats::of(v))
            }
        };
        // One device for the GPU-only measurements below (made outside every timed loop).
        let ctx = if gpu {
            Some(std::sync::Arc::new(tacflow::GpuContext::new()?))
        } else {
            None
        };
        let (pipelined, prefixes) = match &ctx {
            Some(ctx) => (
                Some(pipelined_throughput(ctx, cal, &src.frames, cfg.frames)?),
                Some(stage_prefixes(ctx, cal, &src.frames, cfg.frames.min(100))?),
            ),
            None => (None, None),
        };
        let adapter = ctx.as_ref().map(|c| {
            let i = c.adapter_info();
            json!({
                "name": i.name,
                "device_type": format!("{:?}", i.device_type),
                "backend": format!("{:?}", i.backend),
                "driver": format!("{} {}", i.driver, i.driver_info),
            })
        });
        let (batched, batch_fit) = if let (Some(ctx), false) = (&ctx, cfg.batches.is_empty()) {
            let rows = batched_throughput(ctx, cal, &src.frames, cfg.frames, &cfg.batches)?;
            let fit = batch_fit(&rows);
            (Some(rows), fit)
        } else {
            (None, None)
        };
        results.push(json!({
            "backend": tracker.backend().as_str(),
            "device": device,
            "pipelined": pipelined,
            "gpu_stage_prefixes": prefixes,
            "adapter": adapter,
            "batched": batched,
            "batch_fit": batch_fit,
            "frames": cfg.frames,
            "frames_per_s": cfg.frames as f64 / wall,
            "latency": LatencyStats::of(&total),
            "latency_without_contact": stage(&without_contact),
            "stages": {
                "preprocess": stage(&stages[0]),
                "detect": stage(&stages[1]),
                "match": stage(&stages[2]),
                "field": stage(&stages[3]),
                "contact": stage(&stages[4]),
            },
            "markers": tracker.marker_count(),
            "downscale": cal.downscale(),
            "working_size": cal.working_size(),
        }));
    }
    let report = json!({
        "size": [cfg.width, cfg.height],
        "source": src.source,
        "cpu": cpu_name(),
        "simd": simd,
        "results": results,
    });
    let text = if cfg.json {
        format!("{report}\n")
    } else if cfg.markdown {
        markdown_text(&report)?
    } else {
        table_text(&report)?
    };
    let mut out = crate::output::Printer::new();
    out.write(format_args!("{text}"))?;
    out.finish()?;
    Ok(ExitCode::SUCCESS)
}

/// Throughput with `FRAMES_IN_FLIGHT` frames in flight: lone frames against the reference, so
/// no frame waits for the previous one's result. Returns frames/s and the latency from
/// submission to readback.
fn pipelined_throughput(
    ctx: &std::sync::Arc<tacflow::GpuContext>,
    cal: &tacflow::Calibration,
    frames: &[image::RgbImage],
    count: usize,
) -> Result<serde_json::Value> {
    use std::collections::VecDeque;
    use tacflow::MarkerOut;
    use tacflow::{GpuPipeline, FRAMES_IN_FLIGHT};
    let mut gpu = GpuPipeline::with_context(ctx.clone(), cal)?;
    let mut out = vec![MarkerOut::default(); cal.reference().len()];
    let mut pending = VecDeque::with_capacity(FRAMES_IN_FLIGHT);
    let mut latency = Vec::with_capacity(count);
    let t0 = Instant::now();
    for (k, f) in frames.iter().cycle().take(count).enumerate() {
        if pending.len() == FRAMES_IN_FLIGHT {
            let (frame, t): (tacflow::InFlight, Instant) = pending.pop_front().unwrap();
            gpu.read_frame(frame, &mut out)?;
            latency.push(t.elapsed().as_secs_f64() * 1e3);
        }
        let t = Instant::now();
        pending.push_back((
            gpu.submit_frame(f.as_raw(), cal.reference(), k % FRAMES_IN_FLIGHT)?,
            t,
        ));
    }
    while let Some((frame, t)) = pending.pop_front() {
        gpu.read_frame(frame, &mut out)?;
        latency.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let wall = t0.elapsed().as_secs_f64();
    Ok(json!({
        "frames_in_flight": FRAMES_IN_FLIGHT,
        "frames_per_s": count as f64 / wall,
        "latency": LatencyStats::of(&latency),
    }))
}

/// Throughput of lone frames in batches of each size of `batches`: N frames uploaded, one
/// submission, one readback, waited for (no batch in flight while the next is encoded, so that
/// the batch time is the cost of one submission of N frames), after one warm-up batch. At
/// least `count` frames per size, in whole batches. Returns one row per size: batch size, frames/s, median batch time (ms)
/// and the batch times' statistics (upload to readback of the whole batch, ms).
fn batched_throughput(
    ctx: &std::sync::Arc<tacflow::GpuContext>,
    cal: &tacflow::Calibration,
    frames: &[image::RgbImage],
    count: usize,
    batches: &[usize],
) -> Result<Vec<serde_json::Value>> {
    use tacflow::GpuPipeline;
    use tacflow::{FrameSums, MarkerOut};
    let m = cal.reference().len();
    let mut rows = Vec::with_capacity(batches.len());
    for &n in batches {
        let mut gpu = GpuPipeline::with_batch_capacity(ctx.clone(), cal, n)?;
        let batch: Vec<&[u8]> = frames
            .iter()
            .cycle()
            .take(n)
            .map(|f| f.as_raw().as_slice())
            .collect();
        let mut out = vec![MarkerOut::default(); n * m];
        let mut sums = vec![FrameSums::default(); n];
        // Warm-up: the first submission pages the buffers in.
        gpu.run_batch(&batch, cal.reference(), &mut out, &mut sums)?;
        let runs = count.div_ceil(n);
        let mut t = Vec::with_capacity(runs);
        let t0 = Instant::now();
        for _ in 0..runs {
            let t1 = Instant::now();
            gpu.run_batch(&batch, cal.reference(), &mut out, &mut sums)?;
            t.push(t1.elapsed().as_secs_f64() * 1e3);
        }
        let wall = t0.elapsed().as_secs_f64();
        let latency = LatencyStats::of(&t);
        rows.push(json!({
            "batch": n,
            "frames_per_s": (runs * n) as f64 / wall,
            "batch_ms": latency.median_ms,
            "batch_latency": latency,
        }));
    }
    Ok(rows)
}

/// Least-squares line through (batch size, median batch time): batch time = fixed_ms +
/// per_frame_ms * N. `None` with fewer than two distinct sizes.
fn batch_fit(rows: &[serde_json::Value]) -> Option<serde_json::Value> {
    let pts: Vec<(f64, f64)> = rows
        .iter()
        .filter_map(|r| Some((r["batch"].as_f64()?, r["batch_ms"].as_f64()?)))
        .collect();
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    if pts.len() < 2 || sxx <= 0.0 {
        return None;
    }
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let per_frame = sxy / sxx;
    Some(json!({
        "fixed_ms": my - per_frame * mx,
        "per_frame_ms": per_frame,
    }))
}

/// Median latency of each prefix of the GPU pipeline (upload, the stages up to the named one,
/// submission, readback), ms: a stage costs the step from the previous prefix.
fn stage_prefixes(
    ctx: &std::sync::Arc<tacflow::GpuContext>,
    cal: &tacflow::Calibration,
    frames: &[image::RgbImage],
    count: usize,
) -> Result<serde_json::Value> {
    use tacflow::{GpuPipeline, GpuStage};
    let mut gpu = GpuPipeline::with_context(ctx.clone(), cal)?;
    let mut v = serde_json::Map::new();
    for (name, last) in [
        ("preprocess", GpuStage::Preprocess),
        ("to_detect", GpuStage::Detect),
        ("to_match", GpuStage::Match),
        ("to_reduce", GpuStage::Reduce),
    ] {
        let mut t = Vec::with_capacity(count);
        for f in frames.iter().cycle().take(count.max(1)) {
            let t0 = Instant::now();
            gpu.run_stage_prefix(f.as_raw(), cal.reference(), last)?;
            t.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        v.insert(name.into(), json!(LatencyStats::of(&t).median_ms));
    }
    Ok(serde_json::Value::Object(v))
}

fn table_text(r: &serde_json::Value) -> Result<String, std::fmt::Error> {
    let mut s = String::new();
    writeln!(
        s,
        "tacflow bench: {}x{} frames, {}",
        r["size"][0],
        r["size"][1],
        r["source"].as_str().unwrap_or("")
    )?;
    writeln!(
        s,
        "cpu: {}, SIMD level {}",
        r["cpu"].as_str().unwrap_or(""),
        r["simd"].as_str().unwrap_or("")
    )?;
    for b in r["results"].as_array().into_iter().flatten() {
        let l = &b["latency"];
        writeln!(
            s,
            "\n{} on {} ({} markers, downscale {} to {}x{}): {:.1} frames/s",
            b["backend"].as_str().unwrap_or(""),
            b["device"].as_str().unwrap_or(""),
            b["markers"],
            b["downscale"],
            b["working_size"][0],
            b["working_size"][1],
            b["frames_per_s"].as_f64().unwrap_or(0.0)
        )?;
        writeln!(
            s,
            "  {:<12} {:>9} {:>9} {:>9}",
            "stage", "median", "p99", "max"
        )?;
        let row = |s: &mut String, name: &str, st: &serde_json::Value| {
            if st.is_null() {
                return writeln!(
                    s,
                    "  {name:<12} (not timed separately: one GPU submission per frame)"
                );
            }
            writeln!(
                s,
                "  {:<12} {:>7.3}ms {:>7.3}ms {:>7.3}ms",
                name,
                st["median_ms"].as_f64().unwrap_or(0.0),
                st["p99_ms"].as_f64().unwrap_or(0.0),
                st["max_ms"].as_f64().unwrap_or(0.0)
            )
        };
        for st in ["preprocess", "detect", "match", "field", "contact"] {
            row(&mut s, st, &b["stages"][st])?;
        }
        row(&mut s, "whole frame", l)?;
        if let Some(pre) = b["gpu_stage_prefixes"].as_object() {
            let parts: Vec<String> = pre
                .iter()
                .map(|(k, v)| format!("{k} {:.3} ms", v.as_f64().unwrap_or(0.0)))
                .collect();
            writeln!(
                s,
                "  GPU pipeline prefixes (median, cumulative): {}",
                parts.join(", ")
            )?;
        }
        for r in b["batched"].as_array().into_iter().flatten() {
            writeln!(
                s,
                "  batches of {:>3}: {:>8.1} frames/s, {:.3} ms a batch (median)",
                r["batch"],
                r["frames_per_s"].as_f64().unwrap_or(0.0),
                r["batch_ms"].as_f64().unwrap_or(0.0)
            )?;
        }
        let fit = &b["batch_fit"];
        if !fit.is_null() {
            writeln!(
                s,
                "  batch time = {:.3} ms fixed + {:.3} ms a frame (least squares)",
                fit["fixed_ms"].as_f64().unwrap_or(0.0),
                fit["per_frame_ms"].as_f64().unwrap_or(0.0)
            )?;
        }
        let p = &b["pipelined"];
        if !p.is_null() {
            writeln!(
                s,
                "  pipelined, {} frames in flight: {:.1} frames/s, submit-to-result median {:.3} ms",
                p["frames_in_flight"],
                p["frames_per_s"].as_f64().unwrap_or(0.0),
                p["latency"]["median_ms"].as_f64().unwrap_or(0.0)
            )?;
        }
    }
    Ok(s)
}

/// `| size | backend | device | median | p99 | max | frames/s | pipelined frames/s |` rows; with
/// `--batch`, one more row per batch size (backend `gpu batch N`: the latency columns are those
/// of a whole batch, upload to readback) and one for the fit (`gpu batch fit`: the fixed cost
/// per submission in the median column, the cost per frame in the p99 column).
fn markdown_text(r: &serde_json::Value) -> Result<String, std::fmt::Error> {
    let mut s = String::new();
    markdown_rows(&mut s, r)?;
    let size = format!("{}x{}", r["size"][0], r["size"][1]);
    let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
    for b in r["results"].as_array().into_iter().flatten() {
        let device = b["device"].as_str().unwrap_or("");
        for row in b["batched"].as_array().into_iter().flatten() {
            let l = &row["batch_latency"];
            writeln!(
                s,
                "| {size} | gpu batch {} | {device} | {:.3} ms | {:.3} ms | {:.3} ms | {:.1} | - |",
                row["batch"],
                f(&l["median_ms"]),
                f(&l["p99_ms"]),
                f(&l["max_ms"]),
                f(&row["frames_per_s"]),
            )?;
        }
        let fit = &b["batch_fit"];
        if !fit.is_null() {
            writeln!(
                s,
                "| {size} | gpu batch fit | {device} | {:.3} ms fixed | + {:.3} ms a frame | - | - | - |",
                f(&fit["fixed_ms"]),
                f(&fit["per_frame_ms"]),
            )?;
        }
    }
    Ok(s)
}

/// The rows of the benchmark table (docs/benchmarks.md), one per backend.
fn markdown_rows(s: &mut String, r: &serde_json::Value) -> std::fmt::Result {
    for b in r["results"].as_array().into_iter().flatten() {
        let l = &b["latency"];
        let f = |v: &serde_json::Value| v.as_f64().unwrap_or(f64::NAN);
        writeln!(
            s,
            "| {}x{} | {} | {} | {:.3} ms | {:.3} ms | {:.3} ms | {:.1} | {} |",
            r["size"][0],
            r["size"][1],
            b["backend"].as_str().unwrap_or(""),
            b["device"].as_str().unwrap_or(""),
            f(&l["median_ms"]),
            f(&l["p99_ms"]),
            f(&l["max_ms"]),
            f(&b["frames_per_s"]),
            b["pipelined"]["frames_per_s"]
                .as_f64()
                .map_or("-".to_string(), |v| format!("{v:.1}"))
        )?;
    }
    Ok(())
}
