//! MCAP recordings (the `mcap` feature): ROS 2 MCAP files that Foxglove, rerun and `ros2 bag`
//! open, written by `tacflow record --out NAME.mcap` and read back as a frame source, as is
//! a ROS 2 bag of a `sensor_msgs/msg/CompressedImage` or `Image` topic written by another tool.
//!
//! **Writing** ([`McapRecorder`]): the profile `ros2`, `ros2msg` schemas, `cdr` messages. Each
//! camera's JPEG bytes go unchanged into a `CompressedImage` on
//! `/tacflow/<camera>/image/compressed`, stamped with the capture time (s on tacflow's
//! monotonic clock); the message's MCAP sequence is the frame's sequence number in its source
//! (the channel's metadata says so: [`SEQUENCE_KEY`]), so a reader sees the frames lost while
//! recording. With features, each frame's `tacflow_msgs/msg/TactileFeatures` goes on
//! `/tacflow/<camera>/features`. Messages are written unchunked and uncompressed (JPEG does
//! not compress) and the file is flushed after each frame: a recording stopped at any byte
//! (Ctrl-C, SIGKILL, a full disk) holds every frame written before the stop, and the reader
//! reads them all ([`McapFile`]); a finished one ends with the summary and footer that
//! indexed readers want.
//!
//! **Reading** ([`McapFile`]): one image topic (`--topic`, or the only one the file has),
//! frames in file order, JPEG bytes passed on for the DCT-scaled decoder, PNG and raw `rgb8` /
//! `bgr8` pixels decoded; the stamp of each message's header is the frame's capture time. A
//! damaged message is a skipped frame, never a wrong one; a file cut inside a record ends with
//! a skipped frame that says so.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use tacflow_msgs::sensor_msgs::{compressed_codec, CompressedImage, Image};
use tacflow_msgs::tactile::TactileFeatures;
use tacflow_msgs::{Message, Time};

use crate::error::{IoError, Result};
use crate::limits::{check_decode_limit, MAX_DECODE_BYTES};
use crate::readers::{Pace, Pacer};
use crate::source::{monotonic_s, Frame, Payload, RawFrame, RawItem, RawSource};

/// Channel metadata key of tacflow's image channels: its value `frame` says that each
/// message's MCAP sequence is the frame's sequence number in its source. Without it (another
/// tool's bag) frames are numbered in file order.
pub const SEQUENCE_KEY: &str = "tacflow.sequence";

/// The topic of `camera`'s frames.
pub fn image_topic(camera: &str) -> String {
    format!("/tacflow/{camera}/image/compressed")
}

/// The topic of `camera`'s features.
pub fn features_topic(camera: &str) -> String {
    format!("/tacflow/{camera}/features")
}

/// Whether `path` names an MCAP file (the `.mcap` extension, any case).
pub fn is_mcap(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"))
}

