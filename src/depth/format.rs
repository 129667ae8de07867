//! The depth calibration file (`.tfdepth`), format version [`DEPTH_FORMAT_VERSION`].
//!
//! Layout, little-endian throughout:
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `TFDEPTH\n` |
//! | 4 | format version, u32 |
//! | 4 | header length `n`, u32 |
//! | n | header: UTF-8 JSON object (fields below) |
//! | 12 W H | reference colour: `[R, G, B]` f32 per pixel, row-major, levels 0-255, markers filled |
//! | 8 B^3 | lookup table: `[gx, gy]` f32 per cell, index `(r B + g) B + b` |
//!
//! Header fields: `width`, `height` (px), `mm_per_px`, `ball_diameter_mm`, `lut_bins` (B),
//! `key_lo`, `key_step` (3 numbers each: the table's lower key edge and cell width per channel,
//! relative colour change), `marker_ratio`, `fill_radius_px`, `untouched_change`, `presses`
//! (the fitted presses: `center_px` [x, y], `contact_radius_px`, `depth_mm`) and `written_by`.
//! Readers refuse other versions; a new version is written whenever a field's meaning changes.

use super::calibration::{BallPress, DepthCalibration, DEPTH_MIN_SIDE_PX, LUT_BINS_RANGE};
use super::error::DepthError;
use super::lut::Lut;

/// The calibration file's magic bytes.
pub const DEPTH_FILE_MAGIC: &[u8; 8] = b"TFDEPTH\n";
/// The format version this build reads and writes.
pub const DEPTH_FORMAT_VERSION: u32 = 1;
/// Largest header accepted, bytes: a header of a hundred presses is a few kB.
const MAX_HEADER_BYTES: usize = 1 << 20;

fn num(v: &serde_json::Value, key: &str) -> Result<f64, DepthError> {
    v.get(key)
        .and_then(serde_json::Value::as_f64)
        .filter(|x| x.is_finite())
        .ok_or_else(|| DepthError::Corrupt(format!("header field {key:?} missing or not a number")))
}

fn num3(v: &serde_json::Value, key: &str) -> Result<[f32; 3], DepthError> {
    let a = v
        .get(key)
        .and_then(serde_json::Value::as_array)
        .filter(|a| a.len() == 3)
        .ok_or_else(|| DepthError::Corrupt(format!("header field {key:?} must be 3 numbers")))?;
    let mut out = [0.0f32; 3];
    for (o, x) in out.iter_mut().zip(a) {
        *o =
            x.as_f64().filter(|x| x.is_finite()).ok_or_else(|| {
                DepthError::Corrupt(format!("header field {key:?} must be 3 numbers"))
            })? as f32;
    }
    Ok(out)
}

