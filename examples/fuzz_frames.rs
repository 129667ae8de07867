//! The long frame-fuzzing run: real GelSight Mini frames with glitch, mutated and random frames
//! mixed in, through sequence and lone-frame trackers, for a given time; prints the counts by
//! frame class (frames, clear, flags, broken invariants, errors, panics).
//!
//! ```text
//! cargo run --release --example fuzz_frames -- --seconds 600 [--frames N] [--threads 2] [--seed 1] [--gpu]
//! ```
//! The run ends after `--seconds`, or once all threads together have checked `--frames` frames
//! (whichever comes first; the count may pass `--frames` by under 64 frames a thread).
//! Exits with status 1 when any result broke an invariant or any frame panicked. Needs the real
//! samples (`TACFLOW_SAMPLES` or `../shared/samples`).

use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use image::RgbImage;
use tacflow::{BackendChoice, MarkerTracker, TactileFrame};
use tacflow_test_support as common;
use tacflow_test_support::fuzz::{check_result, FrameClass, FrameFuzzer, Tally};

struct Args {
    seconds: f64,
    threads: usize,
    seed: u64,
    /// Stop once this many frames were checked, all threads together.
    frames: Option<u64>,
    backend: BackendChoice,
}

fn parse() -> Result<Args, String> {
    let mut a = Args {
        seconds: 10.0,
        threads: 1,
        seed: 1,
        frames: None,
        backend: BackendChoice::Cpu,
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        let mut value = |name: &str| it.next().ok_or(format!("{name} needs a value"));
        match k.as_str() {
            "--seconds" => {
                a.seconds = value("--seconds")?
                    .parse()
                    .map_err(|e| format!("--seconds: {e}"))?
            }
            "--threads" => {
                a.threads = value("--threads")?
                    .parse()
                    .map_err(|e| format!("--threads: {e}"))?
            }
            "--seed" => {
                a.seed = value("--seed")?
                    .parse()
                    .map_err(|e| format!("--seed: {e}"))?
            }
            "--frames" => {
                a.frames = Some(
                    value("--frames")?
                        .parse()
                        .map_err(|e| format!("--frames: {e}"))?,
                )
            }
            "--gpu" => a.backend = BackendChoice::Gpu,
            other => return Err(format!("unknown argument {other}")),
        }
    }
    if !(a.seconds.is_finite() && a.seconds > 0.0 && a.seconds <= 86_400.0) {
        return Err("--seconds must be in (0, 86400]".into());
    }
    if !(1..=64).contains(&a.threads) {
        return Err("--threads must be 1 to 64".into());
    }
    Ok(a)
}

fn worker(
    args: &Args,
    seed: u64,
    frames: Vec<RgbImage>,
    other: &[RgbImage],
    checked: &AtomicU64,
) -> Tally {
    let reference = frames[0].clone();
    let make = |sequence: bool| {
        MarkerTracker::from_image(&reference, &common::config(args.backend, sequence))
            .expect("tracker")
    };
    let spacing = make(false).calibration().spacing_px() as f64;
    let mut fuzzer = FrameFuzzer::new(frames, other, spacing, 8, seed);
    // Sequence trackers see every frame; a lone-frame tracker every eighth.
    let mut sequence = make(true);
    let mut lone = make(false);
    let mut tally = Tally::default();
    let mut img = RgbImage::new(1, 1);
    let mut out = TactileFrame::default();
    let deadline = Instant::now() + Duration::from_secs_f64(args.seconds);
    let mut k = 0u64;
    let limit = args.frames.unwrap_or(u64::MAX);
    while Instant::now() < deadline && checked.load(Ordering::Relaxed) < limit {
        checked.fetch_add(64, Ordering::Relaxed);
        for _ in 0..64 {
            let class: FrameClass = fuzzer.next_into(&mut img);
            let (w, h) = img.dimensions();
            let lone_turn = k % 8 == 7;
            let t = if lone_turn { &mut lone } else { &mut sequence };
            let r = std::panic::catch_unwind(AssertUnwindSafe(|| {
                t.process_into(w, h, img.as_raw(), &mut out)
            }));
            match r {
                Ok(Ok(())) => tally.add(class, &out, &check_result(&out)),
                Ok(Err(_)) => tally.add_error(class),
                Err(_) => {
                    tally.add_panic(class);
                    *t = make(!lone_turn);
                }
            }
            k += 1;
        }
    }
    tally
}

fn main() {
    let args = parse().unwrap_or_else(|e| {
        eprintln!("fuzz_frames: {e}");
        std::process::exit(2);
    });
    let frames: Vec<RgbImage> = (0..219).map(|i| common::load(&common::gsmini(i))).collect();
    let other: Vec<RgbImage> = common::gelslim_samples()
        .iter()
        .map(|p| common::load(p))
        .collect();
    let t0 = Instant::now();
    let checked = AtomicU64::new(0);
    let tally = std::thread::scope(|s| {
        let handles: Vec<_> = (0..args.threads)
            .map(|i| {
                let frames = frames.clone();
                let (args, other, checked) = (&args, &other, &checked);
                s.spawn(move || worker(args, args.seed + 1000 * i as u64, frames, other, checked))
            })
            .collect();
        let mut all = Tally::default();
        for h in handles {
            all.merge(&h.join().expect("worker"));
        }
        all
    });
    let total = tally.total();
    println!(
        "fuzz_frames: {} frames in {:.0} s on {} thread(s), backend {:?}, seed {}",
        total.frames,
        t0.elapsed().as_secs_f64(),
        args.threads,
        args.backend,
        args.seed
    );
    print!("{tally}");
    if total.broken > 0 || total.panics > 0 {
        std::process::exit(1);
    }
}
