//! # tacflow-io
//!
//! Frame sources for tacflow: image files, folders and `*` patterns (natural order), MJPEG AVI
//! and raw MJPEG streams (read natively), other video formats through the `ffmpeg` program,
//! V4L2 cameras (UVC, MJPEG or YUYV, with reconnection), the GelSight Mini preset, stdin, and
//! tacflow's own recordings. Every frame carries its sequence number, a capture timestamp on a
//! monotonic clock (seconds) and the count of frames dropped before it. JPEG frames decode at a
//! DCT scale (1/2, 1/4, 1/8) on a worker thread with a bounded queue; a live consumer always
//! gets the newest frame. A file or recording can also be decoded on the consumer's thread
//! ([`Source::spawn_with_workers`] with 0 workers), or shared by several consumer threads that
//! each decode the frames they take ([`SharedSource`], items in stream order by position).
//!
//! ```
//! use tacflow_io::{avi::AviWriter, open, Item, OpenOptions, SourceArg};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! // Write a two-frame MJPEG AVI, then read it back at half size.
//! let dir = std::env::temp_dir().join(format!("tacflow-io-doc-{}", std::process::id()));
//! std::fs::create_dir_all(&dir)?;
//! let path = dir.join("clip.avi");
//! let _ = std::fs::remove_file(&path);
//! let img = image::RgbImage::from_pixel(64, 48, image::Rgb([120, 130, 140]));
//! let mut jpeg = Vec::new();
//! image::codecs::jpeg::JpegEncoder::new(&mut jpeg).encode_image(&img)?;
//! let mut w = AviWriter::create(&path, 64, 48, 25.0)?;
//! w.write_jpeg(&jpeg)?;
//! w.write_jpeg(&jpeg)?;
//! w.finish()?;
//!
//! let mut opts = OpenOptions::default();
//! opts.decode.scale = tacflow_io::DctScale::Half;
//! let source = open(&[SourceArg::Path(path.clone())], &opts)?;
//! let mut n = 0;
//! for item in source {
//!     if let Item::Frame(f) = item? {
//!         assert_eq!(f.image.dimensions(), (32, 24));
//!         assert_eq!(f.info.sequence, n);
//!         n += 1;
//!     }
//! }
//! assert_eq!(n, 2);
//! # std::fs::remove_dir_all(&dir)?;
//! # Ok(())
//! # }
//! ```

pub mod avi;
pub mod camera;
pub mod error;
pub mod files;
pub mod image_file;
pub mod jpeg;
pub mod jpeg_check;
mod jpeg_dc;
pub mod limits;
#[cfg(feature = "mcap")]
pub mod mcap;
pub mod mjpeg;
pub mod readers;
pub mod recording;
pub mod source;

use std::path::{Path, PathBuf};

pub use camera::{CameraRequest, FormatOffer};
pub use error::{IoError, Result};
pub use image_file::{image_dimensions, load_rgb, load_rgb_expecting};
pub use jpeg::{DctScale, JpegDecoder};
pub use limits::{MAX_DECODE_BYTES, MAX_FRAME_SIDE};
pub use readers::Pace;
pub use source::{
    monotonic_s, Crop, DecodeOptions, Frame, Item, Polled, RawSource, Shared, SharedDecoder,
    SharedSource, Source,
};

/// One command-line source argument.
#[derive(Clone, Debug, PartialEq)]
pub enum SourceArg {
    /// A file, folder, `*` pattern, or `-` for stdin.
    Path(PathBuf),
    /// A camera: a device path, `videoN`, a `/dev/v4l/by-id` name (or part of one), or a preset
    /// name (`gelsight-mini`, optionally `gelsight-mini=DEVICE`).
    Camera(String),
}

impl SourceArg {
    /// A camera-style value (`--camera`, a ROS sensor node's device): an existing file or
    /// folder, a `*` pattern or `-` is a file source (a recording standing in for the camera);
    /// anything else names a camera.
    pub fn camera_or_path(spec: &str) -> SourceArg {
        let p = Path::new(spec);
        if spec == "-" || spec.contains('*') || p.is_file() || p.is_dir() {
            SourceArg::Path(p.to_path_buf())
        } else {
            SourceArg::Camera(spec.to_string())
        }
    }

    /// A source-style value (a positional source): a path, unless it is plainly a camera (a
    /// `/dev/` path, `videoN`, or a preset name, optionally `PRESET=DEVICE`) and no file or
    /// folder of that name exists. A missing file is then reported as a missing file, never
    /// searched for among the cameras.
    pub fn path_or_camera(spec: &str) -> SourceArg {
        let p = Path::new(spec);
        if p.is_file() || p.is_dir() {
            return SourceArg::Path(p.to_path_buf());
        }
        let is_video_n = spec
            .strip_prefix("video")
            .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()));
        if spec.starts_with("/dev/") || is_video_n || preset_of(spec).is_some() {
            SourceArg::Camera(spec.to_string())
        } else {
            SourceArg::Path(p.to_path_buf())
        }
    }
}

