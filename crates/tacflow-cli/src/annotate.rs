//! `tacflow annotate`: frames drawn with displacement arrows and a feature panel, as PNGs (and
//! optionally an animated GIF and a features file).
//!
//! Safety: inputs are never overwritten (every output path is compared with every input, links
//! resolved), a non-empty output folder needs `--force`, PNGs are written to a temporary file and
//! renamed, so an interrupted run leaves only complete pictures; the GIF and features file are
//! completed and renamed into place even when the run stops on a bad frame.

use std::cell::RefCell;
use std::collections::{HashMap, HashSet};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::rc::Rc;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{bail, ensure, Context, Result};
use clap::Args;
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{Rgb, RgbImage};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use serde_json::{json, Value};
use tacflow::{
    pair_features, DepthCalibration, DepthEstimator, PairFeatures, SensorScale, TactileFrame,
    TrackerConfig,
};
use tacflow_annotate::{
    lattice_arrow_scale, longest_displacement_px, AnnotateStyle, Annotator, HeightView, SensorView,
};

use tacflow::{FeatureRecord, FrameInfo};
use tacflow_run::row::{csv_cells, json_cell};
use tacflow_run::CSV_COLUMNS;

use super::annotate_source::{Fed, FedFrame, Feed, SensorFrames, SensorInput};
use crate::args::{DecodeArgs, ScaleArgs, TrackArgs};

#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("input").required(true).args(["frames", "left", "camera"])))]
pub struct AnnotateArgs {
    /// Reference (no-contact) frame. Without it the first frame is the reference (and is
    /// annotated too, as frame 0).
    #[arg(long, short, conflicts_with_all = ["left", "right"])]
    reference: Option<PathBuf>,
    /// Frames, in order: files, folders (their PNG/JPEG files by name) or `*` patterns; or one
    /// video (.avi MJPEG natively, .mp4 and others through ffmpeg), raw MJPEG stream, tacflow
    /// recording, or `-` for JPEGs on stdin (PNGs named `STEM_SEQUENCE.png`).
    #[arg(conflicts_with_all = ["left", "right", "camera"])]
    frames: Vec<PathBuf>,
    /// A V4L2 camera (as `features --camera`), annotated until interrupted.
    #[arg(long, conflicts_with_all = ["left", "right"])]
    camera: Option<String>,
    #[command(flatten)]
    decode: DecodeArgs,
    /// Two sensors: the frames of the left sensor (sensor 1), drawn on the left.
    #[arg(long, num_args = 1.., requires = "right", value_name = "FRAMES")]
    left: Vec<PathBuf>,
    /// Two sensors: the frames of the right sensor (sensor 2), as many as --left.
    #[arg(long, num_args = 1.., requires = "left", value_name = "FRAMES")]
    right: Vec<PathBuf>,
    /// Reference frame of the left sensor (default: its first frame).
    #[arg(long, requires = "left")]
    left_reference: Option<PathBuf>,
    /// Reference frame of the right sensor (default: its first frame).
    #[arg(long, requires = "right")]
    right_reference: Option<PathBuf>,
    /// The right sensor faces the left one: mirror its x axis (and curl) into the left sensor's
    /// frame for the pair features. The picture is drawn as its camera saw it.
    #[arg(long, requires = "left")]
    mirror_right: bool,
    /// Output folder for the annotated PNGs: one per frame, named after the input file with
    /// `.png` (frame_0001.jpg gives frame_0001.png).
    #[arg(long, short)]
    out: PathBuf,
    /// Arrow length per px of displacement. Default: the longest matched displacement of the
    /// run is drawn one lattice spacing long (at most 8x), so arrows do not cross.
    #[arg(long)]
    arrow_scale: Option<f32>,
    /// Also write an animated GIF of the annotated sequence (loops forever).
    #[arg(long, value_name = "FILE")]
    gif: Option<PathBuf>,
    /// Frames per second of the GIF (1-100; GIF delays are in 1/100 s, and some viewers slow
    /// down anything above 50).
    #[arg(long, default_value_t = 25, requires = "gif")]
    fps: u32,
    /// Also write the per-frame features (the fields of `tacflow features`): CSV for a `.csv`
    /// file, JSON lines for `.jsonl`, `.ndjson` or `.json`.
    #[arg(long, value_name = "FILE")]
    features: Option<PathBuf>,
    #[command(flatten)]
    track: TrackArgs,
    #[command(flatten)]
    scale: ScaleArgs,
    /// A depth calibration (`tacflow calibrate-depth`) of this sensor: each picture gets a
    /// height panel beside the frame (the frame's height map, shape from shading, in mm).
    /// One sensor only.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["left", "right"])]
    depth_calibration: Option<PathBuf>,
    /// The height drawn in the panel's full-scale colour (yellow), mm. Default: the deepest
    /// press of the depth calibration, so that a press like the calibration's fills the scale.
    #[arg(long, value_name = "MM", requires = "depth_calibration")]
    height_scale_mm: Option<f32>,
    /// Write into a non-empty output folder (inputs are still never overwritten).
    #[arg(long)]
    force: bool,
    /// Skip unreadable frames (reported by name, listed at the end) instead of stopping.
    #[arg(long)]
    keep_going: bool,
    /// No progress bar and no summary line (errors and skipped frames are still reported).
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum FeatureFormat {
    Csv,
    JsonLines,
}

/// The validated configuration of a run.
#[derive(Debug)]
struct AnnotateConfig {
    /// One sensor, or two (left, right) with as many frames each.
    sensors: Vec<SensorInput>,
    /// How streams (videos, recordings, stdin, cameras) are read.
    stream: DecodeArgs,
    mirror_right: bool,
    out_dir: PathBuf,
    /// This run created `out_dir` (so it removes it again when it stops before writing to it).
    created_out_dir: bool,
    /// The PNG written for step `k` of image files (streams name theirs as they come).
    png_paths: Vec<PathBuf>,
    gif: Option<(PathBuf, u32)>,
    features: Option<(PathBuf, FeatureFormat)>,
    tracker: TrackerConfig,
    /// `--arrow-scale`, when given (else the lattice scale is chosen after tracking).
    arrow_scale: Option<f32>,
    scale_args: ScaleArgs,
    /// The height panel's estimator and full scale (mm), with `--depth-calibration`.
    depth: Option<(DepthEstimator, f32)>,
    keep_going: bool,
    quiet: bool,
}

/// The path a file will have, symbolic links resolved, for comparison with other paths.
fn resolved(path: &Path) -> Result<PathBuf> {
    if let Ok(p) = path.canonicalize() {
        return Ok(p);
    }
    path.file_name()
        .with_context(|| format!("{} is not a file name", path.display()))?;
    // The nearest existing ancestor, resolved, plus the rest (the output folder may not exist
    // yet: it is created only once every check has passed).
    let mut rest = Vec::new();
    let mut at = path;
    loop {
        match at.parent() {
            Some(p) => {
                rest.push(at.file_name().unwrap_or_default().to_os_string());
                at = p;
                let base = if at.as_os_str().is_empty() {
                    Path::new(".")
                } else {
                    at
                };
                if let Ok(b) = base.canonicalize() {
                    return Ok(rest.iter().rev().fold(b, |acc, c| acc.join(c)));
                }
            }
            None => bail!("no folder of {} exists", path.display()),
        }
    }
}

fn feature_format(path: &Path) -> Result<FeatureFormat> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase());
    match ext.as_deref() {
        Some("csv") => Ok(FeatureFormat::Csv),
        Some("jsonl" | "ndjson" | "json") => Ok(FeatureFormat::JsonLines),
        _ => bail!(
            "--features {}: the extension must be .csv, .jsonl, .ndjson or .json",
            path.display()
        ),
    }
}