fn mcap_error(path: &Path, reason: impl Into<String>) -> IoError {
    IoError::Mcap {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// One camera's channels in a recording.
struct CameraChannels {
    image: u16,
    features: Option<u16>,
    frame_id: String,
}

/// Writes one MCAP recording of one or more cameras.
pub struct McapRecorder {
    writer: mcap::Writer<BufWriter<File>>,
    path: PathBuf,
    cameras: Vec<CameraChannels>,
    frames: Vec<u64>,
}

impl McapRecorder {
    /// Creates `path` (which must not exist) with an image channel per camera of `cameras`
    /// (their names, e.g. `cam0`, each the `frame_id` of its messages) and, when
    /// `with_features`, a features channel per camera.
    pub fn create(path: &Path, cameras: &[String], with_features: bool) -> Result<Self> {
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .map_err(|e| IoError::Write {
                path: path.to_path_buf(),
                source: e,
            })?;
        let options = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("tacflow ", env!("CARGO_PKG_VERSION")))
            .compression(None)
            .use_chunks(false);
        let werr = |e: mcap::McapError| IoError::McapWrite {
            path: path.to_path_buf(),
            source: e,
        };
        let mut writer = options.create(BufWriter::new(file)).map_err(werr)?;
        let image_schema = writer
            .add_schema(
                CompressedImage::NAME,
                "ros2msg",
                CompressedImage::schema().as_bytes(),
            )
            .map_err(werr)?;
        let features_schema = if with_features {
            Some(
                writer
                    .add_schema(
                        TactileFeatures::NAME,
                        "ros2msg",
                        TactileFeatures::schema().as_bytes(),
                    )
                    .map_err(werr)?,
            )
        } else {
            None
        };
        let mut channels = Vec::new();
        for cam in cameras {
            let meta = BTreeMap::from([(SEQUENCE_KEY.to_string(), "frame".to_string())]);
            let image = writer
                .add_channel(image_schema, &image_topic(cam), "cdr", &meta)
                .map_err(werr)?;
            let features = match features_schema {
                Some(s) => Some(
                    writer
                        .add_channel(s, &features_topic(cam), "cdr", &BTreeMap::new())
                        .map_err(werr)?,
                ),
                None => None,
            };
            channels.push(CameraChannels {
                image,
                features,
                frame_id: cam.clone(),
            });
        }
        writer.flush().map_err(werr)?;
        Ok(Self {
            writer,
            path: path.to_path_buf(),
            frames: vec![0; channels.len()],
            cameras: channels,
        })
    }

    fn write_err(&self, e: mcap::McapError) -> IoError {
        IoError::McapWrite {
            path: self.path.clone(),
            source: e,
        }
    }

    /// Appends camera `camera`'s `frame` with its JPEG bytes (`jpeg`: the camera's own,
    /// unchanged, or an encoding of the pixels), then flushes the file.
    pub fn write_frame(&mut self, camera: usize, frame: &Frame, jpeg: &[u8]) -> Result<()> {
        let ch = &self.cameras[camera];
        let stamp = stamp_of(&self.path, frame.info.timestamp_s)?;
        let message = CompressedImage {
            header: tacflow_msgs::std_msgs::Header {
                stamp,
                frame_id: ch.frame_id.clone(),
            },
            format: "jpeg".into(),
            data: jpeg.to_vec(),
        };
        let payload =
            tacflow_msgs::encode(&message).map_err(|e| mcap_error(&self.path, e.to_string()))?;
        let sequence = u32::try_from(frame.info.sequence).map_err(|_| {
            mcap_error(
                &self.path,
                format!(
                    "frame {} is beyond MCAP's 32-bit sequence numbers",
                    frame.info.sequence
                ),
            )
        })?;
        let header = mcap::records::MessageHeader {
            channel_id: ch.image,
            sequence,
            log_time: log_time(stamp),
            publish_time: log_time(stamp),
        };
        self.writer
            .write_to_known_channel(&header, &payload)
            .map_err(|e| self.write_err(e))?;
        self.writer.flush().map_err(|e| self.write_err(e))?;
        self.frames[camera] += 1;
        Ok(())
    }

    /// Appends camera `camera`'s features (recorded with features only), then flushes.
    pub fn write_features(&mut self, camera: usize, features: &TactileFeatures) -> Result<()> {
        let Some(channel_id) = self.cameras[camera].features else {
            return Err(IoError::Spec(
                "this recording was created without a features channel".into(),
            ));
        };
        let payload =
            tacflow_msgs::encode(features).map_err(|e| mcap_error(&self.path, e.to_string()))?;
        let time = log_time(features.header.stamp);
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: u32::try_from(features.sequence).unwrap_or(u32::MAX),
            log_time: time,
            publish_time: time,
        };
        self.writer
            .write_to_known_channel(&header, &payload)
            .map_err(|e| self.write_err(e))?;
        self.writer.flush().map_err(|e| self.write_err(e))
    }

    /// Frames written for `camera`.
    pub fn frames(&self, camera: usize) -> u64 {
        self.frames[camera]
    }

    /// Writes the summary and footer, and syncs the file to the disk.
    pub fn finish(mut self) -> Result<()> {
        self.writer.finish().map_err(|e| self.write_err(e))?;
        let Self { writer, path, .. } = self;
        let mut inner = writer.into_inner();
        let werr = |e| IoError::Write {
            path: path.clone(),
            source: e,
        };
        inner.flush().map_err(werr)?;
        inner.get_ref().sync_all().map_err(werr)
    }
}

/// The stamp of a frame captured at `timestamp_s` s.
fn stamp_of(path: &Path, timestamp_s: f64) -> Result<Time> {
    Time::from_seconds(timestamp_s).ok_or_else(|| {
        mcap_error(
            path,
            format!("a frame stamped {timestamp_s} s has no ROS time (0 to 2^31 s)"),
        )
    })
}

