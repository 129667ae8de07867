//! Every source without a camera: recordings made at test time from the shared real frames.

use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::time::Duration;

use image::RgbImage;
use tacflow_io::avi::{AviReader, AviWriter, IndexUse};
use tacflow_io::camera::{
    self, Camera, CameraRequest, CaptureDevice, Captured, DeviceOpener, FormatOffer,
};
use tacflow_io::jpeg::{strip_huffman_tables, JpegDecoder};
use tacflow_io::readers::{MjpegStream, RawRgbStream};
use tacflow_io::recording::Recorder;
use tacflow_io::source::{DecodeStage, Payload, RawFrame, RawItem, RawSource};
use tacflow_io::{open, DctScale, DecodeOptions, Item, OpenOptions, Pace, SourceArg};

/// The GelSight Mini sequence of the shared samples (`tacflow_test_support::samples_dir`).
fn samples() -> PathBuf {
    tacflow_test_support::samples_dir().join("gsmini-press-slide")
}

fn real_frame(i: usize) -> RgbImage {
    image::open(samples().join(format!("frame_{i:04}.png")))
        .unwrap()
        .to_rgb8()
}

fn jpeg_of(img: &RgbImage) -> Vec<u8> {
    let mut buf = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, 90)
        .encode_image(img)
        .unwrap();
    buf
}

fn tmp(name: &str) -> tacflow_test_support::TempDir {
    tacflow_test_support::TempDir::new("tacflow-io-test", name)
}

fn write_avi(path: &Path, jpegs: &[Vec<u8>], w: u32, h: u32) {
    let mut wr = AviWriter::create(path, w, h, 25.0).unwrap();
    for j in jpegs {
        wr.write_jpeg(j).unwrap();
    }
    wr.finish().unwrap();
}

fn frames_of(
    items: impl IntoIterator<Item = tacflow_io::Result<Item>>,
) -> (Vec<tacflow_io::Frame>, Vec<(u64, String)>) {
    let (mut f, mut s) = (Vec::new(), Vec::new());
    for it in items {
        match it.unwrap() {
            Item::Frame(x) => f.push(x),
            Item::Skipped { sequence, reason } => s.push((sequence, reason)),
            Item::Gap { .. } => {}
        }
    }
    (f, s)
}

#[test]
fn mjpeg_avi_of_real_frames_reads_back_bit_exact_in_order() {
    let d = tmp("avi");
    let jpegs: Vec<Vec<u8>> = (0..40).map(|i| jpeg_of(&real_frame(i * 5))).collect();
    let path = d.join("rec.avi");
    write_avi(&path, &jpegs, 320, 240);
    let r = AviReader::open(&path).unwrap();
    assert_eq!(
        (r.width, r.height, r.frames.len(), r.index_use),
        (320, 240, 40, IndexUse::Index)
    );
    assert!((r.fps - 25.0).abs() < 1e-9);
    let mut opts = OpenOptions::default();
    opts.decode.keep_jpeg = true;
    let (frames, skipped) = frames_of(open(&[SourceArg::Path(path)], &opts).unwrap());
    assert!(skipped.is_empty());
    assert_eq!(frames.len(), 40);
    let mut dec = JpegDecoder::default();
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(f.info.sequence, i as u64);
        assert_eq!(f.info.dropped_before, 0);
        assert!((f.info.timestamp_s - i as f64 / 25.0).abs() < 1e-9);
        assert_eq!(
            f.jpeg.as_deref(),
            Some(&jpegs[i][..]),
            "bytes are copied unchanged"
        );
        assert_eq!(f.image, dec.decode(&jpegs[i]).unwrap());
    }
}

#[test]
fn damaged_index_falls_back_to_scanning_movi() {
    let d = tmp("damaged");
    let jpegs: Vec<Vec<u8>> = (0..6).map(|i| jpeg_of(&real_frame(i * 30))).collect();
    let path = d.join("rec.avi");
    write_avi(&path, &jpegs, 320, 240);
    let mut bytes = std::fs::read(&path).unwrap();
    // idx1 is the last chunk: corrupt the offset of its third entry.
    let idx = bytes.len() - 16 * 6;
    bytes[idx + 2 * 16 + 8..idx + 2 * 16 + 12].copy_from_slice(&0xFFFF_FF00u32.to_le_bytes());
    std::fs::write(&path, &bytes).unwrap();
    let r = AviReader::open(&path).unwrap();
    assert_eq!(r.index_use, IndexUse::ScannedDamagedIndex);
    assert_eq!(r.frames.len(), 6);
    // And with the index cut off entirely (a recording that was not finished).
    let cut = d.join("cut.avi");
    std::fs::write(&cut, &bytes[..idx - 8 - 1000]).unwrap();
    let r = AviReader::open(&cut).unwrap();
    assert_eq!(r.index_use, IndexUse::ScannedNoIndex);
    assert_eq!(r.frames.len(), 5, "the cut last frame is not listed");
    let (frames, _) = frames_of(open(&[SourceArg::Path(path)], &OpenOptions::default()).unwrap());
    assert_eq!(frames.len(), 6);
    assert_eq!(
        frames[5].image,
        JpegDecoder::default().decode(&jpegs[5]).unwrap()
    );
}

