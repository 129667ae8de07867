//! How many damaged or glitched frames pass as clean with wrong numbers, on the real GelSight
//! Mini and GelSlim frames (issue 27's goal: at most 1 % unflagged and more than 1 px, or 0.01
//! curl, off), and how many clean frames get a flag they did not have.
//!
//! ```text
//! cargo run --release -p tacflow-io --example frame_damage -- [--every N] [--seed S]
//! ```
//!
//! Each real frame (every `N`-th, default 1) is run as a lone frame against its sequence's
//! reference, clean and damaged:
//! - mirrored left-right, top-bottom, both;
//! - a grey block of one random level over 10-25 % of the frame, random aspect and place;
//! - encoded as JPEG (quality 90) and damaged: one bit of its entropy data flipped, one byte of
//!   its headers (DQT, DHT, SOF, SOS) changed, a run of 16-64 bytes of its data overwritten,
//!   or its data cut and closed with EOI; then decoded by [`tacflow_io::JpegDecoder`] at full
//!   size (which refuses what does not decode cleanly to its EOI) and, for the count before
//!   the check, by the image crate's lenient decoder as tacflow decoded JPEG before.
//!
//! A damaged frame is **silently wrong** when its decoder accepted it, its result is clear
//! and its mean displacement is more than 1 px off (either axis) or its curl more than 0.01
//! off the clean frame's (the clean JPEG's, for JPEG damage), or it has a number where the
//! clean frame had none. "before" counts with the flags and decoder of before this check
//! (the new flags `mirrored`, `image_damaged` ignored, the lenient decoder); "after" with both.

use image::RgbImage;
use tacflow::{BackendChoice, FrameFlags, MarkerTracker, SplitMix64, TactileFrame};
use tacflow_test_support as common;

/// The flags as they were before the integrity check.
fn clear_before(f: &FrameFlags) -> bool {
    let mut old = *f;
    old.mirrored = false;
    old.image_damaged = false;
    old.is_clear()
}

/// More than 1 px or 0.01 curl off `clean`, or a number where it had none.
fn off(clean: &TactileFrame, got: &TactileFrame) -> bool {
    let d = match (clean.mean_displacement_px, got.mean_displacement_px) {
        (Some(a), Some(b)) => (a[0] - b[0]).abs() > 1.0 || (a[1] - b[1]).abs() > 1.0,
        (None, Some(_)) => true,
        _ => false,
    };
    let c = match (clean.curl, got.curl) {
        (Some(a), Some(b)) => (a - b).abs() > 0.01,
        (None, Some(_)) => true,
        _ => false,
    };
    d || c
}

#[derive(Default)]
struct Count {
    frames: u64,
    refused: u64,
    flagged: u64,
    wrong_before: u64,
    wrong_after: u64,
}

fn jpeg_of(img: &RgbImage) -> Vec<u8> {
    let mut buf = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, 90)
        .encode_image(img)
        .unwrap();
    buf
}

/// Offsets of the header segments (DQT, DHT, SOF0, SOS bodies) and of the entropy data.
fn layout(j: &[u8]) -> (Vec<usize>, usize) {
    let mut header = Vec::new();
    let mut pos = 2;
    loop {
        let marker = j[pos + 1];
        let len = u16::from_be_bytes([j[pos + 2], j[pos + 3]]) as usize;
        if matches!(marker, 0xDB | 0xC4 | 0xC0 | 0xDA) {
            header.extend(pos + 4..pos + 2 + len);
        }
        pos += 2 + len;
        if marker == 0xDA {
            return (header, pos);
        }
    }
}

fn damage_jpeg(j: &[u8], kind: u64, rng: &mut SplitMix64) -> Vec<u8> {
    let (header, scan) = layout(j);
    let data_len = j.len() - 2 - scan;
    let mut bad = j.to_vec();
    let at = scan + (rng.next_u64() % data_len as u64) as usize;
    match kind {
        0 => bad[at] ^= 1 << (rng.next_u64() % 8),
        1 => {
            let h = header[(rng.next_u64() % header.len() as u64) as usize];
            bad[h] = bad[h].wrapping_add(1 + (rng.next_u64() % 255) as u8);
        }
        2 => {
            let n = 16 + (rng.next_u64() % 49) as usize;
            for b in bad.iter_mut().skip(at).take(n.min(j.len() - 2 - at)) {
                *b = rng.next_u64() as u8;
            }
        }
        _ => {
            bad.truncate(at);
            bad.extend_from_slice(&[0xFF, 0xD9]);
        }
    }
    bad
}

fn grey_block(clean: &RgbImage, rng: &mut SplitMix64) -> RgbImage {
    let (w, h) = clean.dimensions();
    let area = (0.10 + 0.15 * rng.uniform()) * (w * h) as f64;
    let aspect = 0.5 + 1.5 * rng.uniform();
    let bw = ((area * aspect).sqrt() as u32).clamp(1, w);
    let bh = ((area / bw as f64) as u32).clamp(1, h);
    let x0 = (rng.next_u64() % (w - bw + 1) as u64) as u32;
    let y0 = (rng.next_u64() % (h - bh + 1) as u64) as u32;
    let v = rng.next_u64() as u8;
    let mut img = clean.clone();
    for y in y0..y0 + bh {
        for x in x0..x0 + bw {
            img.put_pixel(x, y, image::Rgb([v, v, v]));
        }
    }
    img
}

fn run(t: &mut MarkerTracker, img: &RgbImage) -> TactileFrame {
    let mut out = TactileFrame::default();
    t.process_into(img.width(), img.height(), img.as_raw(), &mut out)
        .expect("same size as the reference");
    out
}

