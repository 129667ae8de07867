//! The image check against the reference (`tacflow::integrity`) on real GelSight Mini and
//! GelSlim frames: mirrored frames are flagged `mirrored`, a grey block over 10-25 % of the
//! gel and the block seams of a JPEG decoded from damaged data are flagged
//! `image_damaged` (never a contact), and the clean frames get neither. A few frames per kind (the measurement
//! over every frame is `cargo run -p tacflow-io --example frame_damage`).

use image::{imageops, Rgb, RgbImage};
use tacflow::{BackendChoice, MarkerTracker, TactileFrame};
use tacflow_test_support as common;

fn run(t: &mut MarkerTracker, img: &RgbImage) -> TactileFrame {
    let mut out = TactileFrame::default();
    t.process_into(img.width(), img.height(), img.as_raw(), &mut out)
        .unwrap();
    out
}

/// The GelSight Mini reference with frames at rest, pressed and sliding; the GelSlim reference
/// with two of its ball presses.
fn cases() -> Vec<(MarkerTracker, Vec<RgbImage>)> {
    let mini = |i| common::load(&common::gsmini(i));
    let slim = common::gelslim_samples();
    let lone = common::config(BackendChoice::Cpu, false);
    vec![
        (
            MarkerTracker::from_image(&mini(0), &lone).unwrap(),
            vec![mini(5), mini(70), mini(150)],
        ),
        (
            MarkerTracker::from_image(&common::load(&common::gelslim_ref()), &lone).unwrap(),
            vec![common::load(&slim[0]), common::load(&slim[slim.len() / 2])],
        ),
    ]
}

/// Fills `frac` of the frame with one grey level, in a block `aspect` times as wide as tall at
/// fractions `(fx, fy)` of the free room.
fn grey_block(clean: &RgbImage, frac: f64, aspect: f64, (fx, fy): (f64, f64), v: u8) -> RgbImage {
    let (w, h) = clean.dimensions();
    let area = frac * (w * h) as f64;
    let bw = ((area * aspect).sqrt() as u32).min(w);
    let bh = ((area / bw as f64) as u32).min(h);
    let (x0, y0) = (((w - bw) as f64 * fx) as u32, ((h - bh) as f64 * fy) as u32);
    let mut img = clean.clone();
    for y in y0..y0 + bh {
        for x in x0..x0 + bw {
            img.put_pixel(x, y, Rgb([v, v, v]));
        }
    }
    img
}

/// What a decoder makes of a scan whose DC differences went wrong from block row `row` on: each
/// 8x8 block from there is offset by its own level (up to `levels`, deterministic), as the DC
/// predictor carries a damaged difference from block to block.
fn dc_offset_blocks(clean: &RgbImage, row: u32, levels: i32) -> RgbImage {
    let mut img = clean.clone();
    let mut rng = tacflow::SplitMix64(row as u64);
    let (bx, by) = (clean.width() / 8, clean.height() / 8);
    for b in row * bx..bx * by {
        let off = (rng.next_u64() % (2 * levels as u64 + 1)) as i32 - levels;
        let (x0, y0) = ((b % bx) * 8, (b / bx) * 8);
        for y in y0..y0 + 8 {
            for x in x0..x0 + 8 {
                let p = img.get_pixel_mut(x, y);
                for c in &mut p.0 {
                    *c = (*c as i32 + off).clamp(0, 255) as u8;
                }
            }
        }
    }
    img
}

#[test]
fn mirrored_frames_grey_blocks_and_shifted_blocks_are_flagged_clean_frames_are_not() {
    for (k, (mut t, frames)) in cases().into_iter().enumerate() {
        for (i, clean) in frames.iter().enumerate() {
            let what = format!("sequence {k} frame {i}");
            let f = run(&mut t, clean);
            assert!(
                !f.flags.mirrored && !f.flags.image_damaged,
                "{what}: clean frame flagged {:?} ({:?})",
                f.flags.names(),
                t.last_integrity()
            );
            for (name, img) in [
                ("left-right", imageops::flip_horizontal(clean)),
                ("top-bottom", imageops::flip_vertical(clean)),
                ("both", imageops::rotate180(clean)),
            ] {
                let f = run(&mut t, &img);
                // Never clear; at rest the illumination alone tells the mirror (pressed, the
                // marker checks may be what flags it).
                assert!(
                    !f.flags.is_clear() && (i > 0 || f.flags.mirrored),
                    "{what}: mirrored {name} flagged {:?}: {:?}",
                    f.flags.names(),
                    t.last_integrity()
                );
            }
            for (frac, aspect, at, v) in [
                (0.10, 1.0, (0.5, 0.5), 128),
                (0.25, 2.0, (0.1, 0.9), 60),
                (0.15, 0.6, (0.9, 0.2), 200),
            ] {
                let f = run(&mut t, &grey_block(clean, frac, aspect, at, v));
                assert!(
                    f.flags.image_damaged,
                    "{what}: grey block {frac} not flagged: {:?}",
                    t.last_integrity()
                );
                // A grey block differs from the reference like a press: flagged, never one.
                assert!(
                    !f.contact.in_contact,
                    "{what}: grey block {frac} read as a contact"
                );
            }
            let rows = clean.height() / 8;
            for row in [rows / 3, rows / 2] {
                let f = run(&mut t, &dc_offset_blocks(clean, row, 40));
                assert!(
                    f.flags.image_damaged,
                    "{what}: blocks offset from row {row} not flagged: {:?}",
                    t.last_integrity()
                );
                assert!(
                    !f.contact.in_contact,
                    "{what}: offset blocks read as a contact"
                );
            }
        }
    }
}
