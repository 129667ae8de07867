//! The frame types, the decode stage and the worker thread with its bounded queue.

use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex, OnceLock};
use std::thread::JoinHandle;
use std::time::Instant;

use image::RgbImage;

use crate::error::{IoError, Result};
use crate::jpeg::{DctScale, JpegDecoder};

/// Seconds on this process's monotonic clock (`std::time::Instant`, CLOCK_MONOTONIC on Linux),
/// counted from the first call in the process. Every timestamp of this crate uses it.
pub fn monotonic_s() -> f64 {
    static EPOCH: OnceLock<Instant> = OnceLock::new();
    EPOCH.get_or_init(Instant::now).elapsed().as_secs_f64()
}

/// A frame's bytes as the source delivered them.
#[derive(Debug)]
pub enum Payload {
    /// A JPEG image (possibly without Huffman tables, as UVC MJPEG).
    Jpeg(Vec<u8>),
    /// Decoded RGB8 pixels (image files, ffmpeg, raw stdin).
    Rgb(RgbImage),
    /// YUYV 4:2:2 pixels (a UVC camera's uncompressed mode), `width * height * 2` bytes.
    Yuyv {
        /// Width, px.
        width: u32,
        /// Height, px.
        height: u32,
        /// The bytes.
        data: Vec<u8>,
    },
}

/// A frame before decoding.
#[derive(Debug)]
pub struct RawFrame {
    /// Position in the source's stream, from 0; frames lost before it leave a hole.
    pub sequence: u64,
    /// Capture time, s (see [`Frame::timestamp_s`]).
    pub timestamp_s: f64,
    /// The file, or `SOURCE#SEQUENCE`.
    pub name: String,
    /// The bytes.
    pub payload: Payload,
}

/// What a raw source yields.
#[derive(Debug)]
pub enum RawItem {
    /// A frame.
    Frame(RawFrame),
    /// A frame that could not be read; the stream goes on.
    Skipped {
        /// Its sequence number.
        sequence: u64,
        /// Why.
        reason: String,
    },
    /// The source was interrupted (camera unplugged) and is back.
    Gap {
        /// How long no frame came, s.
        gap_s: f64,
        /// What happened.
        reason: String,
    },
}

/// A reader of frames before decoding: files, containers, cameras.
pub trait RawSource: Send {
    /// The next item, `None` at the end of the stream.
    fn next_raw(&mut self) -> Option<Result<RawItem>>;
    /// A live source (a camera) runs at its own pace: a slow consumer gets the newest frame and
    /// older ones are dropped. Files and recordings are never dropped.
    fn is_live(&self) -> bool {
        false
    }
    /// Nominal frame rate, frames/s, when the source states one.
    fn fps(&self) -> Option<f64> {
        None
    }
    /// Frames the user named one by one (image files): one that cannot be decoded is an error,
    /// not a skipped frame of a stream.
    fn skip_is_error(&self) -> bool {
        false
    }
}

/// A decoded frame.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Position in the source's stream, from 0.
    pub sequence: u64,
    /// Capture time, s on [`monotonic_s`]'s clock: when a camera's buffer was dequeued, the
    /// recorded time for a replayed recording, the frame's presentation time for a video file,
    /// the read time for image files and pipes.
    pub timestamp_s: f64,
    /// When this process received the frame's bytes, s on [`monotonic_s`]'s clock (equal to
    /// `timestamp_s` for a camera); latency is measured from here.
    pub received_s: f64,
    /// Frames lost right before this one: unreadable, dropped by the live queue, or missed
    /// while a camera was away.
    pub dropped_before: u64,
    /// The file, or `SOURCE#SEQUENCE`.
    pub name: String,
    /// The pixels after DCT scaling and crop.
    pub image: RgbImage,
    /// The encoded bytes when the source delivered JPEG (kept for recording, unchanged).
    pub jpeg: Option<Vec<u8>>,
}

/// What a [`Source`] yields.
#[derive(Clone, Debug)]
pub enum Item {
    /// A frame.
    Frame(Frame),
    /// A frame that was skipped (corrupt, truncated, wrong size); the stream goes on.
    Skipped {
        /// Its sequence number.
        sequence: u64,
        /// Why.
        reason: String,
    },
    /// The source was interrupted and is back.
    Gap {
        /// How long no frame came, s.
        gap_s: f64,
        /// What happened.
        reason: String,
    },
}

/// Border removed from each side, as fractions of the width and height.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Crop {
    /// Fraction of the width cut from the left and from the right.
    pub x: f32,
    /// Fraction of the height cut from the top and from the bottom.
    pub y: f32,
}

impl Crop {
    fn apply(self, img: RgbImage) -> RgbImage {
        if self.x <= 0.0 && self.y <= 0.0 {
            return img;
        }
        let (w, h) = img.dimensions();
        let bx = ((w as f32 * self.x) as u32).min(w.saturating_sub(1) / 2);
        let by = ((h as f32 * self.y) as u32).min(h.saturating_sub(1) / 2);
        image::imageops::crop_imm(&img, bx, by, w - 2 * bx, h - 2 * by).to_image()
    }
}