/// The largest `--arrow-scale`: 100x draws a 1 px displacement as a 100 px arrow, already
/// longer than a GelSight Mini frame is high; beyond it every arrow leaves the frame.
const MAX_ARROW_SCALE: f32 = 100.0;

impl AnnotateConfig {
    fn from_args(a: AnnotateArgs) -> Result<Self> {
        if let Some(s) = a.arrow_scale {
            ensure!(
                s.is_finite() && s > 0.0 && s <= MAX_ARROW_SCALE,
                "--arrow-scale must be a number in (0, {MAX_ARROW_SCALE}], got {s}"
            );
        }
        a.scale.validate()?;
        ensure!(
            (1..=100).contains(&a.fps),
            "--fps must be 1 to 100, got {}",
            a.fps
        );
        let sensor =
            |reference: Option<PathBuf>, args: &[PathBuf], what: &str| -> Result<SensorInput> {
                let s = SensorInput::new(reference, args, None);
                if what.is_empty() {
                    s
                } else {
                    s.with_context(|| format!("{what}frames"))
                }
            };
        let sensors = if let Some(c) = a.camera.as_deref() {
            vec![SensorInput::new(a.reference, &[], Some(c))?]
        } else if a.left.is_empty() {
            vec![sensor(a.reference, &a.frames, "")?]
        } else {
            let l = sensor(a.left_reference, &a.left, "--left ")?;
            let r = sensor(a.right_reference, &a.right, "--right ")?;
            if let (Some(lf), Some(rf)) = (l.files(), r.files()) {
                ensure!(
                    lf.len() == rf.len(),
                    "--left has {} frames but --right has {}: the two sensors need one frame each per step",
                    lf.len(),
                    rf.len()
                );
            }
            vec![l, r]
        };
        let stream = a.decode.clone();
        let depth = a
            .depth_calibration
            .as_deref()
            .map(|p| open_depth(p, a.height_scale_mm))
            .transpose()?;

        // The output folder: created when missing (after every other check, so that a refused
        // run leaves nothing behind), refused when it holds anything (unless --force).
        let out_dir = a.out;
        if out_dir.exists() {
            ensure!(
                out_dir.is_dir(),
                "--out {} exists and is not a folder",
                out_dir.display()
            );
            let entries = std::fs::read_dir(&out_dir)
                .with_context(|| format!("reading {}", out_dir.display()))?
                .count();
            ensure!(
                entries == 0 || a.force,
                "the output folder {} is not empty ({entries} entries); use --force to write into it",
                out_dir.display()
            );
        }

        // A stream's PNGs are named as its frames come: its reference may not sit among them.
        for s in &sensors {
            if let (Some(r), None) = (&s.reference, s.files()) {
                let r = resolved(r)?;
                ensure!(
                    r.parent() != Some(resolved(&out_dir)?.as_path()),
                    "the reference {} is inside the output folder {}",
                    r.display(),
                    out_dir.display()
                );
            }
        }

        // One PNG per step, named after the (left) input file.
        let mut png_paths = Vec::new();
        let mut by_name: HashMap<PathBuf, &Path> = HashMap::new();
        for f in sensors[0].files().unwrap_or_default() {
            let stem = f
                .file_stem()
                .with_context(|| format!("{} has no file name", f.display()))?;
            let mut name = stem.to_os_string();
            name.push(".png");
            let p = out_dir.join(name);
            if let Some(other) = by_name.insert(p.clone(), f) {
                bail!(
                    "frames {} and {} would both be written to {}; give frames with distinct file names",
                    other.display(),
                    f.display(),
                    p.display()
                );
            }
            png_paths.push(p);
        }

        // Never overwrite an input, and never write two outputs to one path.
        let mut inputs: HashMap<PathBuf, &Path> = HashMap::new();
        for s in &sensors {
            for p in s.input_paths() {
                if let Ok(r) = p.canonicalize() {
                    inputs.insert(r, p);
                }
            }
        }
        let features = a
            .features
            .map(|p| feature_format(&p).map(|f| (p, f)))
            .transpose()?;
        let mut outputs: HashSet<PathBuf> = HashSet::new();
        let extra = a.gif.iter().chain(features.as_ref().map(|(p, _)| p));
        for p in png_paths.iter().chain(extra) {
            let r = resolved(p)?;
            if let Some(input) = inputs.get(&r) {
                bail!(
                    "refusing to overwrite the input {} with an output",
                    input.display()
                );
            }
            ensure!(
                outputs.insert(r),
                "{} is named for two outputs",
                p.display()
            );
        }
        // The GIF and the features file may lie outside the folder: never overwritten silently.
        let out_resolved = resolved(&out_dir.join("x"))?;
        for p in a.gif.iter().chain(features.as_ref().map(|(p, _)| p)) {
            ensure!(
                !p.exists() || a.force,
                "{} exists; use --force to overwrite it",
                p.display()
            );
            let parent = p.parent().filter(|q| !q.as_os_str().is_empty());
            let parent = parent.unwrap_or(Path::new("."));
            ensure!(
                parent.is_dir() || resolved(&p.with_file_name("x"))? == out_resolved,
                "the folder of {} does not exist",
                p.display()
            );
        }
        let created_out_dir = !out_dir.exists();
        if created_out_dir {
            std::fs::create_dir_all(&out_dir)
                .with_context(|| format!("creating {}", out_dir.display()))?;
        }
        Ok(Self {
            mirror_right: a.mirror_right,
            out_dir,
            created_out_dir,
            png_paths,
            gif: a.gif.map(|g| (g, a.fps)),
            features,
            tracker: a.track.config(),
            arrow_scale: a.arrow_scale,
            scale_args: a.scale,
            depth,
            keep_going: a.keep_going,
            quiet: a.quiet,
            sensors,
            stream,
        })
    }
}

