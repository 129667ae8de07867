//! Raw sources for files, containers, pipes and ffmpeg.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::{Duration, Instant};

use image::RgbImage;

use crate::avi::{AviReader, IndexUse};
use crate::error::{IoError, Result};
use crate::mjpeg::{MjpegSplitter, Piece};
use crate::recording::read_timestamps;
use crate::source::{monotonic_s, Payload, RawFrame, RawItem, RawSource};

/// How a recording or video file is replayed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Pace {
    /// As fast as the consumer takes frames.
    #[default]
    AsFast,
    /// At the recorded (or nominal) frame times.
    Recorded,
}

impl Pace {
    /// [`Pace::Recorded`] when `realtime` (a `--realtime` flag), else [`Pace::AsFast`].
    pub fn recorded_if(realtime: bool) -> Self {
        if realtime {
            Pace::Recorded
        } else {
            Pace::AsFast
        }
    }
}

/// Sleeps until `t_s` seconds after `start` on the recording's own clock.
/// The longest wait for one frame of a replay, s ([`Pacer::wait`]): longer than any pause a
/// camera's recording holds between two frames (a camera away and back within it), short
/// enough that a broken timestamp does not stall a run.
const MAX_REPLAY_WAIT_S: f64 = 10.0;

pub(crate) struct Pacer {
    pace: Pace,
    start: Option<(Instant, f64)>,
}

impl Pacer {
    pub(crate) fn new(pace: Pace) -> Self {
        Self { pace, start: None }
    }

    /// Waits until the frame stamped `t_s` is due on the replay's schedule (the first frame is
    /// due at once). A frame due more than [`MAX_REPLAY_WAIT_S`] ahead (a clock reset or a
    /// damaged sidecar: 1e9 s would sleep 31 years) is not waited for: the schedule starts
    /// again from it. An earlier stamp than the last is due at once.
    pub(crate) fn wait(&mut self, t_s: f64) {
        if self.pace != Pace::Recorded || !t_s.is_finite() {
            return;
        }
        let now = Instant::now();
        let (t0, s0) = *self.start.get_or_insert((now, t_s));
        let ahead_s = (t_s - s0) - now.duration_since(t0).as_secs_f64();
        if ahead_s.is_nan() || ahead_s > MAX_REPLAY_WAIT_S {
            self.start = Some((now, t_s));
        } else if ahead_s > 0.0 {
            std::thread::sleep(Duration::from_secs_f64(ahead_s));
        }
    }
}

/// Still image files in a given order.
pub struct ImageFiles {
    paths: std::vec::IntoIter<PathBuf>,
    sequence: u64,
}

impl ImageFiles {
    /// Reads `paths` in order.
    pub fn new(paths: Vec<PathBuf>) -> Self {
        Self {
            paths: paths.into_iter(),
            sequence: 0,
        }
    }
}

/// Reads an image file as RGB8; JPEG files keep their bytes so they decode at the DCT scale.
pub fn read_image_file(path: &Path) -> Result<Payload> {
    let bytes = crate::image_file::read_image_bytes(path)?;
    if bytes.starts_with(&[0xFF, 0xD8]) {
        return Ok(Payload::Jpeg(bytes));
    }
    // Other formats through the image-file loader: truncated files and decompression bombs
    // are refused there, before any pixel is decoded.
    Ok(Payload::Rgb(crate::image_file::load_rgb(path)?))
}

impl RawSource for ImageFiles {
    fn skip_is_error(&self) -> bool {
        true
    }

    fn next_raw(&mut self) -> Option<Result<RawItem>> {
        let path = self.paths.next()?;
        let sequence = self.sequence;
        self.sequence += 1;
        let timestamp_s = monotonic_s();
        // A file that cannot be read is an error: the user named it.
        Some(read_image_file(&path).map(|payload| {
            RawItem::Frame(RawFrame {
                sequence,
                timestamp_s,
                name: path.display().to_string(),
                payload,
            })
        }))
    }
}

/// An MJPEG AVI, with the timestamps of its sidecar when it has one (a tacflow recording).
///
/// The frames the file held come in file order: each readable one as a frame, each lost one
/// (a damaged chunk, one cut by the file's end, one without its sidecar row) as a skipped
/// frame in its place. Sequence numbers count what the file held: the sidecar's, else the
/// place in the file.
pub struct AviFile {
    reader: AviReader,
    name: String,
    /// What the file held, in order.
    held: Vec<Held>,
    next: usize,
    /// `(sequence, timestamp_s)` per frame held, from the sidecar.
    stamps: Option<Vec<(u64, f64)>>,
    notes: Vec<String>,
    pacer: Pacer,
    buf: Vec<u8>,
}

