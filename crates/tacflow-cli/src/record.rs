//! `tacflow record`: an MJPEG AVI plus its timestamps per camera, from cameras or any other
//! source. Several cameras are recorded at once, each on its own thread, with timestamps on one
//! clock, so that their replays can be paired by capture time (`tacflow live`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{ensure, Context, Result};
use clap::Args;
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
    /// overwritten).
    #[arg(long)]
    out: PathBuf,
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
    let opened: std::result::Result<Vec<tacflow_io::Source>, _> = sources
        .into_iter()
        .map(|s| {
            SourceSpec {
                keep_jpeg: true,
                ..s
            }
            .open()
        })
        .collect();
    let opened = match opened {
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
            .map(|(source, path)| scope.spawn(move || record_one(source, path, max, image_fps)))
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|_| Err(anyhow::anyhow!("a recording thread panicked")))
            })
            .collect()
    });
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

/// Records `source` to `path` (and its sidecar) until it ends or `max` frames. `image_fps`:
/// the source is image files, stamped at this rate (frames/s) instead of their read times.
fn record_one(
    source: tacflow_io::Source,
    path: &Path,
    max: Option<u64>,
    image_fps: Option<f64>,
) -> Result<Recorded> {
    let fps = image_fps.or(source.fps()).unwrap_or(DEFAULT_IMAGE_FPS);
    let description = source.description().to_string();
    let mut rec: Option<Recorder> = None;
    let (mut n, mut skipped) = (0u64, 0u64);
    for item in source {
        match item.with_context(|| description.clone())? {
            Item::Frame(mut f) => {
                if let Some(rate) = image_fps {
                    // The frame's index in the recording (a skipped file leaves a hole).
                    f.info.timestamp_s = f.info.sequence as f64 / rate;
                }
                if rec.is_none() {
                    rec = Some(Recorder::create(
                        path,
                        f.image.width(),
                        f.image.height(),
                        fps,
                    )?);
                }
                let r = rec.as_mut().expect("created above");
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
                r.write(&f, encoded.as_deref())?;
                n += 1;
                if max.is_some_and(|max| n >= max) {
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
    match rec {
        Some(r) => r.finish()?,
        None => anyhow::bail!("{description} gave no frame to record"),
    }
    Ok(Recorded {
        frames: n,
        skipped,
        description,
        path: path.to_path_buf(),
    })
}
