//! `tacflow features`: one JSON object per frame on stdout.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::{json, Value};
use tacflow::{FeatureRecord, SensorScale, TactileFrame, TrackerConfig};
use tacflow_io::{DctScale, DecodeOptions, OpenOptions, Pace, SourceArg, StdinFormat};

use super::units::ScaleArgs;
use super::BackendArg;

#[derive(Debug, Args)]
pub struct FeaturesArgs {
    /// Reference (no-contact) frame; without it the first frame of the source is the reference
    /// (or the mean of the first --reference-frames). A reference inside a given folder or
    /// pattern is not also processed as a frame.
    #[arg(long, short)]
    reference: Option<PathBuf>,
    /// Average the first N frames of the source into the reference (without --reference).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    reference_frames: u32,
    /// Frames, in order: image files, folders (their PNG/JPEG files in natural order), `*`
    /// patterns, videos (.avi MJPEG natively; .mp4 and others through ffmpeg), raw MJPEG
    /// streams (.mjpeg), tacflow recordings, or `-` for stdin. Image arguments together form
    /// one sequence; each video, stream or recording is a sequence of its own (and with
    /// --per-source, each argument is), tracked from its own reference. Rows come sequence by
    /// sequence in argument order.
    #[arg(required_unless_present = "camera", conflicts_with = "camera")]
    frames: Vec<PathBuf>,
    /// Each SOURCE argument (a folder, a pattern, a video) is a sequence of its own, with its
    /// own reference (its first frame(s), or --reference) and its own tracking.
    #[arg(long)]
    per_source: bool,
    /// Parallel jobs (default: one per core). --jobs 1 does all the work, decoding included,
    /// on one thread. Several sequences are tracked N at a time, each job decoding its own
    /// frames; the frames of one sequence with --no-tracking are matched N at a time; one
    /// tracked sequence (each frame starts from the last) is tracked on one thread while N
    /// decode workers (at most 4) read ahead; a camera or stdin is one job. The output is the
    /// same as with --jobs 1, in the same order; only the timing fields (elapsed_ms, stage_ms,
    /// latency_ms, and an image file's timestamp_s, its read time) differ, as they do from run
    /// to run. Each job has its own tracker (with --backend gpu, its own GPU context).
    #[arg(long, short = 'j', value_parser = clap::value_parser!(u32).range(1..=1024))]
    jobs: Option<u32>,
    /// A V4L2 camera: /dev/videoN, videoN, a /dev/v4l/by-id name (or a unique part of one), or
    /// the preset `gelsight-mini` (`gelsight-mini=DEVICE` to name its device).
    #[arg(long)]
    camera: Option<String>,
    /// Output format.
    #[arg(long, value_enum, default_value_t)]
    format: OutputFormat,
    /// JPEG DCT scale (1, 1/2, 1/4, 1/8); other images are box-averaged by the same factor.
    #[arg(long, default_value = "1", value_parser = parse_scale, conflicts_with = "preset")]
    dct_scale: DctScale,
    /// Decode every source as this camera preset does (`gelsight-mini`: 1/8 DCT scale and the
    /// gel border cropped), e.g. to replay a full-size recording as the camera would be read.
    #[arg(long, value_parser = parse_preset)]
    preset: Option<tacflow_io::Preset>,
    /// stdin carries raw RGB8 frames of this size (WIDTHxHEIGHT) instead of JPEG images.
    #[arg(long, value_parser = parse_size)]
    stdin_rgb: Option<(u32, u32)>,
    /// Replay recordings and video files at their recorded rate instead of as fast as possible.
    #[arg(long)]
    realtime: bool,
    /// Add the per-marker list to every object.
    #[arg(long)]
    markers: bool,
    /// Match every frame against the reference alone instead of tracking the sequence.
    #[arg(long)]
    no_tracking: bool,
    #[arg(long, value_enum, default_value_t)]
    backend: BackendArg,
    #[command(flatten)]
    scale: ScaleArgs,
}

/// How `features` writes its rows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum OutputFormat {
    /// One JSON object per line.
    #[default]
    Json,
    /// CSV with a header row (the columns of [`CSV_COLUMNS`]).
    Csv,
}

