//! The AVI writer and reader under interruption and damage: a recording is readable at every
//! moment of its writing, a file cut at any byte gives every whole frame it holds, and damage
//! is resynchronised and reported, never silently dropped or renumbered.

use std::path::Path;
use std::time::Instant;

use image::{Rgb, RgbImage};
use tacflow_io::avi::{AviReader, AviWriter, IndexUse};
use tacflow_io::recording::{read_timestamps, sidecar_path, Recorder};
use tacflow_io::{open, Item, OpenOptions, SourceArg};

fn tmp(name: &str) -> tacflow_test_support::TempDir {
    tacflow_test_support::TempDir::new("tacflow-io-avi", name)
}

/// Small distinct JPEG frames (16 x 16, a few hundred bytes each), so that a test can cut a
/// file at every byte.
fn small_jpegs(n: usize) -> Vec<Vec<u8>> {
    (0..n)
        .map(|i| {
            let img = RgbImage::from_fn(16, 16, |x, y| {
                Rgb([(x * 16) as u8, (y * 16) as u8, (i * 37 % 256) as u8])
            });
            let mut buf = Vec::new();
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, 90)
                .encode_image(&img)
                .unwrap();
            // Odd and even lengths both occur: the chunks' padding is exercised.
            if i % 2 == 1 && buf.len() % 2 == 0 {
                buf.push(0);
            }
            buf
        })
        .collect()
}

/// Writes `jpegs` as a 16 x 16 px AVI at `path`, finished (with its index) or left as a
/// stopped recording leaves it (`finish` false).
fn write_small_avi(path: &Path, jpegs: &[Vec<u8>], finish: bool) {
    let mut w = AviWriter::create(path, 16, 16, 25.0).unwrap();
    for j in jpegs {
        w.write_jpeg(j).unwrap();
    }
    if finish {
        w.finish().unwrap();
    }
}

/// The bytes of each readable frame of `path`, or the reader's error.
fn read_all(path: &Path) -> tacflow_io::Result<(AviReader, Vec<Vec<u8>>)> {
    let mut r = AviReader::open(path)?;
    let mut out = Vec::new();
    for i in 0..r.frames.len() {
        let mut buf = Vec::new();
        r.read_frame(i, &mut buf)?;
        out.push(buf);
    }
    Ok((r, out))
}

/// Where each frame chunk of a file written by [`AviWriter`] lies: the header, then per frame
/// 8 bytes of chunk header, the data and its padding. `(start, end of data, end of padding)`.
fn chunks(jpegs: &[Vec<u8>]) -> Vec<(usize, usize, usize)> {
    let mut at = 224;
    jpegs
        .iter()
        .map(|j| {
            let start = at;
            at += 8 + j.len() + (j.len() & 1);
            (start, start + 8 + j.len(), at)
        })
        .collect()
}

/// Where each frame chunk ends, its padding included.
fn chunk_ends(jpegs: &[Vec<u8>]) -> Vec<usize> {
    chunks(jpegs).iter().map(|c| c.2).collect()
}

/// Asserts that `bytes`, cut at every length from the end of the header on, reads as exactly
/// the frames whose data lies wholly inside the cut, bit for bit; that a cut inside a frame's
/// chunk (its 8-byte header whole) reports that frame as lost; and that a cut file says how it
/// was read.
fn assert_every_cut_keeps_the_whole_frames(bytes: &[u8], jpegs: &[Vec<u8>], what: &str) {
    let d = tmp("cut");
    let path = d.join("cut.avi");
    let chunks = chunks(jpegs);
    for cut in 224..=bytes.len() {
        std::fs::write(&path, &bytes[..cut]).unwrap();
        let (r, frames) = read_all(&path).unwrap_or_else(|e| panic!("{what} cut at {cut}: {e}"));
        let whole = chunks.iter().filter(|c| c.1 <= cut).count();
        assert_eq!(frames.len(), whole, "{what} cut at {cut}");
        for (i, f) in frames.iter().enumerate() {
            assert_eq!(f, &jpegs[i], "{what} cut at {cut}: frame {i}");
        }
        let cut_inside = chunks.get(whole).is_some_and(|c| cut >= c.0 + 8);
        if cut_inside {
            assert_eq!(r.lost.len(), 1, "{what} cut at {cut}: {:?}", r.lost);
            assert!(r.lost[0].reason.contains("ends"), "{:?}", r.lost);
            assert_eq!(r.lost[0].before, whole);
        } else {
            assert!(r.lost.is_empty(), "{what} cut at {cut}: {:?}", r.lost);
        }
        if whole < jpegs.len() {
            assert_ne!(r.index_use, IndexUse::Index, "{what} cut at {cut}");
            assert!(!r.notes.is_empty(), "{what} cut at {cut}: no note");
        }
    }
}