#[test]
fn full_resolution_frames_arrive_dct_scaled_and_cropped_as_the_gelsight_preset() {
    let d = tmp("big");
    let jpegs: Vec<Vec<u8>> = [0usize, 100, 150]
        .iter()
        .map(|&i| {
            let big = image::imageops::resize(
                &real_frame(i),
                3280,
                2464,
                image::imageops::FilterType::Triangle,
            );
            jpeg_of(&big)
        })
        .collect();
    let path = d.join("big.avi");
    write_avi(&path, &jpegs, 3280, 2464);
    let mut opts = OpenOptions::default();
    opts.decode.scale = DctScale::Eighth;
    let (f, _) = frames_of(open(&[SourceArg::Path(path.clone())], &opts).unwrap());
    assert_eq!(f.len(), 3);
    assert!(f.iter().all(|f| f.image.dimensions() == (410, 308)));
    opts.decode = tacflow_io::gelsight_mini().decode;
    let (f, _) = frames_of(open(&[SourceArg::Path(path)], &opts).unwrap());
    assert!(
        f.iter().all(|f| f.image.dimensions() == (294, 220)),
        "{:?}",
        f[0].image.dimensions()
    );
    // The 1/8 decode looks like the real frame shrunk (same scene, not garbage).
    let small = image::imageops::resize(
        &real_frame(100),
        410,
        308,
        image::imageops::FilterType::Triangle,
    );
    let mut opts = OpenOptions::default();
    opts.decode.scale = DctScale::Eighth;
    let (f, _) = frames_of(open(&[SourceArg::Path(d.join("big.avi"))], &opts).unwrap());
    let mad: f64 = f[1]
        .image
        .as_raw()
        .iter()
        .zip(small.as_raw())
        .map(|(a, b)| (f64::from(*a) - f64::from(*b)).abs())
        .sum::<f64>()
        / small.as_raw().len() as f64;
    assert!(mad < 4.0, "mean abs difference {mad}");
}

#[test]
fn raw_mjpeg_stream_skips_a_truncated_frame_and_names_its_sequence() {
    let d = tmp("mjpeg");
    let jpegs: Vec<Vec<u8>> = (0..5).map(|i| jpeg_of(&real_frame(i * 40))).collect();
    let mut stream = Vec::new();
    for (i, j) in jpegs.iter().enumerate() {
        if i == 2 {
            stream.extend_from_slice(&j[..j.len() / 2]); // truncated: no EOI
        } else {
            stream.extend_from_slice(j);
        }
    }
    let path = d.join("s.mjpeg");
    std::fs::write(&path, &stream).unwrap();
    let (frames, skipped) =
        frames_of(open(&[SourceArg::Path(path)], &OpenOptions::default()).unwrap());
    assert_eq!(
        frames.iter().map(|f| f.info.sequence).collect::<Vec<_>>(),
        [0, 1, 3, 4]
    );
    assert_eq!(skipped.len(), 1);
    assert_eq!(skipped[0].0, 2);
    assert!(skipped[0].1.contains("truncated"), "{}", skipped[0].1);
    assert_eq!(frames[2].info.dropped_before, 1);
    // A stream that ends inside the last frame reports it too.
    let mut tail = jpegs[0].clone();
    tail.extend_from_slice(&jpegs[1][..300]);
    let (frames, skipped) = frames_of(open_stream(tail));
    assert_eq!((frames.len(), skipped.len(), skipped[0].0), (1, 1, 1));
    assert!(skipped[0].1.contains("no EOI"), "{}", skipped[0].1);
}

fn open_stream(bytes: Vec<u8>) -> impl Iterator<Item = tacflow_io::Result<Item>> {
    let raw = MjpegStream::new(Cursor::new(bytes), "pipe".into());
    tacflow_io::Source::spawn(Box::new(raw), DecodeOptions::default(), "pipe".into())
}

#[test]
fn a_truncated_jpeg_in_an_avi_is_skipped_never_half_decoded() {
    let d = tmp("avitrunc");
    let mut jpegs: Vec<Vec<u8>> = (0..4).map(|i| jpeg_of(&real_frame(i * 50))).collect();
    let n = jpegs[1].len();
    jpegs[1].truncate(n - 2000); // a USB transfer cut short
    let path = d.join("t.avi");
    write_avi(&path, &jpegs, 320, 240);
    let (frames, skipped) =
        frames_of(open(&[SourceArg::Path(path)], &OpenOptions::default()).unwrap());
    assert_eq!(
        frames.iter().map(|f| f.info.sequence).collect::<Vec<_>>(),
        [0, 2, 3]
    );
    assert_eq!(skipped.iter().map(|s| s.0).collect::<Vec<_>>(), [1]);
    assert!(skipped[0].1.contains("premature end"), "{}", skipped[0].1);
}

#[test]
fn uvc_frames_without_huffman_tables_decode() {
    let d = tmp("uvc");
    let jpegs: Vec<Vec<u8>> = (0..3).map(|i| jpeg_of(&real_frame(i * 70))).collect();
    let stripped: Vec<Vec<u8>> = jpegs
        .iter()
        .map(|j| strip_huffman_tables(j).unwrap())
        .collect();
    let path = d.join("uvc.avi");
    write_avi(&path, &stripped, 320, 240);
    let (frames, skipped) =
        frames_of(open(&[SourceArg::Path(path)], &OpenOptions::default()).unwrap());
    assert!(skipped.is_empty(), "{skipped:?}");
    for (f, j) in frames.iter().zip(&jpegs) {
        assert_eq!(f.image, JpegDecoder::default().decode(j).unwrap());
    }
}

