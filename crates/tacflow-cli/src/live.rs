//! `tacflow live`: features of one or two sensors as JSON lines, as the frames come.
//!
//! Each sensor is read (decoded on its source's worker) and tracked on its own thread; the
//! main thread pairs the two streams by nearest capture timestamp, computes Diff and writes one
//! line per frame of sensor 1. Every queue on the way is bounded: a slow consumer makes a
//! camera's source drop its oldest frame (counted in `dropped_before`), never a backlog.

use std::collections::VecDeque;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender};
use std::time::Duration;

use anyhow::{bail, ensure, Context, Result};
use clap::Args;
use image::RgbImage;
use serde_json::{json, Value};
use tacflow::{pair_features, FeatureRecord, TactileFrame, TrackerConfig};
use tacflow_annotate::{AnnotateStyle, Annotator, SensorView};
use tacflow_io::{avi::AviWriter, Item, SourceArg};
use tacflow_run::reference::{acquire, load_reference_file, Reference, ReferenceSource};
use tacflow_run::{loss_note, Losses, RunError};

use crate::args::{DecodeArgs, TrackArgs};

#[derive(Debug, Args)]
pub struct LiveArgs {
    /// Sensor 1 (left): a camera (/dev/videoN, videoN, a /dev/v4l/by-id name or part of one,
    /// `gelsight-mini` or `gelsight-mini=DEVICE`), or a file source (a recording, video, folder
    /// or pattern: an existing file or folder is read as a file) which, with --realtime, stands
    /// in for a camera.
    #[arg(long, value_name = "DEV")]
    camera: String,
    /// Sensor 2 (right), as --camera: its frames are paired with sensor 1's by nearest capture
    /// time and Diff is computed.
    #[arg(long, value_name = "DEV")]
    camera2: Option<String>,
    /// Reference (no-contact) image of sensor 1; without it the mean of its first
    /// --reference-frames frames.
    #[arg(long)]
    reference: Option<PathBuf>,
    /// Reference image of sensor 2.
    #[arg(long, requires = "camera2")]
    reference2: Option<PathBuf>,
    /// Average the first N frames of a sensor into its reference (when no reference file).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    reference_frames: u32,
    #[command(flatten)]
    decode: DecodeArgs,
    /// Do not mirror sensor 2: by default it faces sensor 1, so its x axis (and curl) is
    /// mirrored into sensor 1's frame for the pair features. Diff is unaffected.
    #[arg(long, requires = "camera2")]
    no_mirror: bool,
    /// Frames paired further apart than this, ms, give no pair features (flag `skew_exceeded`).
    /// The default is half a frame period of a 25 frames/s sensor.
    #[arg(long, default_value_t = 20.0)]
    max_skew_ms: f64,
    /// Write the annotated frames: an MJPEG AVI when the name ends in `.avi`, else a folder of
    /// PNGs (`frame_SEQUENCE.png`, SEQUENCE of sensor 1).
    #[arg(long, value_name = "PATH")]
    annotate_out: Option<PathBuf>,
    /// Write over an existing --annotate-out AVI, or into a non-empty folder.
    #[arg(long)]
    force: bool,
    /// Stop after this many lines (a camera runs until interrupted otherwise).
    #[arg(long)]
    frames: Option<u64>,
    /// Add the per-marker list to every sensor's object.
    #[arg(long)]
    markers: bool,
    #[command(flatten)]
    track: TrackArgs,
}

/// How long the pairing waits for sensor 2 on a live source before pairing sensor 1's frame
/// with what it has (a camera that stopped must not stall sensor 1): ten 25 frames/s periods.
const LIVE_PAIR_WAIT: Duration = Duration::from_millis(400);

/// Tracked frames waiting between a sensor's thread and the pairing. Two let tracking of the
/// next frame overlap pairing of this one; more would only add latency.
const SENSOR_QUEUE: usize = 2;

/// Frame rate written into an annotated AVI when the source states none, frames/s (the
/// GelSight Mini's).
const DEFAULT_FPS: f64 = 25.0;

/// JPEG quality of annotated frames in an AVI (drawn lines and text stay sharp).
const ANNOTATED_JPEG_QUALITY: u8 = 90;

/// One tracked frame of one sensor.
struct Tracked {
    frame: tacflow_io::Frame,
    result: TactileFrame,
    /// Capture (receipt for files) to features, ms.
    latency_ms: f64,
}