/// The height panel's estimator (CPU) and full scale, mm, from `--depth-calibration` and
/// `--height-scale-mm`.
fn open_depth(path: &Path, scale_mm: Option<f32>) -> Result<(DepthEstimator, f32)> {
    let cal = DepthCalibration::load(path)
        .with_context(|| format!("--depth-calibration {}", path.display()))?;
    let full = match scale_mm {
        Some(s) => {
            ensure!(
                s.is_finite() && s > 0.0,
                "--height-scale-mm must be a positive number of mm, got {s}"
            );
            s
        }
        None => {
            let deepest = cal
                .presses()
                .iter()
                .map(|p| p.depth_mm)
                .fold(0.0f32, f32::max);
            ensure!(
                deepest > 0.0,
                "--depth-calibration {} records no press depth; give --height-scale-mm",
                path.display()
            );
            deepest
        }
    };
    let est = DepthEstimator::new(Arc::new(cal), tacflow::BackendChoice::Cpu)?;
    Ok((est, full))
}

/// A temporary file next to `dest`, renamed onto it when complete (so that `--force` never
/// loses the old file before the new one is whole); removed if the program ends on a signal.
struct AtomicFile {
    tmp: PathBuf,
    dest: PathBuf,
    _registered: crate::signals::TempFile,
}

impl AtomicFile {
    fn new(dest: &Path) -> Self {
        let registered = crate::signals::TempFile::beside(dest);
        Self {
            tmp: registered.path().to_path_buf(),
            dest: dest.to_path_buf(),
            _registered: registered,
        }
    }

    fn create(&self) -> Result<File> {
        File::create(&self.tmp).with_context(|| format!("creating {}", self.tmp.display()))
    }

    fn commit(&self) -> Result<()> {
        std::fs::rename(&self.tmp, &self.dest)
            .with_context(|| format!("renaming {} to {}", self.tmp.display(), self.dest.display()))
    }

    fn discard(&self) {
        let _ = std::fs::remove_file(&self.tmp);
    }
}

/// Writes `img` as a PNG at `path` through a temporary file and a rename.
fn write_png_atomic(img: &RgbImage, path: &Path) -> Result<()> {
    let file = AtomicFile::new(path);
    let result = (|| {
        let mut w = BufWriter::new(file.create()?);
        img.write_with_encoder(PngEncoder::new_with_quality(
            &mut w,
            CompressionType::Fast,
            FilterType::Adaptive,
        ))?;
        w.flush()?;
        drop(w);
        file.commit()
    })();
    if result.is_err() {
        file.discard();
    }
    result.with_context(|| format!("writing {}", path.display()))
}

/// A writer that never reports an error to its user but records the first one: the GIF
/// encoder panics when writing its trailer fails on drop, so it must never see a failure.
struct RecordingWriter {
    inner: BufWriter<File>,
    error: Rc<RefCell<Option<std::io::Error>>>,
}

impl RecordingWriter {
    fn record(&self, r: std::io::Result<()>) {
        if let Err(e) = r {
            self.error.borrow_mut().get_or_insert(e);
        }
    }
}

impl Write for RecordingWriter {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.error.borrow().is_none() {
            let r = self.inner.write_all(buf);
            self.record(r);
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        if self.error.borrow().is_none() {
            let r = self.inner.flush();
            self.record(r);
        }
        Ok(())
    }
}

impl Drop for RecordingWriter {
    fn drop(&mut self) {
        let _ = self.flush();
    }
}

/// NeuQuant sampling factor of the GIF palette (1 best .. 30 fastest); it is learnt once, so
/// the best quality costs little.
const GIF_PALETTE_SAMPLING: i32 = 1;
/// The palette index left transparent: "same as the previous frame".
const GIF_TRANSPARENT: u8 = 255;
/// A pixel within this RGB distance (levels, 0-255 scale) of the colour shown for it in the
/// previous GIF frame keeps that colour: about the camera noise of a still gel, and below what
/// a 256-colour palette resolves anyway.
const GIF_KEEP_DISTANCE: u32 = 12;

/// One palette for the whole GIF: colours learnt from the first frame plus the annotation's
/// fixed colours, and a lookup table from 15-bit RGB to the nearest entry.
struct GifPalette {
    /// `[r, g, b]` per entry; entry 255 is the transparent one.
    rgb: Vec<[u8; 3]>,
    /// Nearest entry per 5-5-5 bit colour, `GIF_TRANSPARENT` until first looked up.
    lut: Vec<u8>,
}