#[test]
fn a_finished_recording_cut_at_any_byte_keeps_every_whole_frame() {
    let jpegs = small_jpegs(5);
    let d = tmp("finished");
    let path = d.join("rec.avi");
    write_small_avi(&path, &jpegs, true);
    let bytes = std::fs::read(&path).unwrap();
    let (r, frames) = read_all(&path).unwrap();
    assert_eq!(r.index_use, IndexUse::Index);
    assert!(r.notes.is_empty(), "{:?}", r.notes);
    assert_eq!(frames, jpegs);
    assert_every_cut_keeps_the_whole_frames(&bytes, &jpegs, "finished");
}

#[test]
fn a_recording_is_readable_after_every_frame_and_when_it_was_never_finished() {
    let jpegs = small_jpegs(5);
    let d = tmp("unfinished");
    let path = d.join("rec.avi");
    let mut w = AviWriter::create(&path, 16, 16, 25.0).unwrap();
    // Readable at every moment: after each frame, the file as it is on disk now (what a kill
    // would leave) holds every frame so far, and states them in its header.
    for (k, j) in jpegs.iter().enumerate() {
        w.write_jpeg(j).unwrap();
        let (r, frames) = read_all(&path).unwrap();
        assert_eq!(frames, jpegs[..=k], "after frame {k}");
        assert_eq!(r.index_use, IndexUse::ScannedNoIndex);
        let bytes = std::fs::read(&path).unwrap();
        let riff = u32::from_le_bytes(bytes[4..8].try_into().unwrap()) as usize;
        assert_eq!(riff + 8, bytes.len(), "the RIFF size is kept current");
    }
    // Never finished (a kill, a power cut): the file, and each cut of it, still reads.
    drop(w);
    let bytes = std::fs::read(&path).unwrap();
    assert_every_cut_keeps_the_whole_frames(&bytes, &jpegs, "unfinished");
    // A file whose header was never rewritten (RIFF size 0, `movi` of size 4: what the
    // writers of before and some others leave) is scanned to its end all the same.
    let mut stale = bytes.clone();
    stale[4..8].copy_from_slice(&0u32.to_le_bytes());
    stale[216..220].copy_from_slice(&4u32.to_le_bytes());
    assert_every_cut_keeps_the_whole_frames(&stale, &jpegs, "stale header");
}

#[test]
fn the_sidecar_keeps_a_row_per_frame_written_and_a_stopped_recording_replays() {
    let jpegs = small_jpegs(4);
    let d = tmp("sidecar");
    let path = d.join("cam0.avi");
    let mut rec = Recorder::create(&path, 16, 16, 25.0).unwrap();
    let frames: Vec<tacflow_io::Frame> = {
        let avi = d.join("src.avi");
        write_small_avi(&avi, &jpegs, true);
        let opts = OpenOptions {
            decode: tacflow_io::DecodeOptions {
                keep_jpeg: true,
                ..Default::default()
            },
            ..Default::default()
        };
        open(&[SourceArg::Path(avi)], &opts)
            .unwrap()
            .map(|i| match i.unwrap() {
                Item::Frame(f) => f,
                other => panic!("{other:?}"),
            })
            .collect()
    };
    for (k, f) in frames.iter().enumerate() {
        rec.write(f, None).unwrap();
        // The row is on disk with its frame, not in a buffer.
        let rows = read_timestamps(&sidecar_path(&path)).unwrap();
        assert_eq!(rows.len(), k + 1);
    }
    // Stopped without finishing: it replays every frame with its recorded sequence.
    drop(rec);
    let items: Vec<Item> = open(&[SourceArg::Path(path.clone())], &OpenOptions::default())
        .unwrap()
        .map(Result::unwrap)
        .collect();
    let seqs: Vec<u64> = items
        .iter()
        .map(|i| match i {
            Item::Frame(f) => f.info.sequence,
            other => panic!("{other:?}"),
        })
        .collect();
    assert_eq!(seqs, [0, 1, 2, 3]);
}

