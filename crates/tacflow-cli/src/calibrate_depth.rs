//! `tacflow calibrate-depth`: a depth calibration (the lookup table from colour change to
//! surface gradient) from a reference frame and ball presses, written to a `.tfdepth` file.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{bail, Context, Result};
use clap::Args;
use tacflow::{DepthCalibration, DepthCalibrationConfig, DEFAULT_LUT_BINS};

use crate::output::Printer;

#[derive(Debug, Args)]
pub struct CalibrateDepthArgs {
    /// Diameter of the calibration ball, mm.
    #[arg(long)]
    ball_diameter_mm: f64,
    /// Size of one pixel on the gel, mm per px.
    #[arg(long)]
    mm_per_px: f64,
    /// Cells per colour channel of the lookup table (8 to 128).
    #[arg(long, default_value_t = DEFAULT_LUT_BINS)]
    lut_bins: u32,
    /// The calibration file to write.
    #[arg(long, short, default_value = "depth.tfdepth")]
    out: PathBuf,
    /// Overwrite an existing calibration file.
    #[arg(long)]
    force: bool,
    /// The reference frame (nothing touching the gel).
    reference: PathBuf,
    /// Frames of the ball pressed once each (files, folders or `*` patterns), anywhere inside
    /// the frame; presses that cannot be fitted are reported and left out.
    #[arg(required = true)]
    presses: Vec<PathBuf>,
}

pub fn run(a: CalibrateDepthArgs) -> Result<ExitCode> {
    if a.out.is_dir() {
        bail!("--out {} is a folder; give a file name", a.out.display());
    }
    if a.out.exists() && !a.force {
        bail!("{} exists; use --force to overwrite it", a.out.display());
    }
    // Checked before the work, like every output.
    if let Some(dir) = a.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        if !dir.is_dir() {
            bail!("the folder of --out {} does not exist", a.out.display());
        }
    }
    let config = DepthCalibrationConfig {
        ball_diameter_mm: a.ball_diameter_mm,
        mm_per_px: a.mm_per_px,
        lut_bins: a.lut_bins,
    };
    let reference = tacflow_io::load_rgb(&a.reference)?;
    let paths = tacflow_io::files::expand_image_args(&a.presses, Some(&a.reference))?;
    let presses = paths
        .iter()
        .map(|p| tacflow_io::load_rgb(p).map_err(anyhow::Error::from))
        .collect::<Result<Vec<_>>>()?;
    let (cal, reports) = DepthCalibration::from_presses(&reference, &presses, &config)
        .with_context(|| format!("calibrating depth from {} presses", presses.len()))?;
    cal.save(&a.out)?;
    let mut out = Printer::new();
    for r in &reports {
        let path = paths[r.index].display();
        let line = match &r.outcome {
            Ok(p) => serde_json::json!({
                "press": path.to_string(),
                "fitted": true,
                "center_px": p.center_px,
                "contact_radius_px": p.contact_radius_px,
                "depth_mm": p.depth_mm,
            }),
            Err(e) => serde_json::json!({
                "press": path.to_string(),
                "fitted": false,
                "refused": e.to_string(),
            }),
        };
        out.write(format_args!("{line}\n"))?;
    }
    eprintln!(
        "tacflow: {} of {} presses fitted; wrote {}",
        cal.presses().len(),
        reports.len(),
        a.out.display()
    );
    out.finish()?;
    Ok(ExitCode::SUCCESS)
}