pub fn parse_scale(s: &str) -> std::result::Result<DctScale, String> {
    DctScale::parse(s).ok_or_else(|| format!("{s:?}: expected 1, 1/2, 1/4 or 1/8"))
}

/// A preset by name (see [`tacflow_io::presets`]).
pub fn parse_preset(s: &str) -> std::result::Result<tacflow_io::Preset, String> {
    let all = tacflow_io::presets();
    let names: Vec<&str> = all.iter().map(|p| p.name).collect();
    all.iter()
        .find(|p| p.name == s)
        .cloned()
        .ok_or_else(|| format!("{s:?}: no such preset (known: {})", names.join(", ")))
}

/// The decode options of a run: the preset's (scale and crop) when one is given, else `scale`.
pub fn decode_options(scale: DctScale, preset: Option<&tacflow_io::Preset>) -> DecodeOptions {
    match preset {
        Some(p) => p.decode,
        None => DecodeOptions {
            scale,
            ..DecodeOptions::default()
        },
    }
}

pub fn parse_size(s: &str) -> std::result::Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("{s:?}: expected WIDTHxHEIGHT"))?;
    match (w.parse::<u32>(), h.parse::<u32>()) {
        (Ok(w), Ok(h)) if w > 0 && h > 0 => Ok((w, h)),
        _ => Err(format!("{s:?}: expected WIDTHxHEIGHT in px")),
    }
}

/// Pixel-wise mean of frames of one size.
pub fn mean_image(frames: &[&image::RgbImage]) -> image::RgbImage {
    let (w, h) = frames[0].dimensions();
    let mut sum = vec![0u32; (w * h * 3) as usize];
    for f in frames {
        for (s, p) in sum.iter_mut().zip(f.as_raw()) {
            *s += u32::from(*p);
        }
    }
    let n = frames.len() as u32;
    let px = sum.iter().map(|s| ((s + n / 2) / n) as u8).collect();
    image::RgbImage::from_raw(w, h, px).expect("same size as the frames")
}

/// Adds the source's fields to a [`frame_json`] object: sequence, capture time, frames dropped
/// before, and latency from receipt (capture, for a camera) to features.
pub fn set_source_fields(v: &mut Value, f: &tacflow_io::Frame, latency_ms: f64) {
    set_fields(v, f.sequence, f.timestamp_s, f.dropped_before, latency_ms);
}

/// [`set_source_fields`] from the values: sequence, capture time (s), frames dropped before,
/// latency (ms).
pub fn set_fields(v: &mut Value, sequence: u64, timestamp_s: f64, dropped: u64, latency_ms: f64) {
    v["sequence"] = json!(sequence);
    v["timestamp_s"] = json!(timestamp_s);
    v["dropped_before"] = json!(dropped);
    v["latency_ms"] = json!(latency_ms);
}

/// The JSON object of one frame, shared with `annotate --features`. The mm fields are `null`
/// without a scale.
pub fn frame_json(
    path: &std::path::Path,
    f: &TactileFrame,
    with_markers: bool,
    scale: Option<&SensorScale>,
) -> Value {
    // The fields are the core's `FeatureRecord` (shared with the Python package's `to_dict`),
    // then the source's, null until a source sets them (`set_fields`).
    let record =
        FeatureRecord::new(path.display().to_string(), f, with_markers).with_scale(f, scale);
    let mut v = serde_json::to_value(record).unwrap_or(Value::Null);
    for key in ["sequence", "timestamp_s", "dropped_before", "latency_ms"] {
        v[key] = Value::Null;
    }
    v
}