const KINDS: [&str; 8] = [
    "mirror-x",
    "mirror-y",
    "mirror-xy",
    "grey-block",
    "jpeg-bit-flip",
    "jpeg-header-byte",
    "jpeg-overwritten-run",
    "jpeg-cut-with-eoi",
];

fn main() {
    let mut every = 1usize;
    let mut seed = 27u64;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().and_then(|v| v.parse::<u64>().ok());
        match a.as_str() {
            "--every" => every = value().expect("--every N") as usize,
            "--seed" => seed = value().expect("--seed S"),
            other => panic!("unknown argument {other}"),
        }
    }
    let mut rng = SplitMix64(seed);
    let gsmini: Vec<RgbImage> = (0..219).map(|i| common::load(&common::gsmini(i))).collect();
    let gelslim: Vec<RgbImage> = common::gelslim_samples()
        .iter()
        .map(|p| common::load(p))
        .collect();
    let sequences = [
        ("gsmini", gsmini[0].clone(), gsmini),
        ("gelslim", common::load(&common::gelslim_ref()), gelslim),
    ];
    let mut counts: Vec<Count> = (0..KINDS.len()).map(|_| Count::default()).collect();
    let (mut clean_frames, mut clean_new_flags) = (0u64, 0u64);
    let mut decoder = tacflow_io::JpegDecoder::default();
    // The integrity check's margins on clean frames: the most flat cells, the largest seam
    // excess, the smallest mirrored-to-direct ratio where the direct difference counts.
    let (mut flat_max, mut seam_max, mut ratio_min) = (0f32, 0f32, f32::INFINITY);
    let mut margins = |r: tacflow::integrity::IntegrityReport| {
        flat_max = flat_max.max(r.flat_fraction);
        seam_max = seam_max.max(r.seam_excess);
        if r.background_levels >= tacflow::integrity::MIRROR_MIN_LEVELS {
            ratio_min = ratio_min.min(r.mirrored_levels / r.background_levels);
        }
    };
    for (name, reference, frames) in &sequences {
        let mut t =
            MarkerTracker::from_image(reference, &common::config(BackendChoice::Cpu, false))
                .unwrap();
        for (i, clean) in frames.iter().enumerate().step_by(every) {
            let base = run(&mut t, clean);
            margins(t.last_integrity());
            clean_frames += 1;
            if base.flags.mirrored || base.flags.image_damaged {
                clean_new_flags += 1;
                eprintln!("{name} {i}: clean frame flagged {:?}", base.flags.names());
            }
            let clean_jpeg = jpeg_of(clean);
            let jpeg_base = run(&mut t, &decoder.decode(&clean_jpeg).unwrap());
            margins(t.last_integrity());
            if jpeg_base.flags.mirrored || jpeg_base.flags.image_damaged {
                clean_new_flags += 1;
                eprintln!(
                    "{name} {i}: clean JPEG flagged {:?}",
                    jpeg_base.flags.names()
                );
            }
            clean_frames += 1;
            for (k, c) in counts.iter_mut().enumerate() {
                c.frames += 1;
                let (before_img, after_img, truth) = match k {
                    0..=3 => {
                        let img = match k {
                            0 => image::imageops::flip_horizontal(clean),
                            1 => image::imageops::flip_vertical(clean),
                            2 => image::imageops::rotate180(clean),
                            _ => grey_block(clean, &mut rng),
                        };
                        (Some(img.clone()), Some(img), &base)
                    }
                    _ => {
                        let bad = damage_jpeg(&clean_jpeg, k as u64 - 4, &mut rng);
                        let before = image::load_from_memory(&bad).ok().map(|d| d.to_rgb8());
                        let after = decoder.decode(&bad).ok();
                        (before, after, &jpeg_base)
                    }
                };
                let size_ok = |img: &RgbImage| img.dimensions() == clean.dimensions();
                if let Some(img) = before_img.filter(size_ok) {
                    let r = run(&mut t, &img);
                    c.wrong_before += (clear_before(&r.flags) && off(truth, &r)) as u64;
                }
                match after_img.filter(size_ok) {
                    None => c.refused += 1,
                    Some(img) => {
                        let r = run(&mut t, &img);
                        if !r.flags.is_clear() {
                            c.flagged += 1;
                        } else if off(truth, &r) {
                            c.wrong_after += 1;
                            eprintln!(
                                "{name} {i} {}: silently wrong: {:?}",
                                KINDS[k],
                                t.last_integrity()
                            );
                        }
                    }
                }
            }
        }
    }
    println!("clean frames: {clean_frames}, given a new flag: {clean_new_flags}");
    println!(
        "clean margins: flat tile fraction at most {flat_max:.3}, seam excess at most {seam_max:.2}, mirrored/direct at least {ratio_min:.2}"
    );
    println!(
        "{:<22} {:>7} {:>8} {:>8} {:>13} {:>12}",
        "damage", "frames", "refused", "flagged", "wrong before", "wrong after"
    );
    let mut total = Count::default();
    for (name, c) in KINDS.iter().zip(&counts) {
        println!(
            "{name:<22} {:>7} {:>8} {:>8} {:>13} {:>12}",
            c.frames, c.refused, c.flagged, c.wrong_before, c.wrong_after
        );
        total.frames += c.frames;
        total.refused += c.refused;
        total.flagged += c.flagged;
        total.wrong_before += c.wrong_before;
        total.wrong_after += c.wrong_after;
    }
    let pct = |n: u64| 100.0 * n as f64 / total.frames.max(1) as f64;
    println!(
        "{:<22} {:>7} {:>8} {:>8} {:>8} ({:.2} %) {:>5} ({:.2} %)",
        "total",
        total.frames,
        total.refused,
        total.flagged,
        total.wrong_before,
        pct(total.wrong_before),
        total.wrong_after,
        pct(total.wrong_after)
    );
}
