//! Seeded fuzzing of the containers, streams and timestamps: a tacflow recording (an MJPEG AVI
//! with its timestamps sidecar) and a concatenated MJPEG stream, damaged byte by byte
//! (`tacflow_test_support::fuzz::{damage_bytes, damage_stamps}`: flips, cuts, chunk sizes and
//! ids, stray and lost SOIs, garbage; timestamps negative, decreasing, repeated, huge, NaN),
//! then read through the decoding source as every face reads it.
//!
//! Each input must end in a clear error, in frames that are all as they were (pixels, sequence
//! and time) with every loss or oddity said (a skipped frame, a note), within a time bound;
//! never a panic, a hang, a frame with wrong numbering or time, or a frame lost without a
//! word. A JPEG whose data does not decode cleanly to its EOI is skipped. One exception is
//! counted apart, [`Outcome::Altered`]: a flipped bit of a coefficient's value leaves a valid
//! JPEG (every code and marker in place) whose pixels differ in one block; nothing in the
//! bytes tells it from a clean frame, and the tracker's image check (`tacflow::integrity`)
//! and the real-frame measurement (`cargo run -p tacflow-io --example frame_damage`) judge
//! what it does to the numbers. The counts by damage and outcome are printed
//! (`-- --nocapture`).

use std::panic::AssertUnwindSafe;
use std::time::{Duration, Instant};

use image::{Rgb, RgbImage};
use tacflow::SplitMix64;
use tacflow_io::avi::AviWriter;
use tacflow_io::readers::MjpegStream;
use tacflow_io::{open, DecodeOptions, Item, JpegDecoder, OpenOptions, Pace, Source, SourceArg};
use tacflow_test_support::fuzz::{
    damage_bytes, damage_stamps, ByteDamage, FrameSpan, Outcome, OutcomeTally, StampVerdict,
    AVI_DAMAGE, MJPEG_DAMAGE, STAMP_DAMAGE,
};

/// Frames of each input: enough for damage in the middle to have frames after it.
const FRAMES: usize = 6;
/// The longest one damaged input may take to read, s (a few ms each when nothing hangs; the
/// bound leaves room for a loaded CI machine, far below any hang).
const READ_BOUND_S: f64 = 5.0;

/// Distinct textured frames (48 x 32: 6 x 4 blocks, dots and a gradient, like a small gel), as
/// JPEG, and their decoded pixels.
fn frames() -> (Vec<Vec<u8>>, Vec<RgbImage>) {
    let mut dec = JpegDecoder::default();
    (0..FRAMES)
        .map(|i| {
            let img = RgbImage::from_fn(48, 32, |x, y| {
                let dot = ((x + 3 * i as u32) % 8 < 3 && (y + i as u32) % 8 < 3) as u8;
                Rgb([
                    (x * 5) as u8 ^ (dot * 200),
                    (y * 7 + i as u32 * 30) as u8,
                    90 + dot * 100,
                ])
            });
            let mut j = Vec::new();
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut j, 85)
                .encode_image(&img)
                .unwrap();
            let px = dec.decode(&j).unwrap();
            (j, px)
        })
        .unzip()
}

/// What reading one input gave.
#[derive(Default)]
struct Read {
    frames: Vec<tacflow_io::Frame>,
    skipped: usize,
    notes: Vec<String>,
    error: Option<String>,
}

fn read_source(source: tacflow_io::Result<Source>) -> Read {
    let mut r = Read::default();
    let source = match source {
        Ok(s) => s,
        Err(e) => {
            r.error = Some(e.to_string());
            return r;
        }
    };
    r.notes = source.notes().to_vec();
    for item in source {
        match item {
            Ok(Item::Frame(f)) => r.frames.push(f),
            Ok(Item::Skipped { .. }) => r.skipped += 1,
            Ok(Item::Gap { reason, .. }) => r.notes.push(reason),
            Err(e) => {
                r.error = Some(e.to_string());
                break;
            }
        }
    }
    r
}

/// Reads with `read`, bounded in time and with panics caught, and judges the result:
/// `expect(sequence)` is the frame's pixels and time there, `None` where no frame was.
fn judge(
    read: impl FnOnce() -> Read,
    expect: &dyn Fn(u64) -> Option<(RgbImage, Option<f64>)>,
    must_note: bool,
    in_jpeg_data: bool,
    tail_may_end: bool,
) -> Outcome {
    let (outcome, why) = judge_why(read, expect, must_note, in_jpeg_data, tail_may_end);
    if outcome == Outcome::SilentlyWrong {
        eprintln!("silently wrong: {why}");
    }
    outcome
}