impl GifPalette {
    fn learn(first: &RgbImage, fixed: &[Rgb<u8>]) -> Self {
        let learnt = 255 - fixed.len();
        let rgba: Vec<u8> = first
            .pixels()
            .flat_map(|p| [p.0[0], p.0[1], p.0[2], 255])
            .collect();
        let nq = color_quant::NeuQuant::new(GIF_PALETTE_SAMPLING, learnt, &rgba);
        let mut rgb: Vec<[u8; 3]> = nq
            .color_map_rgb()
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        rgb.extend(fixed.iter().map(|c| c.0));
        rgb.resize(256, [0, 0, 0]);
        Self {
            rgb,
            lut: vec![GIF_TRANSPARENT; 1 << 15],
        }
    }

    fn index(&mut self, p: [u8; 3]) -> u8 {
        let key =
            (usize::from(p[0] >> 3) << 10) | (usize::from(p[1] >> 3) << 5) | usize::from(p[2] >> 3);
        let cached = self.lut[key];
        if cached != GIF_TRANSPARENT {
            return cached;
        }
        // The nearest entry to the bin's centre (entries 0..255; 255 is transparent).
        let c = [(p[0] & !7) | 4, (p[1] & !7) | 4, (p[2] & !7) | 4];
        let d2 = |e: &[u8; 3]| -> u32 {
            (0..3)
                .map(|i| (i32::from(e[i]) - i32::from(c[i])).pow(2) as u32)
                .sum()
        };
        let best = (0..255u8)
            .min_by_key(|&i| d2(&self.rgb[usize::from(i)]))
            .unwrap_or(0);
        self.lut[key] = best;
        best
    }

    fn flat(&self) -> Vec<u8> {
        self.rgb.iter().flatten().copied().collect()
    }
}

/// The animated GIF, written to a temporary file while the run goes on. One palette serves
/// every frame, and each frame after the first holds only the pixels whose palette entry
/// changed (the rest transparent, cropped to the changed box): a still gel costs almost
/// nothing, where a palette per frame re-encoded every pixel.
struct GifOutput {
    file: AtomicFile,
    /// Made with the first frame, whose size and colours it needs.
    encoder: Option<gif::Encoder<RecordingWriter>>,
    writer: Option<RecordingWriter>,
    palette: Option<GifPalette>,
    /// The annotation's own colours, always in the palette.
    fixed: Vec<Rgb<u8>>,
    /// Palette indices of the picture shown so far.
    shown: Vec<u8>,
    /// The first write error of the encoder's writer.
    error: Rc<RefCell<Option<std::io::Error>>>,
    delay_cs: u16,
    frames: usize,
}

impl GifOutput {
    fn open(path: &Path, fps: u32, style: &AnnotateStyle) -> Result<Self> {
        let file = AtomicFile::new(path);
        let error = Rc::new(RefCell::new(None));
        let writer = RecordingWriter {
            inner: BufWriter::new(file.create()?),
            error: Rc::clone(&error),
        };
        let fixed = vec![
            style.matched,
            style.inferred,
            style.missing,
            style.outline,
            style.text,
            style.warning,
            style.band,
            // The contact ellipse and its label (orange and red on slip are `warning` and
            // `missing` above).
            style.contact,
            Rgb([0, 0, 0]),
            Rgb([255, 255, 255]),
        ];
        Ok(Self {
            file,
            encoder: None,
            writer: Some(writer),
            palette: None,
            fixed,
            shown: Vec::new(),
            error,
            // GIF delays are in 1/100 s.
            delay_cs: ((100.0 / fps as f64).round() as u16).max(1),
            frames: 0,
        })
    }

    fn push(&mut self, img: &RgbImage) -> Result<()> {
        let (w, h) = img.dimensions();
        let (gw, gh) = (
            u16::try_from(w).context("the GIF is wider than 65535 px")?,
            u16::try_from(h).context("the GIF is taller than 65535 px")?,
        );
        if self.palette.is_none() {
            let palette = GifPalette::learn(img, &self.fixed);
            let writer = self.writer.take().context("the GIF writer is gone")?;
            let mut enc = gif::Encoder::new(writer, gw, gh, &palette.flat())
                .with_context(|| format!("encoding {}", self.file.dest.display()))?;
            enc.set_repeat(gif::Repeat::Infinite)?;
            self.encoder = Some(enc);
            self.palette = Some(palette);
        }
        let palette = self.palette.as_mut().context("no GIF palette")?;
        let mut frame = gif::Frame {
            delay: self.delay_cs,
            dispose: gif::DisposalMethod::Keep,
            ..gif::Frame::default()
        };
        if self.shown.is_empty() {
            let indices: Vec<u8> = img.pixels().map(|p| palette.index(p.0)).collect();
            frame.width = gw;
            frame.height = gh;
            frame.buffer = std::borrow::Cow::Borrowed(&indices);
            self.write(&frame)?;
            self.shown = indices;
            self.frames += 1;
            return Ok(());
        }
        ensure!(
            self.shown.len() == (w * h) as usize,
            "GIF frames must all have one size"
        );
        // A pixel whose shown colour is still within GIF_KEEP_DISTANCE of it stays as shown
        // (transparent in this frame): camera noise does not re-encode the gel every frame.
        let mut changed: Vec<u8> = vec![GIF_TRANSPARENT; self.shown.len()];
        let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0, 0);
        for (i, p) in img.pixels().enumerate() {
            let shown = palette.rgb[usize::from(self.shown[i])];
            let d2: u32 = (0..3)
                .map(|c| (i32::from(p.0[c]) - i32::from(shown[c])).pow(2) as u32)
                .sum();
            if d2 <= GIF_KEEP_DISTANCE * GIF_KEEP_DISTANCE {
                continue;
            }
            let idx = palette.index(p.0);
            if idx == self.shown[i] {
                continue;
            }
            changed[i] = idx;
            self.shown[i] = idx;
            let (x, y) = ((i as u32) % w, (i as u32) / w);
            (x0, y0, x1, y1) = (x0.min(x), y0.min(y), x1.max(x), y1.max(y));
        }
        if x0 > x1 {
            (x0, y0, x1, y1) = (0, 0, 0, 0);
        }
        // Only the box around what changed; the rest shows the previous frame.
        let mut buf = Vec::with_capacity(((x1 - x0 + 1) * (y1 - y0 + 1)) as usize);
        for y in y0..=y1 {
            let row = (y * w) as usize;
            buf.extend_from_slice(&changed[row + x0 as usize..=row + x1 as usize]);
        }
        frame.left = x0 as u16;
        frame.top = y0 as u16;
        frame.width = (x1 - x0 + 1) as u16;
        frame.height = (y1 - y0 + 1) as u16;
        frame.transparent = Some(GIF_TRANSPARENT);
        frame.buffer = std::borrow::Cow::Owned(buf);
        self.write(&frame)?;
        self.frames += 1;
        Ok(())
    }

    fn write(&mut self, frame: &gif::Frame<'_>) -> Result<()> {
        if let Some(enc) = self.encoder.as_mut() {
            enc.write_frame(frame)
                .with_context(|| format!("encoding {}", self.file.dest.display()))?;
        }
        if let Some(e) = self.error.borrow().as_ref() {
            bail!("writing {}: {e}", self.file.tmp.display());
        }
        Ok(())
    }

    /// Completes the GIF (trailer, flush) and renames it into place. A GIF needs a frame:
    /// without one nothing is written.
    fn finish(mut self) -> Result<Option<PathBuf>> {
        if let Some(enc) = self.encoder.take() {
            // Writes the trailer; the writer flushes when dropped.
            let _ = enc.into_inner();
        }
        drop(self.writer.take());
        if self.frames == 0 {
            self.file.discard();
            return Ok(None);
        }
        if let Some(e) = self.error.borrow_mut().take() {
            self.file.discard();
            return Err(e).with_context(|| format!("writing {}", self.file.dest.display()));
        }
        self.file.commit()?;
        Ok(Some(self.file.dest.clone()))
    }
}