/// What a sensor's thread sends.
enum Msg {
    Frame(Box<Tracked>),
    /// A skipped frame or a gap, already worded for stderr.
    Note {
        skipped: bool,
        text: String,
    },
    Failed(anyhow::Error),
}

/// One sensor's stream, as the pairing sees it.
struct Sensor {
    rx: Receiver<Msg>,
    live: bool,
    /// Nominal frame rate, frames/s, when the source states one.
    fps: Option<f64>,
    ended: bool,
    description: String,
    skipped: u64,
    gaps: u64,
}

impl Sensor {
    /// The next tracked frame; `Ok(None)` at the end (or, with `wait`, when none came in time).
    fn next(&mut self, label: &str, wait: Option<Duration>) -> Result<Option<Box<Tracked>>> {
        loop {
            if self.ended {
                return Ok(None);
            }
            let msg = match wait {
                None => self.rx.recv().ok(),
                Some(d) => match self.rx.recv_timeout(d) {
                    Ok(m) => Some(m),
                    Err(RecvTimeoutError::Timeout) => return Ok(None),
                    Err(RecvTimeoutError::Disconnected) => None,
                },
            };
            match msg {
                None => self.ended = true,
                Some(Msg::Frame(t)) => return Ok(Some(t)),
                Some(Msg::Note { skipped, text }) => {
                    if skipped {
                        self.skipped += 1;
                    } else {
                        self.gaps += 1;
                    }
                    eprintln!("tacflow: {label}: {text}");
                }
                Some(Msg::Failed(e)) => {
                    return Err(e.context(format!("{label} ({})", self.description)))
                }
            }
        }
    }
}

/// Opens one sensor and starts its thread: reference, tracker, then every frame tracked and
/// sent. The tracker lives on that thread.
fn start_sensor(
    spec: &str,
    reference: Option<&Path>,
    a: &LiveArgs,
    config: &TrackerConfig,
) -> Result<Sensor> {
    let mut source_spec = a.decode.spec(vec![SourceArg::camera_or_path(spec)]);
    source_spec.exclude = reference.map(Path::to_path_buf);
    let source = source_spec.open()?;
    let decode = source_spec.decode_options();
    let reference = reference
        .map(|p| load_reference_file(p, decode).with_context(|| format!("reading {}", p.display())))
        .transpose()?;
    let (tx, rx) = sync_channel(SENSOR_QUEUE);
    let live = source.is_live();
    let fps = source.fps();
    let description = source.description().to_string();
    let config = config.clone();
    let reference_frames = a.reference_frames;
    std::thread::Builder::new()
        .name(format!("tacflow live {spec}"))
        .spawn(move || {
            if let Err(e) = sensor_loop(source, reference, reference_frames, &config, &tx) {
                let _ = tx.send(Msg::Failed(e));
            }
        })
        .context("starting a sensor thread")?;
    Ok(Sensor {
        rx,
        live,
        fps,
        ended: false,
        description,
        skipped: 0,
        gaps: 0,
    })
}

/// A sensor thread's body; returns when the source ends or the pairing has gone.
fn sensor_loop(
    mut source: tacflow_io::Source,
    reference: Option<RgbImage>,
    reference_frames: u32,
    config: &TrackerConfig,
    tx: &SyncSender<Msg>,
) -> Result<()> {
    let reference = match reference {
        Some(image) => ReferenceSource::Image {
            image,
            name: "the reference".into(),
        },
        None => ReferenceSource::FirstFrames(reference_frames),
    };
    let description = source.description().to_string();
    // Each loss goes to the pairing as it comes; a pairing that has gone ends the thread.
    let gone = std::cell::Cell::new(false);
    let mut on_loss = |item: &Item| {
        let msg = Msg::Note {
            skipped: matches!(item, Item::Skipped { .. }),
            text: loss_note(item).unwrap_or_default(),
        };
        tx.send(msg).map_err(|_| {
            gone.set(true);
            RunError::Spec("the pairing has ended".into())
        })
    };
    for note in source.notes() {
        let text = note.clone();
        if tx
            .send(Msg::Note {
                skipped: false,
                text,
            })
            .is_err()
        {
            return Ok(());
        }
    }
    let mut losses = Losses::default();
    let Reference {
        image,
        name,
        mut frames,
        ..
    } = match acquire(
        &reference,
        &mut source,
        &description,
        &mut losses,
        &mut on_loss,
    ) {
        Ok(r) => r,
        Err(_) if gone.get() => return Ok(()),
        Err(e) => return Err(e.into()),
    };
    let mut tracker = crate::backend::open_tracker(&image, &name, config)?;
    loop {
        let frame = match frames.pop_front() {
            Some(f) => f,
            None => match losses.next_frame(&mut source, &mut on_loss) {
                Ok(Some(f)) => f,
                Ok(None) => break,
                Err(_) if gone.get() => return Ok(()),
                Err(e) => return Err(e.into()),
            },
        };
        let mut result = TactileFrame::default();
        let img = &frame.image;
        tracker
            .process_into(img.width(), img.height(), img.as_raw(), &mut result)
            .with_context(|| format!("processing {}", frame.info.name))?;
        let latency_ms = frame.info.latency_ms(tacflow_io::monotonic_s());
        let msg = Msg::Frame(Box::new(Tracked {
            frame,
            result,
            latency_ms,
        }));
        if tx.send(msg).is_err() {
            return Ok(());
        }
    }
    Ok(())
}