#[test]
fn stdin_style_streams_of_jpegs_and_raw_rgb() {
    let a = real_frame(0);
    let b = real_frame(120);
    let mut raw = a.as_raw().clone();
    raw.extend_from_slice(b.as_raw());
    raw.extend_from_slice(&b.as_raw()[..1000]); // a cut last frame
    let src = RawRgbStream::new(Cursor::new(raw), 320, 240, "stdin".into());
    let (f, s) = frames_of(tacflow_io::Source::spawn(
        Box::new(src),
        DecodeOptions::default(),
        "stdin".into(),
    ));
    assert_eq!(f.len(), 2);
    assert_eq!(f[1].image, b);
    assert_eq!(s.len(), 1);
    assert!(s[0].1.contains("ends inside a frame"));
    let mut cat = jpeg_of(&a);
    cat.extend_from_slice(&jpeg_of(&b));
    let (f, s) = frames_of(open_stream(cat));
    assert_eq!((f.len(), s.len()), (2, 0));
    assert!(f[1].info.timestamp_s >= f[0].info.timestamp_s);
}

#[test]
fn folders_are_read_in_natural_order_without_the_reference() {
    let d = tmp("natural");
    let img = real_frame(0);
    for n in ["sample_29.png", "sample_3.png", "sample_100.png", "ref.png"] {
        img.save(d.join(n)).unwrap();
    }
    let opts = OpenOptions {
        exclude: Some(d.join("ref.png")),
        ..OpenOptions::default()
    };
    let (f, _) = frames_of(open(&[SourceArg::Path(d.to_path_buf())], &opts).unwrap());
    let names: Vec<String> = f
        .iter()
        .map(|f| {
            Path::new(&f.info.name)
                .file_name()
                .unwrap()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    assert_eq!(names, ["sample_3.png", "sample_29.png", "sample_100.png"]);
}

/// A text file (or an empty one) given as a video is refused by name before ffmpeg sees it
/// (ffmpeg's `tty` demuxer would render the text as frames); a folder without images is named.
#[test]
fn a_text_file_is_not_a_video_and_an_empty_folder_is_named() {
    let d = tmp("not-media");
    let text = d.join("readme.txt");
    std::fs::write(&text, "tacflow: tactile features\nline two, caf\u{e9}\n").unwrap();
    let empty = d.join("empty.log");
    std::fs::write(&empty, b"").unwrap();
    for (p, why) in [(&text, "it holds text"), (&empty, "the file is empty")] {
        let err = open(&[SourceArg::Path(p.clone())], &OpenOptions::default())
            .err()
            .unwrap_or_else(|| panic!("{} opened as a video", p.display()));
        assert!(
            matches!(&err, tacflow_io::IoError::NotMedia { path, .. } if path == p),
            "{err:?}"
        );
        let msg = err.to_string();
        assert!(
            msg.contains("is not an image or a video") && msg.contains(why),
            "{msg}"
        );
    }
    let folder = d.join("no-images");
    std::fs::create_dir(&folder).unwrap();
    std::fs::write(folder.join("notes.txt"), "x").unwrap();
    let err = open(&[SourceArg::Path(folder.clone())], &OpenOptions::default())
        .err()
        .expect("a folder without images opened");
    let msg = err.to_string();
    assert!(
        msg.contains("no PNG or JPEG file") && msg.contains(&*folder.to_string_lossy()),
        "{msg}"
    );
}

/// Records real frames stamped `(sequence, timestamp_s)` to `path` (and its sidecar).
fn record_stamped(path: &Path, stamps: &[(u64, f64)]) {
    let mut rec = Recorder::create(path, 320, 240, 25.0).unwrap();
    let mut stage = DecodeStage::new(DecodeOptions {
        keep_jpeg: true,
        ..DecodeOptions::default()
    });
    for (k, &(sequence, timestamp_s)) in stamps.iter().enumerate() {
        let raw = RawItem::Frame(RawFrame {
            sequence,
            timestamp_s,
            name: "cam".into(),
            payload: Payload::Jpeg(jpeg_of(&real_frame(k * 10))),
        });
        let Item::Frame(f) = stage.decode(raw) else {
            panic!("decodes")
        };
        rec.write(&f, None).unwrap();
    }
    rec.finish().unwrap();
}

/// Replays the recording at `path` at its recorded rate: its frames and the seconds it took.
fn replay(path: &Path) -> (Vec<tacflow_io::Frame>, f64) {
    let opts = OpenOptions {
        pace: Pace::Recorded,
        ..OpenOptions::default()
    };
    let t0 = std::time::Instant::now();
    let (f, _) = frames_of(open(&[SourceArg::Path(path.to_path_buf())], &opts).unwrap());
    (f, t0.elapsed().as_secs_f64())
}

/// A recording whose timestamps jump by 1e9 s and then to 1.8e19 s (a clock reset, a damaged
/// sidecar) replays at its recorded rate without sleeping through the jumps or panicking, and
/// the largest sequence number there is counts no wrapped loss.
#[test]
fn a_replay_does_not_sleep_through_a_timestamp_jump_and_the_last_sequence_does_not_wrap() {
    let d = tmp("rec-jump");
    let path = d.join("cam0.avi");
    let stamps = [
        (0u64, 0.0),
        (1, 0.04),
        (2, 1e9),
        (3, 1e9 + 0.04),
        (4, 1.8e19),
        (u64::MAX, 1.8e19 + 1.0),
    ];
    record_stamped(&path, &stamps);
    let (f, took) = replay(&path);
    assert_eq!(f.len(), stamps.len());
    // The two 40 ms steps are kept; the jumps are not waited for.
    assert!((0.07..5.0).contains(&took), "took {took} s");
    assert_eq!(f[5].info.sequence, u64::MAX);
    assert_eq!(f[5].info.dropped_before, u64::MAX - 5);
}

#[test]
fn a_recording_replays_its_timestamps_at_the_recorded_rate() {
    let d = tmp("rec");
    let path = d.join("cam0.avi");
    let stamps: Vec<(u64, f64)> = [0u64, 1, 2, 5, 6]
        .iter()
        .map(|&seq| (seq, 100.0 + 0.04 * seq as f64))
        .collect();
    record_stamped(&path, &stamps);
    assert!(
        Recorder::create(&path, 320, 240, 25.0).is_err(),
        "never overwrites"
    );
    let (f, took) = replay(&path);
    assert_eq!(
        f.iter().map(|f| f.info.sequence).collect::<Vec<_>>(),
        [0, 1, 2, 5, 6]
    );
    assert_eq!(f[3].info.dropped_before, 2);
    assert!((f[4].info.timestamp_s - 100.24).abs() < 1e-9);
    assert!(took >= 0.23, "replayed at the recorded rate, took {took} s");
}

// ---------- cameras, through a mock device ----------

struct MockDevice {
    offers: Vec<FormatOffer>,
    busy: bool,
    frames_left: usize,
    jpeg: Vec<u8>,
}

impl CaptureDevice for MockDevice {
    fn offers(&mut self) -> std::io::Result<Vec<FormatOffer>> {
        Ok(self.offers.clone())
    }
    fn start(&mut self, _: &FormatOffer, _: Option<f64>) -> std::io::Result<()> {
        if self.busy {
            Err(std::io::Error::from_raw_os_error(16))
        } else {
            Ok(())
        }
    }
    fn capture(&mut self) -> std::io::Result<Captured> {
        if self.frames_left == 0 {
            return Err(std::io::Error::from_raw_os_error(19)); // ENODEV: unplugged
        }
        self.frames_left -= 1;
        std::thread::sleep(Duration::from_millis(2));
        Ok(Captured {
            data: self.jpeg.clone(),
            driver_timestamp_s: None,
            error_flag: false,
        })
    }
}

/// Opens mock devices: `absent_for` failed opens after the first, each session `frames` long.
struct MockOpener {
    offers: Vec<FormatOffer>,
    busy: bool,
    present: bool,
    opens: usize,
    absent_for: usize,
    frames: usize,
    jpeg: Vec<u8>,
}

impl DeviceOpener for MockOpener {
    fn name(&self) -> String {
        "/dev/mock0".into()
    }
    fn open(&mut self) -> std::io::Result<Box<dyn CaptureDevice>> {
        self.opens += 1;
        if !self.present || (self.opens > 1 && self.opens <= 1 + self.absent_for) {
            return Err(std::io::Error::from_raw_os_error(2));
        }
        Ok(Box::new(MockDevice {
            offers: self.offers.clone(),
            busy: self.busy,
            frames_left: self.frames,
            jpeg: self.jpeg.clone(),
        }))
    }
    fn available(&self) -> Vec<String> {
        vec!["/dev/video7".into()]
    }
}

fn offer(f: &[u8; 4], w: u32, h: u32, fps: &[f64]) -> FormatOffer {
    FormatOffer {
        fourcc: *f,
        width: w,
        height: h,
        fps: fps.to_vec(),
    }
}

fn mini_offers() -> Vec<FormatOffer> {
    vec![
        offer(b"YUYV", 640, 480, &[30.0]),
        offer(b"MJPG", 3280, 2464, &[25.0]),
        offer(b"MJPG", 1920, 1080, &[30.0]),
        offer(b"H264", 3840, 2160, &[30.0]),
    ]
}

fn opener(offers: Vec<FormatOffer>) -> MockOpener {
    MockOpener {
        offers,
        busy: false,
        present: true,
        opens: 0,
        absent_for: 0,
        frames: 1000,
        jpeg: jpeg_of(&real_frame(0)),
    }
}

#[test]
fn negotiation_picks_the_usable_format_and_lists_offers_when_none_fits() {
    let offers = mini_offers();
    let any = camera::negotiate(&offers, &CameraRequest::default()).unwrap();
    assert_eq!(
        (any.fourcc, any.width),
        (*b"MJPG", 3280),
        "largest usable, not the H264 one"
    );
    let yuyv = CameraRequest {
        fourcc: Some(*b"YUYV"),
        ..CameraRequest::default()
    };
    assert_eq!(camera::negotiate(&offers, &yuyv).unwrap().width, 640);
    let mini = tacflow_io::gelsight_mini().request;
    assert_eq!(camera::negotiate(&offers, &mini).unwrap(), offers[1]);
    let want = CameraRequest {
        size: Some((3280, 2464)),
        fps: Some(60.0),
        ..CameraRequest::default()
    };
    let err = Camera::open(Box::new(opener(offers.clone())), want)
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("no usable format")
            && err.contains("MJPG 3280x2464 @ 25.0000 fps")
            && err.contains("YUYV 640x480"),
        "{err}"
    );
    let mut busy = opener(offers);
    busy.busy = true;
    let err = Camera::open(Box::new(busy), CameraRequest::default())
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("busy") && err.contains("MJPG 1920x1080"),
        "{err}"
    );
}