/// The features file, written to a temporary file while the run goes on.
struct FeaturesOutput {
    file: AtomicFile,
    w: BufWriter<File>,
    format: FeatureFormat,
    header_written: bool,
    rows: usize,
}

impl FeaturesOutput {
    fn open(path: &Path, format: FeatureFormat) -> Result<Self> {
        let file = AtomicFile::new(path);
        let w = BufWriter::new(file.create()?);
        Ok(Self {
            file,
            w,
            format,
            header_written: false,
            rows: 0,
        })
    }

    /// Writes one row: a JSON object, flattened into CSV columns (`prefix`-named, per sensor)
    /// when the file is CSV.
    fn push(&mut self, row: &Value, csv: &[(String, String)]) -> Result<()> {
        let r = (|| -> std::io::Result<()> {
            match self.format {
                FeatureFormat::JsonLines => writeln!(self.w, "{row}"),
                FeatureFormat::Csv => {
                    if !self.header_written {
                        let names: Vec<&str> = csv.iter().map(|(n, _)| n.as_str()).collect();
                        writeln!(self.w, "{}", names.join(","))?;
                        self.header_written = true;
                    }
                    let cells: Vec<&str> = csv.iter().map(|(_, c)| c.as_str()).collect();
                    writeln!(self.w, "{}", cells.join(","))
                }
            }
        })();
        r.with_context(|| format!("writing {}", self.file.tmp.display()))?;
        self.rows += 1;
        Ok(())
    }

    fn finish(mut self) -> Result<PathBuf> {
        let r = self
            .w
            .flush()
            .and_then(|_| self.w.get_ref().sync_all())
            .with_context(|| format!("writing {}", self.file.dest.display()));
        if r.is_err() {
            self.file.discard();
            r?;
        }
        self.file.commit()?;
        Ok(self.file.dest.clone())
    }
}

/// The CSV cells of one sensor's record, column names prefixed.
fn prefixed_cells(record: &FeatureRecord<'_>, prefix: &str, out: &mut Vec<(String, String)>) {
    for (name, cell) in CSV_COLUMNS.iter().zip(csv_cells(record)) {
        out.push((format!("{prefix}{name}"), cell));
    }
}

/// One step's features as a JSON object and as CSV cells: each sensor's frame (its source's
/// information and the latency measured when it was tracked, ms) and features.
fn feature_row(
    sources: &[(FrameInfo, f64)],
    frames: &[TactileFrame],
    pair: Option<&PairFeatures>,
    mirror_right: bool,
    scale: Option<&SensorScale>,
) -> (Value, Vec<(String, String)>) {
    let mut csv = Vec::new();
    let record = |i: usize| {
        let (info, latency_ms) = &sources[i];
        FeatureRecord::of_frame(info, &frames[i], false, *latency_ms).with_scale(&frames[i], scale)
    };
    let json = |r: &FeatureRecord<'_>| serde_json::to_value(r).unwrap_or(Value::Null);
    if sources.len() == 1 {
        let r = record(0);
        prefixed_cells(&r, "", &mut csv);
        return (json(&r), csv);
    }
    let (left, right) = (record(0), record(1));
    prefixed_cells(&left, "left_", &mut csv);
    prefixed_cells(&right, "right_", &mut csv);
    let (left, right) = (json(&left), json(&right));
    let p = pair.copied().unwrap_or_default();
    let mut pv = serde_json::to_value(p).unwrap_or(Value::Null);
    pv["diff_mm"] = json!(scale.and_then(|s| s.diff_mm(&p)));
    for key in ["diff_px", "diff_mm", "curl", "curl_first", "curl_second"] {
        csv.push((format!("pair_{key}"), json_cell(pv.get(key))));
    }
    csv.push(("mirror_right".into(), mirror_right.to_string()));
    let v = json!({
        "left": left,
        "right": right,
        "pair": pv,
        "mirror_right": mirror_right,
    });
    (v, csv)
}

