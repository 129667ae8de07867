//! Frames of another sensor resized to this one's size are never clear (GelSlim frames in a
//! GelSight Mini tracker and the other way round), and no real in-sequence frame of either
//! sensor is taken for a foreign pattern.

use image::{imageops, RgbImage};
use tacflow::{MarkerState, MarkerTracker, TactileFrame};
use tacflow_test_support as common;

fn resized(frames: &[RgbImage], w: u32, h: u32) -> Vec<RgbImage> {
    frames
        .iter()
        .map(|f| imageops::resize(f, w, h, imageops::FilterType::Triangle))
        .collect()
}

fn gsmini_frames() -> Vec<RgbImage> {
    (0..219).map(|i| common::load(&common::gsmini(i))).collect()
}

fn gelslim_frames() -> Vec<RgbImage> {
    std::iter::once(common::gelslim_ref())
        .chain(common::gelslim_samples())
        .map(|p| common::load(&p))
        .collect()
}

/// Runs `frames` through a tracker made on `reference`; the results.
fn run(reference: &RgbImage, frames: &[RgbImage], sequence: bool) -> Vec<TactileFrame> {
    let mut t = MarkerTracker::from_image(
        reference,
        &common::config(tacflow::BackendChoice::Cpu, sequence),
    )
    .unwrap();
    frames.iter().map(|f| t.process(f).unwrap()).collect()
}

fn count(results: &[TactileFrame], pick: impl Fn(&TactileFrame) -> bool) -> usize {
    results.iter().filter(|f| pick(f)).count()
}

#[test]
fn another_sensors_frames_are_never_clear() {
    let mini = gsmini_frames();
    let slim = gelslim_frames();
    let (mw, mh) = mini[0].dimensions();
    let (sw, sh) = slim[0].dimensions();
    let slim_in_mini = resized(&slim, mw, mh);
    let mini_in_slim = resized(&mini, sw, sh);
    for sequence in [false, true] {
        // A sequence tracker first sees real frames, then the foreign ones among them.
        let mut frames: Vec<RgbImage> = mini[..20].to_vec();
        for (k, f) in slim_in_mini.iter().enumerate() {
            frames.push(f.clone());
            frames.push(mini[20 + k].clone());
        }
        let r = run(&mini[0], &frames, sequence);
        let foreign: Vec<&TactileFrame> = r[20..].iter().step_by(2).collect();
        let clear = foreign.iter().filter(|f| f.flags.is_clear()).count();
        let tagged = foreign.iter().filter(|f| f.flags.foreign_pattern).count();
        println!(
            "GelSlim into GelSight Mini (sequence {sequence}): {} frames, {clear} clear, {tagged} foreign_pattern",
            foreign.len()
        );
        assert_eq!(clear, 0, "a GelSlim frame passed as a GelSight Mini one");
        assert!(
            tagged * 2 > foreign.len(),
            "foreign_pattern on {tagged} of {}",
            foreign.len()
        );

        let mut frames: Vec<RgbImage> = Vec::new();
        for (k, f) in mini_in_slim.iter().enumerate() {
            frames.push(slim[1 + k % (slim.len() - 1)].clone());
            frames.push(f.clone());
        }
        let r = run(&slim[0], &frames, sequence);
        let foreign: Vec<&TactileFrame> = r.iter().skip(1).step_by(2).collect();
        let clear = foreign.iter().filter(|f| f.flags.is_clear()).count();
        let tagged = foreign.iter().filter(|f| f.flags.foreign_pattern).count();
        println!(
            "GelSight Mini into GelSlim (sequence {sequence}): {} frames, {clear} clear, {tagged} foreign_pattern",
            foreign.len()
        );
        assert_eq!(clear, 0, "a GelSight Mini frame passed as a GelSlim one");
    }
}

#[test]
fn real_frames_are_not_foreign_and_do_not_lose_tracking() {
    let mini = gsmini_frames();
    let slim = gelslim_frames();
    let seq = run(&mini[0], &mini, true);
    let lone = run(&mini[0], &mini, false);
    let slim_lone = run(&slim[0], &slim[1..], false);
    let slim_seq = run(&slim[0], &slim[1..], true);
    let frames = seq.len() + lone.len() + slim_lone.len() + slim_seq.len();
    let foreign = [&seq, &lone, &slim_lone, &slim_seq]
        .iter()
        .map(|r| count(r, |f| f.flags.foreign_pattern))
        .sum::<usize>();
    println!("real frames: {frames} results, {foreign} with foreign_pattern");
    assert_eq!(foreign, 0, "real frames taken for a foreign pattern");
    // The sequence tracker keeps every real frame clear, and no frame comes near the jump
    // that makes a frame untrusted: the largest frame-to-frame median motion of the markers.
    assert_eq!(count(&seq, |f| !f.flags.is_clear()), 0);
    let spacing = MarkerTracker::from_image(&mini[0], &tacflow::TrackerConfig::default())
        .unwrap()
        .calibration()
        .spacing_px();
    let worst = seq
        .windows(2)
        .map(|w| {
            let mut d: Vec<f32> = w[0]
                .markers
                .iter()
                .zip(&w[1].markers)
                .filter(|(a, b)| a.state == MarkerState::Matched && b.state == MarkerState::Matched)
                .map(|(a, b)| {
                    ((a.position_px[0] - b.position_px[0]).powi(2)
                        + (a.position_px[1] - b.position_px[1]).powi(2))
                    .sqrt()
                })
                .collect();
            d.sort_by(|a, b| a.total_cmp(b));
            d[d.len() / 2]
        })
        .fold(0.0f32, f32::max);
    println!(
        "GelSight Mini: largest frame-to-frame median motion {worst:.2} px = {:.3} spacings (untrusted from {})",
        worst / spacing,
        tacflow::JUMP_SPACINGS
    );
    assert!(worst < 0.5 * tacflow::JUMP_SPACINGS * spacing);
    assert_eq!(count(&slim_lone, |f| f.flags.tracking_lost), 0);
    assert_eq!(count(&slim_seq, |f| f.flags.tracking_lost), 0);
    // A lone-frame tracker loses markers near the slide's contact, where they moved beyond its
    // capture; the slip check says so instead of giving a wrong field.
    println!(
        "GelSight Mini lone frames with tracking_lost: {}",
        count(&lone, |f| f.flags.tracking_lost)
    );
}