/// A 40-frame AVI without an index (as a stopped recording is), and its frames.
fn unindexed(d: &Path, name: &str) -> (std::path::PathBuf, Vec<Vec<u8>>) {
    let jpegs = small_jpegs(40);
    let path = d.join(name);
    write_small_avi(&path, &jpegs, false);
    (path, jpegs)
}

#[test]
fn a_chunk_size_off_by_one_is_mended_and_said() {
    let d = tmp("off-by-one");
    for (victim, delta) in [(3usize, 1i64), (4, 1), (7, -1), (10, 2)] {
        let (path, jpegs) = unindexed(&d, &format!("v{victim}{delta}.avi"));
        let mut bytes = std::fs::read(&path).unwrap();
        let at = chunk_ends(&jpegs)[victim - 1] + 4;
        let size = u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
        bytes[at..at + 4].copy_from_slice(&((i64::from(size) + delta) as u32).to_le_bytes());
        std::fs::write(&path, &bytes).unwrap();
        let (r, frames) = read_all(&path).unwrap();
        // Every later frame is still read, at its own place; the damage is said.
        let lost = r.lost.len();
        assert_eq!(
            frames.len() + lost,
            40,
            "size {delta:+} at frame {victim}: {:?}",
            r.lost
        );
        assert!(lost <= 1, "{:?}", r.lost);
        assert!(
            !r.notes.is_empty() || lost == 1,
            "size {delta:+} at frame {victim}: nothing said"
        );
        for (k, jpeg) in jpegs.iter().enumerate().skip(victim + 1) {
            assert!(
                frames.contains(jpeg),
                "size {delta:+} at frame {victim}: frame {k} lost"
            );
        }
    }
}

#[test]
fn a_damaged_chunk_id_is_one_lost_frame_and_later_sequences_keep_their_places() {
    let d = tmp("bad-id");
    let (path, jpegs) = unindexed(&d, "rec.avi");
    let mut bytes = std::fs::read(&path).unwrap();
    let at = chunk_ends(&jpegs)[9]; // frame 10's chunk header
    bytes[at..at + 4].copy_from_slice(&[0x13, 0x37, 0xEE, 0x01]);
    std::fs::write(&path, &bytes).unwrap();
    let mut skipped = Vec::new();
    let mut seqs = Vec::new();
    for item in open(&[SourceArg::Path(path)], &OpenOptions::default()).unwrap() {
        match item.unwrap() {
            Item::Frame(f) => seqs.push(f.info.sequence),
            Item::Skipped { sequence, reason } => skipped.push((sequence, reason)),
            Item::Gap { .. } => panic!("a file has no gaps"),
        }
    }
    assert_eq!(skipped.len(), 1, "{skipped:?}");
    assert_eq!(skipped[0].0, 10);
    assert!(skipped[0].1.contains("resynchronised"), "{skipped:?}");
    let expected: Vec<u64> = (0..40).filter(|&k| k != 10).collect();
    assert_eq!(seqs, expected);
}

#[test]
fn an_index_out_of_file_order_or_short_of_the_header_is_not_trusted() {
    let d = tmp("index");
    let jpegs = small_jpegs(6);
    let path = d.join("rec.avi");
    write_small_avi(&path, &jpegs, true);
    let bytes = std::fs::read(&path).unwrap();
    let idx = bytes.len() - 16 * 6;
    // Entries 2 and 3 swapped: every entry names a real chunk, but not in file order.
    let mut swapped = bytes.clone();
    let (e2, e3) = (idx + 32, idx + 48);
    let tmp_entry: Vec<u8> = swapped[e2..e2 + 16].to_vec();
    swapped.copy_within(e3..e3 + 16, e2);
    swapped[e3..e3 + 16].copy_from_slice(&tmp_entry);
    let p = d.join("swapped.avi");
    std::fs::write(&p, &swapped).unwrap();
    let (r, frames) = read_all(&p).unwrap();
    assert_eq!(r.index_use, IndexUse::ScannedDamagedIndex);
    assert!(
        r.notes.iter().any(|n| n.contains("file order")),
        "{:?}",
        r.notes
    );
    assert_eq!(frames, jpegs, "the frames in file order");
    // An index that lost its last two entries (its size says 4): the header's count of 6
    // sends the reader to scan, which finds all 6.
    let mut short = bytes[..bytes.len() - 32].to_vec();
    let at = idx - 4;
    short[at..at + 4].copy_from_slice(&(16u32 * 4).to_le_bytes());
    let riff = (short.len() - 8) as u32;
    short[4..8].copy_from_slice(&riff.to_le_bytes());
    let p = d.join("short.avi");
    std::fs::write(&p, &short).unwrap();
    let (r, frames) = read_all(&p).unwrap();
    assert_eq!(frames, jpegs);
    assert!(
        r.notes.iter().any(|n| n.contains("the header states 6")),
        "{:?}",
        r.notes
    );
}