/// CSV columns of a [`frame_json`] object: the column name and the JSON pointer of its value.
/// Arrays of numbers get one column per component; the flag list is one column, names
/// separated by spaces. Keep in sync with [`frame_json`] (a test checks every key is covered).
pub const CSV_COLUMNS: &[(&str, &str)] = &[
    ("frame", "/frame"),
    ("index", "/index"),
    ("markers_reference", "/markers_reference"),
    ("markers_detected", "/markers_detected"),
    ("matched", "/matched"),
    ("inferred", "/inferred"),
    ("missing", "/missing"),
    ("mean_displacement_dx_px", "/mean_displacement_px/0"),
    ("mean_displacement_dz_px", "/mean_displacement_px/1"),
    ("mean_displacement_dx_mm", "/mean_displacement_mm/0"),
    ("mean_displacement_dz_mm", "/mean_displacement_mm/1"),
    ("mm_per_px", "/mm_per_px"),
    ("curl", "/curl"),
    ("divergence", "/divergence"),
    ("flags", "/flags"),
    ("backend", "/backend"),
    ("adapter", "/adapter"),
    ("elapsed_ms", "/elapsed_ms"),
    ("preprocess_ms", "/stage_ms/preprocess_ms"),
    ("detect_ms", "/stage_ms/detect_ms"),
    ("match_ms", "/stage_ms/match_ms"),
    ("field_ms", "/stage_ms/field_ms"),
    ("total_ms", "/stage_ms/total_ms"),
    ("sequence", "/sequence"),
    ("timestamp_s", "/timestamp_s"),
    ("dropped_before", "/dropped_before"),
    ("latency_ms", "/latency_ms"),
];

/// One CSV cell: numbers as JSON writes them (so CSV and JSON lines carry the same values),
/// `null` as an empty cell, lists joined by spaces, text quoted when it needs to be.
pub fn csv_cell(v: Option<&Value>) -> String {
    let raw = match v {
        None | Some(Value::Null) => String::new(),
        Some(Value::String(s)) => s.clone(),
        Some(Value::Array(a)) => a
            .iter()
            .map(|x| csv_cell(Some(x)))
            .collect::<Vec<_>>()
            .join(" "),
        Some(other) => other.to_string(),
    };
    if raw.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", raw.replace('"', "\"\""))
    } else {
        raw
    }
}

/// A `--camera` value: an existing file or folder, a pattern or `-` is a file source; anything
/// else names a camera.
pub fn source_arg(spec: &str) -> SourceArg {
    let p = std::path::Path::new(spec);
    if spec == "-" || spec.contains('*') || p.is_file() || p.is_dir() {
        SourceArg::Path(p.to_path_buf())
    } else {
        SourceArg::Camera(spec.to_string())
    }
}

/// Opens the raw reader of `features`-style arguments, with the decode options its frames need
/// and its description. `decode` comes from [`decode_options`]; a preset's capture format
/// applies to a camera.
fn open_raw_source(
    frames: &[PathBuf],
    camera: Option<&str>,
    exclude: Option<&std::path::Path>,
    decode: DecodeOptions,
    preset: Option<&tacflow_io::Preset>,
    stdin_rgb: Option<(u32, u32)>,
    realtime: bool,
) -> Result<(Box<dyn tacflow_io::RawSource>, DecodeOptions, String)> {
    let args: Vec<SourceArg> = match camera {
        Some(c) => vec![SourceArg::Camera(c.to_string())],
        None => frames.iter().cloned().map(SourceArg::Path).collect(),
    };
    let opts = OpenOptions {
        decode,
        camera: preset.map(|p| p.request.clone()).unwrap_or_default(),
        exclude: exclude.map(|p| p.to_path_buf()),
        pace: Pace::recorded_if(realtime),
        stdin: StdinFormat::rgb_or_jpeg(stdin_rgb),
    };
    Ok(tacflow_io::open_raw(&args, &opts)?)
}

/// Reads a reference image file decoded as the frames are (DCT scale and crop), so it has
/// their size.
pub fn load_reference(path: &std::path::Path, decode: DecodeOptions) -> Result<image::RgbImage> {
    let mut stage = tacflow_io::source::DecodeStage::new(decode);
    let raw = tacflow_io::readers::read_image_file(path)?;
    match stage.decode(tacflow_io::source::RawItem::Frame(
        tacflow_io::source::RawFrame {
            sequence: 0,
            timestamp_s: 0.0,
            name: path.display().to_string(),
            payload: raw,
        },
    )) {
        tacflow_io::Item::Frame(f) => Ok(f.image),
        tacflow_io::Item::Skipped { reason, .. } => anyhow::bail!("{reason}"),
        tacflow_io::Item::Gap { .. } => anyhow::bail!("{}: a file has no gaps", path.display()),
    }
}

