//! The frame types, the decode stage and the worker thread with its bounded queue.

use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex, OnceLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use image::RgbImage;
use tacflow::FrameInfo;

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

/// What a raw source yields: a [`RawFrame`], a skipped frame or a gap.
pub type RawItem = Item<RawFrame>;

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
    /// Remarks on how the source was read, known when it was opened (a recording without its
    /// index, found by scanning; a header that disagrees with the index), for the user.
    fn notes(&self) -> Vec<String> {
        Vec::new()
    }
}

/// A decoded frame.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Where and when it was captured: name, sequence number, capture and receipt times (s on
    /// [`monotonic_s`]'s clock), frames lost before it.
    pub info: FrameInfo,
    /// The pixels after DCT scaling and crop.
    pub image: RgbImage,
    /// The encoded bytes when the source delivered JPEG (kept for recording, unchanged).
    pub jpeg: Option<Vec<u8>>,
}

/// What a source yields: a frame (decoded, [`Frame`], or raw, [`RawFrame`]: see [`RawItem`]),
/// a skipped frame or a gap.
#[derive(Clone, Debug)]
pub enum Item<F = Frame> {
    /// A frame.
    Frame(F),
    /// A frame that was skipped (corrupt, truncated, wrong size); the stream goes on.
    Skipped {
        /// Its sequence number.
        sequence: u64,
        /// Why.
        reason: String,
    },
    /// The source was interrupted (a camera unplugged) and is back.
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
        let (cw, ch) = (w - 2 * bx, h - 2 * by);
        // In place, row by row (the kept rows only move towards the start): the pixels of
        // `crop_imm(..).to_image()` without its pixel-by-pixel copy into a new buffer.
        let (row, kept, skip) = (3 * w as usize, 3 * cw as usize, 3 * bx as usize);
        let mut buf = img.into_raw();
        for y in 0..ch as usize {
            let from = (by as usize + y) * row + skip;
            buf.copy_within(from..from + kept, y * kept);
        }
        buf.truncate(kept * ch as usize);
        RgbImage::from_raw(cw, ch, buf).unwrap_or_default()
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
        match self.decode_pixels(raw) {
            Step::Done(item) => item,
            Step::Decoded(d) => self.finish(d),
        }
    }

    /// The pixel work of [`Self::decode`], which frames need not do in order: decoding, DCT
    /// scaling, colour conversion and crop.
    fn decode_pixels(&mut self, raw: RawItem) -> Step {
        let f = match raw {
            RawItem::Frame(f) => f,
            RawItem::Skipped { sequence, reason } => {
                return Step::Done(Item::Skipped { sequence, reason })
            }
            RawItem::Gap { gap_s, reason } => return Step::Done(Item::Gap { gap_s, reason }),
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
                    return Step::Done(Item::Skipped {
                        sequence: f.sequence,
                        reason: format!("{name}: {e}"),
                    })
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
                    return Step::Done(Item::Skipped {
                        sequence: f.sequence,
                        reason: format!(
                            "YUYV frame of {} bytes, {width}x{height} needs {}",
                            data.len(),
                            width as usize * height as usize * 2
                        ),
                    })
                }
            },
        };
        Step::Decoded(Frame {
            info: FrameInfo {
                name,
                sequence: f.sequence,
                timestamp_s: f.timestamp_s,
                received_s,
                dropped_before: 0,
            },
            image: self.opts.crop.apply(image),
            jpeg,
        })
    }

    /// The part of [`Self::decode`] that needs the frames in stream order: the size check
    /// against the first frame and the count of frames lost before this one.
    fn finish(&mut self, mut f: Frame) -> Item {
        let dims = f.image.dimensions();
        match self.size {
            None => self.size = Some(dims),
            Some(want) if want != dims => {
                return Item::Skipped {
                    sequence: f.info.sequence,
                    reason: format!(
                        "{}: {}",
                        f.info.name,
                        IoError::FrameSize {
                            sequence: f.info.sequence,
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
        f.info.dropped_before = self
            .next_sequence
            .map_or(0, |n| f.info.sequence.saturating_sub(n));
        // The last sequence number there is has no next: a later frame counts no loss.
        self.next_sequence = f.info.sequence.checked_add(1);
        Item::Frame(f)
    }
}

/// A raw item after [`DecodeStage::decode_pixels`].
enum Step {
    /// Nothing left to do in order (a skipped frame or a gap).
    Done(Item),
    /// Pixels ready; [`DecodeStage::finish`] still has to see it in stream order.
    Decoded(Frame),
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
    /// Every producer has ended: nothing more comes.
    done: bool,
    /// The consumer has gone: producers stop.
    stop: bool,
    /// Producer threads still running ([`ProducerGuard`]).
    producers: usize,
}

struct Queue {
    state: Mutex<QueueState>,
    changed: Condvar,
    capacity: usize,
    live: bool,
}

impl Queue {
    /// A queue of `capacity` frames for `producers` threads.
    fn new(capacity: usize, live: bool, producers: usize) -> Self {
        Self {
            state: Mutex::new(QueueState {
                producers,
                ..QueueState::default()
            }),
            changed: Condvar::new(),
            capacity,
            live,
        }
    }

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

/// A skipped frame ends a source whose skips are errors ([`RawSource::skip_is_error`]) with
/// that error; other items pass.
fn strictly(item: Result<Item>, strict: bool) -> Result<Item> {
    match item {
        Ok(Item::Skipped { reason, .. }) if strict => Err(IoError::Spec(reason)),
        other => other,
    }
}

/// Frame queue depth between the worker and the consumer. Two frames let decoding of the next
/// frame overlap tracking of this one; more would only add latency for a live source.
pub const QUEUE_FRAMES: usize = 2;

/// Most decode workers a recording or file source starts by default. Decoding scales with
/// workers until it outruns the tracker, which takes frames one at a time; four full-size
/// 3280 x 2464 decoders (about 20 ms each at 1/8) keep up with 100+ frames/s.
pub const MAX_DECODE_WORKERS: usize = 4;

/// The decode workers [`Source::spawn`] starts for a file or recording: one per core, at most
/// [`MAX_DECODE_WORKERS`]. A live source always has one (newest-frame policy).
pub fn default_decode_workers() -> usize {
    std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, MAX_DECODE_WORKERS)
}

/// A frame source decoded on worker threads. Iterate it to get [`Item`]s in order.
///
/// A live source (a camera) has one worker and a queue of [`QUEUE_FRAMES`] that drops the
/// oldest frame for the newest. Files, videos and recordings are a [`SharedSource`] that this
/// source's workers (or, with none, the consumer's thread) read and decode, every frame kept
/// and delivered in stream order, at most [`SHARED_READ_AHEAD`] plus [`QUEUE_FRAMES`] decoded
/// ahead: one ordered decode engine for every file source.
pub struct Source {
    inner: Inner,
    description: String,
    notes: Vec<String>,
    live: bool,
    fps: Option<f64>,
}

enum Inner {
    /// Decoded on the consumer's thread, one item per `next` (no worker).
    Inline {
        /// Boxed to keep a `Source` small.
        shared: Box<SharedSource>,
        decoder: Box<SharedDecoder>,
    },
    /// Decoded by workers into a queue: a camera's one worker, or a file's workers sharing
    /// its [`SharedSource`] (which they stop when the consumer goes).
    Queued {
        queue: Arc<Queue>,
        /// The camera's worker, joined on drop when it has finished.
        worker: Option<JoinHandle<()>>,
        shared: Option<Arc<SharedSource>>,
    },
}

/// Counts a producer of `queue` out when its thread ends, however it ends: the last one marks
/// the queue done, and one that panicked leaves an error for the consumer (which would
/// otherwise take the shortened stream for the whole one).
struct ProducerGuard(Arc<Queue>);

impl Drop for ProducerGuard {
    fn drop(&mut self) {
        let mut s = self.0.state.lock().unwrap_or_else(|p| p.into_inner());
        if std::thread::panicking() && !s.done {
            s.items.push_back(Err(IoError::Worker(
                "a decode worker stopped before the end of the stream".into(),
            )));
            s.done = true;
        }
        s.producers = s.producers.saturating_sub(1);
        if s.producers == 0 {
            s.done = true;
        }
        drop(s);
        self.0.changed.notify_all();
    }
}

impl Source {
    /// Starts decoding `raw` with `opts`: one worker for a live source, else
    /// [`default_decode_workers`].
    pub fn spawn(raw: Box<dyn RawSource>, opts: DecodeOptions, description: String) -> Self {
        Self::spawn_with_workers(raw, opts, description, default_decode_workers())
    }

    /// Starts decoding `raw` with `opts` on `workers` threads. With 0 workers a file or
    /// recording is decoded on the consumer's thread as it asks for each frame (one thread does
    /// all the work, as `tacflow features --jobs 1` wants); a live source always gets one
    /// worker, so that it can drop the oldest frame for the newest.
    pub fn spawn_with_workers(
        raw: Box<dyn RawSource>,
        opts: DecodeOptions,
        description: String,
        workers: usize,
    ) -> Self {
        let live = raw.is_live();
        let fps = raw.fps();
        let notes = raw.notes();
        let inner = if live {
            Self::spawn_camera(raw, opts)
        } else if workers == 0 {
            let shared = SharedSource::sharing(raw, opts, description.clone());
            Inner::Inline {
                decoder: Box::new(shared.decoder()),
                shared: Box::new(shared),
            }
        } else {
            Self::spawn_file_workers(
                Arc::new(SharedSource::sharing(raw, opts, description.clone())),
                workers,
            )
        };
        Self {
            inner,
            description,
            notes,
            live,
            fps,
        }
    }

    /// `workers` threads that take items from `shared` and queue them in stream order (the
    /// shared source hands them over under its order lock).
    fn spawn_file_workers(shared: Arc<SharedSource>, workers: usize) -> Inner {
        let queue = Arc::new(Queue::new(QUEUE_FRAMES, false, workers));
        for k in 0..workers {
            let (sh, q) = (Arc::clone(&shared), Arc::clone(&queue));
            let started = std::thread::Builder::new()
                .name(format!("tacflow-io decode {k}"))
                .spawn(move || {
                    let _guard = ProducerGuard(Arc::clone(&q));
                    let mut dec = sh.decoder();
                    while sh.next_into(&mut dec, &mut |next| match next {
                        Shared::Item { item, .. } => {
                            let failed = item.is_err();
                            q.push(item) && !failed
                        }
                        Shared::End { .. } => false,
                    }) {}
                });
            if started.is_err() {
                // Fewer workers than asked; the ones running finish the stream. The closure
                // (and its guard) never ran, so count it out here.
                drop(ProducerGuard(Arc::clone(&queue)));
            }
        }
        Inner::Queued {
            queue,
            worker: None,
            shared: Some(shared),
        }
    }

    /// A camera's one worker: decodes every frame it reads and queues it, the oldest frame
    /// dropped for the newest when the consumer is behind.
    fn spawn_camera(raw: Box<dyn RawSource>, opts: DecodeOptions) -> Inner {
        let strict = raw.skip_is_error();
        let queue = Arc::new(Queue::new(QUEUE_FRAMES, true, 1));
        let q = Arc::clone(&queue);
        let worker = std::thread::Builder::new()
            .name("tacflow-io decode".into())
            .spawn(move || {
                let _guard = ProducerGuard(Arc::clone(&q));
                let mut raw = raw;
                let mut stage = DecodeStage::new(opts);
                stage.live = true;
                while let Some(r) = raw.next_raw() {
                    let r = strictly(r.map(|it| stage.decode(it)), strict);
                    let failed = r.is_err();
                    if !q.push(r) || failed {
                        break;
                    }
                }
            });
        let worker = match worker {
            Ok(h) => Some(h),
            Err(e) => {
                let mut s = queue.state.lock().unwrap_or_else(|p| p.into_inner());
                s.items
                    .push_back(Err(IoError::Worker(format!("cannot start: {e}"))));
                s.done = true;
                None
            }
        };
        Inner::Queued {
            queue,
            worker,
            shared: None,
        }
    }

    /// What this source reads, for messages.
    pub fn description(&self) -> &str {
        &self.description
    }

    /// Remarks on how the source was read, known when it was opened
    /// ([`RawSource::notes`]): for the user, before its frames.
    pub fn notes(&self) -> &[String] {
        &self.notes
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

/// What [`Source::next_within`] found.
#[derive(Debug)]
pub enum Polled {
    /// The next item, as [`Iterator::next`] gives it.
    Item(Result<Item>),
    /// The stream has ended.
    End,
    /// Nothing arrived within the wait: ask again (a camera between frames, a replay waiting
    /// for a frame's recorded time, a pipe with no data yet).
    Pending,
}

impl Source {
    /// The next item, waiting at most `wait` for the decode workers: [`Polled::Pending`] when
    /// none came, so that the caller can look at other things (a Ctrl-C, a `close` from another
    /// thread) between waits. A source decoded on the consumer's thread (0 workers) reads and
    /// decodes its next frame here and never answers `Pending`.
    pub fn next_within(&mut self, wait: Duration) -> Polled {
        let queue = match &mut self.inner {
            Inner::Inline { shared, decoder } => {
                return match shared.next(decoder) {
                    Some(Shared::Item { item, .. }) => Polled::Item(item),
                    Some(Shared::End { .. }) | None => Polled::End,
                };
            }
            Inner::Queued { queue, .. } => queue,
        };
        let deadline = Instant::now().checked_add(wait);
        let Ok(mut s) = queue.state.lock() else {
            return Polled::End;
        };
        loop {
            if let Some(mut it) = s.items.pop_front() {
                if let Ok(Item::Frame(f)) = &mut it {
                    f.info.dropped_before += std::mem::take(&mut s.dropped);
                }
                queue.changed.notify_all();
                return Polled::Item(it);
            }
            if s.done {
                return Polled::End;
            }
            s = match deadline {
                // A wait too long for the clock to state is a wait without end.
                None => match queue.changed.wait(s) {
                    Ok(s) => s,
                    Err(_) => return Polled::End,
                },
                Some(deadline) => {
                    let left = deadline.saturating_duration_since(Instant::now());
                    if left.is_zero() {
                        return Polled::Pending;
                    }
                    match queue.changed.wait_timeout(s, left) {
                        Ok((s, _)) => s,
                        Err(_) => return Polled::End,
                    }
                }
            };
        }
    }
}

impl Iterator for Source {
    type Item = Result<Item>;

    fn next(&mut self) -> Option<Result<Item>> {
        match self.next_within(Duration::MAX) {
            Polled::Item(item) => Some(item),
            // `Pending` is only answered once the wait has passed, and Duration::MAX never
            // passes.
            Polled::End | Polled::Pending => None,
        }
    }
}

impl Drop for Source {
    fn drop(&mut self) {
        if let Inner::Queued {
            queue,
            worker,
            shared,
        } = &mut self.inner
        {
            if let Ok(mut s) = queue.state.lock() {
                s.stop = true;
            }
            queue.changed.notify_all();
            // File workers waiting for their turn end now; one blocked in a queue push ends
            // on the stop above.
            if let Some(sh) = shared {
                sh.stop();
            }
            // A worker blocked on a camera or pipe read ends when that read returns; do
            // not wait.
            if let Some(h) = worker.take() {
                if h.is_finished() {
                    let _ = h.join();
                }
            }
        }
    }
}

/// A file or recording that several consumer threads read at once, each decoding the frames it
/// takes on its own thread: the frame is decoded where it is then used, and decoding still runs
/// in parallel (`tacflow features --no-tracking --jobs N`). Reading raw frames and the in-order
/// part of decoding (the size check against the first frame, the count of frames lost before
/// each) happen under locks, in stream order; each item comes with its stream position, so
/// that the consumers' results can be put back in order. A live source is refused: its
/// newest-frame policy needs one reader ([`Source`]).
pub struct SharedSource {
    reader: Mutex<SharedReader>,
    order: Mutex<SharedOrder>,
    /// Signalled when the position to finish next moves on.
    turn: Condvar,
    opts: DecodeOptions,
    strict: bool,
    description: String,
    notes: Vec<String>,
}

struct SharedReader {
    raw: Box<dyn RawSource>,
    /// Stream position of the next raw item.
    next: u64,
    /// The end or a read error was met: nothing more is read.
    finished: bool,
}

struct SharedOrder {
    /// Position of the next item to finish.
    next: u64,
    /// The in-order half of decoding.
    stage: DecodeStage,
    /// An error or the end was delivered: later positions give nothing.
    ended: bool,
    skipped: u64,
    gaps: u64,
    /// Frames delivered so far.
    frames: u64,
    /// Items read and decoded ahead of `next`, by position, for whichever consumer comes.
    ahead: std::collections::BTreeMap<u64, Option<Result<Step>>>,
    /// The reader has given its last item (the end or a read error): nothing more to read.
    read_to_end: bool,
}

/// Items that the consumers of a [`SharedSource`] may read and decode ahead of the next
/// position to finish. A consumer that would wait for its turn reads on instead: with one
/// frame a turn, two consumers each waited for the other's slower frames (consumers in step,
/// about 5 to 10 % of a two-job run). Bounded so that a slow position holds back at most this
/// many decoded frames.
pub const SHARED_READ_AHEAD: usize = 4;

/// A consumer's own decoder for [`SharedSource::next`] (its JPEG decoder state).
pub struct SharedDecoder(DecodeStage);

/// What [`SharedSource::next`] gives.
#[derive(Debug)]
pub enum Shared {
    /// The item at stream position `position`.
    Item {
        /// Items (frames, skipped frames, gaps) before this one in the stream.
        position: u64,
        /// Frames delivered before this one: a frame's index in the sequence.
        frames_before: u64,
        /// The item.
        item: Result<Item>,
    },
    /// The stream ended at this position, after every earlier item was finished: `skipped`
    /// frames were skipped and `gaps` gaps reported in all. Exactly one consumer gets it.
    End {
        /// The position after the last item.
        position: u64,
        /// Frames skipped over the whole stream.
        skipped: u64,
        /// Gaps over the whole stream.
        gaps: u64,
    },
}

impl SharedSource {
    /// Shares `raw`, decoded with `opts`; `description` names it in messages. A live source
    /// is refused: its newest-frame policy needs one reader ([`Source`]).
    pub fn new(raw: Box<dyn RawSource>, opts: DecodeOptions, description: String) -> Result<Self> {
        if raw.is_live() {
            return Err(IoError::Spec(format!(
                "{description} is live: a camera is read by one consumer"
            )));
        }
        Ok(Self::sharing(raw, opts, description))
    }

    /// [`Self::new`] for a source known not to be live.
    fn sharing(raw: Box<dyn RawSource>, opts: DecodeOptions, description: String) -> Self {
        Self {
            strict: raw.skip_is_error(),
            notes: raw.notes(),
            reader: Mutex::new(SharedReader {
                raw,
                next: 0,
                finished: false,
            }),
            order: Mutex::new(SharedOrder {
                next: 0,
                stage: DecodeStage::new(opts),
                ended: false,
                skipped: 0,
                gaps: 0,
                frames: 0,
                ahead: std::collections::BTreeMap::new(),
                read_to_end: false,
            }),
            turn: Condvar::new(),
            opts,
            description,
        }
    }

    /// What this source reads, for messages.
    pub fn description(&self) -> &str {
        &self.description
    }

    /// Remarks on how the source was read, known when it was opened
    /// ([`RawSource::notes`]): for the user, before its frames.
    pub fn notes(&self) -> &[String] {
        &self.notes
    }

    /// A decoder for one consumer thread.
    pub fn decoder(&self) -> SharedDecoder {
        SharedDecoder(DecodeStage::new(self.opts))
    }

    /// The next item in stream order. This consumer reads and decodes raw items on its own
    /// thread with `dec`; one whose earlier positions are not finished yet is left in the
    /// shared read-ahead ([`SHARED_READ_AHEAD`] items at most) for whichever consumer asks
    /// next, and this one reads on instead of waiting for its turn. It waits only when the
    /// read-ahead is full or the stream has been read to its end. None once the stream has
    /// ended (for another consumer, or after [`Shared::End`] or an error was delivered).
    pub fn next(&self, dec: &mut SharedDecoder) -> Option<Shared> {
        let mut out = None;
        self.next_into(dec, &mut |next| {
            out = Some(next);
            true
        });
        out
    }

    /// [`Self::next`] handing the item to `deliver` under the order lock, so that items reach
    /// it in stream order whichever thread took them (a [`Source`]'s workers queue them so).
    /// `deliver` returns whether the stream goes on (false: its consumer has gone, and the
    /// stream ends for every thread). Returns false once the stream has ended.
    fn next_into(&self, dec: &mut SharedDecoder, deliver: &mut dyn FnMut(Shared) -> bool) -> bool {
        loop {
            {
                let Ok(mut o) = self.order.lock() else {
                    return false;
                };
                loop {
                    if o.ended {
                        return false;
                    }
                    let next = o.next;
                    if let Some(step) = o.ahead.remove(&next) {
                        return self.finish(o, next, step, deliver);
                    }
                    // Read on while there is room and something to read; else wait for the
                    // consumer decoding the next position (it finishes it itself).
                    if o.ahead.len() < SHARED_READ_AHEAD && !o.read_to_end {
                        break;
                    }
                    o = match self.turn.wait(o) {
                        Ok(o) => o,
                        Err(_) => return false,
                    };
                }
            }
            let (position, raw) = {
                let Ok(mut r) = self.reader.lock() else {
                    return false;
                };
                if r.finished {
                    // Another consumer read the last item meanwhile.
                    if let Ok(mut o) = self.order.lock() {
                        o.read_to_end = true;
                    }
                    continue;
                }
                let position = r.next;
                r.next += 1;
                let raw = r.raw.next_raw();
                if !matches!(raw, Some(Ok(_))) {
                    r.finished = true;
                }
                (position, raw)
            };
            // Outside the locks. A panicking decoder becomes an error, so that this position
            // is still finished and the consumers after it are not left waiting.
            let step = raw.map(|r| {
                r.and_then(|it| {
                    std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        dec.0.decode_pixels(it)
                    }))
                    .map_err(|_| IoError::Worker("the frame decoder panicked".into()))
                })
            });
            let Ok(mut o) = self.order.lock() else {
                return false;
            };
            if step.as_ref().is_none_or(|s| s.is_err()) {
                o.read_to_end = true;
            }
            if o.next == position && !o.ended {
                return self.finish(o, position, step, deliver);
            }
            o.ahead.insert(position, step);
            drop(o);
            // A consumer waiting for a full read-ahead to drain, or for this position, may go on.
            self.turn.notify_all();
        }
    }

    /// Finishes the item at `position`, the next in stream order, with the order lock held:
    /// the in-order half of decoding and the stream's counts; hands it to `deliver` before the
    /// lock is let go. Returns whether the stream goes on.
    fn finish(
        &self,
        mut o: std::sync::MutexGuard<'_, SharedOrder>,
        position: u64,
        step: Option<Result<Step>>,
        deliver: &mut dyn FnMut(Shared) -> bool,
    ) -> bool {
        o.next += 1;
        let out = match step {
            None => {
                o.ended = true;
                Shared::End {
                    position,
                    skipped: o.skipped,
                    gaps: o.gaps,
                }
            }
            Some(step) => {
                let item = strictly(
                    step.map(|s| match s {
                        Step::Done(item) => item,
                        Step::Decoded(f) => o.stage.finish(f),
                    }),
                    self.strict,
                );
                let frames_before = o.frames;
                match &item {
                    Ok(Item::Skipped { .. }) => o.skipped += 1,
                    Ok(Item::Gap { .. }) => o.gaps += 1,
                    Ok(Item::Frame(_)) => o.frames += 1,
                    Err(_) => o.ended = true,
                }
                Shared::Item {
                    position,
                    frames_before,
                    item,
                }
            }
        };
        if !deliver(out) {
            o.ended = true;
        }
        let ended = o.ended;
        if ended {
            // Nothing after the end or an error is delivered: the read-ahead is dropped.
            o.ahead.clear();
        }
        drop(o);
        self.turn.notify_all();
        if ended {
            // Nothing more is read after the end or an error.
            if let Ok(mut r) = self.reader.lock() {
                r.finished = true;
            }
        }
        !ended
    }

    /// Ends the stream for every consumer (a [`Source`] whose consumer has gone): those
    /// waiting for their turn return at once, the others at their next look.
    fn stop(&self) {
        let mut o = self.order.lock().unwrap_or_else(|p| p.into_inner());
        o.ended = true;
        o.ahead.clear();
        drop(o);
        self.turn.notify_all();
    }

    /// Stream position of the next raw item (the number of items taken so far).
    pub fn position(&self) -> u64 {
        self.reader.lock().map_or(0, |r| r.next)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The in-place crop gives `crop_imm`'s pixels, for borders of none, some and the most
    /// that leave one row or column.
    #[test]
    fn the_crop_equals_the_image_crates_crop() {
        let img = RgbImage::from_fn(41, 29, |x, y| image::Rgb([x as u8, y as u8, (x * y) as u8]));
        for (x, y) in [
            (0.0, 0.1),
            (0.1, 0.0),
            (0.125, 0.1),
            (0.3, 0.45),
            (0.5, 0.5),
        ] {
            let (w, h) = img.dimensions();
            let bx = ((w as f32 * x) as u32).min((w - 1) / 2);
            let by = ((h as f32 * y) as u32).min((h - 1) / 2);
            let want = image::imageops::crop_imm(&img, bx, by, w - 2 * bx, h - 2 * by).to_image();
            assert_eq!(Crop { x, y }.apply(img.clone()), want, "crop {x} {y}");
        }
    }
}
