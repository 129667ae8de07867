//! `tacflow features`: one JSON object per frame on stdout.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::{json, Value};
use tacflow::{frame, MarkerTracker, TactileFrame, TrackerConfig};

use super::BackendArg;

#[derive(Debug, Args)]
pub struct FeaturesArgs {
    /// Reference (no-contact) frame.
    #[arg(long, short)]
    reference: PathBuf,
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
}

/// The JSON object of one frame, shared with `annotate --features`.
pub fn frame_json(path: &std::path::Path, f: &TactileFrame, with_markers: bool) -> Value {
    let mut v = json!({
        "frame": path.display().to_string(),
        "index": f.index,
        "markers_reference": f.markers_reference,
        "markers_detected": f.markers_detected,
        "matched": f.matched,
        "inferred": f.inferred,
        "missing": f.missing,
        "mean_displacement_px": f.mean_displacement_px,
        "curl": f.curl,
        "divergence": f.divergence,
        "flags": f.flags.names(),
        "backend": f.backend.map(|b| b.as_str()),
        "adapter": f.adapter,
        "elapsed_ms": f.timings.total_ms,
        "stage_ms": f.timings,
    });
    if with_markers {
        v["markers"] = serde_json::to_value(&f.markers).unwrap_or(Value::Null);
    }
    v
}

pub fn run(a: FeaturesArgs) -> Result<ExitCode> {
    let frames = frame::expand_frame_args(&a.frames)?;
    let config = TrackerConfig {
        backend: a.backend.choice(),
        track_sequence: !a.no_tracking,
        ..TrackerConfig::default()
    };
    let reference = frame::load_rgb(&a.reference)?;
    let mut tracker = MarkerTracker::from_image(&reference, &config)
        .with_context(|| format!("calibrating from {}", a.reference.display()))?;
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let mut result = TactileFrame::default();
    for path in &frames {
        let img = frame::load_rgb(path)?;
        tracker
            .process_into(img.width(), img.height(), img.as_raw(), &mut result)
            .with_context(|| format!("processing {}", path.display()))?;
        writeln!(out, "{}", frame_json(path, &result, a.markers))?;
    }
    out.flush()?;
    Ok(ExitCode::SUCCESS)
}
