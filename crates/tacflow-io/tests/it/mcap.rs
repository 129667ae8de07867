//! MCAP recordings: written by `McapRecorder`, read back by `McapFile` frame for frame, and a
//! file cut at every byte still gives each frame written before the cut and never a wrong one.

use std::path::Path;

use tacflow::FrameInfo;
use tacflow_io::mcap::{image_channels, image_topic, McapFile, McapRecorder};
use tacflow_io::source::{Payload, RawItem, RawSource};
use tacflow_io::{Frame, Pace};

fn tmp(name: &str) -> tacflow_test_support::TempDir {
    tacflow_test_support::TempDir::new("tacflow-io-mcap", name)
}

/// Small, distinct JPEG frames (the bytes are what is checked).
fn jpegs(n: usize) -> Vec<Vec<u8>> {
    (0..n)
        .map(|i| {
            let img = image::RgbImage::from_fn(32, 24, |x, y| {
                image::Rgb([(x * 7 + i as u32 * 40) as u8, (y * 9) as u8, 100])
            });
            let mut buf = Vec::new();
            image::codecs::jpeg::JpegEncoder::new(&mut buf)
                .encode_image(&img)
                .unwrap();
            buf
        })
        .collect()
}

fn frame(sequence: u64, t: f64) -> Frame {
    Frame {
        info: FrameInfo {
            name: format!("f{sequence}"),
            sequence,
            timestamp_s: t,
            received_s: t,
            dropped_before: 0,
        },
        image: image::RgbImage::new(32, 24),
        jpeg: None,
    }
}

/// `(sequence, timestamp_s, jpeg)` of a frame.
type ReadFrame = (u64, f64, Vec<u8>);

/// Each frame of `path`, and the reasons of skipped ones.
fn read_all(path: &Path) -> (Vec<ReadFrame>, Vec<String>) {
    let mut src = McapFile::open(path, None, Pace::AsFast).unwrap();
    let (mut frames, mut skipped) = (Vec::new(), Vec::new());
    while let Some(item) = src.next_raw() {
        match item.unwrap() {
            RawItem::Frame(f) => match f.payload {
                Payload::Jpeg(j) => frames.push((f.sequence, f.timestamp_s, j)),
                _ => panic!("a JPEG recording gave other pixels"),
            },
            RawItem::Skipped { reason, .. } => skipped.push(reason),
            RawItem::Gap { .. } => {}
        }
    }
    (frames, skipped)
}

#[test]
fn frames_come_back_byte_for_byte_with_their_sequence_and_stamp() {
    let d = tmp("roundtrip");
    let path = d.join("rec.mcap");
    let js = jpegs(5);
    let mut rec = McapRecorder::create(&path, &["cam0".into()], false).unwrap();
    // Sequence 2 lost while recording: the reader must see the hole.
    let seqs = [0u64, 1, 3, 4, 5];
    for (j, &s) in js.iter().zip(&seqs) {
        rec.write_frame(0, &frame(s, 10.0 + s as f64 * 0.04), j)
            .unwrap();
    }
    rec.finish().unwrap();
    let channels = image_channels(&path).unwrap();
    assert_eq!(channels.len(), 1);
    assert_eq!(channels[0].topic, image_topic("cam0"));
    let (frames, skipped) = read_all(&path);
    assert!(skipped.is_empty(), "{skipped:?}");
    assert_eq!(frames.len(), 5);
    for ((s, t, j), (want_j, &want_s)) in frames.iter().zip(js.iter().zip(&seqs)) {
        assert_eq!(*s, want_s);
        assert_eq!(*t, 10.0 + want_s as f64 * 0.04);
        assert_eq!(j, want_j);
    }
    // Never overwritten.
    assert!(McapRecorder::create(&path, &["cam0".into()], false).is_err());
}

#[test]
fn a_file_cut_at_any_byte_gives_the_frames_before_the_cut() {
    let d = tmp("cut");
    let path = d.join("rec.mcap");
    let js = jpegs(3);
    let mut rec = McapRecorder::create(&path, &["cam0".into()], false).unwrap();
    // The file's length after the header and channels, and after each frame (flushed).
    let mut ends = vec![std::fs::metadata(&path).unwrap().len()];
    for (i, j) in js.iter().enumerate() {
        rec.write_frame(0, &frame(i as u64, i as f64 * 0.04), j)
            .unwrap();
        ends.push(std::fs::metadata(&path).unwrap().len());
    }
    // Not finished: an interrupted recording. And the finished one, below.
    let data = std::fs::read(&path).unwrap();
    rec.finish().unwrap();
    let cut_path = d.join("cut.mcap");
    for cut in 8..=data.len() {
        std::fs::write(&cut_path, &data[..cut]).unwrap();
        let whole = ends
            .iter()
            .filter(|&&e| e as usize <= cut)
            .count()
            .saturating_sub(1);
        let Ok(mut src) = McapFile::open(&cut_path, None, Pace::AsFast) else {
            // Cut before the channel was declared: an error, never a frame.
            assert!(
                (cut as u64) < ends[0],
                "cut at {cut} refused after the channel"
            );
            continue;
        };
        let mut frames = 0;
        let mut partial = false;
        while let Some(item) = src.next_raw() {
            match item {
                Ok(RawItem::Frame(f)) => {
                    let Payload::Jpeg(j) = f.payload else {
                        panic!()
                    };
                    assert_eq!(j, js[frames], "cut at {cut}: frame {frames} differs");
                    frames += 1;
                }
                Ok(RawItem::Skipped { reason, .. }) => {
                    assert!(reason.contains("interrupted recording"), "{reason}");
                    partial = true;
                }
                Ok(RawItem::Gap { .. }) => panic!("no gap in a file"),
                Err(e) => panic!("cut at {cut}: {e}"),
            }
        }
        assert_eq!(frames, whole, "cut at {cut}");
        assert_eq!(partial, cut as u64 != ends[whole], "cut at {cut}");
    }
    // The finished file reads whole, without a note.
    let (frames, skipped) = read_all(&path);
    assert_eq!((frames.len(), skipped.len()), (3, 0));
}

#[test]
fn foreign_and_damaged_files_are_errors_not_frames() {
    let d = tmp("foreign");
    let text = d.join("notes.mcap");
    std::fs::write(&text, b"hello, not an mcap file").unwrap();
    let e = McapFile::open(&text, None, Pace::AsFast)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("MCAP magic"), "{e}");
    let path = d.join("rec.mcap");
    let mut rec = McapRecorder::create(&path, &["cam0".into(), "cam1".into()], false).unwrap();
    rec.write_frame(0, &frame(0, 0.0), &jpegs(1)[0]).unwrap();
    rec.finish().unwrap();
    let e = McapFile::open(&path, None, Pace::AsFast)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("--topic") && e.contains("/tacflow/cam1/image/compressed"),
        "{e}"
    );
    let e = McapFile::open(&path, Some("/nope"), Pace::AsFast)
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("no CompressedImage or Image topic /nope"), "{e}");
    assert!(McapFile::open(&path, Some("/tacflow/cam1/image/compressed"), Pace::AsFast).is_ok());
}