/// [`judge`], with what was wrong in words.
fn judge_why(
    read: impl FnOnce() -> Read,
    expect: &dyn Fn(u64) -> Option<(RgbImage, Option<f64>)>,
    must_note: bool,
    in_jpeg_data: bool,
    tail_may_end: bool,
) -> (Outcome, String) {
    let wrong = |why: String| (Outcome::SilentlyWrong, why);
    let t0 = Instant::now();
    let Ok(r) = std::panic::catch_unwind(AssertUnwindSafe(read)) else {
        return (Outcome::Panic, String::new());
    };
    if t0.elapsed() > Duration::from_secs_f64(READ_BOUND_S) {
        return (Outcome::Slow, String::new());
    }
    let mut last = None;
    let mut altered = false;
    for f in &r.frames {
        let s = f.info.sequence;
        let Some((px, t)) = expect(s) else {
            return wrong(format!(
                "a frame numbered {s}, which the input did not hold"
            ));
        };
        let time_ok = t.is_none_or(|t| f.info.timestamp_s == t);
        if last.is_some_and(|l| s <= l) || !time_ok {
            return wrong(format!(
                "frame {s} after {last:?} at {} s (want {t:?})",
                f.info.timestamp_s
            ));
        }
        if f.image != px {
            // Only damage inside a JPEG's data can leave it valid with other pixels.
            if !in_jpeg_data {
                return wrong(format!("frame {s} has other pixels"));
            }
            altered = true;
        }
        last = Some(s);
    }
    if let Some(e) = &r.error {
        // An error says what it is; the frames before it were checked above.
        return if e.trim().is_empty() {
            wrong("an empty error".into())
        } else {
            (Outcome::Error, String::new())
        };
    }
    let said = r.skipped > 0 || !r.notes.is_empty();
    // Frames missing between the first number and the last one read, each to be a skipped
    // frame; missing at the end, to be said (a stream without a count may just end).
    let span = last
        .map_or(0, |l: u64| l.saturating_add(1))
        .min(FRAMES as u64) as usize;
    let holes = span.saturating_sub(r.frames.len());
    if holes > r.skipped {
        return wrong(format!(
            "{holes} frame(s) missing among {span}, {} skipped",
            r.skipped
        ));
    }
    if r.frames.len() < FRAMES && !said && !tail_may_end {
        return wrong(format!(
            "{} of {FRAMES} frames read, nothing said",
            r.frames.len()
        ));
    }
    if must_note && r.notes.is_empty() {
        return wrong("no note".into());
    }
    if altered {
        return (Outcome::Altered, String::new());
    }
    if r.frames.len() == FRAMES && r.skipped == 0 && !must_note {
        return (Outcome::Intact, String::new());
    }
    (Outcome::Reported, String::new())
}

/// The AVI file's frame chunks, as [`AviWriter`] lays them out: a 224-byte header, then per
/// frame 8 bytes of chunk header, the data and its padding.
fn avi_spans(jpegs: &[Vec<u8>]) -> Vec<FrameSpan> {
    let mut at = 224;
    jpegs
        .iter()
        .map(|j| {
            let span = FrameSpan {
                header: at,
                data: at + 8,
                len: j.len(),
            };
            at += 8 + j.len() + (j.len() & 1);
            span
        })
        .collect()
}

fn sidecar(rows: &[(u64, f64)]) -> String {
    let mut s = String::from("sequence,timestamp_s,dropped_before\n");
    for (q, t) in rows {
        s.push_str(&format!("{q},{t},0\n"));
    }
    s
}

fn avi_options(pace: Pace) -> OpenOptions {
    OpenOptions {
        pace,
        ..OpenOptions::default()
    }
}

