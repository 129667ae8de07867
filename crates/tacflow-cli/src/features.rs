//! `tacflow features`: one JSON object per frame on stdout.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::{json, Value};
use tacflow::{frame, SensorScale, TactileFrame, TrackerConfig};

use super::units::ScaleArgs;
use super::BackendArg;

#[derive(Debug, Args)]
pub struct FeaturesArgs {
    /// Reference (no-contact) frame. Without it the first frame is the reference (and is
    /// processed too, as frame 0), as in `tacflow annotate`.
    #[arg(long, short)]
    reference: Option<PathBuf>,
    /// Frames, in order: files, folders (their PNG/JPEG files by name) or `*` patterns.
    #[arg(required = true)]
    frames: Vec<PathBuf>,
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

/// The JSON object of one frame, shared with `annotate --features`. The mm fields are `null`
/// without a scale.
pub fn frame_json(
    path: &std::path::Path,
    f: &TactileFrame,
    with_markers: bool,
    scale: Option<&SensorScale>,
) -> Value {
    let mut v = json!({
        "frame": path.display().to_string(),
        "index": f.index,
        "markers_reference": f.markers_reference,
        "markers_detected": f.markers_detected,
        "matched": f.matched,
        "inferred": f.inferred,
        "missing": f.missing,
        "mean_displacement_px": f.mean_displacement_px,
        "mean_displacement_mm": scale.and_then(|s| s.mean_displacement_mm(f)),
        "mm_per_px": scale.map(|s| s.mm_per_px()),
        "curl": f.curl,
        "divergence": f.divergence,
        "flags": f.flags.names(),
        "backend": f.backend.map(|b| b.as_str()),
        "adapter": f.adapter,
        "elapsed_ms": f.timings.total_ms,
        "stage_ms": f.timings,
    });
    if with_markers {
        let mut markers = serde_json::to_value(&f.markers).unwrap_or(Value::Null);
        if let (Some(s), Value::Array(list)) = (scale, &mut markers) {
            for (m, marker) in list.iter_mut().zip(&f.markers) {
                m["displacement_mm"] = json!(s.vec_to_mm(marker.displacement_px));
            }
        }
        v["markers"] = markers;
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

pub fn run(a: FeaturesArgs) -> Result<ExitCode> {
    a.scale.validate()?;
    let frames = frame::expand_frame_args(&a.frames)?;
    anyhow::ensure!(!frames.is_empty(), "no frames given");
    let config = TrackerConfig {
        backend: a.backend.choice(),
        track_sequence: !a.no_tracking,
        ..TrackerConfig::default()
    };
    // Without --reference the first frame is the reference, and frame 0 of the output.
    let reference_path = a.reference.as_ref().unwrap_or(&frames[0]);
    let reference = frame::load_rgb(reference_path)?;
    let reference_name = match &a.reference {
        Some(p) => p.display().to_string(),
        None => format!("the first frame, {}", reference_path.display()),
    };
    let scale = a.scale.scale(reference.width())?;
    let mut tracker = crate::open_tracker(&reference, &reference_name, &config)?;
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let mut result = TactileFrame::default();
    for path in &frames {
        let img = frame::load_rgb(path)?;
        tracker
            .process_into(img.width(), img.height(), img.as_raw(), &mut result)
            .with_context(|| format!("processing {}", path.display()))?;
        writeln!(
            out,
            "{}",
            frame_json(path, &result, a.markers, scale.as_ref())
        )?;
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