/// What a run writes, in order: rows to stdout, notes to stderr.
enum Out {
    /// A JSON line or CSV row, without its newline.
    Row(String),
    /// A message for stderr.
    Note(String),
}

/// Writes one [`Out`].
fn write_out(out: &mut impl Write, o: Out) -> Result<()> {
    match o {
        Out::Row(r) => writeln!(out, "{r}")?,
        Out::Note(n) => eprintln!("{n}"),
    }
    Ok(())
}

/// What every sequence of a run shares.
struct Run<'a> {
    a: &'a FeaturesArgs,
    config: TrackerConfig,
    decode: DecodeOptions,
    /// The `--reference` image, decoded as the frames are.
    reference: Option<image::RgbImage>,
}

/// A sequence's tracker and mm scale, once the reference is known.
struct Calibrated {
    tracker: tacflow::MarkerTracker,
    scale: Option<SensorScale>,
}

impl Run<'_> {
    /// The sequence `frames` decoded on `decode_workers` threads (0: on the consumer's).
    fn open(&self, frames: &[PathBuf], decode_workers: usize) -> Result<tacflow_io::Source> {
        let (raw, decode, description) = self.open_raw(frames)?;
        Ok(tacflow_io::Source::spawn_with_workers(
            raw,
            decode,
            description,
            decode_workers,
        ))
    }

    /// The sequence `frames` as a source that consumers share, each decoding what it takes.
    fn open_shared(&self, frames: &[PathBuf]) -> Result<tacflow_io::SharedSource> {
        let (raw, decode, description) = self.open_raw(frames)?;
        Ok(tacflow_io::SharedSource::new(raw, decode, description)?)
    }

    fn open_raw(
        &self,
        frames: &[PathBuf],
    ) -> Result<(Box<dyn tacflow_io::RawSource>, DecodeOptions, String)> {
        let a = self.a;
        open_raw_source(
            frames,
            a.camera.as_deref(),
            a.reference.as_deref(),
            self.decode,
            a.preset.as_ref(),
            a.stdin_rgb,
            a.realtime,
        )
    }

    /// The next frame of `source`, with skipped frames and gaps reported through `emit` and
    /// counted in `lost` (skipped, gaps).
    fn next_frame(
        source: &mut dyn Iterator<Item = tacflow_io::Result<tacflow_io::Item>>,
        lost: &mut (u64, u64),
        emit: &mut dyn FnMut(Out) -> Result<()>,
    ) -> Result<Option<tacflow_io::Frame>> {
        loop {
            match source.next() {
                None => return Ok(None),
                Some(Err(e)) => return Err(e.into()),
                Some(Ok(tacflow_io::Item::Frame(f))) => return Ok(Some(f)),
                Some(Ok(item)) => {
                    match item {
                        tacflow_io::Item::Skipped { .. } => lost.0 += 1,
                        _ => lost.1 += 1,
                    }
                    if let Some(note) = loss_note(&item) {
                        emit(note)?;
                    }
                }
            }
        }
    }

    /// The tracker of a sequence: from `--reference`, else from the mean of its first
    /// `--reference-frames` frames, which are read into `pending` (they are frames too).
    fn calibrate(
        &self,
        source: &mut dyn Iterator<Item = tacflow_io::Result<tacflow_io::Item>>,
        description: &str,
        pending: &mut std::collections::VecDeque<tacflow_io::Frame>,
        lost: &mut (u64, u64),
        emit: &mut dyn FnMut(Out) -> Result<()>,
    ) -> Result<Calibrated> {
        let a = self.a;
        if let (Some(img), Some(path)) = (&self.reference, &a.reference) {
            return Ok(Calibrated {
                scale: a.scale.scale(img.width())?,
                tracker: crate::open_tracker(img, &path.display().to_string(), &self.config)?,
            });
        }
        while pending.len() < a.reference_frames as usize {
            match Self::next_frame(source, lost, emit)? {
                Some(f) => pending.push_back(f),
                None => anyhow::bail!(
                    "{} gave {} frame(s), fewer than the {} reference frame(s) needed",
                    description,
                    pending.len(),
                    a.reference_frames
                ),
            }
        }
        let imgs: Vec<&image::RgbImage> = pending.iter().map(|f| &f.image).collect();
        let reference = mean_image(&imgs);
        let reference_name = format!("the first {} frame(s) of {}", pending.len(), description);
        Ok(Calibrated {
            scale: a.scale.scale(reference.width())?,
            tracker: crate::open_tracker(&reference, &reference_name, &self.config)?,
        })
    }

    /// The row of one processed frame.
    fn row(
        &self,
        frame: &tacflow_io::Frame,
        result: &TactileFrame,
        scale: Option<&SensorScale>,
    ) -> String {
        let latency_ms = (tacflow_io::monotonic_s() - frame.received_s) * 1e3;
        let mut v = frame_json(
            std::path::Path::new(&frame.name),
            result,
            self.a.markers,
            scale,
        );
        set_source_fields(&mut v, frame, latency_ms);
        match self.a.format {
            OutputFormat::Json => v.to_string(),
            OutputFormat::Csv => CSV_COLUMNS
                .iter()
                .map(|(_, p)| csv_cell(v.pointer(p)))
                .collect::<Vec<_>>()
                .join(","),
        }
    }

    /// The closing note of a sequence that lost frames.
    fn lost_note(lost: (u64, u64), description: &str) -> Option<Out> {
        (lost.0 > 0 || lost.1 > 0).then(|| {
            Out::Note(format!(
                "tacflow: {} frame(s) skipped, {} gap(s) in {}",
                lost.0, lost.1, description
            ))
        })
    }

    /// One sequence, frame after frame, on this thread.
    fn sequence(
        &self,
        frames: &[PathBuf],
        decode_workers: usize,
        emit: &mut dyn FnMut(Out) -> Result<()>,
    ) -> Result<()> {
        let mut source = self.open(frames, decode_workers)?;
        let mut pending = std::collections::VecDeque::new();
        let mut lost = (0, 0);
        let description = source.description().to_string();
        let Calibrated {
            mut tracker, scale, ..
        } = self.calibrate(&mut source, &description, &mut pending, &mut lost, emit)?;
        let mut result = TactileFrame::default();
        loop {
            let frame = match pending.pop_front() {
                Some(f) => f,
                None => match Self::next_frame(&mut source, &mut lost, emit)? {
                    Some(f) => f,
                    None => break,
                },
            };
            tracker
                .process_into(
                    frame.image.width(),
                    frame.image.height(),
                    frame.image.as_raw(),
                    &mut result,
                )
                .with_context(|| format!("processing {}", frame.name))?;
            emit(Out::Row(self.row(&frame, &result, scale.as_ref())))?;
        }
        if let Some(note) = Self::lost_note(lost, &description) {
            emit(note)?;
        }
        Ok(())
    }

    /// One sequence with --no-tracking: every frame is matched against the reference alone,
    /// so `jobs` trackers take frames in turn from the shared source, each decoding the frame
    /// it takes on its own thread (where it then tracks it); rows are written in stream order.
    fn untracked_frames(
        &self,
        frames: &[PathBuf],
        jobs: usize,
        out: &mut impl Write,
    ) -> Result<()> {
        use std::sync::{mpsc, Mutex};
        use tacflow_io::Shared;
        let source = self.open_shared(frames)?;
        let description = source.description().to_string();
        let mut pending = std::collections::VecDeque::new();
        // Calibration's own count is not used: the shared source counts every loss, those
        // before the reference frames included, for the closing note.
        let mut lost = (0, 0);
        let mut calibration_decoder = source.decoder();
        // Calibration stops before the end (or fails there: too few reference frames), so
        // the end is never one of these items.
        let mut items = std::iter::from_fn(|| match source.next(&mut calibration_decoder)? {
            Shared::Item { item, .. } => Some(item),
            Shared::End { .. } => None,
        });
        // Before any row: notes are written as they come.
        let Calibrated { tracker, scale } = self.calibrate(
            &mut items,
            &description,
            &mut pending,
            &mut lost,
            &mut |o| write_out(&mut *out, o),
        )?;
        // The other jobs' trackers take the first one's calibration: the reference is not
        // calibrated again, once a job, on this thread while the jobs wait.
        let mut trackers = Vec::with_capacity(jobs);
        for _ in 1..jobs {
            trackers.push(
                tracker
                    .with_same_calibration(&self.config)
                    .context("opening a tracker of the reference's calibration")?,
            );
        }
        trackers.push(tracker);
        // Output events by their place (`at`): the reference frames' rows first, then one event
        // (a row, a note or an error) per stream item, then the closing note.
        let first = pending.len() as u64;
        let taken = source.position();
        let place = |position: u64| first + position - taken;
        let (done_tx, done_rx) = mpsc::channel::<Vec<(u64, Result<Out>)>>();
        let pending = Mutex::new(pending.into_iter().enumerate());
        std::thread::scope(|s| -> Result<()> {
            for mut tracker in trackers {
                let (done_tx, pending, source) = (done_tx.clone(), &pending, &source);
                let (scale, description) = (scale.as_ref(), &description);
                s.spawn(move || {
                    let mut result = TactileFrame::default();
                    let mut decoder = source.decoder();
                    // Events go to the writer in batches; the last one when the stream ends.
                    let mut batch = Vec::with_capacity(WRITER_BATCH);
                    let hand_over = |batch: &mut Vec<_>, event| {
                        batch.push(event);
                        batch.len() < WRITER_BATCH
                            || done_tx
                                .send(std::mem::replace(batch, Vec::with_capacity(WRITER_BATCH)))
                                .is_ok()
                    };
                    loop {
                        // The reference frames first, then the shared source's.
                        let next = pending.lock().ok().and_then(|mut p| p.next());
                        let (at, index, frame) = match next {
                            Some((k, frame)) => (k as u64, k as u64, frame),
                            None => match Self::take_shared(source, &mut decoder, description) {
                                Some(Taken::Frame {
                                    position,
                                    index,
                                    frame,
                                }) => (place(position), index, frame),
                                // A note, the closing note or a read error: the stream
                                // gives nothing after the last two.
                                Some(Taken::Event { position, event }) => {
                                    if !hand_over(&mut batch, (place(position), event)) {
                                        return;
                                    }
                                    continue;
                                }
                                None => {
                                    let _ = done_tx.send(batch);
                                    return;
                                }
                            },
                        };
                        let r = tracker
                            .process_into(
                                frame.image.width(),
                                frame.image.height(),
                                frame.image.as_raw(),
                                &mut result,
                            )
                            .with_context(|| format!("processing {}", frame.name))
                            .map(|()| {
                                // The frame's place in the sequence, as one tracker counts.
                                result.index = index;
                                Out::Row(self.row(&frame, &result, scale))
                            });
                        if !hand_over(&mut batch, (at, r)) {
                            return;
                        }
                    }
                });
            }
            drop(done_tx);
            // The writer: events in stream order.
            let mut waiting = std::collections::BTreeMap::new();
            let mut next = 0u64;
            for (at, item) in done_rx.into_iter().flatten() {
                waiting.insert(at, item);
                while let Some(item) = waiting.remove(&next) {
                    write_out(out, item?)?;
                    next += 1;
                }
            }
            Ok(())
        })
    }

    /// What an untracked job takes next from the shared source; None when it has ended.
    fn take_shared(
        source: &tacflow_io::SharedSource,
        decoder: &mut tacflow_io::SharedDecoder,
        description: &str,
    ) -> Option<Taken> {
        match source.next(decoder)? {
            tacflow_io::Shared::End {
                position,
                skipped,
                gaps,
            } => Self::lost_note((skipped, gaps), description).map(|note| Taken::Event {
                position,
                event: Ok(note),
            }),
            tacflow_io::Shared::Item {
                position,
                frames_before,
                item,
            } => Some(match item {
                Ok(tacflow_io::Item::Frame(frame)) => Taken::Frame {
                    position,
                    index: frames_before,
                    frame,
                },
                Ok(item) => Taken::Event {
                    position,
                    event: loss_note(&item)
                        .ok_or_else(|| anyhow::anyhow!("an item without a note")),
                },
                Err(e) => Taken::Event {
                    position,
                    event: Err(e.into()),
                },
            }),
        }
    }

    /// Several sequences, `jobs` at a time; rows sequence by sequence in argument order.
    fn sequences(&self, seqs: &[Vec<PathBuf>], jobs: usize, out: &mut impl Write) -> Result<()> {
        use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
        use std::sync::mpsc;
        type Batch = Vec<Result<Out>>;
        let (txs, rxs): (Vec<_>, Vec<_>) = seqs.iter().map(|_| mpsc::channel::<Batch>()).unzip();
        let txs: Vec<std::sync::Mutex<Option<mpsc::Sender<Batch>>>> = txs
            .into_iter()
            .map(|t| std::sync::Mutex::new(Some(t)))
            .collect();
        let next = AtomicUsize::new(0);
        let abort = AtomicBool::new(false);
        std::thread::scope(|s| -> Result<()> {
            for _ in 0..jobs.min(seqs.len()) {
                s.spawn(|| loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    if i >= seqs.len() || abort.load(Ordering::SeqCst) {
                        return;
                    }
                    let Some(tx) = txs[i].lock().ok().and_then(|mut t| t.take()) else {
                        return;
                    };
                    // Each job decodes its own frames: the jobs already fill the cores. Its
                    // rows go to the writer in batches, the last when the sequence ends; a
                    // stream on stdin (perhaps a live one) hands each row over as it comes.
                    let size = if seqs[i].iter().any(|p| p.as_os_str() == "-") {
                        1
                    } else {
                        WRITER_BATCH
                    };
                    let mut batch = Vec::with_capacity(size);
                    let r = self.sequence(&seqs[i], INLINE_DECODE, &mut |o| {
                        batch.push(Ok(o));
                        if batch.len() < size {
                            return Ok(());
                        }
                        let full = std::mem::replace(&mut batch, Vec::with_capacity(size));
                        tx.send(full).map_err(|_| anyhow::anyhow!("output closed"))
                    });
                    if let Err(e) = r {
                        batch.push(Err(e));
                    }
                    let _ = tx.send(batch);
                });
            }
            let result = (|| -> Result<()> {
                for rx in rxs {
                    for item in rx.into_iter().flatten() {
                        write_out(out, item?)?;
                    }
                }
                Ok(())
            })();
            if result.is_err() {
                abort.store(true, Ordering::SeqCst);
            }
            result
        })
    }
}