/// How frames are decoded.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DecodeOptions {
    /// DCT reduction for JPEG; other payloads are shrunk by box averaging by the same factor, so
    /// that every source gives the same size for the same scale.
    pub scale: DctScale,
    /// Border removed after scaling.
    pub crop: Crop,
    /// Keep the JPEG bytes in [`Frame::jpeg`] (for recording).
    pub keep_jpeg: bool,
}

/// Turns raw frames into RGB frames at the configured size, counting what is lost.
pub struct DecodeStage {
    /// The frames come from a camera: [`Frame::received_s`] is the capture time.
    pub live: bool,
    opts: DecodeOptions,
    jpeg: JpegDecoder,
    size: Option<(u32, u32)>,
    next_sequence: Option<u64>,
}

impl DecodeStage {
    /// A stage with `opts`.
    pub fn new(opts: DecodeOptions) -> Self {
        Self {
            live: false,
            opts,
            jpeg: JpegDecoder::new(opts.scale),
            size: None,
            next_sequence: None,
        }
    }

    /// Decodes one raw item. A frame that cannot be decoded becomes [`Item::Skipped`].
    pub fn decode(&mut self, raw: RawItem) -> Item {
        let f = match raw {
            RawItem::Frame(f) => f,
            RawItem::Skipped { sequence, reason } => return Item::Skipped { sequence, reason },
            RawItem::Gap { gap_s, reason } => return Item::Gap { gap_s, reason },
        };
        let received_s = if self.live {
            f.timestamp_s
        } else {
            monotonic_s()
        };
        let name = f.name;
        let (image, jpeg) = match f.payload {
            Payload::Jpeg(bytes) => match self.jpeg.decode(&bytes) {
                Ok(img) => (img, self.opts.keep_jpeg.then_some(bytes)),
                Err(e) => {
                    return Item::Skipped {
                        sequence: f.sequence,
                        reason: format!("{name}: {e}"),
                    }
                }
            },
            Payload::Rgb(img) => (box_shrink(img, self.opts.scale.divisor()), None),
            Payload::Yuyv {
                width,
                height,
                data,
            } => match yuyv_to_rgb(width, height, &data) {
                Some(img) => (box_shrink(img, self.opts.scale.divisor()), None),
                None => {
                    return Item::Skipped {
                        sequence: f.sequence,
                        reason: format!(
                            "YUYV frame of {} bytes, {width}x{height} needs {}",
                            data.len(),
                            width as usize * height as usize * 2
                        ),
                    }
                }
            },
        };
        let image = self.opts.crop.apply(image);
        let dims = image.dimensions();
        match self.size {
            None => self.size = Some(dims),
            Some(want) if want != dims => {
                return Item::Skipped {
                    sequence: f.sequence,
                    reason: format!(
                        "{name}: {}",
                        IoError::FrameSize {
                            sequence: f.sequence,
                            got_width: dims.0,
                            got_height: dims.1,
                            want_width: want.0,
                            want_height: want.1,
                        }
                    ),
                }
            }
            Some(_) => {}
        }
        let dropped_before = self
            .next_sequence
            .map_or(0, |n| f.sequence.saturating_sub(n));
        self.next_sequence = Some(f.sequence + 1);
        Item::Frame(Frame {
            sequence: f.sequence,
            timestamp_s: f.timestamp_s,
            received_s,
            dropped_before,
            name,
            image,
            jpeg,
        })
    }
}

/// BT.601 limited-range YUYV to RGB8; `None` when `data` is too short.
pub fn yuyv_to_rgb(width: u32, height: u32, data: &[u8]) -> Option<RgbImage> {
    let n = width as usize * height as usize;
    if !width.is_multiple_of(2) || data.len() < n * 2 {
        return None;
    }
    let mut out = Vec::with_capacity(n * 3);
    let px = |y: u8, u: u8, v: u8| {
        let (c, d, e) = (
            f32::from(y) - 16.0,
            f32::from(u) - 128.0,
            f32::from(v) - 128.0,
        );
        let cl = |x: f32| x.round().clamp(0.0, 255.0) as u8;
        [
            cl(1.164 * c + 1.596 * e),
            cl(1.164 * c - 0.392 * d - 0.813 * e),
            cl(1.164 * c + 2.017 * d),
        ]
    };
    for q in data[..n * 2].chunks_exact(4) {
        out.extend_from_slice(&px(q[0], q[1], q[3]));
        out.extend_from_slice(&px(q[2], q[1], q[3]));
    }
    RgbImage::from_raw(width, height, out)
}

/// Averages `k` x `k` blocks (the last row/column of blocks may be partial).
fn box_shrink(img: RgbImage, k: u32) -> RgbImage {
    if k <= 1 {
        return img;
    }
    let (w, h) = img.dimensions();
    let (ow, oh) = (w.div_ceil(k), h.div_ceil(k));
    RgbImage::from_fn(ow, oh, |x, y| {
        let mut s = [0u32; 3];
        let mut n = 0;
        for yy in y * k..((y + 1) * k).min(h) {
            for xx in x * k..((x + 1) * k).min(w) {
                let p = img.get_pixel(xx, yy).0;
                for c in 0..3 {
                    s[c] += u32::from(p[c]);
                }
                n += 1;
            }
        }
        image::Rgb(s.map(|v| ((v + n / 2) / n) as u8))
    })
}

