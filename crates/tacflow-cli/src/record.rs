//! `tacflow record`: an MJPEG AVI plus its timestamps, from a camera or any other source.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use tacflow_io::recording::Recorder;
use tacflow_io::{Item, OpenOptions, SourceArg};

#[derive(Debug, Args)]
pub struct RecordArgs {
    /// What to record: a video, stream or images (as `features` takes them).
    #[arg(required_unless_present = "camera", conflicts_with = "camera")]
    source: Vec<PathBuf>,
    /// A camera (as `features --camera`).
    #[arg(long)]
    camera: Option<String>,
    /// Folder for `cam0.avi` and `cam0.timestamps.csv` (created; existing files are never
    /// overwritten).
    #[arg(long)]
    out: PathBuf,
    /// Stop after this many frames (a camera records until interrupted otherwise).
    #[arg(long)]
    frames: Option<u64>,
}

/// JPEG quality for frames that arrive as pixels (image files, ffmpeg): MJPEG sources are
/// copied unchanged and never re-encoded.
const REENCODE_QUALITY: u8 = 95;

pub fn run(a: RecordArgs) -> Result<ExitCode> {
    let args: Vec<SourceArg> = match &a.camera {
        Some(c) => vec![SourceArg::Camera(c.clone())],
        None => a.source.iter().cloned().map(SourceArg::Path).collect(),
    };
    let mut opts = OpenOptions::default();
    opts.decode.keep_jpeg = true;
    let source = tacflow_io::open(&args, &opts)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("creating {}", a.out.display()))?;
    let path = a.out.join("cam0.avi");
    let fps = source.fps().unwrap_or(25.0);
    let desc = source.description().to_string();
    let mut rec: Option<Recorder> = None;
    let (mut n, mut skipped) = (0u64, 0u64);
    for item in source {
        match item? {
            Item::Skipped { sequence, reason } => {
                skipped += 1;
                eprintln!("tacflow: frame {sequence} skipped: {reason}");
            }
            Item::Gap { gap_s, reason } => {
                eprintln!("tacflow: no frames for {gap_s:.2} s: {reason}")
            }
            Item::Frame(f) => {
                if rec.is_none() {
                    rec = Some(Recorder::create(
                        &path,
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
                if a.frames.is_some_and(|max| n >= max) {
                    break;
                }
            }
        }
    }
    match rec {
        Some(r) => r.finish()?,
        None => anyhow::bail!("{desc} gave no frame to record"),
    }
    eprintln!(
        "tacflow: recorded {n} frame(s) of {desc} to {} ({skipped} skipped)",
        path.display()
    );
    Ok(ExitCode::SUCCESS)
}
