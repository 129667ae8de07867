//! Where `tacflow annotate` gets its frames: image files (read one by one, as always: an
//! unreadable file is an error the run stops on, or skips with `--keep-going`), or any other
//! `tacflow-io` source (a video, a recording, a raw MJPEG stream, stdin, a camera), read as a
//! stream whose corrupt frames are skipped and reported by sequence number.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use image::RgbImage;
use tacflow::FrameInfo;
use tacflow_io::load_rgb;
use tacflow_io::{Item, SourceArg};

use tacflow_run::reference::{acquire, load_reference_file, Reference, ReferenceSource};
use tacflow_run::{loss_note, Losses, RunError, SourceSpec};

use crate::args::DecodeArgs;

/// One sensor's frames.
#[derive(Debug)]
pub enum SensorFrames {
    /// Image files, in order.
    Files(Vec<PathBuf>),
    /// One video, stream, stdin (`-`) or camera.
    Stream(SourceArg),
}

/// One sensor's input: its reference and its frames.
#[derive(Debug)]
pub struct SensorInput {
    /// The reference image; `None` for a stream without `--reference` (its first frame is the
    /// reference, and is annotated too, as frame 0).
    pub reference: Option<PathBuf>,
    /// The frames.
    pub frames: SensorFrames,
}

impl SensorInput {
    /// The sensor of `args` (or `camera`), with `reference` or else its first frame.
    pub fn new(reference: Option<PathBuf>, args: &[PathBuf], camera: Option<&str>) -> Result<Self> {
        if let Some(c) = camera {
            return Ok(Self {
                reference,
                frames: SensorFrames::Stream(SourceArg::Camera(c.to_string())),
            });
        }
        let Some(frames) = SourceSpec::paths(args.iter().cloned()).image_files()? else {
            anyhow::ensure!(
                args.len() == 1,
                "a video, stream or stdin must be the only frames of a sensor (images may be \
                 listed together)"
            );
            return Ok(Self {
                reference,
                frames: SensorFrames::Stream(SourceArg::Path(args[0].clone())),
            });
        };
        anyhow::ensure!(!frames.is_empty(), "no frames given");
        let reference = Some(reference.unwrap_or_else(|| frames[0].clone()));
        Ok(Self {
            reference,
            frames: SensorFrames::Files(frames),
        })
    }

    /// The image files, when the frames are files.
    pub fn files(&self) -> Option<&[PathBuf]> {
        match &self.frames {
            SensorFrames::Files(f) => Some(f),
            SensorFrames::Stream(_) => None,
        }
    }

    /// The paths this sensor reads (never to be overwritten).
    pub fn input_paths(&self) -> Vec<&Path> {
        let mut v: Vec<&Path> = self.reference.iter().map(PathBuf::as_path).collect();
        match &self.frames {
            SensorFrames::Files(f) => v.extend(f.iter().map(PathBuf::as_path)),
            SensorFrames::Stream(SourceArg::Path(p)) => v.push(p),
            SensorFrames::Stream(SourceArg::Camera(_)) => {}
        }
        v
    }
}

/// A frame to annotate: its source's information and its pixels.
pub type FedFrame = tacflow_io::Frame;

/// A sensor's frames, in order.
pub enum Feed {
    /// Image files, read one by one.
    Files(std::vec::IntoIter<PathBuf>, u64),
    /// A decoded stream; the reference frame taken from it waits here to be annotated first.
    Stream {
        /// Boxed: a source is large beside a list of files.
        source: Box<tacflow_io::Source>,
        first: Option<FedFrame>,
        /// The file stem of the PNGs (`STEM_SEQUENCE.png`).
        stem: String,
    },
}

/// What a feed gives next.
pub enum Fed {
    /// A frame.
    Frame(FedFrame),
    /// A frame that could not be read: the file (an error of the run, or skipped with
    /// `--keep-going`) or a stream's skipped frame (always skipped).
    Unreadable {
        /// The file, or `SOURCE#SEQUENCE`.
        name: PathBuf,
        /// Why.
        error: anyhow::Error,
        /// Whether the frame was part of a stream (skipped, never an error of the run).
        in_stream: bool,
    },
    /// A note for stderr (a camera's gap).
    Note(String),
}