/// Chooses sensor 2's frame for a sensor-1 frame at `t1_s`: the nearer in capture time of the
/// last one at or before it and the first after it. Drops sensor-2 frames no later sensor-1
/// frame can pair with (the sensor-1 frames come in time order). Returns the index in `buf`.
fn nearest(buf: &mut VecDeque<Box<Tracked>>, t1_s: f64) -> Option<usize> {
    drop_unpairable(buf, t1_s);
    let dist = |i: usize| (buf[i].frame.info.timestamp_s - t1_s).abs();
    match buf.len() {
        0 => None,
        1 => Some(0),
        // Ties go to the earlier frame, which has already been captured.
        _ => Some(if dist(1) < dist(0) { 1 } else { 0 }),
    }
}

/// Drops the sensor-2 frames before `t1_s` that a later one at or before it replaces: none of
/// them can be the nearest to this or any later sensor-1 frame. Run as sensor 2 is read, it
/// keeps the buffer at a frame or two however far sensor 2's clock lags.
fn drop_unpairable(buf: &mut VecDeque<Box<Tracked>>, t1_s: f64) {
    while buf.len() >= 2 && buf[1].frame.info.timestamp_s <= t1_s {
        buf.pop_front();
    }
}

/// Whether `buf` holds a sensor-2 frame at or after `t1_s` (then the nearest is known).
fn brackets(buf: &VecDeque<Box<Tracked>>, t1_s: f64) -> bool {
    buf.back().is_some_and(|t| t.frame.info.timestamp_s >= t1_s)
}

/// Where annotated frames go.
enum AnnotatedOut {
    Folder(PathBuf),
    Avi(AnnotatedAvi),
}

/// An annotated AVI: written where it goes, readable at every frame; or, replacing a file
/// (`--force`), written beside it and renamed onto it when finished, so that the old file is
/// kept until the new one is whole.
struct AnnotatedAvi {
    dest: PathBuf,
    /// The temporary file of a replacement.
    replacing: Option<crate::signals::TempFile>,
    /// Frame rate, frames/s.
    fps: f64,
    /// The writer, once the first frame gives the size.
    writer: Option<AviWriter>,
}