/// Events a job hands the writer thread at once (`--jobs` over files and recordings). Each
/// hand-over can wake the writer, which then takes a core from a job for a moment: one a frame
/// cost an untracked two-job run about 5 % of its time in the scheduler (`perf record`: futex
/// wake-ups and task switches; 0.08 s of system time against 0.01 s), 32 cut the wake-ups
/// 32-fold. The rows of files and recordings wait for the writer's order anyway; a camera is
/// one job and never batched, and stdin's rows go over one at a time.
const WRITER_BATCH: usize = 32;

/// What an untracked job takes from the shared source.
enum Taken {
    /// A frame to track: its stream position and its index in the sequence.
    Frame {
        position: u64,
        index: u64,
        frame: tacflow_io::Frame,
    },
    /// What to write at a stream position instead of a row: a loss note, the closing note, or
    /// a read error.
    Event { position: u64, event: Result<Out> },
}

/// The note of a skipped frame or a gap; None for a frame (it is a row).
fn loss_note(item: &tacflow_io::Item) -> Option<Out> {
    match item {
        tacflow_io::Item::Skipped { sequence, reason } => Some(Out::Note(format!(
            "tacflow: frame {sequence} skipped: {reason}"
        ))),
        tacflow_io::Item::Gap { gap_s, reason } => Some(Out::Note(format!(
            "tacflow: no frames for {gap_s:.2} s: {reason}"
        ))),
        tacflow_io::Item::Frame(_) => None,
    }
}