/// One frame of the file: readable (its index among the reader's frames) or lost (why).
enum Held {
    Frame(usize),
    Lost(String),
}

impl AviFile {
    /// Opens `path`; a `NAME.timestamps.csv` beside it gives the recorded times.
    pub fn open(path: &Path, pace: Pace) -> Result<Self> {
        let reader = AviReader::open(path)?;
        let mut held = Vec::with_capacity(reader.frames.len() + reader.lost.len());
        let mut lost = reader.lost.iter().peekable();
        for i in 0..=reader.frames.len() {
            while let Some(l) = lost.next_if(|l| l.before == i) {
                held.push(Held::Lost(l.reason.clone()));
            }
            if i < reader.frames.len() {
                held.push(Held::Frame(i));
            }
        }
        let mut notes = reader.notes.clone();
        let side = crate::recording::sidecar_path(path);
        let stamps = if side.exists() {
            let s = read_timestamps(&side)?;
            // A finished recording has a row per frame. One that was stopped (no index) may
            // lack the last frame's row: the frame is written before its row.
            let unfinished = reader.index_use != IndexUse::Index;
            let short_by = held.len().saturating_sub(s.len());
            if s.len() > held.len() || short_by > usize::from(unfinished) {
                return Err(IoError::Avi {
                    path: path.to_path_buf(),
                    reason: format!(
                        "{} lists {} frames, the AVI holds {}",
                        side.display(),
                        s.len(),
                        held.len()
                    ),
                });
            }
            // A monotonic clock moves between two frames: a repeated time is said (read_timestamps
            // refuses times that go back).
            let repeated = s.windows(2).filter(|w| w[1].1 == w[0].1).count();
            if repeated > 0 {
                notes.push(format!(
                    "{}: {repeated} frame(s) repeat the timestamp of the frame before (a clock that did not advance)",
                    side.display()
                ));
            }
            if short_by > 0 {
                notes.push(format!(
                    "{} has no row for the last frame (the recording was stopped before it was written)",
                    side.display()
                ));
                if let Some(last) = held.last_mut() {
                    *last = Held::Lost("no timestamp row in the sidecar".into());
                }
            }
            Some(s)
        } else {
            None
        };
        Ok(Self {
            reader,
            name: path.display().to_string(),
            held,
            next: 0,
            stamps,
            notes,
            pacer: Pacer::new(pace),
            buf: Vec::new(),
        })
    }

    /// The reader (size, rate, how frames were found).
    pub fn reader(&self) -> &AviReader {
        &self.reader
    }
}

impl RawSource for AviFile {
    fn next_raw(&mut self) -> Option<Result<RawItem>> {
        let k = self.next;
        let held = self.held.get(k)?;
        self.next += 1;
        let (sequence, t) = match &self.stamps {
            Some(s) if k < s.len() => s[k],
            // The last frame of a stopped recording, without its row: the next sequence after
            // the rows' (it is reported as lost, never given a time).
            Some(s) => (s.last().map_or(0, |r| r.0.saturating_add(1)), f64::NAN),
            None => (
                k as u64,
                if self.reader.fps > 0.0 {
                    k as f64 / self.reader.fps
                } else {
                    f64::NAN
                },
            ),
        };
        let i = match held {
            Held::Frame(i) => *i,
            Held::Lost(reason) => {
                return Some(Ok(RawItem::Skipped {
                    sequence,
                    reason: reason.clone(),
                }))
            }
        };
        self.pacer.wait(t);
        if let Err(e) = self.reader.read_frame(i, &mut self.buf) {
            return Some(Err(e));
        }
        Some(Ok(RawItem::Frame(RawFrame {
            sequence,
            timestamp_s: if t.is_finite() { t } else { monotonic_s() },
            name: format!("{}#{sequence}", self.name),
            payload: Payload::Jpeg(std::mem::take(&mut self.buf)),
        })))
    }

    fn fps(&self) -> Option<f64> {
        (self.reader.fps > 0.0).then_some(self.reader.fps)
    }

    fn notes(&self) -> Vec<String> {
        self.notes.clone()
    }
}

/// Concatenated JPEG images from a file, a pipe or stdin.
pub struct MjpegStream<R> {
    split: MjpegSplitter<R>,
    name: String,
    sequence: u64,
}

impl<R: Read + Send> MjpegStream<R> {
    /// Splits `reader`; `name` labels frames (`NAME#SEQ`).
    pub fn new(reader: R, name: String) -> Self {
        Self {
            split: MjpegSplitter::new(reader),
            name,
            sequence: 0,
        }
    }
}