impl DepthCalibration {
    /// The calibration in the file format above.
    pub fn to_bytes(&self) -> Vec<u8> {
        let presses: Vec<serde_json::Value> = self
            .presses
            .iter()
            .map(|p| {
                serde_json::json!({
                    "center_px": [p.center_px[0], p.center_px[1]],
                    "contact_radius_px": p.contact_radius_px,
                    "depth_mm": p.depth_mm,
                })
            })
            .collect();
        let header = serde_json::json!({
            "width": self.width,
            "height": self.height,
            "mm_per_px": self.mm_per_px,
            "ball_diameter_mm": self.ball_diameter_mm,
            "lut_bins": self.lut.bins,
            "key_lo": self.lut.lo,
            "key_step": self.lut.step,
            "marker_ratio": self.marker_ratio,
            "fill_radius_px": self.fill_radius_px,
            "untouched_change": self.untouched_change,
            "presses": presses,
            "written_by": concat!("tacflow ", env!("CARGO_PKG_VERSION")),
        })
        .to_string();
        let mut out = Vec::with_capacity(
            16 + header.len() + 12 * self.reference.len() + 8 * self.lut.cells.len(),
        );
        out.extend_from_slice(DEPTH_FILE_MAGIC);
        out.extend_from_slice(&DEPTH_FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(header.len() as u32).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        for px in &self.reference {
            for v in px {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        for cell in &self.lut.cells {
            for v in cell {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        out
    }

    /// A calibration from the bytes of [`DepthCalibration::to_bytes`]; refuses other magic,
    /// other versions and damaged contents.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, DepthError> {
        let not_cal = || DepthError::NotCalibration {
            expected: "TFDEPTH",
        };
        if bytes.len() < 16 || &bytes[..8] != DEPTH_FILE_MAGIC {
            return Err(not_cal());
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
        if version != DEPTH_FORMAT_VERSION {
            return Err(DepthError::Version {
                found: version,
                supported: DEPTH_FORMAT_VERSION,
            });
        }
        let hlen = u32::from_le_bytes(bytes[12..16].try_into().expect("4 bytes")) as usize;
        if hlen > MAX_HEADER_BYTES || 16 + hlen > bytes.len() {
            return Err(DepthError::Corrupt(format!(
                "header of {hlen} bytes does not fit in the file of {} bytes",
                bytes.len()
            )));
        }
        let header: serde_json::Value = serde_json::from_slice(&bytes[16..16 + hlen])
            .map_err(|e| DepthError::Corrupt(format!("header is not JSON: {e}")))?;
        let width = num(&header, "width")?;
        let height = num(&header, "height")?;
        let bins = num(&header, "lut_bins")?;
        let side = DEPTH_MIN_SIDE_PX as f64;
        if !(side..=65536.0).contains(&width) || !(side..=65536.0).contains(&height) {
            return Err(DepthError::Corrupt(format!("frame size {width}x{height}")));
        }
        let (lo_bins, hi_bins) = LUT_BINS_RANGE;
        if !(lo_bins as f64..=hi_bins as f64).contains(&bins) || bins.fract() != 0.0 {
            return Err(DepthError::Corrupt(format!("lut_bins {bins}")));
        }
        let (w, h, b) = (width as usize, height as usize, bins as usize);
        let body = &bytes[16 + hlen..];
        let want = 12 * w * h + 8 * b * b * b;
        if body.len() != want {
            return Err(DepthError::Corrupt(format!(
                "{} bytes of tables, {w}x{h} px and {b}^3 cells need {want}",
                body.len()
            )));
        }
        let mut floats = body
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")));
        let mut reference = Vec::with_capacity(w * h);
        for _ in 0..w * h {
            let px = [
                floats.next().unwrap_or(f32::NAN),
                floats.next().unwrap_or(f32::NAN),
                floats.next().unwrap_or(f32::NAN),
            ];
            if !px.iter().all(|v| v.is_finite() && *v >= 1.0 && *v <= 256.0) {
                return Err(DepthError::Corrupt(format!("reference colour {px:?}")));
            }
            reference.push(px);
        }
        let mut cells = Vec::with_capacity(b * b * b);
        for _ in 0..b * b * b {
            let c = [
                floats.next().unwrap_or(f32::NAN),
                floats.next().unwrap_or(f32::NAN),
            ];
            if !c.iter().all(|v| v.is_finite()) {
                return Err(DepthError::Corrupt(format!("lookup table cell {c:?}")));
            }
            cells.push(c);
        }
        let step = num3(&header, "key_step")?;
        if step.iter().any(|&s| s <= 0.0) {
            return Err(DepthError::Corrupt(format!("key_step {step:?}")));
        }
        let mm_per_px = num(&header, "mm_per_px")?;
        let ball_diameter_mm = num(&header, "ball_diameter_mm")?;
        if mm_per_px <= 0.0 || ball_diameter_mm <= 0.0 {
            return Err(DepthError::Corrupt(format!(
                "mm_per_px {mm_per_px}, ball_diameter_mm {ball_diameter_mm}"
            )));
        }
        let marker_ratio = num(&header, "marker_ratio")? as f32;
        let fill_radius_px = num(&header, "fill_radius_px")?;
        let untouched_change = num(&header, "untouched_change")? as f32;
        if !(0.0..1.0).contains(&marker_ratio)
            || !(1.0..=1000.0).contains(&fill_radius_px)
            || untouched_change <= 0.0
        {
            return Err(DepthError::Corrupt(format!(
                "marker_ratio {marker_ratio}, fill_radius_px {fill_radius_px}, untouched_change {untouched_change}"
            )));
        }
        let presses = header
            .get("presses")
            .and_then(serde_json::Value::as_array)
            .ok_or_else(|| DepthError::Corrupt("header field \"presses\" missing".into()))?
            .iter()
            .map(|p| {
                let c = p
                    .get("center_px")
                    .and_then(serde_json::Value::as_array)
                    .filter(|a| a.len() == 2)
                    .and_then(|a| Some([a[0].as_f64()? as f32, a[1].as_f64()? as f32]))
                    .ok_or_else(|| DepthError::Corrupt("press center_px".into()))?;
                Ok(BallPress {
                    center_px: c,
                    contact_radius_px: num(p, "contact_radius_px")? as f32,
                    depth_mm: num(p, "depth_mm")? as f32,
                })
            })
            .collect::<Result<Vec<_>, DepthError>>()?;
        Ok(Self {
            width: w as u32,
            height: h as u32,
            mm_per_px,
            ball_diameter_mm,
            reference,
            marker_ratio,
            fill_radius_px: fill_radius_px as u32,
            untouched_change,
            lut: Lut::new(b, num3(&header, "key_lo")?, step, cells),
            presses,
        })
    }

    /// Writes the calibration to `path` (replacing a file there: the caller decides whether
    /// it may). The bytes go to a temporary file beside it first, renamed over `path` when
    /// complete, so an interrupted write never leaves a truncated calibration.
    pub fn save(&self, path: &std::path::Path) -> Result<(), DepthError> {
        let wrap = |e: std::io::Error| DepthError::File {
            path: path.to_path_buf(),
            source: Box::new(DepthError::Io(e)),
        };
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".partial");
        let tmp = std::path::PathBuf::from(tmp);
        std::fs::write(&tmp, self.to_bytes()).map_err(wrap)?;
        std::fs::rename(&tmp, path).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            wrap(e)
        })
    }

    /// Reads a calibration file written by [`DepthCalibration::save`].
    pub fn load(path: &std::path::Path) -> Result<Self, DepthError> {
        let wrap = |e: DepthError| DepthError::File {
            path: path.to_path_buf(),
            source: Box::new(e),
        };
        // The file holds 12 bytes per pixel plus the table: a 65536^2 frame's worth at most.
        let bytes = std::fs::read(path).map_err(|e| wrap(DepthError::Io(e)))?;
        Self::from_bytes(&bytes).map_err(wrap)
    }
}