/// A sensor's next frame: `Ok(None)` at the end, `Ok(Some(Err((name, error))))` for an
/// unreadable image file. A stream's corrupt frames are reported (on stderr and in `skipped`)
/// and passed over, its gaps reported.
fn next_frame(
    feed: &mut Feed,
    bar: &ProgressBar,
    skipped: &mut Vec<(PathBuf, String)>,
) -> Result<Option<std::result::Result<FedFrame, (PathBuf, anyhow::Error)>>> {
    loop {
        match feed.next().transpose()? {
            None => return Ok(None),
            Some(Fed::Frame(f)) => return Ok(Some(Ok(f))),
            Some(Fed::Note(n)) => bar.suspend(|| eprintln!("tacflow: {n}")),
            Some(Fed::Unreadable {
                name,
                error,
                in_stream: true,
            }) => {
                let reason = tacflow_run::error_chain(error.as_ref());
                bar.suspend(|| eprintln!("tacflow: skipping {}: {reason}", name.display()));
                skipped.push((name, reason));
            }
            Some(Fed::Unreadable { name, error, .. }) => return Ok(Some(Err((name, error)))),
        }
    }
}

/// Per-step totals for the summary, ms.
#[derive(Default)]
struct Totals {
    steps: usize,
    read_ms: f64,
    track_ms: f64,
    draw_ms: f64,
    write_ms: f64,
    matched: usize,
}

/// The file name shown in a frame's band.
fn display_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}

/// How the arrows are scaled, for the summary line.
enum ArrowScaleChoice {
    Given(f32),
    /// Scale, longest displacement px, lattice spacing px.
    Lattice(f32, f32, f32),
    /// A source read once (a camera, stdin): scale and lattice spacing px.
    Live(f32, f32),
}

/// A source that cannot be read twice (a camera, stdin) is drawn as it comes, with arrows
/// scaled as if its longest displacement were this many lattice spacings: the longest
/// matched-marker move of the GelSight Mini press-and-slide sample is 20.0 px of a 30.6 px
/// spacing (docs/annotate.md), so a press and slide like it stays within one spacing.
const LIVE_LONGEST_SPACINGS: f32 = 2.0 / 3.0;

impl ArrowScaleChoice {
    fn scale(&self) -> f32 {
        match *self {
            ArrowScaleChoice::Given(s)
            | ArrowScaleChoice::Lattice(s, _, _)
            | ArrowScaleChoice::Live(s, _) => s,
        }
    }

    fn describe(&self) -> String {
        match *self {
            ArrowScaleChoice::Given(s) => format!("arrows x{s:.2} (--arrow-scale)"),
            ArrowScaleChoice::Lattice(s, longest, spacing) => format!(
                "arrows x{s:.2}: the longest displacement, {longest:.1} px, drawn {:.1} px long, lattice spacing {spacing:.1} px",
                s * longest
            ),
            ArrowScaleChoice::Live(s, spacing) => format!(
                "arrows x{s:.2}: a live source is drawn as it comes, a displacement of {:.1} px drawn one lattice spacing ({spacing:.1} px) long; --arrow-scale sets it",
                spacing / s
            ),
        }
    }
}

/// Whether a sensor's frames can be read twice (files, videos, recordings; not a camera or
/// stdin).
fn repeatable(s: &SensorInput) -> bool {
    match &s.frames {
        SensorFrames::Files(_) => true,
        SensorFrames::Stream(tacflow_io::SourceArg::Path(p)) => p.as_os_str() != "-",
        SensorFrames::Stream(tacflow_io::SourceArg::Camera(_)) => false,
    }
}

/// The longest matched displacement of the whole run, px (0 when nothing matched): every
/// sensor's frames tracked once, as fast as they can be read. Frames that cannot be read or
/// tracked are passed over here; the drawing pass reports them.
fn scan_longest_displacement(cfg: &AnnotateConfig) -> Result<f32> {
    let stream = DecodeArgs {
        realtime: false,
        ..cfg.stream.clone()
    };
    let mut longest = 0.0f32;
    for s in &cfg.sensors {
        let (mut feed, reference) = Feed::open(s, &stream)?;
        // Calibration problems are the drawing pass's to report (with its notices, once).
        if cfg.tracker.backend != tacflow::BackendChoice::Cpu {
            crate::backend::prepare_gpu_environment();
        }
        let Ok(mut tracker) = tacflow::MarkerTracker::from_image(&reference, &cfg.tracker) else {
            return Ok(longest);
        };
        let mut result = TactileFrame::default();
        while let Some(next) = feed.next() {
            let f = match next {
                Ok(Fed::Frame(f)) => f,
                Ok(_) => continue,
                // The source itself failed: the drawing pass meets the same error and reports it.
                Err(_) => break,
            };
            let (w, h) = f.image.dimensions();
            if tracker
                .process_into(w, h, f.image.as_raw(), &mut result)
                .is_ok()
            {
                if let Some(d) = longest_displacement_px(&result) {
                    longest = longest.max(d);
                }
            }
        }
    }
    Ok(longest)
}