impl<R: Read + Send> RawSource for MjpegStream<R> {
    fn next_raw(&mut self) -> Option<Result<RawItem>> {
        let piece = loop {
            match self.split.next_piece() {
                // Stray bytes are no frame of the stream: they take no sequence number.
                Ok(Some(Piece::Stray(_))) => continue,
                Ok(p) => break p?,
                Err(e) => {
                    return Some(Err(IoError::Read {
                        path: PathBuf::from(&self.name),
                        source: e,
                    }))
                }
            }
        };
        let sequence = self.sequence;
        self.sequence += 1;
        Some(Ok(match piece {
            Piece::Jpeg(bytes) => RawItem::Frame(RawFrame {
                sequence,
                timestamp_s: monotonic_s(),
                name: format!("{}#{sequence}", self.name),
                payload: Payload::Jpeg(bytes),
            }),
            // (Stray bytes never get here.)
            Piece::Corrupt(reason) | Piece::Stray(reason) => RawItem::Skipped { sequence, reason },
        }))
    }
}

/// Raw RGB8 frames of a stated size, back to back (stdin or a pipe).
pub struct RawRgbStream<R> {
    reader: R,
    width: u32,
    height: u32,
    name: String,
    sequence: u64,
    /// Frame times `sequence / fps` when set (ffmpeg), else the read time.
    fps: Option<f64>,
    pacer: Pacer,
}

impl<R: Read + Send> RawRgbStream<R> {
    /// Frames of `width` x `height` px from `reader`.
    pub fn new(reader: R, width: u32, height: u32, name: String) -> Self {
        Self {
            reader,
            width,
            height,
            name,
            sequence: 0,
            fps: None,
            pacer: Pacer::new(Pace::AsFast),
        }
    }
}

impl<R: Read + Send> RawSource for RawRgbStream<R> {
    fn next_raw(&mut self) -> Option<Result<RawItem>> {
        let n = self.width as usize * self.height as usize * 3;
        let mut buf = vec![0u8; n];
        let mut got = 0;
        while got < n {
            match self.reader.read(&mut buf[got..]) {
                Ok(0) => break,
                Ok(k) => got += k,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => {
                    return Some(Err(IoError::Read {
                        path: PathBuf::from(&self.name),
                        source: e,
                    }))
                }
            }
        }
        if got == 0 {
            return None;
        }
        let sequence = self.sequence;
        self.sequence += 1;
        if got < n {
            return Some(Ok(RawItem::Skipped {
                sequence,
                reason: format!(
                    "the stream ends inside a frame ({got} of {n} bytes of {}x{} RGB)",
                    self.width, self.height
                ),
            }));
        }
        let timestamp_s = match self.fps {
            Some(f) => sequence as f64 / f,
            None => monotonic_s(),
        };
        self.pacer.wait(timestamp_s);
        let img = RgbImage::from_raw(self.width, self.height, buf)?;
        Some(Ok(RawItem::Frame(RawFrame {
            sequence,
            timestamp_s,
            name: format!("{}#{sequence}", self.name),
            payload: Payload::Rgb(img),
        })))
    }

    fn fps(&self) -> Option<f64> {
        self.fps
    }
}

/// A video file decoded by the `ffmpeg` program (MP4 with MPEG-4 part 2 or H.264, and anything
/// else ffmpeg reads), as raw RGB through a pipe.
pub struct FfmpegVideo {
    child: Child,
    stream: RawRgbStream<ChildStdout>,
    path: PathBuf,
    finished: bool,
}

/// Bytes of a file's start that [`refuse_text`] looks at: every video container and image
/// format puts binary magic or header fields well inside them.
const SNIFF_BYTES: usize = 4096;

/// Refuses a text file (a README, a CSV) given as a video: ffmpeg's `tty` demuxer would render
/// it as frames of text. Text here: its first [`SNIFF_BYTES`] are UTF-8 without control
/// characters other than tab, line feed, form feed and carriage return.
fn refuse_text(path: &Path) -> Result<()> {
    use std::io::Read;
    let mut head = Vec::with_capacity(SNIFF_BYTES);
    std::fs::File::open(path)
        .and_then(|f| f.take(SNIFF_BYTES as u64).read_to_end(&mut head))
        .map_err(|source| IoError::Read {
            path: path.to_path_buf(),
            source,
        })?;
    // A multi-byte character cut at the end of the sniffed bytes is still text.
    let text = match std::str::from_utf8(&head) {
        Ok(t) => t,
        Err(e) if e.error_len().is_none() => {
            std::str::from_utf8(&head[..e.valid_up_to()]).unwrap_or_default()
        }
        Err(_) => return Ok(()),
    };
    let plain = text
        .chars()
        .all(|c| !c.is_control() || matches!(c, '\t' | '\n' | '\r' | '\x0c'));
    if plain {
        return Err(IoError::NotMedia {
            path: path.to_path_buf(),
            what: if head.is_empty() {
                "the file is empty"
            } else {
                "it holds text"
            },
        });
    }
    Ok(())
}