/// An AVI as MATLAB's VideoWriter and audio-first muxers write it: stream 0 is audio, the
/// video is stream 1 (chunks `01dc`), its stream header's handler is `DIB ` and its format's
/// compression `MJPG`.
fn audio_first_avi(jpegs: &[Vec<u8>]) -> Vec<u8> {
    fn chunk(out: &mut Vec<u8>, id: &[u8; 4], body: &[u8]) {
        out.extend_from_slice(id);
        out.extend_from_slice(&(body.len() as u32).to_le_bytes());
        out.extend_from_slice(body);
        if body.len() % 2 == 1 {
            out.push(0);
        }
    }
    fn list(out: &mut Vec<u8>, kind: &[u8; 4], body: &[u8]) {
        let mut b = kind.to_vec();
        b.extend_from_slice(body);
        chunk(out, b"LIST", &b);
    }
    let le = |vs: &[u32]| -> Vec<u8> { vs.iter().flat_map(|v| v.to_le_bytes()).collect() };
    let mut avih = le(&[40_000, 0, 0, 0, jpegs.len() as u32, 0, 2, 0, 16, 16]);
    avih.extend_from_slice(&[0; 16]);
    let mut auds = Vec::new();
    let mut strh_a = b"auds\x01\0\0\0".to_vec();
    strh_a.extend_from_slice(&le(&[0, 0, 0, 1, 8000, 0, 0, 0, 0, 0, 0, 0]));
    chunk(&mut auds, b"strh", &strh_a);
    chunk(
        &mut auds,
        b"strf",
        &le(&[0x0001_0001, 8000, 8000, 0x0008_0001]),
    );
    let mut vids = Vec::new();
    let mut strh_v = b"vidsDIB ".to_vec();
    strh_v.extend_from_slice(&le(&[0, 0, 0, 1, 25, 0, jpegs.len() as u32, 0, 0, 0, 0, 0]));
    chunk(&mut vids, b"strh", &strh_v);
    let mut strf = le(&[40, 16, 16]);
    strf.extend_from_slice(&1u16.to_le_bytes());
    strf.extend_from_slice(&24u16.to_le_bytes());
    strf.extend_from_slice(b"MJPG");
    strf.extend_from_slice(&le(&[768, 0, 0, 0, 0]));
    chunk(&mut vids, b"strf", &strf);
    let mut hdrl = Vec::new();
    chunk(&mut hdrl, b"avih", &avih);
    list(&mut hdrl, b"strl", &auds);
    list(&mut hdrl, b"strl", &vids);
    let mut movi = Vec::new();
    for j in jpegs {
        chunk(&mut movi, b"00wb", &[0u8; 320]);
        chunk(&mut movi, b"01dc", j);
    }
    let mut body = b"AVI ".to_vec();
    list(&mut body, b"hdrl", &hdrl);
    list(&mut body, b"movi", &movi);
    let mut out = Vec::new();
    chunk(&mut out, b"RIFF", &body);
    out
}

#[test]
fn the_video_stream_is_found_by_its_type_and_its_codec_by_the_format() {
    let d = tmp("stream1");
    let jpegs = small_jpegs(5);
    let path = d.join("matlab.avi");
    std::fs::write(&path, audio_first_avi(&jpegs)).unwrap();
    let (r, frames) = read_all(&path).unwrap();
    assert_eq!((r.width, r.height), (16, 16));
    assert_eq!(
        frames, jpegs,
        "the video chunks (01dc), not the audio (00wb)"
    );
    assert!((r.fps - 25.0).abs() < 1e-9);
}