/// Items waiting between the worker and the consumer.
#[derive(Default)]
struct QueueState {
    items: VecDeque<Result<Item>>,
    /// Frames dropped since the consumer last took one.
    dropped: u64,
    done: bool,
    stop: bool,
}

struct Queue {
    state: Mutex<QueueState>,
    changed: Condvar,
    capacity: usize,
    live: bool,
}

impl Queue {
    /// Adds an item; a live queue drops its oldest frame when full, a file queue waits.
    /// Returns false when the consumer has gone.
    fn push(&self, item: Result<Item>) -> bool {
        let Ok(mut s) = self.state.lock() else {
            return false;
        };
        loop {
            if s.stop {
                return false;
            }
            let frames = s
                .items
                .iter()
                .filter(|i| matches!(i, Ok(Item::Frame(_))))
                .count();
            if frames < self.capacity || !matches!(item, Ok(Item::Frame(_))) {
                break;
            }
            if self.live {
                if let Some(p) = s.items.iter().position(|i| matches!(i, Ok(Item::Frame(_)))) {
                    s.items.remove(p);
                    s.dropped += 1;
                }
                break;
            }
            s = match self.changed.wait(s) {
                Ok(s) => s,
                Err(_) => return false,
            };
        }
        s.items.push_back(item);
        self.changed.notify_all();
        true
    }
}

/// Frame queue depth between the worker and the consumer. Two frames let decoding of the next
/// frame overlap tracking of this one; more would only add latency for a live source.
pub const QUEUE_FRAMES: usize = 2;

/// A frame source decoded on a worker thread. Iterate it to get [`Item`]s in order.
pub struct Source {
    queue: Arc<Queue>,
    worker: Option<JoinHandle<()>>,
    description: String,
    live: bool,
    fps: Option<f64>,
}

impl Source {
    /// Starts a worker that reads `raw` and decodes with `opts`.
    pub fn spawn(raw: Box<dyn RawSource>, opts: DecodeOptions, description: String) -> Self {
        let live = raw.is_live();
        let fps = raw.fps();
        let strict = raw.skip_is_error();
        let queue = Arc::new(Queue {
            state: Mutex::new(QueueState::default()),
            changed: Condvar::new(),
            capacity: QUEUE_FRAMES,
            live,
        });
        let q = Arc::clone(&queue);
        let worker = std::thread::Builder::new()
            .name("tacflow-io decode".into())
            .spawn(move || {
                let mut raw = raw;
                let mut stage = DecodeStage::new(opts);
                stage.live = live;
                while let Some(r) = raw.next_raw() {
                    let r = match r.map(|it| stage.decode(it)) {
                        Ok(Item::Skipped { reason, .. }) if strict => Err(IoError::Spec(reason)),
                        other => other,
                    };
                    let failed = r.is_err();
                    if !q.push(r) || failed {
                        break;
                    }
                }
                if let Ok(mut s) = q.state.lock() {
                    s.done = true;
                }
                q.changed.notify_all();
            });
        let worker = match worker {
            Ok(h) => Some(h),
            Err(e) => {
                if let Ok(mut s) = queue.state.lock() {
                    s.items
                        .push_back(Err(IoError::Worker(format!("cannot start: {e}"))));
                    s.done = true;
                }
                None
            }
        };
        Self {
            queue,
            worker,
            description,
            live,
            fps,
        }
    }

    /// What this source reads, for messages.
    pub fn description(&self) -> &str {
        &self.description
    }

    /// Whether frames come from a live camera.
    pub fn is_live(&self) -> bool {
        self.live
    }

    /// Nominal frame rate, frames/s, when the source states one.
    pub fn fps(&self) -> Option<f64> {
        self.fps
    }
}

impl Iterator for Source {
    type Item = Result<Item>;

    fn next(&mut self) -> Option<Result<Item>> {
        let mut s = self.queue.state.lock().ok()?;
        loop {
            if let Some(mut it) = s.items.pop_front() {
                if let Ok(Item::Frame(f)) = &mut it {
                    f.dropped_before += std::mem::take(&mut s.dropped);
                }
                self.queue.changed.notify_all();
                return Some(it);
            }
            if s.done {
                return None;
            }
            s = self.queue.changed.wait(s).ok()?;
        }
    }
}

impl Drop for Source {
    fn drop(&mut self) {
        if let Ok(mut s) = self.queue.state.lock() {
            s.stop = true;
        }
        self.queue.changed.notify_all();
        // A worker blocked on a camera or pipe read ends when that read returns; do not wait.
        if let Some(h) = self.worker.take() {
            if h.is_finished() {
                let _ = h.join();
            }
        }
    }
}