/// Decode workers that mean "decode on the job's own thread" (a camera still gets its worker,
/// which keeps the newest frame).
const INLINE_DECODE: usize = 0;

/// The sequences of a run: image arguments together are one (unless --per-source); each
/// video, stream or recording is one.
fn split_sequences(a: &FeaturesArgs) -> Vec<Vec<PathBuf>> {
    let all_images = a
        .frames
        .iter()
        .all(|p| tacflow_io::path_kind(p) == tacflow_io::PathKind::Images);
    if a.camera.is_some() || (all_images && !a.per_source) {
        vec![a.frames.clone()]
    } else {
        a.frames.iter().map(|p| vec![p.clone()]).collect()
    }
}

pub fn run(a: FeaturesArgs) -> Result<ExitCode> {
    a.scale.validate()?;
    let config = TrackerConfig {
        backend: a.backend.choice(),
        track_sequence: !a.no_tracking,
        ..TrackerConfig::default()
    };
    let decode = decode_options(a.dct_scale, a.preset.as_ref());
    let jobs = match a.jobs {
        Some(n) => n as usize,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let reference = match &a.reference {
        Some(path) => Some(load_reference(path, decode)?),
        None => None,
    };
    let seqs = split_sequences(&a);
    let live = a.camera.is_some() || a.frames.iter().any(|p| p.as_os_str() == "-");
    let run = Run {
        a: &a,
        config,
        decode,
        reference,
    };
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    if a.format == OutputFormat::Csv {
        let names: Vec<&str> = CSV_COLUMNS.iter().map(|(n, _)| *n).collect();
        writeln!(out, "{}", names.join(","))?;
    }
    if seqs.len() > 1 && jobs > 1 {
        run.sequences(&seqs, jobs, &mut out)?;
    } else if seqs.len() == 1 && a.no_tracking && jobs > 1 && !live {
        run.untracked_frames(&seqs[0], jobs, &mut out)?;
    } else {
        // One job: everything on this thread; more: decoding ahead on `jobs` workers.
        let decode_workers = if jobs == 1 {
            INLINE_DECODE
        } else {
            jobs.min(tacflow_io::source::MAX_DECODE_WORKERS)
        };
        for seq in &seqs {
            run.sequence(seq, decode_workers, &mut |o| {
                let row = matches!(o, Out::Row(_));
                write_out(&mut out, o)?;
                // A camera's rows go out as they come.
                if live && row {
                    out.flush()?;
                }
                Ok(())
            })?;
        }
    }
    out.flush()?;
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_columns_cover_every_field_of_the_json_object() {
        let f = TactileFrame {
            mean_displacement_px: Some([1.5, -2.0]),
            curl: Some(0.25),
            ..TactileFrame::default()
        };
        let scale = SensorScale::new(0.1).unwrap();
        let v = frame_json(std::path::Path::new("a,b.png"), &f, false, Some(&scale));
        let obj = v.as_object().unwrap();
        for key in obj.keys() {
            assert!(
                CSV_COLUMNS
                    .iter()
                    .any(|(_, p)| p[1..].split('/').next() == Some(key)),
                "{key} has no CSV column"
            );
        }
        for (name, ptr) in CSV_COLUMNS {
            assert!(
                v.pointer(ptr).is_some(),
                "{name}: {ptr} is not in the object"
            );
        }
        assert_eq!(csv_cell(v.pointer("/frame")), "\"a,b.png\"");
        assert_eq!(csv_cell(v.pointer("/mean_displacement_px/1")), "-2.0");
        assert_eq!(csv_cell(v.pointer("/divergence")), "");
        assert!((v["mean_displacement_mm"][1].as_f64().unwrap() + 0.2).abs() < 1e-6);
        let unscaled = frame_json(std::path::Path::new("a.png"), &f, false, None);
        assert!(unscaled["mean_displacement_mm"].is_null() && unscaled["mm_per_px"].is_null());
    }
}