#[test]
fn a_missing_device_is_a_clear_error_listing_what_exists() {
    let mut o = opener(mini_offers());
    o.present = false;
    let err = Camera::open(Box::new(o), CameraRequest::default())
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("/dev/mock0: no such device") && err.contains("/dev/video7"),
        "{err}"
    );
    // The real V4L2 path: a node that does not exist.
    let err = tacflow_io::open(
        &[SourceArg::Camera("/dev/video-tacflow-none".into())],
        &OpenOptions::default(),
    )
    .err()
    .unwrap()
    .to_string();
    assert!(err.contains("no such device"), "{err}");
}

#[test]
fn an_unplugged_camera_reconnects_and_the_gap_is_reported() {
    let mut o = opener(mini_offers());
    o.frames = 3;
    o.absent_for = 2; // two failed reopen tries: 100 + 200 ms of backoff
    let req = CameraRequest {
        size: Some((3280, 2464)),
        fps: Some(25.0),
        fourcc: None,
    };
    let mut cam = Camera::open(Box::new(o), req).unwrap();
    cam.reconnect_timeout = Duration::from_secs(5);
    let mut items = Vec::new();
    while items.len() < 6 {
        items.push(cam.next_raw().unwrap().unwrap());
    }
    let kinds: Vec<&str> = items
        .iter()
        .map(|i| match i {
            RawItem::Frame(_) => "f",
            RawItem::Gap { .. } => "gap",
            RawItem::Skipped { .. } => "skip",
        })
        .collect();
    assert_eq!(kinds, ["f", "f", "f", "gap", "f", "f"]);
    let RawItem::Gap { gap_s, reason } = &items[3] else {
        unreachable!()
    };
    assert!(
        *gap_s >= 0.3 && reason.contains("went away") && reason.contains("reconnected"),
        "{gap_s} {reason}"
    );
    let RawItem::Frame(after) = &items[4] else {
        unreachable!()
    };
    assert!(
        after.sequence >= 3 + (0.3f64 * 25.0) as u64,
        "missed frames counted: {}",
        after.sequence
    );
    // Through the decode stage the next frame says how many were lost.
    let mut stage = DecodeStage::new(DecodeOptions::default());
    let mut last = None;
    for it in items {
        if let Item::Frame(f) = stage.decode(it) {
            last.get_or_insert(Vec::new()).push(f.info.dropped_before);
        }
    }
    let drops = last.unwrap();
    assert_eq!(drops[..3], [0, 0, 0]);
    assert!(drops[3] >= 7, "{drops:?}");
}