/// An MCAP log time (ns, unsigned) of `stamp`; 0 before the epoch of its clock.
fn log_time(stamp: Time) -> u64 {
    u64::try_from(stamp.nanoseconds()).unwrap_or(0)
}

/// An image topic of an MCAP file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ImageChannel {
    /// The channel's id in the file.
    pub id: u16,
    /// Its topic.
    pub topic: String,
    /// Its message type, `sensor_msgs/msg/CompressedImage` or `sensor_msgs/msg/Image`.
    pub schema: String,
    /// Its messages' MCAP sequence is the frames' sequence ([`SEQUENCE_KEY`]).
    pub sequence_is_frame: bool,
}

/// The channels and schemas an MCAP file declares, and whether its summary was found (a
/// finished file) or the file was scanned (an interrupted recording, or a writer without a
/// summary).
struct Declared {
    channels: Vec<mcap::records::Channel>,
    schemas: BTreeMap<u16, String>,
    finished: bool,
}

/// The MCAP magic, at the start and at the end of a file.
const MAGIC: &[u8; 8] = b"\x89MCAP0\r\n";
/// A footer record: opcode, length, summary start, summary offset start, summary CRC.
const FOOTER_RECORD_LEN: u64 = 1 + 8 + 8 + 8 + 4;
/// Largest record the reader takes: a frame at the decode limit, and its message's header
/// and CDR framing.
const MAX_RECORD_BYTES: usize = MAX_DECODE_BYTES as usize + (1 << 16);

fn read_err(path: &Path, e: std::io::Error) -> IoError {
    IoError::Read {
        path: path.to_path_buf(),
        source: e,
    }
}

/// What `path` declares: from its summary section when it ends with a footer, else by a scan
/// of the whole file (stopping where a cut file ends).
fn declared(path: &Path) -> Result<Declared> {
    let mut f = File::open(path).map_err(|e| read_err(path, e))?;
    let len = f.metadata().map_err(|e| read_err(path, e))?.len();
    let mut head = [0u8; 8];
    if f.read_exact(&mut head).is_err() || &head != MAGIC {
        return Err(mcap_error(path, "it does not start with the MCAP magic"));
    }
    if let Some(d) = from_summary(path, &mut f, len)? {
        return Ok(d);
    }
    // No summary: scan every record.
    f.seek(SeekFrom::Start(0)).map_err(|e| read_err(path, e))?;
    let mut reader = linear_reader(true);
    let mut d = Declared {
        channels: Vec::new(),
        schemas: BTreeMap::new(),
        finished: false,
    };
    let mut buf_file = BufReader::new(f);
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(n)) => {
                let got = buf_file
                    .read(reader.insert(n))
                    .map_err(|e| read_err(path, e))?;
                reader.notify_read(got);
            }
            Ok(LinearReadEvent::Record { opcode, data }) => {
                note_declaration(opcode, data, &mut d);
            }
            // A cut file: what was declared before the cut is all there is.
            Err(_) => break,
        }
    }
    Ok(d)
}

fn note_declaration(opcode: u8, data: &[u8], d: &mut Declared) {
    if opcode != mcap::records::op::CHANNEL && opcode != mcap::records::op::SCHEMA {
        return;
    }
    match mcap::parse_record(opcode, data) {
        Ok(Record::Channel(c)) if !d.channels.iter().any(|k| k.id == c.id) => d.channels.push(c),
        Ok(Record::Schema { header, .. }) => {
            d.schemas.insert(header.id, header.name);
        }
        _ => {}
    }
}