fn run_probe(path: &Path) -> Result<(u32, u32, Option<f64>)> {
    let out = Command::new("ffprobe")
        .args([
            "-v",
            "error",
            "-select_streams",
            "v:0",
            "-show_entries",
            "stream=width,height,avg_frame_rate",
            "-of",
            "default=noprint_wrappers=1",
        ])
        .arg(path)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => IoError::FfmpegMissing {
                path: path.to_path_buf(),
                program: "ffprobe",
            },
            _ => IoError::Ffmpeg {
                path: path.to_path_buf(),
                message: format!("cannot run ffprobe: {e}"),
            },
        })?;
    let text = String::from_utf8_lossy(&out.stdout);
    let field = |k: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(k).and_then(|v| v.strip_prefix('=')))
            .map(str::trim)
    };
    let (w, h) = match (
        field("width").and_then(|v| v.parse().ok()),
        field("height").and_then(|v| v.parse().ok()),
    ) {
        (Some(w), Some(h)) if w > 0 && h > 0 => (w, h),
        _ => {
            return Err(IoError::Ffmpeg {
                path: path.to_path_buf(),
                message: format!(
                    "ffprobe finds no video stream: {}",
                    String::from_utf8_lossy(&out.stderr).trim()
                ),
            })
        }
    };
    let fps = field("avg_frame_rate").and_then(|r| {
        let (a, b) = r.split_once('/')?;
        let (a, b): (f64, f64) = (a.parse().ok()?, b.parse().ok()?);
        (a > 0.0 && b > 0.0).then_some(a / b)
    });
    Ok((w, h, fps))
}

impl FfmpegVideo {
    /// Starts `ffmpeg` on `path`; its size and rate come from `ffprobe`.
    pub fn open(path: &Path, pace: Pace) -> Result<Self> {
        if !path.is_file() {
            return Err(IoError::Read {
                path: path.to_path_buf(),
                source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
            });
        }
        refuse_text(path)?;
        let (w, h, fps) = run_probe(path)?;
        let mut child = Command::new("ffmpeg")
            .args(["-nostdin", "-v", "error", "-i"])
            .arg(path)
            .args(["-map", "0:v:0", "-f", "rawvideo", "-pix_fmt", "rgb24", "-"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| match e.kind() {
                std::io::ErrorKind::NotFound => IoError::FfmpegMissing {
                    path: path.to_path_buf(),
                    program: "ffmpeg",
                },
                _ => IoError::Ffmpeg {
                    path: path.to_path_buf(),
                    message: format!("cannot run ffmpeg: {e}"),
                },
            })?;
        let stdout = child.stdout.take().ok_or_else(|| IoError::Ffmpeg {
            path: path.to_path_buf(),
            message: "no output pipe".into(),
        })?;
        let mut stream = RawRgbStream::new(stdout, w, h, path.display().to_string());
        stream.fps = fps;
        stream.pacer = Pacer::new(pace);
        Ok(Self {
            child,
            stream,
            path: path.to_path_buf(),
            finished: false,
        })
    }
}

impl RawSource for FfmpegVideo {
    fn next_raw(&mut self) -> Option<Result<RawItem>> {
        if self.finished {
            return None;
        }
        match self.stream.next_raw() {
            Some(r) => Some(r),
            None => {
                self.finished = true;
                let mut err = String::new();
                if let Some(mut e) = self.child.stderr.take() {
                    let _ = e.read_to_string(&mut err);
                }
                match self.child.wait() {
                    Ok(st) if st.success() => None,
                    Ok(st) => Some(Err(IoError::Ffmpeg {
                        path: self.path.clone(),
                        message: format!("{st}: {}", err.trim()),
                    })),
                    Err(e) => Some(Err(IoError::Ffmpeg {
                        path: self.path.clone(),
                        message: e.to_string(),
                    })),
                }
            }
        }
    }

    fn fps(&self) -> Option<f64> {
        self.stream.fps
    }
}

impl Drop for FfmpegVideo {
    fn drop(&mut self) {
        if !self.finished {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}