/// A fast live source: a slow consumer gets the newest frames and the drops are counted.
struct FastLive {
    n: u64,
    jpeg: Vec<u8>,
}

impl RawSource for FastLive {
    fn next_raw(&mut self) -> Option<tacflow_io::Result<RawItem>> {
        if self.n == 60 {
            return None;
        }
        self.n += 1;
        std::thread::sleep(Duration::from_millis(1));
        Some(Ok(RawItem::Frame(RawFrame {
            sequence: self.n - 1,
            timestamp_s: tacflow_io::monotonic_s(),
            name: "live".into(),
            payload: Payload::Jpeg(self.jpeg.clone()),
        })))
    }
    fn is_live(&self) -> bool {
        true
    }
}

#[test]
fn a_slow_live_consumer_gets_the_newest_frame_and_drops_are_counted() {
    let src = tacflow_io::Source::spawn(
        Box::new(FastLive {
            n: 0,
            jpeg: jpeg_of(&real_frame(0)),
        }),
        DecodeOptions::default(),
        "live".into(),
    );
    let mut got = Vec::new();
    for it in src {
        if let Item::Frame(f) = it.unwrap() {
            std::thread::sleep(Duration::from_millis(25));
            got.push((f.info.sequence, f.info.dropped_before));
        }
    }
    let n = got.len() as u64;
    assert!(n < 40, "frames were dropped, got {n}");
    let dropped: u64 = got.iter().map(|g| g.1).sum();
    let last = got.last().unwrap().0;
    assert_eq!(
        dropped + n,
        last + 1,
        "every frame is delivered or counted: {got:?}"
    );
    assert!(
        got.windows(2).all(|w| w[1].0 == w[0].0 + w[1].1 + 1),
        "{got:?}"
    );
}

// ---------- other containers through ffmpeg ----------