/// The declarations of the summary section, `None` when the file has no footer or summary.
fn from_summary(path: &Path, f: &mut File, len: u64) -> Result<Option<Declared>> {
    let tail = FOOTER_RECORD_LEN + MAGIC.len() as u64;
    if len < 8 + tail {
        return Ok(None);
    }
    let footer_at = len - tail;
    let mut footer = vec![0u8; tail as usize];
    f.seek(SeekFrom::Start(footer_at))
        .and_then(|_| f.read_exact(&mut footer))
        .map_err(|e| read_err(path, e))?;
    if &footer[FOOTER_RECORD_LEN as usize..] != MAGIC || footer[0] != mcap::records::op::FOOTER {
        return Ok(None);
    }
    let summary_start = u64::from_le_bytes(footer[9..17].try_into().expect("8 bytes"));
    if summary_start == 0 || summary_start < 8 || summary_start > footer_at {
        return Ok(None);
    }
    let size = footer_at - summary_start;
    if size > MAX_RECORD_BYTES as u64 {
        return Err(mcap_error(
            path,
            format!("its summary claims {size} bytes, more than a recording's summary holds"),
        ));
    }
    let mut summary = vec![0u8; size as usize];
    f.seek(SeekFrom::Start(summary_start))
        .and_then(|_| f.read_exact(&mut summary))
        .map_err(|e| read_err(path, e))?;
    let mut d = Declared {
        channels: Vec::new(),
        schemas: BTreeMap::new(),
        finished: true,
    };
    let mut at = 0usize;
    while at + 9 <= summary.len() {
        let opcode = summary[at];
        let n = u64::from_le_bytes(summary[at + 1..at + 9].try_into().expect("8 bytes"));
        let Some(end) = usize::try_from(n)
            .ok()
            .and_then(|n| (at + 9).checked_add(n))
            .filter(|&e| e <= summary.len())
        else {
            return Err(mcap_error(
                path,
                "a record of its summary runs past the footer",
            ));
        };
        note_declaration(opcode, &summary[at + 9..end], &mut d);
        at = end;
    }
    Ok(Some(d))
}

fn linear_reader(cut_file_allowed: bool) -> LinearReader {
    let mut r = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_end_magic(cut_file_allowed)
            .with_record_length_limit(MAX_RECORD_BYTES),
    );
    for codec in [Codec::Zstd, Codec::Lz4] {
        r.add_decompressor(WholeChunk::new(codec))
            .expect("the codecs have names");
    }
    r
}

/// A chunk compression of MCAP (rosbag2 and the mcap tools write zstd by default).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Codec {
    Zstd,
    Lz4,
}

/// A pure-Rust chunk decompressor (ruzstd, lz4_flex): it asks the reader for the whole
/// compressed chunk, decodes it in one go (at most [`MAX_RECORD_BYTES`]: a chunk that
/// inflates beyond it is an error, not an allocation), and hands the records out as the
/// reader takes them.
struct WholeChunk {
    codec: Codec,
    out: Vec<u8>,
    at: usize,
    decoded: bool,
}

impl WholeChunk {
    fn new(codec: Codec) -> Self {
        Self {
            codec,
            out: Vec::new(),
            at: 0,
            decoded: false,
        }
    }
}

impl mcap::sans_io::decompressor::Decompressor for WholeChunk {
    fn next_read_size(&self) -> usize {
        // All of the chunk's compressed bytes before the first call (the reader caps it at the
        // chunk's size and the record limit); nothing more after it.
        if self.decoded {
            0
        } else {
            usize::MAX
        }
    }

    fn decompress(
        &mut self,
        src: &[u8],
        dst: &mut [u8],
    ) -> mcap::McapResult<mcap::sans_io::decompressor::DecompressResult> {
        let mut consumed = 0;
        if !self.decoded {
            let limit = MAX_RECORD_BYTES as u64 + 1;
            let mut out = Vec::new();
            let read = match self.codec {
                Codec::Zstd => ruzstd::decoding::StreamingDecoder::new(src)
                    .map_err(std::io::Error::other)
                    .and_then(|d| d.take(limit).read_to_end(&mut out)),
                Codec::Lz4 => lz4_flex::frame::FrameDecoder::new(src)
                    .take(limit)
                    .read_to_end(&mut out),
            };
            read.map_err(|e| mcap::McapError::DecompressionError(e.to_string()))?;
            if out.len() as u64 >= limit {
                return Err(mcap::McapError::DecompressionError(format!(
                    "a chunk inflates beyond {MAX_RECORD_BYTES} bytes"
                )));
            }
            self.out = out;
            self.at = 0;
            self.decoded = true;
            consumed = src.len();
        }
        let n = dst.len().min(self.out.len() - self.at);
        dst[..n].copy_from_slice(&self.out[self.at..self.at + n]);
        self.at += n;
        Ok(mcap::sans_io::decompressor::DecompressResult { consumed, wrote: n })
    }

    fn reset(&mut self) -> mcap::McapResult<()> {
        self.out.clear();
        self.at = 0;
        self.decoded = false;
        Ok(())
    }

    fn name(&self) -> &'static str {
        match self.codec {
            Codec::Zstd => "zstd",
            Codec::Lz4 => "lz4",
        }
    }
}

