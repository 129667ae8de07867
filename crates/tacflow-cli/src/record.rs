//! `tacflow record`: an MJPEG AVI plus its timestamps per camera, or one ROS 2 MCAP file of
//! every camera (`--out NAME.mcap`), from cameras or any other source. Several cameras are
//! recorded at once, each on its own thread, with timestamps on one clock, so that their
//! replays can be paired by capture time (`tacflow live`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Mutex;

use anyhow::{ensure, Context, Result};
use clap::Args;
use tacflow_io::mcap::{is_mcap, McapRecorder};
use tacflow_io::recording::{sidecar_path, Recorder};
use tacflow_io::Item;
use tacflow_run::{loss_note, SourceSpec};

#[derive(Debug, Args)]
pub struct RecordArgs {
    /// What to record: a video, stream or images (as `features` takes them).
    #[arg(required_unless_present = "camera", conflicts_with = "camera")]
    source: Vec<PathBuf>,
    /// A camera (as `features --camera`); repeat for several cameras, recorded at once to
    /// `cam0.avi`, `cam1.avi`, ... (an existing file or folder stands in for a camera).
    #[arg(long)]
    camera: Vec<String>,
    /// Folder for `camN.avi` and `camN.timestamps.csv` (created; existing files are never
    /// overwritten), or a `.mcap` file: one ROS 2 MCAP recording of every camera, its JPEG
    /// frames unchanged as `sensor_msgs/msg/CompressedImage` on
    /// `/tacflow/camN/image/compressed` (never overwritten either).
    #[arg(long)]
    out: PathBuf,
    /// Also track each camera's frames (its first frame the reference, as `tacflow features`
    /// does) and record their `tacflow_msgs/msg/TactileFeatures` on `/tacflow/camN/features`
    /// (MCAP only).
    #[arg(long)]
    features: bool,
    /// Stop after this many frames per camera, at least 1 (a camera records until interrupted
    /// otherwise).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    frames: Option<u64>,
    /// Frame rate of image files, frames/s: frame k is stamped k / FPS s and the AVI states
    /// this rate (images carry no capture time). Videos, recordings and cameras keep their own
    /// rate and times.
    #[arg(long, value_parser = parse_fps)]
    fps: Option<f64>,
}

/// Frame rate of image files recorded without `--fps`, frames/s: the GelSight Mini's (and the
/// shared samples') 25 frames/s.
const DEFAULT_IMAGE_FPS: f64 = 25.0;

/// A frame rate: finite and > 0, at most [`MAX_FPS`].
fn parse_fps(s: &str) -> std::result::Result<f64, String> {
    match s.parse::<f64>() {
        Ok(f) if f.is_finite() && f > 0.0 && f <= MAX_FPS => Ok(f),
        _ => Err(format!(
            "a frame rate in frames/s, > 0 and at most {MAX_FPS}, not {s:?}"
        )),
    }
}

/// Highest `--fps`: the AVI header states the rate as whole microseconds per frame.
const MAX_FPS: f64 = 1e6;

/// JPEG quality for frames that arrive as pixels (image files, ffmpeg): MJPEG sources are
/// copied unchanged and never re-encoded.
const REENCODE_QUALITY: u8 = 95;

/// What one camera's recording did.
struct Recorded {
    frames: u64,
    skipped: u64,
    description: String,
    path: PathBuf,
}

