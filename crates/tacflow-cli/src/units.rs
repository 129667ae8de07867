//! `--mm-per-px` / `--sensor`: the scale that adds mm figures to the px ones.

use anyhow::Result;
use clap::{Args, ValueEnum};
use tacflow::SensorScale;

/// A sensor whose gel size is known.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SensorArg {
    /// GelSight Mini: 18.6 mm of gel across the frame's width (0.058 mm/px at 320 px).
    GelsightMini,
}

impl SensorArg {
    fn preset_name(self) -> &'static str {
        match self {
            SensorArg::GelsightMini => "gelsight-mini",
        }
    }
}

/// The scale flags shared by `features` and `annotate`.
#[derive(Clone, Debug, Default, Args)]
pub struct ScaleArgs {
    /// Gel mm per frame px: adds `mean_displacement_mm` (and `diff_mm`, `displacement_mm`) to
    /// the output.
    #[arg(long, value_name = "MM", conflicts_with = "sensor")]
    pub mm_per_px: Option<f64>,
    /// The sensor, for its mm per px at the reference's width (gelsight-mini: 18.6 mm over
    /// the frame width).
    #[arg(long, value_enum)]
    pub sensor: Option<SensorArg>,
}

impl ScaleArgs {
    /// Checks `--mm-per-px` before any frame is read.
    pub fn validate(&self) -> Result<()> {
        if let Some(v) = self.mm_per_px {
            SensorScale::new(v).map_err(|e| anyhow::anyhow!("--mm-per-px: {e}"))?;
        }
        Ok(())
    }

    /// The scale for frames `frame_width_px` wide, when one was given.
    pub fn scale(&self, frame_width_px: u32) -> Result<Option<SensorScale>> {
        Ok(match (self.mm_per_px, self.sensor) {
            (Some(v), _) => Some(SensorScale::new(v)?),
            (None, Some(s)) => Some(SensorScale::preset(s.preset_name(), frame_width_px)?),
            (None, None) => None,
        })
    }
}