/// MP4 input needs the `ffmpeg` program. The test fails when it is missing, unless
/// `TACFLOW_NO_FFMPEG=1` says so explicitly (then it checks the clear error instead).
#[test]
fn mp4_through_ffmpeg() {
    let d = tmp("mp4");
    let no_ffmpeg = std::env::var("TACFLOW_NO_FFMPEG").is_ok_and(|v| v == "1");
    let mp4 = d.join("v.mp4");
    if no_ffmpeg {
        eprintln!("NOTICE: TACFLOW_NO_FFMPEG=1: MP4 decoding is NOT tested, only the missing-program error");
        std::fs::write(&mp4, b"not really").unwrap();
        let err = open(&[SourceArg::Path(mp4)], &OpenOptions::default())
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("apt-get install ffmpeg"), "{err}");
        return;
    }
    let pattern = samples().join("frame_%04d.png");
    for (codec, name) in [("mpeg4", "v.mp4"), ("libx264", "h264.mp4")] {
        let out = d.join(name);
        let st = std::process::Command::new("ffmpeg")
            .args([
                "-v",
                "error",
                "-framerate",
                "25",
                "-start_number",
                "100",
                "-i",
            ])
            .arg(&pattern)
            .args([
                "-frames:v",
                "20",
                "-c:v",
                codec,
                "-q:v",
                "2",
                "-pix_fmt",
                "yuv420p",
            ])
            .arg(&out)
            .status()
            .expect("ffmpeg must be installed (or set TACFLOW_NO_FFMPEG=1)");
        assert!(st.success(), "ffmpeg could not encode {codec}");
        let (f, s) = frames_of(open(&[SourceArg::Path(out)], &OpenOptions::default()).unwrap());
        assert!(s.is_empty());
        assert_eq!(f.len(), 20, "{codec}");
        assert_eq!(f[0].image.dimensions(), (320, 240));
        assert!((f[10].info.timestamp_s - 0.4).abs() < 1e-6);
        let orig = real_frame(110);
        let mad: f64 = f[10]
            .image
            .as_raw()
            .iter()
            .zip(orig.as_raw())
            .map(|(a, b)| (f64::from(*a) - f64::from(*b)).abs())
            .sum::<f64>()
            / orig.as_raw().len() as f64;
        assert!(mad < 6.0, "{codec}: mean abs difference {mad}");
    }
}

/// Full-size JPEG decoding gives exactly the core loader's pixels (`tacflow_io::load_rgb`),
/// so a recording gives the same features as its frames saved as files: encoder output at
/// several qualities, the shared GelSlim camera JPEGs, a grey JPEG and a UVC-style frame
/// without Huffman tables.
#[test]
fn full_size_decoding_equals_the_core_loader_pixel_for_pixel() {
    let d = tmp("equal");
    let mut cases: Vec<(String, Vec<u8>)> = Vec::new();
    for (i, q) in [(0, 90), (100, 75), (150, 40), (200, 100)] {
        let mut buf = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut buf, q)
            .encode_image(&real_frame(i))
            .unwrap();
        cases.push((format!("gsmini_{i}_q{q}.jpg"), buf));
    }
    let gelslim = samples().join("../gelslim-ball-press");
    for name in ["ref.jpg", "sample_3.jpg", "sample_29.jpg"] {
        let p = gelslim.join(name);
        cases.push((
            format!("gelslim_{name}"),
            std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display())),
        ));
    }
    let grey = image::DynamicImage::ImageRgb8(real_frame(60)).to_luma8();
    let mut buf = Vec::new();
    image::codecs::jpeg::JpegEncoder::new(&mut buf)
        .encode_image(&grey)
        .unwrap();
    cases.push(("grey.jpg".into(), buf));
    let mut dec = JpegDecoder::default();
    for (name, bytes) in &cases {
        let path = d.join(name);
        std::fs::write(&path, bytes).unwrap();
        let want = tacflow_io::load_rgb(&path).unwrap();
        assert_eq!(dec.decode(bytes).unwrap(), want, "{name}");
        if name.starts_with("gsmini_0") {
            let uvc = strip_huffman_tables(bytes).unwrap();
            assert_eq!(dec.decode(&uvc).unwrap(), want, "{name} without tables");
        }
    }
}

/// A recording-like stream with everything a decoder meets: good frames, a truncated JPEG,
/// a hole in the sequence numbers, a gap, a frame of another size and a read error at the end.
struct Mixed {
    items: std::vec::IntoIter<tacflow_io::Result<RawItem>>,
}

fn mixed_stream() -> Mixed {
    let jpegs: Vec<Vec<u8>> = (0..12).map(|i| jpeg_of(&real_frame(i * 17))).collect();
    let small = jpeg_of(&image::imageops::thumbnail(&real_frame(3), 160, 120));
    let frame = |sequence: u64, payload: Vec<u8>| {
        Ok(RawItem::Frame(RawFrame {
            sequence,
            timestamp_s: sequence as f64 * 0.04,
            name: format!("mixed#{sequence}"),
            payload: Payload::Jpeg(payload),
        }))
    };
    let mut items = Vec::new();
    for (k, j) in jpegs.iter().enumerate() {
        let seq = k as u64 + if k >= 6 { 3 } else { 0 };
        match k {
            4 => items.push(frame(seq, j[..j.len() / 2].to_vec())),
            8 => items.push(frame(seq, small.clone())),
            _ => items.push(frame(seq, j.clone())),
        }
        if k == 9 {
            items.push(Ok(RawItem::Gap {
                gap_s: 0.5,
                reason: "test gap".into(),
            }));
        }
    }
    items.push(Err(tacflow_io::IoError::Spec(
        "read error at the end".into(),
    )));
    Mixed {
        items: items.into_iter(),
    }
}

