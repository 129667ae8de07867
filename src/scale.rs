//! [`SensorScale`]: millimetres on the gel per pixel of the frame, to state displacements and
//! Diff in mm instead of camera pixels.
//!
//! Pixels tie a displacement to the camera's resolution: the same press reads 5 px on a
//! 320 px-wide frame and 10 px on a 640 px-wide one. With a scale the tracker's px figures are
//! turned into mm on the gel surface. Curl and divergence are px per px, so they need no scale.
//!
//! ```
//! use tacflow::SensorScale;
//!
//! // A GelSight Mini frame of 320 px width: 18.6 mm of gel over 320 px.
//! let scale = SensorScale::gelsight_mini(320)?;
//! assert!((scale.mm_per_px() - 18.6 / 320.0).abs() < 1e-9);
//! // The same gel decoded at 640 px width has half the mm per px.
//! let hi = SensorScale::gelsight_mini(640)?;
//! assert!((hi.to_mm(10.0) - scale.to_mm(5.0)).abs() < 1e-6);
//! // Or from a preset name and the frame width, as the command line does.
//! assert_eq!(SensorScale::preset("gelsight-mini", 320)?, scale);
//! # Ok::<(), tacflow::TacflowError>(())
//! ```

use crate::error::{Result, TacflowError};
use crate::pair::PairFeatures;
use crate::tactile::TactileFrame;

/// Width of the GelSight Mini's gel area seen by its camera, mm (GelSight's specification:
/// an 18.6 x 14.3 mm sensing area), which fills the width of its (cropped) frame.
pub const GELSIGHT_MINI_WIDTH_MM: f64 = 18.6;

/// The named sensors whose scale is known: `(name, gel width across the frame, mm)`.
pub const SENSOR_PRESETS: &[(&str, f64)] = &[("gelsight-mini", GELSIGHT_MINI_WIDTH_MM)];

/// Millimetres on the gel surface per pixel of the input frame (one number for x and z: the
/// camera's pixels are square and the gel is flat under it, so lens distortion is ignored).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct SensorScale {
    mm_per_px: f64,
}

impl SensorScale {
    /// A scale of `mm_per_px` mm per px; it must be a positive, finite number.
    pub fn new(mm_per_px: f64) -> Result<Self> {
        if mm_per_px.is_finite() && mm_per_px > 0.0 {
            Ok(Self { mm_per_px })
        } else {
            Err(TacflowError::Config(format!(
                "the scale must be a positive number of mm per px, got {mm_per_px}"
            )))
        }
    }

    /// A gel `width_mm` wide seen across a frame `frame_width_px` wide.
    pub fn from_width(width_mm: f64, frame_width_px: u32) -> Result<Self> {
        if frame_width_px == 0 {
            return Err(TacflowError::Config("the frame width is 0 px".into()));
        }
        Self::new(width_mm / f64::from(frame_width_px))
    }

    /// The GelSight Mini (18.6 mm across the frame) at a frame width of `frame_width_px` px
    /// (320 px: 0.058 mm/px, 17.2 px/mm).
    pub fn gelsight_mini(frame_width_px: u32) -> Result<Self> {
        Self::from_width(GELSIGHT_MINI_WIDTH_MM, frame_width_px)
    }

    /// A preset of [`SENSOR_PRESETS`] by name (case-insensitive) at a frame width, px.
    pub fn preset(name: &str, frame_width_px: u32) -> Result<Self> {
        let (_, width_mm) = SENSOR_PRESETS
            .iter()
            .find(|(n, _)| n.eq_ignore_ascii_case(name))
            .ok_or_else(|| {
                let known: Vec<&str> = SENSOR_PRESETS.iter().map(|(n, _)| *n).collect();
                TacflowError::Config(format!(
                    "unknown sensor {name:?}; known sensors: {}",
                    known.join(", ")
                ))
            })?;
        Self::from_width(*width_mm, frame_width_px)
    }

    /// mm per px.
    pub fn mm_per_px(&self) -> f64 {
        self.mm_per_px
    }

    /// px per mm.
    pub fn px_per_mm(&self) -> f64 {
        1.0 / self.mm_per_px
    }

    /// A length in px as mm.
    pub fn to_mm(&self, px: f32) -> f32 {
        (f64::from(px) * self.mm_per_px) as f32
    }

    /// A `[dx, dz]` displacement in px as mm (same axes: sensor frame, x right, z up).
    pub fn vec_to_mm(&self, px: [f32; 2]) -> [f32; 2] {
        [self.to_mm(px[0]), self.to_mm(px[1])]
    }

    /// [`TactileFrame::mean_displacement_px`] in mm, `[dx, dz]`, sensor frame.
    pub fn mean_displacement_mm(&self, frame: &TactileFrame) -> Option<[f32; 2]> {
        frame.mean_displacement_px.map(|d| self.vec_to_mm(d))
    }

    /// [`PairFeatures::diff_px`] in mm (both sensors need the same scale).
    pub fn diff_mm(&self, pair: &PairFeatures) -> Option<f32> {
        pair.diff_px.map(|d| self.to_mm(d))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gelsight_mini_is_17_2_px_per_mm_at_320_px() {
        let s = SensorScale::gelsight_mini(320).unwrap();
        assert!((s.px_per_mm() - 320.0 / 18.6).abs() < 1e-9);
        assert!((s.px_per_mm() - 17.2).abs() < 0.01);
        let f = TactileFrame {
            mean_displacement_px: Some([17.2043, -8.6022]),
            ..TactileFrame::default()
        };
        let [dx, dz] = s.mean_displacement_mm(&f).unwrap();
        assert!((dx - 1.0).abs() < 1e-4 && (dz + 0.5).abs() < 1e-4);
        assert_eq!(s.mean_displacement_mm(&TactileFrame::default()), None);
        let p = PairFeatures {
            diff_px: Some(3.44086),
            ..PairFeatures::default()
        };
        assert!((s.diff_mm(&p).unwrap() - 0.2).abs() < 1e-5);
    }

    #[test]
    fn bad_scales_and_unknown_presets_are_errors() {
        for v in [0.0, -0.1, f64::NAN, f64::INFINITY] {
            assert!(SensorScale::new(v).is_err(), "{v}");
        }
        assert!(SensorScale::gelsight_mini(0).is_err());
        let e = SensorScale::preset("gelslim", 320).unwrap_err().to_string();
        assert!(e.contains("gelsight-mini"), "{e}");
        assert_eq!(
            SensorScale::preset("GelSight-Mini", 640).unwrap(),
            SensorScale::gelsight_mini(640).unwrap()
        );
    }
}