/// The recording's bytes, damaged `per_kind` times by each AVI damage, and its sidecar's
/// rows, damaged by each timestamp damage (replayed at the recorded pace, so that a huge time
/// would hang a replay that waited for it).
fn fuzz_recordings(per_kind: usize, seed: u64) -> OutcomeTally {
    let (jpegs, pixels) = frames();
    let d = tacflow_test_support::TempDir::new("tacflow-io-fuzz", "avi");
    let clean = d.join("clean.avi");
    let mut w = AviWriter::create(&clean, 48, 32, 25.0).unwrap();
    for j in &jpegs {
        w.write_jpeg(j).unwrap();
    }
    w.finish().unwrap();
    let bytes = std::fs::read(&clean).unwrap();
    let spans = avi_spans(&jpegs);
    assert_eq!(&bytes[spans[0].data..spans[0].data + 2], &[0xFF, 0xD8]);
    // 1 ms apart: a paced replay of the clean rows takes 5 ms.
    let rows: Vec<(u64, f64)> = (0..FRAMES as u64)
        .map(|i| (i, 100.0 + i as f64 / 1000.0))
        .collect();
    let mut rng = SplitMix64(seed);
    let mut tally = OutcomeTally::default();
    let path = d.join("fuzz.avi");
    let side = tacflow_io::recording::sidecar_path(&path);
    for &kind in &AVI_DAMAGE {
        for _ in 0..per_kind {
            let bad = tacflow_test_support::fuzz::damage_bytes(&bytes, &spans, kind, &mut rng);
            std::fs::write(&path, &bad).unwrap();
            std::fs::write(&side, sidecar(&rows)).unwrap();
            let expect = |s: u64| {
                let i = usize::try_from(s).ok().filter(|&i| i < FRAMES)?;
                Some((pixels[i].clone(), Some(rows[i].1)))
            };
            let read = || {
                read_source(open(
                    &[SourceArg::Path(path.clone())],
                    &avi_options(Pace::AsFast),
                ))
            };
            tally.add(kind, judge(read, &expect, false, in_jpeg_data(kind), false));
        }
    }
    std::fs::write(&path, &bytes).unwrap();
    for &kind in &STAMP_DAMAGE {
        for _ in 0..per_kind.div_ceil(4) {
            let (text, verdict) = damage_stamps(&rows, kind, &mut rng);
            std::fs::write(&side, text).unwrap();
            let read = || {
                read_source(open(
                    &[SourceArg::Path(path.clone())],
                    &avi_options(Pace::Recorded),
                ))
            };
            let outcome = match &verdict {
                StampVerdict::Refused => {
                    let t0 = Instant::now();
                    match std::panic::catch_unwind(AssertUnwindSafe(read)) {
                        Err(_) => Outcome::Panic,
                        Ok(_) if t0.elapsed() > Duration::from_secs_f64(READ_BOUND_S) => {
                            Outcome::Slow
                        }
                        Ok(r) if r.error.is_some() && r.frames.is_empty() => Outcome::Error,
                        Ok(_) => Outcome::SilentlyWrong,
                    }
                }
                StampVerdict::Noted(stamps) | StampVerdict::Read(stamps) => {
                    let expect = |s: u64| {
                        let i = stamps.iter().position(|r| r.0 == s)?;
                        Some((pixels[i].clone(), Some(stamps[i].1)))
                    };
                    judge(
                        read,
                        &expect,
                        matches!(verdict, StampVerdict::Noted(_)),
                        false,
                        false,
                    )
                }
            };
            tally.add(kind, outcome);
        }
    }
    tally
}

/// A concatenated MJPEG stream (stdin, a pipe), damaged `per_kind` times by each MJPEG damage.
/// Sequences count the stream's frames: a frame lost to damage keeps its number, and a stray
/// SOI makes none.
fn fuzz_streams(per_kind: usize, seed: u64) -> OutcomeTally {
    let (jpegs, pixels) = frames();
    let mut bytes = Vec::new();
    let mut spans = Vec::new();
    for j in &jpegs {
        spans.push(FrameSpan {
            header: bytes.len(),
            data: bytes.len(),
            len: j.len(),
        });
        bytes.extend_from_slice(j);
    }
    let mut rng = SplitMix64(seed);
    let mut tally = OutcomeTally::default();
    for &kind in &MJPEG_DAMAGE {
        for _ in 0..per_kind {
            let bad = damage_bytes(&bytes, &spans, kind, &mut rng);
            let expect = |s: u64| {
                let i = usize::try_from(s).ok().filter(|&i| i < FRAMES)?;
                Some((pixels[i].clone(), None))
            };
            let read = move || {
                let raw = MjpegStream::new(std::io::Cursor::new(bad), "fuzz".into());
                read_source(Ok(Source::spawn(
                    Box::new(raw),
                    DecodeOptions::default(),
                    "fuzz".into(),
                )))
            };
            tally.add(kind, judge(read, &expect, false, in_jpeg_data(kind), true));
        }
    }
    tally
}

/// The damage can fall inside a JPEG's entropy-coded data (and leave it valid).
fn in_jpeg_data(kind: ByteDamage) -> bool {
    matches!(
        kind,
        ByteDamage::Flip | ByteDamage::FrameBit | ByteDamage::StraySoiInside
    )
}

#[test]
fn damaged_recordings_and_timestamps_end_in_an_error_or_said_losses_never_wrong_frames() {
    let t0 = Instant::now();
    let tally = fuzz_recordings(24, 27);
    println!("recordings ({:.1} s):\n{tally}", t0.elapsed().as_secs_f64());
    assert_eq!(tally.count(Outcome::Panic), 0, "{tally}");
    assert_eq!(tally.count(Outcome::Slow), 0, "{tally}");
    assert_eq!(tally.count(Outcome::SilentlyWrong), 0, "{tally}");
    // The mix really ran: some inputs were refused, some read with their losses said.
    assert!(tally.count(Outcome::Error) > 0 && tally.count(Outcome::Reported) > 0);
}

#[test]
fn damaged_mjpeg_streams_keep_their_numbering_and_never_give_wrong_frames() {
    let t0 = Instant::now();
    let tally = fuzz_streams(24, 28);
    println!("streams ({:.1} s):\n{tally}", t0.elapsed().as_secs_f64());
    assert_eq!(tally.count(Outcome::Panic), 0, "{tally}");
    assert_eq!(tally.count(Outcome::Slow), 0, "{tally}");
    assert_eq!(tally.count(Outcome::SilentlyWrong), 0, "{tally}");
    assert!(tally.count(Outcome::Reported) > 0);
}