impl Mixed {
    /// The same stream without its final read error: it ends.
    fn without_the_read_error(self) -> Self {
        let items: Vec<_> = self.items.filter(|i| i.is_ok()).collect();
        Self {
            items: items.into_iter(),
        }
    }
}

impl RawSource for Mixed {
    fn next_raw(&mut self) -> Option<tacflow_io::Result<RawItem>> {
        self.items.next()
    }
}

/// One line per item: what a consumer can see of it.
fn describe(src: tacflow_io::Source, slow_consumer: bool) -> Vec<String> {
    src.map(|it| {
        if slow_consumer {
            std::thread::sleep(Duration::from_millis(3));
        }
        describe_item(it)
    })
    .collect()
}

/// One item as [`describe`] writes it.
fn describe_item(it: tacflow_io::Result<Item>) -> String {
    {
        match it {
            Ok(Item::Frame(f)) => format!(
                "frame {} t={} dropped={} {} {:?} {:x}",
                f.info.sequence,
                f.info.timestamp_s,
                f.info.dropped_before,
                f.info.name,
                f.image.dimensions(),
                f.image
                    .as_raw()
                    .iter()
                    .fold(0u64, |h, &b| h.wrapping_mul(31).wrapping_add(u64::from(b)))
            ),
            Ok(Item::Skipped { sequence, reason }) => format!("skipped {sequence}: {reason}"),
            Ok(Item::Gap { gap_s, reason }) => format!("gap {gap_s}: {reason}"),
            Err(e) => format!("error: {e}"),
        }
    }
}

/// The mixed stream's items as one decode worker gives them (the reference of the tests below).
fn one_worker_items() -> Vec<String> {
    describe(
        tacflow_io::Source::spawn_with_workers(
            Box::new(mixed_stream()),
            DecodeOptions::default(),
            "mixed".into(),
            1,
        ),
        false,
    )
}

/// Several decode workers, and none (decoding on the consumer's thread), give exactly what
/// one gives, in stream order, nothing dropped: the same frames and pixels, skipped frames in
/// place, the hole counted in `dropped_before`, the wrong-size frame skipped, the gap, and the
/// final error (after which the stream ends).
#[test]
fn parallel_decode_workers_deliver_every_item_in_order_as_one_worker_does() {
    let one = one_worker_items();
    assert_eq!(one.len(), 14, "{one:#?}");
    assert!(
        one[4].starts_with("skipped 4: mixed#4: ") && one[4].contains("truncated frame"),
        "{}",
        one[4]
    );
    assert!(one[5].starts_with("frame 5 t=0.2 dropped=1 "), "{}", one[5]);
    assert!(
        one[6].starts_with("frame 9 t=0.36 dropped=3 "),
        "{}",
        one[6]
    );
    assert!(
        one[8].starts_with("skipped 11: mixed#11: ") && one[8].contains("160"),
        "{}",
        one[8]
    );
    assert!(
        one[9].starts_with("frame 12 t=0.48 dropped=1 "),
        "{}",
        one[9]
    );
    assert!(one[10].starts_with("gap 0.5"), "{}", one[10]);
    assert!(
        one[11].starts_with("frame 13 t=0.52 dropped=0 "),
        "{}",
        one[11]
    );
    assert_eq!(one[13], "error: read error at the end");
    for workers in [0, 2, 4] {
        for slow in [false, true] {
            let many = describe(
                tacflow_io::Source::spawn_with_workers(
                    Box::new(mixed_stream()),
                    DecodeOptions::default(),
                    "mixed".into(),
                    workers,
                ),
                slow,
            );
            assert_eq!(many, one, "{workers} workers, slow consumer {slow}");
        }
    }
}

