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
    /// patterns, one video (.avi MJPEG natively; .mp4 and others through ffmpeg), a raw MJPEG
    /// stream (.mjpeg), a tacflow recording, or `-` for stdin.
    #[arg(required_unless_present = "camera", conflicts_with = "camera")]
    frames: Vec<PathBuf>,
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

/// Opens the source of `features`/`annotate`-style arguments. `decode` comes from
/// [`decode_options`]; a preset's capture format applies to a camera.
pub fn open_source(
    frames: &[PathBuf],
    camera: Option<&str>,
    exclude: Option<&std::path::Path>,
    decode: DecodeOptions,
    preset: Option<&tacflow_io::Preset>,
    stdin_rgb: Option<(u32, u32)>,
    realtime: bool,
) -> Result<tacflow_io::Source> {
    let args: Vec<SourceArg> = match camera {
        Some(c) => vec![SourceArg::Camera(c.to_string())],
        None => frames.iter().cloned().map(SourceArg::Path).collect(),
    };
    let opts = OpenOptions {
        decode,
        camera: preset.map(|p| p.request.clone()).unwrap_or_default(),
        exclude: exclude.map(|p| p.to_path_buf()),
        pace: if realtime {
            Pace::Recorded
        } else {
            Pace::AsFast
        },
        stdin: match stdin_rgb {
            Some((w, h)) => StdinFormat::Rgb24(w, h),
            None => StdinFormat::Jpeg,
        },
    };
    Ok(tacflow_io::open(&args, &opts)?)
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

pub fn run(a: FeaturesArgs) -> Result<ExitCode> {
    a.scale.validate()?;
    let config = TrackerConfig {
        backend: a.backend.choice(),
        track_sequence: !a.no_tracking,
        ..TrackerConfig::default()
    };
    let decode = decode_options(a.dct_scale, a.preset.as_ref());
    let mut source = open_source(
        &a.frames,
        a.camera.as_deref(),
        a.reference.as_deref(),
        decode,
        a.preset.as_ref(),
        a.stdin_rgb,
        a.realtime,
    )?;
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    if a.format == OutputFormat::Csv {
        let names: Vec<&str> = CSV_COLUMNS.iter().map(|(n, _)| *n).collect();
        writeln!(out, "{}", names.join(","))?;
    }
    // Frames read before the tracker exists (the reference frames) wait here.
    let mut pending: std::collections::VecDeque<tacflow_io::Frame> = Default::default();
    // The mm scale follows the reference's width (a preset gives mm per px at its width).
    let mut scale: Option<SensorScale> = None;
    let mut tracker = match &a.reference {
        Some(path) => {
            let img = load_reference(path, decode)?;
            scale = a.scale.scale(img.width())?;
            Some(crate::open_tracker(
                &img,
                &path.display().to_string(),
                &config,
            )?)
        }
        None => None,
    };
    let (mut skipped, mut gaps) = (0u64, 0u64);
    let mut result = TactileFrame::default();
    loop {
        let next = if tracker.is_some() {
            pending.pop_front()
        } else {
            None
        };
        let frame = match next {
            Some(f) => f,
            None => match source.next() {
                None => break,
                Some(Err(e)) => return Err(e.into()),
                Some(Ok(tacflow_io::Item::Skipped { sequence, reason })) => {
                    skipped += 1;
                    eprintln!("tacflow: frame {sequence} skipped: {reason}");
                    continue;
                }
                Some(Ok(tacflow_io::Item::Gap { gap_s, reason })) => {
                    gaps += 1;
                    eprintln!("tacflow: no frames for {gap_s:.2} s: {reason}");
                    continue;
                }
                Some(Ok(tacflow_io::Item::Frame(f))) => f,
            },
        };
        if tracker.is_none() {
            pending.push_back(frame);
            if pending.len() < a.reference_frames as usize {
                continue;
            }
            let imgs: Vec<&image::RgbImage> = pending.iter().map(|f| &f.image).collect();
            let reference = mean_image(&imgs);
            scale = a.scale.scale(reference.width())?;
            let reference_name = format!(
                "the first {} frame(s) of {}",
                pending.len(),
                source.description()
            );
            tracker = Some(crate::open_tracker(&reference, &reference_name, &config)?);
            continue;
        }
        let t = tracker.as_mut().expect("set above");
        t.process_into(
            frame.image.width(),
            frame.image.height(),
            frame.image.as_raw(),
            &mut result,
        )
        .with_context(|| format!("processing {}", frame.name))?;
        let latency_ms = (tacflow_io::monotonic_s() - frame.received_s) * 1e3;
        let mut v = frame_json(
            std::path::Path::new(&frame.name),
            &result,
            a.markers,
            scale.as_ref(),
        );
        set_source_fields(&mut v, &frame, latency_ms);
        match a.format {
            OutputFormat::Json => writeln!(out, "{v}")?,
            OutputFormat::Csv => {
                let cells: Vec<String> = CSV_COLUMNS
                    .iter()
                    .map(|(_, p)| csv_cell(v.pointer(p)))
                    .collect();
                writeln!(out, "{}", cells.join(","))?;
            }
        }
        if source.is_live() {
            out.flush()?;
        }
    }
    out.flush()?;
    if tracker.is_none() {
        anyhow::bail!(
            "{} gave {} frame(s), fewer than the {} reference frame(s) needed",
            source.description(),
            pending.len(),
            a.reference_frames
        );
    }
    if skipped > 0 || gaps > 0 {
        eprintln!(
            "tacflow: {skipped} frame(s) skipped, {gaps} gap(s) in {}",
            source.description()
        );
    }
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