pub fn run(a: AnnotateArgs) -> Result<ExitCode> {
    let mut cfg = AnnotateConfig::from_args(a)?;
    let mut depth = cfg.depth.take();
    // The lattice arrow scale needs the whole run's longest displacement: a source that can
    // be read twice is tracked once before it is drawn.
    let scanned = match cfg.arrow_scale {
        None if cfg.sensors.iter().all(repeatable) => Some(scan_longest_displacement(&cfg)?),
        _ => None,
    };
    let mut trackers = Vec::new();
    let mut feeds = Vec::new();
    let mut scale = None;
    for (i, s) in cfg.sensors.iter().enumerate() {
        let (feed, reference) = Feed::open(s, &cfg.stream)?;
        let from = match &s.reference {
            Some(p) => p.display().to_string(),
            None => format!("the first frame of {}", feed.description()),
        };
        if i == 0 {
            scale = cfg.scale_args.scale(reference.width())?;
            if let Some((est, _)) = &depth {
                let (w, h) = est.calibration().frame_size();
                ensure!(
                    (w, h) == reference.dimensions(),
                    "--depth-calibration is of {w}x{h} frames, but {from} is {}x{}: calibrate \
                     the depth of this sensor at its frame size",
                    reference.width(),
                    reference.height()
                );
            }
        }
        trackers.push(crate::backend::open_tracker(
            &reference,
            &from,
            &cfg.tracker,
        )?);
        feeds.push(feed);
    }
    let markers: Vec<usize> = trackers.iter().map(|t| t.marker_count()).collect();
    // Known for image files; a stream's length is known when it ends.
    let steps = cfg.sensors[0].files().map(|f| f.len());

    let spacing = trackers
        .iter()
        .map(|t| t.calibration().spacing_px())
        .fold(f32::INFINITY, f32::min);
    let arrows = match (cfg.arrow_scale, scanned) {
        (Some(s), _) => ArrowScaleChoice::Given(s),
        (None, Some(longest)) => {
            ArrowScaleChoice::Lattice(lattice_arrow_scale(spacing, longest), longest, spacing)
        }
        (None, None) => ArrowScaleChoice::Live(
            lattice_arrow_scale(spacing, spacing * LIVE_LONGEST_SPACINGS),
            spacing,
        ),
    };
    let style = AnnotateStyle {
        arrow_scale: arrows.scale(),
        scale,
        ..AnnotateStyle::default()
    };
    let annotator = Annotator::new(style.clone())?;

    let mut gif = cfg
        .gif
        .as_ref()
        .map(|(p, fps)| GifOutput::open(p, *fps, &style))
        .transpose()?;
    let mut features = match cfg.features.as_ref() {
        Some((p, f)) => match FeaturesOutput::open(p, *f) {
            Ok(o) => Some(o),
            Err(e) => {
                if let Some(g) = gif.take() {
                    let _ = g.finish();
                }
                return Err(e);
            }
        },
        None => None,
    };

    let bar = if cfg.quiet || steps.is_none_or(|n| n <= 3) {
        ProgressBar::hidden()
    } else {
        // indicatif draws nothing when stderr is not a terminal.
        let b =
            ProgressBar::with_draw_target(steps.map(|n| n as u64), ProgressDrawTarget::stderr());
        if let Ok(style) = ProgressStyle::with_template(
            "{bar:32.cyan/blue} {pos}/{len} frames  {per_sec}  eta {eta}  {wide_msg}",
        ) {
            b.set_style(style);
        }
        b
    };

    let t_run = Instant::now();
    let mut results: Vec<TactileFrame> = vec![TactileFrame::default(); trackers.len()];
    let mut skipped: Vec<(PathBuf, String)> = Vec::new();
    let mut totals = Totals::default();
    let mut failure: Option<anyhow::Error> = None;
    let mut written = 0usize;

    'steps: for k in 0usize.. {
        // Read every sensor's frame of this step, then track them; an unreadable file (or one
        // that fails to track) skips the step or stops; a stream's corrupt frame is skipped.
        let t_read = Instant::now();
        let mut fed = Vec::with_capacity(feeds.len());
        let mut unreadable = None;
        for i in 0..feeds.len() {
            match next_frame(&mut feeds[i], &bar, &mut skipped) {
                Err(e) => {
                    failure = Some(e);
                    break 'steps;
                }
                Ok(None) if i == 0 => {
                    // The end. With two sensors, the other must end too.
                    if let Some(other) = feeds.get_mut(1) {
                        if let Ok(Some(_)) = next_frame(other, &bar, &mut skipped) {
                            failure = Some(anyhow::anyhow!(
                                "--right has more frames than --left ({k}): the two sensors need \
                                 one frame each per step"
                            ));
                        }
                    }
                    break 'steps;
                }
                Ok(None) => {
                    failure = Some(anyhow::anyhow!(
                        "--right ended after {k} frames, --left has more: the two sensors need \
                         one frame each per step"
                    ));
                    break 'steps;
                }
                Ok(Some(Ok(f))) => fed.push(f),
                Ok(Some(Err(bad))) => {
                    unreadable.get_or_insert(bad);
                }
            }
        }
        totals.read_ms += t_read.elapsed().as_secs_f64() * 1e3;
        if let [a, b] = fed.as_slice() {
            if a.info.sequence != b.info.sequence {
                failure = Some(anyhow::anyhow!(
                    "the two sensors are out of step at {} and {} (a frame was lost from one); \
                     `tacflow live` pairs two streams by capture time",
                    a.info.name,
                    b.info.name
                ));
                break 'steps;
            }
        }
        let sequence = fed.first().map_or(k as u64, |f| f.info.sequence);
        let mut names: Vec<PathBuf> = Vec::with_capacity(fed.len());
        let mut sources: Vec<(FrameInfo, f64)> = Vec::with_capacity(fed.len());
        let mut images = Vec::with_capacity(fed.len());
        if unreadable.is_none() {
            for (i, f) in fed.into_iter().enumerate() {
                let r = trackers[i]
                    .process_into(
                        f.image.width(),
                        f.image.height(),
                        f.image.as_raw(),
                        &mut results[i],
                    )
                    .with_context(|| format!("processing {}", f.info.name));
                if let Err(e) = r {
                    unreadable = Some((PathBuf::from(f.info.name), e));
                    break;
                }
                let latency_ms = f.info.latency_ms(tacflow_io::monotonic_s());
                names.push(PathBuf::from(&f.info.name));
                sources.push((f.info, latency_ms));
                images.push(f.image);
            }
        }
        if let Some((name, e)) = unreadable {
            if cfg.keep_going {
                let reason = tacflow_run::error_chain(e.as_ref());
                bar.suspend(|| eprintln!("tacflow: skipping {}: {reason}", name.display()));
                skipped.push((name, reason));
                bar.inc(1);
                continue 'steps;
            }
            failure = Some(e);
            break 'steps;
        }
        let paths: Vec<&Path> = names.iter().map(PathBuf::as_path).collect();
        let png = match feeds[0].png_name(sequence) {
            Some(name) => cfg.out_dir.join(name),
            None => cfg.png_paths[k].clone(),
        };
        let png = &png;
        bar.set_message(display_name(paths[0]));
        totals.track_ms += results.iter().map(|r| r.timings.total_ms).sum::<f64>();
        totals.matched += results.iter().map(|r| r.matched).sum::<usize>();

        let t_draw = Instant::now();
        let pair =
            (results.len() == 2).then(|| pair_features(&results[0], &results[1], cfg.mirror_right));
        let shown: Vec<String> = paths.iter().map(|p| display_name(p)).collect();
        let annotated = match (&pair, depth.as_mut()) {
            (None, Some((est, full_scale_mm))) => {
                let map = match est.process(&images[0]) {
                    Ok(m) => m,
                    Err(e) => {
                        let e = anyhow::Error::from(e).context(format!("depth of {}", shown[0]));
                        if cfg.keep_going {
                            let reason = tacflow_run::error_chain(e.as_ref());
                            bar.suspend(|| {
                                eprintln!("tacflow: skipping {}: {reason}", paths[0].display())
                            });
                            skipped.push((paths[0].to_path_buf(), reason));
                            bar.inc(1);
                            continue 'steps;
                        }
                        failure = Some(e);
                        break 'steps;
                    }
                };
                let view = HeightView {
                    height_mm: &map.height_mm,
                    full_scale_mm: *full_scale_mm,
                    max_height_mm: map.max_height_mm,
                    contact_px: map.contact_px,
                };
                match annotator.annotate_with_height(&images[0], &results[0], &shown[0], &view) {
                    Some(img) => img,
                    None => {
                        failure = Some(anyhow::anyhow!(
                            "the height map of {} does not fit its frame",
                            shown[0]
                        ));
                        break 'steps;
                    }
                }
            }
            (None, None) => annotator.annotate(&images[0], &results[0], &shown[0]),
            (Some(p), _) => annotator.annotate_pair(
                SensorView {
                    image: &images[0],
                    frame: &results[0],
                    name: &shown[0],
                },
                SensorView {
                    image: &images[1],
                    frame: &results[1],
                    name: &shown[1],
                },
                p,
                cfg.mirror_right,
            ),
        };
        totals.draw_ms += t_draw.elapsed().as_secs_f64() * 1e3;

        let t_write = Instant::now();
        let step = (|| -> Result<()> {
            write_png_atomic(&annotated, png)?;
            if let Some(g) = gif.as_mut() {
                g.push(&annotated)?;
            }
            if let Some(f) = features.as_mut() {
                let (row, csv) = feature_row(
                    &sources,
                    &results,
                    pair.as_ref(),
                    cfg.mirror_right,
                    scale.as_ref(),
                );
                f.push(&row, &csv)?;
            }
            Ok(())
        })();
        totals.write_ms += t_write.elapsed().as_secs_f64() * 1e3;
        if let Err(e) = step {
            failure = Some(e);
            break;
        }
        written += 1;
        totals.steps += 1;
        bar.inc(1);
    }
    bar.finish_and_clear();
    let wall_s = t_run.elapsed().as_secs_f64();

    // Complete what was written, whether the run finished or stopped.
    let mut finish_errors = Vec::new();
    let gif_path = gif.map(|g| g.finish()).transpose().unwrap_or_else(|e| {
        finish_errors.push(e);
        None
    });
    let gif_path = gif_path.flatten();
    let features_path = features
        .map(|f| f.finish())
        .transpose()
        .unwrap_or_else(|e| {
            finish_errors.push(e);
            None
        });

    if let Some(e) = failure {
        // The cause first, then what is left of the output.
        eprintln!("tacflow: error: {}", tacflow_run::error_chain(e.as_ref()));
        for fe in finish_errors {
            eprintln!("tacflow: error: {}", tacflow_run::error_chain(fe.as_ref()));
        }
        // remove_dir keeps a folder that holds anything (a GIF or features file of this run).
        if written == 0 && cfg.created_out_dir && std::fs::remove_dir(&cfg.out_dir).is_ok() {
            eprintln!(
                "tacflow: stopped before the first frame; {} was not kept (nothing was written)",
                cfg.out_dir.display()
            );
        } else {
            eprintln!(
                "tacflow: stopped after {written}{} frames; the {written} annotated PNGs in {} {}are complete",
                steps.map(|n| format!(" of {n}")).unwrap_or_default(),
                cfg.out_dir.display(),
                match (&gif_path, &features_path) {
                    (None, None) => String::new(),
                    _ => "and the GIF / features file hold them ".into(),
                }
            );
        }
        // Reported above: the exit status says the rest.
        return Ok(ExitCode::FAILURE);
    }
    if let Some(e) = finish_errors.into_iter().next() {
        return Err(e);
    }

    if !skipped.is_empty() {
        eprintln!(
            "tacflow: skipped {} unreadable frame{}:",
            skipped.len(),
            if skipped.len() == 1 { "" } else { "s" }
        );
        for (p, reason) in &skipped {
            eprintln!("  {}: {reason}", p.display());
        }
    }
    if !cfg.quiet {
        let n = totals.steps.max(1) as f64;
        let marker_text = match markers.as_slice() {
            [m] => format!("{m} markers"),
            ms => format!(
                "{} markers",
                ms.iter()
                    .map(|m| m.to_string())
                    .collect::<Vec<_>>()
                    .join(" + ")
            ),
        };
        let mut extra = String::new();
        if let Some(g) = &gif_path {
            extra.push_str(&format!(", GIF {}", g.display()));
        }
        if let Some(f) = &features_path {
            extra.push_str(&format!(", features {}", f.display()));
        }
        eprintln!(
            "annotated {} frame{} ({marker_text}, {:.1} matched per frame; {}): {:.1} ms per frame \
             (reading {:.1}, tracking {:.1}, drawing {:.1}, writing {:.1}), {wall_s:.2} s in all; \
             PNGs in {}{extra}",
            totals.steps,
            if totals.steps == 1 { "" } else { "s" },
            totals.matched as f64 / n,
            arrows.describe(),
            (totals.read_ms + totals.track_ms + totals.draw_ms + totals.write_ms) / n,
            totals.read_ms / n,
            totals.track_ms / n,
            totals.draw_ms / n,
            totals.write_ms / n,
            cfg.out_dir.display(),
        );
    }
    Ok(ExitCode::SUCCESS)
}