pub fn run(a: RecordArgs) -> Result<ExitCode> {
    // Ctrl-C and SIGTERM stop each camera after the frame in hand; its file is finished.
    crate::signals::stop_cleanly();
    let sources: Vec<SourceSpec> = if a.camera.is_empty() {
        vec![SourceSpec::paths(a.source.iter().cloned())]
    } else {
        a.camera.iter().map(|c| SourceSpec::camera(c)).collect()
    };
    for s in &sources {
        s.validate()?;
    }
    let images = sources.len() == 1 && sources[0].is_images();
    ensure!(
        a.fps.is_none() || images,
        "--fps is the rate of image files; videos, recordings and cameras keep their own"
    );
    let image_fps = images.then(|| a.fps.unwrap_or(DEFAULT_IMAGE_FPS));
    if is_mcap(&a.out) {
        return run_mcap(&a, sources, image_fps);
    }
    ensure!(
        !a.features,
        "--features records into MCAP only (--out NAME.mcap)"
    );
    let paths: Vec<PathBuf> = (0..sources.len())
        .map(|i| a.out.join(format!("cam{i}.avi")))
        .collect();
    // Refuse before any camera starts, rather than after one has recorded.
    for p in &paths {
        for q in [p.clone(), sidecar_path(p)] {
            ensure!(
                !q.exists(),
                "{} exists; recordings are never overwritten",
                q.display()
            );
        }
    }
    let created = !a.out.exists();
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let opened = match open_all(sources) {
        Ok(o) => o,
        Err(e) => {
            // Leave no empty folder behind a refused source (remove_dir keeps a non-empty one).
            if created {
                let _ = std::fs::remove_dir(&a.out);
            }
            return Err(e.into());
        }
    };
    let max = a.frames;
    let results: Vec<Result<Recorded>> = std::thread::scope(|scope| {
        let handles: Vec<_> = opened
            .into_iter()
            .zip(&paths)
            .map(|(source, path)| {
                scope.spawn(move || {
                    let mut sink = AviSink {
                        path,
                        fps: image_fps.or(source.fps()).unwrap_or(DEFAULT_IMAGE_FPS),
                        rec: None,
                    };
                    let r = record_one(source, &mut sink, max, image_fps);
                    match sink.rec {
                        Some(rec) => rec.finish()?,
                        None if r.is_ok() => anyhow::bail!("no frame was recorded"),
                        None => {}
                    }
                    r.map(|r| Recorded {
                        path: path.to_path_buf(),
                        ..r
                    })
                })
            })
            .collect();
        join_all(handles)
    });
    report(results)
}

/// Opens each source keeping its JPEG bytes.
fn open_all(
    sources: Vec<SourceSpec>,
) -> std::result::Result<Vec<tacflow_io::Source>, tacflow_run::RunError> {
    sources
        .into_iter()
        .map(|s| {
            SourceSpec {
                keep_jpeg: true,
                ..s
            }
            .open()
        })
        .collect()
}

fn join_all(
    handles: Vec<std::thread::ScopedJoinHandle<'_, Result<Recorded>>>,
) -> Vec<Result<Recorded>> {
    handles
        .into_iter()
        .map(|h| {
            h.join()
                .unwrap_or_else(|_| Err(anyhow::anyhow!("a recording thread panicked")))
        })
        .collect()
}

/// Says what each camera's recording did; the first error is the command's.
fn report(results: Vec<Result<Recorded>>) -> Result<ExitCode> {
    let mut first_error = None;
    for r in results {
        match r {
            Ok(r) => eprintln!(
                "tacflow: recorded {} frame(s) of {} to {} ({} skipped)",
                r.frames,
                r.description,
                r.path.display(),
                r.skipped
            ),
            Err(e) => {
                eprintln!("tacflow: error: {}", tacflow_run::error_chain(e.as_ref()));
                first_error.get_or_insert(e);
            }
        }
    }
    match first_error {
        Some(e) => Err(e),
        None => Ok(ExitCode::SUCCESS),
    }
}

/// Where one camera's frames go.
trait Sink {
    /// Appends a frame and its JPEG bytes.
    fn frame(&mut self, f: &tacflow_io::Frame, jpeg: &[u8]) -> Result<()>;
}

/// An MJPEG AVI and its sidecar, created at the first frame (its size).
struct AviSink<'a> {
    path: &'a Path,
    fps: f64,
    rec: Option<Recorder>,
}

impl Sink for AviSink<'_> {
    fn frame(&mut self, f: &tacflow_io::Frame, jpeg: &[u8]) -> Result<()> {
        if self.rec.is_none() {
            self.rec = Some(Recorder::create(
                self.path,
                f.image.width(),
                f.image.height(),
                self.fps,
            )?);
        }
        let rec = self.rec.as_mut().expect("created above");
        rec.write(f, Some(jpeg))?;
        Ok(())
    }
}

/// One camera of a shared MCAP recording, and its tracker when features are recorded.
struct McapSink<'a> {
    rec: &'a Mutex<McapRecorder>,
    camera: usize,
    name: String,
    tracker: Option<Option<tacflow::MarkerTracker>>,
}