#[test]
fn claimed_sizes_are_bounded_and_a_zero_tail_is_read_in_linear_time() {
    let d = tmp("sizes");
    let (path, jpegs) = unindexed(&d, "rec.avi");
    let bytes = std::fs::read(&path).unwrap();
    // A `hdrl` list claiming 0xFFFFFFF0 bytes: read as far as the file goes, not allocated.
    let mut huge = bytes.clone();
    huge[16..20].copy_from_slice(&0xFFFF_FFF0u32.to_le_bytes());
    let p = d.join("huge-hdrl.avi");
    std::fs::write(&p, &huge).unwrap();
    // The list now swallows the file: there is no `movi` list left to find; a clear error.
    let e = AviReader::open(&p).unwrap_err().to_string();
    assert!(e.contains("movi"), "{e}");
    // A zero-filled tail of 32 MiB after the frames (a preallocated file that was not
    // filled): every frame, and the tail said, in well under the seconds a chunk-by-chunk
    // walk of 8-byte steps takes.
    let mut zeros = bytes.clone();
    zeros.resize(bytes.len() + (32 << 20), 0);
    let p = d.join("zero-tail.avi");
    std::fs::write(&p, &zeros).unwrap();
    let started = Instant::now();
    let (r, frames) = read_all(&p).unwrap();
    let took = started.elapsed().as_secs_f64();
    assert_eq!(frames, jpegs);
    assert!(
        r.notes.iter().any(|n| n.contains("hold no chunk")),
        "{:?}",
        r.notes
    );
    assert!(took < 5.0, "a 32 MiB zero tail took {took:.1} s");
}

#[test]
fn an_opendml_file_reads_its_extension_parts() {
    let d = tmp("avix");
    let jpegs = small_jpegs(7);
    let path = d.join("odml.avi");
    write_small_avi(&path, &jpegs[..4], true);
    // A RIFF 'AVIX' part after the first RIFF, its own `movi` list holding the other frames
    // (what OpenDML writers add past each gigabyte).
    let mut movi = b"movi".to_vec();
    for j in &jpegs[4..] {
        movi.extend_from_slice(b"00dc");
        movi.extend_from_slice(&(j.len() as u32).to_le_bytes());
        movi.extend_from_slice(j);
        if j.len() % 2 == 1 {
            movi.push(0);
        }
    }
    let mut avix = b"AVIXLIST".to_vec();
    avix.extend_from_slice(&(movi.len() as u32).to_le_bytes());
    avix.extend_from_slice(&movi);
    let mut bytes = std::fs::read(&path).unwrap();
    bytes.extend_from_slice(b"RIFF");
    bytes.extend_from_slice(&(avix.len() as u32).to_le_bytes());
    bytes.extend_from_slice(&avix);
    std::fs::write(&path, &bytes).unwrap();
    let (r, frames) = read_all(&path).unwrap();
    assert_eq!(frames, jpegs, "both parts, in order");
    assert!(
        r.notes.iter().any(|n| n.contains("OpenDML")),
        "{:?}",
        r.notes
    );
}

#[test]
fn a_stopped_recordings_last_frame_without_its_row_is_lost_after_the_rows_sequences() {
    let d = tmp("no-row");
    let jpegs = small_jpegs(3);
    let path = d.join("cam0.avi");
    write_small_avi(&path, &jpegs, false);
    // The camera's own sequences; the third frame's row was never written (a kill between
    // the frame and its row).
    std::fs::write(
        sidecar_path(&path),
        "sequence,timestamp_s,dropped_before\n500,10.0,0\n501,10.04,0\n",
    )
    .unwrap();
    let items: Vec<Item> = open(&[SourceArg::Path(path)], &OpenOptions::default())
        .unwrap()
        .map(Result::unwrap)
        .collect();
    let seen: Vec<(u64, bool)> = items
        .iter()
        .map(|i| match i {
            Item::Frame(f) => (f.info.sequence, true),
            Item::Skipped { sequence, reason } => {
                assert!(reason.contains("no timestamp row"), "{reason}");
                (*sequence, false)
            }
            Item::Gap { .. } => panic!("a file has no gaps"),
        })
        .collect();
    assert_eq!(seen, [(500, true), (501, true), (502, false)]);
}
