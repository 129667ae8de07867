//! [`ScaleSpec`]: how a run turns px into mm on the gel.

use tacflow::{SensorScale, TacflowError};

use crate::error::{Result, RunError};

/// The mm scale of a run's rows.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum ScaleSpec {
    /// px only: the mm fields are unknown (`null`).
    #[default]
    None,
    /// mm of gel per frame px.
    MmPerPx(f64),
    /// A sensor whose gel size is known, by its preset name (`gelsight-mini`): its mm per px at
    /// the reference's width.
    Sensor(&'static str),
}

impl ScaleSpec {
    /// Checks a given mm per px before any frame is read.
    pub fn validate(&self) -> Result<()> {
        if let ScaleSpec::MmPerPx(v) = self {
            SensorScale::new(*v).map_err(|e| RunError::Scale(Box::new(e)))?;
        }
        Ok(())
    }

    /// The scale for frames `frame_width_px` wide; None without one.
    pub fn scale(&self, frame_width_px: u32) -> Result<Option<SensorScale>, TacflowError> {
        Ok(match *self {
            ScaleSpec::None => None,
            ScaleSpec::MmPerPx(v) => Some(SensorScale::new(v)?),
            ScaleSpec::Sensor(name) => Some(SensorScale::preset(name, frame_width_px)?),
        })
    }
}