impl AnnotatedOut {
    fn open(path: &Path, force: bool, fps: f64) -> Result<Self> {
        let is_avi = path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("avi"));
        if is_avi {
            let replacing = match path.exists() {
                true => {
                    ensure!(
                        force && path.is_file(),
                        "--annotate-out {} exists; use --force to replace it",
                        path.display()
                    );
                    let tmp = crate::signals::TempFile::beside(path);
                    // A temporary file of an earlier run of this process id is stale.
                    let _ = std::fs::remove_file(tmp.path());
                    Some(tmp)
                }
                false => None,
            };
            return Ok(Self::Avi(AnnotatedAvi {
                dest: path.to_path_buf(),
                replacing,
                fps,
                writer: None,
            }));
        }
        if path.exists() {
            ensure!(
                path.is_dir(),
                "--annotate-out {} exists and is not a folder",
                path.display()
            );
            let n = std::fs::read_dir(path)
                .with_context(|| format!("reading {}", path.display()))?
                .count();
            ensure!(
                n == 0 || force,
                "the folder {} is not empty ({n} entries); use --force to write into it",
                path.display()
            );
        } else {
            std::fs::create_dir_all(path)
                .with_context(|| format!("creating {}", path.display()))?;
        }
        Ok(Self::Folder(path.to_path_buf()))
    }

    fn push(&mut self, img: &RgbImage, sequence: u64) -> Result<()> {
        match self {
            Self::Folder(dir) => {
                let p = dir.join(format!("frame_{sequence:06}.png"));
                img.save(&p)
                    .with_context(|| format!("writing {}", p.display()))?;
            }
            Self::Avi(avi) => {
                if avi.writer.is_none() {
                    let path = avi
                        .replacing
                        .as_ref()
                        .map_or(avi.dest.as_path(), |t| t.path());
                    avi.writer = Some(AviWriter::create(path, img.width(), img.height(), avi.fps)?);
                }
                let mut jpeg = Vec::new();
                image::codecs::jpeg::JpegEncoder::new_with_quality(
                    &mut jpeg,
                    ANNOTATED_JPEG_QUALITY,
                )
                .encode_image(img)
                .context("encoding an annotated frame")?;
                avi.writer
                    .as_mut()
                    .expect("created above")
                    .write_jpeg(&jpeg)?;
            }
        }
        Ok(())
    }

    fn finish(self) -> Result<()> {
        let Self::Avi(avi) = self else {
            return Ok(());
        };
        let Some(w) = avi.writer else {
            return Ok(()); // no frame: nothing written, an old file kept
        };
        w.finish()?;
        if let Some(tmp) = &avi.replacing {
            std::fs::rename(tmp.path(), &avi.dest).with_context(|| {
                format!(
                    "renaming {} to {}",
                    tmp.path().display(),
                    avi.dest.display()
                )
            })?;
        }
        Ok(())
    }
}

/// One sensor's JSON object: the fields of `tacflow features`.
/// One sensor's part of an annotated pair picture.
fn view(t: &Tracked) -> SensorView<'_> {
    SensorView {
        image: &t.frame.image,
        frame: &t.result,
        name: &t.frame.info.name,
    }
}

fn sensor_json(t: &Tracked, markers: bool) -> Value {
    let record = FeatureRecord::of_frame(&t.frame.info, &t.result, markers, t.latency_ms);
    serde_json::to_value(record).unwrap_or(Value::Null)
}