/// The image channels of `path`.
pub fn image_channels(path: &Path) -> Result<Vec<ImageChannel>> {
    let d = declared(path)?;
    Ok(images_of(&d))
}

fn images_of(d: &Declared) -> Vec<ImageChannel> {
    d.channels
        .iter()
        .filter_map(|c| {
            let schema = d.schemas.get(&c.schema_id)?;
            let image = schema == CompressedImage::NAME || schema == Image::NAME;
            (image && c.message_encoding == "cdr").then(|| ImageChannel {
                id: c.id,
                topic: c.topic.clone(),
                schema: schema.clone(),
                sequence_is_frame: c.metadata.get(SEQUENCE_KEY).is_some_and(|v| v == "frame"),
            })
        })
        .collect()
}

/// The frames of one image topic of an MCAP file.
pub struct McapFile {
    path: PathBuf,
    name: String,
    file: File,
    reader: LinearReader,
    channel: ImageChannel,
    /// Messages of the channel read so far.
    read: u64,
    /// The sequence the next frame would have without a loss.
    next_sequence: u64,
    pacer: Pacer,
    ended: bool,
}

impl McapFile {
    /// Opens `path` on `topic`, or on its only image topic when `topic` is `None`.
    pub fn open(path: &Path, topic: Option<&str>, pace: Pace) -> Result<Self> {
        let d = declared(path)?;
        let images = images_of(&d);
        let list = || {
            if images.is_empty() {
                "none".to_string()
            } else {
                images
                    .iter()
                    .map(|c| c.topic.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            }
        };
        let channel = match topic {
            Some(t) => images
                .iter()
                .find(|c| c.topic == t)
                .cloned()
                .ok_or_else(|| {
                    mcap_error(
                        path,
                        format!(
                            "no CompressedImage or Image topic {t} (its image topics: {})",
                            list()
                        ),
                    )
                })?,
            None => match images.as_slice() {
                [one] => one.clone(),
                [] => {
                    return Err(mcap_error(
                        path,
                        "it has no sensor_msgs/msg/CompressedImage or Image topic in CDR",
                    ))
                }
                _ => {
                    return Err(mcap_error(
                        path,
                        format!(
                            "it has several image topics; pick one with --topic: {}",
                            list()
                        ),
                    ))
                }
            },
        };
        let file = File::open(path).map_err(|e| read_err(path, e))?;
        Ok(Self {
            name: path.display().to_string(),
            path: path.to_path_buf(),
            file,
            reader: linear_reader(!d.finished),
            channel,
            read: 0,
            next_sequence: 0,
            pacer: Pacer::new(pace),
            ended: false,
        })
    }

    /// The topic read.
    pub fn channel(&self) -> &ImageChannel {
        &self.channel
    }

    /// The frame of one message of the channel: its payload and capture time (s).
    fn frame_of(
        &self,
        data: &[u8],
        log_time_ns: u64,
    ) -> std::result::Result<(Payload, f64), String> {
        let (header, payload) = if self.channel.schema == CompressedImage::NAME {
            let m: CompressedImage = tacflow_msgs::decode(data).map_err(|e| e.to_string())?;
            let header = m.header.clone();
            (header, payload_of_compressed(m)?)
        } else {
            let m: Image = tacflow_msgs::decode(data).map_err(|e| e.to_string())?;
            (m.header.clone(), payload_of_image(&m)?)
        };
        // An unstamped message (stamp 0) is placed at its log time.
        let t = if header.stamp == Time::default() {
            log_time_ns as f64 * 1e-9
        } else {
            header.stamp.seconds()
        };
        Ok((payload, t))
    }
}

/// The frame a `CompressedImage` holds: its JPEG bytes for the decoder (at the source's DCT
/// scale), or a PNG's pixels; an error in words for any other format. The MCAP reader and the
/// ROS 2 sensor node's subscription use it, so both decode a message alike.
pub fn payload_of_compressed(m: CompressedImage) -> std::result::Result<Payload, String> {
    match compressed_codec(&m.format) {
        Some("jpeg") => Ok(Payload::Jpeg(m.data)),
        Some(_) => Ok(Payload::Rgb(decode_png(&m.data)?)),
        None => Err(format!("its format {:?} is neither JPEG nor PNG", m.format)),
    }
}

/// The frame an `rgb8` or `bgr8` `Image` holds; an error in words for another encoding or a
/// size its bytes do not hold.
pub fn payload_of_image(m: &Image) -> std::result::Result<Payload, String> {
    raw_image(m).map(Payload::Rgb)
}

/// A PNG frame's pixels as RGB8, within the decode limits.
fn decode_png(data: &[u8]) -> std::result::Result<image::RgbImage, String> {
    let mut r =
        image::ImageReader::with_format(std::io::Cursor::new(data), image::ImageFormat::Png);
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(crate::limits::MAX_FRAME_SIDE);
    limits.max_image_height = Some(crate::limits::MAX_FRAME_SIDE);
    limits.max_alloc = Some(MAX_DECODE_BYTES);
    r.limits(limits);
    r.decode()
        .map(|i| i.into_rgb8())
        .map_err(|e| format!("its PNG does not decode: {e}"))
}

/// An `rgb8` or `bgr8` `Image` as RGB8 (rows of `step` bytes).
fn raw_image(m: &Image) -> std::result::Result<image::RgbImage, String> {
    let bgr = match m.encoding.as_str() {
        "rgb8" => false,
        "bgr8" => true,
        other => return Err(format!("its encoding {other:?} is not rgb8 or bgr8")),
    };
    check_decode_limit(m.width, m.height).map_err(|e| e.to_string())?;
    let row = m.width as usize * 3;
    let step = m.step as usize;
    if m.width == 0 || m.height == 0 || step < row || m.data.len() < step * m.height as usize {
        return Err(format!(
            "its {}x{} px with {step} bytes a row need {} bytes, it holds {}",
            m.width,
            m.height,
            step.max(row) * m.height as usize,
            m.data.len()
        ));
    }
    let mut px = Vec::with_capacity(row * m.height as usize);
    for y in 0..m.height as usize {
        let r = &m.data[y * step..y * step + row];
        if bgr {
            px.extend(r.chunks_exact(3).flat_map(|p| [p[2], p[1], p[0]]));
        } else {
            px.extend_from_slice(r);
        }
    }
    Ok(image::RgbImage::from_raw(m.width, m.height, px).expect("row * height bytes"))
}

impl RawSource for McapFile {
    fn next_raw(&mut self) -> Option<Result<RawItem>> {
        if self.ended {
            return None;
        }
        loop {
            let event = match self.reader.next_event() {
                None => {
                    self.ended = true;
                    return None;
                }
                Some(e) => e,
            };
            match event {
                Ok(LinearReadEvent::ReadRequest(n)) => {
                    match self.file.read(self.reader.insert(n)) {
                        Ok(got) => self.reader.notify_read(got),
                        Err(e) => {
                            self.ended = true;
                            return Some(Err(read_err(&self.path, e)));
                        }
                    }
                }
                Ok(LinearReadEvent::Record { opcode, data }) => {
                    if opcode != mcap::records::op::MESSAGE {
                        continue;
                    }
                    let Ok(Record::Message { header, data }) = mcap::parse_record(opcode, data)
                    else {
                        continue;
                    };
                    if header.channel_id != self.channel.id {
                        continue;
                    }
                    let data = data.into_owned();
                    let sequence = if self.channel.sequence_is_frame {
                        u64::from(header.sequence)
                    } else {
                        self.read
                    };
                    self.read += 1;
                    self.next_sequence = sequence.saturating_add(1);
                    return Some(Ok(match self.frame_of(&data, header.log_time) {
                        Ok((payload, t)) => {
                            self.pacer.wait(t);
                            RawItem::Frame(RawFrame {
                                sequence,
                                timestamp_s: if t.is_finite() { t } else { monotonic_s() },
                                name: format!("{}#{sequence}", self.name),
                                payload,
                            })
                        }
                        Err(reason) => RawItem::Skipped {
                            sequence,
                            reason: format!("{}#{sequence}: {reason}", self.name),
                        },
                    }));
                }
                Err(mcap::McapError::UnexpectedEof) => {
                    self.ended = true;
                    return Some(Ok(RawItem::Skipped {
                        sequence: self.next_sequence,
                        reason: format!(
                            "{}: the file ends inside a record (an interrupted recording); \
                             every whole frame before it was read",
                            self.name
                        ),
                    }));
                }
                Err(e) => {
                    self.ended = true;
                    return Some(Err(IoError::McapRead {
                        path: self.path.clone(),
                        source: e,
                    }));
                }
            }
        }
    }
}