/// Consumers that each decode what they take from a shared source get, put back in stream
/// order by position, exactly what one worker gives, and one of them gets the end with the
/// stream's skipped frames and gaps; a camera is refused.
#[test]
fn consumers_of_a_shared_source_decode_every_item_once_in_stream_order() {
    let one = one_worker_items();
    // Consumers of different speeds (k ms after each item), then consumers that all ask at
    // once, many times over: the items that one decodes ahead of its turn go to whichever
    // consumer asks next.
    let rounds = [(1usize, 1u64), (2, 1), (3, 1)]
        .into_iter()
        .chain(std::iter::repeat_n((2, 0), 10))
        .chain(std::iter::repeat_n((4, 0), 10));
    for (consumers, pace_ms) in rounds {
        let shared = tacflow_io::SharedSource::new(
            Box::new(mixed_stream()),
            DecodeOptions::default(),
            "mixed".into(),
        )
        .expect("a file source is shared");
        let (items, ends) = std::thread::scope(|s| {
            let runs: Vec<_> = (0..consumers)
                .map(|k| {
                    let shared = &shared;
                    s.spawn(move || {
                        let mut dec = shared.decoder();
                        let (mut items, mut ends) = (Vec::new(), Vec::new());
                        while let Some(next) = shared.next(&mut dec) {
                            match next {
                                tacflow_io::Shared::Item {
                                    position,
                                    frames_before,
                                    item,
                                } => {
                                    let frame = matches!(item, Ok(Item::Frame(_)));
                                    items.push((
                                        position,
                                        describe_item(item),
                                        frames_before,
                                        frame,
                                    ))
                                }
                                tacflow_io::Shared::End {
                                    position,
                                    skipped,
                                    gaps,
                                } => ends.push((position, skipped, gaps)),
                            }
                            std::thread::sleep(Duration::from_millis(pace_ms * k as u64));
                        }
                        (items, ends)
                    })
                })
                .collect();
            let mut items = Vec::new();
            let mut ends = Vec::new();
            for r in runs {
                let (i, e) = r.join().expect("consumer");
                items.extend(i);
                ends.extend(e);
            }
            (items, ends)
        });
        let mut items = items;
        items.sort();
        let positions: Vec<u64> = items.iter().map(|(at, ..)| *at).collect();
        assert_eq!(
            positions,
            (0..one.len() as u64).collect::<Vec<_>>(),
            "{consumers} consumers"
        );
        // Each frame's index: the frames before it.
        let mut frames = 0;
        for (at, _, before, frame) in &items {
            assert_eq!(*before, frames, "{consumers} consumers, position {at}");
            frames += u64::from(*frame);
        }
        let got: Vec<String> = items.into_iter().map(|(_, d, ..)| d).collect();
        assert_eq!(got, one, "{consumers} consumers");
        // The stream ends with a read error, so no consumer sees an end of stream.
        assert!(ends.is_empty(), "{ends:?}");
    }
    // A stream that ends: the end comes once, with its counts.
    let shared = tacflow_io::SharedSource::new(
        Box::new(mixed_stream().without_the_read_error()),
        DecodeOptions::default(),
        "mixed".into(),
    )
    .expect("shared");
    let mut dec = shared.decoder();
    let mut last = None;
    while let Some(next) = shared.next(&mut dec) {
        last = Some(next);
    }
    match last {
        Some(tacflow_io::Shared::End {
            position,
            skipped,
            gaps,
        }) => {
            assert_eq!(position, one.len() as u64 - 1, "{one:?}");
            let want_skipped = one.iter().filter(|l| l.starts_with("skipped")).count();
            let want_gaps = one.iter().filter(|l| l.starts_with("gap")).count();
            assert_eq!((skipped, gaps), (want_skipped as u64, want_gaps as u64));
        }
        other => panic!("no end: {other:?}"),
    }
    let live = tacflow_io::SharedSource::new(
        Box::new(FastLive {
            n: 0,
            jpeg: Vec::new(),
        }),
        DecodeOptions::default(),
        "camera".into(),
    );
    assert!(
        matches!(&live, Err(e) if e.to_string().contains("camera is read by one consumer")),
        "a live source shared"
    );
}

/// A consumer that stops early does not hang on the workers.
#[test]
fn dropping_a_parallel_source_mid_stream_returns() {
    let mut src = tacflow_io::Source::spawn_with_workers(
        Box::new(mixed_stream()),
        DecodeOptions::default(),
        "mixed".into(),
        3,
    );
    assert!(matches!(src.next(), Some(Ok(Item::Frame(_)))));
    drop(src);
}

/// The mixed stream with a pause before its third item: a camera between frames, a paced replay.
struct Paused {
    inner: Mixed,
    given: usize,
}

/// How long [`Paused`] pauses.
const PAUSE: Duration = Duration::from_millis(300);

impl RawSource for Paused {
    fn next_raw(&mut self) -> Option<tacflow_io::Result<RawItem>> {
        if self.given == 2 {
            std::thread::sleep(PAUSE);
        }
        self.given += 1;
        self.inner.next_raw()
    }
}

/// `Source::next_within` answers `Pending` while the workers wait, and then gives exactly the
/// items one worker gives in order, nothing lost across the pending answers; decoding on the
/// consumer's thread it never answers `Pending`.
#[test]
fn next_within_answers_pending_during_a_pause_and_loses_nothing() {
    for workers in [1, 0] {
        let mut src = tacflow_io::Source::spawn_with_workers(
            Box::new(Paused {
                inner: mixed_stream(),
                given: 0,
            }),
            DecodeOptions::default(),
            "paused".into(),
            workers,
        );
        let (mut items, mut pending) = (Vec::new(), 0);
        let t0 = std::time::Instant::now();
        loop {
            match src.next_within(Duration::from_millis(20)) {
                tacflow_io::Polled::Item(it) => items.push(describe_item(it)),
                tacflow_io::Polled::End => break,
                tacflow_io::Polled::Pending => pending += 1,
            }
            assert!(t0.elapsed() < Duration::from_secs(30), "no end");
        }
        assert_eq!(items, one_worker_items(), "{workers} worker(s)");
        if workers == 0 {
            assert_eq!(pending, 0);
        } else {
            // The 300 ms pause is seen as several 20 ms waits that found nothing.
            assert!(pending >= 5, "{pending} pending answers");
        }
    }
}