impl Feed {
    /// Opens `input`; returns the feed and the reference image.
    pub fn open(input: &SensorInput, decode: &DecodeArgs) -> Result<(Self, RgbImage)> {
        let arg = match &input.frames {
            SensorFrames::Files(files) => {
                let reference = input.reference.as_deref().expect("files have a reference");
                let img = load_rgb(reference)?;
                return Ok((Feed::Files(files.clone().into_iter(), 0), img));
            }
            SensorFrames::Stream(arg) => arg,
        };
        let spec = decode.spec(vec![arg.clone()]);
        let source = spec.open()?;
        let stem = match arg {
            SourceArg::Path(p) if p.as_os_str() == "-" => "stdin".to_string(),
            SourceArg::Path(p) => p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "frame".into()),
            SourceArg::Camera(_) => "camera".into(),
        };
        // The reference: the file (decoded as the frames are), else the stream's first frame,
        // which is annotated too; losses before it are reported as they come.
        let reference = match &input.reference {
            Some(p) => ReferenceSource::Image {
                image: load_reference_file(p, spec.decode_options())
                    .with_context(|| format!("reading the reference {}", p.display()))?,
                name: p.display().to_string(),
            },
            None => ReferenceSource::FirstFrames(1),
        };
        let mut source = source;
        let description = source.description().to_string();
        for n in source.notes() {
            eprintln!("tacflow: {description}: {n}");
        }
        let Reference {
            image, mut frames, ..
        } = acquire(
            &reference,
            &mut source,
            &description,
            &mut Losses::default(),
            &mut |item| {
                eprintln!(
                    "tacflow: {description}: {}",
                    loss_note(item).unwrap_or_default()
                );
                Ok(())
            },
        )
        .map_err(|e| match e {
            // A read error of the source names it; the others already do.
            RunError::Io(_) => anyhow::Error::from(e).context(description.clone()),
            other => other.into(),
        })?;
        let feed = Feed::Stream {
            source: Box::new(source),
            first: frames.pop_front(),
            stem,
        };
        let reference = image;
        Ok((feed, reference))
    }

    /// What this feed reads, for messages.
    pub fn description(&self) -> String {
        match self {
            Feed::Files(..) => "the image files".into(),
            Feed::Stream { source, .. } => source.description().to_string(),
        }
    }

    /// The PNG name of a streamed frame (`None` for files: they keep their own names).
    pub fn png_name(&self, sequence: u64) -> Option<String> {
        match self {
            Feed::Files(..) => None,
            Feed::Stream { stem, .. } => Some(format!("{stem}_{sequence:06}.png")),
        }
    }

    /// The next frame; `None` at the end; `Err` when the source itself fails.
    pub fn next(&mut self) -> Option<Result<Fed>> {
        match self {
            Feed::Files(paths, k) => {
                let p = paths.next()?;
                let sequence = *k;
                *k += 1;
                let received_s = tacflow_io::monotonic_s();
                Some(Ok(match load_rgb(&p) {
                    Ok(image) => Fed::Frame(FedFrame {
                        info: FrameInfo {
                            name: p.display().to_string(),
                            sequence,
                            timestamp_s: received_s,
                            received_s,
                            dropped_before: 0,
                        },
                        image,
                        jpeg: None,
                    }),
                    Err(e) => Fed::Unreadable {
                        name: p,
                        error: e.into(),
                        in_stream: false,
                    },
                }))
            }
            Feed::Stream { source, first, .. } => {
                if let Some(f) = first.take() {
                    return Some(Ok(Fed::Frame(f)));
                }
                let desc = source.description().to_string();
                Some(match source.next()? {
                    Err(e) => Err(anyhow::Error::from(e).context(desc)),
                    Ok(Item::Frame(f)) => Ok(Fed::Frame(f)),
                    Ok(Item::Skipped { sequence, reason }) => Ok(Fed::Unreadable {
                        name: PathBuf::from(format!("{desc}#{sequence}")),
                        error: anyhow::anyhow!("{reason}"),
                        in_stream: true,
                    }),
                    Ok(Item::Gap { gap_s, reason }) => Ok(Fed::Note(format!(
                        "no frames for {gap_s:.2} s from {desc}: {reason}"
                    ))),
                })
            }
        }
    }
}