pub fn run(a: LiveArgs) -> Result<ExitCode> {
    crate::signals::stop_cleanly();
    ensure!(
        a.max_skew_ms.is_finite() && a.max_skew_ms >= 0.0,
        "--max-skew-ms must be a non-negative number of ms, got {}",
        a.max_skew_ms
    );
    let config = a.track.config();
    let mut s1 = start_sensor(&a.camera, a.reference.as_deref(), &a, &config)?;
    let mut s2 = a
        .camera2
        .as_deref()
        .map(|c| start_sensor(c, a.reference2.as_deref(), &a, &config))
        .transpose()?;
    let mirror = !a.no_mirror;
    let annotator = Annotator::new(AnnotateStyle::default())?;
    let mut annotated = a
        .annotate_out
        .as_deref()
        .map(|p| AnnotatedOut::open(p, a.force, s1.fps.unwrap_or(DEFAULT_FPS)))
        .transpose()?;

    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let mut buf2: VecDeque<Box<Tracked>> = VecDeque::new();
    let mut lines = 0u64;
    let result = (|| -> Result<()> {
        // A signal (Ctrl-C, SIGTERM) ends the loop after the frame in hand.
        while a.frames.is_none_or(|n| lines < n) && !crate::signals::stopped() {
            let Some(t1) = s1.next("sensor 1", None)? else {
                break;
            };
            let t1_s = t1.frame.info.timestamp_s;
            let mut row = sensor_json(&t1, a.markers);
            let mut picture = None;
            if let Some(s2) = s2.as_mut() {
                // Read sensor 2 until one of its frames is at or after sensor 1's.
                while !brackets(&buf2, t1_s) {
                    let wait = s2.live.then_some(LIVE_PAIR_WAIT);
                    match s2.next("sensor 2", wait)? {
                        Some(t2) => {
                            buf2.push_back(t2);
                            drop_unpairable(&mut buf2, t1_s);
                        }
                        None => break,
                    }
                }
                let partner = nearest(&mut buf2, t1_s).map(|i| &buf2[i]);
                let skew_ms = partner.map(|t2| (t2.frame.info.timestamp_s - t1_s) * 1e3);
                let exceeded = skew_ms.is_none_or(|s| s.abs() > a.max_skew_ms);
                let pair = partner
                    .filter(|_| !exceeded)
                    .map(|t2| pair_features(&t1.result, &t2.result, mirror));
                let mut flags: Vec<&str> = Vec::new();
                if partner.is_none() {
                    flags.push("no_partner");
                } else if exceeded {
                    flags.push("skew_exceeded");
                }
                row = json!({
                    "left": row,
                    "right": partner.map_or(Value::Null, |t2| sensor_json(t2, a.markers)),
                    "pair": pair.map_or(Value::Null, |p| {
                        serde_json::to_value(p).unwrap_or(Value::Null)
                    }),
                    "skew_ms": skew_ms,
                    "mirror_right": mirror,
                    "flags": flags,
                });
                if annotated.is_some() {
                    picture = Some(match (partner, &pair) {
                        (Some(t2), Some(p)) => {
                            annotator.annotate_pair(view(&t1), view(t2), p, mirror)
                        }
                        (Some(t2), None) => annotator.annotate_pair(
                            view(&t1),
                            view(t2),
                            &Default::default(),
                            mirror,
                        ),
                        (None, _) => {
                            annotator.annotate(&t1.frame.image, &t1.result, &t1.frame.info.name)
                        }
                    });
                }
            } else if annotated.is_some() {
                picture =
                    Some(annotator.annotate(&t1.frame.image, &t1.result, &t1.frame.info.name));
            }
            writeln!(out, "{row}")?;
            out.flush()?;
            if let (Some(w), Some(img)) = (annotated.as_mut(), picture) {
                w.push(&img, t1.frame.info.sequence)?;
            }
            lines += 1;
        }
        Ok(())
    })();
    // Complete the AVI whether the run finished or stopped.
    let finished = annotated.map(AnnotatedOut::finish).transpose();
    result?;
    finished?;
    for (label, s) in std::iter::once(("sensor 1", &s1)).chain(s2.iter().map(|s| ("sensor 2", s))) {
        if s.skipped > 0 || s.gaps > 0 {
            eprintln!(
                "tacflow: {label}: {} frame(s) skipped, {} gap(s) in {}",
                s.skipped, s.gaps, s.description
            );
        }
    }
    if lines == 0 {
        bail!("{} gave no frame after its reference", s1.description);
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(t: f64) -> Box<Tracked> {
        Box::new(Tracked {
            frame: tacflow_io::Frame {
                info: tacflow::FrameInfo {
                    timestamp_s: t,
                    received_s: t,
                    ..tacflow::FrameInfo::default()
                },
                image: RgbImage::new(1, 1),
                jpeg: None,
            },
            result: TactileFrame::default(),
            latency_ms: 0.0,
        })
    }

    #[test]
    fn nearest_picks_the_closer_neighbour_and_keeps_frames_later_ones_need() {
        let mut buf: VecDeque<_> = [0.00, 0.033, 0.066, 0.1].into_iter().map(at).collect();
        assert!(brackets(&buf, 0.05));
        let i = nearest(&mut buf, 0.05).unwrap();
        assert_eq!(buf[i].frame.info.timestamp_s, 0.066);
        // 0.0 can pair with nothing later: gone. 0.033 stays (it is before 0.05).
        assert_eq!(buf.front().unwrap().frame.info.timestamp_s, 0.033);
        let i = nearest(&mut buf, 0.09).unwrap();
        assert_eq!(buf[i].frame.info.timestamp_s, 0.1);
        assert!(!brackets(&buf, 0.2));
        let i = nearest(&mut buf, 0.2).unwrap();
        assert_eq!(buf[i].frame.info.timestamp_s, 0.1);
        assert!(nearest(&mut VecDeque::new(), 0.0).is_none());
    }

    #[test]
    fn a_lagging_sensor_two_is_read_through_with_a_frame_or_two_kept() {
        // Sensor 2's clock 1000 s behind: every frame it has is before sensor 1's first. As
        // the pairing reads them, the buffer never holds more than two.
        let mut buf = VecDeque::new();
        let t1 = 1000.0;
        for k in 0..10_000 {
            buf.push_back(at(k as f64 * 0.04));
            drop_unpairable(&mut buf, t1);
            assert!(buf.len() <= 2, "{} frames held", buf.len());
        }
        let i = nearest(&mut buf, t1).unwrap();
        assert!((buf[i].frame.info.timestamp_s - 399.96).abs() < 1e-9);
    }
}