/// What stdin carries.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum StdinFormat {
    /// Concatenated JPEG images.
    #[default]
    Jpeg,
    /// Raw RGB8 frames of this width and height, px.
    Rgb24(u32, u32),
}

impl StdinFormat {
    /// Raw RGB8 frames of `rgb_size` (width, height, px) when one is given, else JPEGs.
    pub fn rgb_or_jpeg(rgb_size: Option<(u32, u32)>) -> Self {
        match rgb_size {
            Some((w, h)) => StdinFormat::Rgb24(w, h),
            None => StdinFormat::Jpeg,
        }
    }
}

/// How sources are opened.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OpenOptions {
    /// Size and crop of decoded frames.
    pub decode: DecodeOptions,
    /// Replay speed of recordings and video files.
    pub pace: Pace,
    /// What `-` carries.
    pub stdin: StdinFormat,
    /// Camera format (a preset overrides it).
    pub camera: CameraRequest,
    /// A file to leave out of folders and patterns (the reference frame).
    pub exclude: Option<PathBuf>,
    /// The image topic of an MCAP file (`None`: its only one).
    pub topic: Option<String>,
}

/// A named camera setup.
#[derive(Clone, Debug, PartialEq)]
pub struct Preset {
    /// The name on the command line.
    pub name: &'static str,
    /// Part of the `/dev/v4l/by-id` name that identifies the camera.
    pub by_id: &'static str,
    /// The capture format.
    pub request: CameraRequest,
    /// The decode size and crop.
    pub decode: DecodeOptions,
}

/// Border of a GelSight Mini frame outside the gel, as a fraction of each side: the 1/7 of the
/// width and height that the vendor's gsrobotics `resize_crop_mini` cuts off.
pub const GELSIGHT_MINI_BORDER: f32 = 1.0 / 7.0;

/// The GelSight Mini: 3280 x 2464 MJPEG at 25 frames/s, decoded at 1/8 (410 x 308) and cropped
/// to the gel (294 x 220).
pub fn gelsight_mini() -> Preset {
    Preset {
        name: "gelsight-mini",
        by_id: "GelSight",
        request: CameraRequest {
            size: Some((3280, 2464)),
            fps: Some(25.0),
            fourcc: Some(camera::MJPG),
        },
        decode: DecodeOptions {
            scale: DctScale::Eighth,
            crop: Crop {
                x: GELSIGHT_MINI_BORDER,
                y: GELSIGHT_MINI_BORDER,
            },
            keep_jpeg: false,
        },
    }
}

/// The presets, by name.
pub fn presets() -> Vec<Preset> {
    vec![gelsight_mini()]
}

/// The preset named `name`; an unknown name is [`IoError::UnknownPreset`], which lists the
/// known ones.
pub fn preset(name: &str) -> Result<Preset> {
    presets()
        .into_iter()
        .find(|p| p.name == name)
        .ok_or_else(|| IoError::UnknownPreset {
            name: name.to_string(),
            known: presets()
                .iter()
                .map(|p| p.name)
                .collect::<Vec<_>>()
                .join(", "),
        })
}

/// How a path is read, from its name.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PathKind {
    /// Still images (a file, folder or pattern).
    Images,
    /// An AVI (MJPEG natively; other codecs through ffmpeg).
    Avi,
    /// A raw MJPEG stream (`.mjpg`, `.mjpeg`).
    Mjpeg,
    /// An MCAP recording (`.mcap`; read with the `mcap` feature).
    Mcap,
    /// Another video container, through ffmpeg.
    Video,
    /// stdin.
    Stdin,
}

/// Classifies a path argument.
pub fn path_kind(p: &Path) -> PathKind {
    if p.as_os_str() == "-" {
        return PathKind::Stdin;
    }
    if files::is_image_set(p) {
        return PathKind::Images;
    }
    let ext = p
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "avi" => PathKind::Avi,
        "mjpg" | "mjpeg" => PathKind::Mjpeg,
        "mcap" => PathKind::Mcap,
        "png" | "jpg" | "jpeg" => PathKind::Images,
        _ if p.is_file() && !ext.is_empty() => PathKind::Video,
        _ => PathKind::Images,
    }
}

/// The paths of `args` when every one is an image file, folder or pattern (one sequence of
/// stills, listed together); `None` when one is a video, stream, stdin or camera.
pub fn image_paths(args: &[SourceArg]) -> Option<Vec<PathBuf>> {
    args.iter()
        .map(|a| match a {
            SourceArg::Path(p) if path_kind(p) == PathKind::Images => Some(p.clone()),
            _ => None,
        })
        .collect()
}

