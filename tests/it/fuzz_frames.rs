//! Seeded property test: thousands of real, glitch, mutated and random frames through sequence
//! and lone-frame trackers on the CPU, and some on the GPU. No panic, no error, no non-finite
//! number, counts that add up, and flags consistent with the numbers (a clear frame has a Curl
//! and at least half of its markers matched). The long run is
//! `cargo run --release --example fuzz_frames -- --seconds N`.

use image::RgbImage;
use tacflow::{BackendChoice, MarkerTracker, TactileFrame};
use tacflow_test_support as common;
use tacflow_test_support::fuzz::{check_result, FrameClass, FrameFuzzer, Tally, GLITCHES};

fn fuzz(backend: BackendChoice, frames: usize, seed: u64) -> Tally {
    let real: Vec<RgbImage> = (0..219).map(|i| common::load(&common::gsmini(i))).collect();
    let other: Vec<RgbImage> = common::gelslim_samples()
        .iter()
        .take(6)
        .map(|p| common::load(p))
        .collect();
    let make = |sequence: bool| {
        MarkerTracker::from_image(&real[0], &common::config(backend, sequence)).unwrap()
    };
    let mut sequence = make(true);
    let mut lone = make(false);
    let spacing = sequence.calibration().spacing_px() as f64;
    let mut fuzzer = FrameFuzzer::new(real, &other, spacing, 3, seed);
    let mut tally = Tally::default();
    let mut img = RgbImage::new(1, 1);
    let mut out = TactileFrame::default();
    for k in 0..frames {
        let class = fuzzer.next_into(&mut img);
        let t = if k % 8 == 7 { &mut lone } else { &mut sequence };
        let (w, h) = img.dimensions();
        t.process_into(w, h, img.as_raw(), &mut out)
            .unwrap_or_else(|e| panic!("frame {k} ({class}): {e}"));
        let check = check_result(&out);
        if let Err(e) = &check {
            panic!("frame {k} ({class}): {e}");
        }
        tally.add(class, &out, &check);
    }
    tally
}

#[test]
fn fuzzed_frames_never_panic_nan_or_give_inconsistent_flags_cpu() {
    let tally = fuzz(BackendChoice::Cpu, 4000, 14);
    println!("{tally}");
    // The mix really ran: clean frames, every glitch, mutated and random frames.
    assert!(tally
        .class(FrameClass::Clean)
        .is_some_and(|c| c.frames > 1000));
    for g in GLITCHES {
        assert!(
            tally.class(FrameClass::Glitch(g)).is_some(),
            "no {g:?} frame"
        );
    }
    assert!(tally
        .class(FrameClass::Random)
        .is_some_and(|c| c.clear == 0));
    // Black frames and another sensor's frames are never clear.
    for g in [
        tacflow_test_support::fuzz::Glitch::Black,
        tacflow_test_support::fuzz::Glitch::OtherSensor,
    ] {
        let c = tally.class(FrameClass::Glitch(g)).unwrap();
        assert_eq!(c.clear, 0, "{g:?}: {c:?}");
    }
}

#[test]
fn fuzzed_frames_never_panic_nan_or_give_inconsistent_flags_gpu() {
    if !common::gpu_available("fuzz_gpu") {
        return;
    }
    let tally = fuzz(BackendChoice::Gpu, 300, 15);
    println!("{tally}");
    assert!(tally.total().frames == 300);
}