impl Sink for McapSink<'_> {
    fn frame(&mut self, f: &tacflow_io::Frame, jpeg: &[u8]) -> Result<()> {
        let features = match &mut self.tracker {
            None => None,
            Some(tracker) => {
                if tracker.is_none() {
                    // The first frame is the reference, as `tacflow features` takes it.
                    *tracker = Some(tacflow_run::open_tracker(
                        &f.image,
                        &f.info.name,
                        &tacflow::TrackerConfig::default(),
                    )?);
                }
                let t = tracker.as_mut().expect("made above");
                let frame = t
                    .process(&f.image)
                    .with_context(|| format!("tracking {}", f.info.name))?;
                let record = tacflow_run::row::record(&f.info, &frame, false, None);
                Some(tacflow_msgs::features_of_record(&record, &self.name))
            }
        };
        let mut rec = self
            .rec
            .lock()
            .map_err(|_| anyhow::anyhow!("another camera's recording thread panicked"))?;
        rec.write_frame(self.camera, f, jpeg)?;
        if let Some(m) = features {
            rec.write_features(self.camera, &m)?;
        }
        Ok(())
    }
}

/// Records every camera into one MCAP file, `a.out`.
fn run_mcap(a: &RecordArgs, sources: Vec<SourceSpec>, image_fps: Option<f64>) -> Result<ExitCode> {
    ensure!(
        !a.out.exists(),
        "{} exists; recordings are never overwritten",
        a.out.display()
    );
    let names: Vec<String> = (0..sources.len()).map(|i| format!("cam{i}")).collect();
    let opened = open_all(sources)?;
    let rec = Mutex::new(McapRecorder::create(&a.out, &names, a.features)?);
    let max = a.frames;
    let results: Vec<Result<Recorded>> = std::thread::scope(|scope| {
        let handles: Vec<_> = opened
            .into_iter()
            .zip(&names)
            .enumerate()
            .map(|(camera, (source, name))| {
                let rec = &rec;
                let features = a.features;
                scope.spawn(move || {
                    let mut sink = McapSink {
                        rec,
                        camera,
                        name: name.clone(),
                        tracker: features.then_some(None),
                    };
                    record_one(source, &mut sink, max, image_fps)
                })
            })
            .collect();
        join_all(handles)
    });
    let rec = rec
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a recording thread panicked"))?;
    let written: u64 = (0..names.len()).map(|c| rec.frames(c)).sum();
    if written == 0 {
        drop(rec);
        // Leave no empty recording behind a source that gave nothing.
        let _ = std::fs::remove_file(&a.out);
    } else {
        rec.finish()?;
    }
    report(
        results
            .into_iter()
            .map(|r| {
                r.map(|r| Recorded {
                    path: a.out.clone(),
                    ..r
                })
            })
            .collect(),
    )
}

/// Records `source` into `sink` until it ends or `max` frames. `image_fps`: the source is
/// image files, stamped at this rate (frames/s) instead of their read times.
fn record_one(
    source: tacflow_io::Source,
    sink: &mut dyn Sink,
    max: Option<u64>,
    image_fps: Option<f64>,
) -> Result<Recorded> {
    let description = source.description().to_string();
    let (mut n, mut skipped) = (0u64, 0u64);
    for note in source.notes() {
        eprintln!("tacflow: {description}: {note}");
    }
    for item in source {
        match item.with_context(|| description.clone())? {
            Item::Frame(mut f) => {
                if let Some(rate) = image_fps {
                    // The frame's index in the recording (a skipped file leaves a hole).
                    f.info.timestamp_s = f.info.sequence as f64 / rate;
                }
                let encoded = match f.jpeg {
                    Some(_) => None,
                    None => {
                        let mut buf = Vec::new();
                        image::codecs::jpeg::JpegEncoder::new_with_quality(
                            &mut buf,
                            REENCODE_QUALITY,
                        )
                        .encode_image(&f.image)
                        .context("encoding a frame as JPEG")?;
                        Some(buf)
                    }
                };
                let jpeg = f
                    .jpeg
                    .as_deref()
                    .or(encoded.as_deref())
                    .expect("one of them");
                sink.frame(&f, jpeg)?;
                n += 1;
                if max.is_some_and(|max| n >= max) {
                    break;
                }
                if crate::signals::stopped() {
                    eprintln!("tacflow: {description}: stopped by a signal after {n} frame(s)");
                    break;
                }
            }
            loss => {
                skipped += u64::from(matches!(loss, Item::Skipped { .. }));
                if let Some(note) = loss_note(&loss) {
                    eprintln!("tacflow: {description}: {note}");
                }
            }
        }
    }
    anyhow::ensure!(n > 0, "{description} gave no frame to record");
    Ok(Recorded {
        frames: n,
        skipped,
        description,
        path: PathBuf::new(),
    })
}