/// Opens the raw reader for `args` without starting a worker (for tests and tools that decode
/// themselves). Returns the reader, the decode options to use, and a description.
pub fn open_raw(
    args: &[SourceArg],
    opts: &OpenOptions,
) -> Result<(Box<dyn RawSource>, DecodeOptions, String)> {
    let mut decode = opts.decode;
    if args.is_empty() {
        return Err(IoError::Spec("no source given".into()));
    }
    if let Some(paths) = image_paths(args) {
        let list = files::expand_image_args(&paths, opts.exclude.as_deref())?;
        let desc = format!("{} image files", list.len());
        return Ok((Box::new(readers::ImageFiles::new(list)), decode, desc));
    }
    let [one] = args else {
        return Err(IoError::Spec(
            "a video, stream or camera must be the only source of a run (images may be listed \
             together)"
                .into(),
        ));
    };
    match one {
        SourceArg::Camera(spec) => {
            let (device, request) = match preset_of(spec) {
                Some((p, dev)) => {
                    decode = DecodeOptions {
                        keep_jpeg: opts.decode.keep_jpeg,
                        ..p.decode
                    };
                    let dev = match dev {
                        Some(d) => camera::resolve_device(d)?,
                        None => camera::resolve_device(p.by_id)?,
                    };
                    (dev, p.request)
                }
                None => (camera::resolve_device(spec)?, opts.camera.clone()),
            };
            let cam =
                camera::Camera::open(Box::new(camera::V4l2Opener::new(device.clone())), request)?;
            let desc = format!("camera {} ({})", device.display(), cam.format());
            Ok((Box::new(cam), decode, desc))
        }
        SourceArg::Path(p) => match path_kind(p) {
            PathKind::Stdin => {
                let stdin = std::io::stdin();
                Ok(match opts.stdin {
                    StdinFormat::Jpeg => (
                        Box::new(readers::MjpegStream::new(stdin, "stdin".into())),
                        decode,
                        "JPEG images on stdin".into(),
                    ),
                    StdinFormat::Rgb24(w, h) => {
                        limits::check_raw_rgb_size(w, h)?;
                        (
                            Box::new(readers::RawRgbStream::new(stdin, w, h, "stdin".into())),
                            decode,
                            format!("{w}x{h} RGB frames on stdin"),
                        )
                    }
                })
            }
            PathKind::Mjpeg => {
                let f = std::fs::File::open(p).map_err(|e| IoError::Read {
                    path: p.clone(),
                    source: e,
                })?;
                let r = std::io::BufReader::new(f);
                let name = p.display().to_string();
                Ok((
                    Box::new(readers::MjpegStream::new(r, name.clone())),
                    decode,
                    format!("MJPEG stream {name}"),
                ))
            }
            PathKind::Avi => match readers::AviFile::open(p, opts.pace) {
                Ok(a) => {
                    let desc = format!(
                        "MJPEG AVI {} ({} frames, {}x{})",
                        p.display(),
                        a.reader().frames.len(),
                        a.reader().width,
                        a.reader().height
                    );
                    Ok((Box::new(a), decode, desc))
                }
                // An AVI of another codec: ffmpeg reads it.
                Err(IoError::Avi { reason, .. }) if reason.contains("not MJPEG") => {
                    let v = readers::FfmpegVideo::open(p, opts.pace)?;
                    Ok((
                        Box::new(v),
                        decode,
                        format!("{} through ffmpeg", p.display()),
                    ))
                }
                Err(e) => Err(e),
            },
            #[cfg(feature = "mcap")]
            PathKind::Mcap => {
                let m = mcap::McapFile::open(p, opts.topic.as_deref(), opts.pace)?;
                let desc = format!("MCAP {} ({})", p.display(), m.channel().topic);
                Ok((Box::new(m), decode, desc))
            }
            #[cfg(not(feature = "mcap"))]
            PathKind::Mcap => Err(IoError::Mcap {
                path: p.clone(),
                reason: "this build of tacflow-io reads MCAP only with its `mcap` feature".into(),
            }),
            PathKind::Video => {
                let v = readers::FfmpegVideo::open(p, opts.pace)?;
                Ok((
                    Box::new(v),
                    decode,
                    format!("{} through ffmpeg", p.display()),
                ))
            }
            PathKind::Images => unreachable!("handled above"),
        },
    }
}

/// `gelsight-mini` or `gelsight-mini=DEVICE`.
fn preset_of(spec: &str) -> Option<(Preset, Option<&str>)> {
    let (name, dev) = match spec.split_once('=') {
        Some((n, d)) => (n, Some(d)),
        None => (spec, None),
    };
    preset(name).ok().map(|p| (p, dev))
}

/// Opens `args` and starts decoding on a worker thread.
pub fn open(args: &[SourceArg], opts: &OpenOptions) -> Result<Source> {
    let (raw, decode, desc) = open_raw(args, opts)?;
    Ok(Source::spawn(raw, decode, desc))
}
